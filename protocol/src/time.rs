//! Simulation time: microseconds since the start of the run, owned by the bench and carried
//! by every message. Nothing that computes reads the wall clock; it reads these.

use std::ops::{Add, Sub};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// A point in simulation time, µs since the start of the run. Serialises as a plain integer.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct SimTime(u64);

impl schemars::JsonSchema for SimTime {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "SimTime".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "integer",
            "minimum": 0,
            "description": "simulation time, µs since the start of the run"
        })
    }
}

impl SimTime {
    /// The start of the run.
    pub const ZERO: Self = Self(0);

    /// From microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }

    /// From seconds, rounded to the microsecond; negative values clamp to zero.
    pub fn from_secs_f64(s: f64) -> Self {
        Self((s * 1e6).round().max(0.0) as u64)
    }

    /// Microseconds.
    pub const fn as_micros(self) -> u64 {
        self.0
    }

    /// Seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-6
    }

    /// The time elapsed since `earlier`, zero if `earlier` is later.
    pub fn saturating_since(self, earlier: SimTime) -> Duration {
        Duration::from_micros(self.0.saturating_sub(earlier.0))
    }
}

impl Add<Duration> for SimTime {
    type Output = SimTime;

    fn add(self, d: Duration) -> SimTime {
        SimTime(self.0.saturating_add(d.as_micros() as u64))
    }
}

impl Sub<Duration> for SimTime {
    type Output = SimTime;

    fn sub(self, d: Duration) -> SimTime {
        SimTime(self.0.saturating_sub(d.as_micros() as u64))
    }
}

impl std::fmt::Display for SimTime {
    /// Seconds with six decimals, e.g. `12.345678 s`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{:06} s", self.0 / 1_000_000, self.0 % 1_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_and_display() {
        let t = SimTime::from_secs_f64(1.5);
        assert_eq!(t.as_micros(), 1_500_000);
        assert_eq!((t + Duration::from_millis(2)).as_micros(), 1_502_000);
        assert_eq!((t - Duration::from_secs(9)), SimTime::ZERO);
        assert_eq!(
            t.saturating_since(SimTime::from_micros(500_000)),
            Duration::from_secs(1)
        );
        assert_eq!(SimTime::ZERO.saturating_since(t), Duration::ZERO);
        assert_eq!(t.to_string(), "1.500000 s");
        assert_eq!(serde_json::to_string(&t).unwrap(), "1500000");
        assert_eq!(SimTime::from_secs_f64(-1.0), SimTime::ZERO);
    }
}
