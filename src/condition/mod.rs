//! condition stage.
