//! Error checks after registration (paper section 6, eq. 12).
//!
//! Eq. 12 as printed is `RMSE = (1/N) sqrt(sum d²)`: with 1/N outside the root the value shrinks
//! like 1/sqrt(N) as points are added, so it cannot be held against a threshold in mm. weldpath
//! uses the standard `RMSE = sqrt(sum d² / N)`.
//!
//! - Global RMSE: each visible, registered CAD sample to the scanned surface (the median offset,
//!   along the sample's normal, of the scan points within 1 mm (or two scan spacings) of its
//!   normal line that face the
//!   same way), over the samples inside the scan's coverage (such scan points within
//!   `coverage_mm`). The scan is partial, so the covered fraction, the overlap, is reported and
//!   gated too.
//! - Local RMSE: over the control points, the distance between the registered CAD point T·p2 and
//!   its translated point on the scan.
//!
//! Entry points: [`global`], [`local_rmse`].

use glam::{DAffine3, DVec3};
use serde::Serialize;

use crate::registration::ScanView;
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
    model
        .points
        .iter()
        .zip(&model.normals)
        .map(|(m, n)| {
            let p = robot_from_cad.transform_point3(m.as_dvec3());
            let normal = robot_from_cad.transform_vector3(n.as_dvec3());
            // The scanned surface along the sample's normal: scan points close to the normal
            // line through the sample, facing the same way (a face the scanner did not see has
            // only other faces' points nearby: not covered). The median offset is robust to
            // outliers.
            let near = scan.index.within(p.as_vec3(), coverage_mm as f32);
            let lateral_mm = LATERAL_MM.max(2.0 * scan.spacing_mm);
            let mut offsets: Vec<f64> = near
                .iter()
                .filter_map(|&i| {
                    let q = scan.points[i].as_dvec3() - p;
                    let along = q.dot(normal);
                    let lateral = (q - normal * along).length_squared();
                    let agrees = scan.normals[i].as_dvec3().dot(normal).abs() >= SAME_SURFACE;
                    (lateral <= lateral_mm * lateral_mm && agrees).then_some(along)
                })
                .collect();
            if offsets.len() < 3 {
                return None;
            }
            offsets.sort_by(f64::total_cmp);
            Some(offsets[offsets.len() / 2].abs())
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_is_the_standard_one() {
        // Eq. 12 as printed would give (1/4) * sqrt(4) = 0.5 here; the standard RMSE is 1.
        let pairs = [(DVec3::ZERO, DVec3::X); 4];
        assert_eq!(local_rmse(&pairs), Some(1.0));
        assert_eq!(local_rmse(&[]), None);
    }
}
