//! The `weldpath` command line as a user (or an outside test) drives it: exit codes, messages,
//! the XML and RAPID files, on generated jobs.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Output;

use glam::DVec3;
use weldpath::io;
use weldpath::mesh::Mesh;
use weldpath::sample::{self, ScanNoise, TJointParams};

mod common;
use common::{attr, elements, stderr, weldpath};

fn point(attrs: &[(String, String)]) -> DVec3 {
    let f = |k| attr(attrs, k).parse::<f64>().unwrap();
    DVec3::new(f("x"), f("y"), f("z"))
}

fn expected_points(dir: &Path) -> Vec<DVec3> {
    common::expected_weld_points(&std::fs::read_to_string(dir.join("expected.json")).unwrap())
}

#[test]
fn sample_job_is_go_and_the_xml_follows_the_schema() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    for scan in ["scan.ply", "scan-meshed.ply"] {
        let out = weldpath(
            &[
                "plan",
                "--cad",
                "tjoint.stl",
                "--scan",
                scan,
                "--clicks",
                "clicks.json",
                "--view",
                "view.json",
                "--out",
                "path.xml",
                "--rapid",
                "path.mod",
                "--report",
                "report.json",
            ],
            dir,
        );
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let xml = std::fs::read_to_string(dir.join("path.xml")).unwrap();
        assert!(xml.starts_with(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<weldpath version=\"1\" units=\"mm\">"
        ));
        let el = elements(&xml);
        let names: Vec<&str> = el.iter().map(|e| e.0.as_str()).collect();
        assert_eq!(
            &names[..5],
            ["weldpath", "source", "registration", "transform", "path"]
        );
        let source = &el[1].1;
        assert_eq!(attr(source, "cad"), "tjoint.stl");
        assert_eq!(attr(source, "scan"), scan);
        let sha = |f: &str| weldpath::plan::sha256_hex(&std::fs::read(dir.join(f)).unwrap());
        assert_eq!(attr(source, "cadSha256"), sha("tjoint.stl"));
        assert_eq!(attr(source, "scanSha256"), sha(scan));
        let reg = &el[2].1;
        assert_eq!(attr(reg, "verdict"), "go");
        assert_eq!(attr(reg, "method"), "point_to_plane");
        assert_eq!(attr(reg, "converged"), "true");
        assert!(attr(reg, "globalRmse").parse::<f64>().unwrap() < 0.1);
        let transform = xml
            .split("<transform>")
            .nth(1)
            .unwrap()
            .split("</transform>")
            .next()
            .unwrap();
        assert_eq!(transform.split(' ').count(), 16);
        assert!(transform.ends_with(" 0 0 0 1"), "{transform}");
        let welds: Vec<DVec3> = el
            .iter()
            .filter(|e| e.0 == "weld")
            .map(|e| point(&e.1))
            .collect();
        let expected = expected_points(dir);
        assert_eq!(welds.len(), expected.len());
        for (w, e) in welds.iter().zip(&expected) {
            assert!(
                (*w - *e).length() < 0.1,
                "{scan}: weld {w:?} vs truth {e:?}"
            );
        }
        for e in el.iter().filter(|e| e.0 == "weld") {
            let q: Vec<f64> = ["q1", "q2", "q3", "q4"]
                .iter()
                .map(|k| attr(&e.1, k).parse().unwrap())
                .collect();
            assert!(q[0] >= 0.0);
            assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-5);
            attr(&e.1, "deviation");
        }
        assert_eq!(el.iter().filter(|e| e.0 == "cad").count(), expected.len());
        let rapid = std::fs::read_to_string(dir.join("path.mod")).unwrap();
        assert!(rapid.starts_with("MODULE WeldPath_tjoint\n"));
        assert!(rapid.contains("CONST robtarget pWeld0 := [["));
        assert!(rapid.contains("        MoveJ pApproach0, v100, fine, tool0\\WObj:=wobj0;\n"));
        assert!(rapid.contains(&format!("MoveL pRetreat{}, ", expected.len() - 1)));
        assert!(rapid.trim_end().ends_with("ENDMODULE"));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap())
                .unwrap();
        assert_eq!(report["verdict"], "go");
    }
}

#[test]
fn output_is_deterministic_and_job_file_equals_separate_flags() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let run = |args: &[&str], out: &str| {
        let mut a = vec![
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "scan.ply",
            "--out",
            out,
        ];
        a.extend_from_slice(args);
        let o = weldpath(&a, dir);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        std::fs::read(dir.join(out)).unwrap()
    };
    let a = run(&["--job", "job.json"], "a.xml");
    let b = run(&["--job", "job.json"], "b.xml");
    let c = run(&["--clicks", "clicks.json", "--view", "view.json"], "c.xml");
    assert_eq!(a, b, "same inputs, same bytes");
    assert_eq!(a, c, "--job stands in for the separate files");
}

#[test]
fn leaning_web_is_no_go_and_writes_nothing() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let real = sample::t_joint(&TJointParams {
        web_lean_deg: 6.0,
        ..TJointParams::default()
    });
    let t = sample::misplacement(4.0, 6.0, 77);
    let scan = common::point_scan(
        &real.transformed(&t),
        &sample::sample_scanner(),
        &ScanNoise::default(),
        9,
    );
    std::fs::write(dir.join("lean.ply"), io::ply::write_binary(&scan)).unwrap();
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "lean.ply",
            "--job",
            "job.json",
            "--out",
            "lean.xml",
            "--rapid",
            "lean.mod",
        ],
        dir,
    );
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("global RMSE"), "{}", stderr(&out));
    assert!(!dir.join("lean.xml").exists() && !dir.join("lean.mod").exists());
}

#[test]
fn bad_inputs_exit_2_naming_the_file() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let stl = std::fs::read(dir.join("tjoint.stl")).unwrap();
    std::fs::write(dir.join("truncated.stl"), &stl[..stl.len() - 70]).unwrap();
    std::fs::write(
        dir.join("broken.json"),
        "{\"clicks\": [\n{\"origin\": [0, 0, 0], \"direction\": [0, 0]}\n]}",
    )
    .unwrap();
    std::fs::write(
        dir.join("miss.json"),
        r#"{"clicks": [{"origin": [0, 0, 500], "direction": [0, 0, -1]}, {"origin": [5000, 0, 500], "direction": [0, 0, -1]}]}"#,
    )
    .unwrap();
    std::fs::write(dir.join("tiny.ply"), b"ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n").unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &[
                "--cad",
                "truncated.stl",
                "--scan",
                "scan.ply",
                "--job",
                "job.json",
            ],
            "truncated.stl",
        ),
        (
            &[
                "--cad",
                "tjoint.stl",
                "--scan",
                "scan.ply",
                "--clicks",
                "broken.json",
                "--view",
                "view.json",
            ],
            "broken.json",
        ),
        (
            &[
                "--cad",
                "tjoint.stl",
                "--scan",
                "scan.ply",
                "--clicks",
                "miss.json",
                "--view",
                "view.json",
            ],
            "miss.json",
        ),
        (
            &[
                "--cad",
                "tjoint.stl",
                "--scan",
                "tiny.ply",
                "--job",
                "job.json",
            ],
            "tiny.ply",
        ),
        (
            &[
                "--cad",
                "tjoint.stl",
                "--scan",
                "missing.ply",
                "--job",
                "job.json",
            ],
            "missing.ply",
        ),
    ];
    for (args, file) in cases {
        let mut a = vec!["plan"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["--out", "bad.xml"]);
        let out = weldpath(&a, dir);
        let msg = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {msg}");
        assert!(
            msg.contains(file),
            "{args:?}: message must name {file}: {msg}"
        );
        assert!(!dir.join("bad.xml").exists());
    }
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "scan.ply",
            "--clicks",
            "miss.json",
            "--view",
            "view.json",
            "--out",
            "bad.xml",
        ],
        dir,
    );
    // The second click misses: "click 2", counted from 1 as the point list counts (issue 13).
    assert!(
        stderr(&out).contains("click 2 does not hit"),
        "{}",
        stderr(&out)
    );
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "truncated.stl",
            "--scan",
            "scan.ply",
            "--job",
            "job.json",
            "--out",
            "bad.xml",
        ],
        dir,
    );
    assert!(stderr(&out).contains("truncated"), "{}", stderr(&out));
    // Issue 13: a text file renamed .stl is called that, naming the file.
    std::fs::write(
        dir.join("notes.stl"),
        "Weld notes: check the fillet on the +y side before welding, and again after the root pass.\n",
    )
    .unwrap();
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "notes.stl",
            "--scan",
            "scan.ply",
            "--job",
            "job.json",
            "--out",
            "bad.xml",
        ],
        dir,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("this is not an STL file: it starts with text that is neither 'solid' nor a binary header")
            && stderr(&out).contains("notes.stl"),
        "{}",
        stderr(&out)
    );
    let out = weldpath(&["plan", "--bogus"], dir);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn online_mode_writes_a_path_without_registration() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let expected = expected_points(dir);
    let view: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("view.json")).unwrap()).unwrap();
    let eye: Vec<f64> = view["eye"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let eye = DVec3::new(eye[0], eye[1], eye[2]);
    let clicks: Vec<serde_json::Value> = expected
        .iter()
        .map(|p| serde_json::json!({"origin": eye.to_array(), "direction": (*p - eye).normalize().to_array()}))
        .collect();
    std::fs::write(
        dir.join("online.json"),
        serde_json::json!({"clicks": clicks}).to_string(),
    )
    .unwrap();
    let out = weldpath(
        &[
            "plan",
            "--scan",
            "scan.ply",
            "--clicks",
            "online.json",
            "--out",
            "online.xml",
        ],
        dir,
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let xml = std::fs::read_to_string(dir.join("online.xml")).unwrap();
    let el = elements(&xml);
    assert!(el.iter().all(|e| e.0 != "registration" && e.0 != "cad"));
    let source = &el[1].1;
    assert!(source.iter().all(|(k, _)| !k.starts_with("cad")));
    let welds: Vec<DVec3> = el
        .iter()
        .filter(|e| e.0 == "weld")
        .map(|e| point(&e.1))
        .collect();
    for (w, e) in welds.iter().zip(&expected) {
        assert!((*w - *e).length() < 0.1, "online weld {w:?} vs {e:?}");
    }
}

/// A registration that cannot be carried out (the scan 300 mm away from where the CAD is
/// placed: no scan point within the ICP's window) is a NO-GO like any other, and the report
/// says why, in data.
#[test]
fn a_failed_registration_is_a_no_go_with_its_report() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let scan = io::read_scan(
        &std::fs::read(dir.join("scan.ply")).unwrap(),
        "scan.ply",
        io::Units::Mm,
    )
    .unwrap();
    let far = scan.transformed(&glam::DAffine3::from_translation(DVec3::new(
        300.0, 0.0, 0.0,
    )));
    std::fs::write(
        dir.join("far.ply"),
        io::ply::write_binary(&Mesh::from_points(far.positions)),
    )
    .unwrap();
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "far.ply",
            "--job",
            "job.json",
            "--out",
            "far.xml",
            "--report",
            "far-report.json",
        ],
        dir,
    );
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(!dir.join("far.xml").exists());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("far-report.json")).unwrap())
            .unwrap();
    assert_eq!(report["verdict"], "no-go");
    let checks = report["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 1, "{checks:?}");
    assert_eq!(checks[0]["check"], "registration");
    assert_eq!(checks[0]["failure"]["reason"], "too_few_pairs");
    assert!(checks[0]["failure"]["pairs"].as_u64().unwrap() < 12);
    assert_eq!(report["failed"][0], stderr_line(&out));
}

/// The failed check the CLI printed (the line after "NO-GO: nothing written.").
fn stderr_line(out: &Output) -> String {
    let text = stderr(out);
    let line = text
        .lines()
        .skip_while(|l| !l.starts_with("NO-GO"))
        .nth(1)
        .unwrap_or_default();
    line.trim_start_matches("  - ").to_string()
}

/// Issue 16: `weldpath convert` writes the sample's scan as E57 (doubles: the same points;
/// scaled integers: within half a step) and back as PLY; `weldpath scan range` writes a
/// simulated scan of the sample part as E57 seen from the sample's view, the same points as the
/// core's simulator; what cannot be written is refused (exit 2) naming the file.
#[test]
fn convert_and_scan_range_write_e57_issue_16() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let read = |name: &str| {
        io::read_scan(&std::fs::read(dir.join(name)).unwrap(), name, io::Units::Mm)
            .unwrap()
            .positions
    };
    let ply = read("scan.ply");
    let (code, out, err) =
        common::run_weldpath(&["convert", "--scan", "scan.ply", "--out", "scan.e57"], dir);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        out.trim(),
        format!(
            "{} points (E57, metres as 64-bit floats): wrote scan.e57",
            ply.len()
        )
    );
    assert_eq!(read("scan.e57"), ply);
    let (code, _, err) = common::run_weldpath(
        &["convert", "--scan", "scan.e57", "--out", "again.ply"],
        dir,
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(read("again.ply"), ply);
    let (code, _, err) = common::run_weldpath(
        &[
            "convert",
            "--scan",
            "scan.ply",
            "--out",
            "scan-int.e57",
            "--resolution-mm",
            "0.01",
        ],
        dir,
    );
    assert_eq!(code, 0, "{err}");
    let worst = read("scan-int.e57")
        .iter()
        .zip(&ply)
        .map(|(a, b)| (a.as_dvec3() - b.as_dvec3()).abs().max_element())
        .fold(0.0, f64::max);
    assert!(worst <= 0.005 + 1e-4 && worst > 0.003, "{worst}");
    // The range scanner: the sample part at its misplacement, from the sample's view.
    let job = sample::sample_job(1);
    let pose = serde_json::to_string(&weldpath::job::row_major(&glam::DMat4::from(
        job.robot_from_cad_true,
    )))
    .unwrap();
    std::fs::write(dir.join("pose.json"), pose).unwrap();
    let (code, out, err) = common::run_weldpath(
        &[
            "scan",
            "range",
            "--cad",
            "tjoint.stl",
            "--view",
            "view.json",
            "--placement",
            "pose.json",
            "--seed",
            "5",
            "--out",
            "range.e57",
        ],
        dir,
    );
    assert_eq!(code, 0, "{err}");
    let view = job.job.view.unwrap();
    let scanner = sample::Scanner {
        eye: DVec3::from_array(view.eye),
        target: DVec3::from_array(view.target),
        up: DVec3::from_array(view.up),
        fov_y_deg: view.fov_y_deg,
        width: view.width,
        height: view.height,
    };
    let part = common::sample_part(&job.robot_from_cad_true);
    let expected = sample::simulate_scan(&part, &scanner, &ScanNoise::default(), 5, false);
    let got = read("range.e57");
    assert!(
        out.contains(&format!("{} points", expected.positions.len())),
        "{out}"
    );
    assert_eq!(got.len(), expected.positions.len());
    let worst = got
        .iter()
        .zip(&expected.positions)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f32::max);
    assert!(worst < 1e-4, "{worst}");
    // Refused, naming the file.
    for (args, message) in [
        (
            vec!["convert", "--scan", "scan.ply", "--out", "scan.xyz"],
            "weldpath: the scan to write must be .e57 or .ply — scan.xyz",
        ),
        (
            vec!["convert", "--scan", "scan.ply", "--out", "s.ply", "--resolution-mm", "0.1"],
            "weldpath: --resolution-mm is for E57 files: PLY stores 32-bit floats — s.ply",
        ),
        (
            vec![
                "convert", "--scan", "scan.ply", "--out", "s.e57", "--resolution-mm", "0",
            ],
            "weldpath: cannot write E57 file: the resolution 0 mm is not a number of at least 0.000001 mm — s.e57",
        ),
    ] {
        let (code, _, err) = common::run_weldpath(&args, dir);
        assert_eq!((code, err.trim()), (2, message));
    }
    std::fs::write(
        dir.join("away.json"),
        r#"{"eye": [0, 0, 500], "target": [0, 0, 1000], "up": [0, 1, 0], "fov_y_deg": 10, "width": 64, "height": 48, "near": 1, "far": 2000}"#,
    )
    .unwrap();
    let (code, _, err) = common::run_weldpath(
        &[
            "scan",
            "range",
            "--cad",
            "tjoint.stl",
            "--view",
            "away.json",
            "--out",
            "x.e57",
        ],
        dir,
    );
    assert_eq!(
        (code, err.trim()),
        (
            2,
            "weldpath: the scanner of away.json sees nothing of the part: aim the view at the part (placed by --placement) — tjoint.stl"
        )
    );
}

/// The weld points of a written XML, in order.
fn xml_welds(path: &Path) -> Vec<DVec3> {
    elements(&std::fs::read_to_string(path).unwrap())
        .iter()
        .filter(|e| e.0 == "weld")
        .map(|e| point(&e.1))
        .collect()
}

/// The sample's job.json (it has no `initial_pose`: the part is 4° and 6 mm off the identity)
/// with `extra` keys added, as `name`.
fn job_with(dir: &Path, name: &str, extra: serde_json::Value) {
    let mut job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("job.json")).unwrap()).unwrap();
    let object = job.as_object_mut().unwrap();
    assert!(!object.contains_key("initial_pose"));
    for (k, v) in extra.as_object().unwrap() {
        object.insert(k.clone(), v.clone());
    }
    std::fs::write(dir.join(name), job.to_string()).unwrap();
}

/// Issue 17: `--place` places the sample's CAD from no pose at all, and the job's `"place":
/// "auto"` does the same: GO with the weld points of the run from the job's initial pose (the
/// identity, 4° and 6 mm off) within 0.01 mm, the same bytes both ways, and the report records
/// the placement.
#[test]
fn place_flag_places_the_sample_from_no_pose_issue_17() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    job_with(dir, "auto.json", serde_json::json!({"place": "auto"}));
    let plan = |job: &str, extra: &[&str], out: &str| {
        let mut args = vec![
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "scan.ply",
            "--job",
            job,
            "--out",
            out,
            "--report",
        ];
        let report = format!("{out}.json");
        args.push(&report);
        args.extend_from_slice(extra);
        let o = weldpath(&args, dir);
        assert_eq!(o.status.code(), Some(0), "{job} {extra:?}: {}", stderr(&o));
        o
    };
    plan("job.json", &[], "pose.xml");
    let placed = plan("job.json", &["--place"], "placed.xml");
    plan("auto.json", &[], "auto.xml");
    let from_pose = xml_welds(&dir.join("pose.xml"));
    let from_place = xml_welds(&dir.join("placed.xml"));
    assert_eq!(from_pose.len(), 5);
    assert_eq!(from_place.len(), from_pose.len());
    for (a, b) in from_place.iter().zip(&from_pose) {
        assert!(
            (*a - *b).length() <= 0.01,
            "placed {a:?} vs from the pose {b:?}"
        );
    }
    for (a, e) in from_place.iter().zip(expected_points(dir)) {
        assert!((*a - e).length() < 0.1, "placed {a:?} vs the truth {e:?}");
    }
    assert_eq!(
        std::fs::read(dir.join("placed.xml")).unwrap(),
        std::fs::read(dir.join("auto.xml")).unwrap()
    );
    let said = common::stdout(&placed);
    assert!(
        said.starts_with("placement: automatic, the best of "),
        "{said}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("placed.xml.json")).unwrap())
            .unwrap();
    let p = &report["placement"];
    assert_eq!(p["method"], "auto");
    assert_eq!(p["result"], "placed");
    assert!(p["candidates"].as_u64().unwrap() > 0, "{p}");
    assert!(p["fitness"].as_f64().unwrap() > 0.85, "{p}");
    assert_eq!(p["weld_points"].as_array().unwrap().len(), 5);
    assert!(report["timings"]["placement_s"].as_f64().unwrap() > 0.0);
    let from_job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("pose.xml.json")).unwrap()).unwrap();
    assert_eq!(from_job["placement"]["method"], "initial_pose");
}

/// Issue 17: `--pairs` places the sample by three point pairs (CAD corners and the matching
/// scan points, each 1 mm off): GO with the weld points of the run from the job's pose within
/// 0.01 mm.
#[test]
fn pairs_place_the_sample_issue_17() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    let m: Vec<f64> = expected["robot_from_cad"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let truth =
        glam::DAffine3::from_mat4(glam::DMat4::from_cols_array(&m.try_into().unwrap()).transpose());
    let p = TJointParams::default();
    let cad = [
        DVec3::new(-60.0, 0.5 * p.base_width, p.base_thickness),
        DVec3::new(60.0, 0.5 * p.base_width, p.base_thickness),
        DVec3::new(
            -20.0,
            0.5 * p.web_thickness,
            p.base_thickness + p.web_height,
        ),
    ];
    let offsets = [
        DVec3::new(0.6, -0.5, 0.3),
        DVec3::new(-0.4, 0.7, -0.5),
        DVec3::new(0.5, 0.4, 0.6),
    ];
    let pairs: Vec<serde_json::Value> = cad
        .iter()
        .zip(offsets)
        .map(|(c, o)| {
            serde_json::json!({"cad": c.to_array(), "scan": (truth.transform_point3(*c) + o).to_array()})
        })
        .collect();
    std::fs::write(
        dir.join("pairs.json"),
        serde_json::json!({ "pairs": pairs }).to_string(),
    )
    .unwrap();
    let plan = |extra: &[&str], out: &str| {
        let mut args = vec![
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "scan.ply",
            "--job",
            "job.json",
            "--out",
            out,
            "--report",
            "report.json",
        ];
        args.extend_from_slice(extra);
        let o = weldpath(&args, dir);
        assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", stderr(&o));
    };
    plan(&[], "pose.xml");
    plan(&["--pairs", "pairs.json"], "pairs.xml");
    for (a, b) in xml_welds(&dir.join("pairs.xml"))
        .iter()
        .zip(xml_welds(&dir.join("pose.xml")))
    {
        assert!(
            (*a - b).length() <= 0.01,
            "by pairs {a:?} vs from the pose {b:?}"
        );
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["placement"]["method"], "pairs");
    assert_eq!(report["placement"]["pairs"], 3);
}

/// Issue 17: `--place` beside `--initial-pose` or `--pairs` is a usage error naming both flags;
/// a pairs file that is malformed, short, on one line or mismatched exits 2 naming the file and
/// the fault; nothing is written.
#[test]
fn place_usage_and_bad_pairs_exit_2_issue_17() {
    let sample = common::sample_dir(1);
    let dir = sample.path();
    let pose = "[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]";
    std::fs::write(dir.join("pose.json"), pose).unwrap();
    let pair = |c: [f64; 3], s: [f64; 3]| serde_json::json!({"cad": c, "scan": s});
    let write = |name: &str, text: String| std::fs::write(dir.join(name), text).unwrap();
    write(
        "broken.json",
        "{\"pairs\": [{\"cad\": [0, 0], \"scan\": [0, 0, 0]}]}".into(),
    );
    write(
        "two.json",
        serde_json::json!({"pairs": [pair([0.0; 3], [0.0; 3]), pair([50.0, 0.0, 0.0], [50.0, 0.0, 0.0])]}).to_string(),
    );
    write(
        "line.json",
        serde_json::json!({"pairs": [pair([0.0; 3], [0.0; 3]), pair([50.0, 0.0, 0.0], [50.0, 0.0, 0.0]), pair([100.0, 0.0, 0.5], [100.0, 0.0, 0.5])]}).to_string(),
    );
    write(
        "mismatched.json",
        serde_json::json!({"pairs": [pair([0.0; 3], [0.0; 3]), pair([50.0, 0.0, 0.0], [50.0, 0.0, 0.0]), pair([0.0, 40.0, 0.0], [0.0, 40.0, 0.0]), pair([50.0, 40.0, 0.0], [80.0, 40.0, 0.0])]}).to_string(),
    );
    let cases: [(&[&str], &[&str]); 7] = [
        (
            &["--place", "--initial-pose", "pose.json"],
            &["--initial-pose and --place", "one way"],
        ),
        (
            &["--place", "--pairs", "two.json"],
            &["--place and --pairs", "one way"],
        ),
        (
            &["--pairs", "broken.json"],
            &["broken.json", "invalid JSON"],
        ),
        (
            &["--pairs", "two.json"],
            &["two.json", "2 point pair(s)", "three or more"],
        ),
        (&["--pairs", "line.json"], &["line.json", "on one line"]),
        (
            &["--pairs", "mismatched.json"],
            &["mismatched.json", "points 1 and 4", "do not match"],
        ),
        (
            &["--pairs", "missing.json"],
            &["missing.json", "cannot read"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args = vec![
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "scan.ply",
            "--job",
            "job.json",
            "--out",
            "bad.xml",
        ];
        args.extend_from_slice(extra);
        let out = weldpath(&args, dir);
        let msg = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {msg}");
        for n in needles {
            assert!(msg.contains(n), "{extra:?}: '{n}' not in {msg}");
        }
        assert!(!dir.join("bad.xml").exists());
    }
}

/// Issue 17: a box whose turns the scan cannot tell apart, with its weld point near a corner,
/// is a NO-GO from `--place` (exit 3): each competing placement printed with its pose (xyz +
/// rpy), fitness, weld point and pose.json, the user told to choose with --initial-pose or
/// --pairs, nothing written, the report listing them. A scan of one plane (the T-joint's
/// underside) is a NO-GO with the core's message.
#[test]
fn ambiguous_or_too_little_placement_is_a_no_go_issue_17() {
    use common::placement_cases::{random_pose, scan_of, Model};
    let dir = common::tempdir("ambiguous");
    let dir = dir.path();
    let half = DVec3::new(100.0, 60.0, 30.0);
    let part = common::cuboid_mm(DVec3::ZERO, half, glam::DMat3::IDENTITY);
    let truth = random_pose(&mut weldpath::rng::Rng::new(5));
    let back = truth.transform_vector3(DVec3::new(0.5, 0.45, 0.75).normalize());
    let target = truth.transform_point3(half * 0.6);
    let (scan, view) = scan_of(&part.transformed(&truth), target, back, Model::Sample, 5);
    std::fs::write(dir.join("box.stl"), io::stl::write_binary(&part, "box")).unwrap();
    std::fs::write(dir.join("box-scan.ply"), io::ply::write_binary(&scan.mesh)).unwrap();
    let job = weldpath::job::Job {
        clicks: vec![weldpath::job::Click {
            origin: [90.0, 50.0, 200.0],
            direction: [0.0, 0.0, -1.0],
        }],
        view: Some(view),
        ..Default::default()
    };
    std::fs::write(dir.join("job.json"), job.to_json()).unwrap();
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "box.stl",
            "--scan",
            "box-scan.ply",
            "--job",
            "job.json",
            "--place",
            "--out",
            "box.xml",
            "--report",
            "report.json",
        ],
        dir,
    );
    let (said, msg) = (common::stdout(&out), stderr(&out));
    assert_eq!(out.status.code(), Some(3), "{said}\n{msg}");
    assert!(!dir.join("box.xml").exists());
    assert!(said.starts_with("placement: ambiguous, "), "{said}");
    for needle in [
        "placement 1 (best): xyz (",
        "placement 2: xyz (",
        "rpy (",
        "fitness 0.",
        "weld points: 1 (",
        "pose.json: [",
    ] {
        assert!(said.contains(needle), "'{needle}' not in {said}");
    }
    assert!(
        msg.contains("NO-GO: nothing written.")
            && msg.contains("ambiguous")
            && msg.contains("--initial-pose pose.json")
            && msg.contains("--pairs pairs.json")
            && msg.contains("box-scan.ply"),
        "{msg}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["verdict"], "no-go");
    assert_eq!(report["checks"][0]["check"], "placement");
    assert_eq!(report["checks"][0]["failure"]["reason"], "ambiguous");
    let p = &report["placement"];
    assert_eq!(p["result"], "ambiguous");
    let competing = p["competing"].as_array().unwrap();
    assert!(!competing.is_empty());
    // The competing placements put the weld point elsewhere than the best (beyond 0.1 mm).
    let weld = |v: &serde_json::Value| {
        let a: Vec<f64> = v["weld_points"][0]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        DVec3::new(a[0], a[1], a[2])
    };
    for c in competing {
        assert!((weld(c) - weld(&p["best"])).length() > 0.1, "{c}");
    }
    assert_eq!(report["failed"][0], stderr_line(&out));

    // One plane: the sample T-joint seen from below.
    let sample = common::sample_dir(1);
    let sdir = sample.path();
    let cad = common::sample_cad("tjoint.stl");
    let (under, under_view) = scan_of(&cad.mesh, DVec3::ZERO, -DVec3::Z, Model::Sample, 7);
    std::fs::write(sdir.join("under.ply"), io::ply::write_binary(&under.mesh)).unwrap();
    std::fs::write(
        sdir.join("under-view.json"),
        serde_json::to_string(&under_view).unwrap(),
    )
    .unwrap();
    let out = weldpath(
        &[
            "plan",
            "--cad",
            "tjoint.stl",
            "--scan",
            "under.ply",
            "--job",
            "job.json",
            "--view",
            "under-view.json",
            "--place",
            "--out",
            "under.xml",
        ],
        sdir,
    );
    let msg = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{msg}");
    assert!(
        msg.contains("automatic placement failed")
            && msg.contains("at least two faces")
            && msg.contains("under.ply"),
        "{msg}"
    );
    assert!(!sdir.join("under.xml").exists());
}
