//! synth stage.
