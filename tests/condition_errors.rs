//! Invalid input to condition(): one clear error naming the topic (and time), never a panic.

mod condition_support;

use bodyload::condition::{condition, ConditionOptions};
use bodyload::recording::Recording;
use bodyload::Error;
use condition_support::*;
use nalgebra::Vector3;

fn markers(n: usize) -> Recording {
    marker_recording(
        &uniform(0.0, 100.0, n),
        &[[Sines::human(0.0), Sines::human(1.0), Sines::human(2.0)]],
    )
}

fn err(rec: &Recording, opts: &ConditionOptions) -> (Error, String) {
    let e = condition(rec, opts).expect_err("must be rejected");
    let s = e.to_string();
    (e, s)
}

#[test]
fn too_few_samples_names_the_topic() {
    // A channel with one sample cannot be conditioned.
    let (e, s) = err(&markers(1), &ConditionOptions::default());
    assert!(matches!(e, Error::EmptyRecording { .. }), "{e:?}");
    assert!(s.contains("/markers") && s.contains("1 sample"), "{s}");
    // No channel at all.
    let (_, s) = err(&Recording::default(), &ConditionOptions::default());
    assert!(s.contains("no marker, force-plate or pose channel"), "{s}");
}

#[test]
fn bad_times_name_topic_and_time() {
    // Non-finite and non-increasing times → BadTimestamps with topic and time.
    let mut rec = markers(50);
    rec.markers.as_mut().unwrap().times[20] = f64::NAN;
    let (e, s) = err(&rec, &ConditionOptions::default());
    assert!(matches!(e, Error::BadTimestamps { .. }), "{e:?}");
    assert!(
        s.contains("/markers") && s.contains("t = 0.190000") && s.contains("non-finite"),
        "{s}"
    );
    let mut rec = markers(50);
    rec.markers.as_mut().unwrap().times[30] = 0.2;
    let (_, s) = err(&rec, &ConditionOptions::default());
    assert!(
        s.contains("/markers") && s.contains("t = 0.200000") && s.contains("sample 30"),
        "{s}"
    );
}

#[test]
fn bad_values_name_topic_field_and_time() {
    // A NaN plate force, an infinite marker coordinate, a NaN pose origin.
    let mut rec = markers(50);
    let t = uniform(0.0, 1000.0, 500);
    rec.plates.push(plate(
        "/plate1",
        &t,
        |s| Vector3::new(0.0, 0.0, 700.0 + s),
        |_| Vector3::zeros(),
    ));
    rec.plates[0].force[123].y = f64::NAN;
    let (e, s) = err(&rec, &ConditionOptions::default());
    assert!(matches!(e, Error::BadValue { .. }), "{e:?}");
    assert!(
        s.contains("/plate1") && s.contains("force.y") && s.contains("t = 0.123000"),
        "{s}"
    );

    let mut rec = markers(50);
    rec.markers.as_mut().unwrap().positions[7].z = f64::INFINITY;
    let (_, s) = err(&rec, &ConditionOptions::default());
    assert!(
        s.contains("/markers") && s.contains("M0.z") && s.contains("t = 0.070000"),
        "{s}"
    );

    let mut rec = markers(50);
    let mut poses = pose_track(
        &uniform(0.0, 100.0, 50),
        |_| Default::default(),
        |_| Vector3::zeros(),
    );
    poses.origins[10].x = f64::NAN;
    rec.poses = Some(poses);
    let (_, s) = err(&rec, &ConditionOptions::default());
    assert!(
        s.contains("/poses") && s.contains("pelvis.origin.x") && s.contains("t = 0.100000"),
        "{s}"
    );

    let mut rec = markers(50);
    rec.markers.as_mut().unwrap().positions.pop();
    let (_, s) = err(&rec, &ConditionOptions::default());
    assert!(s.contains("/markers") && s.contains("positions"), "{s}");
}

#[test]
fn non_overlapping_channels_and_bad_options_are_rejected() {
    // Plates recorded after the markers ended: no common span.
    let mut rec = markers(50);
    rec.plates.push(plate(
        "/plate1",
        &uniform(10.0, 1000.0, 100),
        |_| Vector3::zeros(),
        |_| Vector3::zeros(),
    ));
    let (_, s) = err(&rec, &ConditionOptions::default());
    assert!(
        s.contains("overlap") && s.contains("/plate1") && s.contains("/markers"),
        "{s}"
    );
    // Options.
    let rec = markers(50);
    for (opts, needle) in [
        (
            ConditionOptions {
                rate: Some(0.0),
                ..Default::default()
            },
            "analysis rate",
        ),
        (
            ConditionOptions {
                marker_cutoff: -1.0,
                ..Default::default()
            },
            "marker cutoff",
        ),
        (
            ConditionOptions {
                plate_cutoff: Some(f64::NAN),
                ..Default::default()
            },
            "plate cutoff",
        ),
        (
            ConditionOptions {
                max_gap: -0.1,
                ..Default::default()
            },
            "maximum gap",
        ),
        (
            ConditionOptions {
                marker_cutoff: 60.0,
                ..Default::default()
            },
            "Nyquist",
        ),
        (
            ConditionOptions {
                rate: Some(1e12),
                ..Default::default()
            },
            "choose a lower rate",
        ),
    ] {
        let (e, s) = err(&rec, &opts);
        assert!(matches!(e, Error::BadOption(_)), "{e:?}");
        assert!(s.contains(needle), "{s}");
    }
    // A cutoff above a quarter of the analysis rate is accepted with a warning.
    let out = condition(
        &rec,
        &ConditionOptions {
            marker_cutoff: 30.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        out.warnings
            .iter()
            .any(|w| w.message.contains("half the Nyquist")),
        "{:?}",
        out.warnings
    );
}
