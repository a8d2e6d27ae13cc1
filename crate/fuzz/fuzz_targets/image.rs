//! Any bytes as a stripe image (PNG) and, when it decodes, reconstructed with the sample
//! calibration: a patch or a typed error naming the file, never a panic.
//!
//! The body is `bodies::image` (`crate/fuzz/bodies.rs`), which `crate/tests/fuzz_corpus.rs`
//! also replays the corpus through.
#![no_main]

use libfuzzer_sys::fuzz_target;

// Every target's body is in bodies.rs; this binary uses one of them.
#[allow(dead_code)]
#[path = "../bodies.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::image(data));
