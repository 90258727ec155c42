//! The failsafes' bounds and watches.
//!
//! IMU: an IMU that goes silent, or whose samples jump forward in time by more than a bound,
//! cuts the motors. Silence is seen by the node's watchdog (no message, so no message time:
//! the one place a wall clock counts); a jump is seen here, on the samples' own timestamps.
//!
//! Link: once the ground station has been heard, no valid uplink message for
//! `link_hover_after_s` of vehicle time while flying → hover in place; none for
//! `link_land_after_s` → land and disarm. A valid message again → hover and wait.
//!
//! Guidance: a ground station that is heard but sends no flow (its vision stalled, its
//! cameras gone, a client that only commands) leaves the speed loop with nothing to hold
//! position on: the vehicle levels and drifts. Once a flow has been held, none fresh for
//! `guidance_hover_after_s` while hovering or in displacement → hover (the displacement
//! ends); none for `guidance_land_after_s` → land. A fresh flow again → hover and wait.
//! The silence is counted from the later of the last flow's capture and the uplink's
//! return after a loss (the link failsafe has the loss itself).
//!
//! Each of the two is a [`SilenceWatch`]: armed once something was heard, a hover bound,
//! then a landing bound.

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
    /// No fresh flow from the ground station, hovering or in displacement, for this long:
    /// hover, s.
    pub guidance_hover_after_s: f64,
    /// For this long: land, s.
    pub guidance_land_after_s: f64,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            imu_timeout_s: 0.5,
            max_imu_gap_s: 0.1,
            link_hover_after_s: 1.0,
            link_land_after_s: 5.0,
            max_command_age_s: 3.0,
            guidance_hover_after_s: 2.0,
            guidance_land_after_s: 10.0,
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
        positive(
            "failsafe",
            "guidance_hover_after_s",
            self.guidance_hover_after_s,
        )?;
        positive(
            "failsafe",
            "guidance_land_after_s",
            self.guidance_land_after_s,
        )?;
        later(
            "link_land_after_s",
            self.link_land_after_s,
            self.link_hover_after_s,
        )?;
        later(
            "guidance_land_after_s",
            self.guidance_land_after_s,
            self.guidance_hover_after_s,
        )
    }
}

/// A landing bound must come after its hover bound.
fn later(field: &str, land_s: f64, hover_s: f64) -> Result<(), ConfigError> {
    if land_s <= hover_s {
        return Err(ConfigError::OutOfRange {
            section: "failsafe",
            field: field.into(),
            value: land_s,
            min: hover_s,
            max: f64::INFINITY,
        });
    }
    Ok(())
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

/// A silence as a watch sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    /// Nothing heard yet: the watch is not armed.
    Unarmed,
    /// Heard recently.
    Alive,
    /// Silent past the first bound.
    LostHover,
    /// Silent past the second bound.
    LostLand,
}

impl Silence {
    /// Past either bound.
    pub fn lost(self) -> bool {
        matches!(self, Self::LostHover | Self::LostLand)
    }
}

/// What a watch asks for at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SilenceAction {
    /// Hover in place.
    Hover,
    /// Land and disarm.
    Land,
    /// Heard again: hover and wait for the operator.
    Recovered,
}

/// Watches a silence on the vehicle's clock against a hover bound and a landing bound: the
/// uplink's (since the last valid message) and the guidance's (since the last fresh flow).
#[derive(Debug, Clone)]
pub struct SilenceWatch {
    hover_after_us: u64,
    land_after_us: u64,
    state: Silence,
}

impl SilenceWatch {
    /// The link watch, with the configured bounds.
    pub fn link(config: &FailsafeConfig) -> Self {
        Self::new(config.link_hover_after_s, config.link_land_after_s)
    }

    /// The guidance watch, with the configured bounds.
    pub fn guidance(config: &FailsafeConfig) -> Self {
        Self::new(config.guidance_hover_after_s, config.guidance_land_after_s)
    }

    fn new(hover_after_s: f64, land_after_s: f64) -> Self {
        Self {
            hover_after_us: (hover_after_s * 1e6) as u64,
            land_after_us: (land_after_s * 1e6) as u64,
            state: Silence::Unarmed,
        }
    }

    /// The state.
    pub fn state(&self) -> Silence {
        self.state
    }

    /// Checks at `t` the silence since `heard` (`None`: nothing yet, unarmed), passing a
    /// bound only while `watching`; an action when the state changes.
    pub fn check(
        &mut self,
        t: SimTime,
        heard: Option<SimTime>,
        watching: bool,
    ) -> Option<SilenceAction> {
        let since = heard?;
        let silent_us = t.as_micros().saturating_sub(since.as_micros());
        let was = self.state;
        match was {
            _ if silent_us <= self.hover_after_us => {
                self.state = Silence::Alive;
                was.lost().then_some(SilenceAction::Recovered)
            }
            Silence::Unarmed | Silence::Alive if watching => {
                self.state = Silence::LostHover;
                Some(SilenceAction::Hover)
            }
            Silence::LostHover if watching && silent_us > self.land_after_us => {
                self.state = Silence::LostLand;
                Some(SilenceAction::Land)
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
    fn link_silence_hovers_then_lands_and_recovers() {
        let mut w = SilenceWatch::link(&FailsafeConfig::default());
        let t = SimTime::from_micros;
        // Never heard: nothing happens however long the silence.
        assert_eq!(w.check(t(60_000_000), None, true), None);
        let heard = Some(t(60_000_000));
        assert_eq!(w.check(t(60_000_000), heard, true), None);
        assert_eq!(w.check(t(60_900_000), heard, true), None);
        assert_eq!(
            w.check(t(61_000_001), heard, true),
            Some(SilenceAction::Hover)
        );
        assert_eq!(w.check(t(62_000_000), heard, true), None);
        assert_eq!(
            w.check(t(65_000_001), heard, true),
            Some(SilenceAction::Land)
        );
        assert_eq!(w.state(), Silence::LostLand);
        let again = Some(t(66_000_000));
        assert_eq!(
            w.check(t(66_000_000), again, true),
            Some(SilenceAction::Recovered)
        );
        assert_eq!(w.state(), Silence::Alive);
    }

    #[test]
    fn no_fresh_flow_hovers_then_lands_and_recovers() {
        let mut w = SilenceWatch::guidance(&FailsafeConfig::default());
        let t = SimTime::from_micros;
        // No flow held yet: nothing, however long.
        assert_eq!(w.check(t(60_000_000), None, true), None);
        assert_eq!(w.state(), Silence::Unarmed);
        // A flow captured at 60 s: fresh for 2 s.
        let flow = Some(t(60_000_000));
        assert_eq!(w.check(t(62_000_000), flow, true), None);
        assert_eq!(w.state(), Silence::Alive);
        // Past 2 s but not watching (landing, taking off, the link lost): nothing yet.
        assert_eq!(w.check(t(62_000_001), flow, false), None);
        assert_eq!(
            w.check(t(62_500_000), flow, true),
            Some(SilenceAction::Hover)
        );
        assert_eq!(w.check(t(65_000_000), flow, true), None);
        assert_eq!(
            w.check(t(70_000_001), flow, true),
            Some(SilenceAction::Land)
        );
        assert_eq!(w.state(), Silence::LostLand);
        assert_eq!(w.check(t(80_000_000), flow, true), None);
        // A fresh flow again.
        assert_eq!(
            w.check(t(80_000_000), Some(t(79_950_000)), true),
            Some(SilenceAction::Recovered)
        );
        assert_eq!(w.state(), Silence::Alive);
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
        let c = FailsafeConfig {
            guidance_land_after_s: 1.0,
            ..Default::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("guidance_land_after_s")
        );
    }
}
