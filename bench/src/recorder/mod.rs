//! The run's recording: one MCAP file (protocol/README.md, section 8) with everything the
//! bench sees, each on its own channel with its schema, in simulation time.
//!
//! | channel | what | format |
//! |---|---|---|
//! | `vehicle/tx/<topic>`, `gcs/tx/<topic>` | every message as its sender sent it (camera frames: their fate only) | as on the link |
//! | `gcs/rx/<topic>`, `vehicle/rx/<topic>` | every message as the link delivered it | as on the link |
//! | `bench/link/fate` | what the emulator did with each message (delay or loss) | JSON `LinkFate` |
//! | `bench/link/stats` | the emulator's counters, every second | JSON `LinkStats` |
//! | `gcs/diag/frame/<camera>`, `gcs/diag/transition` | the ground station's measurements and transitions | JSON |
//! | `bench/truth/state`, `bench/truth/frame` | the truth at every IMU sample and capture | JSON |
//! | `bench/world`, `bench/event` | the world's boxes (at 0); lift-off, touchdown, crash | JSON |
//! | `can/frames`, `can/<data type>` | every CAN frame, raw; every transfer, decoded | JSON |
//! | `bench/can/load` | the simulated bus's load, each second, by data type | JSON `LoadSecond` |
//! | `camera/<camera>/image`, `…/calibration`, `…/flow` | what the ground station received, with its flow vectors | `foxglove.RawImage`, `foxglove.CameraCalibration`, `foxglove.ImageAnnotations` |
//! | `tf`, `scene`, `log` | the true pose (50 Hz) and the mounts; the boxes; events, commands, transitions | `foxglove.FrameTransform`, `foxglove.SceneUpdate`, `foxglove.Log` |
//!
//! A camera frame's pixels are recorded as the ground station received them, and as a
//! `foxglove.RawImage` next to it in the same chunk, where zstd finds the second copy (a
//! JPEG view instead measured larger: the noisy textures defeat it); not as sent (a third
//! copy, apart by the link's delay, that zstd would not find), the fate of every frame sent
//! being on `bench/link/fate`. The configurations the
//! run used are attachments; the run's name, variant and seed a
//! metadata record `tauflow.run`. The writer finishes the file when it is dropped too (a
//! panic, an error on the way), so a recording is never left without its summary.
//!
//! The CAN frames also go, as they are, to a `candump -L` log beside the recording when
//! [`RunRecorder::with_candump`] names one (interface `can0`, simulation time), which
//! can-utils' `canplayer` and `tauflow-can replay` play back onto a bus.
//!
//! A write that fails during a run (a full disk) is logged once and ends the recording,
//! not the run: [`RunRecorder::record`] writes nothing more, and [`RunRecorder::finish`]
//! returns that first error for the run's owner to report once the flight is over.

mod can;
mod scene;

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use foxglove::messages::{
    CameraCalibration, FrameTransform, ImageAnnotations, Log, RawImage, SceneUpdate,
};
use protocol::SimTime;
use protocol::can::candump::Line;
use protocol::dronecan::TappedFrame;
use protocol::foxglove::{self as fg, Severity};
use protocol::link::bench::{FrameTruth, VehicleTruth};
use protocol::link::codec::{decode_json, message_time};
use protocol::link::diagnostics::{DiagTopic, FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Guidance, Heartbeat, OperatorCommand};
use protocol::link::recording::{ChannelId, Format, RecordingError, RecordingWriter};
use protocol::link::vehicle_to_gcs::{Event, Severity as EventSeverity, Telemetry};
use protocol::link::{CameraFrame, LinkTopic, Side};
use serde::Serialize;

pub use can::{CanDecoder, DecodedTransfer, RawFrame};
pub use scene::{truth_pose, world_scene};

use crate::camera::World;
use crate::can_bus::timing::LoadSecond;
use crate::link::LinkStats;
use crate::link_io::LinkRecord;
use crate::node::TimedEvent;

/// How often the true pose goes on `tf`, simulation time.
const POSE_PERIOD: Duration = Duration::from_millis(20);
/// How often the fixed transforms and the scene are repeated (so that a seek finds them).
const STATIC_PERIOD: Duration = Duration::from_secs(1);

/// The format of a link topic's messages.
fn link_format(topic: LinkTopic) -> Format {
    match topic {
        LinkTopic::Telemetry => Format::json::<Telemetry>(),
        LinkTopic::Event => Format::json::<Event>(),
        LinkTopic::Camera(_) => Format::camera_frame(),
        LinkTopic::Command => Format::json::<OperatorCommand>(),
        LinkTopic::Guidance => Format::json::<Guidance>(),
        LinkTopic::Heartbeat => Format::json::<Heartbeat>(),
    }
}

/// The channel of a link topic on one side: `<side>/<tx|rx>/<topic>`.
fn link_key(side: Side, direction: &str, topic: LinkTopic) -> String {
    format!("{}/{direction}/{}", side.segment(), topic.suffix())
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct RecordingSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages written, per channel.
    pub messages: BTreeMap<String, u64>,
    /// Payloads recorded raw whose decoded view could not be made (a malformed frame or
    /// diagnostics message, an undecodable CAN transfer).
    pub undecoded: u64,
}

/// The recording of one run.
pub struct RunRecorder {
    path: PathBuf,
    writer: RecordingWriter<BufWriter<File>>,
    channels: HashMap<String, ChannelId>,
    messages: BTreeMap<String, u64>,
    can: CanDecoder,
    undecoded: u64,
    next_pose: SimTime,
    next_static: SimTime,
    scene: Option<SceneUpdate>,
    candump: Option<(PathBuf, BufWriter<File>)>,
    failed: Option<RecordingError>,
}

/// The interface name of the bench's candump logs.
const CANDUMP_IFACE: &str = "can0";

/// The error of `action` (`creating`, `writing`) on the file at `path`.
fn file_error<'a>(
    action: &'static str,
    path: &'a Path,
) -> impl FnOnce(std::io::Error) -> RecordingError + 'a {
    move |source| RecordingError::File {
        action,
        path: path.display().to_string(),
        source,
    }
}

impl std::fmt::Debug for RunRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunRecorder")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

impl RunRecorder {
    /// Creates (or truncates) the recording at `path`.
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        Ok(Self {
            path: path.to_owned(),
            writer: RecordingWriter::create(path)?,
            channels: HashMap::new(),
            messages: BTreeMap::new(),
            can: CanDecoder::default(),
            undecoded: 0,
            next_pose: SimTime::ZERO,
            next_static: SimTime::ZERO,
            scene: None,
            candump: None,
            failed: None,
        })
    }

    /// Also writes every CAN frame to the `candump -L` log at `path` (created or truncated).
    pub fn with_candump(mut self, path: &Path) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(file_error("creating", path))?;
        self.candump = Some((path.to_owned(), BufWriter::new(file)));
        Ok(self)
    }

    /// Runs `write` on the recording, unless an earlier write failed; a failure is logged
    /// and kept for [`RunRecorder::finish`], and the run goes on unrecorded.
    pub fn record(&mut self, write: impl FnOnce(&mut Self) -> Result<(), RecordingError>) {
        if self.failed.is_some() {
            return;
        }
        if let Err(e) = write(self) {
            tracing::error!(
                path = %self.path.display(),
                error = %e,
                "the recording failed: the run goes on unrecorded"
            );
            self.failed = Some(e);
        }
    }

    /// Writes `data` on channel `key`, added in `format` on first use.
    fn write(
        &mut self,
        key: &str,
        format: impl FnOnce() -> Format,
        log_time: SimTime,
        publish_time: SimTime,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let id = match self.channels.get(key) {
            Some(id) => *id,
            None => {
                let id = self.writer.channel(key, &format())?;
                self.channels.insert(key.to_owned(), id);
                id
            }
        };
        self.writer.write(id, log_time, publish_time, data)?;
        *self.messages.entry(key.to_owned()).or_default() += 1;
        Ok(())
    }

    fn json<T: Serialize + schemars::JsonSchema>(
        &mut self,
        key: &str,
        t: SimTime,
        value: &T,
    ) -> Result<(), RecordingError> {
        let bytes = serde_json::to_vec(value).map_err(std::io::Error::from)?;
        self.write(key, Format::json::<T>, t, t, &bytes)
    }

    fn protobuf<T: foxglove::Encode>(
        &mut self,
        key: &str,
        t: SimTime,
        value: &T,
    ) -> Result<(), RecordingError> {
        let bytes = fg::encode(value).map_err(|e| std::io::Error::other(e.to_string()))?;
        self.write(key, Format::protobuf::<T>, t, t, &bytes)
    }

    fn log(
        &mut self,
        t: SimTime,
        severity: Severity,
        name: &str,
        text: String,
    ) -> Result<(), RecordingError> {
        self.protobuf::<Log>("log", t, &fg::log(t, severity, name, text))
    }

    /// Attaches a configuration file the run used.
    pub fn attach(&mut self, name: &str, text: &str) -> Result<(), RecordingError> {
        self.writer
            .attach(name, "application/toml", SimTime::ZERO, text.as_bytes())
    }

    /// Writes the run's metadata record `tauflow.run`.
    pub fn metadata(&mut self, pairs: BTreeMap<String, String>) -> Result<(), RecordingError> {
        self.writer.metadata("tauflow.run", pairs)
    }

    /// The world, at the start: its JSON and its boxes as a scene.
    pub fn world(&mut self, world: &World, t: SimTime) -> Result<(), RecordingError> {
        self.json("bench/world", t, world)?;
        self.scene = Some(world_scene(world, t));
        Ok(())
    }

    /// The truth at one IMU sample; the pose at 50 Hz, the fixed transforms and the scene
    /// every second.
    pub fn truth(&mut self, truth: &VehicleTruth) -> Result<(), RecordingError> {
        let t = truth.t_us;
        self.json("bench/truth/state", t, truth)?;
        if t >= self.next_static {
            for transform in fg::static_transforms(t) {
                self.protobuf::<FrameTransform>("tf", t, &transform)?;
            }
            if let Some(mut scene) = self.scene.clone() {
                for entity in &mut scene.entities {
                    entity.timestamp = Some(fg::timestamp(t));
                }
                self.protobuf::<SceneUpdate>("scene", t, &scene)?;
            }
            self.next_static = t + STATIC_PERIOD;
        }
        if t >= self.next_pose {
            self.protobuf::<FrameTransform>("tf", t, &truth_pose(truth))?;
            self.next_pose = t + POSE_PERIOD;
        }
        Ok(())
    }

    /// The truth of one capture.
    pub fn frame_truth(&mut self, truth: &FrameTruth) -> Result<(), RecordingError> {
        self.json("bench/truth/frame", truth.capture_us, truth)
    }

    /// A floor event, also as a log line.
    pub fn event(&mut self, event: &TimedEvent) -> Result<(), RecordingError> {
        self.json("bench/event", event.t_us, event)?;
        let severity = if event.kind == "crash" {
            Severity::Error
        } else {
            Severity::Info
        };
        let speed = event
            .speed_m_s
            .map(|v| format!(" at {v:.2} m/s"))
            .unwrap_or_default();
        self.log(
            event.t_us,
            severity,
            "bench",
            format!("{}{speed}", event.kind),
        )
    }

    /// The frames the bench sent and heard at `t`: raw, and each completed transfer decoded.
    pub fn can(&mut self, t: SimTime, frames: &[TappedFrame]) -> Result<(), RecordingError> {
        if let Some((path, log)) = self.candump.as_mut() {
            for tapped in frames {
                let line = Line {
                    t_us: t.as_micros(),
                    iface: CANDUMP_IFACE,
                    frame: &tapped.frame,
                };
                writeln!(log, "{line}").map_err(file_error("writing", path))?;
            }
        }
        for tapped in frames {
            let (raw, decoded) = self.can.accept(t, tapped);
            self.json("can/frames", t, &raw)?;
            if let Some(transfer) = decoded {
                let key = format!("can/{}", transfer.message.full_name());
                self.json(&key, t, &transfer)?;
            }
        }
        Ok(())
    }

    /// The simulated CAN bus's load, second by second (written once the run is over).
    pub fn can_load(&mut self, seconds: &[LoadSecond]) -> Result<(), RecordingError> {
        seconds.iter().try_for_each(|second| {
            self.json("bench/can/load", SimTime::from_micros(second.t_us), second)
        })
    }

    /// What the link did.
    pub fn link(&mut self, record: LinkRecord) -> Result<(), RecordingError> {
        match record {
            LinkRecord::Sent {
                topic,
                payload,
                fate,
            } => {
                let t = fate.t_sent_us;
                // A frame's pixels are kept once, as delivered: a second copy of them would
                // double the file and show nothing the fate does not.
                if !matches!(topic, LinkTopic::Camera(_)) {
                    let key = link_key(topic.sender(), "tx", topic);
                    self.write(&key, || link_format(topic), t, t, &payload)?;
                }
                self.json("bench/link/fate", t, &fate)?;
                if topic == LinkTopic::Command {
                    self.command_log(t, &payload)?;
                }
                Ok(())
            }
            LinkRecord::Delivered { t, topic, payload } => {
                let stamp = message_time(topic, &payload).unwrap_or(t);
                let key = link_key(topic.sender().other(), "rx", topic);
                self.write(&key, || link_format(topic), t, stamp, &payload)?;
                match topic {
                    LinkTopic::Camera(_) => self.camera_views(t, &payload),
                    LinkTopic::Event => self.event_log(t, &payload),
                    _ => Ok(()),
                }
            }
            LinkRecord::Diag { topic, payload } => self.diag(topic, &payload),
            LinkRecord::Stats { t, stats } => self.link_stats(t, &stats),
        }
    }

    fn link_stats(&mut self, t: SimTime, stats: &LinkStats) -> Result<(), RecordingError> {
        self.json("bench/link/stats", t, stats)
    }

    /// A frame delivered to the ground station as Foxglove shows it.
    fn camera_views(&mut self, t: SimTime, payload: &[u8]) -> Result<(), RecordingError> {
        let Ok(frame) = CameraFrame::decode(payload) else {
            self.undecoded += 1;
            return Ok(());
        };
        let base = format!("camera/{}", frame.camera.name());
        self.protobuf::<RawImage>(&format!("{base}/image"), t, &fg::raw_image(&frame))?;
        self.protobuf::<CameraCalibration>(
            &format!("{base}/calibration"),
            t,
            &fg::camera_calibration(&frame),
        )
    }

    fn event_log(&mut self, t: SimTime, payload: &[u8]) -> Result<(), RecordingError> {
        match decode_json::<Event>(payload) {
            Ok(event) => {
                let severity = match event.severity {
                    EventSeverity::Info => Severity::Info,
                    EventSeverity::Warning => Severity::Warning,
                    EventSeverity::Error => Severity::Error,
                };
                let text = format!("{}: {}", event.kind, event.message);
                self.log(t, severity, "vehicle", text)
            }
            Err(_) => {
                self.undecoded += 1;
                Ok(())
            }
        }
    }

    fn command_log(&mut self, t: SimTime, payload: &[u8]) -> Result<(), RecordingError> {
        match decode_json::<OperatorCommand>(payload) {
            Ok(command) => {
                let text = serde_json::to_string(&command).map_err(std::io::Error::from)?;
                self.log(
                    t,
                    Severity::Info,
                    "groundstation",
                    format!("command {text}"),
                )
            }
            Err(_) => {
                self.undecoded += 1;
                Ok(())
            }
        }
    }

    /// A ground-station diagnostics message: raw, and its Foxglove view.
    fn diag(&mut self, topic: DiagTopic, payload: &[u8]) -> Result<(), RecordingError> {
        let key = format!("gcs/diag/{}", topic.suffix());
        match topic {
            DiagTopic::Frame(_) => {
                let Ok(diag) = decode_json::<FrameDiagnostics>(payload) else {
                    self.undecoded += 1;
                    return Ok(());
                };
                let t = diag.t_us;
                self.write(&key, Format::json::<FrameDiagnostics>, t, t, payload)?;
                let flow = format!("camera/{}/flow", diag.camera.name());
                self.protobuf::<ImageAnnotations>(&flow, t, &fg::flow_annotations(&diag))
            }
            DiagTopic::Transition => {
                let Ok(transition) = decode_json::<NavTransition>(payload) else {
                    self.undecoded += 1;
                    return Ok(());
                };
                let t = transition.t_us;
                self.write(&key, Format::json::<NavTransition>, t, t, payload)?;
                let text = format!(
                    "navigation: {:?} -> {:?} cause={}",
                    transition.from, transition.to, transition.cause
                );
                self.log(t, Severity::Info, "groundstation", text)
            }
        }
    }

    /// Finishes the file: the last chunk, the summary, the footer; or returns the error
    /// that ended the recording during the run.
    pub fn finish(self) -> Result<RecordingSummary, RecordingError> {
        let Self {
            path,
            writer,
            messages,
            can,
            undecoded,
            candump,
            failed,
            ..
        } = self;
        if let Some(e) = failed {
            return Err(e);
        }
        writer.finish()?;
        if let Some((path, mut log)) = candump {
            log.flush().map_err(file_error("writing", &path))?;
        }
        Ok(RecordingSummary {
            path,
            messages,
            undecoded: undecoded + can.undecoded,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_ends_the_recording_with_the_os_reason_and_nothing_more_is_written() {
        let mut recorder = RunRecorder::create(Path::new("/dev/full")).unwrap();
        let mut attempts = 0;
        for i in 0..2000u64 {
            recorder.record(|r| {
                attempts += 1;
                r.attach(&format!("config-{i}.toml"), &"x = 1\n".repeat(100))
            });
        }
        assert!(attempts < 2000, "no write failed on /dev/full");
        let error = recorder.finish().unwrap_err().to_string();
        assert!(error.contains("No space left on device"), "{error}");
    }
}
