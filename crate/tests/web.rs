//! The browser boundary ([`weldpath::web::Session`]) in headless Chromium:
//! `cargo test -p weldpath --target wasm32-unknown-unknown --test web` (the runner is set in
//! .cargo/config.toml). Skipped natively. The sample job is generated once, in-test.
//!
//! The tests run in a dedicated worker, as the app's session does, and every test is async and
//! yields to the browser between its heavy steps ([`breathe`]): the runner polls the page over
//! WebDriver with a fixed limit, and a test that held the thread for 20 s on a busy machine
//! failed the run. No single step here takes more than about a second.
#![cfg(target_arch = "wasm32")]
#![allow(clippy::unwrap_used)]

use std::collections::HashMap;
use std::rc::Rc;

use glam::{DAffine3, DMat4};
use js_sys::{Function, Reflect};
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_futures::JsFuture;
use wasm_bindgen_test::*;
use weldpath::export::{self, Sources};
use weldpath::io::Units;
use weldpath::job::{Config, Job};
use weldpath::plan::{self, Cad, NoHooks, Pipeline, Request, Scan, ScanBuilder};
use weldpath::web::Session;

wasm_bindgen_test_configure!(run_in_dedicated_worker);

struct Sample {
    files: HashMap<String, Vec<u8>>,
    job: Job,
    /// Where the real part is (the simulation's robot_from_cad).
    robot_from_cad_true: DAffine3,
}

thread_local! {
    static SAMPLE: std::cell::OnceCell<Rc<Sample>> = const { std::cell::OnceCell::new() };
}

/// The sample job (seed 1, as `weldpath sample` writes it), made once for all tests.
fn sample() -> Rc<Sample> {
    SAMPLE.with(|s| {
        s.get_or_init(|| {
            let job = weldpath::sample::sample_job(1);
            let files = weldpath::sample::files(&job).into_iter().collect();
            Rc::new(Sample {
                files,
                job: job.job,
                robot_from_cad_true: job.robot_from_cad_true,
            })
        })
        .clone()
    })
}

/// Logs how long a test took when dropped (`-- --nocapture` shows it): no test may hold the
/// runner for long.
struct Timed(&'static str, f64);

fn timed(name: &'static str) -> Timed {
    Timed(name, js_sys::Date::now())
}

impl Drop for Timed {
    fn drop(&mut self) {
        console_log!("{}: {:.0} ms", self.0, js_sys::Date::now() - self.1);
    }
}

/// Lets the browser run its own tasks (the test runner's polling) before going on.
async fn breathe() {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        let global = js_sys::global();
        let set_timeout: Function = Reflect::get(&global, &JsValue::from_str("setTimeout"))
            .unwrap()
            .dyn_into()
            .unwrap();
        set_timeout
            .call2(&global, &resolve, &JsValue::from(0))
            .unwrap();
    });
    JsFuture::from(promise).await.unwrap();
}

fn get(value: &JsValue, key: &str) -> JsValue {
    Reflect::get(value, &JsValue::from_str(key)).unwrap()
}

fn message(error: JsValue) -> String {
    let error: js_sys::Error = error.dyn_into().expect("a JS Error");
    String::from(error.message())
}

fn identity() -> Vec<f64> {
    DMat4::IDENTITY.to_cols_array().to_vec()
}

fn clicks(job: &Job) -> JsValue {
    serde_wasm_bindgen::to_value(&job.clicks).unwrap()
}

fn view(job: &Job) -> JsValue {
    serde_wasm_bindgen::to_value(&job.view.unwrap()).unwrap()
}

/// A session with the sample's CAD, scan and job settings.
fn loaded(s: &Sample) -> Session {
    let session = Session::new();
    let cad = session
        .load_cad(
            s.files["tjoint.stl"].clone(),
            "tjoint.stl",
            "mm",
            None,
            None,
        )
        .unwrap();
    assert_eq!(get(&cad, "triangles").as_f64(), Some(52.0));
    let positions: js_sys::Float32Array = get(&cad, "positions").dyn_into().unwrap();
    assert_eq!(
        positions.length() as f64,
        3.0 * get(&cad, "vertices").as_f64().unwrap()
    );
    let scan = session
        .add_scan(s.files["scan.ply"].clone(), "scan.ply", "mm", None, None)
        .unwrap();
    assert!(get(&scan, "points").as_f64().unwrap() > 10_000.0);
    let text = String::from_utf8(s.files["job.json"].clone()).unwrap();
    session.parse_job(&text, "job.json").unwrap();
    session
}

/// What `weldpath plan --cad tjoint.stl --scan scan.ply --job job.json` computes: the core's
/// pipeline on the same bytes.
fn core_plan(s: &Sample) -> (String, String) {
    let config = &s.job.config;
    let cad = Cad::from_bytes(&s.files["tjoint.stl"], "tjoint.stl", Units::Mm).unwrap();
    let scan = Scan::from_bytes(&s.files["scan.ply"], "scan.ply", Units::Mm).unwrap();
    let view = s.job.view.unwrap();
    let request = Request {
        clicks: &s.job.clicks,
        clicks_file: "job.json",
        view: &view,
        view_file: "job.json",
        initial_robot_from_cad: DAffine3::IDENTITY,
    };
    let outcome = Pipeline::new(config)
        .run(&cad, &scan, &request, &mut NoHooks)
        .unwrap();
    assert!(outcome.go, "{:?}", outcome.checks);
    let sources = Sources {
        cad: Some(("tjoint.stl".into(), cad.sha256.clone())),
        scan: ("scan.ply".into(), scan.sha256.clone()),
    };
    (
        export::xml::write(&outcome, &sources),
        export::rapid::write(&outcome, &sources, &config.rapid),
    )
}

/// A session with the sample's CAD, `scan` as its scan (a file of the sample, or a stripe
/// image with the sample's calibration and pose) and the job's settings, registered from
/// the job's view: the verdict.
async fn registered(s: &Sample, scan: &str) -> (Session, JsValue) {
    let session = Session::new();
    session
        .load_cad(
            s.files["tjoint.stl"].clone(),
            "tjoint.stl",
            "mm",
            None,
            None,
        )
        .unwrap();
    if scan.ends_with(".png") {
        let text = |name: &str| String::from_utf8(s.files[name].clone()).unwrap();
        session
            .add_stripe_scan(
                &s.files[scan],
                scan,
                &text("scanner-calibration.json"),
                "scanner-calibration.json",
                &text("scanner-pose.json"),
                "scanner-pose.json",
                None,
            )
            .unwrap();
    } else {
        session
            .add_scan(s.files[scan].clone(), scan, "mm", None, None)
            .unwrap();
    }
    let text = String::from_utf8(s.files["job.json"].clone()).unwrap();
    session.parse_job(&text, "job.json").unwrap();
    breathe().await;
    session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    breathe().await;
    let on_step = Function::new_with_args("p", "return true;");
    let verdict = register(&session, s, &on_step).await.unwrap();
    (session, verdict)
}

async fn register(session: &Session, s: &Sample, on_step: &Function) -> Result<JsValue, String> {
    let promise = session
        .register(clicks(&s.job), &identity(), on_step.clone())
        .map_err(message)?;
    JsFuture::from(promise).await.map_err(message)
}

#[wasm_bindgen_test]
async fn tags_the_sample_clicks_like_the_core() {
    let _t = timed("tags_the_sample_clicks_like_the_core");
    let s = sample();
    breathe().await;
    let session = loaded(&s);
    let tagged = session.tag(clicks(&s.job)).unwrap();
    assert_eq!(get(&tagged, "frame").as_string().as_deref(), Some("cad"));
    let points: js_sys::Array = get(&tagged, "points").dyn_into().unwrap();
    assert_eq!(points.length(), 5);
    let cad = Cad::from_bytes(&s.files["tjoint.stl"], "tjoint.stl", Units::Mm).unwrap();
    let control = Pipeline::new(&Config::default())
        .tag(&cad, &s.job.clicks, "c", &mut NoHooks)
        .unwrap();
    for (k, c) in control.iter().enumerate() {
        let p2: Vec<f64> =
            serde_wasm_bindgen::from_value(get(&points.get(k as u32), "p2")).unwrap();
        assert_eq!(p2, c.p2.to_array().to_vec());
    }
}

#[wasm_bindgen_test]
async fn errors_are_js_errors_with_the_core_message() {
    let _t = timed("errors_are_js_errors_with_the_core_message");
    let session = Session::new();
    let e = message(
        session
            .load_cad(b"solid x\nfacet".to_vec(), "bracket.stl", "mm", None, None)
            .unwrap_err(),
    );
    assert!(e.contains("bracket.stl"), "{e}");
    let e = message(
        session
            .load_cad(b"abc".to_vec(), "bracket.doc", "mm", None, None)
            .unwrap_err(),
    );
    assert!(
        e.contains("unknown file type") && e.contains("bracket.doc"),
        "{e}"
    );
    let e = message(
        session
            .load_cad(b"abc".to_vec(), "bracket.stl", "cubits", None, None)
            .unwrap_err(),
    );
    assert!(e.contains("cubits"), "{e}");
    let e = message(
        session
            .parse_job("{\"weldpath_job\": 1,\n \"clicks\": 3}", "my-job.json")
            .unwrap_err(),
    );
    assert!(e.contains("my-job.json") && e.contains("line 2"), "{e}");
    let e = message(session.export_xml().unwrap_err());
    assert!(e.contains("no verdict"), "{e}");

    let s = sample();
    breathe().await;
    let session = loaded(&s);
    breathe().await;
    let away = serde_wasm_bindgen::to_value(&[weldpath::job::Click {
        origin: [0.0, 0.0, 1000.0],
        direction: [0.0, 0.0, 1.0],
    }])
    .unwrap();
    let e = message(session.tag(away).unwrap_err());
    assert!(e.contains("click 1 does not hit the CAD model"), "{e}");
    let on_step = Function::new_with_args("p", "return true;");
    let e = message(
        session
            .register(clicks(&s.job), &identity(), on_step)
            .unwrap_err(),
    );
    assert!(e.contains("compute visibility"), "{e}");
}

#[wasm_bindgen_test]
async fn cpu_visibility_registration_and_export_match_the_core() {
    let _t = timed("cpu_visibility_registration_and_export_match_the_core");
    let s = sample();
    breathe().await;
    let session = loaded(&s);
    let visible = session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    assert!(get(&visible, "samples").as_f64().unwrap() > 10_000.0);
    breathe().await;
    let steps = js_sys::Array::new();
    let on_step = Function::new_with_args("p", "this.push(p); return Promise.resolve(true);");
    let on_step: Function = on_step.bind0(&steps);
    let verdict = register(&session, &s, &on_step).await.unwrap();
    assert_eq!(get(&verdict, "verdict").as_string().as_deref(), Some("GO"));
    let checks = js_sys::Array::from(&get(&verdict, "checks"));
    assert_eq!(checks.length(), 0);
    assert!(steps.length() >= 3, "progress after every step");
    let last = steps.get(steps.length() - 1);
    assert_eq!(
        get(&last, "iteration").as_f64(),
        get(&verdict, "iterations").as_f64()
    );
    // The stages' times come from the pipeline's hook, as the CLI's report does.
    let timings = get(&verdict, "timings");
    for stage in [
        "load_cad",
        "load_scan",
        "visibility",
        "tag",
        "register",
        "evaluate",
    ] {
        let t = get(&timings, stage).as_f64();
        assert!(t.is_some_and(|t| t >= 0.0), "{stage}: {t:?}");
    }
    breathe().await;
    let (xml, rapid) = core_plan(&s);
    assert_eq!(session.export_xml().unwrap(), xml);
    assert_eq!(session.export_rapid().unwrap(), rapid);
    assert!(xml.contains("verdict=\"go\""));
}

#[wasm_bindgen_test]
async fn a_threshold_the_fit_cannot_meet_is_no_go_with_its_check() {
    let _t = timed("a_threshold_the_fit_cannot_meet_is_no_go_with_its_check");
    let s = sample();
    let (session, verdict) = registered(&s, "scan.ply").await;
    assert_eq!(get(&verdict, "verdict").as_string().as_deref(), Some("GO"));
    let mut config = s.job.config.clone();
    config.thresholds.global_mm = 1e-6;
    session
        .set_config(serde_wasm_bindgen::to_value(&config).unwrap())
        .unwrap();
    breathe().await;
    let verdict = session.reevaluate().unwrap();
    assert_eq!(
        get(&verdict, "verdict").as_string().as_deref(),
        Some("NO-GO")
    );
    let checks = js_sys::Array::from(&get(&verdict, "checks"));
    assert_eq!(checks.length(), 1);
    let check = checks.get(0);
    assert_eq!(
        get(&check, "check").as_string().as_deref(),
        Some("global_rmse")
    );
    assert_eq!(get(&check, "threshold_mm").as_f64(), Some(1e-6));
    let rmse = get(&check, "rmse_mm").as_f64().unwrap();
    assert!(rmse > 0.001 && rmse < 0.1, "{rmse}");
    let failed: Vec<String> = serde_wasm_bindgen::from_value(get(&verdict, "failed")).unwrap();
    assert_eq!(failed.len(), 1);
    assert!(failed[0].starts_with("global RMSE"), "{failed:?}");
    let e = message(session.export_xml().unwrap_err());
    assert!(e.starts_with("NO-GO"), "{e}");
}

#[wasm_bindgen_test]
async fn the_distance_view_has_one_value_per_scan_point() {
    let _t = timed("the_distance_view_has_one_value_per_scan_point");
    let s = sample();
    let (session, _) = registered(&s, "scan.ply").await;
    let d = session.scan_deviations(5.0).unwrap();
    let points = weldpath::io::read_scan(&s.files["scan.ply"], "scan.ply", Units::Mm).unwrap();
    assert_eq!(d.len(), points.positions.len());
    let close = d.iter().filter(|v| v.abs() < 0.3).count();
    assert!(
        close as f64 > 0.9 * d.len() as f64,
        "{close} of {}",
        d.len()
    );
}

/// The browser's exports of a golden case (crate/tests/cases/<case>) are its expected files.
async fn golden(case: &str, scan: &str, xml: &str, rapid: &str) {
    let s = sample();
    let (session, verdict) = registered(&s, scan).await;
    assert_eq!(
        get(&verdict, "verdict").as_string().as_deref(),
        Some("GO"),
        "{case}"
    );
    assert_eq!(session.export_xml().unwrap(), xml, "{case}: path.xml");
    assert_eq!(session.export_rapid().unwrap(), rapid, "{case}: path.mod");
}

#[wasm_bindgen_test]
async fn golden_sample() {
    let _t = timed("golden_sample");
    golden(
        "sample",
        "scan.ply",
        include_str!("cases/sample/path.xml"),
        include_str!("cases/sample/path.mod"),
    )
    .await;
}

#[wasm_bindgen_test]
async fn golden_meshed_scan() {
    let _t = timed("golden_meshed_scan");
    golden(
        "meshed-scan",
        "scan-meshed.ply",
        include_str!("cases/meshed-scan/path.xml"),
        include_str!("cases/meshed-scan/path.mod"),
    )
    .await;
}

#[wasm_bindgen_test]
async fn golden_stripe_image() {
    let _t = timed("golden_stripe_image");
    golden(
        "stripe-image",
        "stripes.png",
        include_str!("cases/stripe-image/path.xml"),
        include_str!("cases/stripe-image/path.mod"),
    )
    .await;
}

#[wasm_bindgen_test]
async fn golden_online() {
    let _t = timed("golden_online");
    let s = sample();
    let session = Session::new();
    session
        .add_scan(s.files["scan.ply"].clone(), "scan.ply", "mm", None, None)
        .unwrap();
    breathe().await;
    let clicks: weldpath::job::Clicks =
        weldpath::job::Clicks::from_json(include_str!("cases/online/clicks.json"), "clicks.json")
            .unwrap();
    let verdict = session
        .plan_online(serde_wasm_bindgen::to_value(&clicks.clicks).unwrap())
        .unwrap();
    assert_eq!(get(&verdict, "verdict").as_string().as_deref(), Some("GO"));
    assert_eq!(
        session.export_xml().unwrap(),
        include_str!("cases/online/path.xml")
    );
    assert_eq!(
        session.export_rapid().unwrap(),
        include_str!("cases/online/path.mod")
    );
}

#[wasm_bindgen_test]
async fn registration_can_be_cancelled_between_steps() {
    let _t = timed("registration_can_be_cancelled_between_steps");
    let s = sample();
    breathe().await;
    let session = loaded(&s);
    session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    let on_step = Function::new_with_args("p", "return p.iteration < 2;");
    let e = register(&session, &s, &on_step).await.unwrap_err();
    assert_eq!(e, "cancelled");
    // Moving the part invalidates visibility.
    let mut moved = identity();
    moved[12] = 5.0;
    let e = message(
        session
            .register(
                clicks(&s.job),
                &moved,
                Function::new_with_args("p", "return true;"),
            )
            .unwrap_err(),
    );
    assert!(e.contains("compute visibility again"), "{e}");
}

#[wasm_bindgen_test]
async fn a_depth_buffer_equal_to_the_cpu_one_agrees_fully() {
    let _t = timed("a_depth_buffer_equal_to_the_cpu_one_agrees_fully");
    let s = sample();
    breathe().await;
    let session = loaded(&s);
    let cad = Cad::from_bytes(&s.files["tjoint.stl"], "tjoint.stl", Units::Mm).unwrap();
    let v = s.job.view.unwrap();
    let depth = plan::render_cad(&cad, &v, &DAffine3::IDENTITY);
    let agreement = session
        .visibility_agreement(depth.depth.clone(), view(&s.job), &identity())
        .unwrap();
    assert_eq!(agreement, 1.0);
    // An empty buffer (nothing drawn) shows everything in the frustum: far from agreeing.
    let empty = vec![1.0; depth.depth.len()];
    let agreement = session
        .visibility_agreement(empty, view(&s.job), &identity())
        .unwrap();
    assert!(agreement < 0.9, "{agreement}");
    breathe().await;
    // The GPU path with the CPU's buffer is the CPU path.
    let clip = Session::clip_from_robot(view(&s.job)).unwrap();
    assert_eq!(clip, v.clip_from_robot().to_cols_array().to_vec());
    let gpu = session
        .compute_visibility(
            depth.depth,
            v.width,
            v.height,
            &clip,
            &identity(),
            view(&s.job),
        )
        .unwrap();
    let cpu = session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    assert_eq!(get(&gpu, "samples").as_f64(), get(&cpu, "samples").as_f64());
    assert_eq!(
        get(&gpu, "gpuSamples").as_f64(),
        get(&cpu, "samples").as_f64()
    );
    assert_eq!(get(&gpu, "agreement").as_f64(), Some(1.0));
    let e = message(
        session
            .compute_visibility(
                vec![1.0; 10],
                v.width,
                v.height,
                &clip,
                &identity(),
                view(&s.job),
            )
            .unwrap_err(),
    );
    assert!(e.contains("depth buffer"), "{e}");
}

#[wasm_bindgen_test]
async fn a_job_round_trips_to_the_same_file() {
    let _t = timed("a_job_round_trips_to_the_same_file");
    let s = sample();
    let session = Session::new();
    let text = String::from_utf8(s.files["job.json"].clone()).unwrap();
    let job = session.parse_job(&text, "job.json").unwrap();
    assert_eq!(session.make_job(job).unwrap(), text);
}

#[wasm_bindgen_test]
async fn scan_patches_merge_like_the_cli() {
    let _t = timed("scan_patches_merge_like_the_cli");
    let s = sample();
    breathe().await;
    let session = Session::new();
    let bytes = &s.files["scan.ply"];
    session
        .add_scan(bytes.clone(), "a.ply", "mm", None, None)
        .unwrap();
    // The second patch with its digest computed by the caller (the worker's Web Crypto).
    let given = plan::sha256_hex(bytes).to_uppercase();
    let info = session
        .add_scan(bytes.clone(), "b.ply", "mm", Some(given), None)
        .unwrap();
    let mut builder = ScanBuilder::new();
    for name in ["a.ply", "b.ply"] {
        builder
            .add_file(bytes.clone(), name, Units::Mm, None)
            .unwrap();
    }
    let scan = builder.finish();
    assert_eq!(get(&info, "sha256").as_string().unwrap(), scan.sha256);
    // `sha256sum a.ply b.ply | cut -d' ' -f1 | sha256sum`.
    let one = plan::sha256_hex(bytes);
    assert_eq!(
        scan.sha256,
        plan::sha256_hex(format!("{one}\n{one}\n").as_bytes())
    );
    // A digest that is not one is refused, naming the file.
    let e = message(
        session
            .add_scan(bytes.clone(), "c.ply", "mm", Some("12ab".into()), None)
            .unwrap_err(),
    );
    assert!(e.contains("c.ply") && e.contains("SHA-256"), "{e}");
    assert_eq!(get(&info, "name").as_string().unwrap(), "a.ply + b.ply");
    assert_eq!(
        get(&info, "points").as_f64().unwrap(),
        scan.mesh.positions.len() as f64
    );
}

#[wasm_bindgen_test]
async fn a_stripe_image_becomes_the_cores_patch_with_its_detection() {
    let _t = timed("a_stripe_image_becomes_the_cores_patch_with_its_detection");
    let s = sample();
    breathe().await;
    let text = |name: &str| String::from_utf8(s.files[name].clone()).unwrap();
    let (calibration, pose) = (text("scanner-calibration.json"), text("scanner-pose.json"));
    let image = &s.files["stripes.png"];
    let session = Session::new();
    let info = session
        .add_stripe_scan(
            image,
            "stripes.png",
            &calibration,
            "scanner-calibration.json",
            &pose,
            "scanner-pose.json",
            None,
        )
        .unwrap();
    // The patch the core (and the CLI) makes of the same files.
    let c = weldpath::scanner::Calibration::from_json(&calibration, "c").unwrap();
    let p = DAffine3::from_mat4(weldpath::job::parse_pose(&pose, "p").unwrap());
    let patch = weldpath::scanner::scan_png(image, "stripes.png", &c, &p).unwrap();
    let scan = Scan::from_mesh(patch, "stripes.png", plan::sha256_hex(image));
    breathe().await;
    assert_eq!(get(&info, "name").as_string().unwrap(), "stripes.png");
    assert_eq!(get(&info, "sha256").as_string().unwrap(), scan.sha256);
    assert_eq!(
        get(&info, "points").as_f64().unwrap(),
        scan.mesh.positions.len() as f64
    );
    let positions: js_sys::Float32Array = get(&info, "positions").dyn_into().unwrap();
    let flat: Vec<f32> = scan
        .mesh
        .positions
        .iter()
        .flat_map(|v| v.to_array())
        .collect();
    assert_eq!(positions.to_vec(), flat);
    // The detection drawn over the image.
    let d = get(&info, "detection");
    assert_eq!(get(&d, "width").as_f64(), Some(1280.0));
    assert_eq!(get(&d, "referenceIndex").as_f64(), Some(45.0));
    let stripes: js_sys::Int32Array = get(&d, "stripes").dyn_into().unwrap();
    let offsets: js_sys::Uint32Array = get(&d, "offsets").dyn_into().unwrap();
    let points: js_sys::Float32Array = get(&d, "points").dyn_into().unwrap();
    assert_eq!(offsets.length(), stripes.length() + 1);
    assert_eq!(2 * offsets.get_index(stripes.length()), points.length());
    assert!(stripes.to_vec().contains(&45));
    let stats = get(&d, "stats");
    assert!(get(&stats, "indexed_centres").as_f64().unwrap() > 20_000.0);
    // A bad calibration names its file; the session's scan is untouched.
    let error = session
        .add_stripe_scan(
            image,
            "stripes.png",
            "{\"weldpath_scanner\": 1}",
            "bad.json",
            &pose,
            "p.json",
            None,
        )
        .unwrap_err();
    assert!(message(error).contains("bad.json"));
    let again = session
        .add_stripe_scan(
            image,
            "x.png",
            &calibration,
            "c.json",
            "[1, 2, 3]",
            "pose.json",
            None,
        )
        .unwrap_err();
    assert!(message(again).contains("pose.json"));
}

#[wasm_bindgen_test]
async fn golden_no_go() {
    let _t = timed("golden_no_go");
    use weldpath::scanner::{self, BitDepth, Calibration, ImageModel};
    let s = sample();
    let text = |name: &str| String::from_utf8(s.files[name].clone()).unwrap();
    let calibration = Calibration::from_json(&text("scanner-calibration.json"), "c").unwrap();
    let pose =
        DAffine3::from_mat4(weldpath::job::parse_pose(&text("scanner-pose.json"), "p").unwrap());
    let placement = DAffine3::from_mat4(
        weldpath::job::parse_pose(include_str!("cases/no-go/placement.json"), "placement.json")
            .unwrap(),
    );
    let lean = weldpath::io::read_cad(
        include_bytes!("cases/no-go/tjoint-lean.stl"),
        "tjoint-lean.stl",
        Units::Mm,
    )
    .unwrap()
    .transformed(&placement);
    breathe().await;
    // The case's `weldpath scan simulate` with its defaults: seed 1, 8 bits, sensor noise 2
    // levels of 255, blur 0.5 px.
    let model = ImageModel {
        noise_sigma: 2.0 / 255.0,
        blur_sigma_px: 0.5,
        bit_depth: BitDepth::Eight,
        ..ImageModel::realistic()
    };
    let png = weldpath::io::image::write_png(
        &scanner::simulate(&lean, &calibration, &pose, &model, 1).image,
    );
    breathe().await;
    let session = Session::new();
    session
        .load_cad(
            s.files["tjoint.stl"].clone(),
            "tjoint.stl",
            "mm",
            None,
            None,
        )
        .unwrap();
    session
        .add_stripe_scan(
            &png,
            "lean.png",
            &text("scanner-calibration.json"),
            "scanner-calibration.json",
            &text("scanner-pose.json"),
            "scanner-pose.json",
            None,
        )
        .unwrap();
    session.parse_job(&text("job.json"), "job.json").unwrap();
    breathe().await;
    session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    let on_step = Function::new_with_args("p", "return true;");
    let verdict = register(&session, &s, &on_step).await.unwrap();
    let report: serde_json::Value =
        serde_json::from_str(include_str!("cases/no-go/report.json")).unwrap();
    assert_eq!(
        get(&verdict, "verdict").as_string().as_deref(),
        Some("NO-GO")
    );
    let failed: Vec<String> = serde_wasm_bindgen::from_value(get(&verdict, "failed")).unwrap();
    let expected: Vec<String> = serde_json::from_value(report["failed"].clone()).unwrap();
    assert_eq!(failed, expected);
    assert!(session.export_xml().is_err());
}

/// A copy of a saved result with `key` set to `value`.
fn with(record: &JsValue, key: &str, value: &JsValue) -> JsValue {
    let copy = js_sys::Object::assign(&js_sys::Object::new(), record.unchecked_ref());
    Reflect::set(&copy, &JsValue::from_str(key), value).unwrap();
    copy.into()
}

/// Issue 12: a result saved with the job reopens in a new session (a reload) with the same
/// files, settings, clicks and placement, and gives the same exports byte for byte without
/// registering; other inputs, or a damaged record, are refused naming what changed.
#[wasm_bindgen_test]
async fn issue_12_a_saved_result_reopens_only_with_its_inputs() {
    let _t = timed("issue_12_a_saved_result_reopens_only_with_its_inputs");
    let s = sample();
    breathe().await;
    let (session, verdict) = registered(&s, "scan.ply").await;
    let record = session.result().unwrap();
    let (xml, rapid) = (
        session.export_xml().unwrap(),
        session.export_rapid().unwrap(),
    );
    assert_eq!((xml.clone(), rapid.clone()), core_plan(&s));
    assert_eq!(
        get(&record, "xml").as_string().as_deref(),
        Some(xml.as_str())
    );
    assert_eq!(get(&record, "key").as_string().unwrap().len(), 64);
    drop(session);
    breathe().await;

    // A reload: a new session, the same files and job; nothing registered.
    let fresh = loaded(&s);
    let stale = |record: &JsValue, clicks: JsValue, pose: &[f64]| {
        message(
            fresh
                .restore_result(record.clone(), clicks, pose)
                .unwrap_err(),
        )
    };
    let fewer = serde_wasm_bindgen::to_value(&s.job.clicks[..s.job.clicks.len() - 1]).unwrap();
    assert!(stale(&record, fewer, &identity()).contains("because the points changed"));
    let mut moved = identity();
    moved[12] = 0.5;
    assert!(stale(&record, clicks(&s.job), &moved).contains("because the placement changed"));
    let damaged = with(&record, "xml", &JsValue::from_str(&xml.replace("go", "og")));
    assert!(stale(&damaged, clicks(&s.job), &identity()).contains("the saved result is damaged"));
    let damaged = with(&record, "inputs", &JsValue::from_str("{}"));
    assert!(stale(&damaged, clicks(&s.job), &identity()).contains("damaged"));
    assert!(
        fresh.export_xml().is_err(),
        "nothing restored by a refused record"
    );

    let again = fresh
        .restore_result(record.clone(), clicks(&s.job), &identity())
        .unwrap();
    assert_eq!(get(&again, "verdict").as_string().as_deref(), Some("GO"));
    assert_eq!(
        js_sys::JSON::stringify(&get(&again, "robotFromCad")).unwrap(),
        js_sys::JSON::stringify(&get(&verdict, "robotFromCad")).unwrap(),
        "the registered pose, exactly"
    );
    assert_eq!(
        get(&again, "globalRmseMm").as_f64(),
        get(&verdict, "globalRmseMm").as_f64()
    );
    assert_eq!(fresh.export_xml().unwrap(), xml);
    assert_eq!(fresh.export_rapid().unwrap(), rapid);

    // Other settings: the restored result no longer stands.
    let config = fresh.config().unwrap();
    let thresholds = get(&config, "thresholds");
    Reflect::set(&thresholds, &"global_mm".into(), &JsValue::from(0.4)).unwrap();
    let original = fresh.config().unwrap();
    fresh.set_config(config.clone()).unwrap();
    assert!(message(fresh.export_xml().unwrap_err()).contains("no verdict"));
    assert!(stale(&record, clicks(&s.job), &identity()).contains("because the settings changed"));
    fresh.set_config(original).unwrap();
    fresh
        .restore_result(record.clone(), clicks(&s.job), &identity())
        .unwrap();
    // The scan loaded again (even the same file): the result is taken back no more until
    // it is restored again, and another scan refuses it.
    fresh.clear_scan();
    assert!(fresh.export_rapid().is_err());
    assert!(stale(&record, clicks(&s.job), &identity()).contains("because the scan changed"));
    fresh
        .add_scan(s.files["scan.ply"].clone(), "scan.ply", "mm", None, None)
        .unwrap();
    fresh
        .restore_result(record, clicks(&s.job), &identity())
        .unwrap();
    assert_eq!(fresh.export_xml().unwrap(), xml);
}

/// Issue 12: a `.gltf` loaded with its `.bin` handed over beside it (`{name: Uint8Array}`, as the
/// page passes files picked together) is the GLB it came from; without it the message names the
/// missing file; a lenient reading's warning comes back in `warnings`.
#[wasm_bindgen_test]
async fn issue12_gltf_with_its_bin_beside_it() {
    let _t = timed("issue12_gltf_with_its_bin_beside_it");
    let s = sample();
    let glb = &s.files["tjoint.glb"];
    let u32_at = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = u32_at(12);
    let bin_at = 20 + json_len;
    let bin = &glb[bin_at + 8..bin_at + 8 + u32_at(bin_at)];
    let mut doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    doc["buffers"][0]["uri"] = serde_json::json!("tjoint.bin");
    let gltf = doc.to_string().into_bytes();

    let session = Session::new();
    let want = session
        .load_cad(glb.clone(), "tjoint.glb", "mm", None, None)
        .unwrap();
    let e = message(
        session
            .load_cad(gltf.clone(), "tjoint.gltf", "mm", None, None)
            .unwrap_err(),
    );
    assert!(
        e.contains("'tjoint.bin'")
            && e.contains("both files together")
            && e.ends_with("— tjoint.gltf"),
        "{e}"
    );
    let beside = js_sys::Object::new();
    Reflect::set(
        &beside,
        &"tjoint.bin".into(),
        &js_sys::Uint8Array::from(bin),
    )
    .unwrap();
    let got = session
        .load_cad(gltf, "tjoint.gltf", "mm", None, Some(beside))
        .unwrap();
    for key in ["triangles", "vertices", "aabbMin", "aabbMax"] {
        assert_eq!(
            format!("{:?}", get(&got, key)),
            format!("{:?}", get(&want, key)),
            "{key}"
        );
    }
    let positions = |v: &JsValue| js_sys::Float32Array::from(get(v, "positions")).to_vec();
    assert_eq!(positions(&got), positions(&want));
    let warnings: js_sys::Array = get(&got, "warnings").dyn_into().unwrap();
    assert_eq!(warnings.length(), 0);
    // An unpadded JSON chunk: read, with the warning.
    let mut text = String::from_utf8(glb[20..20 + json_len].to_vec()).unwrap();
    text.truncate(text.trim_end().len());
    if text.len() % 4 == 0 {
        text.push(' ');
    }
    let mut unpadded = b"glTF".to_vec();
    unpadded.extend(2u32.to_le_bytes());
    unpadded.extend(((20 + text.len() + glb.len() - bin_at) as u32).to_le_bytes());
    unpadded.extend((text.len() as u32).to_le_bytes());
    unpadded.extend(b"JSON");
    unpadded.extend(text.as_bytes());
    unpadded.extend(&glb[bin_at..]);
    let got = session
        .load_cad(unpadded, "unpadded.glb", "mm", None, None)
        .unwrap();
    let warnings: js_sys::Array = get(&got, "warnings").dyn_into().unwrap();
    assert_eq!(warnings.length(), 1);
    let w = warnings.get(0).as_string().unwrap();
    assert!(
        w.contains("not padded") && w.ends_with("— unpadded.glb"),
        "{w}"
    );
}

/// A tap from the sample scanner's eye at `aim` (CAD frame; the CAD at identity in the view).
fn tap(aim: glam::DVec3) -> weldpath::job::Click {
    let eye = weldpath::sample::sample_scanner().eye;
    weldpath::job::Click {
        origin: eye.to_array(),
        direction: (aim - eye).normalize().to_array(),
    }
}

/// The toe of the sample's +y bead (6 mm legs on the 10 mm web) on the base plate, between
/// x = -40 and x = 40: taps on the base plate just beside the bead (the seam is the line
/// y = 11, z = 10 between the plate's top and the bead's 45° face).
fn root_seam() -> weldpath::job::SeamSpec {
    weldpath::job::SeamSpec {
        name: "web root +y".into(),
        clicks: Vec::new(),
        follow: Some([
            tap(glam::DVec3::new(-40.0, 14.0, 10.0)),
            tap(glam::DVec3::new(40.0, 14.0, 10.0)),
        ]),
        torch: weldpath::seam::TorchAngles {
            work_angle_deg: Some(40.0),
            travel_angle_deg: 15.0,
            roll_deg: 0.0,
        },
    }
}

fn seams_js(seams: &[weldpath::job::SeamSpec]) -> JsValue {
    let out = js_sys::Object::new();
    Reflect::set(
        &out,
        &JsValue::from_str("seams"),
        &serde_wasm_bindgen::to_value(seams).unwrap(),
    )
    .unwrap();
    out.into()
}

fn vec3(value: &JsValue) -> glam::DVec3 {
    let v: [f64; 3] = serde_wasm_bindgen::from_value(value.clone()).unwrap();
    glam::DVec3::from_array(v)
}

#[wasm_bindgen_test]
async fn issue_14_a_job_of_seams_round_trips_through_parse_and_make() {
    let _t = timed("issue_14_a_job_of_seams_round_trips_through_parse_and_make");
    let s = sample();
    let mut job = s.job.clone();
    let tapped = weldpath::job::SeamSpec {
        name: "tacks".into(),
        clicks: job.clicks.clone(),
        follow: None,
        torch: weldpath::seam::TorchAngles::default(),
    };
    job.clicks.clear();
    job.seams = vec![root_seam(), tapped];
    job.config.seams.mode = weldpath::job::SeamMode::Adapt;
    let mut text = job.to_json();
    text.push('\n');
    let session = Session::new();
    let parsed = session.parse_job(&text, "job.json").unwrap();
    let seams = js_sys::Array::from(&get(&parsed, "seams"));
    assert_eq!(seams.length(), 2);
    assert_eq!(
        get(&seams.get(0), "name").as_string().unwrap(),
        "web root +y"
    );
    assert_eq!(
        get(&get(&seams.get(0), "torch"), "work_angle_deg").as_f64(),
        Some(40.0)
    );
    assert_eq!(session.make_job(parsed).unwrap(), text);
    assert_eq!(Job::from_json(&text, "job.json").unwrap(), job);
}

#[wasm_bindgen_test]
async fn issue_14_an_edge_followed_from_two_taps_lies_on_the_seam_line() {
    let _t = timed("issue_14_an_edge_followed_from_two_taps_lies_on_the_seam_line");
    let s = sample();
    let session = loaded(&s);
    let [start, end] = root_seam().follow.unwrap();
    let torch = serde_wasm_bindgen::to_value(&root_seam().torch).unwrap();
    let seam = session
        .follow_edge(
            "web root +y",
            serde_wasm_bindgen::to_value(&start).unwrap(),
            serde_wasm_bindgen::to_value(&end).unwrap(),
            torch.clone(),
        )
        .unwrap();
    assert_eq!(get(&seam, "kind").as_string().unwrap(), "followed");
    assert!((get(&seam, "lengthMm").as_f64().unwrap() - 80.0).abs() < 1e-3);
    let points = js_sys::Array::from(&get(&seam, "points"));
    // 80 mm every 5 mm, plus the end.
    assert_eq!(points.length(), 17);
    for (k, p) in points.iter().enumerate() {
        let point = vec3(&get(&p, "point"));
        let truth = glam::DVec3::new(-40.0 + 5.0 * k as f64, 11.0, 10.0);
        assert!((point - truth).length() < 1e-3, "point {k}: {point}");
        // The faces: the base plate's top (the reference face, the larger) and the bead's.
        let faces = js_sys::Array::from(&get(&p, "faces"));
        assert!((vec3(&faces.get(0)) - glam::DVec3::Z).length() < 1e-6);
        let bead = glam::DVec3::new(0.0, 1.0, 1.0).normalize();
        assert!((vec3(&faces.get(1)) - bead).length() < 1e-6);
        // The torch axis (z, into the seam): 40° up from the plate, 15° push along +x.
        let z = vec3(&get(&p, "zAxis"));
        let (w, t) = (40f64.to_radians(), 15f64.to_radians());
        let out = glam::DVec3::new(0.0, w.cos(), w.sin());
        let expected = glam::DVec3::X * t.sin() - out * t.cos();
        assert!((z - expected).length() < 1e-9, "point {k}: {z}");
        let approach = vec3(&get(&p, "approach"));
        assert!((point - approach).normalize().dot(z) > 1.0 - 1e-9);
    }
    // The same seam through tagSeams, as registration tags it.
    let all = session
        .tag_seams(serde_wasm_bindgen::to_value(&[root_seam()]).unwrap())
        .unwrap();
    let all = js_sys::Array::from(&get(&all, "seams"));
    let again = js_sys::Array::from(&get(&all.get(0), "points"));
    assert_eq!(again.length(), 17);

    // Both taps on the top of the web: outer edges only, no seam; the session is unchanged.
    let e = session
        .follow_edge(
            "top",
            serde_wasm_bindgen::to_value(&tap(glam::DVec3::new(-40.0, 0.0, 90.0))).unwrap(),
            serde_wasm_bindgen::to_value(&tap(glam::DVec3::new(40.0, 0.0, 90.0))).unwrap(),
            JsValue::UNDEFINED,
        )
        .unwrap_err();
    assert!(message(e).contains("no seam found for 'top'"));
    // A travel angle out of range is refused naming the seam and the field.
    let bad = js_sys::JSON::parse(r#"{"travel_angle_deg": 75, "roll_deg": 0}"#).unwrap();
    let e = session
        .follow_edge(
            "web root +y",
            serde_wasm_bindgen::to_value(&start).unwrap(),
            serde_wasm_bindgen::to_value(&end).unwrap(),
            bad,
        )
        .unwrap_err();
    let e = message(e);
    assert!(
        e.contains("travel_angle_deg") && e.contains("'web root +y'"),
        "{e}"
    );
    // A work angle beyond the seam's 135° opening, found once the seam is.
    let mut wide = root_seam();
    wide.torch.work_angle_deg = Some(150.0);
    let e = message(
        session
            .tag_seams(serde_wasm_bindgen::to_value(&[wide]).unwrap())
            .unwrap_err(),
    );
    assert!(
        e.contains("work_angle_deg is 150") && e.contains("135°"),
        "{e}"
    );
    let after = session
        .follow_edge(
            "web root +y",
            serde_wasm_bindgen::to_value(&start).unwrap(),
            serde_wasm_bindgen::to_value(&end).unwrap(),
            torch,
        )
        .unwrap();
    assert_eq!(js_sys::Array::from(&get(&after, "points")).length(), 17);
}

#[wasm_bindgen_test]
async fn issue_14_a_job_of_seams_registers_and_exports_version_2_like_the_core() {
    let _t = timed("issue_14_a_job_of_seams_registers_and_exports_version_2_like_the_core");
    let s = sample();
    let tapped = weldpath::job::SeamSpec {
        name: "tacks".into(),
        clicks: s.job.clicks[..2].to_vec(),
        follow: None,
        torch: weldpath::seam::TorchAngles::default(),
    };
    let seams = vec![root_seam(), tapped];
    let session = loaded(&s);
    breathe().await;
    session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    breathe().await;
    let on_step = Function::new_with_args("p", "return true;");
    let promise = session
        .register(seams_js(&seams), &identity(), on_step)
        .unwrap();
    let verdict = JsFuture::from(promise).await.unwrap();
    assert_eq!(get(&verdict, "verdict").as_string().unwrap(), "GO");
    let per_seam = js_sys::Array::from(&get(&verdict, "seams"));
    assert_eq!(per_seam.length(), 2);
    assert_eq!(
        get(&per_seam.get(0), "name").as_string().unwrap(),
        "web root +y"
    );
    assert_eq!(get(&per_seam.get(0), "go").as_bool(), Some(true));
    assert_eq!(get(&per_seam.get(0), "points").as_f64(), Some(17.0));
    assert_eq!(get(&per_seam.get(1), "points").as_f64(), Some(2.0));
    // Each followed point on the real seam: the true part's y = 11, z = 10 line.
    let (p0, dir) = (
        s.robot_from_cad_true
            .transform_point3(glam::DVec3::new(0.0, 11.0, 10.0)),
        s.robot_from_cad_true.transform_vector3(glam::DVec3::X),
    );
    let points = js_sys::Array::from(&get(&verdict, "points"));
    assert_eq!(points.length(), 19);
    let mut worst: f64 = 0.0;
    for p in points.iter().take(17) {
        assert_eq!(get(&p, "seam").as_f64(), Some(0.0));
        let weld = vec3(&get(&p, "weld"));
        worst = worst.max((weld - p0).reject_from_normalized(dir).length());
        let c = get(&p, "correctionMm").as_f64().unwrap();
        assert!((c - vec3(&get(&p, "correction")).length()).abs() < 1e-9);
    }
    console_log!("issue 14: worst followed point {worst:.4} mm off the true seam");
    assert!(worst < 0.1, "{worst}");
    assert!(get(&points.get(18), "correctionMm").is_null());

    // The exports: what the core writes for the same job (`weldpath plan` with these seams).
    let config = &s.job.config;
    let cad = Cad::from_bytes(&s.files["tjoint.stl"], "tjoint.stl", Units::Mm).unwrap();
    let scan = Scan::from_bytes(&s.files["scan.ply"], "scan.ply", Units::Mm).unwrap();
    let view = s.job.view.unwrap();
    let request = Request {
        clicks: &[],
        clicks_file: "job.json",
        view: &view,
        view_file: "job.json",
        initial_robot_from_cad: DAffine3::IDENTITY,
    };
    breathe().await;
    let pipeline = Pipeline::new(config);
    let control = pipeline
        .tag_seams(&cad, &seams, "job.json", &mut NoHooks)
        .unwrap();
    let outcome = pipeline
        .run_tagged(&cad, &scan, control, &request, &mut NoHooks)
        .unwrap();
    let sources = Sources {
        cad: Some(("tjoint.stl".into(), cad.sha256.clone())),
        scan: ("scan.ply".into(), scan.sha256.clone()),
    };
    let labels = export::SeamLabels::of(&seams, config);
    let xml = session.export_xml().unwrap();
    assert_eq!(
        xml,
        export::xml::write_with(&outcome, &sources, labels.as_ref())
    );
    assert!(xml.contains(r#"version="2""#));
    assert!(xml.contains(r#"name="web root +y" kind="followed" count="17" workAngle="40.0000" travelAngle="15.0000""#), "{xml}");
    let rapid = session.export_rapid().unwrap();
    assert_eq!(
        rapid,
        export::rapid::write_with(&outcome, &sources, &config.rapid, labels.as_ref())
    );
    assert!(
        rapid.contains("PROC Seam1_") && rapid.contains("PROC Seam2_"),
        "{rapid}"
    );
    // Evaluated again, the seams stay: the same files; the record keeps them too.
    session.reevaluate().unwrap();
    assert_eq!(session.export_xml().unwrap(), xml);
    let record = session.result().unwrap();
    assert_eq!(get(&record, "xml").as_string().unwrap(), xml);
    // The record reopens with the seams only, not with the clicks.
    let e = session
        .restore_result(record.clone(), clicks(&s.job), &identity())
        .unwrap_err();
    assert!(message(e).contains("the points"));
    session
        .restore_result(record, seams_js(&seams), &identity())
        .unwrap();
    assert_eq!(session.export_rapid().unwrap(), rapid);
}

#[wasm_bindgen_test]
async fn issue_14_the_verdict_per_seam_names_the_seam_the_scanner_did_not_see() {
    let _t = timed("issue_14_the_verdict_per_seam_names_the_seam_the_scanner_did_not_see");
    let s = sample();
    // The -y bead's toe, tapped from the -y side: the sample scanner looks from +y and never
    // sees it.
    let from_minus_y = |x: f64| {
        let origin = glam::DVec3::new(x, -300.0, 300.0);
        let aim = glam::DVec3::new(x, -14.0, 10.0);
        weldpath::job::Click {
            origin: origin.to_array(),
            direction: (aim - origin).normalize().to_array(),
        }
    };
    let hidden = weldpath::job::SeamSpec {
        name: "bead toe -y".into(),
        clicks: Vec::new(),
        follow: Some([from_minus_y(-40.0), from_minus_y(40.0)]),
        torch: weldpath::seam::TorchAngles::default(),
    };
    let seams = vec![root_seam(), hidden];
    let session = loaded(&s);
    breathe().await;
    session
        .compute_visibility_cpu(view(&s.job), &identity())
        .unwrap();
    breathe().await;
    let on_step = Function::new_with_args("p", "return true;");
    let promise = session
        .register(seams_js(&seams), &identity(), on_step)
        .unwrap();
    let verdict = JsFuture::from(promise).await.unwrap();
    assert_eq!(get(&verdict, "verdict").as_string().unwrap(), "NO-GO");
    let per_seam = js_sys::Array::from(&get(&verdict, "seams"));
    let failed = |k: u32| -> Vec<String> {
        serde_wasm_bindgen::from_value(get(&per_seam.get(k), "failed")).unwrap()
    };
    // The hidden seam: NO-GO, every one of its points named with what to scan.
    assert_eq!(get(&per_seam.get(1), "go").as_bool(), Some(false));
    let hidden_failed = failed(1);
    assert_eq!(hidden_failed.len(), 17, "{hidden_failed:?}");
    for (k, f) in hidden_failed.iter().enumerate() {
        assert!(
            f.starts_with(&format!("seam 2, point {}:", k + 1)) && f.contains("scan the seam"),
            "{f}"
        );
    }
    assert!(get(&per_seam.get(1), "maxCorrectionMm").is_null());
    // The seen seam has no failure of its own; it is GO unless a check of the whole part fails.
    assert!(failed(0).is_empty(), "{:?}", failed(0));
    let checks = js_sys::Array::from(&get(&verdict, "checks"));
    let whole_part = checks.iter().any(|c| {
        !matches!(
            get(&c, "check").as_string().as_deref(),
            Some("seam_not_seen" | "seam_off" | "point_not_moved")
        )
    });
    assert_eq!(get(&per_seam.get(0), "go").as_bool(), Some(!whole_part));
    // The refusal names the run of unseen points in one sentence.
    let e = message(session.export_xml().unwrap_err());
    assert!(e.contains("seam 2, points 1-17:"), "{e}");
}

/// Issue 16: the worker hands a STEP or IGES file to the CAD engine with the CLI's settings, and
/// builds the model from the engine's packed arrays (two faces of a fold, their shared edge's
/// vertices repeated by the engine: welded, the faces kept); bad names and results are refused
/// naming the file.
#[wasm_bindgen_test]
fn cad_engine_request_and_a_tessellated_model() {
    let request = Session::cad_engine_request("part.STEP", 1000).unwrap();
    let params = Reflect::get(&request, &"params".into()).unwrap();
    let text = js_sys::JSON::stringify(&params)
        .unwrap()
        .as_string()
        .unwrap();
    let ours: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cli: serde_json::Value =
        serde_json::from_str(&weldpath::io::occt::Tessellation::default().engine_params()).unwrap();
    assert_eq!(ours, cli, "the browser's engine settings are the CLI's");
    let format = Reflect::get(&request, &"format".into()).unwrap();
    assert_eq!(format.as_string().as_deref(), Some("step"));
    let e = Session::cad_engine_request("part.igs", 300 << 20).unwrap_err();
    let e = Reflect::get(&e, &"message".into())
        .unwrap()
        .as_string()
        .unwrap();
    assert!(e.contains("300 MB") && e.ends_with("— part.igs"), "{e}");
    // The engine's arrays for a fold, packed as web/occt.js packs them.
    let mut packed = b"WPOCCT\x01\x00".to_vec();
    for n in [0u32, 0, 1, 6, 2, 2] {
        packed.extend(n.to_le_bytes());
    }
    for x in [
        0.0f64, 0., 0., 10., 0., 0., 0., 10., 0., 0., 0., 0., 10., 0., 0., 0., 0., 10.,
    ] {
        packed.extend(x.to_le_bytes());
    }
    for i in [0u32, 1, 2, 3, 5, 4, 0, 0, 1, 1] {
        packed.extend(i.to_le_bytes());
    }
    let session = Session::new();
    let info = session
        .load_cad_tessellated(b"ISO-10303-21;".to_vec(), packed, "fold.step", None)
        .unwrap();
    let get = |k: &str| Reflect::get(&info, &k.into()).unwrap();
    assert_eq!(get("triangles").as_f64(), Some(2.0));
    assert_eq!(get("vertices").as_f64(), Some(4.0));
    assert_eq!(get("faces").as_f64(), Some(2.0));
    assert!(get("fileUnit").is_null());
    let e = session
        .load_cad_tessellated(
            b"x".to_vec(),
            b"WPOCCT\x01\x00\x01\x00\x00\x00\x00\x00\x00\x00".to_vec(),
            "empty.step",
            None,
        )
        .unwrap_err();
    let e = Reflect::get(&e, &"message".into())
        .unwrap()
        .as_string()
        .unwrap();
    assert!(
        e.contains("no solid or surface") && e.ends_with("— empty.step"),
        "{e}"
    );
}

fn vec_of(value: &JsValue) -> Vec<f64> {
    serde_wasm_bindgen::from_value(value.clone()).unwrap()
}

fn robot_js(config: &weldpath::robot::RobotConfig) -> JsValue {
    serde_wasm_bindgen::to_value(config).unwrap()
}

#[wasm_bindgen_test]
async fn issue_15_the_sample_with_the_irb_2600_is_go_and_the_robot_is_posed_at_its_targets() {
    let _t =
        timed("issue_15_the_sample_with_the_irb_2600_is_go_and_the_robot_is_posed_at_its_targets");
    let s = sample();
    let (session, verdict) = registered(&s, "scan.ply").await;
    assert_eq!(get(&verdict, "verdict").as_string().as_deref(), Some("GO"));
    assert!(get(&verdict, "robot").is_undefined(), "no robot in the job");
    // The built-ins, with their reach from axis 1 (a1 + c2 + the forearm).
    let robots = js_sys::Array::from(&Session::robots().unwrap());
    let irb = robots
        .iter()
        .find(|r| get(r, "name").as_string().as_deref() == Some("abb_irb2600_12_165"))
        .unwrap();
    assert!(
        (get(&irb, "reachMm").as_f64().unwrap() - (150.0 + 700.0 + 115.0_f64.hypot(795.0))).abs()
            < 1e-9
    );
    // Bad robots are refused naming the field; the settings stay without a robot.
    let mut bad = weldpath::robot::RobotConfig::builtin("abb_irb9999");
    let m = message(session.set_robot(robot_js(&bad)).unwrap_err());
    assert!(
        m.contains("robot.model") && m.contains("abb_irb9999"),
        "{m}"
    );
    bad = weldpath::robot::RobotConfig {
        robot_from_base: Some(vec![
            2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]),
        ..weldpath::robot::RobotConfig::builtin("abb_irb2600_12_165")
    };
    let m = message(session.set_robot(robot_js(&bad)).unwrap_err());
    assert!(m.contains("robot.robot_from_base"), "{m}");
    assert!(get(&session.config().unwrap(), "robot").is_undefined());
    // The sample's cell: GO, every target reached, the robot posed at each.
    let cell_config = weldpath::sample::robot_config();
    session.set_robot(robot_js(&cell_config)).unwrap();
    let verdict = session.reevaluate().unwrap();
    assert_eq!(
        get(&verdict, "verdict").as_string().as_deref(),
        Some("GO"),
        "{:?}",
        get(&verdict, "failed")
    );
    let robot = get(&verdict, "robot");
    assert_eq!(
        get(&robot, "robot").as_string().as_deref(),
        Some("abb_irb2600_12_165")
    );
    let points = js_sys::Array::from(&get(&verdict, "points"));
    let reach = js_sys::Array::from(&get(&robot, "reach"));
    assert_eq!(reach.length(), points.length());
    for r in reach.iter() {
        let r: Vec<String> = serde_wasm_bindgen::from_value(r).unwrap();
        assert_eq!(r, ["reached", "reached", "reached"]);
    }
    let cell = cell_config.cell("test").unwrap();
    let flange_from_tcp = cell.tcp_from_flange.inverse();
    let mut worst = 0.0_f64;
    for (i, p) in points.iter().enumerate() {
        for (target, key) in [
            ("approach", "approach"),
            ("weld", "weld"),
            ("retreat", "approach"),
        ] {
            let posed = session.robot_pose(i, target).unwrap();
            let want = glam::DVec3::from_slice(&vec_of(&get(&p, key)));
            let flange = DAffine3::from_mat4(DMat4::from_cols_slice(&vec_of(&get(
                &posed,
                "robotFromFlange",
            ))));
            let tcp = flange * flange_from_tcp;
            worst = worst.max((tcp.translation - want).length());
            let tcp_js = DMat4::from_cols_slice(&vec_of(&get(&posed, "robotFromTcp")));
            assert!((tcp_js.w_axis.truncate() - want).length() < 1e-6);
            // The drawn chain ends at the flange; it starts at the base, 900 mm behind the
            // part and 500 mm below it.
            let links: Vec<[f64; 3]> =
                serde_wasm_bindgen::from_value(get(&posed, "linkOrigins")).unwrap();
            assert_eq!(links.len(), 7);
            assert!((glam::DVec3::from(links[6]) - flange.translation).length() < 1e-9);
            assert!(
                (glam::DVec3::from(links[0]) - glam::DVec3::new(-900.0, 0.0, -500.0)).length()
                    < 1e-9
            );
        }
    }
    assert!(
        worst < 1e-6,
        "flange through the torch vs the target: {worst} mm"
    );
    // The KRL program: the checked solution's Status and Turn in every E6POS, in the base
    // frame (the targets 900 mm along x and 500 mm up).
    let program = session.export_program("krl").unwrap();
    let files = js_sys::Array::from(&get(&program, "files"));
    assert_eq!(files.length(), 2);
    let src = get(&files.get(0), "name").as_string().unwrap();
    let dat_name = get(&files.get(1), "name").as_string().unwrap();
    assert!(
        src.ends_with(".src") && dat_name.ends_with(".dat"),
        "{src} {dat_name}"
    );
    let dat = get(&files.get(1), "text").as_string().unwrap();
    let e6: Vec<&str> = dat
        .lines()
        .filter(|l| l.starts_with("DECL E6POS"))
        .collect();
    assert_eq!(
        e6.len() as u32,
        points.length() + 2,
        "approach, weld points, retreat"
    );
    let weld0 = glam::DVec3::from_slice(&vec_of(&get(&points.get(0), "weld")));
    let field = |line: &str, key: &str| -> f64 {
        let at = line.find(&format!("{key} ")).unwrap() + key.len() + 1;
        line[at..]
            .split([',', '}'])
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let w0 = e6[1];
    assert!((field(w0, "{X") - (weld0.x + 900.0)).abs() < 1e-5, "{w0}");
    assert!((field(w0, "Z") - (weld0.z + 500.0)).abs() < 1e-5, "{w0}");
    for l in &e6 {
        assert!(l.contains(",S ") && l.contains(",T "), "{l}");
    }
    assert!(session.export_program("cobol").is_err());
    // Issue 15: Export RAPID is the RAPID program (one writer, as the CLI's --rapid): the
    // robot's confdata, not [0,0,0,0].
    let rapid = session.export_rapid().unwrap();
    let program = session.export_program("rapid").unwrap();
    let files = js_sys::Array::from(&get(&program, "files"));
    assert_eq!(rapid, get(&files.get(0), "text").as_string().unwrap());
    assert!(
        rapid.contains("robtarget") && !rapid.contains("[0,0,0,0]"),
        "confdata from the solution"
    );
    // The base 5 m farther away: NO-GO, out of reach, nothing to write.
    let mut far = cell_config.clone();
    far.robot_from_base.as_mut().unwrap()[3] = -5900.0;
    session.set_robot(robot_js(&far)).unwrap();
    let verdict = session.reevaluate().unwrap();
    assert_eq!(
        get(&verdict, "verdict").as_string().as_deref(),
        Some("NO-GO")
    );
    let failed: Vec<String> = serde_wasm_bindgen::from_value(get(&verdict, "failed")).unwrap();
    assert!(
        failed.iter().any(|f| f.contains("out of reach")),
        "{failed:?}"
    );
    let reach = js_sys::Array::from(&get(&get(&verdict, "robot"), "reach"));
    for r in reach.iter() {
        let r: Vec<String> = serde_wasm_bindgen::from_value(r).unwrap();
        assert_eq!(r, ["out_of_reach", "out_of_reach", "out_of_reach"]);
    }
    assert!(message(session.export_program("krl").unwrap_err()).contains("out of reach"));
    assert!(session.robot_pose(0, "weld").is_err());
    // No robot again: GO without a robot.
    session.set_robot(JsValue::NULL).unwrap();
    let verdict = session.reevaluate().unwrap();
    assert_eq!(get(&verdict, "verdict").as_string().as_deref(), Some("GO"));
    assert!(get(&verdict, "robot").is_undefined());
}

#[wasm_bindgen_test]
fn issue_15_poses_go_to_xyz_rpy_and_back() {
    let v = [-900.0, 12.5, -500.0, 10.0, -35.0, 120.0];
    let m = weldpath::web::pose_from_xyz_rpy(&v).unwrap();
    let r = glam::DMat3::from_rotation_z(120f64.to_radians())
        * glam::DMat3::from_rotation_y((-35f64).to_radians())
        * glam::DMat3::from_rotation_x(10f64.to_radians());
    for i in 0..3 {
        for j in 0..3 {
            assert!((m[4 * i + j] - r.col(j)[i]).abs() < 1e-12);
        }
    }
    assert_eq!([m[3], m[7], m[11]], [-900.0, 12.5, -500.0]);
    let back = weldpath::web::xyz_rpy_of_pose(&m).unwrap();
    for (a, b) in back.iter().zip(v) {
        assert!((a - b).abs() < 1e-9, "{back:?}");
    }
}

/// Issue 17: `Session.place` places the sample from no pose where the core's `place` does (the
/// same numbers), reporting the candidates one by one (then the leaders' fit); `false` from
/// `on_step` cancels with "cancelled".
#[wasm_bindgen_test]
async fn place_matches_the_core_one_candidate_per_step_and_cancels() {
    let _t = timed("place_matches_the_core_one_candidate_per_step_and_cancels");
    let s = sample();
    breathe().await;
    let session = loaded(&s);
    // Each step recorded; each answer a promise settled after a turn of the event loop.
    let on_step = Function::new_with_args(
        "p",
        "(globalThis.__placeSteps ??= []).push(p); return new Promise((r) => setTimeout(() => r(true), 0));",
    );
    let promise = session
        .place(clicks(&s.job), view(&s.job), on_step)
        .unwrap();
    let placed = JsFuture::from(promise).await.map_err(message).unwrap();
    assert_eq!(
        get(&placed, "result").as_string().as_deref(),
        Some("placed")
    );
    let pose: Vec<f64> = serde_wasm_bindgen::from_value(get(&placed, "robotFromCad")).unwrap();
    let competing = js_sys::Array::from(&get(&placed, "competing"));
    assert_eq!(competing.length(), 0);
    let steps = js_sys::Array::from(&get(&js_sys::global(), "__placeSteps"));
    let stage = |k: u32| get(&steps.get(k), "stage").as_string().unwrap();
    let total = get(&steps.get(0), "total").as_f64().unwrap() as u32;
    assert!(total > 0);
    assert_eq!(
        steps.length(),
        total + 2,
        "candidates, one per candidate, leaders"
    );
    assert_eq!(stage(0), "candidates");
    for k in 1..=total {
        assert_eq!(stage(k), "refine");
        assert_eq!(get(&steps.get(k), "done").as_f64(), Some(k as f64));
    }
    assert_eq!(stage(total + 1), "leaders");
    breathe().await;

    // The core on the same bytes.
    let config = &s.job.config;
    let cad = Cad::from_bytes(&s.files["tjoint.stl"], "tjoint.stl", Units::Mm).unwrap();
    let scan = Scan::from_bytes(&s.files["scan.ply"], "scan.ply", Units::Mm).unwrap();
    let pipeline = Pipeline::new(config);
    let welds: Vec<glam::DVec3> = pipeline
        .tag(&cad, &s.job.clicks, "job.json", &mut NoHooks)
        .unwrap()
        .iter()
        .map(|c| c.p2)
        .collect();
    // The core's place, a step at a time so the runner is not held (place = these steps, as
    // the native tests check).
    let view_core = s.job.view.unwrap();
    let settings = weldpath::placement::PlacementConfig::default();
    let mut placer =
        weldpath::placement::Placer::new(&pipeline, &cad, &scan, &view_core, &welds, &settings)
            .unwrap();
    while placer.step().is_some() {
        breathe().await;
    }
    let core = placer.finish().unwrap();
    let weldpath::placement::Placed::Placed { placement, .. } = core else {
        panic!("the core did not place the sample: {core:?}");
    };
    assert_eq!(
        pose,
        DMat4::from(placement.robot_from_cad)
            .to_cols_array()
            .to_vec()
    );
    // Within a millimetre of the truth (the core's tests hold it to 0.1 mm after the chain).
    let off = (placement.robot_from_cad.translation - s.robot_from_cad_true.translation).length();
    assert!(off < 1.0, "{off:.3} mm from the truth");
    breathe().await;

    let e = JsFuture::from(
        session
            .place(
                clicks(&s.job),
                view(&s.job),
                Function::new_with_args("p", "return false;"),
            )
            .unwrap(),
    )
    .await
    .map_err(message)
    .unwrap_err();
    assert_eq!(e, "cancelled");
}
