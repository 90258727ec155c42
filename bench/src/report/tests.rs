//! The report of a small synthetic run, written as a recording and read back.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use protocol::SimTime;
use protocol::link::bench::{FrameTruth, LinkFate, VehicleTruth};
use protocol::link::camera_frame::CameraId;
use protocol::link::codec::encode_json;
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Alarms, Guidance, NavState};
use protocol::link::recording::{ChannelId, Format, RecordingWriter};
use schemars::JsonSchema;
use serde::Serialize;

use super::*;
use crate::camera::{AxisBox, World};
use crate::can_bus::timing::LoadSecond;

fn us(t: u64) -> SimTime {
    SimTime::from_micros(t)
}

/// The box ahead: its near face at x = 5 m.
const BOX_X_M: f64 = 5.0;
/// The vehicle's speed forward, m/s.
const SPEED_M_S: f64 = 0.5;
/// The run's length, µs (the last truth at 5.998 s).
const END_US: u64 = 6_000_000;

/// A recording being written, a channel per key.
struct Run {
    writer: RecordingWriter<BufWriter<File>>,
    channels: HashMap<&'static str, ChannelId>,
}

impl Run {
    fn create(path: &Path) -> Self {
        Self {
            writer: RecordingWriter::create(path).unwrap(),
            channels: HashMap::new(),
        }
    }

    /// Writes `message` on `key`, delivered at its stamp `t_us`.
    fn put<T: Serialize + JsonSchema>(&mut self, key: &'static str, t_us: u64, message: &T) {
        let channel = match self.channels.get(key) {
            Some(&channel) => channel,
            None => {
                let channel = self.writer.channel(key, &Format::json::<T>()).unwrap();
                self.channels.insert(key, channel);
                channel
            }
        };
        let bytes = encode_json(message).unwrap();
        self.writer
            .write(channel, us(t_us), us(t_us), &bytes)
            .unwrap();
    }
}

/// Writes the recording of a run at `path`: the vehicle flies forward at 0.5 m/s, 1 m up,
/// toward a box 5 m ahead; hover until 1 s, frontal until S_o at 4 s, then lateral.
/// `cameras: false` leaves out everything of the cameras and the ground station (a
/// `--no-cameras` run). Also channels the report does not use.
fn write_run(path: &Path, cameras: bool) {
    let mut run = Run::create(path);
    let world = World {
        boxes: vec![AxisBox::new(
            [BOX_X_M, -0.5, -2.0],
            [BOX_X_M + 0.5, 0.5, 0.0],
        )],
        ..World::default()
    };
    run.put(channel::WORLD, 0, &world);
    for k in 0..END_US / 2000 {
        let t_us = k * 2000;
        let x_m = SPEED_M_S * t_us as f64 * 1e-6;
        let truth = VehicleTruth {
            t_us: us(t_us),
            position_m: [x_m, 0.0, -1.0],
            velocity_m_s: [SPEED_M_S, 0.0, 0.0],
            attitude_rad: [0.0; 3],
            body_rates_rad_s: [0.0; 3],
            esc_commands: [0; 4],
        };
        run.put(channel::TRUTH_STATE, t_us, &truth);
        if cameras && k % 17 == 0 {
            write_capture(&mut run, (k / 17) as u32, t_us, x_m);
        }
    }
    if cameras {
        // The bus: 60 % loaded each second, 50 % of it the IMU.
        for second in 0..6 {
            let load = LoadSecond {
                t_us: second * 1_000_000,
                load: 0.6,
                by_type: [
                    ("uavcan.equipment.ahrs.RawIMU".to_owned(), 0.5),
                    ("uavcan.protocol.NodeStatus".to_owned(), 0.1),
                ]
                .into(),
            };
            run.put(channel::CAN_LOAD, second * 1_000_000, &load);
        }
        let transitions = [
            (1_002_000, NavState::Hover, NavState::Frontal, "Start"),
            (
                4_002_000,
                NavState::Frontal,
                NavState::Lateral,
                "ObstacleAhead",
            ),
        ];
        for (t_us, from, to, cause) in transitions {
            let transition = NavTransition {
                t_us: us(t_us),
                from,
                to,
                cause: cause.into(),
            };
            run.put(channel::TRANSITION, t_us, &transition);
        }
    }
    // Downlink: ten delivered after 10, 20, ..., 100 ms, one lost, one lost in a burst.
    // Uplink: three after 5 ms, one dropped on a full queue.
    let fates = (1..=10)
        .map(|k| fate(k * 100_000, true, Some(k * 10_000), None))
        .chain([
            fate(1_050_000, true, None, Some("loss")),
            fate(2_050_000, true, None, Some("burst")),
            fate(100_000, false, Some(5000), None),
            fate(200_000, false, Some(5000), None),
            fate(300_000, false, Some(5000), None),
            fate(400_000, false, None, Some("queue_full")),
        ]);
    for fate in fates {
        run.put(channel::LINK_FATE, fate.t_sent_us.as_micros(), &fate);
    }
    // Channels the report does not read, one of them not JSON.
    run.put(
        "gcs/rx/telemetry",
        10_000,
        &serde_json::json!({"t_us": 10_000}),
    );
    let frame = run
        .writer
        .channel("gcs/rx/camera/down", &Format::camera_frame())
        .unwrap();
    run.writer
        .write(frame, us(20_000), us(20_000), b"not a frame")
        .unwrap();
    run.writer.finish().unwrap();
}

/// A capture at `t_us` with the vehicle at `x_m`: its truth, the guidance of both cameras
/// and their diagnostics.
fn write_capture(run: &mut Run, seq: u32, t_us: u64, x_m: f64) {
    let eta_per_s = SPEED_M_S / (BOX_X_M - x_m);
    let frame = FrameTruth {
        seq,
        capture_us: us(t_us),
        body_velocity_m_s: [SPEED_M_S, 0.0, 0.0],
        body_rates_rad_s: [0.0; 3],
        depth_down_m: Some(1.0),
        depth_front_m: Some(BOX_X_M - x_m),
        frontal_distance_m: Some(BOX_X_M - x_m),
        nearest_obstacle_m: Some(BOX_X_M - x_m),
        flow_down_px_s: Some([-80.0, 0.0]),
        divergence_down_per_s: Some(0.0),
        eta_per_s: Some(eta_per_s),
    };
    run.put(channel::TRUTH_FRAME, t_us, &frame);
    let sent_us = t_us + 2000;
    let state = match sent_us {
        ..1_002_000 => NavState::Hover,
        1_002_000..4_002_000 => NavState::Frontal,
        _ => NavState::Lateral,
    };
    for camera in [CameraId::Front, CameraId::Down] {
        let guidance = Guidance {
            t_us: us(sent_us),
            camera,
            frame_seq: seq,
            capture_us: us(t_us),
            staleness_us: 0,
            state,
            flow_x_px_s: Some(-78.0),
            flow_y_px_s: Some(0.5),
            flow_ref_x_px_s: if state == NavState::Frontal {
                -80.0
            } else {
                0.0
            },
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: Some(0.0),
            eta_per_s: Some(eta_per_s * 1.02),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Alarms {
                s_o: (4_002_000..4_500_000).contains(&sent_us),
                ..Alarms::default()
            },
        };
        run.put(channel::GUIDANCE, sent_us, &guidance);
        let diagnostics = FrameDiagnostics {
            t_us: us(sent_us),
            camera,
            frame_seq: seq,
            capture_us: us(t_us),
            width: 160,
            height: 120,
            points_px: vec![[10.0, 10.0]],
            flow_px_s: vec![[1.0, 0.0]],
            eta_per_s: Some(eta_per_s),
            eta_threshold_per_s: 0.25,
            foe_px: None,
            front: None,
        };
        let key = match camera {
            CameraId::Front => channel::DIAG_FRONT,
            CameraId::Down => channel::DIAG_DOWN,
        };
        run.put(key, sent_us, &diagnostics);
    }
}

fn fate(t_us: u64, downlink: bool, latency_us: Option<u64>, dropped: Option<&str>) -> LinkFate {
    LinkFate {
        t_sent_us: us(t_us),
        topic: if downlink { "telemetry" } else { "guidance" }.into(),
        downlink,
        bytes: 200,
        deliver_at_us: latency_us.map(|l| us(t_us + l)),
        dropped: dropped.map(str::to_owned),
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn a_run_gives_its_report_plots_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("run.mcap");
    write_run(&recording, true);
    let out = dir.path().join("report");
    let paths = write_report(&recording, &out).unwrap();
    assert_eq!(paths.markdown, out.join("report.md"));
    let names: Vec<String> = paths
        .plots
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "trajectory.svg",
            "flow.svg",
            "eta.svg",
            "states.svg",
            "link.svg",
            "can.svg"
        ]
    );
    let md = read(&paths.markdown);
    assert!(
        md.contains("Load 60.0 % on average, 60.0 % in the busiest second."),
        "{md}"
    );
    assert!(
        md.contains("| uavcan.equipment.ahrs.RawIMU | 50.00 |"),
        "{md}"
    );
    let can = read(&out.join("can.svg"));
    for text in ["<polyline", "CAN bus load", "capacity of the bus"] {
        assert!(can.contains(text), "can.svg lacks {text}");
    }

    let md = read(&paths.markdown);
    assert!(
        md.contains("States visited: Hover → Frontal → Lateral."),
        "{md}"
    );
    assert!(md.contains("| 1.002 | Hover | Frontal | Start |"), "{md}");
    assert!(
        md.contains("| 4.002 | Frontal | Lateral | ObstacleAhead |"),
        "{md}"
    );
    // The last truth at 5.998 s, at x = 2.999 m: 2.001 m from the box's face.
    assert!(md.contains("**2.001 m** from box 0 at 5.998 s"), "{md}");
    assert!(
        md.contains("ε_obs, the threshold of S_o (eq. 20): 0.250 1/s."),
        "{md}"
    );
    assert!(
        md.contains("| 12 | 10 | 2 (16.7 %) | burst 1, loss 1 | 55.0 | 50.0 | 100.0 | 100.0 |"),
        "{md}"
    );
    assert!(
        md.contains("| 4 | 3 | 1 (25.0 %) | queue_full 1 | 5.0 | 5.0 | 5.0 | 5.0 |"),
        "{md}"
    );
    for name in &names {
        assert!(md.contains(&format!("![{name}]({name})")), "{md}");
    }
    assert!(!md.contains("Left out"), "{md}");

    let svg = |name: &str| read(&out.join(name));
    let trajectory = svg("trajectory.svg");
    for text in [
        "<polyline",
        "<rect",
        "Frontal",
        "Lateral",
        "obstacle",
        "start",
        "x, forward (m)",
    ] {
        assert!(trajectory.contains(text), "trajectory.svg lacks {text}");
    }
    let flow = svg("flow.svg");
    for text in [
        "<polyline",
        "Fig. 5",
        "measured Ṽ_OFx",
        "set point V̄_OFx ref",
        "true −f·V_X/Z",
    ] {
        assert!(flow.contains(text), "flow.svg lacks {text}");
    }
    let eta = svg("eta.svg");
    for text in [
        "<polyline",
        "Fig. 6",
        "measured η",
        "true η",
        "ε_obs",
        "simulation time (s)",
    ] {
        assert!(eta.contains(text), "eta.svg lacks {text}");
    }
    let states = svg("states.svg");
    for text in ["Hover", "DeadEnd", "S_o", "S4", "<rect"] {
        assert!(states.contains(text), "states.svg lacks {text}");
    }
    let link = svg("link.svg");
    for text in ["downlink", "uplink", "latency (ms)", "<circle"] {
        assert!(link.contains(text), "link.svg lacks {text}");
    }

    let json: serde_json::Value = serde_json::from_str(&read(&paths.json)).unwrap();
    assert!(
        (json["duration_s"].as_f64().unwrap() - 5.998).abs() < 1e-9,
        "{json}"
    );
    let down = &json["link"]["downlink"];
    assert_eq!(
        (
            down["sent"].as_u64(),
            down["delivered"].as_u64(),
            down["lost"].as_u64()
        ),
        (Some(12), Some(10), Some(2))
    );
    assert_eq!(
        down["lost_by_cause"],
        serde_json::json!({"loss": 1, "burst": 1})
    );
    let latency = &down["latency"];
    for (field, value) in [
        ("mean_ms", 55.0),
        ("p50_ms", 50.0),
        ("p99_ms", 100.0),
        ("max_ms", 100.0),
    ] {
        assert!(
            (latency[field].as_f64().unwrap() - value).abs() < 1e-6,
            "{field}: {latency}"
        );
    }
    assert_eq!(
        json["link"]["uplink"]["lost_by_cause"],
        serde_json::json!({"queue_full": 1})
    );
    let states: Vec<&str> = json["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["state"].as_str().unwrap())
        .collect();
    assert_eq!(states, ["hover", "frontal", "lateral"]);
    assert_eq!(json["transitions"][1]["cause"], "ObstacleAhead");
    let closest = &json["closest_obstacle"];
    assert!(
        (closest["distance_m"].as_f64().unwrap() - 2.001).abs() < 1e-9,
        "{closest}"
    );
    assert_eq!(json["eta_threshold_per_s"], 0.25);
    assert_eq!(json["left_out"], serde_json::json!([]));
}

#[test]
fn a_run_without_cameras_leaves_their_plots_out_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("run.mcap");
    write_run(&recording, false);
    let paths = write_report(&recording, dir.path()).unwrap();
    let names: Vec<&str> = paths
        .plots
        .iter()
        .map(|p| p.file_name().unwrap().to_str().unwrap())
        .collect();
    assert_eq!(names, ["trajectory.svg", "link.svg"]);
    assert!(!dir.path().join("flow.svg").exists());
    let md = read(&paths.markdown);
    assert!(md.contains("No guidance in the recording"), "{md}");
    assert!(
        md.contains("- `flow.svg`: no flow from `cam_d` in the guidance"),
        "{md}"
    );
    assert!(md.contains("- `eta.svg`: no η from `cam_f`"), "{md}");
    assert!(md.contains("- `states.svg`: no guidance"), "{md}");
    assert!(md.contains("**2.001 m**"), "{md}");
    let json: serde_json::Value = serde_json::from_str(&read(&paths.json)).unwrap();
    assert_eq!(json["left_out"].as_array().unwrap().len(), 4);
    assert!(md.contains("- `can.svg`: no CAN load"), "{md}");
    assert!(md.contains("The ideal bus"), "{md}");
    assert_eq!(json["eta_threshold_per_s"], serde_json::Value::Null);
}

#[test]
fn a_missing_or_truncated_recording_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.mcap");
    let e = write_report(&missing, dir.path()).unwrap_err();
    assert!(matches!(e, ReportError::Recording { .. }), "{e:?}");
    assert!(e.to_string().contains(&*missing.to_string_lossy()), "{e}");

    let recording = dir.path().join("run.mcap");
    write_run(&recording, true);
    let bytes = std::fs::read(&recording).unwrap();
    let truncated = dir.path().join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = write_report(&truncated, dir.path()).unwrap_err();
    let text = e.to_string();
    assert!(text.contains(&*truncated.to_string_lossy()), "{text}");
    assert!(text.contains("truncated"), "{text}");
    assert!(!dir.path().join("report.md").exists());
}

#[test]
fn a_bad_message_names_its_channel() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("run.mcap");
    let mut w = RecordingWriter::create(&recording).unwrap();
    let fates = w
        .channel(channel::LINK_FATE, &Format::json::<LinkFate>())
        .unwrap();
    w.write(fates, us(1_500_000), us(1_500_000), br#"{"t_sent_us": 1}"#)
        .unwrap();
    w.finish().unwrap();
    let e = write_report(&recording, dir.path()).unwrap_err();
    assert!(matches!(e, ReportError::Decode { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("channel `bench/link/fate` at 1.500000 s"),
        "{e}"
    );
}

#[test]
fn the_default_directory_is_the_recordings() {
    assert_eq!(
        default_out_dir(Path::new("runs/a/run.mcap")),
        Path::new("runs/a")
    );
    assert_eq!(default_out_dir(Path::new("run.mcap")), Path::new("."));
}
