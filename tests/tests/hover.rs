//! The closed hover loop over DroneCAN: the real `bench` and `vehicle` binaries on an mcast
//! bus, in lockstep. The vehicle arms and takes off to 1.0 m by itself (`--autostart`); the
//! bench's ground truth must show it hovering within ±8 cm of 1.0 m and ±2° of level for 10 s
//! of simulation time, and a second run with the same seed must give the same trajectory.
//! With no flow to hold on (no link, no cameras), the bench flies the vehicle's own airframe
//! (`[plant] randomize = false`): a drawn plant drifts off and tilts with its drift, which
//! the scenarios' flights on the flow measure instead.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use protocol::link::bench::VehicleTruth;
use tests::{ChildGuard, binary, run_bounded, test_bus};

const SEED: &str = "42";
const DURATION_S: f64 = 20.0;

/// One lockstep run; returns the truth file's bytes and the bench's summary.
fn fly(bus: &str, dir: &Path, tag: &str) -> (Vec<u8>, serde_json::Value) {
    let truth = dir.join(format!("truth-{tag}.jsonl"));
    let summary = dir.join(format!("summary-{tag}.json"));
    let config = dir.join(format!("bench-{tag}.toml"));
    std::fs::write(&config, "[plant]\nrandomize = false\n").unwrap();
    let _vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args([
                "--can",
                bus,
                "--link",
                "off",
                "--autostart",
                "--takeoff-altitude",
                "1.0",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let out = run_bounded(
        Command::new(binary("bench")).args([
            "run",
            "--link",
            "off",
            "--can",
            bus,
            "--mode",
            "lockstep",
            "--seed",
            SEED,
            "--duration",
            &DURATION_S.to_string(),
            "--truth",
            truth.to_str().unwrap(),
            "--summary",
            summary.to_str().unwrap(),
            "--config",
            config.to_str().unwrap(),
        ]),
        Duration::from_secs(300),
    );
    assert!(
        out.status.success(),
        "bench failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    (std::fs::read(&truth).unwrap(), summary)
}

#[test]
fn the_vehicle_takes_off_and_hovers_in_lockstep_and_the_run_repeats_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus("hover");
    let (first, summary) = fly(&bus, dir.path(), "a");

    assert_eq!(summary["crashed"], false, "{summary}");
    assert_eq!(summary["interrupted"], false);
    assert!((summary["sim_time_s"].as_f64().unwrap() - DURATION_S).abs() < 1e-6);
    // One ESC command applied per IMU sample: lockstep.
    assert_eq!(summary["commands"], summary["imu_samples"], "{summary}");

    let truth: Vec<VehicleTruth> = std::str::from_utf8(&first)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(truth.len(), (DURATION_S * 500.0) as usize);
    let hover: Vec<&VehicleTruth> = truth
        .iter()
        .filter(|s| (8.0..18.0).contains(&s.t_us.as_secs_f64()))
        .collect();
    assert_eq!(hover.len(), 5000);
    let (mut worst_alt, mut worst_tilt) = (0f64, 0f64);
    for s in &hover {
        let altitude_m = -s.position_m[2];
        worst_alt = worst_alt.max((altitude_m - 1.0).abs());
        worst_tilt = worst_tilt.max(s.attitude_rad[0].abs().max(s.attitude_rad[1].abs()));
    }
    // Within 8 cm: the sonar's cone reads the height, not height / cos tilt, and the
    // altitude trim takes its first seconds of hover to settle.
    assert!(worst_alt <= 0.08, "altitude off by up to {worst_alt:.3} m");
    assert!(
        worst_tilt <= 2f64.to_radians(),
        "tilt up to {:.2}°",
        worst_tilt.to_degrees()
    );

    let (second, _) = fly(&bus, dir.path(), "b");
    assert!(
        first == second,
        "a second run with the same seed gave another trajectory"
    );
}
