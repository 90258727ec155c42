//! The ground station's vision per frame pair (section II: `cam_d` corners + LK, derotation,
//! outliers, Kalman fusion with the gyro, egomotion; `cam_f` mesh + LK, the fit of eq. 16,
//! η, S_o, the WMA and S1–S4) on one core, beside the baseline of one plain OpenCV
//! `calcOpticalFlowPyrLK` call on the same frames; then how the pipeline's cost grows with
//! the points tracked and the resolution.

use std::time::{Duration, Instant};

use benchmarks::flight::Flight;
use benchmarks::iterations::Iterations;
use benchmarks::plain_lk;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use groundstation::vision::VisionConfig;
use groundstation::vision::pipeline::Pipeline;

/// Runs the pipeline over the flight's pairs, one pair an iteration, each timed.
fn bench_pipeline(c: &mut Criterion, id: &str, flight: &Flight, config: VisionConfig) {
    let (group, function) = id.split_once('/').expect("group/function");
    let mut pipeline = Pipeline::new(config, true).expect("a valid configuration");
    let mut iterations = Iterations::new(id);
    let mut k = 0u64;
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(1));
    g.bench_function(function, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let pair = flight.pair(k);
                k += 1;
                let start = Instant::now();
                pipeline.on_rates(pair.down.capture, pair.rates_rad_s);
                pipeline.on_frame(&pair.down).expect("cam_d tracks");
                pipeline.on_frame(&pair.front).expect("cam_f tracks");
                total += iterations.record(start.elapsed());
            }
            total
        })
    });
    g.finish();
    iterations.write().expect("write the iterations");
}

/// One plain `calcOpticalFlowPyrLK` call between consecutive `cam_d` frames.
fn bench_plain_lk(c: &mut Criterion, flight: &Flight) {
    let id = "vision/plain_lk_320x240";
    let images: Vec<_> = (0..flight.len() as u64)
        .map(|k| plain_lk::image(&flight.pair(k).down).expect("an image"))
        .collect();
    let corners: Vec<_> = images
        .iter()
        .map(|i| plain_lk::corners(i).expect("corners"))
        .collect();
    let mut iterations = Iterations::new(id);
    let mut k = 0usize;
    let mut g = c.benchmark_group("vision");
    g.throughput(Throughput::Elements(1));
    g.bench_function("plain_lk_320x240", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let i = k % (images.len() - 1);
                k += 1;
                let start = Instant::now();
                let found =
                    plain_lk::track(&images[i], &images[i + 1], &corners[i]).expect("LK runs");
                total += iterations.record(start.elapsed());
                std::hint::black_box(found);
            }
            total
        })
    });
    g.finish();
    iterations.write().expect("write the iterations");
}

/// The mesh nearest `points` points at the image's 4:3.
fn mesh(points: usize) -> (usize, usize) {
    let rows = ((points as f64 * 3.0 / 4.0).sqrt().round() as usize).max(1);
    (points.div_ceil(rows), rows)
}

fn vision(c: &mut Criterion) {
    opencv::core::set_num_threads(1).expect("OpenCV on one thread");
    let flight = Flight::render(320, 240).expect("render the flight");
    bench_pipeline(
        c,
        "vision/pipeline_320x240",
        &flight,
        VisionConfig::default(),
    );
    bench_plain_lk(c, &flight);
    for points in [50, 100, 200, 400] {
        let mut config = VisionConfig::default();
        config.down.max_features = points as i32;
        config.down.min_tracked = points * 2 / 5;
        (config.front.mesh_cols, config.front.mesh_rows) = mesh(points);
        bench_pipeline(c, &format!("vision_points/{points}"), &flight, config);
    }
    for (width, height) in [(160, 120), (320, 240), (640, 480)] {
        let flight = Flight::render(width, height).expect("render the flight");
        bench_pipeline(
            c,
            &format!("vision_resolution/{width}x{height}"),
            &flight,
            VisionConfig::default(),
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(50)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = vision
}
criterion_main!(benches);
