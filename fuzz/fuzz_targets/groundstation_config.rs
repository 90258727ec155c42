//! The ground station's TOML (`groundstation::config::GcsConfig`, `--config`), parsed and
//! checked as `GcsConfig::load` does: any text is a configuration or an error, and a valid
//! one writes back to TOML that parses to the same configuration
//! (`tauflow_fuzz::toml_config`).
//!
//! Seeds: config/groundstation.toml, copied by scripts/fuzz.sh.

#![no_main]

use groundstation::config::GcsConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        tauflow_fuzz::toml_config(text, GcsConfig::validate);
    }
});
