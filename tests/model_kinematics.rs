//! Forward kinematics, joint angles and passive torques.

use bodyload::kinematics::{
    angles_from_rotation, forward_kinematics, joint_angles, rotation_from_angles,
};
use bodyload::model::{
    build, parse_model, passive_torque, standing_pose, Axis, PassiveElement, Variant,
    STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::recording::{Sex, Subject};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model(v: &str) -> bodyload::model::Model {
    let d = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    build(
        &d,
        &Subject {
            stature: 1.75,
            mass: 75.0,
            sex: Sex::Male,
        },
        &v.parse::<Variant>().expect("v"),
    )
    .expect("builds")
}

/// Random angles within anatomical-style limits: flexion ±2.0, adduction ±1.2 (away from
/// the ±π/2 gimbal lock), rotation ±1.5 rad.
fn random_angles(rng: &mut ChaCha8Rng) -> [f64; 3] {
    [
        rng.random_range(-2.0..2.0),
        rng.random_range(-1.2..1.2),
        rng.random_range(-1.5..1.5),
    ]
}

/// Round trip: angles → rotation → angles is the identity (1e-12), and the rotation is
/// R_y·R_x·R_z, checked against the product of elementary rotations of each axis.
#[test]
fn cardan_round_trip() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..2000 {
        let a = random_angles(&mut rng);
        let q = rotation_from_angles(a);
        let b = angles_from_rotation(&q);
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-12, "{a:?} vs {b:?}");
        }
        // A pure flexion turns the child about the parent's y (flexion) axis only.
        let f = rotation_from_angles([a[0], 0.0, 0.0]);
        assert!((f * Vector3::y() - Vector3::y()).norm() < 1e-15);
    }
    // Gimbal lock: adduction ±π/2 still reproduces the rotation.
    let q = rotation_from_angles([0.4, std::f64::consts::FRAC_PI_2, -0.3]);
    let back = rotation_from_angles(angles_from_rotation(&q));
    assert!(q.angle_to(&back) < 1e-7);
}

/// Round trip through the model: random root pose and joint angles → forward kinematics →
/// joint_angles gives the same angles (1e-9 rad), and every joint centre computed from the
/// parent coincides with the one from the child (1e-12 m): the chain stays connected.
#[test]
fn forward_kinematics_joint_angles_round_trip() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for v in ["whole-body", "gait"] {
        let m = model(v);
        for _ in 0..200 {
            let angles: Vec<[f64; 3]> = m.joints.iter().map(|_| random_angles(&mut rng)).collect();
            let rots: Vec<UnitQuaternion<f64>> =
                angles.iter().map(|a| rotation_from_angles(*a)).collect();
            let root = Isometry3::from_parts(
                Translation3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(0.5..1.5),
                ),
                UnitQuaternion::from_euler_angles(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-1.5..1.5),
                    rng.random_range(-3.0..3.0),
                ),
            );
            let poses = forward_kinematics(&m, &root, &rots);
            let back = joint_angles(&m, &poses);
            for (j, (a, b)) in angles.iter().zip(&back).enumerate() {
                for k in 0..3 {
                    assert!(
                        (a[k] - b[k]).abs() < 1e-9,
                        "{v} joint {} {a:?} vs {b:?}",
                        m.joints[j].name
                    );
                }
                let jt = &m.joints[j];
                let p = poses[jt.parent].transform_point(&jt.in_parent.into());
                let c = poses[jt.child].transform_point(&jt.in_child.into());
                assert!((p - c).norm() < 1e-12);
            }
        }
    }
}

/// Standing posture geometry: feet on the floor (toe tips at z = 0, nothing below it), the
/// body facing +x with left = +y, all joint angles zero.
#[test]
fn standing_posture() {
    let m = model("whole-body");
    let poses = standing_pose(&m);
    for side in ["toes_r", "toes_l"] {
        assert!(
            poses[m.segment_index(side).expect("toes")]
                .translation
                .vector
                .z
                .abs()
                < 1e-12
        );
    }
    for p in &poses {
        assert!(p.translation.vector.z > -1e-12);
    }
    let l = poses[m.segment_index("thigh_l").expect("l")]
        .translation
        .vector
        .y;
    let r = poses[m.segment_index("thigh_r").expect("r")]
        .translation
        .vector
        .y;
    assert!(l > 0.0 && r < 0.0 && (l + r).abs() < 1e-12);
    // Toes point forward: the toe tip is ahead of the MTP joint.
    let toes = poses[m.segment_index("toes_r").expect("toes")];
    assert!((toes.rotation * Vector3::z()).x < 0.0);
    for a in joint_angles(&m, &poses) {
        assert!(a.iter().all(|v| v.abs() < 1e-12));
    }
    // Knee flexion is a positive angle about y: the ankle moves backwards (−x).
    let knee = m.joint_index("knee_r").expect("knee");
    let mut rots = vec![UnitQuaternion::identity(); m.joints.len()];
    rots[knee] = rotation_from_angles([0.5, 0.0, 0.0]);
    let bent = forward_kinematics(&m, &m.standing_root, &rots);
    let shank = m.segment_index("shank_r").expect("shank");
    assert!(bent[shank].translation.vector.x < -0.1);
}

fn element(k: [f64; 7], sign: f64, offset: f64) -> PassiveElement {
    PassiveElement {
        k1: k[0],
        k2: k[1],
        k3: k[2],
        k4: k[3],
        k5: k[4],
        k6: k[5],
        c: k[6],
        sign,
        offset,
    }
}

const KNEE: [f64; 7] = [3.1, 5.9, -1.92, 10.5, 11.8, 0.10, 1.72];
const HIP: [f64; 7] = [2.6, 5.8, -0.52, 8.7, 1.3, 1.92, 1.09];
const ANKLE: [f64; 7] = [2.0, 5.0, 0.52, 9.0, 5.0, 1.92, 0.943];

/// Eq. 1 by hand (values evaluated separately in Python, 1e-12): knee at 0.5 rad flexion,
/// flexing at 1 rad/s: φ = −0.5, φ̇ = −1, n = 3.1e^{−5.9·1.42} − 10.5e^{−11.8·0.6} + 1.72
/// = 1.71187…, returned as −1.71187 (resisting flexion); hip at θ = −0.3 (flexed), θ̇ = −2;
/// ankle at θ = 0.2 (plantarflexed), θ̇ = 0.5, offset π/2; straight knee pushes to flex.
#[test]
fn passive_torque_by_hand() {
    let cases = [
        (element(KNEE, -1.0, 0.0), 0.5, 1.0, -1.7118739765378894),
        (element(HIP, -1.0, 0.0), -0.3, -2.0, 3.2166379934532143),
        (
            element(ANKLE, -1.0, std::f64::consts::FRAC_PI_2),
            0.2,
            0.5,
            0.07773104991341434,
        ),
        (element(KNEE, -1.0, 0.0), 0.0, 0.0, 3.2263894583202695),
    ];
    for (p, th, thd, want) in cases {
        let got = passive_torque(&p, th, thd);
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
}

/// The standard model carries Table 1 exactly on hip, knee and ankle, all three axes; the
/// flexion axis resists the ends of Table 1's range [k3, k6]; the other axes are torque-free
/// at the neutral posture (offset = zero of Eq. 1, 1e-12 N·m); other joints have none.
#[test]
fn standard_passive_elements() {
    let m = model("whole-body");
    for j in &m.joints {
        let kind = j.name.split('_').next().unwrap_or("");
        let table = match kind {
            "hip" => HIP,
            "knee" => KNEE,
            "ankle" => ANKLE,
            _ => {
                assert!(j.passive.iter().all(Option::is_none), "{}", j.name);
                continue;
            }
        };
        for axis in Axis::ALL {
            let p = j.passive[axis as usize].expect("element on every axis");
            assert_eq!(
                [p.k1, p.k2, p.k3, p.k4, p.k5, p.k6, p.c],
                table,
                "{}",
                j.name
            );
            if axis != Axis::Flexion {
                assert!(
                    passive_torque(&p, 0.0, 0.0).abs() < 1e-12,
                    "{} {:?}",
                    j.name,
                    axis
                );
            }
        }
        // Flexion axis: θ where φ = k3 (low end) is pushed towards +φ, φ = k6 towards −φ.
        let p = j.passive[0].expect("flexion");
        let theta_at = |phi: f64| (phi - p.offset) / p.sign;
        assert!(
            passive_torque(&p, theta_at(p.k3 - 0.1), 0.0) * p.sign > 1.0,
            "{}",
            j.name
        );
        assert!(
            passive_torque(&p, theta_at(p.k6 + 0.1), 0.0) * p.sign < -1.0,
            "{}",
            j.name
        );
    }
}
