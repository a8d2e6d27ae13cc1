//! Weld points moved onto real range scans (issue 12): the ten Stanford bunny scans, clicks
//! aimed from the scanner's side straight through real scan points, with the CAD (the zipper
//! mesh, placed by `bun.conf`) and in online mode; rays through holes are refused.
//!
//! The clicks are a seeded choice of scan points that the scanner saw from its side: no other
//! scan point lies in front of one along the scanner's axis (within 1 mm of the ray), and with
//! the CAD, the ray's first hit on the zipper mesh is within 1 mm of the point. Nothing about
//! the choice looks at what the translation does. The figure that matters is the distance,
//! along the ray, from the moved point to the scan point the ray was aimed through.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::DVec3;
use rand::{Rng, SeedableRng};
use weldpath::io::Units;
use weldpath::job::{Click, Config};
use weldpath::plan::{move_onto_scan, Cad, Pipeline, Scan};
use weldpath::translation::TranslationFailure;

mod common;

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

/// Clicks per scan and mode.
const CLICKS: usize = 48;

/// The scanner looks along -z of each scan's own frame (its points face +z).
const VIEW: DVec3 = DVec3::new(0.0, 0.0, -1.0);

/// How far back from the aimed point a click starts, mm.
const STANDOFF_MM: f64 = 300.0;

struct Stanford {
    cad: Cad,
    conf: String,
}

fn stanford() -> Option<Stanford> {
    let conf = common::shared_data_file("stanford-bunny/bun.conf")?;
    let cad = common::shared_data_file("stanford-bunny/bun_zipper.ply")?;
    Some(Stanford {
        cad: Cad::from_bytes(&cad, "bun_zipper.ply", Units::M).unwrap(),
        conf: String::from_utf8(conf).unwrap(),
    })
}

fn load_scan(name: &str) -> Scan {
    let bytes = common::shared_data_file(&format!("stanford-bunny/{name}")).unwrap();
    Scan::from_bytes(&bytes, name, Units::M).unwrap()
}

/// Scan points the scanner saw from its side: nothing of the scan in front of it along the
/// scanner's axis (within 1 mm of the ray, 1 mm ahead).
fn seen_from_the_scanner(scan: &Scan, i: usize) -> bool {
    let q = scan.points[i].as_dvec3();
    scan.points.iter().all(|p| {
        let d = p.as_dvec3() - q;
        let along = d.dot(-VIEW);
        along < 1.0 || (d - (-VIEW) * along).length() > 1.0
    })
}

/// The scan's normal at point `i`: the plane of its 40 nearest points (about 3 mm across).
fn surface_normal(scan: &Scan, i: usize) -> DVec3 {
    let near = scan.index.k_nearest(scan.points[i], 40);
    weldpath::linalg::fit_plane(near.iter().map(|&(j, _)| (scan.points[j].as_dvec3(), 1.0)))
        .unwrap()
        .0
        .normal
}

/// A seeded choice of `n` aimed scan points (indices), seen from the scanner's side.
fn aimed_points(scan: &Scan, n: usize, seed: u64, accept: impl Fn(usize) -> bool) -> Vec<usize> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut chosen = Vec::new();
    let mut tries = 0;
    while chosen.len() < n && tries < 100 * n {
        tries += 1;
        let i = rng.random_range(0..scan.points.len());
        if !chosen.contains(&i) && seen_from_the_scanner(scan, i) && accept(i) {
            chosen.push(i);
        }
    }
    assert_eq!(chosen.len(), n, "{}: too few points to aim at", scan.name);
    chosen
}

/// Distances along the ray (mm) of moved points from the aimed scan points, and the failures.
#[derive(Default)]
struct Tally {
    along_mm: Vec<f64>,
    /// Cosine of the angle between the ray and the scan's normal at the aimed point.
    cos: Vec<f64>,
    failed: Vec<(usize, String)>,
}

impl Tally {
    fn push(&mut self, moved: DVec3, aimed: DVec3, normal: DVec3) {
        self.along_mm.push((moved - aimed).dot(VIEW).abs());
        self.cos.push(normal.dot(VIEW).abs());
    }

    fn extend(&mut self, other: Tally) {
        self.along_mm.extend(other.along_mm);
        self.cos.extend(other.cos);
        self.failed.extend(other.failed);
    }

    /// Distances along the scan's normal at the aimed points.
    fn along_normal_mm(&self) -> Vec<f64> {
        self.along_mm
            .iter()
            .zip(&self.cos)
            .map(|(d, c)| d * c)
            .collect()
    }

    fn tried(&self) -> usize {
        self.along_mm.len() + self.failed.len()
    }

    fn summary(&self) -> String {
        let mut d = self.along_mm.clone();
        d.sort_by(f64::total_cmp);
        let q = |f: f64| {
            d.get(((d.len() as f64 - 1.0) * f).round() as usize)
                .copied()
        };
        let mut kinds: Vec<String> = self.failed.iter().map(|f| f.1.clone()).collect();
        kinds.sort();
        kinds.dedup();
        let failed: Vec<String> = kinds
            .iter()
            .map(|k| {
                let n = self.failed.iter().filter(|f| &f.1 == k).count();
                format!("{n} × {k}")
            })
            .collect();
        format!(
            "tried {} moved {} | along the ray: median {:.3} p90 {:.3} p99 {:.3} max {:.3} mm | failed {:?}",
            self.tried(),
            d.len(),
            q(0.5).unwrap_or(f64::NAN),
            q(0.9).unwrap_or(f64::NAN),
            q(0.99).unwrap_or(f64::NAN),
            q(1.0).unwrap_or(f64::NAN),
            failed
        )
    }
}

/// With the CAD: each click tagged on the zipper mesh (CAD frame), moved onto the scan at the
/// true pose as `evaluate` does.
fn with_cad(data: &Stanford, name: &str, scan: &Scan, config: &Config) -> Tally {
    let robot_from_cad = common::bunny_world_from_scan(&data.conf, name).inverse();
    let cad_from_robot = robot_from_cad.inverse();
    let pipeline = Pipeline::new(config);
    // The CAD's first hit along the aimed ray must be the aimed point's surface.
    let click = |q: DVec3| Click {
        origin: cad_from_robot
            .transform_point3(q - VIEW * STANDOFF_MM)
            .to_array(),
        direction: cad_from_robot.transform_vector3(VIEW).to_array(),
    };
    let on_cad = |i: usize| {
        let q = scan.points[i].as_dvec3();
        let c = click(q);
        data.cad
            .index
            .cast_ray(&data.cad.mesh, c.origin(), c.direction(), f64::MAX)
            .is_some_and(|h| (robot_from_cad.transform_point3(h.point) - q).length() < 1.0)
    };
    let aimed = aimed_points(scan, CLICKS, 12, on_cad);
    let clicks: Vec<Click> = aimed
        .iter()
        .map(|&i| click(scan.points[i].as_dvec3()))
        .collect();
    let control = pipeline
        .tag(
            &data.cad,
            &clicks,
            "clicks.json",
            &mut weldpath::plan::NoHooks,
        )
        .unwrap();
    let mut tally = Tally::default();
    for (k, (c, &i)) in control.iter().zip(&aimed).enumerate() {
        let q = scan.points[i].as_dvec3();
        match move_onto_scan(scan, c, &robot_from_cad, config) {
            Ok(m) => tally.push(m.point, q, surface_normal(scan, i)),
            Err(e) => tally.failed.push((k, e.to_string())),
        }
    }
    tally
}

/// Online mode: the clicks are rays in the scan's frame, tagged on the scan itself.
fn online(scan: &Scan, config: &Config) -> Tally {
    let pipeline = Pipeline::new(config);
    let aimed = aimed_points(scan, CLICKS, 21, |_| true);
    let mut tally = Tally::default();
    for (k, &i) in aimed.iter().enumerate() {
        let q = scan.points[i].as_dvec3();
        let click = Click {
            origin: (q - VIEW * STANDOFF_MM).to_array(),
            direction: VIEW.to_array(),
        };
        match pipeline.tag_online(scan, &[click], "clicks.json") {
            Ok(c) => tally.push(c[0].p2, q, surface_normal(scan, i)),
            Err(e) => tally.failed.push((k, e.to_string())),
        }
    }
    tally
}

#[test]
fn clicks_through_real_scan_points_land_on_them() {
    let Some(data) = stanford() else { return };
    let config = Config::default();
    let mut all_cad = Tally::default();
    let mut all_online = Tally::default();
    for name in SCANS {
        let scan = load_scan(name);
        let cad = with_cad(&data, name, &scan, &config);
        let on = online(&scan, &config);
        eprintln!("{name} with the CAD: {}", cad.summary());
        eprintln!("{name} online:       {}", on.summary());
        all_cad.extend(cad);
        all_online.extend(on);
    }
    eprintln!("all with the CAD: {}", all_cad.summary());
    eprintln!("all online:       {}", all_online.summary());
    for (mode, t) in [("with the CAD", &all_cad), ("online", &all_online)] {
        let moved = t.along_mm.len() as f64 / t.tried() as f64;
        assert!(moved >= 0.99, "{mode}: {:.1} % moved", 100.0 * moved);
        let within = t.along_mm.iter().filter(|&&d| d <= 0.3).count();
        eprintln!(
            "{mode}: {within} of {} within 0.3 mm along the ray",
            t.along_mm.len()
        );
        assert!(
            within * 100 >= t.along_mm.len() * 99,
            "{mode}: {within} within 0.3 mm"
        );
        // The few beyond: the aimed points themselves are 0.25-0.34 mm off the plane of their
        // neighbours there (the scanner's noise grows with the slope: its normal scatter
        // there is 0.24 mm), and 0.3 mm along the normal is 0.66 mm along a ray 63 degrees off
        // it. Along the surface's normal every moved point is within that noise of the aimed
        // one.
        let worst = common::worst_mm(&t.along_mm);
        let normal = common::worst_mm(&t.along_normal_mm());
        eprintln!("{mode}: worst {worst:.3} mm along the ray, {normal:.3} mm along the normal");
        assert!(worst <= 0.7, "{mode}: {worst:.3} mm along the ray");
        assert!(normal <= 0.35, "{mode}: {normal:.3} mm along the normal");
    }
}

/// A disc of the scan removed around an aimed point: the ray through its middle must be refused
/// (with the CAD and online), never moved onto a surface guessed across the hole.
#[test]
fn rays_through_holes_in_a_real_scan_are_refused() {
    let Some(data) = stanford() else { return };
    let config = Config::default();
    let name = "bun045.ply";
    let full = load_scan(name);
    let robot_from_cad = common::bunny_world_from_scan(&data.conf, name).inverse();
    let cad_from_robot = robot_from_cad.inverse();
    let pipeline = Pipeline::new(&config);
    let aimed = aimed_points(&full, 6, 5, |_| true);
    for radius_mm in [2.5, 4.0] {
        for &i in &aimed {
            let q = full.points[i].as_dvec3();
            let kept: Vec<glam::Vec3> = full
                .points
                .iter()
                .copied()
                .filter(|p| {
                    let d = p.as_dvec3() - q;
                    (d - VIEW * d.dot(VIEW)).length() > radius_mm
                })
                .collect();
            let holed = Scan::from_mesh(
                weldpath::mesh::Mesh::from_points(kept),
                "holed.ply",
                String::new(),
            );
            let ray = Click {
                origin: (q - VIEW * STANDOFF_MM).to_array(),
                direction: VIEW.to_array(),
            };
            let online = pipeline.tag_online(&holed, &[ray], "clicks.json");
            assert!(
                online.is_err(),
                "online: a {radius_mm} mm hole at {q:?} was crossed: {:?}",
                online.map(|c| c[0].p2)
            );
            let click = Click {
                origin: cad_from_robot.transform_point3(ray.origin()).to_array(),
                direction: cad_from_robot.transform_vector3(VIEW).to_array(),
            };
            let Ok(control) = pipeline.tag(
                &data.cad,
                &[click],
                "clicks.json",
                &mut weldpath::plan::NoHooks,
            ) else {
                continue;
            };
            let moved = move_onto_scan(&holed, &control[0], &robot_from_cad, &config);
            assert!(
                matches!(
                    moved,
                    Err(TranslationFailure::Missed | TranslationFailure::Sparse)
                ),
                "with the CAD: a {radius_mm} mm hole at {q:?} was crossed: {moved:?}"
            );
        }
    }
}

/// The whole chain on a real scan (issue 12): bun045 against the zipper mesh, the clicks through
/// its points, from the `bun.conf` pose itself and from 5 degrees and 5 mm off it.
#[test]
fn the_chain_on_a_real_scan_from_the_truth_and_off_it() {
    let Some(data) = stanford() else { return };
    let config = Config::default();
    let name = "bun045.ply";
    let scan = load_scan(name);
    let truth = common::bunny_world_from_scan(&data.conf, name).inverse();
    let cad_from_robot = truth.inverse();
    let centre = scan.points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / scan.points.len() as f64;
    let view = weldpath::job::View {
        eye: (centre - VIEW * 500.0).to_array(),
        target: centre.to_array(),
        up: [0.0, 1.0, 0.0],
        fov_y_deg: 25.0,
        width: 640,
        height: 480,
        near: 100.0,
        far: 1000.0,
    };
    let aimed = aimed_points(&scan, 12, 7, |_| true);
    let clicks: Vec<Click> = aimed
        .iter()
        .map(|&i| {
            let q = scan.points[i].as_dvec3();
            Click {
                origin: cad_from_robot
                    .transform_point3(q - VIEW * STANDOFF_MM)
                    .to_array(),
                direction: cad_from_robot.transform_vector3(VIEW).to_array(),
            }
        })
        .collect();
    let off = weldpath::sample::misplacement(5.0, 5.0, 45) * truth;
    for (start, initial) in [("the truth", truth), ("5° and 5 mm off", off)] {
        let outcome = common::plan(
            &data.cad,
            &scan,
            &clicks,
            "clicks.json",
            &view,
            &initial,
            &config,
        )
        .unwrap();
        let r = outcome.registration.as_ref().unwrap();
        let (deg, mm) = common::pose_error_deg_mm(&r.robot_from_cad, &truth);
        eprintln!(
            "{name} from {start}: {} iterations, converged {}, {deg:.3}° {mm:.3} mm from bun.conf, go {} {:?}",
            r.iterations, r.converged, outcome.go, outcome.checks
        );
        assert!(deg < 0.2 && mm < 0.5, "from {start}: {deg}° {mm} mm");
        assert!(
            r.converged,
            "from {start}: not converged in {} iterations",
            r.iterations
        );
        assert!(outcome.go, "from {start}: {:?}", outcome.checks);
    }
}

/// The real holes of a range scan, mm: enclosed runs of empty cells of its range grid (the PLY's
/// `range_grid` element: one line per cell, `0` or `1 <vertex>`) of at least `min_cells` cells,
/// each as the centroid of the scan points around it and their plane's normal, facing the
/// scanner.
fn real_holes(name: &str, min_cells: usize) -> Vec<(DVec3, DVec3)> {
    let bytes = common::shared_data_file(&format!("stanford-bunny/{name}")).unwrap();
    let text = String::from_utf8(bytes).unwrap();
    let mut lines = text.lines();
    let (mut vertices, mut cols, mut rows) = (0, 0, 0);
    for line in lines.by_ref() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["element", "vertex", n] => vertices = n.parse().unwrap(),
            ["obj_info", "num_cols", n] => cols = n.parse().unwrap(),
            ["obj_info", "num_rows", n] => rows = n.parse().unwrap(),
            ["end_header"] => break,
            _ => {}
        }
    }
    let points: Vec<DVec3> = lines
        .by_ref()
        .take(vertices)
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .take(3)
                .map(|x| x.parse().unwrap())
                .collect();
            DVec3::new(v[0], v[1], v[2]) * 1000.0
        })
        .collect();
    let grid: Vec<Option<usize>> = lines
        .take(cols * rows)
        .map(|l| {
            let v: Vec<usize> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (v[0] == 1).then(|| v[1])
        })
        .collect();
    let mut seen = vec![false; grid.len()];
    let mut holes = Vec::new();
    for start in 0..grid.len() {
        if grid[start].is_some() || seen[start] {
            continue;
        }
        let (mut stack, mut cells, mut open) = (vec![start], Vec::new(), false);
        seen[start] = true;
        while let Some(c) = stack.pop() {
            cells.push(c);
            let (x, y) = (c % cols, c / cols);
            open |= x == 0 || y == 0 || x == cols - 1 || y == rows - 1;
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx >= 0 && ny >= 0 && (nx as usize) < cols && (ny as usize) < rows {
                    let n = ny as usize * cols + nx as usize;
                    if grid[n].is_none() && !seen[n] {
                        seen[n] = true;
                        stack.push(n);
                    }
                }
            }
        }
        if open || cells.len() < min_cells {
            continue;
        }
        let mut ring = Vec::new();
        for &c in &cells {
            let (x, y) = ((c % cols) as i64, (c / cols) as i64);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let n = (y + dy) * cols as i64 + x + dx;
                    if let Some(Some(v)) = grid.get(n as usize) {
                        ring.push(points[*v]);
                    }
                }
            }
        }
        let xs: Vec<usize> = cells.iter().map(|c| c % cols).collect();
        let ys: Vec<usize> = cells.iter().map(|c| c / cols).collect();
        eprintln!(
            "{name}: hole of {} cells, columns {}-{}, rows {}-{}",
            cells.len(),
            xs.iter().min().unwrap(),
            xs.iter().max().unwrap(),
            ys.iter().min().unwrap(),
            ys.iter().max().unwrap()
        );
        let (plane, _) = weldpath::linalg::fit_plane(ring.iter().map(|p| (*p, 1.0))).unwrap();
        let normal = plane.normal * plane.normal.dot(-VIEW).signum();
        holes.push((ring.iter().sum::<DVec3>() / ring.len() as f64, normal));
    }
    holes
}

/// Issue 12: rays from the scanner's side through the real holes of the Stanford scans (30 and
/// more empty cells of the range grid, enclosed by scanned ones) are refused, online and with
/// the CAD (whose zipper mesh has surface there, filled from the other scans).
#[test]
fn rays_through_real_holes_are_refused() {
    let Some(data) = stanford() else { return };
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let mut tried = 0;
    // (bun180's hole of 39 grid cells is not one in space: scan points lie within 0.4 mm of its
    // middle, from the scan's interlaced passes.)
    for name in ["top2.ply", "chin.ply"] {
        let scan = load_scan(name);
        let robot_from_cad = common::bunny_world_from_scan(&data.conf, name).inverse();
        let cad_from_robot = robot_from_cad.inverse();
        for (hole, normal) in real_holes(name, 30) {
            tried += 1;
            // Down the hole's axis, from the scanner's side.
            let ray = Click {
                origin: (hole + normal * STANDOFF_MM).to_array(),
                direction: (-normal).to_array(),
            };
            let online = pipeline.tag_online(&scan, &[ray], "clicks.json");
            let nearest = scan.index.nearest(hole.as_vec3()).unwrap().1;
            let lateral = scan
                .points
                .iter()
                .map(|p| {
                    (p.as_dvec3() - hole)
                        .reject_from_normalized(normal)
                        .length()
                })
                .fold(f64::INFINITY, f64::min);
            eprintln!("{name}: hole at {hole:?} (nearest point {nearest:.2} mm, {lateral:.2} mm off the ray): online {:?}", online.as_ref().map(|c| c[0].p2));
            // Online the first scanned crossing counts: a surface seen through the hole, never
            // one guessed across it (within 1 mm of the hole's plane).
            if let Ok(c) = &online {
                let off_plane = (c[0].p2 - hole).dot(normal).abs();
                let support = scan.index.nearest(c[0].p2.as_vec3()).unwrap().1;
                assert!(
                    off_plane > 1.0 && support < 0.5,
                    "{name}: online, the hole at {hole:?} was crossed at {:?}",
                    c[0].p2
                );
            }
            let click = Click {
                origin: cad_from_robot.transform_point3(ray.origin()).to_array(),
                direction: cad_from_robot.transform_vector3(-normal).to_array(),
            };
            let control = pipeline
                .tag(
                    &data.cad,
                    &[click],
                    "clicks.json",
                    &mut weldpath::plan::NoHooks,
                )
                .unwrap();
            let moved = move_onto_scan(&scan, &control[0], &robot_from_cad, &config);
            eprintln!("{name}: hole at {hole:?}: with the CAD {moved:?}");
            assert!(
                matches!(moved, Err(TranslationFailure::Missed)),
                "{name}: with the CAD, the hole at {hole:?} was crossed: {moved:?}"
            );
        }
    }
    assert_eq!(tried, 4, "the real holes of 30 cells or more");
}
