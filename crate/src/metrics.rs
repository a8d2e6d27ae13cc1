//! Error checks after registration (paper section 6, eq. 12).
//!
//! Eq. 12 as printed is `RMSE = (1/N) sqrt(sum d²)`: with 1/N outside the root the value shrinks
//! like 1/sqrt(N) as points are added, so it cannot be held against a threshold in mm. weldpath
//! uses the standard `RMSE = sqrt(sum d² / N)`.
//!
//! - Global RMSE: each visible, registered CAD sample to the scanned surface (the plane fitted to
//!   its nearest scan points), over the samples inside the scan's coverage (a scan point within
//!   `coverage_mm`). The scan is partial, so the covered fraction, the overlap, is reported and
//!   gated too.
//! - Local RMSE: over the control points, the distance between the registered CAD point T·p2 and
//!   its translated point on the scan.
//!
//! Entry points: [`global`], [`local_rmse`].

use glam::{DAffine3, DVec3};
use serde::Serialize;

use crate::linalg::fit_plane;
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

/// Neighbours fitted for the local surface at each sample.
const SURFACE_NEIGHBOURS: usize = 8;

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
        .map(|m| {
            let p = robot_from_cad.transform_point3(m.as_dvec3());
            let (_, d) = scan.index.nearest(p.as_vec3())?;
            if d as f64 > coverage_mm {
                return None;
            }
            let near = scan.index.k_nearest(p.as_vec3(), SURFACE_NEIGHBOURS);
            let fit = fit_plane(near.iter().map(|&(i, _)| (scan.points[i].as_dvec3(), 1.0)));
            Some(match fit {
                // A flat neighbourhood: distance to its plane; else to the nearest point.
                Some((plane, ev)) if ev[0] < 0.1 * ev[1] => plane.distance(p).abs(),
                _ => d as f64,
            })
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
