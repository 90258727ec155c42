//! The operator: issues commands after checking them against the vehicle's last telemetry,
//! numbers them, and tracks the one outstanding command until the vehicle acknowledges it,
//! resending it on a timeout and giving up after a number of resends.
//!
//! Refusals, from the last telemetry's `mode`, `armed` and `failsafe`:
//!
//! | command    | sent when                                   | refused with               |
//! |------------|---------------------------------------------|----------------------------|
//! | `kill`     | always, even without telemetry              | never                      |
//! | `arm`      | disarmed and not armed                      | "already armed"            |
//! | `take_off` | armed, taking off or hovering; altitude > 0 | "arm first" when disarmed  |
//! | `start`    | hovering with no failsafe in force          | "wait for hovering", "already started" |
//! | `stop`     | armed, taking off, hovering, displacement   | "already disarmed", "already landing" |
//!
//! With no telemetry yet, or while a `kill` is unacknowledged, only `kill` is sent.
//!
//! Resends: a command not acknowledged `ack_timeout_ms` after it was sent is sent again,
//! byte for byte the same (same `seq`, same `t_us`: the time it was issued), up to
//! `max_resends` times; `ack_timeout_ms` after the last resend it has failed. One command
//! is outstanding at a time: a new one supersedes it (the old one is forgotten, a late ack
//! for it is ignored), except that a non-kill command never supersedes a `kill`.
//!
//! Numbering: each command gets the next number after the last one this operator issued
//! or the vehicle reports having acknowledged, so a ground station restarted in flight goes
//! on after its predecessor's numbers instead of being refused as a replay (a `kill` sent
//! before the first telemetry is heard may still reuse a number).

use std::num::NonZeroU64;
use std::time::Duration;

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::{Command, OperatorCommand};
use protocol::link::vehicle_to_gcs::{Failsafe, FlightMode, Telemetry};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::script::{command_word, mode_name};
use crate::status::failsafe_name;

const DEFAULT_ACK_TIMEOUT_MS: NonZeroU64 = NonZeroU64::new(500).unwrap();

/// The `[operator]` section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// Simulation time to wait for an ack before resending, ms.
    pub ack_timeout_ms: NonZeroU64,
    /// Resends before the command has failed.
    pub max_resends: u32,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        Self {
            ack_timeout_ms: DEFAULT_ACK_TIMEOUT_MS,
            max_resends: 3,
        }
    }
}

/// Why a command was not sent.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Refusal {
    /// The vehicle's state is unknown.
    #[error("no telemetry from the vehicle yet: only kill can be sent")]
    NoTelemetry,
    /// A kill is on its way; nothing else may replace it.
    #[error("kill #{seq} is not acknowledged yet: only kill can be sent")]
    KillOutstanding {
        /// The kill's sequence number.
        seq: u64,
    },
    /// The command makes no sense in the vehicle's mode.
    #[error("{} refused while {}: {hint}", command_word(.command), mode_name(*.mode))]
    WrongMode {
        /// The command.
        command: Command,
        /// The vehicle's mode.
        mode: FlightMode,
        /// What to do instead.
        hint: &'static str,
    },
    /// `start` during a failsafe.
    #[error("start refused during the {} failsafe", failsafe_name(*.0))]
    Failsafe(Failsafe),
    /// A take-off altitude that is not a positive number.
    #[error("take-off altitude {altitude_m} m is not a positive number")]
    BadAltitude {
        /// The altitude asked for, m.
        altitude_m: f64,
    },
}

/// What the vehicle said about the outstanding command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OperatorEvent {
    /// The vehicle answered command `seq`.
    Acknowledged {
        /// The command's sequence number.
        seq: u64,
        /// Accepted (true) or refused by the vehicle (false).
        accepted: bool,
        /// The vehicle's reason for refusing; empty when accepted.
        reason: String,
    },
}

/// What the node must do after a [`Operator::poll`].
#[derive(Debug, Clone, PartialEq)]
pub enum OperatorAction {
    /// Send this command again (unchanged).
    Resend(OperatorCommand),
    /// No ack after every resend: the command is given up.
    Failed {
        /// The command's sequence number.
        seq: u64,
        /// The command.
        command: Command,
    },
}

/// The command awaiting its ack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outstanding {
    /// The command as sent.
    pub command: OperatorCommand,
    /// When it was last sent (issued or resent).
    pub sent_at: SimTime,
    /// Resends so far.
    pub resends: u32,
}

/// Issues and tracks operator commands.
#[derive(Debug, Clone)]
pub struct Operator {
    config: OperatorConfig,
    last_seq: u64,
    outstanding: Option<Outstanding>,
}

impl Operator {
    /// No command issued yet; the first gets `seq` 1.
    pub fn new(config: OperatorConfig) -> Self {
        Self {
            config,
            last_seq: 0,
            outstanding: None,
        }
    }

    /// The command awaiting its ack, if any.
    pub fn outstanding(&self) -> Option<&Outstanding> {
        self.outstanding.as_ref()
    }

    /// Checks `command` against the vehicle's state and, if it makes sense, numbers it,
    /// stamps it with `now` and makes it the outstanding command; the node sends it.
    pub fn issue(
        &mut self,
        command: Command,
        now: SimTime,
        last_telemetry: Option<&Telemetry>,
    ) -> Result<OperatorCommand, Refusal> {
        if command != Command::Kill {
            if let Some(o) = self
                .outstanding
                .filter(|o| o.command.command == Command::Kill)
            {
                return Err(Refusal::KillOutstanding { seq: o.command.seq });
            }
            check(command, last_telemetry.ok_or(Refusal::NoTelemetry)?)?;
        }
        self.last_seq = self.last_seq.saturating_add(1);
        let sent = OperatorCommand {
            seq: self.last_seq,
            t_us: now,
            command,
        };
        self.outstanding = Some(Outstanding {
            command: sent,
            sent_at: now,
            resends: 0,
        });
        Ok(sent)
    }

    /// Completes the outstanding command when `t` acknowledges its `seq`; acks of other
    /// (older) commands are ignored. Numbers go on after the acknowledged one.
    pub fn on_telemetry(&mut self, t: &Telemetry) -> Vec<OperatorEvent> {
        if let Some(ack) = &t.last_command {
            self.last_seq = self.last_seq.max(ack.seq);
        }
        let (Some(o), Some(ack)) = (self.outstanding, &t.last_command) else {
            return Vec::new();
        };
        if ack.seq != o.command.seq {
            return Vec::new();
        }
        self.outstanding = None;
        vec![OperatorEvent::Acknowledged {
            seq: ack.seq,
            accepted: ack.accepted,
            reason: ack.reason.clone(),
        }]
    }

    /// Resends the outstanding command, or gives it up, when its ack is overdue at `now`.
    pub fn poll(&mut self, now: SimTime) -> Vec<OperatorAction> {
        let timeout = Duration::from_millis(self.config.ack_timeout_ms.get());
        let Some(o) = self.outstanding.as_mut() else {
            return Vec::new();
        };
        if now.saturating_since(o.sent_at) < timeout {
            return Vec::new();
        }
        if o.resends < self.config.max_resends {
            o.resends += 1;
            o.sent_at = now;
            return vec![OperatorAction::Resend(o.command)];
        }
        let failed = OperatorAction::Failed {
            seq: o.command.seq,
            command: o.command.command,
        };
        self.outstanding = None;
        vec![failed]
    }
}

/// Whether a command other than kill makes sense in the state `t` reports (see the table in
/// the module documentation).
fn check(command: Command, t: &Telemetry) -> Result<(), Refusal> {
    use FlightMode::*;
    let wrong = |hint| {
        Err(Refusal::WrongMode {
            command,
            mode: t.mode,
            hint,
        })
    };
    match command {
        Command::Kill => Ok(()),
        Command::Arm if t.armed || t.mode != Disarmed => wrong("already armed"),
        Command::Arm => Ok(()),
        Command::TakeOff { altitude_m } if !(altitude_m.is_finite() && altitude_m > 0.0) => {
            Err(Refusal::BadAltitude { altitude_m })
        }
        Command::TakeOff { .. } => match t.mode {
            Armed | TakingOff | Hovering => Ok(()),
            Disarmed => wrong("arm first"),
            Displacement | Landing => wrong("only from armed, taking_off or hovering"),
        },
        Command::Start if t.mode == Displacement => wrong("already started"),
        Command::Start if t.mode != Hovering => wrong("wait for hovering"),
        Command::Start if t.failsafe != Failsafe::None => Err(Refusal::Failsafe(t.failsafe)),
        Command::Start => Ok(()),
        Command::Stop => match t.mode {
            Armed | TakingOff | Hovering | Displacement => Ok(()),
            Disarmed => wrong("already disarmed"),
            Landing => wrong("already landing"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{telemetry, with_ack};

    fn ms(ms: u64) -> SimTime {
        SimTime::from_micros(ms * 1000)
    }

    fn operator() -> Operator {
        Operator::new(OperatorConfig::default())
    }

    const TAKE_OFF: Command = Command::TakeOff { altitude_m: 1.0 };

    #[test]
    fn every_refusal_names_its_reason() {
        use FlightMode::*;
        let cases: [(Command, FlightMode, &str); 10] = [
            (
                Command::Arm,
                Armed,
                "arm refused while armed: already armed",
            ),
            (
                Command::Arm,
                Hovering,
                "arm refused while hovering: already armed",
            ),
            (
                TAKE_OFF,
                Disarmed,
                "take_off refused while disarmed: arm first",
            ),
            (
                TAKE_OFF,
                Displacement,
                "take_off refused while displacement: only from armed, taking_off or hovering",
            ),
            (
                TAKE_OFF,
                Landing,
                "take_off refused while landing: only from armed, taking_off or hovering",
            ),
            (
                Command::Start,
                TakingOff,
                "start refused while taking_off: wait for hovering",
            ),
            (
                Command::Start,
                Armed,
                "start refused while armed: wait for hovering",
            ),
            (
                Command::Start,
                Displacement,
                "start refused while displacement: already started",
            ),
            (
                Command::Stop,
                Disarmed,
                "stop refused while disarmed: already disarmed",
            ),
            (
                Command::Stop,
                Landing,
                "stop refused while landing: already landing",
            ),
        ];
        for (command, mode, text) in cases {
            let mut op = operator();
            let err = op
                .issue(command, ms(0), Some(&telemetry(0, mode)))
                .unwrap_err();
            assert_eq!(err.to_string(), text);
            assert!(op.outstanding().is_none());
        }
        let mut armed_flag = telemetry(0, Disarmed);
        armed_flag.armed = true;
        assert!(
            operator()
                .issue(Command::Arm, ms(0), Some(&armed_flag))
                .is_err()
        );
    }

    #[test]
    fn start_is_refused_during_a_failsafe_and_bad_altitudes_are_refused() {
        let mut t = telemetry(0, FlightMode::Hovering);
        t.failsafe = Failsafe::LinkLostHover;
        let err = operator()
            .issue(Command::Start, ms(0), Some(&t))
            .unwrap_err();
        assert_eq!(err, Refusal::Failsafe(Failsafe::LinkLostHover));
        assert_eq!(
            err.to_string(),
            "start refused during the link_lost_hover failsafe"
        );
        let armed = telemetry(0, FlightMode::Armed);
        for altitude_m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = operator()
                .issue(Command::TakeOff { altitude_m }, ms(0), Some(&armed))
                .unwrap_err();
            assert!(matches!(err, Refusal::BadAltitude { .. }), "{err}");
        }
    }

    #[test]
    fn what_makes_sense_is_sent() {
        use FlightMode::*;
        let cases = [
            (Command::Arm, Disarmed),
            (TAKE_OFF, Armed),
            (TAKE_OFF, TakingOff),
            (TAKE_OFF, Hovering),
            (Command::Start, Hovering),
            (Command::Stop, Armed),
            (Command::Stop, TakingOff),
            (Command::Stop, Hovering),
            (Command::Stop, Displacement),
        ];
        for (command, mode) in cases {
            let sent = operator().issue(command, ms(0), Some(&telemetry(0, mode)));
            assert!(sent.is_ok(), "{command:?} in {mode:?}: {sent:?}");
        }
    }

    #[test]
    fn without_telemetry_only_kill_goes_out() {
        let mut op = operator();
        for command in [Command::Arm, TAKE_OFF, Command::Start, Command::Stop] {
            assert_eq!(op.issue(command, ms(0), None), Err(Refusal::NoTelemetry));
        }
        let kill = op.issue(Command::Kill, ms(3), None).unwrap();
        assert_eq!(
            (kill.seq, kill.t_us, kill.command),
            (1, ms(3), Command::Kill)
        );
    }

    #[test]
    fn seq_counts_from_one_and_t_us_is_the_issue_time() {
        let mut op = operator();
        let disarmed = telemetry(0, FlightMode::Disarmed);
        let armed = telemetry(10_000, FlightMode::Armed);
        let a = op.issue(Command::Arm, ms(5), Some(&disarmed)).unwrap();
        let b = op.issue(TAKE_OFF, ms(20), Some(&armed)).unwrap();
        let c = op.issue(Command::Kill, ms(30), Some(&armed)).unwrap();
        assert_eq!((a.seq, a.t_us), (1, ms(5)));
        assert_eq!((b.seq, b.t_us, b.command), (2, ms(20), TAKE_OFF));
        assert_eq!(c.seq, 3);
        // A refusal uses no number.
        op.on_telemetry(&with_ack(
            telemetry(40_000, FlightMode::Disarmed),
            3,
            true,
            "",
        ));
        assert!(op.issue(Command::Start, ms(50), Some(&disarmed)).is_err());
        assert_eq!(
            op.issue(Command::Arm, ms(60), Some(&disarmed)).unwrap().seq,
            4
        );
    }

    #[test]
    fn a_restarted_operator_numbers_after_the_vehicles_last_ack() {
        let mut op = operator();
        let hovering = with_ack(telemetry(50_000, FlightMode::Hovering), 7, true, "");
        assert!(op.on_telemetry(&hovering).is_empty());
        let start = op.issue(Command::Start, ms(60), Some(&hovering)).unwrap();
        assert_eq!(start.seq, 8);
        // An older ack heard late does not lower the numbers.
        op.on_telemetry(&with_ack(
            telemetry(70_000, FlightMode::Hovering),
            2,
            true,
            "",
        ));
        assert_eq!(
            op.issue(Command::Stop, ms(80), Some(&hovering))
                .unwrap()
                .seq,
            9
        );
    }

    #[test]
    fn an_ack_completes_only_the_command_of_its_seq() {
        let mut op = operator();
        let disarmed = telemetry(0, FlightMode::Disarmed);
        op.issue(Command::Arm, ms(0), Some(&disarmed)).unwrap();
        assert!(op.on_telemetry(&disarmed).is_empty());
        let armed = with_ack(telemetry(20_000, FlightMode::Armed), 1, true, "");
        assert_eq!(
            op.on_telemetry(&armed),
            vec![OperatorEvent::Acknowledged {
                seq: 1,
                accepted: true,
                reason: String::new()
            }]
        );
        assert!(op.outstanding().is_none());
        // The same ack again, in the next telemetry, completes nothing.
        assert!(op.on_telemetry(&armed).is_empty());

        // Command 2 is outstanding; telemetry still carrying ack 1 is stale.
        op.issue(TAKE_OFF, ms(40), Some(&armed)).unwrap();
        assert!(op.on_telemetry(&armed).is_empty());
        assert_eq!(op.outstanding().map(|o| o.command.seq), Some(2));
        let refused = with_ack(telemetry(60_000, FlightMode::Armed), 2, false, "too high");
        assert_eq!(
            op.on_telemetry(&refused),
            vec![OperatorEvent::Acknowledged {
                seq: 2,
                accepted: false,
                reason: "too high".into()
            }]
        );
        assert!(op.outstanding().is_none());
    }

    #[test]
    fn an_unacked_command_is_resent_unchanged_then_fails() {
        let mut op = operator();
        let sent = op
            .issue(
                Command::Arm,
                ms(100),
                Some(&telemetry(0, FlightMode::Disarmed)),
            )
            .unwrap();
        let mut actions = Vec::new();
        for t in (100..=2_200).step_by(10) {
            for a in op.poll(ms(t)) {
                actions.push((t, a));
            }
        }
        assert_eq!(
            actions,
            vec![
                (600, OperatorAction::Resend(sent)),
                (1_100, OperatorAction::Resend(sent)),
                (1_600, OperatorAction::Resend(sent)),
                (
                    2_100,
                    OperatorAction::Failed {
                        seq: 1,
                        command: Command::Arm
                    }
                ),
            ]
        );
        assert!(op.outstanding().is_none());
    }

    #[test]
    fn an_ack_after_a_resend_stops_the_resends() {
        let mut op = operator();
        op.issue(
            Command::Arm,
            ms(0),
            Some(&telemetry(0, FlightMode::Disarmed)),
        )
        .unwrap();
        assert!(op.poll(ms(499)).is_empty());
        assert_eq!(op.poll(ms(500)).len(), 1);
        assert_eq!(op.outstanding().map(|o| o.resends), Some(1));
        let ack = with_ack(telemetry(600_000, FlightMode::Armed), 1, true, "");
        assert_eq!(op.on_telemetry(&ack).len(), 1);
        assert!(op.poll(ms(5_000)).is_empty());
    }

    #[test]
    fn the_config_sets_the_schedule() {
        let config: OperatorConfig =
            toml::from_str("ack_timeout_ms = 100\nmax_resends = 0").unwrap();
        let mut op = Operator::new(config);
        op.issue(Command::Kill, ms(0), None).unwrap();
        assert!(op.poll(ms(99)).is_empty());
        assert_eq!(
            op.poll(ms(100)),
            vec![OperatorAction::Failed {
                seq: 1,
                command: Command::Kill
            }]
        );
        assert_eq!(
            toml::from_str::<OperatorConfig>("").unwrap(),
            OperatorConfig::default()
        );
        assert!(toml::from_str::<OperatorConfig>("ack_timeout_ms = 0").is_err());
        assert!(toml::from_str::<OperatorConfig>("ack_timeout = 1").is_err());
    }

    #[test]
    fn a_new_command_supersedes_the_outstanding_one() {
        let mut op = operator();
        let hovering = telemetry(0, FlightMode::Hovering);
        op.issue(Command::Start, ms(0), Some(&hovering)).unwrap();
        let stop = op.issue(Command::Stop, ms(300), Some(&hovering)).unwrap();
        assert_eq!(op.outstanding().map(|o| o.command), Some(stop));
        // The resend clock restarted with the new command; the old one is not resent.
        assert!(op.poll(ms(600)).is_empty());
        assert_eq!(op.poll(ms(800)), vec![OperatorAction::Resend(stop)]);
        // A late ack of the superseded command completes nothing.
        assert!(
            op.on_telemetry(&with_ack(hovering.clone(), 1, true, ""))
                .is_empty()
        );
        assert_eq!(op.outstanding().map(|o| o.command.seq), Some(2));
    }

    #[test]
    fn kill_goes_out_at_once_and_is_never_superseded() {
        let mut op = operator();
        let hovering = telemetry(0, FlightMode::Hovering);
        op.issue(Command::Start, ms(0), Some(&hovering)).unwrap();
        // Kill bypasses the checks (no telemetry here) and supersedes the start.
        let kill = op.issue(Command::Kill, ms(10), None).unwrap();
        assert_eq!(kill.seq, 2);
        assert_eq!(op.outstanding().map(|o| o.command), Some(kill));
        // Nothing but another kill may replace it.
        let err = op
            .issue(Command::Stop, ms(20), Some(&hovering))
            .unwrap_err();
        assert_eq!(err, Refusal::KillOutstanding { seq: 2 });
        assert_eq!(
            err.to_string(),
            "kill #2 is not acknowledged yet: only kill can be sent"
        );
        assert_eq!(op.issue(Command::Kill, ms(30), None).unwrap().seq, 3);
        // Once acknowledged, commands are checked again as usual.
        let killed = with_ack(telemetry(40_000, FlightMode::Disarmed), 3, true, "");
        op.on_telemetry(&killed);
        assert_eq!(
            op.issue(Command::Arm, ms(50), Some(&killed)).unwrap().seq,
            4
        );
    }
}
