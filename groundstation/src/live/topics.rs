//! What the live view publishes where, and the conversions `protocol::foxglove` does not
//! already give: the body's pose from telemetry, the log lines of events and transitions, and
//! the clock that says when the fixed transforms are due again. No I/O.

use std::time::Duration;

use foxglove::Schema;
use foxglove::messages::{FrameTransform, Log};
use protocol::SimTime;
use protocol::foxglove::{BODY_FRAME, Severity, WORLD_FRAME, log, quaternion_rpy, transform};
use protocol::link::CameraId;
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::vehicle_to_gcs::{self, Event, Telemetry};

/// The name the ground station's own log lines carry.
pub const STATION_NAME: &str = "groundstation";

/// The name the vehicle's events carry.
pub const VEHICLE_NAME: &str = "vehicle";

/// A topic of the live view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LiveTopic {
    /// A camera's frames, `foxglove.RawImage` (mono8).
    Image(CameraId),
    /// A camera's intrinsics, `foxglove.CameraCalibration`, with each frame.
    Calibration(CameraId),
    /// The vision's flow field over a camera's frames, `foxglove.ImageAnnotations`.
    Flow(CameraId),
    /// The same diagnostics as JSON ([`protocol::link::diagnostics::FrameDiagnostics`]).
    FrameDiagnostics(CameraId),
    /// Every guidance message sent up, JSON ([`protocol::link::gcs_to_vehicle::Guidance`]).
    Guidance,
    /// The vehicle's telemetry, JSON ([`Telemetry`]).
    Telemetry,
    /// `foxglove.FrameTransform`: `world → base_link` from telemetry and the fixed frames.
    Transforms,
    /// `foxglove.Log`: transitions, vehicle events, operator outcomes.
    Log,
    /// The navigation's transitions, JSON ([`NavTransition`]).
    Transition,
}

impl LiveTopic {
    /// Every topic.
    pub const ALL: [LiveTopic; 13] = [
        LiveTopic::Image(CameraId::Front),
        LiveTopic::Image(CameraId::Down),
        LiveTopic::Calibration(CameraId::Front),
        LiveTopic::Calibration(CameraId::Down),
        LiveTopic::Flow(CameraId::Front),
        LiveTopic::Flow(CameraId::Down),
        LiveTopic::FrameDiagnostics(CameraId::Front),
        LiveTopic::FrameDiagnostics(CameraId::Down),
        LiveTopic::Guidance,
        LiveTopic::Telemetry,
        LiveTopic::Transforms,
        LiveTopic::Log,
        LiveTopic::Transition,
    ];

    /// The topic's name, e.g. `camera/front/image`, `gcs/tx/guidance`: the name of the same
    /// channel in a run's recording (bench/src/recorder), so one layout serves both.
    pub fn name(self) -> String {
        match self {
            LiveTopic::Image(c) => format!("camera/{}/image", c.name()),
            LiveTopic::Calibration(c) => format!("camera/{}/calibration", c.name()),
            LiveTopic::Flow(c) => format!("camera/{}/flow", c.name()),
            LiveTopic::FrameDiagnostics(c) => format!("gcs/diag/frame/{}", c.name()),
            LiveTopic::Guidance => "gcs/tx/guidance".into(),
            LiveTopic::Telemetry => "gcs/rx/telemetry".into(),
            LiveTopic::Transforms => "tf".into(),
            LiveTopic::Log => "log".into(),
            LiveTopic::Transition => "gcs/diag/transition".into(),
        }
    }

    /// The schema's name: a Foxglove message, or the message type's for the JSON topics.
    pub fn schema_name(self) -> &'static str {
        match self {
            LiveTopic::Image(_) => "foxglove.RawImage",
            LiveTopic::Calibration(_) => "foxglove.CameraCalibration",
            LiveTopic::Flow(_) => "foxglove.ImageAnnotations",
            LiveTopic::FrameDiagnostics(_) => "FrameDiagnostics",
            LiveTopic::Guidance => "Guidance",
            LiveTopic::Telemetry => "Telemetry",
            LiveTopic::Transforms => "foxglove.FrameTransform",
            LiveTopic::Log => "foxglove.Log",
            LiveTopic::Transition => "NavTransition",
        }
    }

    /// The schema of a JSON topic (message encoding `json`); `None` for the protobuf ones,
    /// whose schemas come with their message types.
    pub fn json_schema(self) -> Option<Schema> {
        let schema = match self {
            LiveTopic::FrameDiagnostics(_) => schemars::schema_for!(FrameDiagnostics),
            LiveTopic::Guidance => schemars::schema_for!(Guidance),
            LiveTopic::Telemetry => schemars::schema_for!(Telemetry),
            LiveTopic::Transition => schemars::schema_for!(NavTransition),
            LiveTopic::Image(_)
            | LiveTopic::Calibration(_)
            | LiveTopic::Flow(_)
            | LiveTopic::Transforms
            | LiveTopic::Log => return None,
        };
        // A Schema is a JSON value: it always serialises.
        let data = serde_json::to_vec(&schema).unwrap_or_default();
        Some(Schema::new(self.schema_name(), "jsonschema", data))
    }
}

/// The body's pose in the world at the telemetry's time, `world → base_link`: the attitude
/// estimate, and the altitude over the floor as z (down, the floor at z = 0). The ground
/// station does not know x and y: they stay 0. `None` when the estimate is not finite.
pub fn body_pose(telemetry: &Telemetry) -> Option<FrameTransform> {
    let finite =
        telemetry.attitude_rad.iter().all(|a| a.is_finite()) && telemetry.altitude_m.is_finite();
    finite.then(|| {
        transform(
            telemetry.t_us,
            WORLD_FRAME,
            BODY_FRAME,
            [0.0, 0.0, -telemetry.altitude_m],
            quaternion_rpy(telemetry.attitude_rad),
        )
    })
}

/// A navigation transition as a log line: `navigation: Frontal -> Lateral (ObstacleAhead)`.
pub fn transition_log(transition: &NavTransition) -> Log {
    log(
        transition.t_us,
        Severity::Info,
        STATION_NAME,
        format!(
            "navigation: {:?} -> {:?} ({})",
            transition.from, transition.to, transition.cause
        ),
    )
}

/// A vehicle event as a log line: `failsafe: link lost, hovering`.
pub fn event_log(event: &Event) -> Log {
    let severity = match event.severity {
        vehicle_to_gcs::Severity::Info => Severity::Info,
        vehicle_to_gcs::Severity::Warning => Severity::Warning,
        vehicle_to_gcs::Severity::Error => Severity::Error,
    };
    log(
        event.t_us,
        severity,
        VEHICLE_NAME,
        format!("{}: {}", event.kind, event.message),
    )
}

/// What one message's time does to the [`LiveClock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The clock moved forward, to this time: tell the clients.
    pub advanced_to: Option<SimTime>,
    /// The fixed transforms are due.
    pub fixed_transforms_due: bool,
}

/// The live view's clock: the latest simulation time of any message it was given. The fixed
/// transforms are due with the first message, then every [`LiveClock::FIXED_PERIOD`] of
/// simulation time, so that a client that connects late gets them.
#[derive(Debug, Clone, Default)]
pub struct LiveClock {
    now: Option<SimTime>,
    next_fixed: SimTime,
}

impl LiveClock {
    /// How often the fixed transforms are sent again, simulation time.
    pub const FIXED_PERIOD: Duration = Duration::from_secs(1);

    /// Takes in a message's time. The clock never goes back: an older message leaves it.
    pub fn observe(&mut self, t: SimTime) -> Tick {
        let advanced = self.now.is_none_or(|now| t > now);
        if advanced {
            self.now = Some(t);
        }
        let fixed_transforms_due = advanced && t >= self.next_fixed;
        if fixed_transforms_due {
            self.next_fixed = t + Self::FIXED_PERIOD;
        }
        Tick {
            advanced_to: advanced.then_some(t),
            fixed_transforms_due,
        }
    }
}

/// Nanoseconds of simulation time, the unit of Foxglove's log times.
pub fn nanos(t: SimTime) -> u64 {
    t.as_micros().saturating_mul(1000)
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use foxglove::messages::{CameraCalibration, ImageAnnotations, RawImage, log::Level};
    use protocol::foxglove::schema;
    use protocol::link::gcs_to_vehicle::{Guidance, NavState};
    use protocol::link::vehicle_to_gcs::FlightMode;
    use serde_json::Value;

    use super::*;
    use crate::testing::telemetry;

    #[test]
    fn every_topic_has_its_own_name_and_a_schema() {
        let names: HashSet<String> = LiveTopic::ALL.iter().map(|t| t.name()).collect();
        assert_eq!(names.len(), LiveTopic::ALL.len());
        assert_eq!(
            LiveTopic::Image(CameraId::Front).name(),
            "camera/front/image"
        );
        assert_eq!(
            LiveTopic::Calibration(CameraId::Down).name(),
            "camera/down/calibration"
        );
        assert_eq!(LiveTopic::Flow(CameraId::Down).name(), "camera/down/flow");
        assert_eq!(
            LiveTopic::FrameDiagnostics(CameraId::Front).name(),
            "gcs/diag/frame/front"
        );
        // The protobuf topics name the schemas of the messages they carry.
        let names_of = |s: Option<Schema>| s.map(|s| s.name);
        assert_eq!(
            names_of(schema::<RawImage>()).as_deref(),
            Some(LiveTopic::Image(CameraId::Down).schema_name())
        );
        assert_eq!(
            names_of(schema::<CameraCalibration>()).as_deref(),
            Some(LiveTopic::Calibration(CameraId::Down).schema_name())
        );
        assert_eq!(
            names_of(schema::<ImageAnnotations>()).as_deref(),
            Some(LiveTopic::Flow(CameraId::Front).schema_name())
        );
        assert_eq!(
            names_of(schema::<FrameTransform>()).as_deref(),
            Some(LiveTopic::Transforms.schema_name())
        );
        assert_eq!(
            names_of(schema::<Log>()).as_deref(),
            Some(LiveTopic::Log.schema_name())
        );
        let json: Vec<LiveTopic> = LiveTopic::ALL
            .into_iter()
            .filter(|t| t.json_schema().is_some())
            .collect();
        assert_eq!(
            json,
            [
                LiveTopic::FrameDiagnostics(CameraId::Front),
                LiveTopic::FrameDiagnostics(CameraId::Down),
                LiveTopic::Guidance,
                LiveTopic::Telemetry,
                LiveTopic::Transition,
            ]
        );
        let guidance = LiveTopic::Guidance.json_schema().unwrap();
        assert_eq!(guidance.encoding, "jsonschema");
        let parsed: serde_json::Value = serde_json::from_slice(&guidance.data).unwrap();
        assert_eq!(parsed["type"], "object");
        assert!(parsed["properties"]["eta_per_s"].is_object(), "{parsed}");
    }

    #[test]
    fn the_body_sits_at_its_altitude_turned_by_its_attitude() {
        let mut t = telemetry(2_000_000, FlightMode::Hovering);
        t.altitude_m = 1.25;
        t.attitude_rad = [0.1, -0.05, 1.0];
        let pose = body_pose(&t).unwrap();
        assert_eq!(
            (pose.parent_frame_id.as_str(), pose.child_frame_id.as_str()),
            ("world", "base_link")
        );
        let p = pose.translation.unwrap();
        assert_eq!(
            (p.x, p.y, p.z),
            (0.0, 0.0, -1.25),
            "z down, x and y unknown"
        );
        assert_eq!(pose.rotation, Some(quaternion_rpy(t.attitude_rad)));
        assert_eq!(pose.timestamp.unwrap().sec(), 2);
        t.attitude_rad[1] = f64::NAN;
        assert_eq!(body_pose(&t), None);
        t.attitude_rad[1] = 0.0;
        t.altitude_m = f64::INFINITY;
        assert_eq!(body_pose(&t), None);
    }

    #[test]
    fn the_clock_goes_forward_and_resends_the_fixed_frames_every_second() {
        let mut clock = LiveClock::default();
        let at = |us| SimTime::from_micros(us);
        let first = clock.observe(at(200_000));
        assert_eq!(first.advanced_to, Some(at(200_000)));
        assert!(first.fixed_transforms_due, "with the first message");
        let same = clock.observe(at(200_000));
        assert_eq!(same.advanced_to, None);
        assert!(!same.fixed_transforms_due);
        let older = clock.observe(at(100_000));
        assert_eq!(
            (older.advanced_to, older.fixed_transforms_due),
            (None, false)
        );
        let later = clock.observe(at(1_199_999));
        assert_eq!(later.advanced_to, Some(at(1_199_999)));
        assert!(!later.fixed_transforms_due);
        assert!(clock.observe(at(1_200_000)).fixed_transforms_due);
        assert!(!clock.observe(at(2_100_000)).fixed_transforms_due);
        assert!(clock.observe(at(2_200_000)).fixed_transforms_due);
        assert_eq!(nanos(at(1_500_250)), 1_500_250_000);
    }

    /// The topics and message paths of a layout's panels, and the panels of its tree.
    fn layout_references(layout: &Value) -> (Vec<String>, Vec<String>, HashSet<String>) {
        fn walk(v: &Value, topics: &mut Vec<String>, paths: &mut Vec<String>) {
            match v {
                Value::Object(map) => {
                    for (key, value) in map {
                        match (key.as_str(), value) {
                            (
                                "imageTopic" | "calibrationTopic" | "topicPath" | "topicToRender",
                                Value::String(t),
                            ) => topics.push(t.clone()),
                            ("annotations", Value::Object(a)) => topics.extend(a.keys().cloned()),
                            ("value", Value::String(p)) => paths.push(p.clone()),
                            _ => walk(value, topics, paths),
                        }
                    }
                }
                Value::Array(items) => items.iter().for_each(|i| walk(i, topics, paths)),
                _ => {}
            }
        }
        fn leaves(v: &Value, out: &mut HashSet<String>) {
            match v {
                Value::String(id) => {
                    out.insert(id.clone());
                }
                Value::Object(node) => ["first", "second"]
                    .iter()
                    .for_each(|k| leaves(&node[*k], out)),
                other => panic!("not a layout node: {other}"),
            }
        }
        let (mut topics, mut paths, mut panels) = (Vec::new(), Vec::new(), HashSet::new());
        walk(&layout["configById"], &mut topics, &mut paths);
        leaves(&layout["layout"], &mut panels);
        (topics, paths, panels)
    }

    #[test]
    fn the_layout_shows_live_topics_and_fields_that_exist() {
        let layout: Value =
            serde_json::from_str(include_str!("../../../foxglove/layout.json")).unwrap();
        let (topics, paths, panels) = layout_references(&layout);
        let config: HashSet<String> = layout["configById"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        assert_eq!(
            panels, config,
            "every panel placed, every placed panel configured"
        );
        let live: HashSet<String> = LiveTopic::ALL.iter().map(|t| t.name()).collect();
        assert_eq!(topics.len(), 8, "{topics:?}");
        for topic in &topics {
            assert!(live.contains(topic), "{topic} is not a live topic");
        }
        // Each plotted path names a live topic and a field its messages have.
        let guidance = serde_json::to_value(guidance_sample()).unwrap();
        let diagnostics = serde_json::json!({"eta_threshold_per_s": 0.25});
        assert_eq!(paths.len(), 10, "{paths:?}");
        for path in &paths {
            let (topic, field) = path.split_once('.').unwrap();
            let message = match topic {
                "gcs/tx/guidance" => &guidance,
                "gcs/diag/frame/front" => &diagnostics,
                other => panic!("{other} is not plotted"),
            };
            let pointer = format!("/{}", field.replace('.', "/"));
            assert!(message.pointer(&pointer).is_some(), "{path}");
        }
    }

    fn guidance_sample() -> Guidance {
        Guidance {
            t_us: SimTime::ZERO,
            camera: CameraId::Front,
            frame_seq: 0,
            capture_us: SimTime::ZERO,
            staleness_us: 0,
            state: NavState::Hover,
            flow_x_px_s: Some(0.0),
            flow_y_px_s: None,
            flow_ref_x_px_s: 0.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: None,
            divergence_per_s: None,
            eta_per_s: Some(0.0),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Default::default(),
        }
    }

    #[test]
    fn transitions_and_events_read_as_log_lines() {
        let line = transition_log(&NavTransition {
            t_us: SimTime::from_micros(12_000_000),
            from: NavState::Frontal,
            to: NavState::Lateral,
            cause: "ObstacleAhead".into(),
        });
        assert_eq!(
            line.message,
            "navigation: Frontal -> Lateral (ObstacleAhead)"
        );
        assert_eq!(
            (line.level, line.name.as_str()),
            (Level::Info as i32, "groundstation")
        );
        assert_eq!(line.timestamp.unwrap().sec(), 12);
        let event = event_log(&Event {
            t_us: SimTime::from_micros(3_000_000),
            severity: vehicle_to_gcs::Severity::Warning,
            kind: "failsafe".into(),
            message: "link lost, hovering".into(),
        });
        assert_eq!(event.message, "failsafe: link lost, hovering");
        assert_eq!(
            (event.level, event.name.as_str()),
            (Level::Warning as i32, "vehicle")
        );
    }
}
