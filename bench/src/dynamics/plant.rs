//! The plant the bench flies, drawn around the vehicle's belief: the vehicle's controllers
//! and its delay predictor read the `[airframe]` of its TOML, the bench flies an airframe
//! whose every parameter is that one times (1 + σ z), z standard normal clipped at ±3,
//! drawn per run from the seed, and each rotor's thrust off by its own factor. So no run
//! flies the model the vehicle was tuned with, as no real airframe does.
//!
//! The default spreads (1σ, relative), which are judgements, not datasheet figures: mass
//! 5 % (batteries and payloads differ), inertia 10 %, thrust coefficient 5 % (propeller
//! batches and air density), drag torque 10 %, motor time constant 20 %, top rotor speed
//! 3 %, body drag 30 % (the least known), and each rotor 3 % from the others (mismatched
//! motors and propellers, which the attitude loops have to trim). `randomize = false`
//! flies the belief exactly, for studies that need the ideal case.

use protocol::airframe::Airframe;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// `[plant]`: how far the flown airframe is from the vehicle's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Draw the plant (else fly the vehicle's airframe as it is). Default true.
    pub randomize: bool,
    /// 1σ of the mass, relative. Default 0.05.
    pub mass: f64,
    /// 1σ of each principal moment of inertia, relative. Default 0.10.
    pub inertia: f64,
    /// 1σ of the thrust coefficient k_f, relative. Default 0.05.
    pub thrust_coefficient: f64,
    /// 1σ of the drag torque coefficient k_m, relative. Default 0.10.
    pub drag_torque_coefficient: f64,
    /// 1σ of the motor time constant, relative. Default 0.20.
    pub motor_time_constant: f64,
    /// 1σ of the top rotor speed, relative. Default 0.03.
    pub max_rotor_speed: f64,
    /// 1σ of each axis' linear drag, relative. Default 0.30.
    pub linear_drag: f64,
    /// 1σ of each rotor's thrust about the others', relative. Default 0.03.
    pub rotor_thrust: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            randomize: true,
            mass: 0.05,
            inertia: 0.10,
            thrust_coefficient: 0.05,
            drag_torque_coefficient: 0.10,
            motor_time_constant: 0.20,
            max_rotor_speed: 0.03,
            linear_drag: 0.30,
            rotor_thrust: 0.03,
        }
    }
}

/// The largest |z| drawn: a spread never makes a parameter negative below σ = 1/3.
const CLIP_SIGMAS: f64 = 3.0;

/// The plant one run flies.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// The airframe flown.
    pub airframe: Airframe,
    /// Each rotor's thrust factor, in ESC order.
    pub rotor_thrust_scale: [f64; 4],
}

impl PlantConfig {
    /// Checks every spread; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, sigma) in self.spreads() {
            if !(sigma.is_finite() && (0.0..CLIP_SIGMAS.recip()).contains(&sigma)) {
                return Err(format!(
                    "plant.{name} must be a relative spread in [0, 1/3), not {sigma}"
                ));
            }
        }
        Ok(())
    }

    fn spreads(&self) -> [(&'static str, f64); 8] {
        [
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("thrust_coefficient", self.thrust_coefficient),
            ("drag_torque_coefficient", self.drag_torque_coefficient),
            ("motor_time_constant", self.motor_time_constant),
            ("max_rotor_speed", self.max_rotor_speed),
            ("linear_drag", self.linear_drag),
            ("rotor_thrust", self.rotor_thrust),
        ]
    }

    /// The plant of the run with `seed`, around `belief`; `belief` itself, every rotor
    /// alike, when not randomized. The draws have their own stream of the seed.
    pub fn draw(&self, belief: &Airframe, seed: u64) -> Plant {
        if !self.randomize {
            return Plant {
                airframe: belief.clone(),
                rotor_thrust_scale: [1.0; 4],
            };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(0x0050_4C41_4E54); // "PLANT"
        let mut factor = |sigma: f64| {
            let z: f64 = rng.sample(StandardNormal);
            1.0 + sigma * z.clamp(-CLIP_SIGMAS, CLIP_SIGMAS)
        };
        let b = belief;
        let airframe = Airframe {
            mass_kg: b.mass_kg * factor(self.mass),
            inertia_kg_m2: b.inertia_kg_m2.map(|j| j * factor(self.inertia)),
            thrust_coefficient_n_s2: b.thrust_coefficient_n_s2 * factor(self.thrust_coefficient),
            drag_torque_coefficient_nm_s2: b.drag_torque_coefficient_nm_s2
                * factor(self.drag_torque_coefficient),
            motor_time_constant_s: b.motor_time_constant_s * factor(self.motor_time_constant),
            max_rotor_speed_rad_s: b.max_rotor_speed_rad_s * factor(self.max_rotor_speed),
            linear_drag_n_s_m: b.linear_drag_n_s_m.map(|d| d * factor(self.linear_drag)),
            ..b.clone()
        };
        let rotor_thrust_scale = [(); 4].map(|()| factor(self.rotor_thrust));
        Plant {
            airframe,
            rotor_thrust_scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ideal_plant_is_the_belief() {
        let belief = Airframe::default();
        let ideal = PlantConfig {
            randomize: false,
            ..PlantConfig::default()
        };
        let plant = ideal.draw(&belief, 7);
        assert_eq!(plant.airframe, belief);
        assert_eq!(plant.rotor_thrust_scale, [1.0; 4]);
    }

    #[test]
    fn drawn_plants_differ_by_seed_and_repeat_by_seed() {
        let belief = Airframe::default();
        let config = PlantConfig::default();
        let a = config.draw(&belief, 1);
        assert_eq!(a, config.draw(&belief, 1));
        assert_ne!(a, config.draw(&belief, 2));
        assert_ne!(a.airframe, belief);
        assert!(a.airframe.validate().is_ok());
        assert_eq!(a.airframe.arm_length_m, belief.arm_length_m);
        assert_eq!(a.airframe.geometry, belief.geometry);
    }

    #[test]
    fn the_spreads_are_as_stated() {
        // Over many seeds the mass's relative spread is 5 % and the rotors' 3 %, centred.
        let belief = Airframe::default();
        let config = PlantConfig::default();
        let n = 4000;
        let (mut mass, mut rotor) = (Vec::new(), Vec::new());
        for seed in 0..n {
            let plant = config.draw(&belief, seed);
            mass.push(plant.airframe.mass_kg / belief.mass_kg - 1.0);
            rotor.extend(plant.rotor_thrust_scale.map(|s| s - 1.0));
        }
        let stats = |v: &[f64]| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
            (mean, var.sqrt())
        };
        let (m_mean, m_sd) = stats(&mass);
        assert!(
            m_mean.abs() < 0.004 && (m_sd - 0.05).abs() < 0.003,
            "{m_mean} {m_sd}"
        );
        let (r_mean, r_sd) = stats(&rotor);
        assert!(
            r_mean.abs() < 0.002 && (r_sd - 0.03).abs() < 0.002,
            "{r_mean} {r_sd}"
        );
        assert!(
            mass.iter().all(|m| m.abs() <= 3.0 * 0.05 + 1e-12),
            "clipped at 3σ"
        );
    }

    #[test]
    fn a_spread_out_of_range_is_named() {
        let bad = PlantConfig {
            linear_drag: 0.5,
            ..PlantConfig::default()
        };
        let error = bad.validate().unwrap_err();
        assert!(error.contains("plant.linear_drag"), "{error}");
        assert!(PlantConfig::default().validate().is_ok());
        let negative = PlantConfig {
            mass: -0.1,
            ..PlantConfig::default()
        };
        assert!(negative.validate().unwrap_err().contains("plant.mass"));
    }
}
