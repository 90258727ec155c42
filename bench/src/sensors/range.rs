//! The simulated downward range sensor: a beam along body +Z onto the flat floor at z = 0.
//!
//! The beam's length is `altitude / (cos φ · cos θ)` (the world-z component of body Z is
//! `cos φ cos θ`). Gaussian noise is added, then the noisy reading is classified: below
//! `min_range_m` reads TOO_CLOSE with `range = min_range_m`, above `max_range_m` (or a beam
//! tilted 90° or more, which never meets the floor) reads TOO_FAR with `range = max_range_m`,
//! otherwise VALID_RANGE with the noisy length. The cone's nearest echo is not modelled.

use protocol::SimTime;
use protocol::dronecan::msg::{CoarseOrientation, RangeMeasurement, Timestamp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::{SensorError, non_negative, positive, to_f16};

/// The range sensor's parameters; defaults are a small ultrasonic module over a lab floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeConfig {
    /// Measurement rate, Hz. Default 50.
    pub rate_hz: f64,
    /// 1σ of the additive Gaussian noise, m. Default 0.01.
    pub noise_sigma_m: f64,
    /// Shortest measurable range, m. Default 0.05.
    pub min_range_m: f64,
    /// Longest measurable range, m. Default 4.0.
    pub max_range_m: f64,
    /// Beam width, rad (reported, not modelled). Default 0.5.
    pub field_of_view_rad: f64,
    /// The `sensor_id` field of each message. Default 0.
    pub sensor_id: u8,
}

impl Default for RangeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            noise_sigma_m: 0.01,
            min_range_m: 0.05,
            max_range_m: 4.0,
            field_of_view_rad: 0.5,
            sensor_id: 0,
        }
    }
}

impl RangeConfig {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), SensorError> {
        positive("rate_hz", self.rate_hz)?;
        non_negative("noise_sigma_m", self.noise_sigma_m)?;
        non_negative("min_range_m", self.min_range_m)?;
        positive("max_range_m", self.max_range_m)?;
        if self.max_range_m <= self.min_range_m {
            return Err(SensorError::Parameter {
                name: "max_range_m",
                requirement: "greater than min_range_m",
                value: self.max_range_m,
            });
        }
        positive("field_of_view_rad", self.field_of_view_rad)
    }
}

/// The simulated range sensor: its configuration and noise generator.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeSensor {
    config: RangeConfig,
    rng: ChaCha8Rng,
}

impl RangeSensor {
    /// A validated sensor whose noise comes from `seed`.
    pub fn new(config: RangeConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        Ok(Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RangeConfig {
        &self.config
    }

    /// One reading at `t` from `altitude_m` above the floor with the body's roll and pitch.
    /// A non-finite input reads TOO_FAR. One noise draw is taken per call in every case, so
    /// the stream stays aligned whatever the geometry.
    pub fn measure(
        &mut self,
        t: SimTime,
        altitude_m: f64,
        roll_rad: f64,
        pitch_rad: f64,
    ) -> RangeMeasurement {
        let c = self.config;
        let noise_m = c.noise_sigma_m * self.rng.sample::<f64, _>(StandardNormal);
        let cos_tilt = roll_rad.cos() * pitch_rad.cos();
        let reading_m = altitude_m / cos_tilt + noise_m;
        let hits_floor = cos_tilt > 0.0 && reading_m.is_finite();
        let (reading_type, range_m) = if !hits_floor || reading_m > c.max_range_m {
            (RangeMeasurement::READING_TYPE_TOO_FAR, c.max_range_m)
        } else if reading_m < c.min_range_m {
            (RangeMeasurement::READING_TYPE_TOO_CLOSE, c.min_range_m)
        } else {
            (RangeMeasurement::READING_TYPE_VALID_RANGE, reading_m)
        };
        RangeMeasurement {
            timestamp: Timestamp {
                usec: t.as_micros(),
            },
            sensor_id: c.sensor_id,
            beam_orientation_in_body_frame: CoarseOrientation::pointing_down(),
            field_of_view: to_f16(c.field_of_view_rad),
            sensor_type: RangeMeasurement::SENSOR_TYPE_SONAR,
            reading_type,
            range: to_f16(range_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> RangeSensor {
        let config = RangeConfig {
            noise_sigma_m: 0.0,
            ..RangeConfig::default()
        };
        RangeSensor::new(config, 0).unwrap()
    }

    #[test]
    fn level_at_one_metre_reads_one_metre() {
        let mut s = RangeSensor::new(RangeConfig::default(), 1).unwrap();
        let m = s.measure(SimTime::from_micros(20_000), 1.0, 0.0, 0.0);
        assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_VALID_RANGE);
        assert!((m.range - 1.0).abs() < 0.05, "{}", m.range);
        assert_eq!(m.timestamp.usec, 20_000);
        assert_eq!(m.sensor_type, RangeMeasurement::SENSOR_TYPE_SONAR);
        assert_eq!(
            m.beam_orientation_in_body_frame,
            CoarseOrientation::pointing_down()
        );
        assert_eq!(m.field_of_view, 0.5);
        assert_eq!(m.sensor_id, 0);
        assert_eq!(quiet().measure(SimTime::ZERO, 1.0, 0.0, 0.0).range, 1.0);
    }

    #[test]
    fn tilt_lengthens_the_beam() {
        let tilt = 20f64.to_radians();
        let expected = to_f16(1.0 / tilt.cos());
        for (roll, pitch) in [(tilt, 0.0), (0.0, tilt), (-tilt, 0.0)] {
            let m = quiet().measure(SimTime::ZERO, 1.0, roll, pitch);
            assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_VALID_RANGE);
            assert_eq!(m.range, expected);
        }
    }

    #[test]
    fn out_of_range_and_too_close() {
        let mut s = quiet();
        let far = s.measure(SimTime::ZERO, 5.0, 0.0, 0.0);
        assert_eq!(far.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
        assert_eq!(far.range, 4.0);
        // 3 m at 60° roll is a 6 m beam.
        let slant = s.measure(SimTime::ZERO, 3.0, 60f64.to_radians(), 0.0);
        assert_eq!(slant.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
        for tilt in [
            90f64.to_radians(),
            120f64.to_radians(),
            std::f64::consts::PI,
        ] {
            let m = s.measure(SimTime::ZERO, 1.0, 0.0, tilt);
            assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
            assert_eq!(m.range, 4.0);
        }
        let nan = s.measure(SimTime::ZERO, f64::NAN, 0.0, 0.0);
        assert_eq!(nan.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
        for altitude_m in [0.02, 0.0, -0.1] {
            let m = s.measure(SimTime::ZERO, altitude_m, 0.0, 0.0);
            assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_TOO_CLOSE);
            assert_eq!(m.range, to_f16(0.05));
        }
    }

    #[test]
    fn same_seed_same_readings() {
        let run = |seed| {
            let mut s = RangeSensor::new(RangeConfig::default(), seed).unwrap();
            (0..100u64)
                .map(|k| s.measure(SimTime::from_micros(k * 20_000), 1.5, 0.1, -0.05))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn noise_has_the_configured_sigma() {
        let config = RangeConfig::default();
        let mut s = RangeSensor::new(config, 9).unwrap();
        let errors: Vec<f64> = (0..20_000)
            .map(|_| f64::from(s.measure(SimTime::ZERO, 2.0, 0.0, 0.0).range) - 2.0)
            .collect();
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let sigma = config.noise_sigma_m;
        assert!(mean.abs() < 0.05 * sigma, "mean {mean}");
        assert!((std / sigma - 1.0).abs() < 0.05, "std {std}");
    }

    #[test]
    fn validate_names_the_bad_field() {
        let bad = RangeConfig {
            max_range_m: 0.01,
            ..RangeConfig::default()
        };
        assert!(matches!(
            RangeSensor::new(bad, 0),
            Err(SensorError::Parameter {
                name: "max_range_m",
                ..
            })
        ));
        let bad = RangeConfig {
            noise_sigma_m: f64::NAN,
            ..RangeConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("noise_sigma_m")
        );
        assert_eq!(RangeConfig::default().validate(), Ok(()));
    }
}
