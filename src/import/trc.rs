//! OpenSim / Motion Analysis TRC marker files (PathFileType 4, tab-separated).
//!
//! Layout: line 1 `PathFileType 4 (X/Y/Z) name`; line 2 header keys (`DataRate CameraRate
//! NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames`); line 3 their
//! values; line 4 `Frame# Time` and the marker names (each over three columns); line 5
//! `X1 Y1 Z1 …`; then data rows `frame time x y z …`, where blank (or absent trailing) cells
//! mean a missing marker. Default axes: OpenSim's y up; lengths in the `Units` given.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;

use super::{metres_per_unit, note_conventions, parse_error, ImportOptions, UpAxis, MARKER_TOPIC};
use crate::recording::{MarkerTrack, Recording};
use crate::{Error, Result, Warning};

/// Cells of a tab-separated line with their 1-based starting columns (characters).
pub(crate) fn cells(line: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut col = 1;
    for cell in line.split('\t') {
        out.push((col, cell));
        col += cell.chars().count() + 1;
    }
    out
}

/// Parse a number cell, or a located error.
pub(crate) fn number(path: &Path, line: usize, col: usize, cell: &str) -> Result<f64> {
    let t = cell.trim();
    t.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| parse_error(path, line, col, format!("expected a number, found {t:?}")))
}

/// Times of a uniformly sampled file, written with few decimals (e.g. 0.017 at 60 Hz), are
/// regularised to `t0 + i·Δt` when every written time lies within Δt/4 of that grid; Δt is
/// `1/rate` when the file states a rate that fits, else `(t_last − t0)/(n − 1)`. Otherwise the
/// written times are kept. Returns the times and whether they were regularised.
pub(crate) fn regularise(times: &[f64], rate: Option<f64>) -> (Vec<f64>, bool) {
    let n = times.len();
    if n < 2 {
        return (times.to_vec(), false);
    }
    let t0 = times[0];
    let fits = |dt: f64| {
        dt > 0.0
            && times
                .iter()
                .enumerate()
                .all(|(i, &t)| (t - (t0 + i as f64 * dt)).abs() <= 0.25 * dt)
    };
    let span = (times[n - 1] - t0) / (n - 1) as f64;
    let dt = match rate.filter(|r| *r > 0.0).map(|r| 1.0 / r) {
        Some(dt) if fits(dt) => dt,
        _ if fits(span) => span,
        _ => return (times.to_vec(), false),
    };
    ((0..n).map(|i| t0 + i as f64 * dt).collect(), true)
}

/// Import a TRC file: markers only, in m, lab frame (z up).
pub fn import_trc(path: &Path, opts: &ImportOptions) -> Result<Recording> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    let line = |i: usize| -> Result<&str> {
        lines.get(i).copied().ok_or_else(|| {
            parse_error(
                path,
                i + 1,
                1,
                "file ends inside the TRC header (5 header lines expected)",
            )
        })
    };
    let l1 = line(0)?;
    if !l1.trim_start().starts_with("PathFileType") {
        return Err(parse_error(
            path,
            1,
            1,
            "not a TRC file: line 1 must start with PathFileType",
        ));
    }
    let keys = cells(line(1)?);
    let vals = cells(line(2)?);
    let mut header = BTreeMap::new();
    header.insert("PathFileType".to_string(), l1.to_string());
    let mut units_col = 1;
    for (k, (_, key)) in keys.iter().enumerate() {
        let key = key.trim();
        if key.is_empty() {
            continue;
        }
        let (col, v) = vals.get(k).copied().unwrap_or((1, ""));
        if key == "Units" {
            units_col = col;
        }
        header.insert(key.to_string(), v.trim().to_string());
    }
    let hnum = |k: &str| header.get(k).and_then(|v| v.parse::<f64>().ok());
    let rate = hnum("DataRate");
    let unit = header.get("Units").cloned().unwrap_or_default();
    let scale = match (opts.units, metres_per_unit(&unit)) {
        (Some(u), _) => u,
        (None, Some(u)) => u,
        (None, None) => {
            return Err(parse_error(
                path,
                3,
                units_col,
                format!(
                    "Units {unit:?} is not a length unit bodyload knows (mm, cm, m); give --units"
                ),
            ))
        }
    };
    let up = opts.up_axis.unwrap_or(UpAxis::Y);
    let to_lab = up.to_lab();

    let names: Vec<String> = cells(line(3)?)
        .into_iter()
        .skip(2)
        .map(|(_, c)| c.trim().to_string())
        .filter(|c| !c.is_empty())
        .collect();
    if names.is_empty() {
        return Err(parse_error(path, 4, 1, "no marker names on line 4"));
    }
    let nm = names.len();
    let mut warnings = Vec::new();
    if let Some(n) = hnum("NumMarkers") {
        if n as usize != nm {
            warnings.push(format!(
                "header NumMarkers {n} but line 4 names {nm} markers; using the names"
            ));
        }
    }
    let mut raw_times = Vec::new();
    let mut positions = Vec::new();
    for (i, l) in lines.iter().enumerate().skip(5) {
        if l.trim().is_empty() {
            continue;
        }
        let lineno = i + 1;
        let cs = cells(l);
        let (tcol, tcell) = cs.get(1).copied().ok_or_else(|| {
            parse_error(
                path,
                lineno,
                1,
                "a data row needs a frame number and a time",
            )
        })?;
        raw_times.push(number(path, lineno, tcol, tcell)?);
        for m in 0..nm {
            let mut v = [f64::NAN; 3];
            let mut present = 0;
            for (k, slot) in v.iter_mut().enumerate() {
                if let Some(&(col, cell)) = cs.get(2 + 3 * m + k) {
                    if !cell.trim().is_empty() {
                        *slot = number(path, lineno, col, cell)?;
                        present += 1;
                    }
                }
            }
            positions.push(if present == 3 {
                to_lab * Vector3::from(v) * scale
            } else {
                Vector3::repeat(f64::NAN)
            });
        }
        if cs.len() > 2 + 3 * nm && cs[2 + 3 * nm..].iter().any(|(_, c)| !c.trim().is_empty()) {
            let (col, _) = cs[2 + 3 * nm];
            return Err(parse_error(
                path,
                lineno,
                col,
                format!("more values than the {nm} markers named on line 4 have"),
            ));
        }
    }
    if raw_times.is_empty() {
        return Err(Error::EmptyRecording {
            path: path.to_path_buf(),
            what: "the TRC file has no data rows".into(),
        });
    }
    if let Some(w) = raw_times
        .windows(2)
        .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(Error::BadTimestamps {
            path: path.to_path_buf(),
            topic: MARKER_TOPIC.into(),
            time_s: raw_times[w + 1],
            what: format!(
                "data row {} does not come after the previous one in time",
                w + 2
            ),
        });
    }
    if let Some(n) = hnum("NumFrames") {
        if n as usize != raw_times.len() {
            warnings.push(format!(
                "header NumFrames {n} but {} data rows",
                raw_times.len()
            ));
        }
    }
    let (times, regular) = regularise(&raw_times, rate);
    header.insert("times_regularised".into(), regular.to_string());
    let mut rec = Recording {
        source: path.display().to_string(),
        markers: Some(MarkerTrack {
            topic: MARKER_TOPIC.into(),
            names,
            times,
            positions,
        }),
        ..Default::default()
    };
    rec.warnings = warnings
        .into_iter()
        .map(|message| Warning {
            topic: Some(MARKER_TOPIC.into()),
            time_s: None,
            message: format!("{}: {message}", path.display()),
        })
        .collect();
    rec.metadata.insert("trc.header".into(), header);
    note_conventions(&mut rec, "trc", up, scale);
    Ok(rec)
}

/// Write the markers of `rec` as a TRC file (OpenSim convention: y up, mm), every value in
/// the shortest form that reads back to the same f64. Missing markers are blank cells.
pub fn write_trc(path: &Path, rec: &Recording) -> Result<()> {
    let m = rec.markers.as_ref().ok_or_else(|| Error::EmptyRecording {
        path: path.to_path_buf(),
        what: "the recording has no markers to write".into(),
    })?;
    let from_lab = UpAxis::Y.to_lab().transpose();
    let n = m.n_frames();
    let rate = if n > 1 {
        (n - 1) as f64 / (m.times[n - 1] - m.times[0])
    } else {
        0.0
    };
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut s = String::new();
    let _ = writeln!(s, "PathFileType\t4\t(X/Y/Z)\t{name}");
    let _ = writeln!(s, "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames");
    let _ = writeln!(
        s,
        "{rate}\t{rate}\t{n}\t{}\tmm\t{rate}\t1\t{n}",
        m.n_markers()
    );
    s.push_str("Frame#\tTime");
    for nm in &m.names {
        let _ = write!(s, "\t{nm}\t\t");
    }
    s.push_str("\n\t");
    for k in 1..=m.n_markers() {
        let _ = write!(s, "\tX{k}\tY{k}\tZ{k}");
    }
    s.push_str("\n\n");
    for f in 0..n {
        let _ = write!(s, "{}\t{}", f + 1, m.times[f]);
        for k in 0..m.n_markers() {
            match m.get(f, k) {
                Some(p) => {
                    let q = from_lab * p * 1000.0;
                    let _ = write!(s, "\t{}\t{}\t{}", q.x, q.y, q.z);
                }
                None => s.push_str("\t\t\t"),
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}
