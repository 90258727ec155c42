//! `bench`: the test bench: rigid-body dynamics, simulated IMU, range sensor and cameras, and the emulated radio link; the master of simulation time.
//!
//! Not built yet: issue #3 builds it on the `protocol` crate.

use clap::Parser;

/// tauflow bench: the test bench: rigid-body dynamics, simulated IMU, range sensor and cameras, and the emulated radio link; the master of simulation time.
#[derive(Parser, Debug)]
#[command(name = "bench", version)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    Cli::parse();
    anyhow::bail!(
        "bench is not built yet (issue #3); `make demo` runs what works today: DroneCAN nodes on mcast:0"
    )
}
