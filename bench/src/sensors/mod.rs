//! The simulated sensors: pure logic that turns the dynamics' truth into the DroneCAN
//! messages a real sensor would send, with seeded, deterministic noise.
//!
//! - [`imu`]: gyro and accelerometer → `RawImu`, white noise plus random-walk biases.
//! - [`range`]: the downward sonar over a flat floor → `RangeMeasurement`.
//!
//! The caller decides when to sample (each config carries its `rate_hz`) and passes the
//! simulation time in; nothing here reads a clock. Each sensor owns a ChaCha8 generator seeded
//! from a `u64`, so the same seed and inputs give the same messages bit for bit.

pub mod imu;
pub mod range;

pub use imu::{ImuConfig, ImuModel};
pub use range::{Beam, RangeConfig, RangeSensor};

use half::f16;
use thiserror::Error;

/// A sensor configuration that fails validation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A scalar parameter is out of its range.
    #[error("{name} must be {requirement}, not {value}")]
    Parameter {
        /// The field's name, with its unit.
        name: &'static str,
        /// What it must be.
        requirement: &'static str,
        /// What it was.
        value: f64,
    },
}

/// Checks that a field is finite and strictly positive.
fn positive(name: &'static str, value: f64) -> Result<(), SensorError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SensorError::Parameter {
            name,
            requirement: "positive and finite",
            value,
        })
    }
}

/// Checks that a field is finite and not negative.
fn non_negative(name: &'static str, value: f64) -> Result<(), SensorError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SensorError::Parameter {
            name,
            requirement: "zero or more and finite",
            value,
        })
    }
}

/// Rounds to the nearest float16, saturated at ±65504 as the DroneCAN encoder does, so a
/// message holds exactly what crosses the bus.
fn to_f16(value: f64) -> f32 {
    let max = f64::from(f16::MAX.to_f32());
    let saturated = if value.is_finite() {
        value.clamp(-max, max)
    } else {
        value
    };
    f16::from_f64(saturated).to_f32()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float16_rounding_saturates() {
        assert_eq!(to_f16(1.0), 1.0);
        assert_eq!(to_f16(1e6), 65504.0);
        assert_eq!(to_f16(-1e6), -65504.0);
        assert_eq!(to_f16(0.1), f16::from_f32(0.1).to_f32());
    }
}
