//! The optical-flow speed loops, eq. 40: a PI on the downward camera's translational flow
//! that sets the pitch and roll references of the attitude law (eq. 33–34).
//!
//! Signs. The flow of eq. 5–6 is V̄_OFx = −f V_x/Z and V̄_OFy = −f V_y/Z, with V_x, V_y the
//! body's forward and rightward speeds, f the focal length (px) and Z the height: flying
//! forward gives a negative flow. Pitch is positive nose up, which tilts the thrust (along
//! body −Z) backwards, so V̇_x = −g tan θ (eq. 27) and the flow rises with θ:
//! d V̄_OFx/dt = (f g / Z) tan θ. Roll is positive right side down, so V̇_y = g tan φ
//! (eq. 28) and d V̄_OFy/dt = −(f g / Z) tan φ. With e = V̄_OF − V̄_OF ref and positive
//! gains, the stable loops are therefore
//!
//!   θ_ref = −(k_p e_x + k_i ∫e_x dt),   φ_ref = +(k_p e_y + k_i ∫e_y dt),
//!
//! i.e. eq. 40 as printed holds for roll, and for pitch with k_p^θ, k_i^θ negative.
//!
//! Gain scheduling. The plant's gain scales with f/Z (d V̄_OF/dt = (f g / Z) tan θ), so the
//! gains are given for a reference height Z_0 = `reference_altitude_m` and multiplied by
//! Z / Z_0 (within ¼ and 4), which keeps the loop's dynamics the same at every altitude.
//! The defaults were tuned on the `speed` scenario (f = 160 px, through the ground
//! station's vision and the link).
//!
//! Anti-windup: the integral term is held within the tilt limit and stops integrating
//! while the output is saturated in the direction of the error. Without a measurement on
//! an axis (or with a non-finite one), that axis's reference is 0 and its integral resets.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, positive};

const SECTION: &str = "flow_speed";

/// The `[flow_speed]` section, shared by the pitch and roll loops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowSpeedGains {
    /// k_p, rad of tilt per px/s of flow error.
    pub kp_rad_s_per_px: f64,
    /// k_i, rad of tilt per px of integrated flow error.
    pub ki_rad_per_px: f64,
    /// The largest tilt reference either loop gives, rad.
    pub max_tilt_rad: f64,
    /// The longest step the integral takes, s: a gap between measurements counts as this.
    pub max_dt_s: f64,
    /// The height the gains are given for, m (they scale with the altitude).
    pub reference_altitude_m: f64,
}

impl Default for FlowSpeedGains {
    fn default() -> Self {
        Self {
            kp_rad_s_per_px: 2e-3,
            ki_rad_per_px: 4e-4,
            max_tilt_rad: 0.2,
            max_dt_s: 0.2,
            reference_altitude_m: 1.0,
        }
    }
}

impl FlowSpeedGains {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "kp_rad_s_per_px", self.kp_rad_s_per_px)?;
        positive(SECTION, "ki_rad_per_px", self.ki_rad_per_px)?;
        positive(SECTION, "max_tilt_rad", self.max_tilt_rad)?;
        crate::error::within(
            SECTION,
            "max_tilt_rad",
            self.max_tilt_rad,
            0.0,
            std::f64::consts::FRAC_PI_4,
        )?;
        positive(SECTION, "max_dt_s", self.max_dt_s)?;
        positive(SECTION, "reference_altitude_m", self.reference_altitude_m)
    }
}

/// One step's flows and references, px/s (from the ground station's guidance).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlowInput {
    /// Measured forward flow V̄_OFx, or `None` without a measurement.
    pub flow_x_px_s: Option<f64>,
    /// Measured lateral flow V̄_OFy, or `None`.
    pub flow_y_px_s: Option<f64>,
    /// V̄_OFx ref.
    pub ref_x_px_s: f64,
    /// V̄_OFy ref.
    pub ref_y_px_s: f64,
}

/// The tilt references for the attitude law.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TiltReference {
    /// φ_ref, rad.
    pub roll_rad: f64,
    /// θ_ref, rad.
    pub pitch_rad: f64,
}

/// One axis's PI state: the integral term k_i ∫e dt, rad.
#[derive(Debug, Clone, Copy, Default)]
struct PiAxis {
    integral_rad: f64,
}

impl PiAxis {
    /// k_p e + k_i ∫e dt, clamped, with conditional integration; 0 and a reset without a
    /// (finite) error.
    fn step(
        &mut self,
        gains: &FlowSpeedGains,
        scale: f64,
        error_px_s: Option<f64>,
        dt_s: f64,
    ) -> f64 {
        let Some(e) = error_px_s.filter(|e| e.is_finite()) else {
            self.integral_rad = 0.0;
            return 0.0;
        };
        let limit = gains.max_tilt_rad;
        let proportional = scale * gains.kp_rad_s_per_px * e;
        let integrated =
            (self.integral_rad + scale * gains.ki_rad_per_px * e * dt_s).clamp(-limit, limit);
        let unclamped = proportional + integrated;
        let pushing_further = unclamped.abs() > limit && unclamped.signum() == e.signum();
        if !pushing_further {
            self.integral_rad = integrated;
        }
        (proportional + self.integral_rad).clamp(-limit, limit)
    }
}

/// The two loops of eq. 40.
#[derive(Debug, Clone)]
pub struct FlowSpeedController {
    gains: FlowSpeedGains,
    pitch: PiAxis,
    roll: PiAxis,
}

impl FlowSpeedController {
    /// Both loops at rest, once the gains are checked.
    pub fn new(gains: FlowSpeedGains) -> Result<Self, ConfigError> {
        gains.validate()?;
        Ok(Self {
            gains,
            pitch: PiAxis::default(),
            roll: PiAxis::default(),
        })
    }

    /// Forgets both integrals (on landing, disarming, or a mode that does not fly on flow).
    pub fn reset(&mut self) {
        self.pitch = PiAxis::default();
        self.roll = PiAxis::default();
    }

    /// One step of `dt_s` (the time since the previous measurement, clamped to
    /// 0..=max_dt_s) at `altitude_m`: the tilt that drives each flow to its reference.
    pub fn update(&mut self, input: &FlowInput, dt_s: f64, altitude_m: f64) -> TiltReference {
        let ratio = altitude_m / self.gains.reference_altitude_m;
        let scale = if ratio.is_finite() {
            ratio.clamp(0.25, 4.0)
        } else {
            1.0
        };
        let dt = if dt_s.is_finite() {
            dt_s.clamp(0.0, self.gains.max_dt_s)
        } else {
            0.0
        };
        let error_x = input.flow_x_px_s.map(|f| f - input.ref_x_px_s);
        let error_y = input.flow_y_px_s.map(|f| f - input.ref_y_px_s);
        TiltReference {
            pitch_rad: -self.pitch.step(&self.gains, scale, error_x, dt),
            roll_rad: self.roll.step(&self.gains, scale, error_y, dt),
        }
    }
}

#[cfg(test)]
mod tests {
    use protocol::airframe::Airframe;

    use super::*;
    use crate::control::step_response::measure;

    const G: f64 = Airframe::GRAVITY_M_S2;
    const FRAME_DT_S: f64 = 1.0 / 30.0;

    fn measured(x: f64, y: f64, ref_x: f64, ref_y: f64) -> FlowInput {
        FlowInput {
            flow_x_px_s: Some(x),
            flow_y_px_s: Some(y),
            ref_x_px_s: ref_x,
            ref_y_px_s: ref_y,
        }
    }

    #[test]
    fn matches_hand_computed_references() {
        let gains = FlowSpeedGains {
            kp_rad_s_per_px: 6e-4,
            ki_rad_per_px: 1.5e-4,
            ..FlowSpeedGains::default()
        };
        let mut c = FlowSpeedController::new(gains).unwrap();
        // e = 10 px/s on both axes for 0.1 s: k_p e + k_i e dt = 6e-3 + 1.5e-4.
        let t = c.update(&measured(10.0, 10.0, 0.0, 0.0), 0.1, 1.0);
        assert!((t.pitch_rad + 6.15e-3).abs() < 1e-12, "{t:?}");
        assert!((t.roll_rad - 6.15e-3).abs() < 1e-12, "{t:?}");
        // A second step adds another k_i e dt; the proportional part follows the error.
        let t = c.update(&measured(-30.0, 10.0, -40.0, 0.0), 0.1, 1.0);
        assert!((t.pitch_rad + (6e-3 + 3e-4)).abs() < 1e-12, "{t:?}");
        assert!((t.roll_rad - (6e-3 + 3e-4)).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn flying_forward_slower_than_asked_pitches_nose_down() {
        let mut c = FlowSpeedController::new(FlowSpeedGains::default()).unwrap();
        // Hovering (flow 0) with a forward reference (−40 px/s): nose down, θ_ref < 0.
        // Drifting right (flow_y < 0) with a zero reference: roll left, φ_ref < 0.
        let t = c.update(&measured(0.0, -20.0, -40.0, 0.0), FRAME_DT_S, 1.0);
        assert!(t.pitch_rad < 0.0 && t.roll_rad < 0.0, "{t:?}");
    }

    #[test]
    fn output_is_clamped_to_the_tilt_limit() {
        let mut c = FlowSpeedController::new(FlowSpeedGains::default()).unwrap();
        let t = c.update(&measured(1e4, -1e4, 0.0, 0.0), FRAME_DT_S, 1.0);
        assert_eq!((t.pitch_rad, t.roll_rad), (-0.2, -0.2));
    }

    #[test]
    fn integral_does_not_wind_up_while_saturated() {
        let gains = FlowSpeedGains::default();
        let mut c = FlowSpeedController::new(gains).unwrap();
        for _ in 0..300 {
            let t = c.update(&measured(1_000.0, 0.0, 0.0, 0.0), FRAME_DT_S, 1.0);
            assert_eq!(t.pitch_rad, -0.2);
            assert!(c.pitch.integral_rad.abs() <= gains.max_tilt_rad);
        }
        // Ten seconds saturated, then the error reverses to a small one: the output
        // follows at once instead of unwinding a large integral.
        let t = c.update(&measured(-50.0, 0.0, 0.0, 0.0), FRAME_DT_S, 1.0);
        assert!(
            t.pitch_rad > 0.0 && t.pitch_rad < gains.max_tilt_rad,
            "{t:?}"
        );
        // A long unsaturated error cannot push the integral past the limit either.
        let mut c = FlowSpeedController::new(gains).unwrap();
        for _ in 0..3_000 {
            c.update(&measured(0.0, 100.0, 0.0, 0.0), FRAME_DT_S, 1.0);
            assert!(c.roll.integral_rad.abs() <= gains.max_tilt_rad);
        }
    }

    #[test]
    fn without_a_measurement_it_levels_and_resets() {
        let mut c = FlowSpeedController::new(FlowSpeedGains::default()).unwrap();
        for _ in 0..30 {
            c.update(&measured(20.0, 20.0, 0.0, 0.0), FRAME_DT_S, 1.0);
        }
        assert!(c.pitch.integral_rad != 0.0 && c.roll.integral_rad != 0.0);
        let lost = FlowInput {
            ref_x_px_s: -40.0,
            ..Default::default()
        };
        assert_eq!(c.update(&lost, FRAME_DT_S, 1.0), TiltReference::default());
        assert_eq!((c.pitch.integral_rad, c.roll.integral_rad), (0.0, 0.0));
        // One axis lost, the other kept; a NaN flow counts as lost.
        for _ in 0..30 {
            c.update(&measured(20.0, 20.0, 0.0, 0.0), FRAME_DT_S, 1.0);
        }
        let half = FlowInput {
            flow_x_px_s: Some(f64::NAN),
            ..measured(0.0, 20.0, 0.0, 0.0)
        };
        let t = c.update(&half, FRAME_DT_S, 1.0);
        assert_eq!(t.pitch_rad, 0.0);
        assert!(t.roll_rad > 0.0 && c.roll.integral_rad > 0.0);
        c.reset();
        assert_eq!(c.roll.integral_rad, 0.0);
    }

    /// A point mass on one axis. The tilt follows its reference with a first-order lag
    /// (the attitude loop); V̇ = −g tan θ (pitch) or g tan φ (roll), less a linear drag;
    /// the flow −f V/Z is measured at 30 Hz and reaches the loop `delay_frames` late.
    struct PointMass {
        pitch_axis: bool,
        height_m: f64,
        attitude_lag_s: f64,
        drag_per_s: f64,
        delay_frames: usize,
    }

    impl PointMass {
        const FOCAL_PX: f64 = 160.0;

        /// The brief's model: no drag, no latency, a 0.1 s attitude loop.
        fn ideal(pitch_axis: bool, height_m: f64) -> Self {
            Self {
                pitch_axis,
                height_m,
                attitude_lag_s: 0.1,
                drag_per_s: 0.0,
                delay_frames: 0,
            }
        }

        /// The default airframe's drag (0.3 N/(m/s) on 1.2 kg), a slower attitude loop and
        /// one frame (33 ms) of camera and vision latency: the link's delay is carried over
        /// by the vehicle ([`super::super::flow_prediction`]) and is not the loop's.
        fn realistic(pitch_axis: bool, height_m: f64) -> Self {
            Self {
                attitude_lag_s: 0.15,
                drag_per_s: 0.25,
                delay_frames: 1,
                ..Self::ideal(pitch_axis, height_m)
            }
        }

        /// Flies toward `ref_px_s` from rest; returns the (t, flow) record.
        fn fly(&self, ref_px_s: f64, duration_s: f64) -> Vec<(f64, f64)> {
            let substeps = 20;
            let dt = FRAME_DT_S / substeps as f64;
            let accel_sign = if self.pitch_axis { -1.0 } else { 1.0 };
            let mut c = FlowSpeedController::new(FlowSpeedGains::default()).unwrap();
            let (mut speed, mut tilt) = (0.0, 0.0);
            let mut in_flight = std::collections::VecDeque::from(vec![0.0; self.delay_frames]);
            let mut record = Vec::new();
            for k in 0..(duration_s / FRAME_DT_S).round() as usize {
                in_flight.push_back(-Self::FOCAL_PX * speed / self.height_m);
                let flow = in_flight.pop_front();
                let input = if self.pitch_axis {
                    FlowInput {
                        flow_x_px_s: flow,
                        ref_x_px_s: ref_px_s,
                        ..Default::default()
                    }
                } else {
                    FlowInput {
                        flow_y_px_s: flow,
                        ref_y_px_s: ref_px_s,
                        ..Default::default()
                    }
                };
                let t = c.update(&input, FRAME_DT_S, self.height_m);
                let tilt_ref = if self.pitch_axis {
                    t.pitch_rad
                } else {
                    t.roll_rad
                };
                for _ in 0..substeps {
                    tilt += (tilt_ref - tilt) * dt / self.attitude_lag_s;
                    speed += (accel_sign * G * f64::tan(tilt) - self.drag_per_s * speed) * dt;
                }
                let t_s = (k + 1) as f64 * FRAME_DT_S;
                record.push((t_s, -Self::FOCAL_PX * speed / self.height_m));
            }
            record
        }
    }

    #[test]
    fn drives_a_point_mass_to_the_reference_flow() {
        for pitch_axis in [true, false] {
            for height_m in [0.5, 1.0, 2.0] {
                for reference in [-40.0, 30.0] {
                    // Within 2 px/s (5 %) of the reference: in under 12 s on the ideal
                    // model (the PI's zero leaves a slow tail at 2 m), under 6 s with drag.
                    let ideal = PointMass::ideal(pitch_axis, height_m);
                    let s = measure(&ideal.fly(reference, 20.0), 0.0, reference, 2.0);
                    let case = format!("pitch axis {pitch_axis}, {height_m} m, ref {reference}");
                    assert!(
                        s.settling_s < 12.0 && s.overshoot < 0.25,
                        "ideal, {case}: {s:?}"
                    );
                    let realistic = PointMass::realistic(pitch_axis, height_m);
                    let s = measure(&realistic.fly(reference, 20.0), 0.0, reference, 2.0);
                    assert!(
                        s.settling_s < 6.0 && s.overshoot < 0.2,
                        "realistic, {case}: {s:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn config_parses_partially_and_names_bad_fields() {
        let g: FlowSpeedGains = toml::from_str("max_tilt_rad = 0.15").unwrap();
        assert_eq!(g.max_tilt_rad, 0.15);
        assert_eq!(g.kp_rad_s_per_px, FlowSpeedGains::default().kp_rad_s_per_px);
        g.validate().unwrap();
        assert!(toml::from_str::<FlowSpeedGains>("kp = 1.0").is_err());
        let bad = FlowSpeedGains {
            max_tilt_rad: 1.2,
            ..Default::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("flow_speed.max_tilt_rad"), "{err}");
    }
}
