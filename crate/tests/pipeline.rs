//! The whole offline and online chain on generated cases with known truth: a T-joint misplaced
//! by 2-6 degrees and 3-10 mm, scanned partially with 0.05 mm noise and 0.5 % outliers, as a
//! point cloud and as a mesh; a deformed part that must be refused; online mode.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DAffine3, DVec3};
use weldpath::checks::{Check, FreeMotion};
use weldpath::job::{Click, Config, IcpMethod, Matching};
use weldpath::mesh::Mesh;
use weldpath::plan::{Cad, NoHooks, Outcome, Pipeline, Scan};

mod common;
use weldpath::sample::{self, ScanNoise, TJointParams};

struct Case {
    outcome: Outcome,
    truth: Vec<DVec3>,
    robot_from_cad_true: DAffine3,
}

/// Scans the T-joint (optionally deformed) placed by `robot_from_cad_true`, then plans the
/// sample job's clicks and view against it.
fn run_case(
    robot_from_cad_true: DAffine3,
    meshed: bool,
    lean_deg: f64,
    seed: u64,
    config: &Config,
) -> Case {
    let job = sample::sample_job(1).job;
    let real = sample::t_joint(&TJointParams {
        web_lean_deg: lean_deg,
        ..TJointParams::default()
    });
    let part = real.transformed(&robot_from_cad_true);
    let scan_mesh = sample::simulate_scan(
        &part,
        &sample::sample_scanner(),
        &ScanNoise::default(),
        seed,
        meshed,
    );
    let scan_mesh = if meshed {
        scan_mesh
    } else {
        Mesh::from_points(scan_mesh.positions)
    };
    let cad = common::sample_cad("tjoint.stl");
    let control = common::tag(&cad, &job.clicks, config);
    let truth = control
        .iter()
        .map(|c| robot_from_cad_true.transform_point3(c.p2))
        .collect();
    let scan = Scan::from_mesh(scan_mesh, "scan.ply", String::new());
    let view = job.view.unwrap();
    let outcome = common::plan(
        &cad,
        &scan,
        &job.clicks,
        "clicks.json",
        &view,
        &DAffine3::IDENTITY,
        config,
    )
    .unwrap();
    Case {
        outcome,
        truth,
        robot_from_cad_true,
    }
}

/// The case's weld point errors, mm ([`common::weld_errors_mm`]).
fn weld_errors(case: &Case) -> Vec<f64> {
    common::weld_errors_mm(&case.outcome, &case.truth)
}

/// The registered pose's error against the truth, degrees and mm
/// ([`common::pose_error_deg_mm`]).
fn pose_error(case: &Case) -> (f64, f64) {
    let reg = case.outcome.registration.as_ref().unwrap().robot_from_cad;
    common::pose_error_deg_mm(&reg, &case.robot_from_cad_true)
}

/// Misplacements spanning the range: 2-6 degrees, 3-10 mm, random axes.
fn misplacements() -> Vec<(f64, f64, u64)> {
    vec![
        (2.0, 3.0, 11),
        (3.5, 10.0, 12),
        (6.0, 6.0, 13),
        (6.0, 10.0, 14),
        (4.5, 8.0, 15),
    ]
}

#[test]
fn misplaced_part_weld_points_within_0_1_mm_point_cloud() {
    for (deg, mm, seed) in misplacements() {
        let t = sample::misplacement(deg, mm, seed);
        let case = run_case(t, false, 0.0, seed, &Config::default());
        let errors = weld_errors(&case);
        let (angle, offset) = pose_error(&case);
        let worst = common::worst_mm(&errors);
        eprintln!("cloud {deg} deg {mm} mm seed {seed}: worst weld error {worst:.4} mm, pose error {angle:.4} deg {offset:.4} mm, global {:.4}", case.outcome.global.unwrap().rmse_mm);
        assert!(
            case.outcome.go,
            "{deg} deg {mm} mm: {:?}",
            case.outcome.checks
        );
        assert!(worst < 0.1, "{deg} deg {mm} mm: weld errors {errors:?}");
    }
}

#[test]
fn misplaced_part_weld_points_within_0_1_mm_meshed_scan() {
    for (deg, mm, seed) in misplacements() {
        let t = sample::misplacement(deg, mm, seed + 100);
        let case = run_case(t, true, 0.0, seed, &Config::default());
        let errors = weld_errors(&case);
        let worst = common::worst_mm(&errors);
        eprintln!("meshed {deg} deg {mm} mm: worst weld error {worst:.4} mm");
        assert!(
            case.outcome.go,
            "{deg} deg {mm} mm: {:?}",
            case.outcome.checks
        );
        assert!(worst < 0.1, "{deg} deg {mm} mm: weld errors {errors:?}");
    }
}

#[test]
fn every_method_and_direction_recovers_the_pose() {
    let t = sample::misplacement(4.0, 6.0, 21);
    for method in [IcpMethod::PointToPlane, IcpMethod::PointToPoint] {
        for matching in [Matching::ScanToCad, Matching::CadToScan] {
            let mut config = Config::default();
            config.icp.method = method;
            config.icp.matching = matching;
            // Point-to-point slides slowly along directions few points pin down.
            config.icp.max_iterations = 500;
            let case = run_case(t, false, 0.0, 5, &config);
            let (angle, offset) = pose_error(&case);
            let worst = common::worst_mm(&weld_errors(&case));
            let reg = case.outcome.registration.as_ref().unwrap();
            eprintln!(
                "{} {:?}: {} iterations, pose error {angle:.4} deg {offset:.4} mm, weld {worst:.4} mm",
                method.name(),
                matching,
                reg.iterations
            );
            assert!(
                angle < 0.05 && offset < 0.2,
                "{method:?} {matching:?}: {angle} deg {offset} mm"
            );
            assert!(worst < 0.1, "{method:?} {matching:?}: {worst} mm");
        }
    }
}

#[test]
fn leaning_web_is_refused() {
    for (lean, seed) in [(6.0, 31), (-6.0, 32), (3.0, 33)] {
        let t = sample::misplacement(3.0, 5.0, seed);
        let case = run_case(t, false, lean, seed, &Config::default());
        eprintln!(
            "lean {lean} deg: global {:.3} mm, local {:?}, overlap {:.3}: {:?}",
            case.outcome.global.unwrap().rmse_mm,
            case.outcome.local_rmse_mm,
            case.outcome.global.unwrap().overlap,
            case.outcome.checks
        );
        assert!(!case.outcome.go, "a web leaning {lean} deg must be refused");
        // The leaning web is a shape difference: the global RMSE check is what refuses it.
        let global = case.outcome.checks.iter().find_map(|c| match c {
            Check::GlobalRmse {
                rmse_mm,
                threshold_mm,
            } => Some((*rmse_mm, *threshold_mm)),
            _ => None,
        });
        let (rmse, threshold) = global.unwrap_or_else(|| {
            panic!(
                "lean {lean} deg: no global RMSE check failed: {:?}",
                case.outcome.checks
            )
        });
        assert!(rmse > threshold, "lean {lean} deg: {rmse} <= {threshold}");
    }
}

#[test]
fn online_mode_picks_on_the_scan() {
    let sj = sample::sample_job(3);
    let scan = Scan::from_mesh(sj.scan.clone(), "scan.ply", String::new());
    // Rays in robot coordinates aimed at the true weld points from the scanner's side.
    let eye = DVec3::from_array(sj.job.view.unwrap().eye);
    let clicks: Vec<Click> = sj
        .expected_weld_points
        .iter()
        .map(|p| Click {
            origin: eye.to_array(),
            direction: (*p - eye).normalize().to_array(),
        })
        .collect();
    let outcome = Pipeline::new(&Config::default())
        .run_online(&scan, &clicks, "clicks.json", &mut NoHooks)
        .unwrap();
    assert!(outcome.go && outcome.registration.is_none());
    for (p, truth) in outcome.points.iter().zip(&sj.expected_weld_points) {
        let e = (p.weld.position - *truth).length();
        assert!(e < 0.1, "online weld point {e} mm off");
        assert!(p.cad.is_none());
    }
    let missed = [Click {
        origin: [1000.0, 1000.0, 1000.0],
        direction: [1.0, 0.0, 0.0],
    }];
    let e = Pipeline::new(&Config::default())
        .run_online(&scan, &missed, "clicks.json", &mut NoHooks)
        .unwrap_err()
        .to_string();
    // Issue 13: counted from 1, as the point list counts.
    assert!(
        e.contains("click 1 does not hit") && e.contains("clicks.json"),
        "{e}"
    );
}

/// Issue 6: a scan that leaves a direction free is refused, naming the direction.
#[test]
fn scan_that_leaves_the_slide_free_is_refused() {
    // The same T-joint without its rib: nothing in the scanned middle stops a slide along x.
    let params = TJointParams {
        rib_leg: 0.0,
        rib_thickness: 0.0,
        ..TJointParams::default()
    };
    let cad = Cad::from_mesh(sample::t_joint(&params), "plain.stl", String::new()).unwrap();
    let t = sample::misplacement(4.0, 6.0, 41);
    let scan = common::point_scan(
        &cad.mesh.transformed(&t),
        &sample::sample_scanner(),
        &ScanNoise::default(),
        41,
    );
    let scan = Scan::from_mesh(scan, "scan.ply", String::new());
    let job = sample::sample_job(1).job;
    let outcome = common::plan(
        &cad,
        &scan,
        &job.clicks,
        "clicks.json",
        &job.view.unwrap(),
        &DAffine3::IDENTITY,
        &Config::default(),
    )
    .unwrap();
    assert!(!outcome.go);
    let Some(FreeMotion::Slide { direction }) = outcome.free_motion else {
        panic!("a free slide expected: {:?}", outcome.free_motion);
    };
    // The weld runs along x: that is the slide nothing stops.
    assert!(direction[0].abs() > 0.99, "{direction:?}");
    assert!(
        outcome.checks.contains(&Check::FreeMotion {
            motion: FreeMotion::Slide { direction }
        }),
        "{:?}",
        outcome.checks
    );
}

/// Issue 6: GO cases are repeatable from perturbed starts.
#[test]
fn go_cases_are_repeatable_from_perturbed_starts() {
    let t = sample::misplacement(5.0, 8.0, 51);
    let case = run_case(t, false, 0.0, 51, &Config::default());
    let spread = case.outcome.spread_mm.expect("spread measured");
    eprintln!("spread from 4 perturbed starts: {spread:.5} mm");
    // The starts fit a quarter of the points: their spread is that smaller fit's noise.
    assert!(case.outcome.go && spread < 0.05, "{spread}");
}

/// Coarser and finer scanners than the sample's: 0.25, 1 and 1.5 mm point spacing.
/// The sample T-joint as the CAD model and the sample job's clicks tagged on it.
fn sample_cad_and_control() -> (Cad, Vec<weldpath::tagging::ControlPoint>) {
    let job = sample::sample_job(1).job;
    let cad = common::sample_cad("t.stl");
    let control = common::tag(&cad, &job.clicks, &Config::default());
    (cad, control)
}

/// `plan` of the sample job's clicks and view (default config, identity start) on `scan`, and
/// the worst distance of its weld points from the clicks' CAD points moved by the truth `t`.
fn plan_sample_clicks(
    cad: &Cad,
    scan: &Scan,
    control: &[weldpath::tagging::ControlPoint],
    t: &DAffine3,
) -> (Outcome, f64) {
    let job = sample::sample_job(1).job;
    let outcome = common::plan(
        cad,
        scan,
        &job.clicks,
        "c.json",
        &job.view.unwrap(),
        &DAffine3::IDENTITY,
        &Config::default(),
    )
    .unwrap();
    let truth: Vec<DVec3> = control.iter().map(|c| t.transform_point3(c.p2)).collect();
    let worst = common::worst_mm(&common::weld_errors_mm(&outcome, &truth));
    (outcome, worst)
}

#[test]
fn scan_spacing_from_fine_to_coarse() {
    let (cad, control) = sample_cad_and_control();
    for (scale, seed) in [(0.5, 61u64), (2.0, 62), (3.0, 63)] {
        let base = sample::sample_scanner();
        let scanner = sample::Scanner {
            width: (base.width as f64 / scale) as u32,
            height: (base.height as f64 / scale) as u32,
            ..base
        };
        let t = sample::misplacement(5.0, 7.0, seed);
        let s = common::point_scan(
            &cad.mesh.transformed(&t),
            &scanner,
            &ScanNoise::default(),
            seed,
        );
        let scan = Scan::from_mesh(s, "s.ply", String::new());
        let (outcome, worst) = plan_sample_clicks(&cad, &scan, &control, &t);
        eprintln!(
            "spacing {:.2} mm: {} points, worst weld {worst:.4} mm, overlap {:.3}",
            scan.spacing_mm,
            scan.mesh.positions.len(),
            outcome.global.unwrap().overlap
        );
        assert!(
            outcome.go,
            "spacing {:.2}: {:?}",
            scan.spacing_mm, outcome.checks
        );
        assert!(worst < 0.1, "spacing {:.2}: {worst}", scan.spacing_mm);
    }
}

#[test]
fn a_dense_scan_is_thinned_with_normals_from_the_voxel_grid() {
    // About 1M points (the sample scanner with 7x the pixels each way): the working set is
    // thinned to at most WORKING_POINTS voxel centroids whose normals come from each voxel's
    // 3 x 3 x 3 block of original points. They must agree with PCA over 16 neighbours, and the
    // plan must be as accurate as on a sparse scan.
    let (cad, control) = sample_cad_and_control();
    let base = sample::sample_scanner();
    let scanner = sample::Scanner {
        width: base.width * 7,
        height: base.height * 7,
        ..base
    };
    let t = sample::misplacement(4.0, 6.0, 71);
    let s = common::point_scan(
        &cad.mesh.transformed(&t),
        &scanner,
        &ScanNoise::default(),
        71,
    );
    assert!(s.positions.len() > 800_000, "{}", s.positions.len());
    let scan = Scan::from_mesh(s, "s.ply", String::new());
    assert!(scan.points.len() <= weldpath::plan::WORKING_POINTS);
    assert!(scan.points.len() > weldpath::plan::WORKING_POINTS / 2);
    let pca = weldpath::spatial::estimate_normals(
        &Mesh::from_points(scan.points.clone()),
        &scan.index,
        16,
        None,
    );
    // The truth: the normal of the part's nearest face (its faces are planar).
    let part = cad.mesh.transformed(&t);
    let faces: Vec<(DVec3, DVec3, DVec3)> = part
        .triangles
        .iter()
        .map(|tri| {
            let [a, b, c] = tri.map(|i| part.positions[i as usize].as_dvec3());
            (a, b, c)
        })
        .collect();
    let true_normal = |p: DVec3| {
        let mut best = (f64::INFINITY, DVec3::ZERO);
        for &(a, b, c) in &faces {
            let tri = parry3d::shape::Triangle::new(a.as_vec3(), b.as_vec3(), c.as_vec3());
            let d = parry3d::query::PointQuery::distance_to_local_point(&tri, p.as_vec3(), true);
            if (d as f64) < best.0 {
                best = (d as f64, (b - a).cross(c - a).normalize_or_zero());
            }
        }
        best.1
    };
    let cos10 = 10f64.to_radians().cos();
    let (mut block_ok, mut pca_ok) = (0usize, 0usize);
    for ((p, n), m) in scan.points.iter().zip(&scan.normals).zip(&pca) {
        let truth = true_normal(p.as_dvec3());
        block_ok += usize::from(n.as_dvec3().dot(truth).abs() >= cos10);
        pca_ok += usize::from(m.as_dvec3().dot(truth).abs() >= cos10);
    }
    let share = |k: usize| k as f64 / scan.points.len() as f64;
    eprintln!(
        "dense scan: {} working points, spacing {:.3} mm; normals within 10 deg of the part's: voxel blocks {:.2} %, 16-NN PCA {:.2} %",
        scan.points.len(),
        scan.spacing_mm,
        100.0 * share(block_ok),
        100.0 * share(pca_ok)
    );
    // 0.05 mm noise over sub-millimetre neighbourhoods and the 0.5 % outliers keep both near
    // 89 % at 10 degrees; the voxel blocks must be as good as the neighbour queries.
    assert!(share(block_ok) > 0.85, "{}", share(block_ok));
    assert!(
        block_ok as f64 >= 0.98 * pca_ok as f64,
        "voxel-block normals {block_ok} against 16-NN PCA {pca_ok}"
    );
    let (outcome, worst) = plan_sample_clicks(&cad, &scan, &control, &t);
    eprintln!("dense scan: worst weld {worst:.4} mm");
    assert!(outcome.go, "{:?}", outcome.checks);
    assert!(worst < 0.05, "{worst}");
}
