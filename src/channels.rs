//! Channel names and schema names: the one naming scheme of every channel bodyload reads or
//! writes (documented in the README, "Channels").
//!
//! Topics are `/<stage or body part>/<quantity>`; a message's top-level keys name the entities
//! (markers, plates, joints, muscles), the next level the quantity, the last the component, so
//! that a plot path reads `/markers/conditioned.RASI.velocity.x` or
//! `/joint/torque.knee_r.flexion`.
