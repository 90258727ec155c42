//! `bench`: the test bench of tauflow, as a library the `bench` binary wraps.
//!
//! - [`dynamics`]: the quadrotor's rotors, rigid body and floor contact; pure, stepped by the
//!   caller with the time step passed in.

#![warn(missing_docs)]

pub mod dynamics;
