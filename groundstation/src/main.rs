//! `groundstation`: the base station: operator commands and the offboard optical-flow pipeline (Lucas-Kanade, Kalman fusion, time-to-contact, alarms, navigation).
//!
//! Not built yet: issue #4 builds it on the `protocol` crate.

use clap::Parser;

/// tauflow groundstation: the base station: operator commands and the offboard optical-flow pipeline (Lucas-Kanade, Kalman fusion, time-to-contact, alarms, navigation).
#[derive(Parser, Debug)]
#[command(name = "groundstation", version)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    Cli::parse();
    anyhow::bail!(
        "groundstation is not built yet (issue #4); `make demo` runs what works today: DroneCAN nodes on mcast:0"
    )
}
