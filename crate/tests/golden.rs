//! Golden files: every folder under `crate/tests/cases/` is one run of the `weldpath` command
//! line whose outputs are compared with the files kept in the folder (format in
//! `crate/tests/cases/README.md`). `WELDPATH_BLESS=1 cargo test -p weldpath --test golden`
//! (`make golden-bless`) rewrites the kept files from today's outputs instead of comparing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Deserialize;

/// A case's `case.json`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    /// What the case checks, one sentence.
    about: String,
    /// How the work folder is filled before the run.
    #[serde(default)]
    inputs: Inputs,
    /// The arguments of `weldpath`, run in the work folder.
    args: Vec<String>,
    /// The exit code the run must have.
    exit: i32,
    /// The output files (in the work folder) kept in the case folder and compared.
    expected: Vec<String>,
    /// Expected JSON files compared on these top-level keys only (the rest, such as timings,
    /// is left out of the kept file).
    #[serde(default)]
    json_keys: BTreeMap<String, Vec<String>>,
    /// Files the run must not write.
    #[serde(default)]
    absent: Vec<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Inputs {
    /// `weldpath sample --seed N` is written into the work folder first.
    sample_seed: Option<u64>,
    /// Files of the case folder copied into the work folder.
    #[serde(default)]
    files: Vec<String>,
    /// `weldpath` commands run in the work folder after that, before `args`; each must exit 0.
    #[serde(default)]
    run: Vec<Vec<String>>,
}

fn blessing() -> bool {
    std::env::var_os("WELDPATH_BLESS").is_some_and(|v| !v.is_empty() && v != "0")
}

fn cases_dir() -> PathBuf {
    common::crate_dir().join("tests").join("cases")
}

/// The demo job of each seed, written once per test run and copied into each work folder.
#[derive(Default)]
struct Samples(HashMap<u64, tempfile::TempDir>);

impl Samples {
    fn get(&mut self, seed: u64) -> &Path {
        self.0
            .entry(seed)
            .or_insert_with(|| common::sample_dir(seed))
            .path()
    }
}

/// What an expected file holds for the output `text`: the text itself, or for a file in
/// `json_keys` the chosen keys of the JSON, pretty-printed.
fn kept_form(case: &Case, name: &str, text: String) -> Result<String, String> {
    let Some(keys) = case.json_keys.get(name) else {
        return Ok(text);
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{name} written is not JSON: {e}"))?;
    let mut kept = serde_json::Map::new();
    for key in keys {
        let v = value
            .get(key)
            .ok_or_else(|| format!("{name} written has no key {key:?}"))?;
        kept.insert(key.clone(), v.clone());
    }
    let mut out = serde_json::to_string_pretty(&serde_json::Value::Object(kept)).unwrap();
    out.push('\n');
    Ok(out)
}

fn run_case(dir: &Path, samples: &mut Samples, bless: bool) -> Result<String, String> {
    let case_file = dir.join("case.json");
    let text = std::fs::read_to_string(&case_file)
        .map_err(|e| format!("cannot read {}: {e}", case_file.display()))?;
    let case: Case = serde_json::from_str(&text)
        .map_err(|e| format!("{} is not a case: {e}", case_file.display()))?;
    // Every file of the folder is the case, an input or an expected output.
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name != "case.json"
            && !case.inputs.files.contains(&name)
            && !case.expected.contains(&name)
        {
            return Err(format!(
                "{name} is neither case.json, an input (inputs.files) nor an expected output"
            ));
        }
    }
    if let Some(name) = case.json_keys.keys().find(|k| !case.expected.contains(k)) {
        return Err(format!("json_keys names {name}, which is not in expected"));
    }
    if case.expected.is_empty() {
        return Err("expected lists no file".into());
    }
    let missing: Vec<&String> = case
        .expected
        .iter()
        .filter(|n| !dir.join(n).is_file())
        .collect();
    if !bless && !missing.is_empty() {
        return Err(format!(
            "no expected file {missing:?}: write them with `make golden-bless` (WELDPATH_BLESS=1 cargo test -p weldpath --test golden)"
        ));
    }

    let work = common::tempdir("golden");
    let work = work.path();
    if let Some(seed) = case.inputs.sample_seed {
        common::copy_files(samples.get(seed), work);
    }
    for name in &case.inputs.files {
        std::fs::copy(dir.join(name), work.join(name)).map_err(|e| format!("input {name}: {e}"))?;
    }
    for args in &case.inputs.run {
        let out = common::weldpath(args, work);
        if !out.status.success() {
            return Err(format!(
                "input command `weldpath {}` exited {:?}:\n{}",
                args.join(" "),
                out.status.code(),
                common::stderr(&out)
            ));
        }
    }
    for name in case.expected.iter().chain(&case.absent) {
        if work.join(name).exists() {
            return Err(format!(
                "{name} is already in the work folder before the run (an input of the same name)"
            ));
        }
    }

    let command = format!("weldpath {}", case.args.join(" "));
    let out = common::weldpath(&case.args, work);
    let shown = || {
        format!(
            "--- stdout\n{}--- stderr\n{}",
            common::stdout(&out),
            common::stderr(&out)
        )
    };
    if out.status.code() != Some(case.exit) {
        return Err(format!(
            "`{command}` exited {:?}, expected {}\n{}",
            out.status.code(),
            case.exit,
            shown()
        ));
    }
    for name in &case.absent {
        if work.join(name).exists() {
            return Err(format!("`{command}` wrote {name}, which it must not"));
        }
    }
    let mut problems = Vec::new();
    for name in &case.expected {
        let written = std::fs::read_to_string(work.join(name))
            .map_err(|e| format!("`{command}` did not write {name}: {e}\n{}", shown()))?;
        let got = kept_form(&case, name, written)?;
        let kept = dir.join(name);
        if bless {
            std::fs::write(&kept, &got).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&kept).unwrap();
        if let Some(diff) = common::line_diff(&expected, &got) {
            problems.push(format!(
                "{} differs from what `{command}` wrote:\n{diff}",
                kept.display()
            ));
        }
    }
    if problems.is_empty() {
        Ok(case.about)
    } else {
        Err(problems.join("\n\n"))
    }
}

#[test]
fn golden_cases() {
    let bless = blessing();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(cases_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    assert!(!dirs.is_empty(), "no case under {}", cases_dir().display());
    let mut samples = Samples::default();
    let mut failures = Vec::new();
    for dir in &dirs {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let started = Instant::now();
        let result = run_case(dir, &mut samples, bless);
        let seconds = started.elapsed().as_secs_f64();
        match result {
            Ok(about) if bless => eprintln!("blessed {name} ({seconds:.1} s): {about}"),
            Ok(about) => eprintln!("ok {name} ({seconds:.1} s): {about}"),
            Err(e) => {
                eprintln!("FAILED {name} ({seconds:.1} s)");
                failures.push(format!("case {name} ({}):\n{e}", dir.display()));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} golden case(s) failed (if the change is intended: make golden-bless, then review the diff):\n\n{}",
        failures.len(),
        dirs.len(),
        failures.join("\n\n")
    );
}
