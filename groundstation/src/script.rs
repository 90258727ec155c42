//! Scripted runs: the operator's words, a script of them, and the runner that plays it.
//!
//! A script is steps separated by `;` or newlines; `#` starts a comment to the end of the
//! line; words are case-insensitive; empty steps are skipped.
//!
//! ```text
//! arm; take_off 1.0; wait hover; start; wait 20s; stop; wait disarmed
//! ```
//!
//! Steps: `arm`, `take_off [ALT]` (or `takeoff`, ALT in m, default 1.0), `start`, `stop`,
//! `kill`, `wait MODE` (a flight mode in snake_case: `disarmed`, `armed`, `taking_off`,
//! `hovering` or `hover`, `displacement`, `landing`), `wait nav STATE` (a state of the
//! navigation machine, Fig. 3: `hover`, `frontal`, `lateral`, `altitude`, `dead_end`) and
//! `wait N s` / `wait N ms` (simulation time, the unit attached or not).
//!
//! The runner issues a command step and waits for its ack; a refusal (by the operator or
//! the vehicle) or a command that is never acknowledged fails the script. `wait MODE` and
//! `wait nav STATE` fail it when the mode or state is not seen within the wait timeout
//! (default 60 s); `wait N s` always lasts N s.

use std::fmt;
use std::num::NonZeroU64;
use std::time::Duration;

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::{Command, NavState, OperatorCommand};
use protocol::link::vehicle_to_gcs::{FlightMode, Telemetry};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::operator::{OperatorAction, OperatorEvent, Refusal};

/// The altitude of a `take_off` given none, m.
pub const DEFAULT_TAKE_OFF_ALTITUDE_M: f64 = 1.0;

const FLIGHT_MODES: [FlightMode; 6] = [
    FlightMode::Disarmed,
    FlightMode::Armed,
    FlightMode::TakingOff,
    FlightMode::Hovering,
    FlightMode::Displacement,
    FlightMode::Landing,
];

const MODE_LIST: &str = "disarmed, armed, taking_off, hovering, displacement, landing";

const NAV_STATES: [NavState; 5] = [
    NavState::Hover,
    NavState::Frontal,
    NavState::Lateral,
    NavState::Altitude,
    NavState::DeadEnd,
];

const NAV_STATE_LIST: &str = "hover, frontal, lateral, altitude, dead_end";

/// A navigation state's name on the wire and in scripts, e.g. `dead_end`.
pub fn nav_state_name(state: NavState) -> &'static str {
    match state {
        NavState::Hover => "hover",
        NavState::Frontal => "frontal",
        NavState::Lateral => "lateral",
        NavState::Altitude => "altitude",
        NavState::DeadEnd => "dead_end",
    }
}

/// A mode's name on the wire and in scripts, e.g. `taking_off`.
pub fn mode_name(mode: FlightMode) -> &'static str {
    match mode {
        FlightMode::Disarmed => "disarmed",
        FlightMode::Armed => "armed",
        FlightMode::TakingOff => "taking_off",
        FlightMode::Hovering => "hovering",
        FlightMode::Displacement => "displacement",
        FlightMode::Landing => "landing",
    }
}

/// A command's word, e.g. `take_off`.
pub fn command_word(command: &Command) -> &'static str {
    match command {
        Command::Arm => "arm",
        Command::TakeOff { .. } => "take_off",
        Command::Start => "start",
        Command::Stop => "stop",
        Command::Kill => "kill",
    }
}

/// A command as it would be typed, e.g. `take_off 1.5`.
pub fn command_text(command: &Command) -> String {
    match command {
        Command::TakeOff { altitude_m } => format!("take_off {altitude_m}"),
        other => command_word(other).to_owned(),
    }
}

/// Why a command's words do not parse.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CommandError {
    /// A take-off altitude that is not a positive number.
    #[error("take-off altitude `{0}` is not a positive number of metres")]
    BadAltitude(String),
    /// More words than the command takes.
    #[error("unexpected `{extra}` after `{word}`")]
    Unexpected {
        /// The command.
        word: String,
        /// The first word too many.
        extra: String,
    },
}

/// Parses a command from its (lower-case) words; `None` when `word` names no command.
pub(crate) fn parse_command(word: &str, args: &[&str]) -> Result<Option<Command>, CommandError> {
    let command = match word {
        "arm" => Command::Arm,
        "take_off" | "takeoff" => {
            let altitude_m = match args {
                [] => DEFAULT_TAKE_OFF_ALTITUDE_M,
                [alt, ..] => alt
                    .parse::<f64>()
                    .ok()
                    .filter(|a| a.is_finite() && *a > 0.0)
                    .ok_or_else(|| CommandError::BadAltitude((*alt).to_owned()))?,
            };
            no_more(word, args.get(1..).unwrap_or_default())?;
            return Ok(Some(Command::TakeOff { altitude_m }));
        }
        "start" => Command::Start,
        "stop" => Command::Stop,
        "kill" => Command::Kill,
        _ => return Ok(None),
    };
    no_more(word, args)?;
    Ok(Some(command))
}

/// An error naming the first of `extra`, if any.
pub(crate) fn no_more(word: &str, extra: &[&str]) -> Result<(), CommandError> {
    match extra.first() {
        None => Ok(()),
        Some(e) => Err(CommandError::Unexpected {
            word: word.to_owned(),
            extra: (*e).to_owned(),
        }),
    }
}

/// One step of a script.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Issue a command and wait for its ack.
    Command(Command),
    /// Wait until the telemetry reports this mode.
    WaitMode(FlightMode),
    /// Wait until the navigation machine is in this state.
    WaitNav(NavState),
    /// Wait this long, in simulation time.
    WaitFor(Duration),
}

impl fmt::Display for Step {
    /// The step as it would be written, e.g. `wait 20s`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Step::Command(c) => f.write_str(&command_text(c)),
            Step::WaitMode(m) => write!(f, "wait {}", mode_name(*m)),
            Step::WaitNav(s) => write!(f, "wait nav {}", nav_state_name(*s)),
            Step::WaitFor(d) if d.subsec_micros() == 0 => write!(f, "wait {}s", d.as_secs()),
            Step::WaitFor(d) if d.as_micros() % 1000 == 0 => write!(f, "wait {}ms", d.as_millis()),
            Step::WaitFor(d) => write!(f, "wait {}s", d.as_secs_f64()),
        }
    }
}

/// Why one step does not parse.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum StepError {
    /// A command with bad arguments.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// A word that starts no step.
    #[error("unknown step `{0}`: expected arm, take_off [ALT], start, stop, kill or wait")]
    Unknown(String),
    /// `wait` alone.
    #[error("wait needs a flight mode ({MODE_LIST}) or a duration such as 20s or 500ms")]
    MissingWaitTarget,
    /// `wait nav` followed by no state or something else.
    #[error("`wait nav` needs a navigation state ({NAV_STATE_LIST})")]
    BadNavState,
    /// `wait` followed by something else.
    #[error("`{0}` is neither a flight mode ({MODE_LIST}) nor a duration such as 20s or 500ms")]
    BadWaitTarget(String),
}

/// A script that does not parse; names the step (counted from 1), its line and its text.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("step {step} (line {line}) `{text}`: {error}")]
pub struct ScriptError {
    /// The step's number, from 1.
    pub step: usize,
    /// The line it is on, from 1.
    pub line: usize,
    /// The step as written.
    pub text: String,
    /// What is wrong with it.
    pub error: StepError,
}

/// Parses a script into its steps (none for an empty script).
pub fn parse_script(text: &str) -> Result<Vec<Step>, ScriptError> {
    let mut steps = Vec::new();
    for (line_index, line) in text.lines().enumerate() {
        let code = line.split_once('#').map_or(line, |(code, _)| code);
        for piece in code.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let step = parse_step(piece).map_err(|error| ScriptError {
                step: steps.len() + 1,
                line: line_index + 1,
                text: piece.to_owned(),
                error,
            })?;
            steps.push(step);
        }
    }
    Ok(steps)
}

fn parse_step(text: &str) -> Result<Step, StepError> {
    let lower = text.to_ascii_lowercase();
    let words: Vec<&str> = lower.split_whitespace().collect();
    match words.as_slice() {
        ["wait"] => Err(StepError::MissingWaitTarget),
        ["wait", "nav", rest @ ..] => match rest {
            [name, extra @ ..] => {
                no_more("wait nav", extra)?;
                NAV_STATES
                    .into_iter()
                    .find(|s| nav_state_name(*s) == *name)
                    .map(Step::WaitNav)
                    .ok_or(StepError::BadNavState)
            }
            [] => Err(StepError::BadNavState),
        },
        ["wait", n, unit, rest @ ..] if matches!(*unit, "s" | "ms") => {
            no_more("wait", rest)?;
            parse_wait(&format!("{n}{unit}"))
        }
        ["wait", target, rest @ ..] => {
            no_more("wait", rest)?;
            parse_wait(target)
        }
        [word, args @ ..] => parse_command(word, args)?
            .map(Step::Command)
            .ok_or_else(|| StepError::Unknown((*word).to_owned())),
        [] => Err(StepError::Unknown(String::new())),
    }
}

fn parse_wait(target: &str) -> Result<Step, StepError> {
    if target == "hover" {
        return Ok(Step::WaitMode(FlightMode::Hovering));
    }
    if let Some(mode) = FLIGHT_MODES.into_iter().find(|m| mode_name(*m) == target) {
        return Ok(Step::WaitMode(mode));
    }
    let (number, us_per_unit) = match target.strip_suffix("ms") {
        Some(n) => (n, 1e3),
        None => (target.strip_suffix('s').unwrap_or(""), 1e6),
    };
    number
        .parse::<f64>()
        .ok()
        .filter(|n| n.is_finite() && *n >= 0.0)
        .map(|n| Step::WaitFor(Duration::from_micros((n * us_per_unit).round() as u64)))
        .ok_or_else(|| StepError::BadWaitTarget(target.to_owned()))
}

const DEFAULT_WAIT_TIMEOUT_MS: NonZeroU64 = NonZeroU64::new(60_000).unwrap();

/// The `[script]` section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunnerConfig {
    /// Longest `wait MODE` before the script fails, ms of simulation time.
    pub wait_timeout_ms: NonZeroU64,
}

impl Default for RunnerConfig {
    fn default() -> Self {
        Self {
            wait_timeout_ms: DEFAULT_WAIT_TIMEOUT_MS,
        }
    }
}

/// Why a script stopped before its end.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FailureReason {
    /// The operator refused to send the command.
    #[error("not sent: {0}")]
    Refused(Refusal),
    /// The vehicle refused it.
    #[error("the vehicle refused command #{seq}: {reason}")]
    Rejected {
        /// The command's sequence number.
        seq: u64,
        /// The vehicle's reason.
        reason: String,
    },
    /// No ack after every resend.
    #[error("command #{seq} was never acknowledged")]
    NoAck {
        /// The command's sequence number.
        seq: u64,
    },
    /// The navigation state was not reached in time.
    #[error(
        "no navigation state {} within {} ms (last: {})",
        nav_state_name(*.state),
        .timeout_ms,
        nav_state_name(*.last_seen)
    )]
    NavTimeout {
        /// The state waited for.
        state: NavState,
        /// The timeout, ms.
        timeout_ms: u64,
        /// The state the machine was in.
        last_seen: NavState,
    },
    /// The mode was not reached in time.
    #[error(
        "no {} within {} ms (last seen: {})",
        mode_name(*.mode),
        .timeout_ms,
        .last_seen.map_or("no telemetry", mode_name)
    )]
    WaitTimeout {
        /// The mode waited for.
        mode: FlightMode,
        /// The timeout, ms.
        timeout_ms: u64,
        /// The last mode reported, if any.
        last_seen: Option<FlightMode>,
    },
}

/// A failed script: the step (counted from 1), as written, and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("script failed at step {step} `{text}`: {reason}")]
pub struct ScriptFailure {
    /// The step's number, from 1.
    pub step: usize,
    /// The step, written back.
    pub text: String,
    /// Why.
    pub reason: FailureReason,
}

/// What the node must do after [`ScriptRunner::next`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunnerOutput {
    /// A command to pass to [`crate::operator::Operator::issue`]; report the result with
    /// [`ScriptRunner::issued`].
    pub issue: Option<Command>,
    /// Every step is done.
    pub done: bool,
}

#[derive(Debug, Clone, PartialEq)]
enum RunState {
    /// The current step has not begun.
    Begin,
    /// A command was handed out; waiting for [`ScriptRunner::issued`].
    Issuing,
    /// The command went out as `seq`; waiting for its ack.
    AwaitingAck { seq: u64 },
    /// Waiting for a mode since `since`.
    WaitingMode { mode: FlightMode, since: SimTime },
    /// Waiting for a navigation state since `since`.
    WaitingNav { state: NavState, since: SimTime },
    /// Waiting until `until`.
    WaitingUntil { until: SimTime },
    /// Stopped.
    Failed(ScriptFailure),
}

/// Plays a script, one step at a time, on the simulation time and telemetry it is given.
///
/// Each cycle: pass [`OperatorEvent`]s to [`ScriptRunner::on_event`] and
/// [`OperatorAction`]s to [`ScriptRunner::on_action`], then call [`ScriptRunner::next`].
#[derive(Debug, Clone)]
pub struct ScriptRunner {
    steps: Vec<Step>,
    config: RunnerConfig,
    index: usize,
    state: RunState,
}

impl ScriptRunner {
    /// At the first step.
    pub fn new(steps: Vec<Step>, config: RunnerConfig) -> Self {
        Self {
            steps,
            config,
            index: 0,
            state: RunState::Begin,
        }
    }

    /// The current step's number (from 1) and the step; `None` when done.
    pub fn current(&self) -> Option<(usize, &Step)> {
        self.steps.get(self.index).map(|s| (self.index + 1, s))
    }

    /// Advances as far as `now`, the last telemetry and the navigation state allow; the
    /// failure, once the script has failed (every later call returns it again).
    pub fn next(
        &mut self,
        now: SimTime,
        last_telemetry: Option<&Telemetry>,
        nav_state: NavState,
    ) -> Result<RunnerOutput, ScriptFailure> {
        let idle = RunnerOutput {
            issue: None,
            done: false,
        };
        loop {
            let Some(&step) = self.steps.get(self.index) else {
                return Ok(RunnerOutput {
                    issue: None,
                    done: true,
                });
            };
            match &self.state {
                RunState::Failed(failure) => return Err(failure.clone()),
                RunState::Begin => match step {
                    Step::Command(command) => {
                        self.state = RunState::Issuing;
                        return Ok(RunnerOutput {
                            issue: Some(command),
                            done: false,
                        });
                    }
                    Step::WaitMode(mode) => {
                        self.state = RunState::WaitingMode { mode, since: now };
                    }
                    Step::WaitNav(state) => {
                        self.state = RunState::WaitingNav { state, since: now };
                    }
                    Step::WaitFor(d) => self.state = RunState::WaitingUntil { until: now + d },
                },
                RunState::Issuing | RunState::AwaitingAck { .. } => return Ok(idle),
                RunState::WaitingUntil { until } if now >= *until => self.advance(),
                RunState::WaitingUntil { .. } => return Ok(idle),
                RunState::WaitingMode { mode, .. }
                    if last_telemetry.is_some_and(|t| t.mode == *mode) =>
                {
                    self.advance()
                }
                RunState::WaitingNav { state, .. } if nav_state == *state => self.advance(),
                &RunState::WaitingNav { state, since } => {
                    let Some(timeout_ms) = self.timed_out(now, since) else {
                        return Ok(idle);
                    };
                    self.fail(FailureReason::NavTimeout {
                        state,
                        timeout_ms,
                        last_seen: nav_state,
                    });
                }
                &RunState::WaitingMode { mode, since } => {
                    let Some(timeout_ms) = self.timed_out(now, since) else {
                        return Ok(idle);
                    };
                    self.fail(FailureReason::WaitTimeout {
                        mode,
                        timeout_ms,
                        last_seen: last_telemetry.map(|t| t.mode),
                    });
                }
            }
        }
    }

    /// The wait timeout, ms, once a wait begun at `since` has outlasted it.
    fn timed_out(&self, now: SimTime, since: SimTime) -> Option<u64> {
        let timeout_ms = self.config.wait_timeout_ms.get();
        (now.saturating_since(since) >= Duration::from_millis(timeout_ms)).then_some(timeout_ms)
    }

    /// Reports what [`crate::operator::Operator::issue`] made of the command last handed
    /// out; a refusal fails the script. Ignored unless a command was handed out.
    pub fn issued(&mut self, result: &Result<OperatorCommand, Refusal>) {
        if self.state != RunState::Issuing {
            return;
        }
        match result {
            Ok(sent) => self.state = RunState::AwaitingAck { seq: sent.seq },
            Err(refusal) => self.fail(FailureReason::Refused(refusal.clone())),
        }
    }

    /// An ack of the step's command completes the step, or fails the script when the
    /// vehicle refused it; acks of other commands are ignored.
    pub fn on_event(&mut self, event: &OperatorEvent) {
        let OperatorEvent::Acknowledged {
            seq,
            accepted,
            reason,
        } = event;
        if self.state != (RunState::AwaitingAck { seq: *seq }) {
            return;
        }
        if *accepted {
            self.advance();
        } else {
            self.fail(FailureReason::Rejected {
                seq: *seq,
                reason: reason.clone(),
            });
        }
    }

    /// The step's command given up by the operator fails the script; anything else is
    /// ignored.
    pub fn on_action(&mut self, action: &OperatorAction) {
        if let OperatorAction::Failed { seq, .. } = action
            && self.state == (RunState::AwaitingAck { seq: *seq })
        {
            self.fail(FailureReason::NoAck { seq: *seq });
        }
    }

    fn advance(&mut self) {
        self.index += 1;
        self.state = RunState::Begin;
    }

    fn fail(&mut self, reason: FailureReason) {
        let text = self
            .steps
            .get(self.index)
            .map(Step::to_string)
            .unwrap_or_default();
        self.state = RunState::Failed(ScriptFailure {
            step: self.index + 1,
            text,
            reason,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::{Operator, OperatorConfig};
    use crate::testing::{telemetry, with_ack};

    const EXAMPLE: &str = "arm; take_off 1.0; wait hover; start; wait 20s; stop; wait disarmed";

    #[test]
    fn the_example_script_parses() {
        assert_eq!(
            parse_script(EXAMPLE).unwrap(),
            vec![
                Step::Command(Command::Arm),
                Step::Command(Command::TakeOff { altitude_m: 1.0 }),
                Step::WaitMode(FlightMode::Hovering),
                Step::Command(Command::Start),
                Step::WaitFor(Duration::from_secs(20)),
                Step::Command(Command::Stop),
                Step::WaitMode(FlightMode::Disarmed),
            ]
        );
    }

    #[test]
    fn wait_nav_waits_for_a_navigation_state() {
        let mut b = Bench::new(
            "wait nav lateral; wait nav dead_end",
            RunnerConfig {
                wait_timeout_ms: NonZeroU64::new(500).unwrap(),
            },
        );
        assert_eq!(step_text(&b.runner).as_deref(), Some("1 wait nav lateral"));
        for _ in 0..10 {
            assert!(!b.step().unwrap().done);
        }
        b.nav = NavState::Lateral;
        b.step().unwrap();
        assert_eq!(step_text(&b.runner).as_deref(), Some("2 wait nav dead_end"));
        let failure = (0..60).find_map(|_| b.step().err()).unwrap();
        assert_eq!(
            failure.to_string(),
            "script failed at step 2 `wait nav dead_end`: no navigation state dead_end \
             within 500 ms (last: lateral)"
        );
        for (text, error) in [
            ("wait nav", StepError::BadNavState),
            ("wait nav hovering", StepError::BadNavState),
        ] {
            assert_eq!(parse_script(text).unwrap_err().error, error, "{text}");
        }
        assert!(matches!(
            parse_script("wait nav frontal now").unwrap_err().error,
            StepError::Command(CommandError::Unexpected { .. })
        ));
    }

    #[test]
    fn newlines_comments_aliases_and_units() {
        let text = "# a scripted run\n\
                    ARM\n\
                    takeoff 1.5  # higher\n\
                    take_off;;\n\
                    wait taking_off; wait hovering\n\
                    wait 250ms; wait 1.5s; wait 2 s; wait 30 ms\n\
                    kill\n";
        assert_eq!(
            parse_script(text).unwrap(),
            vec![
                Step::Command(Command::Arm),
                Step::Command(Command::TakeOff { altitude_m: 1.5 }),
                Step::Command(Command::TakeOff { altitude_m: 1.0 }),
                Step::WaitMode(FlightMode::TakingOff),
                Step::WaitMode(FlightMode::Hovering),
                Step::WaitFor(Duration::from_millis(250)),
                Step::WaitFor(Duration::from_millis(1500)),
                Step::WaitFor(Duration::from_secs(2)),
                Step::WaitFor(Duration::from_millis(30)),
                Step::Command(Command::Kill),
            ]
        );
        assert_eq!(parse_script(" \n# nothing\n;").unwrap(), vec![]);
        for mode in FLIGHT_MODES {
            let steps = parse_script(&format!("wait {}", mode_name(mode))).unwrap();
            assert_eq!(steps, vec![Step::WaitMode(mode)]);
        }
    }

    #[test]
    fn steps_write_back_as_they_parse() {
        let text = "arm; take_off 1.5; wait hovering; wait 20s; wait 250ms; wait 0.0005s; kill";
        let steps = parse_script(text).unwrap();
        let written: Vec<String> = steps.iter().map(Step::to_string).collect();
        assert_eq!(written.join("; "), text);
        assert_eq!(parse_script(&written.join("\n")).unwrap(), steps);
    }

    #[test]
    fn errors_name_the_step_its_line_and_its_text() {
        let cases = [
            (
                "arm; jump 3",
                "step 2 (line 1) `jump 3`: unknown step `jump`: expected arm, take_off [ALT], start, stop, kill or wait",
            ),
            (
                "arm\n# c\nstart now",
                "step 2 (line 3) `start now`: unexpected `now` after `start`",
            ),
            (
                "take_off high",
                "step 1 (line 1) `take_off high`: take-off altitude `high` is not a positive number of metres",
            ),
            (
                "take_off -1",
                "step 1 (line 1) `take_off -1`: take-off altitude `-1` is not a positive number of metres",
            ),
            (
                "take_off NaN",
                "step 1 (line 1) `take_off NaN`: take-off altitude `nan` is not a positive number of metres",
            ),
            (
                "take_off 1 2",
                "step 1 (line 1) `take_off 1 2`: unexpected `2` after `take_off`",
            ),
            (
                "wait",
                "step 1 (line 1) `wait`: wait needs a flight mode (disarmed, armed, taking_off, hovering, displacement, landing) or a duration such as 20s or 500ms",
            ),
            (
                "arm; wait flying",
                "step 2 (line 1) `wait flying`: `flying` is neither a flight mode (disarmed, armed, taking_off, hovering, displacement, landing) nor a duration such as 20s or 500ms",
            ),
            (
                "wait 20",
                "step 1 (line 1) `wait 20`: `20` is neither a flight mode (disarmed, armed, taking_off, hovering, displacement, landing) nor a duration such as 20s or 500ms",
            ),
            (
                "wait -5s",
                "step 1 (line 1) `wait -5s`: `-5s` is neither a flight mode (disarmed, armed, taking_off, hovering, displacement, landing) nor a duration such as 20s or 500ms",
            ),
            (
                "wait 5 s now",
                "step 1 (line 1) `wait 5 s now`: unexpected `now` after `wait`",
            ),
        ];
        for (text, message) in cases {
            assert_eq!(
                parse_script(text).unwrap_err().to_string(),
                message,
                "{text}"
            );
        }
        let err = parse_script("arm;\n\nstop; wait infs").unwrap_err();
        assert_eq!((err.step, err.line, err.text.as_str()), (3, 3, "wait infs"));
        assert_eq!(err.error, StepError::BadWaitTarget("infs".into()));
    }

    /// The bench side of a runner test: a vehicle that acks each command 20 ms after it
    /// arrives and follows a mode timeline set by the test.
    struct Bench {
        now_us: u64,
        operator: Operator,
        runner: ScriptRunner,
        telemetry: Telemetry,
        nav: NavState,
        sent: Vec<(u64, OperatorCommand)>,
        ack_after_us: Option<u64>,
        accept: bool,
    }

    impl Bench {
        fn new(script: &str, config: RunnerConfig) -> Self {
            Self {
                now_us: 0,
                operator: Operator::new(OperatorConfig::default()),
                runner: ScriptRunner::new(parse_script(script).unwrap(), config),
                telemetry: telemetry(0, FlightMode::Disarmed),
                nav: NavState::Hover,
                sent: Vec::new(),
                ack_after_us: Some(20_000),
                accept: true,
            }
        }

        /// Advances 10 ms and runs one cycle, as the node would.
        fn step(&mut self) -> Result<RunnerOutput, ScriptFailure> {
            self.now_us += 10_000;
            let now = SimTime::from_micros(self.now_us);
            self.telemetry.t_us = now;
            if let (Some(after), Some((at, c))) = (self.ack_after_us, self.sent.last())
                && self.now_us >= at + after
            {
                self.telemetry = with_ack(self.telemetry.clone(), c.seq, self.accept, "nope");
            }
            for e in self.operator.on_telemetry(&self.telemetry) {
                self.runner.on_event(&e);
            }
            for a in self.operator.poll(now) {
                self.runner.on_action(&a);
            }
            let out = self.runner.next(now, Some(&self.telemetry), self.nav)?;
            if let Some(command) = out.issue {
                let result = self.operator.issue(command, now, Some(&self.telemetry));
                self.runner.issued(&result);
                if let Ok(c) = result {
                    self.sent.push((self.now_us, c));
                }
            }
            Ok(out)
        }

        fn set_mode(&mut self, mode: FlightMode) {
            self.telemetry.mode = mode;
            self.telemetry.armed = mode != FlightMode::Disarmed;
        }

        fn issued_at(&self, now_us: u64) -> Option<Command> {
            self.sent
                .iter()
                .find(|(t, _)| *t == now_us)
                .map(|(_, c)| c.command)
        }
    }

    fn step_text(runner: &ScriptRunner) -> Option<String> {
        runner.current().map(|(n, s)| format!("{n} {s}"))
    }

    #[test]
    fn the_runner_plays_a_run_on_a_telemetry_timeline() {
        use FlightMode::*;
        let mut b = Bench::new(EXAMPLE, RunnerConfig::default());
        // 10 ms: arm goes out.
        let out = b.step().unwrap();
        assert_eq!(out.issue, Some(Command::Arm));
        assert_eq!(b.sent[0].1.seq, 1);
        // 20 ms: no ack yet.
        assert_eq!(b.step().unwrap().issue, None);
        // 30 ms: the ack arrives with the vehicle armed; take_off goes out at once.
        b.set_mode(Armed);
        assert_eq!(
            b.step().unwrap().issue,
            Some(Command::TakeOff { altitude_m: 1.0 })
        );
        assert_eq!(b.sent[1].1.seq, 2);
        // 60 ms: ack of take_off, climbing: waiting for hover.
        b.set_mode(TakingOff);
        for _ in 0..3 {
            assert_eq!(b.step().unwrap().issue, None);
        }
        assert_eq!(step_text(&b.runner).as_deref(), Some("3 wait hovering"));
        for _ in 0..100 {
            assert_eq!(b.step().unwrap().issue, None);
        }
        // 1070 ms: hovering; start goes out.
        b.set_mode(Hovering);
        assert_eq!(b.step().unwrap().issue, Some(Command::Start));
        assert_eq!(b.now_us, 1_070_000);
        // 1090 ms: start acked; the 20 s wait begins.
        b.set_mode(Displacement);
        b.step().unwrap();
        b.step().unwrap();
        assert_eq!(step_text(&b.runner).as_deref(), Some("5 wait 20s"));
        while b.now_us < 21_080_000 {
            assert_eq!(b.step().unwrap().issue, None, "at {} us", b.now_us);
        }
        // 21 090 ms: 20 s after the wait began, stop goes out.
        assert_eq!(b.step().unwrap().issue, Some(Command::Stop));
        assert_eq!(b.issued_at(21_090_000), Some(Command::Stop));
        b.set_mode(Landing);
        for _ in 0..50 {
            assert!(!b.step().unwrap().done);
        }
        b.set_mode(Disarmed);
        assert!(b.step().unwrap().done);
        assert!(b.runner.current().is_none());
        assert!(b.step().unwrap().done);
        let commands: Vec<(u64, Command)> =
            b.sent.iter().map(|(_, c)| (c.seq, c.command)).collect();
        assert_eq!(
            commands,
            vec![
                (1, Command::Arm),
                (2, Command::TakeOff { altitude_m: 1.0 }),
                (3, Command::Start),
                (4, Command::Stop)
            ]
        );
    }

    #[test]
    fn a_mode_wait_times_out() {
        let config = RunnerConfig {
            wait_timeout_ms: NonZeroU64::new(100).unwrap(),
        };
        let mut b = Bench::new("arm; wait hovering", config);
        b.step().unwrap();
        b.set_mode(FlightMode::Armed);
        // 30 ms: acked; the wait begins. 130 ms: timed out.
        while b.now_us < 120_000 {
            assert_eq!(
                b.step().unwrap(),
                RunnerOutput {
                    issue: None,
                    done: false
                }
            );
        }
        let failure = b.step().unwrap_err();
        assert_eq!(
            failure.to_string(),
            "script failed at step 2 `wait hovering`: no hovering within 100 ms (last seen: armed)"
        );
        assert_eq!(b.step().unwrap_err(), failure);
    }

    #[test]
    fn a_timed_wait_outlasts_the_mode_timeout() {
        let config = RunnerConfig {
            wait_timeout_ms: NonZeroU64::new(100).unwrap(),
        };
        let mut b = Bench::new("wait 1s", config);
        // Begun at 10 ms, over at 1010 ms.
        for _ in 0..100 {
            assert!(!b.step().unwrap().done);
        }
        assert!(b.step().unwrap().done);
    }

    #[test]
    fn a_refusal_by_the_operator_fails_the_script() {
        let mut b = Bench::new("start", RunnerConfig::default());
        assert_eq!(b.step().unwrap().issue, Some(Command::Start));
        let failure = b.step().unwrap_err();
        assert_eq!(
            failure.to_string(),
            "script failed at step 1 `start`: not sent: start refused while disarmed: wait for hovering"
        );
        assert!(b.sent.is_empty());
    }

    #[test]
    fn a_refusal_by_the_vehicle_fails_the_script() {
        let mut b = Bench::new("arm; stop", RunnerConfig::default());
        b.accept = false;
        b.step().unwrap();
        b.step().unwrap();
        let failure = b.step().unwrap_err();
        assert_eq!(
            failure.reason,
            FailureReason::Rejected {
                seq: 1,
                reason: "nope".into()
            }
        );
        assert_eq!(
            failure.to_string(),
            "script failed at step 1 `arm`: the vehicle refused command #1: nope"
        );
    }

    #[test]
    fn a_command_never_acknowledged_fails_the_script() {
        let mut b = Bench::new("arm", RunnerConfig::default());
        b.ack_after_us = None;
        // Sent at 10 ms; resent at 510, 1010, 1510 ms; given up at 2010 ms.
        while b.now_us < 2_000_000 {
            b.step().unwrap();
        }
        let failure = b.step().unwrap_err();
        assert_eq!(failure.reason, FailureReason::NoAck { seq: 1 });
        assert_eq!(b.now_us, 2_010_000);
    }

    #[test]
    fn stale_notifications_are_ignored() {
        let mut runner = ScriptRunner::new(parse_script("arm").unwrap(), RunnerConfig::default());
        let now = SimTime::ZERO;
        let tel = telemetry(0, FlightMode::Disarmed);
        // Nothing handed out yet: a report of an issue changes nothing.
        runner.issued(&Err(Refusal::NoTelemetry));
        assert_eq!(
            runner.next(now, Some(&tel), NavState::Hover).unwrap().issue,
            Some(Command::Arm)
        );
        let sent = OperatorCommand {
            seq: 7,
            t_us: now,
            command: Command::Arm,
        };
        runner.issued(&Ok(sent));
        let other = OperatorEvent::Acknowledged {
            seq: 6,
            accepted: false,
            reason: String::new(),
        };
        runner.on_event(&other);
        runner.on_action(&OperatorAction::Failed {
            seq: 6,
            command: Command::Arm,
        });
        runner.on_action(&OperatorAction::Resend(sent));
        assert_eq!(
            runner.next(now, Some(&tel), NavState::Hover).unwrap(),
            RunnerOutput {
                issue: None,
                done: false
            }
        );
        runner.on_event(&OperatorEvent::Acknowledged {
            seq: 7,
            accepted: true,
            reason: String::new(),
        });
        assert!(runner.next(now, Some(&tel), NavState::Hover).unwrap().done);
    }

    #[test]
    fn the_runner_config_has_defaults() {
        let config: RunnerConfig = toml::from_str("").unwrap();
        assert_eq!(config.wait_timeout_ms.get(), 60_000);
        assert!(toml::from_str::<RunnerConfig>("wait_timeout_ms = 0").is_err());
    }
}
