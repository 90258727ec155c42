//! Rendered sequences with known motion (`bench render`): the camera rig flown along an
//! analytic trajectory, no vehicle, no dynamics, no processes, recorded as the ground station
//! would receive it over a perfect link, for offline tests of the vision
//! (`groundstation replay`).
//!
//! The scene is a TOML file with the bench's `[cameras]` and `[world]` sections and a
//! `[motion]` section:
//!
//! ```toml
//! [motion]
//! duration_s = 4.0
//! telemetry_rate_hz = 50.0
//! initial_position_m = [0.0, 0.0, -1.0]   # world frame x fwd, y right, z down: 1 m up
//! velocity_m_s = [0.5, 0.0, 0.0]          # constant, world frame
//! roll = { amplitude_rad = 0.0873, frequency_hz = 0.5, phase_rad = 0.0 }
//! pitch = { amplitude_rad = 0.0873, frequency_hz = 0.5, phase_rad = 1.0 }
//! ```
//!
//! On the IMU's 500 Hz grid, from 0 to `duration_s`, the vehicle's true state is built from
//! the motion: position p₀ + v·t, attitude ZYX (φ, θ, 0) with φ = A sin(2πft + ϕ) (the same
//! for θ), and the body rates of that attitude with zero yaw rate, p = φ̇, q = θ̇ cos φ,
//! r = −θ̇ sin φ. The rig captures both cameras at its rate, and telemetry goes out at
//! `telemetry_rate_hz` with the true rates (the gyro the vision fuses), attitude and
//! altitude, as the vehicle would send it.
//!
//! The recording ([`protocol::link::recording`]): frames on `gcs/rx/camera/front` and
//! `gcs/rx/camera/down`, telemetry on `gcs/rx/telemetry`, each capture's
//! [`FrameTruth`] on `bench/truth/frame`, every sample delivered at its own stamp.

use std::io::{Seek, Write};
use std::path::Path;
use std::time::Duration;

use protocol::SimTime;
use protocol::config_file::{self, ConfigFileError};
use protocol::link::bench::{FrameTruth, VehicleTruth};
use protocol::link::codec::encode_json;
use protocol::link::recording::{ChannelId, Format, RecordingError, RecordingWriter, relative_key};
use protocol::link::vehicle_to_gcs::{Failsafe, FlightMode, LoopStats, Telemetry};
use protocol::link::{BenchTopic, CameraId, KeyError, Keys, LinkTopic};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::{CameraError, CameraRig, CamerasConfig, Capture, World};

/// A sequence that cannot be rendered or recorded.
#[derive(Debug, Error)]
pub enum SequenceError {
    /// The scene's cameras or world.
    #[error("the scene: {0}")]
    Camera(#[from] CameraError),
    /// Writing the recording.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A message that does not encode (a non-finite value).
    #[error("encoding a message: {0}")]
    Json(#[from] serde_json::Error),
    /// The vehicle name of the keys.
    #[error(transparent)]
    Key(#[from] KeyError),
}

/// A sinusoidal oscillation of one angle: A sin(2πft + ϕ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillation {
    /// A, rad, below 1 (about 57°).
    pub amplitude_rad: f64,
    /// f, Hz.
    pub frequency_hz: f64,
    /// ϕ, rad.
    #[serde(default)]
    pub phase_rad: f64,
}

impl Oscillation {
    /// The angle and its rate at `t_s`, rad and rad/s.
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        let w = std::f64::consts::TAU * self.frequency_hz;
        let arg = w * t_s + self.phase_rad;
        (
            self.amplitude_rad * arg.sin(),
            self.amplitude_rad * w * arg.cos(),
        )
    }

    fn validate(&self, field: &str) -> Result<(), String> {
        let checks = [
            (
                "amplitude_rad",
                self.amplitude_rad,
                (0.0..1.0).contains(&self.amplitude_rad),
                "in [0, 1)",
            ),
            (
                "frequency_hz",
                self.frequency_hz,
                self.frequency_hz.is_finite() && self.frequency_hz >= 0.0,
                "zero or more and finite",
            ),
            (
                "phase_rad",
                self.phase_rad,
                self.phase_rad.is_finite(),
                "finite",
            ),
        ];
        for (name, value, ok, requirement) in checks {
            if !ok {
                return Err(format!("{field}.{name} must be {requirement}, not {value}"));
            }
        }
        Ok(())
    }
}

/// The `[motion]` section: straight at constant velocity, level or oscillating in roll and
/// pitch. Default: 4 s hovering 1 m above the floor, telemetry at 50 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Length of the sequence, s.
    pub duration_s: f64,
    /// Rate of the telemetry, Hz (on the 500 Hz grid).
    pub telemetry_rate_hz: f64,
    /// Position at t = 0, world frame (x forward, y right, z down), m.
    pub initial_position_m: [f64; 3],
    /// Constant velocity, world frame, m/s.
    pub velocity_m_s: [f64; 3],
    /// Roll oscillation; none: level.
    pub roll: Option<Oscillation>,
    /// Pitch oscillation; none: level.
    pub pitch: Option<Oscillation>,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            duration_s: 4.0,
            telemetry_rate_hz: 50.0,
            initial_position_m: [0.0, 0.0, -1.0],
            velocity_m_s: [0.0; 3],
            roll: None,
            pitch: None,
        }
    }
}

impl MotionConfig {
    /// Checks every field; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(format!(
                "duration_s must be in (0, 3600], not {}",
                self.duration_s
            ));
        }
        let grid_hz = 1e6 / Sequence::STEP_US as f64;
        if !(self.telemetry_rate_hz > 0.0 && self.telemetry_rate_hz <= grid_hz) {
            return Err(format!(
                "telemetry_rate_hz must be in (0, {grid_hz}], not {}",
                self.telemetry_rate_hz
            ));
        }
        for (name, v) in [
            ("initial_position_m", self.initial_position_m),
            ("velocity_m_s", self.velocity_m_s),
        ] {
            if let Some(k) = (0..3).find(|&k| !v[k].is_finite()) {
                return Err(format!("{name}[{k}] must be finite, not {}", v[k]));
            }
        }
        let end_z = self.initial_position_m[2] + self.velocity_m_s[2] * self.duration_s;
        if self.initial_position_m[2] >= 0.0 || end_z >= 0.0 {
            return Err(format!(
                "the motion must stay above the floor (z < 0, z down): z goes from {} to {end_z} m",
                self.initial_position_m[2]
            ));
        }
        for (name, oscillation) in [("roll", self.roll), ("pitch", self.pitch)] {
            if let Some(o) = oscillation {
                o.validate(name)?;
            }
        }
        Ok(())
    }

    /// The true state at `t`: position, velocity, attitude ZYX (φ, θ, 0) and the body rates
    /// of that attitude with zero yaw rate, p = φ̇, q = θ̇ cos φ, r = −θ̇ sin φ.
    pub fn truth(&self, t: SimTime) -> VehicleTruth {
        let t_s = t.as_secs_f64();
        let level = |o: Option<Oscillation>| o.map_or((0.0, 0.0), |o| o.at(t_s));
        let (roll, roll_rate) = level(self.roll);
        let (pitch, pitch_rate) = level(self.pitch);
        let p0 = self.initial_position_m;
        let v = self.velocity_m_s;
        VehicleTruth {
            t_us: t,
            position_m: [0, 1, 2].map(|k| p0[k] + v[k] * t_s),
            velocity_m_s: v,
            attitude_rad: [roll, pitch, 0.0],
            body_rates_rad_s: [roll_rate, pitch_rate * roll.cos(), -pitch_rate * roll.sin()],
            esc_commands: [0; 4],
        }
    }
}

/// A scene file: what the cameras are and see, and how they move.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// The two cameras, as in the bench's TOML.
    pub cameras: CamerasConfig,
    /// The floor, ceiling and boxes, as in the bench's TOML.
    pub world: World,
    /// The known motion.
    pub motion: MotionConfig,
}

impl SceneConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !self.cameras.enabled {
            return Err("cameras.enabled is false: there is nothing to render".into());
        }
        self.cameras
            .validate()
            .map_err(|e| format!("cameras.{e}"))?;
        self.world.validate().map_err(|e| format!("world.{e}"))?;
        self.motion.validate().map_err(|e| format!("motion.{e}"))
    }

    /// Reads and checks a scene file.
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        config_file::load(path, Self::validate)
    }
}

/// What happens at one instant of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Its time.
    pub t: SimTime,
    /// The telemetry the vehicle sends then, if due.
    pub telemetry: Option<Telemetry>,
    /// The capture of both cameras, if due.
    pub capture: Option<Box<Capture>>,
}

/// The sequence: the motion sampled on the 500 Hz grid, the rig and the telemetry on their
/// schedules.
#[derive(Debug)]
pub struct Sequence {
    motion: MotionConfig,
    rig: CameraRig,
    steps: u64,
    step: u64,
    telemetry_period_us: u64,
    next_telemetry: SimTime,
    telemetry_seq: u64,
}

impl Sequence {
    /// The grid's period: the IMU's 500 Hz, µs.
    pub const STEP_US: u64 = 2000;

    /// The sequence of `scene`; the sensor noise is drawn from `seed`.
    pub fn new(scene: &SceneConfig, seed: u64) -> Result<Self, SequenceError> {
        Ok(Self {
            motion: scene.motion,
            rig: CameraRig::new(&scene.cameras, scene.world.clone(), seed)?,
            steps: SimTime::from_secs_f64(scene.motion.duration_s).as_micros() / Self::STEP_US + 1,
            step: 0,
            telemetry_period_us: (1e6 / scene.motion.telemetry_rate_hz).round() as u64,
            next_telemetry: SimTime::ZERO,
            telemetry_seq: 0,
        })
    }

    /// The number of grid instants, from 0 to the duration.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The next instant; `None` after the last.
    pub fn next_step(&mut self) -> Result<Option<Step>, SequenceError> {
        if self.step >= self.steps {
            return Ok(None);
        }
        let t = SimTime::from_micros(self.step * Self::STEP_US);
        self.step += 1;
        let truth = self.motion.truth(t);
        let telemetry = (t >= self.next_telemetry).then(|| {
            while self.next_telemetry <= t {
                self.next_telemetry =
                    self.next_telemetry + Duration::from_micros(self.telemetry_period_us);
            }
            self.telemetry_seq += 1;
            telemetry(&truth, self.telemetry_seq - 1, self.step)
        });
        let capture = self.rig.capture(&truth)?.map(Box::new);
        Ok(Some(Step {
            t,
            telemetry,
            capture,
        }))
    }
}

/// The telemetry message number `seq` of a vehicle in `truth` after `control_steps` steps:
/// hovering, armed, no failsafe, the true attitude and rates, altitude −z.
fn telemetry(truth: &VehicleTruth, seq: u64, control_steps: u64) -> Telemetry {
    Telemetry {
        t_us: truth.t_us,
        seq,
        attitude_rad: truth.attitude_rad,
        body_rates_rad_s: truth.body_rates_rad_s,
        altitude_m: -truth.position_m[2],
        vertical_speed_m_s: -truth.velocity_m_s[2],
        mode: FlightMode::Hovering,
        armed: true,
        failsafe: Failsafe::None,
        last_command: None,
        loop_stats: LoopStats {
            control_steps,
            max_step_gap_us: if control_steps > 1 {
                Sequence::STEP_US
            } else {
                0
            },
            ..LoopStats::default()
        },
    }
}

/// What a recorded sequence holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderSummary {
    /// Grid instants.
    pub steps: u64,
    /// Captures of both cameras.
    pub captures: u64,
    /// Telemetry messages.
    pub telemetry: u64,
}

/// The recording's channels.
struct Channels {
    telemetry: ChannelId,
    front: ChannelId,
    down: ChannelId,
    truth: ChannelId,
}

impl Channels {
    fn add<W: Write + Seek>(writer: &mut RecordingWriter<W>) -> Result<Self, SequenceError> {
        let keys = Keys::new(Keys::DEFAULT_VEHICLE)?;
        let mut channel = |key: String, format: Format| -> Result<ChannelId, SequenceError> {
            Ok(writer.channel(relative_key(&key)?, &format)?)
        };
        Ok(Self {
            telemetry: channel(keys.rx(LinkTopic::Telemetry), Format::json::<Telemetry>())?,
            front: channel(
                keys.rx(LinkTopic::Camera(CameraId::Front)),
                Format::camera_frame(),
            )?,
            down: channel(
                keys.rx(LinkTopic::Camera(CameraId::Down)),
                Format::camera_frame(),
            )?,
            truth: channel(
                keys.bench(BenchTopic::FrameTruth),
                Format::json::<FrameTruth>(),
            )?,
        })
    }
}

/// Records `sequence` to `writer` as a perfect link delivers it (each sample at its own
/// stamp; at one instant telemetry, then `cam_f`, `cam_d`, the truth), calling `progress`
/// with each instant done; finishes the recording.
pub fn record<W: Write + Seek>(
    mut sequence: Sequence,
    mut writer: RecordingWriter<W>,
    mut progress: impl FnMut(u64),
) -> Result<RenderSummary, SequenceError> {
    let channels = Channels::add(&mut writer)?;
    let mut summary = RenderSummary {
        steps: 0,
        captures: 0,
        telemetry: 0,
    };
    while let Some(step) = sequence.next_step()? {
        if let Some(t) = &step.telemetry {
            writer.write(channels.telemetry, step.t, t.t_us, &encode_json(t)?)?;
            summary.telemetry += 1;
        }
        if let Some(capture) = &step.capture {
            for (channel, frame) in [
                (channels.front, &capture.front),
                (channels.down, &capture.down),
            ] {
                writer.write(channel, step.t, frame.capture, &frame.encode())?;
            }
            let truth: &FrameTruth = &capture.truth;
            writer.write(
                channels.truth,
                step.t,
                truth.capture_us,
                &encode_json(truth)?,
            )?;
            summary.captures += 1;
        }
        summary.steps += 1;
        progress(summary.steps);
    }
    writer.finish()?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use nalgebra::{UnitQuaternion, Vector3};
    use protocol::link::CameraFrame;
    use protocol::link::codec::decode_json;
    use protocol::link::recording::RecordingReader;

    use super::*;
    use crate::camera::AxisBox;

    fn oscillating() -> MotionConfig {
        MotionConfig {
            velocity_m_s: [0.5, 0.1, -0.05],
            roll: Some(Oscillation {
                amplitude_rad: 0.0873,
                frequency_hz: 0.5,
                phase_rad: 0.0,
            }),
            pitch: Some(Oscillation {
                amplitude_rad: 0.2,
                frequency_hz: 0.7,
                phase_rad: 1.0,
            }),
            ..MotionConfig::default()
        }
    }

    #[test]
    fn positions_and_angles_follow_the_motion() {
        let m = oscillating();
        let truth = m.truth(SimTime::from_secs_f64(2.5));
        let expected = [0.5 * 2.5, 0.1 * 2.5, -1.0 - 0.05 * 2.5];
        for (p, e) in truth.position_m.iter().zip(expected) {
            assert!((p - e).abs() < 1e-12, "{p} vs {e}");
        }
        assert_eq!(truth.velocity_m_s, [0.5, 0.1, -0.05]);
        let w = std::f64::consts::TAU * 0.5;
        assert!((truth.attitude_rad[0] - 0.0873 * (w * 2.5).sin()).abs() < 1e-12);
        let w = std::f64::consts::TAU * 0.7;
        assert!((truth.attitude_rad[1] - 0.2 * (w * 2.5 + 1.0).sin()).abs() < 1e-12);
        assert_eq!(truth.attitude_rad[2], 0.0);
        // Level without oscillations.
        let level = MotionConfig::default().truth(SimTime::from_secs_f64(1.0));
        assert_eq!(level.attitude_rad, [0.0; 3]);
        assert_eq!(level.body_rates_rad_s, [0.0; 3]);
        assert_eq!(level.position_m, [0.0, 0.0, -1.0]);
    }

    /// The body rates are those that turn the attitude: R(t)ᵀ R(t + h) ≈ exp(h [ω]×).
    #[test]
    fn body_rates_are_the_derivative_of_the_attitude() {
        let m = oscillating();
        let q = |t: f64| {
            let a = m.truth(SimTime::from_secs_f64(t)).attitude_rad;
            UnitQuaternion::from_euler_angles(a[0], a[1], a[2])
        };
        let h = 1e-5;
        for t in [0.1, 0.77, 1.3, 2.9] {
            let rates = Vector3::from(m.truth(SimTime::from_secs_f64(t)).body_rates_rad_s);
            // Central difference in the body frame at t.
            let numeric = (q(t).inverse() * q(t + h)).scaled_axis()
                - (q(t).inverse() * q(t - h)).scaled_axis();
            let numeric = numeric / (2.0 * h);
            assert!(
                (numeric - rates).norm() < 1e-6,
                "t {t}: {numeric:?} vs {rates:?}"
            );
            assert!(
                rates[2].abs() > 1e-4,
                "a yaw rate from the roll-pitch coupling"
            );
        }
    }

    #[test]
    fn bad_motions_name_the_field() {
        let bad = |m: MotionConfig| m.validate().unwrap_err();
        assert!(
            bad(MotionConfig {
                duration_s: 0.0,
                ..MotionConfig::default()
            })
            .starts_with("duration_s")
        );
        assert!(
            bad(MotionConfig {
                telemetry_rate_hz: 1000.0,
                ..MotionConfig::default()
            })
            .starts_with("telemetry_rate_hz")
        );
        assert!(
            bad(MotionConfig {
                velocity_m_s: [f64::NAN, 0.0, 0.0],
                ..MotionConfig::default()
            })
            .starts_with("velocity_m_s[0]")
        );
        // Descending 0.5 m/s for 4 s from 1 m: through the floor.
        assert!(
            bad(MotionConfig {
                velocity_m_s: [0.0, 0.0, 0.5],
                ..MotionConfig::default()
            })
            .contains("floor")
        );
        let mut m = oscillating();
        m.pitch.as_mut().unwrap().amplitude_rad = 2.0;
        assert!(bad(m).starts_with("pitch.amplitude_rad"));
        MotionConfig::default().validate().unwrap();
        oscillating().validate().unwrap();
    }

    #[test]
    fn the_documented_scene_parses() {
        let doc = crate::config::doc_example(include_str!("sequence.rs"), "[motion]");
        let scene: SceneConfig = toml::from_str(&doc).unwrap();
        scene.validate().unwrap();
        assert_eq!(scene.motion.velocity_m_s, [0.5, 0.0, 0.0]);
        assert_eq!(scene.motion.pitch.unwrap().phase_rad, 1.0);
        let unknown = toml::from_str::<SceneConfig>("[motion]\nspeed = 1\n").unwrap_err();
        assert!(unknown.to_string().contains("speed"), "{unknown}");
    }

    #[test]
    fn the_shipped_scenes_are_valid() {
        let dir = Path::new(
            &std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        )
        .join("../scenes");
        for name in ["oscillating-forward.toml", "wall-approach.toml"] {
            SceneConfig::load(&dir.join(name)).unwrap();
        }
    }

    /// A small scene: 160×120 cameras at 30 Hz, 0.3 s towards a wall.
    fn small_scene() -> SceneConfig {
        let mut scene = SceneConfig {
            world: World {
                boxes: vec![AxisBox::new([3.0, -3.0, -3.0], [3.2, 3.0, 0.0])],
                ..World::open_floor()
            },
            motion: MotionConfig {
                duration_s: 0.3,
                velocity_m_s: [0.5, 0.0, 0.0],
                ..oscillating()
            },
            ..SceneConfig::default()
        };
        for image in [&mut scene.cameras.front, &mut scene.cameras.down] {
            image.width = 160;
            image.height = 120;
        }
        scene
    }

    #[test]
    fn the_recording_is_what_a_perfect_link_delivers() {
        let sequence = Sequence::new(&small_scene(), 1).unwrap();
        assert_eq!(sequence.steps(), 151);
        let writer = RecordingWriter::new(Cursor::new(Vec::new())).unwrap();
        let mut done = 0;
        let summary = record(sequence, writer, |k| done = k).unwrap();
        assert_eq!(done, 151);
        // 0 to 0.3 s: captures at 0, 1/30, ..., 9/30 s; telemetry every 20 ms.
        assert_eq!(
            summary,
            RenderSummary {
                steps: 151,
                captures: 10,
                telemetry: 16
            }
        );
    }

    #[test]
    fn recorded_samples_decode_and_carry_their_stamps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.mcap");
        let sequence = Sequence::new(&small_scene(), 1).unwrap();
        record(sequence, RecordingWriter::create(&path).unwrap(), |_| {}).unwrap();
        let reader = RecordingReader::open(&path).unwrap();
        assert_eq!(
            reader.keys(),
            [
                "bench/truth/frame",
                "gcs/rx/camera/down",
                "gcs/rx/camera/front",
                "gcs/rx/telemetry"
            ]
        );
        let mut last = 0;
        let mut seqs = Vec::new();
        for sample in reader {
            let sample = sample.unwrap();
            assert!(sample.log_time_ns >= last);
            last = sample.log_time_ns;
            assert_eq!(sample.publish_time_ns, sample.log_time_ns);
            match sample.key.as_str() {
                "gcs/rx/telemetry" => {
                    let t: Telemetry = decode_json(&sample.data).unwrap();
                    assert_eq!(t.t_us.as_micros() * 1000, sample.log_time_ns);
                    assert_eq!(t.altitude_m, 1.0);
                    let truth = oscillating().truth(t.t_us);
                    // JSON keeps 17 digits: equal to the last bit or so.
                    for k in 0..3 {
                        assert!((t.body_rates_rad_s[k] - truth.body_rates_rad_s[k]).abs() < 1e-12);
                        assert!((t.attitude_rad[k] - truth.attitude_rad[k]).abs() < 1e-12);
                    }
                }
                "bench/truth/frame" => {
                    let t: FrameTruth = decode_json(&sample.data).unwrap();
                    seqs.push(t.seq);
                    let d = t.depth_front_m.unwrap();
                    // The wall 3 m − x ahead, seen along an axis tilted by up to 0.23 rad.
                    let ahead = 3.0 - 0.5 * t.capture_us.as_secs_f64();
                    assert!(
                        d >= ahead - 1e-9 && d <= ahead / 0.23f64.cos(),
                        "{d} for {ahead}"
                    );
                }
                key => {
                    let frame = CameraFrame::decode(&sample.data).unwrap();
                    assert_eq!(key.ends_with("front"), frame.camera == CameraId::Front);
                    assert_eq!(frame.capture.as_micros() * 1000, sample.log_time_ns);
                    assert_eq!((frame.width, frame.height), (160, 120));
                }
            }
        }
        assert_eq!(seqs, (0..10).collect::<Vec<u32>>());
    }
}
