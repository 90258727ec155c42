//! A flight of the three real binaries for a fault test: the bench (lockstep unless told
//! otherwise, the zenoh hub), the vehicle and the ground station, each with its log in the
//! flight's directory, any of them signalled, killed or started again mid-flight. A failed
//! test keeps the directory and says where.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

use protocol::link::bench::VehicleTruth;

use crate::{ChildGuard, Signal, binary, free_tcp_endpoint, test_bus};

/// The three processes of one flight and their files.
pub struct Flight {
    dir: Option<tempfile::TempDir>,
    endpoint: String,
    bus: String,
    bench: Option<ChildGuard>,
    vehicles: Vec<ChildGuard>,
    stations: Vec<ChildGuard>,
    /// Last, so that the processes are gone before the machine is given back.
    machine: Option<MachineShare>,
}

/// A flight in real time has the test binary's machine to itself: a lockstep flight runs as
/// fast as the cores let it, and beside lockstep flights a real-time flight's vehicle misses
/// its deadlines (on CI's two cores, with five lockstep flights, two real-time ones had 44 %
/// of their IMU samples answered in time, and their attitude loops went unstable).
static MACHINE: RwLock<()> = RwLock::new(());

/// A flight's share of the machine.
enum MachineShare {
    /// Lockstep: beside other lockstep flights.
    Shared {
        _guard: RwLockReadGuard<'static, ()>,
    },
    /// Real time: alone.
    Alone {
        _guard: RwLockWriteGuard<'static, ()>,
    },
}

impl Flight {
    /// A flight with its own directory, endpoint and bus (`name` names the bus); nothing
    /// started yet.
    pub fn new(name: &str) -> Self {
        Self {
            dir: Some(tempfile::tempdir().expect("temporary directory")),
            endpoint: free_tcp_endpoint(),
            bus: test_bus(name),
            bench: None,
            vehicles: Vec::new(),
            stations: Vec::new(),
            machine: None,
        }
    }

    /// Starts the bench for `duration_s` of simulation time (seed 7, lockstep unless
    /// `bench_args` say `--mode real-time`), listening on the flight's endpoint.
    pub fn start_bench(&mut self, duration_s: u32, bench_args: &[&str]) {
        let mode: &[&str] = if bench_args.contains(&"--mode") {
            &[]
        } else {
            &["--mode", "lockstep"]
        };
        if self.machine.is_none() {
            // A test that panicked holding its share leaves the lock poisoned: the share is
            // still good.
            let real_time = bench_args.windows(2).any(|w| w == ["--mode", "real-time"]);
            self.machine = Some(if real_time {
                MachineShare::Alone {
                    _guard: MACHINE.write().unwrap_or_else(|e| e.into_inner()),
                }
            } else {
                MachineShare::Shared {
                    _guard: MACHINE.read().unwrap_or_else(|e| e.into_inner()),
                }
            });
        }
        self.bench = Some(ChildGuard::spawn(
            Command::new(binary("bench"))
                .args(["run", "--can", &self.bus, "--seed", "7"])
                .args(mode)
                .args(["--duration", &duration_s.to_string()])
                .args(["--zenoh-listen", &self.endpoint])
                .arg("--truth")
                .arg(self.dir().join("truth.jsonl"))
                .arg("--summary")
                .arg(self.dir().join("summary.json"))
                .args(bench_args)
                .stdout(Stdio::null())
                .stderr(log_file(self.dir(), "bench.log")),
        ));
    }

    /// The bench (panics when it was not started).
    pub fn bench(&mut self) -> &mut ChildGuard {
        self.bench.as_mut().expect("the bench is started")
    }

    /// The flight's directory.
    pub fn dir(&self) -> &Path {
        self.dir.as_ref().expect("the flight's directory").path()
    }

    /// The CAN bus, e.g. `mcast:123`.
    pub fn bus(&self) -> &str {
        &self.bus
    }

    /// The bench's zenoh endpoint.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Starts a vehicle (the n-th logs to `vehicle-n.log`); returns n.
    pub fn start_vehicle(&mut self, args: &[&str]) -> usize {
        let n = self.vehicles.len() + 1;
        self.vehicles.push(ChildGuard::spawn(
            Command::new(binary("vehicle"))
                .args(["--can", &self.bus, "--zenoh-connect", &self.endpoint])
                .args(args)
                .stdout(Stdio::null())
                .stderr(log_file(self.dir(), &format!("vehicle-{n}.log"))),
        ));
        n
    }

    /// Starts a ground station running `script` (the n-th logs to `gcs-n.log` and its
    /// telemetry to `telemetry-n.jsonl`; with `exit_after`, it exits after the script);
    /// returns n.
    pub fn start_gcs(&mut self, script: &str, exit_after: bool, args: &[&str]) -> usize {
        let n = self.stations.len() + 1;
        let exit: &[&str] = if exit_after {
            &["--exit-after-script"]
        } else {
            &[]
        };
        self.stations.push(ChildGuard::spawn(
            Command::new(binary("groundstation"))
                .args(["--no-console", "--zenoh-connect", &self.endpoint])
                .args(exit)
                .args(["--script", script])
                .arg("--telemetry-log")
                .arg(self.dir().join(format!("telemetry-{n}.jsonl")))
                .args(args)
                .stdout(Stdio::null())
                .stderr(log_file(self.dir(), &format!("gcs-{n}.log"))),
        ));
        n
    }

    /// The n-th vehicle.
    pub fn vehicle(&mut self, n: usize) -> &mut ChildGuard {
        &mut self.vehicles[n - 1]
    }

    /// The n-th ground station.
    pub fn gcs(&mut self, n: usize) -> &mut ChildGuard {
        &mut self.stations[n - 1]
    }

    /// The text of file `name` in the flight's directory (empty when absent).
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir().join(name)).unwrap_or_default()
    }

    /// Waits until log `name` contains `needle`; panics with every log after `limit` or when
    /// the bench has ended first.
    pub fn wait_for(&mut self, name: &str, needle: &str, limit: Duration) {
        let start = Instant::now();
        while !self.read(name).contains(needle) {
            let ended = self.bench().0.try_wait().expect("wait").is_some();
            assert!(
                !ended && start.elapsed() < limit,
                "no {needle:?} in {name} ({}):\n{}",
                if ended {
                    "the bench ended"
                } else {
                    "timed out"
                },
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the bench to end (within `limit`), then asks the others to stop (SIGTERM:
    /// they log their counters) and kills what is left after 10 s; returns the bench's
    /// status.
    pub fn finish(&mut self, limit: Duration) -> ExitStatus {
        let status = self.bench().wait_bounded(limit);
        for child in self.stations.iter_mut().chain(self.vehicles.iter_mut()) {
            if child.0.try_wait().expect("wait").is_none() {
                child.signal(Signal::SIGTERM);
            }
            child.wait_or_kill(Duration::from_secs(10));
        }
        status
    }

    /// Every log of the flight, for a failure message.
    pub fn logs(&self) -> String {
        let mut names: Vec<PathBuf> = std::fs::read_dir(self.dir())
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        names.sort();
        names
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "log"))
            .map(|p| {
                let text = std::fs::read_to_string(p).unwrap_or_default();
                // Without the frames of a backtrace (RUST_BACKTRACE), which would push the
                // error above them out of the tail.
                let tail: Vec<&str> = text
                    .lines()
                    .rev()
                    .filter(|l| !is_backtrace_frame(l))
                    .take(40)
                    .collect();
                let tail: Vec<&str> = tail.into_iter().rev().collect();
                format!("--- {} ---\n{}", p.display(), tail.join("\n"))
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The bench's truth, one sample per IMU step.
    pub fn truth(&self) -> Vec<VehicleTruth> {
        self.read("truth.jsonl")
            .lines()
            .map(|l| serde_json::from_str(l).expect("a truth line"))
            .collect()
    }

    /// On the floor with the motors off at the end, never crashed.
    pub fn assert_landed(&self) {
        let summary = self.summary();
        assert_eq!(summary["crashed"], false, "{summary}\n{}", self.logs());
        let last = *self.truth().last().expect("a truth sample");
        assert!(-last.position_m[2] < 0.02, "not on the floor: {last:?}");
        assert_eq!(last.esc_commands, [0; 4], "motors still on");
    }

    /// The bench's summary (panics with the logs when there is none).
    pub fn summary(&self) -> serde_json::Value {
        serde_json::from_str(&self.read("summary.json"))
            .unwrap_or_else(|_| panic!("no summary:\n{}", self.logs()))
    }
}

impl Drop for Flight {
    /// A failed test keeps the flight's files for a look.
    fn drop(&mut self) {
        if std::thread::panicking()
            && let Some(dir) = self.dir.take()
        {
            eprintln!("the flight's files are kept in {}", dir.keep().display());
        }
    }
}

fn log_file(dir: &Path, name: &str) -> std::fs::File {
    std::fs::File::create(dir.join(name)).expect("create a log file")
}

/// A line of a Rust backtrace: `  12: name` or `             at path:line:col`.
fn is_backtrace_frame(line: &str) -> bool {
    let line = line.trim_start();
    line.starts_with("at ")
        || line
            .split_once(": ")
            .is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}
