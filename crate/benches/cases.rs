//! The benchmark cases, one definition for both sides of `make bench`: the native bench
//! (`crate/benches/pipeline.rs`, which writes the case files) and the wasm harness
//! (`crate/benches/wasm-harness`, which times the same stages on them in the browser) both
//! include this file as `mod cases` (`#[path]`), so a case renamed here is renamed in both.
//!
//! What is shared: the case files' names and the scan sizes, the true misplacement of the
//! T-joint, the ICP settings and variants, the sample job's clicks and view, the stripe image of
//! the scanner cases, the repetition rule, and the small helpers of the results (rounding,
//! medians, pose errors, the plan's steps). Only weldpath's public API.

use std::time::Duration;

use glam::{DAffine3, DQuat, DVec3};
use serde_json::{json, Value};
use weldpath::io;
use weldpath::job::{Click, IcpConfig, IcpMethod, Matching, View};
use weldpath::mesh::Mesh;
use weldpath::sample::{self, TJointParams};
use weldpath::scanner::{self, Calibration, ImageModel, Simulation};
use weldpath::visibility::Surface;

// ---------------------------------------------------------------------------------------------
// The case files

/// The two CADs of the T-joint: `cad_coarse.stl` (the sample part) and `cad_fine.stl` (the same
/// shape, about 1M triangles).
pub const CADS: [&str; 2] = ["coarse", "fine"];

/// The scan sizes (`scan_<size>.ply`, `visible_<size>.ply`) and their target point counts.
pub const SIZES: [(&str, usize); 3] = [("20k", 20_000), ("100k", 100_000), ("1m", 1_000_000)];

/// `cad_<cad>.stl`, `cad` one of [`CADS`].
pub fn cad_file(cad: &str) -> String {
    format!("cad_{cad}.stl")
}

/// `scan_<size>.ply`: the partial scan of the misplaced part (points only).
pub fn scan_file(size: &str) -> String {
    format!("scan_{size}.ply")
}

/// `visible_<size>.ply`: the visible CAD samples with normals (the ICP source), as many as the
/// scan has points.
pub fn visible_file(size: &str) -> String {
    format!("visible_{size}.ply")
}

/// The names the plan's request gives the clicks and the view.
pub const CLICKS_FILE: &str = "clicks.json";
pub const VIEW_FILE: &str = "view.json";

/// The visible samples as a binary PLY with normals (what `visible_<size>.ply` holds).
#[allow(dead_code)] // the native bench writes the case files; the wasm harness only reads them
pub fn surface_file(surface: &Surface) -> Vec<u8> {
    io::ply::write_binary(&Mesh {
        positions: surface.points.clone(),
        triangles: Vec::new(),
        normals: Some(surface.normals.clone()),
        faces: None,
    })
}

/// The visible samples back from their PLY file (what both sides register).
pub fn read_surface(bytes: &[u8], name: &str) -> Result<Surface, String> {
    let mesh = io::ply::read(bytes, name).map_err(|e| e.to_string())?;
    let normals = mesh
        .normals
        .ok_or_else(|| format!("{name} has no normals"))?;
    Ok(Surface {
        triangles: vec![0; mesh.positions.len()],
        points: mesh.positions,
        normals,
    })
}

// ---------------------------------------------------------------------------------------------
// The scene: part, truth, clicks, view

/// Seed of the T-joint cases' true misplacement.
pub const TRUTH_SEED: u64 = 2025;
pub const TRUTH_DEG: f64 = 3.0;
pub const TRUTH_MM: f64 = 5.0;

/// What every T-joint case shares.
pub struct Scene {
    /// The coarse CAD (the sample T-joint), mm.
    pub coarse: Mesh,
    /// The sample job's five clicks.
    pub clicks: Vec<Click>,
    /// The sample job's view.
    pub view: View,
    /// `robot_from_cad` of the scans (3 deg, 5 mm, seed 2025).
    pub truth: DAffine3,
    /// The coarse CAD's bounding-box corners (for the pose errors).
    pub corners: [DVec3; 8],
}

/// The scene of the T-joint cases.
pub fn scene() -> Result<Scene, String> {
    let coarse = sample::t_joint(&TJointParams::default());
    let job = sample::sample_job(1).job;
    let view = job.view.ok_or("the sample job has no view")?;
    let corners = corners_of(&coarse).ok_or("the sample part is empty")?;
    Ok(Scene {
        coarse,
        clicks: job.clicks,
        view,
        truth: sample::misplacement(TRUTH_DEG, TRUTH_MM, TRUTH_SEED),
        corners,
    })
}

/// The corners of `mesh`'s bounding box; `None` for an empty mesh.
pub fn corners_of(mesh: &Mesh) -> Option<[DVec3; 8]> {
    Some(mesh.aabb()?.corners())
}

// ---------------------------------------------------------------------------------------------
// ICP

/// Settings shared with Open3D.
pub const MAX_CORRESPONDENCE_MM: f64 = 10.0;
pub const MAX_ITERATIONS: usize = 60;
/// A `cad_to_scan` ICP run still going after this long is stopped (only its per-iteration time
/// counts): on the 1M case it needs minutes. The default `scan_to_cad` gets `ICP_CAP_DEFAULT`.
pub const ICP_CAP: Duration = Duration::from_secs(20);
pub const ICP_CAP_DEFAULT: Duration = Duration::from_secs(180);

/// The cap of a run with `matching`.
pub fn icp_cap(matching: Matching) -> Duration {
    match matching {
        Matching::CadToScan => ICP_CAP,
        Matching::ScanToCad => ICP_CAP_DEFAULT,
    }
}

/// The ICP variants: key prefix, metric, matching (the first is the plan's default).
pub const VARIANTS: [(&str, IcpMethod, Matching); 4] = [
    ("icp_p2pl", IcpMethod::PointToPlane, Matching::ScanToCad),
    ("icp_p2pl_c2s", IcpMethod::PointToPlane, Matching::CadToScan),
    ("icp_p2p", IcpMethod::PointToPoint, Matching::ScanToCad),
    ("icp_p2p_c2s", IcpMethod::PointToPoint, Matching::CadToScan),
];

/// The ICP configuration of a variant.
pub fn icp_config(method: IcpMethod, matching: Matching) -> IcpConfig {
    IcpConfig {
        method,
        matching,
        max_iterations: MAX_ITERATIONS,
        max_correspondence_mm: MAX_CORRESPONDENCE_MM,
        ..IcpConfig::default()
    }
}

// ---------------------------------------------------------------------------------------------
// The structured-light scanner case

/// The name the stripe image is given.
pub const STRIPE_FILE: &str = "bench.png";

/// One 1280 x 1024 stripe image of the sample part, as crate/benches/scanner.rs makes it.
pub struct Stripes {
    pub calibration: Calibration,
    pub pose: DAffine3,
    /// The coarse CAD at the sample job's misplacement, robot frame.
    pub part: Mesh,
}

impl Stripes {
    /// The sample scanner looking at `coarse` placed as in the sample job.
    pub fn new(coarse: &Mesh) -> Stripes {
        let robot_from_cad = sample::misplacement(
            sample::SAMPLE_ROTATION_DEG,
            sample::SAMPLE_TRANSLATION_MM,
            sample::SAMPLE_MISPLACEMENT_SEED,
        );
        Stripes {
            calibration: scanner::sample_calibration(),
            pose: scanner::sample_pose(),
            part: coarse.transformed(&robot_from_cad),
        }
    }

    /// The image (realistic image model, seed 1).
    pub fn simulate(&self) -> Simulation {
        scanner::simulate(
            &self.part,
            &self.calibration,
            &self.pose,
            &ImageModel::realistic(),
            1,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Results

/// How many runs a measurement whose first run took `first_ms` gets: 15 under 50 ms, 9 under
/// 0.5 s, 5 under 3 s, 3 under 20 s, one over (one in a `quick` run).
pub fn reps(first_ms: f64, quick: bool) -> usize {
    if quick || first_ms > 20_000.0 {
        1
    } else if first_ms > 3_000.0 {
        3
    } else if first_ms > 500.0 {
        5
    } else if first_ms > 50.0 {
        9
    } else {
        15
    }
}

/// Whether the first run is kept as a repetition (over 0.5 s, or a `quick` run) rather than
/// taken as a warm-up.
pub fn keep_first(first_ms: f64, quick: bool) -> bool {
    quick || first_ms > 500.0
}

pub fn round(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// The median (sorts `v`); NaN when empty.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Rotation (deg) and translation (mm) of `estimate * inv(truth)`, and the largest distance
/// between the two placements of the part's bounding-box corners (mm).
pub fn pose_error(estimate: &DAffine3, truth: &DAffine3, corners: &[DVec3; 8]) -> Value {
    let d = *estimate * truth.inverse();
    let q = DQuat::from_mat3(&d.matrix3).normalize();
    let angle_deg = (2.0 * q.w.abs().min(1.0).acos()).to_degrees();
    let corner_mm = corners
        .iter()
        .map(|c| (estimate.transform_point3(*c) - truth.transform_point3(*c)).length())
        .fold(0.0, f64::max);
    json!({
        "rot_err_deg": round(angle_deg, 6),
        "trans_err_mm": round(d.translation.length(), 6),
        "corner_err_mm": round(corner_mm, 6),
    })
}

/// `a`'s fields, then `b`'s (two JSON objects).
pub fn merge(a: Value, b: Value) -> Value {
    match (a, b) {
        (Value::Object(mut a), Value::Object(b)) => {
            a.extend(b);
            Value::Object(a)
        }
        (a, _) => a,
    }
}

/// The steps of a whole plan, each run's `[load CAD, load scan, tag + visibility, register,
/// evaluate]` in ms: the medians, as `plan_*`'s `steps`.
pub fn plan_steps(steps: &[[f64; 5]]) -> Value {
    let step_median = |k: usize| {
        let mut v: Vec<f64> = steps.iter().map(|s| s[k]).collect();
        round(median(&mut v), 3)
    };
    json!({
        "read_parse_index_cad_ms": step_median(0), "read_parse_prepare_scan_ms": step_median(1),
        "tag_render_visible_ms": step_median(2), "register_ms": step_median(3),
        "evaluate_ms": step_median(4),
    })
}

// ---------------------------------------------------------------------------------------------
// Scan formats

/// `scan_<size>.pcd`: the points of `scan_<size>.ply` as a binary PCD (x y z, 4-byte floats, mm),
/// written by the native bench beside the PLY.
pub fn pcd_file(size: &str) -> String {
    format!("scan_{size}.pcd")
}

// ---------------------------------------------------------------------------------------------
// Robot IK (step 6)

/// The arms of the IK cases: an OPW arm (ABB IRB 2600) and a UR10e.
pub const ROBOTS: [&str; 2] = ["abb_irb2600_12_165", "ur10e"];

/// Path points of the IK cases: 3,334 (10,002 targets: approach, weld, retreat each).
pub const ROBOT_POINTS: usize = 3334;

/// `robot_ik_10k_<first two words of the arm's name>` (`robot_ik_10k_abb_irb2600`,
/// `robot_ik_10k_ur10e`).
pub fn robot_key(name: &str) -> String {
    format!(
        "robot_ik_10k_{}",
        name.split('_').take(2).collect::<Vec<_>>().join("_")
    )
}

/// The IK case of the built-in arm `name`: its cell and [`ROBOT_POINTS`] path points, the
/// forward kinematics of a seeded random walk in joint space (steps up to 1.5° per joint), the
/// approach and retreat 50 mm back along the torch (one target, solved once, as in every
/// weldpath path), so the path is solvable and every check runs to the end.
pub fn robot_case(
    name: &str,
) -> Result<(weldpath::robot::Cell, Vec<weldpath::plan::PathPoint>), String> {
    use weldpath::plan::{PathPoint, Target};
    use weldpath::robot::{Cell, RobotModel};
    use weldpath::tagging::EulerAngles;
    let model = RobotModel::builtin(name).ok_or_else(|| format!("no built-in robot {name}"))?;
    let mut rng = weldpath::rng::Rng::new(2026);
    let mut q = [10.0, 10.0, 10.0, 10.0, 45.0, 10.0];
    let points: Vec<PathPoint> = (0..ROBOT_POINTS)
        .map(|_| {
            for v in q.iter_mut() {
                *v = (*v + rng.uniform(-1.5, 1.5)).clamp(-60.0, 60.0);
            }
            q[4] = q[4].clamp(20.0, 60.0);
            let pose = model.forward(&q);
            let r = DQuat::from_mat3(&pose.matrix3);
            let t = Target {
                position: pose.translation,
                quaternion: [r.w, r.x, r.y, r.z],
            };
            // The approach and retreat 50 mm back along the torch, as in a weldpath path.
            let back = Target {
                position: pose.translation - pose.matrix3.z_axis * 50.0,
                ..t
            };
            PathPoint {
                approach: back,
                weld: t,
                retreat: back,
                cad: None,
                deviation_mm: None,
                angles: EulerAngles::from_frame(&pose.matrix3),
                failure: None,
                seam: 0,
                seam_fit: None,
                torch_quaternion: t.quaternion,
            }
        })
        .collect();
    Ok((Cell::of(model), points))
}

// ---------------------------------------------------------------------------------------------
// Robot programs (issue 15)

/// Path points of the programs case.
pub const PROGRAM_POINTS: usize = 2000;

/// What writing every robot program of a 2,000-point job needs (`programs_2000`): the sample job
/// planned on its simulated scan, its points repeated along x (0.1 mm apart) into four seams of
/// 500, each target with a joint solution (plausible values, every configuration) and written
/// in a base frame, so every encoding runs. [`ProgramsCase::request`] is what is timed on.
pub struct ProgramsCase {
    pub outcome: weldpath::plan::Outcome,
    pub config: weldpath::job::Config,
    pub labels: weldpath::export::SeamLabels,
    pub solutions: Vec<weldpath::export::program::PointSolutions>,
    pub sources: weldpath::export::Sources,
}

impl ProgramsCase {
    /// The case (plans the sample job once).
    pub fn new() -> Result<ProgramsCase, String> {
        use weldpath::export::program::PointSolutions;
        use weldpath::export::{SeamLabel, SeamLabels, Sources};
        use weldpath::plan::{Cad, NoHooks, Pipeline, Request, Scan};
        use weldpath::robot::ArmSolution;
        let s = sample::sample_job(1);
        let part = sample::t_joint(&TJointParams::default()).transformed(&s.robot_from_cad_true);
        let scan = sample::simulate_scan(
            &part,
            &sample::sample_scanner(),
            &sample::ScanNoise::default(),
            1,
            false,
        );
        let scan = Scan::from_mesh(Mesh::from_points(scan.positions), "scan.ply", String::new());
        let cad = Cad::from_mesh(
            sample::t_joint(&TJointParams::default()),
            "tjoint.stl",
            String::new(),
        )
        .map_err(|e| e.to_string())?;
        let config = weldpath::job::Config::default();
        let view = s.job.view.as_ref().ok_or("the sample job has no view")?;
        let request = Request {
            clicks: &s.job.clicks,
            clicks_file: "job.json",
            view,
            view_file: "job.json",
            initial_robot_from_cad: DAffine3::from_mat4(
                s.job.initial_pose("job.json").map_err(|e| e.to_string())?,
            ),
        };
        let mut outcome = Pipeline::new(&config)
            .run(&cad, &scan, &request, &mut NoHooks)
            .map_err(|e| e.to_string())?;
        if !outcome.go {
            return Err("the sample job is not GO".into());
        }
        let base = outcome.points.clone();
        outcome.points = (0..PROGRAM_POINTS)
            .map(|i| {
                let mut p = base[i % base.len()].clone();
                let dx = DVec3::X * (0.1 * i as f64);
                p.approach.position += dx;
                p.weld.position += dx;
                p.retreat.position += dx;
                p.seam = i / (PROGRAM_POINTS / 4);
                p
            })
            .collect();
        let labels = SeamLabels {
            mode: config.seams.mode,
            seams: (0..4)
                .map(|k| SeamLabel {
                    name: format!("bench seam {}", k + 1),
                    followed: true,
                    torch: Default::default(),
                })
                .collect(),
        };
        let solve = |idx: usize| {
            let mut joints_deg = [0.0; 6];
            for (n, j) in joints_deg.iter_mut().enumerate() {
                *j = ((idx * 37 + n * 53) % 700) as f64 - 350.0;
            }
            ArmSolution {
                joints_deg,
                shoulder_back: idx & 4 != 0,
                elbow_down: idx & 2 != 0,
                wrist_flip: idx & 1 != 0,
            }
        };
        let solutions = (0..PROGRAM_POINTS)
            .map(|i| PointSolutions {
                approach: solve(3 * i),
                weld: solve(3 * i + 1),
                retreat: solve(3 * i + 2),
            })
            .collect();
        let sources = Sources {
            cad: Some(("tjoint.stl".into(), String::new())),
            scan: ("scan.ply".into(), String::new()),
        };
        Ok(ProgramsCase {
            outcome,
            config,
            labels,
            solutions,
            sources,
        })
    }

    /// The request every language is written from.
    pub fn request(&self) -> weldpath::export::program::ProgramRequest<'_> {
        let mut req = weldpath::export::program::ProgramRequest::new(
            &self.outcome,
            &self.sources,
            &self.config,
            Some(&self.labels),
        );
        req.solutions = Some(&self.solutions);
        req.robot_from_base = Some(DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(0.5),
            DVec3::new(1000.0, 0.0, 0.0),
        ));
        req
    }

    /// Every language written once; the programs' bytes in all.
    pub fn write_all(&self) -> Result<usize, String> {
        use weldpath::export::program::{self, Language};
        let req = self.request();
        let mut bytes = 0;
        for &l in &Language::ALL {
            let p = program::write(l, &req).map_err(|e| e.to_string())?;
            bytes += p.files.iter().map(|f| f.text.len()).sum::<usize>();
        }
        Ok(bytes)
    }
}

// ---------------------------------------------------------------------------------------------
// A job of 2,000 seam points (issue 14)

/// The name the seam job's file is given.
pub const SEAM_JOB_FILE: &str = "seam_job.json";

/// The seam the seam cases follow: the +y bead's toe (where the bead meets the base plate, y =
/// 11 mm on the plate's top z = 10 mm) between x = -100 and x = 100 mm, CAD frame; the taps
/// (and `seam_follow_fine`'s ends) lie 2 mm off it on the plate.
pub const SEAM_TOE_Y_MM: f64 = 11.0;
pub const SEAM_ENDS_MM: [[f64; 3]; 2] = [[-100.0, 13.0, 10.0], [100.0, 13.0, 10.0]];
/// The seam's sample step, mm: 200 mm at 0.1 mm is 2,001 points.
pub const SEAM_STEP_MM: f64 = 0.1;

/// The job file of the 2,000-point seam job, as the app's Seams panel would save it: one
/// followed seam between two taps straight down onto [`SEAM_ENDS_MM`], the sample job's view,
/// the identity as the initial pose, the default config but for `seams.step_mm` =
/// [`SEAM_STEP_MM`].
pub fn seam_job(view: &View) -> Result<String, String> {
    use weldpath::job::{Job, SeamSpec};
    let tap = |p: [f64; 3]| Click {
        origin: [p[0], p[1], p[2] + 100.0],
        direction: [0.0, 0.0, -1.0],
    };
    let mut config = weldpath::job::Config::default();
    config.seams.step_mm = SEAM_STEP_MM;
    let job = Job {
        seams: vec![SeamSpec {
            name: "toe +y".into(),
            clicks: Vec::new(),
            follow: Some([tap(SEAM_ENDS_MM[0]), tap(SEAM_ENDS_MM[1])]),
            torch: Default::default(),
        }],
        view: Some(*view),
        initial_pose: Some(weldpath::job::row_major(&glam::DMat4::IDENTITY).to_vec()),
        config,
        ..Job::default()
    };
    serde_json::to_string_pretty(&job).map_err(|e| e.to_string())
}

/// The seam job planned as the app's worker plans it (`Session::register` on a job of seams):
/// the job file read, the seams tagged on the CAD ([`weldpath::plan::Pipeline::tag_seams`]),
/// visibility at the job's initial pose, the stepped ICP, the evaluation (each followed point
/// fitted on the scan), step 6 (none without a robot in the config).
pub fn plan_seam_job(
    cad: &weldpath::plan::Cad,
    scan: &weldpath::plan::Scan,
    job_text: &str,
    hooks: &mut dyn weldpath::plan::Hooks,
) -> weldpath::Result<weldpath::plan::Outcome> {
    use weldpath::plan::Pipeline;
    let job = weldpath::job::Job::from_json(job_text, SEAM_JOB_FILE)?;
    let view = job.view.ok_or_else(|| weldpath::Error::Json {
        file: SEAM_JOB_FILE.into(),
        location: None,
        fault: "the seam job has no view".into(),
    })?;
    let initial = DAffine3::from_mat4(job.initial_pose(SEAM_JOB_FILE)?);
    let pipeline = Pipeline::new(&job.config);
    let control = pipeline.tag_seams(cad, &job.seams, SEAM_JOB_FILE, hooks)?;
    let visible = pipeline.visibility(cad, &view, initial, None, hooks)?;
    let mut fit = pipeline.register(scan, &visible, control, SEAM_JOB_FILE, hooks)?;
    while fit.step(hooks)?.is_some() {}
    let mut outcome = fit.finish(hooks);
    pipeline.solve_robot(&mut outcome, true, SEAM_JOB_FILE)?;
    Ok(outcome)
}

/// The result fields of a seam plan (`plan_seams_*`), both sides: the verdict, the points, how
/// many were found on the scan, the largest distance of a found point and of a weld point to
/// the real toe line `toe` (a point and its unit direction, robot frame), the steps' medians.
pub fn seam_plan_json(
    outcome: &weldpath::plan::Outcome,
    toe: &(DVec3, DVec3),
    steps: &[[f64; 5]],
) -> Value {
    let off = |p: DVec3| (p - toe.0).reject_from_normalized(toe.1).length();
    let found: Vec<f64> = outcome
        .points
        .iter()
        .filter_map(|p| p.seam_fit.as_ref().map(|f| off(f.point)))
        .collect();
    let weld_mm = outcome
        .points
        .iter()
        .map(|p| off(p.weld.position))
        .fold(0.0, f64::max);
    json!({
        "go": outcome.go, "failed": outcome.sentences(),
        "iterations": outcome.registration.as_ref().map(|r| r.iterations),
        "points": outcome.points.len(), "found": found.len(),
        "worst_fit_mm": round(found.iter().copied().fold(0.0, f64::max), 4),
        "worst_weld_mm": round(weld_mm, 4),
        "steps": plan_steps(steps),
    })
}

// ---------------------------------------------------------------------------------------------
// Automatic placement (issue 17)

/// Seed of the placement case's pose (uniform over SO(3), up to 200 mm) and scan.
pub const PLACEMENT_SEED: u64 = 17;
/// Points of the placement case's scan, about.
pub const PLACEMENT_POINTS: usize = 100_000;
/// Largest distance of a weld point (or a box corner) from the truth for a right placement,
/// mm (the 0.1 mm).
pub const PLACEMENT_RIGHT_MM: f64 = 0.1;

/// The placement case of the time target ("a 100k-point scan on the 1M-triangle CAD"):
/// the T-joint at a pose uniform over SO(3) ([`PLACEMENT_SEED`]), scanned by the sample scanner
/// (its image scaled for [`PLACEMENT_POINTS`] points; 0.05 mm noise, 0.5 % outliers) from its
/// weld side tilted at random, as the placement tests aim it.
pub struct PlacementCase {
    /// The scan's points (robot frame), mm.
    pub scan: Mesh,
    /// The scanner's view.
    pub view: View,
    /// The true `robot_from_cad`.
    pub truth: DAffine3,
    /// The sample job's weld points (CAD frame), the marks of the check.
    pub welds_cad: Vec<DVec3>,
}

impl PlacementCase {
    /// The case, from the coarse CAD (the scan is of the same shape as the fine CAD's).
    pub fn new(coarse: &Mesh, clicks: &[Click]) -> Result<PlacementCase, String> {
        use weldpath::rng::Rng;
        use weldpath::sample::{ScanNoise, Scanner};
        let config = weldpath::job::Config::default();
        let cad = weldpath::plan::Cad::from_mesh(coarse.clone(), "coarse.stl", String::new())
            .map_err(|e| e.to_string())?;
        let welds_cad: Vec<DVec3> = weldpath::plan::Pipeline::new(&config)
            .tag(&cad, clicks, CLICKS_FILE, &mut weldpath::plan::NoHooks)
            .map_err(|e| e.to_string())?
            .iter()
            .map(|c| c.p2)
            .collect();
        let mut rng = Rng::new(PLACEMENT_SEED);
        let q = loop {
            let v = glam::DVec4::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
            if v.length() > 1e-6 {
                let v = v.normalize();
                break DQuat::from_xyzw(v.x, v.y, v.z, v.w);
            }
        };
        let t = rng.unit_vector() * rng.uniform(0.0, 200.0);
        let truth = DAffine3::from_rotation_translation(q, t);
        let centre = welds_cad.iter().sum::<DVec3>() / welds_cad.len().max(1) as f64;
        let side = DVec3::new(-0.3, 0.55, 0.78).normalize();
        let back = truth.transform_vector3((side + rng.unit_vector() * 0.45).normalize());
        let target = truth.transform_point3(centre);
        let part = coarse.transformed(&truth);
        let aimed = Scanner {
            eye: target + back * 500.0,
            target,
            up: back.any_orthonormal_vector(),
            ..sample::sample_scanner()
        };
        let noise = ScanNoise::default();
        let hits = sample::simulate_scan(&part, &aimed, &ScanNoise::none(), 1, false)
            .positions
            .len();
        let scale = (PLACEMENT_POINTS as f64
            / (hits.max(1) as f64 * (1.0 + noise.outlier_fraction)))
            .sqrt();
        let scanner = Scanner {
            width: ((aimed.width as f64 * scale).round() as u32).max(2),
            height: ((aimed.height as f64 * scale).round() as u32).max(2),
            ..aimed
        };
        let scan = sample::simulate_scan(&part, &scanner, &noise, PLACEMENT_SEED, false);
        Ok(PlacementCase {
            scan: Mesh::from_points(scan.positions),
            view: scanner.view(100.0, 1500.0),
            truth,
            welds_cad,
        })
    }

    /// The worst distance of a weld point and of a box corner of `mesh` from the truth at
    /// `robot_from_cad`, mm.
    pub fn errors_mm(&self, robot_from_cad: &DAffine3, mesh: &Mesh) -> (f64, f64) {
        let off = |p: &DVec3| {
            (robot_from_cad.transform_point3(*p) - self.truth.transform_point3(*p)).length()
        };
        let welds = self.welds_cad.iter().map(off).fold(0.0, f64::max);
        let corners =
            corners_of(mesh).map_or(f64::INFINITY, |c| c.iter().map(off).fold(0.0, f64::max));
        (welds, corners)
    }

    /// How `placed` (a placement of this case's scan on `mesh`) came out against the truth.
    pub fn judge(
        &self,
        placed: &weldpath::error::Result<weldpath::placement::Placed>,
        mesh: &Mesh,
    ) -> PlacementVerdict {
        use weldpath::placement::Placed;
        let (result, placement, candidates) = match placed {
            Ok(Placed::Placed {
                placement,
                candidates,
            }) => ("placed", Some(placement), *candidates),
            Ok(Placed::Ambiguous { best, .. }) => ("ambiguous", Some(best), 0),
            Err(_) => ("failed", None, 0),
        };
        let (weld_mm, corner_mm) = placement.map_or((f64::INFINITY, f64::INFINITY), |p| {
            self.errors_mm(&p.robot_from_cad, mesh)
        });
        PlacementVerdict {
            result,
            candidates,
            fitness: placement.map(|p| p.fitness),
            weld_mm,
            corner_mm,
            right: result == "placed"
                && weld_mm <= PLACEMENT_RIGHT_MM
                && corner_mm <= PLACEMENT_RIGHT_MM,
        }
    }
}

/// [`PlacementCase::judge`]'s answer.
pub struct PlacementVerdict {
    /// "placed", "ambiguous" or "failed".
    pub result: &'static str,
    /// Candidate poses generated (0 unless placed).
    pub candidates: usize,
    /// The (best) placement's fitness.
    pub fitness: Option<f64>,
    /// The worst weld point's distance from the truth, mm (infinite without a placement).
    pub weld_mm: f64,
    /// The worst box corner's distance from the truth, mm.
    pub corner_mm: f64,
    /// Placed, with every weld point and corner within [`PLACEMENT_RIGHT_MM`].
    pub right: bool,
}
