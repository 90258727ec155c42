//! Altitude z (up) and vertical speed ż for the altitude law (eq. 38): a two-state Kalman
//! filter that integrates the vertical accelerometer and corrects with the downward range
//! sensor, tilt-corrected to a height (range · cos θ cos φ).
//!
//! Readings that are missing, non-finite, out of the sensor's range, taken too tilted or
//! far from the prediction are skipped and counted; the filter keeps predicting from the
//! accelerometer meanwhile.
//!
//! Steps. The sonar reads the nearest surface below: the floor, or the top of a box or a
//! low wall the vehicle flies over. Such a step makes every reading an outlier at once
//! while the accelerometer says the vehicle did not move; after enough in a row the filter
//! takes it for a step of the surface, not of the vehicle: the altitude (above the floor
//! the vehicle took off from) is kept, and the surface's height under the vehicle becomes
//! the altitude less the reading. Readings are then heights above that surface, until the
//! next step (off the box: the surface back near 0). So the altitude law holds the height
//! above the floor over a low wall instead of climbing by the wall's height, and the flow
//! loops take the distance to the surface they see, `altitude_m − surface_m`.

use protocol::airframe::Airframe;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::{ConfigError, positive, within};

const SECTION: &str = "altitude_estimator";

/// The filter's parameters, the `[altitude_estimator]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AltitudeEstimatorConfig {
    /// White-noise density of the vertical acceleration the model does not know (sensor
    /// noise, bias, thrust ripple), m/s²/√Hz.
    pub accel_noise_density_m_s2_sqrt_hz: f64,
    /// Standard deviation of one range reading, m.
    pub range_noise_m: f64,
    /// Readings below this are not used, m (default: the bench sonar's minimum).
    pub min_range_m: f64,
    /// Readings above this are not used, m (default: the bench sonar's maximum).
    pub max_range_m: f64,
    /// Readings taken with cos θ cos φ below this are not used (the beam misses the floor
    /// under the vehicle).
    pub min_tilt_cosine: f64,
    /// A reading further than this many standard deviations of the innovation from the
    /// prediction is an outlier.
    pub gate_sigmas: f64,
    /// After this many outliers in a row, the next one is taken for a step of the surface
    /// under the vehicle.
    pub max_consecutive_outliers: u32,
    /// The longest prediction step, s: a gap between IMU samples counts as this much.
    pub max_dt_s: f64,
}

impl Default for AltitudeEstimatorConfig {
    fn default() -> Self {
        Self {
            accel_noise_density_m_s2_sqrt_hz: 0.3,
            range_noise_m: 0.05,
            min_range_m: 0.05,
            max_range_m: 4.0,
            min_tilt_cosine: 0.7,
            gate_sigmas: 5.0,
            max_consecutive_outliers: 10,
            max_dt_s: 0.02,
        }
    }
}

impl AltitudeEstimatorConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(
            SECTION,
            "accel_noise_density_m_s2_sqrt_hz",
            self.accel_noise_density_m_s2_sqrt_hz,
        )?;
        positive(SECTION, "range_noise_m", self.range_noise_m)?;
        within(SECTION, "min_range_m", self.min_range_m, 0.0, f64::MAX)?;
        positive(SECTION, "max_range_m", self.max_range_m)?;
        within(
            SECTION,
            "max_range_m",
            self.max_range_m,
            self.min_range_m,
            f64::MAX,
        )?;
        within(SECTION, "min_tilt_cosine", self.min_tilt_cosine, 0.0, 1.0)?;
        positive(SECTION, "gate_sigmas", self.gate_sigmas)?;
        positive(SECTION, "max_dt_s", self.max_dt_s)
    }
}

/// The altitude state the law feeds back.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AltitudeEstimate {
    /// Height above the floor the vehicle took off from, m, positive up.
    pub altitude_m: f64,
    /// Its rate, m/s, positive climbing.
    pub vertical_speed_m_s: f64,
    /// Height of the surface under the vehicle above that floor, m (0 over the floor, a
    /// box's height over its top).
    pub surface_m: f64,
}

impl AltitudeEstimate {
    /// The distance down to the surface under the vehicle, m: the depth of what `cam_d` sees.
    pub fn height_above_surface_m(&self) -> f64 {
        self.altitude_m - self.surface_m
    }
}

/// Why an input was not used.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum AltitudeRejected {
    /// A NaN or infinite input.
    #[error("altitude input holds a NaN or infinite value")]
    NonFinite,
    /// A range outside the configured span.
    #[error("range {range_m} m is outside {min_m}..{max_m} m")]
    OutOfRange {
        /// The reading, m.
        range_m: f64,
        /// The shortest accepted, m.
        min_m: f64,
        /// The longest accepted, m.
        max_m: f64,
    },
    /// The vehicle was too tilted for the beam to measure height.
    #[error("range taken at tilt cosine {cosine}, below {min}")]
    TooTilted {
        /// cos θ cos φ at the reading.
        cosine: f64,
        /// The configured floor.
        min: f64,
    },
    /// A height too far from the prediction.
    #[error("height {height_m} m is {innovation_m} m from the prediction, beyond {limit_m} m")]
    Outlier {
        /// The tilt-corrected reading, m.
        height_m: f64,
        /// Reading minus prediction, m.
        innovation_m: f64,
        /// The gate, m.
        limit_m: f64,
    },
}

/// What a used range reading did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeFused {
    /// Corrected the estimate.
    Corrected,
    /// Started the filter on it: the first reading.
    Restarted,
    /// Took it, after too many outliers in a row, for a step of the surface under the
    /// vehicle: the altitude kept, the surface moved.
    Step,
}

/// The filter state: x = (z, ż) with covariance P.
#[derive(Debug, Clone)]
pub struct AltitudeEstimator {
    config: AltitudeEstimatorConfig,
    estimate: AltitudeEstimate,
    covariance: Covariance,
    has_range: bool,
    consecutive_outliers: u32,
    rejected: u64,
}

/// The symmetric 2×2 covariance of (z, ż).
#[derive(Debug, Clone, Copy)]
struct Covariance {
    zz: f64,
    zv: f64,
    vv: f64,
}

/// The vertical (up) acceleration from the body-frame specific force and the attitude:
/// −(R f)_z − g, with R's last row (−sin θ, sin φ cos θ, cos φ cos θ). Zero at rest.
pub fn vertical_accel_up_m_s2(accel_m_s2: [f64; 3], roll_rad: f64, pitch_rad: f64) -> f64 {
    let [fx, fy, fz] = accel_m_s2;
    let down = -pitch_rad.sin() * fx
        + roll_rad.sin() * pitch_rad.cos() * fy
        + roll_rad.cos() * pitch_rad.cos() * fz;
    -down - Airframe::GRAVITY_M_S2
}

impl AltitudeEstimator {
    /// A filter at altitude 0, at rest, waiting for its first range reading, once the
    /// config is checked.
    pub fn new(config: AltitudeEstimatorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let variance = config.range_noise_m.powi(2);
        Ok(Self {
            config,
            estimate: AltitudeEstimate::default(),
            covariance: Covariance {
                zz: variance,
                zv: 0.0,
                vv: 0.0,
            },
            has_range: false,
            consecutive_outliers: 0,
            rejected: 0,
        })
    }

    /// The current estimate.
    pub fn estimate(&self) -> AltitudeEstimate {
        self.estimate
    }

    /// How many inputs were rejected so far (range readings and accelerations).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Advances by `dt_s` (clamped to 0..=max_dt_s) under the vertical acceleration
    /// `accel_up_m_s2` (see [`vertical_accel_up_m_s2`]).
    pub fn predict(&mut self, accel_up_m_s2: f64, dt_s: f64) -> Result<(), AltitudeRejected> {
        if !(accel_up_m_s2.is_finite() && dt_s.is_finite()) {
            self.rejected += 1;
            return Err(AltitudeRejected::NonFinite);
        }
        let dt = dt_s.clamp(0.0, self.config.max_dt_s);
        let AltitudeEstimate {
            altitude_m: z,
            vertical_speed_m_s: v,
            surface_m,
        } = self.estimate;
        self.estimate = AltitudeEstimate {
            altitude_m: z + v * dt + 0.5 * accel_up_m_s2 * dt * dt,
            vertical_speed_m_s: v + accel_up_m_s2 * dt,
            surface_m,
        };
        // P ← F P Fᵀ + Q, F = [1 dt; 0 1], Q = q [dt³/3 dt²/2; dt²/2 dt].
        let Covariance { zz, zv, vv } = self.covariance;
        let q = self.config.accel_noise_density_m_s2_sqrt_hz.powi(2);
        self.covariance = Covariance {
            zz: zz + 2.0 * dt * zv + dt * dt * vv + q * dt.powi(3) / 3.0,
            zv: zv + dt * vv + q * dt * dt / 2.0,
            vv: vv + q * dt,
        };
        Ok(())
    }

    /// Fuses one range reading, m along the body's downward beam, taken at this attitude.
    pub fn update_range(
        &mut self,
        range_m: f64,
        roll_rad: f64,
        pitch_rad: f64,
    ) -> Result<RangeFused, AltitudeRejected> {
        let result = self.fuse(range_m, roll_rad, pitch_rad);
        if result.is_err() {
            self.rejected += 1;
        }
        result
    }

    fn fuse(
        &mut self,
        range_m: f64,
        roll_rad: f64,
        pitch_rad: f64,
    ) -> Result<RangeFused, AltitudeRejected> {
        let c = &self.config;
        if !(range_m.is_finite() && roll_rad.is_finite() && pitch_rad.is_finite()) {
            return Err(AltitudeRejected::NonFinite);
        }
        if !(c.min_range_m..=c.max_range_m).contains(&range_m) {
            return Err(AltitudeRejected::OutOfRange {
                range_m,
                min_m: c.min_range_m,
                max_m: c.max_range_m,
            });
        }
        let cosine = roll_rad.cos() * pitch_rad.cos();
        if cosine < c.min_tilt_cosine {
            return Err(AltitudeRejected::TooTilted {
                cosine,
                min: c.min_tilt_cosine,
            });
        }
        let height_m = range_m * cosine;
        let r = c.range_noise_m.powi(2);
        if !self.has_range {
            self.restart(height_m, r);
            return Ok(RangeFused::Restarted);
        }
        let Covariance { zz, zv, vv } = self.covariance;
        let innovation_m = height_m - self.estimate.height_above_surface_m();
        let s = zz + r;
        let limit_m = c.gate_sigmas * s.sqrt();
        if innovation_m.abs() > limit_m {
            self.consecutive_outliers += 1;
            if self.consecutive_outliers > c.max_consecutive_outliers {
                self.estimate.surface_m = self.estimate.altitude_m - height_m;
                self.consecutive_outliers = 0;
                return Ok(RangeFused::Step);
            }
            return Err(AltitudeRejected::Outlier {
                height_m,
                innovation_m,
                limit_m,
            });
        }
        self.consecutive_outliers = 0;
        // K = P Hᵀ / s with H = [1 0]; P ← (I − K H) P.
        let (k_z, k_v) = (zz / s, zv / s);
        self.estimate.altitude_m += k_z * innovation_m;
        self.estimate.vertical_speed_m_s += k_v * innovation_m;
        self.covariance = Covariance {
            zz: (1.0 - k_z) * zz,
            zv: (1.0 - k_z) * zv,
            vv: vv - k_v * zv,
        };
        Ok(RangeFused::Corrected)
    }

    /// Starts on a height over the floor: the speed is kept (the accelerometer still knows
    /// it), its variance is not reset.
    fn restart(&mut self, height_m: f64, variance: f64) {
        self.estimate.altitude_m = height_m;
        self.estimate.surface_m = 0.0;
        self.covariance = Covariance {
            zz: variance,
            zv: 0.0,
            vv: self.covariance.vv,
        };
        self.has_range = true;
        self.consecutive_outliers = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = Airframe::GRAVITY_M_S2;
    const IMU_DT_S: f64 = 0.004;
    /// One range reading per this many IMU samples (25 Hz).
    const RANGE_EVERY: usize = 10;

    /// A deterministic stand-in for sensor noise, within ±`amplitude`.
    fn ripple(k: usize, amplitude: f64) -> f64 {
        amplitude * ((k as f64 * 2.399).sin() + (k as f64 * 0.731).cos()) / 2.0
    }

    fn hovering_at(altitude_m: f64) -> AltitudeEstimator {
        let mut est = AltitudeEstimator::new(AltitudeEstimatorConfig::default()).unwrap();
        assert_eq!(
            est.update_range(altitude_m, 0.0, 0.0),
            Ok(RangeFused::Restarted)
        );
        for k in 0..500 {
            est.predict(0.0, IMU_DT_S).unwrap();
            if k % RANGE_EVERY == 0 {
                est.update_range(altitude_m, 0.0, 0.0).unwrap();
            }
        }
        est
    }

    #[test]
    fn vertical_accel_is_zero_at_rest_at_any_tilt() {
        for (roll, pitch) in [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4)] {
            let f = [
                G * f64::sin(pitch),
                -G * f64::sin(roll) * f64::cos(pitch),
                -G * f64::cos(roll) * f64::cos(pitch),
            ];
            assert!(vertical_accel_up_m_s2(f, roll, pitch).abs() < 1e-12);
        }
        // Level, thrust 1 m/s² above weight: climbing at 1 m/s².
        assert!((vertical_accel_up_m_s2([0.0, 0.0, -(G + 1.0)], 0.0, 0.0) - 1.0).abs() < 1e-12);
        // Tilted 60° in roll, thrust along −Z of 2g: its vertical part cancels weight.
        let roll = 60f64.to_radians();
        assert!(vertical_accel_up_m_s2([0.0, 0.0, -2.0 * G], roll, 0.0).abs() < 1e-9);
    }

    #[test]
    fn tracks_a_climb_from_accel_and_range() {
        // Accelerate at 1 m/s² for 1 s, coast, brake: a smooth climb from 0.5 m to 2 m.
        let accel = |t: f64| match t {
            t if t < 1.0 => 1.0,
            t if t < 1.5 => 0.0,
            t if t < 2.5 => -1.0,
            _ => 0.0,
        };
        let mut est = AltitudeEstimator::new(AltitudeEstimatorConfig::default()).unwrap();
        let (mut z, mut v) = (0.5, 0.0);
        est.update_range(z, 0.0, 0.0).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..1_000 {
            let a = accel(k as f64 * IMU_DT_S);
            z += v * IMU_DT_S + 0.5 * a * IMU_DT_S * IMU_DT_S;
            v += a * IMU_DT_S;
            est.predict(a + ripple(k, 0.2), IMU_DT_S).unwrap();
            if k % RANGE_EVERY == 0 {
                est.update_range(z + ripple(k, 0.01), 0.0, 0.0).unwrap();
            }
            let e = est.estimate();
            worst.0 = worst.0.max((e.altitude_m - z).abs());
            worst.1 = worst.1.max((e.vertical_speed_m_s - v).abs());
        }
        assert!((z - 2.0).abs() < 1e-9);
        assert!(worst.0 < 0.02 && worst.1 < 0.05, "{worst:?}");
        assert_eq!(est.rejected(), 0);
    }

    #[test]
    fn corrects_the_range_for_tilt() {
        let mut est = AltitudeEstimator::new(AltitudeEstimatorConfig::default()).unwrap();
        let (roll, pitch) = (0.3, -0.2);
        est.update_range(2.0, roll, pitch).unwrap();
        let expected = 2.0 * f64::cos(roll) * f64::cos(pitch);
        assert!((est.estimate().altitude_m - expected).abs() < 1e-12);
        assert_eq!(
            est.update_range(2.0, 0.9, 0.0),
            Err(AltitudeRejected::TooTilted {
                cosine: f64::cos(0.9),
                min: 0.7
            })
        );
    }

    #[test]
    fn skips_missing_bad_and_outlying_readings() {
        let mut est = hovering_at(1.0);
        assert!(matches!(
            est.update_range(f64::NAN, 0.0, 0.0),
            Err(AltitudeRejected::NonFinite)
        ));
        assert!(matches!(
            est.update_range(100.0, 0.0, 0.0),
            Err(AltitudeRejected::OutOfRange { .. })
        ));
        assert!(matches!(
            est.update_range(-0.1, 0.0, 0.0),
            Err(AltitudeRejected::OutOfRange { .. })
        ));
        assert!(matches!(
            est.update_range(1.5, 0.0, 0.0),
            Err(AltitudeRejected::Outlier { .. })
        ));
        assert!(matches!(
            est.predict(f64::INFINITY, IMU_DT_S),
            Err(AltitudeRejected::NonFinite)
        ));
        assert_eq!(est.rejected(), 5);
        // A second without readings, on an accelerometer that reads 0.05 m/s² high: the
        // estimate drifts by a few centimetres, then the readings pull it back.
        for _ in 0..250 {
            est.predict(0.05, IMU_DT_S).unwrap();
        }
        let drifted = est.estimate().altitude_m - 1.0;
        assert!(drifted > 0.0 && drifted < 0.05, "{drifted}");
        assert_eq!(est.update_range(1.0, 0.0, 0.0), Ok(RangeFused::Corrected));
        for k in 0..250 {
            est.predict(0.0, IMU_DT_S).unwrap();
            if k % RANGE_EVERY == 0 {
                est.update_range(1.0, 0.0, 0.0).unwrap();
            }
        }
        let e = est.estimate();
        assert!((e.altitude_m - 1.0).abs() < 0.005, "{e:?}");
        assert!(e.vertical_speed_m_s.abs() < 0.02, "{e:?}");
        assert_eq!(est.rejected(), 5);
    }

    #[test]
    fn a_box_under_the_vehicle_is_a_step_of_the_surface_not_of_the_altitude() {
        let mut est = hovering_at(1.0);
        // A 0.4 m box slides under the vehicle: the readings jump and stay.
        for _ in 0..10 {
            assert!(matches!(
                est.update_range(0.6, 0.0, 0.0),
                Err(AltitudeRejected::Outlier { .. })
            ));
        }
        assert_eq!(est.update_range(0.6, 0.0, 0.0), Ok(RangeFused::Step));
        let over = est.estimate();
        assert!(
            (over.altitude_m - 1.0).abs() < 0.01,
            "the altitude is kept: {over:?}"
        );
        assert!((over.surface_m - 0.4).abs() < 0.01, "{over:?}");
        assert!((over.height_above_surface_m() - 0.6).abs() < 1e-12);
        assert_eq!(est.update_range(0.6, 0.0, 0.0), Ok(RangeFused::Corrected));
        assert_eq!(est.rejected(), 10);
        // Off the box: the floor again.
        for _ in 0..10 {
            assert!(est.update_range(1.0, 0.0, 0.0).is_err());
        }
        assert_eq!(est.update_range(1.0, 0.0, 0.0), Ok(RangeFused::Step));
        let off = est.estimate();
        assert!(
            off.surface_m.abs() < 0.01 && (off.altitude_m - 1.0).abs() < 0.01,
            "{off:?}"
        );
    }

    #[test]
    fn a_climb_is_not_a_step() {
        // Climbing at 0.5 m/s with the accelerometer telling it, the readings follow the
        // prediction: corrections, never a step.
        let mut est = hovering_at(1.0);
        let mut altitude_m = 1.0;
        est.predict(0.5 / IMU_DT_S, IMU_DT_S).unwrap();
        altitude_m += 0.5 * IMU_DT_S / 2.0;
        for k in 1..1000 {
            est.predict(0.0, IMU_DT_S).unwrap();
            altitude_m += 0.5 * IMU_DT_S;
            if k % RANGE_EVERY == 0 {
                assert_eq!(
                    est.update_range(altitude_m, 0.0, 0.0),
                    Ok(RangeFused::Corrected)
                );
            }
        }
        assert_eq!(est.estimate().surface_m, 0.0);
        assert!((est.estimate().altitude_m - altitude_m).abs() < 0.02);
    }

    #[test]
    fn config_parses_partially_and_names_bad_fields() {
        let c: AltitudeEstimatorConfig = toml::from_str("max_range_m = 3.0").unwrap();
        assert_eq!(c.max_range_m, 3.0);
        assert_eq!(c.range_noise_m, 0.05);
        c.validate().unwrap();
        assert!(toml::from_str::<AltitudeEstimatorConfig>("max_range = 3.0").is_err());
        let bad = AltitudeEstimatorConfig {
            min_range_m: 6.0,
            ..Default::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("altitude_estimator.max_range_m"), "{err}");
    }
}
