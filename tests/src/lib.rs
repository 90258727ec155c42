//! The harness of the end-to-end tests: find the workspace's binaries, pick free ports and
//! bus numbers, and run a binary with a bounded wait.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

pub use nix::sys::signal::Signal;

pub mod flight;

/// The path of workspace binary `name`, built by `cargo build --workspace --bins` (as
/// `make test` does) into the target directory of this test.
pub fn binary(name: &str) -> PathBuf {
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile> directory");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --workspace --bins` first (`make test` does)",
        path.display()
    );
    path
}

/// A TCP endpoint on loopback that was free a moment ago, as a zenoh locator.
pub fn free_tcp_endpoint() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    let port = listener.local_addr().expect("local address").port();
    format!("tcp/127.0.0.1:{port}")
}

/// Runs `command` to completion, killing it after `limit`; panics when it had to be killed.
pub fn run_bounded(command: &mut Command, limit: Duration) -> Output {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > limit {
            child.kill().ok();
            panic!("{command:?} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// A child process that is killed when the guard is dropped, so a failing test leaves
/// nothing running.
#[derive(Debug)]
pub struct ChildGuard(pub std::process::Child);

impl ChildGuard {
    /// Starts `command` with its output discarded (or as configured by the caller).
    pub fn spawn(command: &mut Command) -> Self {
        Self(command.spawn().expect("spawn"))
    }

    /// Sends `signal` to the process, unless it has ended: a signal to a reaped process's id
    /// could reach another process.
    pub fn signal(&mut self, signal: Signal) {
        if self.0.try_wait().expect("wait").is_some() {
            return;
        }
        let pid = nix::unistd::Pid::from_raw(self.0.id().cast_signed());
        if let Err(e) = nix::sys::signal::kill(pid, signal) {
            panic!("{signal} to {pid}: {e}");
        }
    }

    /// Waits for the process to end; panics (and the guard kills it) after `limit`.
    pub fn wait_bounded(&mut self, limit: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.0.try_wait().expect("wait") {
                return status;
            }
            assert!(
                start.elapsed() < limit,
                "{:?} did not finish within {limit:?}",
                self.0
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl ChildGuard {
    /// Waits up to `limit` for the process to end, then kills it; its exit status either way.
    pub fn wait_or_kill(&mut self, limit: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.0.try_wait().expect("wait") {
                return status;
            }
            if start.elapsed() > limit {
                let _ = self.0.kill();
                return self.0.wait().expect("wait");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The ids of the processes whose command line contains `needle`, read from `/proc`
/// (`pgrep -f` without procps). A process that ends while it is read is left out.
pub fn processes_running_with(needle: &str) -> Vec<u32> {
    let entries = std::fs::read_dir("/proc").expect("read /proc");
    entries
        .filter_map(|entry| {
            let entry = entry.ok()?;
            let pid: u32 = entry.file_name().to_str()?.parse().ok()?;
            let cmdline = std::fs::read(entry.path().join("cmdline")).ok()?;
            // Arguments are NUL-separated; joined with spaces as `pgrep -f` matches them.
            let line = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            (pid != std::process::id() && line.contains(needle)).then_some(pid)
        })
        .collect()
}

/// A multicast bus number for one test: distinct per test name in this run, in 100..=199
/// (`mcast:0` is left to people, the protocol crate's tests use 200 and up).
pub fn test_bus(name: &str) -> String {
    let hash = name
        .bytes()
        .fold(7u32, |h, b| h.wrapping_mul(31).wrapping_add(u32::from(b)));
    format!("mcast:{}", 100 + hash % 100)
}

/// This package's directory: cargo's `CARGO_MANIFEST_DIR` at run time (a cached build may
/// come from a checkout elsewhere), else the one it was built in.
pub fn package_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The Python interpreter with the test oracles: `$TAUFLOW_PYTHON`, else the workspace's
/// `.venv`. Panics with what to do when there is none.
pub fn python() -> PathBuf {
    let path = std::env::var_os("TAUFLOW_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| package_dir().join("../.venv/bin/python"));
    assert!(
        path.exists(),
        "no Python test oracle at {}: run `make test` (it creates the virtualenv) or set TAUFLOW_PYTHON",
        path.display()
    );
    path
}

/// A script under `tests/oracle/`.
pub fn oracle(script: &str) -> PathBuf {
    package_dir().join("oracle").join(script)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_found_by_its_command_line_until_it_ends() {
        // An argument no other process has.
        let marker = format!("3{}.25", std::process::id());
        let mut sleeper = ChildGuard::spawn(Command::new("sleep").arg(&marker));
        let pid = sleeper.0.id();
        // Until the child has exec'd, /proc shows the parent's command line: wait for it.
        let needle = format!("sleep {marker}");
        let started = std::time::Instant::now();
        while processes_running_with(&needle).is_empty()
            && started.elapsed() < Duration::from_secs(5)
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(processes_running_with(&needle), [pid]);
        sleeper.signal(Signal::SIGTERM);
        let status = sleeper.wait_bounded(Duration::from_secs(10));
        assert!(
            !status.success(),
            "sleep was not ended by SIGTERM: {status}"
        );
        assert!(processes_running_with(&marker).is_empty());
        // A signal to a process that has ended is not sent.
        sleeper.signal(Signal::SIGTERM);
    }
}
