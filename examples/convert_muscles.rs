//! Generates `data/muscles.toml`: the standard muscle set re-expressed in bodyload's segment
//! frames and normalisation (paper §2.2, Tables 2–3), from the public models in
//! `../shared/reference/` and the nine muscles of the paper's Tables 2–3.
//!
//! Run from the crate root: `cargo run --example convert_muscles > data/muscles.toml`.
//!
//! Method (documented again in the generated file's header):
//! * Source body poses at the source's neutral pose (every coordinate 0), OpenSim ground axes
//!   (x forward, y up, z right) turned into ours (x forward, y left, z up).
//! * Per bodyload segment, a similarity maps source points onto the standing posture: anchored
//!   at the segment's distal joint centre, scaled by the ratio of the distal–proximal joint
//!   centre distances, turned by the smallest rotation taking the source's joint-to-joint line
//!   onto ours. Then the point is expressed in the segment frame and divided by the segment's
//!   point length.
//! * Conditional and moving path points (gait2392's knee, MoBL's elbow and forearm) become
//!   fixed points: of the configurations the source takes at 13 values across the range of
//!   the coordinate they depend on (plus 0 and mid-range), the one whose fixed points best
//!   reproduce the source's own moment arm over that range ([`fit_muscle`]; splines read
//!   piecewise-linearly between knots). Each such muscle notes the choice and the fit error.
//! * MoBL-ARMS's elbow wrap surfaces (and BRA's elbow-conditional points): the source's own
//!   path length is computed with the wraps acting ([`wrapped_length`]: the shortest path
//!   outside the ellipsoid/cylinder on its active half, as OpenSim wraps), and one fixed
//!   via point on the humerus is fitted by least squares ([`fit_elbow`], Nelder–Mead) to the
//!   source's elbow moment arm over 0–130° and its length at extension.
//! * Parameters: PCSA = F_max / σ with σ = Σ R_n λ_n, λ = 0.4, 0.5, 0.6 N/mm² (Eq. 31), so the
//!   paper's force model gives the source's maximum isometric force; fibre and tendon length
//!   ratios = optimal fibre length and tendon slack length over the source path length at its
//!   neutral pose; pennation from the source; tendon CSA = F_max / 32 N/mm² (Zajac 1989,
//!   tendon stress at F_max), marked estimated; fibre types from fiber_types.csv (% SO; a
//!   value of exactly 50 means no data and is replaced by a functionally similar muscle's,
//!   marked estimated), FO:FG = 140:240, the pooled proportion of the paper's Table 3.

use std::collections::HashMap;
use std::fmt::Write as _;

use bodyload::model::{build, parse_model, standing_pose, Model, Variant};
use bodyload::recording::{Sex, Subject};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

const REF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/reference");

/// λ_n of Eq. 31, N/mm².
const LAMBDA: [f64; 3] = [0.4, 0.5, 0.6];
/// Tendon stress at maximum isometric force, N/mm² (Zajac 1989).
const TENDON_STRESS: f64 = 32.0;
/// FO share of the non-SO fibres: Table 3's FO sum over FO + FG sum (140 / 380).
const FO_SHARE: f64 = 140.0 / 380.0;

type V = Vector3<f64>;

/// Source body → (bodyload segment, its similarity map).
type SegmentMaps = HashMap<String, (String, Map)>;

/// OpenSim ground (x fwd, y up, z right) → ours (x fwd, y left, z up).
fn to_ours(v: V) -> V {
    V::new(v.x, -v.z, v.y)
}

fn parse_v(s: &str) -> V {
    let n: Vec<f64> = s
        .split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect();
    V::new(n[0], n[1], n[2])
}

fn child<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}
fn text<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<&'a str> {
    child(n, tag).and_then(|c| c.text())
}

/// A function of one coordinate, evaluated piecewise-linearly for splines.
fn eval_function(f: roxmltree::Node, x: f64) -> f64 {
    let nums = |tag: &str| -> Vec<f64> {
        text(f, tag)
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect()
    };
    match f.tag_name().name() {
        "Constant" => nums("value").first().copied().unwrap_or(0.0),
        "LinearFunction" => {
            let c = nums("coefficients");
            c[0] * x + c[1]
        }
        "SimmSpline" | "NaturalCubicSpline" | "PiecewiseLinearFunction" => {
            let (xs, ys) = (nums("x"), nums("y"));
            if x <= xs[0] {
                return ys[0];
            }
            for i in 1..xs.len() {
                if x <= xs[i] {
                    let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
                    return ys[i - 1] + t * (ys[i] - ys[i - 1]);
                }
            }
            *ys.last().unwrap()
        }
        "MultiplierFunction" => {
            let s = nums("scale").first().copied().unwrap_or(1.0);
            let inner = child(f, "function")
                .and_then(|c| c.children().find(|n| n.is_element()))
                .map_or(0.0, |g| eval_function(g, x));
            s * inner
        }
        other => panic!("unsupported OpenSim function {other}"),
    }
}

/// An OpenSim model at its neutral pose (all coordinates 0): body poses in ground.
struct Osim<'a> {
    doc: &'a roxmltree::Document<'a>,
    bodies: HashMap<String, (Rotation3<f64>, V)>,
    ranges: HashMap<String, (f64, f64)>,
    /// Joint centres (the joint frame's origin) in ground, our axes.
    centres: HashMap<String, V>,
}

fn xyz_rotation(o: V) -> Rotation3<f64> {
    // OpenSim orientation: body-fixed X-Y-Z.
    Rotation3::from_axis_angle(&V::x_axis(), o.x)
        * Rotation3::from_axis_angle(&V::y_axis(), o.y)
        * Rotation3::from_axis_angle(&V::z_axis(), o.z)
}

impl<'a> Osim<'a> {
    /// The model with the coordinates named in `set` at those values, every other
    /// independent coordinate at 0, and coupled coordinates from their coupler functions.
    fn new(doc: &'a roxmltree::Document<'a>, set: &[(&str, f64)]) -> Self {
        let mut values: HashMap<String, f64> =
            set.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        for c in doc
            .descendants()
            .filter(|n| n.has_tag_name("CoordinateCouplerConstraint"))
        {
            let ind = text(c, "independent_coordinate_names").unwrap_or("").trim();
            let dep = text(c, "dependent_coordinate_name").unwrap_or("").trim();
            let f = child(c, "coupled_coordinates_function")
                .and_then(|f| f.children().find(|n| n.is_element()))
                .expect("coupler function");
            let x = values.get(ind).copied().unwrap_or(0.0);
            values.insert(dep.to_string(), eval_function(f, x));
        }
        let mut joints = Vec::new();
        let mut ranges = HashMap::new();
        for j in doc.descendants().filter(|n| {
            n.is_element()
                && n.tag_name().name().ends_with("Joint")
                && n.parent().is_some_and(|p| p.has_tag_name("objects"))
        }) {
            for c in j.descendants().filter(|n| n.has_tag_name("Coordinate")) {
                let r = parse_range(text(c, "range").unwrap_or("0 0"));
                ranges.insert(c.attribute("name").unwrap_or("").to_string(), r);
            }
            joints.push(j);
        }
        let mut centres: HashMap<String, V> = HashMap::new();
        let mut bodies: HashMap<String, (Rotation3<f64>, V)> = HashMap::new();
        bodies.insert("ground".into(), (Rotation3::identity(), V::zeros()));
        // Resolve joints until every body is placed.
        for _ in 0..50 {
            for j in &joints {
                let frames: HashMap<&str, (String, Rotation3<f64>, V)> = child(*j, "frames")
                    .map(|f| {
                        f.children()
                            .filter(|n| n.has_tag_name("PhysicalOffsetFrame"))
                            .map(|n| {
                                let parent = text(n, "socket_parent").unwrap_or("");
                                let body = parent.rsplit('/').next().unwrap_or("").to_string();
                                (
                                    n.attribute("name").unwrap_or(""),
                                    (
                                        body,
                                        xyz_rotation(parse_v(text(n, "orientation").unwrap())),
                                        parse_v(text(n, "translation").unwrap()),
                                    ),
                                )
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                let resolve = |s: &str| -> (String, Rotation3<f64>, V) {
                    let s = s.trim();
                    if let Some(f) = frames.get(s) {
                        return f.clone();
                    }
                    let body = s.rsplit('/').next().unwrap_or("").to_string();
                    (body, Rotation3::identity(), V::zeros())
                };
                let (pb, pr, pt) = resolve(text(*j, "socket_parent_frame").unwrap_or(""));
                let (cb, cr, ct) = resolve(text(*j, "socket_child_frame").unwrap_or(""));
                if bodies.contains_key(&cb) {
                    continue;
                }
                let Some(&(br, bt)) = bodies.get(&pb) else {
                    continue;
                };
                // Spatial transform at coordinate values 0.
                let (mut jr, mut jt) = (Rotation3::identity(), V::zeros());
                if let Some(st) = child(*j, "SpatialTransform") {
                    for ax in st.children().filter(|n| n.has_tag_name("TransformAxis")) {
                        let axis = parse_v(text(ax, "axis").unwrap()).normalize();
                        let f = ax
                            .children()
                            .find(|n| n.is_element() && n.attribute("name") == Some("function"));
                        let coord = text(ax, "coordinates").unwrap_or("").trim();
                        let x = values.get(coord).copied().unwrap_or(0.0);
                        let v = f.map_or(0.0, |f| eval_function(f, x));
                        let name = ax.attribute("name").unwrap_or("");
                        if name.starts_with("rotation") {
                            jr *=
                                Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), v);
                        } else {
                            jt += axis * v;
                        }
                    }
                }
                // child body pose: B_p ∘ parent_offset ∘ (T, R) ∘ child_offset⁻¹.
                let r_po = br * pr;
                let t_po = bt + br * pt;
                let r_c = r_po * jr;
                let t_c = t_po + r_po * jt;
                let r_body = r_c * cr.inverse();
                let t_body = t_c - r_body * ct;
                bodies.insert(cb, (r_body, t_body));
                centres.insert(j.attribute("name").unwrap_or("").to_string(), to_ours(t_c));
            }
        }
        Osim {
            doc,
            bodies,
            ranges,
            centres,
        }
    }

    /// A body-frame point in ground, our axes.
    fn ground(&self, body: &str, p: V) -> V {
        let (r, t) = self.bodies[body];
        to_ours(r * p + t)
    }

    fn muscle(&self, name: &str) -> Option<roxmltree::Node<'a, 'a>> {
        self.doc.descendants().find(|n| {
            n.is_element()
                && n.attribute("name") == Some(name)
                && child(*n, "GeometryPath").is_some()
        })
    }
}

fn parse_range(s: &str) -> (f64, f64) {
    let v: Vec<f64> = s
        .split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect();
    (v[0], v[1])
}

/// A source muscle's points (body, location in the body frame), conditional and moving
/// points resolved at mid-range, and its parameters.
struct SrcMuscle {
    points: Vec<(String, V)>,
    f_max: f64,
    l_opt: f64,
    l_slack: f64,
    pennation: f64,
}

/// The muscle with its conditional and moving points evaluated at coordinate values `at`
/// (absent coordinates: 0, the neutral pose).
fn read_muscle(o: &Osim, name: &str, at: &HashMap<String, f64>) -> SrcMuscle {
    let m = o.muscle(name).unwrap_or_else(|| panic!("no muscle {name}"));
    let set = m
        .descendants()
        .find(|n| n.has_tag_name("PathPointSet"))
        .and_then(|s| child(s, "objects"))
        .expect("path points");
    let mid = |coord: &str| {
        let c = coord.rsplit('/').next().unwrap_or("");
        at.get(c).copied().unwrap_or(0.0)
    };
    let mut points = Vec::new();
    for p in set.children().filter(|n| n.is_element()) {
        let body = text(p, "socket_parent_frame")
            .unwrap_or("")
            .rsplit('/')
            .next()
            .unwrap_or("")
            .to_string();
        match p.tag_name().name() {
            "PathPoint" => points.push((body, parse_v(text(p, "location").unwrap()))),
            "ConditionalPathPoint" => {
                let x = mid(text(p, "socket_coordinate").unwrap_or(""));
                let (a, b) = parse_range(text(p, "range").unwrap());
                if (a..=b).contains(&x) {
                    points.push((body, parse_v(text(p, "location").unwrap())));
                }
            }
            "MovingPathPoint" => {
                let mut v = [0.0; 3];
                for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                    let x = mid(text(p, &format!("socket_{axis}_coordinate")).unwrap_or(""));
                    let f = child(p, &format!("{axis}_location"))
                        .and_then(|l| l.children().find(|n| n.is_element()))
                        .expect("moving point function");
                    v[i] = eval_function(f, x);
                }
                points.push((body, V::from(v)));
            }
            other => panic!("{name}: unsupported path point {other}"),
        }
    }
    let num = |tag: &str| -> f64 { text(m, tag).unwrap().trim().parse().unwrap() };
    SrcMuscle {
        points,
        f_max: num("max_isometric_force"),
        l_opt: num("optimal_fiber_length"),
        l_slack: num("tendon_slack_length"),
        pennation: num("pennation_angle_at_optimal"),
    }
}

/// The coordinates the conditional and moving points of a muscle depend on.
fn path_coordinates(o: &Osim, name: &str) -> Vec<String> {
    let m = o.muscle(name).unwrap_or_else(|| panic!("no muscle {name}"));
    let mut out: Vec<String> = Vec::new();
    for n in m
        .descendants()
        .filter(|n| n.has_tag_name("ConditionalPathPoint") || n.has_tag_name("MovingPathPoint"))
    {
        for tag in [
            "socket_coordinate",
            "socket_x_coordinate",
            "socket_y_coordinate",
            "socket_z_coordinate",
        ] {
            if let Some(c) = text(n, tag) {
                let c = c.trim().rsplit('/').next().unwrap_or("").to_string();
                if !c.is_empty() && !out.contains(&c) {
                    out.push(c);
                }
            }
        }
    }
    out
}

fn path_length(o: &Osim, pts: &[(String, V)]) -> f64 {
    pts.windows(2)
        .map(|w| (o.ground(&w[1].0, w[1].1) - o.ground(&w[0].0, w[0].1)).norm())
        .sum()
}

/// Fixed via points for a muscle with conditional/moving points: among the point
/// configurations the source takes at 13 evenly spaced values of the coordinate they depend on
/// (plus 0 and mid-range), the one whose fixed points best reproduce the source's own moment
/// arm −dL/dq over the coordinate's range (least squares on the 12 interval moment arms,
/// among the configurations that keep the source's sign wherever |r| > 5 mm, if any do).
/// Returns the muscle (points as fixed) and a note; muscles without such points unchanged.
fn fit_muscle(o: &Osim, name: &str) -> (SrcMuscle, Option<String>) {
    let coords = path_coordinates(o, name);
    let Some(c) = coords.first() else {
        return (read_muscle(o, name, &HashMap::new()), None);
    };
    let (lo, hi) = o.ranges.get(c).copied().unwrap_or((0.0, 0.0));
    let n = 13;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let posed: Vec<Osim> = grid
        .iter()
        .map(|&q| Osim::new(o.doc, &[(c.as_str(), q)]))
        .collect();
    let at = |q: f64| HashMap::from([(c.clone(), q)]);
    let truth: Vec<f64> = grid
        .iter()
        .zip(&posed)
        .map(|(&q, op)| path_length(op, &read_muscle(op, name, &at(q)).points))
        .collect();
    let arms = |l: &[f64]| -> Vec<f64> {
        (0..n - 1)
            .map(|i| -(l[i + 1] - l[i]) / (grid[i + 1] - grid[i]))
            .collect()
    };
    let r_true = arms(&truth);
    let mut cands = grid.clone();
    cands.push(0.0_f64.clamp(lo, hi));
    cands.push(0.5 * (lo + hi));
    // Prefer configurations that keep the sign of the source's moment arm wherever it is
    // clearly non-zero (> 5 mm): a fixed point that turns a flexor into an extensor over part
    // of the range is worse than a larger magnitude error.
    let mut best = (f64::INFINITY, 0.0);
    for pass in 0..2 {
        for &qc in &cands {
            let pts = read_muscle(o, name, &at(qc)).points;
            let l: Vec<f64> = posed.iter().map(|op| path_length(op, &pts)).collect();
            let r = arms(&l);
            let signs_ok = r
                .iter()
                .zip(&r_true)
                .all(|(a, b)| b.abs() < 0.005 || a * b > 0.0);
            if pass == 0 && !signs_ok {
                continue;
            }
            let e = r
                .iter()
                .zip(&r_true)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / (n - 1) as f64;
            if e < best.0 {
                best = (e, qc);
            }
        }
        if best.0.is_finite() {
            break;
        }
    }
    let m = read_muscle(o, name, &at(best.1));
    let (rmin, rmax) = r_true
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &r| {
            (a.min(r), b.max(r))
        });
    let note = format!(
        "path: conditional/moving points fixed as at {c} = {:.3} rad, the configuration that best reproduces the source's moment arm about {c} over [{lo:.2}, {hi:.2}] rad (RMS error {:.1} mm; source {:.1}..{:.1} mm)",
        best.1,
        best.0.sqrt() * 1e3,
        rmin * 1e3,
        rmax * 1e3
    );
    if coords.len() > 1 {
        return (
            m,
            Some(format!(
                "{note}; other coordinates of its moving points ({}) at 0",
                coords[1..].join(", ")
            )),
        );
    }
    (m, Some(note))
}

/// A similarity from source ground (our axes) onto our standing lab, for one segment.
#[derive(Clone, Copy)]
struct Map {
    a_src: V,
    a: V,
    s: f64,
    q: UnitQuaternion<f64>,
}

impl Map {
    fn new(a_src: V, b_src: V, a: V, b: V) -> Self {
        let (ds, d) = (b_src - a_src, b - a);
        let q = UnitQuaternion::rotation_between(&ds, &d).unwrap_or_else(UnitQuaternion::identity);
        Map {
            a_src,
            a,
            s: d.norm() / ds.norm(),
            q,
        }
    }
    fn apply(&self, p: V) -> V {
        self.a + self.q * (p - self.a_src) * self.s
    }
}

/// bodyload's standing posture: segment poses, point lengths, joint centres.
struct Ours {
    model: Model,
    poses: Vec<nalgebra::Isometry3<f64>>,
    point_length: Vec<f64>,
}

impl Ours {
    fn centre(&self, joint: &str) -> V {
        let j = &self.model.joints[self.model.joint_index(joint).expect("joint")];
        self.poses[j.parent]
            .transform_point(&j.in_parent.into())
            .coords
    }
    fn origin(&self, seg: &str) -> V {
        self.poses[self.model.segment_index(seg).expect("segment")]
            .translation
            .vector
    }
    /// A lab point at standing → normalised coordinates in segment `seg`.
    fn local(&self, seg: &str, p: V) -> [f64; 3] {
        let i = self.model.segment_index(seg).expect("segment");
        let l = self.poses[i].inverse_transform_point(&p.into()).coords / self.point_length[i];
        [l.x, l.y, l.z]
    }
}

fn fmt3(v: [f64; 3]) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", v[0], v[1], v[2])
}

/// One muscle entry to write.
struct Entry {
    name: String,
    side: &'static str,
    group: &'static str,
    path: Vec<(String, [f64; 3])>,
    pcsa: f64,
    fibre: [f64; 3],
    fibre_ratio: f64,
    pennation_deg: f64,
    tendon_csa: f64,
    tendon_ratio: f64,
    source: String,
    estimated: Vec<String>,
}

fn write_entry(out: &mut String, e: &Entry) {
    let _ = writeln!(
        out,
        "\n[[muscle]]\nname = \"{}\"\nside = \"{}\"\ngroup = \"{}\"",
        e.name, e.side, e.group
    );
    let _ = writeln!(out, "path = [");
    for (s, p) in &e.path {
        let _ = writeln!(out, "  {{ segment = \"{s}\", at = {} }},", fmt3(*p));
    }
    let _ = writeln!(out, "]");
    let _ = writeln!(
        out,
        "pcsa_mm2 = {:.1}\nfibre_pct = [{:.1}, {:.1}, {:.1}]\nfibre_length_ratio = {:.4}\npennation_deg = {:.1}\ntendon_csa_mm2 = {:.1}\ntendon_length_ratio = {:.4}\nsource = \"{}\"",
        e.pcsa, e.fibre[0], e.fibre[1], e.fibre[2], e.fibre_ratio, e.pennation_deg, e.tendon_csa, e.tendon_ratio, e.source
    );
    if !e.estimated.is_empty() {
        let list: Vec<String> = e.estimated.iter().map(|s| format!("\"{s}\"")).collect();
        let _ = writeln!(out, "estimated = [{}]", list.join(", "));
    }
}

/// % SO from fiber_types.csv (first row of the model muscle name), the similar-muscle rule
/// for "no data" (exactly 50), and the FO/FG split. Returns ([SO, FO, FG], note).
fn fibre_types(
    table: &HashMap<String, f64>,
    name: &str,
    similar: &[(&str, &str)],
) -> ([f64; 3], Option<String>) {
    let mut so = table.get(name).copied();
    let mut note = None;
    if so.is_none_or(|v| v == 50.0) {
        if let Some((_, other)) = similar.iter().find(|(m, _)| *m == name) {
            if let Some(v) = table.get(*other).copied().filter(|v| *v != 50.0) {
                so = Some(v);
                note = Some(format!(
                    "fibre_pct: no data for {name}; % SO of {other} (functionally similar)"
                ));
            }
        }
    }
    let so = match so {
        Some(v) => v,
        None => {
            note = Some(format!("fibre_pct: no data for {name}; 50 % SO"));
            50.0
        }
    };
    if note.is_none() && so == 50.0 {
        note = Some(format!(
            "fibre_pct: fiber_types.csv has no data for {name} (50 = default)"
        ));
    }
    let fo = ((100.0 - so) * FO_SHARE * 10.0).round() / 10.0;
    let fg = ((100.0 - so - fo) * 10.0).round() / 10.0;
    ([so, fo, fg], note)
}

fn main() {
    if !std::path::Path::new(REF).is_dir() {
        eprintln!("{REF} not found: the conversion reads the source models from ../shared/reference relative to the crate root");
        std::process::exit(2);
    }
    print!("{}", generate());
}

/// The whole muscle file, as text (what `main` prints). `tests/muscles_conversion.rs` calls
/// it to prove that the committed `data/muscles.toml` is exactly what the program makes.
pub fn generate() -> String {
    let subject = Subject {
        stature: 1.741,
        mass: 73.0,
        sex: Sex::Male,
    };
    // The body model alone (the muscle file being generated is not needed).
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/standard-model.toml"
    ))
    .expect("data/standard-model.toml");
    let data = parse_model(&text, "data/standard-model.toml").expect("model parses");
    let model = build(&data, &subject, &Variant::default()).expect("model builds");
    let poses = standing_pose(&model);
    let point_length: Vec<f64> = model
        .segments
        .iter()
        .map(|s| {
            if s.name == "pelvis" {
                // point_length = MIDH–HJC_r
                let j = &model.joints[model.joint_index("hip_r").unwrap()];
                j.in_parent.norm()
            } else {
                s.length
            }
        })
        .collect();
    let ours = Ours {
        model,
        poses,
        point_length,
    };

    let fib: HashMap<String, f64> = {
        let t = std::fs::read_to_string(format!("{REF}/tables/fiber_types.csv"))
            .expect("fiber_types.csv");
        let mut m = HashMap::new();
        for line in t.lines().skip(1) {
            let cols = split_csv(line);
            if cols.len() > 2 && !cols[1].is_empty() {
                if let Ok(v) = cols[2].parse::<f64>() {
                    m.entry(cols[1].clone()).or_insert(v);
                }
            }
        }
        m
    };

    let mut out = String::new();
    out.push_str(HEADER);
    let mut entries: Vec<Entry> = Vec::new();

    // ---- Paper, Tables 2–3 (right leg; left mirrored) -----------------------------------
    for side in ["r", "l"] {
        for (name, replaces, path, p) in paper_muscles() {
            let _ = replaces;
            let sign = if side == "r" { 1.0 } else { -1.0 };
            entries.push(Entry {
                name: format!("{name}_{side}"),
                side: if side == "r" { "right" } else { "left" },
                group: if side == "r" { "right_leg" } else { "left_leg" },
                path: path
                    .iter()
                    .map(|(seg, v)| {
                        let seg = match *seg {
                            "Hip" => "pelvis".to_string(),
                            "Thigh" => format!("thigh_{side}"),
                            "Calf" => format!("shank_{side}"),
                            "Foot" => format!("foot_{side}"),
                            _ => unreachable!(),
                        };
                        (seg, [v[0], v[1] * sign, v[2]])
                    })
                    .collect(),
                pcsa: p[0],
                fibre: [p[1], p[2], p[3]],
                fibre_ratio: p[4],
                pennation_deg: p[5],
                tendon_csa: p[6],
                tendon_ratio: p[7],
                source: "hase_yamazaki_1997 Table 2 (path) and Table 3 (parameters), exactly; left side mirrored".into(),
                estimated: vec![],
            });
        }
    }

    // ---- Legs: gait2392 (Delp 1990) ------------------------------------------------------
    let g_text = std::fs::read_to_string(format!(
        "{REF}/models/opensim-models/Models/Gait2392_Simbody/gait2392_thelen2003muscle.osim"
    ))
    .expect("gait2392");
    let g_doc = roxmltree::Document::parse(&g_text).expect("gait2392 xml");
    let g = Osim::new(&g_doc, &[]);
    let r_text = std::fs::read_to_string(format!(
        "{REF}/models/opensim-models/Models/Rajagopal/Rajagopal2016.osim"
    ))
    .expect("Rajagopal2016");
    let r_doc = roxmltree::Document::parse(&r_text).expect("Rajagopal xml");
    let raj = Osim::new(&r_doc, &[]);
    let replaced = [
        "tib_ant",
        "soleus",
        "vas_med",
        "bifemlh",
        "rect_fem",
        "iliacus",
        "add_long",
        "glut_med2",
        "glut_max2",
    ];
    let similar = [
        ("sar", "rect_fem"),
        ("tfl", "glut_med1"),
        ("pect", "add_mag1"),
        ("grac", "add_mag1"),
        ("add_brev", "add_mag1"),
        ("add_long", "add_mag1"),
        ("quad_fem", "glut_max1"),
        ("gem", "glut_max1"),
        ("peri", "glut_max1"),
        ("psoas", "iliacus"),
        ("iliacus", "iliacus"),
    ];
    for side in ["r", "l"] {
        let leg_maps = |o: &Osim, s: &str, knee_body: &str| -> SegmentMaps {
            let (ros, sign) = (side, if side == "r" { 1.0 } else { -1.0 });
            let _ = sign;
            let hip = o.ground(&format!("femur_{ros}"), V::zeros());
            let hip_o = o.ground(
                &format!("femur_{}", if ros == "r" { "l" } else { "r" }),
                V::zeros(),
            );
            let knee = o.ground(knee_body, V::zeros());
            let ankle = o.ground(&format!("talus_{ros}"), V::zeros());
            let mtp = o.ground(&format!("toes_{ros}"), V::zeros());
            let midh = (hip + hip_o) * 0.5;
            let pelvis = Map::new(
                midh,
                hip,
                ours.origin("pelvis"),
                ours.centre(&format!("hip_{s}")),
            );
            let thigh = Map::new(
                knee,
                hip,
                ours.centre(&format!("knee_{s}")),
                ours.centre(&format!("hip_{s}")),
            );
            let shank = Map::new(
                ankle,
                knee,
                ours.centre(&format!("ankle_{s}")),
                ours.centre(&format!("knee_{s}")),
            );
            let foot = Map::new(
                mtp,
                ankle,
                ours.centre(&format!("mtp_{s}")),
                ours.centre(&format!("ankle_{s}")),
            );
            let mut m = HashMap::new();
            m.insert("pelvis".to_string(), ("pelvis".to_string(), pelvis));
            m.insert(format!("femur_{ros}"), (format!("thigh_{s}"), thigh));
            m.insert(format!("tibia_{ros}"), (format!("shank_{s}"), shank));
            m.insert(format!("patella_{ros}"), (format!("shank_{s}"), shank));
            m.insert(format!("talus_{ros}"), (format!("foot_{s}"), foot));
            m.insert(format!("calcn_{ros}"), (format!("foot_{s}"), foot));
            m.insert(format!("toes_{ros}"), (format!("toes_{s}"), foot));
            m
        };
        let gmaps = leg_maps(&g, side, &format!("tibia_{side}"));
        let rmaps = leg_maps(&raj, side, &format!("tibia_{side}"));
        let mut names: Vec<(String, &Osim, &SegmentMaps, &str)> = Vec::new();
        for m in g_doc
            .descendants()
            .filter(|n| n.has_tag_name("Thelen2003Muscle"))
        {
            let n = m.attribute("name").unwrap_or("");
            if let Some(base) = n.strip_suffix(&format!("_{side}")) {
                if ["ercspn", "intobl", "extobl"].contains(&base) || replaced.contains(&base) {
                    continue;
                }
                names.push((n.to_string(), &g, &gmaps, "gait2392"));
            }
        }
        names.push((format!("addmagIsch_{side}"), &raj, &rmaps, "rajagopal_2016"));
        for (n, o, maps, src) in names {
            let (m, fit_note) = fit_muscle(o, &n);
            let base = n.strip_suffix(&format!("_{side}")).unwrap().to_string();
            let l_src: f64 = m
                .points
                .windows(2)
                .map(|w| (o.ground(&w[1].0, w[1].1) - o.ground(&w[0].0, w[0].1)).norm())
                .sum();
            let path: Vec<(String, [f64; 3])> = m
                .points
                .iter()
                .map(|(b, p)| {
                    let (seg, map) = &maps[b.as_str()];
                    (seg.clone(), ours.local(seg, map.apply(o.ground(b, *p))))
                })
                .collect();
            let fib_name = if base == "addmagIsch" {
                "add_mag3".to_string()
            } else {
                base.clone()
            };
            let (fibre, note) = fibre_types(&fib, &fib_name, &similar);
            let sigma: f64 = (0..3).map(|i| fibre[i] / 100.0 * LAMBDA[i]).sum();
            let mut estimated = vec![format!(
                "tendon_csa_mm2: F_max {:.0} N / {TENDON_STRESS} N/mm² (Zajac 1989)",
                m.f_max
            )];
            if base == "addmagIsch" {
                estimated.push("fibre_pct: % SO of add_mag3 (same muscle, gait2392 bundle)".into());
            }
            estimated.extend(fit_note);
            estimated.extend(note);
            entries.push(Entry {
                name: n.clone(),
                side: if side == "r" { "right" } else { "left" },
                group: if side == "r" { "right_leg" } else { "left_leg" },
                path,
                pcsa: m.f_max / sigma,
                fibre,
                fibre_ratio: m.l_opt / l_src,
                pennation_deg: m.pennation.to_degrees(),
                tendon_csa: m.f_max / TENDON_STRESS,
                tendon_ratio: (m.l_slack / l_src).min(1.0),
                source: format!(
                    "{src} {n}: points at the neutral pose, F_max {:.0} N, optimal fibre {:.4} m, tendon slack {:.4} m, source path {:.4} m",
                    m.f_max, m.l_opt, m.l_slack, l_src
                ),
                estimated,
            });
        }
    }

    let ctx = Ctx {
        ours: &ours,
        wraps: None,
        fib: &fib,
        similar: &[
            ("stern_mast", "TrapeziusClavicle_S"),
            ("scalenus_ant", "TrapeziusClavicle_S"),
            ("long_col_c1thx", "TrapeziusClavicle_S"),
            ("splen_cap_sklthx", "TrapeziusClavicle_S"),
            ("semi_cap_sklthx", "TrapeziusClavicle_S"),
            ("trap_cl", "TrapeziusClavicle_S"),
        ],
    };

    // ---- Neck: HYOID_1.2 (Mortensen, Vasavada & Merryweather 2018) ------------------------
    {
        let t = std::fs::read_to_string(format!(
            "{REF}/models/myoconverter_Neck6D/HYOID_1.2_ScaledStrenght_UpdatedInertia.osim"
        ))
        .expect("HYOID");
        let doc = roxmltree::Document::parse(&t).expect("HYOID xml");
        let o = Osim::new(&doc, &[]);
        let c7 = o.centres["auxt1jnt"];
        let c0 = o.centres["aux1jnt"];
        let (cerv, hnj) = (ours.centre("neck_lower"), ours.centre("neck_upper"));
        let neck = Map::new(c7, c0, cerv, hnj);
        // Trunk-side and head points: the neck's scale, no rotation, anchored at the joint
        // they hang from (C7/T1 for the trunk, skull–C1 for the head).
        let trunk = Map {
            a_src: c7,
            a: cerv,
            s: neck.s,
            q: UnitQuaternion::identity(),
        };
        let head = Map {
            a_src: c0,
            a: hnj,
            s: neck.s,
            q: UnitQuaternion::identity(),
        };
        let mut maps = SegmentMaps::new();
        for b in [
            "spine",
            "ribcage",
            "rscapula",
            "rclavicle",
            "lscapula",
            "lclavicle",
        ] {
            maps.insert(b.into(), ("upper_trunk".into(), trunk));
        }
        for b in [
            "cerv7", "cerv6", "cerv5", "cerv4", "cerv3", "cerv2", "cerv1",
        ] {
            maps.insert(b.into(), ("neck".into(), neck));
        }
        for b in ["skull", "jaw"] {
            maps.insert(b.into(), ("head".into(), head));
        }
        for (src_name, ours_name) in [
            ("stern_mast", "sternocleidomastoid"),
            ("scalenus_ant", "scalenus_anterior"),
            ("long_col_c1thx", "longus_colli"),
            ("splen_cap_sklthx", "splenius_capitis"),
            ("semi_cap_sklthx", "semispinalis_capitis"),
            ("trap_cl", "trapezius_upper"),
        ] {
            for (suffix, src_suffix, side) in [("r", "", "right"), ("l", "_L", "left")] {
                let mut e = convert(
                    &ctx,
                    &o,
                    &format!("{src_name}{src_suffix}"),
                    &format!("{ours_name}_{suffix}"),
                    src_name,
                    &maps,
                    false,
                    side,
                    "trunk",
                    "hyoid_neck",
                );
                e.estimated.push("fibre_pct: no neck data in fiber_types.csv; % SO of the clavicular trapezius (Johnson et al. 1973), the nearest neck-shoulder muscle with data".into());
                e.estimated.retain(|s| !s.starts_with("fibre_pct: no data"));
                entries.push(e);
            }
        }
    }

    // ---- Arms: MoBL-ARMS (Saul et al. 2015; Holzbaur et al. 2005 geometry) --------------
    {
        let t = std::fs::read_to_string(format!("{REF}/models/biobuddy/MOBL_ARMS_41.osim"))
            .expect("MOBL_ARMS_41");
        let doc = roxmltree::Document::parse(&t).expect("MoBL xml");
        // Arm hanging (shoulder elevation 0), elbow extended, forearm in neutral rotation
        // (pro_sup 0: radius points frozen there), wrist neutral; shoulder girdle from the
        // model's own rhythm couplers at that elevation.
        let o = Osim::new(&doc, &[]);
        let (sjc, ejc, wjc) = (
            o.centres["shoulder2"],
            o.centres["elbow"],
            o.centres["radiocarpal"],
        );
        let upper = Map::new(ejc, sjc, ours.centre("elbow_r"), ours.centre("shoulder_r"));
        let fore = Map::new(wjc, ejc, ours.centre("wrist_r"), ours.centre("elbow_r"));
        let trunk = Map {
            a_src: sjc,
            a: ours.centre("shoulder_r"),
            s: upper.s,
            q: UnitQuaternion::identity(),
        };
        let hand = Map {
            a_src: wjc,
            a: ours.centre("wrist_r"),
            s: fore.s,
            q: fore.q,
        };
        let mut maps = SegmentMaps::new();
        for b in ["thorax", "clavicle", "clavphant", "scapula", "scapphant"] {
            maps.insert(b.into(), ("upper_trunk".into(), trunk));
        }
        for b in ["humphant", "humphant1", "humerus"] {
            maps.insert(b.into(), ("upper_arm_r".into(), upper));
        }
        for b in ["ulna", "radius"] {
            maps.insert(b.into(), ("forearm_r".into(), fore));
        }
        for b in ["proximal_row", "hand"] {
            maps.insert(b.into(), ("hand_r".into(), hand));
        }
        let arm = [
            ("DELT1", "DeltoideusClavicle_A"),
            ("DELT2", "DeltoideusScapula_M"),
            ("DELT3", "DeltoideusScapula_P"),
            ("SUPSP", "Supraspinatus_A"),
            ("INFSP", "Infraspinatus_I"),
            ("SUBSC", "Subscapularis_M"),
            ("TMAJ", "TeresMajor"),
            ("PECM2", "PectoralisMajorThorax_M"),
            ("LAT2", "LatissimusDorsi_M"),
            ("CORB", "Coracobrachialis"),
            ("TRIlong", "TRI_long"),
            ("TRIlat", "TRI_lat"),
            ("TRImed", "TRI_med"),
            ("BIClong", "BIC_long"),
            ("BICshort", "BIC_brevis"),
            ("BRA", "BRA"),
            ("BRD", "BRD"),
            ("PT", "PT"),
            ("FCR", "FCR"),
            ("ECRL", "ECRL"),
        ];
        let wraps = read_wraps(&doc);
        let arm_ctx = Ctx {
            ours: &ours,
            wraps: Some(&wraps),
            fib: &fib,
            similar: &[
                ("BRD", "BRA"),
                ("PT", "BIC_brevis"),
                ("FCR", "BIC_brevis"),
                ("ECRL", "TRI_lat"),
            ],
        };
        for (mirror, suffix, side, group) in [
            (false, "r", "right", "right_arm"),
            (true, "l", "left", "left_arm"),
        ] {
            for (src_name, fib_name) in arm {
                let mut e = convert(
                    &arm_ctx,
                    &o,
                    src_name,
                    &format!("{src_name}_{suffix}"),
                    fib_name,
                    &maps,
                    mirror,
                    side,
                    group,
                    "mobl_arms",
                );
                if fib_name == "BRA" {
                    e.estimated.push("fibre_pct: the table's BRA value is itself set from biceps/triceps (no data)".into());
                }
                entries.push(e);
            }
        }
    }

    // ---- Trunk: the cyclist full-body model (Wilkinson; Christophy 2012 / Raabe lumbar) --
    {
        let t = std::fs::read_to_string(format!(
            "{REF}/models/fullBodyMuscleActuated/cyclistFullBodyMuscle.osim"
        ))
        .expect("cyclist");
        let doc = roxmltree::Document::parse(&t).expect("cyclist xml");
        let o = Osim::new(&doc, &[]);
        let midh = (o.centres["hip_r"] + o.centres["hip_l"]) * 0.5;
        let c7 = o.centres["T1_head_neck"];
        let (our_midh, our_cerv) = (ours.origin("pelvis"), ours.centre("neck_lower"));
        // One similarity for the whole trunk: anchored at mid-hip, scaled by the mid-hip to
        // C7/T1 height, no rotation.
        let map = Map {
            a_src: midh,
            a: our_midh,
            s: (our_cerv.z - our_midh.z) / (c7.z - midh.z),
            q: UnitQuaternion::identity(),
        };
        let mut maps = SegmentMaps::new();
        for b in ["pelvis", "sacrum"] {
            maps.insert(b.into(), ("pelvis".into(), map));
        }
        for b in o.bodies.keys() {
            if b.starts_with("lumbar")
                || b.starts_with("thoracic")
                || b.starts_with("rib")
                || b.starts_with("Abd")
                || b == "sternum"
            {
                maps.insert(b.clone(), ("trunk_by_height".into(), map));
            }
        }
        let trunk: [(&str, &str, &str, &str); 8] = [
            ("rect_abd", "rectus_abdominis", "extobl", "fibre_pct: no data for rectus abdominis; % SO of the external oblique (U16), the adjacent abdominal muscle"),
            ("E0_R9", "external_oblique", "extobl", ""),
            ("IO3", "internal_oblique", "intobl", ""),
            ("IL_R10", "iliocostalis", "ercspn", "fibre_pct: % SO of the lumped erector spinae (U16)"),
            ("LTpT_T8", "longissimus_thoracis", "ercspn", "fibre_pct: % SO of the lumped erector spinae (U16)"),
            ("LTpL_L2", "longissimus_lumborum", "ercspn", "fibre_pct: % SO of the lumped erector spinae (U16)"),
            ("MF_m2t_3", "multifidus", "ercspn", "fibre_pct: no data for multifidus; % SO of the lumped erector spinae (U16)"),
            ("QL_post_I_2-L3", "quadratus_lumborum", "ercspn", "fibre_pct: no data for quadratus lumborum; % SO of the lumped erector spinae (U16)"),
        ];
        for (suffix, side) in [("r", "right"), ("l", "left")] {
            for (src_name, ours_name, fib_name, note) in trunk {
                let mut e = convert(
                    &ctx,
                    &o,
                    &format!("{src_name}_{suffix}"),
                    &format!("{ours_name}_{suffix}"),
                    fib_name,
                    &maps,
                    false,
                    side,
                    "trunk",
                    "cyclist_full_body",
                );
                if !note.is_empty() {
                    e.estimated.push(note.into());
                }
                e.estimated.push("path: one representative fascicle of the source's group; vertebra, rib and abdomen points assigned to the trunk part at their level (pelvis below the lumbar joint, lower trunk up to the thoracolumbar joint, upper trunk above)".into());
                entries.push(e);
            }
        }
    }

    for e in &entries {
        write_entry(&mut out, e);
    }
    out
}

/// Everything `convert` needs besides the muscle.
struct Ctx<'a> {
    ours: &'a Ours,
    /// The source's wrap surfaces, when its elbow wraps are to become fitted via points.
    wraps: Option<&'a HashMap<String, WrapObj>>,
    fib: &'a HashMap<String, f64>,
    similar: &'a [(&'a str, &'a str)],
}

/// Convert one source muscle: points through the segment maps (left side: mirrored, i.e.
/// source points of the right side with y negated when `mirror`), parameters per the rules.
#[allow(clippy::too_many_arguments)]
fn convert(
    ctx: &Ctx,
    o: &Osim,
    src_name: &str,
    our_name: &str,
    fib_name: &str,
    maps: &SegmentMaps,
    mirror: bool,
    side: &'static str,
    group: &'static str,
    src: &str,
) -> Entry {
    let (mut m, mut fit_note) = fit_muscle(o, src_name);
    let mut elbow = None;
    if let Some(w) = ctx.wraps {
        if let Some(fit) = fit_elbow(o, w, src_name, &m.points) {
            m.points = fit.points.clone();
            elbow = Some(fit);
            // The elbow fit supersedes a configuration chosen on elbow_flexion.
            fit_note = fit_note.filter(|n| !n.contains("about elbow_flexion"));
        }
    }
    let l_src: f64 = m
        .points
        .windows(2)
        .map(|w| (o.ground(&w[1].0, w[1].1) - o.ground(&w[0].0, w[0].1)).norm())
        .sum();
    // Points in bodyload's standing lab (right side), then the elbow refit, then mirrored
    // and expressed in their segments.
    let mut lab: Vec<(String, V)> = m
        .points
        .iter()
        .map(|(b, p)| {
            let (seg, map) = maps
                .get(b.as_str())
                .unwrap_or_else(|| panic!("{src_name}: no map for body {b}"));
            (seg.clone(), map.apply(o.ground(b, *p)))
        })
        .collect();
    let elbow_note = elbow.map(|fit| {
        let scale = 0.5 * (maps["humerus"].1.s + maps["ulna"].1.s);
        refit_elbow_ours(ctx.ours, &mut lab, &fit, scale)
    });
    let path: Vec<(String, [f64; 3])> = lab
        .into_iter()
        .map(|(seg, mut lab)| {
            if mirror {
                lab.y = -lab.y;
            }
            let seg = if seg == "trunk_by_height" {
                // A point of the spine, ribs or abdomen belongs to the trunk part at its level.
                if lab.z < ctx.ours.centre("lumbar").z {
                    "pelvis".to_string()
                } else if lab.z < ctx.ours.centre("thoracolumbar").z {
                    "lower_trunk".to_string()
                } else {
                    "upper_trunk".to_string()
                }
            } else if mirror {
                mirror_name(&seg)
            } else {
                seg
            };
            let at = ctx.ours.local(&seg, lab);
            (seg, at)
        })
        .collect();
    let (fibre, note) = fibre_types(ctx.fib, fib_name, ctx.similar);
    let sigma: f64 = (0..3).map(|i| fibre[i] / 100.0 * LAMBDA[i]).sum();
    let mut estimated = vec![format!(
        "tendon_csa_mm2: F_max {:.0} N / {TENDON_STRESS} N/mm² (Zajac 1989)",
        m.f_max
    )];
    estimated.extend(note);
    estimated.extend(fit_note);
    estimated.extend(elbow_note);
    if mirror {
        estimated.push("path: mirrored from the source's right side".into());
    }
    Entry {
        name: our_name.to_string(),
        side,
        group,
        path,
        pcsa: m.f_max / sigma,
        fibre,
        fibre_ratio: (m.l_opt / l_src).min(1.0),
        pennation_deg: m.pennation.to_degrees(),
        tendon_csa: m.f_max / TENDON_STRESS,
        tendon_ratio: (m.l_slack / l_src).min(1.0),
        source: format!(
            "{src} {src_name}: points at the neutral pose, F_max {:.0} N, optimal fibre {:.4} m, tendon slack {:.4} m, source path {:.4} m",
            m.f_max, m.l_opt, m.l_slack, l_src
        ),
        estimated,
    }
}

fn mirror_name(seg: &str) -> String {
    if let Some(b) = seg.strip_suffix("_r") {
        format!("{b}_l")
    } else {
        seg.to_string()
    }
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut q = false;
    for c in line.chars() {
        match c {
            '"' => q = !q,
            ',' if !q => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

type PaperMuscle = (
    &'static str,
    &'static str,
    Vec<(&'static str, [f64; 3])>,
    [f64; 8],
);

/// Tables 2 and 3 of the paper, transcribed: (name, the gait2392 muscle it stands for, path,
/// [PCSA mm², SO, FO, FG %, L^M/L^MT, pennation deg, tendon CSA mm², L^T/L^MT]).
fn paper_muscles() -> Vec<PaperMuscle> {
    vec![
        (
            "tib_ant",
            "tib_ant",
            vec![
                ("Calf", [0.042, -0.032, 0.832]),
                ("Foot", [0.111, 0.111, 0.811]),
                ("Foot", [-0.089, 0.222, 0.489]),
            ],
            [1700.0, 70.0, 10.0, 20.0, 0.208, 10.0, 20.0, 0.8],
        ),
        (
            "soleus",
            "soleus",
            vec![
                ("Calf", [-0.116, 0.000, 0.874]),
                ("Foot", [-0.289, 0.000, 1.289]),
            ],
            [18700.0, 75.0, 15.0, 10.0, 0.103, 15.0, 17.0, 0.8],
        ),
        (
            "vas_med",
            "vas_med",
            vec![
                ("Thigh", [-0.036, -0.018, 0.636]),
                ("Thigh", [0.118, 0.000, 0.136]),
                ("Thigh", [0.118, 0.000, 0.027]),
                ("Calf", [0.084, 0.000, 0.937]),
            ],
            [6700.0, 50.0, 15.0, 35.0, 0.198, 25.0, 32.0, 0.2],
        ),
        (
            "bifemlh",
            "bifemlh",
            vec![
                ("Hip", [-0.750, -0.750, -0.125]),
                ("Calf", [-0.116, -0.084, 0.937]),
            ],
            [2700.0, 65.0, 10.0, 25.0, 0.146, 15.0, 20.0, 0.45],
        ),
        (
            "rect_fem",
            "rect_fem",
            vec![
                ("Hip", [0.542, -1.375, 0.125]),
                ("Thigh", [0.118, 0.000, 0.136]),
                ("Thigh", [0.118, 0.000, 0.027]),
                ("Calf", [0.084, 0.000, 0.937]),
            ],
            [4300.0, 45.0, 15.0, 40.0, 0.102, 15.0, 24.0, 0.4],
        ),
        (
            "iliacus",
            "iliacus",
            vec![
                ("Hip", [0.708, -1.125, 0.708]),
                ("Hip", [0.667, -1.125, -0.292]),
                ("Thigh", [-0.036, -0.027, 0.755]),
            ],
            [2300.0, 50.0, 20.0, 30.0, 1.000, 0.0, 0.0, 0.0],
        ),
        (
            "add_long",
            "add_long",
            vec![
                ("Hip", [0.500, -0.167, -0.542]),
                ("Thigh", [-0.027, -0.009, 0.418]),
            ],
            [2300.0, 65.0, 15.0, 20.0, 1.000, 0.0, 0.0, 0.0],
        ),
        (
            "glut_med2",
            "glut_med2",
            vec![
                ("Hip", [-0.708, -0.708, -0.750]),
                ("Thigh", [-0.027, 0.000, 0.418]),
            ],
            [2500.0, 50.0, 20.0, 30.0, 0.850, 0.0, 20.0, 0.15],
        ),
        (
            "glut_max2",
            "glut_max2",
            vec![
                ("Hip", [-1.083, -0.375, 0.167]),
                ("Hip", [-1.167, -1.042, -0.292]),
                ("Thigh", [-0.091, -0.118, 0.718]),
            ],
            [2000.0, 50.0, 20.0, 30.0, 0.900, 0.0, 46.0, 0.1],
        ),
    ]
}

const HEADER: &str = r#"# bodyload standard muscle set — GENERATED by examples/convert_muscles.rs; do not edit by hand
# (edit the program or a copy of the exported model). Appended to data/standard-model.toml when
# embedded, so `bodyload model export` writes body and muscles as one file.
#
# [[muscle]] (paper §2.2, Tables 2–3): name, side, group (recruitment chain group, §2.5: right_leg,
# left_leg, right_arm, left_arm, trunk; the neck muscles belong to trunk), path = points in path
# order, each { segment, at = [x, y, z] } in the segment's frame divided by its point length
# (segment length; pelvis: MIDH–HJC), Table 3 parameters, source, and estimated = the fields that
# are estimates, with why.
# Natural musculotendon length L^MT = the path length at the standing posture; fibre and tendon
# lengths are the two ratios times it.
# Conversion (see the program's docs): source neutral pose; per segment a similarity anchored at
# the distal joint centre, scaled by the ratio of joint-centre distances; conditional/moving
# points fixed in the configuration that best reproduces the source's moment arm over the
# coordinate's range (noted per muscle);
# PCSA = F_max / Σ R_n λ_n (λ = 0.4/0.5/0.6 N/mm², Eq. 31); ratios = optimal fibre length and
# tendon slack length / source path length at its neutral pose; tendon CSA = F_max / 32 N/mm²
# (Zajac 1989, estimated); % SO from ../shared/reference/tables/fiber_types.csv (50 = no data →
# a functionally similar muscle's value, marked), FO:FG = 140:240 (pooled Table 3 proportion).
# Regions and sources (ids in [sources] of standard-model.toml):
# * Legs, 44 per side: the nine muscles of Tables 2–3 (paper values exactly; they stand for
#   gait2392's tib_ant, soleus, vas_med, bifemlh, rect_fem, iliacus, add_long, glut_med2,
#   glut_max2), the other 34 gait2392 leg muscles, and Rajagopal 2016's addmagIsch (ischial
#   adductor magnus) as the 44th. Left side from the sources' left bodies.
# * Arms, 20 per side: MoBL-ARMS (MOBL_ARMS_41.osim) DELT1-3, SUPSP, INFSP, SUBSC, TMAJ, PECM2,
#   LAT2, CORB, TRIlong/lat/med, BIClong/short, BRA, BRD, PT, FCR, ECRL; arm hanging, elbow
#   extended, forearm neutral (radius points frozen there), shoulder girdle from the model's
#   rhythm couplers; thorax, clavicle and scapula points go to the upper trunk (anchored at the
#   shoulder joint, upper-arm scale). The elbow wrap surfaces (Elbow_BIC_BRD, TRI,
#   Elbow_PT_ECRL) and BRA's elbow-conditional points become one fixed humerus via point per
#   muscle, fitted by least squares to the source's wrapped elbow moment arm over 0–130°
#   (noted per muscle); the other (shoulder, wrist) wrap surfaces are dropped (straight lines
#   between the via points). The left arm mirrors the right (y negated).
# * Trunk, 16: cyclistFullBodyMuscle (Christophy/Raabe lumbar fascicles), one representative
#   fascicle per group and side: rect_abd, E0_R9, IO3, IL_R10, LTpT_T8, LTpL_L2, MF_m2t_3,
#   QL_post_I_2-L3; one similarity for the trunk (anchored at mid-hip, scaled by the mid-hip to
#   C7/T1 height); vertebra, rib and abdomen points go to the trunk part at their level.
# * Neck, 12 (trunk group): HYOID_1.2, stern_mast, scalenus_ant, long_col_c1thx,
#   splen_cap_sklthx, semi_cap_sklthx, trap_cl per side; neck points mapped C7/T1 → skull–C1,
#   trunk-side and head points with the neck's scale anchored at the joint they hang from.
"#;

// ---- Elbow wrap surfaces → fitted via points ---------------------------------------------

/// A wrap surface of the source (OpenSim WrapEllipsoid / WrapCylinder), in its body's frame.
#[derive(Clone)]
struct WrapObj {
    body: String,
    rot: Rotation3<f64>,
    trans: V,
    shape: Shape,
    /// The active half (`quadrant`): axis index and sign; `None` for "all".
    side: Option<(usize, f64)>,
}

#[derive(Clone, Copy)]
enum Shape {
    /// Radii along the wrap frame's x, y, z.
    Ellipsoid(V),
    /// Radius; axis along the wrap frame's z (taken infinite: the source's 0.1 m cylinders
    /// are much longer than the span they act on).
    Cylinder(f64),
}

impl Shape {
    /// > 1 outside, < 1 inside, 1 on the surface.
    fn level(&self, p: V) -> f64 {
        match *self {
            Shape::Ellipsoid(a) => {
                ((p.x / a.x).powi(2) + (p.y / a.y).powi(2) + (p.z / a.z).powi(2)).sqrt()
            }
            Shape::Cylinder(r) => (p.x * p.x + p.y * p.y).sqrt() / r,
        }
    }
    /// The nearest surface point of an inside point `p` (for the ellipsoid: x_k = p_k a_k² /
    /// (a_k² + t) with t found by bisection so that the point is on the surface).
    fn project(&self, p: V) -> V {
        match *self {
            Shape::Ellipsoid(a) => {
                let at = |t: f64| {
                    V::new(
                        p.x * a.x * a.x / (a.x * a.x + t),
                        p.y * a.y * a.y / (a.y * a.y + t),
                        p.z * a.z * a.z / (a.z * a.z + t),
                    )
                };
                let amin = a.x.min(a.y).min(a.z);
                let (mut lo, mut hi) = (-amin * amin * (1.0 - 1e-12), 0.0);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if self.level(at(mid)) > 1.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let x = at(lo);
                x / self.level(x)
            }
            Shape::Cylinder(_) => {
                let k = self.level(p);
                V::new(p.x / k, p.y / k, p.z)
            }
        }
    }
}

/// Every WrapEllipsoid and WrapCylinder of the model, by name.
fn read_wraps(doc: &roxmltree::Document) -> HashMap<String, WrapObj> {
    let mut out = HashMap::new();
    for body in doc.descendants().filter(|n| n.has_tag_name("Body")) {
        let bname = body.attribute("name").unwrap_or("").to_string();
        for w in body
            .descendants()
            .filter(|n| n.has_tag_name("WrapEllipsoid") || n.has_tag_name("WrapCylinder"))
        {
            let shape = if w.has_tag_name("WrapEllipsoid") {
                Shape::Ellipsoid(parse_v(text(w, "dimensions").unwrap_or("0 0 0")))
            } else {
                Shape::Cylinder(
                    text(w, "radius")
                        .and_then(|r| r.trim().parse().ok())
                        .unwrap_or(0.0),
                )
            };
            let q = text(w, "quadrant").unwrap_or("all").trim();
            let side = match q.trim_start_matches(['+', '-']) {
                "x" => Some(0),
                "y" => Some(1),
                "z" => Some(2),
                _ => None,
            }
            .map(|k| (k, if q.starts_with('-') { -1.0 } else { 1.0 }));
            out.insert(
                w.attribute("name").unwrap_or("").to_string(),
                WrapObj {
                    body: bname.clone(),
                    rot: xyz_rotation(parse_v(text(w, "xyz_body_rotation").unwrap_or("0 0 0"))),
                    trans: parse_v(text(w, "translation").unwrap_or("0 0 0")),
                    shape,
                    side,
                },
            );
        }
    }
    out
}

/// Length of the shortest path from `p1` to `p2` (wrap frame) that stays outside the surface,
/// on its active half, wrapping only when the straight line enters it (as OpenSim does:
/// no wrap when either end is inside or the segment misses the surface). The taut string is
/// found by relaxation: 33 nodes started over the surface point nearest the segment (turned
/// to the active half), each repeatedly moved to the midpoint of its neighbours and pushed
/// back onto the surface when inside, until it no longer moves.
fn wrapped_length(s: &Shape, side: Option<(usize, f64)>, p1: V, p2: V) -> f64 {
    let straight = (p2 - p1).norm();
    if s.level(p1) < 1.0 || s.level(p2) < 1.0 {
        return straight;
    }
    let samples = 400;
    let (mut c, mut lmin) = (p1, f64::INFINITY);
    for i in 1..samples {
        let p = p1 + (p2 - p1) * (i as f64 / samples as f64);
        let l = s.level(p);
        if l < lmin {
            (c, lmin) = (p, l);
        }
    }
    if lmin >= 1.0 {
        return straight;
    }
    if c.norm() < 1e-9 {
        c.x = 1e-6;
    }
    let mut top = s.project(c);
    if let Some((k, sign)) = side {
        if top[k] * sign < 0.0 {
            top[k] = -top[k];
        }
    }
    top *= 1.01;
    let n = 33;
    let mut x: Vec<V> = (0..n)
        .map(|i| {
            let t = 2.0 * i as f64 / (n - 1) as f64;
            if t <= 1.0 {
                p1 + (top - p1) * t
            } else {
                top + (p2 - top) * (t - 1.0)
            }
        })
        .collect();
    let push = |p: V| if s.level(p) < 1.0 { s.project(p) } else { p };
    for p in x.iter_mut().take(n - 1).skip(1) {
        *p = push(*p);
    }
    let len = |x: &[V]| x.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>();
    let mut last = len(&x);
    for _ in 0..200 {
        for _ in 0..100 {
            for i in 1..n - 1 {
                x[i] = push((x[i - 1] + x[i + 1]) * 0.5);
            }
        }
        let l = len(&x);
        if (last - l).abs() < 1e-10 {
            break;
        }
        last = l;
    }
    last
}

/// The path length of source points with the given wrap surfaces acting on every span.
fn wrapped_path_length(o: &Osim, pts: &[(String, V)], wraps: &[&WrapObj]) -> f64 {
    let raw = |b: &str, p: V| {
        let (r, t) = o.bodies[b];
        r * p + t
    };
    pts.windows(2)
        .map(|w| {
            let (g1, g2) = (raw(&w[0].0, w[0].1), raw(&w[1].0, w[1].1));
            let mut l = (g2 - g1).norm();
            for wr in wraps {
                let (rb, tb) = o.bodies[&wr.body];
                let (r, t) = (rb * wr.rot, rb * wr.trans + tb);
                let (q1, q2) = (r.inverse() * (g1 - t), r.inverse() * (g2 - t));
                let lw = wrapped_length(&wr.shape, wr.side, q1, q2);
                if lw > l + 1e-12 {
                    l = lw;
                }
            }
            l
        })
        .sum()
}

/// Minimise `f` over R³ by Nelder–Mead from `x0` with initial steps `step`.
fn nelder_mead(f: &dyn Fn(V) -> f64, x0: V, step: f64) -> (V, f64) {
    let mut s: Vec<(V, f64)> = (0..4)
        .map(|i| {
            let mut x = x0;
            if i > 0 {
                x[i - 1] += step;
            }
            (x, f(x))
        })
        .collect();
    for _ in 0..3000 {
        s.sort_by(|a, b| a.1.total_cmp(&b.1));
        if (s[3].1 - s[0].1).abs() < 1e-16 && (s[3].0 - s[0].0).norm() < 1e-7 {
            break;
        }
        let c = (s[0].0 + s[1].0 + s[2].0) / 3.0;
        let xr = c + (c - s[3].0);
        let fr = f(xr);
        if fr < s[0].1 {
            let xe = c + (c - s[3].0) * 2.0;
            let fe = f(xe);
            s[3] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < s[2].1 {
            s[3] = (xr, fr);
        } else {
            let xc = c + (s[3].0 - c) * 0.5;
            let fc = f(xc);
            if fc < s[3].1 {
                s[3] = (xc, fc);
            } else {
                let b = s[0].0;
                for p in s.iter_mut().skip(1) {
                    p.0 = b + (p.0 - b) * 0.5;
                    p.1 = f(p.0);
                }
            }
        }
    }
    s.sort_by(|a, b| a.1.total_cmp(&b.1));
    s[0]
}

/// Weight of the full-extension moment arm in the elbow fits, in intervals: the standing
/// posture is where the model is defined and where the wraps act most.
const W0: f64 = 3.0;

/// Bodies on the distal side of the elbow.
const FOREARM_BODIES: [&str; 4] = ["ulna", "radius", "proximal_row", "hand"];
/// The elbow wrap surfaces of MoBL-ARMS (all on the humerus).
const ELBOW_WRAPS: [&str; 3] = ["Elbow_BIC_BRD", "TRI", "Elbow_PT_ECRL"];

/// Replace a MoBL arm muscle's elbow wrap surfaces (and elbow-conditional points) by one
/// fixed via point on the humerus, fitted by least squares to the source's own elbow moment
/// arm −dL/dq over elbow_flexion's range (13 angles, 12 interval moment arms, the source's
/// length with its elbow wraps acting, computed by [`wrapped_length`]) plus the source's
/// path length at full extension (so that the length ratios keep their meaning). Returns
/// `None` for muscles that do not cross the elbow.
fn fit_elbow(
    o: &Osim,
    wraps: &HashMap<String, WrapObj>,
    name: &str,
    fixed: &[(String, V)],
) -> Option<ElbowFit> {
    let m = o.muscle(name)?;
    let first_distal = fixed
        .iter()
        .position(|(b, _)| FOREARM_BODIES.contains(&b.as_str()))?;
    if first_distal == 0 || fixed[first_distal - 1].0 != "humerus" {
        return None;
    }
    let used: Vec<&WrapObj> = m
        .descendants()
        .filter(|n| n.has_tag_name("PathWrap"))
        .filter_map(|w| text(w, "wrap_object"))
        .filter(|w| ELBOW_WRAPS.contains(&w.trim()))
        .filter_map(|w| wraps.get(w.trim()))
        .collect();
    // Points that exist only over part of the elbow's range go: the via point stands for them.
    let cond: Vec<V> = m
        .descendants()
        .filter(|n| {
            n.has_tag_name("ConditionalPathPoint")
                && text(*n, "socket_coordinate").is_some_and(|c| c.ends_with("elbow_flexion"))
        })
        .map(|n| parse_v(text(n, "location").unwrap_or("0 0 0")))
        .collect();
    if used.is_empty() && cond.is_empty() {
        return None;
    }
    let c = "elbow_flexion";
    let (lo, hi) = o.ranges[c];
    let n = 13;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let posed: Vec<Osim> = grid.iter().map(|&q| Osim::new(o.doc, &[(c, q)])).collect();
    let truth: Vec<f64> = grid
        .iter()
        .zip(&posed)
        .map(|(&q, op)| {
            let pts = read_muscle(op, name, &HashMap::from([(c.to_string(), q)])).points;
            wrapped_path_length(op, &pts, &used)
        })
        .collect();
    let arms = |l: &[f64]| -> Vec<f64> {
        (0..n - 1)
            .map(|i| -(l[i + 1] - l[i]) / (grid[i + 1] - grid[i]))
            .collect()
    };
    let r_true = arms(&truth);
    // The moment arm at full extension (standing), where the wraps act most: forward
    // difference over 0.02 rad.
    let dq = 0.02;
    let ext = Osim::new(o.doc, &[(c, lo + dq)]);
    let ext_pts = read_muscle(&ext, name, &HashMap::from([(c.to_string(), lo + dq)])).points;
    let r0 = -(wrapped_path_length(&ext, &ext_pts, &used) - truth[0]) / dq;
    let base: Vec<(String, V)> = fixed
        .iter()
        .filter(|(_, p)| !cond.iter().any(|c| (c - p).norm() < 1e-12))
        .cloned()
        .collect();
    let at = base
        .iter()
        .position(|(b, _)| FOREARM_BODIES.contains(&b.as_str()))?;
    let with = |v: V| {
        let mut p = base.clone();
        p.insert(at, ("humerus".to_string(), v));
        p
    };
    let cost = |v: V| -> f64 {
        let pts = with(v);
        let l: Vec<f64> = posed.iter().map(|op| path_length(op, &pts)).collect();
        let r0_fit = -(path_length(&ext, &pts) - l[0]) / dq;
        let e: f64 = (arms(&l)
            .iter()
            .zip(&r_true)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            + W0 * (r0_fit - r0).powi(2))
            / ((n - 1) as f64 + W0);
        e + (l[0] - truth[0]).powi(2)
    };
    // Starts: the previous humerus point, the elbow-conditional points, and the elbow
    // wrap surfaces' centres pushed out by their size towards the active side.
    let mut starts = vec![base[at - 1].1];
    starts.extend(cond.iter().copied());
    for w in &used {
        let mut off = V::zeros();
        if let Some((k, s)) = w.side {
            off[k] = s * 0.02;
        }
        starts.push(w.trans + w.rot * off);
    }
    let (v, e) = starts
        .iter()
        .map(|&x0| nelder_mead(&cost, x0, 0.005))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let _ = e; // the cost includes the length term; the note reports the two parts apart
    let pts = with(v);
    let l: Vec<f64> = posed.iter().map(|op| path_length(op, &pts)).collect();
    let r_fit = arms(&l);
    let rms = rms_error(&r_fit, &r_true, n - 1);
    let what: Vec<&str> = m
        .descendants()
        .filter(|n| n.has_tag_name("PathWrap"))
        .filter_map(|w| text(w, "wrap_object"))
        .map(str::trim)
        .filter(|w| ELBOW_WRAPS.contains(w))
        .collect();
    let mut parts = Vec::new();
    if !what.is_empty() {
        parts.push(format!("elbow wrap surface {}", what.join(" + ")));
    }
    if !cond.is_empty() {
        parts.push("elbow-conditional points".to_string());
    }
    let replaced = parts.join(" and ");
    let note = format!(
        "path: {} replaced by a fixed humerus via point ({:.4} {:.4} {:.4} m in the source humerus), least-squares fit to the source's wrapped moment arm about elbow_flexion over [{lo:.2}, {hi:.2}] rad: RMS error {:.1} mm, length at extension {:+.1} mm; source moment arms (mm, 12 intervals) {}, fixed {}",
        replaced,
        v.x, v.y, v.z,
        rms * 1e3,
        (l[0] - truth[0]) * 1e3,
        mm(&r_true),
        mm(&r_fit)
    );
    Some(ElbowFit {
        points: pts,
        via: at,
        r0,
        grid,
        r_src: r_true,
        note,
    })
}

/// The source side of an elbow fit: the muscle's points with the fitted via point at index
/// `via`, the elbow angles and the source's wrapped moment arms over each interval (m).
struct ElbowFit {
    points: Vec<(String, V)>,
    via: usize,
    /// The source's moment arm at full extension, m.
    r0: f64,
    grid: Vec<f64>,
    r_src: Vec<f64>,
    note: String,
}

/// Refit the via point in bodyload's standing geometry: the per-segment similarities do not
/// keep the source's elbow carrying angle and sagittal alignment, which moves a short last
/// span relative to the elbow; so the via point (`lab[fit.via]`, right arm, lab at standing)
/// is moved by least squares until bodyload's own elbow moment arm (flexion about lab y at
/// the elbow centre, forearm and hand turned) equals the source's scaled by `scale`, with
/// the path length at standing kept. Returns a note with both moment-arm series.
fn refit_elbow_ours(ours: &Ours, lab: &mut [(String, V)], fit: &ElbowFit, scale: f64) -> String {
    let c = ours.centre("elbow_r");
    let turned = |seg: &str| seg == "forearm_r" || seg == "hand_r";
    let length = |pts: &[(String, V)], q: f64| -> f64 {
        // Flexion turns the forearm forwards: −q about +y (model convention).
        let r = Rotation3::from_axis_angle(&V::y_axis(), -q);
        let at = |(s, p): &(String, V)| if turned(s) { c + r * (p - c) } else { *p };
        lab_windows(pts).map(|(a, b)| (at(b) - at(a)).norm()).sum()
    };
    let n = fit.grid.len();
    let arms = |pts: &[(String, V)]| -> Vec<f64> {
        let l: Vec<f64> = fit.grid.iter().map(|&q| length(pts, q)).collect();
        (0..n - 1)
            .map(|i| -(l[i + 1] - l[i]) / (fit.grid[i + 1] - fit.grid[i]))
            .collect()
    };
    let target: Vec<f64> = fit.r_src.iter().map(|r| r * scale).collect();
    let l0 = length(lab, 0.0);
    let base = lab.to_vec();
    let cost = |v: V| -> f64 {
        let mut p = base.clone();
        p[fit.via].1 = v;
        let r0 = -(length(&p, 0.02) - length(&p, 0.0)) / 0.02;
        let e: f64 = (arms(&p)
            .iter()
            .zip(&target)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            + W0 * (r0 - fit.r0 * scale).powi(2))
            / ((n - 1) as f64 + W0);
        e + (length(&p, 0.0) - l0).powi(2)
    };
    let (v, _) = nelder_mead(&cost, lab[fit.via].1, 0.003);
    lab[fit.via].1 = v;
    let r = arms(lab);
    let rms = rms_error(&r, &target, n - 1);
    format!(
        "{}; at full extension {:.1} mm; refitted in bodyload's standing geometry to the source's moment arms × {scale:.3} (segment scale): RMS error {:.1} mm, length at standing {:+.1} mm; bodyload moment arms {}",
        fit.note,
        fit.r0 * 1e3,
        rms * 1e3,
        (length(lab, 0.0) - l0) * 1e3,
        mm(&r)
    )
}

fn lab_windows(pts: &[(String, V)]) -> impl Iterator<Item = (&(String, V), &(String, V))> {
    pts.windows(2).map(|w| (&w[0], &w[1]))
}

/// √(Σ (a − b)² / dof): the RMS error of a fitted moment-arm curve, m.
fn rms_error(a: &[f64], b: &[f64], dof: usize) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / dof as f64).sqrt()
}

/// A moment-arm curve in whole millimetres, space-separated (for the `estimated` notes).
fn mm(r: &[f64]) -> String {
    r.iter()
        .map(|x| format!("{:.0}", x * 1e3))
        .collect::<Vec<_>>()
        .join(" ")
}
