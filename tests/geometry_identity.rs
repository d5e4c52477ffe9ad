//! The tendon-excursion identity of the lever arms (Eq. 4–6): for every muscle and every
//! degree of freedom of every joint it crosses, r_k = −∂L^MT/∂θ_k, checked against central
//! finite differences of the path length (Eq. 6) at 50 random postures within joint limits.

use bodyload::geometry::MuscleGeometry;
use bodyload::kinematics::{forward_kinematics, rotation_from_angles};
use bodyload::model::{build, parse_model, Model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN};
use bodyload::recording::{Sex, Subject};
use nalgebra::UnitQuaternion;
use rand::{Rng, SeedableRng};

fn model(v: &str) -> Model {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    let s = Subject {
        stature: 1.75,
        mass: 70.0,
        sex: Sex::Male,
    };
    build(&data, &s, &v.parse::<Variant>().expect("variant")).expect("builds")
}

/// Joint limits [flexion, adduction, rotation] in degrees (min, max), in the model's sign
/// conventions (see src/kinematics): e.g. hip flexion is −θ, knee flexion +θ.
pub fn limits(joint: &str) -> [(f64, f64); 3] {
    let base = joint.trim_end_matches("_r").trim_end_matches("_l");
    match base {
        "hip" => [(-110.0, 20.0), (-30.0, 20.0), (-30.0, 30.0)],
        "knee" => [(0.0, 110.0), (-5.0, 5.0), (-10.0, 10.0)],
        "ankle" => [(-20.0, 40.0), (-15.0, 15.0), (-10.0, 10.0)],
        "mtp" => [(-40.0, 20.0), (-5.0, 5.0), (-5.0, 5.0)],
        "shoulder" => [(-90.0, 40.0), (-30.0, 30.0), (-40.0, 40.0)],
        "elbow" => [(-130.0, 0.0), (-5.0, 5.0), (-60.0, 60.0)],
        "wrist" => [(-50.0, 50.0), (-20.0, 20.0), (-5.0, 5.0)],
        _ => [(-20.0, 20.0), (-15.0, 15.0), (-15.0, 15.0)],
    }
}

fn angles_at(model: &Model, rng: &mut impl Rng) -> Vec<[f64; 3]> {
    model
        .joints
        .iter()
        .map(|j| limits(&j.name).map(|(a, b)| rng.random_range(a..=b).to_radians()))
        .collect()
}

fn lengths(model: &Model, geo: &MuscleGeometry, angles: &[[f64; 3]]) -> Vec<f64> {
    let q: Vec<UnitQuaternion<f64>> = angles.iter().map(|a| rotation_from_angles(*a)).collect();
    let poses = forward_kinematics(model, &model.standing_root, &q);
    let mut f = geo.frame();
    geo.compute(&poses, &mut f).expect("geometry");
    f.lengths
}

/// Central differences with h = 1e-5 rad: truncation error ~ h²·|L'''|/6 < 1e-11 m and
/// rounding ~ 1e-16 m / h ≈ 1e-11 m, so a tolerance of 1e-8 m (brief: ~1e-6 m) leaves a
/// margin while any wrong axis or sign (errors of the order of the lever arm, 1e-2 m) fails.
#[test]
fn lever_arms_equal_minus_length_derivative() {
    let model = model("whole-body");
    assert!(!model.muscles.is_empty());
    let geo = MuscleGeometry::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let h = 1e-5;
    let mut checked = 0usize;
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let angles = angles_at(&model, &mut rng);
        let q: Vec<UnitQuaternion<f64>> = angles.iter().map(|a| rotation_from_angles(*a)).collect();
        let poses = forward_kinematics(&model, &model.standing_root, &q);
        let mut frame = geo.frame();
        geo.compute(&poses, &mut frame).expect("geometry");
        // Differentiate every DOF of every joint once, all muscles at a time.
        for j in 0..model.joints.len() {
            for k in 0..3 {
                let mut up = angles.clone();
                up[j][k] += h;
                let mut dn = angles.clone();
                dn[j][k] -= h;
                let (lu, ld) = (lengths(&model, &geo, &up), lengths(&model, &geo, &dn));
                for (m, muscle) in model.muscles.iter().enumerate() {
                    let d = -(lu[m] - ld[m]) / (2.0 * h);
                    match frame.lever(m, j) {
                        Some(l) => {
                            let e = (l.axes[k] - d).abs();
                            worst = worst.max(e);
                            assert!(
                                e < 1e-8,
                                "{} about {} axis {k}: lever {} vs −dL/dθ {d}",
                                muscle.name,
                                model.joints[j].name,
                                l.axes[k]
                            );
                            checked += 1;
                        }
                        // A muscle that does not cross the joint does not change length.
                        None => assert!(
                            d.abs() < 1e-8,
                            "{} changes length with {} it does not cross",
                            muscle.name,
                            model.joints[j].name
                        ),
                    }
                }
            }
        }
    }
    eprintln!("tendon-excursion identity: {checked} lever arms, worst error {worst:.2e} m");
}
