//! Error checks after registration (paper section 6, eq. 12).
//!
//! Eq. 12 as printed is `RMSE = (1/N) sqrt(sum d²)`: with 1/N outside the root the value shrinks
//! like 1/sqrt(N) as points are added, so it cannot be held against a threshold in mm. weldpath
//! uses the standard `RMSE = sqrt(sum d² / N)`.
//!
//! - Global RMSE: each visible, registered CAD sample to the scanned surface (the median offset,
//!   along the sample's normal, of the scan points within 1 mm (or two scan spacings) of its
//!   normal line that face the same way, on the nearest surface there that is not another
//!   visible surface of the model: the far wall of a hole or a parallel face across a step is
//!   not this sample's), over the samples inside the scan's coverage (such scan points within
//!   `coverage_mm`). The scan is partial, so the covered fraction, the overlap, is reported and
//!   gated too.
//! - Local RMSE: over the control points, the distance between the registered CAD point T·p2 and
//!   its translated point on the scan.
//!
//! Entry points: [`global`], [`local_rmse`], [`scan_deviations`] (the colour-scaled view of the
//! fit).

use glam::{DAffine3, DVec3, Vec3};
use serde::Serialize;

use crate::mesh::Mesh;
use crate::registration::ScanView;
use crate::spatial::PointIndex;
use crate::visibility::Surface;

/// Global fit figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GlobalMetrics {
    /// RMSE of covered samples to the scanned surface, mm (NaN when none is covered).
    pub rmse_mm: f64,
    /// Fraction of visible CAD samples inside the scan's coverage.
    pub overlap: f64,
    /// Samples inside the coverage.
    pub covered: usize,
    /// Visible samples.
    pub visible: usize,
    /// Largest covered distance, mm.
    pub max_mm: f64,
}

/// Radius of the line of sight along a sample's normal in which scan points count, mm (at
/// least two scan spacings, so a sparse scan still has points in it).
const LATERAL_MM: f64 = 1.0;

/// cos 30°: scan points whose normal is within 30° of the sample's are on the sample's surface.
const SAME_SURFACE: f64 = 0.866;

/// Distance from each visible sample (CAD frame, placed by `robot_from_cad`) to the scanned
/// surface, `None` for samples outside the coverage.
pub fn surface_distances(
    model: &Surface,
    scan: ScanView<'_>,
    robot_from_cad: &DAffine3,
    coverage_mm: f64,
) -> Vec<Option<f64>> {
    let lateral_mm = LATERAL_MM.max(2.0 * scan.spacing_mm);
    let cad_from_robot = robot_from_cad.inverse();
    // The visible samples' index, made the first time a far surface needs it.
    let samples = std::cell::OnceCell::new();
    // Whether scan point `i` lies on another visible surface of the model: a sample nearer
    // to it than half its offset from this one.
    let elsewhere = |i: usize, offset: f64| {
        let index = samples.get_or_init(|| PointIndex::new(&model.points));
        let q = cad_from_robot.transform_point3(scan.points[i].as_dvec3());
        index
            .nearest(q.as_vec3())
            .is_some_and(|(_, d)| (d as f64) < 0.5 * offset.abs())
    };
    let mut offsets = Vec::new();
    model
        .points
        .iter()
        .zip(&model.normals)
        .map(|(m, n)| {
            let p = robot_from_cad.transform_point3(m.as_dvec3());
            let normal = robot_from_cad.transform_vector3(n.as_dvec3());
            // The scanned surface along the sample's normal: scan points within `coverage_mm`
            // of the sample and close to its normal line, facing the same way (a face the
            // scanner did not see has only other faces' points nearby: not covered). Of the
            // surfaces there, the nearest that is not another visible surface of the model
            // (the far wall of a hole, a parallel face across a step); its median offset.
            offsets.clear();
            line_of_sight(scan, p, normal, coverage_mm, lateral_mm, |i, along| {
                if scan.normals[i].as_dvec3().dot(normal).abs() >= SAME_SURFACE {
                    offsets.push((along, i));
                }
            });
            surface_groups(&mut offsets)
                .into_iter()
                .find(|&(median, i)| median.abs() <= FAR_MM || !elsewhere(i, median))
                .map(|(median, _)| median.abs())
        })
        .collect()
}

/// An offset beyond this is checked against the model's other surfaces, mm.
const FAR_MM: f64 = 0.3;

/// Offsets along a sample's normal closer than this belong to one surface, mm.
const SAME_SURFACE_GAP_MM: f64 = 1.0;

/// The surfaces along a sample's line of sight, nearest first: the `(offset, scan point)`
/// pairs split where the offsets leave a gap of [`SAME_SURFACE_GAP_MM`], and of each group of
/// at least 3 points the median offset and its scan point.
fn surface_groups(offsets: &mut [(f64, usize)]) -> Vec<(f64, usize)> {
    offsets.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut groups = Vec::new();
    let mut start = 0;
    for end in 1..=offsets.len() {
        if end == offsets.len() || offsets[end].0 - offsets[end - 1].0 > SAME_SURFACE_GAP_MM {
            let group = &offsets[start..end];
            if group.len() >= 3 {
                groups.push(group[group.len() / 2]);
            }
            start = end;
        }
    }
    groups.sort_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
    groups
}

/// Most balls [`line_of_sight`] stacks along the line before it takes one ball of the reach.
const MAX_BALLS: usize = 16;

/// Calls `f(i, along)` for every scan point within `reach_mm` of `p` and within `lateral_mm` of
/// the line through `p` along the unit vector `normal` (`along`: its offset along `normal`).
///
/// The cylinder is covered by a stack of small balls centred on the line, each owning a slice
/// of it (so a point is reported once): a 5 mm ball around a sample on the surface holds about
/// 25 times the points of the 1 mm line of sight, and those queries were half the plan's
/// evaluation.
fn line_of_sight(
    scan: ScanView<'_>,
    p: DVec3,
    normal: DVec3,
    reach_mm: f64,
    lateral_mm: f64,
    mut f: impl FnMut(usize, f64),
) {
    let mut visit = |centre: DVec3, radius: f64, slice: (f64, f64)| {
        for i in scan.index.within_unordered(centre.as_vec3(), radius as f32) {
            let q = scan.points[i].as_dvec3() - p;
            let along = q.dot(normal);
            let lateral = (q - normal * along).length_squared();
            if lateral <= lateral_mm * lateral_mm
                && q.length_squared() <= reach_mm * reach_mm
                && along >= slice.0
                && along < slice.1
            {
                f(i, along);
            }
        }
    };
    // Slices of length about 2 lateral radii: each ball's radius is sqrt(2) lateral radii.
    let balls = (reach_mm / lateral_mm).ceil();
    if !(balls >= 1.0 && balls <= MAX_BALLS as f64) {
        visit(p, reach_mm, (f64::NEG_INFINITY, f64::INFINITY));
        return;
    }
    let balls = balls as usize;
    let h = 2.0 * reach_mm / balls as f64;
    // (A hair wider than the slice's corner: the index compares in f32; `visit` filters exactly.)
    let radius = (lateral_mm * lateral_mm + 0.25 * h * h).sqrt() * (1.0 + 1e-5) + 1e-6;
    for k in 0..balls {
        // Slice k is [-reach + k h, -reach + (k + 1) h), the end ones open to the outside.
        let edge = |j: usize| -reach_mm + h * j as f64;
        let lo = if k == 0 { f64::NEG_INFINITY } else { edge(k) };
        let hi = if k + 1 == balls {
            f64::INFINITY
        } else {
            edge(k + 1)
        };
        visit(
            p + normal * (-reach_mm + h * (k as f64 + 0.5)),
            radius,
            (lo, hi),
        );
    }
}

/// Global RMSE and overlap.
pub fn global(
    model: &Surface,
    scan: ScanView<'_>,
    robot_from_cad: &DAffine3,
    coverage_mm: f64,
) -> GlobalMetrics {
    let d = surface_distances(model, scan, robot_from_cad, coverage_mm);
    let covered: Vec<f64> = d.iter().flatten().copied().collect();
    let rmse_mm = if covered.is_empty() {
        f64::NAN
    } else {
        (covered.iter().map(|x| x * x).sum::<f64>() / covered.len() as f64).sqrt()
    };
    GlobalMetrics {
        rmse_mm,
        overlap: covered.len() as f64 / model.len().max(1) as f64,
        covered: covered.len(),
        visible: model.len(),
        max_mm: covered.iter().copied().fold(0.0, f64::max),
    }
}

/// Standard RMSE of the distances between pairs (CAD point, translated point); `None` when
/// there are no pairs.
pub fn local_rmse(pairs: &[(DVec3, DVec3)]) -> Option<f64> {
    if pairs.is_empty() {
        return None;
    }
    let sum: f64 = pairs.iter().map(|(a, b)| a.distance_squared(*b)).sum();
    Some((sum / pairs.len() as f64).sqrt())
}

/// Signed distance of every scan point to the CAD model placed at `robot_from_cad`, mm, for a
/// colour-scaled view of the fit: the exact distance to the nearest point of the CAD's
/// triangles, positive when the scan point lies in front of the surface (on the side the
/// nearest sample of `visible` faces, i.e. towards the camera), negative behind it, unsigned
/// when `visible` is empty; `NaN` where the distance exceeds `max_mm`. One value per point of
/// `scan_points` (robot frame; the scan as loaded), in order.
pub fn scan_deviations(
    cad: &Mesh,
    scan_points: &[Vec3],
    visible: &Surface,
    robot_from_cad: &DAffine3,
    max_mm: f64,
) -> Vec<f32> {
    use parry3d::query::PointQuery;
    use parry3d::shape::TriMesh;
    let triangles: Vec<[u32; 3]> = cad
        .triangles
        .iter()
        .enumerate()
        .filter(|(i, _)| cad.face_area(*i) > 1e-12)
        .map(|(_, t)| *t)
        .collect();
    let Ok(trimesh) = TriMesh::new(cad.positions.clone(), triangles) else {
        return vec![f32::NAN; scan_points.len()];
    };
    let samples = (!visible.is_empty()).then(|| PointIndex::new(&visible.points));
    let cad_from_robot = robot_from_cad.inverse();
    scan_points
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
    use crate::rng::Rng;
    use crate::spatial::PointIndex;
    use glam::Vec3;

    #[test]
    fn the_line_of_sight_finds_what_the_ball_and_the_filter_find() {
        // A noisy plate and a parallel one 3 mm under it, plus scattered points.
        let mut rng = Rng::new(7);
        let mut points = Vec::new();
        for _ in 0..40_000 {
            let (x, y) = (rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0));
            let z = [0.0, -3.0][rng.below(2)] + 0.05 * rng.normal();
            points.push(Vec3::new(x as f32, y as f32, z as f32));
        }
        for _ in 0..2_000 {
            let v = DVec3::new(
                rng.uniform(-20.0, 20.0),
                rng.uniform(-20.0, 20.0),
                rng.uniform(-8.0, 8.0),
            );
            points.push(v.as_vec3());
        }
        let normals = vec![Vec3::Z; points.len()];
        let index = PointIndex::new(&points);
        let scan = ScanView {
            points: &points,
            normals: &normals,
            index: &index,
            spacing_mm: 0.2,
        };
        for k in 0..200 {
            let p = DVec3::new(
                rng.uniform(-15.0, 15.0),
                rng.uniform(-15.0, 15.0),
                rng.uniform(-4.0, 2.0),
            );
            let n = if k % 2 == 0 {
                DVec3::Z
            } else {
                (DVec3::Z + 0.3 * rng.unit_vector()).normalize()
            };
            for (reach, lateral) in [(5.0, 1.0), (5.0, 0.7), (2.0, 1.5), (400.0, 1.0)] {
                let mut got = Vec::new();
                line_of_sight(scan, p, n, reach, lateral, |i, along| got.push((i, along)));
                got.sort_by_key(|g| g.0);
                let want: Vec<(usize, f64)> = (0..points.len())
                    .filter_map(|i| {
                        let q = points[i].as_dvec3() - p;
                        let along = q.dot(n);
                        let ok = q.length_squared() <= reach * reach
                            && (q - n * along).length_squared() <= lateral * lateral;
                        ok.then_some((i, along))
                    })
                    .collect();
                assert_eq!(got, want, "sample {k}, reach {reach}, lateral {lateral}");
            }
        }
    }

    #[test]
    fn rmse_is_the_standard_one() {
        // Eq. 12 as printed would give (1/4) * sqrt(4) = 0.5 here; the standard RMSE is 1.
        let pairs = [(DVec3::ZERO, DVec3::X); 4];
        assert_eq!(local_rmse(&pairs), Some(1.0));
        assert_eq!(local_rmse(&[]), None);
    }
}
