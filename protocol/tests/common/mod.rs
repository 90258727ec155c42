//! Helpers shared by the integration tests of `protocol`.

use std::path::PathBuf;

/// The Python interpreter with the test oracles (pydronecan, eclipse-zenoh): `$TAUFLOW_PYTHON`,
/// else the workspace's `.venv`. Panics with what to do when there is none.
#[allow(dead_code)]
pub fn python() -> PathBuf {
    let path = std::env::var_os("TAUFLOW_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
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
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/oracle")
        .join(script)
}
