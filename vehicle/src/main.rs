//! `vehicle`: the vehicle's flight controller: attitude estimation, attitude, altitude and optical-flow speed loops, mixer and failsafes, on DroneCAN.
//!
//! Not built yet: issue #3 builds it on the `protocol` crate.

use clap::Parser;

/// tauflow vehicle: the vehicle's flight controller: attitude estimation, attitude, altitude and optical-flow speed loops, mixer and failsafes, on DroneCAN.
#[derive(Parser, Debug)]
#[command(name = "vehicle", version)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    Cli::parse();
    anyhow::bail!(
        "vehicle is not built yet (issue #3); `make demo` runs what works today: DroneCAN nodes on mcast:0"
    )
}
