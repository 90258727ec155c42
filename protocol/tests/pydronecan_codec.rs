//! Our DroneCAN v0 codec against pydronecan, the reference Python implementation, in both
//! directions: pydronecan's frames through our `Reassembler` and `AnyMessage::decode`, and our
//! `Transmitter`'s frames through pydronecan's decoder; the same values must come out.
//!
//! pydronecan runs as `tests/oracle/dronecan_oracle.py` (JSON lines in and out) under the
//! Python of `TAUFLOW_PYTHON`, else `<workspace>/.venv/bin/python` (which `make test` creates).
//! There is no skipping: without that interpreter every test here fails and says how to get it.
//!
//! Messages are compared as our JSON form (`serde_json::to_value(AnyMessage)`, DSDL field names,
//! non-finite floats as "NaN", "Infinity", "-Infinity"), which is also what the oracle prints.
//!
//! pydronecan 1.0.27 deviates from the spec in one way that the tests tolerate, only where they
//! must and only that: it saturates infinities (see [`pydronecan_saturated_infinity`]).

mod common;

use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use half::f16;
use protocol::can::CanFrame;
use protocol::dronecan::msg::{
    CoarseOrientation, DataType, EscRawCommand, EscStatus, GetNodeInfo, HardwareVersion,
    LockstepSync, Message, NodeStatus, RangeMeasurement, RawImu, Service, SoftwareVersion,
    Timestamp,
};
use protocol::dronecan::rx::{DropReason, Reassembler, RxOutcome};
use protocol::dronecan::tx::Transmitter;
use protocol::dronecan::{AnyMessage, CanId, NodeId, Priority};
use serde_json::{Value, json};

const F16_MAX: f64 = 65504.0;
const F32_MAX: f64 = f32::MAX as f64;
/// 2^56: `uavcan.Timestamp.usec` is a `truncated uint56`.
const TWO_POW_56: u64 = 1 << 56;

// ---- the Python side ------------------------------------------------------------------------

/// Runs one oracle subcommand with `input` as JSON lines on stdin; returns its output lines,
/// which must number `expected_lines`.
fn run_oracle(command: &str, input: &[Value], expected_lines: usize) -> Vec<Value> {
    let python = common::python();
    let script = common::oracle("dronecan_oracle.py");
    let mut child = Command::new(&python)
        .arg(&script)
        .arg(command)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    let mut stdin = child.stdin.take().expect("stdin is piped");
    let text: String = input.iter().map(|line| format!("{line}\n")).collect();
    // Written from another thread so that a full stdout pipe cannot deadlock us.
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let output = child.wait_with_output().expect("the oracle runs");
    writer
        .join()
        .expect("the writer thread does not panic")
        .unwrap_or_else(|e| panic!("cannot write to the oracle: {e}"));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "`{} {} {command}` failed ({}); is pydronecan installed (`make test`)?\n{stderr}",
        python.display(),
        script.display(),
        output.status,
    );
    let lines: Vec<Value> = stdout
        .lines()
        .map(|line| {
            serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("oracle line is not JSON ({e}): {line}"))
        })
        .collect();
    assert_eq!(
        lines.len(),
        expected_lines,
        "`{command}` answered {} lines for {} expected\n{stderr}",
        lines.len(),
        expected_lines
    );
    lines
}

fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn from_hex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).expect("hex"))
        .collect()
}

fn frames_to_json(frames: &[CanFrame]) -> Value {
    let frames: Vec<Value> = frames
        .iter()
        .map(|f| json!({"id": f.id(), "data": to_hex(f.data()), "fd": f.is_fd()}))
        .collect();
    json!({ "frames": frames })
}

/// The frames of an `encode` answer.
fn frames_from_json(answer: &Value) -> Result<Vec<CanFrame>, String> {
    let frames = answer["frames"]
        .as_array()
        .ok_or_else(|| format!("not frames: {answer}"))?;
    frames
        .iter()
        .map(|f| {
            let id = f["id"].as_u64().ok_or("no id")? as u32;
            let data = from_hex(f["data"].as_str().ok_or("no data")?);
            if f["fd"] == true {
                CanFrame::fd_extended(id, &data)
            } else {
                CanFrame::extended(id, &data)
            }
            .map_err(|e| e.to_string())
        })
        .collect()
}

fn show(frames: &[CanFrame]) -> String {
    let shown: Vec<String> = frames.iter().map(ToString::to_string).collect();
    shown.join(" ")
}

// ---- the cases ------------------------------------------------------------------------------

/// One message with the CAN ID and transfer ID it goes out with.
struct Case {
    name: &'static str,
    message: AnyMessage,
    source: u8,
    transfer_id: u8,
    priority: u8,
    /// Fields (a subset, in our JSON form) that decoding must give where the value sent does
    /// not survive as it is: saturation, truncation. `null` when there is nothing to add.
    expect: Value,
}

impl Case {
    /// The case as the oracle's `encode` line. The fields are our serialisation of our message,
    /// so both sides start from the same f32 values.
    fn encode_request(&self) -> Value {
        let mut line = serde_json::to_value(&self.message).expect("messages serialise");
        line["source"] = json!(self.source);
        line["transfer_id"] = json!(self.transfer_id);
        line["priority"] = json!(self.priority);
        line
    }

    fn json(&self) -> Value {
        serde_json::to_value(&self.message).expect("messages serialise")
    }
}

/// A case from our JSON form of a message (`{"type": ..., "fields": ...}`).
fn case(
    name: &'static str,
    (source, transfer_id, priority): (u8, u8, u8),
    message: Value,
    expect: Value,
) -> Case {
    let message = serde_json::from_value(message)
        .unwrap_or_else(|e| panic!("case {name} is not a message: {e}"));
    Case {
        name,
        message,
        source,
        transfer_id,
        priority,
        expect,
    }
}

fn cases() -> Vec<Case> {
    let node_status = NodeStatus::FULL_NAME;
    let imu = RawImu::FULL_NAME;
    let range = RangeMeasurement::FULL_NAME;
    let command = EscRawCommand::FULL_NAME;
    let status = EscStatus::FULL_NAME;
    let no = Value::Null;
    // Exactly representable in float16.
    let full_covariance: Vec<f64> = (0..36).map(|i| f64::from(i - 18) * 0.125).collect();
    let full_command: Vec<i64> = (0..20).map(|i| i * 862 - 8192).collect();
    let min_subnormal_f16 = 2f64.powi(-24);
    let min_normal_f16 = 2f64.powi(-14);
    vec![
        // tauflow.sim.LockstepSync, our vendor type, which pydronecan knows from protocol/dsdl.
        case(
            "lockstep_sync",
            (10, 5, 8),
            json!({"type": LockstepSync::FULL_NAME, "fields": {"link_sent": 0xDEAD_BEEFu32}}),
            no.clone(),
        ),
        // uavcan.protocol.NodeStatus: one frame.
        case(
            "node_status",
            (42, 0, 24),
            json!({"type": node_status, "fields": {"uptime_sec": 12345, "health": 0, "mode": 0,
                "sub_mode": 0, "vendor_specific_status_code": 0x1234}}),
            no.clone(),
        ),
        case(
            "node_status_limits",
            (127, 31, 31),
            json!({"type": node_status, "fields": {"uptime_sec": u32::MAX, "health": 3,
                "mode": 7, "sub_mode": 7, "vendor_specific_status_code": 65535}}),
            no.clone(),
        ),
        case(
            "node_status_saturated",
            (1, 17, 0),
            json!({"type": node_status, "fields": {"uptime_sec": 1, "health": 9, "mode": 200,
                "sub_mode": 8, "vendor_specific_status_code": 0}}),
            json!({"health": 3, "mode": 7, "sub_mode": 7}),
        ),
        // uavcan.equipment.ahrs.RawIMU: 7 frames without covariance, 18 with all 36 values.
        case(
            "raw_imu_without_covariance",
            (10, 0, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 1_234_567},
                "integration_interval": 0.001_953_125,
                "rate_gyro_latest": [0.5, -0.25, 0.125],
                "rate_gyro_integral": [0.000_976_562_5, -0.000_488_281_25, 0.000_244_140_625],
                "accelerometer_latest": [0.0, 0.5, -9.8125],
                "accelerometer_integral": [0.0, 0.0625, -0.019_531_25],
                "covariance": []}}),
            no.clone(),
        ),
        case(
            "raw_imu_full_covariance",
            (10, 5, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 99},
                "integration_interval": 0.0,
                "rate_gyro_latest": [1.0, 2.0, 3.0],
                "rate_gyro_integral": [-1.0, -2.0, -3.0],
                "accelerometer_latest": [0.0, 0.0, -9.8125],
                "accelerometer_integral": [0.0, 0.0, -0.019_531_25],
                "covariance": full_covariance}}),
            no.clone(),
        ),
        case(
            "raw_imu_diagonal_covariance",
            (11, 30, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": TWO_POW_56 - 1},
                "integration_interval": -1.0,
                "rate_gyro_latest": [0.0, 0.0, 0.0],
                "rate_gyro_integral": [0.0, 0.0, 0.0],
                "accelerometer_latest": [0.0, 0.0, 0.0],
                "accelerometer_integral": [0.0, 0.0, 0.0],
                "covariance": [0.25, 0.25, 0.25, 0.5, 0.5, 0.5]}}),
            json!({"timestamp": {"usec": TWO_POW_56 - 1}}),
        ),
        case(
            "raw_imu_realistic",
            (12, 1, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 20_000_123},
                "integration_interval": 0.002,
                "rate_gyro_latest": [0.1, -0.2, 0.3],
                "rate_gyro_integral": [0.0002, -0.0004, 0.0006],
                "accelerometer_latest": [0.01, -0.02, -9.80665],
                "accelerometer_integral": [0.00002, -0.00004, -0.0196133],
                "covariance": [0.01, 0.01, 0.01]}}),
            no.clone(),
        ),
        case(
            // Values float16 cannot hold: ties (1 + 2^-11 lies halfway between 1 and 1 + 2^-10,
            // 2049 between 2048 and 2050, 2^-25 between 0 and the least subnormal), values
            // that round, and 65519, which rounds to 65504 or saturates. The implementations
            // may round differently (pydronecan rounds ties up, we to even), so these cases
            // check that each side reads the other's bytes, not that the bytes agree.
            "raw_imu_float16_rounding",
            (12, 2, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 1},
                "integration_interval": 1e-30,
                "rate_gyro_latest": [1.0 + 2f64.powi(-11), 2049.0, 65519.0],
                "rate_gyro_integral": [1.0 + 2f64.powi(-11), 2049.0, 65519.0],
                "accelerometer_latest": [2f64.powi(-25), 1e-8, -4097.0],
                "accelerometer_integral": [1e-45, -1e-45, 3.0e38],
                "covariance": [0.1, 0.2, 0.3, 1e-6, 100_000.0]}}),
            json!({"rate_gyro_latest": [null, null, F16_MAX],
                "rate_gyro_integral": [1.0 + 2f64.powi(-11), 2049.0, 65519.0],
                "covariance": [null, null, null, null, F16_MAX]}),
        ),
        case(
            "raw_imu_non_finite",
            (13, 3, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 5},
                "integration_interval": "NaN",
                "rate_gyro_latest": ["NaN", "Infinity", "-Infinity"],
                "rate_gyro_integral": ["NaN", "Infinity", "-Infinity"],
                "accelerometer_latest": [1e6, -1e6, F16_MAX],
                "accelerometer_integral": [F32_MAX, -F32_MAX, min_subnormal_f16],
                "covariance": ["NaN", "Infinity", "-Infinity", 1e6, -1e6]}}),
            json!({"integration_interval": "NaN",
                "rate_gyro_latest": ["NaN", "Infinity", "-Infinity"],
                "rate_gyro_integral": ["NaN", "Infinity", "-Infinity"],
                "accelerometer_latest": [F16_MAX, -F16_MAX, F16_MAX],
                "covariance": ["NaN", "Infinity", "-Infinity", F16_MAX, -F16_MAX]}),
        ),
        case(
            "raw_imu_infinities",
            (14, 4, 8),
            json!({"type": imu, "fields": {"timestamp": {"usec": 6},
                "integration_interval": "Infinity",
                "rate_gyro_latest": ["Infinity", "-Infinity", 0.5],
                "rate_gyro_integral": ["-Infinity", 0.25, "Infinity"],
                "accelerometer_latest": [0.0, 0.0, -9.8125],
                "accelerometer_integral": [0.0, 0.0, 0.0],
                "covariance": ["Infinity", 1.0]}}),
            json!({"integration_interval": "Infinity",
                "rate_gyro_latest": ["Infinity", "-Infinity", 0.5],
                "covariance": ["Infinity", 1.0]}),
        ),
        // uavcan.equipment.range_sensor.Measurement: 15 bytes, 3 frames.
        case(
            "range",
            (20, 3, 16),
            json!({"type": range, "fields": {"timestamp": {"usec": 1_000_000}, "sensor_id": 1,
                "beam_orientation_in_body_frame":
                    {"fixed_axis_roll_pitch_yaw": [0, -6, 0], "orientation_defined": true},
                "field_of_view": 0.5, "sensor_type": 1, "reading_type": 1, "range": 4.25}}),
            no.clone(),
        ),
        case(
            "range_limits",
            (21, 31, 16),
            json!({"type": range, "fields": {"timestamp": {"usec": TWO_POW_56 - 1},
                "sensor_id": 255,
                "beam_orientation_in_body_frame":
                    {"fixed_axis_roll_pitch_yaw": [15, -16, 15], "orientation_defined": false},
                "field_of_view": F16_MAX, "sensor_type": 31, "reading_type": 7,
                "range": -0.0}}),
            json!({"timestamp": {"usec": TWO_POW_56 - 1}}),
        ),
        case(
            "range_saturated_and_truncated",
            (22, 7, 16),
            json!({"type": range, "fields": {"timestamp": {"usec": TWO_POW_56 + 5},
                "sensor_id": 0,
                "beam_orientation_in_body_frame":
                    {"fixed_axis_roll_pitch_yaw": [20, -20, 7], "orientation_defined": true},
                "field_of_view": 1e6, "sensor_type": 40, "reading_type": 9, "range": -1e6}}),
            json!({"timestamp": {"usec": 5},
                "beam_orientation_in_body_frame": {"fixed_axis_roll_pitch_yaw": [15, -16, 7]},
                "field_of_view": F16_MAX, "sensor_type": 31, "reading_type": 7,
                "range": -F16_MAX}),
        ),
        case(
            "range_non_finite",
            (23, 8, 16),
            json!({"type": range, "fields": {"timestamp": {"usec": 0}, "sensor_id": 2,
                "beam_orientation_in_body_frame":
                    {"fixed_axis_roll_pitch_yaw": [0, 0, 0], "orientation_defined": false},
                "field_of_view": "NaN", "sensor_type": 0, "reading_type": 0,
                "range": "Infinity"}}),
            json!({"field_of_view": "NaN", "range": "Infinity"}),
        ),
        case(
            "range_minus_infinity",
            (24, 9, 16),
            json!({"type": range, "fields": {"timestamp": {"usec": 7}, "sensor_id": 3,
                "beam_orientation_in_body_frame":
                    {"fixed_axis_roll_pitch_yaw": [-1, 2, -3], "orientation_defined": true},
                "field_of_view": 0.25, "sensor_type": 2, "reading_type": 2,
                "range": "-Infinity"}}),
            json!({"range": "-Infinity"}),
        ),
        // uavcan.equipment.esc.RawCommand: a tail array of int14, up to 20 (35 bytes, 6 frames).
        case(
            "raw_command_empty",
            (30, 0, 8),
            json!({"type": command, "fields": {"cmd": []}}),
            no.clone(),
        ),
        case(
            "raw_command_one",
            (30, 1, 8),
            json!({"type": command, "fields": {"cmd": [8191]}}),
            no.clone(),
        ),
        case(
            "raw_command_three",
            (30, 2, 8),
            json!({"type": command, "fields": {"cmd": [1, -2, 3]}}),
            no.clone(),
        ),
        case(
            "raw_command_four",
            (30, 3, 8),
            json!({"type": command, "fields": {"cmd": [0, 8191, -8192, 100]}}),
            no.clone(),
        ),
        case(
            "raw_command_full",
            (31, 4, 0),
            json!({"type": command, "fields": {"cmd": full_command}}),
            no.clone(),
        ),
        case(
            "raw_command_saturated",
            (32, 5, 8),
            json!({"type": command,
                "fields": {"cmd": [10000, -10000, 32767, -32768, 8192, -8193]}}),
            json!({"cmd": [8191, -8192, 8191, -8192, 8191, -8192]}),
        ),
        // uavcan.equipment.esc.Status: 110 bits, 3 frames.
        case(
            "esc_status",
            (40, 0, 16),
            json!({"type": status, "fields": {"error_count": 7, "voltage": 12.5,
                "current": -3.25, "temperature": 300.0, "rpm": 12000, "power_rating_pct": 55,
                "esc_index": 3}}),
            no.clone(),
        ),
        case(
            "esc_status_limits",
            (41, 31, 16),
            json!({"type": status, "fields": {"error_count": u32::MAX, "voltage": F16_MAX,
                "current": -F16_MAX, "temperature": 0.0, "rpm": 131_071,
                "power_rating_pct": 127, "esc_index": 31}}),
            no.clone(),
        ),
        case(
            "esc_status_negative_limits",
            (41, 30, 16),
            json!({"type": status, "fields": {"error_count": 0, "voltage": -0.0,
                "current": min_subnormal_f16, "temperature": min_normal_f16,
                "rpm": -131_072, "power_rating_pct": 0, "esc_index": 0}}),
            no.clone(),
        ),
        case(
            "esc_status_saturated",
            (42, 6, 16),
            json!({"type": status, "fields": {"error_count": 1, "voltage": 1e6,
                "current": -1e6, "temperature": 65519.0, "rpm": 200_000,
                "power_rating_pct": 200, "esc_index": 40}}),
            json!({"voltage": F16_MAX, "current": -F16_MAX, "temperature": F16_MAX,
                "rpm": 131_071, "power_rating_pct": 127, "esc_index": 31}),
        ),
        case(
            "esc_status_saturated_negative_rpm",
            (42, 7, 16),
            json!({"type": status, "fields": {"error_count": 2, "voltage": 1.0,
                "current": 2.0, "temperature": 3.0, "rpm": -200_000,
                "power_rating_pct": 128, "esc_index": 32}}),
            json!({"rpm": -131_072, "power_rating_pct": 127, "esc_index": 31}),
        ),
        case(
            "esc_status_non_finite",
            (43, 8, 16),
            json!({"type": status, "fields": {"error_count": 3, "voltage": "NaN",
                "current": "Infinity", "temperature": "-Infinity", "rpm": 0,
                "power_rating_pct": 0, "esc_index": 1}}),
            json!({"voltage": "NaN", "current": "Infinity", "temperature": "-Infinity"}),
        ),
        case(
            "esc_status_unknown",
            (44, 9, 16),
            json!({"type": status, "fields": {"error_count": 0, "voltage": "NaN",
                "current": "NaN", "temperature": "NaN", "rpm": 1, "power_rating_pct": 1,
                "esc_index": 2}}),
            json!({"voltage": "NaN", "current": "NaN", "temperature": "NaN"}),
        ),
    ]
}

// ---- our side -------------------------------------------------------------------------------

/// Our frames for a case, from a fresh `Transmitter` of the case's node. It numbers the
/// transfers of each type 0, 1, 2, ..., so the case's transfer ID n is its (n+1)-th.
fn our_frames(case: &Case) -> Vec<CanFrame> {
    our_frames_in(case, false)
}

/// [`our_frames`] in classic frames, or in CAN FD frames (`fd`).
fn our_frames_in(case: &Case, fd: bool) -> Vec<CanFrame> {
    let node = NodeId::new(case.source).expect("valid node ID");
    let priority = Priority::new(case.priority).expect("valid priority");
    let mut tx = Transmitter::new(node).with_fd(fd);
    let mut frames = Vec::new();
    for _ in 0..=case.transfer_id {
        frames = tx
            .any(priority, &case.message)
            .unwrap_or_else(|e| panic!("case {}: we cannot send it: {e}", case.name));
    }
    frames
}

/// What we make of a transfer's frames.
struct Received {
    can_id: CanId,
    transfer_id: u8,
    /// The message in our JSON form.
    message: Value,
}

/// Reassembles `frames` (one transfer) with a fresh `Reassembler` and decodes the message.
fn our_decode(frames: &[CanFrame]) -> Result<Received, String> {
    let mut rx = Reassembler::default();
    let (last, rest) = frames.split_last().ok_or("no frames")?;
    for (i, frame) in rest.iter().enumerate() {
        match rx.accept(frame, 0) {
            RxOutcome::Pending => {}
            other => return Err(format!("frame {i} of {}: {other:?}", frames.len())),
        }
    }
    let transfer = match rx.accept(last, 0) {
        RxOutcome::Complete(transfer) => transfer,
        other => return Err(format!("last frame: {other:?}")),
    };
    let CanId::Message { type_id, .. } = transfer.can_id else {
        return Err(format!("not a message: {:?}", transfer.can_id));
    };
    let message = AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd)
        .map_err(|e| format!("does not decode: {e}"))?
        .ok_or_else(|| format!("type {type_id} is not ours"))?;
    Ok(Received {
        can_id: transfer.can_id,
        transfer_id: transfer.transfer_id.value(),
        message: serde_json::to_value(&message).expect("messages serialise"),
    })
}

/// The CAN ID a case's transfer must carry.
fn expected_can_id(case: &Case) -> CanId {
    CanId::Message {
        priority: Priority::new(case.priority).expect("valid priority"),
        type_id: case.message.type_id(),
        source: NodeId::new(case.source).expect("valid node ID"),
    }
}

// ---- comparing ------------------------------------------------------------------------------

/// pydronecan 1.0.27 casts a `saturated` float by clamping it to the type's finite range
/// (`transport.cast`), so it sends +∞ as 65504 in a float16 and as f32::MAX in a float32.
/// The spec (3, "Cast mode") says saturation "prevents overflow ...; infinity will be
/// preserved", which is what we do. So where we expect ±∞ from pydronecan's frames, its ±max
/// is accepted instead; nowhere else.
fn pydronecan_saturated_infinity(expected: &Value, actual: &Value) -> bool {
    let sign = match expected.as_str() {
        Some("Infinity") => 1.0,
        Some("-Infinity") => -1.0,
        _ => return false,
    };
    // As f32, like every float comparison here (see `matches`).
    let max = |m: f64| (sign * m) as f32;
    actual
        .as_f64()
        .is_some_and(|v| v as f32 == max(F16_MAX) || v as f32 == max(F32_MAX))
}

#[derive(Clone, Copy)]
struct Compare {
    /// Only the object keys of `expected` are compared; `null` in `expected` matches anything.
    subset: bool,
    /// Accept [`pydronecan_saturated_infinity`].
    pydronecan_infinity: bool,
}

const EXACT: Compare = Compare {
    subset: false,
    pydronecan_infinity: false,
};

/// Whether `actual` is `expected` under `how`. Floats compare as f32 (every float of our types
/// is 16 or 32 bits), which the decimal round trip through JSON cannot disturb; integers
/// exactly; a float never equals an integer.
fn matches(expected: &Value, actual: &Value, how: Compare) -> bool {
    match (expected, actual) {
        (Value::Null, _) if how.subset => true,
        (Value::Object(e), Value::Object(a)) => {
            (how.subset || e.len() == a.len())
                && e.iter()
                    .all(|(k, ev)| a.get(k).is_some_and(|av| matches(ev, av, how)))
        }
        (Value::Array(e), Value::Array(a)) => {
            e.len() == a.len() && e.iter().zip(a).all(|(ev, av)| matches(ev, av, how))
        }
        (Value::Number(e), Value::Number(a)) if e.is_f64() || a.is_f64() => {
            e.is_f64() && a.is_f64() && e.as_f64().map(|v| v as f32) == a.as_f64().map(|v| v as f32)
        }
        _ => {
            expected == actual
                || (how.pydronecan_infinity && pydronecan_saturated_infinity(expected, actual))
        }
    }
}

/// The message part of an oracle `decode` answer, in our JSON form.
fn oracle_message(decoded: &Value) -> Value {
    json!({"type": decoded["type"], "fields": decoded["fields"]})
}

/// Collects every mismatch so that one run reports all failing cases.
#[derive(Default)]
struct Failures(Vec<String>);

impl Failures {
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.0.push(what());
        }
    }

    fn assert_none(self, checked: usize) {
        const SHOWN: usize = 40;
        assert!(
            self.0.is_empty(),
            "{} mismatches over {checked} cases{}:\n{}",
            self.0.len(),
            if self.0.len() > SHOWN {
                ", the first shown"
            } else {
                ""
            },
            self.0[..self.0.len().min(SHOWN)].join("\n")
        );
    }
}

/// Checks an oracle `decode` answer's CAN ID fields against the case.
fn check_oracle_metadata(failures: &mut Failures, case: &Case, decoded: &Value, what: &str) {
    let got = [
        &decoded["type_id"],
        &decoded["source"],
        &decoded["transfer_id"],
        &decoded["priority"],
    ];
    let want = [
        json!(case.message.type_id()),
        json!(case.source),
        json!(case.transfer_id),
        json!(case.priority),
    ];
    failures.check(got.iter().zip(&want).all(|(g, w)| *g == w), || {
        format!(
            "{}: {what}: type ID, source, transfer ID, priority {:?}, want {want:?}\n  {decoded}",
            case.name, got
        )
    });
}

/// Checks what we decoded against the case's CAN ID, transfer ID and expected fields.
fn check_received(
    failures: &mut Failures,
    case: &Case,
    received: &Received,
    what: &str,
    pydronecan_encoded: bool,
) {
    failures.check(
        received.can_id == expected_can_id(case) && received.transfer_id == case.transfer_id,
        || {
            format!(
                "{}: {what}: CAN ID {:?} transfer ID {}, want {:?} transfer ID {}",
                case.name,
                received.can_id,
                received.transfer_id,
                expected_can_id(case),
                case.transfer_id
            )
        },
    );
    check_expected(failures, case, &received.message, what, pydronecan_encoded);
}

/// Checks a decoded message (our JSON form) against the case's expected fields.
fn check_expected(
    failures: &mut Failures,
    case: &Case,
    message: &Value,
    what: &str,
    pydronecan_encoded: bool,
) {
    if case.expect.is_null() {
        return;
    }
    let how = Compare {
        subset: true,
        pydronecan_infinity: pydronecan_encoded,
    };
    failures.check(matches(&case.expect, &message["fields"], how), || {
        format!(
            "{}: {what}: fields\n  {}\n  lack the expected\n  {}",
            case.name, message["fields"], case.expect
        )
    });
}

// ---- the oracle's answers, shared by the tests ----------------------------------------------

/// Both directions, computed once per test binary with two Python processes: `encode` of
/// every case (pydronecan → us) and `decode` of every case's frames, pydronecan's and ours
/// (us → pydronecan, and pydronecan's own reading of its frames).
struct Oracle {
    cases: Vec<Case>,
    py_frames: Vec<Vec<CanFrame>>,
    /// pydronecan's decode of its own frames.
    py_decode_of_py: Vec<Value>,
    our_frames: Vec<Vec<CanFrame>>,
    /// pydronecan's decode of our frames.
    py_decode_of_ours: Vec<Value>,
}

fn oracle() -> &'static Oracle {
    static ORACLE: OnceLock<Oracle> = OnceLock::new();
    ORACLE.get_or_init(|| {
        let cases = cases();
        let n = cases.len();
        let requests: Vec<Value> = cases.iter().map(Case::encode_request).collect();
        let py_frames: Vec<Vec<CanFrame>> = run_oracle("encode", &requests, n)
            .iter()
            .zip(&cases)
            .map(|(answer, case)| {
                frames_from_json(answer)
                    .unwrap_or_else(|e| panic!("case {}: pydronecan cannot encode: {e}", case.name))
            })
            .collect();
        let our_frames: Vec<Vec<CanFrame>> = cases.iter().map(our_frames).collect();
        let to_decode: Vec<Value> = py_frames
            .iter()
            .chain(&our_frames)
            .map(|frames| frames_to_json(frames))
            .collect();
        let mut decoded = run_oracle("decode", &to_decode, 2 * n);
        let py_decode_of_ours = decoded.split_off(n);
        Oracle {
            cases,
            py_frames,
            py_decode_of_py: decoded,
            our_frames,
            py_decode_of_ours,
        }
    })
}

// ---- the tests ------------------------------------------------------------------------------

#[test]
fn signatures_and_default_ids_match_pydronecan() {
    let ours: [(&str, Option<u16>, u64); 11] = [
        (
            LockstepSync::FULL_NAME,
            Some(LockstepSync::DEFAULT_ID),
            LockstepSync::SIGNATURE,
        ),
        (
            GetNodeInfo::FULL_NAME,
            Some(u16::from(GetNodeInfo::DEFAULT_ID)),
            GetNodeInfo::SIGNATURE,
        ),
        (SoftwareVersion::FULL_NAME, None, SoftwareVersion::SIGNATURE),
        (HardwareVersion::FULL_NAME, None, HardwareVersion::SIGNATURE),
        (
            NodeStatus::FULL_NAME,
            Some(NodeStatus::DEFAULT_ID),
            NodeStatus::SIGNATURE,
        ),
        (
            RawImu::FULL_NAME,
            Some(RawImu::DEFAULT_ID),
            RawImu::SIGNATURE,
        ),
        (
            RangeMeasurement::FULL_NAME,
            Some(RangeMeasurement::DEFAULT_ID),
            RangeMeasurement::SIGNATURE,
        ),
        (
            EscRawCommand::FULL_NAME,
            Some(EscRawCommand::DEFAULT_ID),
            EscRawCommand::SIGNATURE,
        ),
        (
            EscStatus::FULL_NAME,
            Some(EscStatus::DEFAULT_ID),
            EscStatus::SIGNATURE,
        ),
        (Timestamp::FULL_NAME, None, Timestamp::SIGNATURE),
        (
            CoarseOrientation::FULL_NAME,
            None,
            CoarseOrientation::SIGNATURE,
        ),
    ];
    let theirs = run_oracle("signatures", &[], 1).remove(0);
    assert_eq!(
        theirs.as_object().map(|o| o.len()),
        Some(ours.len()),
        "{theirs}"
    );
    for (name, id, signature) in ours {
        let entry = &theirs[name];
        assert_eq!(
            entry["id"],
            json!(id),
            "default data type ID of {name}: pydronecan {entry}"
        );
        assert_eq!(
            entry["signature"].as_u64(),
            Some(signature),
            "signature of {name}: ours {signature:#018x}, pydronecan {entry}"
        );
    }
}

/// Our vendor types take IDs that no type of the public DSDL set (as pydronecan ships it) has:
/// a peer on the same bus, pydronecan or ArduPilot, never reads our frames as one of its types.
#[test]
fn vendor_ids_are_free_in_the_public_dsdl() {
    let theirs = run_oracle("vendor_ids", &[], 1).remove(0);
    let ours = [(LockstepSync::FULL_NAME, LockstepSync::DEFAULT_ID)];
    assert_eq!(
        theirs.as_object().map(|o| o.len()),
        Some(ours.len()),
        "protocol/dsdl defines exactly our vendor types: {theirs}"
    );
    for (name, id) in ours {
        let entry = &theirs[name];
        assert_eq!(entry["id"], json!(id), "{name} in protocol/dsdl: {entry}");
        assert_eq!(entry["kind"], "message", "{name}: {entry}");
        assert_eq!(
            entry["taken_by"],
            Value::Null,
            "{name}'s ID {id} is taken in the public DSDL set"
        );
        assert!(
            (20000..=21000).contains(&id),
            "{name}: {id} is not a vendor ID"
        );
    }
}

/// pydronecan → us: pydronecan's frames through our `Reassembler` and decoder give what
/// pydronecan's own decoder makes of them.
#[test]
fn pydronecan_frames_decode_like_pydronecan() {
    let oracle = oracle();
    let mut failures = Failures::default();
    for ((case, frames), theirs) in oracle
        .cases
        .iter()
        .zip(&oracle.py_frames)
        .zip(&oracle.py_decode_of_py)
    {
        check_oracle_metadata(&mut failures, case, theirs, "pydronecan's own decode");
        match our_decode(frames) {
            Err(e) => failures.0.push(format!(
                "{}: we reject pydronecan's frames {}: {e}",
                case.name,
                show(frames)
            )),
            Ok(received) => {
                failures.check(
                    matches(&oracle_message(theirs), &received.message, EXACT),
                    || {
                        format!(
                            "{}: from pydronecan's frames {}\n  we decode {}\n  pydronecan {}",
                            case.name,
                            show(frames),
                            received.message,
                            oracle_message(theirs)
                        )
                    },
                );
                check_received(&mut failures, case, &received, "pydronecan's frames", true);
            }
        }
    }
    failures.assert_none(oracle.cases.len());
}

/// us → pydronecan: our `Transmitter`'s frames through pydronecan's decoder give what our own
/// decoder makes of them.
#[test]
fn our_frames_decode_in_pydronecan_like_ours() {
    let oracle = oracle();
    let mut failures = Failures::default();
    for ((case, frames), theirs) in oracle
        .cases
        .iter()
        .zip(&oracle.our_frames)
        .zip(&oracle.py_decode_of_ours)
    {
        failures.check(theirs.get("error").is_none(), || {
            format!(
                "{}: pydronecan rejects our frames {}: {theirs}",
                case.name,
                show(frames)
            )
        });
        check_oracle_metadata(&mut failures, case, theirs, "pydronecan's decode of ours");
        let ours = our_decode(frames)
            .unwrap_or_else(|e| panic!("{}: we reject our own frames: {e}", case.name));
        failures.check(
            matches(&ours.message, &oracle_message(theirs), EXACT),
            || {
                format!(
                    "{}: from our frames {}\n  we decode {}\n  pydronecan {}",
                    case.name,
                    show(frames),
                    ours.message,
                    oracle_message(theirs)
                )
            },
        );
        check_received(&mut failures, case, &ours, "our frames", false);
        check_expected(
            &mut failures,
            case,
            &oracle_message(theirs),
            "pydronecan's decode of our frames",
            false,
        );
    }
    failures.assert_none(oracle.cases.len());
}

/// How the floats of a message bear on byte-exactness with pydronecan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Floats {
    /// All finite and exactly representable in float16: no rounding can differ.
    Exact,
    /// As `Exact` but some are ±∞, which pydronecan saturates.
    WithInfinities,
    /// NaN (whose bits each implementation picks) or values that need rounding.
    Other,
}

/// Classifies the floats of a message in our JSON form (floats are the non-integer numbers
/// and the strings; our types have no other strings).
fn floats(value: &Value) -> Floats {
    match value {
        Value::Object(o) => o.values().map(floats).max().unwrap_or(Floats::Exact),
        Value::Array(a) => a.iter().map(floats).max().unwrap_or(Floats::Exact),
        Value::String(s) if s == "Infinity" || s == "-Infinity" => Floats::WithInfinities,
        Value::String(_) => Floats::Other,
        Value::Number(n) => match n.as_f64() {
            Some(v) if n.is_f64() && f64::from(f16::from_f64(v)) != v => Floats::Other,
            _ => Floats::Exact,
        },
        _ => Floats::Exact,
    }
}

/// Same source, transfer ID, priority and values: the same frames, byte for byte, wherever
/// float16 rounding and NaN bits leave no freedom. With infinities, pydronecan's frames are
/// ours of what it decodes, and that differs from our message only by its saturation.
#[test]
fn our_frames_are_byte_identical_to_pydronecan() {
    let oracle = oracle();
    let mut failures = Failures::default();
    let mut counts = std::collections::BTreeMap::<Floats, usize>::new();
    let mut exact_types = std::collections::BTreeSet::new();
    for (((case, ours), theirs), py_decoded) in oracle
        .cases
        .iter()
        .zip(&oracle.our_frames)
        .zip(&oracle.py_frames)
        .zip(&oracle.py_decode_of_py)
    {
        let class = floats(&case.json()["fields"]);
        *counts.entry(class).or_default() += 1;
        match class {
            Floats::Exact => {
                exact_types.insert(case.message.type_id());
                failures.check(ours == theirs, || {
                    format!(
                        "{}: our frames\n  {}\n  pydronecan's\n  {}",
                        case.name,
                        show(ours),
                        show(theirs)
                    )
                });
            }
            Floats::WithInfinities => {
                let tolerant = Compare {
                    subset: false,
                    pydronecan_infinity: true,
                };
                let py_message = oracle_message(py_decoded);
                failures.check(matches(&case.json(), &py_message, tolerant), || {
                    format!(
                        "{}: pydronecan's frames hold {py_message}, not {} up to ±inf → ±max",
                        case.name,
                        case.json()
                    )
                });
                let reencoded =
                    serde_json::from_value::<AnyMessage>(py_message.clone()).map(|message| {
                        our_frames(&Case {
                            message,
                            expect: Value::Null,
                            ..*case
                        })
                    });
                failures.check(reencoded.as_ref().is_ok_and(|r| r == theirs), || {
                    format!(
                        "{}: our frames of pydronecan's saturated values\n  {:?}\n  pydronecan's\n  {}",
                        case.name,
                        reencoded.as_ref().map(|r| show(r)),
                        show(theirs)
                    )
                });
            }
            Floats::Other => {}
        }
    }
    // The comparison must not pass by comparing nothing.
    assert!(
        counts.get(&Floats::Exact).copied().unwrap_or(0) >= 10
            && counts.get(&Floats::WithInfinities).copied().unwrap_or(0) >= 2,
        "too few byte-exact cases: {counts:?}"
    );
    assert_eq!(
        exact_types.len(),
        6,
        "every message type needs a byte-exact case"
    );
    failures.assert_none(oracle.cases.len());
}

/// A byte flipped anywhere in the payload of a pydronecan multi-frame transfer makes our
/// `Reassembler` drop it for its CRC, as pydronecan's decoder does.
#[test]
fn a_flipped_byte_in_a_pydronecan_transfer_fails_our_crc() {
    let oracle = oracle();
    let mut corrupted: Vec<(&str, Vec<CanFrame>)> = Vec::new();
    for (case, frames) in oracle.cases.iter().zip(&oracle.py_frames) {
        if frames.len() < 2 {
            continue;
        }
        for (i, frame) in frames.iter().enumerate() {
            // Every byte but the tail byte, whose bits are checked before the CRC.
            for j in 0..frame.data().len() - 1 {
                let mut data = frame.data().to_vec();
                data[j] ^= 0xFF;
                let mut bad = frames.clone();
                bad[i] = CanFrame::extended(frame.id(), &data).expect("same length");
                corrupted.push((case.name, bad));
            }
        }
    }
    assert!(corrupted.len() > 100, "too few multi-frame cases");

    let mut failures = Failures::default();
    for (name, frames) in &corrupted {
        let mut rx = Reassembler::default();
        let outcomes: Vec<RxOutcome> = frames.iter().map(|f| rx.accept(f, 0)).collect();
        let (last, rest) = outcomes.split_last().expect("frames");
        failures.check(
            rest.iter().all(|o| *o == RxOutcome::Pending)
                && *last == RxOutcome::Dropped(DropReason::BadCrc)
                && rx.stats().transfers == 0,
            || format!("{name}: {} gave {outcomes:?}", show(frames)),
        );
    }
    // The oracle agrees that these transfers are bad.
    let requests: Vec<Value> = corrupted.iter().map(|(_, f)| frames_to_json(f)).collect();
    let verdicts = run_oracle("decode", &requests, requests.len());
    for ((name, frames), verdict) in corrupted.iter().zip(&verdicts) {
        failures.check(
            verdict["error"]
                .as_str()
                .is_some_and(|e| e.contains("CRC mismatch")),
            || format!("{name}: pydronecan on {}: {verdict}", show(frames)),
        );
    }
    failures.assert_none(corrupted.len());
}

/// DroneCAN FD: for every case whose classic frames are pydronecan's byte for byte, our CAN FD
/// frames are pydronecan's too (no tail array optimisation, 63 bytes a frame, the last padded
/// to a CAN FD length), and each side decodes the other's into the same message.
#[test]
fn in_can_fd_our_frames_are_pydronecan_s_and_each_decodes_the_other_s() {
    let oracle = oracle();
    // The cases and their classic frames.
    let (exact, classic): (Vec<&Case>, Vec<&Vec<CanFrame>>) = oracle
        .cases
        .iter()
        .zip(&oracle.our_frames)
        .zip(&oracle.py_frames)
        .filter(|((_, ours), theirs)| ours == theirs)
        .map(|((case, ours), _)| (case, ours))
        .unzip();
    assert!(exact.len() >= 10, "only {} byte-exact cases", exact.len());
    let requests: Vec<Value> = exact
        .iter()
        .map(|case| {
            let mut line = case.encode_request();
            line["canfd"] = json!(true);
            line
        })
        .collect();
    let theirs: Vec<Vec<CanFrame>> = run_oracle("encode", &requests, exact.len())
        .iter()
        .map(|answer| frames_from_json(answer).unwrap())
        .collect();
    let ours: Vec<Vec<CanFrame>> = exact.iter().map(|case| our_frames_in(case, true)).collect();
    let mut failures = Failures::default();
    for (((case, ours), theirs), classic) in exact.iter().zip(&ours).zip(&theirs).zip(&classic) {
        // What a classic transfer of the same values decodes to (saturated, rounded).
        let sent = our_decode(classic).map(|r| r.message);
        failures.check(ours == theirs, || {
            format!(
                "{}: ours\n  {}\npydronecan's\n  {}",
                case.name,
                show(ours),
                show(theirs)
            )
        });
        failures.check(ours.iter().all(CanFrame::is_fd), || {
            format!("{}: not CAN FD frames: {}", case.name, show(ours))
        });
        match our_decode(theirs) {
            Ok(received) => failures.check(Ok(&received.message) == sent.as_ref(), || {
                format!(
                    "{}: we decode pydronecan's FD frames as {}, classic ones as {sent:?}",
                    case.name, received.message
                )
            }),
            Err(e) => failures.0.push(format!("{}: {e}", case.name)),
        }
    }
    let to_decode: Vec<Value> = ours.iter().map(|f| frames_to_json(f)).collect();
    for (case, decoded) in exact
        .iter()
        .zip(run_oracle("decode", &to_decode, exact.len()))
    {
        failures.check(decoded.get("error").is_none(), || {
            format!("{}: pydronecan rejects our FD frames: {decoded}", case.name)
        });
    }
    failures.assert_none(exact.len());
}
