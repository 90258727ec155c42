//! A Python eclipse-zenoh client, written from the documented schema alone, is the ground
//! station: it reads telemetry through the emulated link and sends a start and a stop that
//! the real vehicle obeys (bench in real time).
//!
//! No ground station sends flow here, so nothing holds the vehicle's position: the drawn
//! IMU's bias and misalignment tilt it into a drift of metres over the test's seven seconds
//! of flight, and once in five runs it touched down faster than the crash limit. The test is
//! of the protocol, so the bench flies the ideal IMU and the vehicle's own airframe.

use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{ChildGuard, binary, free_tcp_endpoint, oracle, python, run_bounded, test_bus};

/// The bench's IMU without its per-seed errors (white noise kept), and the plant unchanged.
const IDEAL_IMU_AND_PLANT: &str = "\
[imu]
gyro_bias_sigma_rad_s = 0.0
gyro_bias_random_walk_rad_s2_sqrt_hz = 0.0
accel_bias_sigma_m_s2 = 0.0
accel_bias_random_walk_m_s3_sqrt_hz = 0.0
gyro_scale_sigma = 0.0
accel_scale_sigma = 0.0
misalignment_sigma_rad = 0.0
[plant]
randomize = false
";

#[test]
fn a_python_client_reads_telemetry_and_sends_start_and_stop() {
    let endpoint = free_tcp_endpoint();
    let bus = test_bus("python_client");
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let bench_config = dir.path().join("bench.toml");
    std::fs::write(&bench_config, IDEAL_IMU_AND_PLANT).unwrap();
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args([
                "run",
                "--can",
                &bus,
                "--mode",
                "real-time",
                "--duration",
                "15",
            ])
            .args(["--zenoh-listen", &endpoint, "--latency-ms", "50"])
            .arg("--config")
            .arg(&bench_config)
            .arg("--summary")
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let vehicle_log = dir.path().join("vehicle.log");
    let _vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--zenoh-connect", &endpoint])
            .args(["--autostart", "--autostart-at", "0.5"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&vehicle_log).unwrap()),
    );
    let out = run_bounded(
        Command::new(python())
            .arg(oracle("python_gcs.py"))
            .args([endpoint.as_str(), "uav1", "13"]),
        Duration::from_secs(60),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let result: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr)));
    assert!(
        out.status.success(),
        "{result}\nvehicle:\n{}",
        std::fs::read_to_string(&vehicle_log).unwrap_or_default()
    );
    let modes: Vec<&str> = result["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    // Hovering, then displacing, landing and disarmed, in this order.
    let mut rest = modes.as_slice();
    for mode in ["hovering", "displacement", "landing", "disarmed"] {
        let at = rest
            .iter()
            .position(|m| *m == mode)
            .unwrap_or_else(|| panic!("no {mode} after the earlier modes: {modes:?}"));
        rest = &rest[at + 1..];
    }
    let acks = result["acks"].as_array().unwrap();
    for seq in [1, 2] {
        let ack = acks.iter().find(|a| a["seq"] == seq).expect("no ack");
        assert_eq!(ack["accepted"], true, "{ack}");
    }
    // The bench ends by itself; the vehicle never crashed.
    bench.wait_bounded(Duration::from_secs(30));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(
        s["crashed"],
        false,
        "{s}\nvehicle:\n{}",
        std::fs::read_to_string(&vehicle_log).unwrap_or_default()
    );
}
