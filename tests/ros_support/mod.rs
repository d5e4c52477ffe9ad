//! Shared by the ROS tests: synthetic bodyload recordings and their ROS rewrites made by
//! `tests/ros/make_ros_recordings.py` (independent writers: rosbags, mcap-ros2-support,
//! mcap-ros1-support).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub const INSTALL_HINT: &str =
    "pip install mcap rosbags mcap-ros2-support mcap-ros1-support (CI installs them in .ci/run)";

pub fn bodyload(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bodyload"))
        .args(args)
        .output()
        .expect("run bodyload")
}

/// `bodyload synth` into `dir/name.mcap` with extra arguments.
pub fn synth(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(format!("{name}.mcap"));
    let mut args = vec!["synth", "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = bodyload(&args);
    assert!(
        o.status.success(),
        "synth: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// Run the Python writer on `input`, into `out_dir`; fails loudly (with the install hint)
/// when Python or its packages are missing — CI installs them, so a skip would hide a gap.
pub fn make_ros(input: &Path, out_dir: &Path) {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/ros/make_ros_recordings.py"
    );
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let o = Command::new(&python)
        .arg(script)
        .arg(input)
        .arg(out_dir)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {python} ({e}); install Python 3 and: {INSTALL_HINT}")
        });
    assert!(
        o.status.success(),
        "tests/ros/make_ros_recordings.py failed (exit {:?}): {}\nif a package is missing: {INSTALL_HINT}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The ROS files the script writes.
pub const ROS_FILES: [&str; 5] = [
    "bag.bag",
    "rosbag2/rosbag2.mcap",
    "ros2_markers.mcap",
    "ros2_mocap.mcap",
    "ros1_vicon.mcap",
];
