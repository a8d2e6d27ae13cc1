//! The whole chain of the paper, one call per step, and the GO / NO-GO verdict.
//!
//! Offline (with a CAD model): [`tag_cad`] → [`visible_cad`] → [`registration::Icp`] (or
//! [`registration::register`]) → [`evaluate`]. [`plan`] runs them all. Online (no CAD, the
//! paper's conclusion): [`plan_online`] picks the path directly on the scan.
//!
//! [`Cad`] and [`Scan`] hold a loaded file with the indices built once and reused by every step.

use glam::{DAffine3, DMat4, DVec3, Vec3};
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::io::{self, Units};
use crate::job::{Click, Config, View};
use crate::linalg::sym_eigen;
use crate::mesh::{Aabb, Mesh};
use crate::metrics::{self, GlobalMetrics};
use crate::registration::{self, IterationReport, Registration, ScanView};
use crate::spatial::{estimate_normals, MeshIndex, PointIndex};
use crate::tagging::{self, abb_quaternion, ControlPoint, EulerAngles};
use crate::translation::{self, TranslationFailure};
use crate::visibility::{self, DepthBuffer, Surface};

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// The digest recorded for a scan made of several files: one file's own SHA-256; for several,
/// the SHA-256 of their hex digests, one per line in load order (what `sha256sum a.ply b.ply |
/// cut -d' ' -f1 | sha256sum` prints).
pub fn combined_sha256(digests: &[String]) -> String {
    match digests {
        [one] => one.clone(),
        _ => {
            let lines: String = digests.iter().map(|d| format!("{d}\n")).collect();
            sha256_hex(lines.as_bytes())
        }
    }
}

/// A file's SHA-256: `given` when the caller has it (checked by [`given_sha256`]), else computed.
pub fn file_sha256(bytes: &[u8], file: &str, given: Option<&str>) -> Result<String> {
    match given {
        Some(hex) => given_sha256(hex, file),
        None => Ok(sha256_hex(bytes)),
    }
}

/// A file's SHA-256 that the caller computed (the browser's Web Crypto, beside the parse),
/// checked to be 64 hex digits; lower case.
pub fn given_sha256(hex: &str, file: &str) -> Result<String> {
    if hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        Ok(hex.to_ascii_lowercase())
    } else {
        Err(Error::Digest {
            file: file.into(),
            given: hex.chars().take(80).collect(),
        })
    }
}

/// A loaded CAD model with its ray index.
pub struct Cad {
    /// File name.
    pub name: String,
    /// SHA-256 of the file's bytes.
    pub sha256: String,
    /// The mesh, mm, CAD frame.
    pub mesh: Mesh,
    /// Ray index.
    pub index: MeshIndex,
    /// Bounding box (the paper's approach box).
    pub aabb: Aabb,
}

impl Cad {
    /// Reads a CAD file.
    pub fn from_bytes(bytes: &[u8], name: &str, units: Units) -> Result<Cad> {
        let mesh = io::read_cad(bytes, name, units)?;
        Cad::from_mesh(mesh, name, sha256_hex(bytes))
    }

    /// Reads a CAD file, taking its bytes: they are freed once parsed, before the ray index is
    /// built (a binary STL is 50 bytes per triangle, more than the mesh and its index). `sha256`:
    /// the file's digest when the caller has it ([`given_sha256`] checks it), else computed.
    pub fn from_owned_bytes(
        bytes: Vec<u8>,
        name: &str,
        units: Units,
        sha256: Option<&str>,
    ) -> Result<Cad> {
        let sha = file_sha256(&bytes, name, sha256)?;
        let mesh = io::read_cad(&bytes, name, units)?;
        drop(bytes);
        Cad::from_mesh(mesh, name, sha)
    }

    /// Wraps a mesh already in mm.
    pub fn from_mesh(mesh: Mesh, name: &str, sha256: String) -> Result<Cad> {
        let index = MeshIndex::new(&mesh);
        let aabb = mesh
            .aabb()
            .filter(|_| !index.is_empty())
            .ok_or_else(|| Error::Empty {
                file: name.into(),
                fault: "the CAD model has no triangle of non-zero area".into(),
            })?;
        Ok(Cad {
            name: name.into(),
            sha256,
            mesh,
            index,
            aabb,
        })
    }
}

/// A loaded scan (one or several patches in robot coordinates) with its indices and normals.
///
/// `mesh` keeps every point as loaded. Registration, metrics and translation work on `points`:
/// the same points when there are at most [`WORKING_POINTS`], else the centroids of an even
/// voxel grid sized to give about that many (a dense scan has far more points than the fit
/// needs, and averaging within a voxel lowers the noise).
pub struct Scan {
    /// File name(s), joined by " + ".
    pub name: String,
    /// SHA-256 of the file's bytes ([`combined_sha256`] of the patches' digests).
    pub sha256: String,
    /// Points (and triangles, for a meshed scan) as loaded, mm, robot frame.
    pub mesh: Mesh,
    /// The working points, mm, robot frame.
    pub points: Vec<Vec3>,
    /// Unit normals of the working points (from the file, the triangles, or PCA over 16
    /// neighbours; zero where unknown).
    pub normals: Vec<Vec3>,
    /// Nearest-neighbour index over the working points.
    pub index: PointIndex,
    /// Ray index over the loaded triangles, for a meshed scan.
    pub mesh_index: Option<MeshIndex>,
    /// Typical distance between neighbouring working points, mm.
    pub spacing_mm: f64,
}

/// Neighbours for PCA normals of a scan.
const NORMAL_NEIGHBOURS: usize = 16;

/// Most points the fit works on; denser scans are thinned by a voxel grid.
pub const WORKING_POINTS: usize = 250_000;

impl Scan {
    /// Reads one scan file.
    pub fn from_bytes(bytes: &[u8], name: &str, units: Units) -> Result<Scan> {
        let mesh = io::read_scan(bytes, name, units)?;
        Ok(Scan::from_mesh(mesh, name, sha256_hex(bytes)))
    }

    /// Reads one scan file, taking its bytes: freed once parsed, before the working points,
    /// normals and index are made. `sha256` as for [`Cad::from_owned_bytes`].
    pub fn from_owned_bytes(
        bytes: Vec<u8>,
        name: &str,
        units: Units,
        sha256: Option<&str>,
    ) -> Result<Scan> {
        let sha = file_sha256(&bytes, name, sha256)?;
        let mesh = io::read_scan(&bytes, name, units)?;
        drop(bytes);
        Ok(Scan::from_mesh(mesh, name, sha))
    }

    /// Reads several patches (file bytes and names) as one scan.
    pub fn from_patches(patches: &[(&[u8], &str)], units: Units) -> Result<Scan> {
        let mut mesh = Mesh::default();
        let mut digests = Vec::new();
        let mut names = Vec::new();
        for (bytes, name) in patches {
            mesh.merge(&io::read_scan(bytes, name, units)?);
            digests.push(sha256_hex(bytes));
            names.push(name.to_string());
        }
        let sha = combined_sha256(&digests);
        Ok(Scan::from_mesh(mesh, &names.join(" + "), sha))
    }

    /// Wraps points already in mm (robot frame).
    pub fn from_mesh(mesh: Mesh, name: &str, sha256: String) -> Scan {
        // Normals the file or the triangles give (zero where they give none).
        let given: Option<Vec<DVec3>> = match &mesh.normals {
            Some(n) => Some(n.iter().map(|v| v.as_dvec3()).collect()),
            None if !mesh.triangles.is_empty() => Some(face_normals(&mesh)),
            None => None,
        };
        let (points, given, block_normals) = if mesh.positions.len() > WORKING_POINTS {
            let thinned = voxel_centroids(&mesh.positions, given.as_deref(), WORKING_POINTS);
            (thinned.points, thinned.normals, Some(thinned.block_normals))
        } else {
            (mesh.positions.clone(), given, None)
        };
        let thinned = block_normals.is_some();
        let index = PointIndex::new(&points);
        let cloud = Mesh::from_points(points);
        // A thinned scan's PCA normals come from the voxel grid (each voxel's 3 x 3 x 3 block of
        // original points), not from neighbour queries.
        let pca = || match block_normals {
            Some(n) => n,
            None => estimate_normals(&cloud, &index, NORMAL_NEIGHBOURS, None),
        };
        let normals = match given {
            Some(g) => {
                let mut normals: Vec<Vec3> =
                    g.iter().map(|n| n.normalize_or_zero().as_vec3()).collect();
                // Points no face or file normal covers (a meshed scan's outliers) get PCA.
                if normals.contains(&Vec3::ZERO) {
                    let fallback = pca();
                    for (n, f) in normals.iter_mut().zip(fallback) {
                        if *n == Vec3::ZERO {
                            *n = f;
                        }
                    }
                }
                normals
            }
            None => pca(),
        };
        let points = cloud.positions;
        let mesh_index = (!mesh.triangles.is_empty())
            .then(|| MeshIndex::new(&mesh))
            .filter(|m| !m.is_empty());
        let spacing_mm = if thinned {
            crate::spatial::surface_spacing(&points, &index)
        } else {
            crate::spatial::median_spacing(&points, &index)
        };
        Scan {
            name: name.into(),
            sha256,
            mesh,
            points,
            normals,
            index,
            mesh_index,
            spacing_mm,
        }
    }

    /// The loaded triangles with their ray index, for a meshed scan.
    pub fn mesh_surface(&self) -> Option<(&MeshIndex, &Mesh)> {
        self.mesh_index.as_ref().map(|m| (m, &self.mesh))
    }

    /// The view registration, metrics and translation take.
    pub fn view(&self) -> ScanView<'_> {
        ScanView {
            points: &self.points,
            normals: &self.normals,
            index: &self.index,
            spacing_mm: self.spacing_mm,
        }
    }
}

/// Area-weighted vertex normals from the triangles (zero for vertices without faces).
fn face_normals(mesh: &Mesh) -> Vec<DVec3> {
    let mut normals = vec![DVec3::ZERO; mesh.positions.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize].as_dvec3());
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    normals
}

/// A scan thinned by [`voxel_centroids`].
struct Thinned {
    /// Centroid of each occupied cell.
    points: Vec<Vec3>,
    /// Summed given normals of each cell's points (sign-aligned), when the scan has normals.
    normals: Option<Vec<DVec3>>,
    /// PCA normal of the original points in each cell's 3 x 3 x 3 block of cells (zero with
    /// fewer than 3 points), unoriented.
    block_normals: Vec<Vec3>,
}

/// Bits per axis of a cell key.
const CELL_BITS: u32 = 21;

/// Point count, sum and sum of outer products (xx, xy, xz, yy, yz, zz) of a cell's points,
/// relative to the grid's corner.
#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    s: DVec3,
    outer: [f64; 6],
}

impl Moments {
    fn add_point(&mut self, p: DVec3) {
        self.n += 1.0;
        self.s += p;
        self.outer[0] += p.x * p.x;
        self.outer[1] += p.x * p.y;
        self.outer[2] += p.x * p.z;
        self.outer[3] += p.y * p.y;
        self.outer[4] += p.y * p.z;
        self.outer[5] += p.z * p.z;
    }

    fn add(&mut self, o: &Moments) {
        self.n += o.n;
        self.s += o.s;
        for (a, b) in self.outer.iter_mut().zip(o.outer) {
            *a += b;
        }
    }

    /// The normal of the total-least-squares plane of the points, `None` with fewer than 3.
    fn normal(&self) -> Option<Vec3> {
        if self.n < 3.0 {
            return None;
        }
        let c = self.s / self.n;
        let m = self.outer.map(|v| v / self.n);
        let cov = [
            [m[0] - c.x * c.x, m[1] - c.x * c.y, m[2] - c.x * c.z],
            [0.0, m[3] - c.y * c.y, m[4] - c.y * c.z],
            [0.0, 0.0, m[5] - c.z * c.z],
        ];
        let (_, vectors) = sym_eigen(&cov);
        DVec3::from_array(vectors[0])
            .try_normalize()
            .map(|n| n.as_vec3())
    }
}

/// The points sorted by grid cell (z, then y, then x; points of a cell in index order).
enum Sorted {
    /// `cell << 32 | point`, the cell numbered `x + nx (y + ny z)` (`nx`, `ny` given): one radix
    /// sort of 8-byte keys, for grids of fewer than 2^32 cells (any scan of a part).
    Packed(Vec<u64>, u64, u64),
    /// (key in the [`CELL_BITS`] layout, point), for larger grids.
    Wide(Vec<(u64, u32)>),
}

impl Sorted {
    fn len(&self) -> usize {
        match self {
            Sorted::Packed(v, ..) => v.len(),
            Sorted::Wide(v) => v.len(),
        }
    }

    /// Entry `k`'s cell as stored (equal for the entries of one cell, rising along the order).
    fn cell(&self, k: usize) -> u64 {
        match self {
            Sorted::Packed(v, ..) => v[k] >> 32,
            Sorted::Wide(v) => v[k].0,
        }
    }

    /// Entry `k`'s cell key, in the [`CELL_BITS`] layout (decoded: once per cell, not per point).
    fn key(&self, k: usize) -> u64 {
        match self {
            Sorted::Packed(v, nx, ny) => {
                let c = v[k] >> 32;
                let (x, y, z) = (c % nx, (c / nx) % ny, c / (nx * ny));
                x | (y << CELL_BITS) | (z << (2 * CELL_BITS))
            }
            Sorted::Wide(v) => v[k].0,
        }
    }

    /// Entry `k`'s point.
    fn point(&self, k: usize) -> u32 {
        match self {
            Sorted::Packed(v, ..) => v[k] as u32,
            Sorted::Wide(v) => v[k].1,
        }
    }

    /// Number of distinct cells.
    fn occupied(&self) -> usize {
        match self {
            Sorted::Packed(v, ..) => 1 + v.windows(2).filter(|w| w[0] >> 32 != w[1] >> 32).count(),
            Sorted::Wide(v) => 1 + v.windows(2).filter(|w| w[0].0 != w[1].0).count(),
        }
    }
}

/// Sorts the points into the cells of a grid of cubes of side `cell` from `bounds.min`.
fn sort_cells(points: &[Vec3], bounds: &Aabb, cell: f64) -> Sorted {
    let inv = 1.0 / cell;
    let coords = |p: &Vec3| {
        let q = ((p.as_dvec3() - bounds.min) * inv).floor();
        (q.x as u64, q.y as u64, q.z as u64)
    };
    // Cells per axis, with a cell of slack for the rounding at the box's far side.
    let dims = ((bounds.max - bounds.min) * inv).floor() + 2.0;
    let fits = dims.x * dims.y * dims.z < (1u64 << 32) as f64;
    if fits && points.len() <= u32::MAX as usize {
        let (nx, ny) = (dims.x as u64, dims.y as u64);
        let mut v: Vec<u64> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (x, y, z) = coords(p);
                let c = x.min(nx - 1) + nx * (y.min(ny - 1) + ny * z);
                c << 32 | i as u64
            })
            .collect();
        crate::mesh::sort_by_high_half(&mut v);
        Sorted::Packed(v, nx, ny)
    } else {
        sort_cells_wide(points, bounds, cell)
    }
}

/// [`sort_cells`] for any grid: 12-byte entries and a comparison sort.
fn sort_cells_wide(points: &[Vec3], bounds: &Aabb, cell: f64) -> Sorted {
    let inv = 1.0 / cell;
    let mut v: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = ((p.as_dvec3() - bounds.min) * inv).floor();
            let (x, y, z) = (q.x as u64, q.y as u64, q.z as u64);
            (x | (y << CELL_BITS) | (z << (2 * CELL_BITS)), i as u32)
        })
        .collect();
    v.sort_unstable();
    Sorted::Wide(v)
}

/// Centroids (and summed normals) of the points in each cell of a cubic grid whose cell is
/// sized so that at most about `cap` cells are occupied; cells in a fixed order (by z, y, x).
/// Also each cell's PCA normal over its 3 x 3 x 3 block: the blocks' moments are summed in one
/// sweep over the sorted cells (nine cursors, one per neighbouring row, that only move forward),
/// so a dense scan needs no neighbour queries for its normals.
fn voxel_centroids(points: &[Vec3], normals: Option<&[DVec3]>, cap: usize) -> Thinned {
    let Some(bounds) = Aabb::from_points(points.iter().map(|p| p.as_dvec3())) else {
        return Thinned {
            points: Vec::new(),
            normals: normals.map(|_| Vec::new()),
            block_normals: Vec::new(),
        };
    };
    // A surface-like cloud: occupied cells grow like 1 / cell²; start from the box and refine.
    let mut cell = (bounds.diagonal() / (cap as f64).sqrt()).max(1e-6);
    let mut sorted = Sorted::Packed(Vec::new(), 0, 0);
    let mut occupied = 0;
    for _attempt in 0..6 {
        sorted = sort_cells(points, &bounds, cell);
        occupied = sorted.occupied();
        if occupied <= cap {
            break;
        }
        cell *= (occupied as f64 / cap as f64).sqrt() * 1.02;
    }
    // Sized exactly: at 1M points the per-cell moments are the largest thing made here.
    let mut out = Vec::with_capacity(occupied);
    let mut out_normals = normals.map(|_| Vec::with_capacity(occupied));
    let mut keys = Vec::with_capacity(occupied);
    let mut moments = Vec::with_capacity(occupied);
    let len = sorted.len();
    let mut start = 0;
    while start < len {
        let cell = sorted.cell(start);
        let mut end = start + 1;
        while end < len && sorted.cell(end) == cell {
            end += 1;
        }
        let key = sorted.key(start);
        let members = (start..end).map(|k| sorted.point(k) as usize);
        let mut m = Moments::default();
        for i in members.clone() {
            m.add_point(points[i].as_dvec3() - bounds.min);
        }
        out.push((bounds.min + m.s / m.n).as_vec3());
        keys.push(key);
        moments.push(m);
        if let (Some(ns), Some(on)) = (normals, out_normals.as_mut()) {
            // Sign-align to the first member before summing (file normals may point either way).
            let first = ns[sorted.point(start) as usize];
            let n: DVec3 = members
                .map(|i| {
                    let n = ns[i];
                    if n.dot(first) < 0.0 {
                        -n
                    } else {
                        n
                    }
                })
                .sum();
            on.push(n);
        }
        start = end;
    }
    drop(sorted);
    Thinned {
        points: out,
        normals: out_normals,
        block_normals: block_normals(&keys, &moments),
    }
}

/// For each cell (sorted `keys`), the PCA normal of the points of its 3 x 3 x 3 block.
fn block_normals(keys: &[u64], moments: &[Moments]) -> Vec<Vec3> {
    let mask = (1u64 << CELL_BITS) - 1;
    // One cursor per neighbouring row (dz, dy): the keys of a row's cells x - 1 ..= x + 1 rise
    // with the cell's key, so each cursor only moves forward.
    let mut cursors = [0usize; 9];
    keys.iter()
        .map(|&key| {
            let (x, y, z) = (
                key & mask,
                (key >> CELL_BITS) & mask,
                key >> (2 * CELL_BITS),
            );
            let mut sum = Moments::default();
            for (slot, cursor) in cursors.iter_mut().enumerate() {
                let (dz, dy) = (slot / 3, slot % 3);
                let (Some(zz), Some(yy)) = (
                    (z + dz as u64).checked_sub(1),
                    (y + dy as u64).checked_sub(1),
                ) else {
                    continue;
                };
                if yy > mask {
                    continue;
                }
                let row = (zz << (2 * CELL_BITS)) | (yy << CELL_BITS);
                let lo = row | x.saturating_sub(1);
                let hi = row | (x + 1).min(mask);
                while *cursor < keys.len() && keys[*cursor] < lo {
                    *cursor += 1;
                }
                let mut j = *cursor;
                while j < keys.len() && keys[j] <= hi {
                    sum.add(&moments[j]);
                    j += 1;
                }
            }
            sum.normal().unwrap_or(Vec3::ZERO)
        })
        .collect()
}

/// Tags clicks (CAD coordinates) on the CAD model.
pub fn tag_cad(
    cad: &Cad,
    clicks: &[Click],
    config: &Config,
    clicks_file: &str,
) -> Result<Vec<ControlPoint>> {
    if clicks.is_empty() {
        return Err(Error::Json {
            file: clicks_file.into(),
            location: None,
            fault: "there are no clicks: tap at least one weld point".into(),
        });
    }
    tagging::tag(
        &cad.index,
        &cad.mesh,
        &cad.aabb,
        clicks,
        &config.approach,
        clicks_file,
        "CAD model",
    )
}

/// The CAD's visible surface (CAD frame) from a depth buffer of the CAD placed at
/// `robot_from_cad` and seen through `clip_from_robot`.
pub fn visible_cad(
    cad: &Cad,
    depth: &DepthBuffer,
    clip_from_robot: &DMat4,
    robot_from_cad: &DAffine3,
    config: &Config,
) -> Surface {
    let clip_from_cad = *clip_from_robot * DMat4::from(*robot_from_cad);
    visibility::visible_surface(
        &cad.mesh,
        depth,
        &clip_from_cad,
        config.samples,
        config.visibility.tolerance_mm,
    )
}

/// The CPU depth buffer of the CAD placed at `robot_from_cad`, seen from `view`.
pub fn render_cad(cad: &Cad, view: &View, robot_from_cad: &DAffine3) -> DepthBuffer {
    let clip_from_cad = view.clip_from_robot() * DMat4::from(*robot_from_cad);
    visibility::rasterize(&cad.mesh, &clip_from_cad, view.width, view.height)
}

/// A robot target: position (robot frame, mm) and orientation (ABB quaternion w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Target {
    /// Position, mm.
    pub position: DVec3,
    /// Quaternion [q1..q4] = [w, x, y, z], q1 >= 0.
    pub quaternion: [f64; 4],
}

/// One point of the output path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathPoint {
    /// Approach target (p1).
    pub approach: Target,
    /// Weld target (p2 moved onto the scan; the registered CAD point when that failed).
    pub weld: Target,
    /// Retreat target (p1 again).
    pub retreat: Target,
    /// The CAD control point through the registration transform (offline mode).
    pub cad: Option<DVec3>,
    /// Distance between `cad` and the weld point, mm.
    pub deviation_mm: Option<f64>,
    /// The paper's eq. 5 angles of the tool frame, robot frame.
    pub angles: EulerAngles,
    /// Why the point could not be moved onto the scan.
    pub failure: Option<TranslationFailure>,
}

/// The verdict and everything behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// GO when every check passed.
    pub go: bool,
    /// A plain sentence per failed check.
    pub failed: Vec<String>,
    /// The path.
    pub points: Vec<PathPoint>,
    /// The registration (offline mode).
    pub registration: Option<Registration>,
    /// Global RMSE and overlap (offline mode).
    pub global: Option<GlobalMetrics>,
    /// Local RMSE over the translated points, mm.
    pub local_rmse_mm: Option<f64>,
    /// The thresholds applied.
    pub thresholds: crate::job::Thresholds,
    /// The direction the scan does not pin down, when it leaves one free (offline mode).
    pub free_direction: Option<String>,
    /// Largest distance at the weld points between this registration and those from perturbed
    /// starts, mm (offline mode, when `checks.starts` > 0; infinite when a start failed).
    pub spread_mm: Option<f64>,
}

/// Stiffness of the weakest direction relative to the strongest below which the scan is taken
/// not to constrain that direction (measured: 0.045 for the sample T-joint with its rib, 1e-16
/// for the same part without the rib, whose slide along the weld nothing stops).
const FREE_DIRECTION_RATIO: f64 = 1e-3;

/// The direction the registration's normal equations leave free, in words, or `None`.
pub fn free_direction(registration: &Registration) -> Option<String> {
    let ev = registration.constraint_eigenvalues;
    let strongest = ev[5];
    let usable = strongest > 0.0; // false for NaN too
    if !usable {
        return Some("every direction (no usable correspondences)".into());
    }
    if ev[0] >= FREE_DIRECTION_RATIO * strongest {
        return None;
    }
    let v = registration.weakest_direction;
    let rotation = DVec3::new(v[0], v[1], v[2]);
    let translation = DVec3::new(v[3], v[4], v[5]);
    let fmt = |d: DVec3| {
        let d = d.normalize_or_zero();
        format!("({:.2}, {:.2}, {:.2})", d.x, d.y, d.z)
    };
    Some(if translation.length() >= rotation.length() {
        format!("a slide along {} (robot frame)", fmt(translation))
    } else {
        format!("a turn about the axis {} (robot frame)", fmt(rotation))
    })
}

/// Registers again from `starts` poses a few degrees and millimetres around the registration's
/// initial pose and returns the largest distance, at the weld points `p2s` (CAD frame), between
/// those solutions and `registration`'s (infinite when a start fails).
pub fn start_spread(
    visible: &Surface,
    scan: &Scan,
    registration: &Registration,
    p2s: &[DVec3],
    config: &Config,
) -> f64 {
    let center = Aabb::from_points(visible.points.iter().map(|p| p.as_dvec3()))
        .map(|b| b.center())
        .unwrap_or(DVec3::ZERO);
    let mut spread = 0.0_f64;
    for k in 0..config.checks.starts {
        let axis = [
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            DVec3::new(1.0, 1.0, 1.0).normalize(),
        ][k % 4];
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let turn = glam::DQuat::from_axis_angle(axis, sign * config.checks.start_deg.to_radians());
        let shift = [
            DVec3::Y,
            DVec3::Z,
            DVec3::X,
            DVec3::new(-1.0, 1.0, 0.0).normalize(),
        ][k % 4]
            * config.checks.start_mm;
        // Turn about the visible part's centre, then shift: all in the CAD frame.
        let perturb = DAffine3::from_translation(center + shift)
            * DAffine3::from_quat(turn)
            * DAffine3::from_translation(-center);
        let start = registration.initial * perturb;
        // An eighth of the points is plenty to see a start land elsewhere: the noise of the
        // smaller fit is far below the local threshold (the sample job's 1M-point bench scan:
        // the starts land 0.008 mm from the 20k-point fit with 2,500 points, 0.003 mm with
        // 5,000, against a 0.5 mm threshold), and a start costs in proportion to its points.
        let icp = crate::job::IcpConfig {
            max_points: (config.icp.max_points / 8).max(2000),
            ..config.icp
        };
        let other = registration::register(visible, scan.view(), start, &icp, |_| true);
        let Ok(other) = other else {
            return f64::INFINITY;
        };
        for p in p2s {
            let d = registration.robot_from_cad.transform_point3(*p)
                - other.robot_from_cad.transform_point3(*p);
            spread = spread.max(d.length());
        }
    }
    spread
}

/// Metrics, translation and verdict after a registration (paper section 6).
pub fn evaluate(
    scan: &Scan,
    control: &[ControlPoint],
    visible: &Surface,
    registration: Registration,
    config: &Config,
) -> Outcome {
    let t = registration.robot_from_cad;
    let r = t.matrix3;
    let global = metrics::global(visible, scan.view(), &t, config.coverage_mm);
    let mut points = Vec::with_capacity(control.len());
    let mut pairs = Vec::new();
    let mut failed = Vec::new();
    for (k, c) in control.iter().enumerate() {
        let p1 = t.transform_point3(c.p1);
        let p2 = t.transform_point3(c.p2);
        let frame = r * c.frame;
        let u = frame.x_axis;
        let q = abb_quaternion(&frame);
        let moved = translation::translate(
            scan.view(),
            scan.mesh_surface(),
            p1,
            u,
            Some(r * c.surface_normal),
            config.translation.radius_mm.max(3.0 * scan.spacing_mm),
        );
        let (weld, failure) = match moved {
            Ok(m) => {
                pairs.push((p2, m.point));
                (m.point, None)
            }
            Err(e) => {
                failed.push(format!("point {k} could not be moved onto the scan: {e}"));
                (p2, Some(e))
            }
        };
        points.push(PathPoint {
            approach: Target {
                position: p1,
                quaternion: q,
            },
            weld: Target {
                position: weld,
                quaternion: q,
            },
            retreat: Target {
                position: p1,
                quaternion: q,
            },
            cad: Some(p2),
            deviation_mm: failure.is_none().then(|| (weld - p2).length()),
            angles: EulerAngles::from_frame(&frame),
            failure,
        });
    }
    let local_rmse_mm = metrics::local_rmse(&pairs);
    let th = config.thresholds;
    let mut checks = Vec::new();
    // Written so that a NaN figure fails its check.
    let global_ok = global.rmse_mm <= th.global_mm;
    if !global_ok {
        checks.push(format!(
            "global RMSE {:.3} mm is above the threshold {:.3} mm: the part differs from its CAD model or is misplaced beyond reach; re-place the part, re-scan, or check the CAD",
            global.rmse_mm, th.global_mm
        ));
    }
    if let Some(l) = local_rmse_mm {
        let local_ok = l <= th.local_mm;
        if !local_ok {
            checks.push(format!(
                "local RMSE {:.3} mm at the weld points is above the threshold {:.3} mm: the weld area differs from the CAD model",
                l, th.local_mm
            ));
        }
    }
    let overlap_ok = global.overlap >= th.min_overlap;
    if !overlap_ok {
        checks.push(format!(
            "overlap {:.3} is below the minimum {:.3}: the scan covers too little of the visible CAD; scan the weld area or compute visibility from the scanner's side",
            global.overlap, th.min_overlap
        ));
    }
    let free = free_direction(&registration);
    if let Some(f) = &free {
        checks.push(format!(
            "the scan does not pin the part down: it leaves {f} free, so ICP cannot find the pose; scan a face that stops that motion (a plate's end, a rib, a hole) or compute visibility from a view that sees one"
        ));
    }
    let spread_mm = (config.checks.starts > 0 && free.is_none()).then(|| {
        let p2s: Vec<DVec3> = control.iter().map(|c| c.p2).collect();
        start_spread(visible, scan, &registration, &p2s, config)
    });
    if let Some(s) = spread_mm {
        let repeatable = s <= th.local_mm;
        if !repeatable {
            checks.push(format!(
                "the registration is not repeatable: starting {} deg and {} mm away ends up to {:.3} mm apart at the weld points (more than the local threshold {:.3} mm); pre-orient the CAD closer to the part or scan more of it",
                config.checks.start_deg, config.checks.start_mm, s, th.local_mm
            ));
        }
    }
    checks.extend(failed);
    Outcome {
        go: checks.is_empty(),
        failed: checks,
        points,
        registration: Some(registration),
        global: Some(global),
        local_rmse_mm,
        thresholds: th,
        free_direction: free,
        spread_mm,
    }
}

/// The offline chain in one call: tag, visibility (from `depth`, or the CPU rasterizer when
/// `None`), registration from `initial` (robot_from_cad), evaluation.
#[allow(clippy::too_many_arguments)]
pub fn plan(
    cad: &Cad,
    scan: &Scan,
    clicks: &[Click],
    clicks_file: &str,
    view: &View,
    depth: Option<&DepthBuffer>,
    initial: &DAffine3,
    config: &Config,
    progress: impl FnMut(&IterationReport) -> bool,
) -> Result<Outcome> {
    let control = tag_cad(cad, clicks, config, clicks_file)?;
    let rendered;
    let depth = match depth {
        Some(d) => d,
        None => {
            rendered = render_cad(cad, view, initial);
            &rendered
        }
    };
    let visible = visible_cad(cad, depth, &view.clip_from_robot(), initial, config);
    let reg = registration::register(&visible, scan.view(), *initial, &config.icp, progress)?;
    Ok(evaluate(scan, &control, &visible, reg, config))
}

/// Online mode: clicks are rays in robot coordinates onto the scan itself; p2 is the ray's hit
/// on the scan (the translation's surface fit), p1 the entry into the scan's bounding box.
pub fn plan_online(
    scan: &Scan,
    clicks: &[Click],
    clicks_file: &str,
    config: &Config,
) -> Result<Outcome> {
    if clicks.is_empty() {
        return Err(Error::Json {
            file: clicks_file.into(),
            location: None,
            fault: "there are no clicks: tap at least one weld point".into(),
        });
    }
    let aabb = Aabb::from_points(scan.points.iter().map(|p| p.as_dvec3())).ok_or_else(|| {
        Error::Empty {
            file: scan.name.clone(),
            fault: "the scan has no points".into(),
        }
    })?;
    let mut p1s = Vec::new();
    let mut p2s = Vec::new();
    for (index, click) in clicks.iter().enumerate() {
        let missed = || Error::ClickMissed {
            file: clicks_file.into(),
            index,
            target: "scan",
        };
        let dir = click.direction().try_normalize().ok_or_else(missed)?;
        let hit = translation::translate(
            scan.view(),
            scan.mesh_surface(),
            click.origin(),
            dir,
            None,
            config.translation.radius_mm.max(3.0 * scan.spacing_mm),
        )
        .map_err(|_| missed())?;
        let p1 = tagging::approach_point(&aabb, click.origin(), dir, hit.point, &config.approach)
            .ok_or_else(missed)?;
        p1s.push(p1);
        p2s.push(hit.point);
    }
    let frames = tagging::tool_frames(&p1s, &p2s);
    let points = frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let q = abb_quaternion(f);
            let target = |p| Target {
                position: p,
                quaternion: q,
            };
            PathPoint {
                approach: target(p1s[k]),
                weld: target(p2s[k]),
                retreat: target(p1s[k]),
                cad: None,
                deviation_mm: None,
                angles: EulerAngles::from_frame(f),
                failure: None,
            }
        })
        .collect();
    Ok(Outcome {
        go: true,
        failed: Vec::new(),
        points,
        registration: None,
        global: None,
        local_rmse_mm: None,
        thresholds: config.thresholds,
        free_direction: None,
        spread_mm: None,
    })
}

/// Signed distance of every scan point to the CAD model placed at `robot_from_cad`, mm, for a
/// colour-scaled view of the fit: the exact distance to the nearest point of the CAD's
/// triangles, positive when the scan point lies in front of the surface (on the side the
/// nearest sample of `visible` faces, i.e. towards the camera), negative behind it, unsigned
/// when `visible` is empty; `NaN` where the distance exceeds `max_mm`. One value per scan point,
/// in the scan's order.
pub fn scan_deviations(
    cad: &Cad,
    scan: &Scan,
    visible: &Surface,
    robot_from_cad: &DAffine3,
    max_mm: f64,
) -> Vec<f32> {
    use parry3d::query::PointQuery;
    use parry3d::shape::TriMesh;
    let triangles: Vec<[u32; 3]> = cad
        .mesh
        .triangles
        .iter()
        .enumerate()
        .filter(|(i, _)| cad.mesh.face_area(*i) > 1e-12)
        .map(|(_, t)| *t)
        .collect();
    let Ok(trimesh) = TriMesh::new(cad.mesh.positions.clone(), triangles) else {
        return vec![f32::NAN; scan.mesh.positions.len()];
    };
    let samples = (!visible.is_empty()).then(|| PointIndex::new(&visible.points));
    let cad_from_robot = robot_from_cad.inverse();
    scan.mesh
        .positions
        .iter()
        .map(|p| {
            let q = cad_from_robot.transform_point3(p.as_dvec3());
            let foot = trimesh
                .project_local_point(q.as_vec3(), false)
                .point
                .as_dvec3();
            let offset = q - foot;
            let distance = offset.length();
            if distance.is_nan() || distance > max_mm {
                return f32::NAN;
            }
            let sign = samples
                .as_ref()
                .and_then(|index| index.nearest(foot.as_vec3()))
                .map(|(j, _)| {
                    if offset.dot(visible.normals[j].as_dvec3()) < 0.0 {
                        -1.0
                    } else {
                        1.0
                    }
                })
                .unwrap_or(1.0);
            (sign * distance) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_and_wide_cell_sorts_agree() {
        let mut rng = crate::rng::Rng::new(5);
        let points: Vec<Vec3> = (0..20_000)
            .map(|_| {
                let v = DVec3::new(
                    rng.uniform(-50.0, 50.0),
                    rng.uniform(0.0, 30.0),
                    rng.uniform(-5.0, 5.0),
                );
                // Some points exactly on cell boundaries and on the box's far side.
                if rng.below(10) == 0 {
                    (v * 2.0).round() * 0.5
                } else {
                    v
                }
                .as_vec3()
            })
            .collect();
        let bounds = Aabb::from_points(points.iter().map(|p| p.as_dvec3())).unwrap();
        for cell in [0.5, 1.3, 7.0] {
            let packed = sort_cells(&points, &bounds, cell);
            assert!(matches!(packed, Sorted::Packed(..)));
            let wide = sort_cells_wide(&points, &bounds, cell);
            assert_eq!(packed.occupied(), wide.occupied());
            for k in 0..points.len() {
                assert_eq!(
                    (packed.key(k), packed.point(k)),
                    (wide.key(k), wide.point(k))
                );
            }
        }
        // A grid of 2^32 cells or more takes the wide path.
        assert!(matches!(
            sort_cells(&points, &bounds, 0.01),
            Sorted::Wide(..)
        ));
    }

    #[test]
    fn several_files_record_the_sha256_of_their_digests() {
        let (a, b) = (sha256_hex(b"a"), sha256_hex(b"b"));
        assert_eq!(
            a,
            "ca978112ca1bbdcafac231b39a23dc4da786eff8147c4e72b9807785afee48bb"
        );
        assert_eq!(combined_sha256(std::slice::from_ref(&a)), a);
        // printf 'a' > a; printf 'b' > b; sha256sum a b | cut -d' ' -f1 | sha256sum
        assert_eq!(
            combined_sha256(&[a, b]),
            "bf75fafab8e46555836b92f1b04106b795a9ed36bd39b351f103b28819895f33"
        );
        let upper = "CA978112CA1BBDCAFAC231B39A23DC4DA786EFF8147C4E72B9807785AFEE48BB";
        assert_eq!(given_sha256(upper, "a").unwrap(), sha256_hex(b"a"));
        for bad in ["", "ca97", &format!("{upper}0"), &upper.replace('C', "g")] {
            let e = given_sha256(bad, "part.stl").unwrap_err().to_string();
            assert!(e.contains("part.stl") && e.contains("SHA-256"), "{e}");
        }
    }
}
