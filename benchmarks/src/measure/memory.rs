//! The peak memory of a process tree: every 100 ms, each descendant of the root (and the
//! root) by its command name, and the largest `VmHWM` (the kernel's own peak resident set)
//! seen for that name.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Peak resident set per command name, KiB.
pub type PeakMemory = BTreeMap<String, u64>;

/// The sampler running beside a process tree.
pub struct MemorySampler {
    stop: Arc<AtomicBool>,
    peaks: Arc<Mutex<PeakMemory>>,
    thread: Option<JoinHandle<()>>,
}

fn field(status: &str, name: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Every process: (pid, parent pid, command name, VmHWM KiB).
fn processes() -> Vec<(u32, u32, String, u64)> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|pid| {
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
            let name = status
                .lines()
                .next()?
                .strip_prefix("Name:")?
                .trim()
                .to_owned();
            Some((
                pid,
                field(&status, "PPid:")? as u32,
                name,
                field(&status, "VmHWM:")?,
            ))
        })
        .collect()
}

/// Folds one look at the process table into `peaks`: the root `root` and its descendants.
fn sample(root: u32, peaks: &mut PeakMemory) {
    let all = processes();
    let mut tree = vec![root];
    let mut grew = true;
    while grew {
        grew = false;
        for (pid, ppid, _, _) in &all {
            if tree.contains(ppid) && !tree.contains(pid) {
                tree.push(*pid);
                grew = true;
            }
        }
    }
    for (pid, _, name, hwm_kib) in &all {
        if tree.contains(pid) {
            let peak = peaks.entry(name.clone()).or_default();
            *peak = (*peak).max(*hwm_kib);
        }
    }
}

impl MemorySampler {
    /// Starts sampling the tree of `root`.
    pub fn start(root: u32) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let peaks = Arc::new(Mutex::new(PeakMemory::new()));
        let thread = {
            let (stop, peaks) = (stop.clone(), peaks.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    sample(root, &mut peaks.lock().expect("not poisoned"));
                    std::thread::sleep(Duration::from_millis(100));
                }
            })
        };
        Self {
            stop,
            peaks,
            thread: Some(thread),
        }
    }

    /// Stops and returns the peaks.
    pub fn finish(mut self) -> PeakMemory {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        self.peaks.lock().expect("not poisoned").clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_that_grows_is_seen_at_its_peak() {
        let sampler = MemorySampler::start(std::process::id());
        // A child holding 64 MiB for a second: python allocates and touches it.
        let status = std::process::Command::new("sh")
            .args([
                "-c",
                "exec python3 -c 'import time; b = bytearray(64 << 20); time.sleep(1)'",
            ])
            .status()
            .unwrap();
        assert!(status.success());
        let peaks = sampler.finish();
        let python = peaks.get("python3").copied().unwrap_or(0);
        assert!(python >= 64 * 1024, "{peaks:?}");
    }
}
