//! `vehicle`: the flight controller of tauflow on DroneCAN (see `node.rs`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use protocol::SimTime;
use protocol::can::{AnyBus, BusUri};
use protocol::dronecan::NodeId;
use protocol::link::session::DefaultRole;
use protocol::link::{Keys, LinkMode, SessionArgs};
use vehicle::config::VehicleConfig;
use vehicle::flight::FlightController;
use vehicle::node::{Autostart, LinkOptions, NodeOptions, run};

/// tauflow vehicle: attitude and altitude estimation, the paper's attitude, altitude and
/// optical-flow speed loops, the mixer and the failsafes. Reads RawIMU and range
/// Measurement from CAN and answers each IMU sample with esc.RawCommand.
#[derive(Parser, Debug)]
#[command(name = "vehicle", version)]
struct Cli {
    /// The CAN bus: mcast:N[?iface=ADDR] or socketcan:IFACE
    #[arg(long, default_value = "mcast:0")]
    can: BusUri,
    /// The vehicle's TOML ([airframe], [estimator], [altitude_estimator], [attitude],
    /// [altitude], [flow_speed], [modes], [failsafe]); defaults when absent
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// This node's DroneCAN ID
    #[arg(long, default_value = "10", value_parser = parse_node_id)]
    node_id: NodeId,
    /// Arm and take off by itself (no ground station), at --autostart-at of simulation time
    #[arg(long)]
    autostart: bool,
    /// Simulation time of the autostart, s
    #[arg(long, default_value_t = 1.0)]
    autostart_at: f64,
    /// Take-off altitude for --autostart, m
    #[arg(long, default_value_t = 1.0)]
    takeoff_altitude: f64,
    /// The radio link to the ground station: emulated (through the bench, which is the zenoh
    /// hub), direct (no bench in between; this vehicle listens), or off (CAN only)
    #[arg(long, value_enum, default_value_t = Link::Emulated)]
    link: Link,
    /// The vehicle's name in the zenoh keys (tauflow/<name>/...)
    #[arg(long, default_value = Keys::DEFAULT_VEHICLE)]
    vehicle_name: String,
    /// Telemetry rate, Hz of simulation time
    #[arg(long, default_value_t = 50.0)]
    telemetry_rate_hz: f64,
    #[command(flatten)]
    zenoh: SessionArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Link {
    Emulated,
    Direct,
    Off,
}

fn parse_node_id(text: &str) -> Result<NodeId, String> {
    let value: u8 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number from 1 to 127"))?;
    NodeId::new(value).map_err(|e| e.to_string())
}

#[tokio::main(worker_threads = 1)]
async fn main() -> Result<()> {
    protocol::process::init_logging();
    protocol::process::on_worker(fly(Cli::parse())).await
}

/// The vehicle's whole life: its configuration, its bus and link, its loops until stopped.
async fn fly(cli: Cli) -> Result<()> {
    let config = match &cli.config {
        Some(path) => VehicleConfig::load(path)?,
        None => VehicleConfig::default(),
    };
    if !(cli.autostart_at.is_finite() && cli.autostart_at >= 0.0) {
        anyhow::bail!(
            "--autostart-at must be zero or more seconds, not {}",
            cli.autostart_at
        );
    }
    let options = NodeOptions {
        node_id: cli.node_id,
        autostart: cli.autostart.then(|| Autostart {
            at: SimTime::from_secs_f64(cli.autostart_at),
            altitude_m: cli.takeoff_altitude,
        }),
        imu_timeout: Duration::from_secs_f64(config.failsafe.imu_timeout_s),
    };
    if !(cli.telemetry_rate_hz.is_finite()
        && cli.telemetry_rate_hz > 0.0
        && cli.telemetry_rate_hz <= 1000.0)
    {
        anyhow::bail!(
            "--telemetry-rate-hz must be in (0, 1000], not {}",
            cli.telemetry_rate_hz
        );
    }
    let flight = FlightController::new(config).map_err(anyhow::Error::msg)?;
    let link = match cli.link {
        Link::Off => None,
        Link::Emulated | Link::Direct => {
            let (mode, role) = match cli.link {
                Link::Direct => (LinkMode::Direct, DefaultRole::Hub),
                _ => (LinkMode::Emulated, DefaultRole::Spoke),
            };
            let session = cli.zenoh.open(role).await?;
            let options = LinkOptions {
                keys: Keys::new(&cli.vehicle_name)?,
                mode,
                telemetry_period: Duration::from_secs_f64(1.0 / cli.telemetry_rate_hz),
            };
            Some((session, options))
        }
    };
    // The bus last: a bench already running does not fill its queue while zenoh starts.
    let bus = AnyBus::open(&cli.can).with_context(|| format!("opening {}", cli.can))?;
    tracing::info!(bus = %cli.can, node = %cli.node_id, autostart = cli.autostart, link = ?cli.link, "vehicle starting");
    let shutdown = protocol::process::shutdown_signal();
    run(flight, bus, link, &options, shutdown).await?;
    Ok(())
}
