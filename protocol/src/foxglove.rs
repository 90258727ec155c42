//! Foxglove views of our messages: the `foxglove.*` protobuf schemas (from the `foxglove`
//! crate) that the run recordings and the ground station's live view publish, so that the
//! Foxglove app shows the cameras, the flow vectors, the pose and the logs without a plugin.
//!
//! Frames of reference (`frame_id`s):
//!
//! | frame | what | axes |
//! |---|---|---|
//! | `map` | the display root | x forward, y left, z up (Foxglove's default up) |
//! | `world` | the bench's world frame | x forward, y right, z down |
//! | `base_link` | the body frame | X forward, Y right, Z down |
//! | `cam_front`, `cam_down` | the cameras' optical frames | x right, y down in the image, z along the optical axis |
//!
//! `map → world` is a half turn about x; `base_link → cam_*` are the fixed mounts of the
//! paper's Fig. 1 (bench/src/camera/pinhole.rs).

use foxglove::Encode;
use foxglove::messages::{
    CameraCalibration, CircleAnnotation, Color, FrameTransform, ImageAnnotations, Log, Point2,
    PointsAnnotation, Quaternion, RawImage, TextAnnotation, Timestamp, Vector3, log::Level,
    points_annotation::Type,
};

pub use foxglove::Schema;

use crate::link::camera_frame::{CameraFrame, CameraId};
use crate::link::diagnostics::FrameDiagnostics;
use crate::time::SimTime;

/// The display root: z up.
pub const MAP_FRAME: &str = "map";
/// The bench's world frame: z down.
pub const WORLD_FRAME: &str = "world";
/// The body frame.
pub const BODY_FRAME: &str = "base_link";

/// How long a flow vector is drawn: the displacement over this time, s.
pub const FLOW_ARROW_S: f64 = 0.5;

/// A camera's optical frame: `cam_front` or `cam_down`.
pub fn camera_frame_id(camera: CameraId) -> &'static str {
    match camera {
        CameraId::Front => "cam_front",
        CameraId::Down => "cam_down",
    }
}

/// Simulation time as a Foxglove timestamp (simulation time counts from 0, not 1970).
pub fn timestamp(t: SimTime) -> Timestamp {
    let us = t.as_micros();
    Timestamp::new_checked(
        u32::try_from(us / 1_000_000).unwrap_or(u32::MAX),
        (us % 1_000_000) as u32 * 1000,
    )
    .unwrap_or(Timestamp::MAX)
}

/// The schema of a Foxglove message type (`foxglove.RawImage`, …; encoding `protobuf`, a
/// serialized `FileDescriptorSet`).
pub fn schema<T: Encode>() -> Option<Schema> {
    T::get_schema()
}

/// A message's protobuf bytes.
pub fn encode<T: Encode>(message: &T) -> Result<Vec<u8>, T::Error> {
    let mut buf = Vec::with_capacity(message.encoded_len().unwrap_or(256));
    message.encode(&mut buf)?;
    Ok(buf)
}

/// A frame's pixels as a `mono8` image in its camera's optical frame, stamped at capture.
pub fn raw_image(frame: &CameraFrame) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(frame.capture)),
        frame_id: camera_frame_id(frame.camera).into(),
        width: u32::from(frame.width),
        height: u32::from(frame.height),
        encoding: "mono8".into(),
        step: u32::from(frame.width),
        data: frame.pixels.clone().into(),
    }
}

/// A frame's pinhole intrinsics (no distortion), for the 3D panel's image projection.
pub fn camera_calibration(frame: &CameraFrame) -> CameraCalibration {
    let i = frame.intrinsics;
    let (fx, fy, cx, cy) = (
        f64::from(i.fx_px),
        f64::from(i.fy_px),
        f64::from(i.cx_px),
        f64::from(i.cy_px),
    );
    CameraCalibration {
        timestamp: Some(timestamp(frame.capture)),
        frame_id: camera_frame_id(frame.camera).into(),
        width: u32::from(frame.width),
        height: u32::from(frame.height),
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}

/// The vision's flow field over its frame: each tracked point as a dot and its flow as a
/// segment of [`FLOW_ARROW_S`] seconds of displacement; the focus of expansion as a circle;
/// η and ε_obs (eq. 19–20) as text, red when η is over the threshold.
pub fn flow_annotations(diag: &FrameDiagnostics) -> ImageAnnotations {
    let stamp = Some(timestamp(diag.capture_us));
    let point = |p: [f64; 2]| Point2 { x: p[0], y: p[1] };
    let segments: Vec<Point2> = diag
        .points_px
        .iter()
        .zip(&diag.flow_px_s)
        .flat_map(|(p, f)| {
            [
                point(*p),
                point([p[0] + f[0] * FLOW_ARROW_S, p[1] + f[1] * FLOW_ARROW_S]),
            ]
        })
        .collect();
    let dots = PointsAnnotation {
        timestamp: stamp,
        r#type: Type::Points as i32,
        points: diag.points_px.iter().copied().map(point).collect(),
        outline_color: color(0.2, 0.6, 1.0),
        thickness: 3.0,
        ..Default::default()
    };
    let vectors = PointsAnnotation {
        timestamp: stamp,
        r#type: Type::LineList as i32,
        points: segments,
        outline_color: color(1.0, 0.85, 0.0),
        thickness: 1.5,
        ..Default::default()
    };
    let circles = diag
        .foe_px
        .map(|foe| CircleAnnotation {
            timestamp: stamp,
            position: Some(point(foe)),
            diameter: 12.0,
            thickness: 2.0,
            outline_color: color(1.0, 0.2, 0.8),
            ..Default::default()
        })
        .into_iter()
        .collect();
    let texts = diag
        .eta_per_s
        .map(|eta| {
            let over = eta > diag.eta_threshold_per_s;
            TextAnnotation {
                timestamp: stamp,
                position: Some(point([4.0, 14.0])),
                text: format!("eta {eta:.3} /s (eps_obs {:.3})", diag.eta_threshold_per_s),
                font_size: 12.0,
                text_color: if over {
                    color(1.0, 0.2, 0.2)
                } else {
                    color(1.0, 1.0, 1.0)
                },
                background_color: Some(Color {
                    r: 0.0,
                    g: 0.0,
                    b: 0.0,
                    a: 0.6,
                }),
                ..Default::default()
            }
        })
        .into_iter()
        .collect();
    ImageAnnotations {
        timestamp: stamp,
        circles,
        points: vec![dots, vectors],
        texts,
        metadata: Vec::new(),
    }
}

/// How serious a [`log`] line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// Routine: a transition, a command.
    Info,
    /// Worth a look: a failsafe, a refused command.
    Warning,
    /// Something failed: a crash.
    Error,
}

/// A log line from `name` (`bench`, `vehicle`, `groundstation`) at `t`.
pub fn log(t: SimTime, severity: Severity, name: &str, message: String) -> Log {
    let level = match severity {
        Severity::Info => Level::Info,
        Severity::Warning => Level::Warning,
        Severity::Error => Level::Error,
    };
    Log {
        timestamp: Some(timestamp(t)),
        level: level as i32,
        message,
        name: name.into(),
        file: String::new(),
        line: 0,
    }
}

/// The unit quaternion of roll, pitch, yaw (rad; Z-Y-X: yaw about z, then pitch, then roll)
/// as Foxglove's (x, y, z, w).
pub fn quaternion_rpy(rpy_rad: [f64; 3]) -> Quaternion {
    let [r, p, y] = rpy_rad.map(|a| a * 0.5);
    let (sr, cr, sp, cp, sy, cy) = (r.sin(), r.cos(), p.sin(), p.cos(), y.sin(), y.cos());
    Quaternion {
        x: sr * cp * cy - cr * sp * sy,
        y: cr * sp * cy + sr * cp * sy,
        z: cr * cp * sy - sr * sp * cy,
        w: cr * cp * cy + sr * sp * sy,
    }
}

/// The pose of `child` in `parent` at `t`: its origin at `translation_m`, its axes turned by
/// `rotation`.
pub fn transform(
    t: SimTime,
    parent: &str,
    child: &str,
    translation_m: [f64; 3],
    rotation: Quaternion,
) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t)),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 {
            x: translation_m[0],
            y: translation_m[1],
            z: translation_m[2],
        }),
        rotation: Some(rotation),
    }
}

/// The fixed transforms at `t`: `map → world` (a half turn about x, so that the world's z
/// down shows down) and the two camera mounts `base_link → cam_*`.
pub fn static_transforms(t: SimTime) -> [FrameTransform; 3] {
    let half_turn_x = Quaternion {
        x: 1.0,
        y: 0.0,
        z: 0.0,
        w: 0.0,
    };
    // cam_front: (x, y, z)_cam = (Y, Z, X)_body, a rotation whose columns are the body
    // coordinates of the camera axes: [[0,0,1],[1,0,0],[0,1,0]], quaternion (½)(1,1,1,1).
    let front = Quaternion {
        x: 0.5,
        y: 0.5,
        z: 0.5,
        w: 0.5,
    };
    let identity = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
    [
        transform(t, MAP_FRAME, WORLD_FRAME, [0.0; 3], half_turn_x),
        transform(
            t,
            BODY_FRAME,
            camera_frame_id(CameraId::Front),
            [0.0; 3],
            front,
        ),
        transform(
            t,
            BODY_FRAME,
            camera_frame_id(CameraId::Down),
            [0.0; 3],
            identity,
        ),
    ]
}

#[cfg(test)]
mod tests {
    use foxglove::Decode;

    use super::*;
    use crate::link::camera_frame::Intrinsics;

    fn frame() -> CameraFrame {
        CameraFrame {
            camera: CameraId::Front,
            seq: 3,
            capture: SimTime::from_micros(1_500_250),
            width: 4,
            height: 2,
            intrinsics: Intrinsics {
                fx_px: 100.0,
                fy_px: 100.0,
                cx_px: 2.0,
                cy_px: 1.0,
            },
            pixels: (0..8).collect(),
        }
    }

    /// Rotates `v` by the unit quaternion `q`.
    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        let m = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        [0, 1, 2].map(|i| (0..3).map(|j| m[i][j] * v[j]).sum())
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-12)
    }

    #[test]
    fn an_image_round_trips_through_its_schema() {
        let image = raw_image(&frame());
        let bytes = encode(&image).unwrap();
        let back = RawImage::decode(bytes.as_slice()).unwrap();
        assert_eq!(back, image);
        assert_eq!((back.width, back.height, back.step), (4, 2, 4));
        assert_eq!(back.encoding, "mono8");
        assert_eq!(back.frame_id, "cam_front");
        let stamp = back.timestamp.unwrap();
        assert_eq!((stamp.sec(), stamp.nsec()), (1, 500_250_000));
        let schema = schema::<RawImage>().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            ("foxglove.RawImage", "protobuf")
        );
        let calibration = camera_calibration(&frame());
        assert_eq!(calibration.k[2], 2.0);
        assert_eq!(calibration.p.len(), 12);
    }

    #[test]
    fn flow_vectors_are_segments_of_their_displacement() {
        let diag = FrameDiagnostics {
            t_us: SimTime::from_micros(1_550_000),
            camera: CameraId::Front,
            frame_seq: 3,
            capture_us: SimTime::from_micros(1_500_000),
            width: 4,
            height: 2,
            points_px: vec![[1.0, 1.0], [3.0, 0.0]],
            flow_px_s: vec![[2.0, -4.0], [0.0, 0.0]],
            eta_per_s: Some(0.3),
            eta_threshold_per_s: 0.25,
            foe_px: Some([2.0, 1.0]),
            front: None,
        };
        let a = flow_annotations(&diag);
        assert_eq!(a.points[0].points.len(), 2);
        let segments = &a.points[1].points;
        assert_eq!(segments.len(), 4);
        assert_eq!(
            (segments[1].x, segments[1].y),
            (1.0 + 2.0 * FLOW_ARROW_S, 1.0 - 4.0 * FLOW_ARROW_S)
        );
        assert_eq!(a.circles.len(), 1);
        assert!(a.texts[0].text.contains("0.300"));
        assert_eq!(
            a.texts[0].text_color.unwrap().g,
            0.2,
            "over the threshold: red"
        );
    }

    #[test]
    fn the_mounts_and_the_attitude_turn_the_right_way() {
        let [map, front, down] = static_transforms(SimTime::ZERO);
        // The world's z (down) is the map's −z.
        assert!(close(
            rotate(map.rotation.as_ref().unwrap(), [0.0, 0.0, 1.0]),
            [0.0, 0.0, -1.0]
        ));
        // cam_front's optical axis is the body's X, its image x the body's Y.
        let q = front.rotation.unwrap();
        assert!(close(rotate(&q, [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
        assert!(close(rotate(&q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert!(close(
            rotate(&down.rotation.unwrap(), [1.0, 2.0, 3.0]),
            [1.0, 2.0, 3.0]
        ));
        // A yaw of 90° turns the nose (X) to the world's y; a pitch up of 90° turns it to −z.
        let yaw = quaternion_rpy([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!(close(rotate(&yaw, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        let pitch = quaternion_rpy([0.0, std::f64::consts::FRAC_PI_2, 0.0]);
        assert!(close(rotate(&pitch, [1.0, 0.0, 0.0]), [0.0, 0.0, -1.0]));
        let roll = quaternion_rpy([std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
        assert!(close(rotate(&roll, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
    }

    #[test]
    fn logs_carry_their_time_and_level() {
        let line = log(
            SimTime::from_micros(2_000_000),
            Severity::Warning,
            "vehicle",
            "failsafe".into(),
        );
        assert_eq!(line.level, Level::Warning as i32);
        assert_eq!(line.timestamp.unwrap().sec(), 2);
        let back = Log::decode(encode(&line).unwrap().as_slice()).unwrap();
        assert_eq!(back.message, "failsafe");
    }
}
