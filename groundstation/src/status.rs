//! The operator's one-line status: the vehicle's last telemetry, its age, and the command
//! awaiting its ack, e.g.
//!
//! ```text
//! hovering | armed | failsafe none | alt 1.00 m | roll 0.0 pitch 0.6 yaw 0.0 deg | age 20 ms | awaiting ack of #4 start for 300 ms
//! LINK LOST | hovering | armed | failsafe none | alt 1.00 m | roll 0.0 pitch 0.6 yaw 0.0 deg | age 1200 ms
//! ```

use std::time::Duration;

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::OperatorCommand;
use protocol::link::vehicle_to_gcs::{Failsafe, Telemetry};

use crate::script::{command_text, mode_name};

/// A failsafe's name on the wire, e.g. `link_lost_hover`.
pub fn failsafe_name(failsafe: Failsafe) -> &'static str {
    match failsafe {
        Failsafe::None => "none",
        Failsafe::ImuLost => "imu_lost",
        Failsafe::LinkLostHover => "link_lost_hover",
        Failsafe::LinkLostLand => "link_lost_land",
        Failsafe::Killed => "killed",
    }
}

/// The status at `now`: from the last telemetry (its age is `now - t_us`; older than
/// `link_lost_after`, the line starts with `LINK LOST`) and the outstanding command.
pub fn status_line(
    now: SimTime,
    telemetry: Option<&Telemetry>,
    link_lost_after: Duration,
    outstanding: Option<&OperatorCommand>,
) -> String {
    let mut line = match telemetry {
        None => "no telemetry yet".to_owned(),
        Some(t) => {
            let age = now.saturating_since(t.t_us);
            let [roll, pitch, yaw] = t.attitude_rad.map(f64::to_degrees);
            format!(
                "{}{} | {} | failsafe {} | alt {:.2} m | roll {roll:.1} pitch {pitch:.1} yaw {yaw:.1} deg | age {} ms",
                if age > link_lost_after {
                    "LINK LOST | "
                } else {
                    ""
                },
                mode_name(t.mode),
                if t.armed { "armed" } else { "not armed" },
                failsafe_name(t.failsafe),
                t.altitude_m,
                age.as_millis(),
            )
        }
    };
    if let Some(c) = outstanding {
        line.push_str(&format!(
            " | awaiting ack of #{} {} for {} ms",
            c.seq,
            command_text(&c.command),
            now.saturating_since(c.t_us).as_millis()
        ));
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::telemetry;
    use protocol::link::gcs_to_vehicle::Command;
    use protocol::link::vehicle_to_gcs::FlightMode;

    const BOUND: Duration = Duration::from_millis(500);

    fn hovering() -> Telemetry {
        let mut t = telemetry(1_000_000, FlightMode::Hovering);
        t.altitude_m = 0.998;
        t.attitude_rad = [0.0, 0.6_f64.to_radians(), -90_f64.to_radians()];
        t
    }

    #[test]
    fn a_fresh_line_shows_the_state() {
        assert_eq!(
            status_line(
                SimTime::from_micros(1_020_000),
                Some(&hovering()),
                BOUND,
                None
            ),
            "hovering | armed | failsafe none | alt 1.00 m | roll 0.0 pitch 0.6 yaw -90.0 deg | age 20 ms"
        );
    }

    #[test]
    fn an_old_message_means_link_lost() {
        let at_bound = status_line(
            SimTime::from_micros(1_500_000),
            Some(&hovering()),
            BOUND,
            None,
        );
        assert!(!at_bound.contains("LINK LOST"), "{at_bound}");
        let mut t = hovering();
        t.failsafe = Failsafe::LinkLostHover;
        assert_eq!(
            status_line(SimTime::from_micros(2_200_000), Some(&t), BOUND, None),
            "LINK LOST | hovering | armed | failsafe link_lost_hover | alt 1.00 m | roll 0.0 pitch 0.6 yaw -90.0 deg | age 1200 ms"
        );
    }

    #[test]
    fn the_outstanding_command_is_shown() {
        let c = OperatorCommand {
            seq: 4,
            t_us: SimTime::from_micros(700_000),
            command: Command::TakeOff { altitude_m: 1.5 },
        };
        let line = status_line(SimTime::from_micros(1_000_000), None, BOUND, Some(&c));
        assert_eq!(
            line,
            "no telemetry yet | awaiting ack of #4 take_off 1.5 for 300 ms"
        );
        let disarmed = telemetry(990_000, FlightMode::Disarmed);
        assert_eq!(
            status_line(
                SimTime::from_micros(1_000_000),
                Some(&disarmed),
                BOUND,
                Some(&c)
            ),
            "disarmed | not armed | failsafe none | alt 0.00 m | roll 0.0 pitch 0.0 yaw 0.0 deg | age 10 ms | awaiting ack of #4 take_off 1.5 for 300 ms"
        );
    }

    #[test]
    fn telemetry_from_the_future_has_age_zero() {
        let line = status_line(SimTime::ZERO, Some(&hovering()), BOUND, None);
        assert!(line.ends_with("age 0 ms"), "{line}");
    }
}
