//! Automatic placement of the CAD model on the scan, before registration (issue 17).
//!
//! The paper pre-orients the CAD by hand near the scanned part and lets ICP (section 5,
//! eqs. 8-10) refine from there; the visibility of eq. 11 is computed at that hand-made pose.
//! This stage replaces the hand: it finds the pose from geometry alone, then hands it to the
//! same visibility-constrained ICP.
//!
//! 1. Planar segments of the CAD (triangles grouped by normal and offset, with their area and
//!    extent) and of the scan (deterministic region growing on the scan's normals, turned to
//!    face the job's camera, so a scanned face's normal points out of the part like the CAD's).
//! 2. Candidate rotations from matched pairs of non-parallel planes: a scan pair and a CAD pair
//!    with the same angle between them (within a tolerance) whose scan segments fit inside the
//!    CAD faces; a rotation is kept only when every large scan segment then has a CAD face of
//!    its normal. On a curved scan (fewer than half of its points on its largest flat faces:
//!    a curved surface cut into many small patches), or when the pairs give nothing (parallel
//!    faces at different heights only, a box seen from above), a second source that needs no
//!    planes: a fixed, even set of rotations over SO(3) (a super-Fibonacci spiral), each with
//!    the translation that puts the centroid of the CAD's part facing the camera (a coarse
//!    depth buffer along the view) on the scan's centroid, pre-scored on a few dozen scan
//!    points; the best few, well apart, moved by a quick ICP against the CAD's samples.
//! 3. Translations from three independent planes where the scan shows them, else from the
//!    matched pair's offsets and the segments' extents along their common line (centred, or
//!    aligned at either end); poses deduplicated, pre-scored on a few hundred scan points and
//!    the best few refined by ICP with the visibility recomputed from the job's view for each,
//!    as [`crate::plan::Pipeline::register`] does.
//! 4. Each refined candidate scored: fitness (the fraction of scan points within the local
//!    threshold of the CAD, normals agreeing) and RMSE; the best kept.
//! 5. The ambiguity gate: another candidate within a fitness margin of the best that puts the
//!    weld points elsewhere (by more than the local threshold) makes the result
//!    [`Placed::Ambiguous`], unless the weld points map onto themselves (a symmetric part).
//!
//! [`place_by_points`] is the manual fallback: three CAD points and the three matching scan
//! points (Horn's closed form, as eq. 10), then the same ICP.
//!
//! Deterministic: no random choice depends on anything but the inputs (fixed seeds, sorted
//! orders, ties broken by index).

use std::collections::HashMap;

use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};
use serde::Serialize;

use crate::error::{Error, PlacementFailure, Result};
use crate::job::{Config, View};
use crate::linalg::{fit_plane, RigidAccumulator};
use crate::mesh::Mesh;
use crate::plan::{Cad, NoHooks, Pipeline, Scan};
use crate::registration::{register, Registration};
use crate::spatial::{median_spacing, PointIndex};
use crate::visibility::sample_surface;

/// Settings of the automatic placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementConfig {
    /// Two plane pairs match when the angles between their normals differ by at most this,
    /// degrees (default 4).
    pub angle_tolerance_deg: f64,
    /// Candidates refined by ICP after the pre-score (default 12).
    pub refine: usize,
    /// A second placement whose score is within this of the best competes with it
    /// (default 0.01: about four standard errors of a fitness near 0.97 counted on 5000
    /// points, so placements that fit equally well always compete).
    pub margin: f64,
    /// Smallest fitness of a placement (fraction of scan points near the CAD, default 0.85).
    pub min_fitness: f64,
    /// Scan points the segmentation works on (an even subset, default 20000).
    pub segment_points: usize,
    /// Scan points each candidate is scored on (an even subset, default 5000).
    pub score_points: usize,
}

impl Default for PlacementConfig {
    fn default() -> Self {
        PlacementConfig {
            angle_tolerance_deg: 4.0,
            refine: 12,
            margin: 0.01,
            min_fitness: 0.85,
            segment_points: 20_000,
            score_points: 5_000,
        }
    }
}

/// A flat face: of the CAD (CAD frame) or of the scan (robot frame).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarSegment {
    /// Unit normal: outwards for the CAD (the triangles' winding), towards the camera for the
    /// scan.
    pub normal: DVec3,
    /// `normal · x` for the plane's points, mm.
    pub offset_mm: f64,
    /// Centroid of the face, mm.
    pub centroid: DVec3,
    /// Area, mm² (the CAD's triangles; for the scan, from its extents).
    pub area_mm2: f64,
    /// Lengths along the face's two principal directions (sqrt(12 × variance), the sides of a
    /// rectangle of the same spread), larger first, mm.
    pub extent_mm: [f64; 2],
    /// Up to a few hundred of the face's points, for its extent along a direction.
    points: Vec<DVec3>,
}

impl PlanarSegment {
    /// The range of `direction · p` over the face's kept points.
    fn range_along(&self, direction: DVec3, pose: &DAffine3) -> (f64, f64) {
        self.points
            .iter()
            .map(|p| pose.transform_point3(*p).dot(direction))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    }
}

/// One placement of the CAD on the scan, refined by ICP and scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Placement {
    /// The pose, CAD frame to robot frame.
    #[serde(serialize_with = "serialize_affine")]
    pub robot_from_cad: DAffine3,
    /// Fraction of the scored scan points within the local threshold of the CAD.
    pub fitness: f64,
    /// RMSE of those points' distances to the CAD, mm.
    pub rmse_mm: f64,
    /// The CAD's area (facing the camera) this placement puts in front of what the scanner
    /// saw, as a fraction of the scan's area: material the scanner's rays passed through.
    pub see_through: f64,
    /// The ICP run that refined it.
    pub registration: Registration,
}

impl Placement {
    /// What placements are ranked by: the fitness less the see-through fraction.
    pub fn score(&self) -> f64 {
        self.fitness - self.see_through
    }
}

fn serialize_affine<S: serde::Serializer>(
    m: &DAffine3,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    crate::job::row_major(&glam::DMat4::from(*m)).serialize(s)
}

/// The result of [`place`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum Placed {
    /// One placement fits clearly best (or its competitors put the weld points in the same
    /// places).
    Placed {
        /// The placement.
        placement: Placement,
        /// Candidate poses generated from the planes (after deduplication).
        candidates: usize,
    },
    /// Several placements fit about as well and put the weld points in different places: not
    /// a GO; the user chooses one, or places the part by three points.
    Ambiguous {
        /// The best-scoring placement.
        best: Placement,
        /// The others within the margin, best first.
        competing: Vec<Placement>,
    },
}

/// Largest angle between two normals of one CAD face, degrees.
const CAD_NORMAL_DEG: f64 = 1.0;
/// Largest offset difference within one CAD face, mm.
const CAD_OFFSET_MM: f64 = 0.3;
/// CAD faces kept (largest first).
const CAD_FACES: usize = 40;
/// Scan segments taking part in the pairs (largest first).
const SCAN_FACES: usize = 8;
/// Two faces count as parallel below this angle, degrees.
const PARALLEL_DEG: f64 = 20.0;
/// Points kept per face for its extents along a direction.
const FACE_POINTS: usize = 400;
/// CAD samples for the scoring index.
const CAD_SAMPLES: usize = 60_000;
/// Scan points in the pre-score's first round.
const PRESCORE_FIRST: usize = 60;
/// Scan points in the pre-score.
const PRESCORE_POINTS: usize = 400;
/// Pre-score: largest distance to the CAD's plane before ICP, mm.
const PRESCORE_MM: f64 = 3.0;
/// ICP points per candidate (the winner is refined again with the config's number).
const CANDIDATE_ICP_POINTS: usize = 4_000;
/// Grid of the vertex clustering of the candidates' depth buffers, mm (the default visibility
/// tolerance: the copy's surface stays within about a cell of the CAD's, on flat faces on it).
const PROXY_CELL_MM: f64 = 1.0;
/// CADs of fewer triangles are rendered as they are for every candidate.
const PROXY_MIN_TRIANGLES: usize = 200_000;
/// Normals agree when their dot product exceeds this (cos 45°, as in registration).
const NORMAL_AGREEMENT: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The CAD's flat faces: triangles grouped by outward normal and offset, largest first (at most
/// 40, each at least 0.5 % of the area).
pub fn cad_planes(mesh: &Mesh) -> Vec<PlanarSegment> {
    cad_faces(mesh).0
}

/// The faces, and for each triangle its face (u32::MAX: none).
fn cad_faces(mesh: &Mesh) -> (Vec<PlanarSegment>, Vec<u32>) {
    struct Group {
        normal_sum: DVec3,
        offset_sum: f64,
        area: f64,
        centroid_sum: DVec3,
    }
    let mut groups: Vec<Group> = Vec::new();
    let mut of_triangle = vec![u32::MAX; mesh.triangles.len()];
    let mut lookup: HashMap<(i32, i32, i32, i64), u32, FastHash> = HashMap::default();
    let mut total_area = 0.0;
    for (t, slot) in of_triangle.iter_mut().enumerate() {
        let Some(n) = mesh.face_normal(t) else {
            continue;
        };
        let area = mesh.face_area(t);
        if area.is_nan() || area <= 0.0 || !n.is_finite() {
            continue;
        }
        total_area += area;
        let [a, b, c] = mesh.triangle(t);
        let centroid = (a.as_dvec3() + b.as_dvec3() + c.as_dvec3()) / 3.0;
        let d = n.dot(centroid);
        let key = (
            (n.x * 60.0).round() as i32,
            (n.y * 60.0).round() as i32,
            (n.z * 60.0).round() as i32,
            (d / (2.0 * CAD_OFFSET_MM)).round() as i64,
        );
        let g = *lookup.entry(key).or_insert_with(|| {
            groups.push(Group {
                normal_sum: DVec3::ZERO,
                offset_sum: 0.0,
                area: 0.0,
                centroid_sum: DVec3::ZERO,
            });
            (groups.len() - 1) as u32
        });
        let group = &mut groups[g as usize];
        group.normal_sum += n * area;
        group.offset_sum += d * area;
        group.area += area;
        group.centroid_sum += centroid * area;
        *slot = g;
    }
    // Merge groups split by the bins' edges (largest first, each into the first it matches).
    let mut order: Vec<usize> = (0..groups.len()).collect();
    order.sort_by(|&a, &b| groups[b].area.total_cmp(&groups[a].area).then(a.cmp(&b)));
    order.truncate(400);
    let mut merged_into = vec![u32::MAX; groups.len()];
    let mut faces: Vec<usize> = Vec::new();
    for &g in &order {
        let n = groups[g].normal_sum.normalize_or_zero();
        let d = groups[g].offset_sum / groups[g].area;
        let home = faces.iter().copied().find(|&f| {
            let nf = groups[f].normal_sum.normalize_or_zero();
            let df = groups[f].offset_sum / groups[f].area;
            nf.dot(n) > CAD_NORMAL_DEG.to_radians().cos() && (df - d).abs() < CAD_OFFSET_MM
        });
        match home {
            Some(f) => merged_into[g] = f as u32,
            None => {
                merged_into[g] = g as u32;
                faces.push(g);
            }
        }
    }
    let mut area = vec![0.0; groups.len()];
    for (g, group) in groups.iter().enumerate() {
        if merged_into[g] != u32::MAX {
            area[merged_into[g] as usize] += group.area;
        }
    }
    faces.sort_by(|&a, &b| area[b].total_cmp(&area[a]).then(a.cmp(&b)));
    faces.retain(|&f| area[f] >= 0.005 * total_area);
    faces.truncate(CAD_FACES);
    let mut face_of_group = vec![u32::MAX; groups.len()];
    for (k, &f) in faces.iter().enumerate() {
        for g in 0..groups.len() {
            if merged_into[g] == f as u32 {
                face_of_group[g] = k as u32;
            }
        }
    }
    for slot in of_triangle.iter_mut() {
        if *slot != u32::MAX {
            *slot = face_of_group[*slot as usize];
        }
    }
    // Extents and kept points from area-uniform samples of each face.
    let samples = sample_surface(mesh, 20_000, 0x9a7e);
    let mut points: Vec<Vec<DVec3>> = vec![Vec::new(); faces.len()];
    for (p, &t) in samples.points.iter().zip(&samples.triangles) {
        let f = of_triangle[t as usize];
        if f != u32::MAX {
            points[f as usize].push(p.as_dvec3());
        }
    }
    let segments = faces
        .iter()
        .zip(points)
        .filter_map(|(&f, pts)| {
            let mut normal_sum = DVec3::ZERO;
            let mut offset = 0.0;
            let mut centroid = DVec3::ZERO;
            let mut a = 0.0;
            for (g, group) in groups.iter().enumerate() {
                if merged_into[g] == f as u32 {
                    normal_sum += group.normal_sum;
                    offset += group.offset_sum;
                    centroid += group.centroid_sum;
                    a += group.area;
                }
            }
            let normal = normal_sum.try_normalize()?;
            let extent_mm = extents(&pts).unwrap_or([a.sqrt(), a.sqrt()]);
            Some(PlanarSegment {
                normal,
                offset_mm: offset / a,
                centroid: centroid / a,
                area_mm2: a,
                extent_mm,
                points: thin(pts, FACE_POINTS),
            })
        })
        .collect();
    (segments, of_triangle)
}

/// The two in-plane extents of points on a face (sqrt(12 λ) of the scatter's larger
/// eigenvalues).
fn extents(points: &[DVec3]) -> Option<[f64; 2]> {
    let (_, values) = fit_plane(points.iter().map(|p| (*p, 1.0)))?;
    Some([
        (12.0 * values[2].max(0.0)).sqrt(),
        (12.0 * values[1].max(0.0)).sqrt(),
    ])
}

/// At most `max` of `points`, evenly strided.
fn thin(points: Vec<DVec3>, max: usize) -> Vec<DVec3> {
    if points.len() <= max {
        return points;
    }
    let stride = points.len().div_ceil(max);
    points.into_iter().step_by(stride).collect()
}

/// Indices `0..len` evenly strided to at most `max`.
fn strided(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let stride = len.div_ceil(max.max(1)).max(1);
    (0..len).step_by(stride)
}

/// An even spatial subset of about `max` of the scan's points: the first point of each cell
/// of a cubic grid sized for that many on a surface (a raster scan strided by index would keep
/// whole rows and drop whole columns).
fn voxel_subset(scan: &Scan, max: usize) -> Vec<usize> {
    let n = scan.points.len();
    if n <= max {
        return (0..n).collect();
    }
    let cell = scan.spacing_mm.max(1e-3) * (n as f64 / max as f64).sqrt();
    let mut taken: HashMap<(i64, i64, i64), (), FastHash> = HashMap::default();
    let mut out = Vec::new();
    for (i, p) in scan.points.iter().enumerate() {
        let key = (
            (p.x as f64 / cell).floor() as i64,
            (p.y as f64 / cell).floor() as i64,
            (p.z as f64 / cell).floor() as i64,
        );
        if taken.insert(key, ()).is_none() {
            out.push(i);
        }
    }
    out
}

/// The scan's flat faces (robot frame), largest first: deterministic region growing over an
/// even subset of the scan's points, on their normals turned towards `eye` (the camera).
pub fn scan_planes(scan: &Scan, eye: DVec3, max_points: usize) -> Vec<PlanarSegment> {
    let mut points = Vec::new();
    let mut normals = Vec::new();
    for i in voxel_subset(scan, max_points) {
        let n = scan.normals[i].as_dvec3();
        if n == DVec3::ZERO || !n.is_finite() {
            continue;
        }
        let p = scan.points[i].as_dvec3();
        points.push(p);
        normals.push(if n.dot(eye - p) < 0.0 { -n } else { n });
    }
    if points.len() < 30 {
        return Vec::new();
    }
    let as_f32: Vec<Vec3> = points.iter().map(|p| p.as_vec3()).collect();
    let index = PointIndex::new(&as_f32);
    let spacing = median_spacing(&as_f32, &index);
    let radius = (2.5 * spacing) as f32;
    // Flat points seed first: the agreement of each normal with its neighbours'.
    let flatness: Vec<f64> = (0..points.len())
        .map(|i| {
            let near = index.k_nearest(as_f32[i], 9);
            let sum: f64 = near.iter().map(|(j, _)| normals[*j].dot(normals[i])).sum();
            sum / near.len().max(1) as f64
        })
        .collect();
    let mut seeds: Vec<usize> = (0..points.len()).collect();
    seeds.sort_by(|&a, &b| flatness[b].total_cmp(&flatness[a]).then(a.cmp(&b)));
    let cos_grow = 12.0_f64.to_radians().cos();
    let tolerance_mm = (3.0 * spacing).clamp(0.8, 3.0);
    let mut label = vec![u32::MAX; points.len()];
    let mut regions: Vec<Vec<usize>> = Vec::new();
    let min_size = (points.len() / 200).max(40);
    for &seed in &seeds {
        if label[seed] != u32::MAX || flatness[seed] < 4.0_f64.to_radians().cos() {
            continue;
        }
        let id = regions.len() as u32;
        let mut plane = (points[seed], normals[seed]);
        let mut region = Vec::new();
        for _pass in 0..3 {
            // Grow the connected set of free points on the plane, with its normal.
            for &i in &region {
                label[i] = u32::MAX;
            }
            region.clear();
            let mut queue = vec![seed];
            label[seed] = id;
            while let Some(i) = queue.pop() {
                region.push(i);
                for j in index.within_unordered(as_f32[i], radius) {
                    if label[j] != u32::MAX
                        || normals[j].dot(plane.1) < cos_grow
                        || (points[j] - plane.0).dot(plane.1).abs() > tolerance_mm
                    {
                        continue;
                    }
                    label[j] = id;
                    queue.push(j);
                }
            }
            region.sort_unstable();
            let Some((fit, _)) = fit_plane(region.iter().map(|&i| (points[i], 1.0))) else {
                break;
            };
            let n = if fit.normal.dot(plane.1) < 0.0 {
                -fit.normal
            } else {
                fit.normal
            };
            plane = (fit.point, n);
        }
        if region.len() < min_size {
            // Too small to be a face: its points stay taken (they seed nothing again).
            regions.push(Vec::new());
            continue;
        }
        regions.push(region);
    }
    let mut segments: Vec<(usize, PlanarSegment)> = regions
        .into_iter()
        .filter(|r| !r.is_empty())
        .filter_map(|region| {
            let pts: Vec<DVec3> = region.iter().map(|&i| points[i]).collect();
            let (fit, _) = fit_plane(pts.iter().map(|p| (*p, 1.0)))?;
            let mean_normal: DVec3 = region.iter().map(|&i| normals[i]).sum();
            let normal = if fit.normal.dot(mean_normal) < 0.0 {
                -fit.normal
            } else {
                fit.normal
            };
            let extent_mm = extents(&pts)?;
            Some((
                region.len(),
                PlanarSegment {
                    normal,
                    offset_mm: normal.dot(fit.point),
                    centroid: fit.point,
                    area_mm2: extent_mm[0] * extent_mm[1],
                    extent_mm,
                    points: thin(pts, FACE_POINTS),
                },
            ))
        })
        .collect();
    segments.sort_by_key(|s| std::cmp::Reverse(s.0));
    segments.into_iter().map(|(_, s)| s).collect()
}

/// How many of `faces` of at least 5 % of the largest's area point in directions at least 20°
/// apart from each other (greedy, largest first).
fn distinct_directions(faces: &[PlanarSegment]) -> usize {
    let largest = faces.first().map_or(0.0, |f| f.area_mm2);
    let mut kept: Vec<DVec3> = Vec::new();
    for f in faces.iter().filter(|f| f.area_mm2 >= 0.05 * largest) {
        if kept
            .iter()
            .all(|k| k.dot(f.normal) < PARALLEL_DEG.to_radians().cos())
        {
            kept.push(f.normal);
        }
    }
    kept.len()
}

/// The rotation taking unit `a1`, `b1` (non-parallel) onto `a2`, `b2` as well as one can: the
/// symmetric triad of their sum and difference.
fn rotation_from_pairs(a1: DVec3, b1: DVec3, a2: DVec3, b2: DVec3) -> Option<DMat3> {
    let frame = |a: DVec3, b: DVec3| -> Option<DMat3> {
        let e1 = (a + b).try_normalize()?;
        let e2 = (a - b).try_normalize()?;
        let e2 = (e2 - e1 * e1.dot(e2)).try_normalize()?;
        Some(DMat3::from_cols(e1, e2, e1.cross(e2)))
    };
    let f1 = frame(a1, b1)?;
    let f2 = frame(a2, b2)?;
    Some(f2 * f1.transpose())
}

/// The CAD's dense samples for scoring: points, outward normals and a grid over them; and,
/// for a large CAD, what the candidates' visibility is computed from ([`CandidateView`]).
struct CadSamples {
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
    /// Each sample's triangle.
    triangles: Vec<u32>,
    grid: SampleGrid,
    /// A sample counts as near a point within this, mm (3 spacings and 1 mm).
    near_mm: f64,
    area_per_sample: f64,
    /// Built on first use by [`refine`] (`None` inside: the CAD is small enough as it is).
    view: std::cell::OnceCell<Option<CandidateView>>,
}

impl CadSamples {
    fn new(mesh: &Mesh) -> CadSamples {
        let s = sample_surface(mesh, CAD_SAMPLES, 0x5c0e);
        let index = PointIndex::new(&s.points);
        let spacing_mm = median_spacing(&s.points, &index);
        let area: f64 = (0..mesh.triangles.len()).map(|t| mesh.face_area(t)).sum();
        let area_per_sample = area / s.points.len().max(1) as f64;
        let near_mm = 3.0 * spacing_mm + 1.0;
        CadSamples {
            grid: SampleGrid::new(&s.points, near_mm),
            points: s.points,
            normals: s.normals,
            triangles: s.triangles,
            near_mm,
            area_per_sample,
            view: std::cell::OnceCell::new(),
        }
    }

    /// The plane distance of `p` (CAD frame) to the CAD near it, when its nearest sample is
    /// close and (with `normal`, CAD frame, towards the camera) the normals agree.
    fn distance(&self, p: DVec3, normal: Option<DVec3>) -> Option<f64> {
        let j = self
            .grid
            .nearest_within(&self.points, p.as_vec3(), self.near_mm)?;
        let n = self.normals[j].as_dvec3();
        if let Some(ns) = normal {
            if ns.dot(n) < NORMAL_AGREEMENT {
                return None;
            }
        }
        Some((p - self.points[j].as_dvec3()).dot(n).abs())
    }
}

/// A uniform grid over points (cells at least the search radius, at most about four million
/// of them): the nearest point within the radius from the 27 cells around a query, and nothing
/// at once for a query outside the points' box. The same answers as the nearest neighbour of
/// the k-d tree limited to the radius, at a fraction of its cost for the pre-score's many
/// queries far from the CAD.
struct SampleGrid {
    origin: Vec3,
    cell: f32,
    dims: [usize; 3],
    /// Start of each cell's points in `order` (cells in x-fastest order; one more at the end).
    start: Vec<u32>,
    order: Vec<u32>,
}

impl SampleGrid {
    fn new(points: &[Vec3], radius_mm: f64) -> SampleGrid {
        let (lo, hi) = points.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        if points.is_empty() || !lo.is_finite() || !hi.is_finite() {
            return SampleGrid {
                origin: Vec3::ZERO,
                cell: 1.0,
                dims: [0; 3],
                start: vec![0],
                order: Vec::new(),
            };
        }
        let size = (hi - lo).as_dvec3() + DVec3::splat(1e-3);
        let cell = (radius_mm.max(1e-3)).max((size.x * size.y * size.z / 4.0e6).cbrt());
        let dims = [size.x, size.y, size.z].map(|s| ((s / cell).floor() as usize + 1).max(1));
        let cell = cell as f32;
        let of = |p: &Vec3| {
            let c = ((*p - lo) / cell).floor();
            let [x, y, z] = [c.x, c.y, c.z].map(|v| v.max(0.0) as usize);
            (x.min(dims[0] - 1) + dims[0] * (y.min(dims[1] - 1) + dims[1] * z.min(dims[2] - 1)))
                as u32
        };
        let cells: Vec<u32> = points.iter().map(of).collect();
        let mut start = vec![0u32; dims[0] * dims[1] * dims[2] + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for k in 1..start.len() {
            start[k] += start[k - 1];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        SampleGrid {
            origin: lo,
            cell,
            dims,
            start,
            order,
        }
    }

    /// The nearest of `points` (those the grid was built on) to `p` within `radius_mm` (at
    /// most the cell size); ties to the lower index.
    fn nearest_within(&self, points: &[Vec3], p: Vec3, radius_mm: f64) -> Option<usize> {
        let c = (p - self.origin) / self.cell;
        if !c.is_finite() {
            return None;
        }
        let r2 = (radius_mm * radius_mm) as f32;
        let mut best: Option<(f32, u32)> = None;
        let range = |v: f32, n: usize| -> Option<(usize, usize)> {
            let k = v.floor();
            if k < -1.0 || k > n as f32 {
                return None;
            }
            let k = k as i64;
            Some((
                (k - 1).max(0) as usize,
                ((k + 1).min(n as i64 - 1)) as usize,
            ))
        };
        let (x0, x1) = range(c.x, self.dims[0])?;
        let (y0, y1) = range(c.y, self.dims[1])?;
        let (z0, z1) = range(c.z, self.dims[2])?;
        for z in z0..=z1 {
            for y in y0..=y1 {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (a, b) = (self.start[row + x0], self.start[row + x1 + 1]);
                for &i in &self.order[a as usize..b as usize] {
                    let d2 = (points[i as usize] - p).length_squared();
                    if d2 <= r2 && best.is_none_or(|(bd, bi)| d2 < bd || (d2 == bd && i < bi)) {
                        best = Some((d2, i));
                    }
                }
            }
        }
        best.map(|(_, i)| i as usize)
    }
}

/// The candidates' visibility on a large CAD: a coarser copy of it for their depth buffers
/// (vertices clustered on a grid of [`PROXY_CELL_MM`], each cell kept at one of its vertices,
/// collapsed triangles dropped), and the CAD's scoring samples tested against that buffer in
/// place of fresh samples of its million triangles for each candidate.
struct CandidateView {
    proxy: Mesh,
}

impl CandidateView {
    /// `None` when clustering would not halve the triangles (the CAD is rendered as it is).
    fn new(mesh: &Mesh) -> Option<CandidateView> {
        if mesh.triangles.len() < PROXY_MIN_TRIANGLES {
            return None;
        }
        let cell = PROXY_CELL_MM;
        let mut kept: HashMap<(i32, i32, i32), u32, FastHash> = HashMap::default();
        let mut positions = Vec::new();
        let remap: Vec<u32> = mesh
            .positions
            .iter()
            .map(|p| {
                let c = (p.as_dvec3() / cell).floor();
                let key = (c.x as i32, c.y as i32, c.z as i32);
                *kept.entry(key).or_insert_with(|| {
                    positions.push(*p);
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        let triangles: Vec<[u32; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|v| remap[v as usize]))
            .filter(|[a, b, c]| a != b && b != c && a != c)
            .collect();
        if triangles.is_empty() || 2 * triangles.len() > mesh.triangles.len() {
            return None;
        }
        Some(CandidateView {
            proxy: Mesh {
                positions,
                triangles,
                normals: None,
                faces: None,
            },
        })
    }

    /// The CAD's samples visible from `view` with the CAD at `pose` (at most `count`, their
    /// normals turned towards the camera), by the depth buffer of the coarser copy.
    fn visible(
        &self,
        samples: &CadSamples,
        view: &View,
        pose: &DAffine3,
        config: &Config,
    ) -> crate::visibility::Surface {
        let clip_from_cad = view.clip_from_robot() * glam::DMat4::from(*pose);
        let depth =
            crate::visibility::rasterize(&self.proxy, &clip_from_cad, view.width, view.height);
        let seen = crate::visibility::visible(
            &depth,
            &clip_from_cad,
            &samples.points,
            config.visibility.tolerance_mm,
        );
        let eye = pose.inverse().transform_point3(DVec3::from_array(view.eye));
        let mut out = crate::visibility::Surface::default();
        for (k, _) in seen
            .iter()
            .enumerate()
            .filter(|(_, s)| **s)
            .take(config.samples)
        {
            let p = samples.points[k];
            let n = samples.normals[k];
            let n = if n.as_dvec3().dot(eye - p.as_dvec3()) < 0.0 {
                -n
            } else {
                n
            };
            out.points.push(p);
            out.normals.push(n);
            out.triangles.push(samples.triangles[k]);
        }
        out
    }
}

/// A multiplicative hash (FxHash's step) for the integer cell keys of the CAD's triangles, the
/// clustering's vertices, the scan's voxels and rays: SipHash, the standard one, is several
/// times slower on a million keys, and none of these maps is iterated (their order does not
/// matter) or keyed by anything an attacker chooses.
#[derive(Default, Clone, Copy)]
struct FastHasher(u64);

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(u64::from(v as u32));
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

type FastHash = std::hash::BuildHasherDefault<FastHasher>;

/// What the scanner saw along each ray: the nearest scan point's range per small solid-angle
/// bin seen from the camera (bins with at least two points).
struct SeenRanges {
    eye: DVec3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    bin: f64,
    nearest_mm: HashMap<(i32, i32), (f64, u32), FastHash>,
}

impl SeenRanges {
    fn new(scan: &Scan, view: &View) -> Option<SeenRanges> {
        let eye = DVec3::from_array(view.eye);
        let forward = view.forward().try_normalize()?;
        let right = forward.cross(DVec3::from_array(view.up)).try_normalize()?;
        let up = right.cross(forward);
        let centre = scan.points.iter().map(|p| p.as_dvec3()).sum::<DVec3>()
            / scan.points.len().max(1) as f64;
        let distance = (centre - eye).dot(forward).max(1.0);
        let bin = 2.5 * scan.spacing_mm / distance;
        let mut seen = SeenRanges {
            eye,
            forward,
            right,
            up,
            bin,
            nearest_mm: HashMap::default(),
        };
        for p in &scan.points {
            if let Some((key, range)) = seen.key(p.as_dvec3()) {
                let e = seen.nearest_mm.entry(key).or_insert((range, 0));
                e.0 = e.0.min(range);
                e.1 += 1;
            }
        }
        Some(seen)
    }

    fn key(&self, p: DVec3) -> Option<((i32, i32), f64)> {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        if z <= 1.0 {
            return None;
        }
        let u = d.dot(self.right) / z / self.bin;
        let v = d.dot(self.up) / z / self.bin;
        if !(u.abs() < 1e9 && v.abs() < 1e9) {
            return None;
        }
        Some(((u.floor() as i32, v.floor() as i32), d.length()))
    }

    /// The fraction of the scan's area the CAD at `pose` puts in front of what the scanner
    /// saw (material the scanner's rays went through): the CAD's samples facing the camera
    /// that lie more than 2 mm nearer than the nearest scan point of their ray, as area, over
    /// the scan's area.
    fn see_through(&self, cad: &CadSamples, pose: &DAffine3, scan: &Scan) -> f64 {
        let mut through = 0usize;
        for (p, n) in cad.points.iter().zip(&cad.normals) {
            let q = pose.transform_point3(p.as_dvec3());
            let towards = (self.eye - q).normalize_or_zero();
            if pose.transform_vector3(n.as_dvec3()).dot(towards) < 0.3 {
                continue;
            }
            let Some((key, range)) = self.key(q) else {
                continue;
            };
            if let Some(&(nearest, count)) = self.nearest_mm.get(&key) {
                if count >= 2 && range < nearest - 2.0 {
                    through += 1;
                }
            }
        }
        let scan_area = scan.points.len() as f64 * scan.spacing_mm * scan.spacing_mm;
        through as f64 * cad.area_per_sample / scan_area.max(1e-9)
    }
}

/// The scan's points with their normals turned towards the camera, strided to at most `max`.
fn scan_subset(scan: &Scan, eye: DVec3, max: usize) -> Vec<(DVec3, Option<DVec3>)> {
    strided(scan.points.len(), max)
        .map(|i| {
            let p = scan.points[i].as_dvec3();
            let n = scan.normals[i].as_dvec3();
            let n = (n != DVec3::ZERO).then(|| if n.dot(eye - p) < 0.0 { -n } else { n });
            (p, n)
        })
        .collect()
}

/// Fitness and RMSE of `pose`: the fraction of `points` within `within_mm` of the CAD with
/// normals agreeing, and the RMSE of their distances.
fn score(
    cad: &CadSamples,
    points: &[(DVec3, Option<DVec3>)],
    pose: &DAffine3,
    within_mm: f64,
) -> (f64, f64) {
    let cad_from_robot = pose.inverse();
    let mut inliers = 0usize;
    let mut sum_sq = 0.0;
    for (p, n) in points {
        let q = cad_from_robot.transform_point3(*p);
        let nq = n.map(|n| cad_from_robot.transform_vector3(n));
        if let Some(d) = cad.distance(q, nq) {
            if d <= within_mm {
                inliers += 1;
                sum_sq += d * d;
            }
        }
    }
    (
        inliers as f64 / points.len().max(1) as f64,
        (sum_sq / inliers.max(1) as f64).sqrt(),
    )
}

/// Places the CAD model on the scan with no initial pose (see the module's steps): the best
/// placement, or [`Placed::Ambiguous`] when another fits about as well and moves
/// `weld_points_cad` (the job's weld points, CAD frame; the CAD's box corners when empty) by
/// more than the local threshold. The candidates are refined with `pipeline`'s ICP settings,
/// visibility from `view` at each candidate. [`Placer`] runs the same one candidate at a time.
///
/// Errors: [`PlacementFailure::TooLittle`] when the scan shows fewer than two faces at an
/// angle and is neither curved nor stepped (parallel faces at different heights),
/// [`PlacementFailure::NoFit`] when no candidate fits (a scan of another part).
pub fn place(
    pipeline: &Pipeline<'_>,
    cad: &Cad,
    scan: &Scan,
    view: &View,
    weld_points_cad: &[DVec3],
    config: &PlacementConfig,
) -> Result<Placed> {
    let mut placer = Placer::new(pipeline, cad, scan, view, weld_points_cad, config)?;
    while placer.step().is_some() {}
    placer.finish()
}

/// How far a [`Placer`] has come: `done` of `total` candidates refined by ICP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PlacerProgress {
    /// Candidates refined so far.
    pub done: usize,
    /// Candidates to refine (after the pre-score).
    pub total: usize,
    /// What the step did: "refine" (one candidate by ICP).
    pub stage: &'static str,
}

/// [`place`] one step at a time, so a caller can show progress and cancel between steps:
/// [`Placer::new`] segments the scan and the CAD, makes the candidates and pre-scores them;
/// each [`Placer::step`] refines one candidate; [`Placer::finish`] refines the leaders again
/// and applies the ambiguity gate.
pub struct Placer<'a, 'p> {
    pipeline: &'a Pipeline<'p>,
    cad: &'a Cad,
    scan: &'a Scan,
    view: &'a View,
    weld_points_cad: &'a [DVec3],
    config: PlacementConfig,
    samples: CadSamples,
    poses: Vec<DAffine3>,
    candidates: usize,
    ranked: Vec<(f64, usize)>,
    within_mm: f64,
    scored: Vec<(DVec3, Option<DVec3>)>,
    quick: crate::job::IcpConfig,
    seen: Option<SeenRanges>,
    refined: Vec<Placement>,
    done: usize,
}

impl<'a, 'p> Placer<'a, 'p> {
    /// The placement's first stages (see [`place`] for the arguments and the errors of this
    /// part: [`PlacementFailure::TooLittle`]).
    pub fn new(
        pipeline: &'a Pipeline<'p>,
        cad: &'a Cad,
        scan: &'a Scan,
        view: &'a View,
        weld_points_cad: &'a [DVec3],
        config: &PlacementConfig,
    ) -> Result<Placer<'a, 'p>> {
        let fail = |fault| Error::Placement {
            fault,
            file: scan.name.clone(),
        };
        let settings = pipeline.config();
        let eye = DVec3::from_array(view.eye);
        let scan_faces = scan_planes(scan, eye, config.segment_points);
        let curved = is_curved(scan, eye, &scan_faces);
        if let Some(faces) = too_little(&scan_faces, curved) {
            return Err(fail(PlacementFailure::TooLittle { faces }));
        }
        let (cad_faces, _) = cad_faces(&cad.mesh);
        let samples = CadSamples::new(&cad.mesh);
        let poses = candidate_poses(scan, eye, &scan_faces, curved, &cad_faces, &samples, config);
        let candidates = poses.len();

        // Pre-score every pose on a few dozen points, the best 150 again on a few hundred (3 mm,
        // before ICP); keep the best few.
        let rank = |points: &[(DVec3, Option<DVec3>)], among: &mut dyn Iterator<Item = usize>| {
            let mut ranked: Vec<(f64, usize)> = among
                .map(|k| (score(&samples, points, &poses[k], PRESCORE_MM).0, k))
                .filter(|(f, _)| *f > 0.3)
                .collect();
            ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            ranked
        };
        let mut first = rank(
            &scan_subset(scan, eye, PRESCORE_FIRST),
            &mut (0..poses.len()),
        );
        first.truncate(150);
        let mut ranked = rank(
            &scan_subset(scan, eye, PRESCORE_POINTS),
            &mut first.iter().map(|(_, k)| *k),
        );
        ranked.truncate(config.refine);

        let within_mm = settings.thresholds.local_mm;
        let scored = scan_subset(scan, eye, config.score_points);
        let quick = crate::job::IcpConfig {
            max_points: CANDIDATE_ICP_POINTS.min(settings.icp.max_points),
            ..settings.icp
        };
        let seen = SeenRanges::new(scan, view);
        Ok(Placer {
            pipeline,
            cad,
            scan,
            view,
            weld_points_cad,
            config: *config,
            samples,
            poses,
            candidates,
            ranked,
            within_mm,
            scored,
            quick,
            seen,
            refined: Vec::new(),
            done: 0,
        })
    }

    /// Candidate poses generated from the planes (after deduplication).
    pub fn candidates(&self) -> usize {
        self.candidates
    }

    /// Candidates [`Placer::step`] refines (after the pre-score).
    pub fn total(&self) -> usize {
        self.ranked.len()
    }

    /// Refines the next candidate (visibility from the view at it, then ICP, then its score);
    /// `None` once every candidate is refined.
    pub fn step(&mut self) -> Option<PlacerProgress> {
        let &(_, k) = self.ranked.get(self.done)?;
        if let Some(registration) = refine(
            self.pipeline,
            self.cad,
            self.scan,
            self.view,
            self.poses[k],
            &self.quick,
            Some(&self.samples),
        ) {
            let placement = self.judge(registration);
            self.refined.push(placement);
        }
        self.done += 1;
        Some(PlacerProgress {
            done: self.done,
            total: self.ranked.len(),
            stage: "refine",
        })
    }

    fn judge(&self, registration: Registration) -> Placement {
        let pose = registration.robot_from_cad;
        let (fitness, rmse_mm) = score(&self.samples, &self.scored, &pose, self.within_mm);
        let see_through = self
            .seen
            .as_ref()
            .map_or(0.0, |s| s.see_through(&self.samples, &pose, self.scan));
        Placement {
            robot_from_cad: pose,
            fitness,
            rmse_mm,
            see_through,
            registration,
        }
    }

    /// The remaining candidates refined, then the leaders again with the full ICP and the
    /// ambiguity gate: [`place`]'s result. Errors: [`PlacementFailure::NoFit`].
    pub fn finish(mut self) -> Result<Placed> {
        while self.step().is_some() {}
        let fail = |fault| Error::Placement {
            fault,
            file: self.scan.name.clone(),
        };
        let (pipeline, cad, scan, view) = (self.pipeline, self.cad, self.scan, self.view);
        let (config, within_mm, candidates) = (&self.config, self.within_mm, self.candidates);
        let settings = pipeline.config();
        let mut refined = std::mem::take(&mut self.refined);
        sort_placements(&mut refined);
        let marks = marks(cad, self.weld_points_cad);
        let distinct = distinct_placements(refined, &marks, within_mm);
        // The leaders again with the full ICP, visibility at their refined pose.
        let mut leaders: Vec<Placement> = distinct
            .into_iter()
            .take(4)
            .map(|p| {
                refine(
                    pipeline,
                    cad,
                    scan,
                    view,
                    p.robot_from_cad,
                    &settings.icp,
                    Some(&self.samples),
                )
                .map(|r| self.judge(r))
                .unwrap_or(p)
            })
            .collect();
        sort_placements(&mut leaders);
        let mut leaders = distinct_placements(leaders, &marks, within_mm);
        let Some(best) = leaders.first().cloned() else {
            return Err(fail(PlacementFailure::NoFit {
                fitness: 0.0,
                within_mm,
            }));
        };
        if best.fitness < config.min_fitness || best.score() < config.min_fitness {
            return Err(fail(PlacementFailure::NoFit {
                fitness: best.fitness,
                within_mm,
            }));
        }
        leaders.remove(0);
        let competing: Vec<Placement> = leaders
            .into_iter()
            .filter(|p| p.score() >= best.score() - config.margin)
            .filter(|p| {
                !maps_onto_itself(&marks, &best.robot_from_cad, &p.robot_from_cad, within_mm)
            })
            .collect();
        if competing.is_empty() {
            Ok(Placed::Placed {
                placement: best,
                candidates,
            })
        } else {
            Ok(Placed::Ambiguous { best, competing })
        }
    }
}

/// Best first: score, then RMSE, then the order they came in.
fn sort_placements(placements: &mut [Placement]) {
    placements.sort_by(|a, b| {
        b.score()
            .total_cmp(&a.score())
            .then(a.rmse_mm.total_cmp(&b.rmse_mm))
    });
}

/// The points (CAD frame) whose displacement tells placements apart: the weld points, else the
/// CAD box's corners.
pub fn marks(cad: &Cad, weld_points_cad: &[DVec3]) -> Vec<DVec3> {
    if !weld_points_cad.is_empty() {
        return weld_points_cad.to_vec();
    }
    cad.aabb.corners().to_vec()
}

/// The placements (best first) with those that put every mark within `within_mm` of where a
/// better one does left out.
fn distinct_placements(
    placements: Vec<Placement>,
    marks: &[DVec3],
    within_mm: f64,
) -> Vec<Placement> {
    let mut kept: Vec<Placement> = Vec::new();
    for p in placements {
        let same = kept.iter().any(|k| {
            marks.iter().all(|m| {
                (k.robot_from_cad.transform_point3(*m) - p.robot_from_cad.transform_point3(*m))
                    .length()
                    <= within_mm
            })
        });
        if !same {
            kept.push(p);
        }
    }
    kept
}

/// Whether pose `b` puts every mark within `within_mm` of where pose `a` puts some mark (the
/// weld points map onto themselves: a symmetry the scan cannot break does not matter).
fn maps_onto_itself(marks: &[DVec3], a: &DAffine3, b: &DAffine3, within_mm: f64) -> bool {
    let placed: Vec<DVec3> = marks.iter().map(|m| a.transform_point3(*m)).collect();
    marks.iter().all(|m| {
        let q = b.transform_point3(*m);
        placed.iter().any(|p| (*p - q).length() <= within_mm)
    })
}

/// Visibility from `view` at `pose`, then ICP from it; `None` when either cannot be done.
/// With `samples` and a large CAD, the visibility is [`CandidateView`]'s (a coarser copy's
/// depth buffer, the scoring samples), else the pipeline's.
fn refine(
    pipeline: &Pipeline<'_>,
    cad: &Cad,
    scan: &Scan,
    view: &View,
    pose: DAffine3,
    icp: &crate::job::IcpConfig,
    samples: Option<&CadSamples>,
) -> Option<Registration> {
    let fast = samples.and_then(|s| {
        s.view
            .get_or_init(|| CandidateView::new(&cad.mesh))
            .as_ref()
            .map(|v| v.visible(s, view, &pose, pipeline.config()))
    });
    let surface = match fast {
        Some(surface) => surface,
        None => {
            pipeline
                .visibility(cad, view, pose, None, &mut NoHooks)
                .ok()?
                .surface
        }
    };
    if surface.len() < 10 {
        return None;
    }
    register(&surface, scan.view(), pose, icp, |_| true).ok()
}

/// Candidate poses, deduplicated, in a deterministic order: from matched plane pairs, and on a
/// `curved` scan (see [`is_curved`]) or one where the pairs give none (parallel faces only)
/// from a fixed set of rotations as well ([`sampled_poses`]).
fn candidate_poses(
    scan: &Scan,
    eye: DVec3,
    scan_faces: &[PlanarSegment],
    curved: bool,
    cad_faces: &[PlanarSegment],
    samples: &CadSamples,
    config: &PlacementConfig,
) -> Vec<DAffine3> {
    let mut poses = plane_pair_poses(scan_faces, cad_faces, config);
    if poses.is_empty() || curved {
        poses.extend(sampled_poses(scan, eye, samples));
    }
    poses
}

/// Candidate poses from matched plane pairs, deduplicated, in a deterministic order.
fn plane_pair_poses(
    scan_faces: &[PlanarSegment],
    cad_faces: &[PlanarSegment],
    config: &PlacementConfig,
) -> Vec<DAffine3> {
    let scan_faces = &scan_faces[..scan_faces.len().min(SCAN_FACES)];
    let tolerance = config.angle_tolerance_deg.to_radians();
    let cos_match = (1.5 * tolerance).cos();
    let cos_parallel = PARALLEL_DEG.to_radians().cos();
    // Scan faces big enough that the CAD must show a face of their normal.
    let largest = scan_faces.first().map_or(0.0, |f| f.area_mm2);
    let must_match: Vec<&PlanarSegment> = scan_faces
        .iter()
        .filter(|f| f.area_mm2 >= 0.05 * largest)
        .collect();
    let fits_inside = |s: &PlanarSegment, c: &PlanarSegment| {
        s.extent_mm[0] <= 1.2 * c.extent_mm[0] + 5.0 && s.extent_mm[1] <= 1.2 * c.extent_mm[1] + 5.0
    };
    let mut poses: Vec<DAffine3> = Vec::new();
    let push = |pose: DAffine3, poses: &mut Vec<DAffine3>| {
        let q = glam::DQuat::from_mat3(&pose.matrix3);
        let duplicate = poses.iter().any(|p| {
            let angle = glam::DQuat::from_mat3(&p.matrix3).angle_between(q);
            angle < 2.0_f64.to_radians() && (p.translation - pose.translation).length() < 3.0
        });
        if !duplicate {
            poses.push(pose);
        }
    };
    for (i, a) in scan_faces.iter().enumerate() {
        for b in &scan_faces[i + 1..] {
            let cos_ab = a.normal.dot(b.normal);
            if cos_ab.abs() > cos_parallel {
                continue;
            }
            let angle_ab = cos_ab.clamp(-1.0, 1.0).acos();
            for (ia, ca) in cad_faces.iter().enumerate() {
                if !fits_inside(a, ca) {
                    continue;
                }
                for (ib, cb) in cad_faces.iter().enumerate() {
                    if ia == ib || !fits_inside(b, cb) {
                        continue;
                    }
                    let angle_c = ca.normal.dot(cb.normal).clamp(-1.0, 1.0).acos();
                    if (angle_c - angle_ab).abs() > tolerance {
                        continue;
                    }
                    let Some(r) = rotation_from_pairs(ca.normal, cb.normal, a.normal, b.normal)
                    else {
                        continue;
                    };
                    // Every large scan face must have a CAD face of its normal.
                    if !must_match.iter().all(|s| {
                        cad_faces
                            .iter()
                            .any(|c| (r * c.normal).dot(s.normal) > cos_match)
                    }) {
                        continue;
                    }
                    for t in translations(r, (a, ca), (b, cb), scan_faces, cad_faces, cos_match) {
                        push(DAffine3::from_mat3_translation(r, t), &mut poses);
                    }
                }
            }
        }
    }
    poses
}

/// Scan points [`on_faces`] looks at (an even spatial subset).
const CURVED_POINTS: usize = 2_000;
/// A scan is curved when less than this fraction of its points lie on its flat faces.
const CURVED_BELOW: f64 = 0.5;
/// Rotations in the fixed set of [`sampled_poses`].
const SAMPLED_ROTATIONS: usize = 4_096;
/// Scan points each sampled rotation is pre-scored on (first every rotation on the fewer, then
/// the best [`SAMPLED_SECOND`] again on the more).
const SAMPLED_SCORE_POINTS: [usize; 2] = [32, 96];
/// Sampled rotations scored again on more points.
const SAMPLED_SECOND: usize = 256;
/// CAD samples whose visible part gives each sampled rotation's translation.
const SAMPLED_CAD_POINTS: usize = 3_000;
/// Sampled rotations kept for the quick ICP (best first, each at least
/// [`SAMPLED_APART_DEG`] from the better ones).
const SAMPLED_KEPT: usize = 16;
/// Smallest angle between two kept sampled rotations, degrees.
const SAMPLED_APART_DEG: f64 = 20.0;
/// Scan points of the quick ICP.
const QUICK_ICP_POINTS: usize = 200;
/// Iterations of the quick ICP.
const QUICK_ICP_ITERATIONS: usize = 20;

/// The scan's fault when it shows too little of the part to place it: fewer than two flat
/// faces at an angle (the number found), unless the scan is `curved` (a curved surface fixes
/// the pose without faces; [`is_curved`]) or shows parallel faces at different heights (a
/// step: [`is_stepped`]).
fn too_little(scan_faces: &[PlanarSegment], curved: bool) -> Option<usize> {
    let directions = distinct_directions(scan_faces);
    (directions < 2 && !curved && !is_stepped(scan_faces)).then_some(directions)
}

/// Whether two of the scan's faces of at least 5 % of the largest's area are parallel (within
/// 20°) and at least 5 mm apart: a floor and the tops of walls seen from above.
fn is_stepped(scan_faces: &[PlanarSegment]) -> bool {
    let largest = scan_faces.first().map_or(0.0, |f| f.area_mm2);
    let large: Vec<&PlanarSegment> = scan_faces
        .iter()
        .filter(|f| f.area_mm2 >= 0.05 * largest)
        .collect();
    let cos_parallel = PARALLEL_DEG.to_radians().cos();
    large.iter().enumerate().any(|(i, a)| {
        large[i + 1..].iter().any(|b| {
            a.normal.dot(b.normal) > cos_parallel
                && a.normal.dot(b.centroid - a.centroid).abs() >= 5.0
        })
    })
}

/// Whether the scan is mostly curved: fewer than half of an even subset of its points (with
/// normals) lie on its largest flat faces, those the plane pairs use ([`on_faces`]). (Measured:
/// 67-92 % on scans of the T-joint and the bracket, 14-31 % on the bunny's range scans, whose
/// curved surface the region growing cuts into some forty small patches.)
fn is_curved(scan: &Scan, eye: DVec3, scan_faces: &[PlanarSegment]) -> bool {
    on_faces(scan, eye, &scan_faces[..scan_faces.len().min(SCAN_FACES)]) < CURVED_BELOW
}

/// The fraction of an even subset of the scan's points (with normals) that lie on one of
/// `scan_faces`: within 1.5 mm of its plane, normal within 15° of its.
fn on_faces(scan: &Scan, eye: DVec3, scan_faces: &[PlanarSegment]) -> f64 {
    let points = scan_points_even(scan, eye, CURVED_POINTS);
    let with_normal: Vec<(DVec3, DVec3)> = points
        .iter()
        .filter_map(|(p, n)| n.map(|n| (*p, n)))
        .collect();
    if with_normal.is_empty() {
        return 1.0;
    }
    let cos_face = 15.0_f64.to_radians().cos();
    let on = with_normal
        .iter()
        .filter(|(p, n)| {
            scan_faces
                .iter()
                .any(|f| n.dot(f.normal) > cos_face && (f.normal.dot(*p) - f.offset_mm).abs() < 1.5)
        })
        .count();
    on as f64 / with_normal.len() as f64
}

/// An even spatial subset of about `max` scan points ([`voxel_subset`]) with their normals
/// turned towards the camera.
fn scan_points_even(scan: &Scan, eye: DVec3, max: usize) -> Vec<(DVec3, Option<DVec3>)> {
    voxel_subset(scan, max)
        .into_iter()
        .map(|i| {
            let p = scan.points[i].as_dvec3();
            let n = scan.normals[i].as_dvec3();
            let n =
                (n != DVec3::ZERO && n.is_finite())
                    .then(|| if n.dot(eye - p) < 0.0 { -n } else { n });
            (p, n)
        })
        .collect()
}

/// `n` rotations spread evenly over SO(3): the super-Fibonacci spiral (Alexa 2022), unit
/// quaternions of one half of the 3-sphere.
fn super_fibonacci(n: usize) -> Vec<DQuat> {
    let phi = std::f64::consts::SQRT_2;
    let psi = 1.533_751_168_755_204_3;
    let tau = std::f64::consts::TAU;
    (0..n)
        .map(|i| {
            let s = i as f64 + 0.5;
            let r = (s / n as f64).sqrt();
            let big_r = (1.0 - s / n as f64).sqrt();
            let alpha = tau * s / phi;
            let beta = tau * s / psi;
            DQuat::from_xyzw(
                r * alpha.sin(),
                r * alpha.cos(),
                big_r * beta.sin(),
                big_r * beta.cos(),
            )
            .normalize()
        })
        .collect()
}

/// Candidate poses that need no flat faces: each of a fixed, even set of rotations
/// ([`super_fibonacci`]) with the translation that puts the centroid of the CAD's part the
/// camera would see (facing it, in front in a coarse depth buffer) on the scan's centroid,
/// pre-scored on a few dozen scan points (a Gaussian of their distance to the CAD, normals
/// agreeing); the best few well apart, each moved by a quick ICP against the CAD's samples.
fn sampled_poses(scan: &Scan, eye: DVec3, samples: &CadSamples) -> Vec<DAffine3> {
    let scan_points = scan_points_even(scan, eye, QUICK_ICP_POINTS);
    let scan_points: Vec<(DVec3, DVec3)> = scan_points
        .into_iter()
        .filter_map(|(p, n)| n.map(|n| (p, n)))
        .collect();
    if scan_points.len() < 10 || samples.points.is_empty() {
        return Vec::new();
    }
    let scan_centre =
        scan.points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / scan.points.len() as f64;
    let Some(forward) = (scan_centre - eye).try_normalize() else {
        return Vec::new();
    };
    let right = forward.any_orthonormal_vector();
    let up = forward.cross(right);
    let cad: Vec<(DVec3, DVec3)> = strided(samples.points.len(), SAMPLED_CAD_POINTS)
        .map(|j| (samples.points[j].as_dvec3(), samples.normals[j].as_dvec3()))
        .collect();
    // The few CAD samples in an index of their own: the many look-ups below stay cheap.
    let coarse = Coarse {
        index: PointIndex::new(&cad.iter().map(|(p, _)| p.as_vec3()).collect::<Vec<_>>()),
        points: &cad,
    };
    let cad_centre = cad.iter().map(|(p, _)| *p).sum::<DVec3>() / cad.len() as f64;
    let radius = cad
        .iter()
        .map(|(p, _)| (*p - cad_centre).length())
        .fold(0.0, f64::max)
        .max(1.0);
    // A 64 x 64 depth buffer across the CAD's sphere, orthographic along the view.
    const GRID: usize = 64;
    let cell = 2.0 * radius / GRID as f64;
    let sigma = (radius / 20.0).max(2.0);
    let subset = |n: usize| -> Vec<(DVec3, DVec3)> {
        strided(scan_points.len(), n)
            .map(|i| scan_points[i])
            .collect()
    };
    let (few, more) = (
        subset(SAMPLED_SCORE_POINTS[0]),
        subset(SAMPLED_SCORE_POINTS[1]),
    );
    let mut depth = vec![f64::INFINITY; GRID * GRID];
    let mut ranked: Vec<(f64, usize, DAffine3)> = Vec::new();
    for (k, q) in super_fibonacci(SAMPLED_ROTATIONS).into_iter().enumerate() {
        let r = DMat3::from_quat(q);
        depth.fill(f64::INFINITY);
        let placed: Vec<(usize, f64, bool)> = cad
            .iter()
            .map(|(p, n)| {
                let x = r * (*p - cad_centre);
                let u = ((x.dot(right) + radius) / cell)
                    .floor()
                    .clamp(0.0, GRID as f64 - 1.0);
                let v = ((x.dot(up) + radius) / cell)
                    .floor()
                    .clamp(0.0, GRID as f64 - 1.0);
                let slot = v as usize * GRID + u as usize;
                let z = x.dot(forward);
                let facing = (r * *n).dot(forward) < -0.05;
                if facing && z < depth[slot] {
                    depth[slot] = z;
                }
                (slot, z, facing)
            })
            .collect();
        let mut sum = DVec3::ZERO;
        let mut count = 0usize;
        for ((p, _), (slot, z, facing)) in cad.iter().zip(&placed) {
            if *facing && *z < depth[*slot] + 2.0 * cell {
                sum += r * (*p - cad_centre);
                count += 1;
            }
        }
        if count == 0 {
            continue;
        }
        let t = scan_centre - sum / count as f64 - r * cad_centre;
        let pose = DAffine3::from_mat3_translation(r, t);
        let score = coarse.score(&few, &pose, sigma);
        ranked.push((score, k, pose));
    }
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    ranked.truncate(SAMPLED_SECOND);
    for entry in &mut ranked {
        entry.0 = coarse.score(&more, &entry.2, sigma);
    }
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let cos_apart = (0.5 * SAMPLED_APART_DEG.to_radians()).cos();
    let mut kept: Vec<DAffine3> = Vec::new();
    for (_, _, pose) in ranked {
        if kept.len() >= SAMPLED_KEPT {
            break;
        }
        let q = DQuat::from_mat3(&pose.matrix3);
        if kept
            .iter()
            .all(|k| DQuat::from_mat3(&k.matrix3).dot(q).abs() < cos_apart)
        {
            kept.push(pose);
        }
    }
    kept.into_iter()
        .map(|pose| quick_icp(&coarse, &scan_points, pose, sigma))
        .collect()
}

/// A few thousand of the CAD's samples (points, outward normals) and their index.
struct Coarse<'a> {
    index: PointIndex,
    points: &'a [(DVec3, DVec3)],
}

impl Coarse<'_> {
    /// How well `pose` puts `scan_points` (robot frame, normals towards the camera) on the CAD:
    /// the sum of a Gaussian of each point's distance to its nearest sample (`sigma_mm`),
    /// weighted by the agreement of their normals.
    fn score(&self, scan_points: &[(DVec3, DVec3)], pose: &DAffine3, sigma_mm: f64) -> f64 {
        let cad_from_robot = pose.inverse();
        scan_points
            .iter()
            .map(|(p, n)| {
                let x = cad_from_robot.transform_point3(*p);
                let Some((j, d)) = self.index.nearest(x.as_vec3()) else {
                    return 0.0;
                };
                let agree = cad_from_robot.transform_vector3(*n).dot(self.points[j].1);
                let d = d as f64;
                agree.max(0.0) * (-0.5 * d * d / (sigma_mm * sigma_mm)).exp()
            })
            .sum()
    }
}

/// A few ICP iterations of `pose` (CAD to robot) on `scan_points` (robot frame, normals towards
/// the camera) against a few thousand of the CAD's samples: each point paired with the foot on its nearest
/// sample's tangent plane (normals agreeing), the pairs farther from that plane than a shrinking
/// distance (from 3 `sigma_mm` down to 2 mm) left out, Horn's closed form (as eq. 10).
fn quick_icp(
    samples: &Coarse<'_>,
    scan_points: &[(DVec3, DVec3)],
    mut pose: DAffine3,
    sigma_mm: f64,
) -> DAffine3 {
    for iteration in 0..QUICK_ICP_ITERATIONS {
        let f = iteration as f64 / (QUICK_ICP_ITERATIONS - 1) as f64;
        let within = (3.0 * sigma_mm) * (1.0 - f) + 2.0 * f;
        let cad_from_robot = pose.inverse();
        let mut acc = RigidAccumulator::default();
        for (p, n) in scan_points {
            let x = cad_from_robot.transform_point3(*p);
            let Some((j, d)) = samples.index.nearest(x.as_vec3()) else {
                continue;
            };
            let (c, nc) = samples.points[j];
            let across = (x - c).dot(nc);
            // The plane distance counts: the few samples lie a few mm apart.
            if across.abs() > within
                || d as f64 > 3.0 * within
                || cad_from_robot.transform_vector3(*n).dot(nc) < NORMAL_AGREEMENT
            {
                continue;
            }
            let foot = x - nc * across;
            acc.add(foot, *p, 1.0);
        }
        if acc.weight() < 10.0 {
            break;
        }
        match acc.solve() {
            Some(next) if next.is_finite() => pose = next,
            _ => break,
        }
    }
    pose
}

/// Translations for rotation `r` with scan face `a` on CAD face `ca` and `b` on `cb`: a third
/// scan face across their common line on each CAD face of its normal, and the two faces'
/// extents along the line centred or aligned at either end.
fn translations(
    r: DMat3,
    (a, ca): (&PlanarSegment, &PlanarSegment),
    (b, cb): (&PlanarSegment, &PlanarSegment),
    scan_faces: &[PlanarSegment],
    cad_faces: &[PlanarSegment],
    cos_match: f64,
) -> Vec<DVec3> {
    let Some(u) = a.normal.cross(b.normal).try_normalize() else {
        return Vec::new();
    };
    let rows = |third: DVec3, rhs: f64| -> Option<DVec3> {
        let m = DMat3::from_cols(a.normal, b.normal, third).transpose();
        if m.determinant().abs() < 0.1 {
            return None;
        }
        Some(m.inverse() * DVec3::new(a.offset_mm - ca.offset_mm, b.offset_mm - cb.offset_mm, rhs))
    };
    let mut out = Vec::new();
    for c in scan_faces {
        if c.normal.dot(u).abs() < 0.35 {
            continue;
        }
        for cc in cad_faces {
            if (r * cc.normal).dot(c.normal) > cos_match {
                if let Some(t) = rows(c.normal, c.offset_mm - cc.offset_mm) {
                    out.push(t);
                }
            }
        }
    }
    // Along the line: the rotated CAD faces' range against the scan faces'.
    let rotation = DAffine3::from_mat3(r);
    let (sa, sb) = (
        a.range_along(u, &DAffine3::IDENTITY),
        b.range_along(u, &DAffine3::IDENTITY),
    );
    let (xa, xb) = (ca.range_along(u, &rotation), cb.range_along(u, &rotation));
    let (s_lo, s_hi) = (sa.0.min(sb.0), sa.1.max(sb.1));
    let (c_lo, c_hi) = (xa.0.min(xb.0), xa.1.max(xb.1));
    if s_lo.is_finite() && c_lo.is_finite() {
        for rhs in [
            0.5 * (s_lo + s_hi) - 0.5 * (c_lo + c_hi),
            s_lo - c_lo,
            s_hi - c_hi,
        ] {
            if let Some(t) = rows(u, rhs) {
                out.push(t);
            }
        }
    }
    out
}

/// Places the CAD by three points on it (CAD frame) and the three matching points on the scan
/// (robot frame): Horn's closed form (as eq. 10), then visibility from `view` and ICP, scored
/// like [`place`]'s candidates.
///
/// Errors: [`PlacementFailure::Collinear`] for points (nearly) on one line,
/// [`PlacementFailure::Mismatched`] when the two triangles' sides differ (by more than 3 mm
/// and 5 %), [`PlacementFailure::NoFit`] when the refined placement does not fit.
pub fn place_by_points(
    pipeline: &Pipeline<'_>,
    cad: &Cad,
    scan: &Scan,
    view: &View,
    cad_points: [DVec3; 3],
    scan_points: [DVec3; 3],
    config: &PlacementConfig,
) -> Result<Placement> {
    let fail = |fault| Error::Placement {
        fault,
        file: scan.name.clone(),
    };
    for (which, p) in [("CAD", &cad_points), ("scan", &scan_points)] {
        if !p.iter().all(|v| v.is_finite()) || collinear(p) {
            return Err(fail(PlacementFailure::Collinear { which }));
        }
    }
    for (first, second) in [(0, 1), (1, 2), (0, 2)] {
        let cad_mm = (cad_points[first] - cad_points[second]).length();
        let scan_mm = (scan_points[first] - scan_points[second]).length();
        if (cad_mm - scan_mm).abs() > 3.0_f64.max(0.05 * cad_mm) {
            return Err(fail(PlacementFailure::Mismatched {
                first,
                second,
                cad_mm,
                scan_mm,
            }));
        }
    }
    let mut acc = RigidAccumulator::default();
    for (p, q) in cad_points.iter().zip(&scan_points) {
        acc.add(*p, *q, 1.0);
    }
    let within_mm = pipeline.config().thresholds.local_mm;
    let no_fit = |fitness| fail(PlacementFailure::NoFit { fitness, within_mm });
    let start = acc.solve().ok_or_else(|| no_fit(0.0))?;
    let settings: &Config = pipeline.config();
    let registration =
        refine(pipeline, cad, scan, view, start, &settings.icp, None).ok_or_else(|| no_fit(0.0))?;
    let eye = DVec3::from_array(view.eye);
    let samples = CadSamples::new(&cad.mesh);
    let scored = scan_subset(scan, eye, config.score_points);
    let (fitness, rmse_mm) = score(&samples, &scored, &registration.robot_from_cad, within_mm);
    let see_through = SeenRanges::new(scan, view).map_or(0.0, |s| {
        s.see_through(&samples, &registration.robot_from_cad, scan)
    });
    if fitness < config.min_fitness || fitness - see_through < config.min_fitness {
        return Err(no_fit(fitness));
    }
    Ok(Placement {
        robot_from_cad: registration.robot_from_cad,
        fitness,
        rmse_mm,
        see_through,
        registration,
    })
}

/// Whether three points are (nearly) on one line: the triangle's smallest height under 5 % of
/// its longest side, or a side under 1 mm.
fn collinear(p: &[DVec3; 3]) -> bool {
    let sides = [
        (p[1] - p[0]).length(),
        (p[2] - p[1]).length(),
        (p[0] - p[2]).length(),
    ];
    let longest = sides.iter().copied().fold(0.0, f64::max);
    if sides.iter().any(|s| *s < 1.0) {
        return true;
    }
    let twice_area = (p[1] - p[0]).cross(p[2] - p[0]).length();
    // Smallest height = 2 area / longest side.
    twice_area / longest < 0.05 * longest
}
