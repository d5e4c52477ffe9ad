//! The model file: round trip and error messages.

use bodyload::model::{
    build, parse_model, to_toml, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::recording::{Sex, Subject};

fn subject() -> Subject {
    Subject {
        stature: 1.7,
        mass: 68.0,
        sex: Sex::Female,
    }
}

/// Round trip: embedded text → parse → write → parse gives equal data, and both build the
/// identical model (every number, name and the data hash) in every preset.
#[test]
fn export_parse_build_round_trip() {
    let a = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("parses");
    let text = to_toml(&a).expect("writes");
    let b = parse_model(&text, "exported.toml").expect("re-parses");
    assert_eq!(a, b);
    for v in ["whole-body", "gait", "rowing-2d"] {
        let v: Variant = v.parse().expect("v");
        let ma = build(&a, &subject(), &v).expect("builds");
        let mb = build(&b, &subject(), &v).expect("builds");
        assert_eq!(
            serde_json::to_string(&ma).expect("json"),
            serde_json::to_string(&mb).expect("json")
        );
        assert_eq!(ma.show(), mb.show());
        assert_eq!(ma.data_hash.len(), 64);
    }
}

/// The 1-based line of the first occurrence of `needle` after `after`.
fn line_of(text: &str, after: &str, needle: &str) -> usize {
    let start = text.find(after).expect("anchor");
    let at = start + text[start..].find(needle).expect("needle");
    text[..at].matches('\n').count() + 1
}

fn edit(after: &str, from: &str, to: &str) -> (String, usize) {
    let start = STANDARD_MODEL.find(after).expect("anchor");
    let at = start + STANDARD_MODEL[start..].find(from).expect("text to edit");
    let line = STANDARD_MODEL[..at].matches('\n').count() + 1;
    (
        format!(
            "{}{}{}",
            &STANDARD_MODEL[..at],
            to,
            &STANDARD_MODEL[at + from.len()..]
        ),
        line,
    )
}

/// A bad number names its line and field.
#[test]
fn bad_number_names_line_and_field() {
    let (text, line) = edit("[passive_element.knee]", "k2 = 5.9", "k2 = 5.9.1");
    let e = parse_model(&text, "m.toml")
        .expect_err("bad number")
        .to_string();
    assert!(
        e.starts_with("m.toml: ") && e.contains(&format!("line {line}")) && e.contains("`k2`"),
        "{e}"
    );
    let (text, line) = edit(
        "name = \"toes_r\"",
        "mass_share = 0.1383",
        "mass_share = \"lots\"",
    );
    let e = parse_model(&text, "m.toml")
        .expect_err("string for number")
        .to_string();
    assert!(
        e.contains(&format!("line {line}")) && e.contains("mass_share"),
        "{e}"
    );
    assert_eq!(
        line,
        line_of(STANDARD_MODEL, "name = \"toes_r\"", "mass_share")
    );
}

/// A parent that is not a segment is named, with its line.
#[test]
fn unknown_parent_is_a_clear_error() {
    let (text, line) = edit(
        "name = \"shank_r\"",
        "parent = \"thigh_r\"",
        "parent = \"thigh_x\"",
    );
    let e = parse_model(&text, "m.toml")
        .expect_err("unknown parent")
        .to_string();
    assert!(
        e.contains(&format!("line {line}"))
            && e.contains("`parent`")
            && e.contains("thigh_x")
            && e.contains("shank_r"),
        "{e}"
    );
}

/// A missing field is named, with the line of its table.
#[test]
fn missing_field_is_named() {
    let (text, _) = edit("name = \"forearm_l\"", "side = \"left\"\n", "");
    let e = parse_model(&text, "m.toml")
        .expect_err("missing side")
        .to_string();
    assert!(e.contains("line ") && e.contains("side"), "{e}");
    let (text, _) = edit("[[joint]]", "centre = \"XIPH\"\n", "");
    let e = parse_model(&text, "m.toml")
        .expect_err("missing centre")
        .to_string();
    assert!(e.contains("line ") && e.contains("centre"), "{e}");
}

/// Other reference errors: unknown landmark, unknown passive element, unknown table.
#[test]
fn bad_references_are_errors() {
    let (text, line) = edit(
        "name = \"hand_r\"",
        "origin = \"MET3_r\"",
        "origin = \"MET9_r\"",
    );
    let e = parse_model(&text, "m.toml")
        .expect_err("landmark")
        .to_string();
    assert!(
        e.contains(&format!("line {line}")) && e.contains("MET9_r"),
        "{e}"
    );
    let (text, _) = edit(
        "name = \"knee_r\"",
        "element = \"knee\"",
        "element = \"elbow\"",
    );
    let e = parse_model(&text, "m.toml")
        .expect_err("element")
        .to_string();
    assert!(e.contains("elbow") && e.contains("element"), "{e}");
    let text = format!("{STANDARD_MODEL}\n[[muscles]]\nname = \"x\"\n");
    let e = parse_model(&text, "m.toml")
        .expect_err("unknown table")
        .to_string();
    assert!(e.contains("muscles"), "{e}");
    // A muscle entry is checked: one without its parameters is an error naming the field.
    let text = format!("{STANDARD_MODEL}\n[[muscle]]\nname = \"soleus_x\"\n");
    let e = parse_model(&text, "m.toml")
        .expect_err("incomplete muscle")
        .to_string();
    assert!(e.contains("missing field"), "{e}");
}

/// The schema describes the format: it is valid JSON, and every top-level table and every
/// key of the embedded model's segments and joints is a property the schema names (the
/// file and its description cannot drift apart silently).
#[test]
fn schema_covers_the_standard_model() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/schemas/model.schema.json");
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("schema file"))
            .expect("schema is JSON");
    let doc: toml::Table = toml::from_str(STANDARD_MODEL).expect("toml");
    let props = &schema["properties"];
    for key in doc.keys() {
        assert!(props.get(key).is_some(), "schema lacks top-level {key}");
    }
    for (table, def) in [
        ("segment", "segment"),
        ("joint", "joint"),
        ("landmark", "landmark"),
        ("deleva", "deleva_row"),
        ("variant", "variant"),
        ("muscle", "muscle"),
    ] {
        let known = &schema["$defs"][def]["properties"];
        for item in doc[table].as_array().expect("array") {
            for key in item.as_table().expect("table").keys() {
                assert!(known.get(key).is_some(), "schema {def} lacks {key}");
            }
        }
    }
}
