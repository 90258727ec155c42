//! tauflow's benchmarks (`make bench`): the criterion benchmarks in `benches/` and the
//! end-to-end measurements of the `benchmarks` binary, each beside its baseline, summed up
//! in one table.
//!
//! - [`flight`]: a rendered flight both cameras see, replayed for as many frame pairs as a
//!   benchmark asks.
//! - [`plain_lk`]: the baseline of the vision: one plain OpenCV `calcOpticalFlowPyrLK` call.
//! - [`quantiles`]: count, median, p99 and largest, as every figure is reported.
//! - [`iterations`]: every iteration's time of a criterion benchmark, for its p99.
//! - [`measure`]: the end-to-end measurements of the real binaries.
//! - [`table`]: the one table, from criterion's estimates and the measurements.

#![warn(missing_docs)]

pub mod flight;
pub mod iterations;
pub mod measure;
pub mod plain_lk;
pub mod quantiles;
pub mod table;

use std::path::PathBuf;

/// The cargo target directory: `CARGO_TARGET_DIR`, else the workspace's `target/`.
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_dir().join("target"))
}

/// The workspace's root directory.
pub fn workspace_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the benchmarks crate is inside the workspace")
        .to_path_buf()
}

/// Where the benchmarks write what criterion does not: per-iteration times, the
/// measurements, the table.
pub fn output_dir() -> PathBuf {
    target_dir().join("tauflow-bench")
}
