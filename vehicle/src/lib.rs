//! The vehicle's flight-control library, after the paper's section IV: attitude and
//! altitude estimation from the IMU and the downward range sensor, the attitude, altitude
//! and optical-flow speed laws, and the mixer. Pure: no I/O, no clock (every step is given
//! its time), no randomness; the node that reads DroneCAN and the link wraps it.
//!
//! Frames: body X forward, Y right, Z down; roll φ positive right side down, pitch θ
//! positive nose up, yaw ψ positive nose right; thrust along body −Z; altitude z positive
//! up. SI units, angles in radians, flows in px/s.

#![warn(missing_docs)]

pub mod altitude_estimator;
pub mod commands;
pub mod config;
pub mod control;
pub mod error;
pub mod estimator;
pub mod failsafe;
pub mod flight;
pub mod guidance;
pub mod modes;
pub mod node;
