//! OpenSim MOT ground reaction forces (with a fixed, valid TRC beside it) and the
//! external-loads XML: the input is split at the first 0xFF byte into MOT | XML.
#![no_main]
use libfuzzer_sys::fuzz_target;
mod common;

const TRC: &str = "PathFileType\t4\t(X/Y/Z)\tf.trc\n\
DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
100\t100\t3\t1\tm\t100\t1\t3\n\
Frame#\tTime\tA\t\t\n\
\t\tX1\tY1\tZ1\n\
\n\
1\t0.00\t0.1\t1.0\t0.2\n\
2\t0.01\t0.1\t1.0\t0.2\n\
3\t0.02\t0.1\t1.0\t0.2\n";

fuzz_target!(|data: &[u8]| {
    let (mot, xml) = match data.iter().position(|&b| b == 0xff) {
        Some(i) => (&data[..i], Some(&data[i + 1..])),
        None => (data, None),
    };
    let trc = common::scratch("trc", TRC.as_bytes());
    let m = common::scratch("mot", mot);
    let mut paths = vec![trc, m];
    if let Some(x) = xml {
        paths.push(common::scratch("xml", x));
    }
    let _ = bodyload::import::import_any(&paths, &Default::default());
});
