//! Bench-only messages: they never cross the emulated link.

use serde::{Deserialize, Serialize};

use crate::time::SimTime;

/// The link emulator has delivered `delivered` samples in total to one side, every one
/// due at or before `t_us`; on `bench/<side>/delivered`. It is also the receiving side's
/// clock: the bench sends one at least every 100 ms of simulation time, deliveries or not.
///
/// In lockstep the bench then waits for that side's [`Processed`] with the same `t_us`
/// before simulation time goes on, which makes every delivery's effect deterministic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Delivered {
    /// Simulation time of the batch.
    pub t_us: SimTime,
    /// Samples delivered to this side since the start of the run.
    pub delivered: u64,
}

/// A side has received the `delivered` samples of the [`Delivered`] batch at `t_us`, handled
/// them in a fixed order, and published everything they caused: `sent` samples on its `tx`
/// keys since the start of the run. On `bench/<side>/processed`. The batch's `t_us` and
/// `delivered` are echoed: two batches at the same time differ in their count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Processed {
    /// The batch's time.
    pub t_us: SimTime,
    /// The batch's count of samples delivered since the start of the run.
    pub delivered: u64,
    /// Samples published on this side's `tx` keys since the start of the run.
    pub sent: u64,
    /// This side leaves after this batch (the ground station's script is done): a lockstep
    /// bench ends the run here, at a simulation time that does not depend on when the
    /// process's exit is noticed. Absent means false.
    #[serde(default)]
    pub leaving: bool,
}

/// What the link emulator did with one message, in the run's recording (`bench/link/fate`,
/// one per message submitted, at its send time):
/// `{"t_sent_us": 1000000, "topic": "camera/front", "downlink": true, "bytes": 19240,
/// "deliver_at_us": 1042000, "dropped": null}`, or with `"deliver_at_us": null` and
/// `"dropped": "loss"` (`loss`, `burst` or `queue_full`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct LinkFate {
    /// When the message left its sender.
    pub t_sent_us: SimTime,
    /// Its topic, by key suffix (`telemetry`, `camera/front`, `guidance`, …).
    pub topic: String,
    /// Vehicle → ground station (true) or ground station → vehicle (false).
    pub downlink: bool,
    /// Its payload's size, bytes.
    pub bytes: u64,
    /// When it is delivered; `None` when dropped.
    pub deliver_at_us: Option<SimTime>,
    /// Why it was dropped: `loss`, `burst` or `queue_full`; `None` when delivered.
    pub dropped: Option<String>,
}

impl LinkFate {
    /// The latency applied to it, s; `None` when dropped.
    pub fn latency_s(&self) -> Option<f64> {
        self.deliver_at_us
            .map(|t| (t.as_micros() as f64 - self.t_sent_us.as_micros() as f64) * 1e-6)
    }
}

/// The vehicle's true state from the bench's dynamics, on `bench/truth/state`. World frame:
/// x forward along the corridor, y right, z down (NED-like); body frame X forward, Y right,
/// Z down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct VehicleTruth {
    /// Simulation time.
    pub t_us: SimTime,
    /// Position of the centre of gravity, world frame, m.
    pub position_m: [f64; 3],
    /// Velocity, world frame, m/s.
    pub velocity_m_s: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub attitude_rad: [f64; 3],
    /// Body rates about X, Y, Z, rad/s.
    pub body_rates_rad_s: [f64; 3],
    /// The ESC commands applied from this time on (the vehicle's answer to this sample).
    pub esc_commands: [i16; 4],
}

/// The truth for one capture of the two cameras (both are captured at the same instant with
/// the same sequence number), on `bench/truth/frame`: what the ground station's vision
/// should measure from those frames. Body frame X forward, Y right, Z down; flows in the
/// cameras' image axes as [`super::camera_frame`] documents, px/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FrameTruth {
    /// The frames' sequence number.
    pub seq: u32,
    /// Their capture time.
    pub capture_us: SimTime,
    /// Velocity in the body frame, m/s.
    pub body_velocity_m_s: [f64; 3],
    /// Body rates about X, Y, Z, rad/s.
    pub body_rates_rad_s: [f64; 3],
    /// Depth along `cam_d`'s optical axis to the first surface, m (`None`: nothing there).
    pub depth_down_m: Option<f64>,
    /// Depth along `cam_f`'s optical axis to the first surface, m.
    pub depth_front_m: Option<f64>,
    /// Distance along the body X axis to the nearest obstacle (boxes only), m.
    pub frontal_distance_m: Option<f64>,
    /// Distance to the nearest obstacle in any direction, m (`None` without obstacles).
    pub nearest_obstacle_m: Option<f64>,
    /// The translational flow of `cam_d` at its image centre, V̄_OFx^d and V̄_OFy^d
    /// (eq. 10): −f·V_X/Z and −f·V_Y/Z, px/s.
    pub flow_down_px_s: Option<[f64; 2]>,
    /// `cam_d`'s divergence V̄_OFz^d (eq. 15): V_Z/Z, 1/s, positive when closing in.
    pub divergence_down_per_s: Option<f64>,
    /// η, `cam_f`'s inverse time-to-contact (eq. 19): V_X over the depth along its axis, 1/s.
    pub eta_per_s: Option<f64>,
}
