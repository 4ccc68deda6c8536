//! libFuzzer target: any bytes through the model parser and validator. A panic, an abort or a
//! hang is a defect; a refusal must name a place in the file (line and column from 1).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = tordyn_core::model::parse_model_bytes(data, "fuzz.toml") {
        let lines = data.split(|&c| c == b'\n').count();
        assert!(e.line >= 1 && e.line <= lines && e.column >= 1, "{e}");
    }
});
