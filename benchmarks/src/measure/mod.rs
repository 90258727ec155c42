//! The end-to-end measurements: the release binaries run as a user runs them, measured from
//! outside (their summaries, the bus, the link's keys, `/proc`).
//!
//! - [`lockstep`]: the `course` scenario in lockstep: real-time factor, and against the
//!   camera rate; the peak memory and CPU time of each binary on the way ([`usage`]).
//! - [`imu_jitter`]: a real-time bench's IMU at 1 kHz on the mcast bus: period jitter and
//!   lost samples.
//! - [`link_path`]: the link path's own latency (a camera frame delivered to the ground
//!   station → the guidance made from it delivered to the vehicle), and how closely the
//!   emulator applies a configured delay.
//! - [`machine`]: what the machine gives with none of our code: a bare thread's wake-ups at
//!   1 kHz and a datagram's round trip between two threads, the floors under the IMU
//!   jitter and the lockstep factor.

pub mod imu_jitter;
pub mod link_path;
pub mod lockstep;
pub mod machine;
pub mod usage;

use std::path::PathBuf;
use std::process::Command;

use anyhow::Context;

/// A binary of the workspace's release build.
pub fn binary(name: &str) -> anyhow::Result<PathBuf> {
    let path = crate::target_dir().join("release").join(name);
    anyhow::ensure!(
        path.exists(),
        "{} is missing: build it first (cargo build --release --bins, as make bench does)",
        path.display()
    );
    Ok(path)
}

/// A command of binary `name`, its output to `log` in `dir`.
pub fn command(name: &str, dir: &std::path::Path, log: &str) -> anyhow::Result<Command> {
    let mut command = Command::new(binary(name)?);
    let file = std::fs::File::create(dir.join(log))
        .with_context(|| format!("creating {}", dir.join(log).display()))?;
    command
        .stdin(std::process::Stdio::null())
        .stdout(file.try_clone()?)
        .stderr(file)
        .current_dir(crate::workspace_dir());
    Ok(command)
}

/// A free TCP endpoint on loopback.
pub fn free_endpoint() -> anyhow::Result<String> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", listener.local_addr()?.port()))
}

/// An mcast bus number no other run of the benchmarks uses at the same time.
pub fn bus_number(offset: u8) -> u8 {
    200 + (std::process::id() as u8 % 40) + offset
}
