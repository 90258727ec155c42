//! `groundstation`: the base station of tauflow (see `node.rs`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::io::IsTerminal;

use groundstation::config::GcsConfig;
use groundstation::live::LiveAddress;
use groundstation::node::{NodeOptions, run};
use groundstation::operator::OperatorConfig;
use groundstation::perception::Perception;
use groundstation::replay::replay_file;
use groundstation::script::{RunnerConfig, ScriptRunner, parse_script};
use groundstation::station::Station;
use groundstation::tui::ConsoleSettings;
use protocol::link::session::DefaultRole;
use protocol::link::{Keys, LinkMode, SessionArgs};

/// tauflow groundstation: the base station. Shows the vehicle's telemetry and sends the
/// operator's commands (arm, take off, start, stop, kill), typed at its prompt or from a
/// script, resending each until the vehicle acknowledges it; runs the optical-flow vision on
/// the vehicle's camera frames and sends the resulting guidance up the link. With
/// `replay`, runs the vision offline on a recorded sequence and prints its error figures.
#[derive(Parser, Debug)]
#[command(
    name = "groundstation",
    version,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run a script instead of (or before) the prompt, e.g.
    /// "arm; take_off 1.0; wait hover; start; wait 20s; stop; wait disarmed". Steps: arm,
    /// take_off [ALT], start, stop, kill, wait MODE (a flight mode), wait nav STATE (hover,
    /// frontal, lateral, altitude, dead_end), wait N s / N ms (simulation time)
    #[arg(long, value_name = "SCRIPT", conflicts_with = "script_file")]
    script: Option<String>,
    /// Read the script from a file (one step per line or separated by `;`, `#` comments)
    #[arg(long, value_name = "FILE")]
    script_file: Option<PathBuf>,
    /// Exit when the script is done (exit status 1 if it failed)
    #[arg(long)]
    exit_after_script: bool,
    /// Do not read commands from standard input. Without it, on a terminal the console is a
    /// full-screen UI (keys: a arm, t take off, s start, x stop, k kill (confirm with y),
    /// q quit, ? help); on a pipe, a prompt that reads one command per line
    #[arg(long)]
    no_console: bool,
    /// The line prompt even on a terminal, instead of the full-screen console
    #[arg(long, conflicts_with = "no_console")]
    line_console: bool,
    /// Where the log goes while the full-screen console has the terminal
    #[arg(long, value_name = "FILE", default_value = "groundstation.log")]
    log_file: PathBuf,
    /// Serve the live view for the Foxglove app on [ADDR:]PORT (off by default; the flag
    /// alone: 127.0.0.1:8765). In Foxglove: Open connection, Foxglove WebSocket,
    /// ws://127.0.0.1:8765; layout foxglove/layout.json
    #[arg(long, value_name = "[ADDR:]PORT", num_args = 0..=1, default_missing_value = "8765")]
    live_view: Option<LiveAddress>,
    /// The ground station's TOML ([perception], [vision]); defaults when absent
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Write every telemetry message received, in order, as JSON lines
    #[arg(long, value_name = "FILE")]
    telemetry_log: Option<PathBuf>,
    /// Write every guidance message sent (one per camera frame), in order, as JSON lines
    #[arg(long, value_name = "FILE")]
    guidance_log: Option<PathBuf>,
    /// The link: emulated (through the bench, the zenoh hub) or direct (connect to the
    /// vehicle, which listens)
    #[arg(long, value_enum, default_value_t = Link::Emulated)]
    link: Link,
    /// The vehicle's name in the zenoh keys (tauflow/<name>/...)
    #[arg(long, default_value = Keys::DEFAULT_VEHICLE)]
    vehicle_name: String,
    /// Time without telemetry after which the status shows LINK LOST, s
    #[arg(long, default_value_t = 1.0)]
    link_lost_after: f64,
    /// How long to wait for a command's acknowledgement before resending it, ms
    #[arg(long, default_value_t = 500)]
    ack_timeout_ms: u64,
    /// How many times an unacknowledged command is resent before it is reported failed
    #[arg(long, default_value_t = 3)]
    max_resends: u32,
    #[command(flatten)]
    zenoh: SessionArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the vision offline on a recording (`bench render`): feed its frames and telemetry
    /// to the pipeline as the live station does, score each frame's guidance against the
    /// recorded truth, and print the error figures (cam_d flow and divergence, cam_f eta by
    /// distance, the alarms). The live mode's flags do not apply
    Replay(ReplayArgs),
}

#[derive(clap::Args, Debug)]
struct ReplayArgs {
    /// The recording (MCAP; protocol/README.md, section 8)
    #[arg(value_name = "SEQ.mcap")]
    recording: PathBuf,
    /// The ground station's TOML ([perception], [vision]); defaults when absent
    #[arg(long, value_name = "GCS.toml")]
    config: Option<PathBuf>,
    /// Turn off the gyro compensation of the rotational flow (for comparison)
    #[arg(long)]
    no_compensation: bool,
    /// Also write the figures as JSON
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
}

fn replay_command(args: &ReplayArgs) -> Result<()> {
    let mut config = match &args.config {
        Some(path) => GcsConfig::load(path)?,
        None => GcsConfig::default(),
    };
    if args.no_compensation {
        config.perception.rotation_compensation = false;
    }
    let report = replay_file(&args.recording, &config)
        .with_context(|| format!("replaying {}", args.recording.display()))?;
    print!("{report}");
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_vec_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Link {
    Emulated,
    Direct,
}

/// Logging to `path` (no colours), while the console has the terminal.
fn log_to_file(path: &std::path::Path) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("creating the log file {}", path.display()))?;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::sync::Mutex::new(file))
        .with_ansi(false)
        .init();
    Ok(())
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    let full_screen = cli.command.is_none()
        && !cli.no_console
        && !cli.line_console
        && std::io::stdin().is_terminal()
        && std::io::stdout().is_terminal();
    if full_screen {
        log_to_file(&cli.log_file)?;
    } else {
        protocol::process::init_logging();
    }
    if let Some(Command::Replay(args)) = &cli.command {
        return replay_command(args);
    }
    let text = match (&cli.script, &cli.script_file) {
        (Some(text), _) => Some(text.clone()),
        (None, Some(path)) => Some(
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?,
        ),
        (None, None) => None,
    };
    let runner = text
        .map(|t| parse_script(&t).map(|steps| ScriptRunner::new(steps, RunnerConfig::default())))
        .transpose()?;
    if !(cli.link_lost_after.is_finite() && cli.link_lost_after > 0.0) {
        anyhow::bail!("--link-lost-after must be a positive number of seconds");
    }
    let config = OperatorConfig {
        ack_timeout_ms: std::num::NonZeroU64::new(cli.ack_timeout_ms)
            .context("--ack-timeout-ms must be at least 1")?,
        max_resends: cli.max_resends,
    };
    let (mode, role) = match cli.link {
        Link::Emulated => (LinkMode::Emulated, DefaultRole::Spoke),
        Link::Direct => (LinkMode::Direct, DefaultRole::Spoke),
    };
    let options = NodeOptions {
        keys: Keys::new(&cli.vehicle_name)?,
        mode,
        console: !cli.no_console,
        link_lost_after: Duration::from_secs_f64(cli.link_lost_after),
        status_period: Duration::from_secs(1),
        exit_after_script: cli.exit_after_script,
        telemetry_log: cli.telemetry_log.clone(),
        guidance_log: cli.guidance_log.clone(),
        tui: None,
        live_view: cli.live_view.clone(),
    };
    let gcs_config = match &cli.config {
        Some(path) => GcsConfig::load(path)?,
        None => GcsConfig::default(),
    };
    let options = NodeOptions {
        console: !cli.no_console && !full_screen,
        tui: full_screen.then_some(ConsoleSettings {
            link_lost_after: options.link_lost_after,
            eta_threshold_per_s: gcs_config.vision.obstacle.eta_threshold_per_s,
        }),
        ..options
    };
    let perception = Perception::new(
        gcs_config.perception,
        gcs_config.vision,
        gcs_config.navigation,
    )?;
    let session = cli.zenoh.open(role).await?;
    tracing::info!(vehicle = %cli.vehicle_name, link = ?cli.link, "ground station starting");
    let shutdown = protocol::process::shutdown_signal();
    run(
        session,
        Station::new(config, runner),
        perception,
        &options,
        shutdown,
    )
    .await?;
    Ok(())
}
