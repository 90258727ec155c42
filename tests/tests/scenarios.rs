//! The scenarios of `scenarios/`, each run by `bench run SCENARIO` (which starts the vehicle
//! and the ground station itself, in lockstep) and checked against its own expectations
//! (collisions, least distance, the states of Fig. 3, completion, failsafes) on three
//! seeds: seeds 1 and 2 through the ideal link, seed 3 through a link with 100 ms latency
//! and 5 % loss on both directions. Each seed draws its own plant, sensor noise and link.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use tests::{binary, free_tcp_endpoint, package_dir, run_bounded, test_bus};

fn scenario(name: &str) -> PathBuf {
    package_dir()
        .join("../scenarios")
        .join(format!("{name}.toml"))
}

/// `bench run` of scenario `name` with `extra` flags on CAN bus `bus` (a [`test_bus`] name),
/// into a directory of its own; that directory and how the bench ended.
fn launch(name: &str, bus: &str, extra: &[&str]) -> (tempfile::TempDir, Output) {
    let dir = tempfile::tempdir().unwrap();
    let out = run_bounded(
        Command::new(binary("bench"))
            .arg("run")
            .arg(scenario(name))
            .args([
                "--can",
                &test_bus(bus),
                "--zenoh-listen",
                &free_tcp_endpoint(),
            ])
            .arg("--out")
            .arg(dir.path())
            .args(extra),
        Duration::from_secs(600),
    );
    (dir, out)
}

/// The JSON file at `path`, written by the bench that ended as `out`.
fn read_json(path: &Path, out: &Output) -> serde_json::Value {
    std::fs::read(path)
        .map(|b| serde_json::from_slice(&b).unwrap())
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e}\n{}\n{}",
                path.display(),
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            )
        })
}

/// Runs `name` with `extra` flags; its summary and the first run's ground station log.
fn run_with_log(name: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let (dir, out) = launch(name, &format!("scenario_{name}_{}", extra.len()), extra);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary = read_json(&dir.path().join(name).join("summary.json"), &out);
    assert!(
        out.status.success() && summary["passed"] == true,
        "{name} {extra:?}:\n{stdout}\n{}",
        serde_json::to_string_pretty(&summary).unwrap()
    );
    eprintln!("{name} {extra:?}: {stdout}");
    let run_dir = dir.path().join(name).join("default-seed1");
    let log = std::fs::read_to_string(run_dir.join("groundstation.log")).unwrap_or_default();
    (summary, log)
}

/// Runs `name` with `extra` flags; its summary.
fn run(name: &str, extra: &[&str]) -> serde_json::Value {
    run_with_log(name, extra).0
}

/// Seeds 1 and 2 through the ideal link.
const IDEAL: [&str; 2] = ["--seeds", "1,2"];

/// Seed 3 through 100 ms and 5 % loss each way.
const DEGRADED: [&str; 6] = ["--seeds", "3", "--latency-ms", "100", "--loss", "0.05"];

/// Runs `name` on the ideal link and on the degraded one; both summaries.
fn both(name: &str) -> [serde_json::Value; 2] {
    [run(name, &IDEAL), run(name, &DEGRADED)]
}

/// The runs of a summary.
fn runs(summary: &serde_json::Value) -> &Vec<serde_json::Value> {
    summary["runs"].as_array().unwrap()
}

/// The modes (states without the brief hovers) of every run, and no collision in any.
fn check_modes(summary: &serde_json::Value, modes: &[&str]) {
    for run in runs(summary) {
        assert_eq!(
            run["modes"],
            serde_json::json!(modes),
            "seed {}: {summary}",
            run["seed"]
        );
        assert_eq!(run["collisions"], 0, "seed {}: {summary}", run["seed"]);
    }
}

#[test]
fn hover() {
    for summary in both("hover") {
        check_modes(&summary, &["hover"]);
    }
}

#[test]
fn speed_reaches_its_set_point_in_under_5_s_and_holds_it() {
    for summary in both("speed") {
        for run in runs(&summary) {
            let speed = &run["speed"];
            assert!(speed["settle_time_s"].as_f64().unwrap() <= 5.0, "{speed}");
            assert!(speed["duration_s"].as_f64().unwrap() >= 10.0, "{speed}");
        }
    }
}

#[test]
fn frontal_stop_stops_before_the_wall_farther_with_a_larger_k_prev() {
    for summary in both("frontal-stop") {
        let runs = runs(&summary);
        let mut seeds: Vec<&serde_json::Value> = runs.iter().map(|r| &r["seed"]).collect();
        seeds.sort_by_key(|s| s.as_u64());
        seeds.dedup();
        assert_eq!(runs.len(), 3 * seeds.len(), "three variants a seed");
        for seed in seeds {
            // The variants in the file's order: k_prev rising.
            let stops: Vec<f64> = runs
                .iter()
                .filter(|r| &r["seed"] == seed)
                .map(|r| r["stop_distance_m"].as_f64().unwrap())
                .collect();
            assert!(stops[0] >= 0.3, "seed {seed}: {stops:?}");
            assert!(
                stops.windows(2).all(|w| w[1] > w[0]),
                "seed {seed}: {stops:?}"
            );
        }
        assert!(runs.iter().all(|r| r["collisions"] == 0), "{runs:?}");
    }
}

#[test]
fn lateral_avoids_a_box_narrower_than_the_way() {
    // Every transition is logged with its cause and time.
    let (ideal, log) = run_with_log("lateral", &IDEAL);
    // The slide ends on S1 or on the way ahead seen open, whichever comes first.
    for (line, causes) in [
        ("navigation: Hover -> Frontal", &["Start"][..]),
        ("navigation: Frontal -> Hover", &["ObstacleAhead"]),
        ("navigation: Hover -> Lateral", &["Stopped"]),
        (
            "navigation: Lateral -> Hover",
            &["CrossedLaterally", "PassageBeside"],
        ),
    ] {
        assert!(
            log.lines().any(|l| l.contains(line)
                && causes.iter().any(|c| l.contains(&format!("cause={c}")))
                && l.contains(" t=")),
            "no `{line}` ({causes:?}) in the ground station's log:\n{log}"
        );
    }
    for summary in [ideal, run("lateral", &DEGRADED)] {
        check_modes(
            &summary,
            &["hover", "frontal", "lateral", "frontal", "hover"],
        );
    }
}

#[test]
fn altitude_climbs_over_a_low_wall_across_the_way() {
    for summary in both("altitude") {
        check_modes(
            &summary,
            &[
                "hover", "frontal", "lateral", "altitude", "frontal", "hover",
            ],
        );
    }
}

#[test]
fn dead_end_hovers_before_a_wall_across_the_whole_way() {
    for summary in both("dead-end") {
        check_modes(
            &summary,
            &[
                "hover", "frontal", "lateral", "altitude", "lateral", "dead_end", "hover",
            ],
        );
    }
}

/// The course's states on seeds 1 and 2 through the ideal link and seed 3 through the
/// degraded one, and every run finished.
fn check_course(name: &str) {
    for summary in both(name) {
        check_modes(
            &summary,
            &[
                "hover", "frontal", "lateral", "frontal", "lateral", "altitude", "frontal", "hover",
            ],
        );
        assert!(
            runs(&summary).iter().all(|r| r["completed"] == true),
            "{summary}"
        );
    }
}

#[test]
fn course_passes_a_box_and_a_low_wall_in_a_row() {
    check_course("course");
}

/// The same with the low wall plain, straight across the hall: no S2 ends the slide (its
/// bound or the side watch does), and the climb crosses the wall (issue 24).
#[test]
fn course_plain_passes_a_box_and_a_plain_low_wall_in_a_row() {
    check_course("course-plain");
}

/// `--no-cameras` holds for a scenario's runs as for a single run: the bench renders no
/// frame, so the ground station has no flow to hold the hover on, and the hover's
/// expectations fail (exit status 1, an expectation missed), the flight itself made.
#[test]
fn no_cameras_flies_a_scenario_without_a_frame() {
    let (dir, out) = launch(
        "hover",
        "scenario_no_cameras",
        &["--seeds", "1", "--no-record", "--no-cameras"],
    );
    let run = read_json(&dir.path().join("hover/default-seed1/summary.json"), &out);
    assert_eq!(run["captures"], 0, "{run}");
    assert!(
        run["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["kind"] == "lift_off"),
        "{run}"
    );
    assert_eq!(out.status.code(), Some(1), "{run}");
}
