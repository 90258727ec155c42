//! The zenoh key layout; the only code that formats a key.
//!
//! ```text
//! tauflow/<vehicle>/vehicle/tx/<topic>   vehicle → link emulator        (downlink, sent)
//! tauflow/<vehicle>/gcs/rx/<topic>       link emulator → ground station (downlink, delivered)
//! tauflow/<vehicle>/gcs/tx/<topic>       ground station → link emulator (uplink, sent)
//! tauflow/<vehicle>/vehicle/rx/<topic>   link emulator → vehicle        (uplink, delivered)
//! tauflow/<vehicle>/alive/<side>         liveliness token of a running vehicle or ground station
//! tauflow/<vehicle>/bench/<topic>        bench only, never crosses the link:
//!                                        truth/state, truth/frame, link/stats, <side>/delivered,
//!                                        <side>/processed
//! tauflow/<vehicle>/gcs/diag/<topic>     the ground station's diagnostics, for the recording and
//!                                        the live view: frame/front, frame/down, transition
//! ```
//!
//! Downlink topics: `telemetry`, `event`, `camera/front`, `camera/down`. Uplink topics:
//! `command`, `guidance`, `heartbeat`. In [`LinkMode::Direct`] (no emulator) each side subscribes to the
//! other side's `tx` keys instead of its own `rx` keys.

use thiserror::Error;

use super::camera_frame::CameraId;
use super::diagnostics::DiagTopic;

/// The first segment of every key.
pub const ROOT: &str = "tauflow";

/// An end of the radio link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The vehicle (and the cameras it carries).
    Vehicle,
    /// The ground station.
    Gcs,
}

impl Side {
    /// The key segment: `vehicle` or `gcs`.
    pub fn segment(self) -> &'static str {
        match self {
            Side::Vehicle => "vehicle",
            Side::Gcs => "gcs",
        }
    }

    /// The other end.
    pub fn other(self) -> Side {
        match self {
            Side::Vehicle => Side::Gcs,
            Side::Gcs => Side::Vehicle,
        }
    }
}

/// A topic that crosses the radio link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkTopic {
    /// Vehicle state, JSON ([`super::vehicle_to_gcs::Telemetry`]).
    Telemetry,
    /// Vehicle events, JSON ([`super::vehicle_to_gcs::Event`]).
    Event,
    /// A camera's frames, binary ([`super::camera_frame::CameraFrame`]).
    Camera(CameraId),
    /// Operator commands, JSON ([`super::gcs_to_vehicle::OperatorCommand`]).
    Command,
    /// Flow measurements, references and alarms, JSON ([`super::gcs_to_vehicle::Guidance`]).
    Guidance,
    /// The ground station's keep-alive, JSON ([`super::gcs_to_vehicle::Heartbeat`]).
    Heartbeat,
}

impl LinkTopic {
    /// Every topic.
    pub const ALL: [LinkTopic; 7] = [
        LinkTopic::Telemetry,
        LinkTopic::Event,
        LinkTopic::Camera(CameraId::Front),
        LinkTopic::Camera(CameraId::Down),
        LinkTopic::Command,
        LinkTopic::Guidance,
        LinkTopic::Heartbeat,
    ];

    /// The side that publishes this topic.
    pub fn sender(self) -> Side {
        match self {
            LinkTopic::Telemetry | LinkTopic::Event | LinkTopic::Camera(_) => Side::Vehicle,
            LinkTopic::Command | LinkTopic::Guidance | LinkTopic::Heartbeat => Side::Gcs,
        }
    }

    /// The key segments after `tx/` or `rx/`.
    pub fn suffix(self) -> String {
        match self {
            LinkTopic::Telemetry => "telemetry".into(),
            LinkTopic::Event => "event".into(),
            LinkTopic::Camera(id) => format!("camera/{}", id.name()),
            LinkTopic::Command => "command".into(),
            LinkTopic::Guidance => "guidance".into(),
            LinkTopic::Heartbeat => "heartbeat".into(),
        }
    }

    /// The topic whose suffix is `suffix`.
    pub fn from_suffix(suffix: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.suffix() == suffix)
    }
}

/// A bench-only topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BenchTopic {
    /// The vehicle's true state, JSON ([`super::bench::VehicleTruth`]).
    TruthState,
    /// The truth for each capture of the cameras, JSON ([`super::bench::FrameTruth`]).
    FrameTruth,
    /// The link emulator's delivery batches to one side, JSON ([`super::bench::Delivered`]).
    Delivered(Side),
    /// One side's answer to a batch, JSON ([`super::bench::Processed`]).
    Processed(Side),
    /// The link emulator's counters, JSON.
    LinkStats,
    /// A new link configuration for the emulator, JSON (both directions' impairments).
    LinkConfig,
}

impl BenchTopic {
    fn suffix(self) -> String {
        match self {
            BenchTopic::TruthState => "truth/state".into(),
            BenchTopic::FrameTruth => "truth/frame".into(),
            BenchTopic::Delivered(side) => format!("{}/delivered", side.segment()),
            BenchTopic::Processed(side) => format!("{}/processed", side.segment()),
            BenchTopic::LinkStats => "link/stats".into(),
            BenchTopic::LinkConfig => "link/config".into(),
        }
    }
}

/// Whether a link emulator sits between the two sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkMode {
    /// The bench forwards `tx` keys to `rx` keys, impaired as configured.
    #[default]
    Emulated,
    /// No emulator: each side listens to the other side's `tx` keys.
    Direct,
}

/// A vehicle name that cannot be a key segment.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("vehicle name `{0}` must be 1 to 64 characters of A-Z, a-z, 0-9, `_` and `-`")]
pub struct KeyError(String);

/// The keys of one vehicle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The name used when none is given.
    pub const DEFAULT_VEHICLE: &'static str = "uav1";

    /// The keys of vehicle `vehicle`.
    pub fn new(vehicle: &str) -> Result<Self, KeyError> {
        let ok = (1..=64).contains(&vehicle.len())
            && vehicle
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok {
            return Err(KeyError(vehicle.into()));
        }
        Ok(Self {
            prefix: format!("{ROOT}/{vehicle}"),
        })
    }

    /// Where the sender of `topic` publishes it.
    pub fn tx(&self, topic: LinkTopic) -> String {
        format!(
            "{}/{}/tx/{}",
            self.prefix,
            topic.sender().segment(),
            topic.suffix()
        )
    }

    /// Where the link emulator delivers `topic` to its receiver.
    pub fn rx(&self, topic: LinkTopic) -> String {
        format!(
            "{}/{}/rx/{}",
            self.prefix,
            topic.sender().other().segment(),
            topic.suffix()
        )
    }

    /// Where the receiver of `topic` subscribes in `mode`.
    pub fn receive(&self, topic: LinkTopic, mode: LinkMode) -> String {
        match mode {
            LinkMode::Emulated => self.rx(topic),
            LinkMode::Direct => self.tx(topic),
        }
    }

    /// Everything `receiver` receives in `mode`: its `rx/**` keys through an emulator, the
    /// other side's `tx/**` keys without.
    pub fn receive_all(&self, receiver: Side, mode: LinkMode) -> String {
        match mode {
            LinkMode::Emulated => format!("{}/{}/rx/**", self.prefix, receiver.segment()),
            LinkMode::Direct => self.tx_all(receiver.other()),
        }
    }

    /// The topic of a key that `receiver` subscribed to with [`Keys::receive_all`].
    pub fn parse_received(&self, key: &str, receiver: Side, mode: LinkMode) -> Option<LinkTopic> {
        let topic = match mode {
            LinkMode::Direct => return self.parse_tx(key).filter(|t| t.sender() != receiver),
            LinkMode::Emulated => {
                let rest = key.strip_prefix(&self.prefix)?.strip_prefix('/')?;
                let rest = rest
                    .strip_prefix(receiver.segment())?
                    .strip_prefix("/rx/")?;
                LinkTopic::from_suffix(rest)?
            }
        };
        (topic.sender() != receiver).then_some(topic)
    }

    /// Where the ground station publishes a diagnostics topic.
    pub fn diag(&self, topic: DiagTopic) -> String {
        format!("{}/gcs/diag/{}", self.prefix, topic.suffix())
    }

    /// Every diagnostics topic: `tauflow/<vehicle>/gcs/diag/**`.
    pub fn diag_all(&self) -> String {
        format!("{}/gcs/diag/**", self.prefix)
    }

    /// The diagnostics topic of `key`, if it is one of this vehicle's.
    pub fn parse_diag(&self, key: &str) -> Option<DiagTopic> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix("/gcs/diag/")?;
        DiagTopic::from_suffix(rest)
    }

    /// Everything `side` sends: `tauflow/<vehicle>/<side>/tx/**`.
    pub fn tx_all(&self, side: Side) -> String {
        format!("{}/{}/tx/**", self.prefix, side.segment())
    }

    /// The topic of a `tx` key, if `key` is one of this vehicle's.
    pub fn parse_tx(&self, key: &str) -> Option<LinkTopic> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix('/')?;
        let (side, rest) = rest.split_once("/tx/")?;
        let topic = LinkTopic::from_suffix(rest)?;
        (topic.sender().segment() == side).then_some(topic)
    }

    /// The liveliness token a running `side` holds: `tauflow/<vehicle>/alive/<side>`. It
    /// disappears when the process ends, however it ends.
    pub fn alive(&self, side: Side) -> String {
        format!("{}/alive/{}", self.prefix, side.segment())
    }

    /// Every side's liveliness token: `tauflow/<vehicle>/alive/*`.
    pub fn alive_all(&self) -> String {
        format!("{}/alive/*", self.prefix)
    }

    /// The prefix of the bench-only keys: `tauflow/<vehicle>/bench`.
    pub fn bench_prefix(&self) -> String {
        format!("{}/bench", self.prefix)
    }

    /// A bench-only key.
    pub fn bench(&self, topic: BenchTopic) -> String {
        format!("{}/{}", self.bench_prefix(), topic.suffix())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout() {
        let k = Keys::new("uav1").unwrap();
        assert_eq!(
            k.tx(LinkTopic::Telemetry),
            "tauflow/uav1/vehicle/tx/telemetry"
        );
        assert_eq!(k.rx(LinkTopic::Telemetry), "tauflow/uav1/gcs/rx/telemetry");
        assert_eq!(k.tx(LinkTopic::Command), "tauflow/uav1/gcs/tx/command");
        assert_eq!(k.rx(LinkTopic::Command), "tauflow/uav1/vehicle/rx/command");
        assert_eq!(
            k.tx(LinkTopic::Camera(CameraId::Down)),
            "tauflow/uav1/vehicle/tx/camera/down"
        );
        assert_eq!(k.tx_all(Side::Gcs), "tauflow/uav1/gcs/tx/**");
        let transition = k.diag(DiagTopic::Transition);
        assert_eq!(transition, "tauflow/uav1/gcs/diag/transition");
        assert_eq!(k.parse_diag(&transition), Some(DiagTopic::Transition));
        let front = k.diag(DiagTopic::Frame(CameraId::Front));
        assert_eq!(front, "tauflow/uav1/gcs/diag/frame/front");
        assert_eq!(
            k.parse_diag(&front),
            Some(DiagTopic::Frame(CameraId::Front))
        );
        assert_eq!(k.parse_diag("tauflow/uav2/gcs/diag/transition"), None);
        assert_eq!(k.diag_all(), "tauflow/uav1/gcs/diag/**");
        assert_eq!(
            k.bench(BenchTopic::Processed(Side::Gcs)),
            "tauflow/uav1/bench/gcs/processed"
        );
        assert_eq!(
            k.bench(BenchTopic::Delivered(Side::Vehicle)),
            "tauflow/uav1/bench/vehicle/delivered"
        );
        assert_eq!(
            k.receive(LinkTopic::Guidance, LinkMode::Direct),
            "tauflow/uav1/gcs/tx/guidance"
        );
    }

    #[test]
    fn tx_keys_parse_back_to_their_topic() {
        let k = Keys::new("test-7").unwrap();
        for topic in LinkTopic::ALL {
            assert_eq!(k.parse_tx(&k.tx(topic)), Some(topic));
            assert_eq!(k.parse_tx(&k.rx(topic)), None);
        }
        // A topic under the wrong side, another vehicle, junk.
        assert_eq!(k.parse_tx("tauflow/test-7/gcs/tx/telemetry"), None);
        assert_eq!(k.parse_tx("tauflow/other/vehicle/tx/telemetry"), None);
        assert_eq!(k.parse_tx("tauflow/test-7/vehicle/tx/nothing"), None);
    }

    #[test]
    fn received_keys_parse_back_in_both_modes() {
        let k = Keys::new("uav1").unwrap();
        for mode in [LinkMode::Emulated, LinkMode::Direct] {
            for topic in LinkTopic::ALL {
                let receiver = topic.sender().other();
                let key = k.receive(topic, mode);
                assert_eq!(k.parse_received(&key, receiver, mode), Some(topic), "{key}");
                assert_eq!(k.parse_received(&key, topic.sender(), mode), None, "{key}");
            }
        }
        assert_eq!(
            k.receive_all(Side::Vehicle, LinkMode::Emulated),
            "tauflow/uav1/vehicle/rx/**"
        );
        assert_eq!(
            k.receive_all(Side::Vehicle, LinkMode::Direct),
            "tauflow/uav1/gcs/tx/**"
        );
    }

    #[test]
    fn vehicle_names_are_checked() {
        assert!(Keys::new("").is_err());
        assert!(Keys::new("a/b").is_err());
        assert!(Keys::new("a*").is_err());
        assert!(Keys::new(&"x".repeat(65)).is_err());
    }
}
