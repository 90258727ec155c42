//! `benchmarks`: the end-to-end measurements of `make bench` (the release binaries in
//! lockstep and in real time), then the one table of every figure beside its baseline and
//! target, with criterion's results of `cargo bench -p benchmarks`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use benchmarks::measure::{bus_number, imu_jitter, link_path, lockstep};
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
    /// Camera rates the lockstep factor is measured against, Hz.
    #[arg(long, value_delimiter = ',', default_value = "15,30,60")]
    camera_rates: Vec<f64>,
    /// Where the runs' files go (kept); a temporary directory when absent.
    #[arg(long)]
    work_dir: Option<PathBuf>,
}

fn spinner(message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner().with_message(message.to_owned());
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

fn measure(args: &Args, dir: &std::path::Path) -> anyhow::Result<Measurements> {
    let mut m = Measurements::default();
    let step = |name: &str| -> anyhow::Result<PathBuf> {
        let d = dir.join(name);
        std::fs::create_dir_all(&d)?;
        Ok(d)
    };
    let bar = spinner("lockstep: the course scenario, cameras at 30 Hz");
    let course_s = args.quick.then_some(30.0);
    m.course = Some(lockstep::run(
        &step("course")?,
        30.0,
        course_s,
        bus_number(0),
    )?);
    bar.finish_with_message("lockstep course: done");
    for &rate in &args.camera_rates {
        let bar = spinner(&format!(
            "lockstep: the course's first 30 s, cameras at {rate} Hz"
        ));
        m.camera_rates.push(lockstep::run(
            &step(&format!("cameras-{rate}hz"))?,
            rate,
            Some(30.0),
            bus_number(1),
        )?);
        bar.finish_with_message(format!("lockstep at {rate} Hz: done"));
    }
    let span_s = if args.quick { 10.0 } else { 60.0 };
    let bar = spinner(&format!("real time: the IMU at 1 kHz for {span_s:.0} s"));
    m.imu_jitter = Some(imu_jitter::run(
        &step("imu-jitter")?,
        span_s,
        bus_number(2),
    )?);
    bar.finish_with_message("IMU jitter: done");
    let bar = spinner("real time: the link path (hover, twice)");
    m.link_path = Some(link_path::run(&step("link-path")?, 50.0, bus_number(3))?);
    bar.finish_with_message("link path: done");
    Ok(m)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let out = benchmarks::output_dir();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let measurements_path = out.join("measurements.json");
    let measurements = if args.table_only {
        match std::fs::read_to_string(&measurements_path) {
            Ok(text) => serde_json::from_str(&text)
                .with_context(|| format!("reading {}", measurements_path.display()))?,
            Err(_) => Measurements::default(),
        }
    } else {
        let temporary;
        let dir = match &args.work_dir {
            Some(d) => d.clone(),
            None => {
                temporary = tempfile::tempdir()?;
                temporary.path().to_path_buf()
            }
        };
        let m = measure(&args, &dir)?;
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
