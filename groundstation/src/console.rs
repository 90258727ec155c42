//! The interactive prompt: one typed line into a [`ConsoleInput`], with the script's words
//! (case-insensitive). `kill` cuts the motors in flight, so it asks for confirmation:
//! `kill` alone gives [`ConsoleInput::ConfirmKill`], `kill!` or `kill yes` kills.

use protocol::link::gcs_to_vehicle::Command;
use thiserror::Error;

use crate::script::{CommandError, no_more, parse_command};

/// The commands, for `help`.
pub const HELP: &str = "\
commands:
  arm              arm the motors (on the ground)
  take_off [ALT]   climb to ALT m (default 1.0) and hover; also `takeoff`
  start            begin the displacement (from hovering)
  stop             hover, descend, land and disarm
  kill!            motors off at once, even in flight; also `kill yes`
  status           the vehicle's state and the command awaiting its ack
  help             this list
  quit             leave the ground station";

/// What to show after a bare `kill`.
pub const CONFIRM_KILL: &str =
    "kill stops the motors at once, even in flight: type `kill!` or `kill yes` to confirm";

/// What the operator asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConsoleInput {
    /// An empty line: nothing to do.
    Empty,
    /// A command for the vehicle.
    Command(Command),
    /// `kill` without confirmation: show [`CONFIRM_KILL`].
    ConfirmKill,
    /// Show [`HELP`].
    Help,
    /// Show the status line.
    Status,
    /// Leave.
    Quit,
}

/// A line that is not a command; the message says what would be.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ConsoleError {
    /// A command with bad arguments.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// A word that is no command.
    #[error("unknown command `{0}`: type `help` for the list")]
    Unknown(String),
    /// `wait`, which only scripts can do.
    #[error("`wait` works only in scripts; type `help` for the commands")]
    Wait,
    /// `kill` followed by something other than `yes`.
    #[error("type `kill!` or `kill yes` to kill, not `kill {0}`")]
    BadKill(String),
}

/// Parses one line typed at the prompt.
pub fn parse_line(line: &str) -> Result<ConsoleInput, ConsoleError> {
    let lower = line.trim().to_ascii_lowercase();
    let words: Vec<&str> = lower.split_whitespace().collect();
    let Some((&word, args)) = words.split_first() else {
        return Ok(ConsoleInput::Empty);
    };
    let input = match word {
        "kill" => {
            return match args {
                [] => Ok(ConsoleInput::ConfirmKill),
                ["yes"] => Ok(ConsoleInput::Command(Command::Kill)),
                _ => Err(ConsoleError::BadKill(args.join(" "))),
            };
        }
        "kill!" => ConsoleInput::Command(Command::Kill),
        "help" | "?" => ConsoleInput::Help,
        "status" => ConsoleInput::Status,
        "quit" | "exit" => ConsoleInput::Quit,
        "wait" => return Err(ConsoleError::Wait),
        _ => {
            return parse_command(word, args)?
                .map(ConsoleInput::Command)
                .ok_or_else(|| ConsoleError::Unknown(word.to_owned()));
        }
    };
    no_more(word, args)?;
    Ok(input)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_with_the_script_words() {
        let cases = [
            ("arm", ConsoleInput::Command(Command::Arm)),
            ("  ARM  ", ConsoleInput::Command(Command::Arm)),
            (
                "take_off",
                ConsoleInput::Command(Command::TakeOff { altitude_m: 1.0 }),
            ),
            (
                "takeoff 2.5",
                ConsoleInput::Command(Command::TakeOff { altitude_m: 2.5 }),
            ),
            ("start", ConsoleInput::Command(Command::Start)),
            ("stop", ConsoleInput::Command(Command::Stop)),
            ("help", ConsoleInput::Help),
            ("?", ConsoleInput::Help),
            ("status", ConsoleInput::Status),
            ("quit", ConsoleInput::Quit),
            ("exit", ConsoleInput::Quit),
            ("", ConsoleInput::Empty),
            ("   ", ConsoleInput::Empty),
        ];
        for (line, input) in cases {
            assert_eq!(parse_line(line), Ok(input), "{line:?}");
        }
    }

    #[test]
    fn kill_needs_confirmation() {
        assert_eq!(parse_line("kill"), Ok(ConsoleInput::ConfirmKill));
        assert_eq!(
            parse_line("kill!"),
            Ok(ConsoleInput::Command(Command::Kill))
        );
        assert_eq!(
            parse_line("Kill Yes"),
            Ok(ConsoleInput::Command(Command::Kill))
        );
        assert_eq!(
            parse_line("kill no").unwrap_err().to_string(),
            "type `kill!` or `kill yes` to kill, not `kill no`"
        );
        assert_eq!(
            parse_line("kill! now").unwrap_err().to_string(),
            "unexpected `now` after `kill!`"
        );
    }

    #[test]
    fn errors_say_what_would_work() {
        let cases = [
            ("jump", "unknown command `jump`: type `help` for the list"),
            (
                "wait hover",
                "`wait` works only in scripts; type `help` for the commands",
            ),
            (
                "take_off x",
                "take-off altitude `x` is not a positive number of metres",
            ),
            (
                "take_off 0",
                "take-off altitude `0` is not a positive number of metres",
            ),
            ("take_off 1 2", "unexpected `2` after `take_off`"),
            ("start now", "unexpected `now` after `start`"),
            ("help me", "unexpected `me` after `help`"),
        ];
        for (line, message) in cases {
            assert_eq!(
                parse_line(line).unwrap_err().to_string(),
                message,
                "{line:?}"
            );
        }
    }

    #[test]
    fn help_lists_every_command() {
        for word in [
            "arm", "take_off", "start", "stop", "kill!", "status", "help", "quit",
        ] {
            assert!(HELP.contains(word), "{word}");
        }
    }
}
