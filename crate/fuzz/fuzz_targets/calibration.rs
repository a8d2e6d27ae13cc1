//! Any text as a scanner calibration: a checked calibration or a typed error naming the file.
//!
//! The body is `bodies::calibration` (`crate/fuzz/bodies.rs`), which `crate/tests/fuzz_corpus.rs`
//! also replays the corpus through.
#![no_main]

use libfuzzer_sys::fuzz_target;

// Every target's body is in bodies.rs; this binary uses one of them.
#[allow(dead_code)]
#[path = "../bodies.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::calibration(data));
