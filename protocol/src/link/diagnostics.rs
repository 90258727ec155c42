//! The ground station's diagnostics: what it measured beyond the guidance it sends up, for
//! the live view and the run's recording. They stay on the ground (the bench records them;
//! they never cross the radio link), on `tauflow/<vehicle>/gcs/diag/<topic>`, JSON.

use serde::{Deserialize, Serialize};

use super::camera_frame::CameraId;
use super::gcs_to_vehicle::NavState;
use crate::time::SimTime;

/// A diagnostics topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DiagTopic {
    /// The flow field and measurements of one camera's frames ([`FrameDiagnostics`]).
    Frame(CameraId),
    /// A change of the navigation state ([`NavTransition`]).
    Transition,
}

impl DiagTopic {
    /// Every topic.
    pub const ALL: [DiagTopic; 3] = [
        DiagTopic::Frame(CameraId::Front),
        DiagTopic::Frame(CameraId::Down),
        DiagTopic::Transition,
    ];

    /// The key segments after `gcs/diag/`: `frame/front`, `frame/down`, `transition`.
    pub fn suffix(self) -> String {
        match self {
            DiagTopic::Frame(id) => format!("frame/{}", id.name()),
            DiagTopic::Transition => "transition".into(),
        }
    }

    /// The topic whose suffix is `suffix`.
    pub fn from_suffix(suffix: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.suffix() == suffix)
    }
}

/// One frame as the ground station's vision saw it, on `gcs/diag/frame/<camera>`:
/// `{"t_us": 1050000, "camera": "front", "frame_seq": 30, "capture_us": 1000000,
/// "width": 160, "height": 120, "points_px": [[12.0, 30.5], ...],
/// "flow_px_s": [[-3.1, 0.4], ...], "eta_per_s": 0.12, "eta_threshold_per_s": 0.25,
/// "foe_px": [80.2, 61.0]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FrameDiagnostics {
    /// When the frame's guidance applies (as in [`super::gcs_to_vehicle::Guidance`]).
    pub t_us: SimTime,
    /// The camera.
    pub camera: CameraId,
    /// The frame's sequence number.
    pub frame_seq: u32,
    /// The frame's capture time.
    pub capture_us: SimTime,
    /// The image's width, px.
    pub width: u32,
    /// The image's height, px.
    pub height: u32,
    /// The tracked points, in this frame, px from the top-left corner (x right, y down):
    /// for `cam_f`, the mesh's, then the edge columns' (the side watch's).
    pub points_px: Vec<[f64; 2]>,
    /// Their flows since the tracker's baseline frame, px/s (empty when nothing was
    /// measured: the first frame, a lost track).
    pub flow_px_s: Vec<[f64; 2]>,
    /// Inverse time-to-contact η (eq. 19), 1/s (`cam_f` only).
    pub eta_per_s: Option<f64>,
    /// The threshold ε_obs of the obstacle alarm S_o (eq. 20), 1/s.
    pub eta_threshold_per_s: f64,
    /// The focus of expansion, px (`cam_f` only, when fitted).
    pub foe_px: Option<[f64; 2]>,
    /// What else `cam_f`'s frame gave (`cam_f` only, when it was measured; absent from the
    /// recordings of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front: Option<FrontDiagnostics>,
}

/// What a `cam_f` frame gave beyond η, for studying S_o and the watches of a run after it:
/// `{"dominant_eta_per_s": 0.1, "path_eta_per_s": 0.31, "beside_path": true,
/// "alarm_eta_per_s": 0.31, "obstacle": true, "flow_px_s": [2.0, -0.5],
/// "wma_px_s": [1.8, -0.4], "rims": [{"offset_px": 87.3, "flow_px_s": 4.1,
/// "inner_offset_px": 52.4, "inner_flow_px_s": 2.2}, null, null, null],
/// "passage_open": [false, false], "passage_room_m": [0.8, null],
/// "side_clearance_m": [0.24, null], "side_room_m": [0.56, null], "passing": false,
/// "points": [108, 90]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FrontDiagnostics {
    /// η of the dominant surface's fit (eq. 16, 19), 1/s; `None` when the fit failed or
    /// was unsure.
    pub dominant_eta_per_s: Option<f64>,
    /// η of what lies in the vehicle's path (`[vision.path]`), 1/s; `None` when not judged
    /// or too few points lie in the path.
    pub path_eta_per_s: Option<f64>,
    /// The dominant surface's points lie beside the path: S_o took the path's η alone.
    pub beside_path: bool,
    /// The η S_o (eq. 20) was given, 1/s.
    pub alarm_eta_per_s: Option<f64>,
    /// S_o after this frame.
    pub obstacle: bool,
    /// The translational flow along the image's x and y, the mean over the baseline, px/s.
    pub flow_px_s: Option<[f64; 2]>,
    /// Its weighted moving average (eq. 21–22), px/s.
    pub wma_px_s: [f64; 2],
    /// The mesh's rims for the watches on the side of motion, derotated: left, right, top,
    /// bottom; `None` for a rim with too few points.
    pub rims: [Option<RimDiagnostics>; 4],
    /// The way ahead seen open during a slide, during a climb.
    pub passage_open: [bool; 2],
    /// In a slide, the nearest surface across to the left and to the right within the
    /// way ahead's look-ahead, m from the optical axis (each `None` when nothing is seen
    /// there, or not sliding; absent from the recordings of earlier versions).
    #[serde(default)]
    pub passage_room_m: [Option<f64>; 2],
    /// The least slide to the left and to the right that clears what lies ahead, m (each
    /// `None` beyond the view); `None` when not judged (absent from the recordings of
    /// earlier versions).
    #[serde(default)]
    pub side_clearance_m: Option<[Option<f64>; 2]>,
    /// Flying ahead, the room to the left and to the right of the path, m from the optical
    /// axis (each `None` when nothing is seen beside it on that side); `None` when not
    /// judged (absent from the recordings of earlier versions).
    #[serde(default)]
    pub side_room_m: Option<[Option<f64>; 2]>,
    /// The dominant surface lay on the trailing side of the slide, being passed: nothing
    /// of it went into the lateral WMA and alarm (absent from the recordings of earlier
    /// versions: false).
    #[serde(default)]
    pub passing: bool,
    /// Mesh points tracked, and kept by the dominant surface's fit.
    pub points: [usize; 2],
}

/// One rim of `cam_f`'s mesh: its outer band and the band inside it, each the median
/// distance of its points from the principal point along the rim's axis and their median
/// flow along it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RimDiagnostics {
    /// The outer band's offset, px.
    pub offset_px: f64,
    /// The outer band's flow, px/s.
    pub flow_px_s: f64,
    /// The band inside it: offset, px (`None` with too few points).
    pub inner_offset_px: Option<f64>,
    /// Its flow, px/s.
    pub inner_flow_px_s: Option<f64>,
}

/// A change of the navigation state (Fig. 3), on `gcs/diag/transition`:
/// `{"t_us": 12000000, "from": "frontal", "to": "lateral", "cause": "ObstacleAhead"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct NavTransition {
    /// When it happened: the time of the guidance that first carries the new state.
    pub t_us: SimTime,
    /// The state left.
    pub from: NavState,
    /// The state entered.
    pub to: NavState,
    /// Why, in a word (the navigation's cause, e.g. `ObstacleAhead`, `CrossedLaterally`).
    pub cause: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{decode_json, encode_json};

    #[test]
    fn topics_round_trip_through_their_suffix() {
        for topic in DiagTopic::ALL {
            assert_eq!(DiagTopic::from_suffix(&topic.suffix()), Some(topic));
        }
        assert_eq!(DiagTopic::from_suffix("frame/side"), None);
    }

    #[test]
    fn messages_round_trip() {
        let frame = FrameDiagnostics {
            t_us: SimTime::from_micros(1_050_000),
            camera: CameraId::Front,
            frame_seq: 30,
            capture_us: SimTime::from_micros(1_000_000),
            width: 160,
            height: 120,
            points_px: vec![[12.0, 30.5]],
            flow_px_s: vec![[-3.1, 0.4]],
            eta_per_s: Some(0.12),
            eta_threshold_per_s: 0.25,
            foe_px: None,
            front: None,
        };
        assert_eq!(
            decode_json::<FrameDiagnostics>(&encode_json(&frame).unwrap()).unwrap(),
            frame
        );
        // The documented front diagnostics read; a frame from an earlier version has none.
        let doc = r#"{"dominant_eta_per_s": 0.1, "path_eta_per_s": 0.31, "beside_path": true,
            "alarm_eta_per_s": 0.31, "obstacle": true, "flow_px_s": [2.0, -0.5],
            "wma_px_s": [1.8, -0.4], "rims": [{"offset_px": 87.3, "flow_px_s": 4.1,
            "inner_offset_px": 52.4, "inner_flow_px_s": 2.2}, null, null, null],
            "passage_open": [false, false], "passage_room_m": [0.8, null],
            "side_clearance_m": [0.24, null], "side_room_m": [0.56, null], "passing": true,
            "points": [108, 90]}"#;
        let front: FrontDiagnostics = decode_json(doc.as_bytes()).unwrap();
        assert_eq!(front.rims[0].unwrap().inner_flow_px_s, Some(2.2));
        assert_eq!(front.side_clearance_m, Some([Some(0.24), None]));
        assert!(front.passing);
        assert_eq!(front.passage_room_m, [Some(0.8), None]);
        assert_eq!(front.side_room_m, Some([Some(0.56), None]));
        let earlier = doc
            .replace(r#""passage_room_m": [0.8, null],"#, "")
            .replace(r#""side_clearance_m": [0.24, null],"#, "")
            .replace(r#""side_room_m": [0.56, null],"#, "")
            .replace(r#""passing": true,"#, "");
        let front_before: FrontDiagnostics = decode_json(earlier.as_bytes()).unwrap();
        assert_eq!(front_before.side_clearance_m, None);
        assert_eq!(front_before.side_room_m, None);
        assert!(!front_before.passing);
        assert_eq!(front_before.passage_room_m, [None, None]);
        let with_front = FrameDiagnostics {
            front: Some(front),
            ..frame.clone()
        };
        assert_eq!(
            decode_json::<FrameDiagnostics>(&encode_json(&with_front).unwrap()).unwrap(),
            with_front
        );
        let without = String::from_utf8(encode_json(&frame).unwrap()).unwrap();
        assert!(!without.contains("\"front\":"), "{without}");
        let transition: NavTransition = decode_json(
            br#"{"t_us": 12000000, "from": "frontal", "to": "lateral", "cause": "ObstacleAhead"}"#,
        )
        .unwrap();
        assert_eq!(transition.to, NavState::Lateral);
        assert!(
            decode_json::<NavTransition>(
                br#"{"t_us": 1, "from": "up", "to": "hover", "cause": ""}"#
            )
            .is_err()
        );
    }
}
