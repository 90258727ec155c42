//! The link's impairments change during a run: a LinkConfig put on `bench/link/config` (here
//! by a Python eclipse-zenoh client) takes effect for the samples sent after it.

use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{ChildGuard, binary, free_tcp_endpoint, python, run_bounded, test_bus};

#[test]
fn a_new_link_configuration_applies_during_the_run() {
    let endpoint = free_tcp_endpoint();
    let bus = test_bus("link_reconfig");
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args([
                "run",
                "--can",
                &bus,
                "--mode",
                "real-time",
                "--duration",
                "6",
            ])
            .args(["--zenoh-listen", &endpoint, "--latency-ms", "20"])
            .arg("--summary")
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let _vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--zenoh-connect", &endpoint, "--autostart"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    std::thread::sleep(Duration::from_secs(2));
    let put = format!(
        r#"
import json, zenoh
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps(["{endpoint}"]))
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as s:
    import time; time.sleep(0.5)
    s.put("tauflow/uav1/bench/link/config", json.dumps({{"downlink": {{"latency_ms": 300}}, "uplink": {{"latency_ms": 300}}}}))
    time.sleep(0.5)
"#
    );
    let out = run_bounded(
        Command::new(python()).args(["-c", &put]),
        Duration::from_secs(30),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    bench.wait_bounded(Duration::from_secs(30));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    let latency = &s["link"]["downlink"]["topics"]["telemetry"]["latency"];
    let min = latency["min_ms"].as_f64().unwrap();
    let max = latency["max_ms"].as_f64().unwrap();
    assert!((19.0..21.0).contains(&min), "before the change: {latency}");
    assert!((299.0..301.0).contains(&max), "after the change: {latency}");
}
