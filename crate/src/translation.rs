//! Moving control points onto the scanned surface (paper section 6).
//!
//! Each weld point moves from its registered approach point p1 along the registered approach
//! direction u until the ray meets the scanned surface. A single scan point or triangle is only
//! as good as its noisy vertices, so the surface is a robust plane fitted to the scan points
//! near the hit: only points whose normals agree with the expected surface normal take part (a
//! weld seam lies at a corner, where a plain k-nearest fit would mix the two faces), and points
//! off the plane are trimmed and the plane refitted.
//!
//! Entry point: [`translate`].

use glam::{DVec3, Vec3};
use serde::Serialize;

use crate::linalg::{fit_plane, Plane};
use crate::mesh::Mesh;
use crate::registration::ScanView;
use crate::spatial::MeshIndex;

/// A weld point moved onto the scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Translated {
    /// The point on the scanned surface, robot frame, mm.
    pub point: DVec3,
    /// Unit normal of the fitted surface, facing the ray's origin.
    pub normal: DVec3,
    /// Scan points the plane was fitted to.
    pub support: usize,
    /// RMS distance of those points to the plane, mm.
    pub residual_mm: f64,
}

/// Why a point could not be moved onto the scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, thiserror::Error)]
pub enum TranslationFailure {
    /// The ray passes no scanned surface.
    #[error("its approach ray does not meet the scan (the weld area is not scanned there)")]
    Missed,
    /// Too few scan points around the hit agree with the surface.
    #[error("the scan is too sparse or too rough where its approach ray meets it")]
    Sparse,
    /// The ray grazes the surface.
    #[error("its approach ray grazes the scanned surface")]
    Grazing,
}

/// Fewest agreeing points for a plane.
const MIN_SUPPORT: usize = 6;

/// Moves a point onto the scan along the ray `origin + t * direction` (unit direction).
///
/// `expected_normal` is the registered CAD normal at the weld point (robot frame); in online
/// mode pass `None` and the scan's own normals near the hit decide. `mesh` is the scan's
/// triangles when it has them (the first hit is then exact before the local fit).
pub fn translate(
    scan: ScanView<'_>,
    mesh: Option<(&MeshIndex, &Mesh)>,
    origin: DVec3,
    direction: DVec3,
    expected_normal: Option<DVec3>,
    radius_mm: f64,
) -> Result<Translated, TranslationFailure> {
    let hit = first_crossing(scan, mesh, origin, direction, radius_mm)
        .ok_or(TranslationFailure::Missed)?;
    let mut normal = match expected_normal.and_then(|n| n.try_normalize()) {
        Some(n) => n,
        None => dominant_normal(scan, hit, direction, radius_mm * 0.5)
            .ok_or(TranslationFailure::Sparse)?,
    };
    let mut center = hit;
    let mut result = None;
    for _round in 0..3 {
        let near = scan.index.within(center.as_vec3(), radius_mm as f32);
        let agreeing: Vec<DVec3> = near
            .iter()
            .filter(|&&i| {
                let n = scan.normals[i].as_dvec3();
                n == DVec3::ZERO || n.dot(normal).abs() > 0.9
            })
            .map(|&i| scan.points[i].as_dvec3())
            .collect();
        if agreeing.len() < MIN_SUPPORT {
            return Err(TranslationFailure::Sparse);
        }
        let plane = robust_plane(&agreeing, normal).ok_or(TranslationFailure::Sparse)?;
        let t = plane
            .0
            .intersect_ray(origin, direction)
            .ok_or(TranslationFailure::Grazing)?;
        if plane.0.normal.dot(direction).abs() < 0.1 {
            return Err(TranslationFailure::Grazing);
        }
        let point = origin + direction * t;
        let mut n = plane.0.normal;
        if n.dot(direction) > 0.0 {
            n = -n;
        }
        result = Some(Translated {
            point,
            normal: n,
            support: plane.1,
            residual_mm: plane.2,
        });
        if (point - center).length() < 1e-4 {
            break;
        }
        center = point;
        normal = n;
    }
    let r = result.ok_or(TranslationFailure::Sparse)?;
    if (r.point - hit).length() > radius_mm {
        return Err(TranslationFailure::Sparse);
    }
    Ok(r)
}

/// Plane through points with normals near `prior`, trimmed of points off it: returns the plane,
/// the support and the RMS residual.
fn robust_plane(points: &[DVec3], prior: DVec3) -> Option<(Plane, usize, f64)> {
    let (mut plane, _) = fit_plane(points.iter().map(|p| (*p, 1.0)))?;
    if plane.normal.dot(prior).abs() < 0.8 {
        // The neighbourhood mixes surfaces: start from the prior direction through the median.
        let mut d: Vec<f64> = points.iter().map(|p| p.dot(prior)).collect();
        d.sort_by(f64::total_cmp);
        let mid = d[d.len() / 2];
        let c = points.iter().sum::<DVec3>() / points.len() as f64;
        plane = Plane {
            point: c + prior * (mid - c.dot(prior)),
            normal: prior,
        };
    }
    let mut kept = points.len();
    let mut rms = 0.0;
    for _ in 0..4 {
        let mut r: Vec<f64> = points.iter().map(|p| plane.distance(*p).abs()).collect();
        r.sort_by(f64::total_cmp);
        let sigma = (1.4826 * r[r.len() / 2]).max(0.005);
        let limit = 3.0 * sigma;
        let inliers: Vec<DVec3> = points
            .iter()
            .copied()
            .filter(|p| plane.distance(*p).abs() <= limit)
            .collect();
        if inliers.len() < MIN_SUPPORT {
            return None;
        }
        let (p, _) = fit_plane(inliers.iter().map(|p| (*p, 1.0)))?;
        plane = p;
        kept = inliers.len();
        rms = (inliers
            .iter()
            .map(|q| plane.distance(*q).powi(2))
            .sum::<f64>()
            / kept as f64)
            .sqrt();
    }
    Some((plane, kept, rms))
}

/// Where the ray first meets the scan: the exact triangle hit on a meshed scan, else the first
/// step along the ray with enough scan points close to it.
fn first_crossing(
    scan: ScanView<'_>,
    mesh: Option<(&MeshIndex, &Mesh)>,
    origin: DVec3,
    direction: DVec3,
    radius_mm: f64,
) -> Option<DVec3> {
    if let Some((index, mesh)) = mesh {
        if let Some(hit) = index.cast_ray(mesh, origin, direction, f64::MAX) {
            return Some(hit.point);
        }
    }
    let bounds = crate::mesh::Aabb::from_points(scan.points.iter().map(|p| p.as_dvec3()))?
        .expanded(radius_mm);
    let t0 = bounds.ray_entry(origin, direction)?;
    // Walk along the ray looking for a tube of points around it, two scan spacings wide (so
    // it holds about a dozen points of a surface it crosses).
    let tube = (2.0 * scan.spacing_mm).clamp(0.2, radius_mm);
    let step = tube * 0.5;
    let end = t0 + bounds.diagonal() + radius_mm;
    let mut t = t0;
    while t <= end {
        let p = origin + direction * t;
        // Far from the scan, the nearest point says how many steps hold no point in their tube:
        // skip them (the tube at t + k step lies in the empty ball of radius d around p while
        // k step + tube < d), so the walk stops at the same step as one that visits them all.
        if let Some((_, d)) = scan.index.nearest(p.as_vec3()) {
            let empty = ((d as f64 - tube) / step - 1e-3).floor();
            if empty >= 1.0 {
                t += step * empty;
                continue;
            }
        }
        let near = scan.index.within(p.as_vec3(), tube as f32);
        if near.len() >= MIN_SUPPORT {
            // Nearest of those points along the ray: its projection on the ray.
            let mut ts: Vec<f64> = near
                .iter()
                .map(|&i| (scan.points[i].as_dvec3() - origin).dot(direction))
                .collect();
            ts.sort_by(f64::total_cmp);
            return Some(origin + direction * ts[ts.len() / 2]);
        }
        t += step;
    }
    None
}

/// The normal most of the scan points near `p` agree on (online mode), facing the ray.
fn dominant_normal(scan: ScanView<'_>, p: DVec3, direction: DVec3, radius: f64) -> Option<DVec3> {
    let near = scan.index.within(p.as_vec3(), radius.max(0.5) as f32);
    let normals: Vec<DVec3> = near
        .iter()
        .map(|&i| {
            let n = scan.normals[i].as_dvec3();
            if n.dot(direction) > 0.0 {
                -n
            } else {
                n
            }
        })
        .filter(|n| *n != DVec3::ZERO)
        .collect();
    if normals.is_empty() {
        return None;
    }
    // The normal with the most others within 25 degrees of it.
    let best = normals
        .iter()
        .max_by_key(|a| normals.iter().filter(|b| a.dot(**b) > 0.9).count())?;
    let agreeing: DVec3 = normals.iter().filter(|b| best.dot(**b) > 0.9).sum();
    agreeing.try_normalize()
}

/// Convenience for tests: a flat patch of points `z = f(x, y)` with normals `+z`.
#[doc(hidden)]
pub fn grid(n: usize, spacing: f32, z: impl Fn(f32, f32) -> f32) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut p = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (
                (i as f32 - n as f32 / 2.0) * spacing,
                (j as f32 - n as f32 / 2.0) * spacing,
            );
            p.push(Vec3::new(x, y, z(x, y)));
        }
    }
    let normals = vec![Vec3::Z; p.len()];
    (p, normals)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::PointIndex;

    #[test]
    fn ray_meets_a_tilted_plane() {
        let (points, _) = grid(60, 0.5, |x, _| 5.0 + 0.2 * x);
        let index = PointIndex::new(&points);
        let n = DVec3::new(-0.2, 0.0, 1.0).normalize();
        let normals = vec![n.as_vec3(); points.len()];
        let scan = ScanView {
            points: &points,
            normals: &normals,
            index: &index,
            spacing_mm: 0.5,
        };
        let origin = DVec3::new(1.0, 2.0, 100.0);
        let dir = DVec3::new(0.1, 0.0, -1.0).normalize();
        let t = translate(scan, None, origin, dir, Some(n), 3.0).expect("hit");
        // Exact intersection with z = 5 + 0.2 x.
        let t_true = (100.0 - 5.0 - 0.2 * 1.0) / (dir.z.abs() + 0.2 * dir.x);
        let truth = origin + dir * t_true;
        assert!(
            (t.point - truth).length() < 1e-4,
            "{:?} vs {truth:?}",
            t.point
        );
        let missed = translate(
            scan,
            None,
            DVec3::new(500.0, 0.0, 100.0),
            -DVec3::Z,
            Some(n),
            3.0,
        );
        assert_eq!(missed, Err(TranslationFailure::Missed));
    }
}
