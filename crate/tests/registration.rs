//! Seeded property test: random rigid transforms of the visible CAD are recovered by ICP, on
//! noise-free scans (to 0.01 mm at the part's corners) and noisy ones (to 0.05 mm), in both matching directions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::DAffine3;
use weldpath::job::{Config, Matching};
use weldpath::plan::{self, Cad, Scan};
use weldpath::registration::register;
use weldpath::rng::Rng;
use weldpath::sample::{self, ScanNoise};

mod common;

#[test]
fn random_rigid_transforms_are_recovered() {
    let cad = common::sample_cad("t.stl");
    let view = sample::sample_job(1).job.view.unwrap();
    let config = Config::default();
    let visible = plan::Pipeline::new(&config)
        .visibility(&cad, &view, DAffine3::IDENTITY, None, &mut plan::NoHooks)
        .unwrap()
        .surface;
    let mut rng = Rng::new(99);
    for case in 0..12u64 {
        let deg = rng.uniform(0.5, 6.0);
        let mm = rng.uniform(0.5, 10.0);
        let truth = sample::misplacement(deg, mm, 1000 + case);
        let noisy = case % 2 == 1;
        let noise = if noisy {
            ScanNoise::default()
        } else {
            ScanNoise::none()
        };
        let scan = common::point_scan(
            &cad.mesh.transformed(&truth),
            &sample::sample_scanner(),
            &noise,
            case,
        );
        let scan = Scan::from_mesh(scan, "s.ply", String::new());
        for matching in [Matching::ScanToCad, Matching::CadToScan] {
            let mut icp = config.icp;
            icp.matching = matching;
            let reg = register(&visible, scan.view(), DAffine3::IDENTITY, &icp, |_| true).unwrap();
            let (angle, offset) = common::pose_error_deg_mm(&reg.robot_from_cad, &truth);
            // Worst displacement of the part's corners, mm.
            let worst = cad_corners(&cad)
                .iter()
                .map(|c| {
                    (reg.robot_from_cad.transform_point3(*c) - truth.transform_point3(*c)).length()
                })
                .fold(0.0, f64::max);
            // Noise-free, what remains is f32 storage and edge samples on the neighbouring face;
            // CAD-to-scan also pulls the CAD samples beyond the partial scan's borders.
            let limit = match (noisy, matching) {
                (false, Matching::ScanToCad) => 0.01,
                _ => 0.05,
            };
            assert!(
                worst < limit,
                "case {case} ({deg:.2} deg, {mm:.2} mm, {matching:?}, noisy {noisy}): off by {worst:.5} mm at a corner ({angle:.5} deg, {offset:.5} mm)"
            );
            assert!(reg.converged, "case {case} {matching:?} did not converge");
        }
    }
}

fn cad_corners(cad: &Cad) -> Vec<glam::DVec3> {
    let b = cad.aabb;
    (0..8)
        .map(|i| {
            glam::DVec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            )
        })
        .collect()
}
