//! The vehicle's TOML (`vehicle::config::VehicleConfig`, `--config`; its `[airframe]` is
//! the one the bench reads too), parsed and checked as `VehicleConfig::load` does: any text
//! is a configuration or an error, and a valid one writes back to TOML that parses to the
//! same configuration (`tauflow_fuzz::toml_config`).
//!
//! Seeds: config/vehicle.toml, copied by scripts/fuzz.sh.

#![no_main]

use libfuzzer_sys::fuzz_target;
use vehicle::config::VehicleConfig;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        tauflow_fuzz::toml_config(text, VehicleConfig::validate);
    }
});
