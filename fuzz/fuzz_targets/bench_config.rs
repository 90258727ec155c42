//! The bench's TOML (`bench::config::BenchConfig`, `--config`), parsed and checked as
//! `BenchConfig::load` does: any text is a configuration or an error, and a valid one
//! writes back to TOML that parses to the same configuration (`tauflow_fuzz::toml_config`).
//!
//! Seeds: config/bench.toml, copied by scripts/fuzz.sh.

#![no_main]

use bench::config::BenchConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        tauflow_fuzz::toml_config(text, BenchConfig::validate);
    }
});
