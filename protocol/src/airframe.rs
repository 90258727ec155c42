//! The airframe: what the bench simulates and what the vehicle's mixer assumes, read from the
//! vehicle's TOML (`[airframe]`). SI units throughout; defaults are a 1.2 kg indoor
//! quadrotor in X configuration.
//!
//! Frames: world x forward, y right, z down (altitude is −z); body X forward (roll axis),
//! Y right (pitch axis), Z down (yaw axis), as in RawIMU.

use serde::{Deserialize, Serialize};

/// How the four arms sit around the body axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Geometry {
    /// Arms at ±45° and ±135° from X: motors front-right, rear-left, front-left, rear-right.
    #[default]
    X,
    /// Arms along the axes: motors right, left, front, rear (ArduPilot's quad + order).
    Plus,
}

/// The airframe's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Airframe {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia about X, Y, Z, kg·m².
    pub inertia_kg_m2: [f64; 3],
    /// Distance from the centre of gravity to each rotor axis, m.
    pub arm_length_m: f64,
    /// Arm layout.
    pub geometry: Geometry,
    /// Thrust per rotor = k_f ω², N/(rad/s)².
    pub thrust_coefficient_n_s2: f64,
    /// Drag torque per rotor = k_m ω², N·m/(rad/s)².
    pub drag_torque_coefficient_nm_s2: f64,
    /// Time constant of the first-order lag from ESC command to rotor speed, s.
    pub motor_time_constant_s: f64,
    /// Rotor speed at the full ESC command (8191), rad/s; speed is linear in the command.
    pub max_rotor_speed_rad_s: f64,
    /// Linear air drag along body X, Y, Z, N/(m/s).
    pub linear_drag_n_s_m: [f64; 3],
}

impl Default for Airframe {
    fn default() -> Self {
        Self {
            mass_kg: 1.2,
            inertia_kg_m2: [0.012, 0.012, 0.022],
            arm_length_m: 0.2,
            geometry: Geometry::X,
            thrust_coefficient_n_s2: 1.0e-5,
            drag_torque_coefficient_nm_s2: 1.6e-7,
            motor_time_constant_s: 0.03,
            max_rotor_speed_rad_s: 1000.0,
            linear_drag_n_s_m: [0.3, 0.3, 0.5],
        }
    }
}

impl Airframe {
    /// Standard gravity, m/s².
    pub const GRAVITY_M_S2: f64 = 9.80665;

    /// Each rotor's position in the body frame (x, y), m, and spin (+1 turns about +Z, so
    /// its drag torque on the body is −k_m ω² about Z), in ESC order.
    pub fn rotors(&self) -> [([f64; 2], f64); 4] {
        let l = self.arm_length_m;
        match self.geometry {
            Geometry::X => {
                let d = l * std::f64::consts::FRAC_1_SQRT_2;
                // ArduPilot's quad X: front-right and rear-left turn counter-clockwise seen
                // from above (−1 about +Z down), front-left and rear-right clockwise.
                [
                    ([d, d], -1.0),
                    ([-d, -d], -1.0),
                    ([d, -d], 1.0),
                    ([-d, d], 1.0),
                ]
            }
            // ArduPilot's quad +: right and left counter-clockwise, front and rear clockwise.
            Geometry::Plus => [
                ([0.0, l], -1.0),
                ([0.0, -l], -1.0),
                ([l, 0.0], 1.0),
                ([-l, 0.0], 1.0),
            ],
        }
    }

    /// The rotor speed at which the four rotors together carry the weight, rad/s.
    pub fn hover_rotor_speed_rad_s(&self) -> f64 {
        (self.mass_kg * Self::GRAVITY_M_S2 / (4.0 * self.thrust_coefficient_n_s2)).sqrt()
    }

    /// Checks that every parameter is physical; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("arm_length_m", self.arm_length_m),
            ("thrust_coefficient_n_s2", self.thrust_coefficient_n_s2),
            (
                "drag_torque_coefficient_nm_s2",
                self.drag_torque_coefficient_nm_s2,
            ),
            ("motor_time_constant_s", self.motor_time_constant_s),
            ("max_rotor_speed_rad_s", self.max_rotor_speed_rad_s),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!(
                    "airframe.{name} must be a positive number, not {value}"
                ));
            }
        }
        for (i, v) in self.inertia_kg_m2.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(format!(
                    "airframe.inertia_kg_m2[{i}] must be positive, not {v}"
                ));
            }
        }
        for (i, v) in self.linear_drag_n_s_m.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(format!(
                    "airframe.linear_drag_n_s_m[{i}] must be zero or more, not {v}"
                ));
            }
        }
        let max_thrust = 4.0 * self.thrust_coefficient_n_s2 * self.max_rotor_speed_rad_s.powi(2);
        if max_thrust <= self.mass_kg * Self::GRAVITY_M_S2 {
            return Err(format!(
                "airframe cannot lift itself: full thrust {max_thrust:.2} N is not more than its weight {:.2} N",
                self.mass_kg * Self::GRAVITY_M_S2
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_hover_at_about_half_speed() {
        let a = Airframe::default();
        a.validate().unwrap();
        let hover = a.hover_rotor_speed_rad_s();
        assert!((500.0..600.0).contains(&hover), "{hover}");
    }

    #[test]
    fn rotors_balance_about_the_centre() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let a = Airframe {
                geometry,
                ..Default::default()
            };
            let rotors = a.rotors();
            let sum_x: f64 = rotors.iter().map(|(p, _)| p[0]).sum();
            let sum_y: f64 = rotors.iter().map(|(p, _)| p[1]).sum();
            let spin: f64 = rotors.iter().map(|(_, s)| s).sum();
            assert!(sum_x.abs() < 1e-12 && sum_y.abs() < 1e-12 && spin == 0.0);
        }
    }

    #[test]
    fn toml_names_the_bad_field() {
        let partial: Airframe = toml::from_str("mass_kg = 1.5").unwrap();
        assert_eq!(partial.mass_kg, 1.5);
        assert_eq!(partial.arm_length_m, 0.2);
        let err = toml::from_str::<Airframe>("mass_kgg = 1.5").unwrap_err();
        assert!(err.to_string().contains("mass_kgg"), "{err}");
        let heavy = Airframe {
            mass_kg: 10.0,
            ..Default::default()
        };
        assert!(heavy.validate().unwrap_err().contains("cannot lift"));
        let bad = Airframe {
            motor_time_constant_s: -1.0,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .contains("motor_time_constant_s")
        );
    }
}
