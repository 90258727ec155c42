//! The ground station's operator side: commands checked against the vehicle's state and
//! tracked until acknowledged ([`operator`]), scripted runs ([`script`]), the interactive
//! prompt ([`console`]) and terminal UI ([`tui`]), the live view for Foxglove ([`live`]), the one-line status ([`status`]) and the
//! loop that joins them ([`station`]), the optical-flow math of section II ([`vision`]) and
//! its output on the link ([`perception`]), with their settings ([`config`]), and its offline
//! replay and scoring on recorded sequences ([`replay`]). All pure but the I/O of [`node`]
//! and [`tui::terminal`], and [`replay::replay_file`], which reads a recording: no clock;
//! every call is given the simulation time and the last telemetry, and the node sends what
//! it returns.

#![warn(missing_docs)]

pub mod config;
pub mod console;
pub mod live;
pub mod navigation;
pub mod node;
pub mod operator;
pub mod perception;
pub mod replay;
pub mod script;
pub mod station;
pub mod status;
pub mod tui;
pub mod views;
pub mod vision;

#[cfg(test)]
mod testing {
    use protocol::SimTime;
    use protocol::link::vehicle_to_gcs::{CommandAck, Failsafe, FlightMode, LoopStats, Telemetry};

    /// Telemetry at `t_us` in `mode`, armed unless disarmed, no failsafe, no ack.
    pub fn telemetry(t_us: u64, mode: FlightMode) -> Telemetry {
        Telemetry {
            t_us: SimTime::from_micros(t_us),
            seq: 0,
            attitude_rad: [0.0; 3],
            body_rates_rad_s: [0.0; 3],
            altitude_m: 0.0,
            vertical_speed_m_s: 0.0,
            mode,
            armed: mode != FlightMode::Disarmed,
            failsafe: Failsafe::None,
            last_command: None,
            loop_stats: LoopStats::default(),
        }
    }

    /// `t` acknowledging command `seq`.
    pub fn with_ack(mut t: Telemetry, seq: u64, accepted: bool, reason: &str) -> Telemetry {
        t.last_command = Some(CommandAck {
            seq,
            accepted,
            reason: reason.into(),
        });
        t
    }
}
