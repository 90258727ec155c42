//! The base station's operator loop, pure: the last telemetry, the operator's outstanding
//! command, the script (if any) and the heartbeat, advanced on the station's clock (the
//! simulation time of what it has received). The node feeds it and sends what it returns.

use std::time::Duration;

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::{Command, Heartbeat, NavState, OperatorCommand};
use protocol::link::vehicle_to_gcs::{Event, Telemetry};

use crate::operator::{Operator, OperatorAction, OperatorConfig, OperatorEvent};
use crate::script::{ScriptFailure, ScriptRunner, command_text};

/// How often the station proves the uplink alive.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);

/// Something for the node to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Send (or resend) a command.
    Send(OperatorCommand),
    /// Send a heartbeat.
    Heartbeat(Heartbeat),
    /// Tell the operator.
    Say(String),
    /// The script finished.
    ScriptDone,
    /// The script failed.
    ScriptFailed(ScriptFailure),
}

/// The station's state.
#[derive(Debug, Clone)]
pub struct Station {
    operator: Operator,
    runner: Option<ScriptRunner>,
    script_over: bool,
    telemetry: Option<Telemetry>,
    nav_state: NavState,
    now: SimTime,
    next_heartbeat: SimTime,
    heartbeat_seq: u64,
}

impl Station {
    /// A station, with a script to run or none.
    pub fn new(config: OperatorConfig, runner: Option<ScriptRunner>) -> Self {
        Self {
            operator: Operator::new(config),
            runner,
            script_over: false,
            telemetry: None,
            nav_state: NavState::Hover,
            now: SimTime::ZERO,
            next_heartbeat: SimTime::ZERO,
            heartbeat_seq: 0,
        }
    }

    /// The station's clock.
    pub fn now(&self) -> SimTime {
        self.now
    }

    /// The last telemetry.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    /// The command awaiting its ack.
    pub fn outstanding(&self) -> Option<&OperatorCommand> {
        self.operator.outstanding().map(|o| &o.command)
    }

    /// Whether a script is still running.
    pub fn scripted(&self) -> bool {
        self.runner.is_some() && !self.script_over
    }

    /// Takes a telemetry message.
    pub fn on_telemetry(&mut self, telemetry: Telemetry) -> Vec<Output> {
        self.now = self.now.max(telemetry.t_us);
        let events = self.operator.on_telemetry(&telemetry);
        self.telemetry = Some(telemetry);
        let mut out = Vec::new();
        for event in events {
            let OperatorEvent::Acknowledged {
                seq,
                accepted,
                reason,
            } = &event;
            out.push(Output::Say(if *accepted {
                format!("command {seq} accepted")
            } else {
                format!("command {seq} refused by the vehicle: {reason}")
            }));
            if let Some(runner) = self.runner.as_mut() {
                runner.on_event(&event);
            }
        }
        out
    }

    /// Takes the navigation machine's state (for the script's `wait nav`).
    pub fn on_nav_state(&mut self, state: NavState) {
        self.nav_state = state;
    }

    /// Takes a vehicle event.
    pub fn on_event(&mut self, event: &Event) -> Vec<Output> {
        self.now = self.now.max(event.t_us);
        vec![Output::Say(format!(
            "vehicle {:?} at {}: {} ({})",
            event.severity, event.t_us, event.message, event.kind
        ))]
    }

    /// An operator's command from the console. While a script runs only `kill` is taken.
    pub fn command(&mut self, command: Command) -> Vec<Output> {
        if self.scripted() && command != Command::Kill {
            return vec![Output::Say(
                "a script is running: only kill is taken".into(),
            )];
        }
        match self
            .operator
            .issue(command, self.now, self.telemetry.as_ref())
        {
            Ok(sent) => vec![
                Output::Say(format!(
                    "sending command {}: {}",
                    sent.seq,
                    command_text(&command)
                )),
                Output::Send(sent),
            ],
            Err(refusal) => vec![Output::Say(format!("refused: {refusal}"))],
        }
    }

    /// Advances the clock to `now` (never back): resends, the script, the heartbeat.
    pub fn tick(&mut self, now: SimTime) -> Vec<Output> {
        self.now = self.now.max(now);
        let now = self.now;
        let mut out = Vec::new();
        for action in self.operator.poll(now) {
            match &action {
                OperatorAction::Resend(c) => {
                    out.push(Output::Say(format!(
                        "no ack for command {}: resending",
                        c.seq
                    )));
                    out.push(Output::Send(*c));
                }
                OperatorAction::Failed { seq, command } => out.push(Output::Say(format!(
                    "command {seq} ({}) failed: never acknowledged",
                    command_text(command)
                ))),
            }
            if let Some(runner) = self.runner.as_mut() {
                runner.on_action(&action);
            }
        }
        // The script starts with the first telemetry: nothing makes sense before.
        if !self.script_over
            && self.telemetry.is_some()
            && let Some(runner) = self.runner.as_mut()
        {
            match runner.next(now, self.telemetry.as_ref(), self.nav_state) {
                Ok(step) if step.done => {
                    self.script_over = true;
                    out.push(Output::ScriptDone);
                }
                Ok(step) => {
                    if let Some(command) = step.issue {
                        let result = self.operator.issue(command, now, self.telemetry.as_ref());
                        runner.issued(&result);
                        if let Ok(sent) = result {
                            out.push(Output::Say(format!(
                                "script: sending command {}: {}",
                                sent.seq,
                                command_text(&command)
                            )));
                            out.push(Output::Send(sent));
                        }
                    }
                }
                Err(failure) => {
                    self.script_over = true;
                    out.push(Output::ScriptFailed(failure));
                }
            }
        }
        if now >= self.next_heartbeat {
            out.push(Output::Heartbeat(Heartbeat {
                t_us: now,
                seq: self.heartbeat_seq,
            }));
            self.heartbeat_seq += 1;
            self.next_heartbeat = now + HEARTBEAT_PERIOD;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::script::{RunnerConfig, parse_script};
    use protocol::link::vehicle_to_gcs::{CommandAck, Failsafe, FlightMode, LoopStats};

    fn telemetry(t_us: u64, mode: FlightMode, ack: Option<(u64, bool)>) -> Telemetry {
        Telemetry {
            t_us: SimTime::from_micros(t_us),
            seq: 0,
            attitude_rad: [0.0; 3],
            body_rates_rad_s: [0.0; 3],
            altitude_m: 1.0,
            vertical_speed_m_s: 0.0,
            mode,
            armed: mode != FlightMode::Disarmed,
            failsafe: Failsafe::None,
            last_command: ack.map(|(seq, accepted)| CommandAck {
                seq,
                accepted,
                reason: String::new(),
            }),
            loop_stats: LoopStats::default(),
        }
    }

    fn sends(out: &[Output]) -> Vec<OperatorCommand> {
        out.iter()
            .filter_map(|o| match o {
                Output::Send(c) => Some(*c),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_script_drives_the_sequence_on_telemetry() {
        let steps = parse_script("arm; take_off 1.0; wait hover; start; stop").unwrap();
        let mut s = Station::new(
            OperatorConfig::default(),
            Some(ScriptRunner::new(steps, RunnerConfig::default())),
        );
        s.on_telemetry(telemetry(0, FlightMode::Disarmed, None));
        let out = s.tick(SimTime::from_micros(10_000));
        assert_eq!(sends(&out)[0].command, Command::Arm);
        assert!(
            out.iter()
                .any(|o| matches!(o, Output::Heartbeat(h) if h.seq == 0))
        );
        s.on_telemetry(telemetry(20_000, FlightMode::Armed, Some((1, true))));
        let out = s.tick(SimTime::from_micros(30_000));
        assert_eq!(sends(&out)[0].command, Command::TakeOff { altitude_m: 1.0 });
        s.on_telemetry(telemetry(40_000, FlightMode::TakingOff, Some((2, true))));
        assert!(sends(&s.tick(SimTime::from_micros(50_000))).is_empty());
        s.on_telemetry(telemetry(3_000_000, FlightMode::Hovering, Some((2, true))));
        let out = s.tick(SimTime::from_micros(3_000_000));
        assert_eq!(sends(&out)[0].command, Command::Start);
        // The console is locked out but for kill while the script runs.
        assert!(sends(&s.command(Command::Stop)).is_empty());
        s.on_telemetry(telemetry(
            3_100_000,
            FlightMode::Displacement,
            Some((3, true)),
        ));
        let out = s.tick(SimTime::from_micros(3_100_000));
        assert_eq!(sends(&out)[0].command, Command::Stop);
        s.on_telemetry(telemetry(3_200_000, FlightMode::Landing, Some((4, true))));
        assert!(
            s.tick(SimTime::from_micros(3_200_000))
                .contains(&Output::ScriptDone)
        );
        assert!(!s.scripted());
    }

    #[test]
    fn an_unacknowledged_command_is_resent_and_heartbeats_keep_their_period() {
        let mut s = Station::new(OperatorConfig::default(), None);
        s.on_telemetry(telemetry(0, FlightMode::Disarmed, None));
        let sent = sends(&s.command(Command::Arm));
        assert_eq!(sent.len(), 1);
        let mut heartbeats = 0;
        let mut resent = Vec::new();
        for k in 1..=60 {
            let out = s.tick(SimTime::from_micros(k * 10_000));
            heartbeats += out
                .iter()
                .filter(|o| matches!(o, Output::Heartbeat(_)))
                .count();
            resent.extend(sends(&out));
        }
        assert_eq!(heartbeats, 6);
        assert_eq!(resent.len(), 1);
        assert_eq!(resent[0], sent[0]);
    }
}
