//! The vehicle's two cameras on the simulation's schedule: at each capture time both
//! `cam_f` and `cam_d` are rendered from the true pose, the sensor model is applied, and the
//! truth of what the ground station should measure from them is computed. `cam_d` renders
//! on a thread of the rig's own (`rig/worker.rs`) while `cam_f` renders on the caller's.
//!
//! The configuration is the `[cameras]` section of the bench's TOML:
//!
//! ```toml
//! [cameras]
//! enabled = true
//! rate_hz = 30.0
//! front = { width = 320, height = 240, fov_x_rad = 1.5708 }
//! down = { width = 320, height = 240, fov_x_rad = 1.5708 }
//! sensor = { noise_sigma = 2.0, exposure_gain = 1.0 }
//! ```

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::link::bench::{FrameTruth, VehicleTruth};
use protocol::link::{CameraFrame, CameraId};
use serde::{Deserialize, Serialize};

use super::{CameraError, CameraModel, RenderConfig, Renderer, World, depth_along_axis, positive};
use worker::Worker;

/// One camera's image: size and field of view (the mount is fixed by the camera).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageConfig {
    /// Width, px.
    pub width: u16,
    /// Height, px.
    pub height: u16,
    /// Horizontal field of view, rad, in (0, π).
    pub fov_x_rad: f64,
}

impl Default for ImageConfig {
    fn default() -> Self {
        let model = CameraModel::default();
        Self {
            width: model.width,
            height: model.height,
            fov_x_rad: model.fov_x_rad,
        }
    }
}

impl ImageConfig {
    /// The camera of this image on `mount`.
    pub fn model(&self, mount: CameraId) -> CameraModel {
        CameraModel {
            width: self.width,
            height: self.height,
            fov_x_rad: self.fov_x_rad,
            mount,
        }
    }
}

/// The `[cameras]` section. Default: both cameras on, 320×240, 90°, 30 Hz, no noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CamerasConfig {
    /// Render and send the cameras (they need the link emulator).
    pub enabled: bool,
    /// Frame rate of both cameras, Hz (captures fall on IMU sample times).
    pub rate_hz: f64,
    /// `cam_f`.
    pub front: ImageConfig,
    /// `cam_d`.
    pub down: ImageConfig,
    /// Gain and noise of both sensors.
    pub sensor: RenderConfig,
}

impl Default for CamerasConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 30.0,
            front: ImageConfig::default(),
            down: ImageConfig::default(),
            sensor: RenderConfig::default(),
        }
    }
}

impl CamerasConfig {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("rate_hz", self.rate_hz)?;
        for (name, image, mount) in [
            ("front", &self.front, CameraId::Front),
            ("down", &self.down, CameraId::Down),
        ] {
            image.model(mount).validate().map_err(|e| within(e, name))?;
        }
        self.sensor.validate().map_err(|e| within(e, "sensor"))
    }
}

fn within(error: CameraError, section: &str) -> CameraError {
    match error {
        CameraError::Parameter {
            field,
            requirement,
            value,
        } => CameraError::Parameter {
            field: format!("{section}.{field}"),
            requirement,
            value,
        },
        other => other,
    }
}

/// One capture: a frame of each camera and their truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// `cam_f`'s frame.
    pub front: CameraFrame,
    /// `cam_d`'s frame.
    pub down: CameraFrame,
    /// What the ground station should measure from them.
    pub truth: FrameTruth,
}

/// The two cameras, the world they look at, and their schedule.
#[derive(Debug)]
pub struct CameraRig {
    world: Arc<World>,
    front: CameraModel,
    down: CameraModel,
    /// `cam_f`, on the caller's thread.
    front_camera: Camera,
    /// `cam_d`, on its own.
    down_camera: Worker,
    period_us: u64,
    next: SimTime,
    seq: u32,
}

/// One camera of the rig: its model, its renderer, and the sensor it images through.
#[derive(Debug)]
struct Camera {
    model: CameraModel,
    renderer: Renderer,
    sensor: RenderConfig,
    /// The sensor noise's seed.
    seed: u64,
}

/// The body→world attitude of `truth` (roll, pitch, yaw, ZYX).
fn attitude(truth: &VehicleTruth) -> UnitQuaternion<f64> {
    let [roll, pitch, yaw] = truth.attitude_rad;
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

impl CameraRig {
    /// The rig of `config` in `world`; the sensor noise is drawn from `seed`.
    pub fn new(config: &CamerasConfig, world: World, seed: u64) -> Result<Self, CameraError> {
        config.validate()?;
        world.validate()?;
        let world = Arc::new(world);
        let camera = |model: CameraModel| Camera {
            model,
            renderer: Renderer::default(),
            sensor: config.sensor,
            seed,
        };
        let (front, down) = (
            config.front.model(CameraId::Front),
            config.down.model(CameraId::Down),
        );
        Ok(Self {
            front_camera: camera(front),
            down_camera: Worker::spawn(camera(down), Arc::clone(&world))?,
            world,
            front,
            down,
            period_us: (1e6 / config.rate_hz).round().max(1.0) as u64,
            next: SimTime::ZERO,
            seq: 0,
        })
    }

    /// The world the cameras see.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Whether a capture is due at `t`.
    pub fn due(&self, t: SimTime) -> bool {
        t >= self.next
    }

    /// Captures both cameras at `truth.t_us` when due (the next capture is one period after
    /// the previous one's due time, so the rate holds on any sample grid).
    pub fn capture(&mut self, truth: &VehicleTruth) -> Result<Option<Capture>, CameraError> {
        let t = truth.t_us;
        if !self.due(t) {
            return Ok(None);
        }
        while self.next <= t {
            self.next = self.next + std::time::Duration::from_micros(self.period_us);
        }
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        // The two cameras render at once; `cam_d`, usually the quicker (the floor, few boxes),
        // on the thread that has to be woken, so that the caller seldom waits to be woken too.
        self.down_camera.start(truth, seq);
        let front = self.front_camera.frame(&self.world, truth, seq);
        let frame_truth = self.truth(truth, seq);
        let down = self.down_camera.finish();
        Ok(Some(Capture {
            front: front?,
            down: down?,
            truth: frame_truth,
        }))
    }

    /// The truth of the capture at `truth`: the flows of eq. 10 and 15 at `cam_d`'s image
    /// centre and η of eq. 19 on `cam_f`'s axis, from the body velocity and the depths.
    pub fn truth(&self, truth: &VehicleTruth, seq: u32) -> FrameTruth {
        let position = Vector3::from(truth.position_m);
        let q = attitude(truth);
        let v_body = q.inverse() * Vector3::from(truth.velocity_m_s);
        let depth_down_m = depth_along_axis(&self.world, &self.down, position, q);
        let depth_front_m = depth_along_axis(&self.world, &self.front, position, q);
        let focal_px = self.down.focal_px();
        FrameTruth {
            seq,
            capture_us: truth.t_us,
            body_velocity_m_s: v_body.into(),
            body_rates_rad_s: truth.body_rates_rad_s,
            depth_down_m,
            depth_front_m,
            frontal_distance_m: self.world.frontal_distance(position, q * Vector3::x()),
            nearest_obstacle_m: self.world.distance_to_nearest_box(position),
            flow_down_px_s: depth_down_m
                .map(|z| [-focal_px * v_body.x / z, -focal_px * v_body.y / z]),
            divergence_down_per_s: depth_down_m.map(|z| v_body.z / z),
            eta_per_s: depth_front_m.map(|d| v_body.x / d),
        }
    }
}

impl Camera {
    /// Frame `seq` of `world` at `truth`, through the sensor with noise drawn for `seq`.
    /// With motion blur on ([`RenderConfig::blur_samples`] above 1 and an exposure), the
    /// image is the mean of that many renders at poses spread evenly over the exposure,
    /// centred on the capture time: the pose moved by the true velocity and turned by the
    /// true body rates over each sample's offset.
    fn frame(
        &mut self,
        world: &World,
        truth: &VehicleTruth,
        seq: u32,
    ) -> Result<CameraFrame, CameraError> {
        let camera = &self.model;
        let len = usize::from(camera.width) * usize::from(camera.height);
        let mut pixels = vec![0u8; len];
        let position = Vector3::from(truth.position_m);
        let samples = self.sensor.blur_samples.max(1);
        if samples == 1 || self.sensor.exposure_s <= 0.0 {
            self.renderer
                .render(world, camera, position, attitude(truth), &mut pixels)?;
        } else {
            let velocity = Vector3::from(truth.velocity_m_s);
            let rates = Vector3::from(truth.body_rates_rad_s);
            let mut sum = vec![0u16; len];
            for k in 0..samples {
                let offset_s =
                    self.sensor.exposure_s * ((f64::from(k) + 0.5) / f64::from(samples) - 0.5);
                let turned = attitude(truth) * UnitQuaternion::from_scaled_axis(rates * offset_s);
                self.renderer.render(
                    world,
                    camera,
                    position + velocity * offset_s,
                    turned,
                    &mut pixels,
                )?;
                for (total, &p) in sum.iter_mut().zip(&pixels) {
                    *total += u16::from(p);
                }
            }
            let half = u32::from(samples) / 2;
            for (pixel, &total) in pixels.iter_mut().zip(&sum) {
                *pixel = ((u32::from(total) + half) / u32::from(samples)) as u8;
            }
        }
        let stream = u64::from(seq) << 1 | u64::from(camera.mount == CameraId::Down);
        self.sensor.apply(&mut pixels, self.seed, stream)?;
        Ok(CameraFrame {
            camera: camera.mount,
            seq,
            capture: truth.t_us,
            width: camera.width,
            height: camera.height,
            intrinsics: camera.intrinsics(),
            pixels,
        })
    }
}

mod worker;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::AxisBox;

    fn truth_at(t_us: u64, position_m: [f64; 3], velocity_m_s: [f64; 3]) -> VehicleTruth {
        VehicleTruth {
            t_us: SimTime::from_micros(t_us),
            position_m,
            velocity_m_s,
            attitude_rad: [0.0; 3],
            body_rates_rad_s: [0.0; 3],
            esc_commands: [0; 4],
        }
    }

    fn wall_at(x_m: f64) -> World {
        World {
            boxes: vec![AxisBox::new([x_m, -3.0, -3.0], [x_m + 0.2, 3.0, 0.0])],
            ..World::open_floor()
        }
    }

    /// The default cameras with sensor noise.
    fn noisy() -> CamerasConfig {
        CamerasConfig {
            sensor: RenderConfig {
                noise_sigma: 3.0,
                exposure_gain: 1.0,
                ..RenderConfig::ideal()
            },
            ..CamerasConfig::default()
        }
    }

    #[test]
    fn motion_blurs_the_frame_only_while_moving() {
        let with = |blur_samples, exposure_s| CamerasConfig {
            sensor: RenderConfig {
                blur_samples,
                exposure_s,
                ..RenderConfig::ideal()
            },
            ..CamerasConfig::default()
        };
        let down = |config: &CamerasConfig, velocity_m_s| {
            let mut rig = CameraRig::new(config, World::open_floor(), 1).unwrap();
            let truth = truth_at(0, [0.0, 0.0, -1.0], velocity_m_s);
            rig.capture(&truth).unwrap().unwrap().down.pixels
        };
        // The total variation across rows and columns: blur lowers it.
        let width = usize::from(CamerasConfig::default().down.width);
        let variation = |pixels: &[u8]| -> u64 {
            let across = |step: usize| -> u64 {
                pixels
                    .iter()
                    .zip(&pixels[step..])
                    .map(|(a, b)| u64::from(a.abs_diff(*b)))
                    .sum()
            };
            across(1) + across(width)
        };
        let sharp = with(1, 0.02);
        let blurred = with(4, 0.02);
        let still = [0.0; 3];
        assert_eq!(
            down(&sharp, still),
            down(&blurred, still),
            "no motion, no blur"
        );
        // 2 m/s at 1 m over 20 ms: a streak of 6.4 px on cam_d.
        let moving = [2.0, 0.0, 0.0];
        let (a, b) = (down(&sharp, moving), down(&blurred, moving));
        assert_ne!(a, b);
        assert!(
            variation(&b) < 9 * variation(&a) / 10,
            "{} {}",
            variation(&b),
            variation(&a)
        );
        assert!(
            RenderConfig {
                blur_samples: 0,
                ..RenderConfig::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn captures_at_the_frame_rate_on_a_500_hz_grid() {
        let mut rig = CameraRig::new(&CamerasConfig::default(), World::open_floor(), 1).unwrap();
        let mut times = Vec::new();
        for k in 0..500u64 {
            let truth = truth_at(k * 2000, [0.0, 0.0, -1.0], [0.0; 3]);
            if let Some(c) = rig.capture(&truth).unwrap() {
                assert_eq!(c.front.seq, c.down.seq);
                assert_eq!(c.truth.seq, c.front.seq);
                assert_eq!(c.front.capture, truth.t_us);
                times.push(truth.t_us.as_micros());
            }
        }
        // One second at 30 Hz: 30 captures, each on the first sample at or after k/30 s.
        assert_eq!(times.len(), 30);
        for (k, t) in times.iter().enumerate() {
            let due = k as u64 * 33_333;
            assert!(*t >= due && *t < due + 2000, "capture {k} at {t} µs");
        }
    }

    #[test]
    fn frames_carry_the_configured_size_and_intrinsics() {
        let config = CamerasConfig {
            front: ImageConfig {
                width: 160,
                height: 120,
                fov_x_rad: 1.2,
            },
            ..CamerasConfig::default()
        };
        let mut rig = CameraRig::new(&config, wall_at(3.0), 1).unwrap();
        let c = rig
            .capture(&truth_at(0, [0.0, 0.0, -1.0], [0.0; 3]))
            .unwrap()
            .unwrap();
        assert_eq!((c.front.width, c.front.height), (160, 120));
        assert_eq!(c.front.pixels.len(), 160 * 120);
        assert_eq!(c.front.camera, CameraId::Front);
        assert_eq!((c.down.width, c.down.height), (320, 240));
        assert_eq!(c.down.camera, CameraId::Down);
        let expected_fx = 80.0 / (0.6f64).tan();
        assert!((f64::from(c.front.intrinsics.fx_px) - expected_fx).abs() < 1e-3);
        // Both frames show structure.
        for frame in [&c.front, &c.down] {
            let min = frame.pixels.iter().min().unwrap();
            let max = frame.pixels.iter().max().unwrap();
            assert!(max - min > 50, "{:?}: {min}..{max}", frame.camera);
        }
    }

    #[test]
    fn the_truth_follows_from_the_geometry() {
        let rig = CameraRig::new(&CamerasConfig::default(), wall_at(4.0), 1).unwrap();
        // 1 m above the floor, 3 m from the wall, flying at 0.5 m/s forward, 0.2 m/s right
        // and 0.1 m/s down.
        let t = rig.truth(&truth_at(0, [1.0, 0.0, -1.0], [0.5, 0.2, 0.1]), 7);
        assert_eq!(t.seq, 7);
        assert!((t.depth_down_m.unwrap() - 1.0).abs() < 1e-9);
        assert!((t.depth_front_m.unwrap() - 3.0).abs() < 1e-9);
        assert!((t.frontal_distance_m.unwrap() - 3.0).abs() < 1e-9);
        assert!((t.eta_per_s.unwrap() - 0.5 / 3.0).abs() < 1e-9);
        let f = 160.0; // 320 px over 90°
        let flow = t.flow_down_px_s.unwrap();
        assert!((flow[0] + f * 0.5).abs() < 1e-6 && (flow[1] + f * 0.2).abs() < 1e-6);
        assert!((t.divergence_down_per_s.unwrap() - 0.1).abs() < 1e-9);
        // Nothing ahead: no η.
        let open = CameraRig::new(&CamerasConfig::default(), World::open_floor(), 1).unwrap();
        let t = open.truth(&truth_at(0, [1.0, 0.0, -1.0], [0.5, 0.0, 0.0]), 0);
        assert_eq!((t.eta_per_s, t.frontal_distance_m), (None, None));
    }

    #[test]
    fn the_same_seed_gives_the_same_noisy_frames() {
        let config = noisy();
        let frames = |seed| {
            let mut rig = CameraRig::new(&config, World::open_floor(), seed).unwrap();
            rig.capture(&truth_at(0, [0.0, 0.0, -1.0], [0.0; 3]))
                .unwrap()
                .unwrap()
        };
        assert_eq!(frames(3), frames(3));
        assert_ne!(frames(3).down.pixels, frames(4).down.pixels);
    }

    #[test]
    fn the_down_camera_s_thread_gives_the_frame_the_caller_s_thread_would() {
        let config = noisy();
        let world = wall_at(3.0);
        let mut rig = CameraRig::new(&config, world.clone(), 5).unwrap();
        let mut down = Camera {
            model: config.down.model(CameraId::Down),
            renderer: Renderer::default(),
            sensor: config.sensor,
            seed: 5,
        };
        for k in 0..4u64 {
            let truth = truth_at(k * 40_000, [0.3 * k as f64, 0.1, -1.0], [0.0; 3]);
            let capture = rig.capture(&truth).unwrap().unwrap();
            let seq = capture.truth.seq;
            assert_eq!(capture.down, down.frame(&world, &truth, seq).unwrap());
        }
    }

    #[test]
    fn a_dropped_rig_ends_its_thread() {
        let rig = CameraRig::new(&CamerasConfig::default(), World::open_floor(), 1).unwrap();
        let world = Arc::downgrade(&rig.world);
        assert_eq!(world.strong_count(), 2, "the rig's and its thread's");
        drop(rig);
        // Dropping joins the thread, which held the other reference.
        assert_eq!(world.strong_count(), 0);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let config = CamerasConfig {
            down: ImageConfig {
                fov_x_rad: 4.0,
                ..ImageConfig::default()
            },
            ..CamerasConfig::default()
        };
        let error = CameraRig::new(&config, World::open_floor(), 1).unwrap_err();
        assert!(error.to_string().starts_with("down.fov_x_rad"), "{error}");
        let config = CamerasConfig {
            rate_hz: 0.0,
            ..CamerasConfig::default()
        };
        let error = CameraRig::new(&config, World::open_floor(), 1).unwrap_err();
        assert!(error.to_string().starts_with("rate_hz"), "{error}");
    }
}
