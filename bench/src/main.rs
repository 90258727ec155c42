//! `bench`: the test bench of tauflow, the master of simulation time. It simulates the
//! quadrotor and its sensors and drives the vehicle over DroneCAN (see `node.rs`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use bench::camera::CameraRig;
use bench::config::{BenchConfig, load_airframe};
use bench::link::{Jitter, LinkEmulator, LinkSchedule};
use bench::link_io::LinkIo;
use bench::node::{Pacing, Records, RunOptions, run};
use bench::recorder::RunRecorder;
use bench::scenario::Scenario;
use bench::scenario::runner::{RECORDING, RunnerOptions, run_dir, run_scenario};
use bench::sequence::{SceneConfig, Sequence, record};
use bench::simulation::Simulation;
use bench::sweep::grid::duration_text;
use bench::sweep::output::envelope_text;
use bench::sweep::runner::{SweepOptions, run_sweep};
use bench::sweep::{SweepConfig, SweepError};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use protocol::airframe::Airframe;
use protocol::can::{AnyBus, BusUri};
use protocol::dronecan::NodeId;
use protocol::link::recording::RecordingWriter;
use protocol::link::session::DefaultRole;
use protocol::link::{Keys, SessionArgs};

/// tauflow bench: simulates the quadrotor (rigid-body dynamics, rotors, floor), its IMU,
/// sonar and cameras, and drives the vehicle over DroneCAN. It owns simulation time. It also
/// renders sequences with known motion for offline tests of the vision.
#[derive(Parser, Debug)]
#[command(name = "bench", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate the vehicle on a CAN bus: publish RawIMU (500 Hz), range Measurement (50 Hz)
    /// and NodeStatus, apply the vehicle's esc.RawCommand
    Run(Box<RunArgs>),
    /// Render a sequence with known motion to an MCAP recording, without a vehicle: what the
    /// ground station would receive over a perfect link (both cameras' frames, telemetry) and
    /// the truth of each capture, for `groundstation replay`
    Render(RenderArgs),
    /// Write a run's report from its recording: report.md with SVG plots (the trajectory, the
    /// flow as in Fig. 5, eta as in Fig. 6, the navigation states, the link) and report.json;
    /// prints the paths written
    Report(ReportArgs),
    /// Run a sweep of scenarios (and generated worlds) over a grid of link latency, jitter,
    /// loss and burst loss, each seed a lockstep run, several at once, resumable; write
    /// runs.csv, results.md, envelope.json, the plots and, for worlds, generalization.md
    /// into its directory and print the safe envelope and the worlds' rates
    Sweep(SweepArgs),
    /// Draw seeded worlds from a family (worlds/*.toml): corridors, boxes, pillars, walls
    /// across the way with and without openings; write each as a scenario file carrying the
    /// expectations its geometry gives, and an index (worlds.json); prints the files written
    Worlds(WorldsArgs),
}

#[derive(clap::Args, Debug)]
struct WorldsArgs {
    /// The family: its ranges and its tuning and evaluation seeds
    #[arg(value_name = "FAMILY.toml")]
    family: PathBuf,
    /// The seeds, A-B or A
    #[arg(long, value_name = "A-B", value_parser = bench::worlds::parse_seeds, required_unless_present_any = ["tuning", "evaluation"])]
    seeds: Option<[u64; 2]>,
    /// The family's tuning seeds
    #[arg(long, conflicts_with_all = ["seeds", "evaluation"])]
    tuning: bool,
    /// The family's evaluation seeds (for figures only: never tune on them)
    #[arg(long, conflicts_with = "seeds")]
    evaluation: bool,
    /// Where the scenario files go: DIR/<family>-<seed>.toml
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
    /// The sweep (sweeps/*.toml): its scenarios, seeds and link grid
    #[arg(value_name = "SWEEP.toml")]
    sweep: PathBuf,
    /// The sweep's directory (its runs and results); default runs/sweeps/<name>
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Runs at once; default the sweep's [run] jobs, else the machine's cores
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// The mcast bus numbers the jobs take, FIRST-LAST; default the sweep's [run] buses
    #[arg(long, value_name = "FIRST-LAST", value_parser = bench::sweep::parse_buses)]
    buses: Option<[u8; 2]>,
}

#[derive(clap::Args, Debug)]
struct ReportArgs {
    /// The run's recording (MCAP; protocol/README.md, section 8)
    #[arg(value_name = "RUN.mcap")]
    recording: PathBuf,
    /// Where to write the report; default: the recording's directory
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The scene: the bench's [cameras] and [world] sections and a [motion] section (see
    /// scenes/*.toml)
    #[arg(value_name = "SCENE.toml")]
    scene: PathBuf,
    /// The recording to write (MCAP; protocol/README.md, section 8)
    #[arg(long, value_name = "SEQ.mcap")]
    out: PathBuf,
    /// Seed of the cameras' sensor noise
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// A scenario (scenarios/*.toml): the bench starts the vehicle and the ground station
    /// itself, runs each variant and seed in lockstep (unless --mode real-time), writes
    /// every run's files under --out and a JSON summary, and exits with status 1 when an
    /// expectation is missed (--latency-ms, --jitter-ms, --loss, --burst-loss override its
    /// [link])
    #[arg(value_name = "SCENARIO", conflicts_with_all = ["config", "vehicle_config", "truth", "frame_truth"])]
    scenario: Option<PathBuf>,
    /// With a scenario: where the runs' directories go
    #[arg(long, value_name = "DIR", default_value = "runs")]
    out: PathBuf,
    /// With a scenario: run these seeds instead of the scenario's (comma-separated)
    #[arg(long, value_name = "SEEDS", value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// The CAN bus: mcast:N[?iface=ADDR] or socketcan:IFACE
    #[arg(long, default_value = "mcast:0")]
    can: BusUri,
    /// real-time: one simulated second per second; lockstep: each IMU sample waits for the
    /// vehicle's ESC command (deterministic, as fast as the vehicle answers). Default
    /// real-time, lockstep with a scenario
    #[arg(long, value_enum)]
    mode: Option<Mode>,
    /// Simulation time to run, s
    #[arg(long, default_value_t = 20.0, value_parser = parse_seconds)]
    duration: f64,
    /// Seed of every noise source: the same seed gives the same run in lockstep
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The bench's TOML (physics rate, [imu], [range], [crash], [link], [cameras], [world]);
    /// defaults when absent
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The vehicle's TOML, for its [airframe]; the default airframe when absent
    #[arg(long, value_name = "FILE")]
    vehicle_config: Option<PathBuf>,
    /// Write the true state at every IMU sample as JSON lines (VehicleTruth)
    #[arg(long, value_name = "FILE")]
    truth: Option<PathBuf>,
    /// Write the truth of each camera capture as JSON lines (FrameTruth: depths, the flows
    /// and eta the vision should measure)
    #[arg(long, value_name = "FILE")]
    frame_truth: Option<PathBuf>,
    /// Write the run's summary as JSON
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Record the run as MCAP (for Foxglove; protocol/README.md, section 8) and write its
    /// report (report.md, report.json, SVG plots) next to it, and the CAN frames as a
    /// `candump -L` log (FILE.can.log). A scenario's runs record to run.mcap and can.log in
    /// each run's directory, unless --no-record
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "scenario")]
    record: Option<PathBuf>,
    /// With a scenario: no recording and no report (the scores only)
    #[arg(long, requires = "scenario")]
    no_record: bool,
    /// The bench's DroneCAN node ID
    #[arg(long, default_value = "100", value_parser = parse_node_id)]
    node_id: NodeId,
    /// The vehicle's DroneCAN node ID (only its ESC commands are applied)
    #[arg(long, default_value = "10", value_parser = parse_node_id)]
    vehicle_node_id: NodeId,
    /// Lockstep: how long to wait for the vehicle's answer to one IMU sample, s
    #[arg(long, default_value_t = 2.0, value_parser = parse_seconds)]
    reply_timeout: f64,
    /// Lockstep: how long to wait for the vehicle (and the ground station) to appear, s
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds)]
    wait_for_vehicle: f64,
    /// The radio link between vehicle and ground station: emulated here (the bench is the
    /// zenoh hub) or off (CAN only, no ground station)
    #[arg(long, value_enum, default_value_t = LinkArg::Emulated)]
    link: LinkArg,
    /// The vehicle's name in the zenoh keys (tauflow/<name>/...)
    #[arg(long, default_value = Keys::DEFAULT_VEHICLE)]
    vehicle_name: String,
    /// Link latency, both directions, ms (overrides the config's [link])
    #[arg(long, value_name = "MS")]
    latency_ms: Option<f64>,
    /// Link jitter, both directions: σ of a normal delay added to the latency, ms
    #[arg(long, value_name = "MS")]
    jitter_ms: Option<f64>,
    /// Independent loss probability, both directions, 0 to 1
    #[arg(long, value_name = "P")]
    loss: Option<f64>,
    /// Bursty loss, both directions: the long-run loss of a Gilbert-Elliott chain with mean
    /// burst length 5 messages, 0 to 1
    #[arg(long, value_name = "P")]
    burst_loss: Option<f64>,
    /// Do not render the cameras (they are on by default with the emulated link; the
    /// config's or the scenario's [cameras] and [world] describe them); with a scenario, its
    /// runs fly without frames, and its vision expectations fail
    #[arg(long)]
    no_cameras: bool,
    /// Lockstep: how long to wait for a side's answer to a link batch, s
    #[arg(long, default_value_t = 5.0, value_parser = parse_seconds)]
    answer_timeout: f64,
    /// Lockstep: wait for each of the ground station's answers at once, as a strictly serial
    /// bench would, instead of running ahead of them by the uplink's least delay (the same
    /// run bit for bit, slower; for comparison)
    #[arg(long)]
    no_lookahead: bool,
    #[command(flatten)]
    zenoh: SessionArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LinkArg {
    Emulated,
    Off,
}

/// Applies the command-line overrides to the link configuration.
fn link_overrides(args: &RunArgs, config: &mut bench::link::LinkConfig) {
    for direction in [&mut config.downlink, &mut config.uplink] {
        if let Some(latency_ms) = args.latency_ms {
            direction.latency_ms = latency_ms;
        }
        if let Some(sigma_ms) = args.jitter_ms {
            direction.jitter = Jitter::Normal { sigma_ms };
        }
        if let Some(loss) = args.loss {
            direction.loss = loss;
        }
        if let Some(p) = args.burst_loss {
            // Mean burst length 5: leave the bad state with probability 0.2; the stationary
            // loss p = p_gb / (p_gb + p_bg) with every message lost in the bad state.
            let p_bad_to_good = 0.2;
            direction.burst = Some(bench::link::BurstConfig {
                p_good_to_bad: if p < 1.0 {
                    p * p_bad_to_good / (1.0 - p)
                } else {
                    1.0
                },
                p_bad_to_good,
                loss_in_bad: 1.0,
                loss_in_good: 0.0,
            });
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    RealTime,
    Lockstep,
}

fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= 1e6 => Ok(s),
        _ => Err(format!("`{text}` is not a number of seconds in (0, 1e6]")),
    }
}

fn parse_node_id(text: &str) -> Result<NodeId, String> {
    let value: u8 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number from 1 to 127"))?;
    NodeId::new(value).map_err(|e| e.to_string())
}

fn pacing(mode: Mode, reply_timeout_s: f64) -> Pacing {
    match mode {
        Mode::RealTime => Pacing::RealTime,
        Mode::Lockstep => Pacing::Lockstep {
            reply_timeout: Duration::from_secs_f64(reply_timeout_s),
        },
    }
}

async fn scenario_command(args: &RunArgs, path: &std::path::Path) -> Result<()> {
    let mut scenario = Scenario::load(path)?;
    link_overrides(args, &mut scenario.bench.link);
    scenario
        .bench
        .link
        .validate()
        .map_err(|e| anyhow::anyhow!("the link options: {e}"))?;
    let endpoint = args
        .zenoh
        .listen
        .first()
        .cloned()
        .unwrap_or_else(|| protocol::link::session::DEFAULT_ENDPOINT.to_owned());
    let options = RunnerOptions {
        out: args.out.clone(),
        bus: args.can.clone(),
        endpoint,
        pacing: pacing(args.mode.unwrap_or(Mode::Lockstep), args.reply_timeout),
        seeds: args.seeds.clone(),
        progress: std::io::stderr().is_terminal(),
        answer_timeout: Duration::from_secs_f64(args.answer_timeout),
        lookahead: !args.no_lookahead,
        record: !args.no_record,
        cameras: !args.no_cameras,
    };
    tracing::info!(scenario = %scenario.name, description = %scenario.description, "scenario starting");
    let summary = run_scenario(&scenario, &options, protocol::process::shutdown_signal()).await?;
    let path = args
        .summary
        .clone()
        .unwrap_or_else(|| args.out.join(&scenario.name).join("summary.json"));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&path, serde_json::to_vec_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    for run in &summary.runs {
        let verdict = if run.failures.is_empty() {
            "passed"
        } else {
            "FAILED"
        };
        println!(
            "{} {} seed {}: {verdict}; states {:?}; min distance {:?} m; stop distance {:?} m; {:.1} s",
            scenario.name,
            run.variant,
            run.seed,
            run.modes,
            run.min_obstacle_distance_m,
            run.stop_distance_m,
            run.sim_time_s
        );
        for failure in &run.failures {
            println!("    {failure}");
        }
        let dir = run_dir(&args.out, &scenario.name, &run.variant, run.seed);
        if !args.no_record {
            println!("    recording: {}", dir.join(RECORDING).display());
            println!("    report: {}", dir.join("report.md").display());
        }
    }
    for failure in &summary.failures {
        println!("{}: {failure}", scenario.name);
    }
    println!("summary: {}", path.display());
    if !summary.passed {
        anyhow::bail!("scenario {} missed its expectations", scenario.name);
    }
    Ok(())
}

/// A JSON-lines record at `path`, or nowhere.
fn record_file(path: Option<&std::path::Path>) -> Result<Box<dyn std::io::Write + Send>> {
    Ok(match path {
        Some(path) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        )),
        None => Box::new(std::io::sink()),
    })
}

async fn run_command(args: RunArgs) -> Result<()> {
    if let Some(path) = args.scenario.clone() {
        return scenario_command(&args, &path).await;
    }
    let mut config = match &args.config {
        Some(path) => BenchConfig::load(path)?,
        None => BenchConfig::default(),
    };
    link_overrides(&args, &mut config.link);
    config
        .link
        .validate()
        .map_err(|e| anyhow::anyhow!("the link options: {e}"))?;
    let airframe = match &args.vehicle_config {
        Some(path) => load_airframe(path)?,
        None => Airframe::default(),
    };
    let sim = Simulation::new(&airframe, &config, args.seed).context("building the simulation")?;
    let bus = AnyBus::open(&args.can).with_context(|| format!("opening {}", args.can))?;
    let link = match args.link {
        LinkArg::Off => None,
        LinkArg::Emulated => {
            let session = args.zenoh.open(DefaultRole::Hub).await?;
            let emulator = LinkEmulator::new(config.link, args.seed ^ 0x11CE_0000_0000_0000)?;
            let schedule = LinkSchedule::new(&config.link_schedule)?;
            Some(
                LinkIo::open(session, Keys::new(&args.vehicle_name)?, emulator)
                    .await?
                    .with_schedule(schedule)
                    .with_lookahead(!args.no_lookahead),
            )
        }
    };
    let rig = match (&link, config.cameras.enabled && !args.no_cameras) {
        (Some(_), true) => Some(
            CameraRig::new(
                &config.cameras,
                config.world.clone(),
                args.seed ^ 0xCA3E_0000_0000_0000,
            )
            .context("the cameras")?,
        ),
        _ => None,
    };
    config.log_bus_budget();
    let options = RunOptions {
        node_id: args.node_id,
        vehicle_node_id: args.vehicle_node_id,
        pacing: pacing(args.mode.unwrap_or(Mode::RealTime), args.reply_timeout),
        duration: Duration::from_secs_f64(args.duration),
        wait_for_vehicle: Duration::from_secs_f64(args.wait_for_vehicle),
        progress: std::io::stderr().is_terminal(),
        answer_timeout: Duration::from_secs_f64(args.answer_timeout),
        end_when_gcs_leaves: false,
        actuation_delay_samples: config.esc.actuation_delay_samples,
        can_bus: config.can_bus,
    };
    let mut truth = record_file(args.truth.as_deref())?;
    tracing::info!(bus = %args.can, mode = ?args.mode, seed = args.seed, duration_s = args.duration, "bench starting");
    let shutdown = protocol::process::shutdown_signal();
    let mut frame_truth = record_file(args.frame_truth.as_deref())?;
    let mut recorder = args
        .record
        .as_deref()
        .map(|path| {
            let mut recorder =
                RunRecorder::create(path)?.with_candump(&path.with_extension("can.log"))?;
            recorder.record(|r| r.world(&config.world, protocol::SimTime::ZERO));
            Ok::<_, protocol::link::recording::RecordingError>(recorder)
        })
        .transpose()?;
    let outcome = run(
        sim,
        bus,
        link,
        rig,
        &options,
        Records {
            truth: truth.as_mut(),
            frame_truth: frame_truth.as_mut(),
            recorder: recorder.as_mut(),
        },
        shutdown,
    )
    .await;
    // Finished whatever the outcome (an error, Ctrl-C): nothing recorded is lost. A failed
    // recording (a full disk) did not stop the flight: it is reported once the run is over.
    let recording = recorder.map(RunRecorder::finish).transpose();
    let mut summary = outcome?;
    let recording_failed = match recording {
        Ok(Some(recording)) => {
            let dir = recording
                .path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."))
                .to_owned();
            let report = bench::report::write_report(&recording.path, &dir)
                .with_context(|| format!("reporting {}", recording.path.display()))?;
            println!("recording: {}", recording.path.display());
            println!("report: {}", report.markdown.display());
            summary.recording = Some(recording);
            None
        }
        Ok(None) => None,
        Err(e) => {
            summary.recording_error = Some(e.to_string());
            Some(e)
        }
    };
    tracing::info!(
        sim_time_s = summary.sim_time_s,
        wall_time_s = format!("{:.2}", summary.wall_time_s),
        real_time_factor = format!("{:.1}", summary.real_time_factor),
        samples = summary.imu_samples,
        commands = summary.commands,
        captures = summary.captures,
        crashed = summary.crashed,
        interrupted = summary.interrupted,
        position_m = ?summary.final_truth.position_m,
        "bench finished"
    );
    tracing::info!(
        profile = %serde_json::to_string(&summary.wall_profile)?,
        "where the wall time went, s"
    );
    if let Some(stats) = &summary.link {
        tracing::info!(link = %serde_json::to_string(stats)?, "link counters");
    }
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_vec_pretty(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if summary.crashed {
        anyhow::bail!("the vehicle crashed: {:?}", summary.events);
    }
    if let (Some(e), Some(path)) = (recording_failed, &args.record) {
        anyhow::bail!(
            "the recording {} failed during the run, which went on without it: {e}",
            path.display()
        );
    }
    Ok(())
}

fn render_command(args: RenderArgs) -> Result<()> {
    let scene = SceneConfig::load(&args.scene)?;
    let sequence = Sequence::new(&scene, args.seed)
        .with_context(|| format!("the scene {}", args.scene.display()))?;
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(sequence.steps());
        bar.set_style(
            ProgressStyle::with_template("{spinner} render [{bar:30}] {percent}% eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let writer = RecordingWriter::create(&args.out)?;
    let started = std::time::Instant::now();
    let summary = record(sequence, writer, |step| bar.set_position(step))
        .with_context(|| format!("rendering to {}", args.out.display()))?;
    bar.finish_and_clear();
    tracing::info!(
        out = %args.out.display(),
        sim_time_s = scene.motion.duration_s,
        captures = summary.captures,
        telemetry = summary.telemetry,
        wall_time_s = format!("{:.2}", started.elapsed().as_secs_f64()),
        "sequence rendered"
    );
    Ok(())
}

async fn sweep_command(args: SweepArgs) -> Result<()> {
    let config = SweepConfig::load(&args.sweep)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs/sweeps").join(&config.name));
    let progress = std::io::stderr().is_terminal();
    let options = SweepOptions::new(&config, out, args.jobs, args.buses, progress)?;
    let shutdown = protocol::process::shutdown_signal();
    let report = run_sweep(&config, &options, shutdown).await?;
    print!("{}", envelope_text(&report.envelope));
    for g in report.generalization.iter().filter(|g| g.group == "all") {
        println!(
            "{} worlds, link {}: success {}, crash-free {}, dead end correct {}, false S_o {}",
            g.family,
            g.link.dir_name(),
            g.success.text(),
            g.crash_free.text(),
            g.dead_end_correct.text(),
            g.false_obstacle_alarm.text()
        );
    }
    let paths = &report.paths;
    for path in [&paths.csv, &paths.markdown, &paths.envelope]
        .into_iter()
        .chain(&paths.plots)
        .chain(&paths.generalization)
    {
        println!("{}", path.display());
    }
    println!(
        "{} runs ({} skipped as done), {} rows, in {}",
        report.runs,
        report.skipped,
        report.rows,
        duration_text(report.wall_time)
    );
    if !report.broken.is_empty() {
        return Err(SweepError::Broken {
            broken: report.broken,
            total: report.runs,
        }
        .into());
    }
    Ok(())
}

fn worlds_command(args: WorldsArgs) -> Result<()> {
    let family = bench::worlds::Family::load(&args.family)?;
    let seeds = match (args.seeds, args.tuning, args.evaluation) {
        (Some(seeds), ..) => seeds,
        (None, true, _) => family.tuning_seeds,
        (None, _, _) => family.evaluation_seeds,
    };
    for path in bench::worlds::write_worlds(&family, seeds, &args.out)? {
        println!("{}", path.display());
    }
    Ok(())
}

fn report_command(args: ReportArgs) -> Result<()> {
    let out = args
        .out
        .unwrap_or_else(|| bench::report::default_out_dir(&args.recording));
    let paths = bench::report::write_report(&args.recording, &out)?;
    for path in [&paths.markdown, &paths.json]
        .into_iter()
        .chain(&paths.plots)
    {
        println!("{}", path.display());
    }
    Ok(())
}

#[tokio::main(worker_threads = 1)]
async fn main() -> Result<()> {
    protocol::process::init_logging();
    match Cli::parse().command {
        Command::Run(args) => protocol::process::on_worker(run_command(*args)).await,
        Command::Render(args) => render_command(args),
        Command::Report(args) => report_command(args),
        Command::Sweep(args) => sweep_command(args).await,
        Command::Worlds(args) => worlds_command(args),
    }
}
