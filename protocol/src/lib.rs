//! The wire formats of tauflow, specified once for every process:
//!
//! - [`dronecan`]: DroneCAN v0 framing and the DSDL types the bench and the vehicle exchange.
//! - [`can`]: the CAN bus, over UDP multicast or SocketCAN.
//! - [`link`]: the zenoh key layout and the messages that cross the radio link.
//! - [`time`]: simulation time, the only clock logic reads.
//! - [`airframe`]: the airframe description the bench simulates and the vehicle mixes for.
//! - [`process`]: logging and clean stops, the same in every binary.
//! - [`config_file`]: reading a TOML configuration with errors that name the file and the field.
//!
//! `protocol/README.md` documents every encoding for clients in other languages.

#![warn(missing_docs)]

pub mod airframe;
pub mod can;
pub mod config_file;
pub mod dronecan;
pub mod foxglove;
pub mod json_float;
pub mod link;
pub mod process;
pub mod time;

pub use time::SimTime;
