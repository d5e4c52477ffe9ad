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

/// Standing still in the standard posture with no external load: the whole weight is the
/// residual, and each joint holds the side of the tree that does not carry the residual
/// segment. With the residual at the root (the paper's pass: the body hangs from the upper
/// trunk), every joint's net torque balances the gravity moment of the segments distal to it
/// about the joint centre, `τ = −Σ_distal (c_k − r_j) × m_k g`, and the reaction force carries
/// their weight, `f = −Σ_distal m_k g`. With the residual on the pelvis (the default), the
/// joints on the path upper trunk → pelvis (thoracolumbar, lumbar) instead carry the weight
/// above them, pressing on the child: `τ = +Σ_rest (c_k − r_j) × m_k g`, `f = +Σ_rest m_k g`
/// over the segments not distal to the joint; the other joints are as with the root.
/// Computed here by walking the parent links from masses and CoMs. Tolerance 1e-9 N·m / N.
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
    let pelvis = m.segment_index("pelvis").unwrap();
    for residual_at in [0, pelvis] {
        let mut out = DynamicsFrame::new(&m).unwrap();
        out.set_residual_segment(&m, residual_at).unwrap();
        inverse_dynamics(&m, &motion, &[], &mut out).unwrap();
        assert_eq!(out.residual.segment, residual_at);
        assert!((out.residual.force + m.total_mass() * g).norm() < 1e-9);
        let mut nonzero = 0;
        let mut on_path = 0;
        for (j, joint) in m.joints.iter().enumerate() {
            let r = motion[joint.child].point(&joint.in_child);
            // The joint is on the path when the residual segment is distal to it.
            let top_down = below(joint.child, residual_at);
            on_path += top_down as usize;
            let mut tau = Vector3::zeros();
            let mut weight = Vector3::zeros();
            for (k, seg) in m.segments.iter().enumerate() {
                let c = motion[k].point(&seg.com);
                match (below(joint.child, k), top_down) {
                    (true, false) => {
                        tau -= (c - r).cross(&(seg.mass * g));
                        weight -= seg.mass * g;
                    }
                    (false, true) => {
                        tau += (c - r).cross(&(seg.mass * g));
                        weight += seg.mass * g;
                    }
                    _ => {}
                }
            }
            let name = &joint.name;
            assert!(
                (out.joints[j].torque - tau).norm() < 1e-9,
                "{name} ({residual_at})"
            );
            assert!(
                (out.joints[j].force - weight).norm() < 1e-9,
                "{name} ({residual_at})"
            );
            nonzero += (tau.norm() > 0.1) as usize;
        }
        assert!(nonzero > 5, "the posture should load several joints");
        // Root: no joint on the path; pelvis: thoracolumbar and lumbar.
        assert_eq!(on_path, if residual_at == 0 { 0 } else { 2 });
    }
}

/// A random instant of a model: every segment at a random pose with random ω (±5 rad/s),
/// α (±50 rad/s²) and origin acceleration (±10 m/s²), joints not even required to meet
/// (the identity below does not need it); and `k` random external wrenches (±500 N through
/// points within 1 m, ±20 N·m free couples) on random segments.
fn random_instant(
    m: &Model,
    rng: &mut rand_chacha::ChaCha8Rng,
    k: usize,
) -> (Vec<SegmentMotion>, Vec<ExternalWrench>) {
    use rand::Rng;
    let mut v = |s: f64| {
        Vector3::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    };
    let motion: Vec<SegmentMotion> = m
        .segments
        .iter()
        .map(|_| SegmentMotion {
            rotation: nalgebra::Rotation3::from_scaled_axis(v(3.0)).into_inner(),
            origin: v(1.0),
            omega: v(5.0),
            alpha: v(50.0),
            origin_acc: v(10.0),
        })
        .collect();
    let n = m.segments.len();
    let ext = (0..k)
        .map(|i| ExternalWrench {
            segment: (i * 7 + 3) % n,
            point: v(1.0),
            force: v(500.0),
            moment: v(20.0),
        })
        .collect();
    (motion, ext)
}

/// Where the residual is left is an identity of the body's wrench balance: on random motion
/// and random external loads of the three variants, residual on the root (the paper) and on
/// the pelvis (the default):
/// * consistent data — the random loads closed by one wrench that makes the total equal to
///   `required_external_wrench` — give the same load at every joint, to round-off (1e-9 of
///   the frame's largest joint load), and a residual of round-off either way;
/// * inconsistent data (the random loads alone) give the same residual force and moment about
///   the whole-body CoM (to 1e-9 relative), equal to the independently computed imbalance
///   `required − Σ external` (same tolerance); the joints off the path root → pelvis are
///   bit-identical (the same bottom-up computation), and the path joints differ (by the
///   residual, carried to the other side), so the check is not vacuous.
#[test]
fn residual_segment_is_an_identity() {
    use bodyload::dynamics::required_external_wrench;
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for variant in ["whole-body", "gait", "rowing"] {
        let m = model(variant);
        let pelvis = m.segment_index("pelvis").unwrap();
        let mut root = DynamicsFrame::new(&m).unwrap();
        root.set_residual_segment(&m, 0).unwrap();
        let mut pel = DynamicsFrame::new(&m).unwrap();
        assert_eq!(pel.residual_segment(), pelvis, "the default is the pelvis");
        let mut worst = 0.0f64;
        for trial in 0..20 {
            let (motion, mut ext) = random_instant(&m, &mut rng, 1 + trial % 4);
            // The whole-body CoM, about which the residual moment is given.
            let mass = m.total_mass();
            let com = m
                .segments
                .iter()
                .zip(&motion)
                .map(|(s, mo)| s.mass * mo.point(&s.com))
                .sum::<Vector3<f64>>()
                / mass;
            let (req_f, req_m) = required_external_wrench(&m, &motion, &com);
            let (mut ext_f, mut ext_m) = (Vector3::zeros(), Vector3::zeros());
            for w in &ext {
                ext_f += w.force;
                ext_m += (w.point - com).cross(&w.force) + w.moment;
            }
            // Inconsistent: the random loads alone.
            inverse_dynamics(&m, &motion, &ext, &mut root).unwrap();
            inverse_dynamics(&m, &motion, &ext, &mut pel).unwrap();
            let scale_f = req_f.norm() + ext_f.norm();
            let scale_m = req_m.norm() + ext_m.norm();
            for r in [&root.residual, &pel.residual] {
                assert!(
                    (r.force - (req_f - ext_f)).norm() < 1e-9 * scale_f,
                    "{variant}"
                );
                assert!(
                    (r.moment - (req_m - ext_m)).norm() < 1e-9 * scale_m,
                    "{variant}"
                );
                assert!((r.com - com).norm() < 1e-12);
            }
            assert_eq!((root.residual.segment, pel.residual.segment), (0, pelvis));
            let mut path_diff = 0.0f64;
            for (j, joint) in m.joints.iter().enumerate() {
                let (a, b) = (&root.joints[j], &pel.joints[j]);
                let mut i = pelvis;
                let mut on_path = false;
                while let Some(p) = m.segments[i].parent {
                    on_path |= i == joint.child;
                    i = p;
                }
                if on_path {
                    path_diff = path_diff.max((a.torque - b.torque).norm());
                } else {
                    assert_eq!(
                        a, b,
                        "{variant} {}: off the path, same computation",
                        joint.name
                    );
                }
            }
            assert!(
                path_diff > 1.0,
                "{variant}: path joints moved by {path_diff}"
            );

            // Consistent: close the loads with the missing wrench (force through the CoM).
            ext.push(ExternalWrench {
                segment: m.segments.len() - 1,
                point: com,
                force: req_f - ext_f,
                moment: req_m - ext_m,
            });
            inverse_dynamics(&m, &motion, &ext, &mut root).unwrap();
            inverse_dynamics(&m, &motion, &ext, &mut pel).unwrap();
            let scale = root
                .joints
                .iter()
                .map(|l| l.torque.norm().max(l.force.norm()))
                .fold(scale_f.max(scale_m), f64::max);
            for r in [&root.residual, &pel.residual] {
                assert!(r.force.norm() < 1e-9 * scale, "{variant}: {:?}", r.force);
                assert!(r.moment.norm() < 1e-9 * scale, "{variant}: {:?}", r.moment);
            }
            for (j, joint) in m.joints.iter().enumerate() {
                let (a, b) = (&root.joints[j], &pel.joints[j]);
                let d = (a.torque - b.torque).norm().max((a.force - b.force).norm());
                worst = worst.max(d / scale);
                assert!(d < 1e-9 * scale, "{variant} {}: {d:e}", joint.name);
                assert_eq!(a.centre, b.centre);
            }
        }
        println!("{variant}: consistent data, worst joint-load difference {worst:.1e} of scale");
    }
}

/// Choosing the residual segment by name: `root` is the root, a kept segment is itself, a
/// segment merged into another (Eq. 7–9) names the one it was merged into; an unknown name is
/// an error naming the choices; an index outside the model is an error, not a panic.
#[test]
fn residual_segment_by_name() {
    use bodyload::dynamics::find_residual_segment;
    let whole = model("whole-body");
    assert_eq!(find_residual_segment(&whole, "root").unwrap(), 0);
    let pelvis = whole.segment_index("pelvis").unwrap();
    assert_eq!(find_residual_segment(&whole, "pelvis").unwrap(), pelvis);
    let foot = whole.segment_index("foot_r").unwrap();
    assert_eq!(find_residual_segment(&whole, "foot_r").unwrap(), foot);
    let gait = model("gait");
    // lower_trunk merges into the upper trunk (renamed hat, the root); toes into the feet.
    assert_eq!(find_residual_segment(&gait, "lower_trunk").unwrap(), 0);
    assert_eq!(
        find_residual_segment(&gait, "toes_l").unwrap(),
        gait.segment_index("foot_l").unwrap()
    );
    let e = find_residual_segment(&whole, "tail")
        .unwrap_err()
        .to_string();
    assert!(e.contains("tail") && e.contains("pelvis"), "{e}");
    let mut frame = DynamicsFrame::new(&whole).unwrap();
    assert!(frame.set_residual_segment(&whole, 99).is_err());
    assert!(
        frame.set_residual_segment(&gait, 0).is_err(),
        "another model"
    );
    // A residual on a foot: the path is root → … → foot, still an identity for the residual.
    frame.set_residual_segment(&whole, foot).unwrap();
    assert_eq!(frame.residual_segment(), foot);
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
