//! The bench's two pacing modes with the real binaries: real time follows the wall clock,
//! and lockstep turns a vehicle that stops answering into an error, not a hang.

use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{ChildGuard, binary, run_bounded, test_bus};

fn vehicle(bus: &str) -> ChildGuard {
    ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args([
                "--can",
                bus,
                "--link",
                "off",
                "--autostart",
                "--autostart-at",
                "0.5",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
}

#[test]
fn real_time_mode_follows_the_wall_clock_and_flies() {
    let bus = test_bus("real_time_mode");
    let _vehicle = vehicle(&bus);
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    std::thread::sleep(Duration::from_millis(300));
    let out = run_bounded(
        Command::new(binary("bench")).args([
            "run",
            "--link",
            "off",
            "--can",
            &bus,
            "--mode",
            "real-time",
            "--duration",
            "3",
            "--summary",
            summary.to_str().unwrap(),
        ]),
        Duration::from_secs(60),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    // Paced: three simulated seconds took at least three wall seconds.
    assert!(s["wall_time_s"].as_f64().unwrap() >= 2.95, "{s}");
    let samples = s["imu_samples"].as_u64().unwrap();
    assert_eq!(samples, 1500);
    // The vehicle answered most samples within their 2 ms (how many depends on the load of
    // the machine: not a timing assertion), and took off.
    assert!(s["commands"].as_u64().unwrap() >= samples / 2, "{s}");
    let altitude_m = -s["final_truth"]["position_m"][2].as_f64().unwrap();
    assert!(altitude_m > 0.5, "altitude {altitude_m} m after 3 s: {s}");
    assert_eq!(s["crashed"], false);
}

#[test]
fn lockstep_stops_with_an_error_when_the_vehicle_stops_answering() {
    let bus = test_bus("lockstep_no_reply");
    let mut vehicle = vehicle(&bus);
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args(["run", "--link", "off", "--can", &bus])
            .args(["--mode", "lockstep", "--duration", "100000"])
            .args(["--reply-timeout", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        bench.0.try_wait().unwrap().is_none(),
        "the bench stopped early"
    );
    vehicle.0.kill().unwrap();
    bench.wait_bounded(Duration::from_secs(30));
    let mut stderr = String::new();
    std::io::Read::read_to_string(bench.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!bench.0.wait().unwrap().success());
    assert!(stderr.contains("no ESC command from node 10"), "{stderr}");
}
