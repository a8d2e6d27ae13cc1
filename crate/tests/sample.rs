//! The demo job's geometry, scanner simulator and truth.

use std::collections::HashMap;

use glam::{DAffine3, DMat3, DVec3, Vec3};
use weldpath::job::{Approach, Clicks, Job, View};
use weldpath::mesh::Mesh;
use weldpath::sample::{
    files, misplacement, sample_job, sample_scanner, simulate_scan, t_joint, ScanNoise,
    TJointParams,
};
use weldpath::spatial::{MeshIndex, PointIndex};
use weldpath::tagging::tag;

mod common;

/// The default T-joint's volume worked out by hand, mm³: base 240·160·10, web 240·10·80, two
/// beads ½·6·6·240, the rib (½·60·60 − ½·15·15)·8.
const DEFAULT_VOLUME: f64 = 384_000.0 + 192_000.0 + 8_640.0 + 13_500.0;

fn signed_volume(mesh: &Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Every undirected edge is used exactly twice, once in each direction (closed and
/// consistently wound).
fn assert_closed_and_consistent(mesh: &Mesh) {
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
        assert_eq!(
            directed.get(&(b, a)).copied().unwrap_or(0),
            1,
            "edge {a}-{b} has no partner"
        );
    }
    let mut undirected: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *undirected.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    assert!(undirected.values().all(|&n| n % 2 == 0));
}

#[test]
fn t_joint_is_closed_outward_and_has_the_analytic_volume() {
    let params = TJointParams::default();
    let mesh = t_joint(&params);
    // Base, web, two beads (12 + 12 + 8 + 8) and the sniped rib (12).
    assert_eq!(mesh.triangles.len(), 52);
    assert_closed_and_consistent(&mesh);
    assert!((params.volume() - DEFAULT_VOLUME).abs() < 1e-9);
    let v = signed_volume(&mesh);
    assert!(v > 0.0);
    assert!(
        ((v - DEFAULT_VOLUME) / DEFAULT_VOLUME).abs() < 1e-6,
        "{v} vs {DEFAULT_VOLUME}"
    );
    let b = mesh.aabb().expect("box");
    assert_eq!(b.min, DVec3::new(-120.0, -80.0, 0.0));
    assert_eq!(b.max, DVec3::new(120.0, 80.0, 90.0));
    // Each solid is convex: every face's normal points away from all of its solid's vertices.
    let solids = components(&mesh);
    assert_eq!(solids.len(), 5, "base, web, two beads, rib");
    for (i, t) in mesh.triangles.iter().enumerate() {
        let n = mesh.face_normal(i).expect("no degenerate triangles");
        let a = mesh.positions[t[0] as usize].as_dvec3();
        let solid = &solids[solids
            .iter()
            .position(|s| s.contains(&t[0]))
            .expect("in a solid")];
        for &v in solid {
            assert!(n.dot(mesh.positions[v as usize].as_dvec3() - a) <= 1e-9);
        }
    }
}

/// The vertex sets of the mesh's connected pieces.
fn components(mesh: &Mesh) -> Vec<Vec<u32>> {
    let mut parent: Vec<usize> = (0..mesh.positions.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for t in &mesh.triangles {
        for k in 1..3 {
            let (a, b) = (
                find(&mut parent, t[0] as usize),
                find(&mut parent, t[k] as usize),
            );
            parent[a] = b;
        }
    }
    let mut groups: HashMap<usize, Vec<u32>> = HashMap::new();
    for v in 0..mesh.positions.len() {
        let root = find(&mut parent, v);
        groups.entry(root).or_default().push(v as u32);
    }
    groups.into_values().collect()
}

#[test]
fn web_lean_rotates_the_web_about_the_weld_line() {
    let lean = 2.0_f64;
    let params = TJointParams {
        web_lean_deg: lean,
        ..TJointParams::default()
    };
    let mesh = t_joint(&params);
    assert_closed_and_consistent(&mesh);
    let v = signed_volume(&mesh);
    assert!(((v - DEFAULT_VOLUME) / DEFAULT_VOLUME).abs() < 1e-6, "{v}");
    let (s, c) = lean.to_radians().sin_cos();
    let has = |p: DVec3| {
        mesh.positions
            .iter()
            .any(|q| (q.as_dvec3() - p).length() < 1e-4)
    };
    let mut top = Vec::new();
    for x in [-120.0, 120.0] {
        for y in [-5.0, 5.0] {
            // (y, z - 10) = (y, 80) rotated by +lean about +x.
            let p = DVec3::new(x, y * c - 80.0 * s, 10.0 + y * s + 80.0 * c);
            assert!(has(p), "web top corner {p} missing");
            assert!(!has(DVec3::new(x, y, 90.0)), "unleaned corner still there");
            top.push(p);
        }
    }
    // The web's top centre is 80 mm from the weld line, tipped by `lean` towards -y:
    // 80 · sin 2° = 2.792 mm sideways.
    let centre = top.iter().copied().sum::<DVec3>() / 4.0;
    assert!((centre.y - -2.791_94).abs() < 1e-4, "{}", centre.y);
    let angle = (-centre.y).atan2(centre.z - 10.0).to_degrees();
    assert!((angle - lean).abs() < 1e-5, "{angle}");
    // The base plate, beads and rib do not move.
    assert!(has(DVec3::new(120.0, 80.0, 10.0)));
    assert!(has(DVec3::new(-120.0, 11.0, 10.0)) && has(DVec3::new(-120.0, 5.0, 16.0)));
    assert!(has(DVec3::new(56.0, 5.0, 70.0)));
}

/// The sample part where the sample job misplaces it.
fn true_part() -> (Mesh, DAffine3) {
    let t = common::sample_misplacement();
    (common::sample_part(&t), t)
}

#[test]
fn scan_is_deterministic_per_seed() {
    let (part, _) = true_part();
    let scanner = sample_scanner();
    let noise = ScanNoise::default();
    let a = simulate_scan(&part, &scanner, &noise, 7, false);
    let b = simulate_scan(&part, &scanner, &noise, 7, false);
    let c = simulate_scan(&part, &scanner, &noise, 8, false);
    assert_eq!(a, b);
    assert_eq!(a.positions.len(), c.positions.len());
    assert_ne!(a.positions, c.positions);
    let m1 = simulate_scan(&part, &scanner, &noise, 7, true);
    let m2 = simulate_scan(&part, &scanner, &noise, 7, true);
    assert_eq!(m1, m2);
    assert_eq!(
        m1.positions, a.positions,
        "meshing does not change the points"
    );
    assert!(a.normals.is_none() && m1.normals.is_none());
}

#[test]
fn noise_free_scan_lies_on_the_part() {
    let (part, _) = true_part();
    let scanner = sample_scanner();
    let scan = simulate_scan(&part, &scanner, &ScanNoise::none(), 3, false);
    let n = scan.positions.len();
    assert!((50_000..150_000).contains(&n), "{n} points");
    let index = MeshIndex::new(&part);
    let mut worst = 0.0_f64;
    for p in &scan.positions {
        let p = p.as_dvec3();
        let d = p - scanner.eye;
        let hit = index
            .cast_ray(&part, scanner.eye, d.normalize(), 1e7)
            .expect("the ray through a scan point hits the part");
        worst = worst.max((hit.point - p).length());
    }
    assert!(worst < 1e-3, "worst {worst} mm");
}

#[test]
fn noise_has_the_requested_sigma_and_outlier_count() {
    let (part, _) = true_part();
    let scanner = sample_scanner();
    let clean = simulate_scan(&part, &scanner, &ScanNoise::none(), 11, false);
    let noise = ScanNoise::default();
    let noisy = simulate_scan(&part, &scanner, &noise, 11, false);
    let hits = clean.positions.len();
    let outliers = (0.005 * hits as f64).round() as usize;
    assert_eq!(noisy.positions.len(), hits + outliers);
    let index = MeshIndex::new(&part);
    let (mut per_axis, mut normal) = (0.0_f64, 0.0_f64);
    for (c, q) in clean.positions.iter().zip(&noisy.positions[..hits]) {
        let (c, q) = (c.as_dvec3(), q.as_dvec3());
        let e = q - c;
        per_axis += e.length_squared() / 3.0;
        let hit = index
            .cast_ray(&part, scanner.eye, (c - scanner.eye).normalize(), 1e7)
            .expect("hit");
        normal += e.dot(hit.normal).powi(2);
    }
    let per_axis = (per_axis / hits as f64).sqrt();
    let normal = (normal / hits as f64).sqrt();
    for rms in [per_axis, normal] {
        assert!(
            (rms - noise.sigma_mm).abs() < 0.2 * noise.sigma_mm,
            "rms {rms} vs sigma {}",
            noise.sigma_mm
        );
    }
    // Outliers stay within the hits' box grown by 10 mm, and most are off the part.
    let b = clean.aabb().expect("box").expanded(10.0 + 1e-3);
    let clean_index = PointIndex::new(&clean.positions);
    let mut off = 0;
    for p in &noisy.positions[hits..] {
        assert!(b.contains(p.as_dvec3()));
        let (_, d) = clean_index.nearest(*p).expect("nearest");
        if d > 1.0 {
            off += 1;
        }
    }
    assert!(
        off > outliers / 2,
        "{off} of {outliers} outliers off the part"
    );
}

#[test]
fn meshed_scan_faces_the_scanner() {
    let (part, _) = true_part();
    let scanner = sample_scanner();
    let noise = ScanNoise::default();
    let mesh = simulate_scan(&part, &scanner, &noise, 5, true);
    let clean = simulate_scan(&part, &scanner, &ScanNoise::none(), 5, true);
    let hits = clean.positions.len();
    let tri = mesh.triangles.len();
    // Almost every pixel is in two triangles.
    assert!(
        tri > hits * 3 / 2 && tri < hits * 2,
        "{tri} triangles, {hits} hits"
    );
    assert!(mesh
        .triangles
        .iter()
        .flatten()
        .all(|&i| (i as usize) < hits));
    let facing = |m: &Mesh| {
        (0..m.triangles.len())
            .filter(|&i| {
                let [a, b, c] = m.triangle(i).map(|p| p.as_dvec3());
                (b - a).cross(c - a).dot(scanner.eye - a) > 0.0
            })
            .count()
    };
    assert_eq!(facing(&clean), clean.triangles.len());
    assert!(facing(&mesh) as f64 > 0.999 * tri as f64);
    // No triangle bridges the jump from the web's top to the base plate (or the base plate
    // to the floor): every edge is short.
    let longest = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            [a.distance(b), b.distance(c), c.distance(a)]
        })
        .fold(0.0_f32, f32::max);
    assert!(longest < 5.0, "longest edge {longest} mm");
}

#[test]
fn misplacement_has_exactly_the_requested_size() {
    for (seed, deg, mm) in [
        (1, 4.0, 6.0),
        (2, 0.5, 0.1),
        (3, 30.0, 100.0),
        (4, 150.0, 2.0),
    ] {
        let t = misplacement(deg, mm, seed);
        let r: DMat3 = t.matrix3;
        let ortho = (r.transpose() * r - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(ortho < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let angle = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        assert!((angle - deg).abs() < 1e-9, "{angle} vs {deg}");
        assert!((t.translation.length() - mm).abs() < 1e-12);
        assert_eq!(t, misplacement(deg, mm, seed));
    }
    assert_ne!(misplacement(4.0, 6.0, 1), misplacement(4.0, 6.0, 2));
}

#[test]
fn sample_job_clicks_hit_and_the_truth_is_on_the_scan() {
    let job = sample_job(1);
    let t = job.robot_from_cad_true;
    assert_eq!(job.job.clicks.len(), 5);
    assert!(job.job.initial_pose.is_none());
    let back = Job::from_json(&job.job.to_json(), "job.json").expect("job parses");
    assert_eq!(back, job.job);

    // The clicks hit the +y bead's sloped face (y + z = 21, 5 < y < 11) on the CAD.
    let cad_index = MeshIndex::new(&job.cad);
    let aabb = job.cad.aabb().expect("box");
    let points = tag(
        &cad_index,
        &job.cad,
        &aabb,
        &job.job.clicks,
        &Approach::default(),
        "clicks.json",
        "CAD model",
    )
    .expect("every click hits the CAD");
    for (k, cp) in points.iter().enumerate() {
        assert!((cp.p2.y + cp.p2.z - 21.0).abs() < 1e-4, "{}", cp.p2);
        assert!(cp.p2.y > 5.0 && cp.p2.y < 11.0);
        assert!((cp.p2.x - (-48.0 + 24.0 * k as f64)).abs() < 1e-3);
        let n = cp.surface_normal;
        assert!((n - DVec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-6);
    }

    // The expected points are where the moved rays hit the moved part, and the scan sees them.
    let part = job.cad.transformed(&t);
    let part_index = MeshIndex::new(&part);
    let scan_index = PointIndex::new(&job.scan.positions);
    assert_eq!(job.expected_weld_points.len(), 5);
    for (click, expected) in job.job.clicks.iter().zip(&job.expected_weld_points) {
        let origin = t.transform_point3(click.origin());
        let direction = t.transform_vector3(click.direction()).normalize();
        let hit = part_index
            .cast_ray(&part, origin, direction, 1e7)
            .expect("the moved ray hits the true part");
        assert!((hit.point - *expected).length() < 1e-3, "{}", hit.point);
        let (_, d) = scan_index
            .nearest(expected.as_vec3())
            .expect("scan has points");
        assert!(d < 1.0, "no scan point within 1 mm of {expected}: {d}");
    }

    // A partial scan: 50k-150k points, nearly all from the middle of the part's length.
    let n = job.scan.positions.len();
    assert!((50_000..150_000).contains(&n), "{n} points");
    assert!(job.scan.triangles.is_empty());
    assert_eq!(job.scan_meshed.positions, job.scan.positions);
    let inv = t.inverse();
    let middle = job
        .scan
        .positions
        .iter()
        .filter(|p| inv.transform_point3(p.as_dvec3()).x.abs() < 80.0)
        .count();
    assert!(middle as f64 > 0.9 * n as f64, "{middle} of {n}");
    // It sees the rib's -x face (it fixes x) and the base plate's +y edge (y).
    let rib = job
        .scan
        .positions
        .iter()
        .map(|p| inv.transform_point3(p.as_dvec3()))
        .filter(|p| (p.x - 56.0).abs() < 0.3 && p.y > 6.0)
        .count();
    assert!(rib > 1000, "{rib} points on the rib's -x face");

    // The view sees the CAD at identity from the scanner's side; near/far enclose it.
    let view: View = job.job.view.expect("view");
    view.check("view.json").expect("usable view");
    assert_eq!((view.width, view.height, view.fov_y_deg), (1024, 768, 45.0));
    assert!((DVec3::from_array(view.eye) - sample_scanner().eye).length() < 1e-9);
    let forward = view.forward();
    let clip_from_cad = view.clip_from_robot();
    for p in &job.cad.positions {
        let depth = (p.as_dvec3() - DVec3::from_array(view.eye)).dot(forward);
        assert!(depth > view.near && depth < view.far, "{depth}");
        // The whole part is in the picture, not just in depth.
        let c = clip_from_cad * p.as_dvec3().extend(1.0);
        assert!(
            c.x.abs() < 0.9 * c.w && c.y.abs() < 0.9 * c.w,
            "{p} outside the view"
        );
    }
}

#[test]
fn sample_files_read_back() {
    let job = sample_job(1);
    let files = files(&job);
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "tjoint.stl",
            "tjoint.glb",
            "scan.ply",
            "scan-meshed.ply",
            "clicks.json",
            "view.json",
            "job.json",
            "expected.json",
            "scanner-calibration.json",
            "scanner-pose.json",
            "stripes.png",
            "stripes-truth.ply",
            "README.txt"
        ]
    );
    let get = |name: &str| {
        files
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .expect("file present")
    };
    use weldpath::io::{read, read_cad, Units};
    for name in ["tjoint.stl", "tjoint.glb"] {
        let cad = read_cad(get(name), name, Units::Mm).expect("CAD reads");
        assert_eq!(cad.triangles.len(), job.cad.triangles.len(), "{name}");
        let v = signed_volume(&cad);
        assert!(
            ((v - DEFAULT_VOLUME) / DEFAULT_VOLUME).abs() < 1e-6,
            "{name}: {v}"
        );
    }
    let scan = read(get("scan.ply"), "scan.ply", Units::Mm).expect("scan reads");
    assert_eq!(scan.positions, job.scan.positions);
    assert!(scan.triangles.is_empty());
    let meshed = read(get("scan-meshed.ply"), "scan-meshed.ply", Units::Mm).expect("reads");
    assert_eq!(meshed.triangles, job.scan_meshed.triangles);
    let text = |name: &str| String::from_utf8(get(name).to_vec()).expect("utf-8");
    let clicks = Clicks::from_json(&text("clicks.json"), "clicks.json").expect("clicks");
    assert_eq!(clicks.clicks, job.job.clicks);
    let view = View::from_json(&text("view.json"), "view.json").expect("view");
    assert_eq!(Some(view), job.job.view);
    let back = Job::from_json(&text("job.json"), "job.json").expect("job");
    assert_eq!(back, job.job);
    let expected: serde_json::Value =
        serde_json::from_str(&text("expected.json")).expect("expected.json");
    let pts = common::expected_weld_points(&text("expected.json"));
    assert_eq!(pts.len(), 5);
    for (p, q) in pts.iter().zip(&job.expected_weld_points) {
        assert!((*p - *q).length() < 1e-9);
    }
    let pose: Vec<f64> = expected["robot_from_cad"]
        .as_array()
        .expect("pose")
        .iter()
        .filter_map(|v| v.as_f64())
        .collect();
    let m = weldpath::job::pose_from_row_major(&pose, "expected.json").expect("rigid");
    let p = Vec3::new(10.0, 20.0, 30.0).as_dvec3();
    assert!((m.transform_point3(p) - job.robot_from_cad_true.transform_point3(p)).length() < 1e-9);
    assert!(text("README.txt").contains(
        "weldpath plan --cad tjoint.stl --scan scan.ply --job job.json --out path.xml --rapid path.mod --report report.json"
    ));
    // The structured-light files: the demo scanner, its pose, and an image of the misplaced
    // part that reconstructs onto it.
    use weldpath::scanner::{self, Calibration};
    let calibration =
        Calibration::from_json(&text("scanner-calibration.json"), "c.json").expect("calibration");
    assert_eq!(calibration, scanner::sample_calibration());
    let robot_from_scanner = glam::DAffine3::from_mat4(
        weldpath::job::parse_pose(&text("scanner-pose.json"), "p.json").expect("pose"),
    );
    assert!(robot_from_scanner.abs_diff_eq(scanner::sample_pose(), 1e-12));
    let patch = scanner::scan_png(
        get("stripes.png"),
        "stripes.png",
        &calibration,
        &robot_from_scanner,
    )
    .expect("the stripe image reconstructs");
    assert!(patch.positions.len() > 20_000, "{}", patch.positions.len());
    let truth = read(get("stripes-truth.ply"), "t.ply", Units::Mm).expect("truth reads");
    let index = weldpath::spatial::PointIndex::new(&truth.positions);
    let mut d: Vec<f32> = patch
        .positions
        .iter()
        .filter_map(|&p| index.nearest(p).map(|(_, d)| d))
        .collect();
    d.sort_by(f32::total_cmp);
    let median = d[d.len() / 2];
    let p99 = d[d.len() * 99 / 100];
    assert!(
        median < 0.1 && p99 < 0.5,
        "patch to truth: median {median} mm, 99 % {p99} mm"
    );
    assert!(text("README.txt").contains(
        "--scan stripes.png --calibration scanner-calibration.json --scan-pose scanner-pose.json"
    ));
}
