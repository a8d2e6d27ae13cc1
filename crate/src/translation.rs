//! Moving control points onto the scanned surface (paper section 6).
//!
//! Each weld point moves from its registered approach point p1 along the registered approach
//! direction u until the ray meets the scanned surface. A single scan point is only as good as
//! its noise, and a count of points in a fixed ball says little on a real range scan (dense
//! along its scan lines, sparse across them, with holes and varying density), so the scan's
//! local surface decides where the ray meets it:
//!
//! 1. **The first crossing.** Scan points near the ray are taken in order along it. Around
//!    each, the local surface is fitted (step 2) and the ray intersected with it; the crossing
//!    counts only where the surface is scanned: the nearest point of the patch lies within
//!    the scan's across-line spacing there of it (so a ray through a hole, or beside the
//!    edge of the scan, is not moved onto a surface guessed across the gap). A patch the ray
//!    does not cross is set aside and the walk goes on behind it. On a meshed scan the ray's
//!    exact triangle hit seeds the fit instead.
//! 2. **The local surface.** The scan points within the fit radius whose normals agree with
//!    the expected surface normal (the registered CAD normal; in online mode the normal most
//!    scan points there agree on), and that connect to the crossing through neighbours no
//!    farther apart than twice the patch's spacing (so a parallel face across an edge, a hole
//!    or a step, or the far side of a thin wall, is not mixed in). A quadric height field over
//!    the tangent plane, Gaussian-weighted and trimmed of outliers (3 sigma of the median
//!    residual), follows a curved surface where a plane would cut through it; it is used where
//!    it fits measurably better than a plane, else the plane is.
//!
//! Entry point: [`translate`].

use glam::{DVec3, Vec3};
use serde::Serialize;

use crate::linalg::{fit_plane, solve_spd, sym_eigen};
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
    /// Scan points the surface was fitted to.
    pub support: usize,
    /// RMS distance of those points to the surface, mm.
    pub residual_mm: f64,
}

/// Why a point could not be moved onto the scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, thiserror::Error)]
pub enum TranslationFailure {
    /// The ray passes no scanned surface.
    #[error("its approach ray does not meet the scan (the weld area is not scanned there): scan the weld area, from the side the torch approaches")]
    Missed,
    /// Too few scan points around the hit agree with the surface.
    #[error("the scan is too sparse or too rough where its approach ray meets it: scan the weld area closer or denser")]
    Sparse,
    /// The ray grazes the surface.
    #[error(
        "its approach ray grazes the scanned surface: click the weld point from a steeper angle"
    )]
    Grazing,
}

/// With the CAD, a crossing more than this many fit radii from the registered CAD point along
/// the ray is another surface (behind a hole in the scan, or across the part): the weld
/// surface is not scanned there.
const BEYOND_RADII: f64 = 3.0;

/// Fewest agreeing points for a plane.
const MIN_SUPPORT: usize = 6;

/// Fewest agreeing points for a quadric.
const MIN_QUADRIC_SUPPORT: usize = 15;

/// Most scan points a local fit takes (the nearest to its centre).
const MAX_SUPPORT: usize = 400;

/// cos 25°: scan normals within 25° of the expected normal are on its surface.
const SAME_SURFACE: f64 = 0.9;

/// A crossing counts where the patch's nearest point is within this many of its across-line
/// spacings (inside a grid cell with spacings a < b it is within half the cell's diagonal,
/// at most 0.71 b).
const COVERED_SPACINGS: f64 = 1.0;

/// Neighbours that connect a patch are at most this many of its spacings apart.
const LINK_SPACINGS: f64 = 2.0;

/// What the registered CAD model expects where the ray meets the scanned surface (robot frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// The registered CAD point T·p2, mm: of the surfaces the ray crosses, the one nearest it
    /// along the ray is the weld surface (a rim or a face in front of a pocket's floor is not).
    pub point: DVec3,
    /// The registered CAD normal there (does not need to be normalized): it picks the scan
    /// points of the weld point's face.
    pub normal: DVec3,
}

/// Moves a point onto the scan along the ray `origin + t * direction`.
///
/// `direction` does not need to be normalized. `expected`: what the registered CAD model
/// expects there; in online mode pass `None`: the ray's first crossing of the scan counts and
/// the scan's own normals there decide. `mesh` is the scan's triangles when it has them (the
/// crossing is then the exact triangle hit before the local fit). `radius_mm` is the fit radius.
pub fn translate(
    scan: ScanView<'_>,
    mesh: Option<(&MeshIndex, &Mesh)>,
    origin: DVec3,
    direction: DVec3,
    expected: Option<Expected>,
    radius_mm: f64,
) -> Result<Translated, TranslationFailure> {
    let direction = direction
        .try_normalize()
        .ok_or(TranslationFailure::Missed)?;
    let ray = Ray { origin, direction };
    let prior = expected.and_then(|e| e.normal.try_normalize());
    let near_t = expected.map(|e| (e.point - origin).dot(direction));
    if let Some((index, mesh)) = mesh {
        let hit = match near_t {
            None => index.cast_ray(mesh, origin, direction, f64::MAX),
            // The triangle hit nearest the expected point, ahead of it or behind it.
            Some(t) => {
                let from = ray.at(t);
                let ahead = index.cast_ray(mesh, from, direction, f64::MAX);
                let behind = index.cast_ray(mesh, from, -direction, t.max(0.0));
                match (ahead, behind) {
                    (Some(a), Some(b)) if b.t < a.t => Some(b),
                    (Some(a), _) => Some(a),
                    (None, b) => b,
                }
            }
        };
        if let Some(hit) = hit {
            let along = (hit.point - origin).dot(direction);
            if near_t.is_some_and(|t| (along - t).abs() > BEYOND_RADII * radius_mm) {
                return Err(TranslationFailure::Missed);
            }
            return surface_at(scan, &ray, hit.point, prior, radius_mm).map_err(|r| r.failure);
        }
    }
    crossing(scan, &ray, prior, near_t, radius_mm)
}

#[derive(Debug, Clone, Copy)]
struct Ray {
    origin: DVec3,
    direction: DVec3,
}

impl Ray {
    fn at(&self, t: f64) -> DVec3 {
        self.origin + self.direction * t
    }
}

/// A local surface the ray does not cross: why, and its points (set aside by the walk).
struct Rejection {
    failure: TranslationFailure,
    patch: Vec<usize>,
}

/// The walk along the ray: scan points within the fit radius of it, in order along it, each
/// seeding a local surface, until one is crossed where it is scanned: the first such crossing,
/// or with `near_t` the one nearest that ray parameter.
fn crossing(
    scan: ScanView<'_>,
    ray: &Ray,
    prior: Option<DVec3>,
    near_t: Option<f64>,
    radius_mm: f64,
) -> Result<Translated, TranslationFailure> {
    let bounds =
        crate::mesh::Aabb::from_points(scan.points.iter().map(|p| p.as_dvec3())).and_then(|b| {
            b.expanded(radius_mm)
                .ray_entry(ray.origin, ray.direction)
                .map(|t| (b, t))
        });
    let Some((bounds, t0)) = bounds else {
        return Err(TranslationFailure::Missed);
    };
    let tube = radius_mm;
    let window = radius_mm;
    let ball = (0.25 * window * window + tube * tube).sqrt();
    let end = t0 + bounds.diagonal() + 2.0 * radius_mm;
    let mut set_aside = std::collections::HashSet::new();
    let mut failure = TranslationFailure::Missed;
    let mut candidates: Vec<(f64, usize)> = Vec::new();
    let mut best: Option<(f64, Translated)> = None;
    let mut t = t0;
    while t <= end {
        // Nothing farther on can be nearer `near_t` than the best crossing so far.
        if let (Some((distance, _)), Some(near)) = (&best, near_t) {
            if t - radius_mm > near + distance {
                break;
            }
        }
        let centre = ray.at(t + 0.5 * window);
        // Windows whose ball holds no point: skip them (the window k windows on is centred
        // k * window farther; it can hold a point only if k * window >= d - ball).
        if let Some((_, d)) = scan.index.nearest(centre.as_vec3()) {
            let empty = ((d as f64 - ball) / window - 1e-3).floor();
            if empty >= 1.0 {
                t += window * empty;
                continue;
            }
        }
        candidates.clear();
        for i in scan.index.within_unordered(centre.as_vec3(), ball as f32) {
            let q = scan.points[i].as_dvec3() - ray.origin;
            let along = q.dot(ray.direction);
            let lateral = (q - ray.direction * along).length_squared();
            if along >= t && along < t + window && lateral <= tube * tube {
                candidates.push((along, i));
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, i) in &candidates {
            if set_aside.contains(&i) {
                continue;
            }
            match surface_at(scan, ray, scan.points[i].as_dvec3(), prior, radius_mm) {
                Ok(hit) => {
                    let Some(near) = near_t else {
                        return Ok(hit);
                    };
                    let distance = ((hit.point - ray.origin).dot(ray.direction) - near).abs();
                    if distance <= BEYOND_RADII * radius_mm
                        && best.as_ref().is_none_or(|b| distance < b.0)
                    {
                        best = Some((distance, hit));
                    }
                    // Its surface is found: its points seed nothing more.
                    set_aside.insert(i);
                    set_aside.extend(
                        scan.index
                            .within_unordered(hit.point.as_vec3(), radius_mm as f32),
                    );
                }
                Err(rejection) => {
                    // A patch beside the ray that is too rough or grazed is not the reason a
                    // ray through a hole fails.
                    let lateral = (scan.points[i].as_dvec3() - ray.origin)
                        .reject_from_normalized(ray.direction)
                        .length();
                    if rejection.failure != TranslationFailure::Missed && lateral < 0.5 * tube {
                        failure = rejection.failure;
                    }
                    set_aside.insert(i);
                    set_aside.extend(rejection.patch);
                }
            }
        }
        t += window;
    }
    best.map(|b| b.1).ok_or(failure)
}

/// The local surface around `seed` and the ray's crossing of it (see the module docs).
fn surface_at(
    scan: ScanView<'_>,
    ray: &Ray,
    seed: DVec3,
    prior: Option<DVec3>,
    radius_mm: f64,
) -> Result<Translated, Rejection> {
    let first = match prior {
        Some(n) => surface_along(scan, ray, seed, Normals::Given(n), radius_mm),
        None => surface_along(scan, ray, seed, Normals::Scan { near: None }, radius_mm),
    };
    match (first, prior) {
        // A CAD normal is one triangle's: on a finely meshed free-form model it can be tens of
        // degrees off the scanned surface. Then the scan's own normals decide, within 60
        // degrees of the CAD's (never the other face of a corner).
        (Err(r), Some(n)) if r.failure == TranslationFailure::Sparse => {
            surface_along(scan, ray, seed, Normals::Scan { near: Some(n) }, radius_mm).map_err(
                |mut again| {
                    again.patch.extend(r.patch);
                    again
                },
            )
        }
        (other, _) => other,
    }
}

/// Which normal picks a patch's points.
#[derive(Clone, Copy)]
enum Normals {
    /// The expected normal (the registered CAD normal).
    Given(DVec3),
    /// The normal most scan points around each centre agree on, if `near`, within 60 degrees
    /// of it.
    Scan { near: Option<DVec3> },
}

impl Normals {
    fn at(self, scan: ScanView<'_>, centre: DVec3, ray: &Ray, radius_mm: f64) -> Option<DVec3> {
        match self {
            Normals::Given(n) => Some(n),
            Normals::Scan { near } => {
                let n = dominant_normal(scan, centre, ray.direction, radius_mm * 0.5)?;
                match near {
                    Some(p) if n.dot(p).abs() <= 0.5 => None,
                    Some(p) => Some(n * n.dot(p).signum()),
                    None => Some(n),
                }
            }
        }
    }
}

/// [`surface_at`] with one rule for the surface's normal.
fn surface_along(
    scan: ScanView<'_>,
    ray: &Ray,
    seed: DVec3,
    normals: Normals,
    radius_mm: f64,
) -> Result<Translated, Rejection> {
    let reject = |failure, patch| Err(Rejection { failure, patch });
    let Some(mut normal) = normals.at(scan, seed, ray, radius_mm) else {
        return reject(TranslationFailure::Sparse, Vec::new());
    };
    let mut centre = seed;
    let mut last = None;
    for _round in 0..4 {
        let patch = local_patch(scan, centre, normal, radius_mm);
        if patch.len() < MIN_SUPPORT {
            return reject(TranslationFailure::Sparse, patch);
        }
        let points: Vec<DVec3> = patch.iter().map(|&i| scan.points[i].as_dvec3()).collect();
        let Some(fit) = HeightField::fit(&points, centre, normal, radius_mm) else {
            return reject(TranslationFailure::Sparse, patch);
        };
        let Some(point) = fit.intersect(ray) else {
            return reject(TranslationFailure::Grazing, patch);
        };
        let mut n = fit.normal_at(point);
        if n.dot(ray.direction) > 0.0 {
            n = -n;
        }
        if n.dot(ray.direction).abs() < 0.1 {
            return reject(TranslationFailure::Grazing, patch);
        }
        let moved = (point - centre).length();
        last = Some((
            Translated {
                point,
                normal: n,
                support: fit.support,
                residual_mm: fit.residual_mm,
            },
            patch,
        ));
        if moved < 1e-4 {
            break;
        }
        centre = point;
        // The surface the crossing lies on decides, not the seed's.
        normal = normals.at(scan, centre, ray, radius_mm).unwrap_or(n);
    }
    let Some((hit, patch)) = last else {
        return reject(TranslationFailure::Sparse, Vec::new());
    };
    // Scanned there: the patch's nearest point to the crossing is within the scan's sampling
    // there (the across-line spacing of the patch's points nearest the crossing).
    let mut by_distance: Vec<(f64, usize)> = patch
        .iter()
        .map(|&i| ((scan.points[i].as_dvec3() - hit.point).length(), i))
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let nearest = by_distance.first().map_or(f64::INFINITY, |d| d.0);
    let spacing_mm = across_spacing(scan, by_distance.iter().take(8).map(|d| d.1));
    if nearest.is_nan() || nearest > COVERED_SPACINGS * spacing_mm {
        return reject(TranslationFailure::Missed, patch);
    }
    Ok(hit)
}

/// The scan's across-line spacing at `points`, mm: for each, the distance to its nearest
/// neighbour that does not lie along the line to its first neighbour (more than 45 degrees off
/// it), the median over `points`. On a grid with spacings a < b it is b, however dense the
/// lines: a stripe scan's points are a pixel apart along a stripe and a stripe apart across.
fn across_spacing(scan: ScanView<'_>, points: impl Iterator<Item = usize>) -> f64 {
    let mut across: Vec<f64> = points
        .filter_map(|i| {
            let p = scan.points[i].as_dvec3();
            let near = scan.index.k_nearest(scan.points[i], 48);
            let mut first = None;
            for &(j, d) in near.iter().filter(|&&(j, _)| j != i) {
                let v = (scan.points[j].as_dvec3() - p) / (d as f64).max(1e-12);
                match first {
                    None => first = Some(v),
                    Some(f) if v.dot(f).abs() < std::f64::consts::FRAC_1_SQRT_2 => {
                        return Some(d as f64)
                    }
                    Some(_) => {}
                }
            }
            // All 47 on one line: the line's extent is a lower bound.
            near.last().map(|&(_, d)| d as f64)
        })
        .collect();
    if across.is_empty() {
        return 0.0;
    }
    across.sort_by(f64::total_cmp);
    across[across.len() / 2]
}

/// Scan points within `radius_mm` of `centre` whose normals agree with `normal`, connected to
/// the one nearest `centre` through links of at most [`LINK_SPACINGS`] across-line spacings
/// (of the scan around the centre).
/// Indices into the scan.
fn local_patch(scan: ScanView<'_>, centre: DVec3, normal: DVec3, radius_mm: f64) -> Vec<usize> {
    let mut near: Vec<(f64, usize)> = scan
        .index
        .within_unordered(centre.as_vec3(), radius_mm as f32)
        .filter(|&i| {
            let n = scan.normals[i].as_dvec3();
            n == DVec3::ZERO || n.dot(normal).abs() > SAME_SURFACE
        })
        .map(|i| ((scan.points[i].as_dvec3() - centre).length_squared(), i))
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    near.truncate(MAX_SUPPORT);
    let points: Vec<DVec3> = near
        .iter()
        .map(|&(_, i)| scan.points[i].as_dvec3())
        .collect();
    let n = points.len();
    if n < MIN_SUPPORT {
        return near.into_iter().map(|(_, i)| i).collect();
    }
    let spacing_mm = across_spacing(scan, near.iter().take(8).map(|&(_, i)| i));
    let link2 = (LINK_SPACINGS * spacing_mm).powi(2);
    // Grow from the point nearest the centre (index 0 after the sort).
    let mut reached = vec![false; n];
    let mut stack = vec![0];
    reached[0] = true;
    while let Some(a) = stack.pop() {
        for (b, r) in reached.iter_mut().enumerate() {
            if !*r && (points[a] - points[b]).length_squared() <= link2 {
                *r = true;
                stack.push(b);
            }
        }
    }
    near.iter()
        .zip(&reached)
        .filter(|(_, &r)| r)
        .map(|(&(_, i), _)| i)
        .collect()
}

/// A surface `h = f(u, v)` over the tangent plane at `origin` (axes `e1`, `e2`, normal `n`):
/// a quadric `c0 + c1 u + c2 v + c3 u² + c4 uv + c5 v²`, or a plane (c3 = c4 = c5 = 0).
struct HeightField {
    origin: DVec3,
    e1: DVec3,
    e2: DVec3,
    n: DVec3,
    c: [f64; 6],
    support: usize,
    residual_mm: f64,
}

impl HeightField {
    /// Robust fit to `points` around `centre`, over the plane normal to `normal`, weighted by
    /// a Gaussian of the distance to `centre` (sigma half the radius).
    fn fit(points: &[DVec3], centre: DVec3, normal: DVec3, radius_mm: f64) -> Option<HeightField> {
        // The tangent plane: the points' own plane when it is near `normal`, else `normal`.
        // Points along one line (one scan line of a patch the lines cross sparsely) fix no
        // plane: then only the offset along `normal` is fitted.
        let (plane, spread) = fit_plane(points.iter().map(|p| (*p, 1.0)))?;
        let along_a_line = spread[1] < 0.01 * spread[2];
        let n = if !along_a_line && plane.normal.dot(normal).abs() > 0.8 {
            plane.normal * plane.normal.dot(normal).signum()
        } else {
            normal
        };
        let e1 = n.any_orthonormal_vector();
        let e2 = n.cross(e1);
        let local: Vec<(f64, f64, f64, f64)> = points
            .iter()
            .map(|p| {
                let d = *p - centre;
                let w = (-d.length_squared() / (0.5 * radius_mm * radius_mm)).exp();
                (d.dot(e1), d.dot(e2), d.dot(n), w)
            })
            .collect();
        // A robust plane first: its trimming drops what is not this face (points of a
        // neighbouring face, outliers) before a quadric could bend towards them.
        let all = vec![true; local.len()];
        let field = |(c, residual_mm): Fit, keep: Vec<bool>| HeightField {
            origin: centre,
            e1,
            e2,
            n,
            c,
            support: keep.iter().filter(|&&k| k).count(),
            residual_mm,
        };
        if along_a_line {
            let (fit, keep) = trimmed::<1>(&local, all)?;
            return Some(field(fit, keep));
        }
        let Some((plane, plane_keep)) = trimmed::<3>(&local, all.clone()) else {
            // The points fix no plane: the offset along `normal` only.
            let (fit, keep) = trimmed::<1>(&local, all)?;
            return Some(field(fit, keep));
        };
        let plane_rms = plane.1;
        let count = plane_keep.iter().filter(|&&k| k).count();
        if count >= MIN_QUADRIC_SUPPORT {
            // The quadric where it fits the plane's points significantly better than the plane:
            // an F test of its 3 more terms, F = ((RSS_plane - RSS_quadric) / 3) /
            // (RSS_quadric / (n - 6)) above 4 (about the 1 % level): on a flat face a quadric
            // fitted to two dozen noisy points would follow their noise.
            if let Some((quadric, keep)) = trimmed::<6>(&local, plane_keep.clone()) {
                let on_plane_points = weighted_rms(&local, &plane_keep, &quadric.0);
                let ratio = plane_rms * plane_rms / (on_plane_points * on_plane_points);
                if ratio > 1.0 + 3.0 * 4.0 / (count as f64 - 6.0) {
                    return Some(field(quadric, keep));
                }
            }
        }
        Some(field(plane, plane_keep))
    }

    /// Where the ray crosses the surface: the root of `h(t) = f(u(t), v(t))` nearest the
    /// crossing of the tangent plane; `None` when the ray misses it or runs along it.
    fn intersect(&self, ray: &Ray) -> Option<DVec3> {
        let o = ray.origin - self.origin;
        let (u0, v0, h0) = (o.dot(self.e1), o.dot(self.e2), o.dot(self.n));
        let d = ray.direction;
        let (du, dv, dh) = (d.dot(self.e1), d.dot(self.e2), d.dot(self.n));
        let c = &self.c;
        // f(u0 + t du, v0 + t dv) - (h0 + t dh) = a t² + b t + k
        let a = c[3] * du * du + c[4] * du * dv + c[5] * dv * dv;
        let b = c[1] * du
            + c[2] * dv
            + 2.0 * c[3] * u0 * du
            + c[4] * (u0 * dv + v0 * du)
            + 2.0 * c[5] * v0 * dv
            - dh;
        let k = eval(c, u0, v0) - h0;
        // The tangent plane's crossing, h = c0 + c1 u + c2 v.
        let linear = c[1] * du + c[2] * dv - dh;
        let t_plane = (linear.abs() > 1e-9).then(|| -(c[0] + c[1] * u0 + c[2] * v0 - h0) / linear);
        let t = if a.abs() < 1e-12 {
            (b.abs() > 1e-9).then(|| -k / b)?
        } else {
            let disc = b * b - 4.0 * a * k;
            if disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            // Numerically stable roots.
            let q = -0.5 * (b + b.signum() * s);
            let roots = [q / a, if q != 0.0 { k / q } else { q / a }];
            let near = t_plane.unwrap_or(0.0);
            roots
                .into_iter()
                .min_by(|x, y| (x - near).abs().total_cmp(&(y - near).abs()))?
        };
        t.is_finite().then(|| ray.at(t))
    }

    /// Unit normal of the surface at `p` (sign along the tangent plane's normal).
    fn normal_at(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        let (u, v) = (d.dot(self.e1), d.dot(self.e2));
        let c = &self.c;
        let fu = c[1] + 2.0 * c[3] * u + c[4] * v;
        let fv = c[2] + c[4] * u + 2.0 * c[5] * v;
        (self.n - self.e1 * fu - self.e2 * fv)
            .try_normalize()
            .unwrap_or(self.n)
    }
}

/// A height field's coefficients and its weighted RMS residual, mm.
type Fit = ([f64; 6], f64);

/// Least squares of the first `N` height-field terms, trimmed: points beyond 3 sigma (1.4826
/// times the median residual, at least 5 µm) of the fit dropped and the fit repeated, up to 4
/// times, starting from the points in `keep`; the fit and the points it kept.
fn trimmed<const N: usize>(
    local: &[(f64, f64, f64, f64)],
    mut keep: Vec<bool>,
) -> Option<(Fit, Vec<bool>)> {
    let mut best = None;
    for _ in 0..4 {
        let Some(fit) = solve_height::<N>(local, &keep) else {
            break;
        };
        let residual = |&(u, v, h, _): &(f64, f64, f64, f64)| (h - eval(&fit.0, u, v)).abs();
        let mut r: Vec<f64> = local
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(p, _)| residual(p))
            .collect();
        r.sort_by(f64::total_cmp);
        let sigma = (1.4826 * r[r.len() / 2]).max(0.005);
        let next: Vec<bool> = local.iter().map(|p| residual(p) <= 3.0 * sigma).collect();
        let support = next.iter().filter(|&&k| k).count();
        let done = support < MIN_SUPPORT || next == keep;
        best = Some((fit, keep));
        if done {
            break;
        }
        keep = next;
    }
    best
}

/// Whether the kept points spread over the tangent plane in two directions (the smaller
/// principal spread at least a tenth of the larger): points along one line fix no slope across
/// it.
fn spread_in_2d(local: &[(f64, f64, f64, f64)], keep: &[bool]) -> bool {
    let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (&(u, v, _, _), _) in local.iter().zip(keep).filter(|(_, &k)| k) {
        n += 1.0;
        su += u;
        sv += v;
    }
    if n < 3.0 {
        return false;
    }
    let (mu, mv) = (su / n, sv / n);
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for (&(u, v, _, _), _) in local.iter().zip(keep).filter(|(_, &k)| k) {
        a += (u - mu) * (u - mu);
        b += (u - mu) * (v - mv);
        c += (v - mv) * (v - mv);
    }
    // Eigenvalues of [[a, b], [b, c]].
    let mean = 0.5 * (a + c);
    let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (small, large) = (mean - d, mean + d);
    large > 0.0 && small >= 0.01 * large
}

/// Weighted RMS residual of the kept points to the height field `c`.
fn weighted_rms(local: &[(f64, f64, f64, f64)], keep: &[bool], c: &[f64; 6]) -> f64 {
    let (mut sw, mut s) = (0.0, 0.0);
    for (&(u, v, h, w), _) in local.iter().zip(keep).filter(|(_, &k)| k) {
        sw += w;
        s += w * (h - eval(c, u, v)).powi(2);
    }
    if sw > 0.0 {
        (s / sw).sqrt()
    } else {
        f64::INFINITY
    }
}

fn eval(c: &[f64; 6], u: f64, v: f64) -> f64 {
    c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v
}

/// Weighted least squares of the first `N` height-field terms (3: plane, 6: quadric) over the
/// kept points; the coefficients and the weighted RMS residual.
fn solve_height<const N: usize>(local: &[(f64, f64, f64, f64)], keep: &[bool]) -> Option<Fit> {
    if N > 1 && !spread_in_2d(local, keep) {
        return None;
    }
    let mut ata = [[0.0; N]; N];
    let mut atb = [0.0; N];
    let mut count = 0;
    // Terms in u / scale and v / scale, so that their conditioning does not depend on the unit.
    let scale = local
        .iter()
        .zip(keep)
        .filter(|(_, &k)| k)
        .map(|(&(u, v, _, _), _)| u.abs().max(v.abs()))
        .fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let terms = |u: f64, v: f64| -> [f64; 6] {
        let (u, v) = (u / scale, v / scale);
        [1.0, u, v, u * u, u * v, v * v]
    };
    for (&(u, v, h, w), _) in local.iter().zip(keep).filter(|(_, &k)| k) {
        let t = terms(u, v);
        for i in 0..N {
            atb[i] += w * t[i] * h;
            for j in 0..N {
                ata[i][j] += w * t[i] * t[j];
            }
        }
        count += 1;
    }
    if count < N.max(MIN_SUPPORT) {
        return None;
    }
    // Terms the points do not fix make the system near singular (a quadric over two scan lines,
    // where v² is constant: the smallest eigenvalue is a few 1e-6 of the largest, where a patch
    // that covers its disc has about 2e-2); such a fit is refused, not solved.
    let (values, _) = sym_eigen(&ata);
    if values[0].is_nan() || values[0] <= 1e-4 * values[N - 1] {
        return None;
    }
    let x = solve_spd(&ata, &atb)?;
    let mut c = [0.0; 6];
    c[..N].copy_from_slice(&x);
    let order = [0, 1, 1, 2, 2, 2];
    for (ci, k) in c.iter_mut().zip(order) {
        *ci /= scale.powi(k);
    }
    Some((c, weighted_rms(local, keep, &c)))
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
        .max_by_key(|a| normals.iter().filter(|b| a.dot(**b) > SAME_SURFACE).count())?;
    let agreeing: DVec3 = normals
        .iter()
        .filter(|b| best.dot(**b) > SAME_SURFACE)
        .sum();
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

    fn view<'a>(points: &'a [Vec3], normals: &'a [Vec3], index: &'a PointIndex) -> ScanView<'a> {
        ScanView {
            points,
            normals,
            index,
            spacing_mm: crate::spatial::median_spacing(points, index),
        }
    }

    fn expect(point: DVec3, normal: DVec3) -> Option<Expected> {
        Some(Expected { point, normal })
    }

    #[test]
    fn ray_meets_a_tilted_plane() {
        let (points, _) = grid(60, 0.5, |x, _| 5.0 + 0.2 * x);
        let index = PointIndex::new(&points);
        let n = DVec3::new(-0.2, 0.0, 1.0).normalize();
        let normals = vec![n.as_vec3(); points.len()];
        let scan = view(&points, &normals, &index);
        let origin = DVec3::new(1.0, 2.0, 100.0);
        let dir = DVec3::new(0.1, 0.0, -1.0).normalize();
        // Exact intersection with z = 5 + 0.2 x.
        let t_true = (100.0 - 5.0 - 0.2 * 1.0) / (dir.z.abs() + 0.2 * dir.x);
        let truth = origin + dir * t_true;
        for expected in [expect(truth + dir * 0.4, n), None] {
            let t = translate(scan, None, origin, dir, expected, 3.0).expect("hit");
            assert!(
                (t.point - truth).length() < 1e-4,
                "{:?} vs {truth:?}",
                t.point
            );
        }
        let missed = translate(
            scan,
            None,
            DVec3::new(500.0, 0.0, 100.0),
            -DVec3::Z,
            expect(DVec3::new(500.0, 0.0, 5.0), n),
            3.0,
        );
        assert_eq!(missed, Err(TranslationFailure::Missed));
    }

    /// Issue 12: scan lines 0.1 mm apart along, 1.2 mm across (a stripe scan, a real range
    /// scan's interlace): every ray between lines is moved, a ray through a hole of 2 mm radius
    /// is refused, and a sphere of 40 mm radius is followed (a quadric, not a plane).
    #[test]
    fn anisotropic_lines_holes_and_curvature() {
        let sphere_r = 40.0;
        let z_of = |x: f32, y: f32| {
            (sphere_r * sphere_r - (x * x + y * y) as f64).sqrt() as f32 - sphere_r as f32
        };
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for line in -10..=10 {
            let y = line as f32 * 1.2;
            for k in -120..=120 {
                let x = k as f32 * 0.1;
                if (x - 3.0).hypot(y - 2.4) < 2.0 {
                    continue; // the hole
                }
                let p = Vec3::new(x, y, z_of(x, y));
                points.push(p);
                normals.push((p - Vec3::new(0.0, 0.0, -sphere_r as f32)).normalize());
            }
        }
        let index = PointIndex::new(&points);
        let scan = view(&points, &normals, &index);
        let down = -DVec3::Z;
        for (x, y) in [(0.05, 0.6), (-4.0, 1.8), (6.3, -3.0), (-1.0, -0.6)] {
            let truth = DVec3::new(x, y, z_of(x as f32, y as f32) as f64);
            let origin = DVec3::new(x, y, 50.0);
            for expected in [expect(truth, DVec3::Z), None] {
                let hit = translate(scan, None, origin, down, expected, 3.0)
                    .unwrap_or_else(|e| panic!("({x}, {y}): {e}"));
                assert!(
                    (hit.point - truth).length() < 0.005,
                    "({x}, {y}): {:?} vs {truth:?}",
                    hit.point
                );
            }
        }
        let hole = DVec3::new(3.0, 2.4, 50.0);
        for expected in [expect(DVec3::new(3.0, 2.4, 0.0), DVec3::Z), None] {
            let refused = translate(scan, None, hole, down, expected, 3.0);
            assert_eq!(refused, Err(TranslationFailure::Missed), "{expected:?}");
        }
    }

    /// Issue 12: a pocket's floor 10 mm below its rim, the ray down the pocket 0.3 mm from the
    /// rim. With the CAD the crossing nearest the expected point (the floor) counts; the rim's
    /// face, extended over the pocket, is not crossed where it is scanned.
    #[test]
    fn the_crossing_nearest_the_cad_point_counts() {
        let mut points = Vec::new();
        for i in -40..=40 {
            for j in -40..=40 {
                let (x, y) = (i as f32 * 0.25, j as f32 * 0.25);
                // The top face outside the pocket x > 0; the floor inside.
                points.push(Vec3::new(x, y, if x > 0.0 { 0.0 } else { -10.0 }));
            }
        }
        let normals = vec![Vec3::Z; points.len()];
        let index = PointIndex::new(&points);
        let scan = view(&points, &normals, &index);
        let origin = DVec3::new(-0.3, 0.1, 50.0);
        let floor = DVec3::new(-0.3, 0.1, -10.0);
        let hit = translate(scan, None, origin, -DVec3::Z, expect(floor, DVec3::Z), 3.0)
            .expect("the floor");
        assert!((hit.point - floor).length() < 1e-3, "{:?}", hit.point);
    }
}
