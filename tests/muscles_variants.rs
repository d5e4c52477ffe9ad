//! Muscles across model variants (§2.3): removed segments remove their muscles; kept muscles
//! keep their lengths and lever arms when the merged joints are at the standing posture; the
//! 2-D variant projects the paths onto the sagittal plane; the inspection table lists them.

use std::collections::HashMap;

use bodyload::geometry::MuscleGeometry;
use bodyload::kinematics::{forward_kinematics, rotation_from_angles};
use bodyload::model::{
    build, parse_model, standing_pose, Model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::recording::{Sex, Subject};
use nalgebra::UnitQuaternion;
use rand::{Rng, SeedableRng};

fn model(v: &str) -> Model {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    let s = Subject {
        stature: 1.68,
        mass: 61.0,
        sex: Sex::Female,
    };
    build(&data, &s, &v.parse::<Variant>().expect("variant")).expect("builds")
}

/// Random angles (±25° per axis) for the joints a variant keeps, at rest for the merged ones;
/// returns the whole-body and variant rotations (variant joints matched by name).
fn postures(
    wb: &Model,
    v: &Model,
    rng: &mut impl Rng,
) -> (Vec<UnitQuaternion<f64>>, Vec<UnitQuaternion<f64>>) {
    let kept: HashMap<&str, usize> = v
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();
    let mut qw = vec![UnitQuaternion::identity(); wb.joints.len()];
    let mut qv = vec![UnitQuaternion::identity(); v.joints.len()];
    for (i, j) in wb.joints.iter().enumerate() {
        if let Some(&k) = kept.get(j.name.as_str()) {
            let a = [0; 3].map(|_| rng.random_range(-25.0f64..25.0).to_radians());
            qw[i] = rotation_from_angles(a);
            qv[k] = qw[i];
        }
    }
    (qw, qv)
}

/// Every muscle of a variant is a whole-body muscle none of whose end points lies on a
/// removed segment, and, with the merged joints at the standing posture, its length (Eq. 6)
/// and its lever arms about the kept joints equal the whole-body ones (the same points in
/// the lab; tolerance 1e-12 m, rounding only). Checked for gait and rowing at 20 postures.
#[test]
fn kept_muscles_keep_lengths_and_lever_arms() {
    let wb = model("whole-body");
    let gw = MuscleGeometry::new(&wb);
    let mut fw = gw.frame();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for name in ["gait", "rowing"] {
        let v = model(name);
        let gv = MuscleGeometry::new(&v);
        let mut fv = gv.frame();
        let kept: Vec<&str> = v
            .segments
            .iter()
            .flat_map(|s| s.merged.first())
            .map(String::as_str)
            .collect();
        for m in &wb.muscles {
            let ends = [
                m.standard_segments[0].as_str(),
                m.standard_segments.last().unwrap().as_str(),
            ];
            let on_kept = ends.iter().all(|e| kept.contains(e));
            let present = v.muscles.iter().any(|x| x.name == m.name);
            assert_eq!(on_kept, present, "{name}: {} (ends {:?})", m.name, ends);
        }
        for _ in 0..20 {
            let (qw, qv) = postures(&wb, &v, &mut rng);
            gw.compute(&forward_kinematics(&wb, &wb.standing_root, &qw), &mut fw)
                .unwrap();
            gv.compute(&forward_kinematics(&v, &v.standing_root, &qv), &mut fv)
                .unwrap();
            for (i, m) in v.muscles.iter().enumerate() {
                let w = wb.muscles.iter().position(|x| x.name == m.name).unwrap();
                assert!(
                    (fw.lengths[w] - fv.lengths[i]).abs() < 1e-12,
                    "{name} {}",
                    m.name
                );
                for l in fv.levers_of(i) {
                    let jn = &v.joints[l.joint].name;
                    let lw = fw
                        .lever(w, wb.joint_index(jn).unwrap())
                        .expect("crosses in whole-body");
                    for k in 0..3 {
                        assert!(
                            (lw.axes[k] - l.axes[k]).abs() < 1e-12,
                            "{name} {} {jn}",
                            m.name
                        );
                    }
                }
            }
        }
    }
}

/// The 2-D variant: every path point lies in the sagittal plane of the joint centres its
/// muscle crosses (lab y equal to theirs at standing, 1e-12 m), so the muscle's moment about
/// every joint it crosses is along the flexion axis y only (a planar force in the x–z plane
/// has no moment about x or z relative to a centre in that plane).
#[test]
fn sagittal_variant_projects_paths() {
    let v = model("whole-body-2d");
    let poses = standing_pose(&v);
    let g = MuscleGeometry::new(&v);
    let mut f = g.frame();
    g.compute(&poses, &mut f).unwrap();
    assert_eq!(v.muscles.len(), 156);
    for (i, m) in v.muscles.iter().enumerate() {
        let y = m.joints.iter().map(|&j| f.centres[j].y).sum::<f64>() / m.joints.len() as f64;
        for p in &m.points {
            let lab = poses[p.segment].transform_point(&p.local.into());
            assert!((lab.y - y).abs() < 1e-12, "{}", m.name);
        }
        for l in f.levers_of(i) {
            assert!(
                l.moment.x.abs() < 1e-12 && l.moment.z.abs() < 1e-12,
                "{}: {:?}",
                m.name,
                l.moment
            );
        }
    }
}

/// The inspection table has one line per muscle plus title and header, and names each
/// muscle's joints and source.
#[test]
fn show_muscles_lists_every_muscle() {
    let v = model("gait");
    let t = v.show_muscles();
    assert_eq!(t.lines().count(), v.muscles.len() + 2);
    let soleus = t
        .lines()
        .find(|l| l.starts_with("soleus_r "))
        .expect("soleus line");
    assert!(
        soleus.contains("ankle_r") && soleus.contains("hase_yamazaki_1997"),
        "{soleus}"
    );
    let gas = t
        .lines()
        .find(|l| l.starts_with("med_gas_r "))
        .expect("gastrocnemius line");
    assert!(
        gas.contains("knee_r,ankle_r") && gas.contains("gait2392"),
        "{gas}"
    );
}
