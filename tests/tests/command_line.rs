//! Every binary explains itself with `--help`, and bad input gets a clear error and a
//! non-zero exit, never a panic.

use std::process::Command;
use std::time::Duration;

use tests::{binary, run_bounded};

const LIMIT: Duration = Duration::from_secs(20);

fn run(name: &str, args: &[&str]) -> (bool, String, String) {
    let out = run_bounded(Command::new(binary(name)).args(args), LIMIT);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_binary_has_help() {
    for name in [
        "bench",
        "vehicle",
        "groundstation",
        "tauflow-can",
        "benchmarks",
    ] {
        let (ok, stdout, _) = run(name, &["--help"]);
        assert!(ok, "{name} --help failed");
        assert!(stdout.contains("Usage:"), "{name} --help:\n{stdout}");
    }
    let (ok, _, stderr) = run("benchmarks", &["--only", "everything"]);
    assert!(!ok);
    assert!(
        stderr.contains("course") && stderr.contains("imu-jitter"),
        "{stderr}"
    );
    let (_, help, _) = run("tauflow-can", &["publish", "--help"]);
    for option in [
        "--node-id",
        "--message",
        "--rate-hz",
        "--count",
        "--echo",
        "--priority",
    ] {
        assert!(help.contains(option), "publish --help lacks {option}");
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let cases: &[(&[&str], &str)] = &[
        (&["monitor", "can0"], "expected `mcast:N`"),
        (&["monitor", "mcast:300"], "bad multicast bus number"),
        (
            &["publish", "mcast:0", "--node-id", "200"],
            "outside 1..=127",
        ),
        (
            &[
                "publish",
                "mcast:0",
                "--node-id",
                "5",
                "--message",
                r#"{"type":"nope"}"#,
            ],
            "not a message of a known type",
        ),
        (
            &["publish", "mcast:0", "--node-id", "5", "--priority", "40"],
            "40 is not in 0..=31",
        ),
    ];
    for (args, expected) in cases {
        let (ok, _, stderr) = run("tauflow-can", args);
        assert!(!ok, "{args:?} succeeded");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn the_ground_station_rejects_a_bad_script_by_its_step() {
    let (ok, _, stderr) = run(
        "groundstation",
        &[
            "--no-console",
            "--script",
            "arm; jump 3; stop",
            "--zenoh-connect",
            "tcp/127.0.0.1:9",
        ],
    );
    assert!(!ok);
    assert!(
        stderr.contains("step 2") && stderr.contains("jump"),
        "{stderr}"
    );
    let (_, help, _) = run("groundstation", &["--help"]);
    for option in [
        "--script",
        "--script-file",
        "--exit-after-script",
        "--link",
        "--ack-timeout-ms",
        "--telemetry-log",
    ] {
        assert!(help.contains(option), "groundstation --help lacks {option}");
    }
}

#[test]
fn bench_and_vehicle_explain_their_options() {
    let (_, help, _) = run("bench", &["run", "--help"]);
    for option in [
        "--can",
        "--mode",
        "--duration",
        "--seed",
        "--config",
        "--vehicle-config",
        "--truth",
        "--summary",
        "--reply-timeout",
    ] {
        assert!(
            help.contains(option),
            "bench run --help lacks {option}:\n{help}"
        );
    }
    let (_, help, _) = run("vehicle", &["--help"]);
    for option in [
        "--can",
        "--config",
        "--node-id",
        "--autostart",
        "--takeoff-altitude",
    ] {
        assert!(
            help.contains(option),
            "vehicle --help lacks {option}:\n{help}"
        );
    }
}

#[test]
fn bad_config_files_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let vehicle = write("vehicle.toml", "[altitude]\nk2_per_s2 = -4.0\n");
    let (ok, _, stderr) = run("vehicle", &["--config", &vehicle]);
    assert!(!ok);
    assert!(stderr.contains("k2_per_s2"), "{stderr}");
    let typo = write("typo.toml", "[modes]\nclimb_rate = 0.5\n");
    let (ok, _, stderr) = run("vehicle", &["--config", &typo]);
    assert!(!ok);
    assert!(stderr.contains("climb_rate"), "{stderr}");
    let bench = write("bench.toml", "[imu]\nrate_hz = \"fast\"\n");
    let (ok, _, stderr) = run("bench", &["run", "--config", &bench, "--duration", "1"]);
    assert!(!ok);
    assert!(stderr.contains("rate_hz"), "{stderr}");
    let airframe = write("airframe.toml", "[airframe]\nmass_kg = 50.0\n");
    let (ok, _, stderr) = run(
        "bench",
        &["run", "--vehicle-config", &airframe, "--duration", "1"],
    );
    assert!(!ok);
    assert!(stderr.contains("cannot lift"), "{stderr}");
    let tracker = write("groundstation.toml", "[vision.down]\nwindow_px = 20\n");
    let (ok, _, stderr) = run("groundstation", &["--config", &tracker, "--no-console"]);
    assert!(!ok);
    assert!(
        stderr.contains("vision.down.window_px must be odd"),
        "{stderr}"
    );
    for (_, _, stderr) in [
        run("vehicle", &["--config", &vehicle]),
        run("bench", &["run", "--config", &bench]),
    ] {
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn lockstep_without_a_vehicle_is_an_error_not_a_hang() {
    let bus = tests::test_bus("lockstep_without_a_vehicle");
    let (ok, _, stderr) = run(
        "bench",
        &[
            "run",
            "--link",
            "off",
            "--can",
            &bus,
            "--mode",
            "lockstep",
            "--wait-for-vehicle",
            "0.5",
            "--duration",
            "1",
        ],
    );
    assert!(!ok);
    assert!(
        stderr.contains("no NodeStatus from the vehicle"),
        "{stderr}"
    );
}
