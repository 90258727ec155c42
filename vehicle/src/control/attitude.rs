//! The attitude law, eq. 33–35: per axis, τ = −σ₁(K₁ (angle − ref)) − σ₂(K₂ rate), a
//! saturated PD on a double integrator, in body torques N·m.
//!
//! The rates fed back are the body rates p, q, r (the small-angle stand-in for φ̇, θ̇, ψ̇).
//! The yaw error is wrapped to (−π, π] so the vehicle turns the short way. Keeping
//! σ₁ < σ₂ lets the damping term always win, so a large error is flown out at a bounded
//! rate, about σ₁/K₂, instead of winding up.

use serde::{Deserialize, Serialize};

use super::saturation::sigma;
use crate::error::{ConfigError, positive};
use crate::estimator::AttitudeEstimate;

const SECTION: &str = "attitude";

/// One axis's gains and bounds. In TOML a table such as `[attitude.yaw]` must give all four.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisGains {
    /// K₁, N·m per rad of angle error.
    pub angle_gain_nm_per_rad: f64,
    /// K₂, N·m per rad/s of rate.
    pub rate_gain_nm_s_per_rad: f64,
    /// σ₁'s bound on the angle term, N·m.
    pub angle_bound_nm: f64,
    /// σ₂'s bound on the rate term, N·m.
    pub rate_bound_nm: f64,
}

impl AxisGains {
    /// τ = −σ₁(K₁ e) − σ₂(K₂ ω) (eq. 33–35).
    fn torque_nm(&self, angle_error_rad: f64, rate_rad_s: f64) -> f64 {
        -sigma(
            self.angle_bound_nm,
            self.angle_gain_nm_per_rad * angle_error_rad,
        ) - sigma(self.rate_bound_nm, self.rate_gain_nm_s_per_rad * rate_rad_s)
    }
}

/// The `[attitude]` section. The defaults suit the default airframe (inertia 0.012, 0.012,
/// 0.022 kg·m²): roll and pitch ω_n ≈ 8 rad/s with ζ ≈ 0.9, yaw ω_n ≈ 4 rad/s, bounds well
/// inside the torque the rotors give at hover (about 1.6 N·m roll/pitch, 0.19 N·m yaw).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeGains {
    /// Roll φ, eq. 34.
    pub roll: AxisGains,
    /// Pitch θ, eq. 33.
    pub pitch: AxisGains,
    /// Yaw ψ, eq. 35.
    pub yaw: AxisGains,
}

impl Default for AttitudeGains {
    fn default() -> Self {
        let tilt = AxisGains {
            angle_gain_nm_per_rad: 0.75,
            rate_gain_nm_s_per_rad: 0.17,
            angle_bound_nm: 0.3,
            rate_bound_nm: 0.5,
        };
        Self {
            roll: tilt,
            pitch: tilt,
            yaw: AxisGains {
                angle_gain_nm_per_rad: 0.35,
                rate_gain_nm_s_per_rad: 0.16,
                angle_bound_nm: 0.06,
                rate_bound_nm: 0.1,
            },
        }
    }
}

impl AttitudeGains {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let axes = [
            ("roll", &self.roll),
            ("pitch", &self.pitch),
            ("yaw", &self.yaw),
        ];
        for (axis, g) in axes {
            let fields = [
                ("angle_gain_nm_per_rad", g.angle_gain_nm_per_rad),
                ("rate_gain_nm_s_per_rad", g.rate_gain_nm_s_per_rad),
                ("angle_bound_nm", g.angle_bound_nm),
                ("rate_bound_nm", g.rate_bound_nm),
            ];
            for (field, value) in fields {
                positive(SECTION, &format!("{axis}.{field}"), value)?;
            }
        }
        Ok(())
    }
}

/// The attitude to hold.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeReference {
    /// φ_ref, rad (from the lateral flow loop, eq. 40 on roll).
    pub roll_rad: f64,
    /// θ_ref, rad (from the forward flow loop, eq. 40).
    pub pitch_rad: f64,
    /// ψ_ref, rad (the heading to keep; the paper's eq. 35 holds 0).
    pub yaw_rad: f64,
}

/// The angle errors of eq. 33–35, estimate − reference, roll, pitch and yaw (wrapped), rad.
pub fn angle_errors_rad(estimate: &AttitudeEstimate, reference: &AttitudeReference) -> [f64; 3] {
    [
        estimate.roll_rad - reference.roll_rad,
        estimate.pitch_rad - reference.pitch_rad,
        wrap_pi(estimate.yaw_rad - reference.yaw_rad),
    ]
}

/// The body torques about X, Y, Z, N·m, of eq. 33–35.
pub fn torques_nm(
    gains: &AttitudeGains,
    estimate: &AttitudeEstimate,
    reference: &AttitudeReference,
) -> [f64; 3] {
    let [p, q, r] = estimate.rates_rad_s;
    let [roll, pitch, yaw] = angle_errors_rad(estimate, reference);
    [
        gains.roll.torque_nm(roll, p),
        gains.pitch.torque_nm(pitch, q),
        gains.yaw.torque_nm(yaw, r),
    ]
}

/// The angle in (−π, π].
fn wrap_pi(angle_rad: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let wrapped = angle_rad.rem_euclid(tau);
    if wrapped > std::f64::consts::PI {
        wrapped - tau
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use protocol::airframe::Airframe;

    use super::*;
    use crate::control::step_response::measure;

    fn estimate(angles: [f64; 3], rates: [f64; 3]) -> AttitudeEstimate {
        AttitudeEstimate {
            roll_rad: angles[0],
            pitch_rad: angles[1],
            yaw_rad: angles[2],
            rates_rad_s: rates,
            dt_s: 0.004,
            ..AttitudeEstimate::default()
        }
    }

    #[test]
    fn matches_hand_computed_torques() {
        let g = AttitudeGains::default();
        let reference = AttitudeReference {
            roll_rad: 0.1,
            pitch_rad: -0.05,
            yaw_rad: 0.0,
        };
        let t = torques_nm(&g, &estimate([0.2, 0.0, 0.1], [0.5, -0.3, 0.2]), &reference);
        // roll: −0.75·0.1 − 0.17·0.5; pitch: −0.75·0.05 − 0.17·(−0.3);
        // yaw: −0.35·0.1 − 0.16·0.2.
        let expected = [-0.075 - 0.085, -0.0375 + 0.051, -0.035 - 0.032];
        for (a, b) in t.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{t:?} vs {expected:?}");
        }
    }

    #[test]
    fn each_term_saturates_at_its_bound() {
        let g = AttitudeGains::default();
        let far = torques_nm(
            &g,
            &estimate([1.5, -1.5, 3.0], [0.0; 3]),
            &Default::default(),
        );
        assert_eq!(far, [-0.3, 0.3, -0.06]);
        let spinning = torques_nm(
            &g,
            &estimate([0.0; 3], [20.0, -20.0, 20.0]),
            &Default::default(),
        );
        assert_eq!(spinning, [-0.5, 0.5, -0.1]);
        let both = torques_nm(
            &g,
            &estimate([1.5, 0.0, 0.0], [20.0, 0.0, 0.0]),
            &Default::default(),
        );
        assert_eq!(both[0], -0.8);
    }

    #[test]
    fn yaw_turns_the_short_way_across_pi() {
        let g = AttitudeGains::default();
        let reference = AttitudeReference {
            yaw_rad: (-179f64).to_radians(),
            ..Default::default()
        };
        let t = torques_nm(
            &g,
            &estimate([0.0, 0.0, 179f64.to_radians()], [0.0; 3]),
            &reference,
        );
        // ψ − ψ_ref = 358° wraps to −2°: a small positive (nose-right) torque.
        let expected = 0.35 * 2f64.to_radians();
        assert!((t[2] - expected).abs() < 1e-12, "{t:?}");
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-15);
    }

    /// Flies the three axes of the default airframe as double integrators, I ω̇ = τ, with
    /// the motors' first-order lag on the torque and the law at 250 Hz; returns each
    /// axis's (t, angle) record.
    fn fly(
        reference: &AttitudeReference,
        start: [f64; 3],
        duration_s: f64,
    ) -> [Vec<(f64, f64)>; 3] {
        let airframe = Airframe::default();
        let gains = AttitudeGains::default();
        let (control_dt, substeps) = (0.004, 8);
        let dt = control_dt / substeps as f64;
        let (mut angle, mut rate, mut torque) = (start, [0.0; 3], [0.0; 3]);
        let mut record: [Vec<(f64, f64)>; 3] = Default::default();
        let steps = (duration_s / control_dt).round() as usize;
        for k in 0..steps {
            let command = torques_nm(&gains, &estimate(angle, rate), reference);
            for _ in 0..substeps {
                for i in 0..3 {
                    torque[i] += (command[i] - torque[i]) * dt / airframe.motor_time_constant_s;
                    rate[i] += torque[i] / airframe.inertia_kg_m2[i] * dt;
                    angle[i] += rate[i] * dt;
                }
            }
            for i in 0..3 {
                record[i].push(((k + 1) as f64 * control_dt, angle[i]));
            }
        }
        record
    }

    #[test]
    fn settles_a_10_degree_step_on_every_axis() {
        let step = 10f64.to_radians();
        let reference = AttitudeReference {
            roll_rad: step,
            pitch_rad: step,
            yaw_rad: step,
        };
        let record = fly(&reference, [0.0; 3], 3.0);
        for (axis, r) in ["roll", "pitch", "yaw"].iter().zip(&record) {
            let s = measure(r, 0.0, step, 0.5f64.to_radians());
            assert!(s.settling_s < 1.5 && s.overshoot < 0.2, "{axis}: {s:?}");
        }
    }

    #[test]
    fn flies_out_a_saturating_step_without_winding_up() {
        // 40° roll and pitch, 45° yaw: the angle terms saturate, so the vehicle turns at
        // about σ₁/K₂ (1.8 rad/s roll and pitch, 0.4 rad/s yaw) and settles within 1°
        // without large overshoot.
        let reference = AttitudeReference {
            roll_rad: 40f64.to_radians(),
            pitch_rad: -40f64.to_radians(),
            yaw_rad: 45f64.to_radians(),
        };
        let targets = [reference.roll_rad, reference.pitch_rad, reference.yaw_rad];
        let record = fly(&reference, [0.0; 3], 6.0);
        for ((axis, r), target) in ["roll", "pitch", "yaw"].iter().zip(&record).zip(targets) {
            let s = measure(r, 0.0, target, 1f64.to_radians());
            assert!(s.settling_s < 4.0 && s.overshoot < 0.2, "{axis}: {s:?}");
        }
    }

    #[test]
    fn config_parses_partially_and_names_bad_fields() {
        let g: AttitudeGains = toml::from_str(
            "[yaw]\nangle_gain_nm_per_rad = 0.3\nrate_gain_nm_s_per_rad = 0.1\nangle_bound_nm = 0.05\nrate_bound_nm = 0.08\n",
        )
        .unwrap();
        assert_eq!(g.yaw.angle_gain_nm_per_rad, 0.3);
        assert_eq!(g.roll, AttitudeGains::default().roll);
        g.validate().unwrap();
        AttitudeGains::default().validate().unwrap();
        // An axis table must be complete, and unknown names are refused.
        assert!(toml::from_str::<AttitudeGains>("[yaw]\nangle_gain_nm_per_rad = 0.3\n").is_err());
        assert!(toml::from_str::<AttitudeGains>("[roll_axis]\n").is_err());
        let mut bad = AttitudeGains::default();
        bad.pitch.rate_bound_nm = 0.0;
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("attitude.pitch.rate_bound_nm"), "{err}");
    }
}
