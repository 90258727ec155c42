//! The simulated IMU: true body rates and specific force → `RawImu`, with per-axis white
//! noise and a bias that starts random and then wanders as a random walk (the Kalibr/EuRoC
//! continuous-time noise model, discretised at the sample).
//!
//! Per axis and sample, with `dt` the time since the previous sample and `z` standard normal:
//! `bias += random_walk·√dt·z`, then `out = (1 + scale)·(M·truth) + bias + density·√rate_hz·z`,
//! rounded to float16 as on the bus, where `M` is the IMU's mounting misalignment (a small
//! rotation) and `scale` each axis' scale-factor error, both drawn once from the seed. Body
//! frame X forward, Y right, Z down, as the dynamics'.

use nalgebra::{Rotation3, Vector3};
use protocol::SimTime;
use protocol::dronecan::msg::{RawImu, Timestamp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::{SensorError, non_negative, positive, to_f16};

/// The IMU's noise parameters. Defaults: a TDK InvenSense ICM-42688-P (datasheet DS-000347
/// rev 1.8, table 1–2) for the white noise, the initial offsets and the scale factors;
/// datasheets give no bias random walk, so those take the EuRoC MAV dataset's
/// `imu0/sensor.yaml` (ADIS16448) values as an order of magnitude for a MEMS part. The
/// mounting misalignment (0.5° per axis) is a judgement of a board on soft mounts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Output data rate, Hz; sets the white noise's discrete σ. Default 500.
    pub rate_hz: f64,
    /// Gyro rate noise spectral density, rad/s/√Hz. Default 4.887e-5 (0.0028 °/s/√Hz).
    pub gyro_noise_density_rad_s_sqrt_hz: f64,
    /// 1σ of the gyro's initial bias per axis, rad/s. Default 2.909e-3 (the ±0.5 °/s
    /// zero-rate offset read as a 3σ bound).
    pub gyro_bias_sigma_rad_s: f64,
    /// Gyro bias random walk, rad/s²/√Hz (bias σ grows as this·√t). Default 1.9393e-5.
    pub gyro_bias_random_walk_rad_s2_sqrt_hz: f64,
    /// Accelerometer noise spectral density, m/s²/√Hz. Default 6.865e-4 (70 µg/√Hz).
    pub accel_noise_density_m_s2_sqrt_hz: f64,
    /// 1σ of the accelerometer's initial bias per axis, m/s². Default 6.538e-2 (the ±20 mg
    /// zero-g offset read as a 3σ bound).
    pub accel_bias_sigma_m_s2: f64,
    /// Accelerometer bias random walk, m/s³/√Hz (bias σ grows as this·√t). Default 3.0e-3.
    pub accel_bias_random_walk_m_s3_sqrt_hz: f64,
    /// 1σ of each gyro axis' scale-factor error, relative. Default 1.667e-3 (the ±0.5 %
    /// tolerance read as a 3σ bound).
    pub gyro_scale_sigma: f64,
    /// 1σ of each accelerometer axis' scale-factor error, relative. Default 1.667e-3 (the
    /// ±0.5 % tolerance read as a 3σ bound).
    pub accel_scale_sigma: f64,
    /// 1σ of the mounting misalignment about each body axis, rad. Default 8.727e-3 (0.5°).
    pub misalignment_sigma_rad: f64,
}

/// Standard gravity, m/s², for converting datasheet g's.
const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            rate_hz: 500.0,
            gyro_noise_density_rad_s_sqrt_hz: 0.0028_f64.to_radians(),
            gyro_bias_sigma_rad_s: 0.5_f64.to_radians() / 3.0,
            gyro_bias_random_walk_rad_s2_sqrt_hz: 1.9393e-5,
            accel_noise_density_m_s2_sqrt_hz: 70e-6 * STANDARD_GRAVITY_M_S2,
            accel_bias_sigma_m_s2: 20e-3 * STANDARD_GRAVITY_M_S2 / 3.0,
            accel_bias_random_walk_m_s3_sqrt_hz: 3.0e-3,
            gyro_scale_sigma: 0.005 / 3.0,
            accel_scale_sigma: 0.005 / 3.0,
            misalignment_sigma_rad: 0.5_f64.to_radians(),
        }
    }
}

impl ImuConfig {
    /// Checks that the rate is positive and every noise term is zero or more; the error names
    /// the field.
    pub fn validate(&self) -> Result<(), SensorError> {
        positive("rate_hz", self.rate_hz)?;
        let non_negatives = [
            (
                "gyro_noise_density_rad_s_sqrt_hz",
                self.gyro_noise_density_rad_s_sqrt_hz,
            ),
            ("gyro_bias_sigma_rad_s", self.gyro_bias_sigma_rad_s),
            (
                "gyro_bias_random_walk_rad_s2_sqrt_hz",
                self.gyro_bias_random_walk_rad_s2_sqrt_hz,
            ),
            (
                "accel_noise_density_m_s2_sqrt_hz",
                self.accel_noise_density_m_s2_sqrt_hz,
            ),
            ("accel_bias_sigma_m_s2", self.accel_bias_sigma_m_s2),
            (
                "accel_bias_random_walk_m_s3_sqrt_hz",
                self.accel_bias_random_walk_m_s3_sqrt_hz,
            ),
            ("gyro_scale_sigma", self.gyro_scale_sigma),
            ("accel_scale_sigma", self.accel_scale_sigma),
            ("misalignment_sigma_rad", self.misalignment_sigma_rad),
        ];
        non_negatives
            .into_iter()
            .try_for_each(|(name, value)| non_negative(name, value))
    }
}

/// The simulated IMU: its configuration, current biases and noise generator.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuModel {
    config: ImuConfig,
    rng: ChaCha8Rng,
    gyro_bias_rad_s: [f64; 3],
    accel_bias_m_s2: [f64; 3],
    gyro_scale: [f64; 3],
    accel_scale: [f64; 3],
    misalignment: Rotation3<f64>,
}

impl ImuModel {
    /// A validated model whose initial biases and noise come from `seed`.
    pub fn new(config: ImuConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let gyro_bias_rad_s = normal3(&mut rng, config.gyro_bias_sigma_rad_s);
        let accel_bias_m_s2 = normal3(&mut rng, config.accel_bias_sigma_m_s2);
        let gyro_scale = normal3(&mut rng, config.gyro_scale_sigma).map(|s| 1.0 + s);
        let accel_scale = normal3(&mut rng, config.accel_scale_sigma).map(|s| 1.0 + s);
        let misalignment = Rotation3::new(Vector3::from(normal3(
            &mut rng,
            config.misalignment_sigma_rad,
        )));
        Ok(Self {
            config,
            rng,
            gyro_bias_rad_s,
            accel_bias_m_s2,
            gyro_scale,
            accel_scale,
            misalignment,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ImuConfig {
        &self.config
    }

    /// The gyro's current bias, body frame, rad/s (truth, for logs).
    pub fn gyro_bias_rad_s(&self) -> [f64; 3] {
        self.gyro_bias_rad_s
    }

    /// The accelerometer's current bias, body frame, m/s² (truth, for logs).
    pub fn accel_bias_m_s2(&self) -> [f64; 3] {
        self.accel_bias_m_s2
    }

    /// One sample at `t`: the biases first walk over `dt_s` (the time since the previous
    /// sample; a negative or non-finite `dt_s` counts as 0), then white noise is added.
    /// No integrals are simulated: `integration_interval` is −1, the integrals zero and the
    /// covariance empty.
    pub fn sample(
        &mut self,
        t: SimTime,
        true_rates_rad_s: [f64; 3],
        true_specific_force_m_s2: [f64; 3],
        dt_s: f64,
    ) -> RawImu {
        let dt_s = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        let c = self.config;
        let sqrt_dt = dt_s.sqrt();
        let gyro_walk = normal3(
            &mut self.rng,
            c.gyro_bias_random_walk_rad_s2_sqrt_hz * sqrt_dt,
        );
        let accel_walk = normal3(
            &mut self.rng,
            c.accel_bias_random_walk_m_s3_sqrt_hz * sqrt_dt,
        );
        let sqrt_rate = c.rate_hz.sqrt();
        let gyro_noise = normal3(
            &mut self.rng,
            c.gyro_noise_density_rad_s_sqrt_hz * sqrt_rate,
        );
        let accel_noise = normal3(
            &mut self.rng,
            c.accel_noise_density_m_s2_sqrt_hz * sqrt_rate,
        );
        let rates = self.misalignment * Vector3::from(true_rates_rad_s);
        let force = self.misalignment * Vector3::from(true_specific_force_m_s2);
        let mut rate_gyro_latest = [0.0; 3];
        let mut accelerometer_latest = [0.0; 3];
        for i in 0..3 {
            self.gyro_bias_rad_s[i] += gyro_walk[i];
            self.accel_bias_m_s2[i] += accel_walk[i];
            rate_gyro_latest[i] =
                to_f16(self.gyro_scale[i] * rates[i] + self.gyro_bias_rad_s[i] + gyro_noise[i]);
            accelerometer_latest[i] =
                to_f16(self.accel_scale[i] * force[i] + self.accel_bias_m_s2[i] + accel_noise[i]);
        }
        RawImu {
            timestamp: Timestamp {
                usec: t.as_micros(),
            },
            integration_interval: -1.0,
            rate_gyro_latest,
            rate_gyro_integral: [0.0; 3],
            accelerometer_latest,
            accelerometer_integral: [0.0; 3],
            covariance: Vec::new(),
        }
    }
}

/// Three independent zero-mean normal draws of standard deviation `sigma`.
fn normal3(rng: &mut ChaCha8Rng, sigma: f64) -> [f64; 3] {
    std::array::from_fn(|_| sigma * rng.sample::<f64, _>(StandardNormal))
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f64 = 0.002;

    fn quiet() -> ImuConfig {
        ImuConfig {
            gyro_noise_density_rad_s_sqrt_hz: 0.0,
            gyro_bias_sigma_rad_s: 0.0,
            gyro_bias_random_walk_rad_s2_sqrt_hz: 0.0,
            accel_noise_density_m_s2_sqrt_hz: 0.0,
            accel_bias_sigma_m_s2: 0.0,
            accel_bias_random_walk_m_s3_sqrt_hz: 0.0,
            gyro_scale_sigma: 0.0,
            accel_scale_sigma: 0.0,
            misalignment_sigma_rad: 0.0,
            ..ImuConfig::default()
        }
    }

    fn stream(seed: u64, n: u64) -> Vec<RawImu> {
        let mut imu = ImuModel::new(ImuConfig::default(), seed).unwrap();
        (0..n)
            .map(|k| {
                let t = SimTime::from_micros(k * 2000);
                imu.sample(t, [0.1, -0.2, 0.3], [0.0, 0.0, -9.81], DT_S)
            })
            .collect()
    }

    fn mean_and_std(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn same_seed_same_stream_different_seed_different() {
        assert_eq!(stream(7, 200), stream(7, 200));
        assert_ne!(stream(7, 200), stream(8, 200));
    }

    #[test]
    fn without_noise_the_output_is_the_truth_in_float16() {
        let mut imu = ImuModel::new(quiet(), 1).unwrap();
        let rates = [0.123_456, -1.5, 3.0e-3];
        let force = [0.7, -0.01, -9.806_65];
        let m = imu.sample(SimTime::from_micros(5), rates, force, DT_S);
        let f16 = |v: f64| half::f16::from_f64(v).to_f32();
        assert_eq!(m.rate_gyro_latest, rates.map(f16));
        assert_eq!(m.accelerometer_latest, force.map(f16));
        assert_eq!(m.integration_interval, -1.0);
        assert_eq!(m.rate_gyro_integral, [0.0; 3]);
        assert_eq!(m.accelerometer_integral, [0.0; 3]);
        assert!(m.covariance.is_empty());
    }

    #[test]
    fn scale_and_misalignment_are_drawn_per_seed_with_their_sigmas() {
        // Only the scale factors and the misalignment: the output is a fixed linear map of
        // the truth, drawn from the seed.
        let config = ImuConfig {
            gyro_scale_sigma: 0.01,
            accel_scale_sigma: 0.01,
            misalignment_sigma_rad: 0.02,
            ..quiet()
        };
        let (mut scale, mut tilt) = (Vec::new(), Vec::new());
        for seed in 0..400 {
            let mut imu = ImuModel::new(config, seed).unwrap();
            let m = imu.sample(SimTime::ZERO, [1.0, 0.0, 0.0], [0.0, 0.0, -9.81], DT_S);
            let m2 = imu.sample(SimTime::ZERO, [1.0, 0.0, 0.0], [0.0, 0.0, -9.81], DT_S);
            assert_eq!(
                m.accelerometer_latest, m2.accelerometer_latest,
                "fixed per seed"
            );
            // Gravity along −Z seen tilted by the misalignment about X and Y.
            tilt.push(f64::from(m.accelerometer_latest[0]) / 9.81);
            scale.push(-f64::from(m.accelerometer_latest[2]) / 9.81 - 1.0);
        }
        let (scale_mean, scale_sd) = mean_and_std(&scale);
        assert!(
            scale_mean.abs() < 0.002 && (scale_sd / 0.01 - 1.0).abs() < 0.15,
            "{scale_sd}"
        );
        let (_, tilt_sd) = mean_and_std(&tilt);
        assert!((tilt_sd / 0.02 - 1.0).abs() < 0.15, "{tilt_sd}");
        // The ideal IMU passes the truth through.
        let mut ideal = ImuModel::new(quiet(), 3).unwrap();
        let m = ideal.sample(SimTime::ZERO, [0.5, 0.0, 0.0], [0.0, 0.0, -9.81], DT_S);
        assert_eq!(m.rate_gyro_latest, [0.5, 0.0, 0.0]);
        assert_eq!(m.accelerometer_latest, [0.0, 0.0, to_f16(-9.81)]);
    }

    #[test]
    fn timestamps_are_the_given_time() {
        let mut imu = ImuModel::new(ImuConfig::default(), 3).unwrap();
        for us in [0, 1, 2_000, 123_456_789] {
            let m = imu.sample(SimTime::from_micros(us), [0.0; 3], [0.0; 3], DT_S);
            assert_eq!(m.timestamp.usec, us);
        }
    }

    #[test]
    fn white_noise_has_the_configured_sigma() {
        let config = ImuConfig {
            gyro_bias_sigma_rad_s: 0.0,
            gyro_bias_random_walk_rad_s2_sqrt_hz: 0.0,
            accel_bias_sigma_m_s2: 0.0,
            accel_bias_random_walk_m_s3_sqrt_hz: 0.0,
            ..ImuConfig::default()
        };
        let gyro_sigma = config.gyro_noise_density_rad_s_sqrt_hz * config.rate_hz.sqrt();
        let accel_sigma = config.accel_noise_density_m_s2_sqrt_hz * config.rate_hz.sqrt();
        let mut imu = ImuModel::new(config, 11).unwrap();
        let samples: Vec<RawImu> = (0..20_000)
            .map(|_| imu.sample(SimTime::ZERO, [0.0; 3], [0.0; 3], DT_S))
            .collect();
        for axis in 0..3 {
            let gyro: Vec<f64> = samples
                .iter()
                .map(|m| f64::from(m.rate_gyro_latest[axis]))
                .collect();
            let accel: Vec<f64> = samples
                .iter()
                .map(|m| f64::from(m.accelerometer_latest[axis]))
                .collect();
            for (values, sigma) in [(gyro, gyro_sigma), (accel, accel_sigma)] {
                let (mean, std) = mean_and_std(&values);
                assert!(mean.abs() < 0.05 * sigma, "mean {mean} vs σ {sigma}");
                assert!((std / sigma - 1.0).abs() < 0.05, "std {std} vs σ {sigma}");
            }
        }
    }

    #[test]
    fn bias_random_walk_variance_grows_linearly() {
        let config = ImuConfig {
            gyro_bias_random_walk_rad_s2_sqrt_hz: 1e-3,
            accel_bias_random_walk_m_s3_sqrt_hz: 2e-2,
            ..quiet()
        };
        let (dt_s, steps_1, steps_2) = (0.01, 100, 400);
        let runs = 2000;
        let mut at_1 = (Vec::new(), Vec::new());
        let mut at_2 = (Vec::new(), Vec::new());
        for seed in 0..runs {
            let mut imu = ImuModel::new(config, seed).unwrap();
            for step in 1..=steps_2 {
                imu.sample(SimTime::ZERO, [0.0; 3], [0.0; 3], dt_s);
                let slot = match step {
                    s if s == steps_1 => &mut at_1,
                    s if s == steps_2 => &mut at_2,
                    _ => continue,
                };
                slot.0.push(imu.gyro_bias_rad_s()[0]);
                slot.1.push(imu.accel_bias_m_s2()[2]);
            }
        }
        for (horizon, steps) in [(&at_1, steps_1), (&at_2, steps_2)] {
            let t_s = f64::from(steps) * dt_s;
            let pairs = [
                (&horizon.0, config.gyro_bias_random_walk_rad_s2_sqrt_hz),
                (&horizon.1, config.accel_bias_random_walk_m_s3_sqrt_hz),
            ];
            for (values, walk) in pairs {
                let (_, std) = mean_and_std(values);
                let expected = walk * walk * t_s;
                let ratio = std * std / expected;
                assert!(
                    (ratio - 1.0).abs() < 0.2,
                    "t {t_s} s: variance ratio {ratio}"
                );
            }
        }
    }

    #[test]
    fn validate_names_the_bad_field() {
        let bad = ImuConfig {
            accel_bias_sigma_m_s2: -1.0,
            ..ImuConfig::default()
        };
        assert!(matches!(
            ImuModel::new(bad, 0),
            Err(SensorError::Parameter {
                name: "accel_bias_sigma_m_s2",
                ..
            })
        ));
        let bad = ImuConfig {
            rate_hz: 0.0,
            ..ImuConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("rate_hz"));
        assert_eq!(ImuConfig::default().validate(), Ok(()));
    }

    #[test]
    fn config_reads_with_defaults_and_rejects_unknown_fields() {
        let c: ImuConfig = serde_json::from_str(r#"{"rate_hz": 1000.0}"#).unwrap();
        assert_eq!(c.rate_hz, 1000.0);
        assert_eq!(c.accel_bias_random_walk_m_s3_sqrt_hz, 3.0e-3);
        assert!(serde_json::from_str::<ImuConfig>(r#"{"rate": 1000.0}"#).is_err());
    }
}
