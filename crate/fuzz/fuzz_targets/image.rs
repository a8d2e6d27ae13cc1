//! Any bytes as a stripe image (PNG) and, when it decodes, reconstructed with the sample
//! calibration: a patch or a typed error naming the file, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use weldpath::scanner;

fuzz_target!(|data: &[u8]| {
    match weldpath::io::image::read(data, "fuzz.png") {
        Ok(_) => {
            let calibration = scanner::sample_calibration();
            if let Ok(mesh) = scanner::scan_png(data, "fuzz.png", &calibration, &scanner::sample_pose()) {
                assert!(mesh.positions.iter().all(|p| p.is_finite()));
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.png"), "{e}"),
    }
});
