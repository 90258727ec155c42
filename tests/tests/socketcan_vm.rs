//! Real SocketCAN: the bench and the vehicle take off and hover over `socketcan:vcan0` in a
//! VM, twice: on a classic bus (vcan0's MTU 16) and on a CAN FD bus (MTU 72, the bench's
//! `[can_bus] data_bitrate_bps` set, every RawIMU in one FD frame), with `candump` recording
//! the bus. Each capture, read by our `candump -L` reader, reassembled and decoded here,
//! carries the same transfers as the mcast bus does for the same seed and bus. Before them, a
//! CAN FD bench on the classic vcan0 is refused with a message that says how to make it FD. The VM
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
/// The whole VM run, boot and both hovers included, is killed after this.
const VM_LIMIT: Duration = Duration::from_secs(200);
/// The vehicle's IMU watchdog, 0.5 s of wall time by default, made longer in both runs: a
/// loaded host can stall the guest that long, and after the bench's last sample the vehicle
/// must stay silent until it is stopped (what it sent then would be on vcan0 only).
const VEHICLE_CONFIG: &str = "[failsafe]\nimu_timeout_s = 30.0\n";

/// The two buses the hover flies on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Bus {
    /// Classic CAN at 1 Mbit/s, the bench's default.
    Classic,
    /// CAN FD at 1 / 5 Mbit/s.
    Fd,
}

impl Bus {
    /// The name of its files, in the guest script and the test's directory.
    fn name(self) -> &'static str {
        match self {
            Bus::Classic => "classic",
            Bus::Fd => "fd",
        }
    }

    /// vcan0's MTU for this bus.
    fn mtu(self) -> u32 {
        match self {
            Bus::Classic => 16,
            Bus::Fd => 72,
        }
    }

    /// The bench's configuration (`--config`) for this bus.
    fn bench_config(self) -> &'static str {
        match self {
            Bus::Classic => "",
            Bus::Fd => "[can_bus]\ndata_bitrate_bps = 5000000\n",
        }
    }
}

/// The configuration files both runs of a hover use.
struct Configs {
    vehicle: std::path::PathBuf,
    classic: std::path::PathBuf,
    fd: std::path::PathBuf,
}

impl Configs {
    fn write(dir: &Path) -> Self {
        let configs = Self {
            vehicle: dir.join("vehicle.toml"),
            classic: dir.join("bench-classic.toml"),
            fd: dir.join("bench-fd.toml"),
        };
        std::fs::write(&configs.vehicle, VEHICLE_CONFIG).unwrap();
        for bus in [Bus::Classic, Bus::Fd] {
            std::fs::write(configs.bench(bus), bus.bench_config()).unwrap();
        }
        configs
    }

    fn bench(&self, bus: Bus) -> &Path {
        match bus {
            Bus::Classic => &self.classic,
            Bus::Fd => &self.fd,
        }
    }
}

/// The vehicle's and the bench's command lines for a hover on `can` over `bus`, the same in
/// both runs; generous lockstep timeouts, for the guest.
fn hover(can: &str, bus: Bus, configs: &Configs) -> (Vec<String>, Vec<String>) {
    let vehicle = [
        binary("vehicle").display().to_string(),
        "--can".into(),
        can.into(),
        "--config".into(),
        configs.vehicle.display().to_string(),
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
        can.into(),
        "--config".into(),
        configs.bench(bus).display().to_string(),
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
/// simulation time (µs), from the `candump -L` log of its recording.
fn mcast_frames(dir: &Path, bus: Bus, configs: &Configs) -> Vec<(u64, CanFrame)> {
    let (vehicle, mut bench) = hover(
        &test_bus(&format!("socketcan_vm_{}", bus.name())),
        bus,
        configs,
    );
    let recording = dir.join(format!("{}.mcap", bus.name()));
    let summary = dir.join(format!("{}.summary.json", bus.name()));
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
        "bench on mcast ({bus:?}) failed:\n{}",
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
    let log = std::fs::read_to_string(recording.with_extension("can.log")).unwrap();
    candump::parse_log(&log)
        .unwrap_or_else(|e| panic!("the bench's can.log: {e}"))
        .into_iter()
        .map(|line| (line.t_us, line.frame))
        .collect()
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

/// The guest's logs, for a failure message.
fn show_guest(dir: &Path) -> String {
    let mut shown = vec![
        show(&dir.join("console.log")),
        show(&dir.join("refused.log")),
    ];
    for bus in [Bus::Classic, Bus::Fd] {
        for what in ["bench", "vehicle"] {
            shown.push(show(&dir.join(format!("{}.{what}.log", bus.name()))));
        }
    }
    shown.join("\n")
}

/// In a VM: a CAN FD bench on the classic vcan0, which must refuse, then the hover on vcan0
/// classic and FD, each with `candump -L vcan0` running from before the vehicle starts until
/// after it is killed; returns candump's logs (classic, FD), or `None` where no VM can run.
fn vcan_captures(dir: &Path, configs: &Configs) -> Option<(String, String)> {
    let (classic_vehicle, classic_bench) = hover("socketcan:vcan0", Bus::Classic, configs);
    let (fd_vehicle, fd_bench) = hover("socketcan:vcan0", Bus::Fd, configs);
    // candump writes to the guest's RAM (a file in `dir` would cost a round trip to qemu per
    // frame, and triple the run's time), into a large socket buffer, and logs its drops. The
    // markers are standard frames, which DroneCAN never sends: once candump has logged one, it
    // has logged everything sent before it (one CPU, one queue). vcan0's MTU can change only
    // while it is down.
    let script = format!(
        r#"command -v candump cansend ip >/dev/null || {{ echo "no candump or ip: install can-utils and iproute2"; exit 1; }}
mtu() {{
    ip link set vcan0 down && ip link set vcan0 mtu "$1" && ip link set vcan0 up ||
        {{ echo "cannot set vcan0's MTU to $1"; exit 1; }}
}}
mark() {{
    for _ in $(seq 300); do
        grep -q " $1#\$" "$log" && return
        cansend vcan0 "$1#"
        sleep 0.1
    done
    echo "candump did not log the marker $1"
    exit 1
}}
# hover NAME MTU VEHICLE BENCH
hover() {{
    mtu "$2"
    log="$TMPDIR/$1.candump.log"
    candump -L -d -r 4194304 vcan0 >"$log" &
    dump=$!
    mark {START_MARKER}
    sh -c "exec $3" >"$1.vehicle.log" 2>&1 &
    vehicle=$!
    sh -c "$4" >"$1.bench.log" 2>&1
    status=$?
    kill -KILL $vehicle
    mark {END_MARKER}
    kill -INT $dump
    wait
    cp "$log" "$1.candump.log"
    [ $status = 0 ] || {{ echo "the $1 hover failed: $status"; exit $status; }}
}}
mtu {classic_mtu}
if {fd_bench_on_classic} >refused.log 2>&1; then
    echo "the bench flew CAN FD on a classic vcan0"
    exit 1
fi
grep -q "mtu 72" refused.log || {{ echo "the bench's refusal does not say how to make vcan0 FD"; exit 1; }}
hover {classic} {classic_mtu} {classic_vehicle} {classic_bench}
hover {fd} {fd_mtu} {fd_vehicle} {fd_bench}
"#,
        fd_bench_on_classic = shell_line(&fd_bench),
        classic = Bus::Classic.name(),
        fd = Bus::Fd.name(),
        classic_mtu = Bus::Classic.mtu(),
        fd_mtu = Bus::Fd.mtu(),
        classic_vehicle = shell_line(&[shell_line(&classic_vehicle)]),
        classic_bench = shell_line(&[shell_line(&classic_bench)]),
        fd_vehicle = shell_line(&[shell_line(&fd_vehicle)]),
        fd_bench = shell_line(&[shell_line(&fd_bench)]),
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
            "the VM did not finish within {VM_LIMIT:?}\n{}",
            show_guest(dir)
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
        "the run in the VM failed ({status}):\n{errors}\n{}",
        show_guest(dir)
    );
    eprintln!("VM run: {:.1} s", start.elapsed().as_secs_f64());
    let refusal = std::fs::read_to_string(dir.join("refused.log")).unwrap();
    eprintln!("the CAN FD bench on a classic vcan0: {}", refusal.trim());
    let capture = |bus: Bus| {
        std::fs::read_to_string(dir.join(format!("{}.candump.log", bus.name()))).unwrap()
    };
    Some((capture(Bus::Classic), capture(Bus::Fd)))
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
    /// In CAN FD frames.
    fd: bool,
    payload: Vec<u8>,
}

impl std::fmt::Display for Heard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let message = AnyMessage::decode_in(self.type_id, &self.payload, self.fd);
        let framing = if self.fd { "FD" } else { "classic" };
        write!(f, "priority {} {framing} {message:?}", self.priority)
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
        let message = AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd)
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
            fd: transfer.fd,
            payload: transfer.payload,
        });
    }
    assert_eq!(rx.stats().dropped_total(), 0, "{:?}", rx.stats());
    by_node
}

/// Checks one bus's capture against the mcast run's frames, transfer for transfer.
fn compare(bus: Bus, frames: &[(u64, CanFrame)], mcast_frames: &[(u64, CanFrame)]) {
    let vcan = transfers(frames);
    let mcast = transfers(mcast_frames);
    eprintln!(
        "{bus:?}: frames: {} on vcan0, {} on mcast; transfers by node: {:?} on vcan0, {:?} on mcast",
        frames.len(),
        mcast_frames.len(),
        vcan.iter().map(|(n, h)| (n, h.len())).collect::<Vec<_>>(),
        mcast.iter().map(|(n, h)| (n, h.len())).collect::<Vec<_>>(),
    );
    assert_eq!(
        vcan.keys().collect::<Vec<_>>(),
        [&VEHICLE_NODE, &BENCH_NODE],
        "{bus:?}: the nodes on vcan0"
    );
    // The whole run is in the capture: every IMU sample, and one ESC command for each, in
    // the bus's framing (the vehicle answers a CAN FD bench in kind).
    let fd = bus == Bus::Fd;
    for (node, type_id) in [(BENCH_NODE, RAW_IMU), (VEHICLE_NODE, ESC_RAW_COMMAND)] {
        let heard: Vec<&Heard> = vcan[&node]
            .iter()
            .filter(|h| h.type_id == type_id)
            .collect();
        assert_eq!(
            heard.len(),
            IMU_SAMPLES,
            "{bus:?}: node {node}, type {type_id}"
        );
        assert!(
            heard.iter().all(|h| h.fd == fd),
            "{bus:?}: node {node} sent type {type_id} in the other framing"
        );
    }
    if fd {
        // Each RawIMU (47 bytes with its transfer CRC) in one FD frame.
        let imu_frames = frames
            .iter()
            .filter(|(_, f)| {
                matches!(
                    CanId::from_raw(f.id()),
                    Ok(CanId::Message {
                        type_id: RAW_IMU,
                        ..
                    })
                )
            })
            .count();
        assert_eq!(imu_frames, IMU_SAMPLES, "RawIMU frames on the FD vcan0");
    }
    for (node, ours) in &vcan {
        let theirs = mcast.get(node).map(Vec::as_slice).unwrap_or_default();
        let first_difference =
            (0..ours.len().max(theirs.len())).find(|&i| ours.get(i) != theirs.get(i));
        if let Some(i) = first_difference {
            let show = |h: Option<&Heard>| h.map_or("nothing".to_string(), Heard::to_string);
            panic!(
                "{bus:?}: node {node}: transfer {i} differs ({} transfers on vcan0, {} on mcast)\n  vcan0: {}\n  mcast: {}",
                ours.len(),
                theirs.len(),
                show(ours.get(i)),
                show(theirs.get(i)),
            );
        }
    }
}

#[test]
fn the_candump_captures_of_hovers_on_classic_and_fd_vcan0_in_a_vm_match_the_mcast_bus() {
    let dir = tempfile::tempdir().unwrap();
    let configs = Configs::write(dir.path());
    let Some((classic, fd)) = vcan_captures(dir.path(), &configs) else {
        return;
    };
    for (bus, capture) in [(Bus::Classic, classic), (Bus::Fd, fd)] {
        let frames = parse_candump(&capture);
        let mcast = mcast_frames(dir.path(), bus, &configs);
        compare(bus, &frames, &mcast);
    }
}
