//! Helpers shared by the integration tests of `protocol`.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;

/// The `protocol` package's directory: cargo's `CARGO_MANIFEST_DIR` at run time (a cached
/// build may come from a checkout elsewhere), else the one it was built in.
fn package_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The Python interpreter with the test oracles (pydronecan, eclipse-zenoh): `$TAUFLOW_PYTHON`,
/// else the workspace's `.venv`. Panics with what to do when there is none.
#[allow(dead_code)]
pub fn python() -> PathBuf {
    let path = std::env::var_os("TAUFLOW_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            package_dir()
                .parent()
                .expect("workspace root")
                .join(".venv/bin/python")
        });
    assert!(
        path.exists(),
        "no Python test oracle at {}: run `make test` (it creates the virtualenv) or set TAUFLOW_PYTHON to a python with `dronecan` and `eclipse-zenoh` installed",
        path.display()
    );
    path
}

/// A script under `protocol/tests/oracle/`.
#[allow(dead_code)]
pub fn oracle(script: &str) -> PathBuf {
    package_dir().join("tests/oracle").join(script)
}

/// Starts an oracle script with `args` and collects the JSON lines it prints until it exits.
#[allow(dead_code)]
pub fn spawn_oracle(script: &str, args: &[&str]) -> (Child, JoinHandle<Vec<serde_json::Value>>) {
    let mut child = Command::new(python())
        .arg(oracle(script))
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the Python oracle");
    let stdout = child.stdout.take().expect("piped stdout");
    let lines = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .map(|l| {
                serde_json::from_str(&l).unwrap_or_else(|e| panic!("oracle printed {l:?}: {e}"))
            })
            .collect()
    });
    (child, lines)
}
