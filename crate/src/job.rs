//! The inputs of a job: clicks, camera view, initial pose and settings, as the CLI and the
//! browser read and write them (JSON).
//!
//! Entry points: [`Job::from_json`] (the `--job` file), [`Clicks::from_json`],
//! [`View::from_json`], [`parse_pose`], [`Config::from_json`]. Every key of [`Config`] is
//! optional; missing keys take the defaults documented on each field.

use glam::{DMat4, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::io::Units;

/// One click: a ray from the camera through the tapped pixel (eq. 1, L(t) = S + c t).
///
/// In CAD coordinates when a CAD model is loaded; in robot (scan) coordinates in online mode.
/// `direction` does NOT need to be normalized.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Click {
    /// Ray origin S.
    pub origin: [f64; 3],
    /// Ray direction c.
    pub direction: [f64; 3],
}

impl Click {
    /// Origin as a vector.
    pub fn origin(&self) -> DVec3 {
        DVec3::from_array(self.origin)
    }
    /// Direction as a vector (not normalized).
    pub fn direction(&self) -> DVec3 {
        DVec3::from_array(self.direction)
    }
}

/// The clicks file: `{"clicks": [...]}`, in path order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clicks {
    /// The clicks in path order.
    pub clicks: Vec<Click>,
}

impl Clicks {
    /// Parses a clicks file.
    pub fn from_json(text: &str, file: &str) -> Result<Clicks> {
        let clicks: Clicks = from_json(text, file)?;
        check_clicks(&clicks.clicks, file)?;
        Ok(clicks)
    }
}

/// Checks that every click is a usable ray (finite, non-zero direction); `file` names them.
pub fn check_clicks(clicks: &[Click], file: &str) -> Result<()> {
    for (i, c) in clicks.iter().enumerate() {
        let finite = c.origin.iter().chain(&c.direction).all(|v| v.is_finite());
        if !finite || c.direction().length_squared() < 1e-24 {
            return Err(Error::Json {
                file: file.into(),
                location: None,
                fault: format!("click {i} has no usable ray: origin and direction must be finite and the direction non-zero"),
            });
        }
    }
    Ok(())
}

/// One point pair of a placement by points ([`crate::placement::place_by_points`]): a point on
/// the CAD (CAD frame) and the matching point on the scan (robot frame), mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointPair {
    /// The point on the CAD model, CAD frame, mm.
    pub cad: [f64; 3],
    /// The matching point on the scan, robot frame, mm.
    pub scan: [f64; 3],
}

/// The point pairs file of `weldpath plan --pairs`: `{"pairs": [{"cad": [x,y,z], "scan":
/// [x,y,z]}, ...]}`, three or more.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pairs {
    /// The pairs, in any order.
    pub pairs: Vec<PointPair>,
}

impl Pairs {
    /// Parses a point pairs file and checks it ([`check_pairs`]).
    pub fn from_json(text: &str, file: &str) -> Result<Pairs> {
        let pairs: Pairs = from_json(text, file)?;
        check_pairs(&pairs.pairs, file)?;
        Ok(pairs)
    }
}

/// Checks point pairs: at least three, every coordinate finite; `file` names them.
pub fn check_pairs(pairs: &[PointPair], file: &str) -> Result<()> {
    let fault = |fault: String| Error::Json {
        file: file.into(),
        location: None,
        fault,
    };
    if pairs.len() < 3 {
        return Err(fault(format!(
            "{} point pair(s) given, a placement by points needs three or more: tap three points spread over the part on the CAD and the same three on the scan",
            pairs.len()
        )));
    }
    for (i, p) in pairs.iter().enumerate() {
        if !p.cad.iter().chain(&p.scan).all(|v| v.is_finite()) {
            return Err(fault(format!(
                "pair {} has a coordinate that is not a finite number",
                i + 1
            )));
        }
    }
    Ok(())
}

/// The three pairs of `pairs` whose CAD points span the largest triangle (the first such triple
/// in index order): the start of a placement by more than three points. `None` for fewer than
/// three pairs.
pub fn widest_triple(pairs: &[PointPair]) -> Option<[usize; 3]> {
    let p: Vec<DVec3> = pairs.iter().map(|p| DVec3::from_array(p.cad)).collect();
    let mut best: Option<(f64, [usize; 3])> = None;
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            for c in b + 1..p.len() {
                let area = (p[b] - p[a]).cross(p[c] - p[a]).length();
                if best.is_none_or(|(top, _)| area > top) {
                    best = Some((area, [a, b, c]));
                }
            }
        }
    }
    best.map(|(_, triple)| triple)
}

/// How the CAD model is placed on the scan before registration when a job gives no
/// `initial_pose`: `"auto"`, automatically ([`crate::placement::place`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceMode {
    /// From the geometry alone.
    Auto,
}

/// A perspective camera in robot coordinates (the CAD placed at the initial pose is seen from
/// it). OpenGL conventions: right-handed, looking down -z in view space, depth 0 at `near`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    /// Camera position, mm.
    pub eye: [f64; 3],
    /// Point looked at, mm.
    pub target: [f64; 3],
    /// Up direction (not necessarily orthogonal to the view direction).
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Near clipping distance, mm.
    pub near: f64,
    /// Far clipping distance, mm.
    pub far: f64,
}

impl View {
    /// Parses a view file and checks its values.
    pub fn from_json(text: &str, file: &str) -> Result<View> {
        let view: View = from_json(text, file)?;
        view.check(file)?;
        Ok(view)
    }

    /// Checks the values (finite, positive sizes, near < far, eye != target).
    pub fn check(&self, file: &str) -> Result<()> {
        let bad = |fault: &str| {
            Err(Error::Json {
                file: file.into(),
                location: None,
                fault: format!("the view is unusable: {fault}"),
            })
        };
        let all = self.eye.iter().chain(&self.target).chain(&self.up);
        if !all.clone().all(|v| v.is_finite()) {
            return bad("eye, target and up must be finite numbers");
        }
        if !(self.fov_y_deg > 0.5 && self.fov_y_deg < 179.0) {
            return bad("fov_y_deg must be between 0.5 and 179 degrees");
        }
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            return bad("width and height must be between 1 and 8192 pixels");
        }
        if !(self.near > 0.0 && self.far > self.near && self.far.is_finite()) {
            return bad("near must be positive and far larger than near");
        }
        let forward = DVec3::from_array(self.target) - DVec3::from_array(self.eye);
        if forward.length() < 1e-9 || forward.cross(DVec3::from_array(self.up)).length() < 1e-9 {
            return bad("eye and target must differ and up must not be along the view direction");
        }
        Ok(())
    }

    /// `view_from_robot`: the camera's view matrix.
    pub fn view_from_robot(&self) -> DMat4 {
        glam::dcamera::rh::view::look_at_mat4(
            DVec3::from_array(self.eye),
            DVec3::from_array(self.target),
            DVec3::from_array(self.up),
        )
    }

    /// `clip_from_view`: OpenGL perspective (clip z in [-w, w]).
    pub fn clip_from_view(&self) -> DMat4 {
        glam::dcamera::rh::proj::opengl::perspective(
            self.fov_y_deg.to_radians(),
            self.width as f64 / self.height as f64,
            self.near,
            self.far,
        )
    }

    /// `clip_from_robot` = projection * view: the view-projection matrix the browser uses.
    pub fn clip_from_robot(&self) -> DMat4 {
        self.clip_from_view() * self.view_from_robot()
    }

    /// The unit direction the camera looks along.
    pub fn forward(&self) -> DVec3 {
        (DVec3::from_array(self.target) - DVec3::from_array(self.eye)).normalize_or_zero()
    }
}

/// Parses a 4x4 row-major matrix: either a bare array of 16 numbers or `{"matrix": [...]}`
/// (also accepted: an array of 4 rows of 4). Returns `robot_from_cad`. The last row must be
/// 0 0 0 1 and the 3x3 part a rotation (orthonormal, det +1, within 1e-3).
pub fn parse_pose(text: &str, file: &str) -> Result<DMat4> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum PoseJson {
        Flat(Vec<f64>),
        Rows(Vec<Vec<f64>>),
        Object { matrix: Vec<f64> },
        ObjectRows { matrix: Vec<Vec<f64>> },
    }
    let pose: PoseJson = from_json(text, file)?;
    let flat = match pose {
        PoseJson::Flat(v) | PoseJson::Object { matrix: v } => v,
        PoseJson::Rows(r) | PoseJson::ObjectRows { matrix: r } => r.concat(),
    };
    pose_from_row_major(&flat, file)
}

/// Builds `robot_from_cad` from 16 row-major numbers, checking it is a rigid transform.
pub fn pose_from_row_major(v: &[f64], file: &str) -> Result<DMat4> {
    let bad = |fault: String| Error::Json {
        file: file.into(),
        location: None,
        fault,
    };
    if v.len() != 16 {
        return Err(bad(format!(
            "a pose needs 16 numbers (a 4x4 matrix, row by row), found {}",
            v.len()
        )));
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(bad("the pose has a number that is not finite".into()));
    }
    let m = DMat4::from_cols_array(&[
        v[0], v[4], v[8], v[12], v[1], v[5], v[9], v[13], v[2], v[6], v[10], v[14], v[3], v[7],
        v[11], v[15],
    ]);
    let last = [v[12], v[13], v[14], v[15]];
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-9 {
        return Err(bad("the pose's last row must be 0 0 0 1".into()));
    }
    let r = glam::DMat3::from_mat4(m);
    let err = (r.transpose() * r - glam::DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0_f64, |a, x| a.max(x.abs()));
    if err > 1e-3 || r.determinant() < 0.0 {
        return Err(bad(
            "the pose's 3x3 part is not a rotation (it must be orthonormal with determinant +1; scaling and mirroring are not allowed)".into(),
        ));
    }
    Ok(m)
}

/// Row-major numbers of a matrix.
pub fn row_major(m: &DMat4) -> [f64; 16] {
    m.transpose().to_cols_array()
}

/// GO / NO-GO thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Thresholds {
    /// Largest global RMSE for GO, mm (default 0.5).
    pub global_mm: f64,
    /// Largest local RMSE for GO, mm (default 0.5).
    pub local_mm: f64,
    /// Smallest overlap (fraction of visible CAD samples covered by the scan) for GO
    /// (default 0.1).
    pub min_overlap: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            global_mm: 0.5,
            local_mm: 0.5,
            min_overlap: 0.1,
        }
    }
}

/// How the approach point p1 is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ApproachMode {
    /// The click ray's entry into the CAD's bounding box (the paper's rule).
    #[default]
    Bbox,
    /// `standoff_mm` back from the weld point along the click ray.
    Standoff,
}

/// Approach point settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Approach {
    /// `"bbox"` (default) or `"standoff"`.
    pub mode: ApproachMode,
    /// Standoff distance for `"standoff"`, mm (default 50).
    pub standoff_mm: f64,
}

impl Default for Approach {
    fn default() -> Self {
        Approach {
            mode: ApproachMode::Bbox,
            standoff_mm: 50.0,
        }
    }
}

/// The ICP error metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IcpMethod {
    /// Closed-form point-to-point least squares (eq. 10).
    PointToPoint,
    /// Linearised point-to-plane least squares (the default: converges in fewer iterations).
    #[default]
    PointToPlane,
}

impl IcpMethod {
    /// The name written into the XML.
    pub fn name(self) -> &'static str {
        match self {
            IcpMethod::PointToPoint => "point_to_point",
            IcpMethod::PointToPlane => "point_to_plane",
        }
    }
}

/// Which way correspondences are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Matching {
    /// Each scan point to the nearest visible CAD sample, on the CAD's exact normals (default):
    /// every scan point has a true partner on the visible CAD, so the partial scan's borders
    /// cause no bias.
    #[default]
    ScanToCad,
    /// Each visible CAD sample to the nearest scan point (the paper's eq. 8).
    CadToScan,
}

/// ICP settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcpConfig {
    /// Error metric (default point_to_plane).
    pub method: IcpMethod,
    /// Correspondence direction (default scan_to_cad).
    pub matching: Matching,
    /// Iteration limit (default 60).
    pub max_iterations: usize,
    /// Stop when an update moves no point of the part by more than this, mm (default 1e-4).
    pub tolerance_mm: f64,
    /// Correspondences farther than this are rejected at the start, mm (default 25); the
    /// distance then shrinks with the fit, down to `min_correspondence_mm`.
    pub max_correspondence_mm: f64,
    /// Floor of the shrinking rejection distance, mm (default 0.5).
    pub min_correspondence_mm: f64,
    /// At most this many scan points take part (a spatially even subsample), default 20000.
    pub max_points: usize,
}

impl Default for IcpConfig {
    fn default() -> Self {
        IcpConfig {
            method: IcpMethod::PointToPlane,
            matching: Matching::ScanToCad,
            max_iterations: 60,
            tolerance_mm: 1e-4,
            max_correspondence_mm: 25.0,
            min_correspondence_mm: 0.5,
            max_points: 20_000,
        }
    }
}

/// Visibility settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisibilityConfig {
    /// A sample is visible when it is at most this far behind the depth buffer's surface, mm
    /// (default 1).
    pub tolerance_mm: f64,
}

impl Default for VisibilityConfig {
    fn default() -> Self {
        VisibilityConfig { tolerance_mm: 1.0 }
    }
}

/// Translation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TranslationConfig {
    /// Radius of the scan neighbourhood fitted around the ray's hit, mm (default 3).
    pub radius_mm: f64,
}

impl Default for TranslationConfig {
    fn default() -> Self {
        TranslationConfig { radius_mm: 3.0 }
    }
}

/// Trust checks on a registration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChecksConfig {
    /// Perturbed starts registered again to test that the result is repeatable (default 4;
    /// 0 turns the check off).
    pub starts: usize,
    /// Rotation of each perturbed start, degrees (default 3).
    pub start_deg: f64,
    /// Translation of each perturbed start, mm (default 3).
    pub start_mm: f64,
}

impl Default for ChecksConfig {
    fn default() -> Self {
        ChecksConfig {
            starts: 4,
            start_deg: 3.0,
            start_mm: 3.0,
        }
    }
}

/// File units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnitsConfig {
    /// Units of the CAD file (default mm).
    pub cad: Units,
    /// Units of the scan file (default mm).
    pub scan: Units,
}

/// RAPID export settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RapidConfig {
    /// Tool data name (default tool0).
    pub tool: String,
    /// Work object name (default wobj0).
    pub wobj: String,
    /// Speed data name (default v100).
    pub speed: String,
    /// Zone data name (default fine).
    pub zone: String,
    /// Seam programs weld with `ArcLStart` / `ArcL` / `ArcLEnd` (RobotWare Arc) rather than
    /// `MoveL` (default false).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub arc: bool,
    /// Seam data name for the arc instructions (default seam1).
    #[serde(skip_serializing_if = "is_seam1")]
    pub seamdata: String,
    /// Weld data name for the arc instructions (default weld1).
    #[serde(skip_serializing_if = "is_weld1")]
    pub welddata: String,
}

fn is_seam1(s: &str) -> bool {
    s == "seam1"
}

fn is_weld1(s: &str) -> bool {
    s == "weld1"
}

impl Default for RapidConfig {
    fn default() -> Self {
        RapidConfig {
            tool: "tool0".into(),
            wobj: "wobj0".into(),
            speed: "v100".into(),
            zone: "fine".into(),
            arc: false,
            seamdata: "seam1".into(),
            welddata: "weld1".into(),
        }
    }
}

/// Robot program settings for the KRL, Fanuc, URScript and INFORM writers
/// ([`crate::export::program`]); RAPID keeps its own section ([`RapidConfig`]).
///
/// Frame numbers name the frame the controller holds for weldpath's output frame (the robot
/// frame, or the base frame when `robot_from_base` is given): the program's coordinates are
/// written in that frame, so the controller's frame of that number must be set to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProgramsConfig {
    /// Tool number: KRL `TOOL_DATA[n]`, Fanuc `UT`, INFORM `///TOOL` (default 1).
    pub tool: u32,
    /// Base / user frame number: KRL `BASE_DATA[n]` (0: `$NULLFRAME`), Fanuc `UF` (0: world),
    /// INFORM `///USER n` (0: the robot or base frame itself) (default 0).
    pub frame: u32,
    /// Speed of the welding moves, mm/s (default 10).
    pub weld_speed_mm_s: f64,
    /// Speed of the linear moves onto and off the seam, mm/s (default 100).
    pub travel_speed_mm_s: f64,
    /// Speed of the joint move to each seam's approach, percent of the maximum (default 20).
    pub joint_speed_percent: f64,
    /// Write the arc on / off lines below around each seam's weld (default false: a dry run
    /// along the path).
    pub arc: bool,
    /// KRL: the line that starts the arc (default `$OUT[1]=TRUE`).
    pub krl_arc_on: String,
    /// KRL: the line that ends the arc (default `$OUT[1]=FALSE`).
    pub krl_arc_off: String,
    /// Fanuc: the arc start instruction (default `Arc Start[1]`).
    pub fanuc_arc_start: String,
    /// Fanuc: the arc end instruction (default `Arc End[1]`).
    pub fanuc_arc_end: String,
    /// Fanuc: `CNT` value for the weld points between the first and the last (default none:
    /// `FINE` everywhere).
    pub fanuc_cnt: Option<u32>,
    /// INFORM: the arc start instruction (default `ARCON ASF#(1)`).
    pub jbi_arcon: String,
    /// INFORM: the arc end instruction (default `ARCOF AEF#(1)`).
    pub jbi_arcof: String,
    /// URScript: the digital output that switches the arc (default 0).
    pub ur_arc_output: u32,
    /// URScript: the TCP on the flange, x y z in mm and a rotation vector in radians (default
    /// zeros: the flange).
    pub ur_tcp: [f64; 6],
    /// URScript: tool acceleration of `movel`, m/s² (default 1.2).
    pub ur_acceleration_m_s2: f64,
}

impl Default for ProgramsConfig {
    fn default() -> Self {
        ProgramsConfig {
            tool: 1,
            frame: 0,
            weld_speed_mm_s: 10.0,
            travel_speed_mm_s: 100.0,
            joint_speed_percent: 20.0,
            arc: false,
            krl_arc_on: "$OUT[1]=TRUE".into(),
            krl_arc_off: "$OUT[1]=FALSE".into(),
            fanuc_arc_start: "Arc Start[1]".into(),
            fanuc_arc_end: "Arc End[1]".into(),
            fanuc_cnt: None,
            jbi_arcon: "ARCON ASF#(1)".into(),
            jbi_arcof: "ARCOF AEF#(1)".into(),
            ur_arc_output: 0,
            ur_tcp: [0.0; 6],
            ur_acceleration_m_s2: 1.2,
        }
    }
}

impl ProgramsConfig {
    fn is_default(&self) -> bool {
        *self == ProgramsConfig::default()
    }

    /// Checks the speeds, the numbers and the template lines (one line each).
    fn check(&self, file: &str) -> Result<()> {
        let fault = |fault: String| Error::Json {
            file: file.into(),
            location: None,
            fault,
        };
        let ranges = [
            (
                "programs.weld_speed_mm_s",
                self.weld_speed_mm_s,
                0.1,
                5000.0,
            ),
            (
                "programs.travel_speed_mm_s",
                self.travel_speed_mm_s,
                0.1,
                5000.0,
            ),
            (
                "programs.joint_speed_percent",
                self.joint_speed_percent,
                0.1,
                100.0,
            ),
            (
                "programs.ur_acceleration_m_s2",
                self.ur_acceleration_m_s2,
                0.01,
                100.0,
            ),
        ];
        for (name, value, lo, hi) in ranges {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(fault(format!(
                    "{name} = {value} is out of range ({lo} to {hi})"
                )));
            }
        }
        if self.tool > 999 || self.frame > 999 {
            return Err(fault(format!(
                "programs.tool = {} and programs.frame = {} must be 0 to 999",
                self.tool, self.frame
            )));
        }
        if self.fanuc_cnt.is_some_and(|c| c > 100) {
            return Err(fault(
                "programs.fanuc_cnt must be 0 to 100 (Fanuc's CNT range)".into(),
            ));
        }
        if self.ur_arc_output > 7 {
            return Err(fault(
                "programs.ur_arc_output must be 0 to 7 (a UR standard digital output)".into(),
            ));
        }
        if !self.ur_tcp.iter().all(|v| v.is_finite()) {
            return Err(fault(
                "programs.ur_tcp holds a number that is not finite".into(),
            ));
        }
        let lines = [
            ("programs.krl_arc_on", &self.krl_arc_on),
            ("programs.krl_arc_off", &self.krl_arc_off),
            ("programs.fanuc_arc_start", &self.fanuc_arc_start),
            ("programs.fanuc_arc_end", &self.fanuc_arc_end),
            ("programs.jbi_arcon", &self.jbi_arcon),
            ("programs.jbi_arcof", &self.jbi_arcof),
        ];
        for (name, line) in lines {
            if line.trim().is_empty() || line.chars().any(|c| c.is_control()) || line.len() > 200 {
                return Err(fault(format!(
                    "{name} must be one line of text (1 to 200 characters, no line breaks)"
                )));
            }
        }
        Ok(())
    }
}

/// How a job's seams are checked against the scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeamMode {
    /// The paper's: the part must match its CAD model; the global and local checks gate.
    #[default]
    Verify,
    /// The part may differ from its CAD model locally (a leaning web, a gap): the path
    /// follows the real seam, gated by the seam fits; the registration's trust checks still
    /// gate.
    Adapt,
}

/// Seam settings: following edges, and finding the seam on the scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SeamConfig {
    /// `"verify"` (default) or `"adapt"`.
    pub mode: SeamMode,
    /// Distance between the samples of a followed seam, mm (default 5).
    pub step_mm: f64,
    /// A concave edge is a seam when its opening is below 180° by more than this, degrees
    /// (default 15).
    pub min_concavity_deg: f64,
    /// A tap must lie within this distance of the seam it picks, mm (default 20).
    pub reach_mm: f64,
    /// Radius of the scan neighbourhood fitted around each seam point, mm (default 8).
    pub fit_radius_mm: f64,
    /// Adapt mode: largest move of a seam point onto the real seam, mm (default 3).
    pub max_correction_mm: f64,
    /// Adapt mode: largest RMS residual of a face's fit, mm (default 0.15).
    pub max_residual_mm: f64,
    /// Adapt mode: largest change of the correction between neighbouring seam points, mm
    /// (default 0.5).
    pub max_jump_mm: f64,
}

impl Default for SeamConfig {
    fn default() -> Self {
        SeamConfig {
            mode: SeamMode::Verify,
            step_mm: 5.0,
            min_concavity_deg: 15.0,
            reach_mm: 20.0,
            fit_radius_mm: 8.0,
            max_correction_mm: 3.0,
            max_residual_mm: 0.15,
            max_jump_mm: 0.5,
        }
    }
}

impl SeamConfig {
    fn is_default(&self) -> bool {
        *self == SeamConfig::default()
    }
}

/// One seam of a job: a name, its points (tapped one by one, or an edge followed between two
/// taps) and its torch angles. Taps are rays in CAD coordinates, like clicks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeamSpec {
    /// The seam's name (what programs and reports call it).
    pub name: String,
    /// Tapped points in welding order (a seam of tapped points; eqs. 4-5 frames).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clicks: Vec<Click>,
    /// The taps at the seam's start and end: the seam follows the CAD's edge between them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub follow: Option<[Click; 2]>,
    /// The torch's work, travel and roll angles (followed seams).
    #[serde(default)]
    pub torch: crate::seam::TorchAngles,
}

/// Longest seam name, characters.
pub const MAX_SEAM_NAME: usize = 64;

/// Checks a job's seams: a name each (unique), taps or a followed edge (not both), angles in
/// range.
pub fn check_seams(seams: &[SeamSpec], file: &str) -> Result<()> {
    let bad = |fault: String| Error::Json {
        file: file.into(),
        location: None,
        fault,
    };
    for (i, s) in seams.iter().enumerate() {
        let n = i + 1;
        let name = s.name.trim();
        if name.is_empty() || name.chars().count() > MAX_SEAM_NAME {
            return Err(bad(format!(
                "seam {n} needs a name of 1 to {MAX_SEAM_NAME} characters"
            )));
        }
        if seams[..i].iter().any(|o| o.name.trim() == name) {
            return Err(bad(format!(
                "two seams are called '{name}': name each seam once"
            )));
        }
        match (&s.follow, s.clicks.is_empty()) {
            (Some(_), false) => {
                return Err(bad(format!(
                    "seam '{name}' has both tapped points and an edge to follow: give one"
                )))
            }
            (None, true) => {
                return Err(bad(format!(
                    "seam '{name}' has no points: tap its points, or its two ends to follow an edge"
                )))
            }
            (Some(ends), true) => check_clicks(ends, file)?,
            (None, false) => check_clicks(&s.clicks, file)?,
        }
        // The angles by the one rule (TorchAngles::check): the work angle against a flat
        // opening here, against the seam's own when it is found and on the scan.
        s.torch
            .check(name, std::f64::consts::PI)
            .map_err(|e| bad(e.to_string()))?;
    }
    Ok(())
}

/// Every option of a job; each key optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// GO / NO-GO thresholds.
    pub thresholds: Thresholds,
    /// Approach point rule.
    pub approach: Approach,
    /// ICP settings.
    pub icp: IcpConfig,
    /// Number of area-uniform samples of the visible CAD surface (default 20000).
    pub samples: usize,
    /// A visible CAD sample is inside the scan's coverage when a scan point is within this
    /// distance, mm (default 5).
    pub coverage_mm: f64,
    /// Visibility settings.
    pub visibility: VisibilityConfig,
    /// Translation settings.
    pub translation: TranslationConfig,
    /// Trust checks (repeatability from perturbed starts).
    pub checks: ChecksConfig,
    /// File units.
    pub units: UnitsConfig,
    /// RAPID settings.
    pub rapid: RapidConfig,
    /// Seam settings (left out of a written job when all are defaults).
    #[serde(skip_serializing_if = "SeamConfig::is_default")]
    pub seams: SeamConfig,
    /// Robot program settings (left out of a written job when all are defaults).
    #[serde(skip_serializing_if = "ProgramsConfig::is_default")]
    pub programs: ProgramsConfig,
    /// The robot and its cell (step 6: reach, limits, configuration); none by default, and
    /// then no robot check runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<crate::robot::RobotConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            thresholds: Thresholds::default(),
            approach: Approach::default(),
            icp: IcpConfig::default(),
            samples: 20_000,
            coverage_mm: 5.0,
            visibility: VisibilityConfig::default(),
            translation: TranslationConfig::default(),
            checks: ChecksConfig::default(),
            units: UnitsConfig::default(),
            rapid: RapidConfig::default(),
            seams: SeamConfig::default(),
            programs: ProgramsConfig::default(),
            robot: None,
        }
    }
}

impl Config {
    /// Parses a config file and checks its values.
    pub fn from_json(text: &str, file: &str) -> Result<Config> {
        let config: Config = from_json(text, file)?;
        config.check(file)?;
        Ok(config)
    }

    /// Checks that every number is in its range.
    pub fn check(&self, file: &str) -> Result<()> {
        let checks: [(&str, f64, f64, f64); 19] = [
            ("seams.step_mm", self.seams.step_mm, 0.1, 1000.0),
            (
                "seams.min_concavity_deg",
                self.seams.min_concavity_deg,
                1.0,
                90.0,
            ),
            ("seams.reach_mm", self.seams.reach_mm, 0.1, 1000.0),
            ("seams.fit_radius_mm", self.seams.fit_radius_mm, 0.5, 100.0),
            (
                "seams.max_correction_mm",
                self.seams.max_correction_mm,
                0.0,
                100.0,
            ),
            (
                "seams.max_residual_mm",
                self.seams.max_residual_mm,
                0.0,
                10.0,
            ),
            ("seams.max_jump_mm", self.seams.max_jump_mm, 0.0, 100.0),
            ("checks.start_deg", self.checks.start_deg, 0.0, 45.0),
            ("checks.start_mm", self.checks.start_mm, 0.0, 1000.0),
            ("thresholds.global_mm", self.thresholds.global_mm, 0.0, 1e6),
            ("thresholds.local_mm", self.thresholds.local_mm, 0.0, 1e6),
            (
                "thresholds.min_overlap",
                self.thresholds.min_overlap,
                0.0,
                1.0,
            ),
            ("approach.standoff_mm", self.approach.standoff_mm, 1e-3, 1e6),
            (
                "icp.max_correspondence_mm",
                self.icp.max_correspondence_mm,
                1e-3,
                1e6,
            ),
            (
                "icp.min_correspondence_mm",
                self.icp.min_correspondence_mm,
                1e-3,
                1e6,
            ),
            ("icp.tolerance_mm", self.icp.tolerance_mm, 0.0, 1e3),
            ("coverage_mm", self.coverage_mm, 1e-3, 1e6),
            (
                "visibility.tolerance_mm",
                self.visibility.tolerance_mm,
                0.0,
                1e6,
            ),
            (
                "translation.radius_mm",
                self.translation.radius_mm,
                1e-2,
                1e3,
            ),
        ];
        for (name, value, lo, hi) in checks {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(Error::Json {
                    file: file.into(),
                    location: None,
                    fault: format!("{name} = {value} is out of range ({lo} to {hi})"),
                });
            }
        }
        let counts = [
            ("samples", self.samples, 100, 5_000_000),
            ("icp.max_iterations", self.icp.max_iterations, 1, 10_000),
            ("icp.max_points", self.icp.max_points, 100, 10_000_000),
            ("checks.starts", self.checks.starts, 0, 32),
        ];
        for (name, value, lo, hi) in counts {
            if value < lo || value > hi {
                return Err(Error::Json {
                    file: file.into(),
                    location: None,
                    fault: format!("{name} = {value} is out of range ({lo} to {hi})"),
                });
            }
        }
        if let Some(robot) = &self.robot {
            robot.cell(file)?;
        }
        self.programs.check(file)
    }
}

/// The job file: `{"weldpath_job": 1, "clicks": [...], "view": {...}, "initial_pose": [16],
/// "config": {...}}`; every key but `weldpath_job` optional. Instead of `initial_pose` a job may
/// say how the CAD is placed: `"place": "auto"` or `"pairs": [{"cad": [x,y,z], "scan":
/// [x,y,z]}, ...]` (at most one of the three).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// Format version, 1.
    pub weldpath_job: u32,
    /// Clicks in path order (CAD coordinates; robot coordinates in online mode): one seam of
    /// tapped points. A job gives either `clicks` or `seams`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clicks: Vec<Click>,
    /// Seams in welding order (CAD coordinates).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seams: Vec<SeamSpec>,
    /// The camera, in robot coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<View>,
    /// `robot_from_cad` before registration, 16 numbers row-major.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_pose: Option<Vec<f64>>,
    /// Place the CAD model automatically instead of from `initial_pose` (`"auto"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place: Option<PlaceMode>,
    /// Place the CAD model by these point pairs (three or more) instead of from
    /// `initial_pose`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairs: Vec<PointPair>,
    /// Settings.
    #[serde(default)]
    pub config: Config,
}

impl Default for Job {
    fn default() -> Self {
        Job {
            weldpath_job: 1,
            clicks: Vec::new(),
            seams: Vec::new(),
            view: None,
            initial_pose: None,
            place: None,
            pairs: Vec::new(),
            config: Config::default(),
        }
    }
}

impl Job {
    /// Parses a job file and checks every part.
    pub fn from_json(text: &str, file: &str) -> Result<Job> {
        let job: Job = from_json(text, file)?;
        if job.weldpath_job != 1 {
            return Err(Error::Json {
                file: file.into(),
                location: None,
                fault: format!(
                    "weldpath_job is {}, this version reads job files of version 1",
                    job.weldpath_job
                ),
            });
        }
        check_clicks(&job.clicks, file)?;
        if !job.clicks.is_empty() && !job.seams.is_empty() {
            return Err(Error::Json {
                file: file.into(),
                location: None,
                fault: "the job has both clicks and seams: give the clicks as a seam".into(),
            });
        }
        check_seams(&job.seams, file)?;
        if let Some(v) = &job.view {
            v.check(file)?;
        }
        if let Some(p) = &job.initial_pose {
            pose_from_row_major(p, file)?;
        }
        let given: Vec<&str> = [
            ("initial_pose", job.initial_pose.is_some()),
            ("place", job.place.is_some()),
            ("pairs", !job.pairs.is_empty()),
        ]
        .iter()
        .filter(|(_, given)| *given)
        .map(|(key, _)| *key)
        .collect();
        if given.len() > 1 {
            return Err(Error::Json {
                file: file.into(),
                location: None,
                fault: format!(
                    "the job gives both {}: the part is placed one way, keep one",
                    given.join(" and ")
                ),
            });
        }
        if !job.pairs.is_empty() {
            check_pairs(&job.pairs, file)?;
        }
        job.config.check(file)?;
        Ok(job)
    }

    /// `robot_from_cad` before registration (identity when not given).
    pub fn initial_pose(&self, file: &str) -> Result<DMat4> {
        match &self.initial_pose {
            Some(p) => pose_from_row_major(p, file),
            None => Ok(DMat4::IDENTITY),
        }
    }

    /// The job as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Parses JSON into `T`, reporting serde's message with its line.
pub fn from_json<T: for<'de> Deserialize<'de>>(text: &str, file: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| Error::Json {
        file: file.into(),
        location: (e.line() > 0).then(|| Location::Line(e.line())),
        fault: format!("invalid JSON: {e}")
            .split(" at line ")
            .next()
            .unwrap_or("invalid JSON")
            .to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_config_takes_defaults() {
        let c = Config::from_json("{}", "c.json").expect("defaults");
        assert_eq!(c, Config::default());
        let c = Config::from_json(r#"{"thresholds": {"local_mm": 0.2}}"#, "c.json").expect("ok");
        assert_eq!(c.thresholds.local_mm, 0.2);
        assert_eq!(c.thresholds.global_mm, 0.5);
    }

    #[test]
    fn bad_json_names_file_and_line() {
        let e = Clicks::from_json("{\n \"clicks\": [\n {\"origin\": [1,2]}]}", "clicks.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("clicks.json") && e.contains("line 3"), "{e}");
    }

    #[test]
    fn pose_is_row_major_and_rigid() {
        let m = parse_pose("[1,0,0,5, 0,1,0,6, 0,0,1,7, 0,0,0,1]", "p.json").expect("pose");
        assert_eq!(m.w_axis.truncate(), DVec3::new(5.0, 6.0, 7.0));
        assert!(parse_pose("[2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]", "p.json").is_err());
        assert_eq!(row_major(&m)[3], 5.0);
    }

    #[test]
    fn job_round_trips() {
        let job = Job {
            clicks: vec![Click {
                origin: [0.0, 0.0, 100.0],
                direction: [0.0, 0.0, -1.0],
            }],
            ..Job::default()
        };
        let back = Job::from_json(&job.to_json(), "job.json").expect("parse");
        assert_eq!(back, job);
    }

    /// Issue 17: a job places its part by `initial_pose`, `"place": "auto"` or `"pairs"`, one
    /// of them; too few pairs are refused naming the file.
    #[test]
    fn job_places_its_part_one_way_issue_17() {
        let job = Job::from_json(r#"{"weldpath_job": 1, "place": "auto"}"#, "job.json").unwrap();
        assert_eq!(job.place, Some(PlaceMode::Auto));
        let pairs = r#"[{"cad": [0,0,0], "scan": [1,0,0]}, {"cad": [50,0,0], "scan": [51,0,0]},
            {"cad": [0,40,0], "scan": [1,40,0]}]"#;
        let job = Job::from_json(
            &format!(r#"{{"weldpath_job": 1, "pairs": {pairs}}}"#),
            "job.json",
        )
        .unwrap();
        assert_eq!(job.pairs.len(), 3);
        assert_eq!(Job::from_json(&job.to_json(), "job.json").unwrap(), job);
        let both = Job::from_json(
            r#"{"weldpath_job": 1, "place": "auto", "initial_pose": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}"#,
            "job.json",
        )
        .unwrap_err()
        .to_string();
        assert!(
            both.contains("initial_pose and place") && both.contains("job.json"),
            "{both}"
        );
        let two = Job::from_json(
            r#"{"weldpath_job": 1, "pairs": [{"cad": [0,0,0], "scan": [0,0,0]}, {"cad": [1,0,0], "scan": [1,0,0]}]}"#,
            "job.json",
        )
        .unwrap_err()
        .to_string();
        assert!(
            two.contains("2 point pair(s)") && two.contains("job.json"),
            "{two}"
        );
        assert!(Job::from_json(r#"{"weldpath_job": 1, "place": "manual"}"#, "job.json").is_err());
    }
}
