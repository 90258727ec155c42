//! `benchmarks`: the end-to-end measurements of `make bench` (the release binaries in
//! lockstep and in real time), then the one table of every figure beside its baseline and
//! target, with criterion's results of `cargo bench -p benchmarks`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use benchmarks::measure::lockstep::LockstepCase;
use benchmarks::measure::{bus_number, imu_jitter, link_path, lockstep, machine};
use benchmarks::table::{self, Measurements};
use clap::Parser;

/// Measures the real binaries end to end (lockstep `course`, real-time IMU jitter, the
/// link path) and prints the table of every benchmark figure, criterion's included. Run
/// `make bench` for the whole of it; the release binaries must be built.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Shorter runs (the course cut to 30 s, 10 s of IMU): a check that everything runs,
    /// not figures to quote.
    #[arg(long)]
    quick: bool,
    /// Only print the table, from the last measurements and criterion's last results.
    #[arg(long)]
    table_only: bool,
    /// Only these measurements (the others are kept from the last run's).
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Measurement>,
    /// Camera rates the lockstep factor is measured against, Hz.
    #[arg(long, value_delimiter = ',', default_value = "15,30,60")]
    camera_rates: Vec<f64>,
    /// Link latencies (the link's least delay) the lockstep factor is measured against, with
    /// and without the bench's lookahead, ms.
    #[arg(long, value_delimiter = ',', default_value = "0,20,100")]
    latencies: Vec<f64>,
    /// Where the runs' files go (kept); a temporary directory when absent.
    #[arg(long)]
    work_dir: Option<PathBuf>,
}

/// One end-to-end measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Measurement {
    /// The course in lockstep (real-time factor, peak memory).
    Course,
    /// The hover in lockstep without cameras (the messages' cost alone).
    Hover,
    /// The lockstep factor against the camera rate.
    CameraRates,
    /// The lockstep factor against the link's latency, with and without lookahead.
    Latencies,
    /// The IMU at 1 kHz in real time.
    ImuJitter,
    /// The link path and the emulator's delay.
    LinkPath,
    /// The machine's own floors: a bare thread's wake-ups at 1 kHz, a datagram's round trip.
    Machine,
}

fn spinner(message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner().with_message(message.to_owned());
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

fn step(dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    Ok(d)
}

fn measure(args: &Args, dir: &Path, mut m: Measurements) -> anyhow::Result<Measurements> {
    let wanted = |which| args.only.is_empty() || args.only.contains(&which);
    if wanted(Measurement::Course) {
        let bar = spinner("lockstep: the course scenario, cameras at 30 Hz");
        let course_s = args.quick.then_some(30.0);
        let case = LockstepCase::course(30.0, course_s);
        let run = lockstep::run(&step(dir, "course")?, &case, bus_number(0))?;
        m.course = Some(run);
        bar.finish_with_message("lockstep course: done");
    }
    if wanted(Measurement::Hover) {
        let bar = spinner("lockstep: the hover scenario without cameras");
        let case = LockstepCase::hover_without_cameras(args.quick.then_some(10.0));
        m.hover = Some(lockstep::run(&step(dir, "hover")?, &case, bus_number(5))?);
        bar.finish_with_message("lockstep hover: done");
    }
    if wanted(Measurement::CameraRates) {
        m.camera_rates.clear();
        for &rate in &args.camera_rates {
            let bar = spinner(&format!(
                "lockstep: the course's first 30 s, cameras at {rate} Hz"
            ));
            let d = step(dir, &format!("cameras-{rate}hz"))?;
            let case = LockstepCase::course(rate, Some(30.0));
            m.camera_rates
                .push(lockstep::run(&d, &case, bus_number(1))?);
            bar.finish_with_message(format!("lockstep at {rate} Hz: done"));
        }
    }
    if wanted(Measurement::Latencies) {
        m.latencies.clear();
        for &latency_ms in &args.latencies {
            for lookahead in [true, false] {
                let how = if lookahead { "ahead" } else { "serial" };
                let bar = spinner(&format!(
                    "lockstep: the course's first 30 s, link latency {latency_ms} ms, {how}"
                ));
                let d = step(dir, &format!("latency-{latency_ms}ms-{how}"))?;
                let case = LockstepCase {
                    latency_ms,
                    lookahead,
                    ..LockstepCase::course(30.0, Some(30.0))
                };
                m.latencies.push(lockstep::run(&d, &case, bus_number(4))?);
                bar.finish_with_message(format!("lockstep at {latency_ms} ms, {how}: done"));
            }
        }
    }
    if wanted(Measurement::ImuJitter) {
        let span_s = if args.quick { 10.0 } else { 60.0 };
        let bar = spinner(&format!("real time: the IMU at 1 kHz for {span_s:.0} s"));
        let d = step(dir, "imu-jitter")?;
        m.imu_jitter = Some(imu_jitter::run(&d, span_s, bus_number(2))?);
        bar.finish_with_message("IMU jitter: done");
    }
    if wanted(Measurement::Machine) {
        let span_s = if args.quick { 10.0 } else { 60.0 };
        let bar = spinner(&format!(
            "the machine alone: a thread waking at 1 kHz for {span_s:.0} s, round trips"
        ));
        m.machine = Some(machine::run(span_s, 20_000)?);
        bar.finish_with_message("the machine's floors: done");
    }
    if wanted(Measurement::LinkPath) {
        let bar = spinner("real time: the link path (hover, twice)");
        let d = step(dir, "link-path")?;
        m.link_path = Some(link_path::run(&d, 50.0, bus_number(3))?);
        bar.finish_with_message("link path: done");
    }
    Ok(m)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let out = benchmarks::output_dir();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let measurements_path = out.join("measurements.json");
    let last: Measurements = match std::fs::read_to_string(&measurements_path) {
        Ok(text) => serde_json::from_str(&text)
            .with_context(|| format!("reading {}", measurements_path.display()))?,
        Err(_) => Measurements::default(),
    };
    let measurements = if args.table_only {
        last
    } else {
        let temporary = tempfile::tempdir()?;
        let dir = args
            .work_dir
            .clone()
            .unwrap_or_else(|| temporary.path().to_path_buf());
        let kept = if args.only.is_empty() {
            Measurements::default()
        } else {
            last
        };
        let before = table::cpu_times();
        let mut m = measure(&args, &dir, kept)?;
        if let (Some(before), Some(after)) = (before, table::cpu_times()) {
            m.steal_percent = Some(table::steal_percent(before, after));
        }
        std::fs::write(&measurements_path, serde_json::to_string_pretty(&m)?)?;
        m
    };
    let criterion = benchmarks::target_dir().join("criterion");
    let text = table::render(&criterion, &measurements, &table::machine());
    let table_path = out.join("results.md");
    std::fs::write(&table_path, &text)?;
    println!("{text}");
    eprintln!(
        "written: {} and {}",
        table_path.display(),
        measurements_path.display()
    );
    Ok(())
}
