//! The one error type: every failure a user can cause, written for the person at the cell.
//!
//! Messages say what is wrong and what to do, with the file name last (ripgrep style). Input
//! problems never panic; they end up here.

use std::fmt;

/// Where in a file a fault was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// 1-based line of a text file.
    Line(usize),
    /// 0-based byte offset in a binary file.
    Byte(usize),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Byte(n) => write!(f, "byte {n}"),
        }
    }
}

fn at(location: &Option<Location>) -> String {
    location
        .as_ref()
        .map(|l| format!(" at {l}"))
        .unwrap_or_default()
}

/// "a" or "an" before a format's name as it is read aloud ("an STL file", "a PLY file").
fn article(what: &str) -> &'static str {
    match what.as_bytes().first() {
        Some(b'A' | b'E' | b'F' | b'H' | b'I' | b'L' | b'M' | b'N' | b'O' | b'R' | b'S' | b'X') => {
            "an"
        }
        _ => "a",
    }
}

/// Everything that can go wrong with the inputs of a job.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A geometry file could not be read: bad, truncated or unsupported content.
    #[error("cannot read {what}{}: {fault} — {file}", at(.location))]
    Parse {
        /// What the file was meant to be ("STL file", "PLY file", ...).
        what: &'static str,
        /// The file's name as the user gave it.
        file: String,
        /// Where in the file, when known.
        location: Option<Location>,
        /// What is wrong, in plain words.
        fault: String,
    },
    /// The file is not of the format its extension names at all (a text file renamed .stl):
    /// said as that, not as a damaged file of that format.
    #[error("this is not {} {what}: {fault} — {file}", article(.what))]
    NotFormat {
        /// What the extension says the file is ("STL file", ...).
        what: &'static str,
        /// The file's name as the user gave it.
        file: String,
        /// What the file starts with instead, in plain words.
        fault: String,
    },
    /// A STEP or IGES file could not be tessellated: the CAD engine (occt-import-js) is not
    /// installed, failed, took too long, or gave a damaged result.
    #[error("cannot read the CAD model: {fault} — {file}")]
    CadEngine {
        /// The file's name.
        file: String,
        /// What went wrong and what to do.
        fault: String,
    },
    /// A file could not be written from the data given (a scan with no points, a coordinate
    /// that is not a number, a resolution the format cannot store).
    #[error("cannot write {what}: {fault} — {file}")]
    Write {
        /// What the file was to be ("E57 file", ...).
        what: &'static str,
        /// The file's name.
        file: String,
        /// What is wrong, in plain words.
        fault: String,
    },
    /// The file's name has no extension weldpath knows.
    #[error(
        "unknown file type '{extension}': use STL, PLY, OBJ, GLB/glTF, STEP, IGES, XYZ/CSV/TXT, or for a scan E57 or PCD — {file}"
    )]
    UnknownFormat {
        /// The file's name.
        file: String,
        /// Its extension.
        extension: String,
    },
    /// The file was read but holds nothing usable (no triangles in a CAD model, no points in a
    /// scan).
    #[error("{fault} — {file}")]
    Empty {
        /// The file's name.
        file: String,
        /// What is missing.
        fault: String,
    },
    /// A JSON input (clicks, view, pose, config, job) is malformed or has a bad value.
    #[error("{fault}{} — {file}", at(.location))]
    Json {
        /// The file's name.
        file: String,
        /// Where in the file, when known.
        location: Option<Location>,
        /// What is wrong.
        fault: String,
    },
    /// A click's ray does not hit the CAD model (or the scan, in online mode).
    #[error("click {} does not hit the {target}: tap on the part itself — {file}", .index + 1)]
    ClickMissed {
        /// The clicks file's name.
        file: String,
        /// 0-based index of the click (the message counts from 1, as the point list does).
        index: usize,
        /// "CAD model" or "scan".
        target: &'static str,
    },
    /// Registration could not be carried out (too few visible points, no correspondences, or a
    /// scan that does not constrain the pose).
    #[error("registration failed: {0}")]
    Registration(RegistrationFailure),
    /// Automatic placement ([`crate::placement`]) could not place the CAD model on the scan.
    #[error("automatic placement failed: {fault} — {file}")]
    Placement {
        /// Why.
        fault: PlacementFailure,
        /// The scan's file name.
        file: String,
    },
    /// A stripe image could not be used: not a PNG, truncated, or not what the scanner's
    /// calibration describes.
    #[error("cannot read the stripe image: {fault} — {file}")]
    Image {
        /// The image file's name.
        file: String,
        /// What is wrong.
        fault: String,
    },
    /// A file's SHA-256 handed over by the caller (the browser hashes files with Web Crypto) is
    /// not a digest.
    #[error("the SHA-256 given for this file is not 64 hex digits ({given:?}): load the file again — {file}")]
    Digest {
        /// The file's name.
        file: String,
        /// What was given.
        given: String,
    },
    /// The CAD model placed at the initial pose shows (almost) nothing in the view's picture.
    #[error("the CAD model placed at the initial pose is not in the view's picture ({samples} visible samples): check the view and the initial pose — {file}")]
    NotInView {
        /// Visible samples.
        samples: usize,
        /// The view's file (or "the job's view").
        file: String,
    },
    /// A depth buffer handed over (the browser's GPU readback) does not fit the view.
    #[error("{fault}")]
    DepthBuffer {
        /// What is wrong.
        fault: String,
    },
    /// A step was asked for before what it needs (the browser's session).
    #[error("{0}")]
    Sequence(Sequence),
    /// Export was asked for on a NO-GO.
    #[error("NO-GO: nothing to export: {reasons}")]
    NothingToExport {
        /// The failed checks, as sentences joined by "; ".
        reasons: String,
    },
    /// The joint solutions given to a program writer do not match the path (one per path
    /// point: its approach, weld and retreat).
    #[error("the robot solutions do not match the path: {solutions} solved points for a path of {points} points; solve the path again — the {language} program")]
    SolutionsMismatch {
        /// The program's language.
        language: &'static str,
        /// Points of the path.
        points: usize,
        /// Solved points given.
        solutions: usize,
    },
    /// A target of the path is not a finite position with a unit orientation.
    #[error("path point {point} has a target that is not a finite position and orientation; plan the path again — the {language} program")]
    TargetNotFinite {
        /// The program's language.
        language: &'static str,
        /// 1-based path point.
        point: usize,
    },
    /// The robot's base pose given to a program writer is not a rotation and a translation.
    #[error("the robot's base pose (robot_from_base) is not a rotation and a translation (it scales, shears or mirrors): give the base's pose as measured — the {language} program")]
    BaseNotRigid {
        /// The program's language.
        language: &'static str,
    },
    /// A joint solution given to a program writer holds a value that is not a number.
    #[error("the robot solution of path point {point} holds a joint value that is not a finite number; solve the path again — the {language} program")]
    SolutionNotFinite {
        /// The program's language.
        language: &'static str,
        /// 1-based path point.
        point: usize,
    },
    /// The job was cancelled by the user.
    #[error("cancelled")]
    Cancelled,
    /// A registration result saved on this device was made from other inputs than the ones
    /// loaded now (another file, other settings, other points or placement).
    #[error("the saved result was not restored because {input} changed since it was made: register again — the saved result")]
    ResultStale {
        /// The input that differs ("the CAD model", "the scan", "the settings", "the points",
        /// "the placement", "the mode").
        input: &'static str,
    },
    /// A registration result saved on this device does not read back as it was written.
    #[error("the saved result is damaged ({fault}): register again — the saved result")]
    ResultDamaged {
        /// What is wrong with it.
        fault: String,
    },
    /// A `.gltf` keeps a buffer in a file beside it that was not given with it.
    #[error("buffer {index} is in the file '{uri}' beside the .gltf, which was not given: open both files together (drop or pick the .gltf with its .bin, or keep them in one folder) — {file}")]
    MissingBuffer {
        /// The `.gltf` file's name.
        file: String,
        /// The buffer's index in the file.
        index: usize,
        /// The buffer's URI, as the file gives it (percent-decoded).
        uri: String,
    },
    /// A `.gltf` refers to a buffer weldpath will not read: a web address, an absolute path or a
    /// path that leaves the `.gltf`'s folder.
    #[error("buffer {index} refers to '{uri}', {fault}: only files in the .gltf's own folder are read; export as .glb or put the buffer beside the .gltf — {file}")]
    ForbiddenBuffer {
        /// The `.gltf` file's name.
        file: String,
        /// The buffer's index in the file.
        index: usize,
        /// The buffer's URI, as the file gives it (shortened).
        uri: String,
        /// Why it is refused ("a web address", "an absolute path", ...).
        fault: &'static str,
    },
    /// Following an edge between two taps found no seam: no inner-corner edge near a tap, or
    /// no chain of them joining the two. The job is left unchanged.
    #[error("no seam found for '{seam}': {reason}")]
    SeamNotFound {
        /// The seam's name.
        seam: String,
        /// Why, with what to do.
        reason: String,
    },
    /// A seam's torch angle is out of its range.
    #[error("seam '{seam}': {field} is {value}, which is out of range: it must be {range}")]
    AngleOutOfRange {
        /// The seam's name.
        seam: String,
        /// The setting's name as in the job file.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        range: String,
    },
    /// A robot (the job's `config.robot`, or a `--robot` file) has a missing or impossible
    /// value.
    #[error("{field} {fault} — {file}")]
    Robot {
        /// The file's name.
        file: String,
        /// The field, as in the file (`robot.model.opw.c2_mm`).
        field: String,
        /// What is wrong, with what it must be.
        fault: String,
    },
}

/// A file that was read, but leniently: it breaks its format's specification in a way whose
/// intent is unambiguous (an unpadded GLB chunk, extra values on an ASCII PLY line, an unknown
/// PLY header line), or holds something weldpath does not use (OBJ free-form surfaces). The
/// operator is told; the result is still used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("warning: {what}{}: {fault} — {file}", at(.location))]
pub struct Warning {
    /// What the file is ("PLY file", "glTF file", ...).
    pub what: &'static str,
    /// The file's name as the user gave it.
    pub file: String,
    /// Where in the file (the first place), when known.
    pub location: Option<Location>,
    /// What was read leniently or skipped, in plain words.
    pub fault: String,
}

impl Warning {
    /// A warning about `file` at `location`.
    pub fn new(
        what: &'static str,
        file: &str,
        location: Option<Location>,
        fault: impl Into<String>,
    ) -> Self {
        Warning {
            what,
            file: file.to_string(),
            location,
            fault: fault.into(),
        }
    }
}

/// What a step of a session needs first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Sequence {
    /// No CAD model.
    #[error("no CAD model is loaded: open a CAD model first")]
    NoCad,
    /// No scan.
    #[error("no scan is loaded: open a scan first")]
    NoScan,
    /// Visibility not computed.
    #[error("visibility is not computed: compute visibility from the scanner's view first")]
    NoVisibility,
    /// The placement changed after visibility.
    #[error("the part was moved after visibility was computed: compute visibility again")]
    PartMoved,
    /// No verdict yet.
    #[error("there is no verdict yet: register the CAD to the scan first")]
    NoVerdict,
    /// Files changed while registering.
    #[error("the files changed during registration: register again")]
    FilesChanged,
    /// Online mode has no registration.
    #[error("there is no registration in online mode")]
    Online,
}

/// Why a registration could not be carried out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum RegistrationFailure {
    /// Too few CAD samples are visible to fit.
    #[error("only {visible} points of the CAD model are visible: compute visibility from a view that shows the weld area")]
    TooFewVisible {
        /// Visible samples.
        visible: usize,
    },
    /// The scan has too few points.
    #[error("the scan has fewer than 10 points: scan the weld area again")]
    TooFewScanPoints {
        /// Points in the scan.
        points: usize,
    },
    /// Too few scan points lie near the visible CAD at the current pose.
    #[error("only {pairs} scan points lie within {window_mm:.1} mm of the visible CAD: place the CAD closer to the scan (initial pose) or compute visibility from the scanner's side")]
    TooFewPairs {
        /// Correspondences found.
        pairs: usize,
        /// The rejection distance they were sought within, mm.
        window_mm: f64,
    },
    /// The correspondences leave the pose undetermined.
    #[error("the correspondences do not determine a pose (the visible surfaces are too few or all parallel)")]
    Underdetermined,
}

/// Why the CAD model could not be placed on the scan automatically or by three points.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum PlacementFailure {
    /// The scan shows too few flat faces at an angle to each other to fix the part's pose (and
    /// is neither curved nor stepped: those are placed without a pair of faces).
    #[error("the scan shows {faces} flat face(s) of the part at an angle to each other, too little to place it: scan so that at least two faces meeting at an angle are in view (a plate and the web, or a plate and its side), or place it by three points")]
    TooLittle {
        /// Flat faces found in the scan that are not parallel to each other.
        faces: usize,
    },
    /// No placement of the CAD model fits the scan.
    #[error("no placement of the CAD model fits the scan (at best {:.0} % of the scan points lie within {within_mm:.2} mm of it): check that the scan is of this part and the CAD model is the right file", .fitness * 100.0)]
    NoFit {
        /// The best candidate's fraction of scan points near the CAD.
        fitness: f64,
        /// The distance counted as near, mm.
        within_mm: f64,
    },
    /// The three points of a three-point placement lie (nearly) on one line.
    #[error(
        "the three {which} points lie (nearly) on one line: tap three points spread over the part"
    )]
    Collinear {
        /// "CAD" or "scan".
        which: &'static str,
    },
    /// The three CAD points and the three scan points are not the same triangle.
    #[error("the three CAD points and the three scan points do not match: points {} and {} are {cad_mm:.1} mm apart on the CAD but {scan_mm:.1} mm on the scan; tap the same three features in the same order", .first + 1, .second + 1)]
    Mismatched {
        /// 0-based index of the first point of the pair.
        first: usize,
        /// 0-based index of the second point.
        second: usize,
        /// Their distance on the CAD, mm.
        cad_mm: f64,
        /// Their distance on the scan, mm.
        scan_mm: f64,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A parse error at a location.
    pub fn parse(
        what: &'static str,
        file: &str,
        location: Option<Location>,
        fault: impl Into<String>,
    ) -> Self {
        Error::Parse {
            what,
            file: file.to_string(),
            location,
            fault: fault.into(),
        }
    }
}
