//! Inverse kinematics against the exact synthetic walk (issue 4, item 3).

use bodyload::kinematics::ik::{ik_pose_track_with_set, IkOptions, IkQuality};
use bodyload::kinematics::protocol::{synth_protocol, MarkerSet, SYNTH_58_DROPPED};
use bodyload::kinematics::{
    angles_from_rotation, forward_kinematics, joint_angles, joint_rotations,
};
use bodyload::model::{build, parse_model, Model, STANDARD_MODEL, STANDARD_MODEL_ORIGIN};
use bodyload::recording::PoseTrack;
use bodyload::synth::markers::{truth_poses, walking_marker_track};
use bodyload::synth::{walking, WalkOptions, WalkingTruth};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

fn model() -> Model {
    let d = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    let opts = WalkOptions::default();
    build(&d, &opts.subject, &"whole-body".parse().expect("variant")).expect("builds")
}

fn setup(duration: f64) -> (Model, MarkerSet, WalkingTruth) {
    let m = model();
    let set = synth_protocol().expect("protocol").bind(&m).expect("binds");
    let opts = WalkOptions {
        duration,
        ..WalkOptions::default()
    };
    let truth = walking(&m, &opts).expect("walks");
    (m, set, truth)
}

fn poses_of(track: &PoseTrack, f: usize) -> Vec<Isometry3<f64>> {
    let n = track.segments.len();
    (0..n)
        .map(|s| {
            Isometry3::from_parts(
                Translation3::from(track.origins[f * n + s]),
                track.rotations[f * n + s],
            )
        })
        .collect()
}

/// Per frame, the largest joint-angle difference (rad) between two pose sets.
fn angle_errors(m: &Model, a: &[Isometry3<f64>], b: &[Isometry3<f64>]) -> Vec<f64> {
    let (ja, jb) = (joint_angles(m, a), joint_angles(m, b));
    ja.iter()
        .zip(&jb)
        .flat_map(|(x, y)| (0..3).map(move |i| (x[i] - y[i]).abs()))
        .collect()
}

fn mean_warm_iterations(q: &IkQuality) -> f64 {
    let f = &q.frames[1..];
    f.iter().map(|r| r.iterations as f64).sum::<f64>() / f.len() as f64
}

/// Noise-free markers are reproduced exactly by the true poses, so the least-squares optimum
/// is the truth: joint angles within 0.1° and segment origins within 0.1 mm (issue 4) —
/// observed round-off-level (printed). Warm-started frames take 1–3 iterations (mean
/// printed), every frame converges, the marker RMS is < 1 µm.
#[test]
fn noise_free_walk_recovers_truth() {
    let (m, set, truth) = setup(2.0);
    let track = walking_marker_track(&set, &truth, 0.0, 1).expect("markers");
    let (poses, q) = ik_pose_track_with_set(&m, &set, &track, &IkOptions::default()).expect("ik");
    let (mut worst_deg, mut worst_mm) = (0.0f64, 0.0f64);
    for f in 0..truth.n_frames() {
        let tp = truth_poses(&truth, f);
        let ip = poses_of(&poses, f);
        for e in angle_errors(&m, &tp, &ip) {
            worst_deg = worst_deg.max(e.to_degrees());
        }
        for (a, b) in tp.iter().zip(&ip) {
            worst_mm = worst_mm.max((a.translation.vector - b.translation.vector).norm() * 1e3);
        }
        assert!(q.frames[f].converged, "frame {f}: {:?}", q.frames[f]);
        assert!(q.frames[f].rms < 1e-6, "frame {f}: {:?}", q.frames[f]);
    }
    let mean = mean_warm_iterations(&q);
    let max_warm = q.frames[1..]
        .iter()
        .map(|r| r.iterations)
        .max()
        .unwrap_or(0);
    println!(
        "noise-free: worst angle error {worst_deg:.2e}°, worst origin error {worst_mm:.2e} mm, \
         first frame (cold) {} iterations, warm mean {mean:.2}, max {max_warm}",
        q.frames[0].iterations
    );
    assert!(worst_deg < 0.1, "{worst_deg}°");
    assert!(worst_mm < 0.1, "{worst_mm} mm");
    assert!((1.0..=3.0).contains(&mean), "mean iterations {mean}");
    assert!(max_warm <= 3, "max warm iterations {max_warm}");
    assert!(
        q.flagged.iter().all(|f| !f),
        "no segment flagged with all markers present"
    );
}

/// The marker model linearised at the true poses `tp` of a frame: `jac` = √W·∂p/∂x
/// (3·markers × (6 + 3·joints), row 3k + c = coordinate c of marker k), by central finite
/// differences (h = 1e-6) of the public forward kinematics — independent of the solver's
/// analytic Jacobian — over x = (root translation, root rotation on lab axes: R ← exp(x)·R,
/// per joint the rotation increment in its parent frame: q ← exp(x_j)·q); `markers` the exact
/// marker positions; `angles[j]` the 3×3 Jacobian of joint j's Cardan angles
/// ([`joint_angles`] order) with respect to x_j (same finite difference).
struct Linearised {
    jac: DMatrix<f64>,
    markers: Vec<Vector3<f64>>,
    angles: Vec<Matrix3<f64>>,
}

fn linearise(m: &Model, set: &MarkerSet, tp: &[Isometry3<f64>]) -> Linearised {
    let (nj, nm) = (m.joints.len(), set.len());
    let n = 6 + 3 * nj;
    let q = joint_rotations(m, tp);
    let markers = |x: &[f64]| -> Vec<Vector3<f64>> {
        let root = Isometry3::from_parts(
            Translation3::from(tp[0].translation.vector + Vector3::new(x[0], x[1], x[2])),
            UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * tp[0].rotation,
        );
        let qq: Vec<_> = (0..nj)
            .map(|j| {
                UnitQuaternion::from_scaled_axis(Vector3::new(
                    x[6 + 3 * j],
                    x[7 + 3 * j],
                    x[8 + 3 * j],
                )) * q[j]
            })
            .collect();
        let p = forward_kinematics(m, &root, &qq);
        (0..nm)
            .map(|k| {
                p[set.segment[k]]
                    .transform_point(&set.offset[k].into())
                    .coords
            })
            .collect()
    };
    let h = 1e-6;
    let mut jac = DMatrix::zeros(3 * nm, n);
    for i in 0..n {
        let (mut xp, mut xm) = (vec![0.0; n], vec![0.0; n]);
        xp[i] = h;
        xm[i] = -h;
        let (a, b) = (markers(&xp), markers(&xm));
        for k in 0..nm {
            for c in 0..3 {
                jac[(3 * k + c, i)] = (a[k][c] - b[k][c]) / (2.0 * h) * set.weight[k].sqrt();
            }
        }
    }
    let angles = q
        .iter()
        .map(|qj| {
            let mut a = Matrix3::zeros();
            for c in 0..3 {
                let mut d = Vector3::zeros();
                d[c] = h;
                let p = angles_from_rotation(&(UnitQuaternion::from_scaled_axis(d) * qj));
                let n = angles_from_rotation(&(UnitQuaternion::from_scaled_axis(-d) * qj));
                for r in 0..3 {
                    a[(r, c)] = (p[r] - n[r]) / (2.0 * h);
                }
            }
            a
        })
        .collect();
    Linearised {
        jac,
        markers: markers(&vec![0.0; n]),
        angles,
    }
}

/// Per joint-angle component (index 3·joint + axis), the variance σ²·(A·H⁻¹·Aᵀ)ᵢᵢ of the
/// linearised estimate for the information matrix inverse `hinv`.
fn angle_variances(lin: &Linearised, hinv: &DMatrix<f64>, sigma: f64) -> Vec<f64> {
    let mut v = Vec::with_capacity(3 * lin.angles.len());
    for (j, a) in lin.angles.iter().enumerate() {
        let c = 6 + 3 * j;
        let block: Matrix3<f64> = hinv.fixed_view::<3, 3>(c, c).into_owned();
        let cov = a * block * a.transpose() * (sigma * sigma);
        v.extend((0..3).map(|i| cov[(i, i)]));
    }
    v
}

const AXES: [&str; 3] = ["flexion (y)", "adduction (x)", "rotation (z)"];

/// 2 mm Gaussian marker noise (σ per coordinate), 4 s of walking (401 frames): what a
/// per-frame fit can do. The Cramér–Rao bound of each joint angle, σ²·(A·(JᵀWJ)⁻¹·Aᵀ)ᵢᵢ per
/// frame (J the finite-difference marker Jacobian at the truth, A the Cardan-angle Jacobian,
/// both independent of the solver), averaged over the frames, is the smallest mean squared
/// error any unbiased per-frame estimator from these markers can have. Checks: every angle's
/// RMS error over the frames is within 0.85–1.15 of its bound (the sampling spread of an RMS
/// of 401 independent frames is ±3.5 %: 4σ) and all angles pooled within 0.95–1.05 — so the
/// IK reaches the information limit, and does not beat it (which would mean a bias towards
/// the truth, i.e. a leak). Observed: pooled 1.003, per angle 0.95–1.08. Issue 4 asks for
/// "within 2°": the angles above 2° RMS are listed with their bounds, and each must be one
/// whose bound is above 2°/1.15, i.e. no per-frame fit can meet it (observed: the axial
/// rotations of wrists, elbows and toes, RMS 2.00–2.20°, bounds 2.03–2.17°); through
/// `process` (IK, then the 6 Hz zero-lag filter) the figure is 1.0° (tests/ik_process.rs). Also: the marker RMS
/// of a least-squares fit lies between half the raw noise magnitude and √3·σ = 3.5 mm, and
/// the warm-started frames take 1–3 iterations on average (printed).
#[test]
fn noisy_walk_per_frame_error_is_the_cramer_rao_bound() {
    let (m, set, truth) = setup(4.0);
    let sigma = 0.002;
    let track = walking_marker_track(&set, &truth, sigma, 7).expect("markers");
    let (poses, q) = ik_pose_track_with_set(&m, &set, &track, &IkOptions::default()).expect("ik");
    let nj = m.joints.len();
    let nf = truth.n_frames();
    let (mut ss, mut sb) = (vec![0.0; 3 * nj], vec![0.0; 3 * nj]);
    for f in 0..nf {
        let tp = truth_poses(&truth, f);
        for (s, x) in ss
            .iter_mut()
            .zip(angle_errors(&m, &tp, &poses_of(&poses, f)))
        {
            *s += x * x;
        }
        let lin = linearise(&m, &set, &tp);
        let hinv = (lin.jac.transpose() * &lin.jac)
            .try_inverse()
            .expect("observable");
        for (b, v) in sb.iter_mut().zip(angle_variances(&lin, &hinv, sigma)) {
            *b += v;
        }
    }
    let name = |i: usize| format!("{} {}", m.joints[i / 3].name, AXES[i % 3]);
    let rms = |s: f64| (s / nf as f64).sqrt().to_degrees();
    let ratios: Vec<f64> = ss.iter().zip(&sb).map(|(s, b)| (s / b).sqrt()).collect();
    let pooled = (ss.iter().sum::<f64>() / sb.iter().sum::<f64>()).sqrt();
    let (lo, hi) =
        ratios
            .iter()
            .enumerate()
            .fold(((0, f64::INFINITY), (0, 0.0f64)), |(lo, hi), (i, &r)| {
                (
                    if r < lo.1 { (i, r) } else { lo },
                    if r > hi.1 { (i, r) } else { hi },
                )
            });
    let mean_rms = q.frames.iter().map(|r| r.rms).sum::<f64>() / nf as f64;
    let warm = mean_warm_iterations(&q);
    println!(
        "2 mm noise, {nf} frames: RMS error / Cramér–Rao bound pooled {pooled:.3}, lowest \
         {:.3} ({}), highest {:.3} ({}); mean marker RMS {:.2} mm; warm mean iterations {warm:.2}",
        lo.1,
        name(lo.0),
        hi.1,
        name(hi.0),
        mean_rms * 1e3
    );
    let mut over: Vec<usize> = (0..3 * nj).filter(|&i| rms(ss[i]) > 2.0).collect();
    over.sort_by(|&a, &b| ss[b].total_cmp(&ss[a]));
    for &i in &over {
        println!(
            "above 2°: {} RMS {:.2}°, bound {:.2}°",
            name(i),
            rms(ss[i]),
            rms(sb[i])
        );
        assert!(rms(sb[i]) > 2.0 / 1.15, "{} bound {}°", name(i), rms(sb[i]));
    }
    assert!(
        ratios.iter().all(|r| (0.85..=1.15).contains(r)),
        "{:?}",
        (lo, hi)
    );
    assert!((0.95..=1.05).contains(&pooled), "{pooled}");
    assert!(mean_rms < 0.0035 && mean_rms > 0.0017, "{mean_rms}");
    assert!((1.0..=3.0).contains(&warm), "{warm}");
}

/// The largest joint-angle change (degrees, and the marker) over the frames of a 0.5 s gap
/// (0.4–0.9 s) when each marker in turn is dropped, with marker noise `noise` (m, σ per
/// coordinate; the same noise with and without the gap). Also checks that a segment is
/// flagged exactly while fewer than 3 of its markers remain.
fn worst_gap_change(noise: f64) -> (f64, String) {
    let (m, set, truth) = setup(1.2);
    let track = walking_marker_track(&set, &truth, noise, 11).expect("markers");
    let opts = IkOptions::default();
    let (base, _) = ik_pose_track_with_set(&m, &set, &track, &opts).expect("ik");
    let (g0, g1) = (40, 90); // 0.4 … 0.9 s at 100 Hz: 0.5 s
    let mut worst = (0.0f64, String::new());
    for k in 0..set.len() {
        let mut t = track.clone();
        let nm = t.n_markers();
        for f in g0..=g1 {
            t.positions[f * nm + k] = nalgebra::Vector3::repeat(f64::NAN);
        }
        let (gap, q) = ik_pose_track_with_set(&m, &set, &t, &opts).expect("ik");
        let ns = m.segments.len();
        let on_segment = set.segment.iter().filter(|&&s| s == set.segment[k]).count();
        assert_eq!(
            q.flagged[g0 * ns + set.segment[k]],
            on_segment - 1 < 3,
            "marker {}: flagged iff fewer than 3 markers remain on its segment",
            set.names[k]
        );
        for f in g0..=g1 {
            for e in angle_errors(&m, &poses_of(&base, f), &poses_of(&gap, f)) {
                if e.to_degrees() > worst.0 {
                    worst = (e.to_degrees(), set.names[k].clone());
                }
            }
        }
    }
    worst
}

/// A 0.5 s gap in any one marker, noise-free (issue 4's "dropping any one marker for 0.5 s
/// changes the joint angles by less than 1° there"): every segment keeps ≥ 2 markers plus its
/// joint centre, so it stays determined and the fit is the same pose; observed: round-off.
/// A segment left under-determined by a gap would drift by degrees here.
#[test]
fn one_marker_gap_noise_free_changes_angles_less_than_one_degree() {
    let worst = worst_gap_change(0.0);
    println!(
        "gap, noise-free: worst joint-angle change {:.3e}° (marker {})",
        worst.0, worst.1
    );
    assert!(worst.0 < 1.0, "{worst:?}");
}

/// A 0.5 s gap in any one marker with 2 mm noise (the same noise with and without the gap):
/// the change is the dropped marker's share of the noise. In the linearised least squares
/// the full-data estimate is efficient, so the change δ̂₋ₖ − δ̂ is uncorrelated with δ̂ and
/// its covariance is σ²·(H₋ₖ⁻¹ − H⁻¹), H = JᵀWJ at the truth, H₋ₖ without marker k's rows
/// (plus the solver's prior μ·I on a segment the gap leaves flagged, μ = 1e-9 here, see
/// below); mapped to the Cardan angles with A (see [`linearise`], independent of the
/// solver). Checks, over every marker, gap
/// frame (51) and joint angle whose predicted standard deviation s is ≥ 0.1° (below that the
/// solver's own stopping error, ~0.01°, is not negligible): the change divided by s has RMS
/// within 0.85–1.15, and every change, of any angle, is ≤ 6·s + 0.05° (the largest of some
/// 10⁵ normal deviates is ≈ 4.5 s). So the "< 1°" holds wherever s < 0.16° — the
/// noise-free test above checks it literally — and the angles that move by more are those
/// the dropped marker largely pins down. Observed: normalised RMS 1.016 over 26 890
/// samples; the worst change 6.0° (mtp_r rotation when RT5 goes, predicted sd 2.24°); the
/// worst change − 6·s 0.012°.
#[test]
fn one_marker_gap_noisy_change_is_the_dropped_markers_noise_share() {
    let (m, set, truth) = setup(1.2);
    let sigma = 0.002;
    let track = walking_marker_track(&set, &truth, sigma, 11).expect("markers");
    // The per-frame least-squares fit: solved to 10 µm of marker motion (not to 5 % of the
    // residual, the default, whose stopping error of up to ~0.2° on a short segment would
    // blur the small predicted changes), and the prior on a flagged segment made negligible
    // (1e-9; a gap leaves every segment ≥ 2 markers and its joint centre, so it stays
    // determined): the default prior (1e-4) pulls a flagged segment towards the previous
    // frame's noisy solution, a temporal coupling this per-frame model does not contain
    // (observed with it: 0.16° at neck_lower flexion when LNCK goes, predicted 0.00°).
    let opts = IkOptions {
        noise_fraction: 0.0,
        prior_weight: 1e-9,
        ..IkOptions::default()
    };
    let (base, _) = ik_pose_track_with_set(&m, &set, &track, &opts).expect("ik");
    let (g0, g1) = (40, 90); // 0.4 … 0.9 s at 100 Hz: 0.5 s
    let (nm, nj, ns) = (set.len(), m.joints.len(), m.segments.len());
    let n = 6 + 3 * nj;
    // Per gap frame: the linearisation, H and H⁻¹ at the truth.
    let frames: Vec<(Linearised, DMatrix<f64>, DMatrix<f64>)> = (g0..=g1)
        .map(|f| {
            let lin = linearise(&m, &set, &truth_poses(&truth, f));
            let h = lin.jac.transpose() * &lin.jac;
            let hinv = h.clone().try_inverse().expect("observable");
            (lin, h, hinv)
        })
        .collect();
    let (mut zz, mut nz) = (0.0, 0usize);
    let mut worst_excess = (f64::NEG_INFINITY, String::new());
    let mut worst_change = (0.0f64, 0.0f64, String::new());
    let mut pinned = 0;
    for k in 0..nm {
        let mut t = track.clone();
        for f in g0..=g1 {
            t.positions[f * nm + k] = Vector3::repeat(f64::NAN);
        }
        let (gap, q) = ik_pose_track_with_set(&m, &set, &t, &opts).expect("ik");
        let mut seg_pinned = vec![false; 3 * nj];
        for (i, f) in (g0..=g1).enumerate() {
            let (lin, h, hinv) = &frames[i];
            let rows = lin.jac.rows(3 * k, 3);
            let mut hk = h - rows.transpose() * rows;
            for s in 0..ns {
                if !q.flagged[f * ns + s] {
                    continue;
                }
                let c = match m.segments[s].joint {
                    Some(j) => 6 + 3 * j..9 + 3 * j,
                    None => 0..6,
                };
                for c in c {
                    hk[(c, c)] += opts.prior_weight;
                }
            }
            debug_assert_eq!(hk.nrows(), n);
            let hkinv = hk.try_inverse().expect("observable without the marker");
            let v = angle_variances(lin, &(hkinv - hinv), sigma);
            let (ja, jb) = (
                joint_angles(&m, &poses_of(&base, f)),
                joint_angles(&m, &poses_of(&gap, f)),
            );
            for i in 0..3 * nj {
                let d = (jb[i / 3][i % 3] - ja[i / 3][i % 3]).abs();
                let sd = v[i].max(0.0).sqrt();
                let label = format!(
                    "marker {}, {} {}, frame {f}, change {:.3}°, sd {:.3}°",
                    set.names[k],
                    m.joints[i / 3].name,
                    AXES[i % 3],
                    d.to_degrees(),
                    sd.to_degrees()
                );
                if sd >= 0.1f64.to_radians() {
                    zz += (d / sd).powi(2);
                    nz += 1;
                }
                if sd > (1.0f64 / 6.0).to_radians() {
                    seg_pinned[i] = true;
                }
                let excess = d.to_degrees() - 6.0 * sd.to_degrees() - 0.05;
                if excess > worst_excess.0 {
                    worst_excess = (excess, label.clone());
                }
                if d > worst_change.0 {
                    worst_change = (d, sd, label);
                }
            }
        }
        pinned += seg_pinned.iter().filter(|&&p| p).count();
    }
    let z_rms = (zz / nz as f64).sqrt();
    println!(
        "gap, 2 mm noise: change / predicted sd RMS {z_rms:.3} over {nz} (marker, frame, angle) \
         with sd ≥ 0.1°; worst change {:.2}° (predicted sd {:.2}°, {}); worst change − 6·sd \
         {:.3}° ({}); {pinned} (marker, angle) pairs have sd > 1/6° somewhere in the gap",
        worst_change.0.to_degrees(),
        worst_change.1.to_degrees(),
        worst_change.2,
        worst_excess.0 + 0.05,
        worst_excess.1
    );
    assert!(nz > 100, "{nz} samples");
    assert!((0.85..=1.15).contains(&z_rms), "{z_rms}");
    assert!(worst_excess.0 <= 0.0, "{worst_excess:?}");
}

/// Linearised least squares (the Cramér–Rao bound of per-frame marker fitting): at the
/// truth, a marker displacement n moves the least-squares optimum by δ̂ = (JᵀWJ)⁻¹JᵀW·n,
/// with J the marker Jacobian over the root (translation, rotation) and each joint's
/// rotation increment in its parent frame (`q ← exp(δ)·q`, so δ_y is exactly the Cardan
/// flexion increment); its covariance is σ²(JᵀWJ)⁻¹ for i.i.d. noise σ. J here is an
/// independent central finite difference (h = 1e-6) of the public forward kinematics
/// ([`linearise`]). Checks, with 2 mm noise: the IK's joint-rotation errors
/// log(q_ik·q_true⁻¹) equal δ̂ (RMS of the difference over every joint component ≤ 10 % of
/// the RMS of δ̂: the solver reaches the optimum — its stopping rule included — and what is
/// left is second order in the noise), so the IK is at the information limit of the marker
/// set. Prints the bound σ·√diag((JᵀWJ)⁻¹) of the worst rotation components (the axial
/// rotations of hand, toes and forearm exceed 2°;
/// `noisy_walk_per_frame_error_is_the_cramer_rao_bound` checks the joint angles against it).
#[test]
fn noisy_ik_is_the_linearised_least_squares_optimum() {
    let (m, set, truth) = setup(1.0);
    let sigma = 0.002;
    let noisy = walking_marker_track(&set, &truth, sigma, 7).expect("markers");
    let (poses, _) = ik_pose_track_with_set(&m, &set, &noisy, &IkOptions::default()).expect("ik");
    let (nj, nm) = (m.joints.len(), set.len());
    let (mut ss_diff, mut ss_lin) = (0.0, 0.0);
    let mut bound = vec![0.0f64; 3 * nj];
    for f in (0..truth.n_frames()).step_by(5) {
        let tp = truth_poses(&truth, f);
        let q = joint_rotations(&m, &tp);
        let lin = linearise(&m, &set, &tp);
        let jac = &lin.jac;
        let mut noise = DVector::zeros(3 * nm);
        for k in 0..nm {
            for c in 0..3 {
                noise[3 * k + c] =
                    (noisy.positions[f * nm + k][c] - lin.markers[k][c]) * set.weight[k].sqrt();
            }
        }
        let hinv = (jac.transpose() * jac).try_inverse().expect("observable");
        let delta = &hinv * (jac.transpose() * noise);
        let qi = joint_rotations(&m, &poses_of(&poses, f));
        for j in 0..nj {
            let e = (qi[j] * q[j].inverse()).scaled_axis();
            for c in 0..3 {
                let i = 6 + 3 * j + c;
                ss_diff += (e[c] - delta[i]).powi(2);
                ss_lin += delta[i].powi(2);
                bound[3 * j + c] = bound[3 * j + c].max(sigma * hinv[(i, i)].sqrt());
            }
        }
    }
    let ratio = (ss_diff / ss_lin).sqrt();
    let mut worst: Vec<(f64, String)> = bound
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let axis = ["adduction (x)", "flexion (y)", "rotation (z)"][i % 3];
            (b.to_degrees(), format!("{} {axis}", m.joints[i / 3].name))
        })
        .collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("IK error vs linearised optimum: RMS difference {ratio:.3} of RMS δ̂");
    for (b, name) in &worst[..8] {
        println!("Cramér–Rao bound σ·√diag(H⁻¹): {b:.2}° {name}");
    }
    assert!(ratio < 0.1, "{ratio}");
}

/// The synth protocol without its 10 hand markers and the 20 redundant leg, pelvis, arm and
/// foot markers: 58 markers, the 40–60 (the same subset as benches/ik.rs).
fn subset_58(full: &MarkerSet) -> MarkerSet {
    full.without_sided(&SYNTH_58_DROPPED)
}

/// Gauss–Newton iterations per warm frame (after the first) for the three starts — the
/// constant-velocity prediction where it fits a segment better (`predict`), the previous
/// frame (default), cold — on 2 s of walking with 88 and
/// 58 markers, noise-free and with 2 mm noise (printed; the bench times the same). Checks the
/// issue's "a warm-started solve should need 1–3 iterations" for both warm starts (mean, and
/// the cold start needs more), and that every mode reaches the same fit: the mean marker RMS
/// of each mode within 1 % (+0.1 µm) of the predicted start's (one least-squares optimum per
/// frame; the stopping rule leaves ≲ 5 % of the residual). Observed: exact markers, 88:
/// predicted 2.00, previous frame 2.29, cold 5.45; 2 mm noise, 88: 2.06, 2.00, 5.13; 58:
/// 2.20, 2.00, 5.80 (so `predict` is off by default).
#[test]
fn warm_start_iterations_per_mode() {
    let (m, full, truth) = setup(2.0);
    let small = subset_58(&full);
    assert_eq!(small.len(), 58);
    for (set, noise) in [(&full, 0.0), (&full, 0.002), (&small, 0.002)] {
        let track = walking_marker_track(set, &truth, noise, 7).expect("markers");
        let mut line = format!("{} markers, noise {} mm:", set.len(), noise * 1e3);
        let mut reference = None;
        for (label, warm, predict) in [
            ("predicted", true, true),
            ("previous frame", true, false),
            ("cold", false, false),
        ] {
            let opts = IkOptions {
                warm_start: warm,
                predict,
                ..IkOptions::default()
            };
            let (_, q) = ik_pose_track_with_set(&m, set, &track, &opts).expect("ik");
            let it = mean_warm_iterations(&q);
            let rms = q.frames.iter().map(|r| r.rms).sum::<f64>() / q.frames.len() as f64;
            let share = q.frames.iter().filter(|r| r.predicted).count();
            line += &format!(
                " {label} {it:.2} (marker RMS {:.4} mm{})",
                rms * 1e3,
                if predict {
                    format!(", {share} frames used the prediction")
                } else {
                    String::new()
                }
            );
            if warm {
                assert!((1.0..=3.0).contains(&it), "{label}: {it}");
            } else {
                assert!(it > 3.0, "cold: {it}");
            }
            let r0 = *reference.get_or_insert(rms);
            assert!(
                (rms - r0).abs() <= 0.01 * r0 + 1e-7,
                "{label}: {rms} vs {r0}"
            );
        }
        println!("{line}");
    }
}
