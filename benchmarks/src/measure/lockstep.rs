//! A scenario in lockstep, as `bench run scenarios/NAME.toml` runs it (the IMU at 500 Hz,
//! the vehicle and the ground station started by the bench), without recording: the
//! real-time factor from the bench's summary, and the peak memory and CPU time of the three
//! binaries. `course` with both cameras, optionally at another camera rate, through a link
//! with a latency (with or without the bench's lookahead), and cut short; `hover` without
//! cameras, the loop of CAN and link messages alone.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::usage::{CpuTime, PeakMemory, UsageSampler};

/// What a lockstep run varies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LockstepCase {
    /// The scenario, `scenarios/NAME.toml`.
    pub scenario: &'static str,
    /// Whether the cameras render (`--no-cameras` when not).
    pub cameras: bool,
    /// Both cameras' rate, Hz.
    pub camera_rate_hz: f64,
    /// The simulation time to run, s; the whole scenario when `None`.
    pub duration_s: Option<f64>,
    /// The link's latency both ways, ms (its least delay: no jitter).
    pub latency_ms: f64,
    /// Whether the bench runs ahead of the ground station by the link's least delay.
    pub lookahead: bool,
}

impl LockstepCase {
    /// The course as it is: cameras at `camera_rate_hz`, the scenario's ideal link.
    pub fn course(camera_rate_hz: f64, duration_s: Option<f64>) -> Self {
        Self {
            scenario: "course",
            cameras: true,
            camera_rate_hz,
            duration_s,
            latency_ms: 0.0,
            lookahead: true,
        }
    }

    /// The hover as it is, without cameras: what the CAN and link messages cost alone.
    pub fn hover_without_cameras(duration_s: Option<f64>) -> Self {
        Self {
            scenario: "hover",
            cameras: false,
            ..Self::course(30.0, duration_s)
        }
    }
}

fn yes() -> bool {
    true
}

fn course() -> String {
    "course".to_owned()
}

/// One lockstep run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LockstepRun {
    /// The scenario (absent from older measurements: `course`).
    #[serde(default = "course")]
    pub scenario: String,
    /// Whether the cameras rendered (absent from older measurements: they did).
    #[serde(default = "yes")]
    pub cameras: bool,
    /// Both cameras' rate, Hz.
    pub camera_rate_hz: f64,
    /// The link's latency both ways, ms (absent from older measurements: 0).
    #[serde(default)]
    pub latency_ms: f64,
    /// Whether the bench ran ahead of the ground station (absent from older measurements:
    /// it did, by nothing).
    #[serde(default = "yes")]
    pub lookahead: bool,
    /// Batches the bench held while it ran ahead of the ground station (absent from older
    /// measurements).
    #[serde(default)]
    pub held_batches: u64,
    /// Simulation time reached, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Whether every expectation of the scenario held (the full course only).
    pub passed: bool,
    /// Peak resident set of each binary, KiB.
    pub peak_memory_kib: PeakMemory,
    /// CPU time (user + system) of each binary, s (absent from older measurements).
    #[serde(default)]
    pub cpu_s: CpuTime,
    /// Where the bench's wall time went, s by what it did or waited for (its summary's
    /// `wall_profile`; absent from older measurements).
    #[serde(default)]
    pub wall_profile: BTreeMap<String, f64>,
}

impl LockstepRun {
    /// CPU time of the three binaries per simulated second, ms.
    pub fn cpu_ms_per_sim_s(&self) -> Option<f64> {
        let total: f64 = self.cpu_s.values().sum();
        (total > 0.0 && self.sim_time_s > 0.0).then(|| 1e3 * total / self.sim_time_s)
    }

    /// The real-time factor the CPU time allows on `cores` cores, were the run perfectly
    /// parallel: simulated seconds per second of `cores` CPUs.
    pub fn cpu_bound(&self, cores: usize) -> Option<f64> {
        self.cpu_ms_per_sim_s().map(|ms| cores as f64 * 1e3 / ms)
    }
}

/// A scenario's text with `[cameras] rate_hz` set and, when given, a shorter duration.
fn scenario_text(scenario: &str, camera_rate_hz: f64, duration_s: Option<f64>) -> String {
    let mut text: String = scenario
        .lines()
        .map(|line| match duration_s {
            Some(d) if line.starts_with("duration_s") => format!("duration_s = {d:.1}"),
            _ => line.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    text.push_str(&format!("\n\n[cameras]\nrate_hz = {camera_rate_hz:.1}\n"));
    text
}

/// Runs the case's scenario in `dir` as `case` says on mcast bus `bus`.
pub fn run(dir: &Path, case: &LockstepCase, bus: u8) -> anyhow::Result<LockstepRun> {
    let LockstepCase {
        scenario: name,
        cameras,
        camera_rate_hz,
        duration_s,
        latency_ms,
        lookahead,
    } = *case;
    let shipped = crate::workspace_dir().join(format!("scenarios/{name}.toml"));
    let text = std::fs::read_to_string(&shipped)
        .with_context(|| format!("reading {}", shipped.display()))?;
    let scenario = dir.join(format!("{name}.toml"));
    std::fs::write(&scenario, scenario_text(&text, camera_rate_hz, duration_s))?;
    let out = dir.join("runs");
    let mut child = super::command("bench", dir, "bench.log")?
        .arg("run")
        .arg(&scenario)
        // One run: the figures are seed 1's, and the CPU time is the tree's over the run.
        .args([
            "--seeds",
            "1",
            "--no-record",
            "--can",
            &format!("mcast:{bus}"),
        ])
        .args(["--zenoh-listen", &super::free_endpoint()?])
        .args(if latency_ms > 0.0 {
            vec!["--latency-ms".to_owned(), format!("{latency_ms}")]
        } else {
            Vec::new()
        })
        .args((!lookahead).then_some("--no-lookahead"))
        .args((!cameras).then_some("--no-cameras"))
        .arg("--out")
        .arg(&out)
        .spawn()
        .context("starting the bench")?;
    let sampler = UsageSampler::start(child.id());
    let status = child.wait()?;
    let usage = sampler.finish();
    let summary_path =
        bench::scenario::runner::run_dir(&out, name, "default", 1).join("summary.json");
    let text = std::fs::read_to_string(&summary_path).with_context(|| {
        format!(
            "the bench ({status}) wrote no {}: see {}",
            summary_path.display(),
            dir.join("bench.log").display()
        )
    })?;
    let summary: serde_json::Value = serde_json::from_str(&text)?;
    let number = |key: &str| {
        summary[key]
            .as_f64()
            .with_context(|| format!("{} has no {key}", summary_path.display()))
    };
    Ok(LockstepRun {
        scenario: name.to_owned(),
        cameras,
        camera_rate_hz,
        latency_ms,
        lookahead,
        held_batches: summary["lookahead"]["held"].as_u64().unwrap_or(0),
        sim_time_s: number("sim_time_s")?,
        wall_time_s: number("wall_time_s")?,
        real_time_factor: number("real_time_factor")?,
        passed: status.success(),
        peak_memory_kib: usage.peak_memory_kib,
        cpu_s: usage.cpu_s,
        wall_profile: serde_json::from_value(summary["wall_profile"].clone())
            .with_context(|| format!("{} has no wall_profile", summary_path.display()))?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scenario_gets_the_rate_and_the_duration() {
        let text = scenario_text(
            "name = \"course\"\nduration_s = 180.0\n[world]\nseed = 7",
            60.0,
            Some(20.0),
        );
        let table: toml::Table = text.parse().unwrap();
        assert_eq!(table["duration_s"].as_float(), Some(20.0));
        assert_eq!(table["cameras"]["rate_hz"].as_float(), Some(60.0));
        assert_eq!(table["world"]["seed"].as_integer(), Some(7));
    }

    #[test]
    fn the_cpu_figures_come_from_the_binaries_cpu_time() {
        let run = LockstepRun {
            scenario: "course".into(),
            cameras: true,
            camera_rate_hz: 30.0,
            latency_ms: 0.0,
            lookahead: true,
            held_batches: 0,
            sim_time_s: 100.0,
            wall_time_s: 25.0,
            real_time_factor: 4.0,
            passed: true,
            peak_memory_kib: PeakMemory::new(),
            cpu_s: [("bench", 12.0), ("groundstation", 10.0), ("vehicle", 3.0)]
                .into_iter()
                .map(|(n, s)| (n.to_owned(), s))
                .collect(),
            wall_profile: BTreeMap::new(),
        };
        assert_eq!(run.cpu_ms_per_sim_s(), Some(250.0));
        assert_eq!(run.cpu_bound(2), Some(8.0));
        let unmeasured = LockstepRun {
            cpu_s: CpuTime::new(),
            ..run
        };
        assert_eq!(unmeasured.cpu_bound(2), None);
    }
}
