//! Renders `scene.toml`'s flight with each camera alone (one thread, one `Renderer` kept from
//! frame to frame, as the bench keeps it), then the sensor's noise on each frame; prints the
//! fastest, the first quartile and the median time of each, and a checksum of the images
//! before and after the noise.
//!
//! For changes to the renderer: an unchanged checksum says the images are bit for bit the
//! same; the fastest frame is the figure least moved by a shared host; and under
//! `valgrind --tool=callgrind` (`FRAMES=30` against `FRAMES=90`: the difference is the steady
//! state) the instructions a pixel do not move with the host at all.
//!
//! ```sh
//! cargo run --release -p benchmarks --example render_frames            # 360 frames a camera
//! FRAMES=90 CAMERA=down target/release/examples/render_frames
//! ```

use std::hash::{DefaultHasher, Hasher};
use std::time::Instant;

use anyhow::Context;
use bench::camera::Renderer;
use benchmarks::flight::scene;
use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::link::CameraId;

fn main() -> anyhow::Result<()> {
    let frames: u64 = match std::env::var("FRAMES") {
        Ok(n) => n.parse().context("FRAMES: a count of frames")?,
        Err(_) => 360,
    };
    let only = std::env::var("CAMERA").ok();
    let scene = scene(320, 240)?;
    let period_us = (1e6 / scene.cameras.rate_hz).round() as u64;
    let captures = (scene.motion.duration_s * scene.cameras.rate_hz) as u64;
    for (name, mount, image) in [
        ("front", CameraId::Front, scene.cameras.front),
        ("down", CameraId::Down, scene.cameras.down),
    ] {
        if only.as_deref().is_some_and(|camera| camera != name) {
            continue;
        }
        let camera = image.model(mount);
        let mut renderer = Renderer::default();
        let mut pixels = vec![0u8; usize::from(image.width) * usize::from(image.height)];
        let (mut render_ms, mut noise_ms) = (Vec::new(), Vec::new());
        let (mut ideal, mut noisy) = (DefaultHasher::new(), DefaultHasher::new());
        for k in 0..frames {
            let truth = scene
                .motion
                .truth(SimTime::from_micros(k % captures * period_us));
            let [roll, pitch, yaw] = truth.attitude_rad;
            let start = Instant::now();
            renderer.render(
                &scene.world,
                &camera,
                Vector3::from(truth.position_m),
                UnitQuaternion::from_euler_angles(roll, pitch, yaw),
                &mut pixels,
            )?;
            render_ms.push(start.elapsed().as_secs_f64() * 1e3);
            ideal.write(&pixels);
            let start = Instant::now();
            scene.cameras.sensor.apply(&mut pixels, 1, k)?;
            noise_ms.push(start.elapsed().as_secs_f64() * 1e3);
            noisy.write(&pixels);
        }
        println!(
            "{name}: render {}; noise {}; images {:016x}, with noise {:016x}",
            spread(&mut render_ms),
            spread(&mut noise_ms),
            ideal.finish(),
            noisy.finish()
        );
    }
    Ok(())
}

/// The fastest, first quartile and median of `times_ms`.
fn spread(times_ms: &mut [f64]) -> String {
    times_ms.sort_by(f64::total_cmp);
    match times_ms {
        [] => "no frames".into(),
        _ => format!(
            "fastest {:.3} ms, p25 {:.3} ms, median {:.3} ms",
            times_ms[0],
            times_ms[times_ms.len() / 4],
            times_ms[times_ms.len() / 2]
        ),
    }
}
