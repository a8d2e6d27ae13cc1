//! Triangle meshes and point clouds in millimetres.
//!
//! [`Mesh`] is the one geometry type: a CAD model (triangles), a meshed scan (triangles) or a
//! point cloud (no triangles). Positions are stored as `f32` (what the GPU takes); anything that
//! sums or solves works in `f64`.
//!
//! Entry points: [`Mesh::validate`] after parsing, [`Mesh::weld`] for STL soups,
//! [`Mesh::aabb`], [`Mesh::transformed`], [`Mesh::merge`], [`Aabb::ray_entry`].

use glam::{DAffine3, DVec3, Vec3};

use crate::error::{Error, Result};

/// A triangle mesh, or a point cloud when `triangles` is empty.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, mm.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Unit vertex normals, when the file had them (same length as `positions`).
    pub normals: Option<Vec<Vec3>>,
    /// The CAD face each triangle belongs to (same length as `triangles`), when the file had
    /// faces: a STEP or IGES model's B-rep faces. Two triangles of one face never meet at a
    /// seam (the facets of a curved face are not edges of the part).
    pub faces: Option<Vec<u32>>,
}

/// An axis-aligned box, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: DVec3,
    /// Largest corner.
    pub max: DVec3,
}

impl Aabb {
    /// The box around `points`, `None` when there are none.
    pub fn from_points(points: impl IntoIterator<Item = DVec3>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = it.next()?;
        let mut b = Aabb {
            min: first,
            max: first,
        };
        for p in it {
            b.min = b.min.min(p);
            b.max = b.max.max(p);
        }
        Some(b)
    }

    /// Length of the diagonal, mm.
    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).length()
    }

    /// The eight corners: corner `i` takes max x when bit 0 of `i` is set, max y for bit 1, max
    /// z for bit 2.
    pub fn corners(&self) -> [DVec3; 8] {
        std::array::from_fn(|i| {
            DVec3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }

    /// Centre of the box.
    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// The box grown by `margin` on every side.
    pub fn expanded(&self, margin: f64) -> Aabb {
        Aabb {
            min: self.min - DVec3::splat(margin),
            max: self.max + DVec3::splat(margin),
        }
    }

    /// Whether `p` is inside or on the box.
    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Where the ray `origin + t * direction` (t >= 0) enters the box: the paper's approach
    /// point p1 (section 3, the intersection of the click ray with the faces xmin..zmax).
    ///
    /// `direction` does NOT need to be normalized. Returns the parameter `t` of the entry point,
    /// `0` when the origin is already inside, and `None` when the ray misses the box.
    pub fn ray_entry(&self, origin: DVec3, direction: DVec3) -> Option<f64> {
        let mut t_enter = 0.0_f64;
        let mut t_exit = f64::INFINITY;
        for axis in 0..3 {
            let o = origin[axis];
            let d = direction[axis];
            let (lo, hi) = (self.min[axis], self.max[axis]);
            if d.abs() < 1e-300 {
                if o < lo || o > hi {
                    return None;
                }
                continue;
            }
            let (mut t0, mut t1) = ((lo - o) / d, (hi - o) / d);
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
            }
            t_enter = t_enter.max(t0);
            t_exit = t_exit.min(t1);
            if t_enter > t_exit {
                return None;
            }
        }
        Some(t_enter)
    }
}

impl Mesh {
    /// A point cloud from positions.
    pub fn from_points(positions: Vec<Vec3>) -> Mesh {
        Mesh {
            positions,
            triangles: Vec::new(),
            normals: None,
            faces: None,
        }
    }

    /// True when there are no triangles.
    pub fn is_point_cloud(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The three corners of triangle `i`.
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[i];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Every triangle split into `n * n` (each edge into `n` parts): the same surface with `n²`
    /// times the triangles, the same winding. Vertices are not shared between the original
    /// triangles (a triangle soup, as an STL file is); normals and faces are not carried over.
    pub fn subdivided(&self, n: usize) -> Mesh {
        let mut out = Mesh::default();
        out.positions
            .reserve(self.triangles.len() * (n + 1) * (n + 2) / 2);
        out.triangles.reserve(self.triangles.len() * n * n);
        for i in 0..self.triangles.len() {
            let [a, b, c] = self.triangle(i).map(|p| p.as_dvec3());
            let base = out.positions.len() as u32;
            // Vertex (u, v), u + v <= n, at a + (b - a) u / n + (c - a) v / n; row u holds
            // n + 1 - u.
            let mut row_start = Vec::with_capacity(n + 2);
            for u in 0..=n {
                row_start.push(out.positions.len() as u32 - base);
                for v in 0..=(n - u) {
                    let p = a + (b - a) * (u as f64 / n as f64) + (c - a) * (v as f64 / n as f64);
                    out.positions.push(p.as_vec3());
                }
            }
            let at = |u: usize, v: usize| base + row_start[u] + v as u32;
            for u in 0..n {
                for v in 0..(n - u) {
                    out.triangles.push([at(u, v), at(u + 1, v), at(u, v + 1)]);
                    if u + v + 1 < n {
                        out.triangles
                            .push([at(u + 1, v), at(u + 1, v + 1), at(u, v + 1)]);
                    }
                }
            }
        }
        out
    }

    /// Unit normal of triangle `i` (right-hand rule), `None` for a zero-area triangle.
    pub fn face_normal(&self, i: usize) -> Option<DVec3> {
        let [a, b, c] = self.triangle(i).map(|p| p.as_dvec3());
        (b - a).cross(c - a).try_normalize()
    }

    /// Area of triangle `i`, mm².
    pub fn face_area(&self, i: usize) -> f64 {
        let [a, b, c] = self.triangle(i).map(|p| p.as_dvec3());
        0.5 * (b - a).cross(c - a).length()
    }

    /// Bounding box of the vertices, `None` for an empty mesh.
    pub fn aabb(&self) -> Option<Aabb> {
        Aabb::from_points(self.positions.iter().map(|p| p.as_dvec3()))
    }

    /// Multiplies every coordinate by `factor` (unit conversion).
    pub fn scale(&mut self, factor: f64) {
        if factor != 1.0 {
            for p in &mut self.positions {
                *p = (p.as_dvec3() * factor).as_vec3();
            }
        }
    }

    /// The mesh moved by `to_from_self` (positions and normals).
    pub fn transformed(&self, to_from_self: &DAffine3) -> Mesh {
        let positions = self
            .positions
            .iter()
            .map(|p| to_from_self.transform_point3(p.as_dvec3()).as_vec3())
            .collect();
        let normals = self.normals.as_ref().map(|ns| {
            ns.iter()
                .map(|n| {
                    to_from_self
                        .transform_vector3(n.as_dvec3())
                        .normalize_or_zero()
                        .as_vec3()
                })
                .collect()
        });
        Mesh {
            positions,
            triangles: self.triangles.clone(),
            normals,
            faces: self.faces.clone(),
        }
    }

    /// [`Mesh::merge`] taking `other`: into an empty mesh it moves, without a copy.
    pub fn merge_owned(&mut self, other: Mesh) {
        if self.positions.is_empty() && self.triangles.is_empty() {
            *self = other;
        } else {
            self.merge(&other);
        }
    }

    /// Appends `other` (several scan patches become one scan).
    pub fn merge(&mut self, other: &Mesh) {
        let offset = self.positions.len() as u32;
        let keep_normals = self.normals.is_some() && other.normals.is_some()
            || self.positions.is_empty() && other.normals.is_some();
        // Face ids stay only when both sides have them; `other`'s are numbered after ours.
        let faces = match (self.faces.take(), &other.faces) {
            (Some(mut ours), Some(theirs)) => {
                let next = ours.iter().max().map_or(0, |m| m + 1);
                ours.extend(theirs.iter().map(|f| f + next));
                Some(ours)
            }
            (None, Some(theirs)) if self.triangles.is_empty() => Some(theirs.clone()),
            (ours, None) if other.triangles.is_empty() => ours,
            _ => None,
        };
        self.faces = faces;
        self.positions.extend_from_slice(&other.positions);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + offset, t[1] + offset, t[2] + offset]),
        );
        if keep_normals {
            let mut ns = self.normals.take().unwrap_or_default();
            ns.extend_from_slice(other.normals.as_deref().unwrap_or(&[]));
            self.normals = Some(ns);
        } else {
            self.normals = None;
        }
    }

    /// Merges vertices closer than `tolerance_mm` (STL files repeat every corner per facet) and
    /// drops triangles that become degenerate (with their face ids). Vertex normals are dropped.
    ///
    /// Two vertices merge when they round to the same cell of a `tolerance_mm` grid; the merged
    /// vertex keeps the position of the first of them, and vertices keep the order of their first
    /// occurrence.
    pub fn weld(&self, tolerance_mm: f64) -> Mesh {
        // About six soup corners per shared vertex; the welder grows when that is too few.
        let mut welder = Welder::new(tolerance_mm, self.positions.len() / 6 + 16);
        let provisional: Vec<u32> = self.positions.iter().map(|p| welder.insert(*p)).collect();
        let (positions, welded) = welder.finish();
        let kept: Vec<(usize, [u32; 3])> = self
            .triangles
            .iter()
            .map(|t| t.map(|i| welded[provisional[i as usize] as usize]))
            .enumerate()
            .filter(|(_, t)| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        let faces = self.faces.as_ref().map(|faces| {
            kept.iter()
                .map(|&(k, _)| faces.get(k).copied().unwrap_or(0))
                .collect()
        });
        Mesh {
            positions,
            triangles: kept.into_iter().map(|(_, t)| t).collect(),
            normals: None,
            faces,
        }
    }

    /// Checks what a parser produced: finite coordinates of sane size, indices in range, normals
    /// of matching length. `what` and `file` name the input in the error.
    pub fn validate(&self, what: &'static str, file: &str) -> Result<()> {
        /// Beyond this a coordinate in mm is not a workpiece (1000 km).
        const LIMIT_MM: f32 = 1e9;
        for (i, p) in self.positions.iter().enumerate() {
            if !p.is_finite() || p.abs().max_element() > LIMIT_MM {
                return Err(Error::parse(
                    what,
                    file,
                    None,
                    format!(
                        "vertex {i} has an unusable coordinate ({}, {}, {}): export the file again",
                        p.x, p.y, p.z
                    ),
                ));
            }
        }
        let n = self.positions.len() as u32;
        for (i, t) in self.triangles.iter().enumerate() {
            if t.iter().any(|&v| v >= n) {
                return Err(Error::parse(
                    what,
                    file,
                    None,
                    format!(
                        "triangle {i} refers to vertex {} but the file has {n} vertices",
                        t.iter().max().copied().unwrap_or(0)
                    ),
                ));
            }
        }
        if let Some(faces) = &self.faces {
            if faces.len() != self.triangles.len() {
                return Err(Error::parse(
                    what,
                    file,
                    None,
                    "the number of face ids differs from the number of triangles",
                ));
            }
        }
        if let Some(ns) = &self.normals {
            if ns.len() != self.positions.len() {
                return Err(Error::parse(
                    what,
                    file,
                    None,
                    "the number of normals differs from the number of vertices",
                ));
            }
        }
        Ok(())
    }
}

/// Welds positions one at a time into shared vertices (what [`Mesh::weld`] does, usable while a
/// file is being read, without the soup).
///
/// A position's cell is `round(coordinate / tolerance)` per axis (in f64); positions in the same
/// cell become one vertex, at the first one's position, and vertices keep the order of their
/// first occurrence. Two steps, both without random trips to memory:
/// 1. [`Welder::insert`]: a small direct-mapped cache of recent cells catches the repeats of
///    neighbouring facets (a file lists them close together); a cell not in it becomes a
///    provisional vertex (a cell evicted and seen again becomes a second one).
/// 2. [`Welder::finish`]: the provisional vertices sorted by the hash of their cell (a radix
///    sort) show the duplicates; each maps to the first vertex of its cell.
#[derive(Debug, Clone)]
pub(crate) struct Welder {
    /// 1 / tolerance, mm⁻¹.
    inv: f64,
    /// Recently seen cells and their provisional vertices (`u32::MAX`: none), by a hash.
    recent: Vec<([i64; 3], u32)>,
    /// Provisional vertices, in the order they were inserted.
    positions: Vec<Vec3>,
}

impl Welder {
    /// Entries of the recent-cell cache (a power of two; 128 KiB, about an L2 cache).
    const RECENT: usize = 4096;

    /// A welder merging within `tolerance_mm` (at least 1e-9 mm), with room for about
    /// `expected_vertices` vertices (it grows past that).
    pub(crate) fn new(tolerance_mm: f64, expected_vertices: usize) -> Welder {
        Welder {
            inv: 1.0 / tolerance_mm.max(1e-9),
            recent: vec![([0; 3], u32::MAX); Self::RECENT],
            positions: Vec::with_capacity(expected_vertices),
        }
    }

    /// The grid cell of `p`.
    fn cell(&self, p: Vec3) -> [i64; 3] {
        [
            round_to_i64(p.x as f64 * self.inv),
            round_to_i64(p.y as f64 * self.inv),
            round_to_i64(p.z as f64 * self.inv),
        ]
    }

    /// The provisional vertex of `p` (map it through [`Welder::finish`]'s remap).
    pub(crate) fn insert(&mut self, p: Vec3) -> u32 {
        let cell = self.cell(p);
        // A cheap hash is enough here (the cells of a file's neighbourhood differ in their low
        // bits); the top bits of the product are the best mixed.
        let mixed = (cell[0] as u64)
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add((cell[1] as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f))
            .wrapping_add((cell[2] as u64).wrapping_mul(0x1656_67b1_9e37_79f9));
        let slot = (mixed >> (64 - Self::RECENT.trailing_zeros())) as usize;
        let (recent_cell, recent_index) = self.recent[slot];
        if recent_index != u32::MAX && recent_cell == cell {
            return recent_index;
        }
        let index = self.positions.len() as u32;
        self.positions.push(p);
        self.recent[slot] = (cell, index);
        index
    }

    /// The welded vertices (in the order of first occurrence) and, for each provisional vertex,
    /// its welded one.
    pub(crate) fn finish(self) -> (Vec<Vec3>, Vec<u32>) {
        let n = self.positions.len();
        // The hash's high half above the provisional index: sorted stably by the hash, the
        // vertices of a cell are next to each other, first one first.
        let mut keys: Vec<u64> = self
            .positions
            .iter()
            .enumerate()
            .map(|(i, p)| hash_cell(self.cell(*p)) & 0xffff_ffff_0000_0000 | i as u64)
            .collect();
        sort_by_high_half(&mut keys);
        // `first[i]`: the first provisional vertex in i's cell.
        let mut first: Vec<u32> = (0..n as u32).collect();
        let mut start = 0;
        while start < n {
            let high = keys[start] >> 32;
            let mut end = start + 1;
            while end < n && keys[end] >> 32 == high {
                end += 1;
            }
            // Usually one vertex, a few when a cell was evicted from the cache (or hashes
            // collide): compare the cells themselves.
            let run = &keys[start..end];
            for (j, kj) in run.iter().enumerate().skip(1) {
                let vj = *kj as u32 as usize;
                let cj = self.cell(self.positions[vj]);
                if let Some(ki) = run[..j]
                    .iter()
                    .find(|ki| self.cell(self.positions[**ki as u32 as usize]) == cj)
                {
                    first[vj] = *ki as u32;
                }
            }
            start = end;
        }
        drop(keys);
        // Number the first vertices in order; the others take their first's number (already
        // set: it comes earlier).
        let mut positions = Vec::with_capacity(n);
        for i in 0..n {
            let f = first[i] as usize;
            if f == i {
                first[i] = positions.len() as u32;
                positions.push(self.positions[i]);
            } else {
                first[i] = first[f];
            }
        }
        (positions, first)
    }
}

/// Sorts `keys` by their high 32 bits, stably (LSD radix sort, a byte per pass; passes where
/// every key has the same byte are skipped). Shared by the welder and the BVH of
/// [`crate::spatial::MeshIndex`].
pub(crate) fn sort_by_high_half(keys: &mut Vec<u64>) {
    let mut other = vec![0u64; keys.len()];
    for shift in [32u32, 40, 48, 56] {
        let mut counts = [0usize; 256];
        for k in keys.iter() {
            counts[(k >> shift) as usize & 0xff] += 1;
        }
        if counts.contains(&keys.len()) {
            continue;
        }
        let mut offsets = [0usize; 256];
        let mut sum = 0;
        for (offset, count) in offsets.iter_mut().zip(counts) {
            *offset = sum;
            sum += count;
        }
        for k in keys.iter() {
            let bucket = (k >> shift) as usize & 0xff;
            other[offsets[bucket]] = *k;
            offsets[bucket] += 1;
        }
        std::mem::swap(keys, &mut other);
    }
}

/// `v.round() as i64` (halves away from zero; saturating; NaN to 0) without a call to libm's
/// `round`, which is what `f64::round` becomes on x86-64 without SSE4.1.
fn round_to_i64(v: f64) -> i64 {
    /// From 2^52 on every f64 is an integer.
    const INTEGRAL: f64 = 4_503_599_627_370_496.0;
    if v.is_nan() || v.abs() >= INTEGRAL {
        // Integral already, infinite or NaN: the cast saturates (NaN to 0) like `round` does.
        return v as i64;
    }
    let truncated = v as i64;
    // Exact: the fractional part of an f64 below 2^52 is representable.
    let fraction = v - truncated as f64;
    // Without branches: the fraction is as good as random.
    truncated + i64::from(fraction >= 0.5) - i64::from(fraction <= -0.5)
}

/// A well-mixed 64-bit hash of a weld cell (multiply-xor, then murmur3's finaliser).
fn hash_cell(cell: [i64; 3]) -> u64 {
    let mut h = (cell[0] as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ cell[1] as u64;
    h = h.wrapping_mul(0xc2b2_ae3d_27d4_eb4f) ^ cell[2] as u64;
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^ (h >> 33)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subdivided_is_the_same_surface_with_n_squared_triangles() {
        let mesh = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::new(30.0, 0.0, 0.0),
                Vec3::new(0.0, 20.0, 0.0),
                Vec3::new(0.0, 0.0, 10.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3]],
            normals: None,
            faces: None,
        };
        let area_and_normal = |m: &Mesh| {
            (0..m.triangles.len()).fold(DVec3::ZERO, |sum, i| {
                let [a, b, c] = m.triangle(i).map(|p| p.as_dvec3());
                sum + 0.5 * (b - a).cross(c - a)
            })
        };
        let fine = mesh.subdivided(4);
        assert_eq!(fine.triangles.len(), 2 * 16);
        assert_eq!(fine.positions.len(), 2 * 15);
        // Same winding and area: the summed area vectors agree.
        assert!((area_and_normal(&fine) - area_and_normal(&mesh)).length() < 1e-3);
        let b = fine.aabb().expect("box");
        assert_eq!((b.min, b.max), (DVec3::ZERO, DVec3::new(30.0, 20.0, 10.0)));
    }

    #[test]
    fn ray_entry_hits_the_near_face() {
        let b = Aabb {
            min: DVec3::ZERO,
            max: DVec3::splat(10.0),
        };
        let t = b
            .ray_entry(DVec3::new(5.0, 5.0, 30.0), DVec3::new(0.0, 0.0, -2.0))
            .expect("hit");
        assert!((t - 10.0).abs() < 1e-12);
        assert_eq!(
            b.ray_entry(DVec3::new(5.0, 5.0, 5.0), DVec3::X),
            Some(0.0),
            "origin inside"
        );
        assert_eq!(b.ray_entry(DVec3::new(20.0, 5.0, 30.0), -DVec3::Z), None);
        assert_eq!(b.ray_entry(DVec3::new(5.0, 5.0, 30.0), DVec3::Z), None);
    }

    #[test]
    fn weld_merges_soup_corners() {
        let soup = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Y,
                Vec3::X,
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::Y,
            ],
            triangles: vec![[0, 1, 2], [3, 4, 5]],
            normals: None,
            faces: None,
        };
        let w = soup.weld(1e-4);
        assert_eq!(w.positions.len(), 4);
        assert_eq!(w.triangles.len(), 2);
    }

    /// The weld as it was before the welder: a `HashMap` of cells, first occurrence wins.
    fn weld_with_hash_map(soup: &Mesh, tolerance_mm: f64) -> Mesh {
        use std::collections::HashMap;
        let inv = 1.0 / tolerance_mm.max(1e-9);
        let mut map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut positions = Vec::new();
        let remap: Vec<u32> = soup
            .positions
            .iter()
            .map(|p| {
                let key = [p.x, p.y, p.z].map(|c| (c as f64 * inv).round() as i64);
                *map.entry(key).or_insert_with(|| {
                    positions.push(*p);
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        let triangles = soup
            .triangles
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        Mesh {
            positions,
            triangles,
            normals: None,
            faces: None,
        }
    }

    #[test]
    fn weld_matches_the_hash_map_weld_on_random_soups() {
        let mut rng = crate::rng::Rng::new(7);
        for case in 0..20 {
            // Corners on a coarse lattice (many exact repeats), jittered around the weld
            // tolerance (near-misses and cells split by rounding), some far from the origin.
            let lattice = 1.0 + case as f64;
            let offset = if case % 3 == 0 { 1.0e6 } else { 0.0 };
            let tolerance = 10f64.powi(-(case % 5));
            let n = 3 * (200 + 300 * case);
            let positions: Vec<Vec3> = (0..n)
                .map(|_| {
                    let mut c = [0.0f32; 3];
                    for x in &mut c {
                        let base = (rng.uniform(0.0, 8.0).floor() * lattice) as f32;
                        let jitter = match rng.uniform(0.0, 4.0) as u32 {
                            0 => 0.0,
                            1 => rng.uniform(-0.5, 0.5) * tolerance,
                            2 => rng.uniform(-2.0, 2.0) * tolerance,
                            _ => 0.5 * tolerance,
                        };
                        *x = (offset + base as f64 + jitter) as f32;
                    }
                    Vec3::from_array(c)
                })
                .collect();
            let triangles = (0..n as u32 / 3)
                .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
                .collect();
            let soup = Mesh {
                positions,
                triangles,
                normals: None,
                faces: None,
            };
            let expected = weld_with_hash_map(&soup, tolerance);
            let welded = soup.weld(tolerance);
            assert_eq!(welded, expected, "case {case}");
            assert!(welded.positions.len() < soup.positions.len(), "case {case}");
        }
    }

    #[test]
    fn welder_merges_cells_evicted_from_its_cache() {
        let mut welder = Welder::new(0.5, 1);
        let first: Vec<u32> = (0..10_000u32)
            .map(|i| welder.insert(Vec3::new(i as f32, 0.0, 0.0)))
            .collect();
        let again: Vec<u32> = (0..10_000u32)
            .rev()
            .map(|i| welder.insert(Vec3::new(i as f32 + 0.1, 0.0, 0.0)))
            .collect();
        let (positions, welded) = welder.finish();
        assert_eq!(positions.len(), 10_000);
        for i in 0..10_000usize {
            assert_eq!(welded[first[i] as usize], i as u32);
            assert_eq!(welded[again[9_999 - i] as usize], i as u32);
            assert_eq!(positions[i].x, i as f32, "the first position is kept");
        }
    }

    #[test]
    fn sort_by_high_half_is_stable() {
        let mut rng = crate::rng::Rng::new(1);
        let mut keys: Vec<u64> = (0..5000u64)
            .map(|i| ((rng.uniform(0.0, 2e9) as u64) % 300 * 0x0101_0101) << 32 | i)
            .collect();
        let mut expected = keys.clone();
        expected.sort_by_key(|k| (k >> 32, *k as u32));
        sort_by_high_half(&mut keys);
        assert_eq!(keys, expected);
    }

    #[test]
    fn round_to_i64_is_round() {
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.3e18,
            -9.3e18,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        for v in special {
            assert_eq!(round_to_i64(v), v.round() as i64, "{v}");
        }
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..100_000 {
            let v = rng.uniform(-1.0, 1.0) * 10f64.powf(rng.uniform(-3.0, 17.0));
            assert_eq!(round_to_i64(v), v.round() as i64, "{v}");
            let half = v.trunc() + 0.5;
            assert_eq!(round_to_i64(half), half.round() as i64, "{half}");
        }
    }

    #[test]
    fn validate_rejects_nan_and_bad_index() {
        let mut m = Mesh::from_points(vec![Vec3::new(f32::NAN, 0.0, 0.0)]);
        assert!(m.validate("PLY file", "a.ply").is_err());
        m.positions[0] = Vec3::ZERO;
        m.triangles.push([0, 0, 1]);
        let e = m.validate("PLY file", "a.ply").unwrap_err().to_string();
        assert!(e.contains("a.ply") && e.contains("triangle 0"), "{e}");
    }
}
