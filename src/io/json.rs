//! JSON decoding of message payloads, with non-finite numbers caught and named.
//!
//! JSON has no NaN or infinity, but Python's `json.dumps` writes `NaN`, `Infinity` and
//! `-Infinity` tokens, and a literal such as `1e999` overflows `f64`. serde_json rejects all of
//! them with a bare syntax error; to tell the user *which field* is bad, a failed parse is
//! retried after replacing each such token (outside strings) by a sentinel string, and the
//! decoders report a sentinel they meet as a bad value at its field path.

use serde_json::Value;

/// Prefix of the sentinel string that stands for a non-finite number token.
const NONFINITE: &str = "\u{0}bodyload-nonfinite:";

/// Parse a JSON payload. `Err` holds a human description of the syntax error.
pub(crate) fn parse(bytes: &[u8]) -> Result<Value, String> {
    match serde_json::from_slice::<Value>(bytes) {
        Ok(v) => Ok(v),
        Err(first) => {
            let text = std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8 text: {e}"))?;
            match sanitize_nonfinite(text) {
                Some(fixed) => {
                    serde_json::from_str(&fixed).map_err(|_| format!("not valid JSON: {first}"))
                }
                None => Err(format!("not valid JSON: {first}")),
            }
        }
    }
}

/// If `v` is a sentinel, the original token (`NaN`, `Infinity`, `1e999`, …).
pub(crate) fn nonfinite_token(v: &Value) -> Option<&str> {
    v.as_str().and_then(|s| s.strip_prefix(NONFINITE))
}

/// Replace non-finite number tokens outside strings by sentinel strings; `None` if there were
/// none (so the parse error has another cause).
fn sanitize_nonfinite(text: &str) -> Option<String> {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len() + 32);
    let mut i = 0;
    let mut last = 0;
    let mut changed = false;
    while i < b.len() {
        match b[i] {
            b'"' => {
                // Skip the string, honouring escapes.
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
            }
            c if c == b'-' || c == b'+' || c.is_ascii_digit() || c == b'N' || c == b'I' => {
                let start = i;
                while i < b.len()
                    && (b[i].is_ascii_alphanumeric() || matches!(b[i], b'-' | b'+' | b'.'))
                {
                    i += 1;
                }
                let tok = &text[start..i];
                let bad = match tok {
                    "NaN" | "-NaN" | "Infinity" | "-Infinity" | "+Infinity" | "inf" | "-inf" => {
                        true
                    }
                    _ => tok.parse::<f64>().is_ok_and(|x| !x.is_finite()),
                };
                if bad {
                    out.push_str(&text[last..start]);
                    out.push('"');
                    out.push_str(&NONFINITE.replace('\u{0}', "\\u0000"));
                    out.push_str(tok);
                    out.push('"');
                    last = i;
                    changed = true;
                }
            }
            _ => i += 1,
        }
    }
    if !changed {
        return None;
    }
    out.push_str(&text[last.min(text.len())..]);
    Some(out)
}

/// Why a field could not be read: a wrong shape (a `BadMessage`) or a non-finite number (a
/// `BadValue`), with the field path (`RASI.x`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum FieldError {
    Shape(String),
    NonFinite { field: String, token: String },
}

/// A short, bounded rendering of a JSON value for messages.
pub(crate) fn snippet(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        let cut: String = s.chars().take(57).collect();
        format!("{cut}...")
    } else {
        s
    }
}

/// A finite number at `path`.
pub(crate) fn number(v: Option<&Value>, path: &str) -> Result<f64, FieldError> {
    match v {
        None => Err(FieldError::Shape(format!("field {path} is missing"))),
        Some(v) => {
            if let Some(tok) = nonfinite_token(v) {
                return Err(FieldError::NonFinite {
                    field: path.to_string(),
                    token: tok.to_string(),
                });
            }
            match v.as_f64() {
                Some(x) if x.is_finite() => Ok(x),
                Some(_) => Err(FieldError::NonFinite {
                    field: path.to_string(),
                    token: v.to_string(),
                }),
                None => Err(FieldError::Shape(format!(
                    "field {path} should be a number, found {}",
                    snippet(v)
                ))),
            }
        }
    }
}

/// An `{x, y, z}` object of finite numbers at `path`.
pub(crate) fn vec3(v: Option<&Value>, path: &str) -> Result<[f64; 3], FieldError> {
    let obj = match v {
        Some(Value::Object(o)) => o,
        Some(other) => {
            return Err(FieldError::Shape(format!(
                "field {path} should be an object {{\"x\", \"y\", \"z\"}}, found {}",
                snippet(other)
            )))
        }
        None => return Err(FieldError::Shape(format!("field {path} is missing"))),
    };
    Ok([
        number(obj.get("x"), &format!("{path}.x"))?,
        number(obj.get("y"), &format!("{path}.y"))?,
        number(obj.get("z"), &format!("{path}.z"))?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Python-style NaN/Infinity tokens and overflowing literals become sentinels at their
    /// field, strings containing those words are left alone, and valid JSON parses unchanged.
    #[test]
    fn nonfinite_tokens_are_named() {
        let v =
            parse(br#"{"a": {"x": NaN, "y": -Infinity, "z": 1e999}, "s": "NaN 1e999"}"#).unwrap();
        assert_eq!(nonfinite_token(&v["a"]["x"]), Some("NaN"));
        assert_eq!(nonfinite_token(&v["a"]["y"]), Some("-Infinity"));
        assert_eq!(nonfinite_token(&v["a"]["z"]), Some("1e999"));
        assert_eq!(v["s"], "NaN 1e999");
        assert_eq!(
            vec3(v.get("a"), "a"),
            Err(FieldError::NonFinite {
                field: "a.x".into(),
                token: "NaN".into()
            })
        );
        let ok = parse(br#"{"x": 1.5, "y": -2e3, "z": 0}"#).unwrap();
        assert_eq!(vec3(Some(&ok), "p"), Ok([1.5, -2000.0, 0.0]));
        assert!(parse(b"{\"x\": }").unwrap_err().contains("not valid JSON"));
        assert!(parse(b"{\"x\": 1} trailing").is_err());
    }

    /// A wrong shape is reported with the field path and what was found.
    #[test]
    fn shape_errors_name_the_field() {
        let v = parse(br#"{"p": {"x": 1, "y": "2"}}"#).unwrap();
        match vec3(v.get("p"), "p") {
            Err(FieldError::Shape(m)) => assert!(m.contains("p.y should be a number"), "{m}"),
            other => panic!("{other:?}"),
        }
        match vec3(v.get("q"), "q") {
            Err(FieldError::Shape(m)) => assert_eq!(m, "field q is missing"),
            other => panic!("{other:?}"),
        }
    }
}
