//! The scenario parser (`bench::scenario::Scenario::parse`, which also parses the bench's
//! sections): any text is a scenario or an error. A scenario's mission script parses or
//! fails cleanly, its runs merge, and keeping only the first variant's name
//! (`sweep::select_variants`, as a sweep does) gives a scenario that parses with only the
//! variants of that name and everything else unchanged.
//!
//! Seeds: scenarios/*.toml and tests/scenarios/*.toml, copied by scripts/fuzz.sh.

#![no_main]

use bench::scenario::Scenario;
use bench::sweep::select_variants;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scenario) = Scenario::parse(text, "fuzz.toml") else {
        return;
    };
    let _ = groundstation::script::parse_script(&scenario.mission.script);
    assert_eq!(scenario.runs().len(), scenario.variants.len().max(1));
    let Some(first) = scenario.variants.first() else {
        return;
    };
    let wanted = vec![first.name.clone()];
    let kept = select_variants(text, &wanted, "fuzz.toml").expect("a variant it has is kept");
    let again = Scenario::parse(&kept, "fuzz.toml")
        .unwrap_or_else(|e| panic!("the scenario with one variant does not parse: {e}\n{kept}"));
    let mut expected = scenario.clone();
    expected.variants.retain(|v| v.name == first.name);
    // A scenario holding a NaN (a config value) is not equal to itself: compare the others.
    #[allow(clippy::eq_op)]
    if expected == expected {
        assert_eq!(again, expected);
    }
});
