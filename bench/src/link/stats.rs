//! The link's counters as published (JSON on a bench key, and in the log at exit).
//!
//! ```json
//! {"downlink": {"out_of_order_submissions": 0, "queued_messages": 2, "queued_bytes": 20000,
//!   "topics": {"telemetry": {"sent": 10, "delivered": 8,
//!     "dropped": {"loss": 1, "burst": 0, "queue_full": 0},
//!     "in_flight_messages": 1, "in_flight_bytes": 120,
//!     "latency": {"count": 8, "mean_ms": 41.2, "std_ms": 3.1, "min_ms": 36.0,
//!                 "max_ms": 47.5, "p50_ms": 40.9, "p99_ms": 47.5}}, ...}},
//!  "uplink": {...}}
//! ```

use std::collections::BTreeMap;

use serde::Serialize;

use super::latency::LatencySummary;

/// Both directions.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LinkStats {
    /// Vehicle → ground station.
    pub downlink: DirectionStats,
    /// Ground station → vehicle.
    pub uplink: DirectionStats,
}

/// One direction.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct DirectionStats {
    /// Submissions earlier than the one before, sent at the earlier's time instead.
    pub out_of_order_submissions: u64,
    /// Messages waiting for or on the air, at the latest time the emulator was given.
    pub queued_messages: u64,
    /// Their payload bytes.
    pub queued_bytes: u64,
    /// Per topic of this direction, by key suffix (`telemetry`, `camera/front`, …).
    pub topics: BTreeMap<String, TopicStats>,
}

/// One topic.
#[derive(Debug, Clone, PartialEq, Default, Serialize, schemars::JsonSchema)]
pub struct TopicStats {
    /// Messages submitted.
    pub sent: u64,
    /// Messages handed to their receiver.
    pub delivered: u64,
    /// Messages dropped, by cause.
    pub dropped: DropCounts,
    /// Messages scheduled and not yet delivered.
    pub in_flight_messages: u64,
    /// Their payload bytes.
    pub in_flight_bytes: u64,
    /// Applied latency (delivery − send time) of the delivered messages; `null` before the
    /// first.
    pub latency: Option<LatencySummary>,
}

/// Dropped messages by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, schemars::JsonSchema)]
pub struct DropCounts {
    /// Independent loss.
    pub loss: u64,
    /// Gilbert–Elliott burst loss.
    pub burst: u64,
    /// Transmit queue full.
    pub queue_full: u64,
}

impl DropCounts {
    /// All causes together.
    pub fn total(&self) -> u64 {
        self.loss + self.burst + self.queue_full
    }
}
