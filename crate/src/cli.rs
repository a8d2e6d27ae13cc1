//! Argument parsing and file handling for the `weldpath` binary.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use glam::{DAffine3, DVec3};
use serde_json::{json, Value};

use weldpath::error::PlacementFailure;
use weldpath::error::{Error, Warning};
use weldpath::export::program::{self, Language, ProgramRequest};
use weldpath::export::{self, Sources};
use weldpath::io::{occt, Units};
use weldpath::job::{self, Clicks, Config, Job, Pairs, PlaceMode, PointPair, View};
use weldpath::placement::{place, place_by_points, Placed, Placement, PlacementConfig};
use weldpath::plan::{
    Both, Cad, Hooks, Outcome, Pipeline, Request, Scan, ScanBuilder, Stage, StageTimer,
};
use weldpath::registration::IterationReport;
use weldpath::robot::{CustomRobot, Kinematics, RobotChoice, RobotConfig, RobotModel};
use weldpath::scanner::{self, BitDepth, Calibration, ImageModel};

/// `println!` that ignores a closed standard output (`weldpath plan ... | head -1`): a closed
/// pipe is not a bug of weldpath, and the files and the exit code stay what they are.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Exit code: GO, XML written.
const EXIT_GO: i32 = 0;
/// Exit code: internal error.
const EXIT_INTERNAL: i32 = 1;
/// Exit code: bad input or usage.
const EXIT_INPUT: i32 = 2;
/// Exit code: NO-GO.
const EXIT_NO_GO: i32 = 3;

#[derive(Parser)]
#[command(
    name = "weldpath",
    version,
    about = "Robot weld paths checked against a 3D scan of the real part (Rodrigues et al. 2013)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Tag, register, check and translate: write the verified path as XML (and RAPID).
    Plan(Box<PlanArgs>),
    /// The structured-light scanner: simulate a stripe image, or reconstruct one.
    #[command(subcommand)]
    Scan(ScanCommand),
    /// List the built-in robots (name, geometry, reach, source of the figures).
    Robots,
    /// Read a CAD model (STEP and IGES through the CAD engine, any other format as `plan` does)
    /// and write its mesh in mm as binary STL: what `plan --cad` registers.
    Mesh {
        /// The CAD model.
        #[arg(long)]
        cad: PathBuf,
        /// The STL file to write.
        #[arg(long)]
        out: PathBuf,
        /// Unit of the CAD file's coordinates (STEP and IGES: the file's own unit, always).
        #[arg(long, value_parser = parse_units)]
        cad_units: Option<Units>,
    },
    /// Read a scan (any format `plan --scan` reads) and write it as E57 or binary PLY, in the
    /// format's units (E57: metres; PLY: mm).
    Convert {
        /// The scan to read (repeat for several patches: they are written as one scan).
        #[arg(long, required = true)]
        scan: Vec<PathBuf>,
        /// The file to write: `.e57` or `.ply`.
        #[arg(long)]
        out: PathBuf,
        /// Units of the scan file(s): mm, m or in.
        #[arg(long, value_parser = parse_units)]
        scan_units: Option<Units>,
        /// E57 only: store scaled integers in steps of this many mm (default: 64-bit floats).
        #[arg(long)]
        resolution_mm: Option<f64>,
    },
    /// Write the demo job (CAD, simulated scan, clicks, view, expected result) into a folder.
    Sample {
        /// Folder to write into (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Seed of the simulated misplacement and scan noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Subcommand)]
enum ScanCommand {
    /// Render the stripe image the scanner would see of a CAD model, with its ground truth.
    Simulate(Box<SimulateArgs>),
    /// Reconstruct a stripe image into a meshed 3D patch in robot coordinates.
    Reconstruct(ReconstructArgs),
    /// Simulate a range scanner (one ray per pixel of a view, the first hit on the part, with
    /// Gaussian noise and outliers) and write the point cloud as E57 or PLY.
    Range(RangeArgs),
    /// Write the demo scanner (calibration, pose) and a stripe image of the sample part.
    Sample {
        /// Folder to write into (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Seed of the sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Args)]
struct SimulateArgs {
    /// The part (STL, OBJ, PLY, GLB/glTF), in robot coordinates unless --placement is given.
    #[arg(long)]
    cad: PathBuf,
    /// robot_from_scanner: the scanner's pose, 16 numbers row-major.
    #[arg(long)]
    pose: PathBuf,
    /// Scanner calibration (JSON).
    #[arg(long)]
    calibration: PathBuf,
    /// Output stripe image (PNG).
    #[arg(long)]
    image: PathBuf,
    /// Also write the ground truth here (PLY, robot frame): the visible stripe samples, meshed.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// robot_from_cad: where the part is (default identity), 16 numbers row-major.
    #[arg(long)]
    placement: Option<PathBuf>,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Bits per pixel of the image: 8 or 16.
    #[arg(long, default_value_t = 8, value_parser = parse_bits)]
    bits: u8,
    /// Sensor noise, standard deviation in levels of 255.
    #[arg(long, default_value_t = 2.0)]
    noise: f64,
    /// Lens blur, standard deviation in pixels.
    #[arg(long, default_value_t = 0.5)]
    blur: f64,
    /// A noise-free, blur-free 16-bit image without ambient light or shading.
    #[arg(long)]
    ideal: bool,
    /// Units of the CAD file: mm, m or in.
    #[arg(long, value_parser = parse_units)]
    cad_units: Option<Units>,
}

#[derive(Args)]
struct RangeArgs {
    /// The part (STEP, IGES, STL, OBJ, PLY, GLB/glTF), in robot coordinates unless --placement
    /// is given.
    #[arg(long)]
    cad: PathBuf,
    /// The scanner: a view (robot frame; eye, target, up, fov_y_deg, and width x height rays),
    /// the format of `plan --view`.
    #[arg(long)]
    view: PathBuf,
    /// robot_from_cad: where the part is (default identity), 16 numbers row-major.
    #[arg(long)]
    placement: Option<PathBuf>,
    /// The scan to write: `.e57` (metres) or `.ply` (mm), robot frame.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the noise and the outliers.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Noise, standard deviation per axis, mm.
    #[arg(long, default_value_t = 0.05)]
    noise_mm: f64,
    /// Outliers, as a fraction of the hits.
    #[arg(long, default_value_t = 0.005)]
    outliers: f64,
    /// E57 only: store scaled integers in steps of this many mm (default: 64-bit floats).
    #[arg(long)]
    resolution_mm: Option<f64>,
    /// Units of the CAD file: mm, m or in (STEP and IGES: the file's own unit, always).
    #[arg(long, value_parser = parse_units)]
    cad_units: Option<Units>,
}

#[derive(Args)]
struct ReconstructArgs {
    /// Stripe image (PNG, 8- or 16-bit grayscale).
    #[arg(long)]
    image: PathBuf,
    /// Scanner calibration (JSON).
    #[arg(long)]
    calibration: PathBuf,
    /// robot_from_scanner when the image was taken, 16 numbers row-major.
    #[arg(long)]
    pose: PathBuf,
    /// Output patch (PLY, binary, robot frame, mm).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct PlanArgs {
    /// CAD model (STL, OBJ, PLY, GLB/glTF). Without it: online mode, clicks on the scan (a
    /// followed seam runs along the scanned inner corner between its two taps).
    #[arg(long)]
    cad: Option<PathBuf>,
    /// Scan (PLY, XYZ/CSV/TXT, E57, PCD, STL, OBJ) in robot coordinates, or a stripe image (PNG, with
    /// --calibration and --scan-pose); repeat for several patches.
    #[arg(long, required = true)]
    scan: Vec<PathBuf>,
    /// Scanner calibration (JSON) for the --scan stripe images.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// robot_from_scanner of each --scan stripe image, in the same order (or one for all).
    #[arg(long)]
    scan_pose: Vec<PathBuf>,
    /// Clicks: {"clicks": [{"origin": [x,y,z], "direction": [x,y,z]}, ...]}.
    #[arg(long)]
    clicks: Option<PathBuf>,
    /// Camera view in robot coordinates (for visibility).
    #[arg(long)]
    view: Option<PathBuf>,
    /// Output XML path.
    #[arg(long)]
    out: PathBuf,
    /// Also write an ABB RAPID module here (the same module as `--program rapid`: with the
    /// robot solution's confdata when the job has a robot).
    #[arg(long)]
    rapid: Option<PathBuf>,
    /// Also write a robot program in this language: krl, fanuc, ur, jbi or rapid (needs
    /// --program-out).
    #[arg(long, value_parser = parse_language)]
    program: Option<Language>,
    /// Where the robot program goes (KRL: the .src, with its .dat beside it; Fanuc and
    /// INFORM: the main program, with one program per seam beside it).
    #[arg(long)]
    program_out: Option<PathBuf>,
    /// robot_from_cad before registration: 16 numbers, row-major.
    #[arg(long)]
    initial_pose: Option<PathBuf>,
    /// Place the CAD model on the scan automatically, from no initial pose (not with
    /// --initial-pose or --pairs). An ambiguous placement is a NO-GO that prints the competing
    /// placements.
    #[arg(long)]
    place: bool,
    /// Place the CAD model by point pairs, three or more: {"pairs": [{"cad": [x,y,z], "scan":
    /// [x,y,z]}, ...]} (CAD frame, robot frame, mm); not with --initial-pose or --place.
    #[arg(long)]
    pairs: Option<PathBuf>,
    /// Settings (thresholds, approach, icp, samples, units...); every key optional.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Job file standing in for --clicks, --view, --initial-pose and --config.
    #[arg(long)]
    job: Option<PathBuf>,
    /// Write a JSON report (metrics, iterations, points, timings) here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Units of the CAD file: mm, m or in.
    #[arg(long, value_parser = parse_units)]
    cad_units: Option<Units>,
    /// Units of the scan file(s): mm, m or in.
    #[arg(long, value_parser = parse_units)]
    scan_units: Option<Units>,
    /// Print each ICP iteration.
    #[arg(long)]
    verbose: bool,
    /// Solve the path for this robot (step 6: reach, limits, one configuration per seam): a
    /// built-in's name (`weldpath robots`) or a custom robot's JSON file. Overrides the
    /// config's `robot.model`; the rest of `robot` (base, torch, limits) is kept.
    #[arg(long)]
    robot: Option<String>,
}

fn parse_bits(s: &str) -> Result<u8, String> {
    match s.trim() {
        "8" => Ok(8),
        "16" => Ok(16),
        _ => Err(format!("'{s}' is not a bit depth: use 8 or 16")),
    }
}

fn parse_language(s: &str) -> Result<Language, String> {
    Language::parse(s)
        .ok_or_else(|| format!("'{s}' is not a program language: use krl, fanuc, ur, jbi or rapid"))
}

fn parse_units(s: &str) -> Result<Units, String> {
    Units::parse(s).ok_or_else(|| format!("'{s}' is not a unit: use mm, m or in"))
}

/// An error of the command, with its exit code.
struct Failure {
    code: i32,
    message: String,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure {
            code: EXIT_INPUT,
            message: e.to_string(),
        }
    }
}

fn input(message: String) -> Failure {
    Failure {
        code: EXIT_INPUT,
        message,
    }
}

fn display(path: &Path) -> String {
    path.display().to_string()
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, Failure> {
    std::fs::read(path).map_err(|e| input(format!("cannot read the file: {e} — {}", display(path))))
}

fn read_text(path: &Path) -> Result<String, Failure> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes)
        .map_err(|_| input(format!("the file is not UTF-8 text — {}", display(path))))
}

/// The files a geometry file at `path` refers to (a `.gltf`'s buffers), read from its own folder
/// only: the relative path (already checked by the core: no scheme, not absolute, no `..`) is
/// joined to the folder and canonicalised, and refused unless it is still inside the folder (a
/// symbolic link out of it is not followed).
fn beside(path: &Path) -> impl Fn(&str) -> Option<Vec<u8>> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    move |relative: &str| {
        let root = std::fs::canonicalize(&folder).ok()?;
        let target = std::fs::canonicalize(root.join(relative)).ok()?;
        if !target.starts_with(&root) || !target.is_file() {
            return None;
        }
        std::fs::read(target).ok()
    }
}

/// Tells the operator what was read leniently (on standard error: the summary stays clean).
fn warn(warnings: &[Warning]) {
    for w in warnings {
        eprintln!("weldpath: {w}");
    }
}

/// Reads a CAD model: a STEP or IGES file through the CAD engine ([`tessellate`]), any other
/// format by the core (with the files beside it, in `units`).
fn read_cad(path: &Path, units: Units) -> Result<Cad, Failure> {
    let bytes = read_bytes(path)?;
    let name = display(path);
    if let Some(format) = occt::engine_format(&name) {
        let packed = tessellate(path, &name, bytes.len(), format)?;
        return Ok(Cad::from_tessellated(&bytes, &packed, &name, None)?);
    }
    Ok(Cad::from_owned_bytes_with(
        bytes,
        &name,
        units,
        None,
        Some(&beside(path)),
    )?)
}

/// `tools/occt-mesh.mjs`: `WELDPATH_OCCT_SCRIPT`, else in the weldpath folder this binary was
/// built in (`target/release/weldpath` -> `tools/`), else where the crate was compiled.
fn engine_script() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("WELDPATH_OCCT_SCRIPT") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok();
    let mut candidates: Vec<PathBuf> = exe
        .iter()
        .flat_map(|e| e.ancestors().skip(1).take(4))
        .map(|dir| dir.join("tools/occt-mesh.mjs"))
        .collect();
    candidates.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/occt-mesh.mjs"));
    candidates.into_iter().find(|p| p.is_file())
}

/// Runs the CAD engine on a STEP or IGES file: `node tools/occt-mesh.mjs` (occt-import-js, the
/// browser's module, with the core's [`occt::Tessellation`]) and returns its packed result for
/// [`Cad::from_tessellated`]. Bounded: files up to [`occt::MAX_FILE_BYTES`], and the engine is
/// stopped after [`occt::TIMEOUT_SECONDS`]. A missing Node or engine is an error naming what to
/// install. `WELDPATH_NODE` names the node binary (default: `node` on the PATH).
fn tessellate(
    path: &Path,
    name: &str,
    size: usize,
    format: occt::EngineFormat,
) -> Result<Vec<u8>, Failure> {
    use std::io::Read as _;
    use std::process::{Command as Process, Stdio};
    let engine_error = |fault: String| -> Failure {
        Error::CadEngine {
            file: name.to_string(),
            fault,
        }
        .into()
    };
    if size > occt::MAX_FILE_BYTES {
        return Err(engine_error(format!(
            "the file is {} MB, more than the {} MB the CAD engine takes: export the weld area's parts only",
            size >> 20,
            occt::MAX_FILE_BYTES >> 20
        )));
    }
    let script = engine_script().ok_or_else(|| {
        engine_error("the CAD engine's script tools/occt-mesh.mjs was not found beside weldpath: run weldpath from its folder (built by `make cli`), or set WELDPATH_OCCT_SCRIPT".into())
    })?;
    let node = std::env::var_os("WELDPATH_NODE").unwrap_or_else(|| "node".into());
    let mut child = Process::new(&node)
        .arg(&script)
        .arg(format.engine_name())
        .arg(occt::Tessellation::default().engine_params())
        .arg(path)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            engine_error(if e.kind() == std::io::ErrorKind::NotFound {
                "reading STEP and IGES files needs Node.js, which was not found: install Node 20 (Debian: `apt-get install nodejs npm`), then run `npm ci` (or `make deps`) in the weldpath folder".into()
            } else {
                format!("the CAD engine (node) could not be started: {e}")
            })
        })?;
    let mut stdout = child.stdout.take().expect("piped");
    let mut stderr = child.stderr.take().expect("piped");
    let out = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = stdout.read_to_end(&mut v);
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = stderr.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if start.elapsed().as_secs() >= occt::TIMEOUT_SECONDS => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(engine_error(format!(
                    "the CAD engine gave no result within {} s: export the weld area's parts only, or check the file",
                    occt::TIMEOUT_SECONDS
                )));
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(e) => return Err(engine_error(format!("the CAD engine (node) failed: {e}"))),
        }
    };
    let packed = out.join().unwrap_or_default();
    let said = String::from_utf8_lossy(&err.join().unwrap_or_default())
        .trim()
        .to_string();
    match status.code() {
        Some(0) => Ok(packed),
        Some(3) => Err(engine_error(format!("{said}, then read the file again"))),
        _ => Err(engine_error(format!(
            "the CAD engine (node {}) stopped ({status}){}",
            script.display(),
            if said.is_empty() {
                String::new()
            } else {
                format!(": {}", said.lines().last().unwrap_or_default())
            }
        ))),
    }
}

fn run_mesh(cad: &Path, out: &Path, units: Units) -> Result<i32, Failure> {
    let model = read_cad(cad, units)?;
    warn(&model.warnings);
    write_file(
        out,
        &weldpath::io::stl::write_binary(&model.mesh, "weldpath mesh"),
    )?;
    let faces = occt::face_count(&model.mesh);
    say!(
        "{}: {} triangles, {} vertices{}, box {:.3} x {:.3} x {:.3} mm: wrote {}",
        display(cad),
        model.mesh.triangles.len(),
        model.mesh.positions.len(),
        if faces > 0 {
            format!(", {faces} CAD faces")
        } else {
            String::new()
        },
        model.aabb.max.x - model.aabb.min.x,
        model.aabb.max.y - model.aabb.min.y,
        model.aabb.max.z - model.aabb.min.z,
        display(out)
    );
    Ok(EXIT_GO)
}

fn write_file(path: &Path, contents: &[u8]) -> Result<(), Failure> {
    std::fs::write(path, contents).map_err(|e| Failure {
        code: EXIT_INPUT,
        message: format!("cannot write the file: {e} — {}", display(path)),
    })
}

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INPUT } else { EXIT_GO };
            let _ = e.print();
            return code;
        }
    };
    let result = std::panic::catch_unwind(|| match cli.command {
        Command::Plan(args) => run_plan(&args),
        Command::Scan(ScanCommand::Simulate(args)) => run_simulate(&args),
        Command::Scan(ScanCommand::Reconstruct(args)) => run_reconstruct(&args),
        Command::Scan(ScanCommand::Sample { out, seed }) => run_scan_sample(&out, seed),
        Command::Robots => run_robots(),
        Command::Mesh {
            cad,
            out,
            cad_units,
        } => run_mesh(&cad, &out, cad_units.unwrap_or_default()),
        Command::Scan(ScanCommand::Range(args)) => run_range(&args),
        Command::Convert {
            scan,
            out,
            scan_units,
            resolution_mm,
        } => run_convert(&scan, &out, scan_units.unwrap_or_default(), resolution_mm),
        Command::Sample { out, seed } => run_sample(&out, seed),
    });
    match result {
        Ok(Ok(code)) => code,
        Ok(Err(f)) => {
            eprintln!("weldpath: {}", f.message);
            f.code
        }
        Err(_) => {
            eprintln!("weldpath: internal error (a bug in weldpath; please report it with the input files)");
            EXIT_INTERNAL
        }
    }
}

/// The job's parts after merging --job with the separate flags.
struct Inputs {
    clicks: Vec<job::Click>,
    clicks_file: String,
    /// The job's seams (when it gives seams rather than clicks, and no --clicks is given).
    seams: Vec<job::SeamSpec>,
    view: Option<(View, String)>,
    placing: Placing,
    config: Config,
}

/// How the CAD model is placed on the scan before registration.
enum Placing {
    /// From this pose (`--initial-pose`, the job's `initial_pose`, else the identity).
    Pose(DAffine3),
    /// Automatically (`--place`, the job's `"place": "auto"`).
    Auto,
    /// By point pairs (`--pairs`, the job's `pairs`), with the file they came from.
    Pairs(Vec<PointPair>, String),
}

fn gather(args: &PlanArgs) -> Result<Inputs, Failure> {
    let (base, job_file) = match &args.job {
        Some(p) => (Job::from_json(&read_text(p)?, &display(p))?, display(p)),
        None => (Job::default(), String::new()),
    };
    let seams = if args.clicks.is_none() {
        base.seams.clone()
    } else {
        Vec::new()
    };
    let (clicks, clicks_file) = match &args.clicks {
        Some(p) => (
            Clicks::from_json(&read_text(p)?, &display(p))?.clicks,
            display(p),
        ),
        None if args.job.is_some() => (base.clicks.clone(), job_file.clone()),
        None => {
            return Err(input(
                "no clicks given: pass --clicks clicks.json (or --job job.json)".into(),
            ))
        }
    };
    let view = match &args.view {
        Some(p) => Some((View::from_json(&read_text(p)?, &display(p))?, display(p))),
        None => base.view.map(|v| (v, job_file.clone())),
    };
    let given: Vec<&str> = [
        ("--initial-pose", args.initial_pose.is_some()),
        ("--place", args.place),
        ("--pairs", args.pairs.is_some()),
    ]
    .iter()
    .filter(|(_, given)| *given)
    .map(|(flag, _)| *flag)
    .collect();
    if given.len() > 1 {
        return Err(input(format!(
            "{} were both given: the CAD model is placed one way (from a pose, automatically or by point pairs), give one of them",
            given.join(" and ")
        )));
    }
    if args.cad.is_none() && (args.place || args.pairs.is_some()) {
        return Err(input(format!(
            "{} needs --cad: without a CAD model (online mode) there is nothing to place",
            given.join(" and ")
        )));
    }
    // A flag overrides the job's keys: any of the three flags replaces the job's placement.
    let placing = if args.place {
        Placing::Auto
    } else if let Some(p) = &args.pairs {
        Placing::Pairs(
            Pairs::from_json(&read_text(p)?, &display(p))?.pairs,
            display(p),
        )
    } else if let Some(p) = &args.initial_pose {
        Placing::Pose(DAffine3::from_mat4(job::parse_pose(
            &read_text(p)?,
            &display(p),
        )?))
    } else if base.place == Some(PlaceMode::Auto) {
        Placing::Auto
    } else if !base.pairs.is_empty() {
        Placing::Pairs(base.pairs.clone(), job_file.clone())
    } else {
        Placing::Pose(DAffine3::from_mat4(base.initial_pose(&job_file)?))
    };
    let mut config = match &args.config {
        Some(p) => Config::from_json(&read_text(p)?, &display(p))?,
        None => base.config,
    };
    if let Some(u) = args.cad_units {
        config.units.cad = u;
    }
    if let Some(u) = args.scan_units {
        config.units.scan = u;
    }
    if let Some(r) = &args.robot {
        let path = Path::new(r);
        let (model, file) = if path.is_file() || r.ends_with(".json") {
            let (raw, _) = CustomRobot::from_json(&read_text(path)?, &display(path))?;
            (RobotChoice::Custom(raw), display(path))
        } else {
            (RobotChoice::Builtin(r.clone()), "--robot".to_string())
        };
        let mut robot = config
            .robot
            .take()
            .unwrap_or_else(|| RobotConfig::builtin(r));
        robot.model = model;
        robot.cell(&file)?;
        config.robot = Some(robot);
    }
    Ok(Inputs {
        clicks,
        clicks_file,
        seams,
        view,
        placing,
        config,
    })
}

/// Prints each ICP iteration (`--verbose`).
struct Verbose(bool);

impl Hooks for Verbose {
    fn iteration(&mut self, r: &IterationReport, _robot_from_cad: &DAffine3) -> bool {
        if self.0 {
            eprintln!(
                "icp {:3}: rmse {:.4} mm, {} pairs, window {:.3} mm, moved {:.5} mm",
                r.iteration, r.rmse_mm, r.inliers, r.max_distance_mm, r.motion_mm
            );
        }
        true
    }
}

/// Where the registration starts, or why the part could not be placed.
enum Start {
    /// From this pose; the report's `placement` record.
    At(DAffine3, Value),
    /// The part could not be placed (ambiguous, too little of it, no fit): a NO-GO.
    Refused(Refusal),
}

/// A placement that is a NO-GO: its sentence, its check (as data) and the report's record.
struct Refusal {
    sentence: String,
    check: Value,
    report: Value,
}

/// Roll, pitch and yaw of a rotation, degrees: about x, then y, then z (R = Rz · Ry · Rx).
fn rpy_deg(pose: &DAffine3) -> [f64; 3] {
    let (yaw, pitch, roll) = pose.matrix3.to_euler(glam::EulerRot::ZYX);
    [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()]
}

/// A placement as the report records it: the pose (16 numbers row-major, and as xyz + rpy),
/// its fitness, RMSE and see-through fraction, and where it puts the weld points.
fn placement_json(p: &Placement, welds_cad: &[DVec3]) -> Value {
    let t = p.robot_from_cad.translation;
    json!({
        "robot_from_cad": job::row_major(&glam::DMat4::from(p.robot_from_cad)),
        "xyz_mm": [t.x, t.y, t.z],
        "rpy_deg": rpy_deg(&p.robot_from_cad),
        "fitness": p.fitness,
        "rmse_mm": p.rmse_mm,
        "see_through": p.see_through,
        "weld_points": welds_cad
            .iter()
            .map(|w| p.robot_from_cad.transform_point3(*w).to_array())
            .collect::<Vec<_>>(),
    })
}

/// Prints a placement: its pose as xyz + rpy, fitness, where the weld points go, and the pose
/// as 16 numbers for a pose.json (`--initial-pose`).
fn print_placement(title: &str, p: &Placement, welds_cad: &[DVec3]) {
    let t = p.robot_from_cad.translation;
    let [r, pi, y] = rpy_deg(&p.robot_from_cad);
    say!(
        "{title}: xyz ({:.3}, {:.3}, {:.3}) mm, rpy ({r:.3}, {pi:.3}, {y:.3})°, fitness {:.3}, RMSE {:.4} mm",
        t.x,
        t.y,
        t.z,
        p.fitness,
        p.rmse_mm
    );
    let welds: Vec<String> = welds_cad
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let q = p.robot_from_cad.transform_point3(*w);
            format!("{} ({:.3}, {:.3}, {:.3})", i + 1, q.x, q.y, q.z)
        })
        .collect();
    if !welds.is_empty() {
        say!("    weld points: {}", welds.join(", "));
    }
    let numbers: Vec<String> = job::row_major(&glam::DMat4::from(p.robot_from_cad))
        .iter()
        .map(|v| format!("{v}"))
        .collect();
    say!("    pose.json: [{}]", numbers.join(", "));
}

/// The placement's failure as a failed check of the report (`{"check": "placement",
/// "failure": {"reason": ...}}`).
fn placement_check(failure: Value) -> Value {
    json!({"check": "placement", "failure": failure})
}

/// Places the CAD model as `placing` says: the given pose, automatically
/// ([`weldpath::placement::place`]) or by point pairs ([`weldpath::placement::place_by_points`]
/// from the three pairs spanning the widest triangle). A part that cannot be placed (ambiguous,
/// too little of it scanned, no fit) is a [`Start::Refused`]; bad pairs (mismatched, on one
/// line) are an input error naming their file.
fn place_cad(
    pipeline: &Pipeline<'_>,
    cad: &Cad,
    scan: &Scan,
    view: &View,
    welds_cad: &[DVec3],
    placing: &Placing,
) -> Result<Start, Failure> {
    let config = PlacementConfig::default();
    let refused = |e: &Error, fault: &PlacementFailure, method: &str| {
        let failure = serde_json::to_value(fault).unwrap_or_default();
        Start::Refused(Refusal {
            sentence: e.to_string(),
            check: placement_check(failure.clone()),
            report: json!({"method": method, "result": "failed", "failure": failure}),
        })
    };
    match placing {
        Placing::Pose(pose) => Ok(Start::At(*pose, json!({"method": "initial_pose"}))),
        Placing::Auto => match place(pipeline, cad, scan, view, welds_cad, &config) {
            Ok(Placed::Placed {
                placement,
                candidates,
            }) => {
                print_placement(
                    &format!("placement: automatic, the best of {candidates} candidates"),
                    &placement,
                    welds_cad,
                );
                let mut report = placement_json(&placement, welds_cad);
                report["method"] = json!("auto");
                report["result"] = json!("placed");
                report["candidates"] = json!(candidates);
                Ok(Start::At(placement.robot_from_cad, report))
            }
            Ok(Placed::Ambiguous { best, competing }) => {
                say!(
                    "placement: ambiguous, {} placements fit the scan about as well and put the weld points in different places:",
                    competing.len() + 1
                );
                print_placement("  placement 1 (best)", &best, welds_cad);
                for (k, p) in competing.iter().enumerate() {
                    print_placement(&format!("  placement {}", k + 2), p, welds_cad);
                }
                let apart_mm = competing
                    .iter()
                    .flat_map(|p| {
                        welds_cad.iter().map(|w| {
                            (p.robot_from_cad.transform_point3(*w)
                                - best.robot_from_cad.transform_point3(*w))
                            .length()
                        })
                    })
                    .fold(0.0, f64::max);
                let sentence = format!(
                    "the automatic placement is ambiguous: {} placements fit the scan about as well (fitness {:.3} to {:.3}) and put the weld points up to {apart_mm:.1} mm apart: choose one with --initial-pose pose.json (the poses printed above), or place the part by three points with --pairs pairs.json — {}",
                    competing.len() + 1,
                    competing.iter().map(|p| p.fitness).fold(best.fitness, f64::min),
                    competing.iter().map(|p| p.fitness).fold(best.fitness, f64::max),
                    scan.name
                );
                let competing_json: Vec<Value> = competing
                    .iter()
                    .map(|p| placement_json(p, welds_cad))
                    .collect();
                Ok(Start::Refused(Refusal {
                    sentence,
                    check: placement_check(json!({
                        "reason": "ambiguous",
                        "placements": competing.len() + 1,
                        "apart_mm": apart_mm,
                    })),
                    report: json!({
                        "method": "auto",
                        "result": "ambiguous",
                        "best": placement_json(&best, welds_cad),
                        "competing": competing_json,
                    }),
                }))
            }
            Err(
                e @ Error::Placement {
                    fault:
                        fault @ (PlacementFailure::TooLittle { .. } | PlacementFailure::NoFit { .. }),
                    ..
                },
            ) => Ok(refused(&e, &fault, "auto")),
            Err(e) => Err(e.into()),
        },
        Placing::Pairs(pairs, file) => {
            let wrong_pairs = |fault| -> Failure {
                Error::Placement {
                    fault,
                    file: file.clone(),
                }
                .into()
            };
            // Every two pairs as far apart on the CAD as on the scan (place_by_points's rule
            // for its three: within 3 mm and 5 %).
            for first in 0..pairs.len() {
                for second in first + 1..pairs.len() {
                    let cad_mm = (DVec3::from_array(pairs[first].cad)
                        - DVec3::from_array(pairs[second].cad))
                    .length();
                    let scan_mm = (DVec3::from_array(pairs[first].scan)
                        - DVec3::from_array(pairs[second].scan))
                    .length();
                    if (cad_mm - scan_mm).abs() > 3.0_f64.max(0.05 * cad_mm) {
                        return Err(wrong_pairs(PlacementFailure::Mismatched {
                            first,
                            second,
                            cad_mm,
                            scan_mm,
                        }));
                    }
                }
            }
            let triple = job::widest_triple(pairs).ok_or_else(|| {
                input(format!(
                    "a placement by points needs three or more point pairs — {file}"
                ))
            })?;
            let cad_points = triple.map(|k| DVec3::from_array(pairs[k].cad));
            let scan_points = triple.map(|k| DVec3::from_array(pairs[k].scan));
            match place_by_points(pipeline, cad, scan, view, cad_points, scan_points, &config) {
                Ok(placement) => {
                    print_placement(
                        &format!("placement: by {} point pairs", pairs.len()),
                        &placement,
                        welds_cad,
                    );
                    let mut report = placement_json(&placement, welds_cad);
                    report["method"] = json!("pairs");
                    report["result"] = json!("placed");
                    report["pairs"] = json!(pairs.len());
                    report["pairs_file"] = json!(file);
                    Ok(Start::At(placement.robot_from_cad, report))
                }
                Err(Error::Placement {
                    fault:
                        PlacementFailure::Mismatched {
                            first,
                            second,
                            cad_mm,
                            scan_mm,
                        },
                    ..
                }) => Err(wrong_pairs(PlacementFailure::Mismatched {
                    first: triple[first],
                    second: triple[second],
                    cad_mm,
                    scan_mm,
                })),
                Err(Error::Placement {
                    fault: fault @ PlacementFailure::Collinear { .. },
                    ..
                }) => Err(wrong_pairs(fault)),
                Err(
                    e @ Error::Placement {
                        fault: fault @ PlacementFailure::NoFit { .. },
                        ..
                    },
                ) => Ok(refused(&e, &fault, "pairs")),
                Err(e) => Err(e.into()),
            }
        }
    }
}

/// The NO-GO of a part that could not be placed: the report (when asked for) with the
/// placement's check and record, the failed check on standard error, nothing else written.
fn refuse_placement(
    args: &PlanArgs,
    refusal: &Refusal,
    timings: Value,
    started: Instant,
) -> Result<i32, Failure> {
    if let Some(path) = &args.report {
        let report = json!({
            "verdict": "no-go",
            "failed": [refusal.sentence],
            "checks": [refusal.check],
            "outcome": Value::Null,
            "placement": refusal.report,
            "timings": timings,
            "total_s": started.elapsed().as_secs_f64(),
        });
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        write_file(path, text.as_bytes())?;
    }
    eprintln!("NO-GO: nothing written.");
    eprintln!("  - {}", refusal.sentence);
    Ok(EXIT_NO_GO)
}

fn run_plan(args: &PlanArgs) -> Result<i32, Failure> {
    let started = Instant::now();
    match (&args.program, &args.program_out) {
        (Some(_), None) => {
            return Err(input(
                "--program needs --program-out PATH: where the robot program goes".into(),
            ))
        }
        (None, Some(_)) => {
            return Err(input(
                "--program-out needs --program krl|fanuc|ur|jbi|rapid: the language to write"
                    .into(),
            ))
        }
        _ => {}
    }
    let inputs = gather(args)?;
    let config = &inputs.config;
    let pipeline = Pipeline::new(config);
    let mut timer = StageTimer::new(|| started.elapsed().as_secs_f64());
    let mut verbose = Verbose(args.verbose);

    let scan = timer.time(Stage::LoadScan, || load_scan(args, config.units.scan))?;
    warn(&scan.warnings);
    let sources_scan = (
        export::base_name(&scan.name).to_string(),
        scan.sha256.clone(),
    );
    let (outcome, cad_source, extra, placement_report) = match &args.cad {
        None => {
            // Online mode: taps are rays in robot coordinates onto the scan; a followed seam
            // runs along the scanned inner corner between its two taps.
            let mut hooks = Both(&mut timer, &mut verbose);
            let outcome = if inputs.seams.is_empty() {
                pipeline.run_online(&scan, &inputs.clicks, &inputs.clicks_file, &mut hooks)?
            } else {
                pipeline.run_online_seams(&scan, &inputs.seams, &inputs.clicks_file, &mut hooks)?
            };
            (outcome, None, json!({}), Value::Null)
        }
        Some(cad_path) => {
            // The file's bytes are freed once parsed, before the ray index is built.
            let cad = timer.time(Stage::LoadCad, || -> Result<Cad, Failure> {
                let mut cad = read_cad(cad_path, config.units.cad)?;
                cad.name = export::base_name(&display(cad_path)).to_string();
                Ok(cad)
            })?;
            warn(&cad.warnings);
            let (view, view_file) = inputs.view.clone().ok_or_else(|| {
                input("no view given: pass --view view.json (the camera the CAD is seen from, in robot coordinates)".into())
            })?;
            let control = {
                let mut hooks = Both(&mut timer, &mut verbose);
                if inputs.seams.is_empty() {
                    pipeline.tag(&cad, &inputs.clicks, &inputs.clicks_file, &mut hooks)?
                } else {
                    pipeline.tag_seams(&cad, &inputs.seams, &inputs.clicks_file, &mut hooks)?
                }
            };
            let welds_cad: Vec<DVec3> = control.iter().map(|c| c.p2).collect();
            let placing_started = Instant::now();
            let placed = place_cad(&pipeline, &cad, &scan, &view, &welds_cad, &inputs.placing)?;
            let mut extra = json!({"scan_points": scan.mesh.positions.len()});
            if !matches!(inputs.placing, Placing::Pose(_)) {
                extra["placement_s"] = json!(placing_started.elapsed().as_secs_f64());
            }
            let (initial, placement_report) = match placed {
                Start::At(pose, report) => (pose, report),
                Start::Refused(refusal) => {
                    return refuse_placement(args, &refusal, extra, started);
                }
            };
            let request = Request {
                clicks: &inputs.clicks,
                clicks_file: &inputs.clicks_file,
                view: &view,
                view_file: &view_file,
                initial_robot_from_cad: initial,
            };
            let mut hooks = Both(&mut timer, &mut verbose);
            let outcome = pipeline.run_tagged(&cad, &scan, control, &request, &mut hooks)?;
            (
                outcome,
                Some((cad.name.clone(), cad.sha256.clone())),
                extra,
                placement_report,
            )
        }
    };
    let mut outcome = outcome;
    let config_file = args
        .config
        .as_ref()
        .or(args.job.as_ref())
        .map(|p| display(p))
        .unwrap_or_else(|| "--robot".into());
    pipeline.solve_robot(&mut outcome, !inputs.seams.is_empty(), &config_file)?;
    let sources = Sources {
        cad: cad_source,
        scan: sources_scan,
    };
    let failed = outcome.sentences();
    if let Some(path) = &args.report {
        let mut timings = extra;
        for (stage, seconds) in timer.seconds() {
            timings[format!("{}_s", stage.name())] = json!(seconds);
        }
        if let Some(v) = outcome.global.map(|g| g.visible) {
            timings["visible_samples"] = json!(v);
        }
        let report = json!({
            "verdict": if outcome.go { "go" } else { "no-go" },
            "failed": failed,
            "checks": outcome.checks,
            "outcome": outcome,
            "placement": placement_report,
            "timings": timings,
            "total_s": started.elapsed().as_secs_f64(),
        });
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        write_file(path, text.as_bytes())?;
    }
    print_summary(&outcome);
    if !outcome.go {
        eprintln!("NO-GO: nothing written.");
        for f in &failed {
            eprintln!("  - {f}");
        }
        return Ok(EXIT_NO_GO);
    }
    let seams = export::SeamLabels::of(&inputs.seams, config);
    write_file(
        &args.out,
        export::xml::write_with(&outcome, &sources, seams.as_ref()).as_bytes(),
    )?;
    // `--rapid FILE` is `--program rapid --program-out FILE`: one writer, the robot's
    // confdata (and base frame) when the job has a robot, today's module without one.
    if let Some(rapid) = &args.rapid {
        write_program(
            Language::Rapid,
            rapid,
            &outcome,
            &sources,
            config,
            seams.as_ref(),
        )?;
    }
    if let (Some(language), Some(path)) = (args.program, &args.program_out) {
        write_program(language, path, &outcome, &sources, config, seams.as_ref())?;
    }
    say!("GO: wrote {}", display(&args.out));
    Ok(EXIT_GO)
}

/// Writes the robot program: the main file at `path` (KRL: its `.src`, the `.dat` beside it),
/// the other files (a seam's program) beside it; prints the files and the renamed identifiers.
fn write_program(
    language: Language,
    path: &Path,
    outcome: &Outcome,
    sources: &Sources,
    config: &Config,
    seams: Option<&export::SeamLabels>,
) -> Result<(), Failure> {
    let main_path = match language {
        Language::Krl
            if !path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("src")) =>
        {
            path.with_extension("src")
        }
        _ => path.to_path_buf(),
    };
    let stem = main_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // KRL, Fanuc and INFORM load a program only under its own name: the file's stem names it.
    let named = matches!(language, Language::Krl | Language::Fanuc | Language::Jbi);
    let solutions = program::solutions_of(outcome);
    let mut request = ProgramRequest::new(outcome, sources, config, seams)
        .with_robot(solutions.as_deref(), "the job's config")?;
    if named && !stem.is_empty() {
        request.name = Some(&stem);
    }
    let written = program::write(language, &request)?;
    let folder = main_path.parent().unwrap_or(Path::new(""));
    let mut shown = Vec::new();
    for (k, file) in written.files.iter().enumerate() {
        let target = match (k, language) {
            (0, _) => main_path.clone(),
            (1, Language::Krl) => main_path.with_extension("dat"),
            _ => folder.join(&file.name),
        };
        write_file(&target, file.text.as_bytes())?;
        shown.push(display(&target));
    }
    say!("{} program: wrote {}", language.title(), shown.join(", "));
    for r in &written.renamed {
        say!(
            "  renamed '{}' to '{}' (not a valid {} name)",
            r.original,
            r.written,
            language.title()
        );
        if named && r.original == stem && !r.written.eq_ignore_ascii_case(&stem) {
            say!(
                "  the controller loads the program only from a file of its name: rename {} to {}",
                display(&main_path),
                written.files[0].name
            );
        }
    }
    Ok(())
}

/// `weldpath robots`: the built-in arms.
fn run_robots() -> Result<i32, Failure> {
    say!("{:<20} {:<5} {:>9}  source", "name", "kind", "reach_mm");
    for m in RobotModel::builtins() {
        let kind = match m.kinematics {
            Kinematics::Opw(_) => "opw",
            Kinematics::Ur(_) => "ur",
        };
        say!(
            "{:<20} {:<5} {:>9.1}  {}",
            m.name,
            kind,
            m.reach_mm(),
            m.source
        );
    }
    Ok(EXIT_GO)
}

fn print_summary(o: &Outcome) {
    if let (Some(reg), Some(g)) = (&o.registration, &o.global) {
        say!(
            "registration: {} in {} iterations ({}), global RMSE {:.4} mm over {:.1} % overlap",
            reg.method.name(),
            reg.iterations,
            if reg.converged {
                "converged"
            } else {
                "not converged"
            },
            g.rmse_mm,
            g.overlap * 100.0
        );
    }
    if let Some(l) = o.local_rmse_mm {
        say!("local RMSE {l:.4} mm over {} points", o.points.len());
    }
    if let Some(r) = &o.robot {
        for s in &r.seams {
            let wrist = o
                .points
                .iter()
                .zip(&r.points)
                .filter(|(p, _)| p.seam == s.seam)
                .filter_map(|(_, q)| q.wrist_deg)
                .fold(f64::INFINITY, f64::min);
            match (s.configuration, s.travel_deg) {
                (Some(c), Some(t)) => say!(
                    "robot {}: seam {} solved as '{c}', joint travel {t:.1}°, joint 5 at least {wrist:.1}° from the wrist singularity",
                    r.robot,
                    s.seam + 1
                ),
                _ => say!(
                    "robot {}: seam {} not solved (see the failed checks)",
                    r.robot,
                    s.seam + 1
                ),
            }
        }
    }
    for (i, p) in o.points.iter().enumerate() {
        let w = p.weld.position;
        match p.deviation_mm {
            Some(d) => say!(
                "  point {}: weld ({:.3}, {:.3}, {:.3}) mm, moved {d:.3} mm from the CAD",
                i + 1,
                w.x,
                w.y,
                w.z
            ),
            None => say!(
                "  point {}: weld ({:.3}, {:.3}, {:.3}) mm",
                i + 1,
                w.x,
                w.y,
                w.z
            ),
        }
    }
}

/// Whether a --scan file is a stripe image.
fn is_stripe_image(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

fn read_calibration(path: &Path) -> Result<Calibration, Failure> {
    Ok(Calibration::from_json(&read_text(path)?, &display(path))?)
}

fn read_pose(path: &Path) -> Result<DAffine3, Failure> {
    let m = job::parse_pose(&read_text(path)?, &display(path))?;
    Ok(DAffine3::from_mat4(m))
}

/// The --scan files as one scan: geometry files read as they are, stripe images reconstructed
/// with --calibration at their --scan-pose (one per image in order, or one for all).
fn load_scan(args: &PlanArgs, units: Units) -> Result<Scan, Failure> {
    let images = args.scan.iter().filter(|p| is_stripe_image(p)).count();
    let calibration = match (&args.calibration, images) {
        (_, 0) => None,
        (Some(path), _) => Some(read_calibration(path)?),
        (None, _) => {
            return Err(input(
                "a --scan is a stripe image: pass the scanner's --calibration cal.json and its --scan-pose pose.json".into(),
            ))
        }
    };
    let poses = match (args.scan_pose.len(), images) {
        (0, 0) => Vec::new(),
        (1, n) if n > 0 => vec![read_pose(&args.scan_pose[0])?; n],
        (k, n) if k == n => args
            .scan_pose
            .iter()
            .map(|p| read_pose(p))
            .collect::<Result<_, _>>()?,
        (k, n) => {
            return Err(input(format!(
                "{k} --scan-pose given for {n} stripe images: give one per image, in the same order, or one for all"
            )))
        }
    };
    let mut scan = ScanBuilder::new();
    let mut next_pose = poses.iter();
    for path in &args.scan {
        // Neither the file's bytes nor a second copy of the points are held past each patch.
        let bytes = read_bytes(path)?;
        let shown = display(path);
        match (&calibration, is_stripe_image(path)) {
            (Some(c), true) => {
                let pose = next_pose.next().copied().unwrap_or(DAffine3::IDENTITY);
                scan.add_stripe_image(&bytes, &shown, c, &pose, None)?;
            }
            _ => scan.add_file_with(bytes, &shown, units, None, Some(&beside(path)))?,
        }
    }
    Ok(scan.finish())
}

fn run_simulate(args: &SimulateArgs) -> Result<i32, Failure> {
    let calibration = read_calibration(&args.calibration)?;
    let pose = read_pose(&args.pose)?;
    let cad = read_cad(&args.cad, args.cad_units.unwrap_or_default())?;
    warn(&cad.warnings);
    let mut part = cad.mesh;
    if let Some(p) = &args.placement {
        part = part.transformed(&read_pose(p)?);
    }
    let model = if args.ideal {
        ImageModel {
            bit_depth: BitDepth::Sixteen,
            ..ImageModel::ideal()
        }
    } else {
        let usable = |x: f64| x.is_finite() && x >= 0.0;
        if !(usable(args.noise) && usable(args.blur)) {
            return Err(input(
                "--noise and --blur must be numbers of 0 or more".into(),
            ));
        }
        ImageModel {
            noise_sigma: args.noise / 255.0,
            blur_sigma_px: args.blur,
            bit_depth: if args.bits == 16 {
                BitDepth::Sixteen
            } else {
                BitDepth::Eight
            },
            ..ImageModel::realistic()
        }
    };
    let sim = scanner::simulate(&part, &calibration, &pose, &model, args.seed);
    write_file(&args.image, &weldpath::io::image::write_png(&sim.image))?;
    let visible = sim.visible_samples().count();
    say!(
        "simulated {} x {} stripe image: {visible} visible stripe samples; wrote {}",
        calibration.width_px,
        calibration.height_px,
        display(&args.image)
    );
    if let Some(path) = &args.truth {
        let truth = sim.truth_mesh(&calibration);
        write_file(path, &weldpath::io::ply::write_binary(&truth))?;
        say!(
            "wrote the truth ({} points, robot frame) to {}",
            truth.positions.len(),
            display(path)
        );
    }
    Ok(EXIT_GO)
}

fn run_reconstruct(args: &ReconstructArgs) -> Result<i32, Failure> {
    let calibration = read_calibration(&args.calibration)?;
    let pose = read_pose(&args.pose)?;
    let bytes = read_bytes(&args.image)?;
    let shown = display(&args.image);
    let t = Instant::now();
    let image = weldpath::io::image::read(&bytes, &shown)?;
    let reconstruction = scanner::reconstruct(&image, &calibration, &pose, &shown)?;
    let elapsed_ms = t.elapsed().as_secs_f64() * 1e3;
    let stats = reconstruction.stats;
    let patch = scanner::patch(reconstruction, &shown)?;
    write_file(&args.out, &weldpath::io::ply::write_binary(&patch))?;
    say!(
        "{} stripe centres in {} segments ({} recognised as the reference), {} indexed: {} points, {} triangles in {elapsed_ms:.1} ms",
        stats.centres,
        stats.segments,
        stats.reference_segments,
        stats.indexed_segments,
        stats.indexed_centres,
        stats.triangles
    );
    if stats.groups_without_reference + stats.groups_with_disagreeing_references > 0 {
        say!(
            "left unindexed: {} groups of stripes not tied to the reference (beyond an occlusion), {} whose reference candidates disagree",
            stats.groups_without_reference, stats.groups_with_disagreeing_references
        );
        if let Some(region) = stats.largest_unindexed {
            say!("the largest: {region}");
        }
    }
    say!("wrote {}", display(&args.out));
    Ok(EXIT_GO)
}

/// Writes `points` as the scan file `out`: E57 (metres; doubles, or scaled integers of
/// `resolution_mm`) or binary PLY (mm), by its extension. Returns what was written, in words.
fn write_scan(
    points: &weldpath::mesh::Mesh,
    out: &Path,
    resolution_mm: Option<f64>,
) -> Result<String, Failure> {
    let name = display(out);
    let extension = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let (bytes, what) = match (extension.as_str(), resolution_mm) {
        ("e57", None) => (
            weldpath::io::e57::write(
                &points.positions,
                weldpath::io::e57::Coordinates::Double,
                &name,
            )?,
            "E57, metres as 64-bit floats".to_string(),
        ),
        ("e57", Some(resolution_mm)) => (
            weldpath::io::e57::write(
                &points.positions,
                weldpath::io::e57::Coordinates::ScaledInteger { resolution_mm },
                &name,
            )?,
            format!("E57, metres as scaled integers of {resolution_mm} mm"),
        ),
        ("ply", None) => (
            weldpath::io::ply::write_binary(&weldpath::mesh::Mesh::from_points(
                points.positions.clone(),
            )),
            "binary PLY, mm".to_string(),
        ),
        ("ply", Some(_)) => {
            return Err(input(format!(
                "--resolution-mm is for E57 files: PLY stores 32-bit floats — {name}"
            )))
        }
        _ => {
            return Err(input(format!(
                "the scan to write must be .e57 or .ply — {name}"
            )))
        }
    };
    write_file(out, &bytes)?;
    Ok(what)
}

fn run_convert(
    scans: &[PathBuf],
    out: &Path,
    units: Units,
    resolution_mm: Option<f64>,
) -> Result<i32, Failure> {
    let mut scan = ScanBuilder::new();
    for path in scans {
        let bytes = read_bytes(path)?;
        scan.add_file_with(bytes, &display(path), units, None, Some(&beside(path)))?;
    }
    let scan = scan.finish();
    warn(&scan.warnings);
    let what = write_scan(&scan.mesh, out, resolution_mm)?;
    say!(
        "{} points ({what}): wrote {}",
        scan.mesh.positions.len(),
        display(out)
    );
    Ok(EXIT_GO)
}

fn run_range(args: &RangeArgs) -> Result<i32, Failure> {
    let view = View::from_json(&read_text(&args.view)?, &display(&args.view))?;
    let cad = read_cad(&args.cad, args.cad_units.unwrap_or_default())?;
    warn(&cad.warnings);
    let mut part = cad.mesh;
    if let Some(p) = &args.placement {
        part = part.transformed(&read_pose(p)?);
    }
    let usable = |x: f64| x.is_finite() && x >= 0.0;
    if !(usable(args.noise_mm) && usable(args.outliers) && args.outliers <= 1.0) {
        return Err(input(
            "--noise-mm must be a number of 0 or more and --outliers a fraction from 0 to 1".into(),
        ));
    }
    let scanner = weldpath::sample::Scanner {
        eye: glam::DVec3::from_array(view.eye),
        target: glam::DVec3::from_array(view.target),
        up: glam::DVec3::from_array(view.up),
        fov_y_deg: view.fov_y_deg,
        width: view.width,
        height: view.height,
    };
    let noise = weldpath::sample::ScanNoise {
        sigma_mm: args.noise_mm,
        outlier_fraction: args.outliers,
    };
    let points = weldpath::sample::simulate_scan(&part, &scanner, &noise, args.seed, false);
    if points.positions.is_empty() {
        return Err(input(format!(
            "the scanner of {} sees nothing of the part: aim the view at the part (placed by --placement) — {}",
            display(&args.view),
            display(&args.cad)
        )));
    }
    let what = write_scan(&points, &args.out, args.resolution_mm)?;
    say!(
        "range scan of {} x {} rays: {} points ({what}): wrote {}",
        view.width,
        view.height,
        points.positions.len(),
        display(&args.out)
    );
    Ok(EXIT_GO)
}

fn run_scan_sample(out: &Path, seed: u64) -> Result<i32, Failure> {
    std::fs::create_dir_all(out)
        .map_err(|e| input(format!("cannot create the folder: {e} — {}", display(out))))?;
    let job = weldpath::sample::sample_job(seed);
    let files = weldpath::sample::stripe_files(&job);
    for (name, bytes) in files {
        write_file(&out.join(&name), &bytes)?;
    }
    say!(
        "wrote the sample scanner and a stripe image of the sample part (misplaced as in `weldpath sample --seed {seed}`) to {}",
        display(out)
    );
    Ok(EXIT_GO)
}

fn run_sample(out: &Path, seed: u64) -> Result<i32, Failure> {
    std::fs::create_dir_all(out)
        .map_err(|e| input(format!("cannot create the folder: {e} — {}", display(out))))?;
    let job = weldpath::sample::sample_job(seed);
    for (name, bytes) in weldpath::sample::files(&job) {
        write_file(&out.join(&name), &bytes)?;
    }
    say!("wrote the sample job to {}", display(out));
    Ok(EXIT_GO)
}
