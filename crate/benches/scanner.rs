//! One 1280 x 1024 stripe image of the sample part to a meshed 3D patch: the structured-light
//! scanner's reconstruction time (the paper: 40 ms per image). Not a test: it prints the median
//! and the fastest of 30 runs after 3 warm-up runs.
//!
//! `cargo bench -p weldpath --bench scanner`

use std::time::{Duration, Instant};

use weldpath::sample::{self, TJointParams};
use weldpath::scanner::{self, ImageModel};

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, Duration) {
    for _ in 0..3 {
        std::hint::black_box(f());
    }
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed()
        })
        .collect();
    times.sort();
    (times[runs / 2], times[0])
}

fn main() {
    let calibration = scanner::sample_calibration();
    let pose = scanner::sample_pose();
    let robot_from_cad = sample::misplacement(
        sample::SAMPLE_ROTATION_DEG,
        sample::SAMPLE_TRANSLATION_MM,
        sample::SAMPLE_MISPLACEMENT_SEED,
    );
    let part = sample::t_joint(&TJointParams::default()).transformed(&robot_from_cad);
    let t = Instant::now();
    let sim = scanner::simulate(&part, &calibration, &pose, &ImageModel::realistic(), 1);
    let simulate = t.elapsed();
    let png = weldpath::io::image::write_png(&sim.image);
    let runs = 30;
    let (median, fastest) = time(runs, || {
        scanner::reconstruct(&sim.image, &calibration, &pose, "bench.png")
    });
    let patch = scanner::reconstruct(&sim.image, &calibration, &pose, "bench.png");
    let (vertices, triangles) = patch
        .as_ref()
        .map(|r| (r.mesh.positions.len(), r.mesh.triangles.len()))
        .unwrap_or((0, 0));
    println!(
        "reconstruct 1280x1024 8-bit image -> meshed patch ({vertices} vertices, {triangles} triangles): median {:.2} ms, min {:.2} ms over {runs} runs",
        median.as_secs_f64() * 1e3,
        fastest.as_secs_f64() * 1e3
    );
    let (median, fastest) = time(runs, || weldpath::io::image::read(&png, "bench.png"));
    println!(
        "decode the {} kB PNG: median {:.2} ms, min {:.2} ms",
        png.len() / 1024,
        median.as_secs_f64() * 1e3,
        fastest.as_secs_f64() * 1e3
    );
    let (median, fastest) = time(runs, || {
        scanner::scan_png(&png, "bench.png", &calibration, &pose)
    });
    println!(
        "PNG bytes -> meshed patch (decode + reconstruct): median {:.2} ms, min {:.2} ms",
        median.as_secs_f64() * 1e3,
        fastest.as_secs_f64() * 1e3
    );
    println!(
        "(simulating the image took {:.0} ms, once)",
        simulate.as_secs_f64() * 1e3
    );
}
