//! Cooperative interruption (Ctrl-C, SIGTERM from a scheduler): the CLI's signal handler calls
//! [`request`]; every output write checks [`requested`] and stops the job with
//! [`crate::Error::Interrupted`], so the writer is dropped and its temporary file removed —
//! an interrupted run never leaves a partial file under the output name.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Ask every running job to stop at its next write.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Whether an interruption was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// `Err(Interrupted)` once an interruption was requested.
pub fn check() -> crate::Result<()> {
    match requested() {
        true => Err(crate::Error::Interrupted),
        false => Ok(()),
    }
}
