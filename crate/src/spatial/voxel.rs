//! Voxel thinning of dense scans: the centroid of the points in each cell of an even grid,
//! and each cell's PCA normal over its 3 x 3 x 3 block of cells.
//!
//! Entry point: [`voxel_centroids`] (used by the scan's preparation, `plan::Scan::from_mesh`).

use glam::{DVec3, Vec3};

use crate::linalg::sym_eigen;
use crate::mesh::Aabb;

/// A scan thinned by [`voxel_centroids`].
pub(crate) struct Thinned {
    /// Centroid of each occupied cell.
    pub(crate) points: Vec<Vec3>,
    /// Summed given normals of each cell's points (sign-aligned), when the scan has normals.
    pub(crate) normals: Option<Vec<DVec3>>,
    /// PCA normal of the original points in each cell's 3 x 3 x 3 block of cells (zero with
    /// fewer than 3 points), unoriented.
    pub(crate) block_normals: Vec<Vec3>,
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
pub(crate) fn voxel_centroids(points: &[Vec3], normals: Option<&[DVec3]>, cap: usize) -> Thinned {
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
}
