//! What a process tree uses: every 100 ms, each descendant of the root (and the root) by
//! its command name, the largest `VmHWM` (the kernel's own peak resident set) seen for that
//! name, and the CPU time (user + system, every thread's, from `/proc/<pid>/stat`) of each
//! process at its last look, summed by name. A process's CPU time after the last look
//! before it exits is not counted: at most 100 ms of it.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Peak resident set per command name, KiB.
pub type PeakMemory = BTreeMap<String, u64>;

/// CPU time (user + system) per command name, s.
pub type CpuTime = BTreeMap<String, f64>;

/// What the tree used.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Usage {
    /// Peak resident set per command name, KiB.
    pub peak_memory_kib: PeakMemory,
    /// CPU time per command name, s.
    pub cpu_s: CpuTime,
}

/// One process at one look.
#[derive(Debug, Clone, PartialEq)]
struct Process {
    pid: u32,
    parent: u32,
    name: String,
    hwm_kib: u64,
    /// utime + stime, clock ticks.
    cpu_ticks: u64,
}

/// The sampler running beside a process tree.
pub struct UsageSampler {
    stop: Arc<AtomicBool>,
    state: Arc<Mutex<State>>,
    thread: Option<JoinHandle<()>>,
}

/// The peaks, and each process's last CPU time (by pid: a name may run twice).
#[derive(Debug, Default)]
struct State {
    peaks: PeakMemory,
    cpu_ticks: BTreeMap<u32, (String, u64)>,
}

fn field(status: &str, name: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// utime + stime of a `/proc/<pid>/stat` line, clock ticks: fields 14 and 15, counted
/// after the command name's closing parenthesis (the name may hold spaces).
fn cpu_ticks(stat: &str) -> Option<u64> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    let mut fields = after_name.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some(utime + stime)
}

/// Every process now.
fn processes() -> Vec<Process> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|pid| {
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
            let name = status
                .lines()
                .next()?
                .strip_prefix("Name:")?
                .trim()
                .to_owned();
            Some(Process {
                pid,
                parent: field(&status, "PPid:")? as u32,
                name,
                hwm_kib: field(&status, "VmHWM:")?,
                cpu_ticks: cpu_ticks(&stat)?,
            })
        })
        .collect()
}

/// Folds one look at the process table into `state`: the root `root` and its descendants.
fn sample(root: u32, state: &mut State) {
    let all = processes();
    let mut tree = vec![root];
    let mut grew = true;
    while grew {
        grew = false;
        for p in &all {
            if tree.contains(&p.parent) && !tree.contains(&p.pid) {
                tree.push(p.pid);
                grew = true;
            }
        }
    }
    for p in all.into_iter().filter(|p| tree.contains(&p.pid)) {
        let peak = state.peaks.entry(p.name.clone()).or_default();
        *peak = (*peak).max(p.hwm_kib);
        state.cpu_ticks.insert(p.pid, (p.name, p.cpu_ticks));
    }
}

/// Clock ticks per second of `/proc/<pid>/stat`'s times (USER_HZ).
fn ticks_per_s() -> f64 {
    match nix::unistd::sysconf(nix::unistd::SysconfVar::CLK_TCK) {
        Ok(Some(hz)) if hz > 0 => hz as f64,
        _ => 100.0,
    }
}

impl UsageSampler {
    /// Starts sampling the tree of `root`.
    pub fn start(root: u32) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let state = Arc::new(Mutex::new(State::default()));
        let thread = {
            let (stop, state) = (stop.clone(), state.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    sample(root, &mut state.lock().expect("not poisoned"));
                    std::thread::sleep(Duration::from_millis(100));
                }
            })
        };
        Self {
            stop,
            state,
            thread: Some(thread),
        }
    }

    /// Stops and returns what the tree used.
    pub fn finish(mut self) -> Usage {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        let state = self.state.lock().expect("not poisoned");
        let hz = ticks_per_s();
        let mut cpu_s = CpuTime::new();
        for (name, ticks) in state.cpu_ticks.values() {
            *cpu_s.entry(name.clone()).or_default() += *ticks as f64 / hz;
        }
        Usage {
            peak_memory_kib: state.peaks.clone(),
            cpu_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_that_grows_is_seen_at_its_peak() {
        let sampler = UsageSampler::start(std::process::id());
        // A child holding 64 MiB for a second: python allocates and touches it.
        let status = std::process::Command::new("sh")
            .args([
                "-c",
                "exec python3 -c 'import time; b = bytearray(64 << 20); time.sleep(1)'",
            ])
            .status()
            .unwrap();
        assert!(status.success());
        let usage = sampler.finish();
        let python = usage.peak_memory_kib.get("python3").copied().unwrap_or(0);
        assert!(python >= 64 * 1024, "{usage:?}");
    }

    #[test]
    fn a_child_that_spins_is_seen_with_its_cpu_time() {
        let sampler = UsageSampler::start(std::process::id());
        // A child on the CPU for about a second, then asleep for a third of one so that
        // the sampler looks at it after it stopped spinning.
        let status = std::process::Command::new("sh")
            .args([
                "-c",
                "exec python3 -c 'import time\nt = time.process_time()\n\
                 while time.process_time() - t < 1.0: pass\ntime.sleep(0.3)'",
            ])
            .status()
            .unwrap();
        assert!(status.success());
        let usage = sampler.finish();
        let python = usage.cpu_s.get("python3").copied().unwrap_or(0.0);
        assert!((0.9..2.0).contains(&python), "{usage:?}");
    }

    #[test]
    fn the_cpu_time_is_read_after_a_name_with_spaces() {
        let stat = "4242 (a (b) c) S 1 4242 4242 0 -1 4194560 100 0 0 0 250 31 0 0 20 0 1";
        assert_eq!(cpu_ticks(stat), Some(281));
        assert_eq!(cpu_ticks("4242 (x) S 1"), None);
    }
}
