//! Our bus through the DroneCAN ecosystem's tools, on one lockstep hover (`scenarios/
//! hover.toml`, recorded):
//!
//! - pydronecan, a peer implementation, listening meanwhile decodes every transfer (our vendor
//!   type from `protocol/dsdl`) and lists both our nodes by the names they give in answer to
//!   GetNodeInfo, as the DroneCAN GUI Tool's node list does (`scripts/dronecan_survey.py`);
//! - the run's `candump -L` log (`can.log`), read by our reader, replays into a vehicle of its
//!   own (`tauflow-can replay`), which answers every recorded IMU sample;
//! - the bench's simulated bus (`bench/src/can_bus/`) agrees with an independent bit-by-bit
//!   count of the frames (`tests/oracle/can_bits.py`): each frame type's delivery time on an
//!   idle bus, and the hover's load from its can.log.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use bench::can_bus::arbiter::Arbiter;
use bench::can_bus::{Budget, CanBusConfig, Rates};
use nix::sys::signal::Signal;
use protocol::can::{CanFrame, candump};
use protocol::dronecan::msg::{
    EscRawCommand, EscStatus, GetNodeInfo, LockstepSync, Message, NodeStatus, RangeMeasurement,
    RawImu, Service, Timestamp,
};
use protocol::dronecan::tail::TailByte;
use protocol::dronecan::tx::Transmitter;
use protocol::dronecan::{CanId, NodeId, NodeIdentity, Priority, Transfer, TransferId};
use tests::{
    ChildGuard, binary, free_tcp_endpoint, oracle, package_dir, python, run_bounded, test_bus,
};

/// The flight both tests read: what pydronecan heard, and the run's directory.
struct Flown {
    survey: serde_json::Value,
    _dir: tempfile::TempDir,
    run: PathBuf,
}

fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(|| fly(&package_dir().join("../scenarios/hover.toml"), "hover", ""))
}

/// Flies scenario `scenario` (named `name`, with `overrides` appended to its TOML) on a bus
/// of its own, seed 1, recorded, with pydronecan listening.
fn fly(scenario: &Path, name: &str, overrides: &str) -> Flown {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus(&format!("dronecan_tools_{name}"));
    let scenario_file = dir.path().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(scenario).unwrap();
    let text = text.replacen("name = \"hover\"", &format!("name = \"{name}\""), 1);
    std::fs::write(&scenario_file, text + overrides).unwrap();
    let survey_log = dir.path().join("survey.log");
    let mut survey = ChildGuard::spawn(
        Command::new(python())
            .arg(package_dir().join("../scripts/dronecan_survey.py"))
            .args([bus.as_str(), "--json"])
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&survey_log).unwrap()),
    );
    let start = Instant::now();
    while !std::fs::read_to_string(&survey_log)
        .unwrap_or_default()
        .contains("listening")
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the survey did not start:\n{}",
            std::fs::read_to_string(&survey_log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    let out = run_bounded(
        Command::new(binary("bench"))
            .arg("run")
            .arg(&scenario_file)
            .args(["--seeds", "1"])
            .args(["--can", &bus, "--zenoh-listen", &free_tcp_endpoint()])
            .arg("--out")
            .arg(dir.path()),
        Duration::from_secs(600),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    survey.signal(Signal::SIGTERM);
    let status = survey.wait_bounded(Duration::from_secs(30));
    let mut text = String::new();
    let stdout = survey.0.stdout.take().unwrap();
    { stdout }.read_to_string(&mut text).unwrap();
    let heard: serde_json::Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "{e}: {text}\n{}",
            std::fs::read_to_string(&survey_log).unwrap_or_default()
        )
    });
    assert!(
        status.success(),
        "pydronecan could not decode some: {heard}"
    );
    let run = dir.path().join(name).join("default-seed1");
    Flown {
        survey: heard,
        _dir: dir,
        run,
    }
}

#[test]
fn pydronecan_decodes_every_transfer_of_a_flight_and_lists_our_nodes_by_name() {
    let heard = &flown().survey;
    assert_eq!(heard["errors"], 0, "{heard}");
    let names: Vec<&str> = heard["nodes"]
        .as_object()
        .unwrap()
        .values()
        .filter_map(|n| n["name"].as_str())
        .collect();
    assert_eq!(
        names,
        ["org.tauflow.vehicle", "org.tauflow.bench"],
        "{heard}"
    );
    let transfers = &heard["transfers"];
    for name in [
        "uavcan.equipment.ahrs.RawIMU",
        "uavcan.equipment.esc.RawCommand",
        "uavcan.equipment.range_sensor.Measurement",
        "uavcan.equipment.esc.Status",
        "uavcan.protocol.NodeStatus",
        "tauflow.sim.LockstepSync",
    ] {
        assert!(transfers[name].as_u64() > Some(0), "no {name}: {heard}");
    }
    // A hover of some seconds at 500 Hz: the IMU and the answers to it, one for one.
    assert!(transfers["uavcan.equipment.ahrs.RawIMU"].as_u64() > Some(2000));
    assert_eq!(
        transfers["uavcan.equipment.ahrs.RawIMU"],
        transfers["uavcan.equipment.esc.RawCommand"]
    );
    assert!(transfers["uavcan.protocol.GetNodeInfo response"].as_u64() >= Some(2));
}

/// The tail byte of a logged frame.
fn tail(line: &candump::LogLine) -> TailByte {
    TailByte::from_byte(*line.frame.data().last().unwrap())
}

/// The RawIMU transfers the bench (node 100) sent in a log: their last frames.
fn imu_samples(log: &[candump::LogLine]) -> usize {
    log.iter()
        .filter(|l| {
            let id = CanId::from_raw(l.frame.id()).unwrap();
            matches!(id, CanId::Message { type_id: RawImu::DEFAULT_ID, source, .. } if source.value() == 100)
                && tail(l).end
        })
        .count()
}

fn number_after(text: &str, key: &str) -> u64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no {key} in {text}"));
    text[at + key.len()..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number after {key} in {text}"))
}

#[test]
fn a_recorded_flight_s_can_log_replays_into_a_vehicle_that_answers_every_imu_sample() {
    let run: &Path = &flown().run;
    let text = std::fs::read_to_string(run.join("can.log")).unwrap();
    let log = candump::parse_log(&text).unwrap_or_else(|e| panic!("can.log: {e}"));
    // Both nodes' frames, in simulation time, on can0.
    assert!(
        log.iter()
            .all(|l| l.iface == "can0" && l.frame.is_extended())
    );
    assert!(log.windows(2).all(|w| w[0].t_us <= w[1].t_us));
    let samples = imu_samples(&log);
    assert!(samples > 2000, "{samples} IMU samples in can.log");
    // The transfer IDs of the IMU count on modulo 32, none missing.
    let first_ids: Vec<u8> = log
        .iter()
        .filter(|l| {
            matches!(
                CanId::from_raw(l.frame.id()).unwrap(),
                CanId::Message {
                    type_id: RawImu::DEFAULT_ID,
                    ..
                }
            ) && tail(l).start
        })
        .map(|l| tail(l).transfer_id.value())
        .collect();
    assert!(first_ids.windows(2).all(|w| w[1] == (w[0] + 1) % 32));

    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus("dronecan_tools_replay");
    let vehicle_log = dir.path().join("vehicle.log");
    let mut vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--link", "off"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&vehicle_log).unwrap()),
    );
    let out = run_bounded(
        Command::new(binary("tauflow-can"))
            .arg("replay")
            .arg(run.join("can.log"))
            .arg(&bus)
            .args([
                "--source",
                "100",
                "--speed",
                "4",
                "--wait-for",
                "10",
                "--json",
            ]),
        Duration::from_secs(300),
    );
    vehicle.signal(Signal::SIGTERM);
    vehicle.wait_bounded(Duration::from_secs(30));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let replay: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let vehicle_text = std::fs::read_to_string(&vehicle_log).unwrap();
    // Every recorded sample reached the vehicle and was taken ...
    assert_eq!(
        number_after(&vehicle_text, "imu="),
        samples as u64,
        "{vehicle_text}"
    );
    assert_eq!(number_after(&vehicle_text, "imu_rejected="), 0);
    assert_eq!(number_after(&vehicle_text, "undecodable="), 0);
    // ... and answered (one more command: the vehicle's last, motors off, as it stops, or
    // the watchdog's once the replay is over).
    let commands = replay["transfers_heard"]["10"]["uavcan.equipment.esc.RawCommand"]
        .as_u64()
        .unwrap_or(0);
    assert!(
        (samples as u64..=samples as u64 + 2).contains(&commands),
        "{commands} commands for {samples} samples: {replay}"
    );
}

/// What `tests/oracle/can_bits.py` counts of one frame.
#[derive(Debug, Clone, Copy)]
struct Counted {
    stuff: u64,
    to_end_of_frame: u64,
    with_intermission: u64,
    /// Of them, the bits at the data bitrate (CAN FD).
    data_phase: u64,
}

impl Counted {
    /// The time the frame holds the bus, intermission included, s.
    fn busy_s(&self, bitrate_bps: f64, data_bitrate_bps: f64) -> f64 {
        (self.with_intermission - self.data_phase) as f64 / bitrate_bps
            + self.data_phase as f64 / data_bitrate_bps
    }
}

/// What `tests/oracle/can_bits.py` counts of each of `frames` (`candump -L` lines).
fn counted_bit_by_bit(frames: impl Iterator<Item = String>) -> Vec<Counted> {
    let mut child = Command::new(python())
        .arg(oracle("can_bits.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let lines: Vec<String> = frames.collect();
    let writer = std::thread::spawn(move || {
        use std::io::Write;
        for line in lines {
            writeln!(stdin, "{line}").unwrap();
        }
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let n = |k: &str| v[k].as_u64().unwrap();
            Counted {
                stuff: n("stuff"),
                to_end_of_frame: n("to_end_of_frame"),
                with_intermission: n("with_intermission"),
                data_phase: n("data_phase"),
            }
        })
        .collect()
}

fn log_line(frame: CanFrame) -> String {
    candump::LogLine {
        t_us: 0,
        iface: "can0".into(),
        frame,
    }
    .to_line()
}

/// One frame of each type our nodes send, in classic frames or in CAN FD ones (`fd`).
fn one_of_each_type(fd: bool) -> Vec<(&'static str, CanFrame)> {
    let node = |id| NodeId::new(id).unwrap();
    let mut bench = Transmitter::new(node(100)).with_fd(fd);
    let mut vehicle = Transmitter::new(node(10)).with_fd(fd);
    let imu = RawImu {
        timestamp: Timestamp { usec: 123_456_789 },
        integration_interval: 0.002,
        rate_gyro_latest: [0.01, -0.02, 0.003],
        rate_gyro_integral: [2e-5, -4e-5, 6e-6],
        accelerometer_latest: [0.1, -0.05, -9.81],
        accelerometer_integral: [2e-4, -1e-4, -0.01962],
        covariance: vec![],
    };
    let range = RangeMeasurement {
        range: 1.0,
        ..Default::default()
    };
    let status = EscStatus {
        rpm: 6000,
        voltage: 12.4,
        ..Default::default()
    };
    let request = Transfer {
        can_id: CanId::Service {
            priority: Priority::LOWEST,
            type_id: GetNodeInfo::DEFAULT_ID,
            request: true,
            destination: node(100),
            source: node(125),
        },
        transfer_id: TransferId::new(3),
        payload: Vec::new(),
        fd,
    };
    let info = NodeIdentity::tauflow("bench", "0.1.0", node(100))
        .response(NodeStatus::default())
        .to_payload_in(fd)
        .unwrap();
    let kinds: Vec<(&str, Vec<CanFrame>)> = vec![
        ("RawIMU", bench.message(Priority::HIGH, &imu).unwrap()),
        (
            "Measurement",
            bench.message(Priority::MEDIUM, &range).unwrap(),
        ),
        (
            "esc.Status",
            bench.message(Priority::MEDIUM, &status).unwrap(),
        ),
        (
            "NodeStatus",
            bench
                .message(Priority::LOWEST, &NodeStatus::default())
                .unwrap(),
        ),
        (
            "RawCommand",
            vehicle
                .message(
                    Priority::HIGH,
                    &EscRawCommand {
                        cmd: vec![0, 8191, 100, 4000],
                    },
                )
                .unwrap(),
        ),
        (
            "LockstepSync",
            vehicle
                .message(Priority::HIGH, &LockstepSync { link_sent: 1234 })
                .unwrap(),
        ),
        (
            "GetNodeInfo response",
            bench
                .response(&request, GetNodeInfo::SIGNATURE, info)
                .unwrap()
                .unwrap(),
        ),
    ];
    kinds
        .into_iter()
        .flat_map(|(name, frames)| frames.into_iter().map(move |f| (name, f)))
        .collect()
}

/// Each frame type, classic at 1 Mbit/s and 125 kbit/s, and CAN FD at 1 / 5 Mbit/s and
/// 500 k / 2 Mbit/s, alone on an idle bus: the bus model delivers it when its last bit, as
/// the oracle counts them, has crossed, and takes the next frame after its intermission.
#[test]
fn each_frame_type_crosses_an_idle_bus_in_the_time_its_bits_take() {
    let ps = |bitrate_bps: u64| 1_000_000_000_000 / bitrate_bps;
    for fd in [false, true] {
        let frames = one_of_each_type(fd);
        assert!(frames.iter().all(|(_, f)| f.is_fd() == fd));
        let counted = counted_bit_by_bit(frames.iter().map(|(_, f)| log_line(*f)));
        assert_eq!(counted.len(), frames.len());
        let rates: &[(u64, u64)] = if fd {
            &[(1_000_000, 5_000_000), (500_000, 2_000_000)]
        } else {
            &[(1_000_000, 1_000_000), (125_000, 125_000)]
        };
        let (mut stuffed, mut data_phase) = (0, 0);
        for ((name, frame), c) in frames.iter().zip(counted) {
            for &(bitrate, data_bitrate) in rates {
                // Alone on an idle bus from 0, then a second frame queued at once.
                let mut bus = Arbiter::new(bitrate)
                    .unwrap()
                    .with_data_bitrate(data_bitrate)
                    .unwrap();
                bus.enqueue(1, *frame, 0);
                bus.enqueue(1, *frame, 0);
                let first = bus.carry_next().unwrap();
                let second = bus.carry_next().unwrap();
                let time = |bits: u64| {
                    (bits - c.data_phase) * ps(bitrate) + c.data_phase * ps(data_bitrate)
                };
                assert_eq!(
                    first.delivered_ps,
                    time(c.to_end_of_frame),
                    "{name} {frame} at {bitrate}/{data_bitrate}"
                );
                assert_eq!(
                    second.start_ps,
                    time(c.with_intermission),
                    "{name} {frame} at {bitrate}/{data_bitrate}"
                );
                assert_eq!(u64::from(first.bits.stuff), c.stuff, "{name} {frame}");
                assert_eq!(
                    u64::from(first.bits.data_phase),
                    c.data_phase,
                    "{name} {frame}"
                );
            }
            stuffed += c.stuff;
            data_phase += c.data_phase;
        }
        assert!(
            stuffed > 0,
            "no frame was stuffed: the comparison tested nothing"
        );
        assert_eq!(data_phase > 0, fd, "bits at the data bitrate");
    }
}

#[test]
fn the_hover_s_bus_load_is_its_frames_bits_counted_one_by_one() {
    let run: &Path = &flown().run;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let bus = &summary["can_bus"];
    let text = std::fs::read_to_string(run.join("can.log")).unwrap();
    let counted = counted_bit_by_bit(text.lines().map(str::to_owned));
    let duration_s = summary["sim_time_s"].as_f64().unwrap();
    let bitrate = bus["bitrate_bps"].as_f64().unwrap();
    let busy_s: f64 = counted.iter().map(|c| c.busy_s(bitrate, bitrate)).sum();
    let by_hand = busy_s / duration_s;
    let load = bus["load"].as_f64().unwrap();
    assert!(
        (load - by_hand).abs() <= 0.02 * by_hand,
        "the bench says {load:.4}, the frames' bits {by_hand:.4}"
    );
    // 500 Hz of RawIMU on 1 Mbit/s: about half the bus, the whole a little more.
    let imu = bus["by_type"]["uavcan.equipment.ahrs.RawIMU"]["load"]
        .as_f64()
        .unwrap();
    assert!((0.45..0.55).contains(&imu), "{bus}");
    assert!((0.55..0.7).contains(&load), "{bus}");
    assert_eq!(bus["late_answers"], 0, "{bus}");
    // Every answer crossed the bus within the 2 ms period.
    assert!(
        bus["command_latency_us"]["max"].as_f64().unwrap() < 2000.0,
        "{bus}"
    );
}

/// The same hover with the IMU at 1 kHz, which a classic 1 Mbit/s bus cannot carry, on a CAN
/// FD bus at 1 / 5 Mbit/s: the bench sends DroneCAN FD, the vehicle answers in kind, the
/// flight passes, its load is what the budget states, and pydronecan decodes every transfer.
#[test]
fn a_1_khz_hover_flies_on_can_fd_with_the_load_its_budget_states() {
    let overrides = "\n[imu]\nrate_hz = 1000.0\n\n[can_bus]\ndata_bitrate_bps = 5000000\n";
    let flown = fly(
        &package_dir().join("../scenarios/hover.toml"),
        "hover_fd",
        overrides,
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(flown.run.join("summary.json")).unwrap())
            .unwrap();
    let score: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(flown.run.join("score.json")).unwrap())
            .unwrap();
    assert_eq!(score["failures"], serde_json::json!([]), "{score}");
    let bus = &summary["can_bus"];
    assert_eq!(bus["data_bitrate_bps"], 5_000_000, "{bus}");
    let budget = Budget::of(
        Rates {
            imu_hz: 1000.0,
            range_hz: 50.0,
            esc_status_hz: 10.0,
            lockstep_sync_hz: 50.0,
        },
        CanBusConfig {
            data_bitrate_bps: Some(5_000_000),
            ..Default::default()
        },
    );
    let load = bus["load"].as_f64().unwrap();
    assert!(
        (budget.nominal_load..budget.worst_load).contains(&load),
        "load {load} outside the budget's {} to {}: {}",
        budget.nominal_load,
        budget.worst_load,
        budget.figures()
    );
    assert_eq!(bus["late_answers"], 0, "{bus}");
    assert!(
        bus["command_latency_us"]["max"].as_f64().unwrap() < 1000.0,
        "{bus}"
    );
    // The load is the log's frames' bits, counted one by one, each phase at its bitrate.
    let text = std::fs::read_to_string(flown.run.join("can.log")).unwrap();
    let counted = counted_bit_by_bit(text.lines().map(str::to_owned));
    let busy_s: f64 = counted.iter().map(|c| c.busy_s(1e6, 5e6)).sum();
    let by_hand = busy_s / summary["sim_time_s"].as_f64().unwrap();
    assert!(
        (load - by_hand).abs() <= 0.02 * by_hand,
        "the bench says {load:.4}, the frames' bits {by_hand:.4}"
    );
    // Every frame of the run's log a CAN FD frame, each RawIMU in one.
    let log =
        candump::parse_log(&std::fs::read_to_string(flown.run.join("can.log")).unwrap()).unwrap();
    // (The vehicle's heartbeats before the first sample, and pydronecan's frames, are classic:
    // an FD bus carries both.)
    let from = |node: u8, l: &&candump::LogLine| {
        CanId::from_raw(l.frame.id())
            .ok()
            .and_then(|id| id.source())
            .is_some_and(|s| s.value() == node)
    };
    assert!(
        log.iter().filter(|l| from(100, l)).all(|l| l.frame.is_fd()),
        "the bench sent classic frames on the FD bus"
    );
    let is_command = |l: &&candump::LogLine| {
        matches!(
            CanId::from_raw(l.frame.id()),
            Ok(CanId::Message {
                type_id: EscRawCommand::DEFAULT_ID,
                ..
            })
        )
    };
    assert!(
        log.iter()
            .filter(|l| from(10, l) && is_command(l))
            .all(|l| l.frame.is_fd()),
        "the vehicle answered in classic frames"
    );
    let samples = imu_samples(&log);
    let imu_frames = log
        .iter()
        .filter(|l| {
            matches!(
                CanId::from_raw(l.frame.id()),
                Ok(CanId::Message {
                    type_id: RawImu::DEFAULT_ID,
                    ..
                })
            )
        })
        .count();
    assert_eq!(imu_frames, samples);
    assert_eq!(
        bus["by_type"]["uavcan.equipment.ahrs.RawIMU"]["frames"],
        samples as u64
    );
    // pydronecan decodes the FD transfers too, and knows both nodes.
    let heard = &flown.survey;
    assert_eq!(heard["errors"], 0, "{heard}");
    assert_eq!(
        heard["transfers"]["uavcan.equipment.ahrs.RawIMU"],
        heard["transfers"]["uavcan.equipment.esc.RawCommand"]
    );
    assert_eq!(
        heard["nodes"].as_object().map(|n| n.len()),
        Some(2),
        "{heard}"
    );
}
