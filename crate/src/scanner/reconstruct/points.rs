//! Step 5 of [`super::reconstruct()`], points and mesh: eq. 7 for every indexed centre, moved
//! to robot coordinates, and the triangles between neighbouring stripes and columns.
//!
//! Entry points: [`points`] and [`mesh_grid`] ([`mesh_stripes`] for the simulator's truth).

use glam::{DAffine3, DVec3, Vec3};

use super::centres::Peak;
use super::{Calibration, Centre, NONE};

/// Step 5's points, the result of [`points`].
pub(super) struct Points {
    /// Every centre, with its segment, index and vertex.
    pub(super) centres: Vec<Centre>,
    /// `(stripe, column, point in scanner frame)` of every vertex, for [`mesh_grid`].
    pub(super) items: Vec<(i32, u32, DVec3)>,
    /// The vertices' positions (robot frame, mm).
    pub(super) positions: Vec<Vec3>,
}

/// The indexed centres that disagree with their column: a centre and the next one of its
/// column, a regular gap apart (successive stripes of one surface, step 3), whose indices do
/// not count down by one. One of them belongs to a segment that runs on from one surface onto
/// another where a stripe of each meet end to end (a block's top edge over the table behind);
/// neither gives a point.
pub(super) fn disputed(
    peak_segment: &[u32],
    labels: &[Option<i32>],
    regular_below: &[bool],
    stats_disputed: &mut usize,
) -> Vec<bool> {
    let label = |i: usize| {
        let s = peak_segment[i];
        (s != NONE).then(|| labels[s as usize]).flatten()
    };
    let mut disputed = vec![false; peak_segment.len()];
    for i in 0..peak_segment.len().saturating_sub(1) {
        if !regular_below[i] {
            continue;
        }
        if let (Some(a), Some(b)) = (label(i), label(i + 1)) {
            if a - b != 1 {
                disputed[i] = true;
                disputed[i + 1] = true;
            }
        }
    }
    *stats_disputed = disputed.iter().filter(|d| **d).count();
    disputed
}

/// Step 5's points: eq. 7 for every indexed centre whose profile is whole and that is not
/// [`disputed`], moved to robot coordinates.
pub(super) fn points(
    peaks: &[Peak],
    peak_segment: &[u32],
    labels: &[Option<i32>],
    disputed: &[bool],
    calibration: &Calibration,
    robot_from_scanner: &DAffine3,
) -> Points {
    let mut centres: Vec<Centre> = Vec::with_capacity(peaks.len());
    let mut items: Vec<(i32, u32, DVec3)> = Vec::new();
    let mut positions = Vec::new();
    for ((p, &seg), &disputed) in peaks.iter().zip(peak_segment).zip(disputed) {
        let stripe = (seg != NONE).then(|| labels[seg as usize]).flatten();
        let point = stripe
            .filter(|_| p.whole && !disputed)
            .and_then(|n| calibration.point_in_scanner(p.column as f64, p.row, n as f64));
        let vertex = point.map(|q| {
            items.push((stripe.unwrap_or(0), p.column, q));
            positions.push(robot_from_scanner.transform_point3(q).as_vec3());
            (positions.len() - 1) as u32
        });
        centres.push(Centre {
            column: p.column,
            row: p.row,
            amplitude: p.amplitude,
            sigma_px: p.sigma,
            segment: (seg != NONE).then_some(seg),
            stripe,
            vertex,
        });
    }
    Points {
        centres,
        items,
        positions,
    }
}

/// Step 5's mesh over indexed points `(stripe, column, point in scanner frame)`: vertex `i` is
/// `items[i]`. Returns the triangles and the number of points left out as duplicates (two
/// points of one stripe in one column).
pub(crate) fn mesh_grid(
    calibration: &Calibration,
    items: &[(i32, u32, DVec3)],
) -> (Vec<[u32; 3]>, usize) {
    let w = calibration.width_px as usize;
    let Some(lo) = items.iter().map(|i| i.0).min() else {
        return (Vec::new(), 0);
    };
    let hi = items.iter().map(|i| i.0).max().unwrap_or(lo);
    let rows = (hi as i64 - lo as i64 + 1) as usize;
    if rows > 1 << 16 {
        return (Vec::new(), 0);
    }
    const DUPLICATE: u32 = NONE - 1;
    let mut grid = vec![NONE; rows * w];
    let mut duplicates = 0;
    for (i, &(n, c, _)) in items.iter().enumerate() {
        if c as usize >= w {
            continue;
        }
        let slot = &mut grid[(n - lo) as usize * w + c as usize];
        *slot = match *slot {
            NONE => i as u32,
            DUPLICATE => {
                duplicates += 1;
                DUPLICATE
            }
            _ => {
                duplicates += 2;
                DUPLICATE
            }
        };
    }
    let at = |n: usize, c: usize| -> Option<u32> {
        let v = grid[n * w + c];
        (v < DUPLICATE).then_some(v)
    };
    let factor = calibration.detection.max_edge_stripes * calibration.w_mm / calibration.dp_mm;
    let short = |corners: &[u32]| {
        let mut points = [DVec3::ZERO; 4];
        for (p, &v) in points.iter_mut().zip(corners) {
            *p = items[v as usize].2;
        }
        let points = &points[..corners.len().min(4)];
        let depth = points
            .iter()
            .map(|p| calibration.dp_mm - p.x)
            .fold(0.0_f64, f64::max);
        let limit_squared = (factor * depth).powi(2);
        (0..points.len()).all(|i| {
            (i + 1..points.len()).all(|j| (points[i] - points[j]).length_squared() <= limit_squared)
        })
    };
    let mut triangles = Vec::new();
    for n in 0..rows.saturating_sub(1) {
        for c in 0..w.saturating_sub(1) {
            // Image layout: stripe n + 1 lies above stripe n. a b / d e.
            let a = at(n + 1, c);
            let b = at(n + 1, c + 1);
            let d = at(n, c);
            let e = at(n, c + 1);
            match (a, b, d, e) {
                (Some(a), Some(b), Some(d), Some(e)) if short(&[a, b, d, e]) => {
                    triangles.push([a, d, b]);
                    triangles.push([b, d, e]);
                }
                (Some(_), Some(_), Some(_), Some(_)) => {}
                (Some(a), Some(b), Some(d), None) if short(&[a, b, d]) => triangles.push([a, d, b]),
                (None, Some(b), Some(d), Some(e)) if short(&[b, d, e]) => triangles.push([b, d, e]),
                (Some(a), None, Some(d), Some(e)) if short(&[a, d, e]) => triangles.push([a, d, e]),
                (Some(a), Some(b), None, Some(e)) if short(&[a, b, e]) => triangles.push([a, e, b]),
                _ => {}
            }
        }
    }
    (triangles, duplicates)
}

/// The triangles of [`mesh_grid`] alone.
pub(crate) fn mesh_stripes(
    calibration: &Calibration,
    items: &[(i32, u32, DVec3)],
) -> Vec<[u32; 3]> {
    mesh_grid(calibration, items).0
}
