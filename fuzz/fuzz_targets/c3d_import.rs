//! C3D import: c3dio's parsing, then bodyload's parameter reading and force-plate conversion.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("c3d", data);
    let _ = bodyload::import::import_any(&[p], &Default::default());
});
