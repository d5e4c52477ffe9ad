//! Model files (`--model`): TOML parsing, validation, and building every variant for a subject.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(model) = bodyload::model::parse_model(text, "fuzz") else {
        return;
    };
    let subject = bodyload::recording::Subject {
        stature: 1.75,
        mass: 75.0,
        sex: bodyload::recording::Sex::Male,
    };
    for v in ["whole-body", "gait"] {
        if let Ok(variant) = v.parse::<bodyload::model::Variant>() {
            let _ = bodyload::model::build(&model, &subject, &variant);
        }
    }
});
