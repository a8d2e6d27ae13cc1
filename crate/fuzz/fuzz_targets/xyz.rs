//! Any bytes as a .xyz file: a mesh or a typed error, never a panic; a mesh read is usable.
#![no_main]

use libfuzzer_sys::fuzz_target;
use weldpath::io::Units;
use weldpath::plan::{Cad, Scan};

fuzz_target!(|data: &[u8]| {
    if let Ok(cad) = Cad::from_bytes(data, "fuzz.xyz", Units::Mm) {
        assert!(cad.mesh.positions.iter().all(|p| p.is_finite()));
    }
    if let Err(e) = Scan::from_bytes(data, "fuzz.xyz", Units::In) {
        assert!(e.to_string().contains("fuzz.xyz"));
    }
});
