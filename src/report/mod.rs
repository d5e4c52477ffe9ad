//! `bodyload report`: plots of a bodyload output (issue 7, item 3) as one self-contained
//! HTML file with inline SVG, or as SVG files.
//!
//! Plots, each when its channel is present: the main joint torques over time, and over the
//! gait cycle when heel strikes are detectable from the plates; the main leg muscle tensions
//! as in the paper's Fig. 4; the metabolic energy rate and its running integral; the quality
//! channels (residual wrench, reserve torques, marker fit error). Data come through the crate's
//! own reader ([`crate::io::read_series`]); drawing is `plotters`' SVG backend.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::io::{ChannelSeries, OutputSeries, ProvenanceView};
use crate::{Error, Result};

/// Output format of `bodyload report`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// One HTML file, plots inline as SVG, no external resources.
    Html,
    /// One SVG file per plot, `<stem>-<plot>.svg` beside the output path.
    Svg,
}

impl std::str::FromStr for Format {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "html" => Ok(Format::Html),
            "svg" => Ok(Format::Svg),
            "png" => Err(Error::BadOption(
                "--format png is not available: plotters' bitmap text needs its ttf feature \
                 (font-kit and the system's fontconfig/freetype); use --format svg and convert \
                 (e.g. rsvg-convert), or --format html"
                    .into(),
            )),
            other => Err(Error::BadOption(format!(
                "--format {other:?}: choose html or svg"
            ))),
        }
    }
}

/// One plot of a report.
#[derive(Debug, Clone)]
pub struct Plot {
    /// File-name-safe id, e.g. `joint-torque`.
    pub id: String,
    pub title: String,
    /// Names of the series drawn (legend entries).
    pub series: Vec<String>,
    /// The SVG document.
    pub svg: String,
}

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Report {
    /// The output file reported on.
    pub file: String,
    pub provenance: Option<ProvenanceView>,
    pub plots: Vec<Plot>,
    /// What could not be plotted and why (missing channels), and reading warnings.
    pub notes: Vec<String>,
}

/// Joints whose flexion torques are the "main joint torques".
const MAIN_JOINTS: [&str; 6] = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"];
/// The principal walking muscles of Fig. 4 (right leg names; `_l` for the left).
const FIG4_MUSCLES: [&str; 9] = [
    "glut_max2",
    "glut_med2",
    "iliacus",
    "rect_fem",
    "vas_lat",
    "bifemlh",
    "med_gas",
    "soleus",
    "tib_ant",
];
/// Plate load below which a plate counts as unloaded when only `/plates/conditioned` is
/// there, N (the `process` default threshold).
const LOAD_THRESHOLD: f64 = 20.0;

const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

type Series = (String, Vec<(f64, f64)>);

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::BadOption(format!("drawing a plot: {e}"))
}

/// An SVG line chart of `series` (NaN values break a line).
pub fn line_chart(title: &str, x_desc: &str, y_desc: &str, series: &[Series]) -> Result<String> {
    let finite = || {
        series
            .iter()
            .flat_map(|(_, p)| p.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in finite() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 <= 0.0 {
        x1 = x0 + 1.0;
    }
    let pad = if y1 > y0 { 0.05 * (y1 - y0) } else { 1.0 };
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (880, 380)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        for (i, (name, points)) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let style = ShapeStyle::from(&colour).stroke_width(2);
            let mut labelled = false;
            for run in points
                .split(|(x, y)| !(x.is_finite() && y.is_finite()))
                .filter(|r| !r.is_empty())
            {
                let drawn = chart
                    .draw_series(LineSeries::new(run.iter().copied(), style))
                    .map_err(plot_err)?;
                if !labelled {
                    drawn
                        .label(name.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                    labelled = true;
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// A heel strike: a foot's first loaded frame after an unloaded one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeelStrike {
    /// `'r'` or `'l'` when the plate's segment names a side, else `'?'`.
    pub side: char,
    /// Time, s since the file's first message.
    pub time: f64,
}

/// Heel strikes from `/plates/load` (a plate `loaded` with a foot segment of a side, after no
/// plate loaded that side's foot), else from `/plates/conditioned` (a plate's |force.z| rising
/// through [`LOAD_THRESHOLD`], side unknown).
pub fn heel_strikes(data: &OutputSeries) -> Vec<HeelStrike> {
    let mut out = Vec::new();
    if let Some(s) = data.channels.get(crate::channels::PLATE_LOADS) {
        let plates: Vec<String> = s
            .texts
            .iter()
            .filter_map(|(f, _)| f.strip_suffix(".loaded").map(str::to_string))
            .collect();
        for side in ['r', 'l'] {
            let suffix = format!("_{side}");
            let on = |k: usize| {
                plates.iter().any(|p| {
                    let loaded = s.text(&format!("{p}.loaded")).and_then(|v| v[k].as_deref());
                    let seg = s
                        .text(&format!("{p}.segment"))
                        .and_then(|v| v[k].as_deref());
                    loaded == Some("true") && seg.is_some_and(|g| g.ends_with(&suffix))
                })
            };
            for k in 1..s.times_s.len() {
                if on(k) && !on(k - 1) {
                    out.push(HeelStrike {
                        side,
                        time: s.times_s[k],
                    });
                }
            }
        }
        if !out.is_empty() {
            out.sort_by(|a, b| a.time.total_cmp(&b.time));
            return out;
        }
    }
    if let Some(s) = data.channels.get(crate::channels::CONDITIONED_PLATES) {
        for (_, v) in s.numbers.iter().filter(|(f, _)| f.ends_with(".force.z")) {
            for k in 1..v.len() {
                if v[k].abs() >= LOAD_THRESHOLD && v[k - 1].abs() < LOAD_THRESHOLD {
                    out.push(HeelStrike {
                        side: '?',
                        time: s.times_s[k],
                    });
                }
            }
        }
        out.sort_by(|a, b| a.time.total_cmp(&b.time));
    }
    out
}

/// Gait cycles (start, end), s, of a side: between consecutive heel strikes of that side.
pub fn cycles(strikes: &[HeelStrike], side: char) -> Vec<(f64, f64)> {
    let t: Vec<f64> = strikes
        .iter()
        .filter(|h| h.side == side)
        .map(|h| h.time)
        .collect();
    t.windows(2).map(|w| (w[0], w[1])).collect()
}

/// `field` of `ch` as (time, value) points.
fn over_time(ch: &ChannelSeries, field: &str) -> Option<Vec<(f64, f64)>> {
    let v = ch.number(field)?;
    Some(ch.times_s.iter().copied().zip(v.iter().copied()).collect())
}

/// `field` of `ch` within a cycle, as (% of cycle, value) points.
fn over_cycle(ch: &ChannelSeries, field: &str, (a, b): (f64, f64)) -> Option<Vec<(f64, f64)>> {
    let v = ch.number(field)?;
    Some(
        ch.times_s
            .iter()
            .zip(v)
            .filter(|(t, _)| **t >= a && **t <= b)
            .map(|(t, y)| (100.0 * (t - a) / (b - a), *y))
            .collect(),
    )
}

impl Report {
    fn add(&mut self, id: &str, title: &str, x: &str, y: &str, series: Vec<Series>) -> Result<()> {
        if series.is_empty() {
            return Ok(());
        }
        let svg = line_chart(title, x, y, &series)?;
        self.plots.push(Plot {
            id: id.to_string(),
            title: title.to_string(),
            series: series.into_iter().map(|(n, _)| n).collect(),
            svg,
        });
        Ok(())
    }
}

/// Build the report of the output `path`.
pub fn build(path: &Path) -> Result<Report> {
    let data = crate::io::read_series(path, &|t| {
        t.starts_with("/joint/")
            || t.starts_with("/muscle/tension")
            || t.starts_with("/energy/")
            || t.starts_with("/quality/")
            || t.starts_with("/plates/")
            || t.starts_with("/markers/fitted")
    })?;
    let mut r = Report {
        file: path.display().to_string(),
        provenance: data.provenance.clone(),
        plots: Vec::new(),
        notes: data.warnings.iter().map(|w| w.to_string()).collect(),
    };
    let strikes = heel_strikes(&data);
    let side_cycles: Vec<(char, Vec<(f64, f64)>)> = ['r', 'l', '?']
        .into_iter()
        .map(|s| (s, cycles(&strikes, s)))
        .filter(|(_, c)| !c.is_empty())
        .collect();

    // Joint torques.
    match data.channels.get(crate::channels::JOINT_TORQUE) {
        Some(ch) => {
            let series: Vec<Series> = MAIN_JOINTS
                .iter()
                .filter_map(|j| {
                    let f = format!("{j}.flexion");
                    over_time(ch, &f).map(|p| (f, p))
                })
                .collect();
            r.add(
                "joint-torque",
                "Joint torques (flexion axis), /joint/torque",
                "time (s)",
                "torque (N·m)",
                series,
            )?;
            for (side, cyc) in &side_cycles {
                let joints: Vec<&str> = MAIN_JOINTS
                    .iter()
                    .copied()
                    .filter(|j| *side == '?' || j.ends_with(&format!("_{side}")))
                    .collect();
                let mut series = Vec::new();
                for j in &joints {
                    let f = format!("{j}.flexion");
                    // Cycles one after another as one series per joint (NaN breaks between).
                    let mut pts = Vec::new();
                    for &c in cyc {
                        if let Some(p) = over_cycle(ch, &f, c) {
                            pts.extend(p);
                            pts.push((f64::NAN, f64::NAN));
                        }
                    }
                    if !pts.is_empty() {
                        series.push((f, pts));
                    }
                }
                let which = match side {
                    'r' => "right heel strike",
                    'l' => "left heel strike",
                    _ => "plate heel strike",
                };
                r.add(
                    &format!(
                        "joint-torque-cycle-{}",
                        if *side == '?' { 'x' } else { *side }
                    ),
                    &format!(
                        "Joint torques over the gait cycle ({} cycle{} from {which})",
                        cyc.len(),
                        if cyc.len() == 1 { "" } else { "s" }
                    ),
                    "gait cycle (%)",
                    "torque (N·m)",
                    series,
                )?;
            }
            if side_cycles.is_empty() {
                r.notes.push(
                    "no gait cycle plot: fewer than two heel strikes of one foot on the plates"
                        .into(),
                );
            }
        }
        None => r
            .notes
            .push("no /joint/torque channel: no joint torque plot".into()),
    }

    // Muscle tensions (Fig. 4).
    match data.channels.get(crate::channels::MUSCLE_TENSION) {
        Some(ch) => {
            let side = if FIG4_MUSCLES
                .iter()
                .any(|m| ch.number(&format!("{m}_r")).is_some())
            {
                "r"
            } else {
                "l"
            };
            let names: Vec<String> = FIG4_MUSCLES
                .iter()
                .map(|m| format!("{m}_{side}"))
                .filter(|m| ch.number(m).is_some())
                .collect();
            let cyc = side_cycles
                .iter()
                .find(|(s, _)| s.to_string() == side)
                .and_then(|(_, c)| c.first().copied());
            let series: Vec<Series> = names
                .iter()
                .filter_map(|m| match cyc {
                    Some(c) => over_cycle(ch, m, c).map(|p| (m.clone(), p)),
                    None => over_time(ch, m).map(|p| (m.clone(), p)),
                })
                .collect();
            let (title, x) = match cyc {
                Some(_) => (
                    "Main muscle tensions over one gait cycle (as Fig. 4), /muscle/tension",
                    "gait cycle (%)",
                ),
                None => (
                    "Main muscle tensions (as Fig. 4), /muscle/tension",
                    "time (s)",
                ),
            };
            r.add("muscle-tension", title, x, "tension (N)", series)?;
        }
        None => r.notes.push(
            "no /muscle/tension channel (processed with --recruitment off): no muscle tension plot"
                .into(),
        ),
    }

    // Energy.
    match data.channels.get(crate::channels::ENERGY) {
        Some(ch) => {
            let rate: Vec<Series> = ["rate.total", "rate.muscles", "rate.basal"]
                .iter()
                .filter_map(|f| over_time(ch, f).map(|p| (f.to_string(), p)))
                .collect();
            r.add(
                "energy-rate",
                "Metabolic energy rate, /energy/metabolic",
                "time (s)",
                "rate (W)",
                rate,
            )?;
            let cum: Vec<Series> = over_time(ch, "cumulative.total")
                .map(|p| vec![("cumulative.total".to_string(), p)])
                .unwrap_or_default();
            r.add(
                "energy-cumulative",
                "Cumulative metabolic energy, /energy/metabolic",
                "time (s)",
                "energy (J)",
                cum,
            )?;
        }
        None => r
            .notes
            .push("no /energy/metabolic channel: no energy plot".into()),
    }

    // Quality.
    if let Some(ch) = data.channels.get(crate::channels::QUALITY_DYNAMICS) {
        let series: Vec<Series> = ["residual.force_bw", "residual.moment_bwh"]
            .iter()
            .filter_map(|f| over_time(ch, f).map(|p| (f.to_string(), p)))
            .collect();
        r.add(
            "quality-residual",
            "Residual (force / body weight, moment / (body weight × stature)), /quality/dynamics",
            "time (s)",
            "relative",
            series,
        )?;
    }
    if let Some(ch) = data.channels.get(crate::channels::QUALITY_RECRUITMENT) {
        // Per group: the largest |reserve torque| over its degrees of freedom, each frame.
        let mut groups: Vec<String> = ch
            .numbers
            .iter()
            .filter_map(|(f, _)| f.split_once(".reserve.").map(|(g, _)| g.to_string()))
            .collect();
        groups.dedup();
        let series: Vec<Series> = groups
            .iter()
            .map(|g| {
                let prefix = format!("{g}.reserve.");
                let cols: Vec<&[f64]> = ch
                    .numbers
                    .iter()
                    .filter(|(f, _)| f.starts_with(&prefix))
                    .map(|(_, v)| v.as_slice())
                    .collect();
                let pts = ch
                    .times_s
                    .iter()
                    .enumerate()
                    .map(|(k, t)| (*t, cols.iter().map(|c| c[k].abs()).fold(0.0, f64::max)))
                    .collect();
                (format!("{g} max |reserve|"), pts)
            })
            .collect();
        r.add(
            "quality-reserve",
            "Reserve torques per chain group, /quality/recruitment",
            "time (s)",
            "torque (N·m)",
            series,
        )?;
    }
    let marker_error: Vec<Series> = data
        .channels
        .values()
        .filter(|c| c.topic.starts_with("/quality/") || c.topic.starts_with("/markers/fitted"))
        .flat_map(|c| {
            // Whole-frame error summaries (`rms_error`, `marker_error.max`), not per marker.
            c.numbers
                .iter()
                .filter(|(f, _)| f.contains("error") && f.matches('.').count() <= 1)
                .map(|(f, v)| {
                    (
                        format!("{}.{f}", c.topic),
                        c.times_s.iter().copied().zip(v.iter().copied()).collect(),
                    )
                })
                .collect::<Vec<Series>>()
        })
        .collect();
    r.add(
        "quality-marker-error",
        "Marker fit error",
        "time (s)",
        "error (m)",
        marker_error,
    )?;
    Ok(r)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl Report {
    /// The report as one self-contained HTML (well-formed XML, so it parses as XHTML too).
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        h.push_str("<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n");
        h.push_str(&format!(
            "<title>bodyload report: {}</title>\n",
            escape(&self.file)
        ));
        h.push_str("<style>body{font-family:sans-serif;max-width:920px;margin:2em auto;color:#222}table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}figure{margin:1.5em 0}figcaption{font-weight:bold}</style>\n</head>\n<body>\n");
        h.push_str(&format!(
            "<h1>bodyload report</h1>\n<p>File: <code>{}</code></p>\n",
            escape(&self.file)
        ));
        if let Some(p) = &self.provenance {
            let o = |v: &Option<String>| escape(v.as_deref().unwrap_or("-"));
            h.push_str("<h2>Provenance</h2>\n<table id=\"provenance\">\n");
            for (k, v) in [
                ("bodyload version", o(&p.bodyload_version)),
                ("model variant", o(&p.model_variant)),
                ("model hash", o(&p.model_hash)),
                ("input", o(&p.input_file)),
            ] {
                h.push_str(&format!("<tr><th>{k}</th><td>{v}</td></tr>\n"));
            }
            for (k, v) in &p.options {
                h.push_str(&format!(
                    "<tr><th>{}</th><td>{}</td></tr>\n",
                    escape(k),
                    escape(v)
                ));
            }
            h.push_str("</table>\n");
        }
        h.push_str("<h2>Plots</h2>\n");
        for p in &self.plots {
            let svg = p.svg.trim_start_matches(|c: char| c != '<').trim_start();
            let svg = match svg.strip_prefix("<?xml") {
                Some(rest) => rest.split_once("?>").map(|(_, s)| s).unwrap_or(rest),
                None => svg,
            };
            h.push_str(&format!(
                "<figure id=\"plot-{}\" data-series=\"{}\">\n<figcaption>{}</figcaption>\n{}\n</figure>\n",
                escape(&p.id),
                escape(&p.series.join(";")),
                escape(&p.title),
                svg.trim()
            ));
        }
        if !self.notes.is_empty() {
            h.push_str("<h2>Notes</h2>\n<ul>\n");
            for n in &self.notes {
                h.push_str(&format!("<li>{}</li>\n", escape(n)));
            }
            h.push_str("</ul>\n");
        }
        h.push_str("</body>\n</html>\n");
        h
    }
}

/// `bodyload report`: write the report of `input` to `output` (HTML) or beside it (one SVG
/// per plot). Returns the files written.
pub fn write_report(input: &Path, output: &Path, format: Format) -> Result<Vec<PathBuf>> {
    let r = build(input)?;
    let write = |p: &Path, text: &str| std::fs::write(p, text).map_err(|e| Error::io(p, e));
    match format {
        Format::Html => {
            write(output, &r.to_html())?;
            Ok(vec![output.to_path_buf()])
        }
        Format::Svg => {
            let stem = output
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "report".into());
            let dir = output.parent().unwrap_or(Path::new(""));
            let mut files = Vec::new();
            for p in &r.plots {
                let f = dir.join(format!("{stem}-{}.svg", p.id));
                write(&f, &p.svg)?;
                files.push(f);
            }
            Ok(files)
        }
    }
}
