//! The offline harness end to end: `bench render` a shipped scene with known motion,
//! `groundstation replay` the recording, and check its error figures; and the recording
//! opens with the Python MCAP reader, as protocol/README.md (section 8) says.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{binary, package_dir, python, run_bounded};

fn scene(name: &str) -> PathBuf {
    package_dir().join("../scenes").join(name)
}

/// Runs `command`, panicking with its output if it fails.
fn run(command: &mut Command, limit: Duration) -> String {
    let out = run_bounded(command, limit);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{command:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn render(scene_name: &str, out: &Path) {
    run(
        Command::new(binary("bench"))
            .arg("render")
            .arg(scene(scene_name))
            .arg("--out")
            .arg(out),
        Duration::from_secs(120),
    );
}

/// `groundstation replay RECORDING ARGS --json`: the figures, after printing the table.
fn replay(recording: &Path, args: &[&str], json: &Path) -> serde_json::Value {
    let table = run(
        Command::new(binary("groundstation"))
            .arg("replay")
            .arg(recording)
            .args(args)
            .arg("--json")
            .arg(json),
        Duration::from_secs(120),
    );
    eprintln!("groundstation replay {args:?}:\n{table}");
    serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap()
}

fn number(value: &serde_json::Value) -> f64 {
    value
        .as_f64()
        .unwrap_or_else(|| panic!("{value} is not a number"))
}

/// Counts the messages per channel and checks every frame's header and size, with the
/// Python `mcap` package and nothing of ours.
const PYTHON_READER: &str = r#"
import collections, json, struct, sys
from mcap.reader import make_reader
counts = collections.Counter()
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        counts[channel.topic + " " + channel.message_encoding] += 1
        if channel.message_encoding == "tauflow.camera_frame":
            magic, _, _, _, seq, t_us, w, h = struct.unpack_from("<4sBBHIQHH", message.data)
            assert magic == b"TFCF" and len(message.data) == 40 + w * h, (magic, w, h)
            assert message.log_time == t_us * 1000, (message.log_time, t_us)
        else:
            json.loads(message.data)
print(json.dumps(counts))
"#;

#[test]
fn rotation_compensation_on_a_rendered_oscillating_flight() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("oscillating-forward.mcap");
    render("oscillating-forward.toml", &recording);

    // The Python reader sees every channel: 4 s with both ends, 121 captures at 30 Hz and
    // 201 telemetry messages at 50 Hz.
    let counts = run(
        Command::new(python())
            .args(["-c", PYTHON_READER])
            .arg(&recording),
        Duration::from_secs(60),
    );
    let counts: serde_json::Value = serde_json::from_str(counts.trim()).unwrap();
    assert_eq!(
        counts,
        serde_json::json!({
            "gcs/rx/camera/front tauflow.camera_frame": 121,
            "gcs/rx/camera/down tauflow.camera_frame": 121,
            "gcs/rx/telemetry json": 201,
            "bench/truth/frame json": 121,
        })
    );

    let figures = replay(&recording, &[], &dir.path().join("on.json"));
    assert_eq!(figures["errors"], 0);
    assert_eq!(figures["frames"], 242);
    let down = &figures["down"];
    assert!(down["scored"].as_u64().unwrap() >= 115, "{down}");
    let compensated_percent = number(&down["flow"]["rms_error_percent"]);
    let compensated = number(&down["flow"]["rms_error_px_s"]);
    let raw = number(&down["raw_flow"]["rms_error_px_s"]);
    assert!(
        compensated_percent <= 5.0,
        "compensated RMS error {compensated_percent:.1} % of the mean true flow"
    );
    assert!(
        raw >= 3.0 * compensated,
        "uncompensated {raw:.2} px/s, compensated {compensated:.2} px/s"
    );

    // With the compensation off the guidance carries the uncompensated flow.
    let off = replay(
        &recording,
        &["--no-compensation"],
        &dir.path().join("off.json"),
    );
    assert_eq!(off["rotation_compensation"], false);
    let off_flow = number(&off["down"]["flow"]["rms_error_px_s"]);
    assert!((off_flow - raw).abs() < 1e-6, "{off_flow} vs {raw}");
}

#[test]
fn time_to_contact_and_the_obstacle_alarm_on_a_wall_approach() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("wall-approach.mcap");
    render("wall-approach.toml", &recording);
    // S_o at a stop distance of 1 m: ε_obs = V / d = 0.5 / 1.0 (eq. 20).
    let (speed_m_s, stop_m) = (0.5, 1.0);
    let config = dir.path().join("gcs.toml");
    std::fs::write(
        &config,
        format!(
            "[vision.obstacle]\neta_threshold_per_s = {}\n",
            speed_m_s / stop_m
        ),
    )
    .unwrap();
    let figures = replay(
        &recording,
        &["--config", config.to_str().unwrap()],
        &dir.path().join("wall.json"),
    );
    assert_eq!(figures["errors"], 0);

    // Raised just before the stop distance (within 0.2 s at 0.5 m/s), never after it.
    let s_o = &figures["alarms"]["s_o"];
    let distance = number(&s_o["frontal_distance_m"]);
    assert!(
        distance >= stop_m && distance <= stop_m + 0.1,
        "S_o raised {distance:.2} m from the wall for a stop distance of {stop_m} m"
    );

    // η within 10 % from 4 m to 0.5 m.
    let bands = figures["eta_bands"].as_array().unwrap();
    assert_eq!(bands.len(), 4);
    for band in bands {
        let (min_m, max_m) = (number(&band["min_m"]), number(&band["max_m"]));
        let count = band["count"].as_u64().unwrap();
        // 0.5 m/s at 30 Hz: 30 frames per metre.
        assert!(
            count as f64 >= 25.0 * (max_m - min_m),
            "{count} frames in {min_m}-{max_m} m"
        );
        let max_error = number(&band["max_relative_error"]);
        eprintln!(
            "eta {min_m}-{max_m} m: {count} frames, max relative error {:.1} %",
            100.0 * max_error
        );
        assert!(
            max_error <= 0.10,
            "eta off by {:.1} % in {min_m}-{max_m} m",
            100.0 * max_error
        );
    }
}
