//! OpenSim MOT/STO ground-reaction files, their external-loads XML, and TRC + MOT import.
//!
//! A MOT file: a name line, `key=value` lines (`version`, `nRows`, `nColumns`, `inDegrees`),
//! `endheader`, a line of column names, then rows of numbers (tabs or spaces). OpenSim GRF
//! columns come in sets: `{id}force_vx|vy|vz` (force), `{id}force_px|py|pz` (point of
//! application), `{id}torque_x|y|z` (a torque applied with it, usually only the free moment
//! about the vertical), several sets told apart by prefixes (`ground_force_v…`,
//! `1_ground_force_v…`). The external-loads XML names, per `ExternalForce`, the identifiers of
//! its three column groups and the body it is applied to; without it, sets are formed from
//! every column ending in `force_vx`.
//!
//! **Representation.** OpenSim forces are already applied *to the body* (ground reaction);
//! forces and points are expressed in ground (the only case supported). Each set becomes a
//! *virtual plate*: its frame is the lab frame at the lab origin, so its track is the wrench
//! about the lab origin, M = p × F + T (lab frame, z up); its corners span the loaded points
//! (|F| > 20 N) ± 5 cm at their median height (see
//! [`super::force_plate::virtual_plate`]). The centre of pressure is recovered exactly by
//! solving that relation on the plate's plane, which is how [`write_mot`] writes it back.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;

use super::force_plate::{cop_on_plane, virtual_plate};
use super::trc::{import_trc, number, regularise};
use super::{parse_error, plate_topic, ImportOptions, UpAxis};
use crate::recording::{PlateTrack, Recording};
use crate::{Error, Result, Warning};

/// One force set of a MOT file: identifiers of its force, point and torque columns.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceSet {
    /// Plate id given to it (the XML's ExternalForce name, else the column prefix).
    pub id: String,
    /// The body it is applied to, if the XML says.
    pub body: Option<String>,
    pub force: String,
    pub point: String,
    pub torque: String,
}

/// Read the `ExternalForce` entries of an OpenSim external-loads XML.
pub fn read_external_loads(path: &Path) -> Result<Vec<ForceSet>> {
    use quick_xml::events::Event;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut reader = quick_xml::reader::Reader::from_str(&text);
    reader.config_mut().trim_text(true);
    let locate = |pos: u64| {
        let upto = &text[..(pos as usize).min(text.len())];
        let line = upto.matches('\n').count() + 1;
        let col = upto.len() - upto.rfind('\n').map_or(0, |i| i + 1) + 1;
        (line, col)
    };
    let mut sets = Vec::new();
    let mut current: Option<BTreeMap<String, String>> = None;
    let mut stack: Vec<String> = Vec::new();
    loop {
        let ev = reader.read_event().map_err(|e| {
            let (l, c) = locate(reader.error_position());
            parse_error(path, l, c, format!("XML: {e}"))
        })?;
        match ev {
            Event::Start(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).to_string();
                if name == "ExternalForce" {
                    let mut m = BTreeMap::new();
                    for a in e.attributes().flatten() {
                        if a.key.as_ref() == b"name" {
                            m.insert("name".into(), String::from_utf8_lossy(&a.value).to_string());
                        }
                    }
                    current = Some(m);
                }
                stack.push(name);
            }
            Event::Text(t) => {
                if let (Some(m), Some(tag)) = (current.as_mut(), stack.last()) {
                    let v = t.decode().map(|c| c.trim().to_string()).unwrap_or_default();
                    m.insert(tag.clone(), v);
                }
            }
            Event::End(e) => {
                stack.pop();
                if e.name().as_ref() == b"ExternalForce" {
                    if let Some(m) = current.take() {
                        let (line, col) = locate(reader.buffer_position());
                        let get = |k: &str| m.get(k).cloned().unwrap_or_default();
                        if get("isDisabled").eq_ignore_ascii_case("true") {
                            continue;
                        }
                        for k in ["force_expressed_in_body", "point_expressed_in_body"] {
                            let b = get(k);
                            if !b.is_empty() && b != "ground" {
                                return Err(parse_error(path, line, col, format!(
                                    "{k} is {b:?}; bodyload imports forces and points expressed in ground only"
                                )));
                            }
                        }
                        if get("force_identifier").is_empty() {
                            return Err(parse_error(
                                path,
                                line,
                                col,
                                "ExternalForce without force_identifier",
                            ));
                        }
                        sets.push(ForceSet {
                            id: m
                                .get("name")
                                .cloned()
                                .unwrap_or_else(|| format!("force{}", sets.len() + 1)),
                            body: m.get("applied_to_body").cloned().filter(|b| !b.is_empty()),
                            force: get("force_identifier"),
                            point: get("point_identifier"),
                            torque: get("torque_identifier"),
                        });
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(sets)
}

/// Force sets from the column names alone: every `…force_vx` column starts one.
pub fn sets_from_columns(columns: &[String]) -> Vec<ForceSet> {
    columns
        .iter()
        .filter_map(|c| c.strip_suffix("force_vx").map(|p| p.to_string()))
        .map(|prefix| {
            let id = prefix.trim_end_matches('_');
            ForceSet {
                id: if id.is_empty() {
                    "force".into()
                } else {
                    id.to_string()
                },
                body: None,
                force: format!("{prefix}force_v"),
                point: format!("{prefix}force_p"),
                torque: format!("{prefix}torque_"),
            }
        })
        .collect()
}

/// A MOT file read as columns.
struct Mot {
    header: BTreeMap<String, String>,
    columns: Vec<String>,
    header_line: usize,
    rows: Vec<Vec<f64>>,
}

fn read_mot(path: &Path) -> Result<Mot> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    let end = lines
        .iter()
        .position(|l| l.trim().eq_ignore_ascii_case("endheader"))
        .ok_or_else(|| {
            parse_error(
                path,
                lines.len().max(1),
                1,
                "no endheader line: not a MOT/STO file",
            )
        })?;
    let mut header = BTreeMap::new();
    for (i, l) in lines[..end].iter().enumerate() {
        match l.split_once('=') {
            Some((k, v)) => {
                header.insert(k.trim().to_string(), v.trim().to_string());
            }
            None if i == 0 => {
                header.insert("name".into(), l.trim().to_string());
            }
            None => {}
        }
    }
    let header_line = end + 2;
    let columns: Vec<String> = lines
        .get(end + 1)
        .ok_or_else(|| parse_error(path, header_line, 1, "no column names after endheader"))?
        .split(['\t', ' '])
        .map(|c| c.trim().to_string())
        .filter(|c| !c.is_empty())
        .collect();
    let mut rows = Vec::new();
    for (i, l) in lines.iter().enumerate().skip(end + 2) {
        if l.trim().is_empty() {
            continue;
        }
        let lineno = i + 1;
        let mut row = Vec::with_capacity(columns.len());
        // Tabs or runs of spaces separate cells; columns are located by character offset.
        let mut col = 1;
        for piece in l.split('\t') {
            let mut off = 0;
            for word in piece.split(' ') {
                if !word.is_empty() {
                    row.push(number(path, lineno, col + off, word)?);
                }
                off += word.chars().count() + 1;
            }
            col += piece.chars().count() + 1;
        }
        if row.len() != columns.len() {
            return Err(parse_error(
                path,
                lineno,
                1,
                format!(
                    "{} values but {} column names (line {header_line})",
                    row.len(),
                    columns.len()
                ),
            ));
        }
        rows.push(row);
    }
    Ok(Mot {
        header,
        columns,
        header_line,
        rows,
    })
}

/// Import markers from a TRC and ground reactions from an OpenSim MOT (optionally with its
/// external-loads XML) into one recording. Both default to OpenSim's y up; points are in m
/// unless `opts.units` says otherwise.
pub fn import_trc_mot(
    trc: &Path,
    mot: &Path,
    external_loads_xml: Option<&Path>,
    opts: &ImportOptions,
) -> Result<Recording> {
    let mut rec = import_trc(trc, opts)?;
    let m = read_mot(mot)?;
    let sets = match external_loads_xml {
        Some(x) => read_external_loads(x)?,
        None => sets_from_columns(&m.columns),
    };
    if sets.is_empty() {
        return Err(parse_error(
            mot,
            m.header_line,
            1,
            "no ground-reaction columns (…force_vx) found; give the external-loads XML",
        ));
    }
    let up = opts.up_axis.unwrap_or(UpAxis::Y);
    let to_lab = up.to_lab();
    let point_scale = opts.units.unwrap_or(1.0);
    let col = |name: &str| m.columns.iter().position(|c| c == name);
    let time_col = col("time")
        .or_else(|| col("Time"))
        .ok_or_else(|| parse_error(mot, m.header_line, 1, "no time column"))?;
    let raw_times: Vec<f64> = m.rows.iter().map(|r| r[time_col]).collect();
    if let Some(w) = raw_times
        .windows(2)
        .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(Error::BadTimestamps {
            path: mot.to_path_buf(),
            topic: "ground reactions".into(),
            time_s: raw_times[w + 1],
            what: format!("row {} does not come after the previous one in time", w + 2),
        });
    }
    let (times, regular) = regularise(&raw_times, None);
    let mut ext = BTreeMap::new();
    let triple = |ident: &str, required: bool| -> Result<Option<[usize; 3]>> {
        let idx: Vec<Option<usize>> = ["x", "y", "z"]
            .iter()
            .map(|a| col(&format!("{ident}{a}")))
            .collect();
        match (idx[0], idx[1], idx[2]) {
            (Some(a), Some(b), Some(c)) => Ok(Some([a, b, c])),
            _ if !required && idx.iter().all(|i| i.is_none()) => Ok(None),
            _ => Err(parse_error(
                mot,
                m.header_line,
                1,
                format!("columns {ident}x, {ident}y, {ident}z are not all present"),
            )),
        }
    };
    for set in &sets {
        let f = triple(&set.force, true)?.unwrap_or_default();
        let p = if set.point.is_empty() {
            None
        } else {
            triple(&set.point, false)?
        };
        let t = if set.torque.is_empty() {
            None
        } else {
            triple(&set.torque, false)?
        };
        let v = |row: &[f64], ix: Option<[usize; 3]>| {
            ix.map_or(Vector3::zeros(), |[a, b, c]| {
                Vector3::new(row[a], row[b], row[c])
            })
        };
        let mut force = Vec::with_capacity(m.rows.len());
        let mut moment = Vec::with_capacity(m.rows.len());
        let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
        let mut heights = Vec::new();
        for row in &m.rows {
            let fl = to_lab * v(row, Some(f));
            let pl = to_lab * v(row, p) * point_scale;
            let tl = to_lab * v(row, t);
            force.push(fl);
            moment.push(pl.cross(&fl) + tl);
            if fl.norm() > 20.0 && p.is_some() {
                lo = lo.inf(&pl);
                hi = hi.sup(&pl);
                heights.push(pl.z);
            }
        }
        heights.sort_by(f64::total_cmp);
        let (lo, hi, h) = if heights.is_empty() {
            (Vector3::zeros(), Vector3::zeros(), 0.0)
        } else {
            (lo, hi, heights[heights.len() / 2])
        };
        rec.plates.push(PlateTrack {
            topic: plate_topic(&set.id),
            plate: set.id.clone(),
            times: times.clone(),
            force,
            moment,
        });
        let mut geometry = virtual_plate(&set.id, lo, hi, h, 0.05);
        // The external-loads XML names the body each force set acts on; a known OpenSim foot
        // body fixes the load to bodyload's foot (each set is one foot's reaction already).
        geometry.segment = set.body.as_deref().and_then(opensim_body_segment);
        rec.plate_geometry.push(geometry);
        if let Some(b) = &set.body {
            ext.insert(format!("{}.applied_to_body", set.id), b.clone());
        }
        ext.insert(
            format!("{}.columns", set.id),
            format!("{}xyz {}xyz {}xyz", set.force, set.point, set.torque),
        );
    }
    let mut header = m.header.clone();
    header.insert("times_regularised".into(), regular.to_string());
    if let Some(n) = header.get("nRows").and_then(|v| v.parse::<usize>().ok()) {
        if n != m.rows.len() {
            rec.warnings.push(Warning {
                topic: None,
                time_s: None,
                message: format!(
                    "{}: header nRows {n} but {} rows",
                    mot.display(),
                    m.rows.len()
                ),
            });
        }
    }
    rec.metadata.insert("mot.header".into(), header);
    ext.insert(
        "source".into(),
        external_loads_xml.map_or("column prefixes".into(), |x| x.display().to_string()),
    );
    rec.metadata.insert("mot.external_loads".into(), ext);
    rec.source = format!("{} + {}", trc.display(), mot.display());
    if let Some(imp) = rec.metadata.get_mut("import") {
        imp.insert("format".into(), "trc+mot".into());
        imp.insert(
            "plates".into(),
            "virtual: lab frame at the lab origin, moment = p x F + T".into(),
        );
    }
    Ok(rec)
}

/// Write the plates of `rec` as an OpenSim GRF MOT file (y up; points in m; forces in N):
/// per plate the force, the centre of pressure on its top-surface plane and the free moment
/// about the vertical there (or, while |Fz| ≤ 1e-9 N, point 0 and the whole moment about the
/// lab origin as torque), so that p × F + T gives back the wrench. Sets are prefixed "",
/// "1_", "2_", … as in OpenSim's examples. All plates must share one clock.
pub fn write_mot(path: &Path, rec: &Recording) -> Result<()> {
    let first = rec.plates.first().ok_or_else(|| Error::EmptyRecording {
        path: path.to_path_buf(),
        what: "the recording has no plates to write".into(),
    })?;
    if let Some(p) = rec.plates.iter().find(|p| p.times != first.times) {
        return Err(Error::BadOption(format!(
            "write_mot: plate {} has another clock than plate {}; MOT files have one time column",
            p.plate, first.plate
        )));
    }
    let from_lab = UpAxis::Y.to_lab().transpose();
    let mut s = String::new();
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default();
    let ncol = 1 + 9 * rec.plates.len();
    let _ = write!(
        s,
        "{name}\nversion=1\nnRows={}\nnColumns={ncol}\ninDegrees=yes\nendheader\ntime",
        first.times.len()
    );
    for k in 0..rec.plates.len() {
        let pre = if k == 0 {
            String::new()
        } else {
            format!("{k}_")
        };
        for g in ["force_v", "force_p", "torque_"] {
            for a in ["x", "y", "z"] {
                let _ = write!(s, "\t{pre}ground_{g}{a}");
            }
        }
    }
    s.push('\n');
    let geoms: Vec<_> = rec
        .plates
        .iter()
        .map(|p| {
            rec.plate_geometry
                .iter()
                .find(|g| g.plate == p.plate)
                .ok_or_else(|| Error::BadMetadata {
                    path: path.to_path_buf(),
                    name: format!("plate geometry {}", p.plate),
                    what: "write_mot needs every plate's geometry".into(),
                })
        })
        .collect::<Result<_>>()?;
    for (j, t) in first.times.iter().enumerate() {
        let _ = write!(s, "{t}");
        for (p, g) in rec.plates.iter().zip(&geoms) {
            let f = g.rotation * p.force[j];
            let m0 = g.rotation * p.moment[j] + g.origin.cross(&f);
            let h = g.corners.iter().map(|c| c.z).sum::<f64>() / 4.0;
            let (cop, torque) = match cop_on_plane(Vector3::zeros(), f, m0, h, 1e-9) {
                Some((c, tz)) => (c, Vector3::new(0.0, 0.0, tz)),
                None => (Vector3::zeros(), m0),
            };
            for v in [from_lab * f, from_lab * cop, from_lab * torque] {
                let _ = write!(s, "\t{}\t{}\t{}", v.x, v.y, v.z);
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}

/// bodyload's segment for an OpenSim gait-model body that carries a ground reaction
/// (gait2392/Rajagopal names): `calcn_r`/`talus_r` → `foot_r`, `toes_r` → `toes_r`, left alike;
/// `None` for other bodies (the load then goes to the foot nearest its centre of pressure).
pub fn opensim_body_segment(body: &str) -> Option<String> {
    let (stem, side) = body.trim().rsplit_once('_')?;
    if side != "r" && side != "l" {
        return None;
    }
    match stem {
        "calcn" | "talus" => Some(format!("foot_{side}")),
        "toes" => Some(format!("toes_{side}")),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::trc::cells;
    use super::*;

    // Identity: the prefix rule reproduces the identifiers of OpenSim's example XML.
    #[test]
    fn column_prefixes_form_the_opensim_sets() {
        let cols: Vec<String> = [
            "time",
            "ground_force_vx",
            "ground_force_vy",
            "1_ground_force_vx",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let s = sets_from_columns(&cols);
        assert_eq!(s.len(), 2);
        assert_eq!(
            (
                s[0].id.as_str(),
                s[0].force.as_str(),
                s[0].point.as_str(),
                s[0].torque.as_str()
            ),
            (
                "ground",
                "ground_force_v",
                "ground_force_p",
                "ground_torque_"
            )
        );
        assert_eq!(
            (s[1].id.as_str(), s[1].force.as_str()),
            ("1_ground", "1_ground_force_v")
        );
    }

    // cells() gives 1-based character columns: "a\tbc\t\td" → 1, 3, 6, 7.
    #[test]
    fn cell_columns_are_one_based() {
        let c: Vec<usize> = cells("a\tbc\t\td").iter().map(|(c, _)| *c).collect();
        assert_eq!(c, vec![1, 3, 6, 7]);
    }
}
