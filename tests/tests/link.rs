//! The three real binaries in lockstep over the emulated link: the operator's sequence, the
//! same through a degraded link, the ground station lost in flight, the kill, and the
//! determinism of a lossy, jittery run.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use protocol::link::bench::VehicleTruth;
use tests::{ChildGuard, binary, free_tcp_endpoint, test_bus};

const FULL_SEQUENCE: &str = "arm; take_off 1.0; wait hover; start; wait 2s; stop; wait disarmed";
const DEGRADED: [&str; 6] = [
    "--latency-ms",
    "150",
    "--jitter-ms",
    "30",
    "--burst-loss",
    "0.1",
];

struct Mission {
    bench_ok: bool,
    summary: serde_json::Value,
    truth_bytes: Vec<u8>,
    truth: Vec<VehicleTruth>,
    telemetry_bytes: Vec<u8>,
    gcs_status: ExitStatus,
    gcs_log: String,
    vehicle_log: String,
    bench_log: String,
}

fn file(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

/// Runs vehicle, ground station (with `script`, exiting after it) and bench (lockstep, with
/// `bench_args`) for `duration_s` of simulation time.
fn fly(
    name: &str,
    script: &str,
    duration_s: u32,
    answer_timeout_s: u32,
    bench_args: &[&str],
) -> Mission {
    fly_and(
        name,
        script,
        duration_s,
        answer_timeout_s,
        bench_args,
        false,
    )
}

/// As [`fly`]; with `kill_gcs`, the ground station runs on after its script and is killed
/// (SIGKILL) as soon as it logs that the script is done.
fn fly_and(
    name: &str,
    script: &str,
    duration_s: u32,
    answer_timeout_s: u32,
    bench_args: &[&str],
    kill_gcs: bool,
) -> Mission {
    let dir = tempfile::tempdir().unwrap();
    let endpoint = free_tcp_endpoint();
    let bus = test_bus(name);
    let log = |n: &str| std::fs::File::create(file(dir.path(), n)).unwrap();
    // The bench first: it listens on the endpoint before the others open theirs.
    let truth = file(dir.path(), "truth.jsonl");
    let summary = file(dir.path(), "summary.json");
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args(["run", "--can", &bus, "--mode", "lockstep", "--seed", "7"])
            .args(["--duration", &duration_s.to_string()])
            .args(["--answer-timeout", &answer_timeout_s.to_string()])
            .args(["--zenoh-listen", &endpoint])
            .arg("--truth")
            .arg(&truth)
            .arg("--summary")
            .arg(&summary)
            .args(bench_args)
            .stdout(Stdio::null())
            .stderr(log("bench.log")),
    );
    let mut vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--zenoh-connect", &endpoint])
            .stdout(Stdio::null())
            .stderr(log("vehicle.log")),
    );
    let mut gcs = ChildGuard::spawn(
        Command::new(binary("groundstation"))
            .args(["--no-console", "--zenoh-connect", &endpoint])
            .args(if kill_gcs {
                &[][..]
            } else {
                &["--exit-after-script"][..]
            })
            .args(["--script", script])
            .arg("--telemetry-log")
            .arg(file(dir.path(), "telemetry.jsonl"))
            .stdout(Stdio::null())
            .stderr(log("gcs.log")),
    );
    let started = Instant::now();
    let bench_status = loop {
        if let Some(status) = bench.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(400),
            "the bench hangs"
        );
        let done = std::fs::read_to_string(file(dir.path(), "gcs.log"))
            .unwrap_or_default()
            .contains("script: done");
        if kill_gcs && done {
            gcs.0.kill().unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let gcs_status = gcs.wait_or_kill(Duration::from_secs(10));
    vehicle.0.kill().unwrap();
    vehicle.0.wait().unwrap();
    let read = |n: &str| std::fs::read_to_string(file(dir.path(), n)).unwrap_or_default();
    let truth_bytes = std::fs::read(&truth).unwrap_or_default();
    Mission {
        bench_ok: bench_status.success(),
        summary: serde_json::from_slice(&std::fs::read(&summary).unwrap_or_default())
            .unwrap_or_else(|_| panic!("no summary; bench said:\n{}", read("bench.log"))),
        truth: std::str::from_utf8(&truth_bytes)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
        truth_bytes,
        telemetry_bytes: std::fs::read(file(dir.path(), "telemetry.jsonl")).unwrap_or_default(),
        gcs_status,
        gcs_log: read("gcs.log"),
        vehicle_log: read("vehicle.log"),
        bench_log: read("bench.log"),
    }
}

fn max_altitude_m(m: &Mission) -> f64 {
    m.truth
        .iter()
        .map(|s| -s.position_m[2])
        .fold(f64::MIN, f64::max)
}

fn assert_landed_and_disarmed(m: &Mission) {
    assert!(m.bench_ok, "bench failed: {}", m.summary);
    assert_eq!(m.summary["crashed"], false, "{}", m.summary);
    let last = m.truth.last().unwrap();
    assert!(
        -last.position_m[2] < 0.02,
        "not on the floor at the end: {last:?}"
    );
    assert_eq!(last.esc_commands, [0; 4], "motors still on at the end");
    assert!(
        max_altitude_m(m) > 0.9,
        "never reached the take-off altitude"
    );
    assert!(m.vehicle_log.contains("to=Disarmed"), "{}", m.vehicle_log);
}

#[test]
fn the_operators_sequence_takes_off_starts_stops_lands_and_disarms() {
    let m = fly("sequence", FULL_SEQUENCE, 16, 10, &[]);
    assert!(m.gcs_status.success(), "{}", m.gcs_log);
    assert!(m.gcs_log.contains("script: done"), "{}", m.gcs_log);
    assert_landed_and_disarmed(&m);
    for mode in [
        "to=Armed",
        "to=TakingOff",
        "to=Hovering",
        "to=Displacement",
        "to=Landing",
    ] {
        assert!(
            m.vehicle_log.contains(mode),
            "no {mode} in\n{}",
            m.vehicle_log
        );
    }
    let link = &m.summary["link"];
    assert_eq!(
        link["uplink"]["topics"]["command"]["delivered"], 4,
        "{link}"
    );
}

#[test]
fn the_sequence_survives_150_ms_latency_30_ms_jitter_and_10_percent_bursty_loss() {
    let m = fly("degraded", FULL_SEQUENCE, 22, 10, &DEGRADED);
    assert!(m.gcs_status.success(), "{}", m.gcs_log);
    assert!(m.gcs_log.contains("script: done"), "{}", m.gcs_log);
    assert_landed_and_disarmed(&m);
    let down = &m.summary["link"]["downlink"]["topics"]["telemetry"];
    let lost = down["dropped"]["burst"].as_u64().unwrap();
    let sent = down["sent"].as_u64().unwrap();
    assert!(lost > 0 && (lost as f64) < 0.2 * sent as f64, "{down}");
    let p50 = down["latency"]["p50_ms"].as_f64().unwrap();
    assert!((140.0..200.0).contains(&p50), "{down}");
}

#[test]
fn a_ground_station_killed_in_flight_makes_the_vehicle_hover_then_land() {
    // Killed (SIGKILL) once the vehicle is displacing.
    let script = "arm; take_off 1.0; wait hover; start; wait displacement";
    let m = fly_and("gcs_lost", script, 20, 10, &[], true);
    assert!(!m.gcs_status.success(), "not killed: {}", m.gcs_log);
    let hover = m
        .vehicle_log
        .find("LinkLostHover")
        .expect("no hover failsafe");
    let land = m
        .vehicle_log
        .find("LinkLostLand")
        .expect("no land failsafe");
    assert!(hover < land);
    assert_landed_and_disarmed(&m);
}

#[test]
fn kill_stops_the_motors_one_esc_delay_after_the_control_step_that_receives_it() {
    let m = fly("kill", "arm; take_off 1.0; wait hover; kill", 12, 10, &[]);
    // Killed in flight, it falls: the bench reports the crash.
    assert!(!m.bench_ok);
    assert_eq!(m.summary["crashed"], true);
    let line = m
        .vehicle_log
        .lines()
        .find(|l| l.contains("command=Kill"))
        .unwrap_or_else(|| panic!("no kill in\n{}", m.vehicle_log));
    assert!(line.contains("accepted=true"), "{line}");
    let killed = m
        .truth
        .iter()
        .position(|s| -s.position_m[2] > 0.5 && s.esc_commands == [0; 4])
        .expect("motors never cut in flight");
    // The step before still flew: the cut came with the command of the step that took the
    // kill, one IMU sample later (the ESC chain's delay, `[esc]` of the bench, default 1).
    assert!(m.truth[killed - 1].esc_commands.iter().all(|&c| c > 0));
    let mode_line = m
        .vehicle_log
        .lines()
        .find(|l| l.contains("to=Disarmed"))
        .unwrap();
    let t_s: f64 = mode_line
        .split("t=")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    const IMU_PERIOD_US: u64 = 2000;
    assert_eq!(
        m.truth[killed].t_us.as_micros(),
        (t_s * 1e6).round() as u64 + IMU_PERIOD_US,
        "{mode_line}"
    );
}

/// A link whose least delay is 60 ms each way, with a log-normal jitter on top: the bench
/// may run 60 ms ahead of the ground station's answers.
const FLOORED_LINK: &str = r#"
[link.downlink]
latency_ms = 60.0
jitter = { kind = "lognormal", median_ms = 15.0, sigma = 0.8 }
[link.uplink]
latency_ms = 60.0
jitter = { kind = "lognormal", median_ms = 15.0, sigma = 0.8 }
"#;

#[test]
fn running_ahead_of_the_ground_station_gives_the_run_of_a_serial_bench_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bench.toml");
    std::fs::write(&config, FLOORED_LINK).unwrap();
    let config = config.to_str().unwrap();
    let lossy = ["--config", config, "--loss", "0.05", "--burst-loss", "0.1"];
    let ahead = fly("lookahead_on", FULL_SEQUENCE, 22, 10, &lossy);
    let serial = fly(
        "lookahead_off",
        FULL_SEQUENCE,
        22,
        10,
        &[&lossy[..], &["--no-lookahead"]].concat(),
    );
    for m in [&ahead, &serial] {
        assert!(m.gcs_log.contains("script: done"), "{}", m.gcs_log);
        assert_landed_and_disarmed(m);
    }
    assert!(
        ahead.bench_log.contains("lookahead_ms=60"),
        "{}",
        ahead.bench_log
    );
    assert!(
        serial.bench_log.contains("lookahead_ms=0"),
        "{}",
        serial.bench_log
    );
    assert!(ahead.summary["captures"].as_u64() > Some(500));
    let ran_ahead = &ahead.summary["lookahead"];
    assert!(
        ran_ahead["held"].as_u64() > Some(100) && ran_ahead["max_ahead_ms"].as_f64() > Some(30.0),
        "{ran_ahead}"
    );
    assert_eq!(serial.summary["lookahead"]["held"], 0);
    let guidance = &ahead.summary["link"]["uplink"]["topics"]["guidance"];
    let dropped = &guidance["dropped"];
    assert!(
        dropped["loss"].as_u64() > Some(0) && dropped["burst"].as_u64() > Some(0),
        "{guidance}"
    );
    assert!(
        guidance["latency"]["min_ms"].as_f64() >= Some(60.0),
        "{guidance}"
    );
    assert_eq!(ahead.summary["link"], serial.summary["link"]);
    assert!(
        ahead.truth_bytes == serial.truth_bytes,
        "the truths differ from sample {:?}",
        ahead
            .truth
            .iter()
            .zip(&serial.truth)
            .position(|(a, b)| a != b)
    );
    assert!(ahead.telemetry_bytes.len() > 10_000, "too little telemetry");
    assert!(
        ahead.telemetry_bytes == serial.telemetry_bytes,
        "the telemetry differs"
    );
}

#[test]
fn two_lockstep_runs_through_a_lossy_jittery_link_give_identical_telemetry() {
    let a = fly("determinism_a", FULL_SEQUENCE, 22, 10, &DEGRADED);
    let b = fly("determinism_b", FULL_SEQUENCE, 22, 10, &DEGRADED);
    assert!(a.telemetry_bytes.len() > 10_000, "too little telemetry");
    if a.telemetry_bytes != b.telemetry_bytes {
        let (ta, tb) = (
            String::from_utf8_lossy(&a.telemetry_bytes),
            String::from_utf8_lossy(&b.telemetry_bytes),
        );
        let first = ta
            .lines()
            .zip(tb.lines())
            .position(|(x, y)| x != y)
            .unwrap_or(0);
        let notes = |log: &str| {
            log.lines()
                .filter(|l| {
                    ["WARN", "ERROR", "failsafe", "command"]
                        .iter()
                        .any(|k| l.contains(k))
                })
                .take(8)
                .collect::<Vec<_>>()
                .join("\n")
        };
        let acks = |text: &str| {
            let mut out = Vec::new();
            let mut last = serde_json::Value::Null;
            for line in text.lines() {
                let v: serde_json::Value = serde_json::from_str(line).unwrap();
                if v["last_command"] != last {
                    last = v["last_command"].clone();
                    out.push(format!("{}:{}", v["t_us"], last["seq"]));
                }
            }
            out.join(" ")
        };
        eprintln!("acks a: {}\nacks b: {}", acks(&ta), acks(&tb));
        for m in [&a, &b] {
            for direction in ["downlink", "uplink"] {
                let topics = &m.summary["link"][direction]["topics"];
                let counts: Vec<String> = topics
                    .as_object()
                    .map(|o| {
                        o.iter()
                            .map(|(k, v)| format!("{k}={}/{}", v["sent"], v["delivered"]))
                            .collect()
                    })
                    .unwrap_or_default();
                eprintln!("{direction}: {}", counts.join(" "));
            }
        }
        let truth_a = String::from_utf8_lossy(&a.truth_bytes);
        let truth_b = String::from_utf8_lossy(&b.truth_bytes);
        let truth_first = truth_a
            .lines()
            .zip(truth_b.lines())
            .position(|(x, y)| x != y);
        eprintln!(
            "the trajectories part at IMU sample {truth_first:?}:\n{}\n{}",
            truth_first
                .and_then(|i| truth_a.lines().nth(i))
                .unwrap_or(""),
            truth_first
                .and_then(|i| truth_b.lines().nth(i))
                .unwrap_or("")
        );
        panic!(
            "the telemetry streams differ from line {first}:\n{}\n{}\nvehicle a:\n{}\nvehicle b:\n{}\nground station a:\n{}\nground station b:\n{}",
            ta.lines().nth(first).unwrap_or(""),
            tb.lines().nth(first).unwrap_or(""),
            notes(&a.vehicle_log),
            notes(&b.vehicle_log),
            notes(&a.gcs_log),
            notes(&b.gcs_log),
        );
    }
    assert!(a.truth_bytes == b.truth_bytes, "the trajectories differ");
}

#[test]
fn without_a_bench_in_the_middle_the_link_runs_direct() {
    let dir = tempfile::tempdir().unwrap();
    let endpoint = free_tcp_endpoint();
    let bus = test_bus("direct");
    let log = |n: &str| std::fs::File::create(dir.path().join(n)).unwrap();
    let _vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args([
                "--can",
                &bus,
                "--link",
                "direct",
                "--zenoh-listen",
                &endpoint,
            ])
            .stdout(Stdio::null())
            .stderr(log("vehicle.log")),
    );
    let mut gcs = ChildGuard::spawn(
        Command::new(binary("groundstation"))
            .args(["--no-console", "--exit-after-script", "--link", "direct"])
            .args(["--zenoh-connect", &endpoint, "--script", FULL_SEQUENCE])
            .stdout(Stdio::null())
            .stderr(log("gcs.log")),
    );
    let summary = dir.path().join("summary.json");
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args([
                "run",
                "--can",
                &bus,
                "--link",
                "off",
                "--mode",
                "lockstep",
                "--duration",
                "16",
            ])
            .arg("--summary")
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    bench.wait_bounded(Duration::from_secs(200));
    let gcs_log = std::fs::read_to_string(dir.path().join("gcs.log")).unwrap();
    let status = gcs.0.wait().unwrap();
    assert!(
        status.success() && gcs_log.contains("script: done"),
        "{gcs_log}"
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(s["crashed"], false, "{s}");
    assert!(s["link"].is_null(), "the bench ran a link: {s}");
    assert!(
        -s["final_truth"]["position_m"][2].as_f64().unwrap() < 0.02,
        "{s}"
    );
}
