//! Helpers shared by the integration tests: running the `weldpath` binary, the demo job in a
//! temporary folder, and a readable line diff for comparing text files.
//!
//! Each test file that needs them says `mod common;`; not every file uses every helper.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The crate's folder (`crate/`), where `tests/` and `fuzz/` are.
pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs the `weldpath` binary built for this test with `args`, in `dir`.
pub fn weldpath<S: AsRef<OsStr>>(args: &[S], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_weldpath"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run weldpath")
}

/// The process's standard output, as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The process's standard error, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh temporary folder, removed when dropped.
pub fn tempdir(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("weldpath-{prefix}-"))
        .tempdir()
        .expect("create a temporary folder")
}

/// Writes the demo job (`weldpath sample --seed SEED --out DIR`) into `dir`.
pub fn write_sample(dir: &Path, seed: u64) {
    let seed = seed.to_string();
    let out = weldpath(
        &[
            OsStr::new("sample"),
            OsStr::new("--seed"),
            OsStr::new(&seed),
            OsStr::new("--out"),
            dir.as_os_str(),
        ],
        Path::new("."),
    );
    assert!(
        out.status.success(),
        "weldpath sample --seed {seed}: {}",
        stderr(&out)
    );
}

/// The demo job of `seed` in a temporary folder of its own.
pub fn sample_dir(seed: u64) -> tempfile::TempDir {
    let dir = tempdir(&format!("sample-{seed}"));
    write_sample(dir.path(), seed);
    dir
}

/// Copies every file of `from` (not its sub-folders) into `to`.
pub fn copy_files(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        if entry.file_type().unwrap().is_file() {
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    }
}

/// None when `expected` and `got` are the same text; otherwise a diff a person can read: where
/// the first difference is, the differing lines (`-` expected, `+` got, at most `MAX_SHOWN`
/// of each) between `CONTEXT` unchanged lines either side. The differing lines are those
/// between the longest common start and the longest common end of the two texts.
pub fn line_diff(expected: &str, got: &str) -> Option<String> {
    const CONTEXT: usize = 3;
    const MAX_SHOWN: usize = 8;
    if expected == got {
        return None;
    }
    let e: Vec<&str> = expected.lines().collect();
    let g: Vec<&str> = got.lines().collect();
    let prefix = e.iter().zip(&g).take_while(|(a, b)| a == b).count();
    let max_suffix = e.len().min(g.len()) - prefix;
    let suffix = e
        .iter()
        .rev()
        .zip(g.iter().rev())
        .take(max_suffix)
        .take_while(|(a, b)| a == b)
        .count();
    let (e_end, g_end) = (e.len() - suffix, g.len() - suffix);
    let width = e.len().max(g.len()).to_string().len();
    let mut out = Vec::new();
    if e_end == prefix && g_end == prefix {
        // Same lines: the difference is in line endings or a final newline.
        out.push(format!(
            "the lines are the same; the line endings or the final newline differ (expected {} bytes, got {})",
            expected.len(),
            got.len()
        ));
        return Some(out.join("\n"));
    }
    out.push(format!(
        "first difference at line {}: {} line(s) of the expected file stand where {} line(s) were written (expected {} lines, got {}); - expected, + got:",
        prefix + 1,
        e_end - prefix,
        g_end - prefix,
        e.len(),
        g.len()
    ));
    let line = |mark: char, n: usize, text: &str| format!("{mark} {n:>width$} | {text}");
    for (i, text) in e
        .iter()
        .enumerate()
        .take(prefix)
        .skip(prefix.saturating_sub(CONTEXT))
    {
        out.push(line(' ', i + 1, text));
    }
    for (sign, lines, end) in [('-', &e, e_end), ('+', &g, g_end)] {
        for (i, text) in lines
            .iter()
            .enumerate()
            .take(end)
            .skip(prefix)
            .take(MAX_SHOWN)
        {
            out.push(line(sign, i + 1, text));
        }
        if end - prefix > MAX_SHOWN {
            out.push(format!(
                "{sign} … {} more line(s)",
                end - prefix - MAX_SHOWN
            ));
        }
    }
    for (i, text) in g.iter().enumerate().skip(g_end).take(CONTEXT) {
        out.push(line(' ', i + 1, text));
    }
    Some(out.join("\n"))
}

/// The offline chain as `weldpath plan` runs it ([`weldpath::plan::Pipeline::run`]), with
/// `file` naming the clicks and the view in messages.
pub fn plan(
    cad: &weldpath::plan::Cad,
    scan: &weldpath::plan::Scan,
    clicks: &[weldpath::job::Click],
    file: &str,
    view: &weldpath::job::View,
    initial: &glam::DAffine3,
    config: &weldpath::job::Config,
) -> weldpath::Result<weldpath::plan::Outcome> {
    let request = weldpath::plan::Request {
        clicks,
        clicks_file: file,
        view,
        view_file: file,
        initial: *initial,
    };
    weldpath::plan::Pipeline::new(config).run(cad, scan, &request, &mut weldpath::plan::NoHooks)
}

/// The clicks tagged on the CAD model (eqs. 1-6), as the pipeline's first stage does.
pub fn tag(
    cad: &weldpath::plan::Cad,
    clicks: &[weldpath::job::Click],
    config: &weldpath::job::Config,
) -> Vec<weldpath::tagging::ControlPoint> {
    weldpath::plan::Pipeline::new(config)
        .tag(cad, clicks, "clicks.json", &mut weldpath::plan::NoHooks)
        .unwrap()
}
