//! A linear BVH over triangles for exact ray casts (the index behind [`super::MeshIndex`]).
//!
//! Built in O(n) passes plus a radix sort: triangles are ordered by the 30-bit Morton code of
//! their centroid (10 bits per axis over the centroids' box), then split top-down at the highest
//! bit in which the first and last code of a range differ (Karras 2012, "Maximizing parallelism
//! in the construction of BVHs"; the middle of the range when all codes are equal), down to
//! leaves of at most [`LEAF_TRIANGLES`]. Boxes are f32 (exact around the f32 vertices); the ray
//! is tested against them in f64 with a margin, and against the triangles exactly in f64.
//!
//! Entry points: [`TriangleBvh::new`], [`TriangleBvh::cast`].

use glam::{DVec3, Vec3};

use crate::mesh::sort_by_high_half;

/// Most triangles in a leaf.
const LEAF_TRIANGLES: usize = 4;
/// Deepest node: 30 bit splits and 32 halvings of equal codes fit; a deeper range (which the
/// splits cannot produce) becomes one leaf. Bounds the traversal stack.
const MAX_DEPTH: usize = 64;
/// Relative widening of every ray-box interval, for the rounding of the slab test (Ize 2013,
/// "Robust BVH ray traversal", asks for about 2 γ(3) = 6.7e-16).
const SLAB_MARGIN: f64 = 1e-14;

/// A node: its box and either its triangles (a leaf) or its children (the first child is the
/// next node; `index` is the second).
#[derive(Debug, Clone, Copy)]
struct Node {
    min: [f32; 3],
    /// Leaf: the first triangle (in leaf order). Inner node: the second child.
    index: u32,
    max: [f32; 3],
    /// Leaf: its number of triangles. Inner node: 0.
    count: u32,
}

/// The BVH: boxes and, in leaf order, the caller's ids of the triangles. It keeps no copy of the
/// mesh: every query takes the positions and triangles it was built over.
#[derive(Debug, Clone, Default)]
pub(crate) struct TriangleBvh {
    nodes: Vec<Node>,
    /// The caller's id (index into its triangles) of each triangle, in leaf order.
    ids: Vec<u32>,
}

impl TriangleBvh {
    /// Builds the BVH over the triangles `ids` of `triangles` (vertex indices into `positions`).
    /// Ids out of range, and triangles with a vertex index out of range, are left out.
    pub(crate) fn new(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        ids: impl IntoIterator<Item = u32>,
    ) -> TriangleBvh {
        let n_vertices = positions.len();
        let ids: Vec<u32> = ids
            .into_iter()
            .filter(|&i| {
                triangles
                    .get(i as usize)
                    .is_some_and(|t| t.iter().all(|&v| (v as usize) < n_vertices))
            })
            .collect();
        if ids.is_empty() {
            return TriangleBvh::default();
        }
        let centroid = |i: u32| {
            let t = triangles[i as usize];
            (positions[t[0] as usize] + positions[t[1] as usize] + positions[t[2] as usize])
                * (1.0 / 3.0)
        };
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for &i in &ids {
            let c = centroid(i);
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let extent = hi - lo;
        // Cells per mm on each axis (0 on a flat axis, and when the box is not finite).
        let scale = Vec3::select(
            extent.cmpgt(Vec3::ZERO) & extent.is_finite_mask(),
            Vec3::splat(1023.0) / extent,
            Vec3::ZERO,
        );
        // Morton code in the high half, position in `ids` in the low: sorting by the code keeps
        // the triangles of equal codes in their order.
        let mut keys: Vec<u64> = ids
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                let q = ((centroid(i) - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
                let code = spread_bits(q.x as u32) << 2
                    | spread_bits(q.y as u32) << 1
                    | spread_bits(q.z as u32);
                (code as u64) << 32 | k as u64
            })
            .collect();
        sort_by_high_half(&mut keys);
        let codes: Vec<u32> = keys.iter().map(|k| (k >> 32) as u32).collect();
        let ids: Vec<u32> = keys.iter().map(|k| ids[*k as u32 as usize]).collect();
        drop(keys);
        let mut bvh = TriangleBvh {
            nodes: Vec::with_capacity(ids.len() / 2 + 1),
            ids,
        };
        bvh.build(&codes, positions, triangles, 0, codes.len(), 0);
        bvh.nodes.shrink_to_fit();
        bvh
    }

    /// Adds the subtree over leaf-order triangles `start..end` (sorted codes `codes`) and returns
    /// its root's index. Preorder: a node's first child comes right after it.
    fn build(
        &mut self,
        codes: &[u32],
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        start: usize,
        end: usize,
        depth: usize,
    ) -> u32 {
        let at = self.nodes.len();
        self.nodes.push(Node {
            min: [0.0; 3],
            index: start as u32,
            max: [0.0; 3],
            count: (end - start) as u32,
        });
        if end - start <= LEAF_TRIANGLES || depth >= MAX_DEPTH {
            let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
            for &i in &self.ids[start..end] {
                for v in triangles[i as usize] {
                    let p = positions[v as usize];
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            self.nodes[at].min = lo.to_array();
            self.nodes[at].max = hi.to_array();
            return at as u32;
        }
        let (first, last) = (codes[start], codes[end - 1]);
        let split = if first == last {
            start + (end - start) / 2
        } else {
            // The highest differing bit: 0 in the first part of the range, 1 in the rest.
            let bit = 31 - (first ^ last).leading_zeros();
            start + codes[start..end].partition_point(|c| (c >> bit) & 1 == 0)
        };
        self.build(codes, positions, triangles, start, split, depth + 1);
        let second = self.build(codes, positions, triangles, split, end, depth + 1);
        let (a, b) = (self.nodes[at + 1], self.nodes[second as usize]);
        let node = &mut self.nodes[at];
        node.index = second;
        node.count = 0;
        node.min = Vec3::from_array(a.min)
            .min(Vec3::from_array(b.min))
            .to_array();
        node.max = Vec3::from_array(a.max)
            .max(Vec3::from_array(b.max))
            .to_array();
        at as u32
    }

    /// Number of triangles.
    pub(crate) fn len(&self) -> usize {
        self.ids.len()
    }

    /// The corners of leaf-order triangle `i` and its id (`None` when `positions` and
    /// `triangles` are not the ones the BVH was built over).
    pub(crate) fn triangle(
        &self,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        i: usize,
    ) -> Option<([Vec3; 3], u32)> {
        let id = *self.ids.get(i)?;
        let [a, b, c] = *triangles.get(id as usize)?;
        let corner = |v: u32| positions.get(v as usize).copied();
        Some(([corner(a)?, corner(b)?, corner(c)?], id))
    }

    /// The ids of the triangles whose boxes overlap the box `[lo, hi]`, in leaf order (a
    /// superset of the triangles that touch it; the caller tests the triangles themselves).
    pub(crate) fn overlapping(&self, lo: DVec3, hi: DVec3) -> Vec<u32> {
        let mut found = Vec::new();
        if self.nodes.is_empty() || !lo.is_finite() || !hi.is_finite() {
            return found;
        }
        let overlaps = |node: &Node| {
            (0..3).all(|a| node.min[a] as f64 <= hi[a] && node.max[a] as f64 >= lo[a])
        };
        let mut stack = vec![0u32];
        while let Some(at) = stack.pop() {
            let node = self.nodes[at as usize];
            if !overlaps(&node) {
                continue;
            }
            if node.count > 0 {
                let first = node.index as usize;
                found.extend_from_slice(&self.ids[first..first + node.count as usize]);
            } else {
                stack.push(node.index);
                stack.push(at + 1);
            }
        }
        found
    }

    /// The nearest hit of the ray `origin + t * direction`, t in [0, max_t], both faces, on the
    /// mesh the BVH was built over: `(t, leaf-order triangle)`. Of hits at the same `t`, the
    /// smallest id wins.
    pub(crate) fn cast(
        &self,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        origin: DVec3,
        direction: DVec3,
        max_t: f64,
    ) -> Option<(f64, usize)> {
        if self.nodes.is_empty()
            || !origin.is_finite()
            || !direction.is_finite()
            || max_t.is_nan()
            || max_t < 0.0
        {
            return None;
        }
        let ray = SlabRay::new(origin, direction);
        let mut best: Option<(f64, usize)> = None;
        let mut best_t = max_t;
        // Nodes to visit with their entry t. It never holds more than one node per level plus
        // one (the far child of each node on the current path, and the near one): nodes are at
        // most MAX_DEPTH deep, so `push` never runs out of room.
        let mut stack = Stack {
            entries: [(0, 0.0); MAX_DEPTH + 2],
            len: 0,
        };
        if let Some(t) = ray.enter(&self.nodes[0], best_t) {
            stack.push((0, t));
        }
        while let Some((at, t_enter)) = stack.pop() {
            if t_enter > best_t {
                continue;
            }
            let node = self.nodes[at as usize];
            if node.count > 0 {
                let first = node.index as usize;
                for i in first..first + node.count as usize {
                    let Some((corners, id)) = self.triangle(positions, triangles, i) else {
                        continue;
                    };
                    let [a, b, c] = corners.map(|p| p.as_dvec3());
                    let Some(t) = ray_triangle(a, b, c, origin, direction) else {
                        continue;
                    };
                    let better = match best {
                        None => t <= best_t,
                        Some((bt, bi)) => t < bt || t == bt && id < self.ids[bi],
                    };
                    if better {
                        best = Some((t, i));
                        best_t = t;
                    }
                }
                continue;
            }
            let (first, second) = (at + 1, node.index);
            let near = ray.enter(&self.nodes[first as usize], best_t);
            let far = ray.enter(&self.nodes[second as usize], best_t);
            // Push the farther child first so that the nearer one is visited next.
            match (near, far) {
                (Some(a), Some(b)) if a <= b => {
                    stack.push((second, b));
                    stack.push((first, a));
                }
                (Some(a), Some(b)) => {
                    stack.push((first, a));
                    stack.push((second, b));
                }
                (Some(a), None) => stack.push((first, a)),
                (None, Some(b)) => stack.push((second, b)),
                (None, None) => {}
            }
        }
        best
    }
}

/// A fixed-size stack of nodes to visit (no allocation per ray).
struct Stack {
    entries: [(u32, f64); MAX_DEPTH + 2],
    len: usize,
}

impl Stack {
    fn push(&mut self, entry: (u32, f64)) {
        if let Some(slot) = self.entries.get_mut(self.len) {
            *slot = entry;
            self.len += 1;
        }
    }

    fn pop(&mut self) -> Option<(u32, f64)> {
        self.len = self.len.checked_sub(1)?;
        self.entries.get(self.len).copied()
    }
}

/// A ray prepared for slab tests.
struct SlabRay {
    origin: [f64; 3],
    /// 1 / direction per axis; infinite on an axis the ray is parallel to.
    inverse: [f64; 3],
}

impl SlabRay {
    fn new(origin: DVec3, direction: DVec3) -> SlabRay {
        SlabRay {
            origin: origin.to_array(),
            inverse: direction.to_array().map(|d| 1.0 / d),
        }
    }

    /// Where the ray enters the node's box (0 when it starts inside), `None` when it misses it
    /// or enters beyond `max_t`. The interval is widened a little: never a false miss.
    fn enter(&self, node: &Node, max_t: f64) -> Option<f64> {
        let mut t0 = 0.0_f64;
        let mut t1 = max_t;
        for axis in 0..3 {
            let (lo, hi) = (node.min[axis] as f64, node.max[axis] as f64);
            let (o, inv) = (self.origin[axis], self.inverse[axis]);
            if inv.is_infinite() {
                if o < lo || o > hi {
                    return None;
                }
                continue;
            }
            let (a, b) = ((lo - o) * inv, (hi - o) * inv);
            let (near, far) = if a <= b { (a, b) } else { (b, a) };
            t0 = t0.max(near - near.abs() * SLAB_MARGIN);
            t1 = t1.min(far + far.abs() * SLAB_MARGIN);
        }
        (t0 <= t1).then_some(t0)
    }
}

/// Exact ray-triangle intersection in f64, both faces, edges and corners included: the ray
/// parameter `t >= 0` of the hit, `None` when the ray misses or lies in the triangle's plane.
/// (parry's `local_ray_intersection_with_triangle`, in f64.)
pub(crate) fn ray_triangle(
    a: DVec3,
    b: DVec3,
    c: DVec3,
    origin: DVec3,
    direction: DVec3,
) -> Option<f64> {
    let ab = b - a;
    let ac = c - a;
    let n = ab.cross(ac);
    let d = n.dot(direction);
    if d == 0.0 {
        return None;
    }
    let ap = origin - a;
    let t = ap.dot(n);
    // The origin is on the side the ray leaves.
    if (t < 0.0 && d < 0.0) || (t > 0.0 && d > 0.0) {
        return None;
    }
    let e = -direction.cross(ap);
    // Barycentric numerators, signed for the side the ray comes from (chosen by `d`, so that
    // an origin on the triangle, t = 0, counts from both sides).
    let (v, w) = if d > 0.0 {
        (-ac.dot(e), ab.dot(e))
    } else {
        (ac.dot(e), -ab.dot(e))
    };
    let d_abs = d.abs();
    if v < 0.0 || v > d_abs || w < 0.0 || v + w > d_abs {
        return None;
    }
    Some(t.abs() / d_abs)
}

/// The low 10 bits of `x`, spread to every third bit (for Morton codes).
fn spread_bits(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    (x | x << 2) & 0x0924_9249
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The nearest hit by testing every triangle (ties: the smallest id).
    fn brute_force(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        origin: DVec3,
        direction: DVec3,
        max_t: f64,
    ) -> Option<(f64, u32)> {
        let mut best: Option<(f64, u32)> = None;
        for (i, t) in triangles.iter().enumerate() {
            let [a, b, c] = t.map(|v| positions[v as usize].as_dvec3());
            if let Some(t) = ray_triangle(a, b, c, origin, direction) {
                if t <= max_t && best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, i as u32));
                }
            }
        }
        best
    }

    #[test]
    fn casts_match_brute_force_on_random_meshes() {
        let mut rng = Rng::new(42);
        let mut hits = 0;
        for case in 0..40 {
            let n_vertices = 3 + case * 17;
            let flat = case % 4 == 0;
            let positions: Vec<Vec3> = (0..n_vertices)
                .map(|_| {
                    let z = if flat { 5.0 } else { rng.uniform(-10.0, 10.0) };
                    Vec3::new(
                        rng.uniform(-10.0, 10.0) as f32,
                        rng.uniform(-10.0, 10.0) as f32,
                        z as f32,
                    )
                })
                .collect();
            // Small triangles (a surface-like soup) and a few long slivers.
            let triangles: Vec<[u32; 3]> = (0..2 * n_vertices)
                .map(|_| {
                    let a = rng.uniform(0.0, n_vertices as f64) as u32 % n_vertices as u32;
                    let spread = if rng.uniform(0.0, 1.0) < 0.9 {
                        5
                    } else {
                        n_vertices
                    };
                    let mut near =
                        || (a as usize + rng.uniform(0.0, spread as f64) as usize) % n_vertices;
                    [a, near() as u32, near() as u32]
                })
                .collect();
            let bvh = TriangleBvh::new(&positions, &triangles, 0..triangles.len() as u32);
            assert_eq!(bvh.len(), triangles.len());
            for _ in 0..300 {
                let origin = DVec3::new(
                    rng.uniform(-20.0, 20.0),
                    rng.uniform(-20.0, 20.0),
                    rng.uniform(-20.0, 20.0),
                );
                let target = DVec3::new(
                    rng.uniform(-10.0, 10.0),
                    rng.uniform(-10.0, 10.0),
                    rng.uniform(-10.0, 10.0),
                );
                // Unnormalised directions, some along an axis.
                let mut direction = (target - origin) * rng.uniform(0.1, 3.0);
                if rng.uniform(0.0, 1.0) < 0.2 {
                    direction.x = 0.0;
                    direction.y = 0.0;
                }
                let max_t = if rng.uniform(0.0, 1.0) < 0.3 {
                    rng.uniform(0.0, 2.0)
                } else {
                    f64::MAX
                };
                let expected = brute_force(&positions, &triangles, origin, direction, max_t);
                let got = bvh
                    .cast(&positions, &triangles, origin, direction, max_t)
                    .and_then(|(t, i)| {
                        bvh.triangle(&positions, &triangles, i)
                            .map(|(_, id)| (t, id))
                    });
                assert_eq!(got, expected, "case {case}, ray {origin} + t {direction}");
                hits += usize::from(got.is_some());
            }
        }
        assert!(hits > 1000, "{hits} hits");
    }

    #[test]
    fn empty_and_out_of_range_input_builds_an_empty_index() {
        let (positions, triangles) = ([Vec3::ZERO], [[0, 1, 2]]);
        let bvh = TriangleBvh::new(&positions, &triangles, [0, 5]);
        assert_eq!(bvh.len(), 0);
        assert_eq!(
            bvh.cast(&positions, &triangles, DVec3::ZERO, DVec3::Z, 1.0),
            None
        );
    }
}
