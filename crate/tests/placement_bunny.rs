//! Automatic placement on a curved part (issue 17): the Stanford bunny's zipper mesh (the
//! CAD, in its file's frame) placed on each of its ten real range scans from no initial pose
//! at all, the view a camera on the scanner's axis (each scan is in its scanner's frame, the
//! scanner looking along -z). The truth is `bun.conf`: `robot_from_cad` is the inverse of the
//! scan's `world_from_scan`. A scan is right within 0.2° and 0.5 mm of it; a scan returned as
//! placed farther off is wrong, and none may be. Shared data (`stanford-bunny/`, metres, read
//! as mm); skipped with a note when it is missing.

#![allow(clippy::unwrap_used)]

mod common;

use glam::DVec3;
use weldpath::error::Error;
use weldpath::io::Units;
use weldpath::job::{Config, View};
use weldpath::placement::{place, Placed, PlacementConfig};
use weldpath::plan::{Cad, Pipeline, Scan};

/// The ten range scans of the Stanford bunny.
const SCANS: [&str; 10] = [
    "bun000.ply",
    "bun045.ply",
    "bun090.ply",
    "bun180.ply",
    "bun270.ply",
    "bun315.ply",
    "top2.ply",
    "top3.ply",
    "chin.ply",
    "ear_back.ply",
];

/// The camera on the scanner's axis, 500 mm out along +z from the scan's centroid, looking at
/// it (the scanner looks along -z of its frame).
fn scanner_view(scan: &Scan) -> View {
    let centre = scan.points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / scan.points.len() as f64;
    View {
        eye: (centre + DVec3::Z * 500.0).to_array(),
        target: centre.to_array(),
        up: [0.0, 1.0, 0.0],
        fov_y_deg: 25.0,
        width: 640,
        height: 480,
        near: 100.0,
        far: 1000.0,
    }
}

/// What became of one scan.
#[derive(Debug, PartialEq)]
enum Outcome {
    Right,
    Wrong,
    Refused,
}

/// Each of the ten scans placed from nothing: at least 9 within 0.2° / 0.5 mm of `bun.conf`,
/// and none placed farther off (the rest refused); bun045 placed twice the same.
#[test]
fn bunny_is_placed_on_its_ten_range_scans_from_no_pose() {
    let (Some(conf), Some(cad)) = (
        common::shared_data_file("stanford-bunny/bun.conf"),
        common::shared_data_file("stanford-bunny/bun_zipper.ply"),
    ) else {
        return;
    };
    let conf = String::from_utf8(conf).unwrap();
    let cad = Cad::from_bytes(&cad, "bun_zipper.ply", Units::M).unwrap();
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let mut table = vec![format!(
        "{:<13} {:>9} {:>10} {:>9}  result",
        "scan", "angle °", "offset mm", "fitness"
    )];
    let mut outcomes = Vec::new();
    for name in SCANS {
        let Some(bytes) = common::shared_data_file(&format!("stanford-bunny/{name}")) else {
            return;
        };
        let scan = Scan::from_bytes(&bytes, name, Units::M).unwrap();
        let truth = common::bunny_world_from_scan(&conf, name).inverse();
        let result = place(
            &pipeline,
            &cad,
            &scan,
            &scanner_view(&scan),
            &[],
            &PlacementConfig::default(),
        );
        let (line, outcome) = match &result {
            Ok(Placed::Placed { placement, .. }) => {
                let (deg, mm) = common::pose_error_deg_mm(&placement.robot_from_cad, &truth);
                let outcome = if deg <= 0.2 && mm <= 0.5 {
                    Outcome::Right
                } else {
                    Outcome::Wrong
                };
                (
                    format!(
                        "{name:<13} {deg:>9.3} {mm:>10.3} {:>9.3}  placed{}",
                        placement.fitness,
                        if outcome == Outcome::Wrong {
                            "  WRONG"
                        } else {
                            ""
                        }
                    ),
                    outcome,
                )
            }
            Ok(Placed::Ambiguous { best, competing }) => {
                let (deg, mm) = common::pose_error_deg_mm(&best.robot_from_cad, &truth);
                (
                    format!(
                        "{name:<13} {deg:>9.3} {mm:>10.3} {:>9.3}  ambiguous ({} competing)",
                        best.fitness,
                        competing.len()
                    ),
                    Outcome::Refused,
                )
            }
            Err(e @ Error::Placement { .. }) => (
                format!("{name:<13} {:>9} {:>10} {:>9}  refused: {e}", "-", "-", "-"),
                Outcome::Refused,
            ),
            Err(e) => panic!("{name}: unexpected error {e}"),
        };
        eprintln!("{line}");
        table.push(line);
        outcomes.push(outcome);
        if name == "bun045.ply" {
            let again = place(
                &pipeline,
                &cad,
                &scan,
                &scanner_view(&scan),
                &[],
                &PlacementConfig::default(),
            );
            assert_eq!(
                format!("{again:?}"),
                format!("{result:?}"),
                "{name}: the same files gave another placement"
            );
        }
    }
    let right = outcomes.iter().filter(|o| **o == Outcome::Right).count();
    let wrong = outcomes.iter().filter(|o| **o == Outcome::Wrong).count();
    let table = table.join("\n");
    eprintln!("{table}\n{right} of 10 right, {wrong} wrong");
    assert_eq!(wrong, 0, "a scan placed wrong:\n{table}");
    assert!(right >= 9, "only {right} of 10 right:\n{table}");
}

/// A curved scan of another part is not placed: two of the bunny's range scans refused as the
/// sample T-joint (the curved scan's candidates fit it nowhere).
#[test]
fn bunny_scans_are_not_placed_as_another_part() {
    let cad = common::sample_cad("t-joint.stl");
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    for name in ["bun000.ply", "top2.ply"] {
        let Some(bytes) = common::shared_data_file(&format!("stanford-bunny/{name}")) else {
            return;
        };
        let scan = Scan::from_bytes(&bytes, name, Units::M).unwrap();
        let result = place(
            &pipeline,
            &cad,
            &scan,
            &scanner_view(&scan),
            &[],
            &PlacementConfig::default(),
        );
        assert!(
            !matches!(result, Ok(Placed::Placed { .. })),
            "{name}: placed the bunny as the T-joint: {result:?}"
        );
        eprintln!("{name} against the T-joint: {result:?}");
    }
}
