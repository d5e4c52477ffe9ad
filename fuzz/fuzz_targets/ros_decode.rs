//! The ROS message-definition parser and the ROS 1 / CDR decoders: the input is a
//! definition text and a payload split at the first NUL byte (root type `fuzz_msgs/Root`).
#![no_main]
use bodyload::io::ros::{decode, msgdef};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some(split) = data.iter().position(|&b| b == 0) else {
        return;
    };
    let Ok(text) = std::str::from_utf8(&data[..split]) else {
        return;
    };
    let Ok(reg) = msgdef::parse("fuzz_msgs/Root", text) else {
        return;
    };
    let payload = &data[split + 1..];
    let _ = decode::decode(&reg, decode::Encoding::Ros1, payload);
    let _ = decode::decode(&reg, decode::Encoding::Cdr, payload);
});
