//! Variants (§2.3, Eq. 7–9): merging conserves the whole body's mass properties.

use bodyload::model::{
    build, parse_model, standing_pose, Model, ModelData, Variant, STANDARD_MODEL,
    STANDARD_MODEL_ORIGIN,
};
use bodyload::recording::{Sex, Subject};
use nalgebra::{Matrix3, Vector3};

fn data() -> ModelData {
    parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("standard model parses")
}

/// Whole-body mass, CoM and inertia about the CoM (lab), summed here from the segments.
fn whole(m: &Model) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let poses = standing_pose(m);
    let mass: f64 = m.segments.iter().map(|s| s.mass).sum();
    let com = m
        .segments
        .iter()
        .zip(&poses)
        .map(|(s, p)| p.transform_point(&s.com.into()).coords * s.mass)
        .sum::<Vector3<f64>>()
        / mass;
    let mut inertia = Matrix3::zeros();
    for (s, p) in m.segments.iter().zip(&poses) {
        let r = p.rotation.to_rotation_matrix();
        let d = p.transform_point(&s.com.into()).coords - com;
        inertia += r.matrix() * s.inertia * r.matrix().transpose()
            + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * s.mass;
    }
    (mass, com, inertia)
}

/// Conservation: merging segments at the standing posture (Eq. 7–9) changes neither the
/// total mass, nor the whole-body CoM, nor the whole-body inertia about it — for every preset,
/// their 2-D forms and a user list; 1e-9 relative (to body mass, stature, |I|).
#[test]
fn merging_conserves_whole_body_mass_properties() {
    let d = data();
    for s in [
        Subject {
            stature: 1.75,
            mass: 75.0,
            sex: Sex::Male,
        },
        Subject {
            stature: 1.65,
            mass: 60.0,
            sex: Sex::Female,
        },
    ] {
        let base = build(&d, &s, &Variant::default()).expect("whole body");
        let (m0, c0, i0) = whole(&base);
        for v in [
            "gait",
            "rowing",
            "whole-body-2d",
            "gait-2d",
            "upper_trunk,thigh_r,shank_r,upper_arm_l",
        ] {
            let m = build(&d, &s, &v.parse().expect("variant")).expect("variant builds");
            let (m1, c1, i1) = whole(&m);
            assert!((m1 - m0).abs() <= 1e-9 * m0, "{v}: mass");
            assert!(
                (c1 - c0).norm() <= 1e-9 * s.stature,
                "{v}: CoM {c1} vs {c0}"
            );
            assert!((i1 - i0).norm() <= 1e-9 * i0.norm(), "{v}: inertia");
            // Every standard segment is accounted for exactly once.
            let mut all: Vec<&String> = m.segments.iter().flat_map(|g| &g.merged).collect();
            all.sort();
            all.dedup();
            assert_eq!(all.len(), 19, "{v}");
        }
    }
}

/// Preset shapes (paper §3): gait has 8 segments (HAT = upper trunk + lower trunk + neck +
/// head + arms, feet with toes), rowing 13; kept joints keep their passive elements; the
/// 2-D variant frees only the flexion axis; kept segments stand where they stood.
#[test]
fn presets_have_the_papers_segments() {
    let d = data();
    let s = Subject {
        stature: 1.8,
        mass: 80.0,
        sex: Sex::Male,
    };
    let full = build(&d, &s, &Variant::default()).expect("whole body");
    let full_pose = standing_pose(&full);
    let gait = build(&d, &s, &"gait".parse().expect("v")).expect("gait");
    let names: Vec<&str> = gait.segments.iter().map(|g| g.name.as_str()).collect();
    assert_eq!(
        names,
        ["hat", "pelvis", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l"]
    );
    let hat = &gait.segments[0].merged;
    for n in [
        "upper_trunk",
        "lower_trunk",
        "neck",
        "head",
        "upper_arm_r",
        "forearm_l",
        "hand_r",
    ] {
        assert!(hat.iter().any(|m| m == n), "HAT lacks {n}");
    }
    assert_eq!(gait.segments[4].merged, ["foot_r", "toes_r"]);
    // pelvis now hangs from the HAT through the lumbar joint.
    let lumbar = &gait.joints[gait.joint_index("lumbar").expect("lumbar")];
    assert_eq!((lumbar.parent, lumbar.child), (0, 1));
    let rowing = build(&d, &s, &"rowing".parse().expect("v")).expect("rowing");
    assert_eq!(rowing.segments.len(), 13);
    assert_eq!(rowing.joints.len(), 12);
    for m in [&gait, &rowing] {
        let pose = standing_pose(m);
        for (i, g) in m.segments.iter().enumerate() {
            let k = full.segment_index(&g.merged[0]).expect("kept");
            assert!((pose[i].translation.vector - full_pose[k].translation.vector).norm() < 1e-12);
            assert!(pose[i].rotation.angle_to(&full_pose[k].rotation) < 1e-12);
        }
        for j in &m.joints {
            let fj = &full.joints[full.joint_index(&j.name).expect("joint")];
            assert_eq!(j.passive, fj.passive, "{}", j.name);
            // Joint centre is one point in both frames at standing.
            let a = pose[j.parent].transform_point(&j.in_parent.into());
            let b = pose[j.child].transform_point(&j.in_child.into());
            assert!((a - b).norm() < 1e-12);
        }
    }
    let flat = build(&d, &s, &"gait-2d".parse().expect("v")).expect("gait-2d");
    assert_eq!(flat.variant, "gait-2d");
    assert!(flat.joints.iter().all(|j| j.free == [true, false, false]));
    assert!(gait.joints.iter().all(|j| j.free == [true; 3]));
    assert_ne!(flat.data_hash, gait.data_hash);
}

/// Bad variants are refused with a message naming the problem.
#[test]
fn bad_variants_are_errors() {
    let d = data();
    let s = Subject {
        stature: 1.8,
        mass: 80.0,
        sex: Sex::Male,
    };
    let e = build(&d, &s, &"walking".parse().expect("v"))
        .expect_err("unknown preset")
        .to_string();
    assert!(e.contains("walking") && e.contains("gait"), "{e}");
    let e = build(&d, &s, &"pelvis,thigh_r".parse().expect("v"))
        .expect_err("root removed")
        .to_string();
    assert!(e.contains("upper_trunk"), "{e}");
    let e = build(&d, &s, &"upper_trunk,tail".parse().expect("v"))
        .expect_err("unknown segment")
        .to_string();
    assert!(e.contains("tail"), "{e}");
    let e = build(
        &d,
        &Subject {
            stature: 175.0,
            mass: 80.0,
            sex: Sex::Male,
        },
        &Variant::default(),
    )
    .expect_err("cm")
    .to_string();
    assert!(e.contains("metres"), "{e}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
    /// Conservation for any merge (Eq. 7–9), not only the presets: keep a random subset of the
    /// 19 segments for a random subject; the merged model has the same total mass, whole-body
    /// CoM and inertia about it (1e-9 relative), and every standard segment is in exactly one
    /// merged segment. (Any subset that keeps the root, the upper trunk, is a valid variant.)
    #[test]
    fn any_merge_conserves_mass_properties(
        keep in proptest::collection::vec(proptest::bool::ANY, 19),
        stature in 1.4f64..2.1,
        bmi in 17.0f64..35.0,
        female in proptest::bool::ANY,
    ) {
        let d = data();
        let s = Subject {
            stature,
            mass: bmi * stature * stature,
            sex: if female { Sex::Female } else { Sex::Male },
        };
        let base = build(&d, &s, &Variant::default()).expect("whole body");
        let names: Vec<String> = base
            .segments
            .iter()
            .zip(&keep)
            .filter(|(g, k)| **k || g.name == "upper_trunk")
            .map(|(g, _)| g.name.clone())
            .collect();
        let variant = Variant::Keep { segments: names.clone(), sagittal: false };
        let m = build(&d, &s, &variant).map_err(|e| {
            proptest::test_runner::TestCaseError::fail(format!("{names:?}: {e}"))
        })?;
        let (m0, c0, i0) = whole(&base);
        let (m1, c1, i1) = whole(&m);
        proptest::prop_assert!((m1 - m0).abs() <= 1e-9 * m0);
        proptest::prop_assert!((c1 - c0).norm() <= 1e-9 * stature);
        proptest::prop_assert!((i1 - i0).norm() <= 1e-9 * i0.norm());
        let mut all: Vec<&String> = m.segments.iter().flat_map(|g| &g.merged).collect();
        let n = all.len();
        all.sort();
        all.dedup();
        proptest::prop_assert_eq!(all.len(), 19);
        proptest::prop_assert_eq!(n, 19);
    }
}
