//! C3D import: c3dio's parsing, then bodyload's parameter reading and force-plate conversion.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    // libfuzzer-sys's panic hook aborts even inside `catch_unwind`; the importer catches
    // c3dio's panics on purpose (a last resort), so only a panic that escapes it — which the
    // macro still turns into an abort — is a crash.
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| std::panic::set_hook(Box::new(|_| {})));
    let p = common::scratch("c3d", data);
    let _ = bodyload::import::import_any(&[p], &Default::default());
});
