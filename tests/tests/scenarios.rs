//! The scenarios of `scenarios/` (`hover`, `speed`, `frontal-stop`, `lateral`), each run by `bench run
//! SCENARIO` (which starts the vehicle and the ground station itself, in lockstep) and
//! checked against its own expectations;
//! `hover` again through a link with 100 ms latency and 5 % loss both ways. (`speed` through
//! that link settles in about 7 s, not 5: issue 6 is open on it.)

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use tests::{binary, free_tcp_endpoint, package_dir, run_bounded, test_bus};

fn scenario(name: &str) -> PathBuf {
    package_dir()
        .join("../scenarios")
        .join(format!("{name}.toml"))
}

/// Runs `name` with `extra` flags; its summary.
fn run(name: &str, extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus(&format!("scenario_{name}_{}", extra.len()));
    let out = run_bounded(
        Command::new(binary("bench"))
            .arg("run")
            .arg(scenario(name))
            .args(["--can", &bus, "--zenoh-listen", &free_tcp_endpoint()])
            .arg("--out")
            .arg(dir.path())
            .args(extra),
        Duration::from_secs(600),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary_path = dir.path().join(name).join("summary.json");
    let summary: serde_json::Value = std::fs::read(&summary_path)
        .map(|b| serde_json::from_slice(&b).unwrap())
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e}\n{stdout}\n{}",
                summary_path.display(),
                String::from_utf8_lossy(&out.stderr)
            )
        });
    assert!(
        out.status.success() && summary["passed"] == true,
        "{name} {extra:?}:\n{stdout}\n{}",
        serde_json::to_string_pretty(&summary).unwrap()
    );
    eprintln!("{name} {extra:?}: {stdout}");
    summary
}

const DEGRADED: [&str; 4] = ["--latency-ms", "100", "--loss", "0.05"];

#[test]
fn hover() {
    let summary = run("hover", &[]);
    assert_eq!(summary["runs"][0]["collisions"], 0);
    run("hover", &DEGRADED);
}

#[test]
fn speed_reaches_its_set_point_in_under_5_s_and_holds_it() {
    let summary = run("speed", &[]);
    let speed = &summary["runs"][0]["speed"];
    assert!(speed["settle_time_s"].as_f64().unwrap() <= 5.0, "{speed}");
    assert!(speed["duration_s"].as_f64().unwrap() >= 10.0, "{speed}");
}

#[test]
fn frontal_stop_stops_before_the_wall_farther_with_a_larger_k_prev() {
    let summary = run("frontal-stop", &[]);
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    let stops: Vec<f64> = runs
        .iter()
        .map(|r| r["stop_distance_m"].as_f64().unwrap())
        .collect();
    assert!(stops[0] >= 0.3, "{stops:?}");
    assert!(stops.windows(2).all(|w| w[1] > w[0]), "{stops:?}");
    assert!(runs.iter().all(|r| r["collisions"] == 0), "{runs:?}");
}

#[test]
fn lateral_avoids_a_box_narrower_than_the_way() {
    let summary = run("lateral", &[]);
    let run = &summary["runs"][0];
    assert_eq!(
        run["modes"],
        serde_json::json!(["hover", "frontal", "lateral", "frontal", "hover"])
    );
    assert_eq!(run["collisions"], 0);
}
