//! `bench`: the test bench of tauflow, as a library the `bench` binary wraps.
//!
//! - [`dynamics`]: the quadrotor's rotors, rigid body and floor contact; pure, stepped by the
//!   caller with the time step passed in.
//! - [`sensors`]: the simulated IMU and downward range sensor, truth → DroneCAN messages with
//!   seeded noise; pure, sampled by the caller with the time passed in.
//! - [`camera`]: the renderer of `cam_f` and `cam_d`: a world of floor, ceiling and boxes,
//!   procedural textures, the pinhole mounts of Fig. 1, ray casting; pure, posed by the
//!   caller, seeded.
//! - [`simulation`]: the dynamics and the sensors on one schedule of simulation time.
//! - [`link`]: the radio-link emulator (latency, jitter, loss, bursts, bandwidth, ordering)
//!   per direction, seeded; pure, driven by the caller with the time passed in.
//! - [`sequence`]: rendered sequences with known motion (no vehicle), recorded as MCAP for
//!   offline tests of the vision; pure but for the recording's writer.
//! - [`config`]: the bench's TOML and the airframe from the vehicle's TOML.
//! - [`node`]: the simulation on a CAN bus, paced in real time or lockstep (I/O).
//! - [`link_io`]: the link emulator on zenoh (I/O).
//! - [`worlds`]: seeded worlds drawn from a family, written as scenario files with the
//!   expectations their geometry gives.
//! - [`scenario`]: scenario files, their runs with the vehicle and the ground station, and
//!   their scores.
//! - [`recorder`]: the run's MCAP recording: every message on both sides of the link, the
//!   CAN traffic raw and decoded, the truth, and Foxglove's views of them.
//! - [`report`]: a run's report from its recording: Markdown, SVG plots and JSON.
//! - [`wall_timer`]: the real-time pacing's deadline timer (µs, not tokio's 1 ms wheel).
//! - [`wall_profile`]: where a run's wall time goes, for its summary.
//! - [`sweep`]: `bench sweep`, scenarios over a grid of link settings and seeds, run in
//!   parallel, summed up in a CSV, a table, plots and the safe envelope.

#![warn(missing_docs)]

pub mod camera;
pub mod can_bus;
pub mod config;
pub mod dynamics;
pub mod link;
pub mod link_io;
pub mod node;
pub mod recorder;
pub mod report;
pub mod scenario;
pub mod sensors;
pub mod sequence;
pub mod simulation;
pub mod sweep;
pub mod wall_profile;
pub mod wall_timer;
pub mod worlds;
