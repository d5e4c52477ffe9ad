//! Marker protocol files (`--protocol`): parsing and binding to the whole-body model.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(protocol) = bodyload::kinematics::protocol::parse_protocol(text, "fuzz") else {
        return;
    };
    let subject = bodyload::recording::Subject {
        stature: 1.75,
        mass: 75.0,
        sex: bodyload::recording::Sex::Male,
    };
    let Ok(variant) = "whole-body".parse::<bodyload::model::Variant>() else {
        return;
    };
    let Ok(data) = bodyload::model::parse_model(bodyload::model::STANDARD_MODEL, "embedded") else {
        return;
    };
    if let Ok(model) = bodyload::model::build(&data, &subject, &variant) {
        let _ = protocol.bind(&model);
    }
});
