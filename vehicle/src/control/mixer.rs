//! The mixer: total thrust and body torques to the four ESC commands, through the inverse
//! of the airframe's rotor model. Rotor i at body (xᵢ, yᵢ) with spin sᵢ and wᵢ = ωᵢ² gives
//!
//!   T = k_f Σ wᵢ,  τ_x = −k_f Σ yᵢ wᵢ,  τ_y = k_f Σ xᵢ wᵢ,  τ_z = −k_m Σ sᵢ wᵢ,
//!
//! (thrust along body −Z), a 4×4 allocation A that is inverted once. The speed is linear
//! in the command: cmd = 8191 ω / ω_max.
//!
//! Saturation, when 0 ≤ wᵢ ≤ ω_max² cannot hold for the request, gives up in this order:
//! 1. yaw torque first: scaled down until it fits around roll, pitch and thrust;
//! 2. then total thrust: shifted (all rotors alike) to make room for roll and pitch;
//! 3. last roll and pitch: scaled down together, keeping their direction, only when their
//!    differential alone exceeds the rotors' whole speed range.
//!
//! Staying level matters most near the floor; a thrust shortfall is brief and the altitude
//! loop recovers it; yaw is the weakest and least urgent axis.

use nalgebra::{Matrix4, Vector4};
use protocol::airframe::Airframe;
use protocol::dronecan::msg::EscRawCommand;
use thiserror::Error;

/// The full-speed ESC command, 8191.
const ESC_CMD_MAX: i16 = EscRawCommand::CMD_MAX;

/// What the mixer is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Total thrust along body −Z, N.
    pub thrust_n: f64,
    /// Torques about body X, Y, Z, N·m.
    pub torque_nm: [f64; 3],
}

/// The ESC commands, in the airframe's ESC order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mix {
    /// 0..=8191 each.
    pub commands: [i16; 4],
    /// Whether the request had to be cut (see the module's priority).
    pub saturated: bool,
}

/// Why the mixer cannot be built or cannot mix.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MixerError {
    /// The airframe's parameters are not physical.
    #[error("invalid airframe: {0}")]
    Airframe(String),
    /// The rotor layout cannot produce every thrust and torque independently.
    #[error("the rotor layout's allocation matrix is singular")]
    Singular,
    /// The rotors are not balanced: equal speeds would also give a torque.
    #[error("the rotor layout is unbalanced: thrust alone is not equal speeds on every rotor")]
    Unbalanced,
    /// A NaN or infinite request.
    #[error("the requested thrust or torque is NaN or infinite")]
    NonFinite,
}

/// The inverse rotor model of one airframe.
#[derive(Debug, Clone)]
pub struct Mixer {
    /// A⁻¹: (T, τ_x, τ_y, τ_z) → ω², (rad/s)² per N or N·m.
    allocation_inverse: Matrix4<f64>,
    /// ω² per N of thrust, the same on every rotor.
    w_per_thrust: f64,
    max_rotor_speed_rad_s: f64,
}

impl Mixer {
    /// Builds the inverse for `airframe` (which is validated first).
    pub fn new(airframe: &Airframe) -> Result<Self, MixerError> {
        airframe.validate().map_err(MixerError::Airframe)?;
        let k_f = airframe.thrust_coefficient_n_s2;
        let k_m = airframe.drag_torque_coefficient_nm_s2;
        let mut allocation = Matrix4::zeros();
        for (i, ([x, y], spin)) in airframe.rotors().into_iter().enumerate() {
            allocation[(0, i)] = k_f;
            allocation[(1, i)] = -k_f * y;
            allocation[(2, i)] = k_f * x;
            allocation[(3, i)] = -k_m * spin;
        }
        let allocation_inverse = allocation.try_inverse().ok_or(MixerError::Singular)?;
        let thrust_column = allocation_inverse.column(0);
        let w_per_thrust = thrust_column.mean();
        if thrust_column
            .iter()
            .any(|w| (w - w_per_thrust).abs() > 1e-9 * w_per_thrust.abs())
        {
            return Err(MixerError::Unbalanced);
        }
        Ok(Self {
            allocation_inverse,
            w_per_thrust,
            max_rotor_speed_rad_s: airframe.max_rotor_speed_rad_s,
        })
    }

    /// The ESC commands for `wrench`, cut by the module's priority when out of reach.
    pub fn mix(&self, wrench: &Wrench) -> Result<Mix, MixerError> {
        let [tx, ty, tz] = wrench.torque_nm;
        if ![wrench.thrust_n, tx, ty, tz].iter().all(|v| v.is_finite()) {
            return Err(MixerError::NonFinite);
        }
        let w_max = self.max_rotor_speed_rad_s.powi(2);
        let mut roll_pitch = self.allocation_inverse * Vector4::new(0.0, tx, ty, 0.0);
        let yaw = self.allocation_inverse * Vector4::new(0.0, 0.0, 0.0, tz);
        let mut saturated = false;

        // 3. Roll and pitch alone must span no more than the speed range.
        let spread = roll_pitch.max() - roll_pitch.min();
        if spread > w_max {
            roll_pitch *= w_max / spread;
            saturated = true;
        }
        // 2. The common part (thrust) goes where roll and pitch fit.
        let wanted = self.w_per_thrust * wrench.thrust_n;
        // `max` last: after a cut in 3 the two limits may cross by a rounding error.
        let common = wanted.min(w_max - roll_pitch.max()).max(-roll_pitch.min());
        saturated |= common != wanted;
        // 1. Yaw gets what room is left.
        let base = roll_pitch.add_scalar(common);
        let yaw_scale = base
            .iter()
            .zip(yaw.iter())
            .map(|(b, y)| match y {
                y if *y > 0.0 => (w_max - b) / y,
                y if *y < 0.0 => b / -y,
                _ => 1.0,
            })
            .fold(1.0, f64::min)
            .max(0.0);
        saturated |= yaw_scale < 1.0;
        let w = base + yaw * yaw_scale;

        let mut commands = [0i16; 4];
        for (cmd, w) in commands.iter_mut().zip(w.iter()) {
            let speed = w.max(0.0).sqrt();
            let scaled = (f64::from(ESC_CMD_MAX) * speed / self.max_rotor_speed_rad_s).round();
            *cmd = scaled.clamp(0.0, f64::from(ESC_CMD_MAX)) as i16;
        }
        Ok(Mix {
            commands,
            saturated,
        })
    }
}

#[cfg(test)]
mod tests {
    use protocol::airframe::Geometry;

    use super::*;

    const G: f64 = Airframe::GRAVITY_M_S2;

    fn airframe(geometry: Geometry) -> Airframe {
        Airframe {
            geometry,
            ..Default::default()
        }
    }

    /// The forward rotor model: the wrench these commands produce at steady speed.
    fn remix(a: &Airframe, commands: &[i16; 4]) -> Wrench {
        let mut out = Wrench::default();
        for (([x, y], spin), cmd) in a.rotors().into_iter().zip(commands) {
            let speed = f64::from(*cmd) / f64::from(ESC_CMD_MAX) * a.max_rotor_speed_rad_s;
            let thrust = a.thrust_coefficient_n_s2 * speed * speed;
            out.thrust_n += thrust;
            out.torque_nm[0] -= y * thrust;
            out.torque_nm[1] += x * thrust;
            out.torque_nm[2] -= spin * a.drag_torque_coefficient_nm_s2 * speed * speed;
        }
        out
    }

    /// Each component of `got` within 1 % of `want`'s: thrust of the thrust, each torque
    /// of the largest requested torque.
    fn assert_close(got: &Wrench, want: &Wrench) {
        assert!(
            (got.thrust_n - want.thrust_n).abs() <= 0.01 * want.thrust_n,
            "{got:?} vs {want:?}"
        );
        let scale = want.torque_nm.iter().map(|t| t.abs()).fold(0.0, f64::max);
        for (g, w) in got.torque_nm.iter().zip(want.torque_nm) {
            assert!((g - w).abs() <= 0.01 * scale, "{got:?} vs {want:?}");
        }
    }

    fn hover(a: &Airframe, torque_nm: [f64; 3]) -> Wrench {
        Wrench {
            thrust_n: a.mass_kg * G,
            torque_nm,
        }
    }

    #[test]
    fn hover_thrust_gives_equal_commands_at_the_hover_speed() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let a = airframe(geometry);
            let mix = Mixer::new(&a).unwrap().mix(&hover(&a, [0.0; 3])).unwrap();
            let expected =
                (8191.0 * a.hover_rotor_speed_rad_s() / a.max_rotor_speed_rad_s).round() as i16;
            assert_eq!(mix.commands, [expected; 4], "{geometry:?}");
            assert!(!mix.saturated);
            assert_close(&remix(&a, &mix.commands), &hover(&a, [0.0; 3]));
        }
    }

    #[test]
    fn pure_torques_give_the_expected_differential() {
        // X order: front-right, rear-left, front-left, rear-right; spins −, −, +, + (ArduPilot).
        let a = airframe(Geometry::X);
        let mixer = Mixer::new(&a).unwrap();
        let h = mixer.mix(&hover(&a, [0.0; 3])).unwrap().commands[0];
        let cases: [([f64; 3], [i16; 4]); 3] = [
            // Roll right (right side down): the left rotors speed up.
            ([0.1, 0.0, 0.0], [-1, 1, 1, -1]),
            // Pitch nose up: the front rotors speed up.
            ([0.0, 0.1, 0.0], [1, -1, 1, -1]),
            // Yaw nose right: the rotors spinning −Z speed up (their drag turns the body +Z).
            ([0.0, 0.0, 0.02], [1, 1, -1, -1]),
        ];
        for (torque, pattern) in cases {
            let request = hover(&a, torque);
            let mix = mixer.mix(&request).unwrap();
            for (cmd, sign) in mix.commands.iter().zip(pattern) {
                assert_eq!((cmd - h).signum(), sign, "{torque:?}: {:?}", mix.commands);
            }
            assert!(!mix.saturated);
            assert_close(&remix(&a, &mix.commands), &request);
        }
    }

    #[test]
    fn remixing_reproduces_combined_requests_on_both_geometries() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let a = airframe(geometry);
            let mixer = Mixer::new(&a).unwrap();
            for request in [
                Wrench {
                    thrust_n: 9.0,
                    torque_nm: [0.2, -0.15, 0.05],
                },
                Wrench {
                    thrust_n: 16.0,
                    torque_nm: [-0.3, 0.3, -0.08],
                },
                hover(&a, [0.05, 0.05, 0.01]),
            ] {
                let mix = mixer.mix(&request).unwrap();
                assert!(!mix.saturated, "{geometry:?} {request:?}");
                assert_close(&remix(&a, &mix.commands), &request);
            }
        }
    }

    #[test]
    fn saturation_gives_up_yaw_then_thrust_before_roll_and_pitch() {
        let a = airframe(Geometry::X);
        let mixer = Mixer::new(&a).unwrap();
        // Hover with a large roll and more yaw than fits: roll kept, yaw cut.
        let request = hover(&a, [0.8, 0.0, 0.15]);
        let mix = mixer.mix(&request).unwrap();
        let got = remix(&a, &mix.commands);
        assert!(mix.saturated);
        assert!((got.torque_nm[0] - 0.8).abs() < 0.01 * 0.8, "{got:?}");
        assert!(
            (got.thrust_n - request.thrust_n).abs() < 0.01 * request.thrust_n,
            "{got:?}"
        );
        assert!(got.torque_nm[2] > 0.0 && got.torque_nm[2] < 0.15, "{got:?}");

        // Near full thrust with a pitch torque: pitch kept, thrust reduced.
        let request = Wrench {
            thrust_n: 39.0,
            torque_nm: [0.0, 0.5, 0.0],
        };
        let mix = mixer.mix(&request).unwrap();
        let got = remix(&a, &mix.commands);
        assert!(mix.saturated && mix.commands.contains(&ESC_CMD_MAX));
        assert!((got.torque_nm[1] - 0.5).abs() < 0.01 * 0.5, "{got:?}");
        assert!(got.thrust_n < 39.0, "{got:?}");

        // At zero thrust a roll torque still comes out (thrust is raised to make room).
        let request = Wrench {
            thrust_n: 0.0,
            torque_nm: [0.3, 0.0, 0.0],
        };
        let got = remix(&a, &mixer.mix(&request).unwrap().commands);
        assert!((got.torque_nm[0] - 0.3).abs() < 0.01 * 0.3, "{got:?}");
    }

    #[test]
    fn roll_and_pitch_beyond_reach_keep_their_direction() {
        let a = airframe(Geometry::X);
        let mixer = Mixer::new(&a).unwrap();
        let mix = mixer.mix(&hover(&a, [30.0, -10.0, 0.0])).unwrap();
        let got = remix(&a, &mix.commands);
        assert!(mix.saturated);
        assert!(mix.commands.contains(&0) && mix.commands.contains(&ESC_CMD_MAX));
        let ratio = got.torque_nm[0] / got.torque_nm[1];
        assert!((ratio + 3.0).abs() < 0.03, "{got:?}");
    }

    #[test]
    fn commands_stay_in_range_for_any_request() {
        let a = airframe(Geometry::X);
        let mixer = Mixer::new(&a).unwrap();
        for thrust_n in [-50.0, 0.0, 5.0, 11.8, 30.0, 1e6] {
            for torque in [
                [0.0; 3],
                [1e3, -1e3, 1e3],
                [-2.0, 0.5, -0.5],
                [0.0, 0.0, -1e3],
            ] {
                let mix = mixer
                    .mix(&Wrench {
                        thrust_n,
                        torque_nm: torque,
                    })
                    .unwrap();
                assert!(
                    mix.commands.iter().all(|c| (0..=ESC_CMD_MAX).contains(c)),
                    "{thrust_n} {torque:?}: {mix:?}"
                );
            }
        }
        let off = mixer.mix(&Wrench::default()).unwrap();
        assert_eq!(off.commands, [0; 4]);
        assert!(!off.saturated);
    }

    #[test]
    fn refuses_non_finite_requests_and_bad_airframes() {
        let a = Airframe::default();
        let mixer = Mixer::new(&a).unwrap();
        let nan = Wrench {
            thrust_n: f64::NAN,
            ..Default::default()
        };
        assert_eq!(mixer.mix(&nan), Err(MixerError::NonFinite));
        let inf = Wrench {
            torque_nm: [0.0, f64::INFINITY, 0.0],
            ..Default::default()
        };
        assert_eq!(mixer.mix(&inf), Err(MixerError::NonFinite));
        let heavy = Airframe {
            mass_kg: 10.0,
            ..Default::default()
        };
        assert!(matches!(Mixer::new(&heavy), Err(MixerError::Airframe(_))));
    }
}
