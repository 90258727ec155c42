//! The one table of `make bench`: each figure beside its baseline and its target, from
//! criterion's estimates (`target/criterion/<group>/<function>/new/estimates.json`), the
//! per-iteration quantiles ([`crate::iterations`]) and the end-to-end measurements
//! ([`crate::measure`]).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::iterations;
use crate::measure::imu_jitter::ImuJitter;
use crate::measure::link_path::LinkPath;
use crate::measure::lockstep::LockstepRun;
use crate::measure::machine::MachineFloor;

/// The CPU time counters of `/proc/stat`'s `cpu` line: (stolen by the hypervisor, total).
pub fn cpu_times() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let fields: Vec<u64> = text
        .lines()
        .next()?
        .strip_prefix("cpu ")?
        .split_whitespace()
        .filter_map(|v| v.parse().ok())
        .collect();
    // user nice system idle iowait irq softirq steal (guest time is inside user).
    let total = fields.iter().take(8).sum();
    Some((*fields.get(7)?, total))
}

/// The share of CPU time the hypervisor took between two [`cpu_times`] readings, %.
pub fn steal_percent(before: (u64, u64), after: (u64, u64)) -> f64 {
    let total = after.1.saturating_sub(before.1).max(1);
    100.0 * after.0.saturating_sub(before.0) as f64 / total as f64
}

/// The end-to-end figures of one `benchmarks` run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Measurements {
    /// CPU time stolen by the hypervisor during the measurements, % (a virtual machine's
    /// neighbours; figures taken under a high share are not comparable).
    #[serde(default)]
    pub steal_percent: Option<f64>,
    /// The course in lockstep, cameras at 30 Hz.
    pub course: Option<LockstepRun>,
    /// The hover in lockstep without cameras.
    #[serde(default)]
    pub hover: Option<LockstepRun>,
    /// The course cut short, against the camera rate.
    pub camera_rates: Vec<LockstepRun>,
    /// The course cut short, against the link's latency, with and without lookahead.
    #[serde(default)]
    pub latencies: Vec<LockstepRun>,
    /// The IMU at 1 kHz in real time.
    pub imu_jitter: Option<ImuJitter>,
    /// The link path.
    pub link_path: Option<LinkPath>,
    /// The machine's own floors under the IMU jitter and the lockstep factor.
    #[serde(default)]
    pub machine: Option<MachineFloor>,
}

/// One of the files criterion writes for benchmark `id` (`group/function`) in its last run.
fn criterion_file(criterion_dir: &Path, id: &str, name: &str) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(criterion_dir.join(id).join("new").join(name)).ok()?;
    serde_json::from_str(&text).ok()
}

/// criterion's median of benchmark `id`, ms per iteration.
pub fn criterion_median_ms(criterion_dir: &Path, id: &str) -> Option<f64> {
    let estimates = criterion_file(criterion_dir, id, "estimates.json")?;
    Some(estimates["median"]["point_estimate"].as_f64()? / 1e6)
}

/// The machine the figures come from: CPU, cores, kernel, compiler.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("model name"))
                .map(|v| v.trim_start_matches([' ', '\t', ':']).to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_owned())
        .unwrap_or_default();
    let os = std::fs::read_to_string("/etc/os-release")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("PRETTY_NAME="))
                .map(|v| v.trim_matches('"').to_owned())
        })
        .unwrap_or_default();
    let rustc = std::process::Command::new("rustc")
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_default();
    format!("{cpu}, {cores} cores, {os} (Linux {kernel}), {rustc}, release build")
}

fn ms(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| {
        if v < 0.1 {
            format!("{:.1} µs", v * 1e3)
        } else {
            format!("{v:.2} ms")
        }
    })
}

/// The elements an iteration of benchmark `id` handles (its criterion throughput).
pub fn criterion_elements(criterion_dir: &Path, id: &str) -> Option<f64> {
    criterion_file(criterion_dir, id, "benchmark.json")?["throughput"]["Elements"].as_f64()
}

fn per_s(ms_per_iteration: Option<f64>, elements: Option<f64>) -> String {
    ms_per_iteration
        .zip(elements)
        .map_or("–".into(), |(ms, elements)| {
            let rate = elements / (ms / 1e3);
            if rate >= 1e6 {
                format!("{:.2} M/s", rate / 1e6)
            } else {
                format!("{:.0} k/s", rate / 1e3)
            }
        })
}

fn verdict(ok: Option<bool>) -> &'static str {
    match ok {
        Some(true) => "met",
        Some(false) => "**missed**",
        None => "–",
    }
}

/// The table in Markdown.
pub fn render(criterion_dir: &Path, m: &Measurements, machine: &str) -> String {
    let median = |id: &str| criterion_median_ms(criterion_dir, id);
    let p99 = |id: &str| iterations::read(id).map(|s| s.p99_ms);
    let mut t = String::new();
    let steal = m.steal_percent.map_or(String::new(), |p| {
        format!(" CPU time stolen by the hypervisor during the end-to-end runs: {p:.1} %.")
    });
    let _ = writeln!(t, "Machine: {machine}.{steal}\n");
    let _ = writeln!(t, "| figure | measured | baseline | target | |");
    let _ = writeln!(t, "|---|---|---|---|---|");
    let mut row =
        |figure: &str, measured: String, baseline: String, target: &str, ok: Option<bool>| {
            let _ = writeln!(
                t,
                "| {figure} | {measured} | {baseline} | {target} | {} |",
                verdict(ok)
            );
        };
    let vision = median("vision/pipeline_320x240");
    row(
        "vision per frame pair, 320×240, both cameras, one core (median / p99; share of 33 ms)",
        format!(
            "{} / {}; {}",
            ms(vision),
            ms(p99("vision/pipeline_320x240")),
            vision.map_or("–".into(), |v| format!(
                "{:.1} %",
                v / (1e3 / 30.0) * 100.0
            ))
        ),
        format!(
            "plain `calcOpticalFlowPyrLK`, 100 corners, 21×21, 3 levels: {} / {}",
            ms(median("vision/plain_lk_320x240")),
            ms(p99("vision/plain_lk_320x240"))
        ),
        "< 2 ms median",
        vision.map(|v| v < 2.0),
    );
    let render = median("render/pair_320x240");
    row(
        "renderer, both cameras, 320×240 (median)",
        ms(render),
        format!(
            "160×120: {}; 640×480: {}",
            ms(median("render/pair_160x120")),
            ms(median("render/pair_640x480"))
        ),
        "< 2 ms",
        render.map(|v| v < 2.0),
    );
    for (figure, id) in [
        (
            "DroneCAN RawIMU encode (frames/s)",
            "dronecan/encode_raw_imu",
        ),
        (
            "DroneCAN RawIMU reassemble + decode (frames/s)",
            "dronecan/decode_raw_imu",
        ),
        (
            "DroneCAN esc.RawCommand encode (frames/s)",
            "dronecan/encode_esc_raw_command",
        ),
        (
            "mcast bus send + receive on loopback (frames/s)",
            "mcast/send_receive_loopback",
        ),
    ] {
        let rate = per_s(median(id), criterion_elements(criterion_dir, id));
        row(figure, rate, "–".into(), "–", None);
    }
    let zenoh = |id: &str| format!("{} / {}", ms(median(id)), ms(p99(id)));
    let path = m.link_path.as_ref();
    row(
        "link path, frame delivered → its guidance delivered, no delay (p50 / p99)",
        path.and_then(|p| p.frame_to_guidance)
            .map_or("–".into(), |q| {
                format!("{} / {}", ms(Some(q.p50_ms)), ms(Some(q.p99_ms)))
            }),
        format!(
            "bare zenoh round trip, 64 B: {}; 76.8 kB: {}",
            zenoh("zenoh/round_trip_64B"),
            zenoh("zenoh/round_trip_76800B")
        ),
        "–",
        None,
    );
    row(
        "emulator delay error, applied against configured (p50 / p99 of the difference)",
        path.and_then(|p| p.delay_error.map(|q| (p.configured_delay_ms, q)))
            .map_or("–".into(), |(d, q)| {
                format!(
                    "{} / {} at {d:.0} ms",
                    ms(Some(q.p50_ms)),
                    ms(Some(q.p99_ms))
                )
            }),
        "–".into(),
        "–",
        None,
    );
    let course = m.course.as_ref();
    row(
        "lockstep real-time factor, `course`, 2 cameras at 30 Hz, IMU 500 Hz",
        course.map_or("–".into(), |c| {
            format!(
                "{:.1}× ({:.0} s in {:.0} s{})",
                c.real_time_factor,
                c.sim_time_s,
                c.wall_time_s,
                if c.passed {
                    ""
                } else {
                    ", expectations missed"
                }
            )
        }),
        format!(
            "PX4 lockstep SITL: 6–10× on desktops{}",
            m.machine.as_ref().map_or(String::new(), |f| format!(
                "; this machine's bound at 500 Hz from a bare datagram round trip between \
                 two threads ({:.0} µs mean, p99 {:.0} µs), nothing computed: {:.0}×",
                f.round_trip_mean_us,
                f.round_trip_p99_us,
                f.lockstep_bound(500.0)
            ))
        ),
        "≥ 20×",
        course.map(|c| c.real_time_factor >= 20.0),
    );
    let hover = m.hover.as_ref();
    row(
        "lockstep real-time factor, `hover` without cameras, IMU 500 Hz (and the CPU it takes a simulated second)",
        hover.map_or("–".into(), |h| {
            format!(
                "{:.1}× ({:.0} s in {:.1} s; {})",
                h.real_time_factor,
                h.sim_time_s,
                h.wall_time_s,
                h.cpu_ms_per_sim_s()
                    .map_or("CPU –".into(), |ms| format!("{ms:.0} ms"))
            )
        }),
        m.machine.as_ref().map_or("–".into(), |f| {
            format!(
                "a strictly serial loop of bare datagram round trips at 500 Hz: {:.0}×",
                f.lockstep_bound(500.0)
            )
        }),
        "≥ 30×",
        hover.map(|h| h.real_time_factor >= 30.0),
    );
    let cpu = course.and_then(|c| Some((c, c.cpu_ms_per_sim_s()?)));
    row(
        "CPU per simulated second during `course`, user + system of the three binaries",
        cpu.map_or("–".into(), |(c, ms)| {
            let each: Vec<String> = c
                .cpu_s
                .iter()
                .map(|(name, s)| format!("{name} {:.0}", 1e3 * s / c.sim_time_s))
                .collect();
            format!("{ms:.0} ms ({})", each.join(", "))
        }),
        "330 ms on a quiet host of this kind before issue 25".into(),
        "≤ 150 ms",
        cpu.map(|(_, ms)| ms <= 150.0),
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let bound = course.and_then(|c| Some((c.real_time_factor, c.cpu_bound(cores)?)));
    row(
        &format!("lockstep factor of `course` against its CPU bound on {cores} cores"),
        bound.map_or("–".into(), |(factor, bound)| {
            format!(
                "{:.0} % ({factor:.1}× of {bound:.1}×)",
                100.0 * factor / bound
            )
        }),
        "the bound: simulated seconds per second of every core, from the CPU time above".into(),
        "≥ 80 %",
        bound.map(|(factor, bound)| factor >= 0.8 * bound),
    );
    let profiled = course.filter(|c| c.wall_time_s > 0.0 && !c.wall_profile.is_empty());
    row(
        "where the bench's wall time goes during `course` (share of the run)",
        profiled.map_or("–".into(), |c| {
            let mut slots: Vec<(&String, &f64)> = c.wall_profile.iter().collect();
            slots.sort_by(|a, b| b.1.total_cmp(a.1));
            let share = |s: f64| 100.0 * s / c.wall_time_s;
            let mut each: Vec<String> = slots
                .iter()
                .map(|(name, s)| {
                    let name = name.trim_end_matches("_s").replace('_', " ");
                    format!("{name} {:.0} %", share(**s))
                })
                .collect();
            let rest = c.wall_time_s - c.wall_profile.values().sum::<f64>();
            each.push(format!("the rest {:.0} %", share(rest)));
            each.join(", ")
        }),
        "–".into(),
        "–",
        None,
    );
    let jitter = m.imu_jitter.as_ref();
    row(
        "real time: IMU period jitter at 1 kHz over mcast, p99 (lost samples)",
        jitter.map_or("–".into(), |j| {
            format!(
                "{:.0} µs (median {:.0} µs, max {:.0} µs; {} lost of {} in {:.0} s)",
                j.p99_us, j.p50_us, j.max_us, j.lost, j.samples, j.duration_s
            )
        }),
        m.machine.as_ref().map_or("–".into(), |f| {
            format!(
                "a bare thread sleeping to 1 kHz deadlines on this machine: p99 {:.0} µs \
                 (median {:.0} µs, max {:.0} µs, {:.0} s)",
                f.waking.p99_us, f.waking.p50_us, f.waking.max_us, f.waking.duration_s
            )
        }),
        "< 200 µs, none lost",
        jitter.map(|j| j.p99_us < 200.0 && j.lost == 0),
    );
    if let Some(c) = course {
        let memory: Vec<String> = c
            .peak_memory_kib
            .iter()
            .map(|(name, kib)| format!("{name} {:.0} MiB", *kib as f64 / 1024.0))
            .collect();
        row(
            "peak memory during `course` (VmHWM)",
            memory.join(", "),
            "–".into(),
            "–",
            None,
        );
    }
    let points: Vec<String> = [50, 100, 200, 400]
        .iter()
        .map(|n| format!("{n}: {}", ms(median(&format!("vision_points/{n}")))))
        .collect();
    row(
        "vision per pair against the points per camera (median)",
        points.join(", "),
        "–".into(),
        "–",
        None,
    );
    let sizes: Vec<String> = ["160x120", "320x240", "640x480"]
        .iter()
        .map(|s| {
            format!(
                "{}: {}",
                s.replace('x', "×"),
                ms(median(&format!("vision_resolution/{s}")))
            )
        })
        .collect();
    row(
        "vision per pair against the resolution (median)",
        sizes.join(", "),
        "–".into(),
        "–",
        None,
    );
    if !m.camera_rates.is_empty() {
        let rates: Vec<String> = m
            .camera_rates
            .iter()
            .map(|r| format!("{:.0} Hz: {:.1}×", r.camera_rate_hz, r.real_time_factor))
            .collect();
        row(
            "lockstep factor against the camera rate (`course`, first 30 s)",
            rates.join(", "),
            "–".into(),
            "–",
            None,
        );
    }
    if !m.latencies.is_empty() {
        let mut cells = Vec::new();
        let mut serial = Vec::new();
        for r in &m.latencies {
            let factor = format!("{:.1}×", r.real_time_factor);
            if r.lookahead {
                cells.push(format!(
                    "{:.0} ms: {factor} ({} batches held)",
                    r.latency_ms, r.held_batches
                ));
            } else {
                serial.push(format!("{:.0} ms: {factor}", r.latency_ms));
            }
        }
        row(
            "lockstep factor against the link's least delay, running ahead of the ground station (`course`, first 30 s)",
            cells.join(", "),
            format!(
                "serial bench (`--no-lookahead`), same run: {}",
                serial.join(", ")
            ),
            "–",
            None,
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_reads_criterion_and_says_what_is_missing() {
        let dir = tempfile::tempdir().unwrap();
        let bench = dir.path().join("vision/pipeline_320x240/new");
        std::fs::create_dir_all(&bench).unwrap();
        std::fs::write(
            bench.join("estimates.json"),
            r#"{"median": {"point_estimate": 1500000.0}}"#,
        )
        .unwrap();
        let mcast = dir.path().join("mcast/send_receive_loopback/new");
        std::fs::create_dir_all(&mcast).unwrap();
        std::fs::write(
            mcast.join("estimates.json"),
            r#"{"median": {"point_estimate": 128000.0}}"#,
        )
        .unwrap();
        std::fs::write(
            mcast.join("benchmark.json"),
            r#"{"throughput": {"Elements": 64}}"#,
        )
        .unwrap();
        let m = Measurements {
            steal_percent: Some(2.5),
            ..Measurements::default()
        };
        let text = render(dir.path(), &m, "a test machine");
        assert!(text.starts_with("Machine: a test machine. CPU time stolen by the hypervisor during the end-to-end runs: 2.5 %."), "{text}");
        let vision = text
            .lines()
            .find(|l| l.starts_with("| vision per frame pair"))
            .unwrap();
        assert!(
            vision.contains("1.50 ms") && vision.ends_with("| met |"),
            "{vision}"
        );
        let mcast = text.lines().find(|l| l.starts_with("| mcast")).unwrap();
        assert!(mcast.contains("500 k/s"), "{mcast}");
        let course = text
            .lines()
            .find(|l| l.contains("lockstep real-time factor"))
            .unwrap();
        assert!(course.contains("| – |"), "{course}");
        // Five columns on every row: no figure carries a `|` of its own.
        for line in text.lines().filter(|l| l.starts_with('|')) {
            assert_eq!(line.matches('|').count(), 6, "{line}");
        }
        assert!((steal_percent((10, 1000), (20, 2000)) - 1.0).abs() < 1e-9);
        assert!(cpu_times().is_some());
    }

    #[test]
    fn the_machine_s_floors_are_the_baselines_of_lockstep_and_imu_timing() {
        let waking = ImuJitter {
            samples: 60_000,
            lost: 0,
            p50_us: 40.0,
            p99_us: 750.0,
            max_us: 9000.0,
            duration_s: 60.0,
        };
        let m = Measurements {
            machine: Some(MachineFloor {
                waking,
                round_trips: 20_000,
                round_trip_p50_us: 60.0,
                round_trip_p99_us: 130.0,
                round_trip_mean_us: 80.0,
            }),
            ..Measurements::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let text = render(dir.path(), &m, "a test machine");
        let row = |start: &str| {
            text.lines()
                .find(|l| l.contains(start))
                .unwrap_or_else(|| panic!("no row {start}:\n{text}"))
                .to_owned()
        };
        // 1 / (500 Hz × 80 µs) = 25×.
        let lockstep = row("lockstep real-time factor");
        assert!(
            lockstep.contains("(80 µs mean, p99 130 µs)") && lockstep.contains(": 25×"),
            "{lockstep}"
        );
        let imu = row("IMU period jitter");
        assert!(imu.contains("p99 750 µs (median 40 µs"), "{imu}");
        for line in text.lines().filter(|l| l.starts_with('|')) {
            assert_eq!(line.matches('|').count(), 6, "{line}");
        }
    }

    #[test]
    fn the_course_s_cpu_time_is_per_simulated_second_and_against_its_bound() {
        let course = LockstepRun {
            scenario: "course".into(),
            cameras: true,
            camera_rate_hz: 30.0,
            latency_ms: 0.0,
            lookahead: true,
            held_batches: 0,
            sim_time_s: 100.0,
            wall_time_s: 25.0,
            real_time_factor: 4.0,
            passed: true,
            peak_memory_kib: Default::default(),
            cpu_s: [("bench", 12.0), ("groundstation", 10.0), ("vehicle", 3.0)]
                .into_iter()
                .map(|(n, s)| (n.to_owned(), s))
                .collect(),
            wall_profile: [
                ("render_s", 2.5),
                ("gcs_answers_s", 10.0),
                ("physics_s", 0.0),
            ]
            .into_iter()
            .map(|(n, s)| (n.to_owned(), s))
            .collect(),
        };
        let at = |latency_ms: f64, lookahead: bool, factor: f64, held_batches: u64| LockstepRun {
            latency_ms,
            lookahead,
            held_batches,
            real_time_factor: factor,
            ..course.clone()
        };
        let m = Measurements {
            latencies: vec![
                at(0.0, true, 4.0, 0),
                at(0.0, false, 4.0, 0),
                at(100.0, true, 5.5, 300),
                at(100.0, false, 3.5, 0),
            ],
            hover: Some(LockstepRun {
                scenario: "hover".into(),
                cameras: false,
                sim_time_s: 50.0,
                wall_time_s: 2.5,
                real_time_factor: 20.0,
                ..course.clone()
            }),
            course: Some(course),
            ..Measurements::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let text = render(dir.path(), &m, "a test machine");
        let hover = text
            .lines()
            .find(|l| l.contains("`hover` without cameras"))
            .unwrap();
        // 25 s of CPU over 50 simulated seconds; 20× misses the target.
        assert!(
            hover.contains("| 20.0× (50 s in 2.5 s; 500 ms) |") && hover.contains("missed"),
            "{hover}"
        );
        let latencies = text
            .lines()
            .find(|l| l.contains("against the link's least delay"))
            .unwrap();
        assert!(
            latencies.contains("| 0 ms: 4.0× (0 batches held), 100 ms: 5.5× (300 batches held) |")
                && latencies.contains("same run: 0 ms: 4.0×, 100 ms: 3.5× |"),
            "{latencies}"
        );
        let cpu = text
            .lines()
            .find(|l| l.contains("CPU per simulated second"))
            .unwrap();
        assert!(
            cpu.contains("250 ms (bench 120, groundstation 100, vehicle 30)")
                && cpu.ends_with("| **missed** |"),
            "{cpu}"
        );
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let bound = text
            .lines()
            .find(|l| l.contains("against its CPU bound"))
            .unwrap();
        let expected = format!("({:.1}× of {:.1}×)", 4.0, 4.0 * cores as f64);
        assert!(bound.contains(&expected), "{bound}");
        let wall = text
            .lines()
            .find(|l| l.contains("where the bench's wall time"))
            .unwrap();
        assert!(
            wall.contains("gcs answers 40 %, render 10 %, physics 0 %, the rest 50 %"),
            "{wall}"
        );
    }
}
