//! OpenSim TRC marker files.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("trc", data);
    let _ = bodyload::import::import_any(&[p], &Default::default());
});
