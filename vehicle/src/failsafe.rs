//! The failsafes' bounds and watches.
//!
//! IMU: an IMU that goes silent, or whose samples jump forward in time by more than a bound,
//! cuts the motors. Silence is seen by the node's watchdog (no message, so no message time:
//! the one place a wall clock counts); a jump is seen here, on the samples' own timestamps.
//!
//! Link: once the ground station has been heard, no valid uplink message for
//! `link_hover_after_s` of vehicle time while flying → hover in place; none for
//! `link_land_after_s` → land and disarm. A valid message again → hover and wait.

use protocol::SimTime;
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, positive};

/// The `[failsafe]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FailsafeConfig {
    /// Wall time without an IMU sample, while flying, after which the motors are cut, s.
    pub imu_timeout_s: f64,
    /// Largest jump between two IMU timestamps that is not a lost IMU, s.
    pub max_imu_gap_s: f64,
    /// Uplink silence, while flying, after which the vehicle hovers, s.
    pub link_hover_after_s: f64,
    /// Uplink silence after which it lands and disarms, s.
    pub link_land_after_s: f64,
    /// An operator command older than this (by its own stamp) is out of date, s.
    pub max_command_age_s: f64,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            imu_timeout_s: 0.5,
            max_imu_gap_s: 0.1,
            link_hover_after_s: 1.0,
            link_land_after_s: 5.0,
            max_command_age_s: 3.0,
        }
    }
}

impl FailsafeConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("failsafe", "imu_timeout_s", self.imu_timeout_s)?;
        positive("failsafe", "max_imu_gap_s", self.max_imu_gap_s)?;
        positive("failsafe", "link_hover_after_s", self.link_hover_after_s)?;
        positive("failsafe", "link_land_after_s", self.link_land_after_s)?;
        positive("failsafe", "max_command_age_s", self.max_command_age_s)?;
        if self.link_land_after_s <= self.link_hover_after_s {
            return Err(ConfigError::OutOfRange {
                section: "failsafe",
                field: "link_land_after_s".into(),
                value: self.link_land_after_s,
                min: self.link_hover_after_s,
                max: f64::INFINITY,
            });
        }
        Ok(())
    }
}

/// Watches the IMU's timestamps for gaps.
#[derive(Debug, Clone)]
pub struct ImuGapWatch {
    max_gap_us: u64,
    last: Option<SimTime>,
}

impl ImuGapWatch {
    /// A watch with the configured bound.
    pub fn new(config: &FailsafeConfig) -> Self {
        Self {
            max_gap_us: (config.max_imu_gap_s * 1e6) as u64,
            last: None,
        }
    }

    /// Records a sample at `t`; returns the gap, µs, when it exceeds the bound.
    pub fn sample(&mut self, t: SimTime) -> Option<u64> {
        let gap = self
            .last
            .map(|last| t.as_micros().saturating_sub(last.as_micros()));
        self.last = Some(t);
        gap.filter(|&g| g > self.max_gap_us)
    }
}

/// The state of the uplink as the link failsafe sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No ground station heard yet: the failsafe is not armed.
    Unheard,
    /// Heard recently.
    Alive,
    /// Silent past the first bound.
    LostHover,
    /// Silent past the second bound.
    LostLand,
}

/// What the link watch asks for at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkAction {
    /// Hover in place.
    Hover,
    /// Land and disarm.
    Land,
    /// The link is back: hover and wait for the operator.
    Recovered,
}

/// Watches the uplink on the vehicle's clock.
#[derive(Debug, Clone)]
pub struct LinkLossWatch {
    hover_after_us: u64,
    land_after_us: u64,
    last_heard: Option<SimTime>,
    state: LinkState,
}

impl LinkLossWatch {
    /// A watch with the configured bounds.
    pub fn new(config: &FailsafeConfig) -> Self {
        Self {
            hover_after_us: (config.link_hover_after_s * 1e6) as u64,
            land_after_us: (config.link_land_after_s * 1e6) as u64,
            last_heard: None,
            state: LinkState::Unheard,
        }
    }

    /// The state.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// A valid uplink message was applied at `t`.
    pub fn heard(&mut self, t: SimTime) -> Option<LinkAction> {
        self.last_heard = Some(t);
        let was = self.state;
        self.state = LinkState::Alive;
        matches!(was, LinkState::LostHover | LinkState::LostLand).then_some(LinkAction::Recovered)
    }

    /// Checks the silence at `t`; returns an action when the state changes.
    pub fn check(&mut self, t: SimTime) -> Option<LinkAction> {
        let last = self.last_heard?;
        let silent_us = t.as_micros().saturating_sub(last.as_micros());
        match self.state {
            LinkState::Alive if silent_us > self.hover_after_us => {
                self.state = LinkState::LostHover;
                Some(LinkAction::Hover)
            }
            LinkState::LostHover if silent_us > self.land_after_us => {
                self.state = LinkState::LostLand;
                Some(LinkAction::Land)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jump_beyond_the_bound_is_reported() {
        let mut w = ImuGapWatch::new(&FailsafeConfig::default());
        assert_eq!(w.sample(SimTime::from_micros(0)), None);
        assert_eq!(w.sample(SimTime::from_micros(2_000)), None);
        assert_eq!(w.sample(SimTime::from_micros(100_000)), None);
        assert_eq!(w.sample(SimTime::from_micros(300_000)), Some(200_000));
    }

    #[test]
    fn link_loss_hovers_then_lands_and_recovers() {
        let mut w = LinkLossWatch::new(&FailsafeConfig::default());
        let t = SimTime::from_micros;
        // Never heard: nothing happens however long the silence.
        assert_eq!(w.check(t(60_000_000)), None);
        assert_eq!(w.heard(t(60_000_000)), None);
        assert_eq!(w.check(t(60_900_000)), None);
        assert_eq!(w.check(t(61_000_001)), Some(LinkAction::Hover));
        assert_eq!(w.check(t(62_000_000)), None);
        assert_eq!(w.check(t(65_000_001)), Some(LinkAction::Land));
        assert_eq!(w.state(), LinkState::LostLand);
        assert_eq!(w.heard(t(66_000_000)), Some(LinkAction::Recovered));
        assert_eq!(w.state(), LinkState::Alive);
    }

    #[test]
    fn bad_bounds_name_the_field() {
        let c = FailsafeConfig {
            imu_timeout_s: 0.0,
            ..Default::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("imu_timeout_s")
        );
    }
}
