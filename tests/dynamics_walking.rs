//! Inverse dynamics of the standard model on the synthetic whole-body walk (exact motion):
//! residuals, variants, gravity moments at standing, and the walk's own consistency.

use bodyload::dynamics::{inverse_dynamics, DynamicsFrame, ExternalWrench, SegmentMotion};
use bodyload::kinematics::joint_angles;
use bodyload::model::{
    build, parse_model, standing_pose, Model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::synth::{
    merged_joints, variant_frame, walking, walking_motion_at, walking_recording, WalkOptions,
};
use nalgebra::Vector3;

fn model(variant: &str) -> Model {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).unwrap();
    let subject = WalkOptions::default().subject;
    build(&data, &subject, &variant.parse::<Variant>().unwrap()).unwrap()
}

fn opts(duration: f64) -> WalkOptions {
    WalkOptions {
        duration,
        rate: 100.0,
        plate_rate: 500.0,
        ..WalkOptions::default()
    }
}

/// On the exact walk, a correct inverse dynamics leaves only round-off at the root: the
/// residual force is below 1e-6 of body weight and the moment below 1e-6 of body weight ×
/// stature, at every frame of two strides (the plates' wrenches are the total rate of change
/// of momentum minus gravity, split between the feet).
#[test]
fn walking_residual_is_round_off() {
    let m = model("whole-body");
    let o = opts(2.3);
    let truth = walking(&m, &o).unwrap();
    let bw = o.subject.mass * 9.80665;
    let mut out = DynamicsFrame::new(&m).unwrap();
    let (mut worst_f, mut worst_m) = (0.0f64, 0.0f64);
    for f in 0..truth.n_frames() {
        let (motion, ext) = truth.frame(f);
        inverse_dynamics(&m, motion, ext, &mut out).unwrap();
        // f64::max would skip a NaN: check finiteness explicitly.
        assert!(out
            .residual
            .force
            .iter()
            .chain(out.residual.moment.iter())
            .all(|x| x.is_finite()));
        assert!(ext.iter().all(|e| e.force.iter().all(|x| x.is_finite())));
        worst_f = worst_f.max(out.residual.force.norm() / bw);
        worst_m = worst_m.max(out.residual.moment.norm() / (bw * o.subject.stature));
    }
    println!("worst residual: force {worst_f:.2e} BW, moment {worst_m:.2e} BW·H");
    assert!(worst_f < 1e-6 && worst_m < 1e-6, "{worst_f:e} {worst_m:e}");
}

/// The analytic ω, α and origin accelerations are the time derivatives of the forward-
/// kinematics poses: central differences with h = 1e-4 s at a few instants (truncation
/// ~h²·|d³/dt³| ≈ 1e-6), tolerance 1e-4 (rad/s, rad/s², m/s²) for every segment.
#[test]
fn walking_derivatives_match_the_poses() {
    let m = model("whole-body");
    let o = opts(2.0);
    let h = 1e-4;
    for &t in &[0.13, 0.71, 1.46] {
        let (a, b, c) = (
            walking_motion_at(&m, &o, t - h).unwrap(),
            walking_motion_at(&m, &o, t).unwrap(),
            walking_motion_at(&m, &o, t + h).unwrap(),
        );
        for i in 0..m.segments.len() {
            let rd = (c[i].rotation - a[i].rotation) / (2.0 * h);
            let w = rd * b[i].rotation.transpose();
            let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            assert!(
                (omega - b[i].omega).norm() < 1e-4,
                "ω of {}",
                m.segments[i].name
            );
            let alpha = (c[i].omega - a[i].omega) / (2.0 * h);
            assert!(
                (alpha - b[i].alpha).norm() < 1e-4,
                "α of {}",
                m.segments[i].name
            );
            let acc = (c[i].origin - 2.0 * b[i].origin + a[i].origin) / (h * h);
            assert!(
                (acc - b[i].origin_acc).norm() < 1e-3,
                "a of {}",
                m.segments[i].name
            );
        }
    }
}

/// The walk looks like walking: forward speed 1.3 m/s, hip flexion spans −15…+30°, knee
/// 0…65°, ankle dorsiflexion −20…+10° (model signs: hip y = −flexion, knee y = flexion,
/// ankle y = −dorsiflexion), to ±0.5° over a stride sampled at 100 Hz; and over whole
/// strides the mean vertical ground reaction equals body weight (the vertical momentum is
/// periodic), to 0.5 %.
#[test]
fn walking_ranges_and_mean_ground_reaction() {
    let m = model("whole-body");
    // One stride per second, two strides sampled at 200 Hz: frames [0, 400) are whole strides.
    let o = WalkOptions {
        rate: 200.0,
        stride_frequency: 1.0,
        ..opts(2.0)
    };
    let truth = walking(&m, &o).unwrap();
    let n = m.segments.len();
    let (hip, knee, ankle) = (
        m.joint_index("hip_r").unwrap(),
        m.joint_index("knee_r").unwrap(),
        m.joint_index("ankle_r").unwrap(),
    );
    let (mut hip_r, mut knee_r, mut ankle_r) = (
        [f64::MAX, f64::MIN],
        [f64::MAX, f64::MIN],
        [f64::MAX, f64::MIN],
    );
    let mut fz = 0.0;
    let frames = truth.n_frames() - 1; // [0, T): two whole strides
    for f in 0..frames {
        let poses: Vec<_> = truth.motion[f * n..(f + 1) * n]
            .iter()
            .map(|s| {
                nalgebra::Isometry3::from_parts(
                    s.origin.into(),
                    nalgebra::UnitQuaternion::from_rotation_matrix(
                        &nalgebra::Rotation3::from_matrix_unchecked(s.rotation),
                    ),
                )
            })
            .collect();
        let a = joint_angles(&m, &poses);
        let upd = |r: &mut [f64; 2], v: f64| {
            r[0] = r[0].min(v.to_degrees());
            r[1] = r[1].max(v.to_degrees());
        };
        upd(&mut hip_r, -a[hip][0]);
        upd(&mut knee_r, a[knee][0]);
        upd(&mut ankle_r, -a[ankle][0]);
        let (_, ext) = truth.frame(f);
        fz += ext[0].force.z + ext[1].force.z;
    }
    let close = |r: [f64; 2], lo: f64, hi: f64| (r[0] - lo).abs() < 0.5 && (r[1] - hi).abs() < 0.5;
    assert!(close(hip_r, -15.0, 30.0), "hip {hip_r:?}");
    assert!(close(knee_r, 0.0, 65.0), "knee {knee_r:?}");
    assert!(close(ankle_r, -20.0, 10.0), "ankle {ankle_r:?}");
    let bw = o.subject.mass * 9.80665;
    assert!(
        (fz / frames as f64 / bw - 1.0).abs() < 5e-3,
        "{}",
        fz / frames as f64 / bw
    );
    let last = truth.frame(frames).0[0].origin.x - truth.frame(0).0[0].origin.x;
    assert!((last / truth.times[frames] - 1.3).abs() < 1e-9);
}

/// The recording carries the same loads: at the pose instants, each plate's sample, turned
/// from the plate frame to the lab, equals the exact external wrench (force and moment about
/// the plate origin), to 1e-9 N / N·m; poses equal the exact segment poses.
#[test]
fn walking_recording_matches_truth() {
    let m = model("whole-body");
    let o = opts(0.5);
    let rec = walking_recording(&m, &o).unwrap();
    let truth = walking(&m, &o).unwrap();
    let poses = rec.poses.as_ref().unwrap();
    assert_eq!(poses.segments.len(), m.segments.len());
    assert_eq!(poses.times, truth.times);
    for f in 0..truth.n_frames() {
        let (motion, ext) = truth.frame(f);
        for (k, track) in rec.plates.iter().enumerate() {
            let i = f * 5; // plate rate 500 Hz = 5 × pose rate
            assert!((track.times[i] - truth.times[f]).abs() < 1e-12);
            let g = &rec.plate_geometry[k];
            assert_eq!(g.origin, ext[k].point);
            assert!((g.rotation * track.force[i] - ext[k].force).norm() < 1e-9);
            assert!((g.rotation * track.moment[i] - ext[k].moment).norm() < 1e-9);
        }
        for (s, mo) in motion.iter().enumerate() {
            let j = f * m.segments.len() + s;
            assert!((poses.origins[j] - mo.origin).norm() < 1e-12);
            let r = poses.rotations[j].to_rotation_matrix().into_inner();
            assert!((r - mo.rotation).norm() < 1e-12);
        }
    }
    assert_eq!(rec.subject, Some(o.subject));
}

/// Variants on a walk that holds their merged joints at the standing posture: the merged
/// segments are then rigid bodies exactly equivalent to the merged standard segments
/// (Eq. 7–9 at standing), so the root residual is round-off (< 1e-6 BW, BW·H) and every
/// kept joint's net torque and reaction force equal the whole-body model's (tolerance
/// 1e-6 N·m and 1e-6 N, round-off being ~1e-10).
#[test]
fn variants_match_the_whole_body_model() {
    let whole = model("whole-body");
    for name in ["gait", "rowing"] {
        let v = model(name);
        let fixed = merged_joints(&v, &whole);
        assert_eq!(fixed.len(), whole.joints.len() - v.joints.len());
        let o = WalkOptions {
            fixed_joints: fixed,
            ..opts(1.2)
        };
        let truth = walking(&whole, &o).unwrap();
        let bw = o.subject.mass * 9.80665;
        let mut out_w = DynamicsFrame::new(&whole).unwrap();
        let mut out_v = DynamicsFrame::new(&v).unwrap();
        let (mut mv, mut ev): (Vec<SegmentMotion>, Vec<ExternalWrench>) = (Vec::new(), Vec::new());
        let mut worst = 0.0f64;
        for f in (0..truth.n_frames()).step_by(3) {
            let (motion, ext) = truth.frame(f);
            inverse_dynamics(&whole, motion, ext, &mut out_w).unwrap();
            variant_frame(&v, &whole, motion, ext, &mut mv, &mut ev).unwrap();
            inverse_dynamics(&v, &mv, &ev, &mut out_v).unwrap();
            assert!(out_v.residual.force.norm() < 1e-6 * bw, "{name} force");
            assert!(
                out_v.residual.moment.norm() < 1e-6 * bw * o.subject.stature,
                "{name} moment"
            );
            for (j, joint) in v.joints.iter().enumerate() {
                let jw = whole.joint_index(&joint.name).unwrap();
                let d = (out_v.joints[j].torque - out_w.joints[jw].torque).norm();
                let df = (out_v.joints[j].force - out_w.joints[jw].force).norm();
                worst = worst.max(d);
                assert!(
                    d < 1e-6 && df < 1e-6,
                    "{name} {} Δτ {d:e} Δf {df:e}",
                    joint.name
                );
                let dp = (out_v.joints[j].passive_lab - out_w.joints[jw].passive_lab).norm();
                assert!(dp < 1e-6, "{name} {} passive", joint.name);
            }
        }
        println!("{name}: worst joint-torque difference {worst:.2e} N·m");
    }
}

/// Standing still in the standard posture with no external load (the body hangs from the
/// root): every joint's net torque balances the gravity moment of all the segments distal to
/// it about the joint centre, `τ = −Σ (c_k − r_j) × m_k g`, computed here by walking the
/// parent links from masses and CoMs; the reaction force carries their weight. Tolerance
/// 1e-9 N·m / N.
#[test]
fn standing_torques_equal_gravity_moments() {
    let m = model("whole-body");
    let poses = standing_pose(&m);
    let motion: Vec<SegmentMotion> = poses
        .iter()
        .map(|p| {
            SegmentMotion::at_rest(
                p.rotation.to_rotation_matrix().into_inner(),
                p.translation.vector,
            )
        })
        .collect();
    let mut out = DynamicsFrame::new(&m).unwrap();
    inverse_dynamics(&m, &motion, &[], &mut out).unwrap();
    let g = m.gravity;
    let below = |root: usize, k: usize| {
        let mut i = k;
        loop {
            if i == root {
                return true;
            }
            match m.segments[i].parent {
                Some(p) => i = p,
                None => return false,
            }
        }
    };
    let mut nonzero = 0;
    for (j, joint) in m.joints.iter().enumerate() {
        let r = motion[joint.child].point(&joint.in_child);
        let mut tau = Vector3::zeros();
        let mut weight = Vector3::zeros();
        for (k, seg) in m.segments.iter().enumerate() {
            if below(joint.child, k) {
                let c = motion[k].point(&seg.com);
                tau -= (c - r).cross(&(seg.mass * g));
                weight -= seg.mass * g;
            }
        }
        assert!((out.joints[j].torque - tau).norm() < 1e-9, "{}", joint.name);
        assert!(
            (out.joints[j].force - weight).norm() < 1e-9,
            "{}",
            joint.name
        );
        nonzero += (tau.norm() > 0.1) as usize;
    }
    assert!(nonzero > 5, "the posture should load several joints");
}

/// `all_angles = false` skips the joint angles only where no passive element needs them:
/// torques, forces, passive and muscular torques are bit-identical, the angles of joints
/// with passive elements too, and the others are NaN (not silently 0).
#[test]
fn skipping_angles_changes_nothing_else() {
    let m = model("whole-body");
    let truth = walking(&m, &opts(0.3)).unwrap();
    let mut full = DynamicsFrame::new(&m).unwrap();
    let mut fast = DynamicsFrame::new(&m).unwrap();
    fast.all_angles = false;
    for f in 0..truth.n_frames() {
        let (motion, ext) = truth.frame(f);
        inverse_dynamics(&m, motion, ext, &mut full).unwrap();
        inverse_dynamics(&m, motion, ext, &mut fast).unwrap();
        for (j, joint) in m.joints.iter().enumerate() {
            let (a, b) = (&full.joints[j], &fast.joints[j]);
            assert_eq!(a.torque, b.torque);
            assert_eq!(a.force, b.force);
            assert_eq!(a.muscular, b.muscular);
            if joint.passive.iter().any(Option::is_some) {
                assert_eq!(a.angles, b.angles);
            } else {
                assert!(
                    b.angles.iter().all(|x| x.is_nan()) && a.angles.iter().all(|x| x.is_finite())
                );
            }
        }
        assert_eq!(full.residual, fast.residual);
    }
}

/// The plates of the synthetic walk share the load the way two feet do, and together they are
/// still exactly the whole-body wrench:
/// * Σ plate forces = Σ m(a − g) (Newton) and Σ plate moments about the lab origin = the rate
///   of change of angular momentum + moments of the segment weights (Euler), to 1e-9 relative;
/// * every plate's vertical force is ≥ 0 and a foot in swing (its plate unloaded below 1 N)
///   carries nothing, while in single support one plate carries everything (to 2 N);
/// * the centre of pressure of each loaded plate (> 5 % BW) lies within 0.12 m of the line
///   through that foot's ankle and MTP joints projected on the ground within 0.21 m, and
///   fore–aft within −0.15 m behind … +0.30 m ahead of the ankle (the foot is ≈0.27 m long).
///   In single support the CoP is the whole-body one, fixed by the prescribed motion, so these
///   bounds test the motion too (measured 0.20 m, −0.13…+0.26 m); the old split put both
///   plates' CoP at the whole-body CoP, −0.26…+0.41 m and 0.30 m lateral.
#[test]
fn walking_plates_carry_each_foot() {
    let m = model("whole-body");
    let o = opts(2.3);
    let truth = walking(&m, &o).unwrap();
    let bw = o.subject.mass * 9.80665;
    let joint = |name: &str| &m.joints[m.joint_index(name).unwrap()];
    let feet = [
        (joint("ankle_r"), joint("mtp_r")),
        (joint("ankle_l"), joint("mtp_l")),
    ];
    let (mut worst_f, mut worst_m) = (0.0f64, 0.0f64);
    let (mut worst_lat, mut worst_fore, mut worst_aft) = (0.0f64, f64::MIN, f64::MAX);
    let (mut double, mut single) = (0usize, 0usize);
    for f in 0..truth.n_frames() {
        let (motion, ext) = truth.frame(f);
        let (need_f, need_m) =
            bodyload::dynamics::required_external_wrench(&m, motion, &Vector3::zeros());
        let mut sum_f = Vector3::zeros();
        let mut sum_m = Vector3::zeros();
        for e in ext {
            sum_f += e.force;
            sum_m += e.moment + e.point.cross(&e.force);
        }
        worst_f = worst_f.max((sum_f - need_f).norm() / bw);
        worst_m = worst_m.max((sum_m - need_m).norm() / (bw * o.subject.stature));
        let loaded: Vec<bool> = ext.iter().map(|e| e.force.z > 1.0).collect();
        for e in ext {
            assert!(e.force.z > -1e-9, "negative vertical load {:?}", e.force);
        }
        match loaded.iter().filter(|l| **l).count() {
            2 => double += 1,
            1 => {
                single += 1;
                let e = ext.iter().find(|e| e.force.z > 1.0).unwrap();
                // The other plate is below 1 N vertically, so below ~2 N in all.
                assert!((e.force - need_f).norm() < 2.0, "frame {f}");
            }
            _ => panic!("frame {f}: no plate loaded"),
        }
        for (k, e) in ext.iter().enumerate() {
            if e.force.z < 0.05 * bw {
                continue;
            }
            // CoP on the plate surface z = 0: horizontal moment about it vanishes.
            let mo = e.moment + e.point.cross(&e.force);
            let cop = Vector3::new(-mo.y / e.force.z, mo.x / e.force.z, 0.0);
            let (a, t) = feet[k];
            let ank = motion[a.child].point(&a.in_child);
            let mtp = motion[t.child].point(&t.in_child);
            let axis = Vector3::new(mtp.x - ank.x, mtp.y - ank.y, 0.0).normalize();
            let rel = cop - Vector3::new(ank.x, ank.y, 0.0);
            let along = rel.dot(&axis);
            let lateral = (rel - along * axis).norm();
            worst_lat = worst_lat.max(lateral);
            worst_fore = worst_fore.max(along);
            worst_aft = worst_aft.min(along);
        }
    }
    println!(
        "sum error {worst_f:.1e} BW / {worst_m:.1e} BW·H; CoP lateral ≤ {worst_lat:.3} m, \
         along {worst_aft:.3}…{worst_fore:.3} m; frames double {double}, single {single}"
    );
    assert!(worst_f < 1e-9 && worst_m < 1e-9, "{worst_f:e} {worst_m:e}");
    assert!(double > 0 && single > 0);
    assert!(worst_lat < 0.21, "lateral CoP offset {worst_lat} m");
    assert!(
        worst_aft > -0.15 && worst_fore < 0.30,
        "CoP along the foot {worst_aft}…{worst_fore} m"
    );
}
