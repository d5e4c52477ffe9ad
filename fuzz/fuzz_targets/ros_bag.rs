//! ROS 1 bags: bodyload's guards around the `rosbag` crate, record iteration and mapping.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch("bag", data);
    let _ = bodyload::io::ros::read_bag(&p, &Default::default());
});
