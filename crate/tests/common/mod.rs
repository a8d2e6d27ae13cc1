//! Helpers shared by the integration tests: running the `weldpath` binary, the demo job in a
//! temporary folder, a readable line diff for comparing text files, the files under
//! `../shared/data`, test meshes (the sample part, cubes and boxes), simulated point scans, and
//! the errors of a plan against its truth (weld points in mm, poses in degrees and mm).
//!
//! Each test file that needs them says `mod common;`; not every file uses every helper.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::{DAffine3, DMat3, DVec3};
use weldpath::mesh::Mesh;
use weldpath::plan::{Cad, Outcome};
use weldpath::sample::{self, ScanNoise, Scanner, TJointParams};

pub mod placement_cases;
pub mod xml;

/// The crate's folder (`crate/`), where `tests/` and `fuzz/` are.
pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs the `weldpath` binary built for this test with `args`, in `dir`.
pub fn weldpath<S: AsRef<OsStr>>(args: &[S], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_weldpath"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run weldpath")
}

/// Runs `weldpath` with `args` in `dir`: (exit code, -1 when a signal ended it; stdout; stderr).
pub fn run_weldpath<S: AsRef<OsStr>>(args: &[S], dir: &Path) -> (i32, String, String) {
    let out = weldpath(args, dir);
    (out.status.code().unwrap_or(-1), stdout(&out), stderr(&out))
}

/// The process's standard output, as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The process's standard error, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh temporary folder, removed when dropped.
pub fn tempdir(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("weldpath-{prefix}-"))
        .tempdir()
        .expect("create a temporary folder")
}

/// Writes the demo job (`weldpath sample --seed SEED --out DIR`) into `dir`.
pub fn write_sample(dir: &Path, seed: u64) {
    let seed = seed.to_string();
    let out = weldpath(
        &[
            OsStr::new("sample"),
            OsStr::new("--seed"),
            OsStr::new(&seed),
            OsStr::new("--out"),
            dir.as_os_str(),
        ],
        Path::new("."),
    );
    assert!(
        out.status.success(),
        "weldpath sample --seed {seed}: {}",
        stderr(&out)
    );
}

/// The demo job of `seed` in a temporary folder of its own.
pub fn sample_dir(seed: u64) -> tempfile::TempDir {
    let dir = tempdir(&format!("sample-{seed}"));
    write_sample(dir.path(), seed);
    dir
}

/// The folder of the real files: `WELDPATH_SHARED_DATA`, else `../shared/data` beside the clone.
pub fn shared_data_dir() -> String {
    std::env::var("WELDPATH_SHARED_DATA")
        .unwrap_or_else(|_| format!("{}/../../shared/data", env!("CARGO_MANIFEST_DIR")))
}

/// `world_from_scan` (mm) of the Stanford bunny's range scan `name` from `bun.conf` (`conf`, its
/// text: `bmesh NAME tx ty tz qx qy qz qw`, metres): `p_world = R(q)ᵀ p_scan + t`.
pub fn bunny_world_from_scan(conf: &str, name: &str) -> DAffine3 {
    let line = conf
        .lines()
        .find(|l| l.split_whitespace().nth(1) == Some(name))
        .unwrap();
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(2)
        .map(|x| x.parse().unwrap())
        .collect();
    let q = glam::DQuat::from_xyzw(v[3], v[4], v[5], v[6]).normalize();
    DAffine3::from_mat3_translation(
        DMat3::from_quat(q).transpose(),
        DVec3::new(v[0], v[1], v[2]) * 1000.0,
    )
}

/// The bytes of `relative` under `../shared/data` (the real CAD parts and scans kept beside the
/// clone), or None when it is not there: the test then skips its checks on that file and says
/// so on the terminal even when it passes. Under `CI` (where `shared/` is always beside the
/// clone) a missing file panics instead of skipping. `WELDPATH_SHARED_DATA` names the folder
/// when the clone is elsewhere (a git worktree).
pub fn shared_data_file(relative: &str) -> Option<Vec<u8>> {
    let path = format!("{}/{relative}", shared_data_dir());
    match std::fs::read(&path) {
        Ok(bytes) => Some(bytes),
        // CI has shared/ beside the clone: there a missing file is a failure, not a skip.
        Err(e) if std::env::var_os("CI").is_some() => {
            panic!("{path} is not available ({e}); CI must have ../shared/data")
        }
        Err(e) => {
            // Straight to the terminal: libtest keeps a passing test's eprintln! to itself.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr().lock(),
                "note: SKIPPED the checks on {path}: it is not available ({e})"
            );
            None
        }
    }
}

/// Copies every file of `from` (not its sub-folders) into `to`.
pub fn copy_files(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        if entry.file_type().unwrap().is_file() {
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    }
}

/// None when `expected` and `got` are the same text; otherwise a diff a person can read: where
/// the first difference is, the differing lines (`-` expected, `+` got, at most `MAX_SHOWN`
/// of each) between `CONTEXT` unchanged lines either side. The differing lines are those
/// between the longest common start and the longest common end of the two texts.
pub fn line_diff(expected: &str, got: &str) -> Option<String> {
    const CONTEXT: usize = 3;
    const MAX_SHOWN: usize = 8;
    if expected == got {
        return None;
    }
    let e: Vec<&str> = expected.lines().collect();
    let g: Vec<&str> = got.lines().collect();
    let prefix = e.iter().zip(&g).take_while(|(a, b)| a == b).count();
    let max_suffix = e.len().min(g.len()) - prefix;
    let suffix = e
        .iter()
        .rev()
        .zip(g.iter().rev())
        .take(max_suffix)
        .take_while(|(a, b)| a == b)
        .count();
    let (e_end, g_end) = (e.len() - suffix, g.len() - suffix);
    let width = e.len().max(g.len()).to_string().len();
    let mut out = Vec::new();
    if e_end == prefix && g_end == prefix {
        // Same lines: the difference is in line endings or a final newline.
        out.push(format!(
            "the lines are the same; the line endings or the final newline differ (expected {} bytes, got {})",
            expected.len(),
            got.len()
        ));
        return Some(out.join("\n"));
    }
    out.push(format!(
        "first difference at line {}: {} line(s) of the expected file stand where {} line(s) were written (expected {} lines, got {}); - expected, + got:",
        prefix + 1,
        e_end - prefix,
        g_end - prefix,
        e.len(),
        g.len()
    ));
    let line = |mark: char, n: usize, text: &str| format!("{mark} {n:>width$} | {text}");
    for (i, text) in e
        .iter()
        .enumerate()
        .take(prefix)
        .skip(prefix.saturating_sub(CONTEXT))
    {
        out.push(line(' ', i + 1, text));
    }
    for (sign, lines, end) in [('-', &e, e_end), ('+', &g, g_end)] {
        for (i, text) in lines
            .iter()
            .enumerate()
            .take(end)
            .skip(prefix)
            .take(MAX_SHOWN)
        {
            out.push(line(sign, i + 1, text));
        }
        if end - prefix > MAX_SHOWN {
            out.push(format!(
                "{sign} … {} more line(s)",
                end - prefix - MAX_SHOWN
            ));
        }
    }
    for (i, text) in g.iter().enumerate().skip(g_end).take(CONTEXT) {
        out.push(line(' ', i + 1, text));
    }
    Some(out.join("\n"))
}

/// The offline chain as `weldpath plan` runs it ([`weldpath::plan::Pipeline::run`]), with
/// `file` naming the clicks and the view in messages.
pub fn plan(
    cad: &weldpath::plan::Cad,
    scan: &weldpath::plan::Scan,
    clicks: &[weldpath::job::Click],
    file: &str,
    view: &weldpath::job::View,
    initial: &glam::DAffine3,
    config: &weldpath::job::Config,
) -> weldpath::Result<weldpath::plan::Outcome> {
    let request = weldpath::plan::Request {
        clicks,
        clicks_file: file,
        view,
        view_file: file,
        initial_robot_from_cad: *initial,
    };
    weldpath::plan::Pipeline::new(config).run(cad, scan, &request, &mut weldpath::plan::NoHooks)
}

/// The clicks tagged on the CAD model (eqs. 1-6), as the pipeline's first stage does.
pub fn tag(
    cad: &weldpath::plan::Cad,
    clicks: &[weldpath::job::Click],
    config: &weldpath::job::Config,
) -> Vec<weldpath::tagging::ControlPoint> {
    weldpath::plan::Pipeline::new(config)
        .tag(cad, clicks, "clicks.json", &mut weldpath::plan::NoHooks)
        .unwrap()
}

/// The sample job's misplacement (robot_from_cad): [`sample::SAMPLE_ROTATION_DEG`] degrees and
/// [`sample::SAMPLE_TRANSLATION_MM`] mm, seed [`sample::SAMPLE_MISPLACEMENT_SEED`].
pub fn sample_misplacement() -> DAffine3 {
    sample::misplacement(
        sample::SAMPLE_ROTATION_DEG,
        sample::SAMPLE_TRANSLATION_MM,
        sample::SAMPLE_MISPLACEMENT_SEED,
    )
}

/// The default sample T-joint placed by `robot_from_cad` (robot frame, mm).
pub fn sample_part(robot_from_cad: &DAffine3) -> Mesh {
    sample::t_joint(&TJointParams::default()).transformed(robot_from_cad)
}

/// The default sample T-joint as the CAD model, named `name` in messages.
pub fn sample_cad(name: &str) -> Cad {
    Cad::from_mesh(
        sample::t_joint(&TJointParams::default()),
        name,
        String::new(),
    )
    .unwrap()
}

/// A simulated scan of `part` by `scanner` with `noise` (`seed` drives the noise), as a point
/// cloud (no triangles).
pub fn point_scan(part: &Mesh, scanner: &Scanner, noise: &ScanNoise, seed: u64) -> Mesh {
    Mesh::from_points(sample::simulate_scan(part, scanner, noise, seed, false).positions)
}

/// A box: eight corners and twelve outward triangles. Corner k lies at `center_mm` plus
/// `rotation` times `half_mm` with the signs of bits 0, 1 and 2 of k (clear: -, set: +) on x, y
/// and z; two triangles a face, corner 0 first on three of the faces.
pub fn cuboid_mm(center_mm: DVec3, half_mm: DVec3, rotation: DMat3) -> Mesh {
    let positions = (0..8)
        .map(|k| {
            let s = DVec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            (center_mm + rotation * (s * half_mm)).as_vec3()
        })
        .collect();
    let faces = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let triangles = faces
        .iter()
        .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
        .collect();
    Mesh {
        positions,
        triangles,
        normals: None,
        faces: None,
    }
}

/// The cube [0, `side_mm`]³ ([`cuboid_mm`], axis-aligned): corner k at `side_mm` times bits 0,
/// 1 and 2 of k on x, y and z; the first triangle is on the z = 0 face, facing -z.
pub fn cube_mm(side_mm: f64) -> Mesh {
    let half = DVec3::splat(side_mm / 2.0);
    cuboid_mm(half, half, DMat3::IDENTITY)
}

/// How far pose `a` is from pose `b`: the rotation angle (degrees) and the translation length
/// (mm) of `a · b⁻¹`.
pub fn pose_error_deg_mm(a: &DAffine3, b: &DAffine3) -> (f64, f64) {
    let d = *a * b.inverse();
    let angle = glam::DQuat::from_mat3(&d.matrix3)
        .to_axis_angle()
        .1
        .to_degrees();
    (angle, d.translation.length())
}

/// The distance (mm) of each weld point of `outcome` from its true position in `truth`
/// (robot frame), in order.
pub fn weld_errors_mm(outcome: &Outcome, truth: &[DVec3]) -> Vec<f64> {
    outcome
        .points
        .iter()
        .zip(truth)
        .map(|(p, t)| (p.weld.position - *t).length())
        .collect()
}

/// The largest of `errors_mm` (0 when there is none).
pub fn worst_mm(errors_mm: &[f64]) -> f64 {
    errors_mm.iter().copied().fold(0.0, f64::max)
}

/// The true weld points (robot frame, mm) of a demo job's `expected.json` text.
pub fn expected_weld_points(expected_json: &str) -> Vec<DVec3> {
    let v: serde_json::Value = serde_json::from_str(expected_json).unwrap();
    v["weld_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            DVec3::new(a[0], a[1], a[2])
        })
        .collect()
}

/// The scanner: a pinhole at `eye` looking at `target`, rays on a grid of `pitch_mm` at the
/// target's distance; each ray's first hit on `part` (robot frame) plus Gaussian range noise of
/// `noise_mm` (one sigma). A ray caster on parry3d's, independent of weldpath's simulator and BVH.
pub fn ray_cast_scan(
    part: &parry3d::shape::TriMesh,
    eye: DVec3,
    target: DVec3,
    extent_mm: f64,
    pitch_mm: f64,
    noise_mm: f64,
    seed: u64,
) -> Vec<glam::Vec3> {
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let noise = rand_distr::Normal::new(0.0, noise_mm).unwrap();
    let forward = (target - eye).normalize();
    let right = forward.any_orthonormal_vector();
    let up = right.cross(forward);
    let distance = (target - eye).length();
    let n = (extent_mm / pitch_mm).ceil() as i64;
    let mut points = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            let on_plane = target + right * (i as f64 * pitch_mm) + up * (j as f64 * pitch_mm);
            let dir = (on_plane - eye).normalize();
            let ray = parry3d::query::Ray::new(eye.as_vec3(), dir.as_vec3());
            if let Some(t) =
                parry3d::query::RayCast::cast_local_ray(part, &ray, (4.0 * distance) as f32, true)
            {
                let t = t as f64 + noise.sample(&mut rng);
                points.push((eye + dir * t).as_vec3());
            }
        }
    }
    points
}

/// The parts of `../shared/data/trimesh-cad-parts` and their file units (the folder's README).
pub const TRIMESH_PARTS: [(&str, weldpath::io::Units); 4] = [
    ("featuretype.STL", weldpath::io::Units::In),
    ("idler_riser.STL", weldpath::io::Units::In),
    ("angle_block.STL", weldpath::io::Units::In),
    ("plate_holes.STL", weldpath::io::Units::Mm),
];

/// The view of a scanner at `eye` looking at `centre` (robot frame, mm) with `up`, 640 x 480,
/// its field of view spanning `half_height_mm` either side of `centre`.
pub fn view_at(eye: DVec3, centre: DVec3, up: DVec3, half_height_mm: f64) -> weldpath::job::View {
    let distance_mm = (eye - centre).length();
    weldpath::job::View {
        eye: eye.to_array(),
        target: centre.to_array(),
        up: up.to_array(),
        fov_y_deg: 2.0 * (half_height_mm / distance_mm).atan().to_degrees(),
        width: 640,
        height: 480,
        near: 10.0,
        far: 4.0 * distance_mm,
    }
}

/// A mesh as parry's `TriMesh` (for [`ray_cast_scan`]).
pub fn trimesh(mesh: &Mesh) -> parry3d::shape::TriMesh {
    parry3d::shape::TriMesh::new(mesh.positions.clone(), mesh.triangles.clone()).unwrap()
}

/// (element name, attributes) of every element of an XML document, in order; panics on a
/// malformed one.
pub fn elements(xml: &str) -> Vec<xml::Element> {
    xml::elements(xml).unwrap_or_else(|e| panic!("malformed XML {e}:\n{xml}"))
}

pub fn attr<'a>(attrs: &'a [(String, String)], key: &str) -> &'a str {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("attribute {key} missing"))
}
