//! bodyload's own MCAP input path: the tolerant record scanner, channel and metadata decoding
//! into a Recording, then conditioning (which validates times and values) and `inspect`.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("mcap", data);
    if let Ok(rec) = bodyload::io::read_recording(&p, &Default::default()) {
        let _ = bodyload::condition::condition(&rec, &Default::default());
    }
    let _ = bodyload::io::inspect(&p);
});
