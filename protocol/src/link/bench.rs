//! Bench-only messages: they never cross the emulated link.

use serde::{Deserialize, Serialize};

use crate::time::SimTime;

/// The bench's simulation time, on `bench/clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClockTick {
    /// Simulation time.
    pub t_us: SimTime,
}

/// The ground station has handled everything delivered to it up to `t_us`, on
/// `bench/gcs/processed`. In lockstep the bench waits for it before advancing past a
/// delivery to the ground station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessedUpTo {
    /// Simulation time up to which every delivery was handled.
    pub t_us: SimTime,
}

/// The vehicle's true state from the bench's dynamics, on `bench/truth/state`. World frame:
/// x forward along the corridor, y right, z down (NED-like); body frame X forward, Y right,
/// Z down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
}
