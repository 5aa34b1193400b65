//! Fuzz target: the scene parser and validator, and the simulation setup behind them, on
//! arbitrary bytes. Nothing may panic; every error must name the scene file.
//!
//! `cargo +nightly fuzz run scene -- -max_total_time=120` (from the repository root; the
//! bundled scenes make a good seed corpus: `cp scenes/*.ron scenes/paper/*.ron
//! fuzz/corpus/scene/`). Crashes land in `fuzz/artifacts/scene/` and become regression
//! cases in `tests/fuzz_regressions.rs`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../check.rs"]
mod check;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        check::check(text);
    }
});
