//! The ESC chain's delay: a command the vehicle computes from IMU sample k drives the rotors
//! from sample k + d on.
//!
//! Why a delay at all. A flight controller writes its command after it has read sample k and
//! run its loops; the ESC takes a new command once per update period (2.5 ms for 400 Hz PWM,
//! the usual rate of DroneCAN `esc.RawCommand` streams; 2 ms at 500 Hz) and then sets its
//! output. With the IMU at 500 Hz the command of sample k reaches the rotors about one IMU
//! period after the sample: d = 1, the default. The rotors' own lag is the plant's motor time
//! constant, on top. d = 0 (the command held from sample k itself, as if computed and applied
//! in no time) stays available to compare, with the ideal CAN bus: on the simulated bus a
//! command drives the rotors from no earlier than the sample after the bus carried it
//! ([`ActuationDelay::push_reached`], `crate::can_bus`).
//!
//! In lockstep the delay is also what lets the bench integrate and render while the vehicle
//! computes: with d ≥ 1 the bench needs the answer to sample k only before it integrates past
//! sample k + 1.
//!
//! In real time the bench computes each sample before its wall deadline and sends it at the
//! deadline; the answer to sample k is the last command heard before the deadline of sample
//! k + 1, so it drives the rotors from sample k + 1 at the earliest: there d = 0 is d = 1
//! (a command cannot act before the wall clock has brought it).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// The ESC chain, `[esc]` of the bench's TOML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EscConfig {
    /// IMU samples from the sample a command answers to the first it drives the rotors
    /// over. Default 1.
    pub actuation_delay_samples: u32,
}

impl Default for EscConfig {
    fn default() -> Self {
        Self {
            actuation_delay_samples: 1,
        }
    }
}

/// The commands on their way to the rotors, by the sample they answer.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuationDelay {
    delay_samples: u64,
    /// Commands by the first sample they drive, oldest first; the first is the one in force.
    line: VecDeque<(u64, [i16; 4])>,
}

impl ActuationDelay {
    /// A chain of `delay_samples`, the rotors off until the first command arrives.
    pub fn new(delay_samples: u32) -> Self {
        Self {
            delay_samples: u64::from(delay_samples),
            line: VecDeque::from([(0, [0; 4])]),
        }
    }

    /// The delay, in samples.
    pub fn delay_samples(&self) -> u64 {
        self.delay_samples
    }

    /// The vehicle's command answering sample `sample` (samples in increasing order): it
    /// drives the rotors from sample `sample` + d.
    pub fn push(&mut self, sample: u64, command: [i16; 4]) {
        self.push_from(sample + self.delay_samples, command);
    }

    /// The vehicle's command answering sample `sample`, which reached the ESCs in time for
    /// sample `reached` (a CAN bus's delay): it drives the rotors from the later of
    /// `reached` and `sample` + d, and never before the command ahead of it.
    pub fn push_reached(&mut self, sample: u64, reached: u64, command: [i16; 4]) {
        self.push_from(reached.max(sample + self.delay_samples), command);
    }

    fn push_from(&mut self, from: u64, command: [i16; 4]) {
        let last = self.line.back().map_or(0, |&(f, _)| f);
        self.line.push_back((from.max(last), command));
    }

    /// The command that drives the rotors from sample `sample` to the next: the latest one
    /// due by then, or the last one before it.
    pub fn command_at(&mut self, sample: u64) -> [i16; 4] {
        while let Some(&(from, _)) = self.line.get(1) {
            if from > sample {
                break;
            }
            self.line.pop_front();
        }
        self.line.front().map_or([0; 4], |(_, c)| *c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_delay_a_command_drives_the_rotors_from_its_own_sample() {
        let mut esc = ActuationDelay::new(0);
        esc.push(0, [1; 4]);
        assert_eq!(esc.command_at(0), [1; 4]);
        esc.push(1, [2; 4]);
        assert_eq!(esc.command_at(1), [2; 4]);
    }

    #[test]
    fn with_one_sample_a_command_drives_them_from_the_next() {
        let mut esc = ActuationDelay::new(1);
        assert_eq!(esc.command_at(0), [0; 4], "off until the first command");
        esc.push(0, [1; 4]);
        assert_eq!(esc.command_at(1), [1; 4]);
        esc.push(1, [2; 4]);
        assert_eq!(esc.command_at(2), [2; 4]);
    }

    #[test]
    fn a_command_late_on_the_bus_drives_them_from_the_sample_it_reached() {
        let mut esc = ActuationDelay::new(1);
        esc.push_reached(0, 1, [1; 4]);
        assert_eq!(esc.command_at(1), [1; 4], "in time: from sample 0 + 1");
        // The answer to sample 1 reached the ESCs only by sample 3.
        esc.push_reached(1, 3, [2; 4]);
        assert_eq!(esc.command_at(2), [1; 4]);
        assert_eq!(esc.command_at(3), [2; 4]);
        // Early on the bus is no earlier than the chain's delay, nor than the one ahead.
        esc.push_reached(2, 0, [3; 4]);
        assert_eq!(esc.command_at(3), [3; 4]);
    }

    #[test]
    fn a_sample_without_an_answer_keeps_the_last_command() {
        // Real time: no command arrived in time for samples 2 and 3.
        let mut esc = ActuationDelay::new(2);
        esc.push(0, [1; 4]);
        esc.push(1, [2; 4]);
        assert_eq!(esc.command_at(2), [1; 4]);
        assert_eq!(esc.command_at(3), [2; 4]);
        assert_eq!(esc.command_at(4), [2; 4]);
        assert_eq!(esc.command_at(5), [2; 4]);
        esc.push(4, [5; 4]);
        assert_eq!(esc.command_at(5), [2; 4]);
        assert_eq!(esc.command_at(6), [5; 4]);
    }
}
