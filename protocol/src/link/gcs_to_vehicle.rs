//! What the ground station sends up the link: operator commands and guidance.

use serde::{Deserialize, Serialize};

use super::camera_frame::CameraId;
use crate::time::SimTime;

/// An operator command (the paper's base-station sequence).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum Command {
    /// Arm the motors.
    Arm,
    /// Climb to `altitude_m` and hover.
    TakeOff {
        /// Target altitude above the floor, m.
        altitude_m: f64,
    },
    /// Allow the displacement modes.
    Start,
    /// The stopping sequence: hover, descend, land, disarm.
    Stop,
    /// Motors off at once.
    Kill,
}

/// A command with its sequence number, on `gcs/tx/command`:
/// `{"seq": 3, "t_us": 1200000, "command": "take_off", "altitude_m": 1.0}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct OperatorCommand {
    /// Increases by one per new command; a resend keeps its number. The vehicle ignores
    /// numbers it has already handled.
    pub seq: u64,
    /// The ground station's simulation time when the command was issued.
    pub t_us: SimTime,
    /// The command.
    #[serde(flatten)]
    pub command: Command,
}

/// The ground station's keep-alive, on `gcs/tx/heartbeat` at 10 Hz: proof of a live uplink
/// when there is no command or guidance to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Heartbeat {
    /// The ground station's simulation time.
    pub t_us: SimTime,
    /// Counts heartbeats from 0.
    pub seq: u64,
}

/// The navigation state of the paper's Fig. 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NavState {
    /// Flow references zero.
    Hover,
    /// Frontal displacement at the set flow, anti-collision active.
    Frontal,
    /// Lateral displacement with the avoiding controller (eq. 42).
    Lateral,
    /// Altitude displacement with the avoiding controller.
    Altitude,
    /// A dead end (S4): hover until the operator stops.
    DeadEnd,
}

/// The alarms of eq. 20 and 23–26.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct Alarms {
    /// S_o: an obstacle ahead (η above its threshold, eq. 20).
    pub s_o: bool,
    /// S1: the obstacle was passed laterally (eq. 23).
    pub s1: bool,
    /// S2: lateral avoidance impossible (eq. 24).
    pub s2: bool,
    /// S3: the obstacle was passed in altitude (eq. 25).
    pub s3: bool,
    /// S4: altitude avoidance impossible, a dead end (eq. 26).
    pub s4: bool,
}

/// The ground station's output for one camera frame, on `gcs/tx/guidance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Guidance {
    /// When this applies: the source frame's capture time plus the processing latency.
    pub t_us: SimTime,
    /// The camera whose frame produced it.
    pub camera: CameraId,
    /// That frame's sequence number.
    pub frame_seq: u32,
    /// That frame's capture time.
    pub capture_us: SimTime,
    /// Time since the last frame that gave a measurement, µs (0 when this one did).
    pub staleness_us: u64,
    /// The navigation state.
    pub state: NavState,
    /// Rotation-compensated forward flow Ṽ_OFx (eq. 10), px/s; `None` without a measurement.
    pub flow_x_px_s: Option<f64>,
    /// Rotation-compensated lateral flow Ṽ_OFy (eq. 10), px/s.
    pub flow_y_px_s: Option<f64>,
    /// Forward flow reference V̄_OFx^d ref (eq. 40), px/s.
    pub flow_ref_x_px_s: f64,
    /// Lateral flow reference V̄_OFy^d ref (eq. 40, decelerated by eq. 42), px/s.
    pub flow_ref_y_px_s: f64,
    /// Climb rate reference of the altitude displacement (eq. 42 on the z axis), m/s,
    /// positive up; negative on the way back down to the flight altitude after a dead end;
    /// 0 otherwise.
    pub climb_rate_ref_m_s: f64,
    /// `cam_d`'s focal length, px (from its frames' intrinsics): the scale between its flows
    /// and speeds over depth.
    pub down_focal_px: Option<f64>,
    /// `cam_d`'s divergence Ṽ_OFz (eq. 15), 1/s, positive when closing in.
    pub divergence_per_s: Option<f64>,
    /// Inverse time-to-contact η (eq. 19), 1/s.
    pub eta_per_s: Option<f64>,
    /// `cam_f`'s translational flows V̄_OFy^f and V̄_OFz^f along its image axes (body Y and
    /// Z), px/s.
    pub front_flow_px_s: Option<[f64; 2]>,
    /// Their weighted moving averages (eq. 21–22), px/s.
    pub front_wma_px_s: Option<[f64; 2]>,
    /// The alarms.
    pub alarms: Alarms,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{decode_json, encode_json};

    #[test]
    fn commands_are_flat_json() {
        let c = OperatorCommand {
            seq: 3,
            t_us: SimTime::from_micros(1_200_000),
            command: Command::TakeOff { altitude_m: 1.0 },
        };
        let text = String::from_utf8(encode_json(&c).unwrap()).unwrap();
        assert_eq!(
            text,
            r#"{"seq":3,"t_us":1200000,"command":"take_off","altitude_m":1.0}"#
        );
        assert_eq!(decode_json::<OperatorCommand>(text.as_bytes()).unwrap(), c);
        let start: OperatorCommand =
            decode_json(br#"{"seq": 4, "t_us": 0, "command": "start"}"#).unwrap();
        assert_eq!(start.command, Command::Start);
        assert!(
            decode_json::<OperatorCommand>(br#"{"seq": 4, "t_us": 0, "command": "jump"}"#).is_err()
        );
        assert!(
            decode_json::<OperatorCommand>(br#"{"seq": -1, "t_us": 0, "command": "kill"}"#)
                .is_err()
        );
    }

    #[test]
    fn guidance_round_trips() {
        let g = Guidance {
            t_us: SimTime::from_micros(50_000),
            camera: CameraId::Down,
            frame_seq: 1,
            capture_us: SimTime::from_micros(33_333),
            staleness_us: 0,
            state: NavState::Frontal,
            flow_x_px_s: Some(-40.0),
            flow_y_px_s: None,
            flow_ref_x_px_s: -40.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: Some(0.2),
            front_flow_px_s: Some([1.0, -2.0]),
            front_wma_px_s: None,
            alarms: Alarms::default(),
        };
        let bytes = encode_json(&g).unwrap();
        assert_eq!(decode_json::<Guidance>(&bytes).unwrap(), g);
    }
}
