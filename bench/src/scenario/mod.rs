//! Scenarios: a world, a mission, link settings, seeds and expectations in one TOML file,
//! run by `bench run SCENARIO` with the vehicle and the ground station started by the bench
//! ([`runner`]), scored from what the run recorded ([`score`]).
//!
//! ```toml
//! name = "frontal-stop"
//! description = "A wall ahead: the vehicle stops before it (Fig. 6)."
//! duration_s = 40.0
//! seeds = [1]
//!
//! [mission]                      # a second at rest first: the vehicle learns its gyro's bias
//! script = "wait 1s; arm; take_off 1.0; wait hover; start; wait 20s; stop; wait disarmed"
//!
//! [vehicle]                      # merged over the vehicle's defaults (config/vehicle.toml)
//! anti_collision = { k_prev_rad_s = 0.1 }
//!
//! [groundstation]                # merged over the ground station's (config/groundstation.toml)
//! navigation = { cruise_flow_px_s = 60.0 }
//!
//! [[variants]]                   # optional: each variant is run with every seed
//! name = "k_prev 0.2"
//! vehicle = { anti_collision = { k_prev_rad_s = 0.2 } }
//!
//! [expect]
//! collisions = 0
//! min_obstacle_distance_m = 0.3
//!
//! [world]                        # and every section of the bench's TOML: [link], [cameras], ...
//! boxes = [{ min_m = [6.0, -3.0, -3.0], max_m = [6.2, 3.0, 0.0] }]
//! ```

pub mod runner;
pub mod score;

use std::path::Path;

use protocol::config_file::ConfigFileError;
use serde::{Deserialize, Serialize};

use crate::config::BenchConfig;

/// The keys of a scenario file that are not the bench's configuration.
const SCENARIO_KEYS: [&str; 9] = [
    "name",
    "description",
    "duration_s",
    "seeds",
    "mission",
    "vehicle",
    "groundstation",
    "variants",
    "expect",
];

/// The operator's side of the mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// The ground station's script (`groundstation --script`); the run ends when it is done.
    pub script: String,
}

/// A variant of the scenario: other settings for the vehicle or the ground station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Its name in the summary.
    pub name: String,
    /// Merged over the scenario's `[vehicle]`.
    #[serde(default)]
    pub vehicle: toml::Table,
    /// Merged over the scenario's `[groundstation]`.
    #[serde(default)]
    pub groundstation: toml::Table,
}

/// What a run must show; every field optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Expectations {
    /// At most this many collisions.
    pub collisions: Option<u64>,
    /// Never nearer any obstacle than this, m.
    pub min_obstacle_distance_m: Option<f64>,
    /// The navigation states visited, in order, the brief hovers between modes left out and
    /// a mode resumed after one counted once (`hover`, `frontal`, `lateral`, `altitude`,
    /// `dead_end`).
    pub states: Option<Vec<String>>,
    /// The frontal flow within `speed_tolerance` of its reference within this long of the
    /// start of the frontal displacement, and held there, s.
    pub speed_settle_s: Option<f64>,
    /// The relative tolerance of `speed_settle_s`. Default 0.1.
    pub speed_tolerance: Option<f64>,
    /// The first stop after S_o at least this far from the obstacle, m.
    pub stop_distance_min_m: Option<f64>,
    /// And at most this far, m.
    pub stop_distance_max_m: Option<f64>,
    /// The frontal flow's tracking error once settled (`speed_tolerance`'s RMS) at most
    /// this, %.
    pub speed_rms_max_pct: Option<f64>,
    /// The horizontal drift while hovering before the first frontal displacement (or the
    /// whole flight) at most this, m.
    pub hover_drift_max_m: Option<f64>,
    /// The vehicle ends the run at least this far along x (past the obstacles it must
    /// pass), m.
    pub final_x_min_m: Option<f64>,
    /// The sides of the first lateral displacements, in order (`left`, `right`): where the
    /// geometry says which way round is shorter.
    pub sides: Option<Vec<String>>,
    /// A dead end declared (true), or none (false).
    pub dead_end: Option<bool>,
    /// S_o raised (true), or never (false).
    pub obstacle_alarm: Option<bool>,
    /// The stop distance grows from one variant to the next (in file order).
    pub stop_distance_increases: Option<bool>,
    /// The mission's script finished.
    pub completes: Option<bool>,
    /// At most this many failsafes.
    pub failsafes: Option<u64>,
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// What it shows.
    pub description: String,
    /// The longest simulation time of a run, s (a run ends earlier when the script is done).
    pub duration_s: f64,
    /// One run per seed (and variant).
    pub seeds: Vec<u64>,
    /// The operator's side.
    pub mission: Mission,
    /// The vehicle's configuration, over its defaults.
    pub vehicle: toml::Table,
    /// The ground station's configuration, over its defaults.
    pub groundstation: toml::Table,
    /// The variants; none means one run of the scenario as it is.
    pub variants: Vec<Variant>,
    /// What the runs must show.
    pub expect: Expectations,
    /// The bench's own sections.
    pub bench: BenchConfig,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    #[serde(default)]
    description: String,
    duration_s: f64,
    #[serde(default = "default_seeds")]
    seeds: Vec<u64>,
    mission: Mission,
    #[serde(default)]
    vehicle: toml::Table,
    #[serde(default)]
    groundstation: toml::Table,
    #[serde(default)]
    variants: Vec<Variant>,
    #[serde(default)]
    expect: Expectations,
}

fn default_seeds() -> Vec<u64> {
    vec![1]
}

/// `over` merged into `base`: tables key by key, anything else replaced.
pub fn merge(base: &toml::Table, over: &toml::Table) -> toml::Table {
    let mut out = base.clone();
    for (key, value) in over {
        let merged = match (out.get(key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => toml::Value::Table(merge(b, o)),
            _ => value.clone(),
        };
        out.insert(key.clone(), merged);
    }
    out
}

impl Scenario {
    /// Parses a scenario from `text`; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, ConfigFileError> {
        let invalid = |message: String| ConfigFileError::invalid(path, message);
        let table: toml::Table = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        let (own, bench): (toml::Table, toml::Table) = table
            .into_iter()
            .partition(|(k, _)| SCENARIO_KEYS.contains(&k.as_str()));
        let file: ScenarioFile = own
            .try_into()
            .map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        let bench: BenchConfig = bench
            .try_into()
            .map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        bench.validate().map_err(invalid)?;
        if !(file.duration_s.is_finite() && file.duration_s > 0.0 && file.duration_s <= 3600.0) {
            return Err(invalid(format!(
                "duration_s must be in (0, 3600] s, not {}",
                file.duration_s
            )));
        }
        if file.seeds.is_empty() {
            return Err(invalid("seeds must name at least one seed".into()));
        }
        if file.mission.script.trim().is_empty() {
            return Err(invalid("mission.script is empty".into()));
        }
        for (field, value) in [
            ("speed_tolerance", file.expect.speed_tolerance),
            ("speed_rms_max_pct", file.expect.speed_rms_max_pct),
            ("hover_drift_max_m", file.expect.hover_drift_max_m),
            ("stop_distance_max_m", file.expect.stop_distance_max_m),
        ] {
            if let Some(v) = value
                && !(v.is_finite() && v > 0.0)
            {
                return Err(invalid(format!("expect.{field} must be positive, not {v}")));
            }
        }
        if let Some(sides) = &file.expect.sides
            && let Some(bad) = sides.iter().find(|s| *s != "left" && *s != "right")
        {
            return Err(invalid(format!(
                "expect.sides: {bad:?} is neither \"left\" nor \"right\""
            )));
        }
        Ok(Self {
            name: file.name,
            description: file.description,
            duration_s: file.duration_s,
            seeds: file.seeds,
            mission: file.mission,
            vehicle: file.vehicle,
            groundstation: file.groundstation,
            variants: file.variants,
            expect: file.expect,
            bench,
        })
    }

    /// Reads a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        let text = protocol::config_file::read(path)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The runs: (variant name, its vehicle table, its ground-station table) for each
    /// variant, or the scenario itself when it has none.
    pub fn runs(&self) -> Vec<(String, toml::Table, toml::Table)> {
        if self.variants.is_empty() {
            return vec![(
                "default".into(),
                self.vehicle.clone(),
                self.groundstation.clone(),
            )];
        }
        self.variants
            .iter()
            .map(|v| {
                (
                    v.name.clone(),
                    merge(&self.vehicle, &v.vehicle),
                    merge(&self.groundstation, &v.groundstation),
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn documented() -> String {
        crate::config::doc_example(include_str!("mod.rs"), "name = ")
    }

    #[test]
    fn the_documented_scenario_reads() {
        let s = Scenario::parse(&documented(), "doc").unwrap();
        assert_eq!(s.name, "frontal-stop");
        assert_eq!(s.seeds, vec![1]);
        assert_eq!(s.bench.world.boxes.len(), 1);
        assert_eq!(s.expect.collisions, Some(0));
        let runs = s.runs();
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].0, "k_prev 0.2");
        assert_eq!(
            runs[0].1["anti_collision"]["k_prev_rad_s"].as_float(),
            Some(0.2)
        );
        assert_eq!(
            runs[0].2["navigation"]["cruise_flow_px_s"].as_float(),
            Some(60.0)
        );
    }

    #[test]
    fn errors_name_the_field() {
        let with = |extra: &str| Scenario::parse(&format!("{}\n{extra}", documented()), "s.toml");
        let error = |extra: &str| with(extra).unwrap_err().to_string();
        assert!(error("[imu]\nrate_hz = -1.0").contains("imu"));
        let typo = documented().replace("collisions = 0", "collisionz = 0");
        let typo = Scenario::parse(&typo, "s.toml").unwrap_err().to_string();
        assert!(typo.contains("collisionz"), "{typo}");
        assert!(error("[cameras]\nrate_hz = 0").contains("cameras.rate_hz"));
        let no_script = documented().replace("script = \"wait", "scriptt = \"wait");
        assert!(Scenario::parse(&no_script, "s.toml").is_err());
        let error = Scenario::parse(&documented().replace("40.0", "-1.0"), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(error.starts_with("s.toml: duration_s"), "{error}");
    }

    #[test]
    fn tables_merge_key_by_key() {
        let base: toml::Table = toml::from_str("a = { b = 1, c = 2 }\nd = 3").unwrap();
        let over: toml::Table = toml::from_str("a = { c = 5 }\ne = 4").unwrap();
        let merged = merge(&base, &over);
        assert_eq!(merged["a"]["b"].as_integer(), Some(1));
        assert_eq!(merged["a"]["c"].as_integer(), Some(5));
        assert_eq!(merged["d"].as_integer(), Some(3));
        assert_eq!(merged["e"].as_integer(), Some(4));
    }

    #[test]
    fn the_shipped_scenarios_read() {
        let dir = std::env::var_os("CARGO_MANIFEST_DIR")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
            .join("../scenarios");
        let mut count = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                count += 1;
            }
        }
        assert!(count >= 1, "no scenario in {}", dir.display());
    }
}
