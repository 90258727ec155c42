//! The `course` scenario in lockstep, as `bench run scenarios/course.toml` runs it (both
//! cameras, the IMU at 500 Hz, the vehicle and the ground station started by the bench),
//! without recording: the real-time factor from the bench's summary and the peak memory
//! of the three binaries. Optionally at another camera rate and cut short.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::memory::{MemorySampler, PeakMemory};

/// One lockstep run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LockstepRun {
    /// Both cameras' rate, Hz.
    pub camera_rate_hz: f64,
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
}

/// The course's text with `[cameras] rate_hz` set and, when given, a shorter duration.
fn scenario_text(course: &str, camera_rate_hz: f64, duration_s: Option<f64>) -> String {
    let mut text: String = course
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

/// Runs the course in `dir` at `camera_rate_hz` for `duration_s` (the whole scenario when
/// `None`) on mcast bus `bus`.
pub fn run(
    dir: &Path,
    camera_rate_hz: f64,
    duration_s: Option<f64>,
    bus: u8,
) -> anyhow::Result<LockstepRun> {
    let course_path = crate::workspace_dir().join("scenarios/course.toml");
    let course = std::fs::read_to_string(&course_path)
        .with_context(|| format!("reading {}", course_path.display()))?;
    let scenario = dir.join("course.toml");
    std::fs::write(
        &scenario,
        scenario_text(&course, camera_rate_hz, duration_s),
    )?;
    let out = dir.join("runs");
    let mut child = super::command("bench", dir, "bench.log")?
        .arg("run")
        .arg(&scenario)
        .args(["--no-record", "--can", &format!("mcast:{bus}")])
        .args(["--zenoh-listen", &super::free_endpoint()?])
        .arg("--out")
        .arg(&out)
        .spawn()
        .context("starting the bench")?;
    let sampler = MemorySampler::start(child.id());
    let status = child.wait()?;
    let peak_memory_kib = sampler.finish();
    let summary_path =
        bench::scenario::runner::run_dir(&out, "course", "default", 1).join("summary.json");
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
        camera_rate_hz,
        sim_time_s: number("sim_time_s")?,
        wall_time_s: number("wall_time_s")?,
        real_time_factor: number("real_time_factor")?,
        passed: status.success(),
        peak_memory_kib,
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
}
