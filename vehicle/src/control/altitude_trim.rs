//! The altitude trim: a bounded integral of the altitude error added to the commanded
//! acceleration of eq. 38. The paper's law feeds the weight m g forward with the mass the
//! vehicle believes; a vehicle a few per cent heavier, or rotors a few per cent weaker,
//! then hovers below its reference by the deficit over k₂ (5 % of g is 0.12 m with
//! k₂ = 4/s²), and the take-off, which waits for the reference, never ends. Flight
//! controllers learn the hover thrust; this is ours, a departure from the paper.
//!
//! a_trim ← clamp(a_trim − kᵢ (z − z_ref) dt, ±bound), only in the air (above
//! `min_altitude_m`); forgotten when the motors stop. With k₁ = k₂ = 4 the loop
//! s³ + k₁ s² + k₂ s + kᵢ is stable for kᵢ < k₁ k₂ = 16; kᵢ = 2 gives poles at −2.9 and
//! −0.55 ± 0.6 i, a take-off that arrives within a few seconds on a plant 5 % off.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, positive, within};

const SECTION: &str = "altitude_trim";

/// The `[altitude_trim]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AltitudeTrimConfig {
    /// Trim at all (false: the paper's law alone).
    pub enabled: bool,
    /// kᵢ, m/s² of trim per m·s of integrated altitude error, 1/s³.
    pub gain_per_s3: f64,
    /// The most trim, m/s² (2 m/s² is a fifth of the weight).
    pub bound_m_s2: f64,
    /// It integrates only above this altitude, m.
    pub min_altitude_m: f64,
}

impl Default for AltitudeTrimConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gain_per_s3: 2.0,
            bound_m_s2: 2.0,
            min_altitude_m: 0.3,
        }
    }
}

impl AltitudeTrimConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "gain_per_s3", self.gain_per_s3)?;
        positive(SECTION, "bound_m_s2", self.bound_m_s2)?;
        within(SECTION, "min_altitude_m", self.min_altitude_m, 0.0, 10.0)
    }
}

/// The trim's state: the acceleration it adds, m/s².
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AltitudeTrim {
    accel_m_s2: f64,
}

impl AltitudeTrim {
    /// The trim after one step of `dt_s` at `altitude_m` towards `altitude_ref_m`, m/s².
    pub fn update(
        &mut self,
        config: &AltitudeTrimConfig,
        altitude_m: f64,
        altitude_ref_m: f64,
        dt_s: f64,
    ) -> f64 {
        if !config.enabled {
            return 0.0;
        }
        let error_m = altitude_m - altitude_ref_m;
        if altitude_m > config.min_altitude_m
            && error_m.is_finite()
            && dt_s.is_finite()
            && dt_s > 0.0
        {
            self.accel_m_s2 = (self.accel_m_s2 - config.gain_per_s3 * error_m * dt_s)
                .clamp(-config.bound_m_s2, config.bound_m_s2);
        }
        self.accel_m_s2
    }

    /// Forgets the trim (the motors stopped).
    pub fn reset(&mut self) {
        self.accel_m_s2 = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::altitude_estimator::AltitudeEstimate;
    use crate::control::altitude::{AltitudeGains, vertical_thrust_n};

    #[test]
    fn it_integrates_within_its_bound_and_only_in_the_air() {
        let config = AltitudeTrimConfig::default();
        let mut trim = AltitudeTrim::default();
        assert_eq!(trim.update(&config, 0.1, 1.0, 0.01), 0.0, "on the floor");
        let a = trim.update(&config, 0.9, 1.0, 0.01);
        assert!((a - 2.0 * 0.1 * 0.01).abs() < 1e-15);
        for _ in 0..100_000 {
            trim.update(&config, 0.5, 1.0, 0.01);
        }
        assert_eq!(trim.update(&config, 1.0, 1.0, 0.01), 2.0);
        assert_eq!(trim.update(&config, f64::NAN, 1.0, 0.01), 2.0);
        trim.reset();
        assert_eq!(trim.update(&config, 1.0, 1.0, 0.01), 0.0);
        let off = AltitudeTrimConfig {
            enabled: false,
            ..config
        };
        assert_eq!(trim.update(&off, 0.5, 1.0, 0.01), 0.0);
        let bad = AltitudeTrimConfig {
            gain_per_s3: 0.0,
            ..config
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("altitude_trim.gain_per_s3")
        );
    }

    /// A vehicle 5 % heavier than believed, flown on eq. 38 with and without the trim: the
    /// altitude after `duration_s`, from 1 m towards 1 m.
    fn settled_altitude_m(config: &AltitudeTrimConfig, duration_s: f64) -> f64 {
        let gains = AltitudeGains::default();
        let (believed_kg, true_kg) = (1.2, 1.26);
        let g = protocol::airframe::Airframe::GRAVITY_M_S2;
        let dt = 0.002;
        let mut state = AltitudeEstimate {
            altitude_m: 1.0,
            vertical_speed_m_s: 0.0,
            surface_m: 0.0,
        };
        let mut trim = AltitudeTrim::default();
        for _ in 0..(duration_s / dt) as usize {
            let a = trim.update(config, state.altitude_m, 1.0, dt);
            let u = vertical_thrust_n(&gains, believed_kg, &state, 1.0, 0.0) + believed_kg * a;
            let accel = u / true_kg - g;
            state.vertical_speed_m_s += accel * dt;
            state.altitude_m += state.vertical_speed_m_s * dt;
        }
        state.altitude_m
    }

    #[test]
    fn the_trim_takes_up_a_weight_the_law_does_not_know() {
        let off = AltitudeTrimConfig {
            enabled: false,
            ..AltitudeTrimConfig::default()
        };
        let sagging = settled_altitude_m(&off, 30.0);
        // The deficit g (1.26 / 1.2 − 1) over k₂: 0.123 m.
        assert!((1.0 - sagging - 0.123).abs() < 0.005, "{sagging}");
        let trimmed = settled_altitude_m(&AltitudeTrimConfig::default(), 30.0);
        assert!((trimmed - 1.0).abs() < 0.005, "{trimmed}");
    }
}
