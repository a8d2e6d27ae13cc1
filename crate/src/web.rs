//! The browser boundary: one [`Session`] handle that the web worker drives, one method per
//! pipeline step.
//!
//! The page keeps three.js, picking and the depth readback; everything geometric happens here.
//! Files come in as bytes (they never leave the device), rays, depth buffers and matrices as
//! typed arrays, and results go out as plain objects and typed arrays. Errors are JS `Error`s
//! whose message is the core's (what is wrong, what to do, the file name last).
//!
//! Conventions of every method:
//! - matrices are 16 numbers, column-major (three.js `Matrix4.elements` order): `clipFromRobot`
//!   is the camera's `projectionMatrix * matrixWorldInverse`, `robotFromCad` the CAD's placement;
//! - depth buffers are `width * height` window depths in [0, 1], row 0 at the bottom (WebGL
//!   `readPixels` order);
//! - clicks are `{origin: [x, y, z], direction: [x, y, z]}`: in CAD coordinates when a CAD model
//!   is loaded, in robot (scan) coordinates in online mode;
//! - lengths are mm.
//!
//! Entry points: [`Session::load_cad`], [`Session::add_scan`], [`Session::add_stripe_scan`]
//! (a stripe image of the structured-light scanner), [`Session::set_config`],
//! [`Session::tag`], [`Session::tag_seams`], [`Session::follow_edge`] (a job's seams, issue 14),
//! [`Session::compute_visibility`], [`Session::visibility_agreement`],
//! [`Session::register`], [`Session::plan_online`], [`Session::export_xml`],
//! [`Session::export_rapid`], [`Session::make_job`].

use std::cell::RefCell;
use std::rc::Rc;

use glam::{DAffine3, DMat4, DVec3};
use js_sys::{Float32Array, Int32Array, Object, Promise, Reflect, Uint32Array, Uint8Array};
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::{future_to_promise, JsFuture};

use crate::checks::Check;
use crate::error::{Error, Sequence, Warning};
use crate::export::{self, SeamLabels, Sources};
use crate::io::Units;
use crate::job::{Click, Config, Job, SeamSpec, Thresholds, View};
use crate::placement::{Placed, Placement, PlacementConfig, Placer};
use crate::plan::{
    self, Cad, GpuDepth, Mode, NoHooks, Outcome, Pipeline, Scan, ScanBuilder, Stage, StageTimer,
    Visible,
};
use crate::registration::Registration;
use crate::scanner::Calibration;
use crate::tagging::ControlPoint;
use crate::visibility::DepthBuffer;

/// How the tapped points are named in error messages.
const TAPS: &str = "the tapped points";

/// How the job's seams are named in error messages.
const SEAMS: &str = "the seams";

/// How the robot settings are named in error messages.
const ROBOT: &str = "the robot settings";

thread_local! {
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Sends panics to the console and keeps the message for [`last_panic`]: a panic aborts the
/// wasm call with a bare `RuntimeError: unreachable`, so the worker asks for the message.
fn install_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            let message = format!(
                "internal error in weldpath (a bug; please report it with the input files): {info}"
            );
            web_sys::console::error_1(&JsValue::from_str(&message));
            LAST_PANIC.with(|p| *p.borrow_mut() = Some(message));
        }));
    });
}

/// The message of the last panic, if any (the worker calls this after a `RuntimeError`).
#[wasm_bindgen(js_name = lastPanic)]
pub fn last_panic() -> Option<String> {
    LAST_PANIC.with(|p| p.borrow().clone())
}

/// The crate's version.
#[wasm_bindgen]
pub fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

/// Panics, on purpose. It exists for the browser's crash-recovery test (tests/recovery.test.mjs):
/// a real panic traps the wasm call exactly as a bug would, and the page must restart the
/// worker and reopen the job. Nothing else calls it.
#[wasm_bindgen(js_name = panicForTest)]
pub fn panic_for_test() {
    install_panic_hook();
    panic!("weldpath: panic for the crash-recovery test");
}

/// The files handed over with a `.gltf` (`{name: Uint8Array}`), by name.
fn beside_files(beside: Option<Object>) -> Result<Vec<(String, Vec<u8>)>, JsValue> {
    let Some(beside) = beside else {
        return Ok(Vec::new());
    };
    let mut files = Vec::new();
    for entry in Object::entries(&beside).iter() {
        let pair = js_sys::Array::from(&entry);
        let name = pair.get(0).as_string().unwrap_or_default();
        let bytes = pair
            .get(1)
            .dyn_into::<Uint8Array>()
            .map_err(|_| js_error(format!("the file beside the .gltf is not bytes — {name}")))?;
        files.push((name, bytes.to_vec()));
    }
    Ok(files)
}

/// The file a `.gltf` names by `path` (inside its folder, checked by the core) among the files
/// handed over with it: by the whole path, else by its file name (dropped files have no folder).
fn find_beside(files: &[(String, Vec<u8>)], path: &str) -> Option<Vec<u8>> {
    let base = path.rsplit('/').next().unwrap_or(path);
    files
        .iter()
        .find(|(name, _)| name == path)
        .or_else(|| files.iter().find(|(name, _)| name == base))
        .map(|(_, bytes)| bytes.clone())
}

/// What `loadCad` returns for a loaded model (see [`Session::load_cad`]).
fn cad_info(cad: &Cad) -> Result<Object, JsValue> {
    let out = Object::new();
    set(&out, "name", &JsValue::from_str(&cad.name))?;
    set(&out, "sha256", &JsValue::from_str(&cad.sha256))?;
    set(&out, "vertices", &JsValue::from(cad.mesh.positions.len()))?;
    set(&out, "triangles", &JsValue::from(cad.mesh.triangles.len()))?;
    set(&out, "aabbMin", &to_js(&cad.aabb.min.to_array())?)?;
    set(&out, "aabbMax", &to_js(&cad.aabb.max.to_array())?)?;
    set(&out, "positions", &flat(&cad.mesh.positions))?;
    set(&out, "indices", &flat_triangles(&cad.mesh.triangles))?;
    set(&out, "warnings", &warnings_js(&cad.warnings))?;
    Ok(out)
}

/// Warnings as the operator reads them (strings).
fn warnings_js(warnings: &[Warning]) -> JsValue {
    warnings
        .iter()
        .map(|w| JsValue::from_str(&w.to_string()))
        .collect::<js_sys::Array>()
        .into()
}

/// A JS `Error` with the message of `e`.
fn js_error(e: impl std::fmt::Display) -> JsValue {
    js_sys::Error::new(&e.to_string()).into()
}

fn to_js<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(js_error)
}

fn set(target: &Object, key: &str, value: &JsValue) -> Result<(), JsValue> {
    Reflect::set(target, &JsValue::from_str(key), value).map(|_| ())
}

fn units(text: &str) -> Result<Units, JsValue> {
    Units::parse(text).ok_or_else(|| js_error(format!("'{text}' is not a unit: use mm, m or in")))
}

/// A 4x4 matrix from 16 column-major numbers.
fn mat4(m: &[f64], what: &str) -> Result<DMat4, JsValue> {
    if m.len() != 16 || !m.iter().all(|v| v.is_finite()) {
        return Err(js_error(format!(
            "{what} needs 16 finite numbers (a 4x4 matrix, column-major), found {}",
            m.len()
        )));
    }
    Ok(DMat4::from_cols_slice(m))
}

/// A rigid placement from 16 column-major numbers, checked like a job's pose.
fn pose(m: &[f64], what: &str) -> Result<DAffine3, JsValue> {
    let m = mat4(m, what)?;
    let checked = crate::job::pose_from_row_major(&crate::job::row_major(&m), what)?;
    Ok(DAffine3::from_mat4(checked))
}

fn cols(m: &DAffine3) -> Vec<f64> {
    DMat4::from(*m).to_cols_array().to_vec()
}

fn flat(points: &[glam::Vec3]) -> Float32Array {
    let v: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    Float32Array::from(v.as_slice())
}

fn flat_triangles(triangles: &[[u32; 3]]) -> Uint32Array {
    let v: Vec<u32> = triangles.iter().flatten().copied().collect();
    Uint32Array::from(v.as_slice())
}

impl From<Error> for JsValue {
    fn from(e: Error) -> JsValue {
        js_error(e)
    }
}

/// A finished plan, kept for re-evaluation and export.
struct Planned {
    outcome: Outcome,
    /// The outcome before the robot was solved (step 6), solved again when the robot changes.
    plain: Outcome,
    /// Offline mode: what [`plan::evaluate`] needs again when the thresholds change.
    offline: Option<(Registration, Vec<ControlPoint>, Rc<Visible>)>,
    /// The inputs' generation the plan was made with.
    generation: u64,
    /// What it was made from, as a saved result records it ([`Session::result`]).
    inputs: ResultInputs,
}

impl Planned {
    /// The job's seams as the exports name them (`None` for a job of clicks: version 1).
    fn labels(&self) -> Option<SeamLabels> {
        SeamLabels::of(&self.inputs.seams, &self.inputs.config)
    }

    /// The XML and the RAPID module of this plan (version 2 and a procedure per seam for a
    /// job of seams). The RAPID module is the CLI's `--rapid` / `--program rapid`: one writer,
    /// with the robot's confdata and base frame when the job has a robot.
    fn files(&self, sources: &Sources, config: &Config) -> Result<(String, String), JsValue> {
        use crate::export::program::{self, Language, ProgramRequest};
        let labels = self.labels();
        let solutions = program::solutions_of(&self.outcome);
        let request = ProgramRequest::new(&self.outcome, sources, config, labels.as_ref())
            .with_robot(solutions.as_deref(), ROBOT)?;
        let rapid = program::write(Language::Rapid, &request)?
            .files
            .into_iter()
            .next()
            .map(|f| f.text)
            .unwrap_or_default();
        Ok((
            export::xml::write_with(&self.outcome, sources, labels.as_ref()),
            rapid,
        ))
    }
}

/// What the page registers: a job of clicks (one tapped seam) or of seams.
#[derive(Debug, Clone, PartialEq)]
enum Points {
    /// Clicks in path order.
    Clicks(Vec<Click>),
    /// Seams in welding order.
    Seams(Vec<SeamSpec>),
}

/// What a plan was made from: the files by their digests, the settings, the points, the
/// placement and the view. A result saved on the device ([`Session::result`]) records it, and
/// [`Session::restore_result`] takes the result back only when the loaded inputs are these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ResultInputs {
    /// "offline" or "online".
    mode: String,
    /// The CAD file's SHA-256 (offline mode).
    cad: Option<String>,
    /// The scan's digest ([`crate::digest::combined_sha256`] of its patches').
    scan: String,
    /// Per stripe-image patch, the SHA-256 of its scanner calibration and pose texts (the
    /// same image under another calibration or pose is another scan).
    stripes: Vec<String>,
    /// The settings in full (units, thresholds, ICP, RAPID names, ...).
    config: Config,
    /// The clicks as the page gave them.
    clicks: Vec<Click>,
    /// The seams as the page gave them (a job of seams; empty for a job of clicks).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    seams: Vec<SeamSpec>,
    /// The placement registration started from, column-major as the page gave it (offline).
    robot_from_cad: Option<Vec<f64>>,
    /// The view visibility was computed from (offline).
    view: Option<View>,
}

impl ResultInputs {
    /// The first input that differs from `other`, named for the user.
    fn first_difference(&self, other: &ResultInputs) -> Option<&'static str> {
        if self.mode != other.mode {
            Some("the mode (with or without a CAD model)")
        } else if self.cad != other.cad {
            Some("the CAD model")
        } else if self.scan != other.scan || self.stripes != other.stripes {
            Some("the scan")
        } else if self.config != other.config {
            Some("the settings")
        } else if self.clicks != other.clicks || self.seams != other.seams {
            Some("the points")
        } else if self.robot_from_cad != other.robot_from_cad {
            Some("the placement")
        } else if self.view != other.view {
            Some("the view")
        } else {
            None
        }
    }
}

/// A result saved on the device and taken back by [`Session::restore_result`]: the exported
/// files as they were written, valid while the files and the settings stay the ones it was
/// checked against.
struct Restored {
    /// The XML and RAPID module (GO), or why there is nothing to export (NO-GO).
    export: std::result::Result<(String, String), String>,
    /// The inputs' generation and the settings it was restored under.
    generation: u64,
    config: Config,
}

/// The record of a saved result: `inputs`, `verdict` (JSON texts), `xml` and `rapid` (texts,
/// or `None` on NO-GO), and `digest`, the SHA-256 of them all (see [`record_digest`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ResultRecord {
    weldpath_result: u32,
    /// The SHA-256 of `inputs`: the key the result is filed under.
    key: String,
    inputs: String,
    verdict: String,
    xml: Option<String>,
    rapid: Option<String>,
    digest: String,
}

/// The SHA-256 binding a saved result's parts together: of `inputs`, `verdict`, `xml` and
/// `rapid`, each as its length in bytes, a colon and the text (an absent file as "-").
fn record_digest(inputs: &str, verdict: &str, xml: Option<&str>, rapid: Option<&str>) -> String {
    let mut text = String::new();
    for part in [Some(inputs), Some(verdict), xml, rapid] {
        match part {
            Some(t) => text.push_str(&format!("{}:{t}\n", t.len())),
            None => text.push_str("-\n"),
        }
    }
    crate::digest::sha256_hex(text.as_bytes())
}

/// The page's clock, in seconds (`performance.now()` in a window or a worker).
fn now_s() -> f64 {
    let performance = Reflect::get(&js_sys::global(), &JsValue::from_str("performance")).ok();
    let now = performance
        .as_ref()
        .and_then(|p| Reflect::get(p, &JsValue::from_str("now")).ok())
        .and_then(|f| f.dyn_into::<js_sys::Function>().ok());
    match (performance, now) {
        (Some(p), Some(f)) => f.call0(&p).ok().and_then(|v| v.as_f64()).unwrap_or(0.0) / 1e3,
        _ => js_sys::Date::now() / 1e3,
    }
}

type Timer = StageTimer<fn() -> f64>;

struct State {
    config: Config,
    cad: Option<Rc<Cad>>,
    patches: ScanBuilder,
    /// The scan made from `patches`, once something needs it.
    scan: Option<Rc<Scan>>,
    visible: Option<Rc<Visible>>,
    /// The view `visible` was computed from.
    visible_view: Option<View>,
    /// Per stripe-image patch, the SHA-256 of its calibration and pose texts.
    stripes: Vec<String>,
    planned: Option<Planned>,
    /// A saved result taken back ([`Session::restore_result`]).
    restored: Option<Restored>,
    /// Bumped whenever an input file changes: a plan made before is stale.
    generation: u64,
    /// The stages' times since the files were loaded (the same hook the CLI's report uses).
    timer: Timer,
}

impl Default for State {
    fn default() -> Self {
        State {
            config: Config::default(),
            cad: None,
            patches: ScanBuilder::new(),
            scan: None,
            visible: None,
            visible_view: None,
            stripes: Vec::new(),
            planned: None,
            restored: None,
            generation: 0,
            timer: StageTimer::new(now_s),
        }
    }
}

impl State {
    fn cad(&self) -> Result<Rc<Cad>, JsValue> {
        self.cad
            .clone()
            .ok_or_else(|| Error::Sequence(Sequence::NoCad).into())
    }

    /// The scan, prepared from its patches on first use after a patch was added.
    fn scan(&mut self) -> Result<Rc<Scan>, JsValue> {
        if self.patches.is_empty() {
            return Err(Error::Sequence(Sequence::NoScan).into());
        }
        if self.scan.is_none() {
            let patches = &self.patches;
            let scan = self.timer.time(Stage::LoadScan, || patches.build());
            self.scan = Some(Rc::new(scan));
        }
        self.scan
            .clone()
            .ok_or_else(|| Error::Sequence(Sequence::NoScan).into())
    }

    /// The scan's name and digest (no preparation needed).
    fn scan_source(&self) -> Result<(String, String), JsValue> {
        if self.patches.is_empty() {
            return Err(Error::Sequence(Sequence::NoScan).into());
        }
        Ok((
            export::base_name(&self.patches.name()).to_string(),
            self.patches.sha256(),
        ))
    }

    fn invalidate(&mut self) {
        self.generation += 1;
        self.visible = None;
        self.visible_view = None;
        self.planned = None;
        self.restored = None;
    }

    /// The restored result, while the files and settings are the ones it was restored under.
    fn restored(&self) -> Option<&Restored> {
        self.restored
            .as_ref()
            .filter(|r| r.generation == self.generation && r.config == self.config)
    }

    /// The inputs of a plan made now from `points` (offline: from `robot_from_cad` and the
    /// view of the last visibility).
    fn inputs(
        &self,
        mode: Mode,
        points: &Points,
        robot_from_cad: Option<&[f64]>,
        view: Option<View>,
    ) -> ResultInputs {
        let offline = mode == Mode::Offline;
        ResultInputs {
            mode: if offline { "offline" } else { "online" }.into(),
            cad: self
                .cad
                .as_ref()
                .filter(|_| offline)
                .map(|c| c.sha256.clone()),
            scan: self.patches.sha256(),
            stripes: self.stripes.clone(),
            config: self.config.clone(),
            clicks: match points {
                Points::Clicks(c) => c.clone(),
                Points::Seams(_) => Vec::new(),
            },
            seams: match points {
                Points::Clicks(_) => Vec::new(),
                Points::Seams(s) => s.clone(),
            },
            robot_from_cad: robot_from_cad.filter(|_| offline).map(<[f64]>::to_vec),
            view: view.filter(|_| offline),
        }
    }

    fn planned(&self) -> Result<&Planned, JsValue> {
        match &self.planned {
            Some(p) if p.generation == self.generation => Ok(p),
            _ => Err(Error::Sequence(Sequence::NoVerdict).into()),
        }
    }

    fn sources(&self, outcome: &Outcome) -> Result<Sources, JsValue> {
        let cad = if outcome.mode == Mode::Offline {
            let cad = self.cad()?;
            Some((export::base_name(&cad.name).to_string(), cad.sha256.clone()))
        } else {
            None
        };
        Ok(Sources {
            cad,
            scan: self.scan_source()?,
        })
    }
}

/// One tagged point for display: p1, p2 and the tool axes (eq. 4).
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct TaggedPoint {
    p1: [f64; 3],
    p2: [f64; 3],
    x_axis: [f64; 3],
    y_axis: [f64; 3],
    z_axis: [f64; 3],
}

impl TaggedPoint {
    fn new(p1: DVec3, p2: DVec3, frame: &glam::DMat3) -> TaggedPoint {
        TaggedPoint {
            p1: p1.to_array(),
            p2: p2.to_array(),
            x_axis: frame.x_axis.to_array(),
            y_axis: frame.y_axis.to_array(),
            z_axis: frame.z_axis.to_array(),
        }
    }
}

/// One point of a tagged seam for display (CAD frame): the weld point, its approach point,
/// the torch frame (x travel, y, z the torch axis into the seam) and, for a followed seam, the
/// seam's direction and its two faces' normals (reference face first).
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct SeamPointOut {
    point: [f64; 3],
    approach: [f64; 3],
    x_axis: [f64; 3],
    y_axis: [f64; 3],
    z_axis: [f64; 3],
    tangent: Option<[f64; 3]>,
    faces: Vec<[f64; 3]>,
}

/// A tagged seam for display.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct TaggedSeam {
    name: String,
    /// "followed" or "tapped".
    kind: &'static str,
    /// Length along its points, mm.
    length_mm: f64,
    points: Vec<SeamPointOut>,
}

/// Tagged points and the frame they are in.
#[derive(Serialize)]
struct Tagged {
    /// "cad" (offline) or "robot" (online).
    frame: &'static str,
    points: Vec<TaggedPoint>,
}

/// A path point of the verdict.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct VerdictPoint {
    approach: [f64; 3],
    weld: [f64; 3],
    quaternion: [f64; 4],
    deviation_mm: Option<f64>,
    failure: Option<String>,
    /// The job's seam the point belongs to (0-based, welding order).
    seam: usize,
    /// A followed seam's point: its move onto the real seam found on the scan (robot frame,
    /// mm) and that move's length.
    correction: Option<[f64; 3]>,
    correction_mm: Option<f64>,
    /// The torch frame's z axis (the torch axis, into the seam), robot frame.
    torch_axis: [f64; 3],
}

/// The verdict of one seam: GO when no check fails, neither one of its points' nor one of the
/// whole part's.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct SeamVerdict {
    index: usize,
    name: String,
    go: bool,
    /// The sentences of the failed checks that name a point of this seam.
    failed: Vec<String>,
    points: usize,
    /// Largest correction onto the real seam, mm (followed seams).
    max_correction_mm: Option<f64>,
}

/// The verdict and its figures.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Verdict {
    go: bool,
    /// "GO" or "NO-GO".
    verdict: &'static str,
    /// "offline" or "online".
    mode: &'static str,
    /// One sentence per failed check.
    failed: Vec<String>,
    /// The failed checks as data (`{check, ...figures}`).
    checks: Vec<Check>,
    global_rmse_mm: Option<f64>,
    local_rmse_mm: Option<f64>,
    overlap: Option<f64>,
    covered: Option<usize>,
    visible: Option<usize>,
    thresholds: Thresholds,
    iterations: Option<usize>,
    converged: Option<bool>,
    /// The spread at the weld points of registrations from nearby starts, mm (`None` when that
    /// check was not run: no starts configured, a free motion, or online mode).
    spread_mm: Option<f64>,
    /// Registered robot_from_cad, column-major.
    robot_from_cad: Option<Vec<f64>>,
    points: Vec<VerdictPoint>,
    /// Per seam, for a job of seams (empty for a job of clicks).
    seams: Vec<SeamVerdict>,
    /// Seconds per stage of the chain since the files were loaded (`{tag: s, ...}`).
    timings: std::collections::BTreeMap<&'static str, f64>,
    /// The robot solution (step 6), when the settings name a robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    robot: Option<RobotVerdict>,
}

/// The robot's side of the verdict.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct RobotVerdict {
    /// The arm's name.
    robot: String,
    /// Per path point, its approach, weld and retreat targets: "reached", "out_of_reach",
    /// "joint_limit", "flip", "jump" or "wrist" ([`crate::robot::Reach`]).
    reach: Vec<[crate::robot::Reach; 3]>,
    /// Per seam, the configuration held (in words), or `None` when none holds the seam.
    configurations: Vec<Option<String>>,
}

/// The robot's side of the verdict of `outcome`, planned under `config`.
fn robot_verdict(outcome: &Outcome, config: &Config, seams: bool) -> Option<RobotVerdict> {
    let plan = outcome.robot.as_ref()?;
    let cell = config.robot.as_ref()?.cell(ROBOT).ok()?;
    Some(RobotVerdict {
        robot: plan.robot.clone(),
        reach: crate::robot::reach(&outcome.points, seams, &cell, plan, &outcome.checks),
        configurations: plan
            .seams
            .iter()
            .map(|s| s.configuration.map(|c| c.to_string()))
            .collect(),
    })
}

/// The outcome with the robot solved under `config` (the CLI's [`Pipeline::solve_robot`]),
/// and the outcome as it was.
fn with_robot(plain: Outcome, config: &Config, seams: bool) -> Result<(Outcome, Outcome), JsValue> {
    let mut outcome = plain.clone();
    Pipeline::new(config).solve_robot(&mut outcome, seams, ROBOT)?;
    Ok((outcome, plain))
}

/// The seam a failed check names through one of its points (`None`: a check of the whole part).
fn check_seam(check: &Check, outcome: &Outcome) -> Option<usize> {
    match check {
        Check::SeamNotSeen { seam, .. }
        | Check::SeamOff { seam, .. }
        | Check::RobotOutOfReach { seam, .. }
        | Check::RobotJointLimit { seam, .. }
        | Check::RobotFlip { seam, .. }
        | Check::RobotJump { seam, .. }
        | Check::RobotWrist { seam, .. } => Some(*seam),
        Check::PointNotMoved { index, .. } => outcome.points.get(*index).map(|p| p.seam),
        _ => None,
    }
}

fn seam_verdicts(outcome: &Outcome, labels: Option<&SeamLabels>) -> Vec<SeamVerdict> {
    let Some(labels) = labels else {
        return Vec::new();
    };
    let whole_part_fails = outcome
        .checks
        .iter()
        .any(|c| check_seam(c, outcome).is_none());
    (0..labels.seams.len())
        .map(|k| {
            let failed: Vec<String> = outcome
                .checks
                .iter()
                .filter(|c| check_seam(c, outcome) == Some(k))
                .map(|c| c.to_string())
                .collect();
            let mine = outcome.points.iter().filter(|p| p.seam == k);
            let max_correction_mm = mine
                .clone()
                .filter_map(|p| p.seam_fit.as_ref().map(|f| f.correction.length()))
                .reduce(f64::max);
            SeamVerdict {
                index: k,
                name: labels.get(k).name,
                go: failed.is_empty() && !whole_part_fails,
                failed,
                points: mine.count(),
                max_correction_mm,
            }
        })
        .collect()
}

fn verdict(
    outcome: &Outcome,
    timer: &Timer,
    labels: Option<&SeamLabels>,
    inputs: &ResultInputs,
) -> Verdict {
    Verdict {
        robot: robot_verdict(outcome, &inputs.config, !inputs.seams.is_empty()),
        go: outcome.go,
        verdict: if outcome.go { "GO" } else { "NO-GO" },
        mode: match outcome.mode {
            Mode::Offline => "offline",
            Mode::Online => "online",
        },
        failed: outcome.sentences(),
        checks: outcome.checks.clone(),
        global_rmse_mm: outcome.global.map(|g| g.rmse_mm),
        local_rmse_mm: outcome.local_rmse_mm,
        overlap: outcome.global.map(|g| g.overlap),
        covered: outcome.global.map(|g| g.covered),
        visible: outcome.global.map(|g| g.visible),
        thresholds: outcome.thresholds,
        iterations: outcome.registration.as_ref().map(|r| r.iterations),
        converged: outcome.registration.as_ref().map(|r| r.converged),
        spread_mm: outcome.spread_mm,
        robot_from_cad: outcome
            .registration
            .as_ref()
            .map(|r| cols(&r.robot_from_cad)),
        points: outcome
            .points
            .iter()
            .map(|p| VerdictPoint {
                approach: p.approach.position.to_array(),
                weld: p.weld.position.to_array(),
                quaternion: p.weld.quaternion,
                deviation_mm: p.deviation_mm,
                failure: p.failure.map(|f| f.to_string()),
                seam: p.seam,
                correction: p.seam_fit.as_ref().map(|f| f.correction.to_array()),
                correction_mm: p.seam_fit.as_ref().map(|f| f.correction.length()),
                torch_axis: glam::DQuat::from_xyzw(
                    p.torch_quaternion[1],
                    p.torch_quaternion[2],
                    p.torch_quaternion[3],
                    p.torch_quaternion[0],
                )
                .mul_vec3(DVec3::Z)
                .to_array(),
            })
            .collect(),
        seams: seam_verdicts(outcome, labels),
        timings: timer
            .seconds()
            .iter()
            .map(|(stage, s)| (stage.name(), *s))
            .collect(),
    }
}

/// One ICP iteration as the page sees it.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Progress {
    iteration: usize,
    max_iterations: usize,
    rmse_mm: f64,
    inliers: usize,
    max_distance_mm: f64,
    motion_mm: f64,
    /// The pose after this iteration, column-major.
    robot_from_cad: Vec<f64>,
}

/// The weldpath session: the loaded files with their indices, the settings, the visible CAD
/// surface and the last verdict. One per worker.
#[wasm_bindgen]
pub struct Session {
    state: Rc<RefCell<State>>,
}

impl Default for Session {
    fn default() -> Self {
        Session::new()
    }
}

impl Session {
    /// The merged scan after a patch was added, for the page (the scan itself is prepared when
    /// a step needs it).
    fn scan_summary(s: &State) -> Result<Object, JsValue> {
        let mesh = s.patches.mesh();
        let out = Object::new();
        set(&out, "name", &JsValue::from_str(&s.patches.name()))?;
        set(&out, "sha256", &JsValue::from_str(&s.patches.sha256()))?;
        set(&out, "points", &JsValue::from(mesh.positions.len()))?;
        set(&out, "patches", &JsValue::from(s.patches.len()))?;
        if let Some(b) = mesh.aabb() {
            set(&out, "aabbMin", &to_js(&b.min.to_array())?)?;
            set(&out, "aabbMax", &to_js(&b.max.to_array())?)?;
        }
        set(&out, "positions", &flat(&mesh.positions))?;
        set(&out, "warnings", &warnings_js(s.patches.warnings()))?;
        Ok(out)
    }

    /// Adds a scan patch by `add` (timed as loading the scan; the first patch starts the
    /// figure over), then the merged scan for the page.
    fn add_patch<T>(
        &self,
        add: impl FnOnce(&mut ScanBuilder) -> crate::Result<T>,
    ) -> Result<(T, Object), JsValue> {
        let mut s = self.state.borrow_mut();
        if s.patches.is_empty() {
            s.timer.forget(Stage::LoadScan);
        }
        let State { patches, timer, .. } = &mut *s;
        let added = timer.time(Stage::LoadScan, || add(patches))?;
        Session::files_changed(&mut s);
        Ok((added, Session::scan_summary(&s)?))
    }

    /// A scan patch was added or the scan cleared: what was computed from it is stale.
    fn files_changed(s: &mut State) {
        s.invalidate();
        s.scan = None;
    }
}

#[wasm_bindgen]
impl Session {
    /// A session with default settings and no files.
    #[wasm_bindgen(constructor)]
    pub fn new() -> Session {
        install_panic_hook();
        Session {
            state: Rc::new(RefCell::new(State::default())),
        }
    }

    /// The default settings, as a job's `config` object.
    #[wasm_bindgen(js_name = defaultConfig)]
    pub fn default_config() -> Result<JsValue, JsValue> {
        to_js(&Config::default())
    }

    /// The default seam settings (a job's `config.seams` object, in full: a job's `config`
    /// leaves it out while it is the default).
    #[wasm_bindgen(js_name = defaultSeamConfig)]
    pub fn default_seam_config() -> Result<JsValue, JsValue> {
        to_js(&crate::job::SeamConfig::default())
    }

    /// The current settings, as a job's `config` object.
    pub fn config(&self) -> Result<JsValue, JsValue> {
        to_js(&self.state.borrow().config)
    }

    /// Replaces the settings (a job's `config` object; missing keys take defaults). Returns the
    /// settings in full. Errors name the bad key. Changing units does not reload files: load
    /// them again.
    #[wasm_bindgen(js_name = setConfig)]
    pub fn set_config(&self, config: JsValue) -> Result<JsValue, JsValue> {
        let config: Config = serde_wasm_bindgen::from_value(config)
            .map_err(|e| js_error(format!("the settings are unusable: {e} — settings")))?;
        config.check("settings")?;
        let out = to_js(&config)?;
        self.state.borrow_mut().config = config;
        Ok(out)
    }

    /// Parses a job file's text (`name` is its file name, for messages) and checks every part.
    /// Returns `{weldpath_job, clicks?, seams?, view?, initial_pose?, config}` (`seams` as in
    /// the file: `[{name, clicks | follow, torch}]`); the settings become the
    /// session's.
    #[wasm_bindgen(js_name = parseJob)]
    pub fn parse_job(&self, text: &str, name: &str) -> Result<JsValue, JsValue> {
        let job = Job::from_json(text, name)?;
        let out = to_js(&job)?;
        self.state.borrow_mut().config = job.config;
        Ok(out)
    }

    /// The job file the CLI takes with `--job`, from `{clicks | seams, view?, initial_pose?,
    /// config?}`
    /// (`initial_pose` row-major, as in the file). Checked like a job file that is read.
    #[wasm_bindgen(js_name = makeJob)]
    pub fn make_job(&self, job: JsValue) -> Result<String, JsValue> {
        let job: Job = serde_wasm_bindgen::from_value(job)
            .map_err(|e| js_error(format!("the job is unusable: {e} — job")))?;
        let mut text = job.to_json();
        Job::from_json(&text, "job")?;
        text.push('\n');
        Ok(text)
    }

    /// Loads a CAD model (STL, OBJ, PLY, GLB/glTF) from its bytes. `name` is the file name (it
    /// picks the format and names the model in the XML), `units` is "mm", "m" or "in". Returns
    /// `{name, sha256, vertices, triangles, aabbMin, aabbMax, positions: Float32Array,
    /// indices: Uint32Array, warnings: string[]}` (mm, CAD frame) for display; `warnings` says
    /// what was read leniently. `sha256`, when given, is the file's hex SHA-256 as the caller
    /// computed it (the worker hashes with Web Crypto, in the browser's native code); without it
    /// the core hashes the bytes. `beside`, for a `.gltf`: the files dropped or picked with it,
    /// `{name: Uint8Array}`, where its buffers are looked up by their path, then by file name.
    #[wasm_bindgen(js_name = loadCad)]
    pub fn load_cad(
        &self,
        bytes: Vec<u8>,
        name: &str,
        units_text: &str,
        sha256: Option<String>,
        beside: Option<Object>,
    ) -> Result<JsValue, JsValue> {
        let units = units(units_text)?;
        let files = beside_files(beside)?;
        let resolve = |path: &str| find_beside(&files, path);
        let mut s = self.state.borrow_mut();
        s.timer.forget(Stage::LoadCad);
        // The bytes are freed once parsed, before the ray index is built.
        let cad = s.timer.time(Stage::LoadCad, || {
            Cad::from_owned_bytes_with(bytes, name, units, sha256.as_deref(), Some(&resolve))
        })?;
        let out = cad_info(&cad)?;
        s.invalidate();
        s.cad = Some(Rc::new(cad));
        Ok(out.into())
    }

    /// What the worker hands a STEP or IGES file to the CAD engine with (occt-import-js, in a
    /// worker of its own): `{format: "step" | "iges", params: {...}, timeoutSeconds}`, the
    /// tessellation settings of [`crate::io::occt::Tessellation`], the same as the CLI's. Throws,
    /// naming the file, when `name` is no STEP or IGES file or the file is too large for it.
    #[wasm_bindgen(js_name = cadEngineRequest)]
    pub fn cad_engine_request(name: &str, size: usize) -> Result<JsValue, JsValue> {
        use crate::io::occt;
        let format = occt::engine_format(name)
            .ok_or_else(|| js_error(format!("not a STEP or IGES file name — {name}")))?;
        if size > occt::MAX_FILE_BYTES {
            return Err(Error::CadEngine {
                file: name.into(),
                fault: format!(
                    "the file is {} MB, more than the {} MB the CAD engine takes: export the weld area's parts only",
                    size >> 20,
                    occt::MAX_FILE_BYTES >> 20
                ),
            }
            .into());
        }
        // The engine's params, as `Tessellation::engine_params` writes them for the CLI.
        let tessellation = occt::Tessellation::default();
        let params = Object::new();
        set(&params, "linearUnit", &JsValue::from_str("millimeter"))?;
        set(
            &params,
            "linearDeflectionType",
            &JsValue::from_str("absolute_value"),
        )?;
        set(
            &params,
            "linearDeflection",
            &JsValue::from(tessellation.linear_deflection_mm),
        )?;
        set(
            &params,
            "angularDeflection",
            &JsValue::from(tessellation.angular_deflection_rad),
        )?;
        let out = Object::new();
        set(&out, "format", &JsValue::from_str(format.engine_name()))?;
        set(&out, "params", &params)?;
        set(
            &out,
            "timeoutSeconds",
            &JsValue::from(occt::TIMEOUT_SECONDS as f64),
        )?;
        Ok(out.into())
    }

    /// Loads a STEP or IGES CAD model: `bytes` is the file, `packed` the CAD engine's result
    /// for it (packed by `web/occt.js`), `name` the file's name, `sha256` as for
    /// [`Session::load_cad`]. The mesh is in mm whatever the file's unit (the engine converts);
    /// each B-rep face is kept. Returns what `loadCad` does plus `faces` (B-rep faces) and
    /// `fileUnit` (the unit the file declares, "mm", "inch", ..., or null).
    #[wasm_bindgen(js_name = loadCadTessellated)]
    pub fn load_cad_tessellated(
        &self,
        bytes: Vec<u8>,
        packed: Vec<u8>,
        name: &str,
        sha256: Option<String>,
    ) -> Result<JsValue, JsValue> {
        let mut s = self.state.borrow_mut();
        s.timer.forget(Stage::LoadCad);
        let cad = s.timer.time(Stage::LoadCad, || {
            Cad::from_tessellated(&bytes, &packed, name, sha256.as_deref())
        })?;
        let out = cad_info(&cad)?;
        set(
            &out,
            "faces",
            &JsValue::from(crate::io::occt::face_count(&cad.mesh)),
        )?;
        let unit = match crate::io::occt::engine_format(name) {
            Some(crate::io::occt::EngineFormat::Step) => crate::io::occt::step_length_unit(&bytes),
            _ => None,
        };
        set(
            &out,
            "fileUnit",
            &unit.map_or(JsValue::NULL, |u| JsValue::from_str(&u)),
        )?;
        s.invalidate();
        s.cad = Some(Rc::new(cad));
        Ok(out.into())
    }

    /// Unloads the CAD model (taps then go to the scan: online mode).
    #[wasm_bindgen(js_name = clearCad)]
    pub fn clear_cad(&self) {
        let mut s = self.state.borrow_mut();
        s.invalidate();
        s.cad = None;
    }

    /// Adds a scan patch (PLY, XYZ/CSV/TXT, E57, PCD, STL, OBJ; robot frame) from its bytes; patches are
    /// merged in load order exactly as the CLI merges repeated `--scan` files
    /// ([`ScanBuilder`]). Returns the merged scan: `{name, sha256, points, patches, aabbMin,
    /// aabbMax, positions: Float32Array, warnings: string[]}` (`warnings`: what was read
    /// leniently in the patches so far). `sha256`: the file's digest, as for
    /// [`Session::load_cad`]; the merged scan's is [`plan::combined_sha256`] of its patches'.
    /// `beside`: a `.gltf`'s files, as for [`Session::load_cad`].
    #[wasm_bindgen(js_name = addScan)]
    pub fn add_scan(
        &self,
        bytes: Vec<u8>,
        name: &str,
        units_text: &str,
        sha256: Option<String>,
        beside: Option<Object>,
    ) -> Result<JsValue, JsValue> {
        let units = units(units_text)?;
        let files = beside_files(beside)?;
        let resolve = |path: &str| find_beside(&files, path);
        let (_, out) = self.add_patch(|patches| {
            patches.add_file_with(bytes, name, units, sha256.as_deref(), Some(&resolve))
        })?;
        Ok(out.into())
    }

    /// Adds a scan patch from a PNG stripe image of the structured-light scanner (eq. 7): the
    /// image is reconstructed with the scanner's calibration (JSON text, `"weldpath_scanner"`)
    /// at its pose (`robot_from_scanner`, JSON text as `--scan-pose` takes it), exactly as
    /// `weldpath plan --scan image.png --calibration ... --scan-pose ...` does, and merged like
    /// [`Session::add_scan`]. Returns the merged scan as `addScan` does, plus `detection`: the
    /// stripes found, for drawing over the image (`{name, width, height, stats, stripes:
    /// Int32Array (index per segment, -2147483648 when unindexed), reference: Uint8Array (1 for
    /// the reference stripe's segments), offsets: Uint32Array (segment starts, one more at the
    /// end), points: Float32Array (x, y pixel pairs, by segment)}`). `sha256`: the image's
    /// digest, as for [`Session::load_cad`].
    #[wasm_bindgen(js_name = addStripeScan)]
    #[allow(clippy::too_many_arguments)]
    pub fn add_stripe_scan(
        &self,
        bytes: &[u8],
        name: &str,
        calibration_text: &str,
        calibration_name: &str,
        pose_text: &str,
        pose_name: &str,
        sha256: Option<String>,
    ) -> Result<JsValue, JsValue> {
        let calibration = Calibration::from_json(calibration_text, calibration_name)?;
        let robot_from_scanner = DAffine3::from_mat4(crate::job::parse_pose(pose_text, pose_name)?);
        let (found, out) = self.add_patch(|patches| {
            patches.add_stripe_image(
                bytes,
                name,
                &calibration,
                &robot_from_scanner,
                sha256.as_deref(),
            )
        })?;
        let stripe = format!(
            "{} {}",
            crate::digest::sha256_hex(calibration_text.as_bytes()),
            crate::digest::sha256_hex(pose_text.as_bytes())
        );
        self.state.borrow_mut().stripes.push(stripe);
        let traces = found.traces;
        let detection = Object::new();
        set(&detection, "name", &JsValue::from_str(name))?;
        set(&detection, "width", &JsValue::from(found.width))?;
        set(&detection, "height", &JsValue::from(found.height))?;
        set(
            &detection,
            "referenceIndex",
            &JsValue::from(calibration.reference.index),
        )?;
        set(&detection, "stats", &to_js(&found.stats)?)?;
        let stripes: Vec<i32> = traces
            .stripes
            .iter()
            .map(|s| s.unwrap_or(i32::MIN))
            .collect();
        set(
            &detection,
            "stripes",
            &Int32Array::from(stripes.as_slice()).into(),
        )?;
        let reference: Vec<u8> = traces.reference.iter().map(|&r| u8::from(r)).collect();
        set(
            &detection,
            "reference",
            &Uint8Array::from(reference.as_slice()).into(),
        )?;
        set(
            &detection,
            "offsets",
            &Uint32Array::from(traces.offsets.as_slice()).into(),
        )?;
        let points: Vec<f32> = traces.points.iter().flatten().copied().collect();
        set(
            &detection,
            "points",
            &Float32Array::from(points.as_slice()).into(),
        )?;
        set(&out, "detection", &detection.into())?;
        Ok(out.into())
    }

    /// Prepares the scan from the patches added so far (working points, normals, indices),
    /// if not done yet: the worker calls it when it is idle after loading, so that the first
    /// step that needs the scan does not wait for it. Every such step prepares it anyway.
    #[wasm_bindgen(js_name = prepareScan)]
    pub fn prepare_scan(&self) -> Result<(), JsValue> {
        let mut s = self.state.borrow_mut();
        if !s.patches.is_empty() {
            s.scan()?;
        }
        Ok(())
    }

    /// Unloads every scan patch.
    #[wasm_bindgen(js_name = clearScan)]
    pub fn clear_scan(&self) {
        let mut s = self.state.borrow_mut();
        s.patches = ScanBuilder::new();
        s.stripes.clear();
        s.timer.forget(Stage::LoadScan);
        Session::files_changed(&mut s);
    }

    /// Tags clicks (an array of `{origin, direction}`) for display: on the CAD model when one
    /// is loaded (`frame: "cad"`), else on the scan (online mode, `frame: "robot"`). Returns
    /// `{frame, points: [{p1, p2, xAxis, yAxis, zAxis}]}`. Errors when a click misses, naming
    /// its index.
    pub fn tag(&self, clicks: JsValue) -> Result<JsValue, JsValue> {
        let clicks = parse_clicks(clicks)?;
        let mut s = self.state.borrow_mut();
        let config = s.config.clone();
        let pipeline = Pipeline::new(&config);
        let (frame, control) = match s.cad.clone() {
            Some(cad) => ("cad", pipeline.tag(&cad, &clicks, TAPS, &mut NoHooks)?),
            None => ("robot", pipeline.tag_online(&*s.scan()?, &clicks, TAPS)?),
        };
        let points = control
            .iter()
            .map(|c| TaggedPoint::new(c.p1, c.p2, &c.frame))
            .collect();
        to_js(&Tagged { frame, points })
    }

    /// Tags a job's seams (`[{name, clicks | follow, torch}]`, as in the job file) on the CAD
    /// model for display, exactly as [`Session::register`] will: tapped seams by eqs. 1-6,
    /// followed seams along the CAD's edge between their two taps, each point with the torch
    /// frame its angles give; without a CAD model, on the scan as [`Session::plan_online`]
    /// will (`frame: "robot"`). Returns `{frame: "cad" | "robot", seams: [{name, kind:
    /// "followed" | "tapped", lengthMm,
    /// points: [{point, approach, xAxis, yAxis, zAxis, tangent, faces}]}]}`, CAD frame (the
    /// torch frame: z the torch axis into the seam, x along travel; `faces` the normals of the
    /// followed seam's reference face and second face). Errors name the seam and the fault: a
    /// tap beside no seam ("no seam found for 'name': ..."), an angle out of range
    /// (the field named). Nothing in the session changes.
    #[wasm_bindgen(js_name = tagSeams)]
    pub fn tag_seams(&self, seams: JsValue) -> Result<JsValue, JsValue> {
        let seams = parse_seams(seams)?;
        let mut s = self.state.borrow_mut();
        to_js(&tagged_seams(&mut s, &seams)?)
    }

    /// Follows the CAD's edge between two taps (`start`, `end`: `{origin, direction}` rays,
    /// CAD frame) for a seam called `name` with the torch's angles `torch`
    /// (`{work_angle_deg?, travel_angle_deg, roll_deg}`; absent: the defaults); without a CAD
    /// model (online mode) the taps are rays onto the scan (robot frame) and the seam runs
    /// along the scanned inner corner between them. Returns the seam as one of
    /// [`Session::tag_seams`]'s (its points sampled every `config.seams.step_mm` with their
    /// faces), or the error ("no seam found for 'name': ...", online also "...: no corner
    /// between the taps: ..."); nothing in the session changes either way.
    #[wasm_bindgen(js_name = followEdge)]
    pub fn follow_edge(
        &self,
        name: &str,
        start: JsValue,
        end: JsValue,
        torch: JsValue,
    ) -> Result<JsValue, JsValue> {
        let ends = parse_clicks(js_sys::Array::of2(&start, &end).into())?;
        let torch = if torch.is_undefined() || torch.is_null() {
            crate::seam::TorchAngles::default()
        } else {
            serde_wasm_bindgen::from_value(torch).map_err(|e| {
                js_error(format!(
                    "the torch angles are unusable: {e} — seam '{name}'"
                ))
            })?
        };
        let seam = SeamSpec {
            name: name.to_string(),
            clicks: Vec::new(),
            follow: Some([ends[0], ends[1]]),
            torch,
        };
        crate::job::check_seams(std::slice::from_ref(&seam), SEAMS)?;
        let mut s = self.state.borrow_mut();
        let mut tagged = tagged_seams(&mut s, &[seam])?;
        let one = tagged
            .seams
            .pop()
            .ok_or_else(|| js_error(format!("no seam found for '{name}': no point was sampled")))?;
        to_js(&one)
    }

    /// The visible CAD surface from a GPU depth buffer (see the module docs for the
    /// conventions) of the CAD placed at `robot_from_cad`, seen through `clip_from_robot` from
    /// `view` (a job's view object; the buffer is `view.width` x `view.height`).
    ///
    /// The GPU's visible samples are returned for display (`points`, CAD frame) and checked
    /// against the core's CPU rasterizer for the same view (`agreement`, the fraction of CAD
    /// samples both call alike). Registration then uses the core's visible surface for `view`:
    /// exactly what `weldpath plan` computes from a job with this view, so the exported files
    /// are reproducible from the saved job byte for byte (GPU and CPU rasterizers differ on a
    /// few silhouette pixels, which moves the fit by about 1e-4 mm). Returns `{samples,
    /// gpuSamples, agreement, coverage, points: Float32Array}`.
    #[wasm_bindgen(js_name = computeVisibility)]
    pub fn compute_visibility(
        &self,
        depth: Vec<f32>,
        width: u32,
        height: u32,
        clip_from_robot: &[f64],
        robot_from_cad: &[f64],
        view: JsValue,
    ) -> Result<JsValue, JsValue> {
        let view = parse_view(view)?;
        let gpu = DepthBuffer::new(depth, width, height)?;
        let clip = mat4(clip_from_robot, "clipFromRobot")?;
        let placed = pose(robot_from_cad, "robotFromCad")?;
        let gpu = GpuDepth {
            depth: &gpu,
            clip_from_robot: &clip,
        };
        self.visibility(&view, placed, Some(gpu))
    }

    /// Like [`Session::compute_visibility`] with the depth buffer from the core's CPU
    /// rasterizer for `view` (a job's view object): what `weldpath plan` does.
    #[wasm_bindgen(js_name = computeVisibilityCpu)]
    pub fn compute_visibility_cpu(
        &self,
        view: JsValue,
        robot_from_cad: &[f64],
    ) -> Result<JsValue, JsValue> {
        let view = parse_view(view)?;
        let placed = pose(robot_from_cad, "robotFromCad")?;
        self.visibility(&view, placed, None)
    }

    /// The fraction of CAD samples (the settings' `samples` count, area-uniform over the
    /// whole model) on which a GPU depth buffer and the core's CPU rasterizer (for `view`, a
    /// job's view object) agree about visibility, the CAD placed at `robot_from_cad`. The
    /// buffer must be `view.width` x `view.height`.
    #[wasm_bindgen(js_name = visibilityAgreement)]
    pub fn visibility_agreement(
        &self,
        depth: Vec<f32>,
        view: JsValue,
        robot_from_cad: &[f64],
    ) -> Result<f64, JsValue> {
        let view = parse_view(view)?;
        let gpu = DepthBuffer::new(depth, view.width, view.height)?;
        let placed = pose(robot_from_cad, "robotFromCad")?;
        let s = self.state.borrow();
        let cad = s.cad()?;
        let gpu = GpuDepth {
            depth: &gpu,
            clip_from_robot: &view.clip_from_robot(),
        };
        let visible =
            Pipeline::new(&s.config).visibility(&cad, &view, placed, Some(gpu), &mut NoHooks)?;
        Ok(visible.gpu.map_or(0.0, |g| g.agreement))
    }

    /// The core's `clip_from_robot` for a view object (column-major): what the GPU's camera
    /// must match.
    #[wasm_bindgen(js_name = clipFromRobot)]
    pub fn clip_from_robot(view: JsValue) -> Result<Vec<f64>, JsValue> {
        Ok(parse_view(view)?.clip_from_robot().to_cols_array().to_vec())
    }

    /// Registers the visible CAD (from the last visibility) to the scan from `robot_from_cad`
    /// (it must be the placement visibility was computed at), then checks and translates the
    /// `points`: an array of clicks, or `{seams: [...]}` (a job's seams, as in the job file:
    /// tagged by [`Pipeline::tag_seams`], each followed point then found on the real seam,
    /// gated by `config.seams.mode`). Runs one ICP iteration at a time: after each it calls `on_step(progress)`
    /// (`{iteration, maxIterations, rmseMm, inliers, maxDistanceMm, motionMm, robotFromCad}`)
    /// and waits for the value it returns (a promise is awaited); `false` cancels. Resolves to
    /// the verdict (`{go, verdict: "GO" | "NO-GO", failed, checks, globalRmseMm, localRmseMm,
    /// overlap, thresholds, iterations, robotFromCad, points, seams, timings, ...}`; `seams`:
    /// per seam `{index, name, go, failed, points, maxCorrectionMm}`, `points[i].seam`,
    /// `correction` and `correctionMm` for the followed points). A registration that cannot be
    /// carried out rejects with its reason.
    pub fn register(
        &self,
        points: JsValue,
        robot_from_cad: &[f64],
        on_step: js_sys::Function,
    ) -> Result<Promise, JsValue> {
        let points = parse_points(points)?;
        let initial = pose(robot_from_cad, "robotFromCad")?;
        let (cad, scan, visible, config, generation, inputs) = {
            let mut s = self.state.borrow_mut();
            let cad = s.cad()?;
            let scan = s.scan()?;
            let visible = s
                .visible
                .clone()
                .ok_or(Error::Sequence(Sequence::NoVisibility))?;
            let inputs = s.inputs(Mode::Offline, &points, Some(robot_from_cad), s.visible_view);
            (cad, scan, visible, s.config.clone(), s.generation, inputs)
        };
        if !visible.robot_from_cad.abs_diff_eq(initial, 1e-9) {
            return Err(Error::Sequence(Sequence::PartMoved).into());
        }
        let state = self.state.clone();
        Ok(future_to_promise(async move {
            let pipeline = Pipeline::new(&config);
            // The session's timer, lent to the run and given back however it ends (the state
            // itself is not borrowed across the awaits: the page may call in meanwhile).
            let mut timer =
                std::mem::replace(&mut state.borrow_mut().timer, StageTimer::new(now_s));
            for stage in [Stage::Tag, Stage::Register, Stage::Evaluate] {
                timer.forget(stage);
            }
            let run = async {
                let control = match &points {
                    Points::Clicks(clicks) => pipeline.tag(&cad, clicks, TAPS, &mut timer)?,
                    Points::Seams(seams) => pipeline.tag_seams(&cad, seams, SEAMS, &mut timer)?,
                };
                let mut fit =
                    pipeline.register(&scan, &visible, control, "the job's view", &mut timer)?;
                while let Some(report) = fit.step(&mut timer)? {
                    let progress = to_js(&Progress {
                        iteration: report.iteration,
                        max_iterations: fit.max_iterations(),
                        rmse_mm: report.rmse_mm,
                        inliers: report.inliers,
                        max_distance_mm: report.max_distance_mm,
                        motion_mm: report.motion_mm,
                        robot_from_cad: cols(&fit.robot_from_cad()),
                    })?;
                    let answer = on_step.call1(&JsValue::NULL, &progress)?;
                    let answer = JsFuture::from(Promise::resolve(&answer)).await?;
                    if answer.as_bool() == Some(false) {
                        return Err(Error::Cancelled.into());
                    }
                }
                Ok::<_, JsValue>(fit.finish_keep(&mut timer))
            }
            .await;
            let out = run.and_then(|(outcome, kept)| {
                // The page reports a registration that could not run as an error, with its
                // reason (the CLI as a NO-GO with its report).
                if let (Some(failure @ Check::Registration { .. }), None) =
                    (outcome.checks.first(), &kept)
                {
                    return Err(js_error(failure));
                }
                let labels = SeamLabels::of(&inputs.seams, &inputs.config);
                let (outcome, plain) =
                    with_robot(outcome, &inputs.config, !inputs.seams.is_empty())?;
                Ok((
                    to_js(&verdict(&outcome, &timer, labels.as_ref(), &inputs))?,
                    (outcome, plain),
                    kept,
                ))
            });
            let mut s = state.borrow_mut();
            s.timer = timer;
            let (out, (outcome, plain), kept) = out?;
            if s.generation != generation {
                return Err(Error::Sequence(Sequence::FilesChanged).into());
            }
            s.restored = None;
            s.planned = Some(Planned {
                outcome,
                plain,
                offline: kept.map(|(registration, control)| (registration, control, visible)),
                generation,
                inputs,
            });
            Ok(out)
        }))
    }

    /// Online mode (no CAD model): the path picked on the scan, `points` in robot
    /// coordinates: an array of clicks, or `{seams}` (a followed seam along the scanned inner
    /// corner between its two taps). Returns the verdict.
    #[wasm_bindgen(js_name = planOnline)]
    pub fn plan_online(&self, points: JsValue) -> Result<JsValue, JsValue> {
        let points = parse_points(points)?;
        let mut s = self.state.borrow_mut();
        let scan = s.scan()?;
        let config = s.config.clone();
        s.timer.forget(Stage::Online);
        let pipeline = Pipeline::new(&config);
        let outcome = match &points {
            Points::Clicks(clicks) => pipeline.run_online(&scan, clicks, TAPS, &mut s.timer)?,
            Points::Seams(seams) => pipeline.run_online_seams(&scan, seams, SEAMS, &mut s.timer)?,
        };
        let generation = s.generation;
        let inputs = s.inputs(Mode::Online, &points, None, None);
        let (outcome, plain) = with_robot(outcome, &config, !inputs.seams.is_empty())?;
        let out = to_js(&verdict(&outcome, &s.timer, None, &inputs))?;
        s.restored = None;
        s.planned = Some(Planned {
            outcome,
            plain,
            offline: None,
            generation,
            inputs,
        });
        Ok(out)
    }

    /// The verdict again under the current settings (after the thresholds were edited),
    /// without registering again.
    pub fn reevaluate(&self) -> Result<JsValue, JsValue> {
        let mut s = self.state.borrow_mut();
        let config = s.config.clone();
        let scan = s.scan()?;
        let generation = s.generation;
        let planned = s.planned()?;
        let offline = planned.offline.clone();
        let mut inputs = planned.inputs.clone();
        inputs.config = config.clone();
        let outcome = match &offline {
            Some((registration, control, visible)) => Pipeline::new(&config).evaluate(
                &scan,
                control,
                &visible.surface,
                registration.clone(),
                &mut NoHooks,
            ),
            None => {
                let mut o = planned.plain.clone();
                o.thresholds = config.thresholds;
                o
            }
        };
        let (outcome, plain) = with_robot(outcome, &config, !inputs.seams.is_empty())?;
        let labels = SeamLabels::of(&inputs.seams, &inputs.config);
        let out = to_js(&verdict(&outcome, &s.timer, labels.as_ref(), &inputs))?;
        s.planned = Some(Planned {
            outcome,
            plain,
            offline,
            generation,
            inputs,
        });
        Ok(out)
    }

    /// The verified path as weldpath XML: the same bytes `weldpath plan` writes for the same
    /// files and job (version 2, the seams with their settings, for a job of seams). Errors on NO-GO (the CLI writes nothing then either).
    #[wasm_bindgen(js_name = exportXml)]
    pub fn export_xml(&self) -> Result<String, JsValue> {
        let s = self.state.borrow();
        if let Some(r) = s.restored() {
            return restored_export(r).map(|(xml, _)| xml.clone());
        }
        let planned = go_outcome(&s)?;
        let sources = s.sources(&planned.outcome)?;
        Ok(planned.files(&sources, &s.config)?.0)
    }

    /// The verified path as an ABB RAPID module (the settings' `rapid` names; a `PROC` per seam
    /// for a job of seams).
    #[wasm_bindgen(js_name = exportRapid)]
    pub fn export_rapid(&self) -> Result<String, JsValue> {
        let s = self.state.borrow();
        if let Some(r) = s.restored() {
            return restored_export(r).map(|(_, rapid)| rapid.clone());
        }
        let planned = go_outcome(&s)?;
        let sources = s.sources(&planned.outcome)?;
        Ok(planned.files(&sources, &s.config)?.1)
    }

    /// The built-in robots: `[{name, kind: "opw" | "ur", reachMm, limitsDeg, source}]`
    /// (`weldpath robots` lists the same).
    pub fn robots() -> Result<JsValue, JsValue> {
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct Listed {
            name: String,
            kind: &'static str,
            reach_mm: f64,
            limits_deg: [[f64; 2]; 6],
            source: String,
        }
        let list: Vec<Listed> = crate::robot::RobotModel::builtins()
            .into_iter()
            .map(|m| Listed {
                kind: match m.kinematics {
                    crate::robot::Kinematics::Opw(_) => "opw",
                    crate::robot::Kinematics::Ur(_) => "ur",
                },
                reach_mm: m.reach_mm(),
                limits_deg: m.limits_deg,
                name: m.name,
                source: m.source,
            })
            .collect();
        to_js(&list)
    }

    /// The sample job's robot cell ([`crate::sample::robot_config`]), as a job's
    /// `config.robot`.
    #[wasm_bindgen(js_name = sampleRobotConfig)]
    pub fn sample_robot_config() -> Result<JsValue, JsValue> {
        to_js(&crate::sample::robot_config())
    }

    /// Sets the robot of the settings (a job's `config.robot`: `{model, robot_from_base?,
    /// flange_from_tcp?, ...}`, poses row-major), or none (`null`). Checked as a job's: a bad
    /// robot is refused naming the field (`robot.model`, `robot.robot_from_base`, ...) and the
    /// settings stay as they were. Returns the robot in full (or `null`). The verdict follows
    /// at the next [`Session::reevaluate`] or registration.
    #[wasm_bindgen(js_name = setRobot)]
    pub fn set_robot(&self, robot: JsValue) -> Result<JsValue, JsValue> {
        let robot: Option<crate::robot::RobotConfig> = if robot.is_null() || robot.is_undefined() {
            None
        } else {
            let r: crate::robot::RobotConfig =
                serde_wasm_bindgen::from_value(robot).map_err(|e| Error::Json {
                    file: ROBOT.into(),
                    location: None,
                    fault: format!("robot: {e}"),
                })?;
            r.cell(ROBOT)?;
            Some(r)
        };
        let out = to_js(&robot)?;
        self.state.borrow_mut().config.robot = robot;
        Ok(out)
    }

    /// The robot posed at a target of the last plan, for drawing: path point `point` (the
    /// verdict's order), `target` "approach", "weld" or "retreat", in the solution the plan
    /// chose. Returns `{robot, jointsDeg, configuration, linkOrigins: [[x, y, z]; 7],
    /// robotFromFlange, robotFromTcp}` in weldpath's robot frame (mm; matrices column-major):
    /// the chain's link origins ([`crate::robot::RobotModel::link_origins`]) through the
    /// cell's base, the flange by forward kinematics, the TCP through the torch
    /// (`flange_from_tcp`). Errors when the plan has no robot or no solution there.
    #[wasm_bindgen(js_name = robotPose)]
    pub fn robot_pose(&self, point: usize, target: &str) -> Result<JsValue, JsValue> {
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct Posed {
            robot: String,
            joints_deg: [f64; 6],
            configuration: String,
            link_origins: Vec<[f64; 3]>,
            robot_from_flange: Vec<f64>,
            robot_from_tcp: Vec<f64>,
        }
        let s = self.state.borrow();
        let planned = s.planned()?;
        let no = |why: String| js_error(format!("no robot pose to show: {why} — {ROBOT}"));
        let (Some(plan), Some(robot)) = (&planned.outcome.robot, &planned.inputs.config.robot)
        else {
            return Err(no(
                "the settings name no robot: pick one and evaluate".into()
            ));
        };
        let cell = robot.cell(ROBOT)?;
        let solved = plan
            .points
            .get(point)
            .ok_or_else(|| no(format!("the path has no point {}", point + 1)))?;
        let solution = match target {
            "approach" => solved.approach,
            "weld" => solved.weld,
            "retreat" => solved.retreat,
            other => {
                return Err(no(format!(
                    "'{other}' is not a target: use approach, weld or retreat"
                )))
            }
        }
        .ok_or_else(|| {
            no(format!(
                "point {} ({target}) has no solution (see the failed checks)",
                point + 1
            ))
        })?;
        let robot_from_base = cell.base_from_robot.inverse();
        let flange = robot_from_base * cell.model.forward(&solution.joints_deg);
        to_js(&Posed {
            robot: plan.robot.clone(),
            joints_deg: solution.joints_deg,
            configuration: solution.configuration().to_string(),
            link_origins: cell
                .model
                .link_origins(&solution.joints_deg)
                .iter()
                .map(|o| robot_from_base.transform_point3(*o).to_array())
                .collect(),
            robot_from_flange: cols(&flange),
            robot_from_tcp: cols(&(flange * cell.tcp_from_flange.inverse())),
        })
    }

    /// The robot program in `language` ("krl", "fanuc", "ur", "jbi" or "rapid") of the last
    /// GO plan, as `weldpath plan --program LANGUAGE` writes it (the checked solution's
    /// configuration, the cell's base): `{files: [{name, text}], renamed: [{original,
    /// written}]}`, the main file first (KRL: the `.src`, then its `.dat`); `renamed` the names
    /// that were not valid in the language. Errors on NO-GO, naming the failed checks.
    #[wasm_bindgen(js_name = exportProgram)]
    pub fn export_program(&self, language: &str) -> Result<JsValue, JsValue> {
        #[derive(Serialize)]
        struct File {
            name: String,
            text: String,
        }
        #[derive(Serialize)]
        struct Renamed {
            original: String,
            written: String,
        }
        #[derive(Serialize)]
        struct Written {
            files: Vec<File>,
            renamed: Vec<Renamed>,
        }
        use crate::export::program::{self, Language, ProgramRequest};
        let language = Language::parse(language).ok_or_else(|| {
            js_error(format!(
                "'{language}' is not a robot language: use krl, fanuc, ur, jbi or rapid"
            ))
        })?;
        let s = self.state.borrow();
        let planned = go_outcome(&s)?;
        let sources = s.sources(&planned.outcome)?;
        let labels = planned.labels();
        let config = &planned.inputs.config;
        let solutions = program::solutions_of(&planned.outcome);
        let request = ProgramRequest::new(&planned.outcome, &sources, config, labels.as_ref())
            .with_robot(solutions.as_deref(), ROBOT)?;
        let written = program::write(language, &request)?;
        to_js(&Written {
            files: written
                .files
                .into_iter()
                .map(|f| File {
                    name: f.name,
                    text: f.text,
                })
                .collect(),
            renamed: written
                .renamed
                .into_iter()
                .map(|r| Renamed {
                    original: r.original,
                    written: r.written,
                })
                .collect(),
        })
    }

    /// The last plan's full outcome (path, registration, metrics, checks), as plain data.
    pub fn outcome(&self) -> Result<JsValue, JsValue> {
        let s = self.state.borrow();
        to_js(&s.planned()?.outcome)
    }

    /// Signed distance of every scan point to the registered CAD model, mm (positive in front
    /// of the surface, on the scanner's side), NaN beyond `max_mm`: the colour-scaled view.
    #[wasm_bindgen(js_name = scanDeviations)]
    pub fn scan_deviations(&self, max_mm: f64) -> Result<Vec<f32>, JsValue> {
        let mut s = self.state.borrow_mut();
        let scan = s.scan()?;
        let cad = s.cad()?;
        let planned = s.planned()?;
        let Some((registration, _, visible)) = &planned.offline else {
            return Err(Error::Sequence(Sequence::Online).into());
        };
        Ok(plan::scan_deviations(
            &cad,
            &scan,
            &visible.surface,
            &registration.robot_from_cad,
            max_mm,
        ))
    }

    /// The last plan as a record to keep with the job on the device: `{weldpath_result: 1,
    /// key, inputs, verdict, xml, rapid, digest}` (strings; `xml` and `rapid` null on NO-GO).
    /// `inputs` (JSON) is what the plan was made from: the CAD's and the scan's digests, the
    /// settings, the clicks, the placement and the view; `key` its SHA-256; `verdict` (JSON)
    /// the verdict as [`Session::register`] returned it; `xml` and `rapid` the exported files,
    /// byte for byte what [`Session::export_xml`] and [`Session::export_rapid`] give; `digest`
    /// binds them together. [`Session::restore_result`] takes it back.
    pub fn result(&self) -> Result<JsValue, JsValue> {
        let s = self.state.borrow();
        let planned = s.planned()?;
        let outcome = &planned.outcome;
        let inputs = serde_json::to_string(&planned.inputs).map_err(js_error)?;
        let labels = planned.labels();
        let verdict = serde_json::to_string(&verdict(
            outcome,
            &s.timer,
            labels.as_ref(),
            &planned.inputs,
        ))
        .map_err(js_error)?;
        let (xml, rapid) = if outcome.go {
            let (xml, rapid) = planned.files(&s.sources(outcome)?, &s.config)?;
            (Some(xml), Some(rapid))
        } else {
            (None, None)
        };
        let digest = record_digest(&inputs, &verdict, xml.as_deref(), rapid.as_deref());
        to_js(&ResultRecord {
            weldpath_result: 1,
            key: crate::digest::sha256_hex(inputs.as_bytes()),
            inputs,
            verdict,
            xml,
            rapid,
            digest,
        })
    }

    /// Takes back a result kept on the device ([`Session::result`]'s record) for the loaded
    /// files and settings and the page's `points` (clicks, or `{seams}` as for
    /// [`Session::register`]) and placement `robot_from_cad` (column-major):
    /// it is checked to be whole (its digest) and to have been made from exactly these inputs
    /// (the view is the one it records: moving the camera afterwards does not change a
    /// result). Then the exports give the recorded files, byte for byte, until a file or the
    /// settings change, and the verdict is returned as [`Session::register`] returns it.
    /// Errors name the input that changed.
    #[wasm_bindgen(js_name = restoreResult)]
    pub fn restore_result(
        &self,
        record: JsValue,
        points: JsValue,
        robot_from_cad: &[f64],
    ) -> Result<JsValue, JsValue> {
        let damaged = |fault: String| -> JsValue { Error::ResultDamaged { fault }.into() };
        let record: ResultRecord = serde_wasm_bindgen::from_value(record)
            .map_err(|e| damaged(format!("it is not a weldpath result: {e}")))?;
        if record.weldpath_result != 1 {
            return Err(damaged(format!(
                "version {} is unknown",
                record.weldpath_result
            )));
        }
        let digest = record_digest(
            &record.inputs,
            &record.verdict,
            record.xml.as_deref(),
            record.rapid.as_deref(),
        );
        if digest != record.digest
            || crate::digest::sha256_hex(record.inputs.as_bytes()) != record.key
        {
            return Err(damaged("its digest does not match its contents".into()));
        }
        let saved: ResultInputs = serde_json::from_str(&record.inputs)
            .map_err(|e| damaged(format!("its inputs do not read: {e}")))?;
        let points = parse_points(points)?;
        let mut s = self.state.borrow_mut();
        let mode = if saved.mode == "offline" {
            Mode::Offline
        } else {
            Mode::Online
        };
        let now = s.inputs(mode, &points, Some(robot_from_cad), saved.view);
        let now_mode = if s.cad.is_some() { "offline" } else { "online" };
        let input = if now_mode != saved.mode {
            Some("the mode (with or without a CAD model)")
        } else if s.patches.is_empty() {
            Some("the scan")
        } else {
            now.first_difference(&saved)
        };
        if let Some(input) = input {
            return Err(Error::ResultStale { input }.into());
        }
        let verdict = js_sys::JSON::parse(&record.verdict)
            .map_err(|_| damaged("its verdict does not read".into()))?;
        let go = Reflect::get(&verdict, &JsValue::from_str("go"))?.as_bool() == Some(true);
        let export = match (go, record.xml, record.rapid) {
            (true, Some(xml), Some(rapid)) => Ok((xml, rapid)),
            (false, None, None) => {
                let failed = Reflect::get(&verdict, &JsValue::from_str("failed"))?;
                let failed: Vec<String> = serde_wasm_bindgen::from_value(failed)
                    .map_err(|_| damaged("its failed checks do not read".into()))?;
                Err(failed.join("; "))
            }
            _ => return Err(damaged("its files do not match its verdict".into())),
        };
        s.planned = None;
        s.restored = Some(Restored {
            export,
            generation: s.generation,
            config: s.config.clone(),
        });
        Ok(verdict)
    }
}

impl Session {
    /// The pipeline's visibility stage for the page: `{samples, coverage, points}`, plus
    /// `{gpuSamples, agreement}` and the GPU's samples as `points` when a GPU buffer is given.
    fn visibility(
        &self,
        view: &View,
        placed: DAffine3,
        gpu: Option<GpuDepth<'_>>,
    ) -> Result<JsValue, JsValue> {
        let mut s = self.state.borrow_mut();
        let cad = s.cad()?;
        let config = s.config.clone();
        s.timer.forget(Stage::Visibility);
        let visible = Pipeline::new(&config).visibility(&cad, view, placed, gpu, &mut s.timer)?;
        let out = Object::new();
        set(&out, "samples", &JsValue::from(visible.surface.len()))?;
        match &visible.gpu {
            Some(g) => {
                set(&out, "gpuSamples", &JsValue::from(g.surface.len()))?;
                set(&out, "agreement", &JsValue::from(g.agreement))?;
                set(&out, "coverage", &JsValue::from(g.coverage))?;
                set(&out, "points", &flat(&g.surface.points))?;
            }
            None => {
                set(&out, "coverage", &JsValue::from(visible.coverage))?;
                set(&out, "points", &flat(&visible.surface.points))?;
            }
        }
        s.planned = None;
        s.restored = None;
        s.visible = Some(Rc::new(visible));
        s.visible_view = Some(*view);
        Ok(out.into())
    }
}

/// Tagged seams for the page ([`Session::tag_seams`]).
#[derive(Serialize)]
struct TaggedSeams {
    /// "cad" (on the CAD model) or "robot" (online, on the scan).
    frame: &'static str,
    seams: Vec<TaggedSeam>,
}

/// Tags `seams` as planning will: on the CAD when one is loaded ([`Pipeline::tag_seams`]),
/// else on the scan ([`Pipeline::tag_online_seams`]); the control points grouped by seam for
/// display.
fn tagged_seams(s: &mut State, seams: &[SeamSpec]) -> Result<TaggedSeams, JsValue> {
    let config = s.config.clone();
    let pipeline = Pipeline::new(&config);
    let (frame, control) = match s.cad.clone() {
        Some(cad) => ("cad", pipeline.tag_seams(&cad, seams, SEAMS, &mut NoHooks)?),
        None => (
            "robot",
            pipeline.tag_online_seams(&*s.scan()?, seams, SEAMS)?,
        ),
    };
    let mut out: Vec<TaggedSeam> = seams
        .iter()
        .map(|s| TaggedSeam {
            name: s.name.trim().to_string(),
            kind: if s.follow.is_some() {
                "followed"
            } else {
                "tapped"
            },
            length_mm: 0.0,
            points: Vec::new(),
        })
        .collect();
    for c in &control {
        let Some(seam) = out.get_mut(c.seam) else {
            continue;
        };
        if let Some(last) = seam.points.last() {
            seam.length_mm += (c.p2 - DVec3::from_array(last.point)).length();
        }
        let torch = plan::torch_from_eq4(&c.frame);
        seam.points.push(SeamPointOut {
            point: c.p2.to_array(),
            approach: c.p1.to_array(),
            x_axis: torch.x_axis.to_array(),
            y_axis: torch.y_axis.to_array(),
            z_axis: torch.z_axis.to_array(),
            tangent: c.edge.map(|e| e.at.tangent.to_array()),
            faces: c
                .edge
                .map(|e| e.at.faces.iter().map(|f| f.normal.to_array()).collect())
                .unwrap_or_default(),
        });
    }
    Ok(TaggedSeams { frame, seams: out })
}

/// A restored result's files, or why there are none (NO-GO).
fn restored_export(r: &Restored) -> Result<&(String, String), JsValue> {
    r.export.as_ref().map_err(|reasons| {
        Error::NothingToExport {
            reasons: reasons.clone(),
        }
        .into()
    })
}

fn go_outcome(s: &State) -> Result<&Planned, JsValue> {
    let planned = s.planned()?;
    if !planned.outcome.go {
        return Err(Error::NothingToExport {
            reasons: planned.outcome.sentences().join("; "),
        }
        .into());
    }
    Ok(planned)
}

fn parse_clicks(clicks: JsValue) -> Result<Vec<Click>, JsValue> {
    let clicks: Vec<Click> = serde_wasm_bindgen::from_value(clicks)
        .map_err(|e| js_error(format!("the clicks are unusable: {e} — {TAPS}")))?;
    crate::job::check_clicks(&clicks, TAPS)?;
    Ok(clicks)
}

/// The page's points: an array of clicks, or `{seams: [...]}` (seams as in a job file),
/// checked like a job file's.
fn parse_points(points: JsValue) -> Result<Points, JsValue> {
    if js_sys::Array::is_array(&points) {
        return Ok(Points::Clicks(parse_clicks(points)?));
    }
    let seams = Reflect::get(&points, &JsValue::from_str("seams"))
        .ok()
        .filter(|v| !v.is_undefined())
        .ok_or_else(|| js_error(format!("give clicks or {{seams}} — {TAPS}")))?;
    let seams = parse_seams(seams)?;
    if seams.is_empty() {
        return Err(Error::Json {
            file: SEAMS.into(),
            location: None,
            fault: "there are no seams: tap at least one weld point".into(),
        }
        .into());
    }
    Ok(Points::Seams(seams))
}

/// Seams as in a job file (`[{name, clicks | follow, torch}]`), checked like a job file's.
fn parse_seams(seams: JsValue) -> Result<Vec<SeamSpec>, JsValue> {
    let seams: Vec<SeamSpec> = serde_wasm_bindgen::from_value(seams)
        .map_err(|e| js_error(format!("the seams are unusable: {e} — {SEAMS}")))?;
    crate::job::check_seams(&seams, SEAMS)?;
    Ok(seams)
}

fn parse_view(view: JsValue) -> Result<View, JsValue> {
    let view: View = serde_wasm_bindgen::from_value(view)
        .map_err(|e| js_error(format!("the view is unusable: {e} — view")))?;
    view.check("view")?;
    Ok(view)
}

/// A pose, 16 numbers row-major (as a job's `robot_from_base` and `flange_from_tcp`), from
/// `[x, y, z, rx, ry, rz]`: mm, and degrees about z, then y, then x (`R = Rz Ry Rx`, KUKA's
/// A, B, C).
#[wasm_bindgen(js_name = poseFromXyzRpy)]
pub fn pose_from_xyz_rpy(v: &[f64]) -> Result<Vec<f64>, JsValue> {
    if v.len() != 6 || !v.iter().all(|x| x.is_finite()) {
        return Err(js_error(format!(
            "a pose needs 6 finite numbers (x, y, z mm, rx, ry, rz degrees), found {} — {ROBOT}",
            v.len()
        )));
    }
    let r = glam::DMat3::from_euler(
        glam::EulerRot::ZYX,
        v[5].to_radians(),
        v[4].to_radians(),
        v[3].to_radians(),
    );
    let m = DMat4::from(DAffine3::from_mat3_translation(
        r,
        DVec3::new(v[0], v[1], v[2]),
    ));
    Ok(crate::job::row_major(&m).to_vec())
}

/// `[x, y, z, rx, ry, rz]` (mm, degrees; see [`pose_from_xyz_rpy`]) of a pose given as 16
/// numbers row-major, checked to be rigid.
#[wasm_bindgen(js_name = xyzRpyOfPose)]
pub fn xyz_rpy_of_pose(v: &[f64]) -> Result<Vec<f64>, JsValue> {
    let m = DAffine3::from_mat4(crate::job::pose_from_row_major(v, ROBOT)?);
    let (rz, ry, rx) = glam::DQuat::from_mat3(&m.matrix3).to_euler(glam::EulerRot::ZYX);
    let t = m.translation;
    Ok(vec![
        t.x,
        t.y,
        t.z,
        rx.to_degrees(),
        ry.to_degrees(),
        rz.to_degrees(),
    ])
}

/// One placement for the page ([`Session::place`], [`Session::place_by_points`]).
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlacementOut {
    /// CAD frame to robot frame, column-major.
    robot_from_cad: Vec<f64>,
    fitness: f64,
    rmse_mm: f64,
    see_through: f64,
    /// How far this placement puts the weld points (the CAD box's corners without points)
    /// from where the best one does, largest, mm (0 for the best).
    weld_shift_mm: f64,
}

/// The result of [`Session::place`].
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlacedOut {
    /// "placed" or "ambiguous".
    result: &'static str,
    #[serde(flatten)]
    best: PlacementOut,
    candidates: usize,
    /// Ambiguous: the other placements within the margin, best first.
    competing: Vec<PlacementOut>,
}

/// One step of [`Session::place`] as the page sees it.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlaceProgress {
    kind: &'static str,
    done: usize,
    total: usize,
    stage: &'static str,
}

fn placement_out(p: &Placement, best: &DAffine3, marks: &[DVec3]) -> PlacementOut {
    let weld_shift_mm = marks
        .iter()
        .map(|m| (p.robot_from_cad.transform_point3(*m) - best.transform_point3(*m)).length())
        .fold(0.0, f64::max);
    PlacementOut {
        robot_from_cad: cols(&p.robot_from_cad),
        fitness: p.fitness,
        rmse_mm: p.rmse_mm,
        see_through: p.see_through,
        weld_shift_mm,
    }
}

/// The weld points (CAD frame) of the page's points: none for an empty array of clicks, else
/// tagged as [`Session::register`] tags them.
fn weld_points(pipeline: &Pipeline<'_>, cad: &Cad, points: JsValue) -> Result<Vec<DVec3>, JsValue> {
    if js_sys::Array::is_array(&points) && js_sys::Array::from(&points).length() == 0 {
        return Ok(Vec::new());
    }
    let control = match parse_points(points)? {
        Points::Clicks(clicks) => pipeline.tag(cad, &clicks, TAPS, &mut NoHooks)?,
        Points::Seams(seams) => pipeline.tag_seams(cad, &seams, SEAMS, &mut NoHooks)?,
    };
    Ok(control.iter().map(|c| c.p2).collect())
}

#[wasm_bindgen]
impl Session {
    /// Places the CAD on the scan with no initial pose (issue 17; [`crate::placement::place`]):
    /// `points` are the job's points (an array of clicks, possibly empty, or `{seams}`; their
    /// weld points tell placements apart, the CAD box's corners when there are none), `view` the
    /// job's view (robot frame; the CAD's visibility at each candidate is computed from it on
    /// the CPU, as the CLI does). Runs one candidate at a time: after the candidates are made,
    /// after each is refined by ICP and before the leaders' final fit it calls
    /// `on_step({kind: "place", done, total, stage})` and waits for the value it returns (a
    /// promise is awaited); `false` cancels (rejects with "cancelled"). Resolves to `{result:
    /// "placed" | "ambiguous", robotFromCad (column-major), fitness, rmseMm, seeThrough,
    /// candidates, competing: [{robotFromCad, fitness, rmseMm, seeThrough, weldShiftMm}]}`
    /// (`competing` empty when placed). A scan that shows too little, or no fit, rejects with
    /// the core's message naming what to scan. The session's pose is not changed: the page
    /// moves the CAD.
    pub fn place(
        &self,
        points: JsValue,
        view: JsValue,
        on_step: js_sys::Function,
    ) -> Result<Promise, JsValue> {
        let view = parse_view(view)?;
        let (cad, scan, config, generation) = {
            let mut s = self.state.borrow_mut();
            (s.cad()?, s.scan()?, s.config.clone(), s.generation)
        };
        let welds = weld_points(&Pipeline::new(&config), &cad, points)?;
        let state = self.state.clone();
        Ok(future_to_promise(async move {
            let pipeline = Pipeline::new(&config);
            let settings = PlacementConfig::default();
            let mut placer = Placer::new(&pipeline, &cad, &scan, &view, &welds, &settings)?;
            let candidates = placer.candidates();
            let ask = |progress: PlaceProgress| {
                let on_step = on_step.clone();
                async move {
                    let answer = on_step.call1(&JsValue::NULL, &to_js(&progress)?)?;
                    let answer = JsFuture::from(Promise::resolve(&answer)).await?;
                    if answer.as_bool() == Some(false) {
                        return Err(JsValue::from(Error::Cancelled));
                    }
                    Ok::<_, JsValue>(())
                }
            };
            let mut last = PlaceProgress {
                kind: "place",
                done: 0,
                total: placer.total(),
                stage: "candidates",
            };
            loop {
                ask(PlaceProgress { ..last }).await?;
                match placer.step() {
                    Some(p) => {
                        last = PlaceProgress {
                            kind: "place",
                            done: p.done,
                            total: p.total,
                            stage: p.stage,
                        }
                    }
                    None => break,
                }
            }
            ask(PlaceProgress {
                stage: "leaders",
                ..last
            })
            .await?;
            let placed = placer.finish()?;
            if state.borrow().generation != generation {
                return Err(Error::Sequence(Sequence::FilesChanged).into());
            }
            let marks = crate::placement::marks(&cad, &welds);
            let out = match &placed {
                Placed::Placed { placement, .. } => PlacedOut {
                    result: "placed",
                    best: placement_out(placement, &placement.robot_from_cad, &marks),
                    candidates,
                    competing: Vec::new(),
                },
                Placed::Ambiguous { best, competing } => PlacedOut {
                    result: "ambiguous",
                    best: placement_out(best, &best.robot_from_cad, &marks),
                    candidates,
                    competing: competing
                        .iter()
                        .map(|p| placement_out(p, &best.robot_from_cad, &marks))
                        .collect(),
                },
            };
            to_js(&out)
        }))
    }

    /// Places the CAD by three matching points ([`crate::placement::place_by_points`]):
    /// `cad_clicks`, three taps on the CAD (rays in the CAD frame, as [`Session::tag`] takes
    /// them), and `scan_clicks`, the three matching taps on the scan (rays in the robot frame);
    /// the core finds where each ray meets its surface, then Horn's closed form and ICP with
    /// the visibility from `view`. Returns `{robotFromCad (column-major), fitness, rmseMm,
    /// seeThrough}`; rejects when a tap misses, the points are on one line or do not match, or
    /// the result does not fit.
    #[wasm_bindgen(js_name = placeByPoints)]
    pub fn place_by_points(
        &self,
        cad_clicks: JsValue,
        scan_clicks: JsValue,
        view: JsValue,
    ) -> Result<JsValue, JsValue> {
        let view = parse_view(view)?;
        let cad_clicks = parse_clicks(cad_clicks)?;
        let scan_clicks = parse_clicks(scan_clicks)?;
        let (cad, scan, config) = {
            let mut s = self.state.borrow_mut();
            (s.cad()?, s.scan()?, s.config.clone())
        };
        let three = |points: Vec<DVec3>, which: &str| -> Result<[DVec3; 3], JsValue> {
            <[DVec3; 3]>::try_from(points)
                .map_err(|p| js_error(format!("tap three points on the {which}, not {}", p.len())))
        };
        let pipeline = Pipeline::new(&config);
        let on_cad = pipeline.tag(&cad, &cad_clicks, TAPS, &mut NoHooks)?;
        let on_scan = pipeline.tag_online(&scan, &scan_clicks, TAPS)?;
        let cad_points = three(on_cad.iter().map(|c| c.p2).collect(), "CAD")?;
        let scan_points = three(on_scan.iter().map(|c| c.p2).collect(), "scan")?;
        let placement = crate::placement::place_by_points(
            &pipeline,
            &cad,
            &scan,
            &view,
            cad_points,
            scan_points,
            &PlacementConfig::default(),
        )?;
        to_js(&placement_out(&placement, &placement.robot_from_cad, &[]))
    }
}
