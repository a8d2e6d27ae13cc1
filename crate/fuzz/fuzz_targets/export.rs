//! Any file names, numbers and RAPID data names: well-formed XML, valid RAPID identifiers.
#![no_main]

use glam::DVec3;
use libfuzzer_sys::fuzz_target;
use weldpath::export::{self, Sources};
use weldpath::job::{RapidConfig, Thresholds};
use weldpath::plan::{Outcome, PathPoint, Target};
use weldpath::tagging::EulerAngles;

fn floats(data: &[u8]) -> Vec<f64> {
    data.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect()
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let parts: Vec<&str> = text.split('\u{1}').collect();
    let get = |i: usize| parts.get(i).copied().unwrap_or("").to_string();
    let f = floats(data);
    let num = |i: usize| f.get(i).copied().unwrap_or(1.5);
    let target = |i: usize| Target {
        position: DVec3::new(num(i), num(i + 1), num(i + 2)),
        quaternion: [num(i + 3), num(i + 4), num(i + 5), num(i + 6)],
    };
    let points = (0..(data.len() % 4))
        .map(|k| PathPoint {
            approach: target(k),
            weld: target(k + 1),
            retreat: target(k + 2),
            cad: Some(DVec3::splat(num(k + 3))),
            deviation_mm: Some(num(k + 4)),
            angles: EulerAngles { theta: 0.0, phi: 0.0, beta: 0.0 },
            failure: None,
        })
        .collect();
    let outcome = Outcome {
        go: data.first().is_some_and(|b| b & 1 == 1),
        mode: weldpath::plan::Mode::Offline,
        checks: Vec::new(),
        points,
        registration: None,
        global: None,
        local_rmse_mm: Some(num(9)),
        thresholds: Thresholds::default(),
        free_motion: None,
        spread_mm: None,
    };
    let sources = Sources {
        cad: Some((get(0), get(1))),
        scan: (get(2), get(3)),
    };
    let xml = export::xml::write(&outcome, &sources);
    let mut reader = quick_xml::Reader::from_str(&xml);
    loop {
        match reader.read_event() {
            Ok(quick_xml::events::Event::Eof) => break,
            Ok(_) => {}
            Err(e) => panic!("malformed XML: {e}\n{xml}"),
        }
    }
    let rapid_config = RapidConfig {
        tool: get(4),
        wobj: get(6),
        speed: get(7),
        zone: get(8),
    };
    let rapid = export::rapid::write(&outcome, &sources, &rapid_config);
    let module = rapid.lines().next().unwrap_or("").trim_start_matches("MODULE ");
    let valid = |id: &str| {
        !id.is_empty()
            && id.len() <= 32
            && id.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    assert!(valid(module), "module name {module:?}");
    for line in rapid.lines().filter(|l| l.trim_start().starts_with("Move")) {
        let args = line.trim().trim_end_matches(';');
        for word in args.split([' ', ',', '\\']).filter(|w| !w.is_empty()).skip(1) {
            let id = word.trim_start_matches("WObj:=");
            assert!(valid(id), "identifier {id:?} in {line:?}");
        }
    }
    for line in rapid.lines().filter(|l| l.trim_start().starts_with('!')) {
        assert!(!line.contains('\n') && !line.contains('\r'));
    }
});
