//! The wasm side of `make bench`, a crate of its own (`weldpath-bench-wasm`, never part of the
//! shipped module): the stages that `crate/benches/pipeline.rs` times natively, run on the same
//! case files in the browser and timed with `performance.now()`. The cases (file names, sizes,
//! truth, ICP settings, clicks and view, helpers) are `crate/benches/cases.rs`, which both
//! benches include; only weldpath's public API is used. Built for wasm32 by
//! `make bench-wasm-pkg` (target/pkg-bench) and driven by `crate/benches/wasm_bench.mjs`;
//! natively the crate is empty.
//!
//! One [`Bench`] handle holds the case files' bytes (as the page's `Uint8Array`s, outside wasm
//! memory) and what the stages share (the CADs, the depth buffer, the control points). Each
//! method runs one group of measurements and returns a JSON text `{"<key>": {"median_ms": ..,
//! "min_ms": .., "reps": .., ...}, ...}` with the native bench's keys:
//! - [`Bench::cad`]: `parse_stl_{coarse,fine}`, `index_bvh_fine`, `pick_fine`,
//!   `render_{fine,coarse}`, `visibility_1m`, `visible_cad_fine`;
//! - [`Bench::scan`]: `parse_ply_*`, `index_kd_*`, `scan_load_*`, the ICP variants, `translate_*`;
//! - [`Bench::plan`]: `plan_{coarse,fine}_*`, the whole plan from the files' bytes;
//! - [`Bench::scanner`]: `scanner_reconstruct_1280x1024`, `scanner_png_1280x1024`.
//!
//! "Reading a file" is copying its bytes from the JS `Uint8Array` into wasm memory (what the app's
//! worker does with a dropped file), inside the timed region as `std::fs::read` is natively.
//! Repetitions follow pipeline.rs: a first run (kept when over 0.5 s, else a warm-up), then 15
//! runs under 50 ms, 9 under 0.5 s, 5 under 3 s, 3 under 20 s, one over; median and minimum.
//! A run under 1 ms is timed as a batch of runs lasting about 1 ms (the mean of the batch is one
//! repetition), as the browser's clock has a resolution of 5 µs (100 µs when the page is not
//! cross-origin isolated).
#![cfg(target_arch = "wasm32")]

// The cases, shared with the native bench.
#[path = "../../cases.rs"]
mod cases;

use glam::{DAffine3, DVec3};
use js_sys::Uint8Array;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;

use cases::{
    cad_file, icp_cap, icp_config, median, merge, plan_steps, pose_error, read_surface, round,
    scan_file, visible_file, Scene, Stripes, CADS, CLICKS_FILE, SIZES, STRIPE_FILE, VARIANTS,
    VIEW_FILE,
};
use weldpath::io::{self, Units};
use weldpath::job::{Click, Config, Matching, View};
use weldpath::mesh::Mesh;
use weldpath::plan::{self, Cad, Scan};
use weldpath::registration::{Icp, Registration};
use weldpath::scanner;
use weldpath::seam::{fit_real_seam, SeamFinder, SeamPoint, SeamSettings};
use weldpath::spatial::{MeshIndex, PointIndex};
use weldpath::tagging::ControlPoint;
use weldpath::visibility::{self, DepthBuffer};

/// Shortest timed stretch: faster runs are batched up to this (the clock's resolution).
const MIN_BATCH_MS: f64 = 1.0;

fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// `size` is one of the cases' scan sizes.
fn known_size(size: &str) -> Result<(), JsError> {
    if SIZES.iter().any(|(s, _)| *s == size) {
        Ok(())
    } else {
        let sizes: Vec<&str> = SIZES.iter().map(|(s, _)| *s).collect();
        Err(JsError::new(&format!(
            "no scan size {size} in the cases (they are {})",
            sizes.join(", ")
        )))
    }
}

/// Median, minimum and count of repeated runs.
#[derive(Debug, Clone, Copy)]
struct Stat {
    median_ms: f64,
    min_ms: f64,
    reps: usize,
    batch: usize,
}

impl Stat {
    fn of(mut times: Vec<f64>, batch: usize) -> Stat {
        let min_ms = times.iter().copied().fold(f64::INFINITY, f64::min);
        Stat {
            median_ms: median(&mut times),
            min_ms,
            reps: times.len(),
            batch,
        }
    }

    /// The JSON entry: the statistics, then `extra`'s fields.
    fn json(&self, extra: Value) -> Value {
        let number = |x: f64| {
            if x.is_finite() {
                json!(round(x, 6))
            } else {
                Value::Null
            }
        };
        let mut m = Map::new();
        m.insert("median_ms".into(), number(self.median_ms));
        m.insert("min_ms".into(), number(self.min_ms));
        m.insert("reps".into(), json!(self.reps));
        if self.batch > 1 {
            m.insert("batch".into(), json!(self.batch));
        }
        if let Value::Object(e) = extra {
            m.extend(e);
        }
        Value::Object(m)
    }
}

/// `performance.now()` of the global scope (a window or a worker).
struct Clock {
    performance: web_sys::Performance,
}

impl Clock {
    fn new() -> Result<Clock, JsError> {
        let performance =
            js_sys::Reflect::get(&js_sys::global(), &JsValue::from_str("performance"))
                .ok()
                .and_then(|p| p.dyn_into::<web_sys::Performance>().ok())
                .ok_or_else(|| JsError::new("this global scope has no performance clock"))?;
        Ok(Clock { performance })
    }

    fn now(&self) -> f64 {
        self.performance.now()
    }

    /// Times `run(setup())` (the setup is not timed) with the repetition rule of the module
    /// docs; returns the statistics and the last output.
    fn time_with<S, T>(
        &self,
        quick: bool,
        mut setup: impl FnMut() -> S,
        mut run: impl FnMut(S) -> T,
    ) -> (Stat, T) {
        let input = setup();
        let t = self.now();
        let mut out = run(input);
        let first = self.now() - t;
        let n = cases::reps(first, quick);
        let batch = if first < MIN_BATCH_MS && !quick {
            ((MIN_BATCH_MS / first.max(1e-4)).ceil() as usize).clamp(1, 10_000)
        } else {
            1
        };
        let mut times = Vec::with_capacity(n);
        if cases::keep_first(first, quick) {
            times.push(first);
        }
        while times.len() < n {
            let inputs: Vec<S> = (0..batch).map(|_| setup()).collect();
            let mut outs = Vec::with_capacity(batch);
            drop(out);
            let t = self.now();
            for input in inputs {
                outs.push(run(input));
            }
            times.push((self.now() - t) / batch as f64);
            let last = outs.pop();
            drop(outs);
            match last {
                Some(o) => out = o,
                // `batch` is at least 1: unreachable, but a fresh run is a safe answer.
                None => out = run(setup()),
            }
        }
        (Stat::of(times, batch), out)
    }

    fn time<T>(&self, quick: bool, mut run: impl FnMut() -> T) -> (Stat, T) {
        self.time_with(quick, || (), |()| run())
    }
}

/// `seam_fit_<size>`: the followed seam's points (CAD frame) found on `scan` at
/// `robot_from_cad`, with the worst distance of a found point to the real toe line (at `truth`).
fn seam_fit(
    clock: &Clock,
    quick: bool,
    scan: &Scan,
    seam: &[SeamPoint],
    robot_from_cad: &DAffine3,
    truth: &DAffine3,
    size: &str,
) -> (String, Value) {
    let radius_mm = Config::default().seams.fit_radius_mm;
    let expected: Vec<SeamPoint> = seam.iter().map(|p| p.transformed(robot_from_cad)).collect();
    let (stat, fits) = clock.time(quick, || {
        expected
            .iter()
            .filter_map(|e| fit_real_seam(scan.view(), e, radius_mm).ok())
            .collect::<Vec<_>>()
    });
    let (o, d) = (
        truth.transform_point3(DVec3::new(0.0, cases::SEAM_TOE_Y_MM, 10.0)),
        truth.transform_vector3(DVec3::X),
    );
    let worst = fits
        .iter()
        .map(|f| (f.point - o).reject_from_normalized(d).length())
        .fold(0.0, f64::max);
    (
        format!("seam_fit_{size}"),
        stat.json(json!({"points": expected.len(), "found": fits.len(),
                         "fit_radius_mm": radius_mm, "worst_mm": round(worst, 4)})),
    )
}

/// What [`Bench::cad`] leaves for the scan and plan measurements.
struct Shared {
    control: Vec<ControlPoint>,
    /// The +y bead's toe followed on the fine CAD (CAD frame), 2,001 points.
    seam: Vec<SeamPoint>,
}

/// The bench handle: the case files and the state the measurements share.
#[wasm_bindgen]
pub struct Bench {
    clock: Clock,
    quick: bool,
    files: BTreeMap<String, Uint8Array>,
    /// The coarse CAD (the scanner cases' part).
    coarse: Mesh,
    clicks: Vec<Click>,
    view: View,
    truth: DAffine3,
    corners: [DVec3; 8],
    shared: Option<Shared>,
}

#[wasm_bindgen]
impl Bench {
    /// A bench; `quick` runs every measurement once (a smoke test of the harness, not a
    /// measurement).
    #[wasm_bindgen(constructor)]
    pub fn new(quick: bool) -> Result<Bench, JsError> {
        let Scene {
            coarse,
            clicks,
            view,
            truth,
            corners,
        } = cases::scene().map_err(|e| JsError::new(&e))?;
        Ok(Bench {
            clock: Clock::new()?,
            quick,
            files: BTreeMap::new(),
            coarse,
            clicks,
            view,
            truth,
            corners,
            shared: None,
        })
    }

    /// Keeps a case file's bytes under `name` (its name in `bench-output/cases/`, e.g.
    /// `cad_fine.stl`). The bytes stay in JS memory until a measurement copies them in.
    #[wasm_bindgen(js_name = addFile)]
    pub fn add_file(&mut self, name: String, bytes: Uint8Array) {
        self.files.insert(name, bytes);
    }

    /// Forgets a case file.
    #[wasm_bindgen(js_name = dropFile)]
    pub fn drop_file(&mut self, name: &str) {
        self.files.remove(name);
    }

    fn file(&self, name: &str) -> Result<&Uint8Array, JsError> {
        self.files
            .get(name)
            .ok_or_else(|| JsError::new(&format!("the bench was not given {name}")))
    }

    /// The CAD stages on `cad_coarse.stl` and `cad_fine.stl`: parsing, the BVH build, a pick,
    /// rendering, visibility of 1M samples and the plan's visible samples. Returns the results'
    /// JSON text.
    pub fn cad(&mut self) -> Result<String, JsError> {
        let (clock, quick) = (&self.clock, self.quick);
        let mut out = Map::new();
        let mut meshes = Vec::new();
        for name in CADS {
            let file = cad_file(name);
            let bytes = self.file(&file)?;
            let mut failure = None;
            let (stat, mesh) = clock.time(quick, || {
                let data = bytes.to_vec();
                io::read_cad(&data, &file, Units::Mm).unwrap_or_else(|e| {
                    failure = Some(e.to_string());
                    Mesh::default()
                })
            });
            if let Some(e) = failure {
                return Err(JsError::new(&e));
            }
            out.insert(
                format!("parse_stl_{name}"),
                stat.json(
                    json!({"file_bytes": bytes.length(), "triangles": mesh.triangles.len(),
                                 "vertices": mesh.positions.len()}),
                ),
            );
            meshes.push(mesh);
        }
        let fine_mesh = meshes.pop().unwrap_or_default();
        let coarse_mesh = meshes.pop().unwrap_or_default();

        let (stat, index) = clock.time(quick, || MeshIndex::new(&fine_mesh));
        out.insert(
            "index_bvh_fine".into(),
            stat.json(json!({"triangles": index.len()})),
        );
        drop(index);
        let cad_fine =
            Cad::from_mesh(fine_mesh, &cad_file("fine"), String::new()).map_err(js_error)?;
        let cad_coarse =
            Cad::from_mesh(coarse_mesh, &cad_file("coarse"), String::new()).map_err(js_error)?;

        // The sample job's five clicks, in batches (one pick is under the clock's resolution).
        let rays: Vec<(DVec3, DVec3)> = self
            .clicks
            .iter()
            .map(|c| (c.origin(), c.direction().normalize()))
            .collect();
        let (batches, rounds) = if quick { (1, 20) } else { (20, 100) };
        let mut times = Vec::with_capacity(batches);
        let mut hits = 0;
        for _ in 0..batches {
            let t = clock.now();
            for _ in 0..rounds {
                for (o, d) in &rays {
                    hits += usize::from(
                        cad_fine
                            .index
                            .cast_ray(&cad_fine.mesh, *o, *d, f64::MAX)
                            .is_some(),
                    );
                }
            }
            times.push((clock.now() - t) / (rounds * rays.len()) as f64);
        }
        if hits != batches * rounds * rays.len() {
            return Err(JsError::new("a sample click missed the fine CAD"));
        }
        out.insert(
            "pick_fine".into(),
            Stat::of(times, rounds * rays.len())
                .json(json!({"triangles": cad_fine.index.len(), "picks": hits})),
        );

        let view = &self.view;
        let (stat, depth_fine): (Stat, DepthBuffer) = clock.time(quick, || {
            plan::render_cad(&cad_fine, view, &DAffine3::IDENTITY)
        });
        out.insert(
            "render_fine".into(),
            stat.json(json!({"triangles": cad_fine.mesh.triangles.len(),
                             "width": view.width, "height": view.height})),
        );
        let (stat, _) = clock.time(quick, || {
            plan::render_cad(&cad_coarse, view, &DAffine3::IDENTITY)
        });
        out.insert("render_coarse".into(), stat.json(json!({})));

        let samples = visibility::sample_surface(&cad_fine.mesh, 1_000_000, 77);
        let clip = view.clip_from_robot();
        let config = Config::default();
        let tolerance = config.visibility.tolerance_mm;
        let (stat, vis) = clock.time(quick, || {
            visibility::visible(&depth_fine, &clip, &samples.points, tolerance)
        });
        let seen = vis.iter().filter(|v| **v).count();
        out.insert(
            "visibility_1m".into(),
            stat.json(json!({"samples": samples.len(), "visible": seen})),
        );
        drop(samples);
        let (stat, surface) = clock.time(quick, || {
            plan::visible_cad(&cad_fine, &depth_fine, &clip, &DAffine3::IDENTITY, &config)
        });
        out.insert(
            "visible_cad_fine".into(),
            stat.json(json!({"samples": surface.len()})),
        );

        let control = plan::Pipeline::new(&config)
            .tag(&cad_fine, &self.clicks, CLICKS_FILE, &mut plan::NoHooks)
            .map_err(js_error)?;
        // Seams: the +y bead's toe over 200 mm at 0.1 mm steps (as the native bench).
        let settings = SeamSettings {
            step_mm: cases::SEAM_STEP_MM,
            ..SeamSettings::default()
        };
        let finder = SeamFinder::new(&cad_fine.mesh, &cad_fine.index, settings);
        let [from, to] = cases::SEAM_ENDS_MM.map(DVec3::from_array);
        let mut failure = None;
        let (stat, seam) = clock.time(quick, || {
            finder.follow_edge(from, to, 20.0).map_or_else(
                |e| {
                    failure = Some(e.to_string());
                    Vec::new()
                },
                |s| s.points,
            )
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        out.insert(
            "seam_follow_fine".into(),
            stat.json(json!({"points": seam.len()})),
        );
        self.shared = Some(Shared { control, seam });
        Ok(Value::Object(out).to_string())
    }

    /// The scan stages on `scan_<size>.ply` and `visible_<size>.ply` (size `20k`, `100k` or `1m`):
    /// parsing, the k-d tree, `Scan::from_mesh`, ICP point-to-plane and point-to-point
    /// (`scan_to_cad`, and `cad_to_scan` too when `cad_to_scan`), the translation of the five weld
    /// points. Needs [`Bench::cad`] first (the control points). Returns the results' JSON text.
    pub fn scan(&mut self, size: &str, cad_to_scan: bool) -> Result<String, JsError> {
        known_size(size)?;
        let (clock, quick) = (&self.clock, self.quick);
        let shared = self
            .shared
            .as_ref()
            .ok_or_else(|| JsError::new("run cad() before scan()"))?;
        let mut out = Map::new();
        let scan_file = scan_file(size);
        let bytes = self.file(&scan_file)?;
        let mut failure = None;
        let (stat, scan_mesh) = clock.time(quick, || {
            let data = bytes.to_vec();
            io::read_scan(&data, &scan_file, Units::Mm).unwrap_or_else(|e| {
                failure = Some(e.to_string());
                Mesh::default()
            })
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        out.insert(
            format!("parse_ply_{size}"),
            stat.json(json!({"file_bytes": bytes.length(), "points": scan_mesh.positions.len()})),
        );
        let (stat, index) = clock.time(quick, || PointIndex::new(&scan_mesh.positions));
        out.insert(
            format!("index_kd_{size}"),
            stat.json(json!({"points": index.len()})),
        );
        drop(index);

        let visible_file = visible_file(size);
        let data = self.file(&visible_file)?.to_vec();
        let surface = read_surface(&data, &visible_file).map_err(|e| JsError::new(&e))?;
        drop(data);

        let (stat, scan) = clock.time_with(
            quick,
            || scan_mesh.clone(),
            |mesh| Scan::from_mesh(mesh, "scan.ply", String::new()),
        );
        out.insert(
            format!("scan_load_{size}"),
            stat.json(
                json!({"points": scan_mesh.positions.len(), "working_points": scan.points.len(),
                             "spacing_mm": round(scan.spacing_mm, 4)}),
            ),
        );

        // The default `scan_to_cad` variants first, then `cad_to_scan` when asked.
        let variants = VARIANTS
            .iter()
            .filter(|v| v.2 == Matching::ScanToCad)
            .chain(
                VARIANTS
                    .iter()
                    .filter(|v| cad_to_scan && v.2 == Matching::CadToScan),
            );
        let mut default_reg: Option<Registration> = None;
        for &(name, method, matching) in variants {
            let config = icp_config(method, matching);
            let cap_ms = 1e3 * icp_cap(matching).as_secs_f64();
            let mut truncated = false;
            let mut failure = None;
            let (stat, reg) = clock.time(quick, || {
                let started = clock.now();
                let mut icp = match Icp::new(&surface, scan.view(), DAffine3::IDENTITY, &config) {
                    Ok(icp) => icp,
                    Err(e) => {
                        failure = Some(e.to_string());
                        return None;
                    }
                };
                while !icp.is_done() {
                    if let Err(e) = icp.step() {
                        failure = Some(e.to_string());
                        return None;
                    }
                    if clock.now() - started > cap_ms {
                        truncated = true;
                        break;
                    }
                }
                Some(icp.finish())
            });
            if let Some(e) = failure {
                return Err(JsError::new(&e));
            }
            let reg = reg.ok_or_else(|| JsError::new("the registration did not run"))?;
            let mut stat = stat;
            let mut extra = json!({
                "iterations": reg.iterations, "converged": reg.converged, "truncated": truncated,
                "per_iter_ms": round(stat.median_ms / reg.iterations.max(1) as f64, 4),
                "source_points": surface.len(), "target_points": scan_mesh.positions.len(),
                "method": method.name(), "threads": 1,
            });
            if truncated {
                extra["measured_ms"] = json!(round(stat.median_ms, 3));
                stat.median_ms = f64::NAN;
                stat.min_ms = f64::NAN;
            }
            let errors = pose_error(&reg.robot_from_cad, &self.truth, &self.corners);
            out.insert(format!("{name}_{size}"), stat.json(merge(extra, errors)));
            if name == "icp_p2pl" {
                default_reg = Some(reg);
            }
        }

        // The translation of the control points at the registered pose (evaluate's step 5).
        let reg = default_reg.ok_or_else(|| JsError::new("the default variant did not run"))?;
        let t = reg.robot_from_cad;
        let weld_truth: Vec<DVec3> = shared
            .control
            .iter()
            .map(|c| self.truth.transform_point3(c.p2))
            .collect();
        let (stat, moved) = clock.time(quick, || {
            shared
                .control
                .iter()
                .map(|c| weldpath::plan::move_onto_scan(&scan, c, &t, &Config::default()).ok())
                .collect::<Vec<_>>()
        });
        let worst = moved
            .iter()
            .zip(&weld_truth)
            .map(|(m, w)| {
                m.as_ref()
                    .map_or(f64::INFINITY, |m| (m.point - *w).length())
            })
            .fold(0.0, f64::max);
        out.insert(
            format!("translate_{size}"),
            stat.json(
                json!({"points": shared.control.len(), "worst_weld_err_mm": round(worst, 5)}),
            ),
        );
        let (key, value) = seam_fit(clock, quick, &scan, &shared.seam, &t, &self.truth, size);
        out.insert(key, value);
        Ok(Value::Object(out).to_string())
    }

    /// `seam_fit_<size>` alone (what [`Bench::scan`] ends with): the scan parsed and prepared,
    /// registered once by the default ICP (not timed), then the 2,001 points of the seam
    /// followed by [`Bench::cad`] found on it at the registered pose. Returns the results' JSON
    /// text.
    #[wasm_bindgen(js_name = seamFit)]
    pub fn seam_fit_only(&mut self, size: &str) -> Result<String, JsError> {
        known_size(size)?;
        let shared = self
            .shared
            .as_ref()
            .ok_or_else(|| JsError::new("run cad() before seamFit()"))?;
        let scan_file = scan_file(size);
        let mesh = io::read_scan(&self.file(&scan_file)?.to_vec(), &scan_file, Units::Mm)
            .map_err(js_error)?;
        let scan = Scan::from_mesh(mesh, &scan_file, String::new());
        let visible_file = visible_file(size);
        let data = self.file(&visible_file)?.to_vec();
        let surface = read_surface(&data, &visible_file).map_err(|e| JsError::new(&e))?;
        let (_, method, matching) = VARIANTS[0];
        let reg = weldpath::registration::register(
            &surface,
            scan.view(),
            DAffine3::IDENTITY,
            &icp_config(method, matching),
            |_| true,
        )
        .map_err(js_error)?;
        let (key, value) = seam_fit(
            &self.clock,
            self.quick,
            &scan,
            &shared.seam,
            &reg.robot_from_cad,
            &self.truth,
            size,
        );
        let mut out = Map::new();
        out.insert(key, value);
        Ok(Value::Object(out).to_string())
    }

    /// Automatic placement (issue 17), key `place_1m`: `placement::place` from no pose of the
    /// fine CAD (`cad_fine.stl`, parsed and indexed untimed) on the 100k-point scan of
    /// [`cases::PlacementCase`], default settings, with the check that it was placed right
    /// (every weld point and box corner within 0.1 mm of the truth). Returns the results' JSON
    /// text.
    pub fn placement(&mut self) -> Result<String, JsError> {
        use weldpath::placement::{self, PlacementConfig};
        let file = cad_file("fine");
        let bytes = self.file(&file)?.to_vec();
        let mesh = io::read_cad(&bytes, &file, Units::Mm).map_err(js_error)?;
        let cad = Cad::from_mesh(mesh, &file, String::new()).map_err(js_error)?;
        let case =
            cases::PlacementCase::new(&self.coarse, &self.clicks).map_err(|e| JsError::new(&e))?;
        let scan = Scan::from_mesh(case.scan.clone(), "scan_placement.ply", String::new());
        let config = Config::default();
        let pipeline = weldpath::plan::Pipeline::new(&config);
        let settings = PlacementConfig::default();
        let (stat, placed) = self.clock.time(self.quick, || {
            placement::place(
                &pipeline,
                &cad,
                &scan,
                &case.view,
                &case.welds_cad,
                &settings,
            )
        });
        let cases::PlacementVerdict {
            result,
            candidates,
            fitness,
            weld_mm,
            corner_mm,
            right,
        } = case.judge(&placed, &cad.mesh);
        let mut out = Map::new();
        out.insert(
            "place_1m".into(),
            stat.json(
                json!({"triangles": cad.mesh.triangles.len(), "scan_points": scan.points.len(),
                             "result": result, "candidates": candidates, "placed_right": right,
                             "weld_err_mm": round(weld_mm, 5), "corner_err_mm": round(corner_mm, 5),
                             "fitness": fitness.map(|f| round(f, 4)),
                             "seed": cases::PLACEMENT_SEED}),
            ),
        );
        Ok(Value::Object(out).to_string())
    }

    /// Robot IK with configuration selection (step 6): `robot::plan` over the 10,002 targets of
    /// [`cases::robot_case`] for each arm of [`cases::ROBOTS`] (`robot_ik_10k_abb_irb2600`,
    /// `robot_ik_10k_ur10e`), and writing every program language of the 2,000-point job
    /// ([`cases::ProgramsCase`], `programs_2000`). Returns the results' JSON text.
    pub fn robot(&mut self) -> Result<String, JsError> {
        let (clock, quick) = (&self.clock, self.quick);
        let mut out = Map::new();
        for name in cases::ROBOTS {
            let (cell, points) = cases::robot_case(name).map_err(|e| JsError::new(&e))?;
            let (stat, (plan, checks)) =
                clock.time(quick, || weldpath::robot::plan(&points, true, &cell));
            if !checks.is_empty() || plan.seams.first().and_then(|s| s.configuration).is_none() {
                return Err(JsError::new(&format!(
                    "the IK case of {name} is not solvable here: {checks:?}"
                )));
            }
            out.insert(
                cases::robot_key(name),
                stat.json(
                    json!({"targets": 3 * points.len(), "points": points.len(), "robot": name}),
                ),
            );
        }
        let case = cases::ProgramsCase::new().map_err(|e| JsError::new(&e))?;
        let mut failure = None;
        let (stat, bytes) = clock.time(quick, || {
            case.write_all().unwrap_or_else(|e| {
                failure = Some(e);
                0
            })
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        out.insert(
            "programs_2000".into(),
            stat.json(json!({"points": cases::PROGRAM_POINTS, "seams": 4, "bytes": bytes,
                             "note": "KRL + Fanuc + URScript + INFORM + RAPID, with joint solutions, base frame"})),
        );
        Ok(Value::Object(out).to_string())
    }

    /// Reading the scan `size` as binary PCD (`scan_<size>.pcd`, which the native bench writes
    /// beside the PLY): the bytes copied in and `io::read_scan`, key `parse_pcd_<size>`.
    /// Returns the results' JSON text.
    pub fn formats(&mut self, size: &str) -> Result<String, JsError> {
        known_size(size)?;
        let (clock, quick) = (&self.clock, self.quick);
        let file = cases::pcd_file(size);
        let bytes = self.file(&file)?;
        let mut failure = None;
        let (stat, mesh) = clock.time(quick, || {
            let data = bytes.to_vec();
            io::read_scan(&data, &file, Units::Mm).unwrap_or_else(|e| {
                failure = Some(e.to_string());
                Mesh::default()
            })
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        let mut out = Map::new();
        out.insert(
            format!("parse_pcd_{size}"),
            stat.json(json!({"file_bytes": bytes.length(), "points": mesh.positions.len()})),
        );
        Ok(Value::Object(out).to_string())
    }

    /// The whole plan of the 2,000-point seam job on the fine CAD and the scan `size`, from the
    /// files' bytes (`cad_fine.stl`, `scan_<size>.ply`, the job text of [`cases::seam_job`]) as
    /// the app's worker plans a job of seams ([`cases::plan_seam_job`]); key
    /// `plan_seams_fine_<size>`. The SHA-256 and `hash_ms` as in [`Bench::plan`]. Returns the
    /// results' JSON text.
    #[wasm_bindgen(js_name = planSeams)]
    pub fn plan_seams(
        &mut self,
        size: &str,
        cad_sha: Option<String>,
        scan_sha: Option<String>,
        hash_ms: Option<Vec<f64>>,
    ) -> Result<String, JsError> {
        known_size(size)?;
        let hash_ms = hash_ms.unwrap_or_default();
        let cad_hash_ms = hash_ms.first().copied().unwrap_or(0.0);
        let scan_hash_ms = hash_ms.get(1).copied().unwrap_or(0.0);
        let (clock, quick) = (&self.clock, self.quick);
        let cad_file = cad_file("fine");
        let scan_file = scan_file(size);
        let cad_js = self.file(&cad_file)?;
        let scan_js = self.file(&scan_file)?;
        let job_text = cases::seam_job(&self.view).map_err(|e| JsError::new(&e))?;
        let mut steps: Vec<[f64; 5]> = Vec::new();
        let mut failure = None;
        let (mut stat, outcome) = clock.time(quick, || {
            let run = || -> weldpath::Result<(plan::Outcome, [f64; 5])> {
                let mut lap = clock.now();
                let mut split = || {
                    let now = clock.now();
                    now - std::mem::replace(&mut lap, now)
                };
                let cad_bytes = cad_js.to_vec();
                let sha = plan::file_sha256(&cad_bytes, &cad_file, cad_sha.as_deref())?;
                let mesh = io::read_cad(&cad_bytes, &cad_file, Units::Mm)?;
                drop(cad_bytes);
                let cad = Cad::from_mesh(mesh, &cad_file, sha)?;
                let load_cad = split() + cad_hash_ms;
                let scan_bytes = scan_js.to_vec();
                let sha = plan::file_sha256(&scan_bytes, &scan_file, scan_sha.as_deref())?;
                let mesh = io::read_scan(&scan_bytes, &scan_file, Units::Mm)?;
                drop(scan_bytes);
                let scan = Scan::from_mesh(mesh, &scan_file, sha);
                let load_scan = split() + scan_hash_ms;
                let start = clock.now();
                let mut timer = plan::StageTimer::new(|| (clock.now() - start) / 1e3);
                let outcome = cases::plan_seam_job(&cad, &scan, &job_text, &mut timer)?;
                let s = |stage| 1e3 * timer.of(stage);
                Ok((
                    outcome,
                    [
                        load_cad,
                        load_scan,
                        s(plan::Stage::Tag) + s(plan::Stage::Visibility),
                        s(plan::Stage::Register),
                        s(plan::Stage::Evaluate),
                    ],
                ))
            };
            match run() {
                Ok((outcome, s)) => {
                    steps.push(s);
                    Some(outcome)
                }
                Err(e) => {
                    failure = Some(e.to_string());
                    None
                }
            }
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        stat.median_ms += cad_hash_ms + scan_hash_ms;
        stat.min_ms += cad_hash_ms + scan_hash_ms;
        let outcome = outcome.ok_or_else(|| JsError::new("the seam plan did not run"))?;
        let toe = (
            self.truth
                .transform_point3(DVec3::new(0.0, cases::SEAM_TOE_Y_MM, 10.0)),
            self.truth.transform_vector3(DVec3::X),
        );
        let extra = merge(
            cases::seam_plan_json(&outcome, &toe, &steps),
            json!({
                "sha256": if cad_sha.is_some() { "Web Crypto, outside wasm" } else { "in wasm" },
                "web_crypto_ms": [round(cad_hash_ms, 3), round(scan_hash_ms, 3)],
            }),
        );
        let mut out = Map::new();
        out.insert(format!("plan_seams_fine_{size}"), stat.json(extra));
        Ok(Value::Object(out).to_string())
    }

    /// The whole plan from the files' bytes (`cad_<cad>.stl`, `scan_<size>.ply`), the default
    /// config, as pipeline.rs runs it: copy both files in, `Cad::from_bytes`, `Scan::from_bytes`,
    /// tag, render, visible samples, ICP, evaluate. Key `plan_<cad>_<size>`, with the steps'
    /// medians. Returns the results' JSON text.
    ///
    /// As the app's worker does, the files' SHA-256 can come from the caller's Web Crypto
    /// (`cad_sha`, `scan_sha`, hex): the core then does not hash them, and `hash_ms` (the time the
    /// caller measured for its digests of both files, `[cad, scan]`) is added to the CAD and
    /// scan steps of every run, so the figure still covers hashing.
    pub fn plan(
        &mut self,
        cad: &str,
        size: &str,
        cad_sha: Option<String>,
        scan_sha: Option<String>,
        hash_ms: Option<Vec<f64>>,
    ) -> Result<String, JsError> {
        known_size(size)?;
        let hash_ms = hash_ms.unwrap_or_default();
        let cad_hash_ms = hash_ms.first().copied().unwrap_or(0.0);
        let scan_hash_ms = hash_ms.get(1).copied().unwrap_or(0.0);
        let (clock, quick) = (&self.clock, self.quick);
        let cad_file = cad_file(cad);
        let scan_file = scan_file(size);
        let cad_js = self.file(&cad_file)?;
        let scan_js = self.file(&scan_file)?;
        let config = Config::default();
        let (clicks, view) = (&self.clicks, &self.view);
        let mut steps: Vec<[f64; 5]> = Vec::new();
        let mut failure = None;
        let (mut stat, outcome) = clock.time(quick, || {
            let run = || -> weldpath::Result<(plan::Outcome, [f64; 5])> {
                let mut lap = clock.now();
                let mut split = || {
                    let now = clock.now();
                    now - std::mem::replace(&mut lap, now)
                };
                // Each file's bytes are dropped once parsed, as the native bench does.
                let cad_bytes = cad_js.to_vec();
                let sha = plan::file_sha256(&cad_bytes, &cad_file, cad_sha.as_deref())?;
                let mesh = io::read_cad(&cad_bytes, &cad_file, Units::Mm)?;
                drop(cad_bytes);
                let cad = Cad::from_mesh(mesh, &cad_file, sha)?;
                let load_cad = split() + cad_hash_ms;
                let scan_bytes = scan_js.to_vec();
                let sha = plan::file_sha256(&scan_bytes, &scan_file, scan_sha.as_deref())?;
                let mesh = io::read_scan(&scan_bytes, &scan_file, Units::Mm)?;
                drop(scan_bytes);
                let scan = Scan::from_mesh(mesh, &scan_file, sha);
                let load_scan = split() + scan_hash_ms;
                let request = plan::Request {
                    clicks,
                    clicks_file: CLICKS_FILE,
                    view,
                    view_file: VIEW_FILE,
                    initial_robot_from_cad: DAffine3::IDENTITY,
                };
                let start = clock.now();
                let mut timer = plan::StageTimer::new(|| (clock.now() - start) / 1e3);
                let outcome =
                    plan::Pipeline::new(&config).run(&cad, &scan, &request, &mut timer)?;
                let s = |stage| 1e3 * timer.of(stage);
                let visibility = s(plan::Stage::Tag) + s(plan::Stage::Visibility);
                let register = s(plan::Stage::Register);
                let evaluate = s(plan::Stage::Evaluate);
                Ok((
                    outcome,
                    [load_cad, load_scan, visibility, register, evaluate],
                ))
            };
            match run() {
                Ok((outcome, s)) => {
                    steps.push(s);
                    Some(outcome)
                }
                Err(e) => {
                    failure = Some(e.to_string());
                    None
                }
            }
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        // The caller's hashing, the same for every run, outside the timed closure.
        stat.median_ms += cad_hash_ms + scan_hash_ms;
        stat.min_ms += cad_hash_ms + scan_hash_ms;
        let outcome = outcome.ok_or_else(|| JsError::new("the plan did not run"))?;
        let reg = outcome
            .registration
            .as_ref()
            .ok_or_else(|| JsError::new("the offline plan has no registration"))?;
        let mut extra = json!({
            "go": outcome.go, "failed": outcome.sentences(), "iterations": reg.iterations,
            "file_mb": round((cad_js.length() + scan_js.length()) as f64 / (1024.0 * 1024.0), 2),
            "sha256": if cad_sha.is_some() { "Web Crypto, outside wasm" } else { "in wasm" },
            "web_crypto_ms": [round(cad_hash_ms, 3), round(scan_hash_ms, 3)],
            "steps": plan_steps(&steps),
        });
        if let Some(shared) = &self.shared {
            let worst = outcome
                .points
                .iter()
                .zip(&shared.control)
                .map(|(p, c)| (p.weld.position - self.truth.transform_point3(c.p2)).length())
                .fold(0.0, f64::max);
            extra["worst_weld_err_mm"] = json!(round(worst, 5));
        }
        let errors = pose_error(&reg.robot_from_cad, &self.truth, &self.corners);
        let mut out = Map::new();
        out.insert(
            format!("plan_{cad}_{size}"),
            stat.json(merge(extra, errors)),
        );
        Ok(Value::Object(out).to_string())
    }

    /// The structured-light scanner: one 1280 x 1024 stripe image of the sample part (simulated
    /// here as crate/benches/scanner.rs does, seed 1) to a meshed patch, from the decoded image
    /// (`scanner_reconstruct_1280x1024`) and from the PNG's bytes (`scanner_png_1280x1024`).
    /// Returns the results' JSON text.
    pub fn scanner(&mut self) -> Result<String, JsError> {
        let (clock, quick) = (&self.clock, self.quick);
        let case = Stripes::new(&self.coarse);
        let (calibration, pose) = (&case.calibration, &case.pose);
        let t = clock.now();
        let sim = case.simulate();
        let simulate_ms = clock.now() - t;
        let png = io::image::write_png(&sim.image);
        let mut failure = None;
        let (stat, patch) = clock.time(quick, || {
            scanner::reconstruct(&sim.image, calibration, pose, STRIPE_FILE)
                .and_then(|r| scanner::patch(r, STRIPE_FILE))
                .unwrap_or_else(|e| {
                    failure = Some(e.to_string());
                    Mesh::default()
                })
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        let mut out = Map::new();
        out.insert(
            "scanner_reconstruct_1280x1024".into(),
            stat.json(json!({"width": sim.image.width, "height": sim.image.height,
                             "vertices": patch.positions.len(), "triangles": patch.triangles.len(),
                             "simulate_ms": round(simulate_ms, 3)})),
        );
        let mut failure = None;
        let (stat, patch) = clock.time(quick, || {
            scanner::scan_png(&png, STRIPE_FILE, calibration, pose).unwrap_or_else(|e| {
                failure = Some(e.to_string());
                Mesh::default()
            })
        });
        if let Some(e) = failure {
            return Err(JsError::new(&e));
        }
        out.insert(
            "scanner_png_1280x1024".into(),
            stat.json(json!({"png_bytes": png.len(), "vertices": patch.positions.len()})),
        );
        Ok(Value::Object(out).to_string())
    }
}
