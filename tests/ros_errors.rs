//! Damaged and unusual ROS input: clear errors naming file, topic and time — never a panic.

mod ros_support;

use std::collections::BTreeMap;
use std::path::Path;

use bodyload::io::{read_recording, ReadOptions};
use ros_support::*;

fn err(path: &Path, opts: &ReadOptions) -> String {
    match read_recording(path, opts) {
        Ok(_) => panic!("{} read without error", path.display()),
        Err(e) => e.to_string(),
    }
}

/// A bag written by rosbags, then damaged three ways: header index_pos zeroed (a recorder
/// killed before closing: the `rosbag` crate would slice data[start..0] and panic), cut in
/// half (index_pos past the end), and garbage over its chunk section. Each is an error that
/// says what to do; none panics.
#[test]
fn damaged_bags_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let src = synth(dir.path(), "a", &["--duration", "0.2"]);
    let out = dir.path().join("ros");
    make_ros(&src, &out);
    let bytes = std::fs::read(out.join("bag.bag")).unwrap();
    let pos = bytes
        .windows(10)
        .position(|w| w == b"index_pos=")
        .expect("bag header has index_pos");

    let unclosed = dir.path().join("unclosed.bag");
    let mut b = bytes.clone();
    b[pos + 10..pos + 18].fill(0);
    std::fs::write(&unclosed, &b).unwrap();
    let e = err(&unclosed, &ReadOptions::default());
    assert!(e.contains("never closed") && e.contains("reindex"), "{e}");

    let cut = dir.path().join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&cut, &ReadOptions::default());
    assert!(e.contains("truncated"), "{e}");

    let mut errors = Vec::new();
    // Garbage over every other 97-byte stretch of the chunk section, at several offsets.
    for seed in 0..8usize {
        let junk = dir.path().join(format!("junk{seed}.bag"));
        let mut b = bytes.clone();
        let start = 4096 + seed * 131;
        let end = b.len() * 3 / 4;
        for i in (start..end).step_by(197) {
            for x in b.iter_mut().skip(i).take(97) {
                *x = 0xA5 ^ (i as u8);
            }
        }
        std::fs::write(&junk, &b).unwrap();
        // An error or (if the junk hit only payload bytes) a recording: never a panic.
        if let Err(e) = read_recording(&junk, &ReadOptions::default()) {
            errors.push(e.to_string());
        }
    }
    eprintln!("{errors:#?}");
    // Record structure was hit at least once (else this part tested nothing).
    assert!(!errors.is_empty());
    assert!(errors.iter().all(|e| e.contains("junk")), "{errors:?}");
}

const WRENCH_DEF: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n\
    ================================================================================\n\
    MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
    ================================================================================\n\
    MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n\
    ================================================================================\n\
    MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// One CDR WrenchStamped (XCDR1 LE), frame_id "FP1", stamp = `t_ns`.
fn wrench_cdr(t_ns: u64, fz: f64) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    b.extend(((t_ns / 1_000_000_000) as i32).to_le_bytes());
    b.extend(((t_ns % 1_000_000_000) as u32).to_le_bytes());
    b.extend(4u32.to_le_bytes());
    b.extend(b"FP1\0");
    for x in [0.0, 0.0, fz, 0.0, 0.0, 0.0f64] {
        b.extend(x.to_le_bytes());
    }
    b
}

/// An MCAP with one `cdr` channel of `schema_name` / `schema_text` and the given messages.
fn write_cdr_mcap(
    path: &Path,
    schema_encoding: &str,
    topic: &str,
    schema_name: &str,
    schema_text: &str,
    msgs: &[(u64, Vec<u8>)],
) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let sid = w
        .add_schema(schema_name, schema_encoding, schema_text.as_bytes())
        .unwrap();
    let cid = w.add_channel(sid, topic, "cdr", &BTreeMap::new()).unwrap();
    for (k, (t, data)) in msgs.iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: k as u32,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&h, data).unwrap();
    }
    w.finish().unwrap();
}

const T0: u64 = 1_700_000_000_000_000_000;

/// A good ROS 2 MCAP reads (plate id from frame_id "FP1" is not a known plate, so from the
/// topic); a message cut short, a definition lacking a dependency, an empty definition, a
/// role mapped to a topic of the wrong type: each an error naming topic and time.
#[test]
fn bad_ros2_messages_name_topic_and_time() {
    let dir = tempfile::tempdir().unwrap();
    let topic = "/force_plate/left/wrench";
    let good: Vec<(u64, Vec<u8>)> = (0..5)
        .map(|k| {
            (
                T0 + k * 1_000_000,
                wrench_cdr(T0 + k * 1_000_000, 700.0 + k as f64),
            )
        })
        .collect();
    let p = dir.path().join("good.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/msg/WrenchStamped",
        WRENCH_DEF,
        &good,
    );
    let r = read_recording(&p, &ReadOptions::default()).unwrap();
    assert_eq!(r.plates.len(), 1);
    assert_eq!(r.plates[0].plate, "left");
    assert_eq!(r.plates[0].times, [0.0, 0.001, 0.002, 0.003, 0.004]);
    assert_eq!(r.plates[0].force[3].z, 703.0);

    // Message 3 (t = 0.003 s) loses its last 5 bytes.
    let mut cut = good.clone();
    let n = cut[3].1.len() - 5;
    cut[3].1.truncate(n);
    let p = dir.path().join("cut.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/msg/WrenchStamped",
        WRENCH_DEF,
        &cut,
    );
    let e = err(&p, &ReadOptions::default());
    assert!(e.contains(topic) && e.contains("t = 0.003000 s"), "{e}");
    assert!(
        e.contains("wrench.torque.z") && e.contains("truncated"),
        "{e}"
    );

    // The definition text lacks geometry_msgs/Vector3.
    let short = WRENCH_DEF.split("================================================================================\nMSG: geometry_msgs/Vector3").next().unwrap();
    let p = dir.path().join("nodef.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/msg/WrenchStamped",
        short,
        &good,
    );
    let e = err(&p, &ReadOptions::default());
    assert!(
        e.contains(topic) && e.contains("geometry_msgs/Vector3") && e.contains("missing"),
        "{e}"
    );

    // An IDL schema (rosbag2 may store .idl text) is refused by name.
    let p = dir.path().join("idl.mcap");
    write_cdr_mcap(
        &p,
        "ros2idl",
        topic,
        "geometry_msgs/msg/WrenchStamped",
        "module geometry_msgs {};",
        &good,
    );
    let e = err(&p, &ReadOptions::default());
    assert!(
        e.contains(topic) && e.contains("ros2idl") && e.contains("not supported"),
        "{e}"
    );

    let p = dir.path().join("empty.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/msg/WrenchStamped",
        "",
        &good,
    );
    let e = err(&p, &ReadOptions::default());
    assert!(
        e.contains(topic) && e.contains("no message definition"),
        "{e}"
    );

    // Unknown type: ignored by default (no plates), refused when named as a plate topic.
    let p = dir.path().join("other.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        "/odd",
        "my_pkg/msg/Thing",
        "float64 x\n",
        &[(T0, {
            let mut b = vec![0u8, 1, 0, 0];
            b.extend(1.0f64.to_le_bytes());
            b
        })],
    );
    let r = read_recording(&p, &ReadOptions::default()).unwrap();
    assert!(r.plates.is_empty() && r.markers.is_none());
    let opts = ReadOptions {
        plate_topics: vec!["/odd".into()],
        ..Default::default()
    };
    let e = err(&p, &opts);
    assert!(
        e.contains("/odd") && e.contains("my_pkg/Thing") && e.contains("WrenchStamped"),
        "{e}"
    );
    let opts = ReadOptions {
        plate_topics: vec!["/nope".into()],
        ..Default::default()
    };
    let e = err(&p, &opts);
    assert!(
        e.contains("/nope") && e.contains("/odd (my_pkg/Thing)"),
        "{e}"
    );
}

/// Two different wrenches at the same stamp on one topic are an error naming the time;
/// an exact repeat is dropped with a warning; out-of-order stamps are sorted with a warning.
#[test]
fn duplicate_and_out_of_order_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let topic = "/fp/FP9/wrench";
    let t = |k: u64| T0 + k * 1_000_000;
    let msgs = vec![
        (t(0), wrench_cdr(t(0), 1.0)),
        (t(2), wrench_cdr(t(2), 3.0)),
        (t(1), wrench_cdr(t(1), 2.0)),
        (t(2), wrench_cdr(t(2), 3.0)),
    ];
    let p = dir.path().join("order.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/WrenchStamped",
        WRENCH_DEF,
        &msgs,
    );
    let r = read_recording(&p, &ReadOptions::default()).unwrap();
    let fz: Vec<f64> = r.plates[0].force.iter().map(|f| f.z).collect();
    assert_eq!(fz, [1.0, 2.0, 3.0]);
    let text: Vec<&str> = r.warnings.iter().map(|w| w.message.as_str()).collect();
    assert!(
        text.iter().any(|w| w.contains("out of sample-time order")),
        "{text:?}"
    );
    assert!(text.iter().any(|w| w.contains("duplicate")), "{text:?}");

    let mut bad = msgs.clone();
    bad[3].1 = wrench_cdr(t(2), 4.0);
    let p = dir.path().join("dup.mcap");
    write_cdr_mcap(
        &p,
        "ros2msg",
        topic,
        "geometry_msgs/WrenchStamped",
        WRENCH_DEF,
        &bad,
    );
    let e = err(&p, &ReadOptions::default());
    assert!(
        e.contains(topic) && e.contains("t = 0.002000 s") && e.contains("same sample time"),
        "{e}"
    );
}
