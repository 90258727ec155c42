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
        Failsafe::GuidanceLostHover => "guidance_lost_hover",
        Failsafe::GuidanceLostLand => "guidance_lost_land",
        Failsafe::Killed => "killed",
    }
}

/// One line from the link emulator's counters (`bench/link/stats`, documented in
/// protocol/README.md): per direction, the share of samples delivered and the latency
/// percentiles of telemetry (downlink) and of everything (uplink).
pub fn link_line(stats: &serde_json::Value) -> String {
    let direction = |name: &str| {
        let topics = &stats[name]["topics"];
        let (mut sent, mut delivered, mut dropped) = (0u64, 0u64, 0u64);
        let mut latency = None;
        if let Some(map) = topics.as_object() {
            for (topic, t) in map {
                sent += t["sent"].as_u64().unwrap_or(0);
                delivered += t["delivered"].as_u64().unwrap_or(0);
                let d = &t["dropped"];
                dropped += ["loss", "burst", "queue_full"]
                    .iter()
                    .map(|k| d[*k].as_u64().unwrap_or(0))
                    .sum::<u64>();
                let busiest = matches!(topic.as_str(), "telemetry" | "heartbeat");
                if busiest && t["latency"].is_object() {
                    latency = Some((
                        t["latency"]["p50_ms"].as_f64().unwrap_or(f64::NAN),
                        t["latency"]["p99_ms"].as_f64().unwrap_or(f64::NAN),
                    ));
                }
            }
        }
        let lost_pct = if sent > 0 {
            100.0 * dropped as f64 / sent as f64
        } else {
            0.0
        };
        match latency {
            Some((p50, p99)) => format!(
                "{name} {delivered}/{sent} delivered, {lost_pct:.1} % lost, latency p50 {p50:.0} ms p99 {p99:.0} ms"
            ),
            None => format!("{name} {delivered}/{sent} delivered, {lost_pct:.1} % lost"),
        }
    };
    format!("link | {} | {}", direction("downlink"), direction("uplink"))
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
mod link_tests {
    use super::*;

    #[test]
    fn the_link_line_sums_topics_and_shows_latency() {
        let stats = serde_json::json!({
            "downlink": {"topics": {
                "telemetry": {"sent": 100, "delivered": 90, "dropped": {"loss": 5, "burst": 5, "queue_full": 0},
                              "latency": {"p50_ms": 150.2, "p99_ms": 210.0}},
                "event": {"sent": 0, "delivered": 0, "dropped": {"loss": 0, "burst": 0, "queue_full": 0}, "latency": null}}},
            "uplink": {"topics": {
                "heartbeat": {"sent": 10, "delivered": 10, "dropped": {"loss": 0, "burst": 0, "queue_full": 0}, "latency": null}}}
        });
        assert_eq!(
            link_line(&stats),
            "link | downlink 90/100 delivered, 10.0 % lost, latency p50 150 ms p99 210 ms | uplink 10/10 delivered, 0.0 % lost"
        );
        assert!(link_line(&serde_json::json!({})).contains("downlink 0/0"));
    }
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
