//! The vehicle's only I/O: the flight controller on a CAN bus and, optionally, on the radio
//! link (zenoh).
//!
//! CAN: every RawIMU transfer is answered with one esc.RawCommand computed on that sample's
//! timestamp; range readings feed the altitude estimator; NodeStatus goes out at 1 Hz; an IMU
//! silent for longer than the bound cuts the motors (a wall-clock watchdog: silence carries
//! no message time). A NodeStatus from the node that sends the IMU restarts the watchdog: a
//! lockstep bench sends one every 100 ms while it holds time waiting for the link. It hears
//! classic and CAN FD frames alike, and answers in the kind its IMU comes in.
//!
//! Link: uplink samples (commands, guidance, heartbeats) are queued as they arrive and applied
//! at the next control step in a fixed order, so their effect does not depend on arrival
//! order. Telemetry goes out at its rate in simulation time, events as they happen. A lockstep
//! bench is answered: each `bench/vehicle/delivered` batch gets a `processed` once all its
//! samples are here (for a vehicle started mid-run or under a real-time bench:
//! [`BatchGate`]), and a control step that published anything on the link tells the bench
//! how much with a LockstepSync frame sent before its esc.RawCommand.

use std::time::Duration;

use protocol::SimTime;
use protocol::can::AnyBus;
use protocol::dronecan::msg::{EscRawCommand, LockstepSync, NodeStatus};
use protocol::dronecan::{AnyMessage, CanNode, NodeError, NodeId, NodeIdentity, Priority};
use protocol::link::batch_gate::BatchGate;
use protocol::link::bench::{Delivered, Processed};
use protocol::link::codec::{decode_json, encode_json, message_time};
use protocol::link::gcs_to_vehicle::{Guidance, Heartbeat, OperatorCommand};
use protocol::link::qos::declare_publisher;
use protocol::link::vehicle_to_gcs::{Event, Failsafe, FlightMode, Severity};
use protocol::link::{BenchTopic, Keys, LinkMode, LinkTopic, Side};
use thiserror::Error;
use tokio::time::Instant;

use crate::flight::{FlightController, FlightEvent};
use crate::modes::ModeRequest;

/// Take off without a ground station: arm and climb once simulation time reaches `at`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Autostart {
    /// Simulation time of the take-off.
    pub at: SimTime,
    /// Target altitude, m.
    pub altitude_m: f64,
}

/// The radio link side.
#[derive(Debug, Clone)]
pub struct LinkOptions {
    /// The vehicle's keys.
    pub keys: Keys,
    /// Through the bench's emulator, or direct.
    pub mode: LinkMode,
    /// Telemetry period, simulation time.
    pub telemetry_period: Duration,
}

/// What the node needs besides the controller.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// This node's ID.
    pub node_id: NodeId,
    /// Take off by itself.
    pub autostart: Option<Autostart>,
    /// Wall time without IMU, while flying, before the motors are cut.
    pub imu_timeout: Duration,
}

/// Why the node stopped.
#[derive(Debug, Error)]
pub enum VehicleNodeError {
    /// The CAN side failed.
    #[error(transparent)]
    Can(#[from] NodeError),
    /// The link side failed.
    #[error("zenoh: {0}")]
    Link(String),
}

fn zenoh_error(e: impl std::fmt::Display) -> VehicleNodeError {
    VehicleNodeError::Link(e.to_string())
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeSummary {
    /// IMU samples answered.
    pub imu_samples: u64,
    /// Range readings taken.
    pub range_readings: u64,
    /// Uplink samples received.
    pub uplink_received: u64,
    /// Samples published on the link.
    pub link_sent: u64,
}

type Subscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The open link: publishers, subscribers, and what is queued for the next control step.
struct Link {
    options: LinkOptions,
    session: zenoh::Session,
    uplink: Subscriber,
    delivered: Subscriber,
    telemetry: zenoh::pubsub::Publisher<'static>,
    event: zenoh::pubsub::Publisher<'static>,
    processed: zenoh::pubsub::Publisher<'static>,
    _alive: zenoh::liveliness::LivelinessToken,
    pending: Vec<(LinkTopic, Vec<u8>)>,
    batch: BatchGate,
    received: u64,
    sent: u64,
    telemetry_seq: u64,
    next_telemetry: SimTime,
}

impl Link {
    async fn open(session: zenoh::Session, options: LinkOptions) -> Result<Self, VehicleNodeError> {
        let keys = &options.keys;
        let uplink = session
            .declare_subscriber(keys.receive_all(Side::Vehicle, options.mode))
            .await
            .map_err(zenoh_error)?;
        let delivered = session
            .declare_subscriber(keys.bench(BenchTopic::Delivered(Side::Vehicle)))
            .await
            .map_err(zenoh_error)?;
        let publisher = |topic: LinkTopic| declare_publisher(&session, keys.tx(topic), topic.qos());
        let telemetry = publisher(LinkTopic::Telemetry).await.map_err(zenoh_error)?;
        let event = publisher(LinkTopic::Event).await.map_err(zenoh_error)?;
        let processed_topic = BenchTopic::Processed(Side::Vehicle);
        let processed =
            declare_publisher(&session, keys.bench(processed_topic), processed_topic.qos())
                .await
                .map_err(zenoh_error)?;
        let _alive = session
            .liveliness()
            .declare_token(keys.alive(Side::Vehicle))
            .await
            .map_err(zenoh_error)?;
        Ok(Self {
            _alive,
            options,
            session,
            uplink,
            delivered,
            telemetry,
            event,
            processed,
            pending: Vec::new(),
            batch: BatchGate::default(),
            received: 0,
            sent: 0,
            telemetry_seq: 0,
            next_telemetry: SimTime::ZERO,
        })
    }

    fn queue(&mut self, sample: &zenoh::sample::Sample) -> bool {
        self.received += 1;
        let key = sample.key_expr().as_str();
        match self
            .options
            .keys
            .parse_received(key, Side::Vehicle, self.options.mode)
        {
            Some(topic) => {
                self.pending
                    .push((topic, sample.payload().to_bytes().into_owned()));
                true
            }
            None => false,
        }
    }

    /// Answers the bench's batch once all of it is here.
    async fn answer_batch(&mut self) -> Result<(), VehicleNodeError> {
        if let Some(batch) = self.batch.complete(self.received) {
            let answer = Processed {
                t_us: batch.t_us,
                delivered: batch.delivered,
                sent: self.sent,
                leaving: false,
            };
            self.processed
                .put(encode_json(&answer).map_err(zenoh_error)?)
                .await
                .map_err(zenoh_error)?;
        }
        Ok(())
    }

    /// Applies the queued uplink samples to the controller in a fixed order: by their own
    /// stamp, then topic, then bytes.
    fn apply(&mut self, flight: &mut FlightController) {
        let mut pending = std::mem::take(&mut self.pending);
        let order = |topic: &LinkTopic| LinkTopic::ALL.iter().position(|t| t == topic);
        pending.sort_by_cached_key(|(topic, bytes)| {
            (
                message_time(*topic, bytes).ok(),
                order(topic),
                bytes.clone(),
            )
        });
        for (topic, bytes) in pending {
            let valid = match topic {
                LinkTopic::Command => match decode_json::<OperatorCommand>(&bytes) {
                    Ok(command) => {
                        if let Some(ack) = flight.on_command(&command) {
                            tracing::info!(seq = ack.seq, accepted = ack.accepted, reason = %ack.reason, command = ?command.command, "command");
                        }
                        true
                    }
                    Err(e) => {
                        tracing::warn!(error = %e, "malformed command");
                        false
                    }
                },
                LinkTopic::Guidance => match decode_json::<Guidance>(&bytes) {
                    Ok(g) => flight.on_guidance(&g),
                    Err(e) => {
                        tracing::warn!(error = %e, "malformed guidance");
                        false
                    }
                },
                LinkTopic::Heartbeat => decode_json::<Heartbeat>(&bytes).is_ok(),
                _ => false,
            };
            if valid {
                flight.uplink_heard();
            } else {
                flight.uplink_rejected();
            }
        }
    }

    async fn publish(&mut self, topic: LinkTopic, bytes: Vec<u8>) -> Result<(), VehicleNodeError> {
        let publisher = match topic {
            LinkTopic::Telemetry => &self.telemetry,
            _ => &self.event,
        };
        publisher.put(bytes).await.map_err(zenoh_error)?;
        self.sent += 1;
        Ok(())
    }

    /// Telemetry when due and the step's events.
    async fn publish_step(
        &mut self,
        flight: &FlightController,
        events: &[FlightEvent],
    ) -> Result<(), VehicleNodeError> {
        for event in events {
            let bytes = encode_json(&link_event(event)).map_err(zenoh_error)?;
            self.publish(LinkTopic::Event, bytes).await?;
        }
        let t = flight.now().unwrap_or(SimTime::ZERO);
        if t >= self.next_telemetry {
            let bytes = encode_json(&flight.telemetry(self.telemetry_seq)).map_err(zenoh_error)?;
            self.publish(LinkTopic::Telemetry, bytes).await?;
            self.telemetry_seq += 1;
            self.next_telemetry = t + self.options.telemetry_period;
        }
        Ok(())
    }
}

fn link_event(event: &FlightEvent) -> Event {
    match event {
        FlightEvent::Mode { t, from, to } => Event {
            t_us: *t,
            severity: Severity::Info,
            kind: "mode_changed".into(),
            message: format!("{from:?} → {to:?}"),
        },
        FlightEvent::Rejected { t, reason } => Event {
            t_us: *t,
            severity: Severity::Warning,
            kind: "uplink_rejected".into(),
            message: reason.clone(),
        },
        FlightEvent::FrontalHold { t, held } => Event {
            t_us: *t,
            severity: if *held {
                Severity::Warning
            } else {
                Severity::Info
            },
            kind: "frontal_hold".into(),
            message: if *held {
                "no fresh η: the frontal displacement holds position".into()
            } else {
                "η is fresh again: the frontal displacement goes on".into()
            },
        },
        FlightEvent::Failsafe {
            t,
            failsafe,
            reason,
        } => Event {
            t_us: *t,
            severity: if *failsafe == Failsafe::None {
                Severity::Info
            } else {
                Severity::Error
            },
            kind: "failsafe".into(),
            message: reason.clone(),
        },
    }
}

fn log(event: &FlightEvent) {
    match event {
        FlightEvent::Mode { t, from, to } => tracing::info!(%t, ?from, ?to, "mode"),
        FlightEvent::Rejected { t, reason } => tracing::warn!(%t, %reason, "uplink rejected"),
        FlightEvent::FrontalHold { t, held: true } => {
            tracing::warn!(%t, "no fresh η: the frontal displacement holds position")
        }
        FlightEvent::FrontalHold { t, held: false } => {
            tracing::info!(%t, "η is fresh again: the frontal displacement goes on")
        }
        FlightEvent::Failsafe {
            t,
            failsafe,
            reason,
        } => {
            tracing::error!(%t, ?failsafe, %reason, "failsafe")
        }
    }
}

async fn recv_on(
    link: &Option<Link>,
    pick: fn(&Link) -> &Subscriber,
) -> Option<zenoh::sample::Sample> {
    match link {
        Some(link) => pick(link).recv_async().await.ok(),
        None => std::future::pending().await,
    }
}

/// Runs until `shutdown` completes or a bus fails. `link` is an open zenoh session and its
/// options, or `None` for CAN only.
pub async fn run(
    mut flight: FlightController,
    bus: AnyBus,
    link: Option<(zenoh::Session, LinkOptions)>,
    options: &NodeOptions,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<NodeSummary, VehicleNodeError> {
    let identity = NodeIdentity::tauflow("vehicle", env!("CARGO_PKG_VERSION"), options.node_id);
    let mut node = CanNode::new(bus, options.node_id, identity);
    let mut link = match link {
        Some((session, link_options)) => Some(Link::open(session, link_options).await?),
        None => None,
    };
    let mut summary = NodeSummary::default();
    let mut autostart = options.autostart;
    let started = Instant::now();
    let mut last_imu: Option<Instant> = None;
    let mut imu_source = None;
    let mut next_status_sim = SimTime::ZERO;
    // Until the first IMU sample there is no simulation time: announce ourselves on the
    // wall clock so that a lockstep bench sees us.
    let mut waiting_heartbeat = tokio::time::interval(Duration::from_millis(500));
    tokio::pin!(shutdown);

    loop {
        let watchdog = async {
            match last_imu {
                Some(at) => tokio::time::sleep_until(at + options.imu_timeout).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = &mut shutdown => break,
            _ = waiting_heartbeat.tick(), if last_imu.is_none() => {
                let status = NodeStatus {
                    uptime_sec: started.elapsed().as_secs() as u32,
                    health: NodeStatus::HEALTH_OK,
                    mode: NodeStatus::MODE_INITIALIZATION,
                    ..Default::default()
                };
                node.publish_status(&status).await?;
            }
            _ = watchdog => {
                let silent_s = last_imu.map(|at| at.elapsed().as_secs_f64()).unwrap_or(0.0);
                let commands = flight.imu_silent(silent_s);
                node.publish(Priority::HIGH, &EscRawCommand { cmd: commands.to_vec() }).await?;
                let events = flight.take_events();
                events.iter().for_each(log);
                if let Some(link) = link.as_mut() {
                    link.publish_step(&flight, &events).await?;
                }
                // Waiting for the IMU again; no further cut is needed.
                last_imu = None;
            }
            Some(sample) = recv_on(&link, |l| &l.uplink) => {
                if let Some(l) = link.as_mut() {
                    summary.uplink_received += 1;
                    if !l.queue(&sample) {
                        flight.uplink_rejected();
                    }
                    l.answer_batch().await?;
                }
            }
            Some(sample) = recv_on(&link, |l| &l.delivered) => {
                if let Some(l) = link.as_mut() {
                    match decode_json::<Delivered>(&sample.payload().to_bytes()) {
                        Ok(batch) => {
                            l.batch.on_batch(batch, l.received);
                            l.answer_batch().await?;
                        }
                        Err(e) => tracing::warn!(error = %e, "malformed delivery batch"),
                    }
                }
            }
            received = node.receive() => {
                let received = received?;
                let source = received.source();
                match received.message {
                    Some(Ok(AnyMessage::RangeMeasurement(m))) => {
                        summary.range_readings += 1;
                        flight.on_range(&m);
                    }
                    // A lockstep bench holding time while it waits for the link.
                    Some(Ok(AnyMessage::NodeStatus(_)))
                        if last_imu.is_some() && source.is_some() && source == imu_source =>
                    {
                        last_imu = Some(Instant::now());
                    }
                    Some(Ok(AnyMessage::RawImu(m))) => {
                        imu_source = source;
                        // Answer in the kind of frames the IMU comes in (CAN FD or classic).
                        if received.transfer.fd != node.is_fd() {
                            tracing::info!(fd = received.transfer.fd, "the IMU's frames: answering in kind");
                            node.set_fd(received.transfer.fd);
                        }
                        let t = SimTime::from_micros(m.timestamp.usec);
                        flight.begin_step(t);
                        if let Some(a) = autostart.filter(|a| t >= a.at) {
                            autostart = None;
                            for request in [ModeRequest::Arm, ModeRequest::TakeOff { altitude_m: a.altitude_m }] {
                                if let Err(reason) = flight.request(request) {
                                    tracing::warn!(?request, %reason, "autostart refused");
                                }
                            }
                        }
                        if let Some(l) = link.as_mut() {
                            l.apply(&mut flight);
                        }
                        let commands = flight.on_imu(&m);
                        let events = flight.take_events();
                        events.iter().for_each(log);
                        if let Some(l) = link.as_mut() {
                            let before = l.sent;
                            l.publish_step(&flight, &events).await?;
                            if l.sent != before {
                                let sync = LockstepSync { link_sent: l.sent as u32 };
                                node.publish(Priority::HIGH, &sync).await?;
                            }
                        }
                        node.publish(Priority::HIGH, &EscRawCommand { cmd: commands.to_vec() }).await?;
                        summary.imu_samples += 1;
                        last_imu = Some(Instant::now());
                        if t >= next_status_sim {
                            let status = flight.status();
                            let node_status = NodeStatus {
                                uptime_sec: (t.as_micros() / 1_000_000) as u32,
                                health: if status.failsafe == Failsafe::None {
                                    NodeStatus::HEALTH_OK
                                } else {
                                    NodeStatus::HEALTH_ERROR
                                },
                                mode: NodeStatus::MODE_OPERATIONAL,
                                ..Default::default()
                            };
                            node.publish_status(&node_status).await?;
                            next_status_sim = t + Duration::from_secs(1);
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    // Leaving: motors off.
    if flight.status().mode != FlightMode::Disarmed {
        node.publish(Priority::HIGH, &EscRawCommand { cmd: vec![0; 4] })
            .await?;
    }
    if let Some(l) = link {
        summary.link_sent = l.sent;
        protocol::link::session::close_bounded(l.session).await;
    }
    let stats = node.stats();
    let status = flight.status();
    tracing::info!(
        imu = summary.imu_samples,
        range = summary.range_readings,
        uplink = summary.uplink_received,
        link_sent = summary.link_sent,
        imu_rejected = status.stats.imu_rejected,
        link_rejected = status.stats.link_rejected,
        dropped_frames = stats.rx.dropped_total(),
        bad_datagrams = stats.bus.dropped(),
        undecodable = stats.decode_errors,
        "vehicle stopped"
    );
    Ok(summary)
}
