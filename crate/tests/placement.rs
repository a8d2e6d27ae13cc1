//! Automatic placement (issue 17): the CAD (the T-joint, a bracket, an open box) placed on a
//! partial scan from no initial pose, at rotations uniform over SO(3) and translations up to
//! 200 mm, scanned by the sample scanner and by parry's ray caster (a second model), with
//! 0.05 mm noise and outliers. A case is
//! right when the normal chain run from the placement puts every weld point within 0.1 mm of
//! the truth; a placement returned as placed that is wrong fails the test.
//!
//! `cargo test -p weldpath --test placement` runs a few seeded cases; the rate over many is
//! `cargo test --release -p weldpath --test placement -- --ignored --nocapture` (the tally per
//! part, then all).

#![allow(clippy::unwrap_used)]

mod common;

use common::placement_cases::{
    case, random_pose, scan_of, towards_eye, Case, Model, Part, PARTS_MODELS,
};
use glam::{DAffine3, DMat3, DVec3};
use weldpath::error::{Error, PlacementFailure};
use weldpath::job::Config;
use weldpath::placement::{place, place_by_points, Placed, PlacementConfig, Placer};
use weldpath::plan::{Cad, Pipeline, Scan};
use weldpath::rng::Rng;
use weldpath::sample::{self, ScanNoise, Scanner, TJointParams};

#[derive(Debug, Default)]
struct Tally {
    cases: usize,
    right: usize,
    /// Returned as placed but wrong (weld points off by more than 0.1 mm after the chain with
    /// a GO, or the placement more than 1 mm off).
    wrong: usize,
    ambiguous: usize,
    too_little: usize,
    no_fit: usize,
    /// Placed right, but the chain said NO-GO or missed 0.1 mm.
    placed_no_go: usize,
    /// Placed with every weld point within 0.1 mm of the truth (before the chain).
    placed_within: usize,
    seconds: f64,
}

/// One case: the part at a random pose, scanned, placed, the chain run from the placement.
fn run_case(part: Part, model: Model, seed: u64, tally: &mut Tally) {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let Case {
        cad,
        clicks,
        welds_cad,
        truth_welds,
        scan,
        view,
        ..
    } = case(part, model, seed);
    let started = std::time::Instant::now();
    let result = place(
        &pipeline,
        &cad,
        &scan,
        &view,
        &welds_cad,
        &PlacementConfig::default(),
    );
    tally.seconds += started.elapsed().as_secs_f64();
    tally.cases += 1;
    let what = format!("{part:?} {model:?} seed {seed}");
    match result {
        Ok(Placed::Placed { placement, .. }) => {
            let placed_err = welds_cad
                .iter()
                .zip(&truth_welds)
                .map(|(p, t)| (placement.robot_from_cad.transform_point3(*p) - *t).length())
                .fold(0.0, f64::max);
            let outcome = common::plan(
                &cad,
                &scan,
                &clicks,
                "job.json",
                &view,
                &placement.robot_from_cad,
                &config,
            )
            .unwrap();
            let chain_err = common::worst_mm(&common::weld_errors_mm(&outcome, &truth_welds));
            let wrong = placed_err > 1.0 || (outcome.go && chain_err > 0.1);
            if placed_err <= 0.1 {
                tally.placed_within += 1;
            }
            eprintln!(
                "{what}: placed (fitness {:.3}, see-through {:.3}, rmse {:.3} mm), weld points {placed_err:.3} mm off, after the chain {chain_err:.3} mm, go {}{}{}",
                placement.fitness,
                placement.see_through,
                placement.rmse_mm,
                outcome.go,
                if wrong { "  WRONG" } else { "" },
                if outcome.go { String::new() } else { format!(" ({})", outcome.sentences().join("; ")) }
            );
            if wrong {
                tally.wrong += 1;
            } else if outcome.go && chain_err <= 0.1 {
                tally.right += 1;
            } else {
                tally.placed_no_go += 1;
            }
        }
        Ok(Placed::Ambiguous { best, competing }) => {
            let err = |pose: &DAffine3| {
                welds_cad
                    .iter()
                    .zip(&truth_welds)
                    .map(|(p, t)| (pose.transform_point3(*p) - *t).length())
                    .fold(0.0, f64::max)
            };
            eprintln!(
                "{what}: ambiguous: best fitness {:.3} see-through {:.3} ({:.2} mm off), competing (fitness, see-through, mm off) {:?}",
                best.fitness,
                best.see_through,
                err(&best.robot_from_cad),
                competing
                    .iter()
                    .map(|c| (
                        format!("{:.3}", c.fitness),
                        format!("{:.3}", c.see_through),
                        format!("{:.2}", err(&c.robot_from_cad))
                    ))
                    .collect::<Vec<_>>()
            );
            tally.ambiguous += 1;
        }
        Err(Error::Placement {
            fault: PlacementFailure::TooLittle { faces },
            ..
        }) => {
            eprintln!("{what}: too little ({faces} faces)");
            tally.too_little += 1;
        }
        Err(Error::Placement {
            fault: PlacementFailure::NoFit { fitness, .. },
            ..
        }) => {
            eprintln!("{what}: no fit ({fitness:.3})");
            tally.no_fit += 1;
        }
        Err(e) => panic!("{what}: unexpected error {e}"),
    }
}

impl Tally {
    /// One line: the counts and the mean time per case.
    fn summary(&self) -> String {
        format!(
            "{} cases: {} right, {} wrong, {} ambiguous, {} too little, {} no fit, {} placed but NO-GO; {} placed within 0.1 mm; {:.2} s per case",
            self.cases,
            self.right,
            self.wrong,
            self.ambiguous,
            self.too_little,
            self.no_fit,
            self.placed_no_go,
            self.placed_within,
            self.seconds / self.cases.max(1) as f64
        )
    }

    fn add(&mut self, other: &Tally) {
        self.cases += other.cases;
        self.right += other.right;
        self.wrong += other.wrong;
        self.ambiguous += other.ambiguous;
        self.too_little += other.too_little;
        self.no_fit += other.no_fit;
        self.placed_no_go += other.placed_no_go;
        self.placed_within += other.placed_within;
        self.seconds += other.seconds;
    }
}

/// Every part and scanner model over `seeds`: the tally per part printed, and the total.
fn run_cases(seeds: std::ops::Range<u64>) -> Tally {
    let mut tally = Tally::default();
    let mut lines = Vec::new();
    for part in [Part::TJoint, Part::Bracket, Part::OpenBox] {
        let mut of_part = Tally::default();
        for (_, model) in PARTS_MODELS.iter().filter(|(p, _)| *p == part) {
            for seed in seeds.clone() {
                run_case(part, *model, seed, &mut of_part);
            }
        }
        lines.push(format!("{part:?}: {}", of_part.summary()));
        tally.add(&of_part);
    }
    eprintln!("{}\nall: {}", lines.join("\n"), tally.summary());
    tally
}

/// A few seeded cases of each part and scanner model: none placed wrong.
#[test]
fn random_poses_are_placed_or_refused_never_wrong() {
    let tally = run_cases(1..3);
    assert_eq!(tally.wrong, 0, "{tally:?}");
    assert!(tally.right >= 1, "{tally:?}");
}

/// The rate over 25 seeds of each part and model (150 cases): printed, and no wrong placement.
#[test]
#[ignore = "the full rate measurement (about eight minutes in release on a loaded 2-core machine); run with --release --ignored --nocapture"]
fn placement_success_rate() {
    let tally = run_cases(1..26);
    assert_eq!(tally.wrong, 0, "{tally:?}");
}

/// The sample job's own scan (4° and 6 mm off the nominal) is placed right from nothing, and
/// twice the same.
#[test]
fn sample_job_is_placed_deterministically() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let job = sample::sample_job(1);
    let cad = common::sample_cad("t-joint.stl");
    let scan = Scan::from_mesh(job.scan.clone(), "scan.ply", String::new());
    let view = job.job.view.unwrap();
    let welds: Vec<DVec3> = common::tag(&cad, &job.job.clicks, &config)
        .iter()
        .map(|c| c.p2)
        .collect();
    let run = || {
        place(
            &pipeline,
            &cad,
            &scan,
            &view,
            &welds,
            &PlacementConfig::default(),
        )
        .unwrap()
    };
    let first = run();
    let Placed::Placed { placement, .. } = &first else {
        panic!("not placed: {first:?}");
    };
    let outcome = common::plan(
        &cad,
        &scan,
        &job.job.clicks,
        "job.json",
        &view,
        &placement.robot_from_cad,
        &config,
    )
    .unwrap();
    let worst = common::worst_mm(&common::weld_errors_mm(&outcome, &job.expected_weld_points));
    assert!(
        outcome.go && worst < 0.1,
        "go {} worst {worst:.3} mm",
        outcome.go
    );
    // Again, one candidate per step as the browser runs it: the same placement, and the
    // progress counts every candidate once.
    let mut placer = Placer::new(
        &pipeline,
        &cad,
        &scan,
        &view,
        &welds,
        &PlacementConfig::default(),
    )
    .unwrap();
    let total = placer.total();
    let mut done = Vec::new();
    while let Some(progress) = placer.step() {
        assert_eq!(progress.total, total);
        done.push(progress.done);
    }
    assert!(total > 0);
    assert_eq!(done, (1..=total).collect::<Vec<_>>());
    assert_eq!(
        placer.finish().unwrap(),
        first,
        "the same inputs, stepped, gave another placement"
    );
}

/// A scan of the base plate's underside alone (one plane) is refused, saying what to scan.
#[test]
fn one_plane_scan_is_refused() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let cad = common::sample_cad("t-joint.stl");
    let scanner = Scanner {
        eye: DVec3::new(0.0, 0.0, -500.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        ..sample::sample_scanner()
    };
    let points = common::point_scan(&cad.mesh, &scanner, &ScanNoise::default(), 7);
    let scan = Scan::from_mesh(points, "underside.ply", String::new());
    let err = place(
        &pipeline,
        &cad,
        &scan,
        &scanner.view(100.0, 1500.0),
        &[],
        &PlacementConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            Error::Placement {
                fault: PlacementFailure::TooLittle { faces: 1 },
                ..
            }
        ),
        "{err}"
    );
    let message = err.to_string();
    assert!(
        message.contains("at least two faces") && message.contains("underside.ply"),
        "{message}"
    );
}

/// A scan of another part (a box 300 x 220 x 120 mm) is not placed as the T-joint: seen at a
/// corner (three faces), and (issue 17) near the edges of its top (one large face and a strip
/// of a side, where the T-joint's base plate could lie on the top with nothing to pin it).
#[test]
fn scan_of_another_part_is_refused() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let cad = common::sample_cad("t-joint.stl");
    let other = common::cuboid_mm(
        DVec3::new(0.0, 0.0, 60.0),
        DVec3::new(150.0, 110.0, 60.0),
        DMat3::IDENTITY,
    );
    for (seed, target, direction) in [
        (
            3,
            DVec3::new(150.0, 110.0, 120.0),
            DVec3::new(0.5, 0.5, 0.7),
        ),
        (4, DVec3::new(120.0, 0.0, 120.0), DVec3::new(0.6, 0.05, 1.0)),
        (
            5,
            DVec3::new(-120.0, 20.0, 120.0),
            DVec3::new(-0.5, 0.1, 1.0),
        ),
        (6, DVec3::new(0.0, 90.0, 120.0), DVec3::new(0.05, 0.6, 1.0)),
        (7, DVec3::new(100.0, 0.0, 120.0), DVec3::new(0.3, 0.0, 1.0)),
    ] {
        let (scan, view) = scan_of(&other, target, direction.normalize(), Model::Sample, seed);
        let result = place(
            &pipeline,
            &cad,
            &scan,
            &view,
            &[],
            &PlacementConfig::default(),
        );
        assert!(
            !matches!(result, Ok(Placed::Placed { .. })),
            "seed {seed}: placed a box as the T-joint: {result:?}"
        );
    }
}

/// Three points: the T-joint at a random pose from three CAD corners and the matching scan
/// points 1.5 mm off; collinear and mismatched triples refused.
#[test]
fn three_point_placement() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let cad = common::sample_cad("t-joint.stl");
    let clicks = sample::sample_job(1).job.clicks;
    let welds: Vec<DVec3> = common::tag(&cad, &clicks, &config)
        .iter()
        .map(|c| c.p2)
        .collect();
    let mut rng = Rng::new(41);
    let truth = random_pose(&mut rng);
    let target = truth.transform_point3(cad.aabb.center());
    let back = truth.transform_vector3(towards_eye());
    let (scan, view) = scan_of(
        &cad.mesh.transformed(&truth),
        target,
        back,
        Model::Sample,
        41,
    );
    let p = TJointParams::default();
    let cad_points = [
        DVec3::new(-60.0, 0.5 * p.base_width, p.base_thickness),
        DVec3::new(60.0, 0.5 * p.base_width, p.base_thickness),
        DVec3::new(
            -20.0,
            0.5 * p.web_thickness,
            p.base_thickness + p.web_height,
        ),
    ];
    let scan_points = cad_points.map(|c| truth.transform_point3(c) + rng.unit_vector() * 1.5);
    let placement = place_by_points(
        &pipeline,
        &cad,
        &scan,
        &view,
        cad_points,
        scan_points,
        &PlacementConfig::default(),
    )
    .unwrap();
    let outcome = common::plan(
        &cad,
        &scan,
        &clicks,
        "job.json",
        &view,
        &placement.robot_from_cad,
        &config,
    )
    .unwrap();
    let truth_welds: Vec<DVec3> = welds.iter().map(|w| truth.transform_point3(*w)).collect();
    let worst = common::worst_mm(&common::weld_errors_mm(&outcome, &truth_welds));
    assert!(
        outcome.go && worst < 0.1,
        "go {} worst {worst:.3} mm",
        outcome.go
    );

    let line = [DVec3::ZERO, DVec3::X * 50.0, DVec3::X * 100.0];
    let err = place_by_points(
        &pipeline,
        &cad,
        &scan,
        &view,
        line,
        scan_points,
        &PlacementConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            Error::Placement {
                fault: PlacementFailure::Collinear { which: "CAD" },
                ..
            }
        ),
        "{err}"
    );
    let mut swapped = scan_points;
    swapped.swap(0, 2);
    let err = place_by_points(
        &pipeline,
        &cad,
        &scan,
        &view,
        cad_points,
        swapped,
        &PlacementConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            Error::Placement {
                fault: PlacementFailure::Mismatched { .. },
                ..
            }
        ),
        "{err}"
    );
}

/// A box (200 x 120 x 60 mm) seen at a corner cannot tell its 180° turns apart: a weld point at
/// a corner of it is refused as ambiguous (the competing placements put it elsewhere), one at
/// its centre maps onto itself under every turn and is placed.
#[test]
fn symmetric_part_is_ambiguous_unless_the_weld_points_map_onto_themselves() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let half = DVec3::new(100.0, 60.0, 30.0);
    let cad = Cad::from_mesh(
        common::cuboid_mm(DVec3::ZERO, half, DMat3::IDENTITY),
        "box.stl",
        String::new(),
    )
    .unwrap();
    let truth = random_pose(&mut Rng::new(5));
    let back = truth.transform_vector3(DVec3::new(0.5, 0.45, 0.75).normalize());
    let target = truth.transform_point3(half * 0.6);
    let (scan, view) = scan_of(
        &cad.mesh.transformed(&truth),
        target,
        back,
        Model::Sample,
        5,
    );
    let corner = [half];
    match place(
        &pipeline,
        &cad,
        &scan,
        &view,
        &corner,
        &PlacementConfig::default(),
    )
    .unwrap()
    {
        Placed::Ambiguous { best, competing } => {
            assert!(!competing.is_empty());
            // One of them is the truth.
            let right = std::iter::once(&best).chain(&competing).any(|p| {
                (p.robot_from_cad.transform_point3(half) - truth.transform_point3(half)).length()
                    < 0.1
            });
            assert!(
                right,
                "no placement at the truth among {} ",
                competing.len() + 1
            );
        }
        other => panic!("a corner of a symmetric box was placed: {other:?}"),
    }
    let centre = [DVec3::ZERO];
    match place(
        &pipeline,
        &cad,
        &scan,
        &view,
        &centre,
        &PlacementConfig::default(),
    )
    .unwrap()
    {
        Placed::Placed { placement, .. } => {
            let off = (placement.robot_from_cad.transform_point3(DVec3::ZERO)
                - truth.transform_point3(DVec3::ZERO))
            .length();
            assert!(off < 0.1, "the centre is {off:.3} mm off");
        }
        other => panic!("the centre maps onto itself, yet: {other:?}"),
    }
}

/// A large CAD (the T-joint split into over 200,000 triangles) takes the candidates' faster
/// visibility (a vertex-clustered copy's depth buffer, issue 17): placed from no pose at a
/// random pose with the weld points within 0.1 mm of the truth.
#[test]
fn large_cad_is_placed_through_its_coarser_copy() {
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let coarse = common::sample_cad("t-joint.stl");
    let n = (250_000.0 / coarse.mesh.triangles.len() as f64)
        .sqrt()
        .ceil() as usize;
    let cad = Cad::from_mesh(coarse.mesh.subdivided(n), "fine.stl", String::new()).unwrap();
    assert!(cad.mesh.triangles.len() >= 200_000);
    let clicks = sample::sample_job(1).job.clicks;
    let welds: Vec<DVec3> = common::tag(&coarse, &clicks, &config)
        .iter()
        .map(|c| c.p2)
        .collect();
    let mut rng = Rng::new(17);
    let truth = random_pose(&mut rng);
    let centre = welds.iter().sum::<DVec3>() / welds.len() as f64;
    let back = truth.transform_vector3(towards_eye());
    let (scan, view) = scan_of(
        &coarse.mesh.transformed(&truth),
        truth.transform_point3(centre),
        back,
        Model::Sample,
        17,
    );
    let placed = place(
        &pipeline,
        &cad,
        &scan,
        &view,
        &welds,
        &PlacementConfig::default(),
    )
    .unwrap();
    let Placed::Placed { placement, .. } = placed else {
        panic!("not placed: {placed:?}");
    };
    let worst = welds
        .iter()
        .map(|w| {
            (placement.robot_from_cad.transform_point3(*w) - truth.transform_point3(*w)).length()
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "a weld point is {worst:.3} mm off");
}
