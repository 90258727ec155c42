//! The simulated quadrotor: the airframe's rotors driving its rigid body, with the floor in
//! the way, and the truth a bench reads from it.
//!
//! A step of dt first advances the motors (exact first-order lag), then integrates the body
//! with RK4 over dt holding the rotors' force and torque at their end-of-lag values, then
//! applies the floor. Callers step at 1 kHz or faster (the motor time constant is ~30 ms).

use nalgebra::{UnitQuaternion, Vector3};
use protocol::airframe::Airframe;

use super::rigid_body::gravity_m_s2;
use super::rotor::hover_esc_command;
use super::{
    BodyWrench, Contact, CrashLimits, DynamicsError, EulerAngles, Ground, GroundEvent, RigidBody,
    RigidBodyState, Rotors,
};

/// The quadrotor: rotors, rigid body and floor contact.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    hover_command: i16,
    rotors: Rotors,
    body: RigidBody,
    ground: Ground,
    state: RigidBodyState,
    specific_force_body_m_s2: Vector3<f64>,
}

impl Quadrotor {
    /// The airframe at rest on the floor at the world origin, heading 0, rotors stopped,
    /// with the default [`CrashLimits`].
    pub fn new(airframe: &Airframe) -> Result<Self, DynamicsError> {
        let state = RigidBodyState::at_rest(Vector3::zeros(), 0.0);
        let mut quadrotor = Self {
            hover_command: hover_esc_command(airframe),
            rotors: Rotors::new(airframe)?,
            body: RigidBody::from_airframe(airframe)?,
            ground: Ground::new(CrashLimits::default(), &state)?,
            state,
            specific_force_body_m_s2: Vector3::zeros(),
        };
        quadrotor.measure(&BodyWrench::zero());
        Ok(quadrotor)
    }

    /// The same, each rotor's thrust times its factor in `scale` (ESC order); call before
    /// the first step.
    pub fn with_rotor_thrust_scale(mut self, scale: [f64; 4]) -> Result<Self, DynamicsError> {
        self.rotors = self.rotors.with_thrust_scale(scale)?;
        Ok(self)
    }

    /// The same, judging touchdowns by `limits`; call before the first step.
    pub fn with_crash_limits(mut self, limits: CrashLimits) -> Result<Self, DynamicsError> {
        self.ground = Ground::new(limits, &self.state)?;
        Ok(self)
    }

    /// The same, but in the air at `position_m` (world, z < 0), level, heading `yaw_rad`,
    /// still, with every ESC at [`Quadrotor::hover_esc_command`] and the rotors already at
    /// that speed; call before the first step.
    pub fn hovering_at(
        mut self,
        position_m: Vector3<f64>,
        yaw_rad: f64,
    ) -> Result<Self, DynamicsError> {
        if !(position_m.iter().all(|v| v.is_finite()) && position_m.z < 0.0 && yaw_rad.is_finite())
        {
            return Err(DynamicsError::StartPosition {
                position_m: position_m.into(),
            });
        }
        self.state = RigidBodyState::at_rest(position_m, yaw_rad);
        self.ground = Ground::new(self.ground.limits(), &self.state)?;
        self.rotors.set_commands([self.hover_command; 4]);
        self.rotors.settle();
        self.measure(&self.rotors.wrench());
        Ok(self)
    }

    /// The ESC command, the same on all four, nearest to the hover speed: the rotors then
    /// carry the weight to within the command's quantisation (about 1e-4 of it).
    pub fn hover_esc_command(&self) -> i16 {
        self.hover_command
    }

    /// Sets the four ESC commands in the airframe's ESC order (0..=8191 ask for 0 to the
    /// maximum rotor speed, linearly; negatives ask for 0); held until the next call.
    pub fn set_esc_commands(&mut self, commands: [i16; 4]) {
        self.rotors.set_commands(commands);
    }

    /// The ESC commands last set.
    pub fn esc_commands(&self) -> [i16; 4] {
        self.rotors.commands()
    }

    /// Advances the simulation by `dt_s`; reports a lift-off, touchdown or crash. On an error
    /// nothing changes.
    pub fn step(&mut self, dt_s: f64) -> Result<Option<GroundEvent>, DynamicsError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(DynamicsError::TimeStep { dt_s });
        }
        let mut rotors = self.rotors.clone();
        rotors.step(dt_s);
        let wrench = rotors.wrench();
        let mut ground = self.ground;
        let (state, event) = ground.advance(&self.body, &self.state, &wrench, dt_s);
        if !state.is_finite() {
            return Err(DynamicsError::Diverged { dt_s });
        }
        self.rotors = rotors;
        self.ground = ground;
        self.state = state;
        self.measure(&wrench);
        Ok(event)
    }

    /// Updates the specific force for the current state and contact.
    fn measure(&mut self, wrench: &BodyWrench) {
        self.specific_force_body_m_s2 = match self.ground.contact() {
            Contact::Airborne => self.body.specific_force_body_m_s2(&self.state, wrench),
            // Still on the floor: a = 0, so a − g = −g.
            Contact::OnGround | Contact::Crashed(_) => self
                .state
                .attitude
                .inverse_transform_vector(&-gravity_m_s2()),
        };
    }

    /// The whole rigid-body state.
    pub fn state(&self) -> &RigidBodyState {
        &self.state
    }

    /// Centre of gravity, world frame (z down), m.
    pub fn position_m(&self) -> Vector3<f64> {
        self.state.position_m
    }

    /// Velocity, world frame, m/s.
    pub fn velocity_m_s(&self) -> Vector3<f64> {
        self.state.velocity_m_s
    }

    /// Body→world attitude.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.state.attitude
    }

    /// Roll, pitch, yaw (ZYX), rad.
    pub fn euler_angles(&self) -> EulerAngles {
        self.state.euler_angles()
    }

    /// Body rates (p, q, r), rad/s: what a gyro reads.
    pub fn body_rates_rad_s(&self) -> Vector3<f64> {
        self.state.body_rates_rad_s
    }

    /// What an accelerometer at the centre of gravity reads, body axes, m/s²: the specific
    /// force a − g, measured (thrust, drag and the floor's reaction, over m), not gravity:
    /// (0, 0, −9.80665) at rest level or in hover, zero in free fall.
    pub fn specific_force_body_m_s2(&self) -> Vector3<f64> {
        self.specific_force_body_m_s2
    }

    /// Rotor speeds, rad/s, in ESC order.
    pub fn rotor_speeds_rad_s(&self) -> [f64; 4] {
        self.rotors.speeds_rad_s()
    }

    /// The contact with the floor.
    pub fn contact(&self) -> Contact {
        self.ground.contact()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::CrashCause;
    use protocol::airframe::Geometry;

    const G: f64 = Airframe::GRAVITY_M_S2;
    const DT_S: f64 = 0.001;

    /// Steps `n` times, collecting the events.
    fn run(q: &mut Quadrotor, n: usize) -> Vec<GroundEvent> {
        (0..n).filter_map(|_| q.step(DT_S).unwrap()).collect()
    }

    /// In the air at hover equilibrium with the hover commands, for both geometries: within
    /// 1 mm for 1 s (the residue is the command's quantisation), attitude unmoved, and the
    /// accelerometer reads −g along body Z.
    #[test]
    fn hover_commands_hold_position_within_a_millimetre_for_a_second() {
        for geometry in [Geometry::X, Geometry::Plus] {
            let airframe = Airframe {
                geometry,
                ..Default::default()
            };
            let start = Vector3::new(1.0, -2.0, -1.5);
            let mut q = Quadrotor::new(&airframe)
                .unwrap()
                .hovering_at(start, 0.4)
                .unwrap();
            let attitude = q.attitude();
            for _ in 0..1000 {
                assert_eq!(q.step(DT_S).unwrap(), None);
                let drift_m = (q.position_m() - start).norm();
                assert!(drift_m < 1e-3, "{geometry:?}: {drift_m} m");
            }
            assert_eq!(q.contact(), Contact::Airborne);
            assert!(q.attitude().angle_to(&attitude) < 1e-9);
            assert!(q.body_rates_rad_s().norm() < 1e-9);
            let f = q.specific_force_body_m_s2();
            assert!((f - Vector3::new(0.0, 0.0, -G)).norm() < 1e-2, "{f}");
            assert!(f.xy().norm() < 1e-9, "{f}");
        }
    }

    /// On the floor with zero (or negative) commands: no event, no motion, −g measured.
    #[test]
    fn zero_commands_on_the_floor_stay_on_the_floor() {
        let mut q = Quadrotor::new(&Airframe::default()).unwrap();
        assert_eq!(q.contact(), Contact::OnGround);
        for commands in [[0; 4], [-100; 4]] {
            q.set_esc_commands(commands);
            assert!(run(&mut q, 1000).is_empty());
            assert_eq!(q.contact(), Contact::OnGround);
            assert_eq!(q.position_m(), Vector3::zeros());
            assert_eq!(q.velocity_m_s(), Vector3::zeros());
            assert_eq!(q.rotor_speeds_rad_s(), [0.0; 4]);
            let f = q.specific_force_body_m_s2();
            assert!((f - Vector3::new(0.0, 0.0, -G)).norm() < 1e-12, "{f}");
        }
    }

    /// Full throttle lifts off once the rotors pass the hover speed (≈ 0.78 τ); cutting the
    /// motors after half a second makes it fall back and crash, too fast; then nothing moves.
    #[test]
    fn full_throttle_lifts_off_and_cutting_the_motors_crashes() {
        let airframe = Airframe::default();
        let mut q = Quadrotor::new(&airframe).unwrap();
        q.set_esc_commands([8191; 4]);
        let events = run(&mut q, 500);
        assert_eq!(events, vec![GroundEvent::LiftOff]);
        assert!(q.position_m().z < -1.0, "{}", q.position_m());
        q.set_esc_commands([0; 4]);
        let events = run(&mut q, 10_000);
        let [GroundEvent::Crash(crash)] = events[..] else {
            panic!("{events:?}");
        };
        assert_eq!(crash.cause, CrashCause::TooFast);
        assert_eq!(q.contact(), Contact::Crashed(crash));
        let wreck = *q.state();
        q.set_esc_commands([8191; 4]);
        assert!(run(&mut q, 1000).is_empty());
        assert_eq!(*q.state(), wreck);
    }

    /// Slightly below the hover command from 20 cm it sinks and lands gently.
    #[test]
    fn slightly_below_hover_it_sinks_and_lands() {
        let mut q = Quadrotor::new(&Airframe::default())
            .unwrap()
            .hovering_at(Vector3::new(0.0, 0.0, -0.2), 0.0)
            .unwrap();
        let command = q.hover_esc_command() - 50;
        q.set_esc_commands([command; 4]);
        let events = run(&mut q, 3000);
        let [GroundEvent::Touchdown { speed_m_s, .. }] = events[..] else {
            panic!("{events:?}");
        };
        assert!((0.1..0.5).contains(&speed_m_s), "{speed_m_s}");
        assert_eq!(q.contact(), Contact::OnGround);
        assert_eq!(q.position_m().z, 0.0);
    }

    /// X frame at hover, right-hand rotors (FR, RR: y > 0) faster, left slower: the body
    /// rolls left (negative roll rate and roll) and drifts left (−y).
    #[test]
    fn right_rotors_faster_roll_the_vehicle_left() {
        let mut q = Quadrotor::new(&Airframe::default())
            .unwrap()
            .hovering_at(Vector3::new(0.0, 0.0, -2.0), 0.0)
            .unwrap();
        let h = q.hover_esc_command();
        q.set_esc_commands([h + 100, h - 100, h - 100, h + 100]);
        assert!(run(&mut q, 300).is_empty());
        let e = q.euler_angles();
        assert!(q.body_rates_rad_s().x < 0.0 && e.roll_rad < 0.0, "{e:?}");
        assert!(e.pitch_rad.abs() < 1e-9 && e.yaw_rad.abs() < 1e-9, "{e:?}");
        assert!(q.velocity_m_s().y < 0.0, "{}", q.velocity_m_s());
    }

    #[test]
    fn rejects_bad_airframes_steps_and_starts() {
        let heavy = Airframe {
            mass_kg: 10.0,
            ..Default::default()
        };
        assert!(matches!(
            Quadrotor::new(&heavy),
            Err(DynamicsError::Airframe(_))
        ));
        let mut q = Quadrotor::new(&Airframe::default()).unwrap();
        let before = q.clone();
        for dt_s in [0.0, -0.001, f64::NAN, f64::INFINITY] {
            assert!(matches!(q.step(dt_s), Err(DynamicsError::TimeStep { .. })));
        }
        assert_eq!(q, before);
        assert!(matches!(
            q.clone().hovering_at(Vector3::zeros(), 0.0),
            Err(DynamicsError::StartPosition { .. })
        ));
        let bad = CrashLimits {
            max_touchdown_speed_m_s: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            q.with_crash_limits(bad),
            Err(DynamicsError::Parameter { .. })
        ));
    }
}
