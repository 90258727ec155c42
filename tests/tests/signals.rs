//! Every process stops cleanly on SIGTERM and on SIGINT (Ctrl-C), in flight: the ground
//! station, the bench and the vehicle each exit with status 0 with what they write complete
//! (the station's telemetry and guidance logs line by line, the vehicle's counters logged,
//! the bench's recording finished and reported); the scenario runner finishes its run's
//! recording and leaves none of the processes it started behind.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::recording::RecordingReader;
use protocol::link::vehicle_to_gcs::Telemetry;
use tests::flight::Flight;
use tests::{ChildGuard, Signal, binary, package_dir, processes_running_with, test_bus};

const LIMIT: Duration = Duration::from_secs(180);
const EXIT: Duration = Duration::from_secs(20);

/// Every line of `path` parses as a `T`; returns how many there are.
fn complete_lines<T: serde::de::DeserializeOwned>(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.ends_with('\n'), "{}: cut short", path.display());
    for line in text.lines() {
        if let Err(e) = serde_json::from_str::<T>(line) {
            panic!("{}: {line}: {e}", path.display());
        }
    }
    text.lines().count()
}

/// Samples per channel in a finished recording (panics on an unfinished one).
fn recorded(path: &Path, key: &str) -> usize {
    RecordingReader::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .map(|s| s.unwrap())
        .filter(|s| s.key == key)
        .count()
}

fn the_three_processes_stop_cleanly_on(sig: Signal) {
    let mut f = Flight::new(&format!("signals_{sig}"));
    let mcap = f.dir().join("run.mcap");
    let guidance = f.dir().join("guidance.jsonl");
    f.start_bench(120, &["--record", mcap.to_str().unwrap()]);
    f.start_vehicle(&[]);
    f.start_gcs(
        "arm; take_off 1.0; wait hover",
        false,
        &["--guidance-log", guidance.to_str().unwrap()],
    );
    f.wait_for("gcs-1.log", "script: done", LIMIT);
    // The ground station first (the bench goes on without it), then the bench, then the
    // vehicle, still armed.
    f.gcs(1).signal(sig);
    assert!(f.gcs(1).wait_bounded(EXIT).success(), "{}", f.logs());
    assert!(f.read("gcs-1.log").contains("ground station stopped"));
    assert!(complete_lines::<Telemetry>(&f.dir().join("telemetry-1.jsonl")) > 100);
    assert!(complete_lines::<Guidance>(&guidance) > 100);

    f.bench().signal(sig);
    assert!(f.bench().wait_bounded(EXIT).success(), "{}", f.logs());
    assert_eq!(f.summary()["interrupted"], true);
    let truth = f.truth().len();
    assert_eq!(recorded(&mcap, "bench/truth/state"), truth);
    assert!(f.dir().join("report.md").exists(), "no report");

    f.vehicle(1).signal(sig);
    assert!(f.vehicle(1).wait_bounded(EXIT).success(), "{}", f.logs());
    assert!(f.read("vehicle-1.log").contains("vehicle stopped"));
}

#[test]
fn the_ground_station_bench_and_vehicle_stop_cleanly_on_sigterm() {
    the_three_processes_stop_cleanly_on(Signal::SIGTERM);
}

#[test]
fn the_ground_station_bench_and_vehicle_stop_cleanly_on_sigint() {
    the_three_processes_stop_cleanly_on(Signal::SIGINT);
}

#[test]
fn a_scenario_run_stops_on_sigterm_and_sigint_with_its_recording_finished() {
    for sig in [Signal::SIGTERM, Signal::SIGINT] {
        let out = tempfile::tempdir().unwrap();
        let bus = test_bus(&format!("signals_scenario_{sig}"));
        let log = std::fs::File::create(out.path().join("bench.log")).unwrap();
        let mut bench = ChildGuard::spawn(
            Command::new(binary("bench"))
                .arg("run")
                .arg(package_dir().join("scenarios/short-hover.toml"))
                .arg("--out")
                .arg(out.path())
                .args(["--can", &bus])
                .stdout(Stdio::null())
                .stderr(log),
        );
        let bench_log = || std::fs::read_to_string(out.path().join("bench.log")).unwrap();
        let start = std::time::Instant::now();
        while !bench_log().contains("lift_off") {
            assert!(start.elapsed() < LIMIT, "never flew:\n{}", bench_log());
            std::thread::sleep(Duration::from_millis(50));
        }
        bench.signal(sig);
        bench.wait_bounded(EXIT);
        // <out>/<scenario>/<variant>-seed<seed>/
        let run = out.path().join("short-hover/default-seed1");
        assert!(
            run.join("run.mcap").exists(),
            "no recording:\n{}",
            bench_log()
        );
        let truth = std::fs::read_to_string(run.join("truth.jsonl")).unwrap();
        assert_eq!(
            recorded(&run.join("run.mcap"), "bench/truth/state"),
            truth.lines().count()
        );
        assert!(
            run.join("score.json").exists(),
            "not scored:\n{}",
            bench_log()
        );
        std::thread::sleep(Duration::from_millis(500));
        // The vehicle and the ground station it started read and write in the run's directory.
        let dir = out.path().to_str().unwrap();
        assert!(
            processes_running_with(dir).is_empty(),
            "{sig}: a process of the run is left running"
        );
    }
}
