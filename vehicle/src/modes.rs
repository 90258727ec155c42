//! The flight mode machine: disarmed → armed → taking off → hovering → landing → disarmed,
//! driven by commands and by the altitude estimate, stepped with the IMU sample's time.
//! It sets the altitude reference of eq. 38: a ramp at the climb rate up to the take-off
//! altitude, and down at the descent rate to the floor. Pure: time comes in with each call.

use protocol::link::vehicle_to_gcs::FlightMode;
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, positive};

/// The `[modes]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModeConfig {
    /// Rate at which the altitude reference climbs during take-off, m/s.
    pub climb_rate_m_s: f64,
    /// Rate at which it descends during landing, m/s.
    pub descent_rate_m_s: f64,
    /// Altitude error under which a take-off has arrived, m.
    pub arrival_tolerance_m: f64,
    /// Altitude under which a landing vehicle that has stopped descending is on the floor
    /// and disarms, m.
    pub landed_altitude_m: f64,
    /// Vertical speed under which a landing vehicle has stopped descending, m/s.
    pub landed_speed_m_s: f64,
    /// Highest take-off altitude accepted, m (the sonar's useful range).
    pub max_altitude_m: f64,
    /// Lowest altitude the altitude displacement descends to (the ground station's return
    /// to its flight altitude after a dead end), m.
    pub min_displacement_altitude_m: f64,
}

impl Default for ModeConfig {
    fn default() -> Self {
        Self {
            climb_rate_m_s: 0.5,
            descent_rate_m_s: 0.4,
            arrival_tolerance_m: 0.03,
            landed_altitude_m: 0.1,
            landed_speed_m_s: 0.1,
            max_altitude_m: 3.5,
            min_displacement_altitude_m: 0.5,
        }
    }
}

impl ModeConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("modes", "climb_rate_m_s", self.climb_rate_m_s)?;
        positive("modes", "descent_rate_m_s", self.descent_rate_m_s)?;
        positive("modes", "arrival_tolerance_m", self.arrival_tolerance_m)?;
        positive("modes", "landed_altitude_m", self.landed_altitude_m)?;
        positive("modes", "landed_speed_m_s", self.landed_speed_m_s)?;
        positive("modes", "max_altitude_m", self.max_altitude_m)?;
        positive(
            "modes",
            "min_displacement_altitude_m",
            self.min_displacement_altitude_m,
        )?;
        Ok(())
    }
}

/// A request to change mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModeRequest {
    /// Arm the motors (on the ground).
    Arm,
    /// Climb to an altitude and hover.
    TakeOff {
        /// Target altitude, m.
        altitude_m: f64,
    },
    /// Allow the displacement modes (from hovering).
    Start,
    /// Stop displacing and hold the current altitude.
    Hold,
    /// Descend, land and disarm.
    Land,
    /// Motors off at once, whatever the mode.
    Kill,
}

/// What the loops must do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeOutput {
    /// The mode.
    pub mode: FlightMode,
    /// Whether the motors run (the loops fly); zero commands otherwise.
    pub motors_on: bool,
    /// Altitude reference for eq. 38, m.
    pub altitude_ref_m: f64,
    /// The reference's rate, m/s up: the altitude displacement's climb (zero otherwise).
    pub climb_rate_ref_m_s: f64,
}

/// The mode machine.
#[derive(Debug, Clone)]
pub struct Modes {
    config: ModeConfig,
    mode: FlightMode,
    altitude_ref_m: f64,
    target_m: f64,
    climb_rate_m_s: f64,
}

impl Modes {
    /// Disarmed, on the floor.
    pub fn new(config: ModeConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            mode: FlightMode::Disarmed,
            altitude_ref_m: 0.0,
            target_m: 0.0,
            climb_rate_m_s: 0.0,
        })
    }

    /// The current mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Applies a request at the current altitude estimate; a request that makes no sense in
    /// the current mode is refused with the reason.
    pub fn request(&mut self, request: ModeRequest, altitude_m: f64) -> Result<FlightMode, String> {
        use FlightMode::*;
        let next = match (request, self.mode) {
            (ModeRequest::Kill, _) => Disarmed,
            (ModeRequest::Arm, Disarmed) => Armed,
            (ModeRequest::Arm, mode) => return Err(format!("already armed ({mode:?})")),
            (ModeRequest::TakeOff { altitude_m: target }, Armed | TakingOff | Hovering) => {
                if !(target.is_finite() && target > 0.0 && target <= self.config.max_altitude_m) {
                    return Err(format!(
                        "take-off altitude {target} m is outside (0, {}] m",
                        self.config.max_altitude_m
                    ));
                }
                if self.mode == Armed {
                    self.altitude_ref_m = altitude_m.max(0.0);
                }
                self.target_m = target;
                TakingOff
            }
            (ModeRequest::TakeOff { .. }, mode) => {
                return Err(format!("cannot take off while {mode:?}: arm first"));
            }
            (ModeRequest::Start, Hovering | Displacement) => Displacement,
            (ModeRequest::Start, mode) => {
                return Err(format!(
                    "cannot start while {mode:?}: take off and hover first"
                ));
            }
            (ModeRequest::Hold, TakingOff | Hovering | Displacement | Landing) => {
                self.altitude_ref_m = altitude_m.max(0.0);
                self.target_m = self.altitude_ref_m;
                Hovering
            }
            (ModeRequest::Hold, mode) => return Err(format!("cannot hold while {mode:?}")),
            (ModeRequest::Land, TakingOff | Hovering | Displacement) => Landing,
            (ModeRequest::Land, Armed) => Disarmed,
            (ModeRequest::Land, mode) => return Err(format!("cannot land while {mode:?}")),
        };
        self.mode = next;
        Ok(next)
    }

    /// In displacement only: moves the altitude reference at `rate_m_s` (up positive) for
    /// `dt_s` (the ground station's altitude displacement, eq. 42 on the z axis, and its
    /// return down after a dead end), at most at the take-off climb rate up and the landing
    /// rate down, within [`min_displacement_altitude_m`, `max_altitude_m`]; nothing
    /// otherwise.
    pub fn climb(&mut self, rate_m_s: f64, dt_s: f64) {
        self.climb_rate_m_s = 0.0;
        if self.mode != FlightMode::Displacement || !(rate_m_s.is_finite() && dt_s.is_finite()) {
            return;
        }
        let c = &self.config;
        let rate = rate_m_s.clamp(-c.descent_rate_m_s, c.climb_rate_m_s);
        let here = self.altitude_ref_m;
        let next = (here + rate * dt_s.max(0.0))
            .min(c.max_altitude_m.max(here))
            .max(c.min_displacement_altitude_m.min(here));
        if next != here {
            self.climb_rate_m_s = rate;
        }
        self.altitude_ref_m = next;
        self.target_m = self.altitude_ref_m;
    }

    /// Advances the references by `dt_s` at the current altitude (above the take-off floor),
    /// height above the surface under the vehicle and vertical speed estimates.
    pub fn update(
        &mut self,
        dt_s: f64,
        altitude_m: f64,
        height_m: f64,
        vertical_speed_m_s: f64,
    ) -> ModeOutput {
        use FlightMode::*;
        let dt_s = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        match self.mode {
            TakingOff => {
                // Towards the target: up at the climb rate, down at the descent rate.
                let error = self.target_m - self.altitude_ref_m;
                let rate = if error > 0.0 {
                    self.config.climb_rate_m_s
                } else {
                    self.config.descent_rate_m_s
                };
                self.altitude_ref_m += error.clamp(-rate * dt_s, rate * dt_s);
                if self.altitude_ref_m == self.target_m
                    && (altitude_m - self.target_m).abs() < self.config.arrival_tolerance_m
                {
                    self.mode = Hovering;
                }
            }
            Landing => {
                // Down at the descent rate, to a little below the floor so that it touches.
                self.altitude_ref_m =
                    (self.altitude_ref_m - self.config.descent_rate_m_s * dt_s).max(-0.2);
                // On the floor, or whatever it came down on: low over the surface under
                // it, and no longer descending (the surface holds it).
                if height_m < self.config.landed_altitude_m
                    && vertical_speed_m_s.abs() < self.config.landed_speed_m_s
                {
                    self.mode = Disarmed;
                }
            }
            Disarmed | Armed => self.altitude_ref_m = altitude_m.max(0.0),
            Hovering | Displacement => {}
        }
        ModeOutput {
            mode: self.mode,
            motors_on: !matches!(self.mode, Disarmed | Armed),
            altitude_ref_m: self.altitude_ref_m,
            climb_rate_ref_m_s: if self.mode == Displacement {
                self.climb_rate_m_s
            } else {
                0.0
            },
        }
    }
}

#[cfg(test)]
mod climb_tests {
    use super::*;

    #[test]
    fn the_altitude_displacement_climbs_only_while_displacing_and_within_bounds() {
        let mut m = Modes::new(ModeConfig::default()).unwrap();
        m.request(ModeRequest::Arm, 0.0).unwrap();
        m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0)
            .unwrap();
        m.climb(0.3, 1.0);
        assert_eq!(
            m.update(0.0, 0.0, 0.0, 0.0).altitude_ref_m,
            0.0,
            "not while taking off"
        );
        for _ in 0..1000 {
            m.update(0.01, 1.0, 1.0, 0.0);
        }
        m.request(ModeRequest::Start, 1.0).unwrap();
        m.climb(0.3, 1.0);
        assert!((m.update(0.0, 1.0, 1.0, 0.0).altitude_ref_m - 1.3).abs() < 1e-12);
        // Never faster than the take-off climb rate up, the landing rate down; never above
        // the ceiling, never below the displacement's floor.
        let max = ModeConfig::default();
        m.climb(10.0, 1.0);
        assert!(
            (m.update(0.0, 1.3, 1.3, 0.0).altitude_ref_m - (1.3 + max.climb_rate_m_s)).abs()
                < 1e-12
        );
        m.climb(f64::NAN, 1.0);
        assert!(
            (m.update(0.0, 1.8, 1.8, 0.0).altitude_ref_m - (1.3 + max.climb_rate_m_s)).abs()
                < 1e-12
        );
        m.climb(0.5, 100.0);
        assert_eq!(
            m.update(0.0, 1.8, 1.8, 0.0).altitude_ref_m,
            max.max_altitude_m
        );
        m.climb(-10.0, 1.0);
        let out = m.update(0.0, 3.5, 3.5, 0.0);
        assert!((out.altitude_ref_m - (max.max_altitude_m - max.descent_rate_m_s)).abs() < 1e-12);
        assert_eq!(out.climb_rate_ref_m_s, -max.descent_rate_m_s);
        m.climb(-0.3, 100.0);
        assert_eq!(
            m.update(0.0, 1.0, 1.0, 0.0).altitude_ref_m,
            max.min_displacement_altitude_m
        );
        m.climb(-0.3, 1.0);
        let out = m.update(0.0, 0.5, 0.5, 0.0);
        assert_eq!(out.altitude_ref_m, max.min_displacement_altitude_m);
        assert_eq!(out.climb_rate_ref_m_s, 0.0, "no rate once at the floor");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn modes() -> Modes {
        Modes::new(ModeConfig::default()).unwrap()
    }

    #[test]
    fn take_off_ramps_the_reference_and_arrives() {
        let mut m = modes();
        assert_eq!(m.request(ModeRequest::Arm, 0.0), Ok(FlightMode::Armed));
        assert!(!m.update(0.002, 0.0, 0.0, 0.0).motors_on);
        assert_eq!(
            m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0),
            Ok(FlightMode::TakingOff)
        );
        let out = m.update(1.0, 0.4, 0.4, 0.0);
        assert!(out.motors_on);
        assert!((out.altitude_ref_m - 0.5).abs() < 1e-12);
        let out = m.update(1.0, 0.9, 0.9, 0.0);
        assert_eq!((out.mode, out.altitude_ref_m), (FlightMode::TakingOff, 1.0));
        assert_eq!(m.update(0.002, 0.99, 0.99, 0.0).mode, FlightMode::Hovering);
    }

    #[test]
    fn a_lower_target_descends_at_the_descent_rate() {
        let mut m = modes();
        m.request(ModeRequest::Arm, 0.0).unwrap();
        m.request(ModeRequest::TakeOff { altitude_m: 2.0 }, 0.0)
            .unwrap();
        m.update(10.0, 2.0, 2.0, 0.0);
        assert_eq!(m.mode(), FlightMode::Hovering);
        m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 2.0)
            .unwrap();
        let out = m.update(1.0, 2.0, 2.0, 0.0);
        assert!((out.altitude_ref_m - 1.6).abs() < 1e-12);
    }

    #[test]
    fn landing_descends_and_disarms_on_the_floor() {
        let mut m = modes();
        m.request(ModeRequest::Arm, 0.0).unwrap();
        m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0)
            .unwrap();
        m.update(3.0, 1.0, 1.0, 0.0);
        assert_eq!(m.mode(), FlightMode::Hovering);
        assert_eq!(m.request(ModeRequest::Land, 1.0), Ok(FlightMode::Landing));
        let out = m.update(1.0, 1.0, 1.0, 0.0);
        assert!((out.altitude_ref_m - 0.6).abs() < 1e-12);
        assert_eq!(m.update(0.002, 0.5, 0.5, -0.4).mode, FlightMode::Landing);
        // Low but still descending: not landed yet.
        assert_eq!(m.update(0.002, 0.05, 0.05, -0.4).mode, FlightMode::Landing);
        // Come down on a box, its top 0.6 m over the floor: landed on it.
        let mut on_box = m.clone();
        assert_eq!(
            on_box.update(0.002, 0.65, 0.05, 0.0).mode,
            FlightMode::Disarmed
        );
        let out = m.update(0.002, 0.05, 0.05, 0.0);
        assert_eq!(out.mode, FlightMode::Disarmed);
        assert!(!out.motors_on);
    }

    #[test]
    fn start_needs_hovering_and_hold_keeps_the_altitude() {
        let mut m = modes();
        m.request(ModeRequest::Arm, 0.0).unwrap();
        assert!(
            m.request(ModeRequest::Start, 0.0)
                .unwrap_err()
                .contains("hover first")
        );
        m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0)
            .unwrap();
        m.update(3.0, 1.0, 1.0, 0.0);
        assert_eq!(
            m.request(ModeRequest::Start, 1.0),
            Ok(FlightMode::Displacement)
        );
        assert_eq!(m.request(ModeRequest::Land, 1.0), Ok(FlightMode::Landing));
        m.update(1.0, 0.7, 0.7, 0.0);
        assert_eq!(m.request(ModeRequest::Hold, 0.7), Ok(FlightMode::Hovering));
        let out = m.update(1.0, 0.7, 0.7, 0.0);
        assert!((out.altitude_ref_m - 0.7).abs() < 1e-12);
        assert!(out.motors_on);
    }

    #[test]
    fn nonsense_is_refused_with_a_reason_and_kill_always_works() {
        let mut m = modes();
        assert!(
            m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0)
                .unwrap_err()
                .contains("arm first")
        );
        assert!(m.request(ModeRequest::Land, 0.0).is_err());
        m.request(ModeRequest::Arm, 0.0).unwrap();
        assert!(
            m.request(ModeRequest::Arm, 0.0)
                .unwrap_err()
                .contains("already armed")
        );
        assert!(
            m.request(ModeRequest::TakeOff { altitude_m: 9.0 }, 0.0)
                .unwrap_err()
                .contains("outside")
        );
        assert!(
            m.request(
                ModeRequest::TakeOff {
                    altitude_m: f64::NAN
                },
                0.0
            )
            .is_err()
        );
        m.request(ModeRequest::TakeOff { altitude_m: 1.0 }, 0.0)
            .unwrap();
        assert_eq!(m.request(ModeRequest::Kill, 0.5), Ok(FlightMode::Disarmed));
        assert!(!m.update(0.002, 0.5, 0.5, 0.0).motors_on);
    }
}
