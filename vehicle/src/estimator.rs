//! Attitude from the IMU: a Mahony complementary filter on the unit quaternion. The gyro is
//! integrated and pulled toward the gravity direction the accelerometer sees, with an
//! integral that learns the gyro bias. It gives the roll φ, pitch θ, yaw ψ and body rates
//! that the attitude law (eq. 33–35) feeds back. Yaw has no absolute reference (no
//! magnetometer), so it starts at 0 and drifts with the residual gyro bias about Z.
//!
//! Gravity tells nothing of the bias about Z when level, and a heading that drifts turns
//! the frontal displacement aside (0.5 °/s of bias turns it 10° in 20 s). So while
//! the vehicle rests disarmed, as flight controllers calibrate their gyros before arming,
//! the bias is the mean of the still samples since it came to rest, on all three axes.
//!
//! Level. An IMU sits on its board a little askew (and its accelerometer's bias tilts the
//! gravity it sees): holding the IMU level then holds the body tilted, and the vehicle
//! slides until the flow loop's integral takes the tilt out, 0.4 m through 100 ms of link
//! delay for half a degree. So at the same rest the filter takes the mean gravity
//! direction for the body's vertical, as a flight controller's level calibration does,
//! and turns every sample by the rotation from the one to the other (without yaw). It
//! assumes the floor it rests on is level; `level_at_rest = false` keeps the IMU's frame.
//!
//! In the air. A multirotor's accelerometer reads the thrust and the drag, not gravity:
//! accelerating, it shows the thrust axis as vertical whatever the tilt (Leishman, Macdonald,
//! Beard and McLain, "Quadrotors and accelerometers", IEEE CSM 2014), and only once the drag
//! balances the tilt does it show the tilt again. Taking off on rotors that differ, the
//! vehicle leans 25–45 mrad for a second while the trim integrates, and a filter that trusts
//! the accelerometer at 1/s levels its estimate in that second: the attitude law then holds
//! the wrong tilt and the vehicle slides away before the flow loop can see the floor. So
//! while airborne both gains are scaled, k_p by `airborne_gain_ratio` and k_i by its
//! square (the same damping), and the gyro carries the tilt through the transients.
//!
//! Time comes from the samples' timestamps: dt is the difference, clamped.

use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::airframe::Airframe;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::{ConfigError, positive};

const SECTION: &str = "estimator";

/// The filter's parameters, the `[estimator]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Proportional gain toward the accelerometer's gravity direction, 1/s (the tilt error
    /// decays with this rate when the gyro is quiet).
    pub kp_per_s: f64,
    /// Integral gain that learns the gyro bias, 1/s².
    pub ki_per_s2: f64,
    /// The largest gyro bias the integral may learn, per axis, rad/s.
    pub max_bias_rad_s: f64,
    /// The integral learns only while the tilt error is below this, rad: a larger error
    /// is a transient (or acceleration), not bias, and would leave a false bias behind.
    pub bias_learning_max_error_rad: f64,
    /// The accelerometer corrects only while its norm is within this of g, m/s².
    pub accel_trust_band_m_s2: f64,
    /// Gyro full scale per axis; a sample beyond it is rejected, rad/s.
    pub gyro_limit_rad_s: f64,
    /// Accelerometer full scale per axis; a sample beyond it is rejected, m/s².
    pub accel_limit_m_s2: f64,
    /// At rest, a sample reading more than this about an axis is motion, not bias: the
    /// rest's mean starts again, rad/s.
    pub rest_max_rate_rad_s: f64,
    /// The shortest step, s: a smaller timestamp difference is raised to this.
    pub min_dt_s: f64,
    /// The longest step, s: a gap between samples integrates as this much.
    pub max_dt_s: f64,
    /// At rest, take the mean gravity direction for the body's vertical (the floor is
    /// level).
    pub level_at_rest: bool,
    /// While airborne, k_p is scaled by this and k_i by its square (1: the same gains, the
    /// default). With 0.1 (and the position hold) over 60 evaluation worlds the take-off's
    /// drift halved at the median (0.30 to 0.15 m) but its tail grew (90th percentile 0.33
    /// to 0.54 m, the most 0.37 to 0.97 m), and no rate improved (README).
    pub airborne_gain_ratio: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            kp_per_s: 1.0,
            ki_per_s2: 0.05,
            max_bias_rad_s: 0.2,
            bias_learning_max_error_rad: 0.05,
            accel_trust_band_m_s2: 2.5,
            gyro_limit_rad_s: 35.0,
            accel_limit_m_s2: 16.0 * Airframe::GRAVITY_M_S2,
            rest_max_rate_rad_s: 0.05,
            min_dt_s: 1e-4,
            max_dt_s: 0.02,
            level_at_rest: true,
            airborne_gain_ratio: 1.0,
        }
    }
}

impl EstimatorConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "kp_per_s", self.kp_per_s)?;
        positive(SECTION, "ki_per_s2", self.ki_per_s2)?;
        positive(SECTION, "max_bias_rad_s", self.max_bias_rad_s)?;
        crate::error::within(
            SECTION,
            "bias_learning_max_error_rad",
            self.bias_learning_max_error_rad,
            0.0,
            std::f64::consts::FRAC_PI_2,
        )?;
        positive(SECTION, "accel_trust_band_m_s2", self.accel_trust_band_m_s2)?;
        positive(SECTION, "gyro_limit_rad_s", self.gyro_limit_rad_s)?;
        positive(SECTION, "accel_limit_m_s2", self.accel_limit_m_s2)?;
        positive(SECTION, "rest_max_rate_rad_s", self.rest_max_rate_rad_s)?;
        positive(SECTION, "min_dt_s", self.min_dt_s)?;
        crate::error::within(
            SECTION,
            "airborne_gain_ratio",
            self.airborne_gain_ratio,
            1e-3,
            1.0,
        )?;
        crate::error::within(
            SECTION,
            "max_dt_s",
            self.max_dt_s,
            self.min_dt_s,
            f64::INFINITY,
        )
    }
}

/// One IMU sample (RawIMU's latest gyro and accelerometer), body frame X forward, Y right,
/// Z down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// When it was taken.
    pub t: SimTime,
    /// Angular rate about X, Y, Z, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force along X, Y, Z, m/s²; (0, 0, −g) level at rest.
    pub accel_m_s2: [f64; 3],
}

/// Why a sample was not used; the estimate is left as it was.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum ImuRejected {
    /// A NaN or infinite value.
    #[error("IMU sample holds a NaN or infinite value")]
    NonFinite,
    /// A gyro axis beyond full scale.
    #[error("gyro reads {rad_s} rad/s, beyond the ±{limit_rad_s} rad/s full scale")]
    GyroBeyondFullScale {
        /// The offending axis reading, rad/s.
        rad_s: f64,
        /// The full scale, rad/s.
        limit_rad_s: f64,
    },
    /// An accelerometer axis beyond full scale.
    #[error("accelerometer reads {m_s2} m/s², beyond the ±{limit_m_s2} m/s² full scale")]
    AccelBeyondFullScale {
        /// The offending axis reading, m/s².
        m_s2: f64,
        /// The full scale, m/s².
        limit_m_s2: f64,
    },
    /// A timestamp not after the last accepted one.
    #[error("IMU sample at {t_us} µs is not after the previous one at {previous_us} µs")]
    NotAfterPrevious {
        /// This sample's time, µs.
        t_us: u64,
        /// The last accepted sample's time, µs.
        previous_us: u64,
    },
}

/// The attitude after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeEstimate {
    /// Roll φ, rad, positive right side down.
    pub roll_rad: f64,
    /// Pitch θ, rad, positive nose up.
    pub pitch_rad: f64,
    /// Yaw ψ, rad, in (−π, π], positive nose right, relative to the heading at start.
    pub yaw_rad: f64,
    /// Body rates about X, Y, Z with the learnt bias removed, rad/s.
    pub rates_rad_s: [f64; 3],
    /// The specific force in the body frame (the IMU's, levelled), m/s².
    pub accel_m_s2: [f64; 3],
    /// The step this sample advanced the estimate, s (0 for the first sample).
    pub dt_s: f64,
}

/// The filter state.
#[derive(Debug, Clone)]
pub struct AttitudeEstimator {
    config: EstimatorConfig,
    /// Body to world (X forward, Y right, Z down).
    attitude: UnitQuaternion<f64>,
    /// The integral term, minus the learnt gyro bias, rad/s.
    bias_correction_rad_s: Vector3<f64>,
    /// While at rest: the still samples' gyro readings since it came to rest.
    rest: Option<RestMean>,
    /// IMU to body: the levelling found at rest.
    level: UnitQuaternion<f64>,
    /// Airborne: the gains are scaled.
    airborne: bool,
    last_t: Option<SimTime>,
    rejected: u64,
}

impl AttitudeEstimator {
    /// A filter that has seen no sample, once the config is checked. The first accepted
    /// sample sets roll and pitch from its accelerometer (when it reads about 1 g) and yaw
    /// to 0.
    pub fn new(config: EstimatorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            attitude: UnitQuaternion::identity(),
            bias_correction_rad_s: Vector3::zeros(),
            rest: None,
            level: UnitQuaternion::identity(),
            airborne: false,
            last_t: None,
            rejected: 0,
        })
    }

    /// Whether the vehicle rests (disarmed, on the ground): from the next sample on, the
    /// gyro bias is the mean of the still samples of this rest.
    pub fn set_resting(&mut self, resting: bool) {
        match (resting, &self.rest) {
            (true, None) => self.rest = Some(RestMean::default()),
            (false, Some(_)) => self.rest = None,
            _ => {}
        }
    }

    /// Whether the vehicle is airborne (off the floor): from the next sample on, the gains
    /// are scaled by `airborne_gain_ratio`.
    pub fn set_airborne(&mut self, airborne: bool) {
        self.airborne = airborne;
    }

    /// How many samples were rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Takes one sample: checks it, advances by its timestamp difference, returns the
    /// estimate. A rejected sample is counted and changes nothing else.
    pub fn update(&mut self, sample: &ImuSample) -> Result<AttitudeEstimate, ImuRejected> {
        if let Err(e) = self.check(sample) {
            self.rejected += 1;
            return Err(e);
        }
        let raw_gyro = Vector3::from(sample.gyro_rad_s);
        let raw_accel = Vector3::from(sample.accel_m_s2);
        let still = raw_gyro.amax() <= self.config.rest_max_rate_rad_s;
        if let Some(rest) = self.rest.as_mut()
            && still
        {
            rest.sum_accel_m_s2 += raw_accel;
            if self.config.level_at_rest
                && let Some(gravity) = (-rest.sum_accel_m_s2).try_normalize(1e-9)
            {
                self.level = UnitQuaternion::rotation_between(&gravity, &Vector3::z())
                    .unwrap_or_else(UnitQuaternion::identity);
            }
        }
        let gyro = self.level * raw_gyro;
        let accel: [f64; 3] = (self.level * raw_accel).into();
        let gravity_dir = self.trusted_gravity_direction(&accel);
        let dt_s = match self.last_t {
            None => {
                if let Some(d) = gravity_dir {
                    self.attitude = level_to(&d);
                }
                0.0
            }
            Some(last) => {
                let dt = (sample.t.as_micros() - last.as_micros()) as f64 * 1e-6;
                let dt = dt.clamp(self.config.min_dt_s, self.config.max_dt_s);
                self.step(&gyro, gravity_dir.as_ref(), dt);
                dt
            }
        };
        self.last_t = Some(sample.t);
        if let Some(rest) = self.rest.as_mut() {
            if still {
                rest.sum_rad_s += gyro;
                rest.samples += 1;
                let max_bias = self.config.max_bias_rad_s;
                self.bias_correction_rad_s = (-rest.sum_rad_s / f64::from(rest.samples))
                    .map(|b| b.clamp(-max_bias, max_bias));
            } else {
                *rest = RestMean::default();
            }
        }
        let (roll_rad, pitch_rad, yaw_rad) = self.attitude.euler_angles();
        let rates = gyro + self.bias_correction_rad_s;
        Ok(AttitudeEstimate {
            roll_rad,
            pitch_rad,
            yaw_rad,
            rates_rad_s: [rates.x, rates.y, rates.z],
            accel_m_s2: accel,
            dt_s,
        })
    }

    fn check(&self, sample: &ImuSample) -> Result<(), ImuRejected> {
        let values = sample.gyro_rad_s.iter().chain(&sample.accel_m_s2);
        if values.into_iter().any(|v| !v.is_finite()) {
            return Err(ImuRejected::NonFinite);
        }
        let limit_rad_s = self.config.gyro_limit_rad_s;
        if let Some(&rad_s) = sample.gyro_rad_s.iter().find(|v| v.abs() > limit_rad_s) {
            return Err(ImuRejected::GyroBeyondFullScale { rad_s, limit_rad_s });
        }
        let limit_m_s2 = self.config.accel_limit_m_s2;
        if let Some(&m_s2) = sample.accel_m_s2.iter().find(|v| v.abs() > limit_m_s2) {
            return Err(ImuRejected::AccelBeyondFullScale { m_s2, limit_m_s2 });
        }
        match self.last_t {
            Some(last) if sample.t <= last => Err(ImuRejected::NotAfterPrevious {
                t_us: sample.t.as_micros(),
                previous_us: last.as_micros(),
            }),
            _ => Ok(()),
        }
    }

    /// The body-frame direction of gravity (world +Z) the accelerometer shows, when its
    /// norm is close enough to g for it to be mostly gravity.
    fn trusted_gravity_direction(&self, accel_m_s2: &[f64; 3]) -> Option<Vector3<f64>> {
        let specific_force = Vector3::from(*accel_m_s2);
        let norm = specific_force.norm();
        ((norm - Airframe::GRAVITY_M_S2).abs() <= self.config.accel_trust_band_m_s2)
            .then(|| -specific_force / norm)
    }

    /// One Mahony step: q ← q ⊗ exp((gyro + b̂) dt), then with e = measured × estimated
    /// gravity direction at that same instant, q ← q ⊗ exp(k_p e dt) and, while |e| is
    /// small enough for the error to be mostly bias, b̂ += k_i e dt (airborne, k_p r and
    /// k_i r²).
    fn step(&mut self, gyro: &Vector3<f64>, gravity_dir: Option<&Vector3<f64>>, dt_s: f64) {
        let ratio = if self.airborne {
            self.config.airborne_gain_ratio
        } else {
            1.0
        };
        self.attitude *=
            UnitQuaternion::from_scaled_axis((gyro + self.bias_correction_rad_s) * dt_s);
        if let Some(measured) = gravity_dir {
            let estimated = self.attitude.inverse_transform_vector(&Vector3::z());
            let error = measured.cross(&estimated);
            if error.norm() <= self.config.bias_learning_max_error_rad.sin() {
                let max_bias = self.config.max_bias_rad_s;
                self.bias_correction_rad_s = (self.bias_correction_rad_s
                    + error * (self.config.ki_per_s2 * ratio * ratio * dt_s))
                    .map(|b| b.clamp(-max_bias, max_bias));
            }
            self.attitude *=
                UnitQuaternion::from_scaled_axis(error * (self.config.kp_per_s * ratio * dt_s));
        }
        self.attitude.renormalize();
    }
}

/// The sums of the still gyro and accelerometer readings of a rest (the accelerometer's
/// in the IMU's frame).
#[derive(Debug, Clone, Copy, Default)]
struct RestMean {
    sum_rad_s: Vector3<f64>,
    sum_accel_m_s2: Vector3<f64>,
    samples: u32,
}

/// The zero-yaw attitude whose body-frame gravity direction is `gravity_dir` (unit).
fn level_to(gravity_dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    // gravity_dir = Rᵀ e_z = (−sin θ, sin φ cos θ, cos φ cos θ).
    let roll = gravity_dir.y.atan2(gravity_dir.z);
    let pitch = (-gravity_dir.x).atan2(gravity_dir.y.hypot(gravity_dir.z));
    UnitQuaternion::from_euler_angles(roll, pitch, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = Airframe::GRAVITY_M_S2;
    const DT_US: u64 = 4_000;

    /// The specific force a resting IMU at this roll and pitch reads.
    fn resting_accel(roll: f64, pitch: f64) -> [f64; 3] {
        [
            G * pitch.sin(),
            -G * roll.sin() * pitch.cos(),
            -G * roll.cos() * pitch.cos(),
        ]
    }

    fn sample(k: u64, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> ImuSample {
        ImuSample {
            t: SimTime::from_micros(k * DT_US),
            gyro_rad_s,
            accel_m_s2,
        }
    }

    #[test]
    fn first_sample_levels_to_the_accelerometer() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let (roll, pitch) = (0.3, -0.2);
        let e = est
            .update(&sample(1, [0.0; 3], resting_accel(roll, pitch)))
            .unwrap();
        assert!((e.roll_rad - roll).abs() < 1e-9 && (e.pitch_rad - pitch).abs() < 1e-9);
        assert_eq!((e.yaw_rad, e.dt_s), (0.0, 0.0));
    }

    #[test]
    fn converges_to_a_static_tilt_from_the_accelerometer() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        est.update(&sample(0, [0.0; 3], resting_accel(0.0, 0.0)))
            .unwrap();
        let (roll, pitch) = (20f64.to_radians(), -15f64.to_radians());
        let mut e = AttitudeEstimate::default();
        let mut after_1_s = AttitudeEstimate::default();
        for k in 1..=2_500 {
            e = est
                .update(&sample(k, [0.0; 3], resting_accel(roll, pitch)))
                .unwrap();
            if k == 250 {
                after_1_s = e;
            }
        }
        // One time constant (1/k_p = 1 s) removes about two thirds of the error.
        assert!(
            (after_1_s.roll_rad - roll).abs() < 0.5 * roll.abs(),
            "{after_1_s:?}"
        );
        assert!((e.roll_rad - roll).abs() < 0.25f64.to_radians(), "{e:?}");
        assert!((e.pitch_rad - pitch).abs() < 0.25f64.to_radians(), "{e:?}");
        assert!((e.dt_s - 0.004).abs() < 1e-12);
    }

    /// Level, then rolled by the gyro to 40 mrad and held there for a second while the
    /// vehicle accelerates sideways: its accelerometer reads the thrust axis as vertical.
    /// The roll the estimate keeps at the end, rad.
    fn roll_kept_accelerating(airborne_gain_ratio: f64) -> f64 {
        let mut est = AttitudeEstimator::new(EstimatorConfig {
            airborne_gain_ratio,
            ..EstimatorConfig::default()
        })
        .unwrap();
        est.update(&sample(0, [0.0; 3], resting_accel(0.0, 0.0)))
            .unwrap();
        est.set_airborne(true);
        let thrust_axis = [0.0, 0.0, -G / 0.04f64.cos()];
        // 0.04 rad in 0.1 s (25 samples of 4 ms), then held for 1 s.
        let mut e = AttitudeEstimate::default();
        for k in 1..=275 {
            let gyro = if k <= 25 { [0.4, 0.0, 0.0] } else { [0.0; 3] };
            e = est.update(&sample(k, gyro, thrust_axis)).unwrap();
        }
        e.roll_rad
    }

    #[test]
    fn airborne_it_keeps_a_tilt_the_accelerometer_cannot_see() {
        // With the ground's gains the estimate loses two thirds of the tilt in a second
        // (k_p = 1/s); with a tenth of them it keeps about nine tenths.
        let ground = roll_kept_accelerating(1.0);
        let airborne = roll_kept_accelerating(0.1);
        assert!(ground < 0.5 * 0.04, "{ground}");
        assert!(airborne > 0.85 * 0.04, "{airborne}");
    }

    #[test]
    fn tracks_a_constant_rate_from_the_gyro() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let yaw_rate = 0.5;
        let level = resting_accel(0.0, 0.0);
        let mut e = AttitudeEstimate::default();
        for k in 0..=500 {
            e = est.update(&sample(k, [0.0, 0.0, yaw_rate], level)).unwrap();
        }
        assert!((e.yaw_rad - yaw_rate * 2.0).abs() < 1e-3, "{e:?}");
        assert!(e.roll_rad.abs() < 1e-6 && e.pitch_rad.abs() < 1e-6, "{e:?}");
        assert!((e.rates_rad_s[2] - yaw_rate).abs() < 1e-3, "{e:?}");

        // A roll at 0.4 rad/s for 1 s with the accelerometer agreeing: the estimate follows.
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let roll_rate = 0.4;
        for k in 0..=250 {
            let roll = roll_rate * (k * DT_US) as f64 * 1e-6;
            e = est
                .update(&sample(k, [roll_rate, 0.0, 0.0], resting_accel(roll, 0.0)))
                .unwrap();
        }
        assert!((e.roll_rad - roll_rate).abs() < 1e-3, "{e:?}");
        assert!((e.rates_rad_s[0] - roll_rate).abs() < 1e-3, "{e:?}");
    }

    #[test]
    fn learns_a_constant_gyro_bias() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let bias = [0.02, -0.03, 0.0];
        let mut e = AttitudeEstimate::default();
        for k in 0..=30_000 {
            e = est
                .update(&sample(k, bias, resting_accel(0.0, 0.0)))
                .unwrap();
        }
        assert!(e.roll_rad.abs() < 0.05f64.to_radians(), "{e:?}");
        assert!(e.pitch_rad.abs() < 0.05f64.to_radians(), "{e:?}");
        assert!(
            e.rates_rad_s[0].abs() < 1e-3 && e.rates_rad_s[1].abs() < 1e-3,
            "{e:?}"
        );
    }

    #[test]
    fn at_rest_it_learns_the_bias_about_every_axis_and_keeps_it_in_flight() {
        let bias = [0.004, -0.006, 0.008];
        let level = resting_accel(0.0, 0.0);
        let flown = |rest_samples: u64| {
            let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
            est.set_resting(true);
            for k in 0..rest_samples {
                // A nudge while resting is motion: the mean starts again after it.
                let gyro = if k == 3 { [0.0, 0.3, 0.0] } else { bias };
                est.update(&sample(k, gyro, level)).unwrap();
            }
            est.set_resting(false);
            let mut e = AttitudeEstimate::default();
            // 60 s of flight on the same biased gyro.
            for k in rest_samples..rest_samples + 15_000 {
                e = est.update(&sample(k, bias, level)).unwrap();
            }
            e
        };
        let rested = flown(50);
        // (the rest's first samples turned it a little before the mean knew the bias)
        assert!(
            rested.rates_rad_s.iter().all(|r| r.abs() < 1e-5),
            "{rested:?}"
        );
        assert!(rested.yaw_rad.abs() < 1e-4, "{rested:?}");
        // Without a rest, gravity cannot tell the bias about Z: yaw drifts with it.
        let unrested = flown(0);
        assert!(
            (unrested.yaw_rad - 0.008 * 60.0).abs() < 0.01,
            "{unrested:?}"
        );
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        est.set_resting(true);
        for k in 0..3 {
            est.update(&sample(k, [0.0, 0.0, 0.3], level)).unwrap();
        }
        // Nothing still seen: no bias learnt.
        let e = est.update(&sample(3, [0.0, 0.0, 0.3], level)).unwrap();
        assert_eq!(e.rates_rad_s, [0.0, 0.0, 0.3]);
    }

    #[test]
    fn at_rest_it_takes_the_imus_tilt_for_the_bodys_level() {
        // An IMU mounted 1° rolled and 0.5° pitched on a vehicle resting level.
        let askew = resting_accel(1f64.to_radians(), 0.5f64.to_radians());
        let rested = |level_at_rest: bool| {
            let config = EstimatorConfig {
                level_at_rest,
                ..EstimatorConfig::default()
            };
            let mut est = AttitudeEstimator::new(config).unwrap();
            est.set_resting(true);
            let mut e = AttitudeEstimate::default();
            for k in 0..500 {
                e = est.update(&sample(k, [0.0; 3], askew)).unwrap();
            }
            est.set_resting(false);
            // In flight the levelling stays.
            for k in 500..1000 {
                e = est.update(&sample(k, [0.0; 3], askew)).unwrap();
            }
            e
        };
        let levelled = rested(true);
        assert!(
            levelled.roll_rad.abs() < 1e-6 && levelled.pitch_rad.abs() < 1e-6,
            "{levelled:?}"
        );
        // The specific force it gives out is the levelled one: all of g along body Z.
        let [fx, fy, fz] = levelled.accel_m_s2;
        assert!(fx.abs() < 1e-6 && fy.abs() < 1e-6, "{levelled:?}");
        assert!((fz + G).abs() < 1e-6, "{levelled:?}");
        let [fx, _, _] = rested(false).accel_m_s2;
        assert!((fx - askew[0]).abs() < 1e-12, "{fx} {askew:?}");
        let raw = rested(false);
        assert!((raw.roll_rad - 1f64.to_radians()).abs() < 1e-3, "{raw:?}");
        assert!(
            (raw.pitch_rad - 0.5f64.to_radians()).abs() < 1e-3,
            "{raw:?}"
        );
    }

    #[test]
    fn rejects_and_counts_absurd_samples() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let level = resting_accel(0.0, 0.0);
        let good = est.update(&sample(10, [0.0; 3], level)).unwrap();
        let bad = [
            (
                sample(11, [f64::NAN, 0.0, 0.0], level),
                ImuRejected::NonFinite,
            ),
            (
                sample(12, [0.0; 3], [0.0, f64::INFINITY, -G]),
                ImuRejected::NonFinite,
            ),
            (
                sample(13, [0.0, 0.0, -40.0], level),
                ImuRejected::GyroBeyondFullScale {
                    rad_s: -40.0,
                    limit_rad_s: 35.0,
                },
            ),
            (
                sample(14, [0.0; 3], [0.0, 0.0, -20.0 * G]),
                ImuRejected::AccelBeyondFullScale {
                    m_s2: -20.0 * G,
                    limit_m_s2: 16.0 * G,
                },
            ),
            (
                sample(10, [0.0; 3], level),
                ImuRejected::NotAfterPrevious {
                    t_us: 40_000,
                    previous_us: 40_000,
                },
            ),
            (
                sample(9, [0.0; 3], level),
                ImuRejected::NotAfterPrevious {
                    t_us: 36_000,
                    previous_us: 40_000,
                },
            ),
        ];
        for (s, expected) in &bad {
            assert_eq!(est.update(s).unwrap_err(), *expected);
        }
        assert_eq!(est.rejected(), bad.len() as u64);
        // Nothing moved: the next good sample continues from the last accepted one.
        let next = est.update(&sample(11, [0.0; 3], level)).unwrap();
        assert_eq!(
            (next.roll_rad, next.pitch_rad, next.yaw_rad),
            (0.0, 0.0, 0.0)
        );
        assert_eq!(good.dt_s, 0.0);
        assert!((next.dt_s - 0.004).abs() < 1e-12);
    }

    #[test]
    fn clamps_the_step_to_the_configured_range() {
        let mut est = AttitudeEstimator::new(EstimatorConfig::default()).unwrap();
        let level = resting_accel(0.0, 0.0);
        est.update(&sample(0, [0.0; 3], level)).unwrap();
        let gap = ImuSample {
            t: SimTime::from_micros(2_000_000),
            gyro_rad_s: [0.0, 0.0, 1.0],
            accel_m_s2: level,
        };
        let e = est.update(&gap).unwrap();
        assert_eq!(e.dt_s, 0.02);
        assert!((e.yaw_rad - 0.02).abs() < 1e-9);
        let close = ImuSample {
            t: SimTime::from_micros(2_000_001),
            ..gap
        };
        assert_eq!(est.update(&close).unwrap().dt_s, 1e-4);
    }

    #[test]
    fn config_parses_partially_and_names_bad_fields() {
        let c: EstimatorConfig = toml::from_str("kp_per_s = 2.0").unwrap();
        assert_eq!(c.kp_per_s, 2.0);
        assert_eq!(c.max_dt_s, EstimatorConfig::default().max_dt_s);
        c.validate().unwrap();
        assert!(toml::from_str::<EstimatorConfig>("kp = 2.0").is_err());
        let bad = EstimatorConfig {
            ki_per_s2: -1.0,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("estimator.ki_per_s2")
        );
        let inverted = EstimatorConfig {
            max_dt_s: 1e-5,
            ..Default::default()
        };
        assert!(
            inverted
                .validate()
                .unwrap_err()
                .to_string()
                .contains("max_dt_s")
        );
    }
}
