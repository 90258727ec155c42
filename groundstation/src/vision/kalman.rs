//! The discrete Kalman filter of eq. 8–11 that takes the rotation out of the mean flow.
//!
//! State x = [Ṽ_OF (2, px/s); W (3, rad/s)]: the mean translational flow of eq. 9–10 and
//! the body rates in the camera's axes. Dynamics (eq. 8): x_k = x_{k−1} + v, a random
//! walk whose covariance grows with the time step, Q dt with Q = diag(q_V², q_V², q_W²,
//! q_W², q_W²). Measurement (eq. 11): z = [OF̄ (2); W_IMU (3)] = H x + v with
//!
//!   H = [ I₂  K_R ]      R = [ f(σ, n_d, N_d)   0          ]   (eq. 12)
//!       [ 0   I₃  ]          [ 0                σ_gyro² I₃ ]
//!
//! K_R and f come with each frame from [`super::outliers::InlierSet`], since they depend
//! on which points survived the gate. A frame that did not arrive is a predict-only step:
//! the state holds and the covariance grows by Q dt, so a stale estimate says so.
//!
//! Written directly on nalgebra rather than with `adskalman`: H and R change every frame
//! (the inlier set changes K_R and f), the step is five lines of matrix algebra, and the
//! workspace already has nalgebra. The update uses the Joseph form, which keeps the
//! covariance symmetric positive definite; S is inverted through its Cholesky factor.

use nalgebra::{Matrix2, Matrix2x3, Matrix5, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::outliers::InlierSet;
use super::{ConfigError, positive};

const SECTION: &str = "vision.kalman";

type Vector5 = SVector<f64, 5>;

/// The `[vision.kalman]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanConfig {
    /// q_V: how fast the translational flow may wander, px/s per √s.
    pub flow_random_walk_px_s_per_sqrt_s: f64,
    /// q_W: how fast the body rates may wander, rad/s per √s.
    pub rate_random_walk_rad_s_per_sqrt_s: f64,
    /// The gyro's noise, the √R_imu of eq. 12, rad/s.
    pub gyro_noise_rad_s: f64,
    /// The translational flow's standard deviation before the first frame, px/s.
    pub initial_flow_std_px_s: f64,
    /// The body rates' standard deviation before the first frame, rad/s.
    pub initial_rate_std_rad_s: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self {
            flow_random_walk_px_s_per_sqrt_s: 20.0,
            rate_random_walk_rad_s_per_sqrt_s: 2.0,
            gyro_noise_rad_s: 0.01,
            initial_flow_std_px_s: 100.0,
            initial_rate_std_rad_s: 1.0,
        }
    }
}

impl KalmanConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(
            SECTION,
            "flow_random_walk_px_s_per_sqrt_s",
            self.flow_random_walk_px_s_per_sqrt_s,
        )?;
        positive(
            SECTION,
            "rate_random_walk_rad_s_per_sqrt_s",
            self.rate_random_walk_rad_s_per_sqrt_s,
        )?;
        positive(SECTION, "gyro_noise_rad_s", self.gyro_noise_rad_s)?;
        positive(SECTION, "initial_flow_std_px_s", self.initial_flow_std_px_s)?;
        positive(
            SECTION,
            "initial_rate_std_rad_s",
            self.initial_rate_std_rad_s,
        )
    }
}

/// One frame's measurement, eq. 11–12.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowMeasurement {
    /// OF̄: the mean raw flow over the inliers, px/s.
    pub mean_flow_px_s: Vector2<f64>,
    /// f(σ, n_d, N_d) of eq. 12: the covariance of `mean_flow_px_s`, (px/s)².
    pub flow_covariance_px2_s2: Matrix2<f64>,
    /// K_R of eq. 11 over the same inliers, px/s per rad/s.
    pub k_r: Matrix2x3<f64>,
    /// W_IMU: the gyro in the camera's axes, rad/s.
    pub gyro_rad_s: Vector3<f64>,
}

impl FlowMeasurement {
    /// The measurement of a gated frame with the gyro reading `gyro_rad_s` (camera axes).
    pub fn from_inliers(inliers: &InlierSet, gyro_rad_s: Vector3<f64>) -> Self {
        Self {
            mean_flow_px_s: inliers.mean_flow_px_s,
            flow_covariance_px2_s2: inliers.flow_covariance_px2_s2,
            k_r: inliers.rotation.k_r(),
            gyro_rad_s,
        }
    }
}

/// Why a step was not taken; the filter is left as it was.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum KalmanError {
    /// A NaN or infinite value in the measurement or the time.
    #[error("the measurement or its time holds a NaN or infinite value")]
    NonFinite,
    /// The step's time is before the previous one.
    #[error("time went backwards: {t_s} s after {previous_s} s")]
    TimeWentBackwards {
        /// This step's time, s.
        t_s: f64,
        /// The previous step's time, s.
        previous_s: f64,
    },
    /// H P Hᵀ + R is not positive definite (a negative or broken covariance was given).
    #[error("the innovation covariance is not positive definite")]
    InnovationNotPositiveDefinite,
}

/// The filter's output after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowEstimate {
    /// Ṽ_OF of eq. 10: the mean translational flow, px/s.
    pub translational_flow_px_s: Vector2<f64>,
    /// Its standard deviation per axis, px/s.
    pub translational_flow_std_px_s: Vector2<f64>,
    /// W: the body rates, rad/s.
    pub body_rates_rad_s: Vector3<f64>,
    /// Time since the last frame was fused, s (0 on a frame).
    pub staleness_s: f64,
}

/// The filter of eq. 8–11.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowKalman {
    config: KalmanConfig,
    x: Vector5,
    p: Matrix5<f64>,
    last_t_s: Option<f64>,
    last_update_t_s: Option<f64>,
}

impl FlowKalman {
    /// A filter at zero flow and rate with the configured initial uncertainty.
    pub fn new(config: KalmanConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let (v, w) = (config.initial_flow_std_px_s, config.initial_rate_std_rad_s);
        Ok(Self {
            config,
            x: Vector5::zeros(),
            p: Matrix5::from_diagonal(&Vector5::new(v * v, v * v, w * w, w * w, w * w)),
            last_t_s: None,
            last_update_t_s: None,
        })
    }

    /// Advances to `t_s` (eq. 8) and fuses `measurement` if a frame arrived (eq. 11); with
    /// `None` only the covariance grows. The first call only sets the time.
    pub fn step(
        &mut self,
        t_s: f64,
        measurement: Option<&FlowMeasurement>,
    ) -> Result<FlowEstimate, KalmanError> {
        if !t_s.is_finite() {
            return Err(KalmanError::NonFinite);
        }
        let dt_s = match self.last_t_s {
            Some(previous_s) if t_s < previous_s => {
                return Err(KalmanError::TimeWentBackwards { t_s, previous_s });
            }
            Some(previous_s) => t_s - previous_s,
            None => 0.0,
        };
        let mut next = self.clone();
        next.predict(dt_s);
        next.last_t_s = Some(t_s);
        if let Some(m) = measurement {
            next.update(m)?;
            next.last_update_t_s = Some(t_s);
        }
        *self = next;
        Ok(self.estimate())
    }

    /// Eq. 8 over `dt_s`: the state holds, the covariance grows by Q dt.
    fn predict(&mut self, dt_s: f64) {
        let (v, w) = (
            self.config.flow_random_walk_px_s_per_sqrt_s,
            self.config.rate_random_walk_rad_s_per_sqrt_s,
        );
        let q = Vector5::new(v * v, v * v, w * w, w * w, w * w) * dt_s;
        self.p += Matrix5::from_diagonal(&q);
    }

    /// Eq. 11 fused by the Joseph-form update.
    fn update(&mut self, m: &FlowMeasurement) -> Result<(), KalmanError> {
        let finite = m
            .mean_flow_px_s
            .iter()
            .chain(m.flow_covariance_px2_s2.iter())
            .chain(m.k_r.iter())
            .chain(m.gyro_rad_s.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(KalmanError::NonFinite);
        }
        let mut h = Matrix5::<f64>::identity();
        h.fixed_view_mut::<2, 3>(0, 2).copy_from(&m.k_r);
        let mut r = Matrix5::<f64>::zeros();
        r.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&m.flow_covariance_px2_s2);
        let g = self.config.gyro_noise_rad_s * self.config.gyro_noise_rad_s;
        r.fixed_view_mut::<3, 3>(2, 2)
            .copy_from(&(SMatrix::<f64, 3, 3>::identity() * g));
        let z = Vector5::new(
            m.mean_flow_px_s.x,
            m.mean_flow_px_s.y,
            m.gyro_rad_s.x,
            m.gyro_rad_s.y,
            m.gyro_rad_s.z,
        );
        let s = h * self.p * h.transpose() + r;
        let s = (s + s.transpose()) * 0.5;
        let chol = s
            .cholesky()
            .ok_or(KalmanError::InnovationNotPositiveDefinite)?;
        // K = P Hᵀ S⁻¹, i.e. Kᵀ = S⁻¹ H P (S and P symmetric).
        let gain = chol.solve(&(h * self.p)).transpose();
        self.x += gain * (z - h * self.x);
        let a = Matrix5::identity() - gain * h;
        let p = a * self.p * a.transpose() + gain * r * gain.transpose();
        self.p = (p + p.transpose()) * 0.5;
        Ok(())
    }

    /// The current estimate.
    pub fn estimate(&self) -> FlowEstimate {
        FlowEstimate {
            translational_flow_px_s: self.x.fixed_rows::<2>(0).into(),
            translational_flow_std_px_s: Vector2::new(self.p[(0, 0)].sqrt(), self.p[(1, 1)].sqrt()),
            body_rates_rad_s: self.x.fixed_rows::<3>(2).into(),
            staleness_s: match (self.last_t_s, self.last_update_t_s) {
                (Some(t), Some(u)) => t - u,
                _ => f64::INFINITY,
            },
        }
    }

    /// The state's covariance P, ordered [Ṽ_x, Ṽ_y, ω_x, ω_y, ω_z].
    pub fn covariance(&self) -> &Matrix5<f64> {
        &self.p
    }

    /// The translational flow's state and covariance times `factor`: the same speed at a
    /// depth 1 / `factor` times the last, when the depth the flows are expressed at changes
    /// ([`super::surfaces`]); ignored unless `factor` is finite and positive.
    pub fn rescale_flow(&mut self, factor: f64) {
        if !(factor.is_finite() && factor > 0.0) {
            return;
        }
        let d = Matrix5::from_diagonal(&Vector5::new(factor, factor, 1.0, 1.0, 1.0));
        self.x = d * self.x;
        self.p = d * self.p * d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::FlowSample;
    use crate::vision::outliers::{OutlierConfig, select_inliers};
    use crate::vision::rotation::rotational_flow_matrix;
    use crate::vision::testing::{Noise, grid};

    const F: f64 = 200.0;
    const DT: f64 = 1.0 / 30.0;

    /// A shifted mesh (so that K_R has every term) moving at `flow` and rotating at `omega`.
    fn measurement(flow: Vector2<f64>, omega: Vector3<f64>, noise: &mut Noise) -> FlowMeasurement {
        let samples: Vec<FlowSample> = grid(7, 5, 25.0, [40.0, -20.0])
            .into_iter()
            .map(|p| {
                let p = Vector2::from(p);
                let n = Vector2::new(noise.gauss(1.0), noise.gauss(1.0));
                FlowSample {
                    position_px: p,
                    flow_px_s: flow + rotational_flow_matrix(p, F) * omega + n,
                }
            })
            .collect();
        let gyro = omega + Vector3::new(noise.gauss(0.01), noise.gauss(0.01), noise.gauss(0.01));
        let set = select_inliers(&samples, F, gyro, &OutlierConfig::default()).unwrap();
        FlowMeasurement::from_inliers(&set, gyro)
    }

    fn filter() -> FlowKalman {
        FlowKalman::new(KalmanConfig::default()).unwrap()
    }

    /// Runs 200 frames of `flow` and `omega`; gives the last measurement and the mean of the
    /// last 100 estimates (the gyro's noise, through K_R, moves each one by ~2 px/s).
    fn run(seed: u64, flow: Vector2<f64>, omega: Vector3<f64>) -> (FlowMeasurement, FlowEstimate) {
        let mut kf = filter();
        let mut noise = Noise::new(seed);
        let (mut last, mut flow_sum, mut rate_sum) = (None, Vector2::zeros(), Vector3::zeros());
        for k in 0..200 {
            let m = measurement(flow, omega, &mut noise);
            let e = kf.step(k as f64 * DT, Some(&m)).unwrap();
            assert!(e.translational_flow_px_s.iter().all(|v| v.is_finite()));
            if k >= 100 {
                flow_sum += e.translational_flow_px_s;
                rate_sum += e.body_rates_rad_s;
            }
            last = Some((m, e));
        }
        let (m, mut e) = last.unwrap();
        e.translational_flow_px_s = flow_sum / 100.0;
        e.body_rates_rad_s = rate_sum / 100.0;
        (m, e)
    }

    #[test]
    fn converges_to_a_constant_translational_flow() {
        let truth = Vector2::new(30.0, -12.0);
        let (_, e) = run(7, truth, Vector3::zeros());
        assert!((e.translational_flow_px_s - truth).norm() < 0.5, "{e:?}");
        assert!(e.body_rates_rad_s.norm() < 0.005, "{e:?}");
        assert!(e.translational_flow_std_px_s.x < 3.0, "{e:?}");
        assert_eq!(e.staleness_s, 0.0);
    }

    #[test]
    fn a_pure_rotation_is_compensated_by_the_gyro() {
        let omega = Vector3::new(0.4, -0.3, 0.6);
        let (m, e) = run(8, Vector2::zeros(), omega);
        assert!(m.mean_flow_px_s.norm() > 50.0, "{}", m.mean_flow_px_s);
        assert!(e.translational_flow_px_s.norm() < 0.5, "{e:?}");
        assert!((e.body_rates_rad_s - omega).norm() < 0.005, "{e:?}");
    }

    #[test]
    fn a_missing_frame_grows_the_covariance() {
        let mut kf = filter();
        let mut noise = Noise::new(9);
        for k in 0..30 {
            let m = measurement(Vector2::new(5.0, 5.0), Vector3::zeros(), &mut noise);
            kf.step(k as f64 * DT, Some(&m)).unwrap();
        }
        let before = *kf.covariance();
        let state = kf.estimate();
        let gap = 0.5;
        let e = kf.step(29.0 * DT + gap, None).unwrap();
        let c = KalmanConfig::default();
        let grown = kf.covariance() - before;
        let q_v = c.flow_random_walk_px_s_per_sqrt_s.powi(2) * gap;
        let q_w = c.rate_random_walk_rad_s_per_sqrt_s.powi(2) * gap;
        assert!((grown[(0, 0)] - q_v).abs() < 1e-9 && (grown[(4, 4)] - q_w).abs() < 1e-9);
        assert_eq!(e.translational_flow_px_s, state.translational_flow_px_s);
        assert!(e.translational_flow_std_px_s.x > state.translational_flow_std_px_s.x);
        assert!((e.staleness_s - gap).abs() < 1e-12);
    }

    #[test]
    fn bad_steps_leave_the_filter_as_it_was() {
        let mut kf = filter();
        let mut noise = Noise::new(10);
        let m = measurement(Vector2::new(1.0, 2.0), Vector3::zeros(), &mut noise);
        kf.step(1.0, Some(&m)).unwrap();
        let before = kf.clone();
        assert_eq!(
            kf.step(0.5, None),
            Err(KalmanError::TimeWentBackwards {
                t_s: 0.5,
                previous_s: 1.0
            })
        );
        let mut nan = m;
        nan.mean_flow_px_s.x = f64::NAN;
        assert_eq!(kf.step(1.1, Some(&nan)), Err(KalmanError::NonFinite));
        let mut negative = m;
        negative.flow_covariance_px2_s2 = Matrix2::identity() * -1e9;
        assert_eq!(
            kf.step(1.1, Some(&negative)),
            Err(KalmanError::InnovationNotPositiveDefinite)
        );
        assert_eq!(kf, before);
        assert!(filter().estimate().staleness_s.is_infinite());
    }

    #[test]
    fn a_rescale_scales_the_flow_and_its_uncertainty_not_the_rates() {
        let mut kf = filter();
        let mut noise = Noise::new(11);
        let m = measurement(
            Vector2::new(-20.0, 4.0),
            Vector3::new(0.1, 0.0, 0.0),
            &mut noise,
        );
        kf.step(1.0, Some(&m)).unwrap();
        let before = kf.estimate();
        let p = *kf.covariance();
        kf.rescale_flow(2.8);
        let after = kf.estimate();
        assert!(
            (after.translational_flow_px_s - before.translational_flow_px_s * 2.8).norm() < 1e-9
        );
        assert_eq!(after.body_rates_rad_s, before.body_rates_rad_s);
        assert!((kf.covariance()[(0, 0)] - p[(0, 0)] * 2.8 * 2.8).abs() < 1e-9);
        assert!((kf.covariance()[(0, 2)] - p[(0, 2)] * 2.8).abs() < 1e-12);
        assert_eq!(kf.covariance()[(2, 2)], p[(2, 2)]);
        let kept = kf.clone();
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            kf.rescale_flow(bad);
        }
        assert_eq!(kf, kept);
    }
}
