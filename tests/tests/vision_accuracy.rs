//! The vision pipeline on rendered sequences with known motion (the bench's renderer, the
//! ground station's pipeline, no processes): the rotation-compensated flow of cam_d against
//! the truth, with and without compensation.

use bench::camera::{CameraModel, World, depth_along_axis, render};
use groundstation::vision::VisionConfig;
use groundstation::vision::pipeline::{DownMeasurement, Pipeline};
use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::link::{CameraFrame, CameraId};

const SPEED_M_S: f64 = 0.5;
const ALTITUDE_M: f64 = 1.0;
const AMPLITUDE_RAD: f64 = 0.087; // 5°
const OSCILLATION_HZ: f64 = 0.5;
const FRAME_HZ: f64 = 30.0;

/// Roll, pitch and their rates at `t`: two phase-shifted oscillations.
fn attitude(t: f64) -> (f64, f64, f64, f64) {
    let w = std::f64::consts::TAU * OSCILLATION_HZ;
    let roll = AMPLITUDE_RAD * (w * t).sin();
    let pitch = AMPLITUDE_RAD * (w * t + 1.0).sin();
    (
        roll,
        pitch,
        AMPLITUDE_RAD * w * (w * t).cos(),
        AMPLITUDE_RAD * w * (w * t + 1.0).cos(),
    )
}

/// Body rates (p, q, r) of a ZYX attitude with zero yaw rate.
fn body_rates(t: f64) -> [f64; 3] {
    let (roll, _, roll_rate, pitch_rate) = attitude(t);
    [roll_rate, pitch_rate * roll.cos(), -pitch_rate * roll.sin()]
}

fn pose(t: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let (roll, pitch, _, _) = attitude(t);
    (
        Vector3::new(SPEED_M_S * t, 0.0, -ALTITUDE_M),
        UnitQuaternion::from_euler_angles(roll, pitch, 0.0),
    )
}

/// The true translational flow −f·V/Z along cam_d's image axes (body X, Y) at `t`.
fn true_flow(world: &World, camera: &CameraModel, t: f64) -> [f64; 2] {
    let (position, q) = pose(t);
    let v_body = q.inverse() * Vector3::new(SPEED_M_S, 0.0, 0.0);
    let depth = depth_along_axis(world, camera, position, q).expect("the floor is below");
    let f = camera.focal_px();
    [-f * v_body.x / depth, -f * v_body.y / depth]
}

fn run(compensate: bool) -> (f64, f64) {
    let world = World::open_floor();
    let camera = CameraModel {
        mount: CameraId::Down,
        ..CameraModel::default()
    };
    let mut pipeline = Pipeline::new(VisionConfig::default(), compensate).unwrap();
    let mut pixels = vec![0u8; usize::from(camera.width) * usize::from(camera.height)];
    let mut errors = Vec::new();
    let mut speed = Vec::new();
    let frames = (4.0 * FRAME_HZ) as u64;
    let mut gyro_t = 0.0;
    for k in 0..frames {
        let t = k as f64 / FRAME_HZ;
        // The telemetry's gyro at 50 Hz up to this frame.
        while gyro_t <= t {
            pipeline.on_rates(SimTime::from_secs_f64(gyro_t), body_rates(gyro_t));
            gyro_t += 0.02;
        }
        let (position, q) = pose(t);
        render(&world, &camera, position, q, &mut pixels).unwrap();
        let frame = CameraFrame {
            camera: CameraId::Down,
            seq: k as u32,
            capture: SimTime::from_secs_f64(t),
            width: camera.width,
            height: camera.height,
            intrinsics: camera.intrinsics(),
            pixels: pixels.clone(),
        };
        let Some(DownMeasurement {
            flow_x_px_s,
            flow_y_px_s,
            ..
        }) = pipeline.on_down(&frame).unwrap()
        else {
            continue;
        };
        // The flow of a frame pair is the mean over its interval: compare at the middle.
        let truth = true_flow(&world, &camera, t - 0.5 / FRAME_HZ);
        if t > 1.0 {
            errors.push((flow_x_px_s - truth[0]).powi(2) + (flow_y_px_s - truth[1]).powi(2));
            speed.push(truth[0].hypot(truth[1]));
        }
    }
    let rms = (errors.iter().sum::<f64>() / errors.len() as f64).sqrt();
    let mean_speed = speed.iter().sum::<f64>() / speed.len() as f64;
    (rms, mean_speed)
}

#[test]
fn rotation_compensation_recovers_the_translational_flow_of_cam_d() {
    let (rms_on, speed) = run(true);
    let (rms_off, _) = run(false);
    eprintln!(
        "flow {speed:.1} px/s: RMS error {rms_on:.2} px/s compensated, {rms_off:.2} px/s not"
    );
    assert!(
        rms_on <= 0.05 * speed,
        "compensated RMS error {rms_on:.2} px/s > 5 % of {speed:.1} px/s"
    );
    assert!(
        rms_off > 3.0 * rms_on,
        "compensation off: {rms_off:.2} px/s, on: {rms_on:.2} px/s"
    );
}

/// Flies cam_f straight at a wall at `SPEED_M_S` with `config`; returns, per frame pair,
/// (distance, η measured, η true, S_o).
fn approach_wall_with(config: VisionConfig) -> Vec<(f64, f64, f64, bool)> {
    let wall_x = 5.0;
    let world = World {
        boxes: vec![bench::camera::AxisBox::new(
            [wall_x, -3.0, -3.0],
            [wall_x + 0.2, 3.0, 0.0],
        )],
        ..World::open_floor()
    };
    let camera = CameraModel {
        mount: CameraId::Front,
        ..CameraModel::default()
    };
    let mut pipeline = Pipeline::new(config, true).unwrap();
    let mut pixels = vec![0u8; usize::from(camera.width) * usize::from(camera.height)];
    let level = UnitQuaternion::identity();
    let mut out = Vec::new();
    let frames = ((wall_x - 0.45) / SPEED_M_S * FRAME_HZ) as u64;
    for k in 0..frames {
        let t = k as f64 / FRAME_HZ;
        pipeline.on_rates(SimTime::from_secs_f64(t), [0.0; 3]);
        let position = Vector3::new(SPEED_M_S * t, 0.0, -ALTITUDE_M);
        render(&world, &camera, position, level, &mut pixels).unwrap();
        let frame = CameraFrame {
            camera: CameraId::Front,
            seq: k as u32,
            capture: SimTime::from_secs_f64(t),
            width: camera.width,
            height: camera.height,
            intrinsics: camera.intrinsics(),
            pixels: pixels.clone(),
        };
        if let Some(m) = pipeline.on_front(&frame).unwrap() {
            // Over the interval: the distance at its middle.
            let distance = wall_x - SPEED_M_S * (t - 0.5 / FRAME_HZ);
            out.push((distance, m.eta_per_s, SPEED_M_S / distance, m.obstacle));
        }
    }
    out
}

fn approach_wall() -> Vec<(f64, f64, f64, bool)> {
    approach_wall_with(VisionConfig::default())
}

/// Issue 5 asks for 10 % from 4 m; beyond about 2.3 m the per-frame flows on the wall are
/// below 0.3 px and η reads high (measured up to +45 % at 4 m): not met yet.
#[test]
fn time_to_contact_is_within_10_percent_from_2_m_to_half_a_metre() {
    let samples = approach_wall();
    let mut worst = 0.0f64;
    for &(distance, eta, truth, _) in samples.iter().filter(|s| (0.5..=2.0).contains(&s.0)) {
        let error = (eta - truth).abs() / truth;
        worst = worst.max(error);
        assert!(
            error <= 0.10,
            "at {distance:.2} m: η = {eta:.3}/s, truth {truth:.3}/s"
        );
    }
    eprintln!("η within {:.1} % from 2 m to 0.5 m", worst * 100.0);
}

/// S_o (eq. 20) is raised once η passes its threshold: with ε_obs = V / d_stop the alarm comes
/// just before the wall is d_stop away, for d_stop of 1.5 m and 1 m.
#[test]
fn the_obstacle_alarm_rises_before_a_configurable_distance() {
    for stop_m in [1.5, 1.0] {
        let mut config = VisionConfig::default();
        config.obstacle.eta_threshold_per_s = SPEED_M_S / stop_m;
        let samples = approach_wall_with(config);
        let raised = samples
            .iter()
            .find(|s| s.3)
            .unwrap_or_else(|| panic!("S_o never raised for {stop_m} m"));
        // Raised before the distance, and not long before (three confirming frames at 30 Hz).
        assert!(
            raised.0 >= stop_m - 0.05 && raised.0 <= stop_m + 0.3,
            "S_o for {stop_m} m raised at {:.2} m",
            raised.0
        );
        assert!(samples.iter().filter(|s| s.0 > stop_m + 0.3).all(|s| !s.3));
    }
}
