//! Replays the fuzz corpus (`crate/fuzz/corpus/<target>/`) on stable Rust, through the library
//! calls the fuzz targets (`crate/fuzz/fuzz_targets/<target>.rs`) make, with the properties they
//! assert: no input panics, errors name the file, round trips hold. Every corpus folder and every
//! fuzz target must have a replay here, so a new target cannot be left out.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use glam::DVec3;
use weldpath::export::{self, Sources};
use weldpath::io::Units;
use weldpath::job::{parse_pose, Clicks, Config, Job, RapidConfig, Thresholds, View};
use weldpath::plan::{Cad, Outcome, PathPoint, Scan, Target};
use weldpath::scanner::{self, Calibration};
use weldpath::tagging::EulerAngles;

/// A replay: what a fuzz target does with one input.
type Replay = fn(&[u8]);

/// The replay of each fuzz target, by the target's name (its corpus folder and file name).
const REPLAYS: &[(&str, Replay)] = &[
    ("stl", |d| mesh_file(d, "fuzz.stl")),
    ("ply", |d| mesh_file(d, "fuzz.ply")),
    ("obj", |d| mesh_file(d, "fuzz.obj")),
    ("gltf", |d| mesh_file(d, "fuzz.glb")),
    ("xyz", |d| mesh_file(d, "fuzz.xyz")),
    ("json", json),
    ("export", export),
    ("image", image),
    ("calibration", calibration),
];

/// stl, ply, obj, gltf, xyz: a mesh or a typed error, never a panic; a mesh read is usable.
fn mesh_file(data: &[u8], name: &str) {
    if let Ok(cad) = Cad::from_bytes(data, name, Units::Mm) {
        assert!(cad.mesh.positions.iter().all(|p| p.is_finite()));
    }
    if let Err(e) = Scan::from_bytes(data, name, Units::In) {
        assert!(e.to_string().contains(name), "{e}");
    }
}

/// Clicks, view, pose, config or job JSON: a value or a typed error naming the file.
fn json(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let named = |e: weldpath::Error| assert!(e.to_string().contains("f.json"), "{e}");
    let _ = Clicks::from_json(text, "f.json").map_err(named);
    if let Ok(v) = View::from_json(text, "f.json") {
        assert!(v.clip_from_robot().is_finite());
    }
    let _ = parse_pose(text, "f.json").map_err(named);
    let _ = Config::from_json(text, "f.json").map_err(named);
    if let Ok(job) = Job::from_json(text, "f.json") {
        let again = Job::from_json(&job.to_json(), "f.json").expect("round trip");
        assert_eq!(again.clicks.len(), job.clicks.len());
    }
}

fn floats(data: &[u8]) -> Vec<f64> {
    data.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect()
}

/// File names, numbers and RAPID data names: well-formed XML, valid RAPID identifiers.
fn export(data: &[u8]) {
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
            angles: EulerAngles {
                theta: 0.0,
                phi: 0.0,
                beta: 0.0,
            },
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
    let module = rapid
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches("MODULE ");
    let valid = |id: &str| {
        !id.is_empty()
            && id.len() <= 32
            && id.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    assert!(valid(module), "module name {module:?}");
    for line in rapid.lines().filter(|l| l.trim_start().starts_with("Move")) {
        let args = line.trim().trim_end_matches(';');
        for word in args
            .split([' ', ',', '\\'])
            .filter(|w| !w.is_empty())
            .skip(1)
        {
            let id = word.trim_start_matches("WObj:=");
            assert!(valid(id), "identifier {id:?} in {line:?}");
        }
    }
    for line in rapid.lines().filter(|l| l.trim_start().starts_with('!')) {
        assert!(!line.contains('\n') && !line.contains('\r'));
    }
}

/// A stripe image and, when it decodes, reconstructed with the sample calibration: a patch or
/// a typed error naming the file.
fn image(data: &[u8]) {
    match weldpath::io::image::read(data, "fuzz.png") {
        Ok(_) => {
            let calibration = scanner::sample_calibration();
            if let Ok(mesh) =
                scanner::scan_png(data, "fuzz.png", &calibration, &scanner::sample_pose())
            {
                assert!(mesh.positions.iter().all(|p| p.is_finite()));
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.png"), "{e}"),
    }
}

/// A scanner calibration: checked and round-tripping, or a typed error naming the file.
fn calibration(data: &[u8]) {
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
}

/// The names of the entries of `dir` that `keep` accepts, sorted.
fn names(dir: &Path, keep: impl Fn(&std::fs::DirEntry) -> Option<String>) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap())
        .filter_map(|entry| keep(&entry))
        .collect()
}

#[test]
fn every_fuzz_target_and_corpus_folder_has_a_replay() {
    let fuzz = common::crate_dir().join("fuzz");
    let replays: BTreeSet<String> = REPLAYS.iter().map(|(n, _)| n.to_string()).collect();
    let folders = names(&fuzz.join("corpus"), |e| {
        e.file_type()
            .unwrap()
            .is_dir()
            .then(|| e.file_name().to_string_lossy().into_owned())
    });
    let targets = names(&fuzz.join("fuzz_targets"), |e| {
        e.file_name()
            .to_string_lossy()
            .strip_suffix(".rs")
            .map(str::to_string)
    });
    let missing: Vec<_> = folders
        .union(&targets)
        .filter(|n| !replays.contains(*n))
        .collect();
    assert!(
        missing.is_empty(),
        "no replay in crate/tests/fuzz_corpus.rs for the fuzz target(s) {missing:?}: add one to REPLAYS"
    );
    let stale: Vec<_> = replays.difference(&targets).collect();
    assert!(
        stale.is_empty(),
        "replays without a fuzz target in crate/fuzz/fuzz_targets: {stale:?}"
    );
}

#[test]
fn the_corpus_replays_without_a_panic() {
    let corpus = common::crate_dir().join("fuzz").join("corpus");
    let mut failures = Vec::new();
    let mut replayed = 0;
    for (target, replay) in REPLAYS {
        let dir = corpus.join(target);
        if !dir.is_dir() {
            // A target without seeds: nothing to replay (the other test checks the names).
            continue;
        }
        for name in names(&dir, |e| {
            e.file_type()
                .unwrap()
                .is_file()
                .then(|| e.file_name().to_string_lossy().into_owned())
        }) {
            let path = dir.join(&name);
            let data = std::fs::read(&path).unwrap();
            if let Err(panic) = catch_unwind(AssertUnwindSafe(|| replay(&data))) {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                failures.push(format!("fuzz/corpus/{target}/{name}: {message}"));
            }
            replayed += 1;
        }
    }
    assert!(replayed > 0, "the fuzz corpus is empty");
    assert!(
        failures.is_empty(),
        "{} of {replayed} corpus files failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
