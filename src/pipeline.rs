//! The process job.
