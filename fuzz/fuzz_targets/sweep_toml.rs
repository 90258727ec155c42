//! The sweep parser (`bench::sweep::SweepConfig::parse`) and `--buses`
//! (`sweep::parse_buses`): any text is a sweep or an error; the buses of a valid sweep or
//! of `--buses` are in order.
//!
//! Seeds: sweeps/*.toml, copied by scripts/fuzz.sh.

#![no_main]

use bench::sweep::{SweepConfig, parse_buses};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok([first, last]) = parse_buses(text) {
        assert!(first <= last);
    }
    let Ok(sweep) = SweepConfig::parse(text, "fuzz.toml") else {
        return;
    };
    assert!(sweep.run.buses[0] <= sweep.run.buses[1]);
    assert!(!sweep.seeds.is_empty() && !sweep.scenarios.is_empty());
});
