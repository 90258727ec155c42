//! The bench's renderer: both cameras of one capture (ray casting the textured world, then
//! the sensor's gain and noise), along `benchmarks/scene.toml`'s flight, at three sizes.

use std::time::Duration;

use bench::camera::CameraRig;
use benchmarks::flight::scene;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use protocol::SimTime;

fn render(c: &mut Criterion) {
    let mut g = c.benchmark_group("render");
    g.throughput(Throughput::Elements(1));
    for (width, height) in [(160, 120), (320, 240), (640, 480)] {
        let scene = scene(width, height).expect("the scene");
        let mut rig = CameraRig::new(&scene.cameras, scene.world.clone(), 1).expect("the rig");
        let period_us = (1e6 / scene.cameras.rate_hz).round() as u64;
        let captures = (scene.motion.duration_s * scene.cameras.rate_hz) as u64;
        let mut k = 0u64;
        g.bench_function(format!("pair_{width}x{height}"), |b| {
            b.iter(|| {
                // The pose along the flight, the time always forwards (a capture is due).
                let mut truth = scene
                    .motion
                    .truth(SimTime::from_micros(k % captures * period_us));
                truth.t_us = SimTime::from_micros(k * period_us);
                k += 1;
                rig.capture(&truth).expect("renders").expect("due")
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = render
}
criterion_main!(benches);
