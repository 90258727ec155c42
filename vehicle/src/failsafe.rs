//! The IMU failsafe: an IMU that goes silent, or whose samples jump forward in time by more
//! than a bound, cuts the motors. Silence is seen by the node's watchdog (no message, so no
//! message time: the one place a wall clock counts); a jump is seen here, on the samples'
//! own timestamps.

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
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            imu_timeout_s: 0.5,
            max_imu_gap_s: 0.1,
        }
    }
}

impl FailsafeConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("failsafe", "imu_timeout_s", self.imu_timeout_s)?;
        positive("failsafe", "max_imu_gap_s", self.max_imu_gap_s)?;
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
