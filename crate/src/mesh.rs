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
        }
    }

    /// Appends `other` (several scan patches become one scan).
    pub fn merge(&mut self, other: &Mesh) {
        let offset = self.positions.len() as u32;
        let keep_normals = self.normals.is_some() && other.normals.is_some()
            || self.positions.is_empty() && other.normals.is_some();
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
    /// drops triangles that become degenerate. Vertex normals are dropped.
    pub fn weld(&self, tolerance_mm: f64) -> Mesh {
        use std::collections::HashMap;
        let inv = 1.0 / tolerance_mm.max(1e-9);
        let mut map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut positions = Vec::new();
        let mut remap = Vec::with_capacity(self.positions.len());
        for p in &self.positions {
            let key = [
                (p.x as f64 * inv).round() as i64,
                (p.y as f64 * inv).round() as i64,
                (p.z as f64 * inv).round() as i64,
            ];
            let idx = *map.entry(key).or_insert_with(|| {
                positions.push(*p);
                (positions.len() - 1) as u32
            });
            remap.push(idx);
        }
        let triangles = self
            .triangles
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        Mesh {
            positions,
            triangles,
            normals: None,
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

#[cfg(test)]
mod tests {
    use super::*;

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
        };
        let w = soup.weld(1e-4);
        assert_eq!(w.positions.len(), 4);
        assert_eq!(w.triangles.len(), 2);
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
