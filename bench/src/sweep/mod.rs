//! `bench sweep SWEEP.toml`: the link-delay study (issue 8). A grid of lockstep missions,
//! scenarios × latency × jitter × loss × burst loss × seeds, run several at once (each its
//! own `bench run SCENARIO` with its own zenoh port and CAN bus), resumable, and summed up
//! in a CSV of every run, a Markdown table per cell, plots and the safe envelope.
//!
//! - [`grid`]: the runs and their directories, pure.
//! - [`aggregate`]: rows from scores, the cells' aggregates, the safe envelope, pure.
//! - [`output`]: the CSV, the Markdown, `envelope.json` and the SVG plots.
//! - [`generalization`]: rates with Wilson intervals over generated worlds, by kind, pure.
//! - [`runner`]: the pool of child processes, the progress bar, resumption (I/O).
//!
//! A sweep may run generated worlds ([`crate::worlds`]) besides or instead of scenario
//! files: the `[[worlds]]` entries draw them from a family into the sweep's `scenarios/`,
//! each world seed a scenario, and `config.seeds` are then the runs' noise seeds. Their
//! rates by kind of world go to `generalization.md`.
//!
//! ```toml
//! name = "link-delay"
//! description = "Stopping before a wall through a slower and lossier link."
//! seeds = [1, 2]
//!
//! [[scenarios]]                  # the path is relative to this file
//! path = "../scenarios/frontal-stop.toml"
//! variants = ["k_prev 0.038"]    # optional: only these of its variants (default all)
//!
//! [[worlds]]                     # optional: generated worlds, each a scenario of the sweep
//! family = "../worlds/corridors.toml"
//! set = "evaluation"             # the family's "evaluation" or "tuning" seeds,
//! # seeds = [1000, 1019]         # or these world seeds instead
//! [[worlds.variants]]            # optional: each world runs each (a scenario's [[variants]])
//! name = "path"
//! groundstation = { vision = { path = { enabled = true } } }
//!
//! [link]                         # both directions; every run gets each value explicitly
//! latency_ms = [0, 100, 200]
//! jitter_ms = [0]                # σ of a normal delay (default [0])
//! loss = [0.0, 0.1]              # independent loss (default [0])
//! burst_loss = [0.0]             # Gilbert-Elliott, mean burst 5 messages (default [0])
//!
//! [run]                          # optional
//! jobs = 2                       # runs at once (default: the machine's cores)
//! buses = [40, 79]               # the mcast buses the jobs take, first and last
//! record = false                 # keep each run's run.mcap and report (large)
//! timeout_s = 900.0              # wall time one run may take
//! ```

pub mod aggregate;
pub mod generalization;
pub mod grid;
pub mod output;
pub mod runner;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use protocol::config_file::ConfigFileError;

/// A sweep that cannot be run or summed up; the message names the file and the field.
#[derive(Debug, Error)]
pub enum SweepError {
    /// The sweep file, one of its scenarios or one of its families cannot be read or used.
    #[error(transparent)]
    Config(#[from] ConfigFileError),
    /// A file or directory cannot be written or read.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The CSV cannot be written.
    #[error("{}: {source}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        source: csv::Error,
    },
    /// A plot or a JSON file cannot be made.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The command line's options do not fit the sweep.
    #[error("{0}")]
    Options(String),
    /// A run's process cannot be started.
    #[error("cannot start a run: {0}")]
    Spawn(String),
    /// Ctrl-C or SIGTERM: the finished runs stay, the others are killed.
    #[error("interrupted: {done} of {total} runs done; run the sweep again to resume")]
    Interrupted {
        /// Runs done.
        done: usize,
        /// Runs in the grid.
        total: usize,
    },
    /// Some runs produced no score.
    #[error("{} of {total} runs produced no score (their bench.log says why): {}", broken.len(), broken.join("; "))]
    Broken {
        /// Each run's directory and what happened.
        broken: Vec<String>,
        /// Runs in the grid.
        total: usize,
    },
}

/// A scenario of the sweep.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioEntry {
    /// The scenario file, relative to the sweep file.
    pub path: PathBuf,
    /// Only these of its variants; empty: all.
    #[serde(default)]
    pub variants: Vec<String>,
}

/// Which of a family's worlds a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldSet {
    /// The family's tuning seeds.
    Tuning,
    /// The family's evaluation seeds.
    Evaluation,
}

/// Generated worlds of the sweep: a family and which of its seeds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldsEntry {
    /// The family file, relative to the sweep file.
    pub family: PathBuf,
    /// One of the family's seed sets.
    pub set: Option<WorldSet>,
    /// Or these world seeds, [first, last].
    pub seeds: Option<[u64; 2]>,
    /// Settings each world runs with, one run each, as a scenario's `[[variants]]`; none:
    /// the world as drawn (the defaults). The rates are grouped by variant.
    #[serde(default)]
    pub variants: Vec<crate::scenario::Variant>,
}

impl WorldsEntry {
    /// The world seeds, [first, last], of `family`.
    pub fn seeds(&self, family: &crate::worlds::Family) -> [u64; 2] {
        match (self.seeds, self.set) {
            (Some(seeds), _) => seeds,
            (None, Some(WorldSet::Tuning)) => family.tuning_seeds,
            (None, _) => family.evaluation_seeds,
        }
    }
}

/// The link's grid: every combination is a cell, on both directions.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkGrid {
    /// Latencies, ms.
    pub latency_ms: Vec<f64>,
    /// σ of a normal jitter, ms.
    #[serde(default = "zero")]
    pub jitter_ms: Vec<f64>,
    /// Independent loss probabilities.
    #[serde(default = "zero")]
    pub loss: Vec<f64>,
    /// Long-run losses of a Gilbert-Elliott chain (mean burst 5 messages).
    #[serde(default = "zero")]
    pub burst_loss: Vec<f64>,
}

fn zero() -> Vec<f64> {
    vec![0.0]
}

/// How the runs go.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSettings {
    /// Runs at once; `None`: the machine's cores.
    pub jobs: Option<usize>,
    /// The mcast bus numbers the jobs take, first and last (each job its own).
    pub buses: [u8; 2],
    /// Keep each run's recording and report.
    pub record: bool,
    /// Wall time one run may take, s.
    pub timeout_s: f64,
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            jobs: None,
            buses: [40, 79],
            record: false,
            timeout_s: 900.0,
        }
    }
}

/// A sweep file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Its name (a directory name).
    pub name: String,
    /// What it studies.
    #[serde(default)]
    pub description: String,
    /// Every cell runs every seed.
    pub seeds: Vec<u64>,
    /// The scenarios.
    #[serde(default)]
    pub scenarios: Vec<ScenarioEntry>,
    /// Generated worlds, each a scenario.
    #[serde(default)]
    pub worlds: Vec<WorldsEntry>,
    /// The link's grid.
    pub link: LinkGrid,
    /// How the runs go.
    #[serde(default)]
    pub run: RunSettings,
}

/// `values` all finite within `range`, none twice; `field` names them in the error.
fn check_list(field: &str, values: &[f64], min: f64, max: f64) -> Result<(), String> {
    if values.is_empty() {
        return Err(format!("{field} must list at least one value"));
    }
    for (i, v) in values.iter().enumerate() {
        if !(v.is_finite() && *v >= min && *v <= max) {
            return Err(format!("{field}: {v} is not in [{min}, {max}]"));
        }
        if values[..i].contains(v) {
            return Err(format!("{field} lists {v} twice"));
        }
    }
    Ok(())
}

impl SweepConfig {
    /// Parses a sweep from `text`; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, SweepError> {
        let invalid = |message: String| ConfigFileError::invalid(path, message);
        let config: Self = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        config.validate().map_err(invalid)?;
        Ok(config)
    }

    /// Reads a sweep file; the scenarios' paths become relative to the working directory.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let name = path.display().to_string();
        let text = protocol::config_file::read(path)?;
        let mut config = Self::parse(&text, &name)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        for entry in &mut config.scenarios {
            entry.path = dir.join(&entry.path);
        }
        for entry in &mut config.worlds {
            entry.family = dir.join(&entry.family);
        }
        Ok(config)
    }

    /// Checks every value; the message names the field.
    fn validate(&self) -> Result<(), String> {
        let safe = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.';
        if self.name.is_empty() || self.name.starts_with('.') || !self.name.chars().all(safe) {
            return Err(format!(
                "name `{}` must be a directory name: letters, digits, `-`, `_`, `.`",
                self.name
            ));
        }
        if self.seeds.is_empty() {
            return Err("seeds must name at least one seed".into());
        }
        if let Some(seed) = (1..self.seeds.len()).find_map(|i| {
            self.seeds[..i]
                .contains(&self.seeds[i])
                .then_some(self.seeds[i])
        }) {
            return Err(format!("seeds lists {seed} twice"));
        }
        if self.scenarios.is_empty() && self.worlds.is_empty() {
            return Err(
                "the sweep must name at least one scenario ([[scenarios]] path = ...) \
                 or family of worlds ([[worlds]] family = ...)"
                    .into(),
            );
        }
        for (i, entry) in self.worlds.iter().enumerate() {
            match (entry.set, entry.seeds) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(format!(
                        "worlds[{i}] must have either set (\"evaluation\" or \"tuning\") or seeds = [first, last]"
                    ));
                }
                (None, Some([first, last])) if first > last => {
                    return Err(format!(
                        "worlds[{i}].seeds must be [first, last], not [{first}, {last}]"
                    ));
                }
                _ => {}
            }
        }
        let link = &self.link;
        check_list("link.latency_ms", &link.latency_ms, 0.0, 60_000.0)?;
        check_list("link.jitter_ms", &link.jitter_ms, 0.0, 60_000.0)?;
        check_list("link.loss", &link.loss, 0.0, 1.0)?;
        check_list("link.burst_loss", &link.burst_loss, 0.0, 1.0)?;
        let run = &self.run;
        if run.jobs == Some(0) {
            return Err("run.jobs must be at least 1".into());
        }
        let [first, last] = run.buses;
        if first > last {
            return Err(format!(
                "run.buses: the first bus ({first}) comes after the last ({last})"
            ));
        }
        if !(run.timeout_s.is_finite() && run.timeout_s > 0.0) {
            return Err(format!(
                "run.timeout_s must be a positive number of seconds, not {}",
                run.timeout_s
            ));
        }
        Ok(())
    }
}

/// Bus numbers `FIRST-LAST` (or one number), as `--buses` takes them.
pub fn parse_buses(text: &str) -> Result<[u8; 2], String> {
    let bad = || format!("`{text}` is not FIRST-LAST, two mcast bus numbers 0..255 (e.g. 40-79)");
    let (first, last) = text.split_once('-').unwrap_or((text, text));
    let number = |t: &str| t.trim().parse::<u8>().map_err(|_| bad());
    let buses = [number(first)?, number(last)?];
    if buses[0] > buses[1] {
        return Err(bad());
    }
    Ok(buses)
}

/// The scenario file's `text` with only the `wanted` variants (all when empty), as the
/// sweep runs it; `path` names it in errors.
pub fn select_variants(text: &str, wanted: &[String], path: &str) -> Result<String, SweepError> {
    if wanted.is_empty() {
        return Ok(text.to_owned());
    }
    let invalid = |message: String| SweepError::from(ConfigFileError::invalid(path, message));
    let mut table: toml::Table = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
    let variants = match table.remove("variants") {
        Some(toml::Value::Array(variants)) => variants,
        _ => Vec::new(),
    };
    let name = |v: &toml::Value| {
        v.get("name")
            .and_then(toml::Value::as_str)
            .map(str::to_owned)
    };
    let names: Vec<String> = variants.iter().filter_map(name).collect();
    if let Some(missing) = wanted.iter().find(|w| !names.contains(w)) {
        return Err(invalid(format!(
            "the sweep wants variant `{missing}`, the scenario has {names:?}"
        )));
    }
    let kept: Vec<toml::Value> = variants
        .into_iter()
        .filter(|v| name(v).is_some_and(|n| wanted.contains(&n)))
        .collect();
    table.insert("variants".into(), toml::Value::Array(kept));
    toml::to_string(&table).map_err(|e| invalid(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn documented() -> String {
        crate::config::doc_example(include_str!("mod.rs"), "name = ")
    }

    #[test]
    fn the_documented_sweep_reads() {
        let sweep = SweepConfig::parse(&documented(), "doc").unwrap();
        assert_eq!(sweep.name, "link-delay");
        assert_eq!(sweep.seeds, vec![1, 2]);
        assert_eq!(sweep.scenarios[0].variants, vec!["k_prev 0.038"]);
        assert_eq!(sweep.link.latency_ms, vec![0.0, 100.0, 200.0]);
        assert_eq!(sweep.link.loss, vec![0.0, 0.1]);
        assert_eq!(sweep.run.buses, [40, 79]);
        assert_eq!(sweep.run.jobs, Some(2));
        assert_eq!(sweep.worlds[0].set, Some(WorldSet::Evaluation));
    }

    #[test]
    fn worlds_take_a_set_or_seeds() {
        let parse = |worlds: &str| {
            let text = format!(
                "name = \"g\"\nseeds = [1]\n[[worlds]]\nfamily = \"f.toml\"\n{worlds}\n\
                 [link]\nlatency_ms = [0]\n"
            );
            SweepConfig::parse(&text, "g.toml").map_err(|e| e.to_string())
        };
        let family = crate::worlds::Family::parse(
            include_str!("../../../worlds/corridors.toml"),
            "corridors.toml",
        )
        .unwrap();
        let sweep = parse("set = \"tuning\"").unwrap();
        assert!(sweep.scenarios.is_empty(), "worlds alone make a sweep");
        assert_eq!(sweep.worlds[0].seeds(&family), family.tuning_seeds);
        let sweep = parse("seeds = [1000, 1004]").unwrap();
        assert_eq!(sweep.worlds[0].seeds(&family), [1000, 1004]);
        let both = parse("set = \"tuning\"\nseeds = [1, 2]").unwrap_err();
        assert!(both.contains("worlds[0] must have either set"), "{both}");
        assert!(
            parse("")
                .unwrap_err()
                .contains("worlds[0] must have either")
        );
        assert!(
            parse("seeds = [5, 2]")
                .unwrap_err()
                .contains("[first, last]")
        );
        assert!(
            parse("set = \"all\"")
                .unwrap_err()
                .contains("unknown variant")
        );
    }

    #[test]
    fn defaults_fill_what_is_left_out() {
        let text = "name = \"s\"\nseeds = [1]\n[[scenarios]]\npath = \"a.toml\"\n\
                    [link]\nlatency_ms = [0, 50]\n";
        let sweep = SweepConfig::parse(text, "s.toml").unwrap();
        assert_eq!(sweep.link.jitter_ms, vec![0.0]);
        assert_eq!(sweep.link.burst_loss, vec![0.0]);
        assert_eq!(sweep.run, RunSettings::default());
    }

    #[test]
    fn errors_name_the_field() {
        let error = |from: &str, to: &str| {
            SweepConfig::parse(&documented().replace(from, to), "s.toml")
                .unwrap_err()
                .to_string()
        };
        assert!(error("loss = [0.0, 0.1]", "loss = [0.0, 1.5]").contains("link.loss: 1.5"));
        assert!(error("[0, 100, 200]", "[0, 100, 100]").contains("latency_ms lists 100 twice"));
        assert!(error("[0, 100, 200]", "[]").contains("link.latency_ms must list"));
        assert!(error("seeds = [1, 2]", "seeds = [2, 2]").contains("seeds lists 2 twice"));
        assert!(error("jobs = 2", "jobz = 2").contains("jobz"));
        assert!(error("jobs = 2", "jobs = 0").contains("run.jobs"));
        assert!(error("[40, 79]", "[79, 40]").contains("run.buses"));
        assert!(error("\"link-delay\"", "\"a/b\"").contains("name `a/b`"));
        assert!(error("timeout_s = 900.0", "timeout_s = -1.0").contains("run.timeout_s"));
        let error = error("seeds = [1, 2]", "seeds = []");
        assert!(error.starts_with("s.toml: seeds"), "{error}");
    }

    #[test]
    fn the_shipped_sweeps_read_and_their_scenarios_too() {
        let dir = std::env::var_os("CARGO_MANIFEST_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
            .join("../sweeps");
        let mut count = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let sweep = SweepConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
                for w in &sweep.worlds {
                    crate::worlds::Family::load(&w.family).unwrap_or_else(|e| panic!("{e}"));
                }
                for s in &sweep.scenarios {
                    let name = s.path.display().to_string();
                    let text =
                        std::fs::read_to_string(&s.path).unwrap_or_else(|e| panic!("{name}: {e}"));
                    let text = select_variants(&text, &s.variants, &name).unwrap();
                    crate::scenario::Scenario::parse(&text, &name).unwrap();
                }
                count += 1;
            }
        }
        assert!(count >= 1, "no sweep in {}", dir.display());
    }

    #[test]
    fn bus_ranges_read() {
        assert_eq!(parse_buses("40-79"), Ok([40, 79]));
        assert_eq!(parse_buses("120"), Ok([120, 120]));
        assert!(parse_buses("79-40").is_err());
        assert!(parse_buses("40-300").unwrap_err().contains("FIRST-LAST"));
    }

    #[test]
    fn variants_are_selected_by_name() {
        let text = "name = \"x\"\n[[variants]]\nname = \"a\"\n[[variants]]\nname = \"b\"\n";
        assert_eq!(select_variants(text, &[], "x.toml").unwrap(), text);
        let only_b: toml::Table =
            toml::from_str(&select_variants(text, &["b".into()], "x.toml").unwrap()).unwrap();
        let names: Vec<&str> = only_b["variants"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["b"]);
        let error = select_variants(text, &["c".into()], "x.toml")
            .unwrap_err()
            .to_string();
        assert!(error.contains("variant `c`"), "{error}");
    }
}
