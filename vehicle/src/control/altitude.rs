//! The altitude law, eq. 37–39: u = m (σ(−k₁ (ż − ż_ref) − k₂ (z − z_ref)) + g), with z the
//! altitude (up), so the closed loop is z̈ = −k₁ (ż − ż_ref) − k₂ (z − z_ref) (eq. 39) while
//! the commanded acceleration stays inside σ's bound (eq. 36). ż_ref is the reference's rate
//! in the altitude displacement's climb and zero otherwise (the paper's law exactly): fed
//! forward, the climb reaches its rate in about 1 s instead of 2 and without the k₁/k₂ lag.
//! The thrust along body −Z is then divided by cos θ cos φ so that its vertical part is u
//! when tilted, with the cosine floored.

use protocol::airframe::Airframe;
use serde::{Deserialize, Serialize};

use super::saturation::sigma;
use crate::altitude_estimator::AltitudeEstimate;
use crate::error::{ConfigError, positive, within};

const SECTION: &str = "altitude";

/// The `[altitude]` section. The defaults place both closed-loop poles at −2 rad/s
/// (critically damped, a 1 m step settles within 5 cm in about 2.4 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AltitudeGains {
    /// k₁ᶻ on the vertical speed, 1/s.
    pub k1_per_s: f64,
    /// k₂ᶻ on the altitude error, 1/s².
    pub k2_per_s2: f64,
    /// σ's bound on the commanded vertical acceleration, m/s²; below g, so u stays positive.
    pub accel_bound_m_s2: f64,
    /// The floor on cos θ cos φ in the tilt compensation.
    pub min_tilt_cosine: f64,
}

impl Default for AltitudeGains {
    fn default() -> Self {
        Self {
            k1_per_s: 4.0,
            k2_per_s2: 4.0,
            accel_bound_m_s2: 4.0,
            min_tilt_cosine: 0.7,
        }
    }
}

impl AltitudeGains {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "k1_per_s", self.k1_per_s)?;
        positive(SECTION, "k2_per_s2", self.k2_per_s2)?;
        positive(SECTION, "accel_bound_m_s2", self.accel_bound_m_s2)?;
        within(
            SECTION,
            "accel_bound_m_s2",
            self.accel_bound_m_s2,
            0.0,
            Airframe::GRAVITY_M_S2,
        )?;
        positive(SECTION, "min_tilt_cosine", self.min_tilt_cosine)?;
        within(SECTION, "min_tilt_cosine", self.min_tilt_cosine, 0.0, 1.0)
    }
}

/// The vertical thrust u of eq. 38, N, for a vehicle of `mass_kg`, towards `altitude_ref_m`
/// rising at `climb_rate_ref_m_s`.
pub fn vertical_thrust_n(
    gains: &AltitudeGains,
    mass_kg: f64,
    estimate: &AltitudeEstimate,
    altitude_ref_m: f64,
    climb_rate_ref_m_s: f64,
) -> f64 {
    let accel = -gains.k1_per_s * (estimate.vertical_speed_m_s - climb_rate_ref_m_s)
        - gains.k2_per_s2 * (estimate.altitude_m - altitude_ref_m);
    mass_kg * (sigma(gains.accel_bound_m_s2, accel) + Airframe::GRAVITY_M_S2)
}

/// The thrust along body −Z whose vertical part is `vertical_thrust_n` at this attitude:
/// u / max(cos θ cos φ, floor), N.
pub fn tilt_compensated_n(
    gains: &AltitudeGains,
    vertical_thrust_n: f64,
    roll_rad: f64,
    pitch_rad: f64,
) -> f64 {
    vertical_thrust_n / (roll_rad.cos() * pitch_rad.cos()).max(gains.min_tilt_cosine)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::altitude_estimator::{
        AltitudeEstimator, AltitudeEstimatorConfig, vertical_accel_up_m_s2,
    };
    use crate::control::step_response::measure;

    const G: f64 = Airframe::GRAVITY_M_S2;

    fn at(altitude_m: f64, vertical_speed_m_s: f64) -> AltitudeEstimate {
        AltitudeEstimate {
            altitude_m,
            vertical_speed_m_s,
            surface_m: 0.0,
        }
    }

    #[test]
    fn matches_hand_computed_thrust() {
        let g = AltitudeGains::default();
        // Hover at the reference: the weight.
        assert!((vertical_thrust_n(&g, 1.2, &at(1.0, 0.0), 1.0, 0.0) - 1.2 * G).abs() < 1e-12);
        // 0.2 m low, sinking at 0.1 m/s: a = 4·0.1 + 4·0.2 = 1.2 m/s².
        let u = vertical_thrust_n(&g, 1.2, &at(0.8, -0.1), 1.0, 0.0);
        assert!((u - 1.2 * (1.2 + G)).abs() < 1e-12, "{u}");
        // 0.5 m high: a = −2 m/s².
        let u = vertical_thrust_n(&g, 1.2, &at(1.5, 0.0), 1.0, 0.0);
        assert!((u - 1.2 * (G - 2.0)).abs() < 1e-12, "{u}");
        // Climbing at the reference's rate, on the reference: the weight; at rest with a
        // 0.3 m/s climb asked: a = 4·0.3 m/s².
        let u = vertical_thrust_n(&g, 1.2, &at(1.0, 0.3), 1.0, 0.3);
        assert!((u - 1.2 * G).abs() < 1e-12, "{u}");
        let u = vertical_thrust_n(&g, 1.2, &at(1.0, 0.0), 1.0, 0.3);
        assert!((u - 1.2 * (G + 1.2)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn the_commanded_acceleration_saturates() {
        let g = AltitudeGains::default();
        let climb = vertical_thrust_n(&g, 1.2, &at(0.0, 0.0), 10.0, 0.0);
        let sink = vertical_thrust_n(&g, 1.2, &at(10.0, 5.0), 0.0, 0.0);
        assert!((climb - 1.2 * (G + 4.0)).abs() < 1e-12);
        assert!((sink - 1.2 * (G - 4.0)).abs() < 1e-12 && sink > 0.0);
    }

    #[test]
    fn tilt_compensation_divides_by_the_floored_cosine() {
        let g = AltitudeGains::default();
        let (roll, pitch) = (0.2, -0.1);
        let expected = 10.0 / (f64::cos(roll) * f64::cos(pitch));
        assert!((tilt_compensated_n(&g, 10.0, roll, pitch) - expected).abs() < 1e-12);
        assert_eq!(tilt_compensated_n(&g, 10.0, 0.0, 0.0), 10.0);
        // 60° of roll: cos = 0.5 is floored at 0.7.
        let steep = tilt_compensated_n(&g, 10.0, 60f64.to_radians(), 0.0);
        assert!((steep - 10.0 / 0.7).abs() < 1e-12, "{steep}");
        assert!(
            (tilt_compensated_n(&g, 10.0, 0.0, std::f64::consts::PI) - 10.0 / 0.7).abs() < 1e-12
        );
    }

    /// Flies the default airframe's vertical axis, z̈ = u/m − g, with the motors' lag on the
    /// thrust and the law at 250 Hz. With `sensed`, the law sees the altitude estimator fed
    /// with a biased accelerometer and a 25 Hz range sensor (with a deterministic ripple,
    /// and readings lost or absurd now and then); without, the true state. Returns (t, z).
    fn climb(from_m: f64, to_m: f64, duration_s: f64, sensed: bool) -> Vec<(f64, f64)> {
        let airframe = Airframe::default();
        let gains = AltitudeGains::default();
        let mass = airframe.mass_kg;
        let (control_dt, substeps) = (0.004, 8);
        let dt = control_dt / substeps as f64;
        let (mut z, mut v, mut thrust) = (from_m, 0.0, mass * G);
        let mut estimator = AltitudeEstimator::new(AltitudeEstimatorConfig::default()).unwrap();
        estimator.update_range(from_m, 0.0, 0.0).unwrap();
        let mut record = Vec::new();
        for k in 0..(duration_s / control_dt).round() as usize {
            let seen = if sensed {
                estimator.estimate()
            } else {
                at(z, v)
            };
            let command = vertical_thrust_n(&gains, mass, &seen, to_m, 0.0);
            for _ in 0..substeps {
                thrust += (command - thrust) * dt / airframe.motor_time_constant_s;
                v += (thrust / mass - G) * dt;
                z += v * dt;
            }
            // The accelerometer reads 0.1 m/s² off, with a ripple.
            let accel_error = 0.1 + 0.05 * (k as f64 * 0.9).sin();
            let specific_force = [0.0, 0.0, -thrust / mass + accel_error];
            estimator
                .predict(vertical_accel_up_m_s2(specific_force, 0.0, 0.0), control_dt)
                .unwrap();
            if k % 10 == 0 {
                let range = match k / 10 % 13 {
                    5 => f64::NAN,
                    9 => 40.0,
                    _ => z + 0.01 * (k as f64 * 1.7).sin(),
                };
                let fused = estimator.update_range(range, 0.0, 0.0);
                assert_eq!(fused.is_ok(), range < 4.0, "{range}: {fused:?}");
            }
            record.push(((k + 1) as f64 * control_dt, z));
        }
        record
    }

    #[test]
    fn settles_a_1_m_step_on_the_true_state() {
        for (from, to) in [(0.5, 1.5), (1.5, 0.5)] {
            let s = measure(&climb(from, to, 8.0, false), from, to, 0.05);
            assert!(
                s.settling_s < 4.0 && s.overshoot < 0.05,
                "{from}→{to}: {s:?}"
            );
        }
    }

    #[test]
    fn settles_a_1_m_step_on_the_estimated_state() {
        for (from, to) in [(0.5, 1.5), (1.5, 0.5)] {
            let s = measure(&climb(from, to, 8.0, true), from, to, 0.05);
            assert!(
                s.settling_s < 4.0 && s.overshoot < 0.1,
                "{from}→{to}: {s:?}"
            );
        }
    }

    #[test]
    fn config_parses_partially_and_names_bad_fields() {
        let g: AltitudeGains = toml::from_str("k2_per_s2 = 2.25").unwrap();
        assert_eq!((g.k1_per_s, g.k2_per_s2), (4.0, 2.25));
        g.validate().unwrap();
        assert!(toml::from_str::<AltitudeGains>("k3 = 1.0").is_err());
        let bad = AltitudeGains {
            accel_bound_m_s2: 12.0,
            ..Default::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("altitude.accel_bound_m_s2"), "{err}");
    }
}
