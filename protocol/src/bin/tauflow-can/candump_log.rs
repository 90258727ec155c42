//! `record` and `replay`: a bus to a `candump -L` log and back (the format of
//! `protocol::can::candump`, which can-utils' `candump -L` writes and `canplayer -I` reads).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use protocol::can::candump::{Line, LogLine, parse_log};
use protocol::can::{AnyBus, BusUri, CanBus};
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::{AnyMessage, CanId, NodeId};
use tokio::time::Instant;

/// Writes every frame heard on `uri` to `out` as candump does (wall time since the epoch,
/// interface `iface`), until `duration` or Ctrl-C.
pub async fn record(uri: BusUri, out: &Path, iface: &str, duration: Option<f64>) -> Result<()> {
    let bus = AnyBus::open(&uri).with_context(|| format!("opening {uri}"))?;
    let file = std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut log = std::io::BufWriter::new(file);
    let deadline = duration.map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    let mut frames = 0u64;
    eprintln!("recording {uri} to {}", out.display());
    loop {
        let until_deadline = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        let frame = tokio::select! {
            frame = bus.recv() => frame?,
            _ = until_deadline => break,
            _ = tokio::signal::ctrl_c() => break,
        };
        // The log's time stamps are the wall clock's, as candump's: this is the edge.
        let t_us = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as u64);
        let line = Line {
            t_us,
            iface,
            frame: &frame,
        };
        writeln!(log, "{line}").with_context(|| format!("writing {}", out.display()))?;
        frames += 1;
    }
    log.flush()
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!("{frames} frames to {}", out.display());
    Ok(())
}

/// What `replay` did, printed at its end.
#[derive(Debug, Default, serde::Serialize)]
struct ReplaySummary {
    /// Lines of the log.
    frames_in_log: usize,
    /// Frames put on the bus.
    frames_sent: u64,
    /// Transfers heard from other nodes meanwhile, by type name (`unknown` for types we do
    /// not decode), each under its sender: `{"10": {"uavcan.equipment.esc.RawCommand": 8562}}`.
    transfers_heard: BTreeMap<u8, BTreeMap<String, u64>>,
}

/// How to replay a log.
pub struct ReplayOptions {
    /// Only the frames from these DroneCAN nodes (all frames when empty; a standard frame has
    /// no sender and is sent only then).
    pub sources: Vec<NodeId>,
    /// Times faster than the log (1 is the log's own pace).
    pub speed: f64,
    /// Wait for a NodeStatus from this node first (e.g. the vehicle's, once it is up).
    pub wait_for: Option<NodeId>,
    /// The summary as one JSON object.
    pub json: bool,
}

/// Puts the frames of the log at `path` on `uri` at the log's pace (times `speed`), and
/// counts what the other nodes send meanwhile: a recorded flight's sensors replayed into a
/// vehicle, which answers each IMU sample with a RawCommand.
pub async fn replay(path: &Path, uri: BusUri, options: ReplayOptions) -> Result<()> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        bail!("--speed must be a positive number, not {}", options.speed);
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let lines =
        parse_log(&text).with_context(|| format!("{} is not a candump -L log", path.display()))?;
    let chosen: Vec<&LogLine> = lines
        .iter()
        .filter(|l| {
            options.sources.is_empty()
                || (l.frame.is_extended()
                    && CanId::from_raw(l.frame.id())
                        .ok()
                        .and_then(|id| id.source())
                        .is_some_and(|s| options.sources.contains(&s)))
        })
        .collect();
    let bus = AnyBus::open(&uri).with_context(|| format!("opening {uri}"))?;
    let mut rx = Reassembler::default();
    let mut summary = ReplaySummary {
        frames_in_log: lines.len(),
        ..Default::default()
    };
    let epoch = Instant::now();
    let mut hear = |frame, summary: &mut ReplaySummary| -> Option<NodeId> {
        let RxOutcome::Complete(transfer) = rx.accept(&frame, epoch.elapsed().as_micros() as u64)
        else {
            return None;
        };
        let source = transfer.can_id.source()?;
        let name = match transfer.can_id {
            CanId::Message { type_id, .. } => {
                match AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd) {
                    Ok(Some(m)) => m.full_name().to_owned(),
                    _ => "unknown".to_owned(),
                }
            }
            _ => "unknown".to_owned(),
        };
        let is_status = name == "uavcan.protocol.NodeStatus";
        *summary
            .transfers_heard
            .entry(source.value())
            .or_default()
            .entry(name)
            .or_default() += 1;
        is_status.then_some(source)
    };
    if let Some(node) = options.wait_for {
        eprintln!("waiting for node {node}'s NodeStatus on {uri}");
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let frame = tokio::time::timeout_at(deadline, bus.recv())
                .await
                .with_context(|| {
                    format!("no NodeStatus from node {node} on {uri} within 30 s")
                })??;
            if hear(frame, &mut summary) == Some(node) {
                break;
            }
        }
    }
    eprintln!(
        "replaying {} of the {} frames of {} on {uri} at {}x",
        chosen.len(),
        lines.len(),
        path.display(),
        options.speed
    );
    let start = Instant::now();
    let first_us = chosen.first().map_or(0, |l| l.t_us);
    for line in chosen {
        let due = start
            + Duration::from_secs_f64(
                line.t_us.saturating_sub(first_us) as f64 * 1e-6 / options.speed,
            );
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(due) => break,
                frame = bus.recv() => { hear(frame?, &mut summary); }
                _ = tokio::signal::ctrl_c() => return finish(&summary, options.json),
            }
        }
        bus.send(&line.frame).await?;
        summary.frames_sent += 1;
    }
    // The answers to the last frames.
    let linger = Instant::now() + Duration::from_millis(500);
    while let Ok(frame) = tokio::time::timeout_at(linger, bus.recv()).await {
        hear(frame?, &mut summary);
    }
    finish(&summary, options.json)
}

fn finish(summary: &ReplaySummary, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(summary)?);
    } else {
        println!(
            "sent {} of the log's {} frames",
            summary.frames_sent, summary.frames_in_log
        );
        for (node, types) in &summary.transfers_heard {
            for (name, n) in types {
                println!("  heard from node {node:3}: {n:8} {name}");
            }
        }
    }
    Ok(())
}
