//! What the vehicle sends down the link (besides camera frames): telemetry and events.

use serde::{Deserialize, Serialize};

use crate::time::SimTime;

/// The vehicle's flight mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FlightMode {
    /// Motors off, commands other than arm refused.
    Disarmed,
    /// Motors idle on the ground.
    Armed,
    /// Climbing to the take-off altitude.
    TakingOff,
    /// Holding position (flow references zero).
    Hovering,
    /// Moving under the ground station's flow references.
    Displacement,
    /// Descending to the floor.
    Landing,
}

/// The failsafe in force, if any.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Failsafe {
    /// None.
    None,
    /// The IMU went silent: motors cut.
    ImuLost,
    /// No uplink for the first bound: hovering in place.
    LinkLostHover,
    /// No uplink for the second bound: landing.
    LinkLostLand,
    /// The ground station heard, but no fresh flow from it for the first bound: hovering.
    GuidanceLostHover,
    /// No fresh flow for the second bound: landing.
    GuidanceLostLand,
    /// The operator's kill.
    Killed,
}

/// The vehicle's answer to the last operator command it received.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CommandAck {
    /// The command's sequence number.
    pub seq: u64,
    /// Accepted (true) or refused (false).
    pub accepted: bool,
    /// Why it was refused; empty when accepted.
    pub reason: String,
}

/// Counters of the vehicle's loops.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct LoopStats {
    /// Control steps run (one per IMU sample).
    pub control_steps: u64,
    /// IMU samples rejected (NaN, infinite, absurd, out of order).
    pub imu_rejected: u64,
    /// Range samples rejected.
    pub range_rejected: u64,
    /// Link messages rejected (malformed or out of date).
    pub link_rejected: u64,
    /// Largest gap between two control steps, µs of simulation time.
    pub max_step_gap_us: u64,
}

/// The vehicle's state, published at a fixed rate (default 50 Hz) on `vehicle/tx/telemetry`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Telemetry {
    /// Simulation time of the control step this describes.
    pub t_us: SimTime,
    /// Counts telemetry messages from 0.
    pub seq: u64,
    /// Roll, pitch, yaw estimates, rad (φ, θ, ψ).
    pub attitude_rad: [f64; 3],
    /// Body rates about X, Y, Z, rad/s.
    pub body_rates_rad_s: [f64; 3],
    /// Height estimate above the surface under the vehicle (the floor, or the top of a box
    /// or low wall it flies over: the depth of what `cam_d` sees), m.
    pub altitude_m: f64,
    /// Vertical speed estimate, m/s, positive up.
    pub vertical_speed_m_s: f64,
    /// Flight mode.
    pub mode: FlightMode,
    /// Motors armed.
    pub armed: bool,
    /// Failsafe in force.
    pub failsafe: Failsafe,
    /// The answer to the last command received, if any.
    pub last_command: Option<CommandAck>,
    /// Loop counters.
    pub loop_stats: LoopStats,
}

/// How much an event matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Normal operation.
    Info,
    /// Something degraded.
    Warning,
    /// Something failed.
    Error,
}

/// A state change worth a line in the log, on `vehicle/tx/event`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Event {
    /// When it happened.
    pub t_us: SimTime,
    /// How much it matters.
    pub severity: Severity,
    /// A stable machine-readable name, e.g. `mode_changed`, `failsafe`.
    pub kind: String,
    /// A sentence for the operator.
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{decode_json, encode_json};

    #[test]
    fn telemetry_json_shape() {
        let t = Telemetry {
            t_us: SimTime::from_micros(20_000),
            seq: 1,
            attitude_rad: [0.0, 0.01, 0.0],
            body_rates_rad_s: [0.0; 3],
            altitude_m: 1.0,
            vertical_speed_m_s: 0.0,
            mode: FlightMode::Hovering,
            armed: true,
            failsafe: Failsafe::None,
            last_command: Some(CommandAck {
                seq: 4,
                accepted: true,
                reason: String::new(),
            }),
            loop_stats: LoopStats::default(),
        };
        let bytes = encode_json(&t).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["t_us"], 20_000);
        assert_eq!(v["mode"], "hovering");
        assert_eq!(v["failsafe"], "none");
        assert_eq!(v["last_command"]["seq"], 4);
        assert_eq!(decode_json::<Telemetry>(&bytes).unwrap(), t);
    }

    #[test]
    fn malformed_telemetry_is_an_error_that_names_the_type() {
        let err = decode_json::<Telemetry>(br#"{"t_us": 1}"#).unwrap_err();
        assert!(err.to_string().contains("Telemetry"), "{err}");
        assert!(decode_json::<Event>(b"{} trailing").is_err());
    }
}
