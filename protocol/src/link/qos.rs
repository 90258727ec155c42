//! The zenoh QoS of each topic, chosen on purpose.
//!
//! Every topic uses `CongestionControl::Block`: on this link every loss must be the
//! emulator's, seeded and counted, never zenoh's. Under `Drop`, a camera frame (76.8 kB at
//! 320×240, fragmented above zenoh's 65535-byte batch) can lose fragments and vanish whole
//! (zenoh issue #2258). Priorities order the link: commands first, then guidance, telemetry,
//! events, and camera frames last, so a frame in flight never delays a kill.

use zenoh::qos::{CongestionControl, Priority};

use super::keys::{BenchTopic, LinkTopic};

/// The QoS of one topic's publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// What a full queue does to the publisher.
    pub congestion_control: CongestionControl,
    /// Transmission priority.
    pub priority: Priority,
    /// Send at once, without batching.
    pub express: bool,
}

impl Qos {
    const fn block(priority: Priority, express: bool) -> Self {
        Self {
            congestion_control: CongestionControl::Block,
            priority,
            express,
        }
    }
}

impl LinkTopic {
    /// This topic's QoS.
    pub fn qos(self) -> Qos {
        match self {
            LinkTopic::Command => Qos::block(Priority::RealTime, true),
            LinkTopic::Guidance | LinkTopic::Heartbeat => {
                Qos::block(Priority::InteractiveHigh, true)
            }
            LinkTopic::Telemetry => Qos::block(Priority::DataHigh, true),
            LinkTopic::Event => Qos::block(Priority::DataHigh, true),
            LinkTopic::Camera(_) => Qos::block(Priority::Data, false),
        }
    }
}

impl BenchTopic {
    /// This topic's QoS: the delivery batches and their answers pace lockstep, so they go
    /// first.
    pub fn qos(self) -> Qos {
        match self {
            BenchTopic::Delivered(_) | BenchTopic::Processed(_) | BenchTopic::LinkConfig => {
                Qos::block(Priority::RealTime, true)
            }
            BenchTopic::TruthState | BenchTopic::FrameTruth | BenchTopic::LinkStats => {
                Qos::block(Priority::DataLow, false)
            }
        }
    }
}

/// Declares a publisher on `key` with `qos`.
pub async fn declare_publisher(
    session: &zenoh::Session,
    key: String,
    qos: Qos,
) -> zenoh::Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key)
        .congestion_control(qos.congestion_control)
        .priority(qos.priority)
        .express(qos.express)
        .await
}
