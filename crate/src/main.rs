//! `weldpath`: the command line. It only parses arguments, reads files, calls the library and
//! prints; everything testable lives in the library.
//!
//! Exit codes: 0 GO (XML written), 3 NO-GO (nothing written), 2 bad input or usage, 1 internal
//! error.

#[cfg(not(target_arch = "wasm32"))]
mod cli;

#[cfg(not(target_arch = "wasm32"))]
fn main() {
    std::process::exit(cli::main());
}

#[cfg(target_arch = "wasm32")]
fn main() {}
