//! A reader of the C3D parameter section, independent of `c3dio`.
//!
//! Why our own: `c3dio` 0.8 *removes* every parameter it interprets (POINT, ANALOG,
//! FORCE_PLATFORM, …) from its parameter map, so the raw values are gone afterwards, and it
//! rejects the whole file when FORCE_PLATFORM:TYPE holds a type above 4. Reading the section
//! ourselves keeps every raw parameter for provenance and lets the importer hide the
//! FORCE_PLATFORM group from `c3dio` (see [`RawParameters::used_data_span`]).
//!
//! Layout (C3D User Guide, "The parameter section"): a 4-byte block header (byte 3 = processor
//! type 84 Intel, 85 DEC, 86 SGI/MIPS), then records: name length (i8, negative = locked),
//! id (i8, negative = group, positive = parameter of group −id), name, an i16 offset to the
//! next record counted from the offset word itself (0 = last record), then for a parameter:
//! type (i8: −1 char, 1 byte, 2 int16, 4 float), number of dimensions, dimensions, data,
//! and for both a description.

use std::collections::BTreeMap;

/// Byte order and float format of a C3D file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Processor {
    Intel,
    Dec,
    Mips,
}

impl Processor {
    pub(crate) fn i16(self, b: [u8; 2]) -> i16 {
        match self {
            Processor::Mips => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        }
    }
    pub(crate) fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // VAX F-float: 16-bit words swapped; its bias makes it 4× the IEEE reading.
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
    pub(crate) fn name(self) -> &'static str {
        match self {
            Processor::Intel => "Intel",
            Processor::Dec => "DEC",
            Processor::Mips => "SGI/MIPS",
        }
    }
}

/// The values of one parameter.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ParamData {
    /// Characters, with the parameter's dimensions (first = string length).
    Chars(Vec<u8>),
    Bytes(Vec<u8>),
    Ints(Vec<i16>),
    Floats(Vec<f32>),
}

/// One parameter as stored.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RawParameter {
    pub group: String,
    pub name: String,
    pub dims: Vec<usize>,
    pub data: ParamData,
    /// Byte range of the data within the whole file.
    pub data_span: (usize, usize),
}

impl RawParameter {
    /// Numbers as f64 (ints, bytes and floats; none for characters).
    pub(crate) fn numbers(&self) -> Option<Vec<f64>> {
        match &self.data {
            ParamData::Chars(_) => None,
            ParamData::Bytes(v) => Some(v.iter().map(|&x| x as f64).collect()),
            ParamData::Ints(v) => Some(v.iter().map(|&x| x as f64).collect()),
            ParamData::Floats(v) => Some(v.iter().map(|&x| x as f64).collect()),
        }
    }
    /// Strings (character arrays split along the first dimension), trimmed.
    pub(crate) fn strings(&self) -> Option<Vec<String>> {
        let ParamData::Chars(c) = &self.data else {
            return None;
        };
        let len = self.dims.first().copied().unwrap_or(c.len()).max(1);
        if self.dims.len() <= 1 {
            return Some(vec![String::from_utf8_lossy(c).trim().to_string()]);
        }
        Some(
            c.chunks(len)
                .map(|s| String::from_utf8_lossy(s).trim().to_string())
                .collect(),
        )
    }
    /// A readable rendering for metadata: strings joined by " | ", numbers by ", ".
    pub(crate) fn render(&self) -> String {
        if let Some(s) = self.strings() {
            return s.join(" | ");
        }
        let n = self.numbers().unwrap_or_default();
        let body = n
            .iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ");
        if self.dims.len() > 1 {
            format!("{body} (dims {:?})", self.dims)
        } else {
            body
        }
    }
}

/// All parameters of a file, looked up by upper-case `GROUP` and `NAME`.
#[derive(Debug, Clone, Default)]
pub(crate) struct RawParameters {
    pub processor: Option<Processor>,
    pub params: BTreeMap<(String, String), RawParameter>,
}

impl RawParameters {
    pub(crate) fn get(&self, group: &str, name: &str) -> Option<&RawParameter> {
        self.params
            .get(&(group.to_ascii_uppercase(), name.to_ascii_uppercase()))
    }
    pub(crate) fn numbers(&self, group: &str, name: &str) -> Option<Vec<f64>> {
        self.get(group, name).and_then(|p| p.numbers())
    }
    pub(crate) fn number(&self, group: &str, name: &str) -> Option<f64> {
        self.numbers(group, name).and_then(|v| v.first().copied())
    }
    pub(crate) fn strings(&self, group: &str, name: &str) -> Option<Vec<String>> {
        self.get(group, name).and_then(|p| p.strings())
    }
    pub(crate) fn string(&self, group: &str, name: &str) -> Option<String> {
        self.strings(group, name).map(|v| v.join(" "))
    }
    /// `LABELS`, `LABELS2`, `LABELS3`, … of a group concatenated (C3D's way past 255 entries).
    pub(crate) fn labels(&self, group: &str, base: &str) -> Vec<String> {
        let mut out = self.strings(group, base).unwrap_or_default();
        for k in 2.. {
            match self.strings(group, &format!("{base}{k}")) {
                Some(more) => out.extend(more),
                None => break,
            }
        }
        out
    }
    /// Byte span of the data of FORCE_PLATFORM:USED (so the importer can zero it in a copy
    /// handed to `c3dio`).
    pub(crate) fn used_data_span(&self, group: &str) -> Option<(usize, usize)> {
        self.get(group, "USED").map(|p| p.data_span)
    }
}

/// Parse the parameter section of a whole C3D file. Errors are plain strings; the caller adds
/// the file name.
pub(crate) fn parse(bytes: &[u8]) -> Result<RawParameters, String> {
    let first_block = *bytes.first().ok_or("empty file")? as usize;
    if first_block == 0 {
        return Err("header word 1 gives parameter block 0".into());
    }
    let start = (first_block - 1) * 512;
    let block_header = bytes
        .get(start..start + 4)
        .ok_or_else(|| format!("file ends before the parameter block {first_block}"))?;
    let processor = match block_header[3] {
        84 => Processor::Intel,
        85 => Processor::Dec,
        86 => Processor::Mips,
        other => {
            return Err(format!(
                "unknown processor type {other} in the parameter block"
            ))
        }
    };
    let n_blocks = block_header[2] as usize;
    let end = (start + n_blocks.max(1) * 512).min(bytes.len());
    // Keyed as i16: a group id byte of −128 has no i8 negation (found by fuzzing).
    let mut groups: BTreeMap<i16, String> = BTreeMap::new();
    let mut pending: Vec<(i8, RawParameter)> = Vec::new();
    let mut pos = start + 4;
    let byte = |i: usize| -> Result<u8, String> {
        bytes
            .get(i)
            .copied()
            .ok_or_else(|| format!("parameter section truncated at byte {i}"))
    };
    while pos + 2 <= end {
        let name_len = (byte(pos)? as i8).unsigned_abs() as usize;
        let id = byte(pos + 1)? as i8;
        if name_len == 0 || id == 0 {
            break;
        }
        let name_start = pos + 2;
        let name_bytes = bytes
            .get(name_start..name_start + name_len)
            .ok_or("parameter section truncated in a name")?;
        let name = String::from_utf8_lossy(name_bytes)
            .trim()
            .to_ascii_uppercase();
        let off_pos = name_start + name_len;
        let next = processor.i16([byte(off_pos)?, byte(off_pos + 1)?]);
        let mut p = off_pos + 2;
        if id < 0 {
            groups.insert(-i16::from(id), name);
        } else {
            let kind = byte(p)? as i8;
            let ndims = byte(p + 1)? as usize;
            p += 2;
            let mut dims = Vec::with_capacity(ndims);
            for _ in 0..ndims {
                dims.push(byte(p)? as usize);
                p += 1;
            }
            // Up to 255 dimensions of up to 255 each: the product can overflow (found by
            // fuzzing); a size past the file is an error either way.
            let count: usize = dims
                .iter()
                .try_fold(1usize, |a, &d| a.checked_mul(d))
                .ok_or_else(|| format!("parameter {name}: dimensions {dims:?} are too large"))?
                .max(if ndims == 0 { 1 } else { 0 });
            let elem = match kind {
                -1 | 1 => 1,
                2 => 2,
                4 => 4,
                other => return Err(format!("parameter {name}: unknown data type {other}")),
            };
            let data_bytes = count
                .checked_mul(elem)
                .and_then(|n| n.checked_add(p))
                .and_then(|end| bytes.get(p..end))
                .ok_or_else(|| format!("parameter {name}: data runs past the end of the file"))?;
            let data = match kind {
                -1 => ParamData::Chars(data_bytes.to_vec()),
                1 => ParamData::Bytes(data_bytes.to_vec()),
                2 => ParamData::Ints(
                    data_bytes
                        .chunks_exact(2)
                        .map(|c| processor.i16([c[0], c[1]]))
                        .collect(),
                ),
                _ => ParamData::Floats(
                    data_bytes
                        .chunks_exact(4)
                        .map(|c| processor.f32([c[0], c[1], c[2], c[3]]))
                        .collect(),
                ),
            };
            pending.push((
                id,
                RawParameter {
                    group: String::new(),
                    name,
                    dims,
                    data,
                    data_span: (p, p + count * elem),
                },
            ));
        }
        if next <= 0 {
            break;
        }
        pos = off_pos + next as usize;
    }
    let mut params = BTreeMap::new();
    for (gid, mut param) in pending {
        param.group = groups
            .get(&i16::from(gid))
            .cloned()
            .unwrap_or_else(|| format!("GROUP{gid}"));
        params.insert((param.group.clone(), param.name.clone()), param);
    }
    Ok(RawParameters {
        processor: Some(processor),
        params,
    })
}

/// The largest group id `c3dio` 0.8 can take: it may add its 8 required groups after the
/// largest id, in an `i8` (127 − 8).
pub(crate) const C3DIO_MAX_GROUP_ID: i16 = 119;

/// Check that `c3dio` 0.8 can walk this file's parameter section without panicking, by
/// walking it the way `c3dio` does (its `parse_parameters`, read from its source): the
/// section is taken as bytes `512 .. 512·(data start block − 1)` whatever header word 1 says,
/// the walk starts at byte 4 and follows each record's *unsigned* next offset, dimensions of
/// 0 (and of 1 for non-character data) are dropped, and every byte is indexed unchecked. Our
/// own [`parse`] walks the section as the C3D specification says and so can miss a record
/// that `c3dio` reads (found by fuzzing: a dimension product that overflows inside `c3dio`).
/// `c3dio` also numbers the 8 groups it requires (POINT, ANALOG, …) after the largest group id
/// when a file lacks them, in an `i8`, and takes `|id|` of an `i8`: a group id above
/// [`C3DIO_MAX_GROUP_ID`] overflows there (found by fuzzing too).
pub(crate) fn check_c3dio_walk(bytes: &[u8], processor: Processor) -> Result<(), String> {
    let header = bytes
        .get(..512)
        .ok_or("file shorter than its 512-byte header")?;
    let data_start = processor.i16([header[16], header[17]]) as u16 as usize;
    if data_start < 2 || bytes.len() < 512 * data_start {
        return Err(format!(
            "header word 9 gives data block {data_start}, outside the file"
        ));
    }
    let blocks = &bytes[512..512 * (data_start - 1)];
    if blocks.len() < 512 {
        return Err("parameter section shorter than one block".into());
    }
    let at = |i: usize| -> Result<u8, String> {
        blocks
            .get(i)
            .copied()
            .ok_or_else(|| format!("parameter record runs past the section at byte {}", 512 + i))
    };
    let mut index = 4;
    while index + 1 < blocks.len() {
        let id = at(index + 1)? as i8;
        if id == 0 {
            break;
        }
        let group_id = -i16::from(id);
        if group_id > C3DIO_MAX_GROUP_ID {
            return Err(format!(
                "group id {group_id} at byte {} is above {C3DIO_MAX_GROUP_ID}; C3D files number \
                 their groups from 1, and the marker reader (c3dio) cannot number its 8 required \
                 groups after it",
                512 + index + 1
            ));
        }
        let name_len = at(index)? as i8;
        if name_len == i8::MIN {
            // c3dio takes `abs()` of it in an i8.
            return Err(format!("name length −128 at byte {}", 512 + index));
        }
        let name_len = name_len.unsigned_abs() as usize;
        let mut i = index + 2 + name_len;
        let next_bytes = [at(i)?, at(i + 1)?];
        let next = match processor {
            Processor::Mips => u16::from_be_bytes(next_bytes),
            _ => u16::from_le_bytes(next_bytes),
        } as usize
            + i;
        i += 2;
        if id > 0 {
            let kind = at(i)? as i8;
            let elem = match kind {
                -1 | 1 => 1usize,
                2 => 2,
                4 => 4,
                other => return Err(format!("parameter data type {other} at byte {}", 512 + i)),
            };
            let ndims = at(i + 1)? as usize;
            i += 2;
            let mut count = 1usize;
            for k in 0..ndims {
                let d = at(i + k)? as usize;
                if d == 0 || (d == 1 && kind != -1) {
                    continue;
                }
                count = count.checked_mul(d).ok_or_else(|| {
                    format!("parameter dimensions at byte {} are too large", 512 + i)
                })?;
            }
            i += ndims;
            let size = count
                .checked_mul(elem)
                .filter(|&n| i + n <= blocks.len())
                .ok_or_else(|| {
                    format!("parameter data at byte {} runs past the section", 512 + i)
                })?;
            i += size;
        }
        let description = at(i)? as usize;
        if i + 1 + description > blocks.len() {
            return Err(format!(
                "parameter description at byte {} runs past the section",
                512 + i
            ));
        }
        index = next;
    }
    Ok(())
}
