//! `bench`: the test bench of tauflow, as a library the `bench` binary wraps.
//!
//! - [`dynamics`]: the quadrotor's rotors, rigid body and floor contact; pure, stepped by the
//!   caller with the time step passed in.
//! - [`sensors`]: the simulated IMU and downward range sensor, truth → DroneCAN messages with
//!   seeded noise; pure, sampled by the caller with the time passed in.

#![warn(missing_docs)]

pub mod dynamics;
pub mod sensors;
