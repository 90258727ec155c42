//! The vehicle's only I/O: the flight controller on a CAN bus. It answers every RawIMU
//! transfer with one esc.RawCommand computed on that sample's timestamp, feeds range
//! readings to the altitude estimator, publishes NodeStatus, and cuts the motors when the
//! IMU goes silent (a wall-clock watchdog: silence carries no message time).

use std::time::Duration;

use protocol::SimTime;
use protocol::can::AnyBus;
use protocol::dronecan::msg::{EscRawCommand, NodeStatus};
use protocol::dronecan::{AnyMessage, CanNode, NodeError, NodeId, Priority};
use protocol::link::vehicle_to_gcs::FlightMode;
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

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeSummary {
    /// IMU samples answered.
    pub imu_samples: u64,
    /// Range readings taken.
    pub range_readings: u64,
}

fn log(event: &FlightEvent) {
    match event {
        FlightEvent::Mode { t, from, to } => tracing::info!(%t, ?from, ?to, "mode"),
        FlightEvent::Failsafe {
            t,
            failsafe,
            reason,
        } => {
            tracing::error!(%t, ?failsafe, %reason, "failsafe")
        }
    }
}

/// Runs until `shutdown` completes or the bus fails.
pub async fn run(
    mut flight: FlightController,
    bus: AnyBus,
    options: &NodeOptions,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<NodeSummary, NodeError> {
    let mut node = CanNode::new(bus, options.node_id);
    let mut summary = NodeSummary::default();
    let mut autostart = options.autostart;
    let started = Instant::now();
    let mut last_imu: Option<Instant> = None;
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
                node.publish(Priority::LOWEST, &status).await?;
            }
            _ = watchdog => {
                let silent_s = last_imu.map(|at| at.elapsed().as_secs_f64()).unwrap_or(0.0);
                let commands = flight.imu_silent(silent_s);
                node.publish(Priority::HIGH, &EscRawCommand { cmd: commands.to_vec() }).await?;
                flight.take_events().iter().for_each(log);
                // Waiting for the IMU again; no further cut is needed.
                last_imu = None;
            }
            received = node.receive() => {
                match received?.message {
                    Some(Ok(AnyMessage::RangeMeasurement(m))) => {
                        summary.range_readings += 1;
                        flight.on_range(&m);
                    }
                    Some(Ok(AnyMessage::RawImu(m))) => {
                        let t = SimTime::from_micros(m.timestamp.usec);
                        if let Some(a) = autostart.filter(|a| t >= a.at) {
                            autostart = None;
                            for request in [ModeRequest::Arm, ModeRequest::TakeOff { altitude_m: a.altitude_m }] {
                                if let Err(reason) = flight.request(request) {
                                    tracing::warn!(?request, %reason, "autostart refused");
                                }
                            }
                        }
                        let commands = flight.on_imu(&m);
                        node.publish(Priority::HIGH, &EscRawCommand { cmd: commands.to_vec() }).await?;
                        summary.imu_samples += 1;
                        last_imu = Some(Instant::now());
                        if t >= next_status_sim {
                            let status = flight.status();
                            let node_status = NodeStatus {
                                uptime_sec: (t.as_micros() / 1_000_000) as u32,
                                health: if status.failsafe == protocol::link::vehicle_to_gcs::Failsafe::None {
                                    NodeStatus::HEALTH_OK
                                } else {
                                    NodeStatus::HEALTH_ERROR
                                },
                                mode: NodeStatus::MODE_OPERATIONAL,
                                ..Default::default()
                            };
                            node.publish(Priority::LOWEST, &node_status).await?;
                            next_status_sim = t + Duration::from_secs(1);
                        }
                        flight.take_events().iter().for_each(log);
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
    let stats = node.stats();
    tracing::info!(
        imu = summary.imu_samples,
        range = summary.range_readings,
        dropped_frames = stats.rx.dropped_total(),
        undecodable = stats.decode_errors,
        "vehicle stopped"
    );
    Ok(summary)
}
