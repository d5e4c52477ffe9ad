//! ROS message definitions (`.msg` text) parsed into field lists, so that messages are decoded
//! from the definition a recording carries rather than from layouts compiled in.
//!
//! One text holds the top-level type first, then its dependencies, each after a line of `=`
//! and a `MSG: pkg/Type` line — the layout of a ROS 1 connection's `message_definition` and of
//! an MCAP `ros1msg` / `ros2msg` schema. Names are normalised to `pkg/Type` (`pkg/msg/Type`,
//! ROS 2's form, loses its `msg`); a bare `Header` is `std_msgs/Header`, another bare name is
//! in the enclosing type's package. Constants (`type NAME=value`) carry no bytes and are
//! skipped; ROS 2 default values are ignored; bounds (`string<=N`, `T[<=N]`) do not change the
//! wire format (still a length-prefixed sequence).

use std::collections::BTreeMap;

/// A primitive (built-in) field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    Bool,
    /// ROS 1 `byte` = int8, ROS 2 `byte` = octet; both one byte, read unsigned here.
    Byte,
    /// One byte (ROS 1: uint8; ROS 2: char).
    Char,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    String,
    WString,
    /// ROS 1 `time`: uint32 sec, uint32 nsec.
    Time,
    /// ROS 1 `duration`: int32 sec, int32 nsec.
    Duration,
}

impl Prim {
    fn from_name(s: &str) -> Option<Prim> {
        Some(match s {
            "bool" => Prim::Bool,
            "byte" | "octet" => Prim::Byte,
            "char" => Prim::Char,
            "int8" => Prim::I8,
            "uint8" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            "string" => Prim::String,
            "wstring" => Prim::WString,
            "time" => Prim::Time,
            "duration" => Prim::Duration,
            _ => return None,
        })
    }
    /// The ROS name of the type, for messages.
    pub fn name(self) -> &'static str {
        match self {
            Prim::Bool => "bool",
            Prim::Byte => "byte",
            Prim::Char => "char",
            Prim::I8 => "int8",
            Prim::U8 => "uint8",
            Prim::I16 => "int16",
            Prim::U16 => "uint16",
            Prim::I32 => "int32",
            Prim::U32 => "uint32",
            Prim::I64 => "int64",
            Prim::U64 => "uint64",
            Prim::F32 => "float32",
            Prim::F64 => "float64",
            Prim::String => "string",
            Prim::WString => "wstring",
            Prim::Time => "time",
            Prim::Duration => "duration",
        }
    }
}

/// A field's element type: a primitive or another message (full `pkg/Type` name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    Prim(Prim),
    Msg(String),
}

/// Scalar, fixed-size array or length-prefixed sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    Scalar,
    Fixed(usize),
    Seq,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub ty: FieldType,
    pub arity: Arity,
}

/// Every message type a definition text defines, and which one is the top-level type.
#[derive(Debug, Clone, PartialEq)]
pub struct Registry {
    /// The top-level type, `pkg/Type`.
    pub root: String,
    /// Type name → its fields in wire order.
    pub types: BTreeMap<String, Vec<Field>>,
}

impl Registry {
    /// The fields of `ty`.
    pub fn fields(&self, ty: &str) -> Option<&[Field]> {
        self.types.get(ty).map(Vec::as_slice)
    }
}

/// `pkg/msg/Type` → `pkg/Type`; `pkg/Type` and `Type` unchanged.
pub fn normalize_name(name: &str) -> String {
    let name = name.trim();
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

fn package_of(full: &str) -> &str {
    full.split_once('/').map(|(p, _)| p).unwrap_or("")
}

/// Resolve a type name as written inside the definition of `owner`.
fn resolve(name: &str, owner: &str) -> String {
    let n = normalize_name(name);
    if n.contains('/') {
        n
    } else if n == "Header" {
        "std_msgs/Header".to_string()
    } else {
        format!("{}/{}", package_of(owner), n)
    }
}

/// Parse a definition text whose first section defines `root_type`.
///
/// Errors (as text, the caller adds topic and file) name the section, the line and what is
/// wrong; a referenced type with no section is an error unless it is one of ROS 2's
/// `builtin_interfaces/Time` / `Duration`, whose layout is fixed by ROS.
pub fn parse(root_type: &str, text: &str) -> Result<Registry, String> {
    let root = normalize_name(root_type);
    if root.is_empty() {
        return Err("the message type name is empty".into());
    }
    let mut types: BTreeMap<String, Vec<Field>> = BTreeMap::new();
    let mut current = root.clone();
    let mut fields: Vec<Field> = Vec::new();
    let mut skipping = false; // inside an IDL section, which we do not parse
    let mut expect_header = false;
    for (lineno, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            if !skipping {
                types
                    .entry(current.clone())
                    .or_insert(std::mem::take(&mut fields));
            }
            fields.clear();
            expect_header = true;
            continue;
        }
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if expect_header {
            expect_header = false;
            if let Some(name) = line.strip_prefix("MSG:") {
                current = normalize_name(name);
                skipping = false;
                continue;
            }
            if line.starts_with("IDL:") {
                skipping = true;
                continue;
            }
            return Err(format!(
                "definition line {}: expected \"MSG: pkg/Type\" after a separator line, found {line:?}",
                lineno + 1
            ));
        }
        if skipping {
            continue;
        }
        if let Some(f) = parse_line(line, &current)
            .map_err(|e| format!("definition of {current}, line {}: {e}", lineno + 1))?
        {
            if fields.iter().any(|g| g.name == f.name) {
                return Err(format!(
                    "definition of {current}, line {}: field {:?} is defined twice",
                    lineno + 1,
                    f.name
                ));
            }
            fields.push(f);
        }
    }
    if !skipping {
        types.entry(current).or_insert(fields);
    }
    // ROS 2's time types are fixed by ROS and sometimes left out of schema texts.
    for (name, sec) in [
        ("builtin_interfaces/Time", "sec"),
        ("builtin_interfaces/Duration", "sec"),
    ] {
        types.entry(name.to_string()).or_insert_with(|| {
            vec![
                Field {
                    name: sec.into(),
                    ty: FieldType::Prim(Prim::I32),
                    arity: Arity::Scalar,
                },
                Field {
                    name: "nanosec".into(),
                    ty: FieldType::Prim(Prim::U32),
                    arity: Arity::Scalar,
                },
            ]
        });
    }
    let reg = Registry { root, types };
    check_complete(&reg)?;
    Ok(reg)
}

/// Every type reachable from the root is defined, and no type contains itself.
fn check_complete(reg: &Registry) -> Result<(), String> {
    fn visit(
        reg: &Registry,
        ty: &str,
        from: &str,
        stack: &mut Vec<String>,
        done: &mut Vec<String>,
    ) -> Result<(), String> {
        if done.iter().any(|d| d == ty) {
            return Ok(());
        }
        if stack.iter().any(|s| s == ty) {
            return Err(format!(
                "type {ty} contains itself ({} → {ty}); such a message has no finite layout",
                stack.join(" → ")
            ));
        }
        let Some(fields) = reg.types.get(ty) else {
            return Err(format!(
                "the definition of {ty} (used by {from}) is missing from the message definition \
                 text; re-record with a recorder that stores full definitions"
            ));
        };
        stack.push(ty.to_string());
        for f in fields {
            if let FieldType::Msg(inner) = &f.ty {
                visit(reg, inner, ty, stack, done)?;
            }
        }
        stack.pop();
        done.push(ty.to_string());
        Ok(())
    }
    visit(
        reg,
        &reg.root,
        "the topic",
        &mut Vec::new(),
        &mut Vec::new(),
    )
}

/// One definition line → a field, or `None` for a constant.
fn parse_line(line: &str, owner: &str) -> Result<Option<Field>, String> {
    let mut it = line.splitn(2, char::is_whitespace);
    let ty_tok = it.next().unwrap_or("");
    let rest = it.next().unwrap_or("").trim_start();
    // Constant: `type NAME=value` (the value may hold '#', so test before stripping comments).
    let name_tok: String = rest
        .chars()
        .take_while(|c| !c.is_whitespace() && *c != '#')
        .collect();
    if name_tok.contains('=') || rest[name_tok.len()..].trim_start().starts_with('=') {
        return Ok(None);
    }
    if name_tok.is_empty() {
        return Err(format!("expected \"type name\", found {line:?}"));
    }
    if !name_tok
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return Err(format!(
            "field name {name_tok:?} is not a valid ROS field name"
        ));
    }
    let (base, arity) = match ty_tok.find('[') {
        Some(i) => {
            let inner = ty_tok[i + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("unclosed array bracket in type {ty_tok:?}"))?;
            let arity =
                if inner.is_empty() || inner.starts_with("<=") {
                    Arity::Seq
                } else {
                    Arity::Fixed(inner.parse::<usize>().map_err(|_| {
                        format!("array size {inner:?} in {ty_tok:?} is not a number")
                    })?)
                };
            (&ty_tok[..i], arity)
        }
        None => (ty_tok, Arity::Scalar),
    };
    // Bounded strings: `string<=N` has the wire format of `string`.
    let base = base.split("<=").next().unwrap_or(base);
    if base.is_empty() {
        return Err(format!("missing type in {line:?}"));
    }
    let ty = match Prim::from_name(base) {
        Some(p) => FieldType::Prim(p),
        None => FieldType::Msg(resolve(base, owner)),
    };
    Ok(Some(Field {
        name: name_tok,
        ty,
        arity,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ROS 1 WrenchStamped definition as `gendeps --cat` writes it: root, then
    /// dependencies after `=` lines; bare `Vector3` resolves within geometry_msgs, `Header`
    /// to std_msgs; the comment and the constant carry no field.
    #[test]
    fn parses_ros1_definition_with_dependencies() {
        let text = "# A wrench with reference coordinate frame and timestamp\nHeader header\nWrench wrench\n\
            ================================================================================\n\
            MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\
            ================================================================================\n\
            MSG: geometry_msgs/Wrench\nVector3  force\nVector3  torque\n\
            ================================================================================\n\
            MSG: geometry_msgs/Vector3\nint32 X=123 # a constant\nstring S=a#b\nfloat64 x\nfloat64 y\nfloat64 z # metres\n";
        let reg = parse("geometry_msgs/WrenchStamped", text).unwrap();
        assert_eq!(reg.root, "geometry_msgs/WrenchStamped");
        let root = reg.fields(&reg.root).unwrap();
        assert_eq!(root[0].ty, FieldType::Msg("std_msgs/Header".into()));
        assert_eq!(root[1].ty, FieldType::Msg("geometry_msgs/Wrench".into()));
        let v = reg.fields("geometry_msgs/Vector3").unwrap();
        assert_eq!(
            v.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
            ["x", "y", "z"]
        );
        assert_eq!(
            reg.fields("std_msgs/Header").unwrap()[1].ty,
            FieldType::Prim(Prim::Time)
        );
    }

    /// ROS 2 names (`pkg/msg/Type`), arrays fixed/unbounded/bounded, bounded strings and a
    /// default value; builtin_interfaces/Time supplied when the text leaves it out.
    #[test]
    fn parses_ros2_names_arrays_and_bounds() {
        let text = "std_msgs/msg/Header header\nfloat64[9] m\nint32[] a\nuint8[<=4] b\nstring<=8 s \"x\"\nfloat64 d 1.5\n\
            ====\nMSG: std_msgs/msg/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
        let reg = parse("pkg/msg/T", text).unwrap();
        let f = reg.fields("pkg/T").unwrap();
        assert_eq!(f[0].ty, FieldType::Msg("std_msgs/Header".into()));
        assert_eq!(f[1].arity, Arity::Fixed(9));
        assert_eq!(f[2].arity, Arity::Seq);
        assert_eq!(f[3].arity, Arity::Seq);
        assert_eq!(f[4].ty, FieldType::Prim(Prim::String));
        assert_eq!(f[5].name, "d");
        assert!(reg.fields("builtin_interfaces/Time").is_some());
    }

    /// A referenced type without a section is an error naming it; so is a garbled line.
    #[test]
    fn missing_dependency_and_bad_lines_are_errors() {
        let e = parse("geometry_msgs/PointStamped", "Header header\nPoint point\n").unwrap_err();
        assert!(e.contains("std_msgs/Header"), "{e}");
        let e = parse("a/B", "float64[x] v\n").unwrap_err();
        assert!(e.contains("line 1") && e.contains("not a number"), "{e}");
        let e = parse("a/B", "B inner\n").unwrap_err();
        assert!(e.contains("contains itself"), "{e}");
    }
}
