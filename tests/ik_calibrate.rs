//! Static calibration (issue 4, item 4).

use bodyload::kinematics::calibrate::calibrate;
use bodyload::kinematics::ik::IkOptions;
use bodyload::kinematics::protocol::synth_protocol;
use bodyload::model::{
    build, parse_model, standing_pose, Model, STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::recording::{MarkerTrack, Sex, Subject};

fn model(stature: f64) -> Model {
    let d = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    let s = Subject {
        stature,
        mass: 75.0,
        sex: Sex::Male,
    };
    build(&d, &s, &"whole-body".parse().expect("v")).expect("builds")
}

/// A subject of 1.86 m stands still for 0.5 s (noise-free markers of the protocol on *its*
/// model); calibrating the 1.75 m model recovers every segment length within 1 mm (issue 4):
/// distances between markers on one rigid segment scale exactly with its length. The
/// per-marker residual after placement is < 0.1 mm.
#[test]
fn static_trial_recovers_segment_lengths() {
    let truth = model(1.86);
    let base = model(1.75);
    let protocol = synth_protocol().expect("protocol");
    let set = protocol.bind(&truth).expect("binds");
    let poses = standing_pose(&truth);
    let frames = 51;
    let mut positions = Vec::new();
    for _ in 0..frames {
        for (s, off) in set.segment.iter().zip(&set.offset) {
            positions.push(poses[*s].transform_point(&(*off).into()).coords);
        }
    }
    let track = MarkerTrack {
        topic: "/markers".into(),
        names: set.names.clone(),
        times: (0..frames).map(|i| i as f64 / 100.0).collect(),
        positions,
    };
    let cal =
        calibrate(&base, &protocol, &track, 0.0..0.5, &IkOptions::default()).expect("calibrates");
    let mut worst = 0.0f64;
    for (a, b) in cal.model.segments.iter().zip(&truth.segments) {
        worst = worst.max((a.length - b.length).abs());
    }
    let res = cal.residual.iter().fold(0.0f64, |m, &r| m.max(r));
    println!(
        "calibration: worst length error {:.3e} mm, worst marker residual {:.3e} mm",
        worst * 1e3,
        res * 1e3
    );
    assert!(worst < 1e-3, "{worst} m");
    assert!(res < 1e-4, "{res} m");
}
