//! The placement success rate of `make bench` (issue 17), beside Open3D's global registration
//! (`crate/benches/open3d_placement.py`) on the same files.
//!
//! The cases are the test's (`crate/tests/placement.rs`), from the one generator in
//! `crate/tests/common/placement_cases.rs`: the T-joint, the bracket and the open box × the sample scanner and
//! parry's ray caster × seeds 1..=N (`WELDPATH_BENCH_PLACEMENT_SEEDS`, default 10: 20 cases per
//! part; a quick run takes 2), rotations uniform over SO(3), translations up to 200 mm, 0.05 mm
//! noise and outliers. Written to `bench-output/placement/`: each part's CAD as binary STL
//! (`cad_<part>.stl`), each scan as binary PLY (`scan_<case>.ply`, robot frame, mm), and
//! `cases.json` with, per case, the truth pose (`robot_from_cad`, 16 numbers row-major), the
//! weld points in the CAD frame and at the truth, and the view.
//!
//! weldpath's side: [`weldpath::placement::place`] from no pose, then the normal chain from the
//! placement. Right: placed, GO, every weld point within 0.1 mm of the truth after the chain
//! (the test's rule). Wrong: placed and either more than 1 mm off before the chain or GO with a
//! weld point more than 0.1 mm off (a wrong GO). Refused: ambiguous, too little, no fit, or
//! placed but the chain said NO-GO. Results: `bench-output/placement/weldpath.json`.

use std::path::Path;
use std::time::Instant;

use serde_json::{json, Value};
use weldpath::error::{Error, PlacementFailure};
use weldpath::job::{row_major, Config};
use weldpath::placement::{place, Placed, PlacementConfig};
use weldpath::plan::Pipeline;

#[path = "../tests/common/mod.rs"]
mod common;

use common::placement_cases::{case, Model, Part, PARTS_MODELS};

/// The weld points' distance that counts as right, mm (the 0.1 mm).
const RIGHT_MM: f64 = 0.1;

fn part_name(part: Part) -> &'static str {
    match part {
        Part::TJoint => "tjoint",
        Part::Bracket => "bracket",
        Part::OpenBox => "openbox",
    }
}

fn model_name(model: Model) -> &'static str {
    match model {
        Model::Sample => "sample",
        Model::Parry => "parry",
    }
}

fn points(v: &[glam::DVec3]) -> Vec<[f64; 3]> {
    v.iter().map(|p| p.to_array()).collect()
}

/// Writes the cases, places each with weldpath and judges it; writes `cases.json` and
/// `weldpath.json` under `out/placement` and returns the tally.
pub fn run(out: &Path, quick: bool) -> Value {
    let dir = out.join("placement");
    std::fs::create_dir_all(&dir).expect("create bench-output/placement");
    let seeds: u64 = std::env::var("WELDPATH_BENCH_PLACEMENT_SEEDS")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(if quick { 2 } else { 10 });
    let config = Config::default();
    let pipeline = Pipeline::new(&config);
    let mut cases = Vec::new();
    let mut results = Vec::new();
    let mut written_cads = Vec::new();
    let started = Instant::now();
    for (part, model) in PARTS_MODELS {
        for seed in 1..=seeds {
            let c = case(part, model, seed);
            let name = format!("{}_{}_{seed}", part_name(part), model_name(model));
            let cad_file = format!("cad_{}.stl", part_name(part));
            if !written_cads.contains(&cad_file) {
                std::fs::write(
                    dir.join(&cad_file),
                    weldpath::io::stl::write_binary(&c.cad.mesh, part_name(part)),
                )
                .expect("write the CAD");
                written_cads.push(cad_file.clone());
            }
            let scan_file = format!("scan_{name}.ply");
            std::fs::write(
                dir.join(&scan_file),
                weldpath::io::ply::write_binary(&weldpath::mesh::Mesh::from_points(
                    c.scan.mesh.positions.clone(),
                )),
            )
            .expect("write the scan");
            cases.push(json!({
                "name": name,
                "part": part_name(part),
                "model": model_name(model),
                "seed": seed,
                "cad": cad_file,
                "scan": scan_file,
                "scan_points": c.scan.mesh.positions.len(),
                "robot_from_cad": row_major(&glam::DMat4::from(c.truth)),
                "weld_points_cad": points(&c.welds_cad),
                "truth_weld_points": points(&c.truth_welds),
                "view": c.view,
                "right_mm": RIGHT_MM,
            }));

            let t = Instant::now();
            let placed = place(
                &pipeline,
                &c.cad,
                &c.scan,
                &c.view,
                &c.welds_cad,
                &PlacementConfig::default(),
            );
            let place_s = t.elapsed().as_secs_f64();
            let off = |pose: &glam::DAffine3| {
                c.welds_cad
                    .iter()
                    .zip(&c.truth_welds)
                    .map(|(p, q)| (pose.transform_point3(*p) - *q).length())
                    .fold(0.0, f64::max)
            };
            let record = match placed {
                Ok(Placed::Placed {
                    placement,
                    candidates,
                }) => {
                    let placed_mm = off(&placement.robot_from_cad);
                    let outcome = common::plan(
                        &c.cad,
                        &c.scan,
                        &c.clicks,
                        "job.json",
                        &c.view,
                        &placement.robot_from_cad,
                        &config,
                    );
                    let (go, chain_mm) = match &outcome {
                        Ok(o) => (
                            o.go,
                            common::worst_mm(&common::weld_errors_mm(o, &c.truth_welds)),
                        ),
                        Err(_) => (false, f64::INFINITY),
                    };
                    let wrong = placed_mm > 1.0 || (go && chain_mm > RIGHT_MM);
                    let verdict = if wrong {
                        "wrong"
                    } else if go && chain_mm <= RIGHT_MM {
                        "right"
                    } else {
                        "refused_by_chain"
                    };
                    json!({
                        "result": verdict,
                        "wrong_go": go && chain_mm > RIGHT_MM,
                        "fitness": placement.fitness,
                        "candidates": candidates,
                        "placed_mm": placed_mm,
                        "chain_mm": if chain_mm.is_finite() { json!(chain_mm) } else { Value::Null },
                        "go": go,
                    })
                }
                Ok(Placed::Ambiguous { best, competing }) => json!({
                    "result": "ambiguous",
                    "best_mm": off(&best.robot_from_cad),
                    "competing_mm": competing.iter().map(|p| off(&p.robot_from_cad)).collect::<Vec<_>>(),
                }),
                Err(Error::Placement {
                    fault: PlacementFailure::TooLittle { faces },
                    ..
                }) => json!({"result": "too_little", "faces": faces}),
                Err(Error::Placement {
                    fault: PlacementFailure::NoFit { fitness, .. },
                    ..
                }) => json!({"result": "no_fit", "fitness": fitness}),
                Err(e) => json!({"result": "error", "error": e.to_string()}),
            };
            let mut record = record;
            record["name"] = json!(name);
            record["place_s"] = json!(place_s);
            eprintln!("placement {name}: {record}");
            results.push(record);
        }
    }
    let count = |what: &str| results.iter().filter(|r| r["result"] == what).count();
    let tally = json!({
        "cases": results.len(),
        "right": count("right"),
        "ambiguous": count("ambiguous"),
        "too_little": count("too_little"),
        "no_fit": count("no_fit"),
        "refused_by_chain": count("refused_by_chain"),
        "wrong": count("wrong"),
        "wrong_go": results.iter().filter(|r| r["wrong_go"] == true).count(),
        "error": count("error"),
    });
    let mut by_part = serde_json::Map::new();
    for part in ["tjoint", "bracket", "openbox"] {
        let of: Vec<&Value> = results
            .iter()
            .filter(|r| r["name"].as_str().is_some_and(|n| n.starts_with(part)))
            .collect();
        let n = |what: &str| of.iter().filter(|r| r["result"] == what).count();
        by_part.insert(
            part.into(),
            json!({
                "cases": of.len(),
                "right": n("right"),
                "ambiguous": n("ambiguous"),
                "refused_other": n("too_little") + n("no_fit") + n("refused_by_chain") + n("error"),
                "wrong": n("wrong"),
            }),
        );
    }
    let manifest = json!({
        "generator": "crate/tests/common/placement_cases.rs (the test's cases)",
        "seeds": seeds,
        "right_mm": RIGHT_MM,
        "cases": cases,
    });
    std::fs::write(
        dir.join("cases.json"),
        serde_json::to_string_pretty(&manifest).expect("json"),
    )
    .expect("write cases.json");
    let summary = json!({
        "tally": tally,
        "by_part": by_part,
        "seeds": seeds,
        "total_s": started.elapsed().as_secs_f64(),
        "quick": quick,
        "results": results,
    });
    std::fs::write(
        dir.join("weldpath.json"),
        serde_json::to_string_pretty(&summary).expect("json"),
    )
    .expect("write weldpath.json");
    eprintln!("placement: {tally}");
    summary
}
