//! The floor at z = 0 (world z down: the vehicle touches it when its centre of gravity has
//! z ≥ 0; the landing gear's height is not modelled).
//!
//! On the floor the vehicle rests: the floor's normal force and friction cancel whatever the
//! rotors do not carry, so it stays at z = 0, still, level, with its yaw, rates zeroed, until
//! the upward thrust exceeds the weight; then it lifts off. Touching down faster than
//! [`CrashLimits::max_touchdown_speed_m_s`] (the whole speed, horizontal too) or tilted more
//! than [`CrashLimits::max_tilt_rad`] is a crash: the vehicle then lies where it hit, at its
//! tilt, for good.

use serde::{Deserialize, Serialize};

use super::{BodyWrench, DynamicsError, RigidBody, RigidBodyState, positive};

/// When a touchdown is a crash.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrashLimits {
    /// Highest speed at touchdown that is a landing, m/s.
    pub max_touchdown_speed_m_s: f64,
    /// Largest angle between body Z and the vertical at touchdown that is a landing, rad.
    pub max_tilt_rad: f64,
}

impl Default for CrashLimits {
    fn default() -> Self {
        Self {
            max_touchdown_speed_m_s: 1.0,
            max_tilt_rad: 30.0_f64.to_radians(),
        }
    }
}

impl CrashLimits {
    /// Checks that both limits are positive and finite.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        positive("max_touchdown_speed_m_s", self.max_touchdown_speed_m_s)?;
        positive("max_tilt_rad", self.max_tilt_rad)?;
        Ok(())
    }
}

/// Why a touchdown was a crash; speed is checked first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrashCause {
    /// Faster than [`CrashLimits::max_touchdown_speed_m_s`].
    TooFast,
    /// More tilted than [`CrashLimits::max_tilt_rad`].
    TooTilted,
}

/// A crash and how the vehicle hit the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crash {
    /// Which limit it broke.
    pub cause: CrashCause,
    /// Speed at touchdown, m/s.
    pub speed_m_s: f64,
    /// Tilt at touchdown, rad.
    pub tilt_rad: f64,
}

/// Where the vehicle is with respect to the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Contact {
    /// Flying.
    Airborne,
    /// Resting on the floor.
    OnGround,
    /// Crashed: frozen on the floor.
    Crashed(Crash),
}

/// A change of [`Contact`] during a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GroundEvent {
    /// Left the floor.
    LiftOff,
    /// Landed within the limits.
    Touchdown {
        /// Speed at touchdown, m/s.
        speed_m_s: f64,
        /// Tilt at touchdown, rad.
        tilt_rad: f64,
    },
    /// Hit the floor beyond the limits.
    Crash(Crash),
}

/// The floor and the vehicle's contact with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    limits: CrashLimits,
    contact: Contact,
}

impl Ground {
    /// The floor, with the vehicle on it if `state` is at z ≥ 0 and airborne otherwise.
    pub fn new(limits: CrashLimits, state: &RigidBodyState) -> Result<Self, DynamicsError> {
        limits.validate()?;
        let contact = if state.position_m.z >= 0.0 {
            Contact::OnGround
        } else {
            Contact::Airborne
        };
        Ok(Self { limits, contact })
    }

    /// The limits touchdowns are judged by.
    pub fn limits(&self) -> CrashLimits {
        self.limits
    }

    /// The contact now.
    pub fn contact(&self) -> Contact {
        self.contact
    }

    /// Advances `state` by `dt_s` (> 0) under `wrench` with the floor in the way: integrates
    /// the body in flight (RK4), holds it on the floor, and reports a change of contact.
    pub fn advance(
        &mut self,
        body: &RigidBody,
        state: &RigidBodyState,
        wrench: &BodyWrench,
        dt_s: f64,
    ) -> (RigidBodyState, Option<GroundEvent>) {
        match self.contact {
            Contact::Crashed(_) => (wreck(state), None),
            Contact::OnGround => {
                let upward_thrust_n = -(state.attitude * wrench.force_n).z;
                if upward_thrust_n > body.weight_n() {
                    let next = body.step_rk4(state, wrench, dt_s);
                    if next.position_m.z < 0.0 {
                        self.contact = Contact::Airborne;
                        return (next, Some(GroundEvent::LiftOff));
                    }
                }
                (rest(state), None)
            }
            Contact::Airborne => {
                let next = body.step_rk4(state, wrench, dt_s);
                if next.position_m.z < 0.0 {
                    return (next, None);
                }
                self.touch_down(&next)
            }
        }
    }

    /// The vehicle has reached the floor: a landing or a crash.
    fn touch_down(&mut self, state: &RigidBodyState) -> (RigidBodyState, Option<GroundEvent>) {
        let speed_m_s = state.velocity_m_s.norm();
        let tilt_rad = state.tilt_rad();
        let cause = if speed_m_s > self.limits.max_touchdown_speed_m_s {
            Some(CrashCause::TooFast)
        } else if tilt_rad > self.limits.max_tilt_rad {
            Some(CrashCause::TooTilted)
        } else {
            None
        };
        match cause {
            Some(cause) => {
                let crash = Crash {
                    cause,
                    speed_m_s,
                    tilt_rad,
                };
                self.contact = Contact::Crashed(crash);
                (wreck(state), Some(GroundEvent::Crash(crash)))
            }
            None => {
                self.contact = Contact::OnGround;
                (
                    rest(state),
                    Some(GroundEvent::Touchdown {
                        speed_m_s,
                        tilt_rad,
                    }),
                )
            }
        }
    }
}

/// Resting on the floor: z = 0, still, level, yaw kept.
fn rest(state: &RigidBodyState) -> RigidBodyState {
    let mut position_m = state.position_m;
    position_m.z = 0.0;
    RigidBodyState::at_rest(position_m, state.euler_angles().yaw_rad)
}

/// Wrecked on the floor: z = 0, still, at the attitude it hit with.
fn wreck(state: &RigidBodyState) -> RigidBodyState {
    let mut wrecked = rest(state);
    wrecked.attitude = state.attitude;
    wrecked
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, UnitQuaternion, Vector3};
    use protocol::airframe::Airframe;

    const G: f64 = Airframe::GRAVITY_M_S2;
    const DT_S: f64 = 0.001;

    fn body() -> RigidBody {
        RigidBody::new(
            1.2,
            Matrix3::from_diagonal(&Vector3::new(0.012, 0.012, 0.022)),
            Vector3::zeros(),
        )
        .unwrap()
    }

    fn thrust(body: &RigidBody, fraction_of_weight: f64) -> BodyWrench {
        BodyWrench {
            force_n: Vector3::new(0.0, 0.0, -fraction_of_weight * body.weight_n()),
            torque_nm: Vector3::zeros(),
        }
    }

    /// Steps until an event or `max_steps`; returns the state, the event and the steps taken.
    fn until_event(
        ground: &mut Ground,
        body: &RigidBody,
        mut state: RigidBodyState,
        wrench: &BodyWrench,
        max_steps: usize,
    ) -> (RigidBodyState, Option<GroundEvent>, usize) {
        for step in 1..=max_steps {
            let (next, event) = ground.advance(body, &state, wrench, DT_S);
            state = next;
            if event.is_some() {
                return (state, event, step);
            }
        }
        (state, None, max_steps)
    }

    /// Below the weight (here with a roll torque too) the vehicle stays put, level, still.
    #[test]
    fn rests_on_the_floor_while_thrust_is_below_weight() {
        let b = body();
        let start = RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 0.0), 0.5);
        let mut ground = Ground::new(CrashLimits::default(), &start).unwrap();
        assert_eq!(ground.contact(), Contact::OnGround);
        for fraction in [0.0, 0.9, 1.0] {
            let mut wrench = thrust(&b, fraction);
            wrench.torque_nm.x = 0.05;
            let (s, event, _) = until_event(&mut ground, &b, start, &wrench, 1000);
            assert_eq!(event, None, "{fraction}");
            assert_eq!(ground.contact(), Contact::OnGround);
            assert_eq!(s.position_m, start.position_m);
            assert_eq!(s.velocity_m_s, Vector3::zeros());
            assert_eq!(s.body_rates_rad_s, Vector3::zeros());
            assert!(s.attitude.angle_to(&start.attitude) < 1e-12);
        }
    }

    /// Above the weight it lifts off on the first step and climbs at (T/m − g):
    /// z = −½ (0.1 g) t² for 1.1 times the weight.
    #[test]
    fn lifts_off_when_thrust_exceeds_weight() {
        let b = body();
        let start = RigidBodyState::at_rest(Vector3::zeros(), 0.0);
        let mut ground = Ground::new(CrashLimits::default(), &start).unwrap();
        let wrench = thrust(&b, 1.1);
        let (mut s, event, steps) = until_event(&mut ground, &b, start, &wrench, 10);
        assert_eq!((event, steps), (Some(GroundEvent::LiftOff), 1));
        assert_eq!(ground.contact(), Contact::Airborne);
        let (s_end, event, _) = until_event(&mut ground, &b, s, &wrench, 999);
        assert_eq!(event, None);
        s = s_end;
        assert!(
            (s.position_m.z + 0.5 * 0.1 * G).abs() < 1e-9,
            "{}",
            s.position_m
        );
    }

    /// Descending at 0.5 m/s, rolled 0.1 rad, heading 1 rad: a touchdown, after which the
    /// vehicle rests level with its heading.
    #[test]
    fn gentle_landing_is_a_touchdown() {
        let b = body();
        let mut start = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.05), 1.0);
        start.velocity_m_s.z = 0.5;
        start.attitude = UnitQuaternion::from_euler_angles(0.1, 0.0, 1.0);
        let mut ground = Ground::new(CrashLimits::default(), &start).unwrap();
        assert_eq!(ground.contact(), Contact::Airborne);
        let wrench = thrust(&b, 1.0);
        let (s, event, steps) = until_event(&mut ground, &b, start, &wrench, 1000);
        let Some(GroundEvent::Touchdown {
            speed_m_s,
            tilt_rad,
        }) = event
        else {
            panic!("{event:?}");
        };
        assert!((90..110).contains(&steps), "{steps}");
        assert!((speed_m_s - 0.5).abs() < 0.02, "{speed_m_s}");
        assert!((tilt_rad - 0.1).abs() < 1e-9, "{tilt_rad}");
        assert_eq!(ground.contact(), Contact::OnGround);
        let e = s.euler_angles();
        assert_eq!(s.position_m.z, 0.0);
        assert_eq!(s.velocity_m_s, Vector3::zeros());
        assert!(e.roll_rad == 0.0 && e.pitch_rad == 0.0 && (e.yaw_rad - 1.0).abs() < 1e-12);
    }

    /// Descending at 3 m/s: a crash, too fast; afterwards the wreck stays put, whatever the
    /// thrust, with no more events.
    #[test]
    fn fast_touchdown_is_a_crash() {
        let b = body();
        let mut start = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.1), 0.0);
        start.velocity_m_s.z = 3.0;
        let mut ground = Ground::new(CrashLimits::default(), &start).unwrap();
        let (s, event, _) = until_event(&mut ground, &b, start, &BodyWrench::zero(), 1000);
        let Some(GroundEvent::Crash(crash)) = event else {
            panic!("{event:?}");
        };
        assert_eq!(crash.cause, CrashCause::TooFast);
        assert!((crash.speed_m_s - 3.3).abs() < 0.05, "{crash:?}");
        assert_eq!(ground.contact(), Contact::Crashed(crash));
        let (after, event, _) = until_event(&mut ground, &b, s, &thrust(&b, 2.0), 100);
        assert_eq!(event, None);
        assert_eq!(after, s);
        assert_eq!(after.position_m.z, 0.0);
    }

    /// Slow but rolled 40°: a crash, too tilted; the wreck keeps its tilt.
    #[test]
    fn tilted_touchdown_is_a_crash() {
        let b = body();
        let roll_rad = 40.0_f64.to_radians();
        let mut start = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.01), 0.0);
        start.velocity_m_s.z = 0.3;
        start.attitude = UnitQuaternion::from_euler_angles(roll_rad, 0.0, 0.0);
        let mut ground = Ground::new(CrashLimits::default(), &start).unwrap();
        let (s, event, _) = until_event(&mut ground, &b, start, &BodyWrench::zero(), 1000);
        let Some(GroundEvent::Crash(crash)) = event else {
            panic!("{event:?}");
        };
        assert_eq!(crash.cause, CrashCause::TooTilted);
        assert!((crash.tilt_rad - roll_rad).abs() < 1e-9, "{crash:?}");
        assert!((s.euler_angles().roll_rad - roll_rad).abs() < 1e-9);
    }

    /// The limits are configurable: 3 m/s lands under a 5 m/s limit; bad limits are refused.
    #[test]
    fn crash_limits_are_configurable_and_checked() {
        let b = body();
        let mut start = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.01), 0.0);
        start.velocity_m_s.z = 3.0;
        let limits = CrashLimits {
            max_touchdown_speed_m_s: 5.0,
            ..Default::default()
        };
        let mut ground = Ground::new(limits, &start).unwrap();
        let (_, event, _) = until_event(&mut ground, &b, start, &BodyWrench::zero(), 1000);
        assert!(
            matches!(event, Some(GroundEvent::Touchdown { .. })),
            "{event:?}"
        );
        let bad = CrashLimits {
            max_tilt_rad: -1.0,
            ..Default::default()
        };
        assert!(matches!(
            Ground::new(bad, &start),
            Err(DynamicsError::Parameter {
                name: "max_tilt_rad",
                ..
            })
        ));
    }
}
