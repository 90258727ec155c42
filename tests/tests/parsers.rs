//! Property tests of the parsers of what a user writes: the bench's, the vehicle's and the
//! ground station's TOML, the scenarios, the sweeps and the operator's scripts. Their inputs
//! are arbitrary text and the shipped files with random edits (a cut, an insertion, a value
//! replaced by an odd one); whatever comes in, a parser answers with a value or an error,
//! never a panic, and a configuration it accepts is written back (TOML) and read again to
//! the same value.

use std::fmt::Debug;
use std::path::Path;

use bench::config::BenchConfig;
use bench::scenario::Scenario;
use bench::sweep::SweepConfig;
use groundstation::config::GcsConfig;
use groundstation::script::parse_script;
use proptest::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use tests::package_dir;
use vehicle::config::VehicleConfig;

/// The shipped files a user starts from, by their path under the workspace.
const SHIPPED: [&str; 11] = [
    "config/bench.toml",
    "config/vehicle.toml",
    "config/groundstation.toml",
    "scenarios/hover.toml",
    "scenarios/speed.toml",
    "scenarios/frontal-stop.toml",
    "scenarios/lateral.toml",
    "scenarios/altitude.toml",
    "scenarios/dead-end.toml",
    "scenarios/course.toml",
    "sweeps/link-delay.toml",
];

fn shipped(name: &str) -> String {
    let path = package_dir().join("..").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Values a user may mistype into a field.
const ODD_VALUES: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "18446744073709551616",
    "\"text\"",
    "[]",
    "{}",
    "true",
];

/// One edit of a text: at a position (a fraction of its length), one of four kinds.
#[derive(Debug, Clone)]
enum Edit {
    Cut(f64, usize),
    Insert(f64, String),
    OddValue(f64, usize),
    Duplicate(f64, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (0.0..1.0, 1usize..80).prop_map(|(at, n)| Edit::Cut(at, n)),
        (0.0..1.0, "[ -~\n]{1,20}").prop_map(|(at, s)| Edit::Insert(at, s)),
        (0.0..1.0, 0..ODD_VALUES.len()).prop_map(|(at, i)| Edit::OddValue(at, i)),
        (0.0..1.0, 1usize..200).prop_map(|(at, n)| Edit::Duplicate(at, n)),
    ]
}

/// The byte offset of `at` (a fraction) in `text`, on a character boundary.
fn offset(text: &str, at: f64) -> usize {
    let mut i = ((text.len() as f64) * at) as usize;
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The `n` bytes or fewer from `at` (a fraction) in `text`, on character boundaries.
fn span(text: &str, at: f64, n: usize) -> std::ops::Range<usize> {
    let start = offset(text, at);
    let mut end = (start + n).min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    start..end.max(start)
}

fn apply(mut text: String, edit: &Edit) -> String {
    match edit {
        Edit::Cut(at, n) => text.replace_range(span(&text, *at, *n), ""),
        Edit::Insert(at, s) => text.insert_str(offset(&text, *at), s),
        Edit::OddValue(at, i) => {
            // The value after the next `=` from here.
            let start = offset(&text, *at);
            if let Some(eq) = text[start..].find('=') {
                let from = start + eq + 1;
                let to = text[from..].find('\n').map_or(text.len(), |n| from + n);
                text.replace_range(from..to, &format!(" {}", ODD_VALUES[*i]));
            }
        }
        Edit::Duplicate(at, n) => {
            let range = span(&text, *at, *n);
            let copy = text[range.clone()].to_owned();
            text.insert_str(range.end, &copy);
        }
    }
    text
}

/// A shipped file with edits, or arbitrary text.
fn input() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (0..SHIPPED.len(), prop::collection::vec(edit(), 1..4))
            .prop_map(|(file, edits)| edits.iter().fold(shipped(SHIPPED[file]), apply)),
        1 => ".{0,400}",
    ]
}

/// A configuration `T`, read the way its binary reads it; when valid, written back and read
/// again to the same value.
fn round_trips<T: Serialize + DeserializeOwned + PartialEq + Debug>(
    text: &str,
    validate: fn(&T) -> Result<(), String>,
) -> Result<(), TestCaseError> {
    let Ok(value) = toml::from_str::<T>(text) else {
        return Ok(());
    };
    if validate(&value).is_err() {
        return Ok(());
    }
    let written = toml::to_string(&value).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let again: T =
        toml::from_str(&written).map_err(|e| TestCaseError::fail(format!("{e}\n{written}")))?;
    prop_assert_eq!(&again, &value, "{}", written);
    prop_assert!(validate(&again).is_ok());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 384,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_configurations_never_panic_and_round_trip(text in input()) {
        round_trips::<BenchConfig>(&text, BenchConfig::validate)?;
        round_trips::<VehicleConfig>(&text, VehicleConfig::validate)?;
        round_trips::<GcsConfig>(&text, GcsConfig::validate)?;
    }

    #[test]
    fn scenarios_and_sweeps_never_panic(text in input()) {
        if let Ok(scenario) = Scenario::parse(&text, "edited.toml") {
            // What the runner does next with a scenario it accepted.
            prop_assert!(!scenario.runs().is_empty());
            let _ = parse_script(&scenario.mission.script);
        }
        let _ = SweepConfig::parse(&text, "edited.toml");
    }

    #[test]
    fn scripts_never_panic(text in ".{0,200}") {
        let _ = parse_script(&text);
    }
}

#[test]
fn every_shipped_file_parses_as_what_it_is() {
    for name in SHIPPED {
        let text = shipped(name);
        let ok = match Path::new(name).parent().and_then(Path::to_str) {
            Some("scenarios") => Scenario::parse(&text, name)
                .map(drop)
                .map_err(|e| e.to_string()),
            Some("sweeps") => SweepConfig::parse(&text, name)
                .map(drop)
                .map_err(|e| e.to_string()),
            _ if name.ends_with("bench.toml") => toml::from_str::<BenchConfig>(&text)
                .map_err(|e| e.to_string())
                .and_then(|c| c.validate()),
            _ if name.ends_with("vehicle.toml") => toml::from_str::<VehicleConfig>(&text)
                .map_err(|e| e.to_string())
                .and_then(|c| c.validate()),
            _ => toml::from_str::<GcsConfig>(&text)
                .map_err(|e| e.to_string())
                .and_then(|c| c.validate()),
        };
        assert!(ok.is_ok(), "{name}: {ok:?}");
    }
    // And the configurations, as shipped, round-trip.
    round_trips::<BenchConfig>(&shipped("config/bench.toml"), BenchConfig::validate).unwrap();
    round_trips::<VehicleConfig>(&shipped("config/vehicle.toml"), VehicleConfig::validate).unwrap();
    round_trips::<GcsConfig>(&shipped("config/groundstation.toml"), GcsConfig::validate).unwrap();
}
