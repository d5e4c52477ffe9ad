//! The readers take paths: each fuzz input goes to one scratch file per process (in /dev/shm
//! where it exists, so the disk is not worn).
use std::path::PathBuf;

pub fn scratch(ext: &str, data: &[u8]) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let p = dir.join(format!("bodyload-fuzz-{}.{ext}", std::process::id()));
    std::fs::write(&p, data).expect("scratch file");
    p
}
