//! The simulated quadrotor: pure logic, stepped by the caller with the time step passed in.
//!
//! - [`rotor`]: ESC command → rotor speed (first-order lag) → body force and torque.
//! - [`rigid_body`]: the 6-DoF rigid body (a generalisation of the paper's eq. 27–32), RK4.
//! - [`ground`]: the floor at z = 0: resting, lift-off, touchdown and crash.
//! - [`quadrotor`]: the three joined, with the truth a test bench publishes.
//! - [`plant`]: the airframe flown, drawn per run around the vehicle's own.
//! - [`actuation`]: the ESC chain's delay, from the vehicle's command to the rotors.
//!
//! Frames as in [`protocol::airframe`]: world x forward, y right, z down (altitude = −z);
//! body X forward, Y right, Z down. SI units, f64 throughout.

pub mod actuation;
pub mod ground;
pub mod plant;
pub mod quadrotor;
pub mod rigid_body;
pub mod rotor;

pub use actuation::{ActuationDelay, EscConfig};
pub use ground::{Contact, Crash, CrashCause, CrashLimits, Ground, GroundEvent};
pub use plant::{Plant, PlantConfig};
pub use quadrotor::Quadrotor;
pub use rigid_body::{BodyWrench, EulerAngles, RigidBody, RigidBodyState};
pub use rotor::Rotors;

use thiserror::Error;

/// What can go wrong building or stepping the dynamics.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynamicsError {
    /// The airframe failed [`protocol::airframe::Airframe::validate`].
    #[error("invalid airframe: {0}")]
    Airframe(String),
    /// A scalar parameter is out of its range.
    #[error("{name} must be {requirement}, not {value}")]
    Parameter {
        /// The parameter's name, with its unit.
        name: &'static str,
        /// What it must be.
        requirement: &'static str,
        /// What it was.
        value: f64,
    },
    /// The inertia matrix is not symmetric positive definite.
    #[error("the inertia matrix must be symmetric positive definite")]
    Inertia,
    /// The time step is not a positive finite number.
    #[error("the time step must be positive and finite, not {dt_s} s")]
    TimeStep {
        /// The rejected step, s.
        dt_s: f64,
    },
    /// A start position that is not finite or not above the floor.
    #[error("the start position must be finite and above the floor (z < 0), not {position_m:?} m")]
    StartPosition {
        /// The rejected position, world frame, m.
        position_m: [f64; 3],
    },
    /// The integration produced a non-finite state (a far too large time step); the state
    /// before the step is kept.
    #[error("the state diverged over a step of {dt_s} s")]
    Diverged {
        /// The step that diverged, s.
        dt_s: f64,
    },
}

/// Checks that a parameter is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, DynamicsError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(DynamicsError::Parameter {
            name,
            requirement: "positive and finite",
            value,
        })
    }
}

/// Checks that a parameter is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, DynamicsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(DynamicsError::Parameter {
            name,
            requirement: "zero or more and finite",
            value,
        })
    }
}
