//! The ground station's only I/O: the station on the radio link (zenoh) and the operator's
//! console (standard input).
//!
//! Downlink samples are queued as they arrive and handled in a fixed order (by their own
//! stamp, then topic, then bytes) when the bench's `bench/gcs/delivered` batch says they are
//! all here; the batch's time is the station's clock. Then come resends, the script and the
//! heartbeat, and a `processed` answer that counts what the station has sent, so that a
//! lockstep bench sees every effect of a delivery before time moves on (when a batch is
//! complete, for a station started mid-run or under a real-time bench: [`BatchGate`]).
//! Without an emulator
//! (direct mode) samples are handled as they arrive and telemetry is the clock.
//!
//! Camera frames go through the [`Perception`] as they are handled; each gives one guidance
//! message on `gcs/tx/guidance`, stamped in simulation time, and its diagnostics (the flow
//! field, η) on `gcs/diag/frame/<camera>`; navigation transitions go on
//! `gcs/diag/transition` (ground side only, for the recording and the live view). The wall time the vision takes
//! per frame is measured here (never used in logic) and logged at the end.

use std::io::Write;
use std::time::Duration;

use protocol::SimTime;
use protocol::link::batch_gate::BatchGate;
use protocol::link::bench::{Delivered, Processed};
use protocol::link::codec::{decode_json, encode_json, message_time};
use protocol::link::diagnostics::{DiagTopic, FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::qos::declare_publisher;
use protocol::link::vehicle_to_gcs::{Event, Telemetry};
use protocol::link::{BenchTopic, CameraFrame, CameraId, Keys, LinkMode, LinkTopic, Side};
use thiserror::Error;
use tokio::io::AsyncBufReadExt;

use crate::console::{CONFIRM_KILL, ConsoleInput, HELP, parse_line};
use crate::live::{LiveAddress, LiveView};
use crate::perception::{Perception, PerceptionStats};
use crate::station::{Output, Station};
use crate::status::{link_line, status_line};
use crate::tui::{Console, ConsoleAction, ConsoleModel, ConsoleSettings};
use crate::views::{Step, Views};

/// How the node is set up.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// The vehicle's keys.
    pub keys: Keys,
    /// Through the bench's emulator, or direct.
    pub mode: LinkMode,
    /// Read commands from standard input.
    pub console: bool,
    /// Telemetry older than this (station clock) shows LINK LOST.
    pub link_lost_after: Duration,
    /// How often the status line is printed, station clock.
    pub status_period: Duration,
    /// Exit once the script is done (or failed).
    pub exit_after_script: bool,
    /// Write every telemetry message handled, in order, as JSON lines.
    pub telemetry_log: Option<std::path::PathBuf>,
    /// Write every guidance message sent, in order, as JSON lines.
    pub guidance_log: Option<std::path::PathBuf>,
    /// The terminal console's settings, when it replaces the line prompt.
    pub tui: Option<ConsoleSettings>,
    /// Serve the Foxglove live view here.
    pub live_view: Option<LiveAddress>,
}

/// Why the node stopped with an error.
#[derive(Debug, Error)]
pub enum GcsNodeError {
    /// zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A file could not be written.
    #[error("{0}")]
    Io(String),
    /// The script failed.
    #[error("script failed at step {step} `{text}`: {reason}")]
    Script {
        /// Step number, from 1.
        step: usize,
        /// The step.
        text: String,
        /// Why.
        reason: String,
    },
}

fn zenoh_error(e: impl std::fmt::Display) -> GcsNodeError {
    GcsNodeError::Zenoh(e.to_string())
}

/// What the run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeSummary {
    /// Downlink samples received.
    pub received: u64,
    /// Samples that did not decode.
    pub malformed: u64,
    /// Samples sent on the uplink.
    pub sent: u64,
    /// Guidance messages among them.
    pub guidance: u64,
    /// Whether the script finished.
    pub script_done: bool,
    /// The perception's counters.
    pub perception: PerceptionStats,
}

struct Endpoints {
    command: zenoh::pubsub::Publisher<'static>,
    guidance: zenoh::pubsub::Publisher<'static>,
    heartbeat: zenoh::pubsub::Publisher<'static>,
    processed: zenoh::pubsub::Publisher<'static>,
    diag_front: zenoh::pubsub::Publisher<'static>,
    diag_down: zenoh::pubsub::Publisher<'static>,
    transition: zenoh::pubsub::Publisher<'static>,
}

/// What the ground station publishes for itself (never counted as sent on the link).
#[derive(Debug, Default)]
struct Diagnostics {
    frames: Vec<FrameDiagnostics>,
    transitions: Vec<NavTransition>,
}

/// Runs until `shutdown`, the end of the script (with `exit_after_script`) or `quit`.
pub async fn run(
    session: zenoh::Session,
    mut station: Station,
    mut perception: Perception,
    options: &NodeOptions,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<NodeSummary, GcsNodeError> {
    let keys = &options.keys;
    let downlink = session
        .declare_subscriber(keys.receive_all(Side::Gcs, options.mode))
        .await
        .map_err(zenoh_error)?;
    let delivered = session
        .declare_subscriber(keys.bench(BenchTopic::Delivered(Side::Gcs)))
        .await
        .map_err(zenoh_error)?;
    let link_stats = session
        .declare_subscriber(keys.bench(BenchTopic::LinkStats))
        .await
        .map_err(zenoh_error)?;
    let processed_topic = BenchTopic::Processed(Side::Gcs);
    let endpoints = Endpoints {
        command: declare_publisher(
            &session,
            keys.tx(LinkTopic::Command),
            LinkTopic::Command.qos(),
        )
        .await
        .map_err(zenoh_error)?,
        guidance: declare_publisher(
            &session,
            keys.tx(LinkTopic::Guidance),
            LinkTopic::Guidance.qos(),
        )
        .await
        .map_err(zenoh_error)?,
        heartbeat: declare_publisher(
            &session,
            keys.tx(LinkTopic::Heartbeat),
            LinkTopic::Heartbeat.qos(),
        )
        .await
        .map_err(zenoh_error)?,
        processed: declare_publisher(&session, keys.bench(processed_topic), processed_topic.qos())
            .await
            .map_err(zenoh_error)?,
        diag_front: declare_publisher(
            &session,
            keys.diag(DiagTopic::Frame(CameraId::Front)),
            LinkTopic::Guidance.qos(),
        )
        .await
        .map_err(zenoh_error)?,
        diag_down: declare_publisher(
            &session,
            keys.diag(DiagTopic::Frame(CameraId::Down)),
            LinkTopic::Guidance.qos(),
        )
        .await
        .map_err(zenoh_error)?,
        transition: declare_publisher(
            &session,
            keys.diag(DiagTopic::Transition),
            LinkTopic::Command.qos(),
        )
        .await
        .map_err(zenoh_error)?,
    };
    // Declared last: once the bench sees it, every subscriber above is in place.
    let _alive = session
        .liveliness()
        .declare_token(keys.alive(Side::Gcs))
        .await
        .map_err(zenoh_error)?;
    let mut views = Views::default();
    if let Some(address) = &options.live_view {
        views.live = Some(
            LiveView::start(&address.host, address.port)
                .await
                .map_err(|e| GcsNodeError::Io(e.to_string()))?,
        );
    }
    if let Some(settings) = options.tui {
        views.console = Some(
            Console::start(ConsoleModel::new(settings))
                .map_err(|e| GcsNodeError::Io(format!("the console: {e}")))?,
        );
    }
    let mut stdin = tokio::io::BufReader::new(tokio::io::stdin()).lines();
    let mut console_open = options.console && !views.has_console();
    let mut summary = NodeSummary::default();
    let mut pending: Vec<(LinkTopic, Vec<u8>)> = Vec::new();
    let mut batch = BatchGate::default();
    let mut next_status = SimTime::ZERO;
    let mut last_link: Option<serde_json::Value> = None;
    let mut failure: Option<GcsNodeError> = None;
    let mut vision_ms: Vec<f64> = Vec::new();
    let mut guidance_log = create_log(options.guidance_log.as_deref())?;
    let mut telemetry_log = create_log(options.telemetry_log.as_deref())?;
    tokio::pin!(shutdown);
    if console_open {
        println!("{HELP}");
    }

    loop {
        let mut outputs = Vec::new();
        let mut guidance = Vec::new();
        let mut diagnostics = Diagnostics::default();
        let mut direct_sample = false;
        tokio::select! {
            _ = &mut shutdown => break,
            sample = downlink.recv_async() => {
                let Ok(sample) = sample else { break };
                summary.received += 1;
                match keys.parse_received(sample.key_expr().as_str(), Side::Gcs, options.mode) {
                    Some(topic) => pending.push((topic, sample.payload().to_bytes().into_owned())),
                    None => summary.malformed += 1,
                }
                direct_sample = options.mode == LinkMode::Direct;
            }
            action = views.action() => match action {
                Some(ConsoleAction::Command(c)) => outputs.extend(station.command(c)),
                Some(ConsoleAction::Quit) | None => break,
            },
            sample = link_stats.recv_async() => {
                if let Ok(sample) = sample {
                    match serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) {
                        Ok(stats) => {
                            views.link_stats(&stats);
                            last_link = Some(stats);
                        }
                        Err(e) => tracing::warn!(error = %e, "malformed link counters"),
                    }
                }
            }
            sample = delivered.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode_json::<Delivered>(&sample.payload().to_bytes()) {
                    Ok(b) => batch.on_batch(b, summary.received),
                    Err(e) => tracing::warn!(error = %e, "malformed delivery batch"),
                }
            }
            line = stdin.next_line(), if console_open => {
                match line {
                    Ok(Some(line)) => match parse_line(&line) {
                        Ok(ConsoleInput::Command(c)) => outputs.extend(station.command(c)),
                        Ok(ConsoleInput::ConfirmKill) => println!("{CONFIRM_KILL}"),
                        Ok(ConsoleInput::Help) => println!("{HELP}"),
                        Ok(ConsoleInput::Status) => println!("{}", status_line(station.now(), station.telemetry(), options.link_lost_after, station.outstanding())),
                        Ok(ConsoleInput::Quit) => break,
                        Ok(ConsoleInput::Empty) => {}
                        Err(e) => println!("{e}"),
                    },
                    _ => console_open = false,
                }
            }
        }
        // A complete batch: handle it in order, advance the clock to its time, answer it
        // last. Direct: handle each sample as it comes; telemetry is the clock.
        let answered = batch.complete(summary.received);
        if answered.is_some() || direct_sample {
            let arrival = answered.map(|b| b.t_us);
            let mut handler = Handler {
                station: &mut station,
                perception: &mut perception,
                summary: &mut summary,
                outputs: &mut outputs,
                guidance: &mut guidance,
                diagnostics: &mut diagnostics.frames,
                telemetry_log: &mut telemetry_log,
                vision_ms: &mut vision_ms,
                views: &mut views,
            };
            let latest_telemetry = handler.handle(&mut pending, arrival);
            station.on_nav_state(perception.navigator().state());
            if let Some(t) = arrival.or(latest_telemetry) {
                outputs.extend(station.tick(t));
                guidance.extend(perception.tick(t));
            }
            for tr in perception.take_transitions() {
                tracing::info!(t = %tr.t_us, cause = ?tr.cause, "navigation: {:?} -> {:?}", tr.from, tr.to);
                diagnostics.transitions.push(NavTransition {
                    t_us: tr.t_us,
                    from: tr.from,
                    to: tr.to,
                    cause: format!("{:?}", tr.cause),
                });
            }
        }
        for output in &outputs {
            match output {
                Output::Say(text) => tracing::info!("{text}"),
                Output::ScriptDone => {
                    tracing::info!("script: done");
                    summary.script_done = true;
                }
                Output::ScriptFailed(f) => {
                    tracing::error!(step = f.step, text = %f.text, reason = %f.reason, "script failed");
                    failure = Some(GcsNodeError::Script {
                        step: f.step,
                        text: f.text.clone(),
                        reason: f.reason.to_string(),
                    });
                }
                Output::Send(_) | Output::Heartbeat(_) => {}
            }
        }
        if let Some(log) = guidance_log.as_mut() {
            for g in &guidance {
                let written = serde_json::to_writer(&mut *log, g)
                    .map_err(std::io::Error::from)
                    .and_then(|()| log.write_all(b"\n"));
                if let Err(e) = written {
                    tracing::warn!(error = %e, "cannot write the guidance log");
                }
            }
        }
        views.step(&Step {
            now: station.now(),
            guidance: &guidance,
            frames: &diagnostics.frames,
            transitions: &diagnostics.transitions,
            outputs: &outputs,
            outstanding: station.outstanding(),
        });
        send(&endpoints, &outputs, &guidance, &mut summary).await?;
        publish_diagnostics(&endpoints, &diagnostics).await?;
        let leaving = options.exit_after_script && (summary.script_done || failure.is_some());
        if let Some(b) = answered {
            let answer = Processed {
                t_us: b.t_us,
                delivered: b.delivered,
                sent: summary.sent,
                leaving,
            };
            endpoints
                .processed
                .put(encode_json(&answer).map_err(zenoh_error)?)
                .await
                .map_err(zenoh_error)?;
        }
        if station.now() >= next_status && station.telemetry().is_some() && !views.has_console() {
            println!(
                "{}",
                status_line(
                    station.now(),
                    station.telemetry(),
                    options.link_lost_after,
                    station.outstanding()
                )
            );
            if let Some(stats) = &last_link {
                println!("{}", link_line(stats));
            }
            next_status = station.now() + options.status_period;
        }
        if leaving {
            break;
        }
    }
    if let Some(log) = guidance_log.as_mut()
        && let Err(e) = log.flush()
    {
        tracing::warn!(error = %e, "cannot write the guidance log");
    }
    views.close().await;
    protocol::link::session::close_bounded(session).await;
    summary.perception = perception.stats();
    let stats = summary.perception;
    let (p50, p99) = percentiles(&mut vision_ms);
    tracing::info!(
        received = summary.received,
        malformed = summary.malformed,
        sent = summary.sent,
        guidance = summary.guidance,
        frames = stats.frames,
        measured = stats.measured,
        vision_errors = stats.errors,
        frames_missing = stats.missing,
        out_of_order = stats.out_of_order,
        stale_reports = stats.stale_reports,
        vision_p50_ms = format!("{p50:.2}"),
        vision_p99_ms = format!("{p99:.2}"),
        "ground station stopped"
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}

/// A JSON-lines log at `path`, if one is asked for.
fn create_log(
    path: Option<&std::path::Path>,
) -> Result<Option<std::io::BufWriter<std::fs::File>>, GcsNodeError> {
    path.map(|path| {
        std::fs::File::create(path)
            .map(std::io::BufWriter::new)
            .map_err(|e| GcsNodeError::Io(format!("creating {}: {e}", path.display())))
    })
    .transpose()
}

/// The median and the 99th percentile of `values` (0 when empty).
fn percentiles(values: &mut [f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99))
}

/// What handling a batch touches.
struct Handler<'a, W> {
    station: &'a mut Station,
    perception: &'a mut Perception,
    summary: &'a mut NodeSummary,
    outputs: &'a mut Vec<Output>,
    guidance: &'a mut Vec<Guidance>,
    diagnostics: &'a mut Vec<FrameDiagnostics>,
    telemetry_log: &'a mut Option<W>,
    vision_ms: &'a mut Vec<f64>,
    views: &'a mut Views,
}

impl<W: std::io::Write> Handler<'_, W> {
    /// Handles the queued samples in a fixed order, frames as arrived at `arrival` (their
    /// capture time when `None`: direct mode); returns the latest telemetry time.
    fn handle(
        &mut self,
        pending: &mut Vec<(LinkTopic, Vec<u8>)>,
        arrival: Option<SimTime>,
    ) -> Option<SimTime> {
        let order = |topic: &LinkTopic| LinkTopic::ALL.iter().position(|t| t == topic);
        pending.sort_by_cached_key(|(topic, bytes)| {
            (
                message_time(*topic, bytes).ok(),
                order(topic),
                bytes.clone(),
            )
        });
        let mut latest = None;
        for (topic, bytes) in pending.drain(..) {
            match topic {
                LinkTopic::Telemetry => match decode_json::<Telemetry>(&bytes) {
                    Ok(t) => {
                        latest = Some(t.t_us);
                        self.log_telemetry(&bytes);
                        self.views.telemetry(&t, arrival);
                        self.perception.on_telemetry(&t);
                        self.outputs.extend(self.station.on_telemetry(t));
                    }
                    Err(e) => {
                        self.summary.malformed += 1;
                        tracing::warn!(error = %e, "malformed telemetry");
                    }
                },
                LinkTopic::Event => match decode_json::<Event>(&bytes) {
                    Ok(e) => {
                        self.views.event(&e);
                        self.outputs.extend(self.station.on_event(&e));
                    }
                    Err(e) => {
                        self.summary.malformed += 1;
                        tracing::warn!(error = %e, "malformed event");
                    }
                },
                LinkTopic::Camera(_) => match CameraFrame::decode(&bytes) {
                    Ok(frame) => self.frame(&frame, arrival.unwrap_or(frame.capture)),
                    Err(e) => {
                        self.summary.malformed += 1;
                        tracing::warn!(error = %e, "malformed camera frame");
                    }
                },
                // The uplink's topics never come down.
                LinkTopic::Command | LinkTopic::Guidance | LinkTopic::Heartbeat => {
                    self.summary.malformed += 1;
                }
            }
        }
        latest
    }

    fn frame(&mut self, frame: &CameraFrame, arrival: SimTime) {
        self.views.frame(frame);
        let started = std::time::Instant::now();
        let result = self.perception.on_frame(frame, arrival);
        self.vision_ms.push(started.elapsed().as_secs_f64() * 1e3);
        match result {
            Ok(g) => {
                self.diagnostics
                    .push(self.perception.diagnostics(frame, &g));
                self.guidance.push(g);
            }
            Err(e) => {
                tracing::warn!(error = %e, camera = ?frame.camera, seq = frame.seq, "frame not used")
            }
        }
    }

    fn log_telemetry(&mut self, bytes: &[u8]) {
        if let Some(log) = self.telemetry_log.as_mut() {
            let written = log.write_all(bytes).and_then(|()| log.write_all(b"\n"));
            if let Err(e) = written {
                tracing::warn!(error = %e, "cannot write the telemetry log");
            }
        }
    }
}

/// Publishes the diagnostics, before the batch's answer (so that a lockstep bench has them
/// with the batch).
async fn publish_diagnostics(
    endpoints: &Endpoints,
    diagnostics: &Diagnostics,
) -> Result<(), GcsNodeError> {
    for d in &diagnostics.frames {
        let publisher = match d.camera {
            CameraId::Front => &endpoints.diag_front,
            CameraId::Down => &endpoints.diag_down,
        };
        publisher
            .put(encode_json(d).map_err(zenoh_error)?)
            .await
            .map_err(zenoh_error)?;
    }
    for t in &diagnostics.transitions {
        endpoints
            .transition
            .put(encode_json(t).map_err(zenoh_error)?)
            .await
            .map_err(zenoh_error)?;
    }
    Ok(())
}

async fn send(
    endpoints: &Endpoints,
    outputs: &[Output],
    guidance: &[Guidance],
    summary: &mut NodeSummary,
) -> Result<(), GcsNodeError> {
    for g in guidance {
        endpoints
            .guidance
            .put(encode_json(g).map_err(zenoh_error)?)
            .await
            .map_err(zenoh_error)?;
        summary.sent += 1;
        summary.guidance += 1;
    }
    for output in outputs {
        let (publisher, bytes) = match output {
            Output::Send(c) => (&endpoints.command, encode_json(c).map_err(zenoh_error)?),
            Output::Heartbeat(h) => (&endpoints.heartbeat, encode_json(h).map_err(zenoh_error)?),
            _ => continue,
        };
        publisher.put(bytes).await.map_err(zenoh_error)?;
        summary.sent += 1;
    }
    Ok(())
}
