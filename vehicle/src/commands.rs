//! The gate operator commands pass before they act: a command is applied once, however often
//! it is resent; a resend is acknowledged again; an older sequence number (a replay), a
//! command stamped too long ago (out of date) or as far ahead of the vehicle's clock (a
//! stamp no ground station on this clock makes, which would never go out of date) is
//! refused.

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::OperatorCommand;
use protocol::link::vehicle_to_gcs::CommandAck;

/// What to do with a command.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// A new command: apply it, then record its ack with [`CommandGate::acked`].
    Apply,
    /// The last command again (a resend): do not apply it twice; this is its ack.
    Resent(CommandAck),
    /// Refused without acting; counted as rejected.
    Refused(String),
}

/// The sequence numbers seen and the last ack given.
#[derive(Debug, Clone, Default)]
pub struct CommandGate {
    last_ack: Option<CommandAck>,
}

impl CommandGate {
    /// Judges a command received at vehicle time `now`.
    pub fn judge(&self, command: &OperatorCommand, now: SimTime, max_age_s: f64) -> Verdict {
        if let Some(last) = &self.last_ack {
            if command.seq == last.seq {
                return Verdict::Resent(last.clone());
            }
            if command.seq < last.seq {
                return Verdict::Refused(format!(
                    "command {} replays an old sequence number (last was {})",
                    command.seq, last.seq
                ));
            }
        }
        let ahead_s = command.t_us.saturating_since(now).as_secs_f64();
        if ahead_s > max_age_s {
            return Verdict::Refused(format!(
                "command {} is stamped {ahead_s:.2} s ahead of the vehicle's clock",
                command.seq
            ));
        }
        let age_s = now.saturating_since(command.t_us).as_secs_f64();
        if age_s > max_age_s {
            return Verdict::Refused(format!(
                "command {} is out of date: issued {age_s:.2} s ago",
                command.seq
            ));
        }
        Verdict::Apply
    }

    /// Records the ack of an applied command.
    pub fn acked(&mut self, ack: CommandAck) {
        self.last_ack = Some(ack);
    }

    /// The last ack, for telemetry.
    pub fn last_ack(&self) -> Option<&CommandAck> {
        self.last_ack.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::link::gcs_to_vehicle::Command;

    fn cmd(seq: u64, t_us: u64) -> OperatorCommand {
        OperatorCommand {
            seq,
            t_us: SimTime::from_micros(t_us),
            command: Command::Start,
        }
    }

    #[test]
    fn new_resent_replayed_and_stale_commands() {
        let mut gate = CommandGate::default();
        let now = SimTime::from_micros(10_000_000);
        assert_eq!(gate.judge(&cmd(1, 9_900_000), now, 2.0), Verdict::Apply);
        let ack = CommandAck {
            seq: 1,
            accepted: true,
            reason: String::new(),
        };
        gate.acked(ack.clone());
        assert_eq!(
            gate.judge(&cmd(1, 9_900_000), now, 2.0),
            Verdict::Resent(ack)
        );
        assert!(
            matches!(gate.judge(&cmd(0, 9_990_000), now, 2.0), Verdict::Refused(r) if r.contains("replays"))
        );
        assert!(
            matches!(gate.judge(&cmd(2, 5_000_000), now, 2.0), Verdict::Refused(r) if r.contains("out of date"))
        );
        assert_eq!(gate.judge(&cmd(2, 9_000_000), now, 2.0), Verdict::Apply);
        // A little ahead (clocks read at different steps) is fine; far ahead is not.
        assert_eq!(gate.judge(&cmd(2, 10_500_000), now, 2.0), Verdict::Apply);
        assert!(
            matches!(gate.judge(&cmd(2, 12_500_000), now, 2.0), Verdict::Refused(r) if r.contains("ahead"))
        );
    }
}
