//! Real SocketCAN: the bench and the vehicle take off and hover over `socketcan:vcan0` in a
//! VM, with `candump` recording the bus, and the capture, reassembled and decoded here,
//! carries the same transfers as the mcast bus does for the same seed. The VM
//! (`scripts/vm/boot.sh`) is qemu under TCG booting Debian's kernel with its CAN modules; it
//! shares the host's root, so it runs the binaries of this build. Under `make test` (which
//! checks the VM's packages first) a VM that cannot run fails the test; under a bare
//! `cargo test` it is skipped, with the reason: no qemu, no kernel image with its modules,
//! or qemu does not start.
//!
//! In lockstep each node's traffic is a function of the seed, so the comparison is node by
//! node, transfer by transfer (data type, priority, payload), in order. Left out: the
//! vehicle's NodeStatus in mode INITIALIZATION, its announcements on the wall clock until the
//! first IMU sample (how many there are, and how many the bench hears, is a matter of timing),
//! and with them the transfer IDs, which count them.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use protocol::can::{CanFrame, candump};
use protocol::dronecan::msg::NodeStatus;
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::{AnyMessage, CanId};
use protocol::link::recording::RecordingReader;
use tests::{ChildGuard, binary, package_dir, run_bounded, test_bus};

const SEED: &str = "42";
/// Simulation time: the take-off, the climb to 1 m and the start of the hover. Under TCG a
/// lockstep second takes some 2 s of wall time on an idle 2-core machine, and several times
/// that on a loaded one.
const DURATION_S: &str = "7";
/// IMU samples in [`DURATION_S`] (500 Hz).
const IMU_SAMPLES: usize = 3500;
const BENCH_NODE: u8 = 100;
const VEHICLE_NODE: u8 = 10;
/// `uavcan.equipment.ahrs.RawIMU` and `uavcan.equipment.esc.RawCommand`.
const RAW_IMU: u16 = 1003;
const ESC_RAW_COMMAND: u16 = 1030;
/// The guest script's markers on vcan0 around the run: standard frames (candump's `001#`).
const START_MARKER: &str = "001";
const END_MARKER: &str = "7FF";
/// The whole VM run, boot included, is killed after this.
const VM_LIMIT: Duration = Duration::from_secs(100);
/// The vehicle's IMU watchdog, 0.5 s of wall time by default, made longer in both runs: a
/// loaded host can stall the guest that long, and after the bench's last sample the vehicle
/// must stay silent until it is stopped (what it sent then would be on vcan0 only).
const VEHICLE_CONFIG: &str = "[failsafe]\nimu_timeout_s = 30.0\n";

/// The vehicle's and the bench's command lines on `bus`, the same in both runs; generous
/// lockstep timeouts, for the guest.
fn hover(bus: &str, vehicle_config: &Path) -> (Vec<String>, Vec<String>) {
    let config = vehicle_config.display().to_string();
    let vehicle = [
        binary("vehicle").display().to_string(),
        "--can".into(),
        bus.into(),
        "--config".into(),
        config,
        "--link".into(),
        "off".into(),
        "--autostart".into(),
        "--autostart-at".into(),
        "0.2".into(),
        "--takeoff-altitude".into(),
        "1.0".into(),
    ];
    let bench = [
        binary("bench").display().to_string(),
        "run".into(),
        "--link".into(),
        "off".into(),
        "--can".into(),
        bus.into(),
        "--mode".into(),
        "lockstep".into(),
        "--seed".into(),
        SEED.into(),
        "--duration".into(),
        DURATION_S.into(),
        "--reply-timeout".into(),
        "30".into(),
        "--wait-for-vehicle".into(),
        "60".into(),
    ];
    (vehicle.to_vec(), bench.to_vec())
}

fn command(line: &[String]) -> Command {
    let mut command = Command::new(&line[0]);
    command.args(&line[1..]);
    command
}

/// The hover on the mcast bus: the frames the bench sent and heard, in order, with their
/// simulation time (µs), from its recording (`can/frames`).
fn mcast_frames(dir: &Path, vehicle_config: &Path) -> Vec<(u64, CanFrame)> {
    let (vehicle, mut bench) = hover(&test_bus("socketcan_vm"), vehicle_config);
    let recording = dir.join("run.mcap");
    let summary = dir.join("summary.json");
    bench.extend([
        "--record".into(),
        recording.display().to_string(),
        "--summary".into(),
        summary.display().to_string(),
    ]);
    let _vehicle = ChildGuard::spawn(
        command(&vehicle)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let out = run_bounded(&mut command(&bench), Duration::from_secs(120));
    assert!(
        out.status.success(),
        "bench on mcast failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(summary["crashed"], false, "{summary}");
    assert_eq!(summary["commands"], IMU_SAMPLES, "{summary}");
    assert!(
        summary["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["kind"] == "lift_off"),
        "the vehicle did not take off: {summary}"
    );
    let altitude_m = -summary["final_truth"]["position_m"][2].as_f64().unwrap();
    assert!(
        (altitude_m - 1.0).abs() < 0.1,
        "not hovering at 1 m at the end: {summary}"
    );

    let mut frames = Vec::new();
    for sample in RecordingReader::open(&recording).unwrap() {
        let sample = sample.unwrap();
        if sample.key == "can/frames" {
            let raw: serde_json::Value = serde_json::from_slice(&sample.data).unwrap();
            let id = raw["id"].as_u64().unwrap() as u32;
            let data: Vec<u8> = serde_json::from_value(raw["data"].clone()).unwrap();
            frames.push((
                sample.log_time().as_micros(),
                CanFrame::extended(id, &data).unwrap(),
            ));
        }
    }
    frames
}

/// `args` as one shell command line.
fn shell_line(args: &[String]) -> String {
    args.iter()
        .map(|a| format!("'{}'", a.replace('\'', r"'\''")))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What a file the guest wrote says, for a failure message.
fn show(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| format!("({e})"));
    format!("--- {}:\n{text}", path.display())
}

/// The hover on `vcan0` in a VM, with `candump -L vcan0` running from before the vehicle
/// starts until after it is killed; returns candump's log, or `None` where no VM can run.
fn vcan_capture(dir: &Path, vehicle_config: &Path) -> Option<String> {
    let (vehicle, bench) = hover("socketcan:vcan0", vehicle_config);
    let (vehicle, bench) = (shell_line(&vehicle), shell_line(&bench));
    // candump writes to the guest's RAM (a file in `dir` would cost a round trip to qemu per
    // frame, and triple the run's time), into a large socket buffer, and logs its drops. The
    // markers are standard frames, which DroneCAN never sends: once candump has logged one, it
    // has logged everything sent before it (one CPU, one queue).
    let script = format!(
        r#"command -v candump cansend >/dev/null || {{ echo "no candump: install can-utils"; exit 1; }}
log="$TMPDIR/candump.log"
mark() {{
    for _ in $(seq 300); do
        grep -q " $1#\$" "$log" && return
        cansend vcan0 "$1#"
        sleep 0.1
    done
    echo "candump did not log the marker $1"
    exit 1
}}
candump -L -d -r 4194304 vcan0 >"$log" &
dump=$!
mark {START_MARKER}
{vehicle} >vehicle.log 2>&1 &
vehicle=$!
{bench} >bench.log 2>&1
status=$?
kill -KILL $vehicle
mark {END_MARKER}
kill -INT $dump
wait
cp "$log" candump.log
exit $status
"#
    );
    std::fs::write(dir.join("guest.sh"), script).unwrap();
    let console = dir.join("console.log");
    let boot_errors = dir.join("boot.err");
    let start = Instant::now();
    let mut vm = ChildGuard::spawn(
        Command::new(package_dir().join("../scripts/vm/boot.sh"))
            .arg(dir)
            .args(["/bin/sh", "guest.sh"])
            .stdin(Stdio::null())
            .stdout(File::create(&console).unwrap())
            .stderr(File::create(&boot_errors).unwrap()),
    );
    let status = loop {
        if let Some(status) = vm.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            start.elapsed() < VM_LIMIT,
            "the VM did not finish within {VM_LIMIT:?}\n{}\n{}\n{}",
            show(&console),
            show(&dir.join("bench.log")),
            show(&dir.join("vehicle.log")),
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let errors = std::fs::read_to_string(&boot_errors).unwrap();
    if status.code() == Some(77) {
        // `make test` sets TAUFLOW_REQUIRE_VM after checking the VM's packages
        // (scripts/test-tools.sh): there, a VM that cannot run is a failure, not a skip.
        assert!(
            std::env::var_os("TAUFLOW_REQUIRE_VM").is_none(),
            "no VM could run: {}",
            errors.trim()
        );
        eprintln!("skipped: {}", errors.trim());
        return None;
    }
    let log = std::fs::read_to_string(&console).unwrap();
    assert!(
        status.success() && log.contains("tauflow-vm: status 0"),
        "the hover in the VM failed ({status}):\n{errors}\n{}\n{}\n{}",
        show(&console),
        show(&dir.join("bench.log")),
        show(&dir.join("vehicle.log")),
    );
    eprintln!("VM run: {:.1} s", start.elapsed().as_secs_f64());
    Some(std::fs::read_to_string(dir.join("candump.log")).unwrap())
}

/// The frames of a `candump -L` log between the last start marker and the first end marker,
/// with candump's time (µs), read by our reader (`protocol::can::candump`).
fn parse_candump(log: &str) -> Vec<(u64, CanFrame)> {
    let lines: Vec<&str> = log.lines().collect();
    let marker = |line: &&str, id: &str| line.ends_with(&format!(" {id}#"));
    let start = lines
        .iter()
        .rposition(|l| marker(l, START_MARKER))
        .expect("no start marker");
    let end = lines
        .iter()
        .position(|l| marker(l, END_MARKER))
        .expect("no end marker");
    lines[start + 1..end]
        .iter()
        .enumerate()
        .map(|(i, line)| {
            let parsed = candump::parse_line(line, start + 2 + i)
                .unwrap_or_else(|e| panic!("candump's log: {e}"));
            assert_eq!(parsed.iface, "vcan0", "{line}");
            assert!(parsed.frame.is_extended(), "not a DroneCAN frame: {line}");
            (parsed.t_us, parsed.frame)
        })
        .collect()
}

/// One message transfer as the comparison sees it.
#[derive(Debug, PartialEq)]
struct Heard {
    type_id: u16,
    priority: u8,
    payload: Vec<u8>,
}

impl std::fmt::Display for Heard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let message = AnyMessage::decode(self.type_id, &self.payload);
        write!(f, "priority {} {message:?}", self.priority)
    }
}

/// The message transfers in `frames`, by source node, in the order they complete, without
/// the vehicle's announcements; panics on a frame the reassembler drops or a transfer that
/// does not decode.
fn transfers(frames: &[(u64, CanFrame)]) -> BTreeMap<u8, Vec<Heard>> {
    let mut rx = Reassembler::default();
    let mut by_node: BTreeMap<u8, Vec<Heard>> = BTreeMap::new();
    for (t_us, frame) in frames {
        let RxOutcome::Complete(transfer) = rx.accept(frame, *t_us) else {
            continue;
        };
        let CanId::Message { type_id, .. } = transfer.can_id else {
            panic!("not a message transfer: {transfer:?}");
        };
        let source = transfer.can_id.source().map_or(0, |n| n.value());
        let message = AnyMessage::decode(type_id, &transfer.payload)
            .unwrap_or_else(|e| panic!("undecodable transfer {transfer:?}: {e}"))
            .unwrap_or_else(|| panic!("transfer of an unknown type: {transfer:?}"));
        if let AnyMessage::NodeStatus(status) = &message
            && source == VEHICLE_NODE
            && status.mode == NodeStatus::MODE_INITIALIZATION
        {
            continue;
        }
        by_node.entry(source).or_default().push(Heard {
            type_id,
            priority: transfer.can_id.priority().value(),
            payload: transfer.payload,
        });
    }
    assert_eq!(rx.stats().dropped_total(), 0, "{:?}", rx.stats());
    by_node
}

fn count(heard: &[Heard], type_id: u16) -> usize {
    heard.iter().filter(|h| h.type_id == type_id).count()
}

#[test]
fn the_candump_capture_of_a_hover_on_vcan0_in_a_vm_matches_the_mcast_bus() {
    let dir = tempfile::tempdir().unwrap();
    let vehicle_config = dir.path().join("vehicle.toml");
    std::fs::write(&vehicle_config, VEHICLE_CONFIG).unwrap();
    let Some(capture) = vcan_capture(dir.path(), &vehicle_config) else {
        return;
    };
    let frames = parse_candump(&capture);
    let vcan = transfers(&frames);
    let mcast_frames = mcast_frames(dir.path(), &vehicle_config);
    let mcast = transfers(&mcast_frames);
    eprintln!(
        "frames: {} on vcan0, {} on mcast; transfers by node: {:?} on vcan0, {:?} on mcast",
        frames.len(),
        mcast_frames.len(),
        vcan.iter().map(|(n, h)| (n, h.len())).collect::<Vec<_>>(),
        mcast.iter().map(|(n, h)| (n, h.len())).collect::<Vec<_>>(),
    );

    assert_eq!(
        vcan.keys().collect::<Vec<_>>(),
        [&VEHICLE_NODE, &BENCH_NODE],
        "the nodes on vcan0"
    );
    // The whole run is in the capture: every IMU sample, and one ESC command for each.
    assert_eq!(count(&vcan[&BENCH_NODE], RAW_IMU), IMU_SAMPLES);
    assert_eq!(count(&vcan[&VEHICLE_NODE], ESC_RAW_COMMAND), IMU_SAMPLES);
    for (node, ours) in &vcan {
        let theirs = mcast.get(node).map(Vec::as_slice).unwrap_or_default();
        let first_difference =
            (0..ours.len().max(theirs.len())).find(|&i| ours.get(i) != theirs.get(i));
        if let Some(i) = first_difference {
            let show = |h: Option<&Heard>| h.map_or("nothing".to_string(), Heard::to_string);
            panic!(
                "node {node}: transfer {i} differs ({} transfers on vcan0, {} on mcast)\n  vcan0: {}\n  mcast: {}",
                ours.len(),
                theirs.len(),
                show(ours.get(i)),
                show(theirs.get(i)),
            );
        }
    }
}
