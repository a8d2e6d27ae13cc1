//! Any text as a scanner calibration: a checked calibration or a typed error naming the file.
#![no_main]

use libfuzzer_sys::fuzz_target;
use weldpath::scanner::Calibration;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Calibration::from_json(text, "cal.json") {
        Ok(c) => {
            assert!(c.spacing_px().is_finite());
            let again = Calibration::from_json(&c.to_json(), "cal.json").expect("round trip");
            assert_eq!(again.to_json(), c.to_json());
        }
        Err(e) => assert!(e.to_string().contains("cal.json"), "{e}"),
    }
});
