//! Marker gaps: short ones filled close to the truth, long ones left missing and reported.

mod condition_support;

use bodyload::condition::{condition, ConditionOptions, Interpolation};
use condition_support::*;

/// A 100 Hz, 6 s recording of two markers on smooth trajectories; marker 0 misses samples
/// `gaps` (index ranges), marker 1 is complete.
fn recording_with_gaps(
    gaps: &[std::ops::Range<usize>],
) -> (bodyload::recording::Recording, [[Sines; 3]; 2]) {
    let traj = [
        [Sines::human(0.0), Sines::human(1.0), Sines::human(2.0)],
        [Sines::human(3.0), Sines::human(4.0), Sines::human(5.0)],
    ];
    let mut rec = marker_recording(&uniform(0.0, 100.0, 600), &traj);
    let m = rec.markers.as_mut().unwrap();
    for g in gaps {
        for i in g.clone() {
            m.positions[i * 2] = nalgebra::Vector3::repeat(f64::NAN);
        }
    }
    (rec, traj)
}

#[test]
fn short_gap_is_filled_close_to_the_truth() {
    // 9 missing samples (200..209): an unobserved interval L = 0.1 s, the default maximum.
    // The not-a-knot spline through 4 samples each side errs by about (5/384) L⁴ max|x⁗|
    // (the spline bound for its widest interval), ≈ 1.1 mm for this trajectory; that is the
    // tolerance (a straight-line fill would be off by up to L²/8 max|x''| ≈ 11 mm).
    // Filtering is off to isolate the fill. The filled instants are flagged.
    #[allow(clippy::single_range_in_vec_init)]
    let (rec, traj) = recording_with_gaps(&[200..209]);
    let opts = ConditionOptions {
        filter: false,
        ..Default::default()
    };
    let out = condition(&rec, &opts).unwrap();
    assert_eq!(out.gaps.len(), 1);
    let g = &out.gaps[0];
    assert_eq!(g.marker, "M0");
    assert!(g.filled && (g.start - 2.0).abs() < 1e-12 && (g.end - 2.08).abs() < 1e-12);
    let m = out.markers.as_ref().unwrap();
    let l: f64 = 0.1;
    for c in 0..3 {
        let tol = 5.0 / 384.0 * l.powi(4) * traj[0][c].bound(4);
        assert!(tol < 1.2e-3 && tol > 1e-4, "tolerance {tol}");
        let off = [0.0, 0.5, 1.0][c];
        for k in 200..209 {
            let err = (m.position[k * 2][c] - traj[0][c].d(0, out.times[k]) - off).abs();
            assert!(err < tol, "coord {c} sample {k}: {err} > {tol}");
        }
    }
    for k in 0..600 {
        assert_eq!(m.filled[k * 2], (200..209).contains(&k), "flag {k}");
        assert!(!m.filled[k * 2 + 1]);
    }
    assert!(m.position.iter().all(|p| p.iter().all(|c| c.is_finite())));
    // The same gap filled linearly is worse than the cubic tolerance somewhere (the test
    // above can tell a cubic fill from a chord).
    let lin = condition(
        &rec,
        &ConditionOptions {
            interpolation: Interpolation::Linear,
            ..opts.clone()
        },
    )
    .unwrap();
    let lm = lin.markers.unwrap();
    let worst = (200..209)
        .map(|k| (lm.position[k * 2][0] - traj[0][0].d(0, lin.times[k])).abs())
        .fold(0.0, f64::max);
    assert!(
        worst > 5.0 / 384.0 * l.powi(4) * traj[0][0].bound(4),
        "linear {worst}"
    );
}

#[test]
fn long_gap_stays_missing_and_is_reported() {
    // 49 missing samples (300..349): unobserved 0.5 s > 0.1 s. Positions and derivatives
    // there stay NaN, the gap is reported unfilled with a warning; the runs either side are
    // conditioned (finite) and filtered separately. Gaps at the start (0..5) and the end
    // (590..600) are never extrapolated.
    let (rec, _) = recording_with_gaps(&[0..5, 300..349, 590..600]);
    let out = condition(&rec, &ConditionOptions::default()).unwrap();
    assert_eq!(out.gaps.len(), 3);
    assert!(out.gaps.iter().all(|g| !g.filled && g.marker == "M0"));
    assert!((out.gaps[1].start - 3.0).abs() < 1e-12 && (out.gaps[1].end - 3.48).abs() < 1e-12);
    assert!(out
        .warnings
        .iter()
        .any(|w| w.message.contains("marker M0") && w.message.contains("3 gap(s) not filled")));
    let m = out.markers.unwrap();
    for k in 0..600 {
        let missing = k < 5 || (300..349).contains(&k) || k >= 590;
        let p = m.position[k * 2];
        assert_eq!(p.x.is_nan(), missing, "sample {k}");
        assert_eq!(m.velocity[k * 2].x.is_nan(), missing);
        assert_eq!(m.acceleration[k * 2].z.is_nan(), missing);
        assert!(!m.filled[k * 2]);
        assert!(m.position[k * 2 + 1].x.is_finite());
    }
}

#[test]
fn a_run_too_short_to_filter_is_left_unfiltered_with_a_warning() {
    // Marker 0 is seen only for 0.1 s (10 samples) between two long gaps: shorter than the
    // 6 Hz filter's settling length (21 samples at 100 Hz), so it is passed through
    // unfiltered (equal to the input to 1e-12) and a warning names the marker and time.
    let (rec, traj) = recording_with_gaps(&[0..250, 260..600]);
    let out = condition(&rec, &ConditionOptions::default()).unwrap();
    assert!(out.warnings.iter().any(|w| w.message.contains("marker M0")
        && w.message.contains("left unfiltered")
        && w.time_s.is_some_and(|t| (t - 2.5).abs() < 1e-9)));
    let m = out.markers.unwrap();
    for k in 250..260 {
        assert!((m.position[k * 2].x - traj[0][0].d(0, out.times[k])).abs() < 1e-12);
    }
}
