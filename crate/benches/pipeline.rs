//! The native side of `make bench` (see BENCHMARKS.md at the root).
//!
//! 1. Generates the cases with fixed seeds under `bench-output/cases/`: the sample T-joint as a
//!    coarse CAD and as a ~1M-triangle one (same shape), partial scans of ~20k, ~100k and ~1M
//!    points of the part misplaced by 3 deg / 5 mm (0.05 mm noise, 0.5 % outliers), the visible
//!    CAD samples of each (the ICP source, with normals), the Stanford bunny range scans in mm
//!    with the visible samples of their model, and `cases.json` (files, truths, start poses,
//!    settings) for `open3d_bench.py`.
//! 2. Times every stage on them (file parsing, index builds, a pick, rendering and visibility,
//!    scan preparation, ICP both metrics and both matching directions, translation, the whole
//!    plan from the files, one structured-light stripe image to a meshed patch) and records the
//!    heap peak of each, and the pose errors against the truth; writes
//!    `bench-output/native.json`.
//!
//! weldpath is single-threaded: every figure here is one thread. Each measurement is repeated
//! (15 times for the fast ones, 3 for those over 3 s, once over 20 s) and its median and
//! minimum kept; a `cad_to_scan` ICP run still going after 20 s (the default `scan_to_cad`:
//! 180 s) is stopped and only its per-iteration time reported.
//! `WELDPATH_BENCH_QUICK=1` runs each measurement once and skips the 1M-point cases (a smoke
//! test of the harness, not a measurement). `WELDPATH_BENCH_ONLY=cad` stops after the CAD stages
//! (STL parsing, the BVH, a pick, rendering, visibility) and writes only `native.json`;
//! `WELDPATH_BENCH_ONLY=plan` runs the CAD stages and the whole plans only;
//! `WELDPATH_BENCH_ONLY=seamplan` runs the CAD stages and the whole plan of the 2,000-point
//! seam job only (`plan_seams_fine_<size>`; `plan` runs it too); `WELDPATH_BENCH_ONLY=seams` the
//! CAD stages, the seam stages (`seam_finder_fine`, `seam_follow_fine`, `seam_fit_<size>` at a
//! registration not timed) and that plan; `WELDPATH_BENCH_ONLY=formats`
//! the CAD stages and the scans read as PLY, PCD and E57 only; `WELDPATH_BENCH_ONLY=robot` the
//! programs and the IK only; `WELDPATH_BENCH_ONLY=programs` times writing the robot programs only;
//! `WELDPATH_BENCH_ONLY=placement_rate` runs the placement success rate only (issue 17,
//! `placement_rate.rs`: the generated cases into `bench-output/placement/`, weldpath's result on
//! each; a full run does it last), writing no `native.json`; `WELDPATH_BENCH_ONLY=placement`
//! times the automatic placement (issue 17: `place_1m`, a 100k-point
//! scan of the part at a pose uniform over SO(3) placed on the 1M-triangle CAD from no pose,
//! checked against the truth), after the programs and the IK, writing `cad_fine.stl` for the
//! wasm side's run of the same part.

// The counting allocator below needs `unsafe impl GlobalAlloc`; it is the bench's only unsafe
// code and only forwards to the system allocator.
#![allow(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)]

// The cases, shared with the wasm harness (crate/benches/wasm-harness).
#[path = "cases.rs"]
mod cases;

// The placement success rate (issue 17), on the test's generated cases.
#[path = "placement_rate.rs"]
mod placement_rate;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use cases::{
    cad_file, corners_of, icp_cap, icp_config, median, merge, plan_steps, pose_error, read_surface,
    round, scan_file, surface_file, visible_file, Scene, Stripes, CADS, CLICKS_FILE,
    MAX_CORRESPONDENCE_MM, MAX_ITERATIONS, SIZES, STRIPE_FILE, TRUTH_DEG, TRUTH_MM, TRUTH_SEED,
    VARIANTS, VIEW_FILE,
};
use glam::{DAffine3, DMat3, DMat4, DQuat, DVec3, Vec3};
use serde_json::{json, Map, Value};
use weldpath::io::{self, Units};
use weldpath::job::{row_major, Config, Matching, View};
use weldpath::mesh::Mesh;
use weldpath::plan::{self, Cad, NoHooks, Pipeline, Request, Scan, ScanBuilder, Stage, StageTimer};
use weldpath::registration::{Icp, Registration};
use weldpath::sample::{self, ScanNoise, Scanner};
use weldpath::spatial::{MeshIndex, PointIndex};
use weldpath::visibility::{self, Surface};

// ---------------------------------------------------------------------------------------------
// Heap accounting

/// Counts live and peak heap bytes (forwarding everything to the system allocator).
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

const MB: f64 = 1024.0 * 1024.0;

// ---------------------------------------------------------------------------------------------
// Timing

/// Median and minimum of repeated runs, and the heap peak of the first one above what was live
/// before it.
#[derive(Debug, Clone, Copy)]
struct Stat {
    median_ms: f64,
    min_ms: f64,
    /// Median of the thread's CPU time per run (Linux), ms: on a shared host the wall time
    /// includes waiting for a core, this does not.
    cpu_median_ms: Option<f64>,
    reps: usize,
    peak_bytes: usize,
}

/// This thread's CPU time so far, ms (`CLOCK_THREAD_CPUTIME_ID`); `None` where it cannot be
/// read.
#[cfg(unix)]
fn thread_cpu_ms() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec it is given.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6)
}

#[cfg(not(unix))]
fn thread_cpu_ms() -> Option<f64> {
    None
}

impl Stat {
    fn json(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("median_ms".into(), json!(round(self.median_ms, 6)));
        m.insert("min_ms".into(), json!(round(self.min_ms, 6)));
        if let Some(cpu) = self.cpu_median_ms {
            m.insert("cpu_median_ms".into(), json!(round(cpu, 6)));
        }
        m.insert("reps".into(), json!(self.reps));
        m.insert(
            "peak_mb".into(),
            json!(round(self.peak_bytes as f64 / MB, 2)),
        );
        m
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

struct Bench {
    quick: bool,
    /// Upper bound on the runs of a measurement.
    max_reps: usize,
    out: PathBuf,
    cases: Map<String, Value>,
    started: Instant,
}

impl Bench {
    /// How many runs a measurement whose first run took `first` gets (the shared rule).
    fn reps(&self, first: Duration) -> usize {
        cases::reps(ms(first), self.quick).min(self.max_reps)
    }

    /// Times `run(setup())` (the setup is not timed): a first run (kept only when it took over
    /// 0.5 s, else a warm-up), then repeats; returns the statistics and the last output.
    fn time_with<S, T>(
        &self,
        mut setup: impl FnMut() -> S,
        mut run: impl FnMut(S) -> T,
    ) -> (Stat, T) {
        let input = setup();
        let before = LIVE.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let cpu = thread_cpu_ms();
        let t = Instant::now();
        let mut out = Some(run(input));
        let first = t.elapsed();
        let first_cpu = thread_cpu_ms().zip(cpu).map(|(b, a)| b - a);
        let peak_bytes = PEAK.load(Ordering::Relaxed).saturating_sub(before);
        let reps = self.reps(first);
        let mut times = Vec::with_capacity(reps);
        let mut cpu_times = Vec::with_capacity(reps);
        if cases::keep_first(ms(first), self.quick) {
            times.push(ms(first));
            cpu_times.extend(first_cpu);
        }
        while times.len() < reps {
            let input = setup();
            drop(out.take());
            let cpu = thread_cpu_ms();
            let t = Instant::now();
            out = Some(run(input));
            times.push(ms(t.elapsed()));
            cpu_times.extend(thread_cpu_ms().zip(cpu).map(|(b, a)| b - a));
        }
        let cpu_median_ms = (cpu_times.len() == times.len()).then(|| median(&mut cpu_times));
        let min_ms = times.iter().copied().fold(f64::INFINITY, f64::min);
        let stat = Stat {
            median_ms: median(&mut times),
            min_ms,
            cpu_median_ms,
            reps: times.len(),
            peak_bytes,
        };
        (stat, out.expect("ran at least once"))
    }

    fn time<T>(&self, mut run: impl FnMut() -> T) -> (Stat, T) {
        self.time_with(|| (), |()| run())
    }

    fn record(&mut self, key: &str, stat: &Stat, extra: Value) {
        let mut m = stat.json();
        if let Value::Object(e) = extra {
            m.extend(e);
        }
        eprintln!(
            "[{:6.1} s] {key:28} median {:10.3} ms  min {:10.3} ms  cpu {:10.3} ms  x{:<2}  peak {:8.1} MB",
            self.started.elapsed().as_secs_f64(),
            stat.median_ms,
            stat.min_ms,
            stat.cpu_median_ms.unwrap_or(f64::NAN),
            stat.reps,
            stat.peak_bytes as f64 / MB
        );
        self.cases.insert(key.into(), Value::Object(m));
    }

    fn case_path(&self, name: &str) -> PathBuf {
        self.out.join("cases").join(name)
    }

    fn write(&self, name: &str, bytes: &[u8]) {
        let path = self.case_path(name);
        std::fs::create_dir_all(path.parent().expect("a folder")).expect("create bench-output");
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry helpers

/// The seam stages on the fine CAD and a scan: the finder's build, following the +y bead's
/// toe (where the bead meets the base plate) over 200 mm at 0.1 mm steps (2,001 points), and
/// each point found on the scan at the registered pose `t` (two fitted faces).
fn bench_seams(
    bench: &mut Bench,
    cad: &Cad,
    scan: &Scan,
    t: &DAffine3,
    truth: &DAffine3,
    size: &str,
) {
    use weldpath::seam::{fit_real_seam, SeamFinder, SeamSettings};
    let settings = SeamSettings {
        step_mm: cases::SEAM_STEP_MM,
        ..SeamSettings::default()
    };
    let (stat, _) = bench.time(|| SeamFinder::new(&cad.mesh, &cad.index, settings));
    bench.record(
        "seam_finder_fine",
        &stat,
        json!({"triangles": cad.mesh.triangles.len(), "note": "weld the vertices by position, list each vertex's triangles"}),
    );
    let finder = SeamFinder::new(&cad.mesh, &cad.index, settings);
    let toe_y = cases::SEAM_TOE_Y_MM;
    let [from, to] = cases::SEAM_ENDS_MM.map(DVec3::from_array);
    let (stat, seam) = bench.time(|| finder.follow_edge(from, to, 20.0).expect("the toe"));
    bench.record(
        "seam_follow_fine",
        &stat,
        json!({"points": seam.points.len(), "length_mm": round(seam.length_mm, 3)}),
    );
    let expected: Vec<_> = seam.points.iter().map(|p| p.transformed(t)).collect();
    let radius_mm = Config::default().seams.fit_radius_mm;
    let (stat, fits) = bench.time(|| {
        expected
            .iter()
            .map(|e| fit_real_seam(scan.view(), e, radius_mm).ok())
            .collect::<Vec<_>>()
    });
    // The truth: the toe line of the real part.
    let (o, d) = (
        truth.transform_point3(DVec3::new(0.0, toe_y, 10.0)),
        truth.transform_vector3(DVec3::X),
    );
    let found: Vec<f64> = fits
        .iter()
        .flatten()
        .map(|f| (f.point - o).reject_from_normalized(d).length())
        .collect();
    bench.record(
        &format!("seam_fit_{size}"),
        &stat,
        json!({"points": expected.len(), "found": found.len(), "fit_radius_mm": radius_mm,
               "worst_mm": round(found.iter().copied().fold(0.0, f64::max), 4)}),
    );
}

/// Writing every robot program (KRL, Fanuc, URScript, INFORM, RAPID) of a 2,000-point job
/// ([`cases::ProgramsCase`], which the wasm harness times too).
fn bench_programs(bench: &mut Bench) {
    use weldpath::export::program::{self, Language};
    const POINTS: usize = cases::PROGRAM_POINTS;
    let case = cases::ProgramsCase::new().expect("the programs case");
    let req = case.request();
    let (stat, bytes) = bench.time(|| case.write_all().expect("the programs"));
    // The thread's CPU time of the same work (Linux: /proc/thread-self/schedstat), 15 runs: on
    // a shared host the wall time also counts the time other processes hold the core.
    let cpu_ns = || -> Option<u64> {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    let mut cpu_ms: Vec<f64> = (0..15)
        .filter_map(|_| {
            let before = cpu_ns()?;
            for &l in &Language::ALL {
                std::hint::black_box(program::write(l, &req).expect("a program"));
            }
            Some((cpu_ns()? - before) as f64 / 1e6)
        })
        .collect();
    let cpu = (!cpu_ms.is_empty()).then(|| round(median(&mut cpu_ms), 3));
    eprintln!("programs_2000: thread CPU time median {cpu:?} ms (15 runs)");
    bench.record(
        "programs_2000",
        &stat,
        json!({"points": POINTS, "seams": 4, "languages": Language::ALL.len(), "bytes": bytes,
               "cpu_median_ms": cpu,
               "note": "KRL + Fanuc + URScript + INFORM + RAPID, with joint solutions, base frame"}),
    );
    // Each language alone (where the time goes).
    for language in Language::ALL {
        let (stat, program) = bench.time(|| program::write(language, &req).expect("a program"));
        let bytes: usize = program.files.iter().map(|f| f.text.len()).sum();
        bench.record(
            &format!("programs_2000_{}", language.name()),
            &stat,
            json!({"files": program.files.len(), "bytes": bytes}),
        );
    }
}

/// A binary PCD file (x y z as 4-byte floats, in the mesh's mm) of `scan`'s points.
fn pcd_binary(scan: &Mesh) -> Vec<u8> {
    let n = scan.positions.len();
    let mut out = format!(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    .into_bytes();
    out.reserve(n * 12);
    for p in &scan.positions {
        for v in p.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// An E57 file (one scan, Cartesian doubles in metres) of `scan`'s points, written with the
/// `e57` crate.
fn e57_file(scan: &Mesh) -> Vec<u8> {
    let mut cursor = std::io::Cursor::new(Vec::new());
    {
        let mut writer = e57::E57Writer::new(&mut cursor, "weldpath-bench").expect("E57 writer");
        let prototype = vec![
            e57::Record::CARTESIAN_X_F64,
            e57::Record::CARTESIAN_Y_F64,
            e57::Record::CARTESIAN_Z_F64,
        ];
        let mut pc = writer
            .add_pointcloud("weldpath-bench-scan", prototype)
            .expect("E57 scan");
        for p in &scan.positions {
            let m = p.as_dvec3() / 1000.0;
            pc.add_point(vec![
                e57::RecordValue::Double(m.x),
                e57::RecordValue::Double(m.y),
                e57::RecordValue::Double(m.z),
            ])
            .expect("E57 point");
        }
        pc.finalize().expect("E57 scan written");
        writer.finalize().expect("E57 written");
    }
    cursor.into_inner()
}

/// Times `std::fs::read` + `io::read_scan` of the scan `size` written as binary PCD
/// (`parse_pcd_<size>`, Open3D's `read_point_cloud` beside it) and as E57
/// (`parse_e57_<size>`); the manifest entry of the PCD for the Open3D side.
fn bench_scan_formats(bench: &mut Bench, scan: &Mesh, size: &str) -> Value {
    let pcd_file = cases::pcd_file(size);
    bench.write(&pcd_file, &pcd_binary(scan));
    let e57_name = format!("scan_{size}.e57");
    bench.write(&e57_name, &e57_file(scan));
    for (key, file, units) in [("pcd", &pcd_file, Units::Mm), ("e57", &e57_name, Units::Mm)] {
        let path = bench.case_path(file);
        let (stat, mesh) = bench.time(|| {
            let bytes = std::fs::read(&path).expect("read the scan");
            io::read_scan(&bytes, file, units).expect("parse the scan")
        });
        assert_eq!(mesh.positions.len(), scan.positions.len(), "{file}");
        bench.record(
            &format!("parse_{key}_{size}"),
            &stat,
            json!({"file_bytes": std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0),
                   "points": mesh.positions.len()}),
        );
    }
    json!({"size": size, "file": format!("cases/{pcd_file}"), "points": scan.positions.len()})
}

/// Times reading the shared E57 bunnies (`parse_e57_bunny_double`, `parse_e57_bunny_int19`),
/// when `../shared/data/e57-samples` (or `$WELDPATH_SHARED_DATA/e57-samples`, as the tests
/// take it) is there.
fn bench_e57_samples(bench: &mut Bench) {
    let shared = std::env::var("WELDPATH_SHARED_DATA")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data").to_string());
    let dir = Path::new(&shared).join("e57-samples");
    for (key, name) in [("double", "bunnyDouble.e57"), ("int19", "bunnyInt19.e57")] {
        let path = dir.join(name);
        if !path.is_file() {
            eprintln!(
                "note: {} is not there: parse_e57_bunny_{key} skipped",
                path.display()
            );
            continue;
        }
        let (stat, mesh) = bench.time(|| {
            let bytes = std::fs::read(&path).expect("read the E57");
            io::read_scan(&bytes, name, Units::Mm).expect("parse the E57")
        });
        bench.record(
            &format!("parse_e57_bunny_{key}"),
            &stat,
            json!({"file_bytes": std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0),
                   "points": mesh.positions.len()}),
        );
    }
}

fn pose_json(m: &DAffine3) -> Value {
    json!(row_major(&DMat4::from(*m)).to_vec())
}

/// The sample scanner with its image scaled by `scale` in both directions (same field of view:
/// finer pixels, more points on the same patch).
fn scaled_scanner(scale: f64) -> Scanner {
    let s = sample::sample_scanner();
    Scanner {
        width: ((s.width as f64 * scale).round() as u32).max(2),
        height: ((s.height as f64 * scale).round() as u32).max(2),
        ..s
    }
}

// ---------------------------------------------------------------------------------------------
// Cases

/// Triangles of the fine CAD, about.
const FINE_TRIANGLES: usize = 1_000_000;

struct TCase {
    size: &'static str,
    scan_file: String,
    visible_file: String,
    scan_points: usize,
}

struct IcpInput<'a> {
    key_suffix: String,
    surface: &'a Surface,
    scan_mesh: &'a Mesh,
    truth: DAffine3,
    initial: DAffine3,
    corners: [DVec3; 8],
}

/// Scan preparation and the four ICP variants on one case; returns the scan and the default
/// (point-to-plane, scan-to-CAD) registration.
fn bench_icp(bench: &mut Bench, input: &IcpInput) -> (Scan, Registration) {
    let sfx = &input.key_suffix;
    let (stat, scan) = bench.time_with(
        || input.scan_mesh.clone(),
        |mesh| Scan::from_mesh(mesh, "scan.ply", String::new()),
    );
    bench.record(
        &format!("scan_load_{sfx}"),
        &stat,
        json!({"points": input.scan_mesh.positions.len(), "working_points": scan.points.len(),
               "spacing_mm": round(scan.spacing_mm, 4)}),
    );
    let mut default_reg = None;
    for (name, method, matching) in VARIANTS {
        let config = icp_config(method, matching);
        let cap = icp_cap(matching);
        // `registration::register`'s loop, stopped when a run goes on past the cap.
        let mut truncated = false;
        let (stat, reg) = bench.time(|| {
            let started = Instant::now();
            let mut icp =
                Icp::new(input.surface, scan.view(), input.initial, &config).expect("registration");
            while !icp.is_done() {
                icp.step().expect("registration");
                if started.elapsed() > cap {
                    truncated = true;
                    break;
                }
            }
            icp.finish()
        });
        let per_iter = stat.median_ms / reg.iterations.max(1) as f64;
        let extra = json!({
            "iterations": reg.iterations,
            "converged": reg.converged,
            "truncated": truncated,
            "per_iter_ms": round(per_iter, 4),
            "source_points": input.surface.len(),
            "target_points": input.scan_mesh.positions.len(),
            "method": method.name(),
            "matching": match matching { Matching::ScanToCad => "scan_to_cad", Matching::CadToScan => "cad_to_scan" },
            "threads": 1,
        });
        let errors = pose_error(&reg.robot_from_cad, &input.truth, &input.corners);
        let mut stat = stat;
        let mut extra = extra;
        if truncated {
            // Not a total: the time of the iterations run is kept apart (per_iter_ms divides it).
            extra["measured_ms"] = json!(round(stat.median_ms, 3));
            stat.median_ms = f64::NAN;
            stat.min_ms = f64::NAN;
        }
        bench.record(&format!("{name}_{sfx}"), &stat, merge(extra, errors));
        if name == "icp_p2pl" {
            default_reg = Some(reg);
        }
    }
    (scan, default_reg.expect("the default variant ran"))
}

fn main() {
    let quick = std::env::var_os("WELDPATH_BENCH_QUICK").is_some_and(|v| v != "0");
    // WELDPATH_BENCH_OUT=DIR writes elsewhere (a profiling run that must not replace the figures).
    let out = std::env::var_os("WELDPATH_BENCH_OUT").map_or_else(
        || Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../bench-output")).to_path_buf(),
        PathBuf::from,
    );
    let mut bench = Bench {
        quick,
        max_reps: usize::MAX,
        out: out.clone(),
        cases: Map::new(),
        started: Instant::now(),
    };
    std::fs::create_dir_all(out.join("cases")).expect("create bench-output/cases");
    let load_start = load_average();
    // WELDPATH_BENCH_ONLY=placement_rate: the placement success rate alone
    // (bench-output/placement/).
    if only("placement_rate") {
        placement_rate::run(&out, quick);
        return;
    }
    let mut manifest = Map::new();

    // ---- Robot programs (issue 15): every language for a 2,000-point job ----
    bench_programs(&mut bench);
    // WELDPATH_BENCH_ONLY=programs stops here.
    if std::env::var("WELDPATH_BENCH_ONLY").is_ok_and(|v| v.trim() == "programs") {
        write_native(&bench, &out, load_start, quick);
        return;
    }

    // ---- Step 6: the robot's inverse kinematics with configuration selection ----
    bench_robot(&mut bench);
    if std::env::var("WELDPATH_BENCH_ONLY").is_ok_and(|v| v.trim() == "robot") {
        write_native(&bench, &out, load_start, quick);
        return;
    }

    // ---- Automatic placement (issue 17): WELDPATH_BENCH_ONLY=placement runs it alone ----
    if only("placement") {
        let scene = cases::scene().expect("the scene");
        let n = ((FINE_TRIANGLES as f64 / scene.coarse.triangles.len() as f64).sqrt()).round();
        let stl = io::stl::write_binary(&scene.coarse.subdivided(n as usize), "fine");
        // The wasm side's run of this part reads it.
        bench.write(&cad_file("fine"), &stl);
        let fine = io::read_cad(&stl, "cad_fine.stl", Units::Mm).expect("the fine CAD");
        let cad_fine = Cad::from_mesh(fine, "cad_fine.stl", String::new()).expect("CAD");
        bench_placement(&mut bench, &cad_fine, &scene.coarse, &scene.clicks);
        write_native(&bench, &out, load_start, quick);
        return;
    }

    // ---- The T-joint CADs ----
    let Scene {
        coarse,
        clicks,
        view,
        truth,
        corners,
    } = cases::scene().expect("the scene");
    let n = ((FINE_TRIANGLES as f64 / coarse.triangles.len() as f64).sqrt()).round() as usize;
    let fine_soup = coarse.subdivided(n);
    bench.write(
        &cad_file("coarse"),
        &io::stl::write_binary(&coarse, "weldpath bench: T-joint, coarse, mm"),
    );
    bench.write(
        &cad_file("fine"),
        &io::stl::write_binary(&fine_soup, "weldpath bench: T-joint, subdivided, mm"),
    );
    drop(fine_soup);
    eprintln!(
        "CAD: coarse {} triangles, fine {} triangles (each split {n} x {n})",
        coarse.triangles.len(),
        coarse.triangles.len() * n * n
    );

    // ---- File parsing: STL ----
    let mut cads = Vec::new();
    for name in CADS {
        let file = cad_file(name);
        let path = bench.case_path(&file);
        let (stat, mesh) = bench.time(|| {
            let bytes = std::fs::read(&path).expect("read the STL");
            io::read_cad(&bytes, &file, Units::Mm).expect("parse the STL")
        });
        let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        bench.record(
            &format!("parse_stl_{name}"),
            &stat,
            json!({"file_bytes": bytes, "triangles": mesh.triangles.len(), "vertices": mesh.positions.len()}),
        );
        cads.push((name, file, mesh));
    }
    let fine_mesh = cads[1].2.clone();

    // ---- Index builds and a pick on the fine CAD ----
    let (stat, mesh_index) = bench.time(|| MeshIndex::new(&fine_mesh));
    bench.record(
        "index_bvh_fine",
        &stat,
        json!({"triangles": mesh_index.len()}),
    );
    let cad_fine = Cad::from_mesh(fine_mesh.clone(), &cads[1].1, String::new()).expect("CAD");
    let cad_coarse = Cad::from_mesh(cads[0].2.clone(), &cads[0].1, String::new()).expect("CAD");
    {
        let rays: Vec<(DVec3, DVec3)> = clicks
            .iter()
            .map(|c| (c.origin(), c.direction().normalize()))
            .collect();
        let picks = if quick { 100 } else { 2000 };
        let mut times = Vec::with_capacity(picks * rays.len());
        let mut hits = 0;
        for _ in 0..picks {
            for (o, d) in &rays {
                let t = Instant::now();
                let hit = cad_fine.index.cast_ray(&cad_fine.mesh, *o, *d, f64::MAX);
                times.push(ms(t.elapsed()));
                hits += usize::from(hit.is_some());
            }
        }
        let min_ms = times.iter().copied().fold(f64::INFINITY, f64::min);
        let stat = Stat {
            median_ms: median(&mut times),
            min_ms,
            cpu_median_ms: None,
            reps: times.len(),
            peak_bytes: 0,
        };
        assert_eq!(hits, times.len(), "every sample click hits the CAD");
        bench.record(
            "pick_fine",
            &stat,
            json!({"triangles": cad_fine.index.len()}),
        );
        manifest.insert(
            "pick_rays".into(),
            json!(rays
                .iter()
                .map(|(o, d)| [o.x, o.y, o.z, d.x, d.y, d.z])
                .collect::<Vec<_>>()),
        );
    }

    // ---- Rendering and visibility (the sample job's view, CAD at identity) ----
    let (stat, depth_fine) = bench.time(|| plan::render_cad(&cad_fine, &view, &DAffine3::IDENTITY));
    bench.record(
        "render_fine",
        &stat,
        json!({"triangles": cad_fine.mesh.triangles.len(), "width": view.width, "height": view.height}),
    );
    let (stat, _) = bench.time(|| plan::render_cad(&cad_coarse, &view, &DAffine3::IDENTITY));
    bench.record("render_coarse", &stat, json!({}));
    {
        let samples = visibility::sample_surface(&cad_fine.mesh, 1_000_000, 77);
        let clip = view.clip_from_robot();
        let tolerance = Config::default().visibility.tolerance_mm;
        let (stat, vis) =
            bench.time(|| visibility::visible(&depth_fine, &clip, &samples.points, tolerance));
        let seen = vis.iter().filter(|v| **v).count();
        bench.record(
            "visibility_1m",
            &stat,
            json!({"samples": samples.len(), "visible": seen}),
        );
        let config = Config::default();
        let (stat, surface) = bench.time(|| {
            plan::visible_cad(&cad_fine, &depth_fine, &clip, &DAffine3::IDENTITY, &config)
        });
        bench.record(
            "visible_cad_fine",
            &stat,
            json!({"samples": surface.len(), "note": "plan's visible_cad: sample the CAD, keep the visible samples (default 20k)"}),
        );
    }

    // ---- Automatic placement (issue 17) on the fine CAD ----
    bench_placement(&mut bench, &cad_fine, &coarse, &clicks);

    // WELDPATH_BENCH_ONLY=cad stops here: parsing, the BVH, a pick, rendering and visibility
    // (about a minute; for profiling and before/after comparisons of those stages).
    if std::env::var("WELDPATH_BENCH_ONLY").is_ok_and(|v| v.trim() == "cad") {
        write_native(&bench, &out, load_start, quick);
        return;
    }

    // ---- Scans of the misplaced part ----
    let part = coarse.transformed(&truth);
    let hits_at_1 =
        sample::simulate_scan(&part, &scaled_scanner(1.0), &ScanNoise::none(), 1, false)
            .positions
            .len();
    // WELDPATH_BENCH_SIZES=20k,1m picks sizes (for profiling); quick runs skip 1m.
    let picked = std::env::var("WELDPATH_BENCH_SIZES").ok();
    let sizes: Vec<(&str, usize)> = SIZES
        .into_iter()
        .filter(|(s, _)| match &picked {
            Some(list) => list.split(',').any(|x| x.trim() == *s),
            None => !quick || *s != "1m",
        })
        .collect();
    let mut tcases = Vec::new();
    for (k, &(size, target)) in sizes.iter().enumerate() {
        let noise = ScanNoise::default();
        let scale = (target as f64 / (hits_at_1 as f64 * (1.0 + noise.outlier_fraction))).sqrt();
        let scanner = scaled_scanner(scale);
        let scan = sample::simulate_scan(&part, &scanner, &noise, 100 + k as u64, false);
        let scan = Mesh::from_points(scan.positions);
        let scan_file = scan_file(size);
        bench.write(&scan_file, &io::ply::write_binary(&scan));
        // The ICP source: as many visible CAD samples as the scan has points.
        let config = Config {
            samples: scan.positions.len(),
            ..Config::default()
        };
        let surface = plan::visible_cad(
            &cad_fine,
            &depth_fine,
            &view.clip_from_robot(),
            &DAffine3::IDENTITY,
            &config,
        );
        let visible_file = visible_file(size);
        bench.write(&visible_file, &surface_file(&surface));
        eprintln!(
            "scan {size}: {} x {} pixels, {} points; {} visible CAD samples",
            scanner.width,
            scanner.height,
            scan.positions.len(),
            surface.len()
        );
        tcases.push(TCase {
            size,
            scan_file,
            visible_file,
            scan_points: scan.positions.len(),
        });
    }

    // ---- Per scan size: parsing, kd build, scan preparation, ICP, translation ----
    // WELDPATH_BENCH_ONLY=plan skips them and the bunny scans: the CAD stages, then the plans.
    let only_plan = only("plan") || only("seamplan");
    let only_formats = only("formats");
    let only_seams = only("seams");
    let default_config = Config::default();
    let control = Pipeline::new(&default_config)
        .tag(&cad_fine, &clicks, CLICKS_FILE, &mut NoHooks)
        .expect("tag");
    let weld_truth: Vec<DVec3> = control
        .iter()
        .map(|c| truth.transform_point3(c.p2))
        .collect();
    let mut icp_manifest = Vec::new();
    let mut pcd_manifest = Vec::new();
    for tc in tcases.iter().filter(|_| !only_plan) {
        if only_seams {
            // WELDPATH_BENCH_ONLY=seams: the seam stages at a registration not timed.
            let path = bench.case_path(&tc.scan_file);
            let bytes = std::fs::read(&path).expect("read the PLY");
            let mesh = io::read_scan(&bytes, &tc.scan_file, Units::Mm).expect("the PLY");
            let scan = Scan::from_mesh(mesh, &tc.scan_file, String::new());
            let surface_bytes = std::fs::read(bench.case_path(&tc.visible_file)).expect("visible");
            let surface = read_surface(&surface_bytes, &tc.visible_file).expect("visible samples");
            let (_, method, matching) = VARIANTS[0];
            let reg = weldpath::registration::register(
                &surface,
                scan.view(),
                DAffine3::IDENTITY,
                &icp_config(method, matching),
                |_| true,
            )
            .expect("the registration");
            bench_seams(
                &mut bench,
                &cad_fine,
                &scan,
                &reg.robot_from_cad,
                &truth,
                tc.size,
            );
            continue;
        }
        if only_formats {
            // WELDPATH_BENCH_ONLY=formats: the scan's PLY, PCD and E57 reading only.
            let path = bench.case_path(&tc.scan_file);
            let bytes = std::fs::read(&path).expect("read the PLY");
            let scan_mesh = io::read_scan(&bytes, &tc.scan_file, Units::Mm).expect("the PLY");
            pcd_manifest.push(bench_scan_formats(&mut bench, &scan_mesh, tc.size));
            continue;
        }
        let path = bench.case_path(&tc.scan_file);
        let (stat, scan_mesh) = bench.time(|| {
            let bytes = std::fs::read(&path).expect("read the PLY");
            io::read_scan(&bytes, &tc.scan_file, Units::Mm).expect("parse the PLY")
        });
        bench.record(
            &format!("parse_ply_{}", tc.size),
            &stat,
            json!({"file_bytes": std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0),
                   "points": scan_mesh.positions.len()}),
        );
        // The same points as PCD (binary) and E57 (one scan, doubles, metres), read beside it.
        pcd_manifest.push(bench_scan_formats(&mut bench, &scan_mesh, tc.size));
        let (stat, index) = bench.time(|| PointIndex::new(&scan_mesh.positions));
        bench.record(
            &format!("index_kd_{}", tc.size),
            &stat,
            json!({"points": index.len()}),
        );
        drop(index);
        let surface_bytes = std::fs::read(bench.case_path(&tc.visible_file)).expect("visible");
        let surface = read_surface(&surface_bytes, &tc.visible_file).expect("visible samples");
        let input = IcpInput {
            key_suffix: tc.size.to_string(),
            surface: &surface,
            scan_mesh: &scan_mesh,
            truth,
            initial: DAffine3::IDENTITY,
            corners,
        };
        let (scan, reg) = bench_icp(&mut bench, &input);
        // Translation of the control points at the registered pose (evaluate's step 5).
        let t = reg.robot_from_cad;
        let (stat, moved) = bench.time(|| {
            control
                .iter()
                .map(|c| weldpath::plan::move_onto_scan(&scan, c, &t, &default_config).ok())
                .collect::<Vec<_>>()
        });
        let worst = moved
            .iter()
            .zip(&weld_truth)
            .map(|(m, w)| m.map_or(f64::INFINITY, |m| (m.point - *w).length()))
            .fold(0.0, f64::max);
        bench.record(
            &format!("translate_{}", tc.size),
            &stat,
            json!({"points": control.len(), "worst_weld_err_mm": round(worst, 5)}),
        );
        // Seams (issue 14): 2,000 points of the +y bead's toe followed on the fine CAD, then
        // found on this scan at the registered pose.
        if tc.size == "1m" || quick {
            bench_seams(&mut bench, &cad_fine, &scan, &t, &truth, tc.size);
        }
        icp_manifest.push(json!({
            "suffix": tc.size, "group": "tjoint", "scan_points": tc.scan_points,
            "source": format!("cases/{}", tc.visible_file), "target": format!("cases/{}", tc.scan_file),
            "truth": pose_json(&truth), "initial": pose_json(&DAffine3::IDENTITY),
            "corners": corners.iter().map(|c| c.to_array()).collect::<Vec<_>>(),
        }));
    }

    // ---- The shared E57 bunny (float and 19-bit integer coordinates) ----
    if !only_plan && !only_formats && !only_seams {
        bench_e57_samples(&mut bench);
    }

    // ---- The Stanford bunny range scans registered to their model ----
    let bunny_dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/stanford-bunny"
    ));
    // At most 3 runs per measurement on the ten real scans (WELDPATH_BENCH_BUNNY=0 skips them).
    let bunny_wanted = !only_plan
        && !only_formats
        && !only_seams
        && std::env::var_os("WELDPATH_BENCH_BUNNY").is_none_or(|v| v != "0");
    bench.max_reps = 3;
    let bunny_cases = if bunny_wanted {
        bunny(&mut bench, bunny_dir)
    } else {
        Some(Vec::new())
    };
    bench.max_reps = usize::MAX;
    match bunny_cases {
        Some(list) => icp_manifest.extend(list),
        None => {
            eprintln!(
                "note: {} is absent: the bunny cases are skipped",
                bunny_dir.display()
            );
            manifest.insert(
                "bunny_note".into(),
                json!(format!("{} absent: skipped", bunny_dir.display())),
            );
        }
    }

    // ---- The whole plan from the files (default config: 20k samples, 4 repeatability starts) ----
    let mut plans = Vec::new();
    let plain_plans = !only_formats && !only_seams && !only("seamplan");
    for (cad_name, cad_file, cad_mesh) in cads.iter().filter(|_| plain_plans) {
        for tc in &tcases {
            let cad_path = bench.case_path(cad_file);
            let scan_path = bench.case_path(&tc.scan_file);
            let loaded_bytes =
                12 * (cad_mesh.positions.len() + cad_mesh.triangles.len()) + 12 * tc.scan_points;
            let mut file_bytes = 0;
            // The pipeline as `weldpath plan` runs it, each stage timed by the same hook.
            let mut steps: Vec<[f64; 5]> = Vec::new();
            let (stat, outcome) = bench.time(|| {
                let start = Instant::now();
                let mut timer = StageTimer::new(|| start.elapsed().as_secs_f64());
                // Each file's bytes are freed once parsed, as `weldpath plan` does.
                let cad = timer.time(Stage::LoadCad, || {
                    let cad_bytes = std::fs::read(&cad_path).expect("read the CAD");
                    file_bytes = cad_bytes.len();
                    Cad::from_owned_bytes(cad_bytes, cad_file, Units::Mm, None).expect("CAD")
                });
                let scan = timer.time(Stage::LoadScan, || {
                    let scan_bytes = std::fs::read(&scan_path).expect("read the scan");
                    file_bytes += scan_bytes.len();
                    let mut scan = ScanBuilder::new();
                    scan.add_file(scan_bytes, &tc.scan_file, Units::Mm, None)
                        .expect("scan");
                    scan.finish()
                });
                let request = Request {
                    clicks: &clicks,
                    clicks_file: CLICKS_FILE,
                    view: &view,
                    view_file: VIEW_FILE,
                    initial_robot_from_cad: DAffine3::IDENTITY,
                };
                let outcome = Pipeline::new(&default_config)
                    .run(&cad, &scan, &request, &mut timer)
                    .expect("plan");
                let s = |stage| 1e3 * timer.of(stage);
                let (load_cad, load_scan) = (s(Stage::LoadCad), s(Stage::LoadScan));
                let visibility = s(Stage::Tag) + s(Stage::Visibility);
                let (register, evaluate) = (s(Stage::Register), s(Stage::Evaluate));
                steps.push([load_cad, load_scan, visibility, register, evaluate]);
                outcome
            });
            let breakdown = plan_steps(&steps);
            let reg = outcome.registration.as_ref().expect("offline plan");
            let worst = outcome
                .points
                .iter()
                .zip(&weld_truth)
                .map(|(p, w)| (p.weld.position - *w).length())
                .fold(0.0, f64::max);
            let key = format!("plan_{cad_name}_{}", tc.size);
            let extra = json!({
                "go": outcome.go, "failed": outcome.sentences(), "iterations": reg.iterations,
                "worst_weld_err_mm": round(worst, 5),
                "loaded_mb": round(loaded_bytes as f64 / MB, 2),
                "file_mb": round(file_bytes as f64 / MB, 2),
                "peak_over_loaded": round(stat.peak_bytes as f64 / loaded_bytes as f64, 2),
                "peak_over_files": round(stat.peak_bytes as f64 / file_bytes.max(1) as f64, 2),
                "steps": breakdown,
            });
            let errors = pose_error(&reg.robot_from_cad, &truth, &corners);
            bench.record(&key, &stat, merge(extra, errors));
            plans.push(json!({"key": key, "cad": format!("cases/{cad_file}"), "scan": format!("cases/{}", tc.scan_file)}));
        }
    }

    // ---- The whole plan of a job of 2,000 seam points (issue 14), fine CAD ----
    if !only_formats {
        for tc in &tcases {
            bench_seam_plan(&mut bench, &view, &weld_truth_of(&truth), tc);
        }
    }

    // ---- The structured-light scanner: one 1280 x 1024 stripe image to a meshed patch ----
    // The image of the sample part as crate/benches/scanner.rs simulates it (seed 1); timed from
    // the decoded image (reconstruct + patch) and from the PNG's bytes (scan_png).
    if !only_formats && !only_seams && !only("seamplan") {
        use weldpath::scanner as stripes;
        let case = Stripes::new(&coarse);
        let (calibration, pose) = (&case.calibration, &case.pose);
        let sim = case.simulate();
        let png = io::image::write_png(&sim.image);
        let (stat, patch) = bench.time(|| {
            stripes::reconstruct(&sim.image, calibration, pose, STRIPE_FILE)
                .and_then(|r| stripes::patch(r, STRIPE_FILE))
                .expect("a patch")
        });
        bench.record(
            "scanner_reconstruct_1280x1024",
            &stat,
            json!({"width": sim.image.width, "height": sim.image.height,
                   "vertices": patch.positions.len(), "triangles": patch.triangles.len()}),
        );
        let (stat, patch) = bench
            .time(|| stripes::scan_png(&png, STRIPE_FILE, calibration, pose).expect("a patch"));
        bench.record(
            "scanner_png_1280x1024",
            &stat,
            json!({"png_bytes": png.len(), "vertices": patch.positions.len()}),
        );
    }

    // ---- Outputs ----
    manifest.insert(
        "settings".into(),
        json!({
            "max_correspondence_mm": MAX_CORRESPONDENCE_MM, "max_iterations": MAX_ITERATIONS,
            "relative_fitness": 1e-6, "relative_rmse": 1e-6, "normals_knn": 16,
            "truth": {"rotation_deg": TRUTH_DEG, "translation_mm": TRUTH_MM, "seed": TRUTH_SEED},
        }),
    );
    manifest.insert(
        "parse".into(),
        json!(CADS
            .iter()
            .map(|c| json!({"key": format!("parse_stl_{c}"), "file": format!("cases/{}", cad_file(c)), "kind": "mesh"}))
            .collect::<Vec<_>>()),
    );
    manifest.insert(
        "scans".into(),
        json!(tcases.iter().map(|t| json!({"size": t.size, "file": format!("cases/{}", t.scan_file), "points": t.scan_points})).collect::<Vec<_>>()),
    );
    manifest.insert("pcd".into(), json!(pcd_manifest));
    manifest.insert("icp".into(), json!(icp_manifest));
    manifest.insert("plans".into(), json!(plans));
    manifest.insert("quick".into(), json!(quick));
    std::fs::write(
        out.join("cases/cases.json"),
        serde_json::to_string_pretty(&Value::Object(manifest)).expect("json"),
    )
    .expect("write cases.json");
    if std::env::var_os("WELDPATH_BENCH_ONLY").is_none() {
        placement_rate::run(&out, quick);
    }
    write_native(&bench, &out, load_start, quick);
}

/// `place_1m` (issue 17's time target): `placement::place` from no pose of the 1M-triangle CAD
/// on the 100k-point scan of [`cases::PlacementCase`] (the part at a pose uniform over SO(3)),
/// default settings, timed from the loaded CAD and scan; with the check that it was placed
/// right (every weld point and box corner within 0.1 mm of the truth after its ICP) and a
/// debug print of the public stages' times (the scan's and the CAD's planes).
fn bench_placement(
    bench: &mut Bench,
    cad_fine: &Cad,
    coarse: &Mesh,
    clicks: &[weldpath::job::Click],
) {
    use weldpath::placement::{self, PlacementConfig};
    let case = cases::PlacementCase::new(coarse, clicks).expect("the placement case");
    let scan = Scan::from_mesh(case.scan.clone(), "scan_placement.ply", String::new());
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let settings = PlacementConfig::default();
    let eye = DVec3::from_array(case.view.eye);
    let t = Instant::now();
    let scan_faces = placement::scan_planes(&scan, eye, settings.segment_points).len();
    let scan_planes_ms = ms(t.elapsed());
    let t = Instant::now();
    let cad_faces = placement::cad_planes(&cad_fine.mesh).len();
    let cad_planes_ms = ms(t.elapsed());
    eprintln!(
        "place_1m stages: scan_planes {scan_planes_ms:.1} ms ({scan_faces} faces), cad_planes {cad_planes_ms:.1} ms ({cad_faces} faces)"
    );
    let (stat, placed) = bench.time(|| {
        placement::place(
            &pipeline,
            cad_fine,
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
    } = case.judge(&placed, &cad_fine.mesh);
    eprintln!(
        "place_1m: {result} ({candidates} candidates), weld points {weld_mm:.4} mm and box corners {corner_mm:.4} mm from the truth: {}",
        if right { "placed right" } else { "NOT placed right" }
    );
    bench.record(
        "place_1m",
        &stat,
        json!({"triangles": cad_fine.mesh.triangles.len(), "scan_points": scan.points.len(),
               "result": result, "candidates": candidates, "placed_right": right,
               "weld_err_mm": round(weld_mm, 5), "corner_err_mm": round(corner_mm, 5),
               "fitness": fitness.map(|f| round(f, 4)),
               "scan_planes_ms": round(scan_planes_ms, 2), "cad_planes_ms": round(cad_planes_ms, 2),
               "seed": cases::PLACEMENT_SEED,
               "note": "placement::place from no pose, default settings; the CAD and the scan loaded"}),
    );
}

/// Whether `WELDPATH_BENCH_ONLY` is `name` (one part of the bench: `programs`, `robot`, `cad`,
/// `formats`, `plan`, `seams`, `seamplan`, `placement`).
fn only(name: &str) -> bool {
    std::env::var("WELDPATH_BENCH_ONLY").is_ok_and(|v| v.trim() == name)
}

/// The toe line of the seam cases in the robot frame (a point and its direction) at `truth`.
fn weld_truth_of(truth: &DAffine3) -> (DVec3, DVec3) {
    (
        truth.transform_point3(DVec3::new(0.0, cases::SEAM_TOE_Y_MM, 10.0)),
        truth.transform_vector3(DVec3::X),
    )
}

/// The whole plan of the 2,000-point seam job ([`cases::seam_job`]) on the fine CAD and the
/// scan of `tc`, from the files, as the app's worker plans a job of seams
/// ([`cases::plan_seam_job`]): `plan_seams_fine_<size>`, with the steps' medians and each
/// followed point's distance to the real toe line.
fn bench_seam_plan(bench: &mut Bench, view: &View, toe: &(DVec3, DVec3), tc: &TCase) {
    let cad_file = cad_file("fine");
    let cad_path = bench.case_path(&cad_file);
    let scan_path = bench.case_path(&tc.scan_file);
    let job_text = cases::seam_job(view).expect("the seam job");
    bench.write(cases::SEAM_JOB_FILE, job_text.as_bytes());
    let mut steps: Vec<[f64; 5]> = Vec::new();
    let (stat, outcome) = bench.time(|| {
        let start = Instant::now();
        let mut timer = StageTimer::new(|| start.elapsed().as_secs_f64());
        let cad = timer.time(Stage::LoadCad, || {
            let cad_bytes = std::fs::read(&cad_path).expect("read the CAD");
            Cad::from_owned_bytes(cad_bytes, &cad_file, Units::Mm, None).expect("CAD")
        });
        let scan = timer.time(Stage::LoadScan, || {
            let scan_bytes = std::fs::read(&scan_path).expect("read the scan");
            let mut scan = ScanBuilder::new();
            scan.add_file(scan_bytes, &tc.scan_file, Units::Mm, None)
                .expect("scan");
            scan.finish()
        });
        let outcome =
            cases::plan_seam_job(&cad, &scan, &job_text, &mut timer).expect("the seam plan");
        let s = |stage| 1e3 * timer.of(stage);
        steps.push([
            s(Stage::LoadCad),
            s(Stage::LoadScan),
            s(Stage::Tag) + s(Stage::Visibility),
            s(Stage::Register),
            s(Stage::Evaluate),
        ]);
        outcome
    });
    let extra = cases::seam_plan_json(&outcome, toe, &steps);
    bench.record(&format!("plan_seams_fine_{}", tc.size), &stat, extra);
}

/// `robot::plan` over one seam of 3,334 path points (10,002 targets: approach, weld, retreat
/// each) for an OPW arm (ABB IRB 2600) and a UR10e: every target's eight IK solutions, the
/// configuration held along the seam (least joint travel), the turns, limits, the wrist and
/// the jumps, on the path of [`cases::robot_case`] (the wasm harness times the same).
fn bench_robot(bench: &mut Bench) {
    use weldpath::robot;
    for name in cases::ROBOTS {
        let (cell, points) = cases::robot_case(name).expect("the IK case");
        let (stat, (plan, checks)) = bench.time(|| robot::plan(&points, true, &cell));
        assert!(checks.is_empty(), "the bench path is solvable: {checks:?}");
        assert!(plan.seams[0].configuration.is_some());
        bench.record(
            &cases::robot_key(name),
            &stat,
            json!({"targets": 3 * points.len(), "points": points.len(), "robot": name}),
        );
    }
}

/// Writes `native.json` (every measurement so far) under `out`.
fn write_native(bench: &Bench, out: &Path, load_start: Value, quick: bool) {
    let started_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
        - bench.started.elapsed().as_secs_f64();
    let native = json!({
        "started_unix": started_unix.round(),
        "load_average_start": load_start,
        "load_average_end": load_average(),
        "implementation": "weldpath native",
        "threads": 1,
        "quick": quick,
        "only": std::env::var("WELDPATH_BENCH_ONLY").ok(),
        "total_s": round(bench.started.elapsed().as_secs_f64(), 1),
        "cases": Value::Object(bench.cases.clone()),
    });
    std::fs::write(
        out.join("native.json"),
        serde_json::to_string_pretty(&native).expect("json"),
    )
    .expect("write native.json");
    eprintln!(
        "wrote {} ({:.0} s)",
        out.join("native.json").display(),
        bench.started.elapsed().as_secs_f64()
    );
}

/// The 1, 5 and 15 minute load averages (the machine is shared), when Linux tells them.
fn load_average() -> Value {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let v: Vec<f64> = text
        .split_whitespace()
        .take(3)
        .filter_map(|x| x.parse().ok())
        .collect();
    json!(v)
}

/// `p_world = R(q)^T p_scan + t` (bun.conf's convention, see the data's README), in mm.
fn world_from_scan(t: [f64; 3], q: [f64; 4]) -> DAffine3 {
    let r = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize());
    DAffine3::from_mat3_translation(r.transpose(), DVec3::from_array(t) * 1000.0)
}

/// The bunny cases: each range scan (mm, as binary PLY) and the visible samples of the model
/// from the scanner's side; ICP from the truth perturbed by 3 deg / 5 mm about the model's
/// centre. `None` when the data is absent.
fn bunny(bench: &mut Bench, dir: &Path) -> Option<Vec<Value>> {
    let conf = std::fs::read_to_string(dir.join("bun.conf")).ok()?;
    let model_bytes = std::fs::read(dir.join("bun_zipper.ply")).ok()?;
    let model = io::read_cad(&model_bytes, "bun_zipper.ply", Units::M).expect("bunny model");
    let corners = corners_of(&model).expect("the bunny model");
    let centre = model.aabb().expect("model").center();
    let cad = Cad::from_mesh(model, "bun_zipper.ply", String::new()).expect("bunny CAD");
    let mut list = Vec::new();
    for (k, line) in conf.lines().filter(|l| l.starts_with("bmesh")).enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let name = f[1].trim_end_matches(".ply");
        let v: Vec<f64> = f[2..9].iter().map(|x| x.parse().expect("number")).collect();
        let truth = world_from_scan([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]]).inverse();
        let path = dir.join(f[1]);
        let original = std::fs::read(&path).ok()?;
        if k == 0 {
            let (stat, mesh) = bench.time(|| {
                let bytes = std::fs::read(&path).expect("read");
                io::read_scan(&bytes, f[1], Units::M).expect("bunny scan")
            });
            bench.record(
                &format!("parse_ply_ascii_{name}"),
                &stat,
                json!({"file_bytes": original.len(), "points": mesh.positions.len()}),
            );
        }
        let scan_mesh = io::read_scan(&original, f[1], Units::M).expect("bunny scan");
        let scan_file = format!("bunny/{name}.ply");
        bench.write(&scan_file, &io::ply::write_binary(&scan_mesh));
        // The start: the truth moved by 3 deg and 5 mm about the model's centre (model frame).
        let m = sample::misplacement(3.0, 5.0, 500 + k as u64);
        let perturb = DAffine3::from_translation(centre + m.translation)
            * DAffine3::from_mat3(m.matrix3)
            * DAffine3::from_translation(-centre);
        let initial = truth * perturb;
        // The scanner looks down -z of the scan's frame (the Cyberware frame; the scans' normals
        // face +z): a distant narrow camera above the scan's centre, on the model at the start.
        let c = scan_mesh.aabb().expect("scan").center();
        let distance = 1500.0;
        let view = View {
            eye: (c + DVec3::Z * distance).to_array(),
            target: c.to_array(),
            up: [0.0, 1.0, 0.0],
            fov_y_deg: 2.0 * (130.0_f64 / distance).atan().to_degrees(),
            width: 1024,
            height: 1024,
            near: distance - 400.0,
            far: distance + 400.0,
        };
        let depth = plan::render_cad(&cad, &view, &initial);
        let config = Config {
            samples: scan_mesh.positions.len(),
            ..Config::default()
        };
        let surface = plan::visible_cad(&cad, &depth, &view.clip_from_robot(), &initial, &config);
        let visible_file = format!("bunny/{name}_visible.ply");
        let bytes = surface_file(&surface);
        bench.write(&visible_file, &bytes);
        let surface = read_surface(&bytes, &visible_file).expect("visible samples");
        // Sanity of the convention: scan points to the model at the truth.
        let placed: Vec<Vec3> = cad
            .mesh
            .positions
            .iter()
            .map(|p| truth.transform_point3(p.as_dvec3()).as_vec3())
            .collect();
        let index = PointIndex::new(&placed);
        let mut d: Vec<f64> = scan_mesh
            .positions
            .iter()
            .step_by(20)
            .filter_map(|p| index.nearest(*p).map(|x| x.1 as f64))
            .collect();
        let med = median(&mut d);
        eprintln!(
            "bunny {name}: {} scan points, {} visible model samples, median scan-to-model-vertex {med:.3} mm at the truth",
            scan_mesh.positions.len(),
            surface.len()
        );
        let input = IcpInput {
            key_suffix: name.to_string(),
            surface: &surface,
            scan_mesh: &scan_mesh,
            truth,
            initial,
            corners,
        };
        bench_icp(bench, &input);
        let mut entry = json!({
            "suffix": name, "group": "bunny", "scan_points": scan_mesh.positions.len(),
            "source": format!("cases/{visible_file}"), "target": format!("cases/{scan_file}"),
            "truth": pose_json(&truth), "initial": pose_json(&initial),
            "corners": corners.iter().map(|c| c.to_array()).collect::<Vec<_>>(),
            "truth_check_median_mm": round(med, 4),
        });
        if k == 0 {
            // The original ASCII file (metres), whose parsing both sides time.
            entry["original"] = json!(path.display().to_string());
        }
        list.push(entry);
    }
    Some(list)
}
