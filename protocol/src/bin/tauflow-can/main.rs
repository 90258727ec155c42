//! `tauflow-can`: watch and drive a DroneCAN bus (UDP multicast or SocketCAN).
//!
//! `monitor` prints every transfer it hears, decoded; `publish` is a DroneCAN node that
//! broadcasts one message at a rate (with the NodeStatus heartbeat every node owes the bus)
//! and prints what the other nodes send; `record` writes a bus's frames to a `candump -L` log
//! and `replay` puts a log's frames back on a bus (`candump_log.rs`).

mod candump_log;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use protocol::can::{AnyBus, BusUri, CanBus};
use protocol::dronecan::msg::{GetNodeInfo, GetNodeInfoResponse, NodeStatus, Service};
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::{AnyMessage, CanId, CanNode, NodeId, NodeIdentity, Priority, Received};
use tokio::time::{Instant, MissedTickBehavior};

#[derive(Parser, Debug)]
#[command(
    name = "tauflow-can",
    version,
    about = "Watch and drive a DroneCAN v0 bus."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print every transfer on the bus, decoded (a passive listener: it sends nothing)
    Monitor {
        /// The bus: mcast:N[?iface=ADDR] or socketcan:IFACE
        #[arg(default_value = "mcast:0")]
        bus: BusUri,
        /// Stop after this many transfers
        #[arg(long)]
        count: Option<u64>,
        /// Stop after this many seconds
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// One JSON object per line instead of text
        #[arg(long)]
        json: bool,
    },
    /// Be a node: broadcast a message at a rate, plus NodeStatus at 1 Hz, and print what others send
    Publish {
        /// The bus: mcast:N[?iface=ADDR] or socketcan:IFACE
        #[arg(default_value = "mcast:0")]
        bus: BusUri,
        /// This node's ID, 1 to 127
        #[arg(long, value_parser = parse_node_id)]
        node_id: NodeId,
        #[arg(
            long,
            help = r#"The message as JSON, e.g. '{"type":"uavcan.equipment.esc.RawCommand","fields":{"cmd":[0,0,0,0]}}'"#
        )]
        message: Option<String>,
        /// Transfer priority, 0 (highest) to 31
        #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u8).range(0..=31))]
        priority: u8,
        /// Messages per second
        #[arg(long, default_value_t = 10.0)]
        rate_hz: f64,
        /// Stop after this many messages
        #[arg(long)]
        count: Option<u64>,
        /// Print the transfers other nodes send (as `monitor` does)
        #[arg(long)]
        echo: bool,
        /// One JSON object per line for --echo
        #[arg(long)]
        json: bool,
    },
    /// Write every frame on the bus to a candump -L log (as can-utils' `candump -L`)
    Record {
        /// The bus: mcast:N[?iface=ADDR] or socketcan:IFACE
        #[arg(default_value = "mcast:0")]
        bus: BusUri,
        /// The log to write
        #[arg(long, value_name = "LOG")]
        out: PathBuf,
        /// The interface name in the log (canplayer maps it to a bus: `canplayer vcan0=can0`)
        #[arg(long, default_value = "can0")]
        iface: String,
        /// Stop after this many seconds (else at Ctrl-C)
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
    },
    /// Put the frames of a candump -L log on the bus at the log's pace, e.g. a recorded
    /// flight's sensors (a run's can.log, --source 100) into a vehicle, and count what the
    /// other nodes answer
    Replay {
        /// The log (a run's can.log, or candump -L's)
        log: PathBuf,
        /// The bus: mcast:N[?iface=ADDR] or socketcan:IFACE
        #[arg(default_value = "mcast:0")]
        bus: BusUri,
        /// Only the frames of this DroneCAN node (repeatable; default: every frame)
        #[arg(long = "source", value_parser = parse_node_id)]
        sources: Vec<NodeId>,
        /// Times faster than the log
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Wait for this node's NodeStatus before the first frame (e.g. 10, the vehicle)
        #[arg(long, value_parser = parse_node_id)]
        wait_for: Option<NodeId>,
        /// The summary as one JSON object
        #[arg(long)]
        json: bool,
    },
}

fn parse_node_id(text: &str) -> Result<NodeId, String> {
    let value: u8 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number from 1 to 127"))?;
    NodeId::new(value).map_err(|e| e.to_string())
}

/// One line describing a transfer.
fn describe(t_s: f64, received: &Received, json: bool) -> String {
    let can_id = received.transfer.can_id;
    let source = received.source().map(|n| n.value()).unwrap_or(0);
    let type_id = match can_id {
        CanId::Message { type_id, .. } => u32::from(type_id),
        CanId::Anonymous {
            type_id_low_bits, ..
        } => u32::from(type_id_low_bits),
        CanId::Service { type_id, .. } => u32::from(type_id),
    };
    let service = match can_id {
        CanId::Service {
            type_id: GetNodeInfo::DEFAULT_ID,
            request,
            ..
        } => Some(request),
        _ => None,
    };
    let (name, fields) = match (&received.message, service) {
        (_, Some(true)) => (
            format!("{} request", GetNodeInfo::FULL_NAME),
            serde_json::json!({}),
        ),
        (_, Some(false)) => match GetNodeInfoResponse::from_payload_in(
            &received.transfer.payload,
            received.transfer.fd,
        ) {
            Ok(response) => (
                format!("{} response", GetNodeInfo::FULL_NAME),
                serde_json::to_value(&response).unwrap_or_default(),
            ),
            Err(e) => (
                "undecodable".to_string(),
                serde_json::json!({ "error": e.to_string() }),
            ),
        },
        (message, None) => match message {
            Some(Ok(m)) => {
                // Through text, so that float32 values print as their shortest decimal.
                let value: serde_json::Value = serde_json::to_string(m)
                    .ok()
                    .and_then(|text| serde_json::from_str(&text).ok())
                    .unwrap_or_default();
                (m.full_name().to_string(), value["fields"].clone())
            }
            Some(Err(e)) => (
                "undecodable".to_string(),
                serde_json::json!({ "error": e.to_string() }),
            ),
            None => (
                "unknown".to_string(),
                serde_json::json!({ "payload_len": received.transfer.payload.len() }),
            ),
        },
    };
    if json {
        serde_json::json!({
            "t_s": t_s,
            "source": source,
            "priority": can_id.priority().value(),
            "transfer_id": received.transfer.transfer_id.value(),
            "type_id": type_id,
            "type": name,
            "fields": fields,
        })
        .to_string()
    } else {
        format!(
            "{t_s:9.3}  node {source:3}  prio {:2}  tid {:2}  {type_id:5} {name}  {fields}",
            can_id.priority().value(),
            received.transfer.transfer_id.value(),
        )
    }
}

async fn monitor(uri: BusUri, count: Option<u64>, duration: Option<f64>, json: bool) -> Result<()> {
    let bus = AnyBus::open(&uri).with_context(|| format!("opening {uri}"))?;
    let mut rx = Reassembler::default();
    let start = Instant::now();
    let deadline = duration.map(|s| start + Duration::from_secs_f64(s.max(0.0)));
    let mut seen = 0u64;
    eprintln!("listening on {uri}");
    while count.is_none_or(|c| seen < c) {
        let frame = match deadline {
            Some(d) => match tokio::time::timeout_at(d, bus.recv()).await {
                Ok(frame) => frame?,
                Err(_) => break,
            },
            None => tokio::select! {
                frame = bus.recv() => frame?,
                _ = tokio::signal::ctrl_c() => break,
            },
        };
        let now = start.elapsed();
        if let RxOutcome::Complete(transfer) = rx.accept(&frame, now.as_micros() as u64) {
            let message = match transfer.can_id {
                CanId::Message { type_id, .. } => {
                    AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd).transpose()
                }
                _ => None,
            };
            println!(
                "{}",
                describe(now.as_secs_f64(), &Received { transfer, message }, json)
            );
            seen += 1;
        }
    }
    let stats = rx.stats();
    let bus_stats = bus.stats();
    eprintln!(
        "{seen} transfers from {} frames; dropped: {} frames by reassembly {:?}, {} datagrams by the bus",
        stats.frames,
        stats.dropped_total(),
        stats.dropped,
        bus_stats.dropped(),
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
async fn publish(
    uri: BusUri,
    node_id: NodeId,
    message: Option<String>,
    priority: u8,
    rate_hz: f64,
    count: Option<u64>,
    echo: bool,
    json: bool,
) -> Result<()> {
    let message: Option<AnyMessage> = message
        .map(|text| {
            serde_json::from_str(&text).with_context(|| {
                format!("--message is not a message of a known type: {text}\n  expected e.g. {{\"type\":\"uavcan.equipment.esc.RawCommand\",\"fields\":{{\"cmd\":[0,0,0,0]}}}}")
            })
        })
        .transpose()?;
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0) {
        bail!("--rate-hz must be in (0, 10000], not {rate_hz}");
    }
    let priority = Priority::new(priority)?;
    let bus = AnyBus::open(&uri).with_context(|| format!("opening {uri}"))?;
    let identity = NodeIdentity::tauflow("can", env!("CARGO_PKG_VERSION"), node_id);
    let mut node = CanNode::new(bus, node_id, identity);
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate_hz));
    tick.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut heartbeat = tokio::time::interval(Duration::from_secs(1));
    let mut sent = 0u64;
    eprintln!("node {node_id} on {uri}");
    loop {
        tokio::select! {
            _ = tick.tick(), if message.is_some() && count.is_none_or(|c| sent < c) => {
                if let Some(m) = &message {
                    node.publish_any(priority, m).await?;
                    sent += 1;
                }
            }
            _ = heartbeat.tick() => {
                let status = NodeStatus {
                    uptime_sec: start.elapsed().as_secs() as u32,
                    health: NodeStatus::HEALTH_OK,
                    mode: NodeStatus::MODE_OPERATIONAL,
                    ..Default::default()
                };
                node.publish_status(&status).await?;
            }
            received = node.receive() => {
                let received = received?;
                if echo {
                    println!("{}", describe(start.elapsed().as_secs_f64(), &received, json));
                }
            }
            _ = tokio::signal::ctrl_c() => break,
        }
        if message.is_some() && count.is_some_and(|c| sent >= c) {
            break;
        }
    }
    let stats = node.stats();
    eprintln!(
        "node {node_id}: sent {sent} messages in {} frames; heard {} transfers in {} frames; dropped {} frames by reassembly, {} by the bus; {} of unknown types, {} undecodable",
        stats.bus.sent,
        stats.rx.transfers,
        stats.rx.frames,
        stats.rx.dropped_total(),
        stats.bus.dropped(),
        stats.unknown_types,
        stats.decode_errors,
    );
    Ok(())
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match Cli::parse().command {
        Command::Monitor {
            bus,
            count,
            duration,
            json,
        } => monitor(bus, count, duration, json).await,
        Command::Publish {
            bus,
            node_id,
            message,
            priority,
            rate_hz,
            count,
            echo,
            json,
        } => publish(bus, node_id, message, priority, rate_hz, count, echo, json).await,
        Command::Record {
            bus,
            out,
            iface,
            duration,
        } => candump_log::record(bus, &out, &iface, duration).await,
        Command::Replay {
            log,
            bus,
            sources,
            speed,
            wait_for,
            json,
        } => {
            let options = candump_log::ReplayOptions {
                sources,
                speed,
                wait_for,
                json,
            };
            candump_log::replay(&log, bus, options).await
        }
    }
}
