//! Decoding ROS messages from their bytes, driven by a parsed definition ([`Registry`]).
//!
//! Two wire formats:
//! * **ROS 1** serialisation: little-endian, packed (no alignment), strings and sequences
//!   prefixed by a uint32 count, fixed arrays without one, `time`/`duration` two 32-bit ints.
//! * **CDR** (ROS 2, OMG DDS-XTypes §7.4): a 4-byte encapsulation header (`0x00 kind opt opt`)
//!   then the body. Kind 0x00/0x01 is plain CDR (XCDR1) big/little-endian, where a primitive
//!   of size n is aligned to n bytes; kind 0x06/0x07 is XCDR2 (`CDR2_BE/LE`), where alignment
//!   is capped at 4 bytes — so a float64 after an odd-length string lands on a 4-byte, not an
//!   8-byte, boundary. Offsets count from the end of the header. Strings are a uint32 length
//!   including the NUL terminator, then the bytes. Parameter-list and delimited (appendable)
//!   encodings are refused with a clear error: ROS 2 messages are final types.

use super::msgdef::{Arity, FieldType, Prim, Registry};

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    UInt(u64),
    Float(f64),
    Str(String),
    /// ROS 1 time/duration: seconds and nanoseconds.
    Time {
        sec: i64,
        nsec: i64,
    },
    Array(Vec<Value>),
    /// Fields in definition order.
    Struct(Vec<(String, Value)>),
}

impl Value {
    /// A field of a struct by name.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Struct(fs) => fs.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            _ => None,
        }
    }
    /// A nested field by dotted path (`wrench.force.x`).
    pub fn path(&self, path: &str) -> Option<&Value> {
        path.split('.').try_fold(self, |v, p| v.field(p))
    }
    /// Any number as f64.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Float(x) => Some(x),
            Value::Int(i) => Some(i as f64),
            Value::UInt(u) => Some(u as f64),
            _ => None,
        }
    }
    /// An integer as i64.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Value::Int(i) => Some(i),
            Value::UInt(u) => i64::try_from(u).ok(),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }
    /// A time as nanoseconds: ROS 1 `time`, or a ROS 2 `builtin_interfaces/Time` struct
    /// (`sec`, `nanosec`). `None` for anything else or a negative time.
    pub fn as_time_ns(&self) -> Option<u64> {
        let (sec, nsec) = match self {
            Value::Time { sec, nsec } => (*sec, *nsec),
            Value::Struct(_) => (
                self.field("sec")?.as_i64()?,
                self.field("nanosec")?.as_i64()?,
            ),
            _ => return None,
        };
        let ns = i128::from(sec) * 1_000_000_000 + i128::from(nsec);
        u64::try_from(ns).ok()
    }
}

/// Which wire format a message is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Ros1,
    Cdr,
}

/// Decode one message of the registry's root type. The error says which field, at which
/// byte, and why.
pub fn decode(reg: &Registry, enc: Encoding, data: &[u8]) -> Result<Value, String> {
    let mut r = match enc {
        Encoding::Ros1 => Reader {
            buf: data,
            pos: 0,
            origin: 0,
            big: false,
            max_align: 1,
            cdr: false,
        },
        Encoding::Cdr => {
            if data.len() < 4 {
                return Err(format!(
                    "a CDR message needs a 4-byte encapsulation header, the message has {} bytes",
                    data.len()
                ));
            }
            let (big, max_align) = match (data[0], data[1]) {
                (0, 0x00) => (true, 8),
                (0, 0x01) => (false, 8),
                (0, 0x06) => (true, 4),
                (0, 0x07) => (false, 4),
                (0, k @ (0x02 | 0x03 | 0x08..=0x0b)) => {
                    return Err(format!(
                        "CDR encapsulation kind 0x{k:02x} (parameter-list or delimited XCDR) is \
                         not supported; ROS 2 messages are plain CDR (0x00/0x01) or XCDR2 \
                         (0x06/0x07)"
                    ))
                }
                (a, b) => {
                    return Err(format!(
                        "unknown CDR encapsulation header 0x{a:02x} 0x{b:02x}; is this CDR?"
                    ))
                }
            };
            Reader {
                buf: data,
                pos: 4,
                origin: 4,
                big,
                max_align,
                cdr: true,
            }
        }
    };
    let mut path = Vec::new();
    r.message(reg, &reg.root, &mut path, 0)
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    big: bool,
    /// 1 for ROS 1 (packed), 8 for XCDR1, 4 for XCDR2.
    max_align: usize,
    cdr: bool,
}

/// Nesting deeper than this is refused (a definition cannot be cyclic after
/// `msgdef::check_complete`, but a deep one could still exhaust the stack).
const MAX_DEPTH: usize = 64;

impl<'a> Reader<'a> {
    fn fail(&self, path: &[String], what: &str) -> String {
        format!(
            "field {} at byte {}: {what} (the message has {} bytes)",
            if path.is_empty() {
                "<message>".to_string()
            } else {
                path.join(".")
            },
            self.pos,
            self.buf.len()
        )
    }
    fn align(&mut self, size: usize, path: &[String]) -> Result<(), String> {
        let a = size.min(self.max_align);
        if a > 1 {
            let off = (self.pos - self.origin) % a;
            if off != 0 {
                self.take(a - off, path)?;
            }
        }
        Ok(())
    }
    fn take(&mut self, n: usize, path: &[String]) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(self.fail(
                path,
                &format!("the message ends; {n} more bytes needed (truncated message?)"),
            )),
        }
    }
    fn fixed<const N: usize>(&mut self, path: &[String]) -> Result<[u8; N], String> {
        self.align(N, path)?;
        let s = self.take(N, path)?;
        let mut b = [0u8; N];
        b.copy_from_slice(s);
        Ok(b)
    }
    fn u32(&mut self, path: &[String]) -> Result<u32, String> {
        let b = self.fixed::<4>(path)?;
        Ok(if self.big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }
    fn i32(&mut self, path: &[String]) -> Result<i32, String> {
        Ok(self.u32(path)? as i32)
    }
    /// A sequence length, checked against the bytes left (each element takes at least
    /// `min_size` bytes), so a garbled count cannot make us allocate gigabytes.
    fn count(&mut self, min_size: usize, path: &[String]) -> Result<usize, String> {
        let n = self.u32(path)? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(self.fail(
                path,
                &format!(
                    "a sequence of {n} elements does not fit in the {left} bytes left (truncated \
                     or garbled message?)"
                ),
            ));
        }
        Ok(n)
    }

    fn prim(&mut self, p: Prim, path: &[String]) -> Result<Value, String> {
        macro_rules! num {
            ($t:ty, $n:literal, $wrap:expr) => {{
                let b = self.fixed::<$n>(path)?;
                let x = if self.big {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                };
                $wrap(x)
            }};
        }
        Ok(match p {
            Prim::Bool => Value::Bool(self.take(1, path)?[0] != 0),
            Prim::Byte | Prim::Char | Prim::U8 => Value::UInt(u64::from(self.take(1, path)?[0])),
            Prim::I8 => Value::Int(i64::from(self.take(1, path)?[0] as i8)),
            Prim::I16 => num!(i16, 2, |x| Value::Int(i64::from(x))),
            Prim::U16 => num!(u16, 2, |x| Value::UInt(u64::from(x))),
            Prim::I32 => num!(i32, 4, |x| Value::Int(i64::from(x))),
            Prim::U32 => num!(u32, 4, |x| Value::UInt(u64::from(x))),
            Prim::I64 => num!(i64, 8, Value::Int),
            Prim::U64 => num!(u64, 8, Value::UInt),
            Prim::F32 => num!(f32, 4, |x| Value::Float(f64::from(x))),
            Prim::F64 => num!(f64, 8, Value::Float),
            Prim::String => {
                let n = self.count(1, path)?;
                let mut bytes = self.take(n, path)?;
                if self.cdr {
                    // CDR counts the NUL terminator.
                    bytes = bytes.strip_suffix(&[0]).unwrap_or(bytes);
                }
                Value::Str(String::from_utf8_lossy(bytes).into_owned())
            }
            Prim::WString => {
                return Err(self.fail(path, "wstring fields are not supported"));
            }
            Prim::Time => {
                let sec = if self.cdr {
                    i64::from(self.i32(path)?)
                } else {
                    i64::from(self.u32(path)?)
                };
                Value::Time {
                    sec,
                    nsec: i64::from(self.u32(path)?),
                }
            }
            Prim::Duration => Value::Time {
                sec: i64::from(self.i32(path)?),
                nsec: i64::from(self.i32(path)?),
            },
        })
    }

    fn element(
        &mut self,
        reg: &Registry,
        ty: &FieldType,
        path: &mut Vec<String>,
        depth: usize,
    ) -> Result<Value, String> {
        match ty {
            FieldType::Prim(p) => self.prim(*p, path),
            FieldType::Msg(name) => self.message(reg, name, path, depth + 1),
        }
    }

    fn message(
        &mut self,
        reg: &Registry,
        ty: &str,
        path: &mut Vec<String>,
        depth: usize,
    ) -> Result<Value, String> {
        if depth > MAX_DEPTH {
            return Err(self.fail(path, "messages nested deeper than 64 levels"));
        }
        let fields = reg
            .fields(ty)
            .ok_or_else(|| self.fail(path, &format!("type {ty} has no definition")))?;
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            path.push(f.name.clone());
            let v = match f.arity {
                Arity::Scalar => self.element(reg, &f.ty, path, depth)?,
                Arity::Fixed(n) => {
                    let mut items = Vec::with_capacity(n.min(self.buf.len()));
                    for _ in 0..n {
                        items.push(self.element(reg, &f.ty, path, depth)?);
                    }
                    Value::Array(items)
                }
                Arity::Seq => {
                    let min = match &f.ty {
                        FieldType::Prim(Prim::F64 | Prim::I64 | Prim::U64) => 8,
                        FieldType::Prim(Prim::F32 | Prim::I32 | Prim::U32 | Prim::String) => 4,
                        FieldType::Prim(Prim::Time | Prim::Duration) => 8,
                        FieldType::Prim(Prim::I16 | Prim::U16) => 2,
                        _ => 1,
                    };
                    let n = self.count(min, path)?;
                    let mut items = Vec::with_capacity(n);
                    for _ in 0..n {
                        items.push(self.element(reg, &f.ty, path, depth)?);
                    }
                    Value::Array(items)
                }
            };
            path.pop();
            out.push((f.name.clone(), v));
        }
        Ok(Value::Struct(out))
    }
}

#[cfg(test)]
mod tests {
    use super::super::msgdef;
    use super::*;

    const WRENCH_ROS2: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n\
        ================================================================================\n\
        MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
        ================================================================================\n\
        MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
        ================================================================================\n\
        MSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque\n\
        ================================================================================\n\
        MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

    /// Lay out a WrenchStamped by hand: header (sec, nanosec, frame_id), then six float64
    /// aligned to `max_align` relative to the byte after the 4-byte encapsulation header.
    fn wrench_bytes(kind: u8, big: bool, frame: &str, max_align: usize) -> Vec<u8> {
        let mut b = vec![0u8, kind, 0, 0];
        let put32 = |b: &mut Vec<u8>, x: u32| {
            b.extend(if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            })
        };
        put32(&mut b, 7);
        put32(&mut b, 500);
        put32(&mut b, frame.len() as u32 + 1);
        b.extend(frame.as_bytes());
        b.push(0);
        for k in 0..6 {
            let a = 8usize.min(max_align);
            while (b.len() - 4) % a != 0 {
                b.push(0xEE); // padding: garbage on purpose, never read as data
            }
            let x = 1.5 + k as f64;
            b.extend(if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            });
        }
        b
    }

    fn check_wrench(v: &Value, frame: &str) {
        assert_eq!(
            v.path("header.frame_id").and_then(Value::as_str),
            Some(frame)
        );
        assert_eq!(
            v.path("header.stamp").and_then(Value::as_time_ns),
            Some(7_000_000_500)
        );
        let got: Vec<f64> = [
            "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
        ]
        .iter()
        .map(|p| v.path(&format!("wrench.{p}")).unwrap().as_f64().unwrap())
        .collect();
        assert_eq!(got, [1.5, 2.5, 3.5, 4.5, 5.5, 6.5]);
    }

    /// XCDR1: frame_id "fp1" makes the string end at body offset 8+4+4 = 16 → the float64
    /// starts aligned; "fp12" ends at 17 → 7 padding bytes to 24. Under XCDR2 the same
    /// "fp12" pads only to 20 (4-byte cap). Both endiannesses. Exact identity (bit copies).
    #[test]
    fn cdr_wrench_alignment_cases() {
        let reg = msgdef::parse("geometry_msgs/msg/WrenchStamped", WRENCH_ROS2).unwrap();
        for frame in ["", "f", "fp1", "fp12", "plate_left"] {
            for (kind, big, align) in [(1, false, 8), (0, true, 8), (7, false, 4), (6, true, 4)] {
                let bytes = wrench_bytes(kind, big, frame, align);
                let v = decode(&reg, Encoding::Cdr, &bytes)
                    .unwrap_or_else(|e| panic!("{frame:?} kind {kind}: {e}"));
                check_wrench(&v, frame);
            }
        }
        // The misaligned case really differs between XCDR1 and XCDR2 layouts.
        assert_ne!(
            wrench_bytes(1, false, "fp12", 8).len(),
            wrench_bytes(7, false, "fp12", 4).len()
        );
        // Reading an XCDR2 layout as XCDR1 must not silently give the same numbers.
        let mut wrong = wrench_bytes(7, false, "fp12", 4);
        wrong[1] = 1;
        let r = decode(&reg, Encoding::Cdr, &wrong);
        assert!(r.map(|v| v.path("wrench.force.x").cloned()) != Ok(Some(Value::Float(1.5))));
    }

    /// ROS 1: packed little-endian, uint32 string length without NUL, Header with seq.
    #[test]
    fn ros1_point_stamped() {
        let text = "Header header\nPoint point\n====\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n====\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
        let reg = msgdef::parse("geometry_msgs/PointStamped", text).unwrap();
        let mut b = Vec::new();
        b.extend(3u32.to_le_bytes());
        b.extend(2u32.to_le_bytes());
        b.extend(10u32.to_le_bytes());
        b.extend(5u32.to_le_bytes());
        b.extend(b"world");
        for x in [0.1f64, -0.2, 0.3] {
            b.extend(x.to_le_bytes());
        }
        let v = decode(&reg, Encoding::Ros1, &b).unwrap();
        assert_eq!(v.path("header.seq"), Some(&Value::UInt(3)));
        assert_eq!(
            v.path("header.stamp").and_then(Value::as_time_ns),
            Some(2_000_000_010)
        );
        assert_eq!(v.path("point.y").and_then(Value::as_f64), Some(-0.2));
        // Cut anywhere: an error naming the field, never a panic.
        for cut in 0..b.len() {
            let e = decode(&reg, Encoding::Ros1, &b[..cut]).unwrap_err();
            assert!(
                e.contains("field ") && e.contains("truncated"),
                "{cut}: {e}"
            );
        }
    }

    /// Sequences of structs and fixed arrays, and a garbled sequence count refused before
    /// allocating.
    #[test]
    fn sequences_and_garbled_counts() {
        let text = "P[] ps\nfloat32[2] f\n====\nMSG: a/P\nstring name\nfloat64 v\n";
        let reg = msgdef::parse("a/M", text).unwrap();
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(2u32.to_le_bytes());
        for (name, v) in [("ab", 1.0f64), ("c", 2.0)] {
            while (b.len() - 4) % 4 != 0 {
                b.push(0);
            }
            b.extend((name.len() as u32 + 1).to_le_bytes());
            b.extend(name.as_bytes());
            b.push(0);
            while (b.len() - 4) % 8 != 0 {
                b.push(0);
            }
            b.extend(v.to_le_bytes());
        }
        b.extend(0.5f32.to_le_bytes());
        b.extend(0.25f32.to_le_bytes());
        let v = decode(&reg, Encoding::Cdr, &b).unwrap();
        let ps = v.field("ps").unwrap().as_array().unwrap();
        assert_eq!(ps[1].field("name").and_then(Value::as_str), Some("c"));
        assert_eq!(ps[1].field("v").and_then(Value::as_f64), Some(2.0));
        assert_eq!(
            v.path("f").unwrap().as_array().unwrap()[1],
            Value::Float(0.25)
        );
        let mut bad = b.clone();
        bad[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode(&reg, Encoding::Cdr, &bad).unwrap_err();
        assert!(e.contains("does not fit"), "{e}");
        let e = decode(&reg, Encoding::Cdr, &[0, 2, 0, 0]).unwrap_err();
        assert!(e.contains("not supported"), "{e}");
    }
}
