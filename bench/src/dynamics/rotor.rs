//! The four rotors: ESC command → rotor speed through a first-order lag, rotor speed → the
//! force and torque on the body.
//!
//! Each rotor i at body position rᵢ = (xᵢ, yᵢ, 0) with spin sᵢ (±1, from
//! [`Airframe::rotors`]) turning at ωᵢ gives thrust Tᵢ = k_f ωᵢ² along body −Z and drag torque
//! −sᵢ k_m ωᵢ² about body Z, so the body feels
//! F = (0, 0, −ΣTᵢ) and τ = Σ rᵢ × (0, 0, −Tᵢ) + (0, 0, −Σ sᵢ k_m ωᵢ²)
//! = (−Σ yᵢTᵢ, Σ xᵢTᵢ, −Σ sᵢ k_m ωᵢ²).
//! Rotor inertia (gyroscopic torques) and blade flapping are neglected.

use nalgebra::Vector3;
use protocol::airframe::Airframe;

use super::{BodyWrench, DynamicsError};

/// The full ESC command (DroneCAN `esc.RawCommand`), which asks for the maximum rotor speed.
pub const ESC_COMMAND_FULL: i16 = 8191;

/// Rotor speed asked for by an ESC command, rad/s: max · cmd / 8191, linear; negative
/// commands clamp to 0 (the ESCs do not reverse) and commands above 8191 to full.
pub fn commanded_speed_rad_s(command: i16, max_rotor_speed_rad_s: f64) -> f64 {
    let command = command.clamp(0, ESC_COMMAND_FULL);
    max_rotor_speed_rad_s * f64::from(command) / f64::from(ESC_COMMAND_FULL)
}

/// The ESC command whose speed is nearest `speed_rad_s`: the inverse of
/// [`commanded_speed_rad_s`], rounded and clamped to 0..=8191.
pub fn esc_command_for_speed(speed_rad_s: f64, max_rotor_speed_rad_s: f64) -> i16 {
    let command = (speed_rad_s / max_rotor_speed_rad_s * f64::from(ESC_COMMAND_FULL)).round();
    // In range after the clamp; a NaN converts to 0.
    command.clamp(0.0, f64::from(ESC_COMMAND_FULL)) as i16
}

/// The ESC command, the same for all four rotors, nearest to the airframe's hover speed.
pub fn hover_esc_command(airframe: &Airframe) -> i16 {
    esc_command_for_speed(
        airframe.hover_rotor_speed_rad_s(),
        airframe.max_rotor_speed_rad_s,
    )
}

/// One step of the first-order lag τ ω̇ = ω_c − ω, integrated exactly for a command held
/// over the step: ω(t + dt) = ω_c + (ω(t) − ω_c) e^(−dt/τ).
pub fn lag_step_rad_s(speed_rad_s: f64, target_rad_s: f64, time_constant_s: f64, dt_s: f64) -> f64 {
    target_rad_s + (speed_rad_s - target_rad_s) * (-dt_s / time_constant_s).exp()
}

/// Where a rotor sits and which way it turns.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mount {
    /// Rotor hub in the body frame, m (z = 0: in the plane of the centre of gravity).
    position_m: Vector3<f64>,
    /// +1 turns about +Z (drag torque −k_m ω² about Z on the body), −1 the other way.
    spin: f64,
}

/// The four motors and rotors, in ESC order.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotors {
    mounts: [Mount; 4],
    thrust_coefficient_n_s2: f64,
    /// Each rotor's factor on k_f (mismatched motors and propellers), ESC order.
    thrust_scale: [f64; 4],
    drag_torque_coefficient_nm_s2: f64,
    motor_time_constant_s: f64,
    max_rotor_speed_rad_s: f64,
    commands: [i16; 4],
    speeds_rad_s: [f64; 4],
}

impl Rotors {
    /// The airframe's rotors, stopped, with zero commands.
    pub fn new(airframe: &Airframe) -> Result<Self, DynamicsError> {
        airframe.validate().map_err(DynamicsError::Airframe)?;
        let mounts = airframe.rotors().map(|([x, y], spin)| Mount {
            position_m: Vector3::new(x, y, 0.0),
            spin,
        });
        Ok(Self {
            mounts,
            thrust_coefficient_n_s2: airframe.thrust_coefficient_n_s2,
            thrust_scale: [1.0; 4],
            drag_torque_coefficient_nm_s2: airframe.drag_torque_coefficient_nm_s2,
            motor_time_constant_s: airframe.motor_time_constant_s,
            max_rotor_speed_rad_s: airframe.max_rotor_speed_rad_s,
            commands: [0; 4],
            speeds_rad_s: [0.0; 4],
        })
    }

    /// The same, each rotor's thrust (and its drag torque, which scales with it) times its
    /// factor in `scale` (positive, finite), ESC order.
    pub fn with_thrust_scale(mut self, scale: [f64; 4]) -> Result<Self, DynamicsError> {
        if let Some(&value) = scale.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(DynamicsError::Parameter {
                name: "rotor thrust scale",
                requirement: "positive and finite",
                value,
            });
        }
        self.thrust_scale = scale;
        Ok(self)
    }

    /// Sets the four ESC commands, in ESC order; held until the next call.
    pub fn set_commands(&mut self, commands: [i16; 4]) {
        self.commands = commands;
    }

    /// The ESC commands last set.
    pub fn commands(&self) -> [i16; 4] {
        self.commands
    }

    /// Puts every rotor at its commanded speed, as after a long wait.
    pub fn settle(&mut self) {
        self.speeds_rad_s = self
            .commands
            .map(|c| commanded_speed_rad_s(c, self.max_rotor_speed_rad_s));
    }

    /// Advances the motors by `dt_s` (> 0) with the commands held.
    pub fn step(&mut self, dt_s: f64) {
        for (speed, &command) in self.speeds_rad_s.iter_mut().zip(&self.commands) {
            let target = commanded_speed_rad_s(command, self.max_rotor_speed_rad_s);
            *speed = lag_step_rad_s(*speed, target, self.motor_time_constant_s, dt_s);
        }
    }

    /// Rotor speeds, rad/s, in ESC order.
    pub fn speeds_rad_s(&self) -> [f64; 4] {
        self.speeds_rad_s
    }

    /// Thrusts k_f ω² (times each rotor's factor), N, in ESC order.
    pub fn thrusts_n(&self) -> [f64; 4] {
        let mut thrusts = [0.0; 4];
        for (i, thrust) in thrusts.iter_mut().enumerate() {
            let w = self.speeds_rad_s[i];
            *thrust = self.thrust_scale[i] * self.thrust_coefficient_n_s2 * w * w;
        }
        thrusts
    }

    /// Force and torque of the four rotors on the body, body axes.
    pub fn wrench(&self) -> BodyWrench {
        let mut wrench = BodyWrench::zero();
        for ((mount, &w), &scale) in self
            .mounts
            .iter()
            .zip(&self.speeds_rad_s)
            .zip(&self.thrust_scale)
        {
            let thrust = Vector3::new(0.0, 0.0, -scale * self.thrust_coefficient_n_s2 * w * w);
            let drag = Vector3::new(
                0.0,
                0.0,
                -mount.spin * scale * self.drag_torque_coefficient_nm_s2 * w * w,
            );
            wrench.force_n += thrust;
            wrench.torque_nm += mount.position_m.cross(&thrust) + drag;
        }
        wrench
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::airframe::Geometry;

    fn rotors(geometry: Geometry) -> Rotors {
        let airframe = Airframe {
            geometry,
            ..Default::default()
        };
        Rotors::new(&airframe).unwrap()
    }

    /// A full-command step from rest: ω(τ) = (1 − e⁻¹) ω_max ≈ 63.2 %, exactly, in 30 steps
    /// of τ/30.
    #[test]
    fn step_response_reaches_63_2_percent_at_one_time_constant() {
        let airframe = Airframe::default();
        let mut r = Rotors::new(&airframe).unwrap();
        r.set_commands([ESC_COMMAND_FULL; 4]);
        let n = 30;
        for _ in 0..n {
            r.step(airframe.motor_time_constant_s / f64::from(n));
        }
        let expected = (1.0 - (-1.0f64).exp()) * airframe.max_rotor_speed_rad_s;
        for w in r.speeds_rad_s() {
            assert!((w - expected).abs() < 1e-9, "{w} vs {expected}");
            assert!((w / airframe.max_rotor_speed_rad_s - 0.632).abs() < 1e-3);
        }
    }

    /// The exact exponential does not depend on how the interval is cut.
    #[test]
    fn lag_is_exact_whatever_the_step() {
        let once = lag_step_rad_s(100.0, 700.0, 0.03, 0.05);
        let mut many = 100.0;
        for _ in 0..500 {
            many = lag_step_rad_s(many, 700.0, 0.03, 0.0001);
        }
        assert!((once - many).abs() < 1e-9, "{once} vs {many}");
    }

    #[test]
    fn esc_mapping_is_linear_and_clamped() {
        assert_eq!(commanded_speed_rad_s(-500, 1000.0), 0.0);
        assert_eq!(commanded_speed_rad_s(0, 1000.0), 0.0);
        assert_eq!(commanded_speed_rad_s(ESC_COMMAND_FULL, 1000.0), 1000.0);
        assert_eq!(commanded_speed_rad_s(i16::MAX, 1000.0), 1000.0);
        assert!((commanded_speed_rad_s(4096, 1000.0) - 4096.0e3 / 8191.0).abs() < 1e-12);
        assert_eq!(esc_command_for_speed(1000.0, 1000.0), ESC_COMMAND_FULL);
        assert_eq!(esc_command_for_speed(2000.0, 1000.0), ESC_COMMAND_FULL);
        assert_eq!(esc_command_for_speed(-1.0, 1000.0), 0);
        assert_eq!(esc_command_for_speed(f64::NAN, 1000.0), 0);
        for c in [0, 1, 1234, 4443, 8190] {
            assert_eq!(
                esc_command_for_speed(commanded_speed_rad_s(c, 1000.0), 1000.0),
                c
            );
        }
    }

    /// Four rotors at the hover command carry the weight, to the command's quantisation
    /// (one step in 8191 of speed, twice that in thrust), with no torque.
    #[test]
    fn hover_command_gives_weight_balancing_thrust() {
        let airframe = Airframe::default();
        let mut r = Rotors::new(&airframe).unwrap();
        r.set_commands([hover_esc_command(&airframe); 4]);
        for _ in 0..1000 {
            r.step(0.001);
        }
        let weight_n = airframe.mass_kg * Airframe::GRAVITY_M_S2;
        let wrench = r.wrench();
        let hover_command = hover_esc_command(&airframe);
        let quantum = 2.0 / f64::from(hover_command);
        assert!(
            (-wrench.force_n.z / weight_n - 1.0).abs() < quantum,
            "{wrench:?}"
        );
        assert!((r.thrusts_n().iter().sum::<f64>() + wrench.force_n.z).abs() < 1e-12);
        assert_eq!(wrench.force_n.x, 0.0);
        assert_eq!(wrench.force_n.y, 0.0);
        assert!(wrench.torque_nm.norm() < 1e-12, "{wrench:?}");
    }

    /// A rotor with more thrust than the others tilts the body at equal commands: the
    /// plant's mismatch, which the attitude loops must trim.
    #[test]
    fn a_stronger_rotor_gives_torque_at_equal_commands() {
        let airframe = Airframe::default();
        let r = rotors(Geometry::X)
            .with_thrust_scale([1.05, 1.0, 1.0, 1.0])
            .unwrap();
        let mut r = r;
        r.set_commands([4000; 4]);
        r.settle();
        let thrusts = r.thrusts_n();
        assert!((thrusts[0] / thrusts[1] - 1.05).abs() < 1e-12);
        let torque = r.wrench().torque_nm;
        // Rotor 0 is front-right: more thrust there rolls left and pitches up.
        assert!(torque.x < 0.0 && torque.y > 0.0, "{torque:?}");
        let [x, y] = airframe.rotors()[0].0;
        let extra = 0.05 * thrusts[1];
        assert!((torque.x + y * extra).abs() < 1e-12 && (torque.y - x * extra).abs() < 1e-12);
        assert!(
            rotors(Geometry::X)
                .with_thrust_scale([1.0, 0.0, 1.0, 1.0])
                .is_err()
        );
        assert!(
            rotors(Geometry::X)
                .with_thrust_scale([f64::NAN; 4])
                .is_err()
        );
    }

    /// Spinning the +1 pair faster gives a pure yaw torque, negative: −Σ sᵢ k_m ωᵢ².
    #[test]
    fn faster_plus_one_pair_gives_pure_negative_yaw_torque() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let airframe = Airframe {
                geometry,
                ..Default::default()
            };
            let mut r = rotors(geometry);
            let spins = airframe.rotors().map(|(_, s)| s);
            r.set_commands(spins.map(|s| if s > 0.0 { 5000 } else { 4000 }));
            r.settle();
            let wrench = r.wrench();
            let w_fast = commanded_speed_rad_s(5000, airframe.max_rotor_speed_rad_s);
            let w_slow = commanded_speed_rad_s(4000, airframe.max_rotor_speed_rad_s);
            let expected =
                -2.0 * airframe.drag_torque_coefficient_nm_s2 * (w_fast.powi(2) - w_slow.powi(2));
            assert!(expected < 0.0);
            assert!(
                (wrench.torque_nm.z - expected).abs() < 1e-12,
                "{geometry:?} {wrench:?}"
            );
            assert!(wrench.torque_nm.x.abs() < 1e-12 && wrench.torque_nm.y.abs() < 1e-12);
        }
    }

    /// τ = r × (0, 0, −T) = (−yT, xT, 0): the right-hand rotors (y > 0) faster give a
    /// negative roll torque (left side down); the front rotors (x > 0) faster give a positive
    /// pitch torque (nose up).
    #[test]
    fn roll_and_pitch_torque_signs_follow_r_cross_f() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let airframe = Airframe {
                geometry,
                ..Default::default()
            };
            let positions = airframe.rotors().map(|(p, _)| p);
            let fast_where =
                |pick: fn([f64; 2]) -> bool| positions.map(|p| if pick(p) { 5000 } else { 4000 });

            let mut r = rotors(geometry);
            r.set_commands(fast_where(|p| p[1] > 1e-9));
            r.settle();
            let roll = r.wrench().torque_nm;
            let expected_x: f64 = positions
                .iter()
                .zip(r.thrusts_n())
                .map(|(p, t)| -p[1] * t)
                .sum();
            assert!(
                roll.x < 0.0 && (roll.x - expected_x).abs() < 1e-12,
                "{geometry:?} {roll}"
            );
            assert!(roll.y.abs() < 1e-12, "{geometry:?} {roll}");

            r.set_commands(fast_where(|p| p[0] > 1e-9));
            r.settle();
            let pitch = r.wrench().torque_nm;
            let expected_y: f64 = positions
                .iter()
                .zip(r.thrusts_n())
                .map(|(p, t)| p[0] * t)
                .sum();
            assert!(
                pitch.y > 0.0 && (pitch.y - expected_y).abs() < 1e-12,
                "{geometry:?} {pitch}"
            );
            assert!(pitch.x.abs() < 1e-12, "{geometry:?} {pitch}");
        }
    }
}
