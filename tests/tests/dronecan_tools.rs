//! Our bus through the DroneCAN ecosystem's tools, on one lockstep hover (`scenarios/
//! hover.toml`, recorded):
//!
//! - pydronecan, a peer implementation, listening meanwhile decodes every transfer (our vendor
//!   type from `protocol/dsdl`) and lists both our nodes by the names they give in answer to
//!   GetNodeInfo, as the DroneCAN GUI Tool's node list does (`scripts/dronecan_survey.py`);
//! - the run's `candump -L` log (`can.log`), read by our reader, replays into a vehicle of its
//!   own (`tauflow-can replay`), which answers every recorded IMU sample.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use protocol::can::candump;
use protocol::dronecan::msg::{Message, RawImu};
use protocol::dronecan::{CanId, TransferId};
use tests::{ChildGuard, binary, free_tcp_endpoint, package_dir, python, run_bounded, test_bus};

/// The flight both tests read: what pydronecan heard, and the run's directory.
struct Flown {
    survey: serde_json::Value,
    _dir: tempfile::TempDir,
    run: PathBuf,
}

fn flown() -> &'static Flown {
    static FLOWN: OnceLock<Flown> = OnceLock::new();
    FLOWN.get_or_init(fly)
}

fn fly() -> Flown {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus("dronecan_tools");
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
            .arg(package_dir().join("../scenarios/hover.toml"))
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
    let run = dir.path().join("hover").join("default-seed1");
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

/// The RawIMU transfers the bench (node 100) sent in a log: their last frames.
fn imu_samples(log: &[candump::LogLine]) -> usize {
    log.iter()
        .filter(|l| {
            let id = CanId::from_raw(l.frame.id()).unwrap();
            let tail = *l.frame.data().last().unwrap();
            matches!(id, CanId::Message { type_id: RawImu::DEFAULT_ID, source, .. } if source.value() == 100)
                && tail & 0x40 != 0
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
            let data = l.frame.data();
            matches!(
                CanId::from_raw(l.frame.id()).unwrap(),
                CanId::Message {
                    type_id: RawImu::DEFAULT_ID,
                    ..
                }
            ) && data.last().unwrap() & 0x80 != 0
        })
        .map(|l| TransferId::new(*l.frame.data().last().unwrap()).value())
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
