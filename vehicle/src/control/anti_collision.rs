//! The detecting controller of eq. 41: a prevention angle θ_prev = k_prev·η that slows the
//! frontal displacement as the obstacle ahead closes in.
//!
//! Sign. The paper subtracts θ_prev from a θ_ref that is positive forward; in our frames
//! flying forward is nose down (θ < 0, see [`super::flow_speed`]), so the prevention is
//! *added*: it pitches the nose up, against the forward motion. Only closing in counts
//! (η > 0); moving away gives no prevention. The total pitch stays within the speed loop's
//! tilt limit.
//!
//! Choice of k_prev. The paper picks k_prev so that θ_ref reaches zero "when η represents an
//! imminent danger". With ε_obs the threshold of S_o (eq. 20) and θ_cruise the pitch the
//! speed loop holds at the cruise flow, k_prev = |θ_cruise| / ε_obs brings the pitch to zero
//! as η reaches ε_obs; a larger k_prev brakes earlier and stops farther from the obstacle.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, within};

const SECTION: &str = "anti_collision";

/// The `[anti_collision]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AntiCollisionGains {
    /// k_prev, rad of nose-up pitch per 1/s of η.
    pub k_prev_rad_s: f64,
}

impl Default for AntiCollisionGains {
    fn default() -> Self {
        Self {
            k_prev_rad_s: 0.0384,
        }
    }
}

impl AntiCollisionGains {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        within(SECTION, "k_prev_rad_s", self.k_prev_rad_s, 0.0, 10.0)
    }
}

/// θ_ref with the prevention of eq. 41 applied: `pitch_ref_rad` + k_prev·max(η, 0), within
/// ±`max_tilt_rad`. Without η (no frontal measurement, or a non-finite one) nothing changes
/// here: the caller holds position instead (`crate::flight`).
pub fn prevented_pitch_rad(
    gains: &AntiCollisionGains,
    pitch_ref_rad: f64,
    eta_per_s: Option<f64>,
    max_tilt_rad: f64,
) -> f64 {
    let prevention = eta_per_s
        .filter(|e| e.is_finite())
        .map_or(0.0, |e| gains.k_prev_rad_s * e.max(0.0));
    (pitch_ref_rad + prevention).clamp(-max_tilt_rad, max_tilt_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMIT: f64 = 0.2;

    #[test]
    fn closing_in_pitches_the_nose_up_in_proportion_to_eta() {
        let g = AntiCollisionGains { k_prev_rad_s: 0.1 };
        // Cruising nose down at −0.05 rad; η = 0.2/s gives +0.02 rad.
        let p = prevented_pitch_rad(&g, -0.05, Some(0.2), LIMIT);
        assert!((p + 0.03).abs() < 1e-12, "{p}");
        // η = ε_obs = 0.5/s with k_prev = 0.05 / 0.5: the pitch reaches zero.
        let g = AntiCollisionGains { k_prev_rad_s: 0.1 };
        assert!(prevented_pitch_rad(&g, -0.05, Some(0.5), LIMIT).abs() < 1e-12);
    }

    #[test]
    fn moving_away_or_no_eta_changes_nothing_and_the_limit_holds() {
        let g = AntiCollisionGains { k_prev_rad_s: 0.1 };
        assert_eq!(prevented_pitch_rad(&g, -0.05, Some(-0.3), LIMIT), -0.05);
        assert_eq!(prevented_pitch_rad(&g, -0.05, None, LIMIT), -0.05);
        assert_eq!(prevented_pitch_rad(&g, -0.05, Some(f64::NAN), LIMIT), -0.05);
        assert_eq!(prevented_pitch_rad(&g, 0.15, Some(5.0), LIMIT), LIMIT);
    }

    #[test]
    fn bad_gains_name_the_field() {
        let error = AntiCollisionGains { k_prev_rad_s: -1.0 }
            .validate()
            .unwrap_err()
            .to_string();
        assert!(error.contains("anti_collision.k_prev_rad_s"), "{error}");
    }
}
