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
    for name in ["bench", "vehicle", "groundstation", "tauflow-can"] {
        let (ok, stdout, _) = run(name, &["--help"]);
        assert!(ok, "{name} --help failed");
        assert!(stdout.contains("Usage:"), "{name} --help:\n{stdout}");
    }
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
fn binaries_not_built_yet_say_so_and_fail() {
    for name in ["bench", "vehicle", "groundstation"] {
        let (ok, _, stderr) = run(name, &[]);
        assert!(!ok);
        assert!(stderr.contains("not built yet"), "{name}: {stderr}");
    }
}
