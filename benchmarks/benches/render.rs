//! The bench's renderer: both cameras of one capture (ray casting the textured world, then
//! the sensor's gain and noise), along `benchmarks/scene.toml`'s flight, at three sizes; and
//! each camera's image alone (no sensor model, one thread) at 320×240.

use std::time::Duration;

use bench::camera::{CameraRig, Renderer};
use benchmarks::flight::scene;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::link::CameraId;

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
    let scene = scene(320, 240).expect("the scene");
    let period_us = (1e6 / scene.cameras.rate_hz).round() as u64;
    let captures = (scene.motion.duration_s * scene.cameras.rate_hz) as u64;
    for (name, mount, image) in [
        ("front", CameraId::Front, scene.cameras.front),
        ("down", CameraId::Down, scene.cameras.down),
    ] {
        let camera = image.model(mount);
        let mut renderer = Renderer::default();
        let mut pixels = vec![0u8; usize::from(image.width) * usize::from(image.height)];
        let mut k = 0u64;
        g.bench_function(format!("{name}_320x240"), |b| {
            b.iter(|| {
                let truth = scene
                    .motion
                    .truth(SimTime::from_micros(k % captures * period_us));
                k += 1;
                let [roll, pitch, yaw] = truth.attitude_rad;
                renderer
                    .render(
                        &scene.world,
                        &camera,
                        Vector3::from(truth.position_m),
                        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
                        &mut pixels,
                    )
                    .expect("renders");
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
