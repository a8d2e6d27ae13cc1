//! ICP registration of the visible CAD to the partial scan (paper section 5, eqs. 8-10).
//!
//! The model is the visible CAD surface (samples with the CAD's exact normals, in the CAD frame);
//! the data is the scan (robot frame). Each iteration finds correspondences, rejects those
//! farther than a distance that shrinks as the fit improves (the scan is partial and the visible
//! CAD reaches beyond it), and solves for a rigid update in f64:
//! - point-to-point: the closed-form least-squares step of eq. 10 (Horn's quaternions);
//! - point-to-plane: the linearised least squares on the normals (6x6 normal equations).
//!
//! Correspondences go either way ([`Matching`]): scan to CAD (default: every scan point has a
//! true partner on the visible CAD, on the CAD's exact planes) or CAD to scan (the paper's
//! eq. 8, on the scan's estimated normals).
//!
//! Entry points: [`Icp::new`] then [`Icp::step`] until done (the browser reports progress and can
//! cancel between steps), or [`register`] for the whole loop.

use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};
use serde::Serialize;

pub use crate::error::RegistrationFailure;
use crate::error::{Error, Result};
use crate::job::{IcpConfig, IcpMethod, Matching};
use crate::linalg::{solve_spd, sym_eigen, RigidAccumulator};
use crate::mesh::Aabb;
use crate::rng::Rng;
use crate::spatial::{median_spacing, PointIndex};
use crate::visibility::Surface;

/// The scan as registration sees it: points and unit normals in the robot frame, with an index.
#[derive(Debug, Clone, Copy)]
pub struct ScanView<'a> {
    /// Scan points, robot frame, mm.
    pub points: &'a [Vec3],
    /// Unit normals (zero where unknown), sign arbitrary.
    pub normals: &'a [Vec3],
    /// Nearest-neighbour index over `points`.
    pub index: &'a PointIndex,
    /// Typical distance between neighbouring scan points, mm ([`median_spacing`]).
    pub spacing_mm: f64,
}

/// What one iteration did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IterationReport {
    /// 1-based iteration number.
    pub iteration: usize,
    /// RMSE of the accepted correspondences before this update, mm.
    pub rmse_mm: f64,
    /// Accepted correspondences.
    pub inliers: usize,
    /// Rejection distance used, mm.
    pub max_distance_mm: f64,
    /// Largest motion of the model's bounding box corners by this update, mm.
    pub motion_mm: f64,
}

/// The result of a registration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Registration {
    /// The registered pose: CAD frame to robot frame.
    #[serde(serialize_with = "serialize_affine")]
    pub robot_from_cad: DAffine3,
    /// The pose it started from.
    #[serde(serialize_with = "serialize_affine")]
    pub initial: DAffine3,
    /// Iterations run.
    pub iterations: usize,
    /// Whether the update fell below the tolerance before the iteration limit.
    pub converged: bool,
    /// One report per iteration.
    pub history: Vec<IterationReport>,
    /// The metric used.
    pub method: IcpMethod,
    /// The correspondence direction used.
    pub matching: Matching,
    /// Eigenvalues of the last point-to-plane normal equations (rotations scaled by the part's
    /// radius so all six are in mm² per point), ascending; how well each direction is pinned.
    pub constraint_eigenvalues: [f64; 6],
    /// The least constrained direction: (rotation axis scaled by radius, translation), unit.
    pub weakest_direction: [f64; 6],
}

fn serialize_affine<S: serde::Serializer>(
    m: &DAffine3,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    crate::job::row_major(&glam::DMat4::from(*m)).serialize(s)
}

/// An ICP run in progress.
pub struct Icp<'a> {
    model: &'a Surface,
    model_index: PointIndex,
    scan: ScanView<'a>,
    /// Scan points taking part (indices into the scan), for scan-to-CAD matching.
    subset: Vec<u32>,
    config: IcpConfig,
    robot_from_cad: DAffine3,
    initial: DAffine3,
    max_distance_mm: f64,
    model_spacing_mm: f64,
    scan_spacing_mm: f64,
    corners_in_cad: [DVec3; 8],
    radius_mm: f64,
    history: Vec<IterationReport>,
    converged: bool,
    eigen: ([f64; 6], [f64; 6]),
    /// Each model sample's nearest other samples, for walking to a scan point's new nearest
    /// sample from its last one (scan-to-CAD matching), each row built when first walked.
    model_graph: SampleGraph,
    /// The nearest model sample of each subset point at the last iteration (u32::MAX: none).
    last_nearest: Vec<u32>,
}

/// Neighbours per model sample in the walking graph.
const GRAPH_NEIGHBOURS: usize = 8;

/// The model samples' nearest neighbours, a row per sample, each built on its first visit:
/// the walks of at most `max_points` scan points visit a small part of a large model (at 1.18M
/// samples, building every row was a fifth of the ICP's time).
#[derive(Default)]
struct SampleGraph {
    /// Row `i`: the `GRAPH_NEIGHBOURS` samples nearest sample `i` (padded with `i`); valid
    /// once `built` has bit `i`. Zeroed memory, so rows never visited cost no page.
    rows: Vec<[u32; GRAPH_NEIGHBOURS]>,
    built: Vec<u64>,
}

impl SampleGraph {
    fn new(samples: usize) -> SampleGraph {
        SampleGraph {
            rows: vec![[0; GRAPH_NEIGHBOURS]; samples],
            built: vec![0; samples.div_ceil(64)],
        }
    }

    fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Sample `i`'s neighbours, from `index` over `points` on the first call.
    fn row(&mut self, i: usize, index: &PointIndex, points: &[Vec3]) -> [u32; GRAPH_NEIGHBOURS] {
        let (word, bit) = (i / 64, 1u64 << (i % 64));
        if self.built[word] & bit == 0 {
            let mut row = [i as u32; GRAPH_NEIGHBOURS];
            let near = index.k_nearest(points[i], GRAPH_NEIGHBOURS + 1);
            for (slot, (j, _)) in row
                .iter_mut()
                .zip(near.into_iter().filter(|(j, _)| *j != i))
            {
                *slot = j as u32;
            }
            self.rows[i] = row;
            self.built[word] |= bit;
        }
        self.rows[i]
    }
}

/// cos 45°: correspondences whose normals differ more are rejected.
const NORMAL_AGREEMENT: f64 = std::f64::consts::FRAC_1_SQRT_2;

impl<'a> Icp<'a> {
    /// Prepares a run from `robot_from_cad` (the initial pose).
    ///
    /// Errors when the visible model or the scan is too small to register.
    pub fn new(
        model: &'a Surface,
        scan: ScanView<'a>,
        robot_from_cad: DAffine3,
        config: &IcpConfig,
    ) -> Result<Icp<'a>> {
        if model.len() < 10 {
            return Err(Error::Registration(RegistrationFailure::TooFewVisible {
                visible: model.len(),
            }));
        }
        if scan.points.len() < 10 {
            return Err(Error::Registration(RegistrationFailure::TooFewScanPoints {
                points: scan.points.len(),
            }));
        }
        let model_index = PointIndex::new(&model.points);
        let aabb = Aabb::from_points(model.points.iter().map(|p| p.as_dvec3())).ok_or(
            Error::Registration(RegistrationFailure::TooFewVisible { visible: 0 }),
        )?;
        let corners_in_cad = aabb.corners();
        let subset = subsample(scan.points.len(), config.max_points, 0x1c9);
        let model_spacing_mm = median_spacing(&model.points, &model_index);
        let scan_spacing_mm = scan.spacing_mm;
        Ok(Icp {
            model,
            model_index,
            scan,
            subset,
            config: *config,
            robot_from_cad,
            initial: robot_from_cad,
            max_distance_mm: config.max_correspondence_mm,
            model_spacing_mm,
            scan_spacing_mm,
            corners_in_cad,
            radius_mm: (aabb.diagonal() * 0.5).max(1.0),
            history: Vec::new(),
            converged: false,
            eigen: ([0.0; 6], [0.0; 6]),
            model_graph: SampleGraph::default(),
            last_nearest: Vec::new(),
        })
    }

    /// The current pose.
    pub fn robot_from_cad(&self) -> DAffine3 {
        self.robot_from_cad
    }

    /// Whether the run is over (converged or at the iteration limit).
    pub fn is_done(&self) -> bool {
        self.converged || self.history.len() >= self.config.max_iterations
    }

    /// Runs one iteration. Errors when too few correspondences are left (the scan and the
    /// visible CAD do not overlap at this pose).
    pub fn step(&mut self) -> Result<IterationReport> {
        let pairs = self.correspondences();
        let needed = 12;
        if pairs.len() < needed {
            return Err(Error::Registration(RegistrationFailure::TooFewPairs {
                pairs: pairs.len(),
                window_mm: self.max_distance_mm,
            }));
        }
        let rmse_mm = (pairs.iter().map(|p| p.residual * p.residual).sum::<f64>()
            / pairs.len() as f64)
            .sqrt();
        let update = match self.config.method {
            IcpMethod::PointToPlane => self.solve_point_to_plane(&pairs),
            IcpMethod::PointToPoint => self.solve_point_to_point(&pairs),
        }
        .ok_or(Error::Registration(RegistrationFailure::Underdetermined))?;
        let motion_mm = self
            .corners_in_cad
            .iter()
            .map(|c| {
                let p = self.robot_from_cad.transform_point3(*c);
                (update.transform_point3(p) - p).length()
            })
            .fold(0.0, f64::max);
        self.robot_from_cad = update * self.robot_from_cad;
        // Re-orthonormalise against drift.
        let q = DQuat::from_mat3(&self.robot_from_cad.matrix3).normalize();
        self.robot_from_cad.matrix3 = DMat3::from_quat(q);

        let report = IterationReport {
            iteration: self.history.len() + 1,
            rmse_mm,
            inliers: pairs.len(),
            max_distance_mm: self.max_distance_mm,
            motion_mm,
        };
        self.history.push(report);

        // Shrink the rejection distance with the fit: towards 3 robust sigmas of the residuals,
        // but at most halving per iteration and, while the motion keeps shrinking, never below 100
        // times the last motion, so a
        // direction that converges slowly (held by a minority of points, such as a rib's face
        // pinning the slide along a weld) keeps its correspondences until it has converged.
        let mut abs: Vec<f64> = pairs.iter().map(|p| p.residual.abs()).collect();
        let mid = abs.len() / 2;
        let median = *abs.select_nth_unstable_by(mid, f64::total_cmp).1;
        // Only a run that is still converging (its motion shrinking) holds the window open; one
        // that oscillates between two sets of correspondences has it halved.
        let converging = self
            .history
            .iter()
            .rev()
            .nth(1)
            .is_some_and(|previous| motion_mm < 0.99 * previous.motion_mm);
        let hold = if converging { 100.0 * motion_mm } else { 0.0 };
        let next = (3.0 * 1.4826 * median)
            .max(0.5 * self.max_distance_mm)
            .max(hold)
            .max(self.config.min_correspondence_mm)
            .min(self.max_distance_mm);
        let settled = next >= self.max_distance_mm * 0.99;
        self.max_distance_mm = next;
        if motion_mm < self.config.tolerance_mm && settled {
            self.converged = true;
        }
        Ok(report)
    }

    /// Finishes the run.
    pub fn finish(self) -> Registration {
        Registration {
            robot_from_cad: self.robot_from_cad,
            initial: self.initial,
            iterations: self.history.len(),
            converged: self.converged,
            history: self.history,
            method: self.config.method,
            matching: self.config.matching,
            constraint_eigenvalues: self.eigen.0,
            weakest_direction: self.eigen.1,
        }
    }

    /// The nearest model sample to `q` (CAD frame): by walking the sample graph from `start`
    /// when the fit moved little since the last iteration (the nearest sample is then the last
    /// one or one of its neighbours), else from the k-d tree.
    fn nearest_model(&self, graph: &mut SampleGraph, q: Vec3, start: u32) -> Option<(usize, f32)> {
        if start == u32::MAX || graph.is_empty() {
            return self.model_index.nearest(q);
        }
        let points = &self.model.points;
        let mut best = start as usize;
        let mut best_d = points[best].distance_squared(q);
        for _step in 0..64 {
            let here = best;
            for k in graph.row(here, &self.model_index, points) {
                let d = points[k as usize].distance_squared(q);
                if d < best_d {
                    best_d = d;
                    best = k as usize;
                }
            }
            if best == here {
                break;
            }
        }
        Some((best, best_d.sqrt()))
    }

    fn correspondences(&mut self) -> Vec<Pair> {
        // Walk from the last nearest samples once the fit moves by less than a sample spacing.
        let walk = self
            .history
            .last()
            .is_some_and(|h| h.motion_mm < 0.5 * self.model_spacing_mm);
        if walk && self.model_graph.is_empty() && self.config.matching == Matching::ScanToCad {
            self.model_graph = SampleGraph::new(self.model.points.len());
        }
        if self.last_nearest.len() != self.subset.len() || !walk {
            self.last_nearest = vec![u32::MAX; self.subset.len()];
        }
        let t = self.robot_from_cad;
        let r = t.matrix3;
        let cad_from_robot = t.inverse();
        let d_max = self.max_distance_mm;
        let mut out = Vec::with_capacity(self.subset.len());
        match self.config.matching {
            Matching::ScanToCad => {
                let slack = 2.0 * self.model_spacing_mm;
                let mut last = std::mem::take(&mut self.last_nearest);
                let mut graph = std::mem::take(&mut self.model_graph);
                for (slot, &i) in self.subset.iter().enumerate() {
                    let s = self.scan.points[i as usize].as_dvec3();
                    let s_cad = cad_from_robot.transform_point3(s);
                    let Some((j, dist)) =
                        self.nearest_model(&mut graph, s_cad.as_vec3(), last[slot])
                    else {
                        continue;
                    };
                    last[slot] = j as u32;
                    if dist as f64 > d_max + slack {
                        continue;
                    }
                    let m = self.model.points[j].as_dvec3();
                    let n_cad = self.model.normals[j].as_dvec3();
                    let residual = (s_cad - m).dot(n_cad);
                    if residual.abs() > d_max {
                        continue;
                    }
                    let n = r * n_cad;
                    let ns = self.scan.normals[i as usize].as_dvec3();
                    if ns != DVec3::ZERO && ns.dot(n).abs() < NORMAL_AGREEMENT {
                        continue;
                    }
                    // Model point: the foot of the scan point on the sample's plane.
                    out.push(Pair {
                        model: s - n * residual,
                        data: s,
                        normal: n,
                        residual,
                    });
                }
                self.last_nearest = last;
                self.model_graph = graph;
            }
            Matching::CadToScan => {
                for (j, m) in self.model.points.iter().enumerate() {
                    let p = t.transform_point3(m.as_dvec3());
                    let Some((i, dist)) = self.scan.index.nearest(p.as_vec3()) else {
                        continue;
                    };
                    if dist as f64 > d_max + self.scan_spacing_mm {
                        continue;
                    }
                    let q = self.scan.points[i].as_dvec3();
                    let n_model = r * self.model.normals[j].as_dvec3();
                    let ns = self.scan.normals[i].as_dvec3();
                    let normal = if ns != DVec3::ZERO {
                        if ns.dot(n_model).abs() < NORMAL_AGREEMENT {
                            continue;
                        }
                        ns
                    } else {
                        n_model
                    };
                    let residual = match self.config.method {
                        IcpMethod::PointToPlane => (p - q).dot(normal),
                        IcpMethod::PointToPoint => dist as f64,
                    };
                    if residual.abs() > d_max {
                        continue;
                    }
                    out.push(Pair {
                        model: p,
                        data: q,
                        normal,
                        residual,
                    });
                }
            }
        }
        out
    }

    fn solve_point_to_plane(&mut self, pairs: &[Pair]) -> Option<DAffine3> {
        let centroid = pairs.iter().map(|p| p.model).sum::<DVec3>() / pairs.len() as f64;
        let mut a = [[0.0; 6]; 6];
        let mut b = [0.0; 6];
        for p in pairs {
            let arm = p.model - centroid;
            let j = arm.cross(p.normal);
            let row = [j.x, j.y, j.z, p.normal.x, p.normal.y, p.normal.z];
            let r = (p.model - p.data).dot(p.normal);
            for u in 0..6 {
                for v in u..6 {
                    a[u][v] += row[u] * row[v];
                }
                b[u] -= row[u] * r;
            }
        }
        self.eigen = scaled_eigen(&a, self.radius_mm, pairs.len());
        // A whisper of damping keeps an unconstrained direction from exploding; detection of such
        // directions is done from `constraint_eigenvalues`.
        let trace: f64 = (0..6).map(|i| a[i][i]).sum();
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += 1e-9 * trace;
        }
        let x = solve_spd(&a, &b)?;
        let omega = DVec3::new(x[0], x[1], x[2]);
        let t = DVec3::new(x[3], x[4], x[5]);
        let rot = DMat3::from_quat(DQuat::from_scaled_axis(omega));
        Some(DAffine3::from_mat3_translation(
            rot,
            centroid - rot * centroid + t,
        ))
    }

    fn solve_point_to_point(&mut self, pairs: &[Pair]) -> Option<DAffine3> {
        let mut acc = RigidAccumulator::default();
        for p in pairs {
            acc.add(p.model, p.data, 1.0);
        }
        acc.solve()
    }
}

/// One correspondence in the robot frame: move `model` onto `data`.
#[derive(Debug, Clone, Copy)]
struct Pair {
    model: DVec3,
    data: DVec3,
    normal: DVec3,
    residual: f64,
}

fn scaled_eigen(a: &[[f64; 6]; 6], radius: f64, n: usize) -> ([f64; 6], [f64; 6]) {
    // Rotation unknowns are radians; scale them by the radius so eigenvalues compare in mm².
    let mut s = *a;
    let scale = [1.0 / radius, 1.0 / radius, 1.0 / radius, 1.0, 1.0, 1.0];
    for (u, row) in s.iter_mut().enumerate() {
        for (v, cell) in row.iter_mut().enumerate() {
            *cell *= scale[u] * scale[v] / n.max(1) as f64;
        }
    }
    let (values, vectors) = sym_eigen(&s);
    (values, vectors[0])
}

/// `max` indices out of `0..len`, spread at random (all of them when `len <= max`), sorted.
fn subsample(len: usize, max: usize, seed: u64) -> Vec<u32> {
    if len <= max {
        return (0..len as u32).collect();
    }
    let mut rng = Rng::new(seed);
    let mut all: Vec<u32> = (0..len as u32).collect();
    for i in 0..max {
        let j = i + rng.below(len - i);
        all.swap(i, j);
    }
    all.truncate(max);
    all.sort_unstable();
    all
}

/// Runs ICP to the end. `progress` sees every iteration and returns `false` to cancel.
pub fn register(
    model: &Surface,
    scan: ScanView<'_>,
    robot_from_cad: DAffine3,
    config: &IcpConfig,
    mut progress: impl FnMut(&IterationReport) -> bool,
) -> Result<Registration> {
    let mut icp = Icp::new(model, scan, robot_from_cad, config)?;
    while !icp.is_done() {
        let report = icp.step()?;
        if !progress(&report) {
            return Err(Error::Cancelled);
        }
    }
    Ok(icp.finish())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::Config;
    use crate::plan::{Cad, NoHooks, Pipeline, Scan};
    use crate::sample::{self, ScanNoise, TJointParams};

    /// Seeded property test: random rigid transforms of the visible CAD are recovered by ICP,
    /// on noise-free scans (to 0.01 mm at the part's corners) and noisy ones (to 0.05 mm), in
    /// both matching directions.
    #[test]
    fn random_rigid_transforms_are_recovered() {
        let cad = Cad::from_mesh(
            sample::t_joint(&TJointParams::default()),
            "t.stl",
            String::new(),
        )
        .unwrap();
        let view = sample::sample_job(1).job.view.unwrap();
        let config = Config::default();
        let visible = Pipeline::new(&config)
            .visibility(&cad, &view, DAffine3::IDENTITY, None, &mut NoHooks)
            .unwrap()
            .surface;
        let corners = cad.aabb.corners();
        let mut rng = Rng::new(99);
        for case in 0..12u64 {
            let deg = rng.uniform(0.5, 6.0);
            let mm = rng.uniform(0.5, 10.0);
            let truth = sample::misplacement(deg, mm, 1000 + case);
            let noisy = case % 2 == 1;
            let noise = if noisy {
                ScanNoise::default()
            } else {
                ScanNoise::none()
            };
            let points = sample::simulate_scan(
                &cad.mesh.transformed(&truth),
                &sample::sample_scanner(),
                &noise,
                case,
                false,
            )
            .positions;
            let scan = Scan::from_mesh(
                crate::mesh::Mesh::from_points(points),
                "s.ply",
                String::new(),
            );
            for matching in [Matching::ScanToCad, Matching::CadToScan] {
                let mut icp = config.icp;
                icp.matching = matching;
                let reg =
                    register(&visible, scan.view(), DAffine3::IDENTITY, &icp, |_| true).unwrap();
                let d = reg.robot_from_cad * truth.inverse();
                let angle_deg = DQuat::from_mat3(&d.matrix3).to_axis_angle().1.to_degrees();
                let offset_mm = d.translation.length();
                // Worst displacement of the part's corners, mm.
                let worst = corners
                    .iter()
                    .map(|c| {
                        (reg.robot_from_cad.transform_point3(*c) - truth.transform_point3(*c))
                            .length()
                    })
                    .fold(0.0, f64::max);
                // Noise-free, what remains is f32 storage and edge samples on the neighbouring
                // face; CAD-to-scan also pulls the CAD samples beyond the partial scan's borders.
                let limit = match (noisy, matching) {
                    (false, Matching::ScanToCad) => 0.01,
                    _ => 0.05,
                };
                assert!(
                    worst < limit,
                    "case {case} ({deg:.2} deg, {mm:.2} mm, {matching:?}, noisy {noisy}): off by {worst:.5} mm at a corner ({angle_deg:.5} deg, {offset_mm:.5} mm)"
                );
                assert!(reg.converged, "case {case} {matching:?} did not converge");
            }
        }
    }
}
