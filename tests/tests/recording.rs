//! The run recording (`run.mcap`, bench/src/recorder): what the bench, the vehicle and the
//! ground station did must all be in it, read back with the Rust `mcap` crate and with the
//! reference Python reader (tests/oracle/mcap_check.py, which also validates every message
//! against its channel's schema); and the file must be finished however the run ends:
//! SIGTERM, Ctrl-C, or the vehicle dying under the bench.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use foxglove::Decode;
use foxglove::messages::{FrameTransform, ImageAnnotations, Log, RawImage, SceneUpdate};
use protocol::link::recording::RecordingReader;
use tests::{
    ChildGuard, Signal, binary, free_tcp_endpoint, oracle, package_dir, python, run_bounded,
    test_bus,
};

/// Messages per channel, read with our reader (the `mcap` crate).
fn counts(path: &Path) -> BTreeMap<String, u64> {
    let mut counts = BTreeMap::new();
    for sample in RecordingReader::open(path).unwrap() {
        *counts.entry(sample.unwrap().key).or_default() += 1;
    }
    counts
}

/// The Python reader's view of the file; panics on any schema or message error.
fn python_check(path: &Path) -> serde_json::Value {
    let out = run_bounded(
        Command::new(python())
            .arg(oracle("mcap_check.py"))
            .arg(path)
            .args(["--sample", "300"]),
        Duration::from_secs(300),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["errors"], serde_json::json!([]), "{report}");
    report
}

fn lines(path: &Path) -> u64 {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .count() as u64
}

fn count(counts: &BTreeMap<String, u64>, key: &str) -> u64 {
    counts.get(key).copied().unwrap_or(0)
}

/// `key=value` of the ground station's closing log line.
fn logged(log: &str, key: &str) -> u64 {
    let line = log
        .lines()
        .find(|l| l.contains("ground station stopped"))
        .unwrap_or_else(|| panic!("no closing line in\n{log}"));
    let start = line.find(&format!(" {key}=")).unwrap() + key.len() + 2;
    line[start..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn a_scenario_run_records_everything_that_happened() {
    let dir = tempfile::tempdir().unwrap();
    // Losses on both directions, so that sent and delivered differ.
    let out = run_bounded(
        Command::new(binary("bench"))
            .arg("run")
            .arg(package_dir().join("../scenarios/speed.toml"))
            .args(["--can", &test_bus("recording_scenario")])
            .args(["--zenoh-listen", &free_tcp_endpoint()])
            .args(["--latency-ms", "40", "--loss", "0.1"])
            .arg("--out")
            .arg(dir.path()),
        Duration::from_secs(600),
    );
    let run = dir.path().join("speed/default-seed1");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        run.join("run.mcap").exists(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mcap = run.join("run.mcap");
    let ours = counts(&mcap);
    let theirs = python_check(&mcap);
    // Both readers see the same messages.
    for (key, n) in &ours {
        assert_eq!(theirs["messages"][key], *n, "{key}");
    }
    assert_eq!(theirs["messages"].as_object().unwrap().len(), ours.len());
    // What the bench says it wrote is what the file holds.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    let written: BTreeMap<String, u64> =
        serde_json::from_value(summary["recording"]["messages"].clone()).unwrap();
    assert_eq!(written, ours);

    // Against what each process recorded on its own.
    assert_eq!(
        count(&ours, "bench/truth/state"),
        lines(&run.join("truth.jsonl"))
    );
    assert_eq!(
        count(&ours, "bench/truth/frame"),
        lines(&run.join("frames.jsonl"))
    );
    assert_eq!(
        count(&ours, "gcs/tx/guidance"),
        lines(&run.join("guidance.jsonl"))
    );
    assert_eq!(
        count(&ours, "gcs/rx/telemetry"),
        lines(&run.join("telemetry.jsonl"))
    );
    let gcs_log = std::fs::read_to_string(run.join("groundstation.log")).unwrap();
    let transitions = gcs_log
        .lines()
        .filter(|l| l.contains("navigation: "))
        .count() as u64;
    assert!(transitions >= 2, "{gcs_log}");
    assert_eq!(count(&ours, "gcs/diag/transition"), transitions);
    let frames_used = logged(&gcs_log, "frames") - logged(&gcs_log, "vision_errors");
    let diag = count(&ours, "gcs/diag/frame/front") + count(&ours, "gcs/diag/frame/down");
    assert_eq!(diag, frames_used);
    assert_eq!(
        count(&ours, "camera/front/flow"),
        count(&ours, "gcs/diag/frame/front")
    );

    // The link, both sides, against the emulator's counters.
    let mut fates = 0;
    let mut lost = 0;
    for direction in ["downlink", "uplink"] {
        let (sender, receiver) = if direction == "downlink" {
            ("vehicle", "gcs")
        } else {
            ("gcs", "vehicle")
        };
        for (topic, stats) in summary["link"][direction]["topics"].as_object().unwrap() {
            let sent = stats["sent"].as_u64().unwrap();
            let delivered = stats["delivered"].as_u64().unwrap();
            let dropped: u64 = stats["dropped"]
                .as_object()
                .unwrap()
                .values()
                .map(|v| v.as_u64().unwrap())
                .sum();
            fates += sent;
            lost += dropped;
            if !topic.starts_with("camera/") {
                assert_eq!(
                    count(&ours, &format!("{sender}/tx/{topic}")),
                    sent,
                    "{topic}"
                );
            }
            assert_eq!(
                count(&ours, &format!("{receiver}/rx/{topic}")),
                delivered,
                "{topic}"
            );
        }
    }
    assert!(lost > 0, "a 10 % loss lost nothing");
    assert_eq!(count(&ours, "bench/link/fate"), fates);
    let mut dropped_fates = 0;
    for sample in RecordingReader::open(&mcap).unwrap() {
        let sample = sample.unwrap();
        match sample.key.as_str() {
            "bench/link/fate" => {
                let fate: serde_json::Value = serde_json::from_slice(&sample.data).unwrap();
                dropped_fates += u64::from(!fate["dropped"].is_null());
            }
            "camera/front/image" | "camera/down/image" => {
                let image = RawImage::decode(sample.data.as_slice()).unwrap();
                assert_eq!(image.data.len() as u32, image.width * image.height);
            }
            "camera/front/flow" => {
                ImageAnnotations::decode(sample.data.as_slice()).unwrap();
            }
            "tf" => {
                FrameTransform::decode(sample.data.as_slice()).unwrap();
            }
            "scene" => {
                let scene = SceneUpdate::decode(sample.data.as_slice()).unwrap();
                assert_eq!(scene.entities[0].cubes.len(), 2, "the corridor's two walls");
            }
            "log" => {
                Log::decode(sample.data.as_slice()).unwrap();
            }
            _ => {}
        }
    }
    assert_eq!(dropped_fates, lost);

    // The CAN bus: every IMU sample and every ESC command the bench applied, decoded.
    let imu = summary["imu_samples"].as_u64().unwrap();
    assert_eq!(count(&ours, "can/uavcan.equipment.ahrs.RawIMU"), imu);
    assert_eq!(
        count(&ours, "can/uavcan.equipment.esc.RawCommand"),
        summary["commands"].as_u64().unwrap()
    );
    assert!(
        count(&ours, "can/frames") > 3 * imu,
        "RawIMU alone is several frames"
    );

    // What the run was.
    assert_eq!(theirs["metadata"]["tauflow.run"]["scenario"], "speed");
    assert_eq!(
        theirs["attachments"],
        serde_json::json!(["vehicle.toml", "groundstation.toml", "bench.toml"])
    );
    // And its report, made from the recording.
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("Frontal"), "{report}");
    for plot in [
        "trajectory.svg",
        "flow.svg",
        "eta.svg",
        "states.svg",
        "link.svg",
    ] {
        assert!(report.contains(plot), "{plot} not in the report");
        assert!(run.join(plot).exists(), "{plot}");
    }
}

/// A bench recording on its own (no vehicle: real time with the motors off).
fn bench_alone(dir: &Path, mode: &str, bus: &str) -> Command {
    let mut command = Command::new(binary("bench"));
    command
        .args([
            "run",
            "--link",
            "off",
            "--can",
            bus,
            "--mode",
            mode,
            "--duration",
            "300",
        ])
        .arg("--record")
        .arg(dir.join("run.mcap"))
        .arg("--truth")
        .arg(dir.join("truth.jsonl"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    command
}

/// The recording at `dir` is finished: both readers read it, and it holds every truth sample
/// the bench wrote to its JSON file.
fn check_finished(dir: &Path) {
    let mcap = dir.join("run.mcap");
    let ours = counts(&mcap);
    python_check(&mcap);
    let truth = lines(&dir.join("truth.jsonl"));
    assert!(truth > 100, "{truth} samples");
    assert_eq!(count(&ours, "bench/truth/state"), truth);
    assert!(count(&ours, "can/uavcan.equipment.ahrs.RawIMU") >= truth);
}

#[test]
fn a_recording_is_finished_on_sigterm_and_ctrl_c() {
    for signal in [Signal::SIGTERM, Signal::SIGINT] {
        let dir = tempfile::tempdir().unwrap();
        let mut bench = ChildGuard::spawn(&mut bench_alone(
            dir.path(),
            "real-time",
            &test_bus(&format!("recording_{signal}")),
        ));
        std::thread::sleep(Duration::from_millis(1500));
        bench.signal(signal);
        let status = bench.wait_bounded(Duration::from_secs(30));
        assert!(status.success(), "{signal}: {status}");
        check_finished(dir.path());
        assert!(dir.path().join("report.md").exists(), "{signal}: no report");
    }
}

#[test]
fn a_recording_is_finished_when_the_vehicle_dies() {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus("recording_vehicle_dies");
    let mut vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--link", "off", "--autostart"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let bench = bench_alone(dir.path(), "lockstep", &bus).spawn().unwrap();
    let mut bench = ChildGuard(bench);
    std::thread::sleep(Duration::from_secs(3));
    vehicle.0.kill().unwrap();
    let status = bench.wait_bounded(Duration::from_secs(60));
    assert!(!status.success(), "the bench went on without its vehicle");
    let mut stderr = String::new();
    std::io::Read::read_to_string(bench.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(stderr.contains("no ESC command"), "{stderr}");
    check_finished(dir.path());
}
