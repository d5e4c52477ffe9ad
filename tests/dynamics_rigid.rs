//! Inverse dynamics on hand-built models: Euler's equations for one free body, gravity
//! moments of a static chain, the passive/muscular split, and force-plate loads.

use bodyload::dynamics::{
    assign_plates_to_feet, foot_segments, inverse_dynamics, plate_load, DynamicsFrame,
    ExternalWrench, SegmentMotion, DEFAULT_LOAD_THRESHOLD,
};
use bodyload::model::{passive_torque, Joint, Model, PassiveElement, Segment, STANDARD_GRAVITY};
use bodyload::recording::PlateGeometry;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

fn segment(name: &str, parent: Option<usize>, mass: f64, com: Vector3<f64>) -> Segment {
    Segment {
        name: name.into(),
        parent,
        joint: parent.map(|_| 0), // fixed below
        mass,
        com,
        inertia: Matrix3::from_diagonal(&Vector3::new(0.1, 0.12, 0.02)) * mass,
        length: 0.4,
        merged: vec![name.into()],
    }
}

/// A chain or tree: `parents[i]` for i ≥ 1; joint i−1 connects parent → segment i with the
/// joint centre at (0,0,0.4) in the parent and at `in_child[i]` in the child.
fn model(names: &[&str], parents: &[usize], masses: &[f64], coms: &[Vector3<f64>]) -> Model {
    let mut segments = Vec::new();
    let mut joints = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let parent = (i > 0).then(|| parents[i - 1]);
        let mut s = segment(name, parent, masses[i], coms[i]);
        if let Some(p) = parent {
            s.joint = Some(joints.len());
            joints.push(Joint {
                name: format!("joint_{name}"),
                parent: p,
                child: i,
                in_parent: Vector3::new(0.0, 0.0, 0.0),
                in_child: Vector3::new(0.0, 0.0, 0.4),
                rest: UnitQuaternion::identity(),
                free: [true; 3],
                passive: [None; 3],
            });
        }
        segments.push(s);
    }
    Model {
        variant: "test".into(),
        segments,
        joints,
        gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        data_hash: String::new(),
        standing_root: nalgebra::Isometry3::identity(),
        muscles: Vec::new(),
    }
}

fn rot(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(axis.normalize() * angle).into_inner()
}

/// Euler's equations for a free rigid body with principal inertia (I1, I2, I3):
/// `M_k = I_k ω̇_k − (I_{k+1} − I_{k+2}) ω_{k+1} ω_{k+2}` in body components, and Newton's
/// `F = m(a_c − g)`; the body's only load is the residual (plus one known external wrench,
/// which the residual must make up for). Tolerance 1e-12 relative.
#[test]
fn single_free_body_obeys_euler_equations() {
    let mut m = model(&["body"], &[], &[7.5], &[Vector3::new(0.02, -0.01, 0.15)]);
    let i_b = Vector3::new(0.31, 0.22, 0.05);
    m.segments[0].inertia = Matrix3::from_diagonal(&i_b);
    let t = rot(Vector3::new(0.3, -1.0, 0.5), 0.9);
    let w_b = Vector3::new(1.3, -2.1, 4.0);
    let wd_b = Vector3::new(-3.0, 5.5, 0.7);
    let motion = SegmentMotion {
        rotation: t,
        origin: Vector3::new(1.0, 2.0, 0.9),
        omega: t * w_b,
        alpha: t * wd_b, // d(Tω_b)/dt = T ω̇_b since ω × ω = 0
        origin_acc: Vector3::new(0.4, -0.3, 1.2),
    };
    let ext = ExternalWrench {
        segment: 0,
        point: Vector3::new(1.1, 1.8, 0.0),
        force: Vector3::new(10.0, -20.0, 600.0),
        moment: Vector3::new(0.0, 0.0, 3.0),
    };
    let mut out = DynamicsFrame::new(&m).unwrap();
    inverse_dynamics(&m, &[motion], &[ext], &mut out).unwrap();

    let euler = Vector3::new(
        i_b.x * wd_b.x - (i_b.y - i_b.z) * w_b.y * w_b.z,
        i_b.y * wd_b.y - (i_b.z - i_b.x) * w_b.z * w_b.x,
        i_b.z * wd_b.z - (i_b.x - i_b.y) * w_b.x * w_b.y,
    );
    let c = motion.origin + t * m.segments[0].com;
    let expected_moment = t * euler - (ext.point - c).cross(&ext.force) - ext.moment;
    let r = t * m.segments[0].com;
    let a_c =
        motion.origin_acc + motion.alpha.cross(&r) + motion.omega.cross(&motion.omega.cross(&r));
    let expected_force = 7.5 * (a_c - m.gravity) - ext.force;
    assert!((out.residual.com - c).norm() < 1e-12);
    assert!(
        (out.residual.moment - expected_moment).norm() < 1e-12 * expected_moment.norm(),
        "{:?} vs {expected_moment:?}",
        out.residual.moment
    );
    assert!((out.residual.force - expected_force).norm() < 1e-12 * expected_force.norm());
}

/// The CoM acceleration the dynamics uses (a_o + α×r + ω×(ω×r)) is the second time
/// derivative of the CoM along an exact trajectory: T(t) = T0·exp(t[ω_b]×) (ω̇ = 0),
/// o(t) = o0 + v t + ½ a t²; checked against a central difference with h = 1e-3 s
/// (truncation ~h²·|ω|⁴·|r| ≈ 1e-5 m/s²), tolerance 1e-4 m/s².
#[test]
fn com_acceleration_matches_trajectory() {
    let mut m = model(&["body"], &[], &[3.0], &[Vector3::new(0.05, 0.1, -0.2)]);
    m.gravity = Vector3::zeros();
    let t0 = rot(Vector3::new(1.0, 0.2, -0.4), 0.5);
    let w_b = Vector3::new(2.0, -1.0, 3.0);
    let (o0, v, a) = (
        Vector3::new(0.1, 0.2, 1.0),
        Vector3::new(1.0, 0.0, -0.5),
        Vector3::new(0.3, -2.0, 0.8),
    );
    let pose = |t: f64| (t0 * rot(w_b, t * w_b.norm()), o0 + v * t + 0.5 * a * t * t);
    let com = |t: f64| {
        let (r, o) = pose(t);
        o + r * m.segments[0].com
    };
    let (r, o) = pose(0.0);
    let motion = SegmentMotion {
        rotation: r,
        origin: o,
        omega: r * w_b,
        alpha: Vector3::zeros(),
        origin_acc: a,
    };
    let mut out = DynamicsFrame::new(&m).unwrap();
    inverse_dynamics(&m, &[motion], &[], &mut out).unwrap();
    let h = 1e-3;
    let fd = (com(h) - 2.0 * com(0.0) + com(-h)) / (h * h);
    assert!((out.residual.force / 3.0 - fd).norm() < 1e-4);
}

/// A 3-segment chain hanging from its root, at rest in a tilted posture, no external load:
/// each joint's reaction force carries the weight below it, `f = −Σ_below m g`, and its net
/// torque balances the gravity moment of the segments below about the joint centre,
/// `τ = −Σ_below (c_k − r_j) × m_k g`, computed here by hand from masses and CoMs. The
/// residual holds the whole weight, and its moment about the whole-body CoM is 0.
/// Tolerance 1e-12 N·m (round-off).
#[test]
fn static_chain_torques_equal_gravity_moments() {
    let masses = [20.0, 8.0, 3.5];
    let coms = [
        Vector3::new(0.0, 0.0, 0.2),
        Vector3::new(0.01, 0.0, 0.18),
        Vector3::new(0.03, -0.02, 0.1),
    ];
    let m = model(&["top", "mid", "low"], &[0, 1], &masses, &coms);
    let rots = [
        rot(Vector3::new(0.0, 1.0, 0.0), 0.2),
        rot(Vector3::new(1.0, 0.5, 0.0), 0.6),
        rot(Vector3::new(0.2, 1.0, 0.3), -0.9),
    ];
    // Place the children so the joint centres coincide: o_c = r_j − T_c·in_child.
    let mut origins = [
        Vector3::new(0.3, -0.2, 1.4),
        Vector3::zeros(),
        Vector3::zeros(),
    ];
    for i in 1..3 {
        let j = &m.joints[i - 1];
        let rj = origins[j.parent] + rots[j.parent] * j.in_parent;
        origins[i] = rj - rots[i] * j.in_child;
    }
    let motion: Vec<SegmentMotion> = (0..3)
        .map(|i| SegmentMotion::at_rest(rots[i], origins[i]))
        .collect();
    let mut out = DynamicsFrame::new(&m).unwrap();
    inverse_dynamics(&m, &motion, &[], &mut out).unwrap();

    let g = m.gravity;
    let c: Vec<Vector3<f64>> = (0..3).map(|i| origins[i] + rots[i] * coms[i]).collect();
    let r1 = origins[1] + rots[1] * m.joints[0].in_child;
    let r2 = origins[2] + rots[2] * m.joints[1].in_child;
    let tau1 = -((c[1] - r1).cross(&(masses[1] * g)) + (c[2] - r1).cross(&(masses[2] * g)));
    let tau2 = -(c[2] - r2).cross(&(masses[2] * g));
    let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-12;
    assert!(
        close(out.joints[0].torque, tau1),
        "{:?} vs {tau1:?}",
        out.joints[0].torque
    );
    assert!(close(out.joints[1].torque, tau2));
    assert!(close(out.joints[0].force, -(masses[1] + masses[2]) * g));
    assert!(close(out.joints[1].force, -masses[2] * g));
    // Resolved on the parent's axes [y, x, z]; no passive elements, so muscular = net.
    let local = rots[0].transpose() * tau1;
    let axes = out.joints[0].torque_axes;
    assert!((axes[0] - local.y).abs() < 1e-12 && (axes[1] - local.x).abs() < 1e-12);
    assert!((axes[2] - local.z).abs() < 1e-12);
    assert_eq!(out.joints[0].muscular, axes);
    let total: f64 = masses.iter().sum();
    assert!(close(out.residual.force, -total * g));
    assert!(out.residual.moment.norm() < 1e-12);
}

/// The passive/muscular split (Eq. 1): a knee-like joint flexed by θ about the parent's y
/// with rate θ̇: the reported angle and rate are θ and θ̇ (Cardan extraction and E⁻¹ω),
/// the passive flexion torque is Eq. 1 at (θ, θ̇), and muscular = net − passive, per axis and
/// as lab vectors. Tolerance 1e-12 (angles, rates), relative 1e-12 (torques).
#[test]
fn passive_torque_is_split_off() {
    let mut m = model(
        &["thigh", "shank"],
        &[0],
        &[8.0, 3.5],
        &[Vector3::new(0.0, 0.0, 0.2), Vector3::new(0.0, 0.0, 0.25)],
    );
    let knee = PassiveElement {
        k1: 3.1,
        k2: 5.9,
        k3: -1.92,
        k4: 10.5,
        k5: 11.8,
        k6: 0.10,
        c: 1.72,
        sign: -1.0,
        offset: 0.0,
    };
    m.joints[0].passive[0] = Some(knee);
    let (theta, theta_dot) = (-0.7, 2.5);
    let tp = rot(Vector3::new(0.0, 0.0, 1.0), 0.4);
    let tc = tp * rot(Vector3::y(), theta);
    let wp = Vector3::new(0.1, -0.2, 0.3);
    let mut motion = vec![
        SegmentMotion::at_rest(tp, Vector3::new(0.0, 0.0, 0.5)),
        SegmentMotion::at_rest(tc, Vector3::zeros()),
    ];
    motion[1].origin = motion[0].point(&m.joints[0].in_parent) - tc * m.joints[0].in_child;
    motion[0].omega = wp;
    motion[1].omega = wp + tp * Vector3::new(0.0, theta_dot, 0.0);
    let mut out = DynamicsFrame::new(&m).unwrap();
    inverse_dynamics(&m, &motion, &[], &mut out).unwrap();
    let j = out.joints[0];
    assert!((j.angles[0] - theta).abs() < 1e-12 && j.angles[1].abs() < 1e-12);
    assert!((j.rates[0] - theta_dot).abs() < 1e-12 && j.rates[2].abs() < 1e-12);
    // Relative 1e-12: the steep exponential amplifies the angle's round-off.
    let p = passive_torque(&knee, theta, theta_dot);
    let tol = 1e-12 * p.abs();
    assert!((j.passive[0] - p).abs() < tol && j.passive[1] == 0.0);
    assert!((j.muscular[0] - (j.torque_axes[0] - p)).abs() < tol);
    assert!((j.passive_lab - tp * Vector3::new(0.0, p, 0.0)).norm() < tol);
    assert!((j.muscular_lab - (j.torque - j.passive_lab)).norm() < tol);
}

/// Mismatched inputs are errors, not panics.
#[test]
fn bad_inputs_are_errors() {
    let m = model(
        &["a", "b"],
        &[0],
        &[1.0, 1.0],
        &[Vector3::zeros(), Vector3::zeros()],
    );
    let mut out = DynamicsFrame::new(&m).unwrap();
    let rest = SegmentMotion::at_rest(Matrix3::identity(), Vector3::zeros());
    let e = inverse_dynamics(&m, &[rest], &[], &mut out).unwrap_err();
    assert!(e.to_string().contains("2 segments"), "{e}");
    let w = ExternalWrench {
        segment: 5,
        point: Vector3::zeros(),
        force: Vector3::zeros(),
        moment: Vector3::zeros(),
    };
    let e = inverse_dynamics(&m, &[rest, rest], &[w], &mut out).unwrap_err();
    assert!(e.to_string().contains("segment index 5"), "{e}");
    let mut bad = m.clone();
    bad.segments[1].parent = Some(1);
    assert!(DynamicsFrame::new(&bad).is_err());
}

/// A C3D-like plate (plate z pointing down into the plate, origin 4 cm below the surface
/// centre): a known lab ground reaction F through a known CoP p with free moment τ about the
/// normal is turned into the plate-frame force and moment about the origin; `plate_load`
/// recovers F, p and τ (tolerance 1e-9), reports no load below the threshold, and rejects
/// degenerate corners. The moment of (F at p, τ n) about any point equals that of the
/// reported load (consistency of the wrench).
#[test]
fn plate_cop_and_free_moment() {
    let centre = Vector3::new(1.0, 0.5, 0.0);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
    let corners = [
        centre + Vector3::new(0.3, 0.2, 0.0),
        centre + Vector3::new(-0.3, 0.2, 0.0),
        centre + Vector3::new(-0.3, -0.2, 0.0),
        centre + Vector3::new(0.3, -0.2, 0.0),
    ];
    let geom = PlateGeometry {
        plate: "1".into(),
        origin: centre - Vector3::new(0.0, 0.0, 0.04),
        rotation,
        corners,
        segment: None,
    };
    let f = Vector3::new(40.0, -25.0, 700.0);
    let p = centre + Vector3::new(0.12, -0.07, 0.0);
    let tau = 2.5;
    let m_o = (p - geom.origin).cross(&f) + Vector3::new(0.0, 0.0, tau);
    let inv = rotation.inverse();
    let (fp, mp) = (inv * f, inv * m_o);
    let load = plate_load(0, &geom, &fp, &mp, DEFAULT_LOAD_THRESHOLD)
        .unwrap()
        .expect("loaded");
    assert!((load.force - f).norm() < 1e-9);
    assert!((load.cop - p).norm() < 1e-9, "{:?} vs {p:?}", load.cop);
    assert!((load.free_moment - tau).abs() < 1e-9);
    assert!((load.normal - Vector3::z()).norm() < 1e-12);
    let q = Vector3::new(-2.0, 3.0, 1.0);
    let m_q = (load.cop - q).cross(&load.force) + load.free_moment_vector();
    assert!((m_q - ((p - q).cross(&f) + Vector3::new(0.0, 0.0, tau))).norm() < 1e-9);
    // 15 N on the plate: no load, no CoP.
    let small = inv * Vector3::new(0.0, 0.0, 15.0);
    assert!(plate_load(0, &geom, &small, &Vector3::zeros(), 20.0)
        .unwrap()
        .is_none());
    let flat = PlateGeometry {
        corners: [centre; 4],
        ..geom.clone()
    };
    assert!(plate_load(0, &flat, &fp, &mp, 20.0).is_err());
    assert!(plate_load(0, &geom, &fp, &mp, 0.0).is_err());
}

/// Each loaded plate goes to the foot whose long axis (frame origin to proximal joint) is
/// nearest its CoP; the wrench carries the CoP, the force and the free moment.
#[test]
fn plates_go_to_the_nearest_foot() {
    let m = model(
        &["trunk", "foot_r", "foot_l"],
        &[0, 0],
        &[40.0, 1.0, 1.0],
        &[Vector3::zeros(), Vector3::zeros(), Vector3::zeros()],
    );
    assert_eq!(foot_segments(&m), vec![1, 2]);
    let lying = rot(Vector3::y(), std::f64::consts::FRAC_PI_2); // z along lab x
    let motion = vec![
        SegmentMotion::at_rest(Matrix3::identity(), Vector3::new(0.0, 0.0, 1.0)),
        SegmentMotion::at_rest(lying, Vector3::new(0.2, -0.1, 0.05)),
        SegmentMotion::at_rest(lying, Vector3::new(0.2, 0.1, 0.05)),
    ];
    let load = |y: f64| bodyload::dynamics::PlateLoad {
        plate: 0,
        force: Vector3::new(0.0, 0.0, 300.0),
        cop: Vector3::new(0.35, y, 0.0),
        normal: Vector3::z(),
        free_moment: 1.0,
        moment_at_origin: Vector3::zeros(),
    };
    let (mut out, mut dist) = (Vec::new(), Vec::new());
    assign_plates_to_feet(
        &m,
        &motion,
        &foot_segments(&m),
        &[load(0.12), load(-0.09)],
        &mut out,
        &mut dist,
    )
    .unwrap();
    assert_eq!(
        out.iter().map(|w| w.segment).collect::<Vec<_>>(),
        vec![2, 1]
    );
    assert_eq!(out[0].moment, Vector3::new(0.0, 0.0, 1.0));
    assert!((dist[0] - (0.02f64.powi(2) + 0.05f64.powi(2)).sqrt()).abs() < 1e-12);
}
