//! The ground station's full-screen console, driven like an operator would, headless: the
//! real `groundstation` in a tmux pane (a terminal), against the real vehicle (direct link)
//! and the bench (CAN only, real time). Keys go in with `tmux send-keys`; what the screen
//! shows comes back with `tmux capture-pane`.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tests::{ChildGuard, binary, free_tcp_endpoint, test_bus};

/// A tmux session, killed when dropped.
struct Pane {
    session: String,
}

impl Pane {
    fn start(session: &str, command: &str) -> Self {
        let status = Command::new("tmux")
            .args(["new-session", "-d", "-s", session, "-x", "140", "-y", "40"])
            .arg(command)
            .status()
            .expect("tmux is needed for this test (scripts/setup.sh installs it)");
        assert!(status.success(), "tmux new-session");
        Self {
            session: session.into(),
        }
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.session])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn keys(&self, keys: &str) {
        let status = Command::new("tmux")
            .args(["send-keys", "-t", &self.session, keys])
            .status()
            .unwrap();
        assert!(status.success());
    }

    /// Waits until the screen shows `text`; panics with the screen after `limit`.
    fn wait_for(&self, text: &str, limit: Duration) -> String {
        let start = Instant::now();
        loop {
            let screen = self.screen();
            if screen.contains(text) {
                return screen;
            }
            assert!(
                start.elapsed() < limit,
                "`{text}` not on the screen within {limit:?}:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Pane {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.session])
            .status();
    }
}

#[test]
fn the_operator_arms_takes_off_and_kills_from_the_console() {
    let dir = tempfile::tempdir().unwrap();
    let bus = test_bus("console_operator");
    let endpoint = free_tcp_endpoint();
    let mut vehicle = ChildGuard::spawn(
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
            .stderr(Stdio::null()),
    );
    let _bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args(["run", "--link", "off", "--can", &bus, "--mode", "real-time"])
            .args(["--duration", "120"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let done = dir.path().join("exit-status");
    let command = format!(
        "{} --link direct --zenoh-connect {endpoint} --log-file {}; echo $? > {}",
        binary("groundstation").display(),
        dir.path().join("gcs.log").display(),
        done.display()
    );
    let pane = Pane::start(&format!("tauflow-console-{}", std::process::id()), &command);
    let limit = Duration::from_secs(20);
    let screen = pane.wait_for("mode      DISARMED", limit);
    assert!(screen.contains("a  arm"), "the key help:\n{screen}");
    assert!(!screen.contains("LINK LOST"), "{screen}");

    pane.keys("a");
    pane.wait_for("mode      ARMED", limit);
    pane.keys("t");
    pane.wait_for("mode      HOVERING", Duration::from_secs(30));
    // Kill asks first; another key cancels, `y` kills.
    pane.keys("k");
    pane.wait_for("confirm kill", limit);
    pane.keys("n");
    let screen = pane.wait_for("kill cancelled", limit);
    assert!(screen.contains("HOVERING"), "{screen}");
    pane.keys("k");
    pane.wait_for("confirm kill", limit);
    pane.keys("y");
    pane.wait_for("mode      DISARMED", limit);

    // The vehicle gone, the screen says so.
    vehicle.0.kill().unwrap();
    pane.wait_for("LINK LOST", limit);
    pane.keys("q");
    let start = Instant::now();
    while !done.exists() {
        assert!(start.elapsed() < limit, "q did not end the ground station");
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = std::fs::read_to_string(&done).unwrap();
    assert_eq!(status.trim(), "0", "exit status");
    let log = std::fs::read_to_string(dir.path().join("gcs.log")).unwrap();
    assert!(
        log.contains("ground station stopped"),
        "the log went to its file:\n{log}"
    );
}
