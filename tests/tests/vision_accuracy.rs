//! The vision pipeline on rendered sequences with known motion (the bench's renderer, the
//! ground station's pipeline, no processes): the rotation-compensated flow of cam_d against
//! the truth, with and without compensation; cam_f's η and S_o flying at a wall, and the
//! avoidance alarms S1–S4 sliding or climbing past obstacles whose edges are known.

use bench::camera::{AxisBox, CameraModel, Renderer, World, depth_along_axis};
use groundstation::vision::VisionConfig;
use groundstation::vision::alarms::AvoidanceSignal;
use groundstation::vision::pipeline::{DownMeasurement, FrontMeasurement, Pipeline};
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
    let mut renderer = Renderer::default();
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
        renderer
            .render(&world, &camera, position, q, &mut pixels)
            .unwrap();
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

/// cam_f's frames, level, along `position(t)` in `world` at `FRAME_HZ` for `duration_s`,
/// through a pipeline with `config`: each frame pair's capture time and measurement.
fn fly_front(
    world: &World,
    config: VisionConfig,
    duration_s: f64,
    position: impl Fn(f64) -> Vector3<f64>,
) -> Vec<(f64, FrontMeasurement)> {
    let camera = CameraModel {
        mount: CameraId::Front,
        ..CameraModel::default()
    };
    let mut pipeline = Pipeline::new(config, true).unwrap();
    let mut renderer = Renderer::default();
    let mut pixels = vec![0u8; usize::from(camera.width) * usize::from(camera.height)];
    let mut out = Vec::new();
    for k in 0..(duration_s * FRAME_HZ) as u64 {
        let t = k as f64 / FRAME_HZ;
        pipeline.on_rates(SimTime::from_secs_f64(t), [0.0; 3]);
        renderer
            .render(
                world,
                &camera,
                position(t),
                UnitQuaternion::identity(),
                &mut pixels,
            )
            .unwrap();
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
            out.push((t, m));
        }
    }
    out
}

/// A wall across the way, its face at `x_m`: 12 m wide, 4 m tall.
fn wall_at(x_m: f64) -> AxisBox {
    AxisBox::new([x_m, -6.0, -4.0], [x_m + 0.2, 6.0, 0.0])
}

/// The wall's face in the approaches, m ahead of the start.
const WALL_X_M: f64 = 6.0;

/// Flies cam_f straight at a wall `WALL_X_M` ahead at `SPEED_M_S` with `config`, to
/// 0.45 m; returns, per frame pair, (capture time, η, S_o).
fn approach_wall_with(config: VisionConfig) -> Vec<(f64, Option<f64>, bool)> {
    let world = World {
        boxes: vec![wall_at(WALL_X_M)],
        ..World::open_floor()
    };
    let duration_s = (WALL_X_M - 0.45) / SPEED_M_S;
    fly_front(&world, config, duration_s, |t| {
        Vector3::new(SPEED_M_S * t, 0.0, -ALTITUDE_M)
    })
    .into_iter()
    .map(|(t, m)| (t, m.eta_per_s, m.obstacle))
    .collect()
}

/// The wall's distance at `t_s`, m.
fn wall_distance_m(t_s: f64) -> f64 {
    WALL_X_M - SPEED_M_S * t_s
}

/// Issue 5: η within 10 % from 4 m to 0.5 m. At 4 m and 0.5 m/s a mesh point moves about
/// 0.25 px a frame at 30 Hz; the tracker lengthens its baseline to up to 8 frames then, and
/// the fit leaves out the floor the mesh sees below a far wall. η is for the frame's
/// capture time, so the truth is V / d then.
#[test]
fn time_to_contact_is_within_10_percent_from_4_m_to_half_a_metre() {
    let mut worst = (0.0f64, 0.0);
    let mut checked = 0;
    for (t, eta, _) in approach_wall_with(VisionConfig::default()) {
        let distance = wall_distance_m(t);
        if !(0.5..=4.0).contains(&distance) {
            continue;
        }
        let truth = SPEED_M_S / distance;
        let eta = eta.unwrap_or_else(|| panic!("at {distance:.2} m: η unknown"));
        let error = (eta - truth).abs() / truth;
        if error > worst.0 {
            worst = (error, distance);
        }
        checked += 1;
        assert!(
            error <= 0.10,
            "at {distance:.2} m: η = {eta:.3}/s, truth {truth:.3}/s"
        );
    }
    assert!(checked >= 200, "{checked} frames from 4 m to 0.5 m");
    eprintln!(
        "η within {:.1} % from 4 m to 0.5 m (worst at {:.2} m)",
        worst.0 * 100.0,
        worst.1
    );
}

/// S_o (eq. 20) is raised once η passes its threshold: with ε_obs = V / d_stop the alarm comes
/// just before the wall is d_stop away, for d_stop of 1.5 m and 1 m. The distance is the
/// wall's at the capture of the frame that raised it.
#[test]
fn the_obstacle_alarm_rises_before_a_configurable_distance() {
    for stop_m in [1.5, 1.0] {
        let mut config = VisionConfig::default();
        config.obstacle.eta_threshold_per_s = SPEED_M_S / stop_m;
        let samples: Vec<(f64, bool)> = approach_wall_with(config)
            .into_iter()
            .map(|(t, _, raised)| (wall_distance_m(t), raised))
            .collect();
        let raised = samples
            .iter()
            .find(|s| s.1)
            .unwrap_or_else(|| panic!("S_o never raised for {stop_m} m"));
        eprintln!("S_o for {stop_m} m raised at {:.3} m", raised.0);
        // Raised before the distance, and not long before (within 0.2 s at 0.5 m/s).
        assert!(
            raised.0 >= stop_m && raised.0 <= stop_m + 0.1,
            "S_o for {stop_m} m raised at {:.2} m",
            raised.0
        );
        assert!(samples.iter().filter(|s| s.0 > stop_m + 0.1).all(|s| !s.1));
    }
}

/// The avoidance speed, m/s.
const AVOID_M_S: f64 = 0.3;

/// An avoidance manoeuvre of cam_f's vehicle, level.
#[derive(Clone, Copy)]
enum Manoeuvre {
    /// Along body Y at 1 m above the floor (S1/S2); the coordinate is y.
    Slide,
    /// Straight up (S3/S4); the coordinate is the altitude.
    Climb,
}

/// Flies `manoeuvre` from `start_m` at `speed_m_s` (signed) for `duration_s` in front of
/// `world`. Checks that the outcome latches, that the other axis decides nothing and that
/// S_o stays down (nothing comes closer ahead); returns the outcome and how far past
/// `edge_m` the optical axis was when it was decided, m (positive: past it).
fn avoid(
    world: &World,
    manoeuvre: Manoeuvre,
    start_m: f64,
    speed_m_s: f64,
    duration_s: f64,
    edge_m: f64,
) -> (AvoidanceSignal, f64) {
    let at_m = |t: f64| start_m + speed_m_s * t;
    let samples = fly_front(
        world,
        VisionConfig::default(),
        duration_s,
        |t| match manoeuvre {
            Manoeuvre::Slide => Vector3::new(0.0, at_m(t), -ALTITUDE_M),
            Manoeuvre::Climb => Vector3::new(0.0, 0.0, -at_m(t)),
        },
    );
    let mut outcome = None;
    for (t, m) in &samples {
        let (this, other) = match manoeuvre {
            Manoeuvre::Slide => (m.lateral, m.vertical),
            Manoeuvre::Climb => (m.vertical, m.lateral),
        };
        assert_eq!(other, None, "at {t:.2} s: the other axis decided");
        assert!(!m.obstacle, "at {t:.2} s: S_o raised");
        match (outcome, this) {
            (None, Some(signal)) => outcome = Some((signal, *t)),
            (Some((first, _)), now) => assert_eq!(now, Some(first), "at {t:.2} s: not latched"),
            (None, None) => {}
        }
    }
    let (signal, t) = outcome.expect("an outcome");
    (signal, (at_m(t) - edge_m) * speed_m_s.signum())
}

/// S1 (eq. 23): sliding at 0.3 m/s 1.2 m in front of a box narrower than the way, the
/// background 6 m away: the box's edge is passed when the optical axis clears it; S1 comes
/// after that, within 30 cm, and never S2. Both ways, so that the sign does not matter. (The
/// fit holds the box's surface until the background holds 60 % of the mesh, its edge a
/// tenth of the mesh's width past the middle, 14 cm at 1.2 m; then the fall must reach 60 %
/// of the reference.)
#[test]
fn s1_rises_once_a_box_passed_sideways_is_cleared() {
    for direction in [1.0f64, -1.0] {
        let edge_m = 0.6 * direction;
        let other_side_m = -2.0 * direction;
        let world = World {
            boxes: vec![
                AxisBox::new(
                    [1.2, edge_m.min(other_side_m), -2.0],
                    [1.6, edge_m.max(other_side_m), 0.0],
                ),
                wall_at(6.0),
            ],
            ..World::open_floor()
        };
        let speed_m_s = AVOID_M_S * direction;
        let (signal, past_m) = avoid(&world, Manoeuvre::Slide, -edge_m, speed_m_s, 6.0, edge_m);
        eprintln!(
            "sliding {direction:+}: {signal:?} {:.1} cm past the box's edge",
            past_m * 100.0
        );
        assert_eq!(signal, AvoidanceSignal::Crossed);
        assert!(
            past_m > 0.0 && past_m <= 0.30,
            "{past_m:.2} m past the edge"
        );
    }
}

/// S2 (eq. 24): sliding along a wall too wide, 1.5 m away, that steps forward to 1 m at
/// y = 0.6 m (an inside corner: the way sideways closes in): once the nearer part fills
/// the middle of the view the flow rises above its reference, then e falls back as the WMA
/// catches up: S2, never S1.
#[test]
fn s2_rises_along_a_wall_too_wide_that_comes_nearer() {
    let edge_m = 0.6;
    let world = World {
        boxes: vec![
            wall_at(1.5),
            AxisBox::new([1.0, edge_m, -4.0], [1.5, 6.0, 0.0]),
        ],
        ..World::open_floor()
    };
    let (signal, past_m) = avoid(&world, Manoeuvre::Slide, -0.6, AVOID_M_S, 6.0, edge_m);
    eprintln!("{signal:?} {:.1} cm past the step", past_m * 100.0);
    assert_eq!(signal, AvoidanceSignal::Blocked);
    assert!(past_m > 0.0 && past_m <= 0.4, "{past_m:.2} m past the step");
}

/// S3 (eq. 25): climbing at 0.3 m/s from 0.9 m, 1.2 m in front of a wall 1.5 m tall with
/// a far wall behind: S3 once the optical axis clears the top, within 25 cm (the mesh is
/// half as tall as wide: the held surface gives way 5 cm past the middle); never S4.
#[test]
fn s3_rises_once_a_low_wall_is_climbed_over() {
    let top_m = 1.5;
    let world = World {
        boxes: vec![
            AxisBox::new([1.2, -6.0, -top_m], [1.6, 6.0, 0.0]),
            wall_at(6.0),
        ],
        ..World::open_floor()
    };
    let (signal, past_m) = avoid(&world, Manoeuvre::Climb, 0.9, AVOID_M_S, 4.0, top_m);
    eprintln!("{signal:?} {:.1} cm above the top", past_m * 100.0);
    assert_eq!(signal, AvoidanceSignal::Crossed);
    assert!(
        past_m > 0.0 && past_m <= 0.25,
        "{past_m:.2} m above the top"
    );
}

/// S4 (eq. 26): climbing in front of a wall 1.5 m away spanning the height, whose upper
/// part, from 1.5 m up, overhangs to 1 m away: S4, never S3.
#[test]
fn s4_rises_in_front_of_a_wall_too_tall_that_comes_nearer() {
    let edge_m = 1.5;
    let world = World {
        boxes: vec![
            wall_at(1.5),
            AxisBox::new([1.0, -6.0, -4.0], [1.5, 6.0, -edge_m]),
        ],
        ..World::open_floor()
    };
    let (signal, past_m) = avoid(&world, Manoeuvre::Climb, 0.9, AVOID_M_S, 4.0, edge_m);
    eprintln!(
        "{signal:?} {:.1} cm above the overhang's edge",
        past_m * 100.0
    );
    assert_eq!(signal, AvoidanceSignal::Blocked);
    assert!(
        past_m > 0.0 && past_m <= 0.4,
        "{past_m:.2} m above the edge"
    );
}
