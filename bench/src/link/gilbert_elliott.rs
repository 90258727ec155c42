//! Burst losses: the Gilbert–Elliott two-state Markov chain, stepped once per message.
//!
//! The chain is Good or Bad. A message is lost with probability `loss_in_good` or
//! `loss_in_bad` according to the current state, then the state moves (Good → Bad with
//! `p_good_to_bad`, Bad → Good with `p_bad_to_good`). In the long run the chain is Bad for a
//! fraction `p_good_to_bad / (p_good_to_bad + p_bad_to_good)` of the messages, so the loss
//! rate is that times `loss_in_bad` plus the rest times `loss_in_good`, and a stay in Bad
//! lasts `1 / p_bad_to_good` messages on average. The chain starts Good.

use serde::{Deserialize, Serialize};

use super::config::{LinkConfigError, probability};

/// The parameters of the chain, all probabilities per message. The default never leaves Good
/// and, once there, loses everything in Bad (the classic Gilbert model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BurstConfig {
    /// Probability of moving Good → Bad after a message. Default 0.
    pub p_good_to_bad: f64,
    /// Probability of moving Bad → Good after a message. Default 1.
    pub p_bad_to_good: f64,
    /// Probability of losing a message in Bad. Default 1.
    pub loss_in_bad: f64,
    /// Probability of losing a message in Good. Default 0.
    pub loss_in_good: f64,
}

impl Default for BurstConfig {
    fn default() -> Self {
        Self {
            p_good_to_bad: 0.0,
            p_bad_to_good: 1.0,
            loss_in_bad: 1.0,
            loss_in_good: 0.0,
        }
    }
}

impl BurstConfig {
    /// Checks that every field is a probability; the error names the field.
    pub fn validate(&self) -> Result<(), LinkConfigError> {
        probability("p_good_to_bad", self.p_good_to_bad)?;
        probability("p_bad_to_good", self.p_bad_to_good)?;
        probability("loss_in_bad", self.loss_in_bad)?;
        probability("loss_in_good", self.loss_in_good)
    }

    /// The long-run fraction of messages lost by the chain alone.
    pub fn stationary_loss(&self) -> f64 {
        let leave = self.p_good_to_bad + self.p_bad_to_good;
        if leave == 0.0 {
            // Never moves: stays Good, where it starts.
            return self.loss_in_good;
        }
        let bad = self.p_good_to_bad / leave;
        bad * self.loss_in_bad + (1.0 - bad) * self.loss_in_good
    }
}

/// The chain's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct GilbertElliott {
    bad: bool,
}

impl GilbertElliott {
    /// One message: whether it is lost, given two uniform draws in [0, 1) (`u_loss` decides
    /// the loss in the current state, `u_move` the transition that follows).
    pub(super) fn step(&mut self, config: &BurstConfig, u_loss: f64, u_move: f64) -> bool {
        let (loss, leave) = if self.bad {
            (config.loss_in_bad, config.p_bad_to_good)
        } else {
            (config.loss_in_good, config.p_good_to_bad)
        };
        let lost = u_loss < loss;
        if u_move < leave {
            self.bad = !self.bad;
        }
        lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stationary_loss_formula() {
        let c = BurstConfig {
            p_good_to_bad: 0.01,
            p_bad_to_good: 0.09,
            loss_in_bad: 0.5,
            loss_in_good: 0.1,
        };
        assert!((c.stationary_loss() - (0.1 * 0.5 + 0.9 * 0.1)).abs() < 1e-12);
        let frozen = BurstConfig {
            p_bad_to_good: 0.0,
            loss_in_good: 0.2,
            ..BurstConfig::default()
        };
        assert_eq!(frozen.stationary_loss(), 0.2);
        assert_eq!(BurstConfig::default().stationary_loss(), 0.0);
    }

    #[test]
    fn loses_by_the_current_state_then_moves() {
        let c = BurstConfig {
            p_good_to_bad: 0.5,
            p_bad_to_good: 0.5,
            ..BurstConfig::default()
        };
        let mut chain = GilbertElliott::default();
        // Good: kept, then moves (0.2 < 0.5) to Bad.
        assert!(!chain.step(&c, 0.0, 0.2));
        // Bad: lost, stays (0.7 ≥ 0.5).
        assert!(chain.step(&c, 0.99, 0.7));
        // Bad: lost, moves back to Good.
        assert!(chain.step(&c, 0.99, 0.1));
        assert!(!chain.step(&c, 0.0, 0.9));
    }
}
