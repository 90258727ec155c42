//! The attitude trim: a bounded integral of the angle error added to the torques of eq.
//! 33–35. The paper's law is a saturated PD, which holds a constant disturbance torque (a
//! rotor stronger than the others, a mass off centre) only with a standing angle error
//! d / K₁: about 1° for a 3 % mismatch of one rotor, and the vehicle then slides until the
//! flow loop (eq. 40) has integrated the tilt away. Every flight controller trims this in
//! its attitude or rate loop; this is ours, a departure from the paper.
//!
//! Per axis, τ_trim ← clamp(τ_trim − K₀ e dt, ±bound), with e the angle error of eq.
//! 33–35 (yaw wrapped). It integrates only in the air (above `min_altitude_m`, where the
//! floor no longer holds the vehicle) and is forgotten when the motors stop.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, positive, within};

const SECTION: &str = "attitude_trim";

/// The `[attitude_trim]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrimConfig {
    /// Trim at all (false: the paper's PD alone).
    pub enabled: bool,
    /// K₀ on roll and pitch, N·m per rad·s of integrated angle error: with K₁ = 0.75 and
    /// K₂ = 0.17 an integral time K₁ / K₀ of 0.75 s, well inside the Routh bound K₁ K₂ / J
    /// (10.6 N·m/(rad·s) with J = 0.012 kg·m²).
    pub tilt_gain_nm_per_rad_s: f64,
    /// K₀ on yaw, N·m per rad·s.
    pub yaw_gain_nm_per_rad_s: f64,
    /// The most trim on roll and pitch, N·m (a rotor 10 % off at hover is 0.04 N·m).
    pub tilt_bound_nm: f64,
    /// The most trim on yaw, N·m.
    pub yaw_bound_nm: f64,
    /// It integrates only above this altitude, m: once off the floor, which holds the
    /// vehicle level (or not, on a slope) while it touches it.
    pub min_altitude_m: f64,
}

impl Default for TrimConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            tilt_gain_nm_per_rad_s: 1.0,
            yaw_gain_nm_per_rad_s: 0.1,
            tilt_bound_nm: 0.1,
            yaw_bound_nm: 0.03,
            min_altitude_m: 0.05,
        }
    }
}

impl TrimConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, value) in [
            ("tilt_gain_nm_per_rad_s", self.tilt_gain_nm_per_rad_s),
            ("yaw_gain_nm_per_rad_s", self.yaw_gain_nm_per_rad_s),
            ("tilt_bound_nm", self.tilt_bound_nm),
            ("yaw_bound_nm", self.yaw_bound_nm),
        ] {
            positive(SECTION, field, value)?;
        }
        within(SECTION, "min_altitude_m", self.min_altitude_m, 0.0, 10.0)
    }
}

/// The trim's state: the integral torque per axis, N·m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeTrim {
    torque_nm: [f64; 3],
}

impl AttitudeTrim {
    /// The trim torques after one step of `dt_s` with the angle errors `error_rad`
    /// (estimate − reference, roll, pitch, yaw wrapped) at `altitude_m`.
    pub fn update(
        &mut self,
        config: &TrimConfig,
        error_rad: [f64; 3],
        dt_s: f64,
        altitude_m: f64,
    ) -> [f64; 3] {
        if !config.enabled {
            return [0.0; 3];
        }
        let airborne = altitude_m > config.min_altitude_m;
        if airborne && dt_s.is_finite() && dt_s > 0.0 && error_rad.iter().all(|e| e.is_finite()) {
            let gains = [
                config.tilt_gain_nm_per_rad_s,
                config.tilt_gain_nm_per_rad_s,
                config.yaw_gain_nm_per_rad_s,
            ];
            let bounds = [
                config.tilt_bound_nm,
                config.tilt_bound_nm,
                config.yaw_bound_nm,
            ];
            for i in 0..3 {
                self.torque_nm[i] = (self.torque_nm[i] - gains[i] * error_rad[i] * dt_s)
                    .clamp(-bounds[i], bounds[i]);
            }
        }
        self.torque_nm
    }

    /// Forgets the trim (the motors stopped).
    pub fn reset(&mut self) {
        self.torque_nm = [0.0; 3];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_integrates_the_error_within_its_bound_and_only_in_the_air() {
        let config = TrimConfig::default();
        let mut trim = AttitudeTrim::default();
        // On the floor: nothing.
        assert_eq!(trim.update(&config, [0.1, 0.1, 0.1], 0.01, 0.02), [0.0; 3]);
        // In the air: −K₀ e dt a step.
        let t = trim.update(&config, [0.1, -0.2, 0.1], 0.01, 1.0);
        assert!((t[0] + 1.0 * 0.1 * 0.01).abs() < 1e-15);
        assert!((t[1] - 1.0 * 0.2 * 0.01).abs() < 1e-15);
        assert!((t[2] + 0.1 * 0.1 * 0.01).abs() < 1e-15);
        // Held at its bound.
        for _ in 0..10_000 {
            trim.update(&config, [1.0, -1.0, 1.0], 0.01, 1.0);
        }
        assert_eq!(
            trim.update(&config, [0.0; 3], 0.01, 1.0),
            [-0.1, 0.1, -0.03]
        );
        // A bad input leaves it as it is; a reset forgets it.
        assert_eq!(
            trim.update(&config, [f64::NAN; 3], 0.01, 1.0),
            [-0.1, 0.1, -0.03]
        );
        trim.reset();
        assert_eq!(trim.update(&config, [0.0; 3], 0.01, 1.0), [0.0; 3]);
        let off = TrimConfig {
            enabled: false,
            ..config
        };
        assert_eq!(trim.update(&off, [1.0; 3], 0.01, 1.0), [0.0; 3]);
    }

    /// Roll flown as a double integrator (the default airframe's inertia and motor lag, the
    /// law at 250 Hz) against a constant torque of `disturbance_nm`; the roll angle after
    /// `duration_s`.
    fn standing_roll_rad(config: &TrimConfig, disturbance_nm: f64, duration_s: f64) -> f64 {
        use crate::control::attitude::{AttitudeGains, AttitudeReference, torques_nm};
        use crate::estimator::AttitudeEstimate;
        let airframe = protocol::airframe::Airframe::default();
        let gains = AttitudeGains::default();
        let (dt, substeps) = (0.004, 8);
        let (mut angle, mut rate, mut torque) = (0.0f64, 0.0f64, 0.0f64);
        let mut trim = AttitudeTrim::default();
        for _ in 0..(duration_s / dt) as usize {
            let estimate = AttitudeEstimate {
                roll_rad: angle,
                rates_rad_s: [rate, 0.0, 0.0],
                dt_s: dt,
                ..AttitudeEstimate::default()
            };
            let pd = torques_nm(&gains, &estimate, &AttitudeReference::default())[0];
            let command = pd + trim.update(config, [angle, 0.0, 0.0], dt, 1.0)[0];
            let h = dt / f64::from(substeps);
            for _ in 0..substeps {
                torque += (command - torque) * h / airframe.motor_time_constant_s;
                rate += (torque + disturbance_nm) / airframe.inertia_kg_m2[0] * h;
                angle += rate * h;
            }
        }
        angle
    }

    #[test]
    fn the_trim_takes_up_a_constant_torque_the_pd_law_leaves_standing() {
        // One rotor 5 % strong at hover: 0.05 × 2.94 N × 0.141 m ≈ 0.02 N·m.
        let d = 0.02;
        let pd_only = TrimConfig {
            enabled: false,
            ..TrimConfig::default()
        };
        let standing = standing_roll_rad(&pd_only, d, 10.0);
        assert!(
            (standing - d / 0.75).abs() < 1e-3,
            "the PD law: d / K₁, {standing}"
        );
        let trimmed = standing_roll_rad(&TrimConfig::default(), d, 10.0);
        assert!(
            trimmed.abs() < 0.05 * standing.abs(),
            "{trimmed} vs {standing}"
        );
    }

    #[test]
    fn bad_values_are_named() {
        let bad = TrimConfig {
            tilt_bound_nm: 0.0,
            ..TrimConfig::default()
        };
        let error = bad.validate().unwrap_err().to_string();
        assert!(error.contains("attitude_trim.tilt_bound_nm"), "{error}");
        assert!(TrimConfig::default().validate().is_ok());
    }
}
