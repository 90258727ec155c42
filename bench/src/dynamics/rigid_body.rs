//! The quadrotor as a 6-DoF rigid body, integrated with fourth-order Runge–Kutta.
//!
//! With R the body→world rotation, F and τ the body-axes force and torque, D the linear drag
//! (body axes) and I the inertia matrix:
//!
//! - m v̇ = R (F − D Rᵀv) + m g ẑ, ṗ = v (world frame, z down);
//! - I ω̇ = τ − ω × Iω (Euler's equations, body rates);
//! - q̇ = ½ q ⊗ (0, ω) (body→world unit quaternion).
//!
//! This generalises the paper's eq. 27–32 (Section III) to any yaw, large angles, a full
//! inertia matrix, the gyroscopic term and drag. Without drag, at zero yaw, with thrust
//! F = (0, 0, −u) and altitude −z, it gives m ẍ = −u cos φ sin θ, m ÿ = u sin φ and
//! −m z̈ = u cos θ cos φ − m g: eq. 29 exactly, eq. 27–28 to first order in the angles (the
//! paper composes its Euler angles in another order). At small rates Euler's equations
//! become the double integrators of eq. 30–32, with the inertia in place of the paper's m.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use protocol::airframe::Airframe;

use super::{DynamicsError, non_negative, positive};

/// World-frame gravity, z down, m/s².
pub fn gravity_m_s2() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, Airframe::GRAVITY_M_S2)
}

/// A force and a torque on the body, both in body axes, about the centre of gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyWrench {
    /// Force, body axes, N.
    pub force_n: Vector3<f64>,
    /// Torque about the centre of gravity, body axes, N·m.
    pub torque_nm: Vector3<f64>,
}

impl BodyWrench {
    /// No force, no torque.
    pub fn zero() -> Self {
        Self {
            force_n: Vector3::zeros(),
            torque_nm: Vector3::zeros(),
        }
    }
}

/// Roll, pitch and yaw, ZYX (aerospace) convention: R = Rz(yaw) Ry(pitch) Rx(roll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerAngles {
    /// Rotation about body X, rad; positive right side down.
    pub roll_rad: f64,
    /// Rotation about body Y, rad, in [−π/2, π/2]; positive nose up.
    pub pitch_rad: f64,
    /// Rotation about world z (down), rad, in (−π, π]; positive nose right.
    pub yaw_rad: f64,
}

impl EulerAngles {
    /// The ZYX angles of a body→world attitude.
    pub fn from_attitude(attitude: &UnitQuaternion<f64>) -> Self {
        let (roll_rad, pitch_rad, yaw_rad) = attitude.euler_angles();
        Self {
            roll_rad,
            pitch_rad,
            yaw_rad,
        }
    }
}

/// The rigid body's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// Centre of gravity, world frame (z down), m.
    pub position_m: Vector3<f64>,
    /// Velocity, world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Body→world rotation.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity in body axes (p, q, r), rad/s.
    pub body_rates_rad_s: Vector3<f64>,
}

impl RigidBodyState {
    /// At rest, level, heading `yaw_rad`, at `position_m`.
    pub fn at_rest(position_m: Vector3<f64>, yaw_rad: f64) -> Self {
        Self {
            position_m,
            velocity_m_s: Vector3::zeros(),
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
            body_rates_rad_s: Vector3::zeros(),
        }
    }

    /// Roll, pitch and yaw of the attitude.
    pub fn euler_angles(&self) -> EulerAngles {
        EulerAngles::from_attitude(&self.attitude)
    }

    /// Angle between body Z and world z (down), rad: 0 level, π/2 on its side.
    pub fn tilt_rad(&self) -> f64 {
        let body_z_down = (self.attitude * Vector3::z()).z;
        body_z_down.clamp(-1.0, 1.0).acos()
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_m.iter().all(|v| v.is_finite())
            && self.velocity_m_s.iter().all(|v| v.is_finite())
            && self.attitude.coords.iter().all(|v| v.is_finite())
            && self.body_rates_rad_s.iter().all(|v| v.is_finite())
    }
}

/// The state with a raw (not necessarily unit) quaternion, as RK4 needs between stages.
#[derive(Debug, Clone, Copy)]
struct Raw {
    position_m: Vector3<f64>,
    velocity_m_s: Vector3<f64>,
    attitude: Quaternion<f64>,
    body_rates_rad_s: Vector3<f64>,
}

/// The time derivative of [`Raw`].
#[derive(Debug, Clone, Copy)]
struct Derivative {
    velocity_m_s: Vector3<f64>,
    acceleration_m_s2: Vector3<f64>,
    attitude_rate: Quaternion<f64>,
    angular_acceleration_rad_s2: Vector3<f64>,
}

impl Raw {
    fn from_state(state: &RigidBodyState) -> Self {
        Self {
            position_m: state.position_m,
            velocity_m_s: state.velocity_m_s,
            attitude: *state.attitude.quaternion(),
            body_rates_rad_s: state.body_rates_rad_s,
        }
    }

    /// self + h · d.
    fn advanced(&self, d: &Derivative, h_s: f64) -> Self {
        Self {
            position_m: self.position_m + d.velocity_m_s * h_s,
            velocity_m_s: self.velocity_m_s + d.acceleration_m_s2 * h_s,
            attitude: self.attitude + d.attitude_rate * h_s,
            body_rates_rad_s: self.body_rates_rad_s + d.angular_acceleration_rad_s2 * h_s,
        }
    }
}

/// Mass, inertia and drag of a rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBody {
    mass_kg: f64,
    inertia_kg_m2: Matrix3<f64>,
    inverse_inertia_kg_m2: Matrix3<f64>,
    linear_drag_n_s_m: Vector3<f64>,
}

impl RigidBody {
    /// A body of mass `mass_kg`, inertia matrix `inertia_kg_m2` (body axes, symmetric positive
    /// definite) and linear drag coefficients along body X, Y, Z, N/(m/s).
    pub fn new(
        mass_kg: f64,
        inertia_kg_m2: Matrix3<f64>,
        linear_drag_n_s_m: Vector3<f64>,
    ) -> Result<Self, DynamicsError> {
        positive("mass_kg", mass_kg)?;
        for &drag in linear_drag_n_s_m.iter() {
            non_negative("linear_drag_n_s_m", drag)?;
        }
        let asymmetry = (inertia_kg_m2 - inertia_kg_m2.transpose()).abs().max();
        if !inertia_kg_m2.iter().all(|v| v.is_finite())
            || asymmetry > 1e-12 * inertia_kg_m2.abs().max()
        {
            return Err(DynamicsError::Inertia);
        }
        let inverse_inertia_kg_m2 = inertia_kg_m2
            .cholesky()
            .ok_or(DynamicsError::Inertia)?
            .inverse();
        Ok(Self {
            mass_kg,
            inertia_kg_m2,
            inverse_inertia_kg_m2,
            linear_drag_n_s_m,
        })
    }

    /// The airframe's body: its mass, diagonal inertia and drag.
    pub fn from_airframe(airframe: &Airframe) -> Result<Self, DynamicsError> {
        airframe.validate().map_err(DynamicsError::Airframe)?;
        Self::new(
            airframe.mass_kg,
            Matrix3::from_diagonal(&Vector3::from(airframe.inertia_kg_m2)),
            Vector3::from(airframe.linear_drag_n_s_m),
        )
    }

    /// Mass, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Weight m g, N.
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * Airframe::GRAVITY_M_S2
    }

    /// Air drag on the body, body axes, N: −D Rᵀv.
    fn drag_body_n(
        &self,
        attitude: &UnitQuaternion<f64>,
        velocity_m_s: &Vector3<f64>,
    ) -> Vector3<f64> {
        -self
            .linear_drag_n_s_m
            .component_mul(&attitude.inverse_transform_vector(velocity_m_s))
    }

    /// What an accelerometer at the centre of gravity reads in free flight, body axes, m/s²:
    /// the specific force a − g = (F − D Rᵀv) / m; zero in free fall, (0, 0, −g) in hover.
    pub fn specific_force_body_m_s2(
        &self,
        state: &RigidBodyState,
        wrench: &BodyWrench,
    ) -> Vector3<f64> {
        (wrench.force_n + self.drag_body_n(&state.attitude, &state.velocity_m_s)) / self.mass_kg
    }

    /// The equations of motion of the module doc, at a raw state.
    fn derivative(&self, s: &Raw, wrench: &BodyWrench) -> Derivative {
        let rotation = UnitQuaternion::new_normalize(s.attitude);
        let force_body_n = wrench.force_n + self.drag_body_n(&rotation, &s.velocity_m_s);
        let w = s.body_rates_rad_s;
        let gyroscopic_nm = w.cross(&(self.inertia_kg_m2 * w));
        Derivative {
            velocity_m_s: s.velocity_m_s,
            acceleration_m_s2: rotation * force_body_n / self.mass_kg + gravity_m_s2(),
            attitude_rate: s.attitude * Quaternion::from_imag(w) * 0.5,
            angular_acceleration_rad_s2: self.inverse_inertia_kg_m2
                * (wrench.torque_nm - gyroscopic_nm),
        }
    }

    /// One classical RK4 step of `dt_s` with the wrench held; the attitude quaternion is
    /// renormalised at the end.
    pub fn step_rk4(
        &self,
        state: &RigidBodyState,
        wrench: &BodyWrench,
        dt_s: f64,
    ) -> RigidBodyState {
        let y = Raw::from_state(state);
        let k1 = self.derivative(&y, wrench);
        let k2 = self.derivative(&y.advanced(&k1, dt_s / 2.0), wrench);
        let k3 = self.derivative(&y.advanced(&k2, dt_s / 2.0), wrench);
        let k4 = self.derivative(&y.advanced(&k3, dt_s), wrench);
        let sixth = dt_s / 6.0;
        let end = y
            .advanced(&k1, sixth)
            .advanced(&k2, 2.0 * sixth)
            .advanced(&k3, 2.0 * sixth)
            .advanced(&k4, sixth);
        RigidBodyState {
            position_m: end.position_m,
            velocity_m_s: end.velocity_m_s,
            attitude: UnitQuaternion::new_normalize(end.attitude),
            body_rates_rad_s: end.body_rates_rad_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = Airframe::GRAVITY_M_S2;

    fn body(drag: [f64; 3]) -> RigidBody {
        RigidBody::new(
            1.2,
            Matrix3::from_diagonal(&Vector3::new(0.012, 0.012, 0.022)),
            Vector3::from(drag),
        )
        .unwrap()
    }

    fn run(
        body: &RigidBody,
        start: RigidBodyState,
        wrench: BodyWrench,
        dt_s: f64,
        steps: usize,
    ) -> RigidBodyState {
        (0..steps).fold(start, |s, _| body.step_rk4(&s, &wrench, dt_s))
    }

    /// Wraps an angle to (−π, π].
    fn wrap(angle_rad: f64) -> f64 {
        let a = angle_rad.rem_euclid(std::f64::consts::TAU);
        if a > std::f64::consts::PI {
            a - std::f64::consts::TAU
        } else {
            a
        }
    }

    /// No drag, no thrust: z = ½ g t², v = g t, exactly (RK4 integrates a constant
    /// acceleration without error).
    #[test]
    fn free_fall_matches_half_g_t_squared() {
        let b = body([0.0; 3]);
        let s = run(
            &b,
            RigidBodyState::at_rest(Vector3::new(1.0, 2.0, -10.0), 0.7),
            BodyWrench::zero(),
            0.001,
            2000,
        );
        assert!(
            (s.position_m.z - (-10.0 + 0.5 * G * 4.0)).abs() < 1e-9,
            "{}",
            s.position_m
        );
        assert!((s.velocity_m_s.z - 2.0 * G).abs() < 1e-9);
        assert!((s.position_m.xy() - Vector3::new(1.0, 2.0, 0.0).xy()).norm() < 1e-12);
        assert!(s.body_rates_rad_s.norm() == 0.0);
        assert!(b.specific_force_body_m_s2(&s, &BodyWrench::zero()).norm() == 0.0);
    }

    /// Thrust m g along body −Z, level, any yaw: nothing moves.
    #[test]
    fn hover_thrust_keeps_the_state_still() {
        let b = body([0.3, 0.3, 0.5]);
        let hover = BodyWrench {
            force_n: Vector3::new(0.0, 0.0, -b.weight_n()),
            torque_nm: Vector3::zeros(),
        };
        let start = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -1.0), 1.0);
        let s = run(&b, start, hover, 0.001, 5000);
        assert!(
            (s.position_m - start.position_m).norm() < 1e-12,
            "{}",
            s.position_m
        );
        assert!(s.velocity_m_s.norm() < 1e-12);
        assert!(s.attitude.angle_to(&start.attitude) < 1e-12);
        assert!(s.body_rates_rad_s.norm() == 0.0);
        let f = b.specific_force_body_m_s2(&s, &hover);
        assert!((f - Vector3::new(0.0, 0.0, -G)).norm() < 1e-12, "{f}");
    }

    /// Constant torque τ about X from rest: p = (τ/Iₓ) t, roll = ½ (τ/Iₓ) t².
    #[test]
    fn constant_roll_torque_gives_linear_rate_and_quadratic_angle() {
        let b = body([0.0; 3]);
        let torque = BodyWrench {
            force_n: Vector3::new(0.0, 0.0, -b.weight_n()),
            torque_nm: Vector3::new(0.006, 0.0, 0.0),
        };
        let alpha = 0.006 / 0.012;
        let t = 2.0;
        let s = run(
            &b,
            RigidBodyState::at_rest(Vector3::zeros(), 0.0),
            torque,
            0.001,
            2000,
        );
        let e = s.euler_angles();
        assert!(
            (s.body_rates_rad_s.x - alpha * t).abs() < 1e-12,
            "{}",
            s.body_rates_rad_s
        );
        assert!((e.roll_rad - 0.5 * alpha * t * t).abs() < 1e-9, "{e:?}");
        assert!(
            e.pitch_rad.abs() < 1e-12 && e.yaw_rad.abs() < 1e-12,
            "{e:?}"
        );
    }

    /// A body spinning about a principal axis keeps spinning: rates unchanged, yaw = r t,
    /// roll and pitch zero, for each of the three axes.
    #[test]
    fn spin_about_a_principal_axis_does_not_drift() {
        let b = RigidBody::new(
            1.0,
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)),
            Vector3::zeros(),
        )
        .unwrap();
        let rate_rad_s = 5.0;
        let t = 10.0;
        for axis in 0..3 {
            let mut start = RigidBodyState::at_rest(Vector3::zeros(), 0.0);
            start.body_rates_rad_s[axis] = rate_rad_s;
            let s = run(&b, start, BodyWrench::zero(), 0.001, 10_000);
            assert_eq!(s.body_rates_rad_s, start.body_rates_rad_s, "axis {axis}");
            let expected = UnitQuaternion::from_scaled_axis(start.body_rates_rad_s * t);
            assert!(
                s.attitude.angle_to(&expected) < 1e-9,
                "axis {axis}: {:?}",
                s.euler_angles()
            );
        }
        let mut start = RigidBodyState::at_rest(Vector3::zeros(), 0.0);
        start.body_rates_rad_s.z = rate_rad_s;
        let e = run(&b, start, BodyWrench::zero(), 0.001, 10_000).euler_angles();
        assert!((e.yaw_rad - wrap(rate_rad_s * t)).abs() < 1e-9, "{e:?}");
        assert!(e.roll_rad.abs() < 1e-12 && e.pitch_rad.abs() < 1e-12);
    }

    /// Level fall against drag along Z: v = v∞ (1 − e^(−t/τ)) with τ = m/D_z and v∞ = g τ.
    /// The error at t = 2 s drops by ≈ 2⁴ each time dt halves: RK4 is fourth order.
    #[test]
    fn rk4_error_drops_16_fold_per_halving_on_drag_limited_fall() {
        let b = body([0.0, 0.0, 0.6]);
        let tau_s = 1.2 / 0.6;
        let t = 2.0;
        let exact = G * tau_s * (1.0 - (-t / tau_s).exp());
        let errors: Vec<f64> = [0.2, 0.1, 0.05]
            .iter()
            .map(|&dt| {
                let steps = (t / dt).round() as usize;
                let s = run(
                    &b,
                    RigidBodyState::at_rest(Vector3::zeros(), 0.0),
                    BodyWrench::zero(),
                    dt,
                    steps,
                );
                (s.velocity_m_s.z - exact).abs()
            })
            .collect();
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!((14.0..18.0).contains(&ratio), "{errors:?}");
        }
    }

    /// Torque-free axisymmetric body (Iₓ = I_y = I₁, I_z = I₃) with rates (w₀, 0, r): r stays,
    /// and (p, q) turn at Ω = (I₃ − I₁)/I₁ · r: p = w₀ cos Ωt, q = w₀ sin Ωt. Checks the sign
    /// of the gyroscopic term and, again, the fourth order.
    #[test]
    fn torque_free_axisymmetric_body_precesses_at_the_closed_form_rate() {
        let b = body([0.0; 3]);
        let (w0, r) = (1.0, 20.0);
        let omega = (0.022 - 0.012) / 0.012 * r;
        let t = 1.0;
        let mut start = RigidBodyState::at_rest(Vector3::zeros(), 0.0);
        start.body_rates_rad_s = Vector3::new(w0, 0.0, r);
        let exact = Vector3::new(w0 * (omega * t).cos(), w0 * (omega * t).sin(), r);
        let errors: Vec<f64> = [0.01, 0.005, 0.0025]
            .iter()
            .map(|&dt| {
                let steps = (t / dt).round() as usize;
                let s = run(&b, start, BodyWrench::zero(), dt, steps);
                (s.body_rates_rad_s - exact).norm()
            })
            .collect();
        assert!(errors[2] < 1e-5, "{errors:?}");
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!((14.0..18.0).contains(&ratio), "{errors:?}");
        }
    }

    #[test]
    fn rejects_unphysical_bodies() {
        let i = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.02));
        assert!(matches!(
            RigidBody::new(0.0, i, Vector3::zeros()),
            Err(DynamicsError::Parameter {
                name: "mass_kg",
                ..
            })
        ));
        assert!(matches!(
            RigidBody::new(1.0, i, Vector3::new(0.0, -1.0, 0.0)),
            Err(DynamicsError::Parameter {
                name: "linear_drag_n_s_m",
                ..
            })
        ));
        let mut skew = i;
        skew[(0, 1)] = 0.001;
        assert_eq!(
            RigidBody::new(1.0, skew, Vector3::zeros()),
            Err(DynamicsError::Inertia)
        );
        let indefinite = Matrix3::from_diagonal(&Vector3::new(0.01, -0.01, 0.02));
        assert_eq!(
            RigidBody::new(1.0, indefinite, Vector3::zeros()),
            Err(DynamicsError::Inertia)
        );
        let mut full = i;
        full[(0, 1)] = 0.001;
        full[(1, 0)] = 0.001;
        assert!(RigidBody::new(1.0, full, Vector3::zeros()).is_ok());
    }

    #[test]
    fn euler_angles_are_zyx() {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.2)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1);
        let e = EulerAngles::from_attitude(&q);
        assert!(
            (e.roll_rad - 0.1).abs() < 1e-12
                && (e.pitch_rad - 0.2).abs() < 1e-12
                && (e.yaw_rad - 0.3).abs() < 1e-12,
            "{e:?}"
        );
        let mut s = RigidBodyState::at_rest(Vector3::zeros(), 2.0);
        assert!(s.tilt_rad().abs() < 1e-7);
        s.attitude = q;
        assert!((s.tilt_rad() - (0.1f64.cos() * 0.2f64.cos()).acos()).abs() < 1e-12);
    }
}
