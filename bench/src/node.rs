//! The bench's only I/O: the simulation on a CAN bus. It publishes the sensors at each IMU
//! sample (RawIMU, range Measurement at its rate, esc.Status at 10 Hz, NodeStatus at 1 Hz),
//! takes the vehicle's ESC commands, paces simulation time, and writes the truth.
//!
//! Both modes run the same loop. At sample k (time t_k) the bench renders the cameras when a
//! capture is due, delivers what the link has due, publishes the range reading (when due) and
//! the IMU sample, then collects what the vehicle sends: in **lockstep** its answer to a
//! sample (the ESC command, and the link samples its LockstepSync counts; no answer within
//! the reply timeout is an error, not a hang); in **real time** whatever comes until the wall
//! clock reaches t_{k+1}. The command answering sample k drives the rotors from sample
//! k + d on, d the ESC chain's delay ([`ActuationDelay`], default 1), and is held until the
//! next. With d ≥ 1 a lockstep bench awaits the answer to sample k at the next step, after it
//! has integrated to t_{k+1} and rendered there: the vehicle computes meanwhile. The ground
//! station's answers are awaited only as far as the link's lookahead requires
//! ([`LinkIo::settle_to_step`]). While a lockstep bench waits for the link's answers it sends
//! its NodeStatus every 100 ms of wall time, which the vehicle's IMU watchdog takes as a sign
//! of life.

use std::io::Write;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use protocol::SimTime;
use protocol::can::AnyBus;
use protocol::dronecan::msg::NodeStatus;
use protocol::dronecan::{
    AnyMessage, CanNode, NodeError, NodeId, NodeIdentity, Priority, Received,
};
use protocol::link::bench::VehicleTruth;
use protocol::link::lookahead::WindowStats;
use protocol::link::{LinkTopic, Side};
use serde::Serialize;
use thiserror::Error;
use tokio::time::Instant;

use crate::camera::{CameraError, CameraRig};
use crate::can_bus::CanBusConfig;
use crate::can_bus::tap::BusTap;
use crate::can_bus::timing::{BusSummary, BusTiming};
use crate::dynamics::{ActuationDelay, GroundEvent};
use crate::link::LinkStats;
use crate::link_io::{LinkIo, LinkIoError};
use crate::recorder::{RecordingSummary, RunRecorder};
use crate::simulation::{Simulation, SimulationError};
use crate::wall_profile::WallProfile;
use crate::wall_timer::WallTimer;

/// Lockstep: while the bench waits for the link, a NodeStatus this often (wall clock).
const LOCKSTEP_KEEPALIVE: Duration = Duration::from_millis(100);

/// At the end of a recorded run, how long to wait for the ground station's last
/// diagnostics (wall clock; they carry their own times).
const DIAG_GRACE: Duration = Duration::from_millis(200);

/// How often the ESCs report their status (esc.Status), simulation time.
pub(crate) const ESC_STATUS_PERIOD: Duration = Duration::from_millis(100);

/// How simulation time relates to the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// One simulated second per wall second.
    RealTime,
    /// As fast as the vehicle answers: each IMU sample waits for its ESC command.
    Lockstep {
        /// How long to wait for the answer to one sample.
        reply_timeout: Duration,
    },
}

/// What a run needs besides the simulation.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The bench's node ID on the bus.
    pub node_id: NodeId,
    /// The vehicle's node ID: its ESC commands are the only ones applied.
    pub vehicle_node_id: NodeId,
    /// Real time or lockstep.
    pub pacing: Pacing,
    /// Simulation time to run.
    pub duration: Duration,
    /// How long to wait for the vehicle's first NodeStatus before starting (lockstep).
    pub wait_for_vehicle: Duration,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Lockstep: how long to wait for a side's answer to a link batch.
    pub answer_timeout: Duration,
    /// End the run when the ground station leaves the link (its script is done).
    pub end_when_gcs_leaves: bool,
    /// The ESC chain's delay: the command answering IMU sample k drives the rotors from
    /// sample k + this on ([`ActuationDelay`]).
    pub actuation_delay_samples: u32,
    /// The CAN bus: its bitrates, CAN FD or classic, simulated or ideal (`[can_bus]`).
    pub can_bus: CanBusConfig,
}

/// A run that could not go on.
#[derive(Debug, Error)]
pub enum RunError {
    /// The bus failed.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// The simulation failed.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    /// Lockstep: the vehicle did not answer a sample.
    #[error(
        "lockstep: no ESC command from node {node} within {timeout:?} of the IMU sample at {t}; is the vehicle running on this bus?"
    )]
    NoReply {
        /// The vehicle's node ID.
        node: NodeId,
        /// The sample's time.
        t: SimTime,
        /// The bound.
        timeout: Duration,
    },
    /// Lockstep: the vehicle never showed up.
    #[error(
        "lockstep: no NodeStatus from the vehicle (node {node}) within {timeout:?}; start it on the same bus"
    )]
    NoVehicle {
        /// The vehicle's node ID.
        node: NodeId,
        /// The bound.
        timeout: Duration,
    },
    /// The truth file could not be written.
    #[error("writing the truth file: {0}")]
    Truth(#[from] std::io::Error),
    /// The link side failed.
    #[error(transparent)]
    Link(#[from] LinkIoError),
    /// A camera could not render.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    /// Real time: the pacing's timer failed.
    #[error("the real-time pacing's timer: {0}")]
    Timer(std::io::Error),
}

/// A floor event with its time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct TimedEvent {
    /// When.
    pub t_us: SimTime,
    /// What, in words: `lift_off`, `touchdown`, `crash`.
    pub kind: &'static str,
    /// Speed at touchdown or crash, m/s.
    pub speed_m_s: Option<f64>,
}

/// What a run did.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RunSummary {
    /// Simulation time reached.
    pub sim_time_s: f64,
    /// Wall time taken.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// IMU samples published.
    pub imu_samples: u64,
    /// ESC commands applied.
    pub commands: u64,
    /// Camera captures (a frame of each camera) sent into the link.
    pub captures: u64,
    /// Lift-offs, touchdowns and crashes.
    pub events: Vec<TimedEvent>,
    /// Whether the vehicle crashed.
    pub crashed: bool,
    /// Whether the run was stopped early (Ctrl-C).
    pub interrupted: bool,
    /// The truth at the end.
    pub final_truth: VehicleTruth,
    /// The link emulator's counters, when it ran.
    pub link: Option<LinkStats>,
    /// Lockstep with the link: how often and how far the bench ran ahead of the ground
    /// station's answers.
    pub lookahead: Option<WindowStats>,
    /// When the ground station left the link, s of simulation time.
    pub gcs_left_at_s: Option<f64>,
    /// The simulated CAN bus: its load, by node and by data type, and its delays; absent
    /// on the ideal bus.
    pub can_bus: Option<BusSummary>,
    /// Where the wall time went.
    pub wall_profile: WallProfile,
    /// The recording, when one was made (filled in by its owner once finished).
    pub recording: Option<RecordingSummary>,
    /// Why the recording failed, when it did (the run went on without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording_error: Option<String>,
}

fn timed(t: SimTime, event: GroundEvent) -> TimedEvent {
    match event {
        GroundEvent::LiftOff => TimedEvent {
            t_us: t,
            kind: "lift_off",
            speed_m_s: None,
        },
        GroundEvent::Touchdown { speed_m_s, .. } => TimedEvent {
            t_us: t,
            kind: "touchdown",
            speed_m_s: Some(speed_m_s),
        },
        GroundEvent::Crash(crash) => TimedEvent {
            t_us: t,
            kind: "crash",
            speed_m_s: Some(crash.speed_m_s),
        },
    }
}

/// The bench's NodeStatus at simulation time `t`.
fn status_at(t: SimTime) -> NodeStatus {
    NodeStatus {
        uptime_sec: (t.as_micros() / 1_000_000) as u32,
        health: NodeStatus::HEALTH_OK,
        mode: NodeStatus::MODE_OPERATIONAL,
        ..Default::default()
    }
}

/// The vehicle's ESC command in `received`, if it is one.
fn command_from(received: &Received, vehicle: NodeId) -> Option<[i16; 4]> {
    match &received.message {
        Some(Ok(AnyMessage::EscRawCommand(c))) if received.source() == Some(vehicle) => {
            let mut out = [0i16; 4];
            for (o, c) in out.iter_mut().zip(&c.cmd) {
                *o = *c;
            }
            Some(out)
        }
        _ => None,
    }
}

/// The vehicle's count of link samples in `received`, if it is a LockstepSync.
fn link_sent_from(received: &Received, vehicle: NodeId) -> Option<u64> {
    match &received.message {
        Some(Ok(AnyMessage::LockstepSync(s))) if received.source() == Some(vehicle) => {
            Some(u64::from(s.link_sent))
        }
        _ => None,
    }
}

fn is_vehicle_status(received: &Received, vehicle: NodeId) -> bool {
    matches!(received.message, Some(Ok(AnyMessage::NodeStatus(_))))
        && received.source() == Some(vehicle)
}

/// Renders the cameras when a capture is due at the current time and submits the frames to
/// the link as the vehicle's, with their truth on the bench's key; true if it captured.
async fn capture(
    rig: &mut CameraRig,
    truth: &VehicleTruth,
    link: &mut LinkIo,
    frame_truth: &mut (dyn Write + Send),
    recorder: Option<&mut RunRecorder>,
) -> Result<bool, RunError> {
    let Some(capture) = rig.capture(truth)? else {
        return Ok(false);
    };
    for frame in [&capture.front, &capture.down] {
        link.submit_local(
            frame.capture,
            LinkTopic::Camera(frame.camera),
            frame.encode(),
        );
    }
    link.publish_frame_truth(&capture.truth).await?;
    serde_json::to_writer(&mut *frame_truth, &capture.truth).map_err(std::io::Error::from)?;
    frame_truth.write_all(b"\n")?;
    if let Some(recorder) = recorder {
        recorder.record(|r| r.frame_truth(&capture.truth));
    }
    Ok(true)
}

/// What the vehicle's answers have given so far.
struct Answers {
    /// Their commands on their way to the rotors.
    esc: ActuationDelay,
    /// The vehicle's count of link samples, from its last LockstepSync.
    link_sent: u64,
    /// Commands received.
    applied: u64,
    /// The IMU sample (index, time) whose answer is still to be taken in.
    pending: Option<(u64, SimTime)>,
}

/// Lockstep: the vehicle's answer to the pending IMU sample, if any: its ESC command
/// (preceded by its LockstepSync when it published on the link), put on the ESC chain, then
/// the link samples that LockstepSync counts, so that everything the vehicle published in
/// answer is in before time moves on. False when `shutdown` came first.
async fn take_answer(
    node: &mut CanNode<AnyBus>,
    tap: &mut BusTap,
    link: Option<&mut LinkIo>,
    options: &RunOptions,
    answers: &mut Answers,
    profile: &mut WallProfile,
    mut shutdown: std::pin::Pin<&mut impl std::future::Future<Output = ()>>,
) -> Result<bool, RunError> {
    let (Pacing::Lockstep { reply_timeout }, Some((k, t))) = (options.pacing, answers.pending)
    else {
        return Ok(true);
    };
    answers.pending = None;
    let vehicle = options.vehicle_node_id;
    let since = std::time::Instant::now();
    let link_sent = &mut answers.link_sent;
    let answer = async {
        loop {
            let received = node.receive().await?;
            if let Some(sent) = link_sent_from(&received, vehicle) {
                *link_sent = sent;
            }
            if let Some(c) = command_from(&received, vehicle) {
                return Ok::<_, NodeError>(c);
            }
        }
    };
    let command = tokio::select! {
        c = tokio::time::timeout(reply_timeout, answer) => c.map_err(|_| RunError::NoReply {
            node: vehicle,
            t,
            timeout: reply_timeout,
        })??,
        _ = &mut shutdown => return Ok(false),
    };
    tap.collect(node.take_tapped(), None);
    match tap.answer(k) {
        Some(reached) => answers.esc.push_reached(k, reached, command),
        None => answers.esc.push(k, command),
    }
    answers.applied += 1;
    WallProfile::add(&mut profile.vehicle_can_s, since);
    if let Some(link) = link {
        let since = std::time::Instant::now();
        tokio::select! {
            r = link.wait_received(Side::Vehicle, answers.link_sent, t, options.answer_timeout) => r?,
            _ = &mut shutdown => return Ok(false),
        }
        WallProfile::add(&mut profile.vehicle_link_s, since);
    }
    Ok(true)
}

/// Real time: waits until `deadline`, the wall time of the next sample, taking in what the
/// vehicle sends meanwhile: its latest ESC command answers the pending sample, and goes on
/// the ESC chain. The next sample is computed before this wait and sent right after it, so
/// that nothing but the wake-up lies between its deadline and its frames. False when
/// `shutdown` came first.
async fn paced_answers(
    node: &mut CanNode<AnyBus>,
    tap: &mut BusTap,
    wall_timer: &WallTimer,
    deadline: Instant,
    answers: &mut Answers,
    vehicle: NodeId,
    mut shutdown: std::pin::Pin<&mut impl std::future::Future<Output = ()>>,
) -> Result<bool, RunError> {
    let collect = async {
        let mut latest = None;
        loop {
            tokio::select! {
                r = wall_timer.sleep_until(deadline) => {
                    r.map_err(RunError::Timer)?;
                    return Ok::<_, RunError>(latest);
                }
                received = node.receive() => {
                    if let Some(c) = command_from(&received?, vehicle) {
                        latest = Some(c);
                    }
                }
            }
        }
    };
    let latest = tokio::select! {
        got = collect => got?,
        _ = &mut shutdown => return Ok(false),
    };
    if let Some((k, t)) = answers.pending.take() {
        if let Some(c) = latest {
            answers.esc.push(k, c);
            answers.applied += 1;
        }
        tap.collect(node.take_tapped(), None);
        tap.heard_at(t);
    }
    Ok(true)
}

/// Runs `work` while the bench sends its NodeStatus every [`LOCKSTEP_KEEPALIVE`] of wall
/// time, so that the vehicle's IMU watchdog (wall clock) does not take a wait for the link
/// for a dead bench; `None` when `shutdown` comes first.
async fn keeping_alive<T, E>(
    node: &mut CanNode<AnyBus>,
    t: SimTime,
    mut shutdown: std::pin::Pin<&mut impl std::future::Future<Output = ()>>,
    work: impl std::future::Future<Output = Result<T, E>>,
) -> Result<Option<T>, RunError>
where
    RunError: From<E>,
{
    tokio::pin!(work);
    let mut keepalive =
        tokio::time::interval_at(Instant::now() + LOCKSTEP_KEEPALIVE, LOCKSTEP_KEEPALIVE);
    loop {
        tokio::select! {
            r = &mut work => return Ok(Some(r?)),
            _ = keepalive.tick() => {
                node.publish_status(&status_at(t)).await?;
            }
            _ = &mut shutdown => return Ok(None),
        }
    }
}

/// What one step adds to the recording: the CAN frames and what the link saw.
fn record_step(
    recorder: &mut RunRecorder,
    t: SimTime,
    node: &mut CanNode<AnyBus>,
    tap: &mut BusTap,
    link: Option<&mut LinkIo>,
) {
    tap.collect(node.take_tapped(), None);
    let frames = tap.take_recorded();
    let records = link.map(LinkIo::take_records).unwrap_or_default();
    recorder.record(|r| {
        r.can(t, &frames)?;
        records.into_iter().try_for_each(|record| r.link(record))
    });
}

/// Where a run writes its records: JSON lines, and the recording.
pub struct Records<'a> {
    /// The true state at every IMU sample ([`VehicleTruth`]).
    pub truth: &'a mut (dyn Write + Send),
    /// The truth of every camera capture ([`protocol::link::bench::FrameTruth`]).
    pub frame_truth: &'a mut (dyn Write + Send),
    /// The run's MCAP recording, if one is made (the caller finishes it, whatever the
    /// run's outcome).
    pub recorder: Option<&'a mut RunRecorder>,
}

/// Runs the simulation on `bus` until `options.duration` of simulation time, or until
/// `shutdown` completes. The cameras of `rig` render into the link, when there is one; the
/// truths go to `records`.
pub async fn run(
    mut sim: Simulation,
    bus: AnyBus,
    mut link: Option<LinkIo>,
    mut rig: Option<CameraRig>,
    options: &RunOptions,
    records: Records<'_>,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<RunSummary, RunError> {
    let Records {
        truth,
        frame_truth,
        mut recorder,
    } = records;
    if options.can_bus.is_fd()
        && let Some(refusal) = bus.refuse_fd()
    {
        return Err(NodeError::Bus(refusal).into());
    }
    let identity = NodeIdentity::tauflow("bench", env!("CARGO_PKG_VERSION"), options.node_id);
    let mut node = CanNode::new(bus, options.node_id, identity).with_fd(options.can_bus.is_fd());
    let timing = (!options.can_bus.ideal)
        .then(|| {
            BusTiming::new(
                options.can_bus,
                sim.imu_period_us(),
                options.node_id.value(),
                options.vehicle_node_id.value(),
            )
        })
        .flatten();
    let mut tap = BusTap::new(timing, recorder.is_some());
    if tap.is_needed() {
        node = node.tap_frames();
    }
    if recorder.is_some()
        && let Some(link) = link.as_mut()
    {
        link.record().await?;
    }
    let vehicle = options.vehicle_node_id;
    tokio::pin!(shutdown);
    let mut interrupted = false;

    if let Pacing::Lockstep { .. } = options.pacing {
        tracing::info!(%vehicle, "waiting for the vehicle's NodeStatus");
        let wait = async {
            loop {
                if is_vehicle_status(&node.receive().await?, vehicle) {
                    return Ok::<(), NodeError>(());
                }
            }
        };
        tokio::select! {
            r = tokio::time::timeout(options.wait_for_vehicle, wait) => match r {
                Ok(r) => r?,
                Err(_) => return Err(RunError::NoVehicle { node: vehicle, timeout: options.wait_for_vehicle }),
            },
            _ = &mut shutdown => interrupted = true,
        }
        if let (Some(link), false) = (link.as_mut(), interrupted) {
            tracing::info!("waiting for the vehicle and the ground station on the link");
            tokio::select! {
                r = link.handshake(options.wait_for_vehicle) => r?,
                _ = &mut shutdown => interrupted = true,
            }
        }
    }

    let end = SimTime::ZERO + options.duration;
    let progress = if options.progress {
        let bar = ProgressBar::new(options.duration.as_millis() as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} sim {msg} [{bar:30}] {percent}% eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let wall_start = Instant::now();
    // Real time: the wall time simulation time `t` is due at.
    let wall_deadline = |t: SimTime| wall_start + Duration::from_micros(t.as_micros());
    let wall_timer = WallTimer::new().map_err(RunError::Timer)?;
    let mut answers = Answers {
        esc: ActuationDelay::new(options.actuation_delay_samples),
        link_sent: 0,
        applied: 0,
        pending: None,
    };
    let mut events = Vec::new();
    let mut imu_samples = 0u64;
    let mut next_status = SimTime::ZERO;
    let mut next_esc_status = SimTime::ZERO;
    let lockstep = matches!(options.pacing, Pacing::Lockstep { .. });
    // Lockstep with an actuation delay: the answer to sample k is awaited at the next step,
    // after the bench has integrated and rendered.
    let pipelined = lockstep && answers.esc.delay_samples() >= 1;

    let mut captures = 0u64;
    let mut gcs_left_at_s = None;
    let mut profile = WallProfile::default();

    while !interrupted && sim.now() < end {
        let t = sim.now();
        if let (Some(link), true) = (link.as_mut(), lockstep) {
            let settle = link.settle_to_step(t, options.answer_timeout);
            if keeping_alive(&mut node, t, shutdown.as_mut(), settle)
                .await?
                .is_none()
            {
                interrupted = true;
                break;
            }
        }
        if let Some(link) = link.as_mut() {
            if options.end_when_gcs_leaves && link.gcs_done(t) {
                tracing::info!(%t, "the ground station has left: the run ends");
                gcs_left_at_s = Some(t.as_secs_f64());
                break;
            }
            link.apply_schedule(t);
        }
        if let (Some(link), Some(rig)) = (link.as_mut(), rig.as_mut()) {
            let since = std::time::Instant::now();
            let captured = capture(
                rig,
                &sim.truth(),
                link,
                frame_truth,
                recorder.as_deref_mut(),
            )
            .await?;
            WallProfile::add(&mut profile.render_s, since);
            captures += u64::from(captured);
        }
        // Pipelined, the vehicle's answer to the last sample, computed while the bench
        // integrated and rendered; it drives the rotors from the next sample on.
        if pipelined
            && !take_answer(
                &mut node,
                &mut tap,
                link.as_mut(),
                options,
                &mut answers,
                &mut profile,
                shutdown.as_mut(),
            )
            .await?
        {
            interrupted = true;
            break;
        }
        if let Some(link) = link.as_mut() {
            // Deliver what is due; in lockstep, wait for the vehicle to take it in and for
            // what it sends back, and for the ground station's answers that may cause a
            // delivery now (which may itself be due now).
            let profile = &mut profile;
            let step = async {
                loop {
                    let since = std::time::Instant::now();
                    link.drain(t);
                    let marked = link.deliver(t).await?;
                    WallProfile::add(&mut profile.link_deliver_s, since);
                    if lockstep {
                        for side in marked {
                            let since = std::time::Instant::now();
                            link.wait_answer(side, t, options.answer_timeout).await?;
                            WallProfile::add(profile.answers(side), since);
                        }
                        let since = std::time::Instant::now();
                        link.settle_to_deliver(t, options.answer_timeout).await?;
                        WallProfile::add(profile.answers(Side::Gcs), since);
                        link.drain(t);
                    } else {
                        link.take_answers();
                    }
                    if !(lockstep && link.due(t)) {
                        return Ok::<(), LinkIoError>(());
                    }
                }
            };
            if keeping_alive(&mut node, t, shutdown.as_mut(), step)
                .await?
                .is_none()
            {
                interrupted = true;
                break;
            }
        }
        let since = std::time::Instant::now();
        let sample = sim.sample();
        WallProfile::add(&mut profile.physics_s, since);
        if !lockstep {
            // Real time: everything for this sample is ready; wait for its time, taking the
            // answers to the last one, and send it as soon as the deadline is met.
            let since = std::time::Instant::now();
            if !paced_answers(
                &mut node,
                &mut tap,
                &wall_timer,
                wall_deadline(t),
                &mut answers,
                vehicle,
                shutdown.as_mut(),
            )
            .await?
            {
                interrupted = true;
                break;
            }
            WallProfile::add(&mut profile.vehicle_can_s, since);
        }
        let since = std::time::Instant::now();
        // What the node sent while waiting (keep-alives) stays out of the bus model.
        tap.collect(node.take_tapped(), None);
        if t >= next_status {
            node.publish_status(&status_at(t)).await?;
            next_status = t + Duration::from_secs(1);
        }
        if t >= next_esc_status {
            for status in sim.esc_status() {
                node.publish(Priority::MEDIUM, &status).await?;
            }
            next_esc_status = t + ESC_STATUS_PERIOD;
        }
        if let Some(range) = &sample.range {
            node.publish(Priority::MEDIUM, range).await?;
        }
        node.publish(Priority::HIGH, &sample.imu).await?;
        let k = imu_samples;
        imu_samples += 1;
        tap.collect(node.take_tapped(), Some((k, t)));
        answers.pending = Some((k, t));

        if !lockstep {
            WallProfile::add(&mut profile.vehicle_can_s, since);
        } else if !pipelined
            && !take_answer(
                &mut node,
                &mut tap,
                link.as_mut(),
                options,
                &mut answers,
                &mut profile,
                shutdown.as_mut(),
            )
            .await?
        {
            interrupted = true;
            break;
        }
        let commands = answers.esc.command_at(k);
        let since = std::time::Instant::now();

        let now_truth = VehicleTruth {
            esc_commands: commands,
            ..sim.truth()
        };
        serde_json::to_writer(&mut *truth, &now_truth).map_err(std::io::Error::from)?;
        truth.write_all(b"\n")?;
        if let Some(recorder) = recorder.as_deref_mut() {
            recorder.record(|r| r.truth(&now_truth));
            record_step(recorder, t, &mut node, &mut tap, link.as_mut());
        }
        WallProfile::add(&mut profile.records_s, since);
        let since = std::time::Instant::now();
        let advanced = sim.advance(commands)?;
        WallProfile::add(&mut profile.physics_s, since);
        for event in advanced {
            let event = timed(sim.now(), event);
            tracing::info!(t = %event.t_us, kind = event.kind, speed_m_s = ?event.speed_m_s, "floor");
            if let Some(recorder) = recorder.as_deref_mut() {
                recorder.record(|r| r.event(&event));
            }
            events.push(event);
        }
        progress.set_position(sim.now().as_micros() / 1000);
        progress.set_message(format!("{:.1} s", sim.now().as_secs_f64()));
    }
    if !interrupted && !lockstep {
        // Real time: the answers to the last sample, over its period.
        interrupted = !paced_answers(
            &mut node,
            &mut tap,
            &wall_timer,
            wall_deadline(sim.now()),
            &mut answers,
            vehicle,
            shutdown.as_mut(),
        )
        .await?;
    }
    if !interrupted {
        // The answer to the last sample, when still pending, so that every sample has its
        // command, and what the vehicle sent with it is in the link's counters.
        interrupted = !take_answer(
            &mut node,
            &mut tap,
            link.as_mut(),
            options,
            &mut answers,
            &mut profile,
            shutdown.as_mut(),
        )
        .await?;
    }
    if let (Some(link), true, false) = (link.as_mut(), lockstep, interrupted) {
        let t = sim.now();
        let settle = link.settle_all(t, options.answer_timeout);
        interrupted = keeping_alive(&mut node, t, shutdown.as_mut(), settle)
            .await?
            .is_none();
    }
    progress.finish_and_clear();
    truth.flush()?;
    frame_truth.flush()?;
    if let Some(recorder) = recorder.as_deref_mut() {
        if let Some(link) = link.as_mut() {
            // The ground station's last diagnostics may still be on their way.
            tokio::time::sleep(DIAG_GRACE).await;
            link.drain(sim.now());
        }
        record_step(recorder, sim.now(), &mut node, &mut tap, link.as_mut());
    }
    let link_stats = link.as_ref().map(LinkIo::stats);
    let lookahead = link.as_ref().and_then(LinkIo::lookahead_stats);
    if let Some(link) = link {
        if link.unstamped() > 0 {
            tracing::warn!(
                samples = link.unstamped(),
                "link samples without a readable time"
            );
        }
        link.close().await;
    }

    let can_bus = tap.finish(sim.now());
    if let (Some(recorder), Some(bus)) = (recorder, can_bus.as_ref()) {
        recorder.record(|r| r.can_load(&bus.seconds));
    }
    let wall_time_s = wall_start.elapsed().as_secs_f64();
    let sim_time_s = sim.now().as_secs_f64();
    Ok(RunSummary {
        sim_time_s,
        wall_time_s,
        real_time_factor: if wall_time_s > 0.0 {
            sim_time_s / wall_time_s
        } else {
            0.0
        },
        imu_samples,
        commands: answers.applied,
        captures,
        crashed: events.iter().any(|e| e.kind == "crash"),
        events,
        interrupted,
        final_truth: sim.truth(),
        link: link_stats,
        lookahead,
        gcs_left_at_s,
        can_bus,
        wall_profile: profile,
        recording: None,
        recording_error: None,
    })
}
