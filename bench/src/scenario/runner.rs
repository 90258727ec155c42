//! A scenario's runs, the I/O: for each variant and seed, the bench writes the vehicle's and
//! the ground station's configurations into the run's directory, starts both binaries (found
//! next to its own executable) on its bus and zenoh endpoint, runs the simulation until the
//! ground station's script is done (or the scenario's duration), and scores what was
//! recorded. Every run leaves in its directory: `vehicle.toml`, `groundstation.toml`, the
//! three processes' logs, `truth.jsonl`, `frames.jsonl`, `guidance.jsonl`,
//! `telemetry.jsonl`, `summary.json` (the bench's), `score.json`, and unless
//! [`RunnerOptions::record`] is off the recording `run.mcap` (for Foxglove;
//! [`crate::recorder`]) and its report (`report.md`, `report.json`, the SVG plots;
//! [`crate::report`]).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use protocol::can::{AnyBus, BusUri};
use protocol::link::bench::{FrameTruth, VehicleTruth};
use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::session::DefaultRole;
use protocol::link::vehicle_to_gcs::Telemetry;
use protocol::link::{Keys, SessionArgs};
use serde::Serialize;
use thiserror::Error;

use super::Scenario;
use super::score::{Recorded, RunScore, check_stop_distances, score};
use crate::camera::CameraRig;
use crate::config::load_airframe;
use crate::link::{LinkEmulator, LinkSchedule};
use crate::link_io::LinkIo;
use crate::node::{Pacing, Records, RunOptions, run};
use crate::recorder::RunRecorder;
use crate::report::write_report;
use crate::simulation::Simulation;

/// The recording's file name in a run's directory.
pub const RECORDING: &str = "run.mcap";
/// The run's CAN frames as a `candump -L` log, beside the recording.
pub const CANDUMP_LOG: &str = "can.log";

/// Starts a run's recording: its configurations attached, its name, variant and seed as
/// metadata, and the world (a failed write ends the recording, not the run).
fn start_recording(
    recorder: &mut RunRecorder,
    scenario: &Scenario,
    variant: &str,
    seed: u64,
    dir: &Path,
) -> Result<(), RunnerError> {
    for name in ["vehicle.toml", "groundstation.toml"] {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path).map_err(|e| file_error(&path, e))?;
        recorder.record(|r| r.attach(name, &text));
    }
    let bench = toml::to_string(&scenario.bench).map_err(run_error)?;
    recorder.record(|r| r.attach("bench.toml", &bench));
    let pairs = [
        ("scenario", scenario.name.clone()),
        ("description", scenario.description.clone()),
        ("variant", variant.to_owned()),
        ("seed", seed.to_string()),
        ("script", scenario.mission.script.clone()),
    ];
    let pairs = pairs.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
    recorder.record(|r| r.metadata(pairs));
    recorder.record(|r| r.world(&scenario.bench.world, protocol::SimTime::ZERO));
    Ok(())
}

/// How long the ground station gets to exit once the run is over.
const GCS_EXIT_TIMEOUT: Duration = Duration::from_secs(10);

/// A scenario run that could not be carried out.
#[derive(Debug, Error)]
pub enum RunnerError {
    /// A file could not be written or read.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// A binary could not be started.
    #[error("cannot start {binary}: {message}")]
    Spawn {
        /// Which.
        binary: String,
        /// Why.
        message: String,
    },
    /// The run itself failed.
    #[error("{0}")]
    Run(String),
}

fn run_error(e: impl std::fmt::Display) -> RunnerError {
    RunnerError::Run(e.to_string())
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> RunnerError {
    RunnerError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Where and how the runs go.
#[derive(Debug, Clone)]
pub struct RunnerOptions {
    /// The directory the runs' directories go in.
    pub out: PathBuf,
    /// The CAN bus.
    pub bus: BusUri,
    /// The zenoh endpoint the bench listens on and the others connect to.
    pub endpoint: String,
    /// Lockstep (default) or real time.
    pub pacing: Pacing,
    /// Seeds instead of the scenario's.
    pub seeds: Option<Vec<u64>>,
    /// Show a progress bar.
    pub progress: bool,
    /// Lockstep: how long to wait for a side's answer to a link batch.
    pub answer_timeout: Duration,
    /// Lockstep: run ahead of the ground station's answers by the uplink's least delay.
    pub lookahead: bool,
    /// Record each run (`run.mcap`) and write its report.
    pub record: bool,
    /// Render the cameras where the scenario's `[cameras]` enables them (false:
    /// `--no-cameras`, the ground station gets no frames).
    pub cameras: bool,
}

/// The summary of all runs of a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioSummary {
    /// The scenario's name.
    pub scenario: String,
    /// Every run's score.
    pub runs: Vec<RunScore>,
    /// Expectations over all runs that failed (the stop distances across variants).
    pub failures: Vec<String>,
    /// Whether every run met every expectation.
    pub passed: bool,
}

/// The directory of a run of `scenario` under `out`.
pub fn run_dir(out: &Path, scenario: &str, variant: &str, seed: u64) -> PathBuf {
    out.join(scenario).join(slug(variant, seed))
}

/// The directory name of a run.
fn slug(variant: &str, seed: u64) -> String {
    let name: String = variant
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    format!("{}-seed{seed}", name.trim_matches('-'))
}

fn write(path: &Path, text: &str) -> Result<(), RunnerError> {
    std::fs::write(path, text).map_err(|e| file_error(path, e))
}

/// How long a child stopped with SIGTERM has to exit before it is killed.
const STOP_TIMEOUT: Duration = Duration::from_secs(5);

/// Stops `child` with SIGTERM (it finishes its logs), then SIGKILL after [`STOP_TIMEOUT`].
async fn stop(child: &mut tokio::process::Child) {
    if let Some(pid) = child.id() {
        let pid = nix::unistd::Pid::from_raw(pid as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        if tokio::time::timeout(STOP_TIMEOUT, child.wait())
            .await
            .is_ok()
        {
            return;
        }
        tracing::warn!(%pid, "a child did not stop within {STOP_TIMEOUT:?} of SIGTERM: killed");
    }
    let _ = child.kill().await;
}

/// The JSON lines of `path` (none when it is absent). A last line cut short (a process
/// killed mid-write) is left out with a warning; any other bad line is an error.
fn read_lines<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, RunnerError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(file_error(path, e)),
    };
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let unterminated = !text.ends_with('\n');
    let mut values = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str(line) {
            Ok(value) => values.push(value),
            // The input ended inside the last, unterminated line: cut short.
            Err(e) if e.is_eof() && unterminated && i + 1 == lines.len() => {
                tracing::warn!(path = %path.display(), "the last line is cut short: left out");
            }
            Err(e) => return Err(file_error(path, e)),
        }
    }
    Ok(values)
}

fn create(path: &Path) -> Result<std::fs::File, RunnerError> {
    std::fs::File::create(path).map_err(|e| file_error(path, e))
}

/// A workspace binary next to this one.
fn sibling(name: &str) -> Result<PathBuf, RunnerError> {
    let exe = std::env::current_exe().map_err(|e| RunnerError::Spawn {
        binary: name.into(),
        message: e.to_string(),
    })?;
    let path = exe.with_file_name(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(RunnerError::Spawn {
            binary: name.into(),
            message: format!(
                "{} not found: build the workspace's binaries (`cargo build --workspace --bins`)",
                path.display()
            ),
        })
    }
}

fn spawn(name: &str, args: &[String], log: &Path) -> Result<tokio::process::Child, RunnerError> {
    tokio::process::Command::new(sibling(name)?)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(create(log)?)
        .kill_on_drop(true)
        .spawn()
        .map_err(|e| RunnerError::Spawn {
            binary: name.into(),
            message: e.to_string(),
        })
}

/// One run of `scenario` with `vehicle` and `groundstation` settings and `seed`, in `dir`.
#[allow(clippy::too_many_arguments)]
async fn run_one(
    scenario: &Scenario,
    variant: &str,
    vehicle: &toml::Table,
    groundstation: &toml::Table,
    seed: u64,
    dir: &Path,
    options: &RunnerOptions,
    shutdown: &mut (impl std::future::Future<Output = ()> + Unpin),
) -> Result<(RunScore, bool), RunnerError> {
    std::fs::create_dir_all(dir).map_err(|e| file_error(dir, e))?;
    let file = |name: &str| dir.join(name);
    let to_toml = |t: &toml::Table| toml::to_string(t).map_err(run_error);
    write(&file("vehicle.toml"), &to_toml(vehicle)?)?;
    write(&file("groundstation.toml"), &to_toml(groundstation)?)?;
    let airframe = load_airframe(&file("vehicle.toml")).map_err(run_error)?;

    let config = &scenario.bench;
    let sim = Simulation::new(&airframe, config, seed).map_err(run_error)?;
    let rig = (config.cameras.enabled && options.cameras)
        .then(|| {
            CameraRig::new(
                &config.cameras,
                config.world.clone(),
                seed ^ 0xCA3E_0000_0000_0000,
            )
        })
        .transpose()
        .map_err(|e| RunnerError::Run(format!("the cameras: {e}")))?;
    let bus = AnyBus::open(&options.bus)
        .map_err(|e| RunnerError::Run(format!("{}: {e}", options.bus)))?;
    let session = SessionArgs {
        listen: vec![options.endpoint.clone()],
        connect: Vec::new(),
        config_file: None,
        multicast_scouting: false,
    }
    .open(DefaultRole::Hub)
    .await
    .map_err(run_error)?;
    let emulator =
        LinkEmulator::new(config.link, seed ^ 0x11CE_0000_0000_0000).map_err(run_error)?;
    let schedule = LinkSchedule::new(&config.link_schedule).map_err(run_error)?;
    let keys = Keys::new(Keys::DEFAULT_VEHICLE).map_err(run_error)?;
    let link = LinkIo::open(session, keys, emulator)
        .await
        .map_err(run_error)?
        .with_schedule(schedule)
        .with_lookahead(options.lookahead);

    let path = |name: &str| file(name).display().to_string();
    let connect = ["--zenoh-connect".to_owned(), options.endpoint.clone()];
    let can = ["--can".to_owned(), options.bus.to_string()];
    let mut vehicle_args: Vec<String> = can.to_vec();
    vehicle_args.extend(connect.clone());
    vehicle_args.extend(["--config".into(), path("vehicle.toml")]);
    let mut vehicle_child = spawn("vehicle", &vehicle_args, &file("vehicle.log"))?;
    let mut gcs_args: Vec<String> = vec!["--no-console".into(), "--exit-after-script".into()];
    gcs_args.extend(connect);
    gcs_args.extend(["--config".into(), path("groundstation.toml")]);
    gcs_args.extend(["--script".into(), scenario.mission.script.clone()]);
    gcs_args.extend(["--guidance-log".into(), path("guidance.jsonl")]);
    gcs_args.extend(["--telemetry-log".into(), path("telemetry.jsonl")]);
    let mut gcs_child = spawn("groundstation", &gcs_args, &file("groundstation.log"))?;

    config.log_bus_budget();
    let run_options = RunOptions {
        node_id: protocol::dronecan::NodeId::new(100).map_err(run_error)?,
        vehicle_node_id: protocol::dronecan::NodeId::new(10).map_err(run_error)?,
        pacing: options.pacing,
        duration: Duration::from_secs_f64(scenario.duration_s),
        wait_for_vehicle: Duration::from_secs(20),
        progress: options.progress,
        answer_timeout: options.answer_timeout,
        end_when_gcs_leaves: true,
        actuation_delay_samples: config.esc.actuation_delay_samples,
        can_bus: config.can_bus,
    };
    let mut truth_file = std::io::BufWriter::new(create(&file("truth.jsonl"))?);
    let mut frames_file = std::io::BufWriter::new(create(&file("frames.jsonl"))?);
    let mut recorder = if options.record {
        let mut recorder = RunRecorder::create(&file(RECORDING))
            .and_then(|r| r.with_candump(&file(CANDUMP_LOG)))
            .map_err(run_error)?;
        start_recording(&mut recorder, scenario, variant, seed, dir).map_err(run_error)?;
        Some(recorder)
    } else {
        None
    };
    tracing::info!(scenario = %scenario.name, variant, seed, dir = %dir.display(), "run starting");
    let outcome = run(
        sim,
        bus,
        Some(link),
        rig,
        &run_options,
        Records {
            truth: &mut truth_file,
            frame_truth: &mut frames_file,
            recorder: recorder.as_mut(),
        },
        &mut *shutdown,
    )
    .await;
    drop((truth_file, frames_file));
    // Finished whatever the outcome: a failed run's recording is the one worth reading. A
    // recording that failed (a full disk) did not stop the flight: the run is scored first.
    let recording = recorder.map(RunRecorder::finish).transpose();
    let mut summary = outcome.map_err(run_error)?;
    let recording_failed = match recording {
        Ok(recording) => {
            summary.recording = recording;
            None
        }
        Err(e) => {
            summary.recording_error = Some(e.to_string());
            Some(e)
        }
    };
    // A station whose script is done leaves, which ends the run, and exits by itself; one
    // still in its script when the duration ran out is stopped as an operator would, with
    // SIGTERM, so that its logs are complete.
    let grace = if summary.gcs_left_at_s.is_some() {
        GCS_EXIT_TIMEOUT
    } else {
        Duration::from_millis(500)
    };
    let gcs_status = tokio::time::timeout(grace, gcs_child.wait()).await;
    let script_done = matches!(&gcs_status, Ok(Ok(status)) if status.success());
    if gcs_status.is_err() {
        stop(&mut gcs_child).await;
    }
    stop(&mut vehicle_child).await;
    write(
        &file("summary.json"),
        &serde_json::to_string_pretty(&summary).map_err(run_error)?,
    )?;

    let truth: Vec<VehicleTruth> = read_lines(&file("truth.jsonl"))?;
    let frames: Vec<FrameTruth> = read_lines(&file("frames.jsonl"))?;
    let guidance: Vec<Guidance> = read_lines(&file("guidance.jsonl"))?;
    let telemetry: Vec<Telemetry> = read_lines(&file("telemetry.jsonl"))?;
    let recorded = Recorded {
        truth: &truth,
        frames: &frames,
        guidance: &guidance,
        telemetry: &telemetry,
        world: &config.world,
        collision_radius_m: airframe.arm_length_m + 0.1,
        completed: summary
            .gcs_left_at_s
            .filter(|_| script_done && !summary.interrupted),
        crashed: summary.crashed,
    };
    let scored = score(variant, seed, &recorded, &scenario.expect);
    write(
        &file("score.json"),
        &serde_json::to_string_pretty(&scored).map_err(run_error)?,
    )?;
    if let Some(e) = recording_failed {
        return Err(RunnerError::Run(format!(
            "{}: the recording failed during the run, which went on and was scored (score.json): {e}",
            file(RECORDING).display()
        )));
    }
    if options.record {
        let report = write_report(&file(RECORDING), dir).map_err(run_error)?;
        tracing::info!(report = %report.markdown.display(), "run reported");
    }
    Ok((scored, summary.interrupted))
}

/// Runs every variant of `scenario` with every seed, one after the other, until `shutdown`
/// (which ends the run in progress, scored as it is, and the runs after it).
pub async fn run_scenario(
    scenario: &Scenario,
    options: &RunnerOptions,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<ScenarioSummary, RunnerError> {
    let seeds = options
        .seeds
        .clone()
        .unwrap_or_else(|| scenario.seeds.clone());
    let mut shutdown = Box::pin(shutdown);
    let mut runs = Vec::new();
    'runs: for (variant, vehicle, groundstation) in scenario.runs() {
        for &seed in &seeds {
            let dir = run_dir(&options.out, &scenario.name, &variant, seed);
            let (scored, interrupted) = run_one(
                scenario,
                &variant,
                &vehicle,
                &groundstation,
                seed,
                &dir,
                options,
                &mut shutdown,
            )
            .await?;
            tracing::info!(
                variant = %scored.variant,
                seed,
                passed = scored.failures.is_empty(),
                failures = ?scored.failures,
                "run scored"
            );
            runs.push(scored);
            if interrupted {
                break 'runs;
            }
        }
    }
    let mut failures = Vec::new();
    if scenario.expect.stop_distance_increases == Some(true) {
        for &seed in &seeds {
            let per_seed: Vec<RunScore> = runs.iter().filter(|r| r.seed == seed).cloned().collect();
            failures.extend(check_stop_distances(&per_seed));
        }
    }
    let passed = failures.is_empty() && runs.iter().all(|r| r.failures.is_empty());
    Ok(ScenarioSummary {
        scenario: scenario.name.clone(),
        runs,
        failures,
        passed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_last_line_cut_short_is_left_out_and_any_other_bad_line_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lines.jsonl");
        std::fs::write(&path, "{\"a\": 1}\n{\"a\": 2}\n{\"a\": 3, \"b\"").unwrap();
        let values: Vec<serde_json::Value> = read_lines(&path).unwrap();
        assert_eq!(values.len(), 2);
        std::fs::write(&path, "{\"a\": 1}\n{\"a\": 2}\n").unwrap();
        assert_eq!(read_lines::<serde_json::Value>(&path).unwrap().len(), 2);
        std::fs::write(&path, "{\"a\": 1\n{\"a\": 2}\n").unwrap();
        assert!(read_lines::<serde_json::Value>(&path).is_err());
        // A last line that is wrong, not short, is an error too.
        std::fs::write(&path, "{\"a\": 1}\n{\"a\": 2}}").unwrap();
        assert!(read_lines::<serde_json::Value>(&path).is_err());
        assert!(
            read_lines::<serde_json::Value>(&dir.path().join("none"))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn run_directories_are_named_by_variant_and_seed() {
        assert_eq!(slug("k_prev 0.2", 3), "k-prev-0-2-seed3");
        assert_eq!(slug("default", 1), "default-seed1");
    }
}
