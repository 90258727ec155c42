//! The radio-link emulator: pure logic that decides, for every message crossing the link,
//! whether it arrives and when, in simulation time, seeded and deterministic.
//!
//! Per direction, in this order: the loss models ([`gilbert_elliott`] bursts, then independent
//! loss), the transmit queue (tail drop past `queue_limit_bytes`, then `payload.len() /
//! bandwidth_bytes_s` on the air after the previous message), the fixed latency plus a
//! [`jitter`] draw, and last the ordering rule (FIFO unless `reorder`). Nothing here reads a
//! clock or touches the network: the caller submits messages with their send time and pops
//! the ones due at the time it passes in.
//!
//! - [`config`]: [`LinkConfig`], one [`DirectionConfig`] per direction, and their checks.
//! - [`jitter`]: the delay distributions added to the fixed latency.
//! - [`gilbert_elliott`]: the two-state burst-loss chain.
//! - [`channel`]: one direction's impairments applied to one message.
//! - [`latency`]: a bounded histogram of applied latencies.
//! - [`stats`]: the counters, as published.
//! - [`emulator`]: [`LinkEmulator`], both directions and the messages in flight.
//! - [`schedule`]: changes of the impairments at set simulation times.

pub mod channel;
pub mod config;
pub mod emulator;
pub mod gilbert_elliott;
pub mod jitter;
pub mod latency;
pub mod schedule;
pub mod stats;

pub use config::{DirectionConfig, LinkConfig, LinkConfigError};
pub use emulator::{Delivery, DropCause, LinkEmulator, Submitted};
pub use gilbert_elliott::BurstConfig;
pub use jitter::Jitter;
pub use latency::LatencySummary;
pub use schedule::{LinkChange, LinkSchedule};
pub use stats::{DirectionStats, DropCounts, LinkStats, TopicStats};

use protocol::link::{LinkTopic, Side};

/// A direction of the radio link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Vehicle → ground station.
    Downlink,
    /// Ground station → vehicle.
    Uplink,
}

impl Direction {
    /// The direction `topic` travels in: downlink when the vehicle sends it.
    pub fn of(topic: LinkTopic) -> Self {
        match topic.sender() {
            Side::Vehicle => Direction::Downlink,
            Side::Gcs => Direction::Uplink,
        }
    }

    /// The topics that travel in this direction.
    pub fn topics(self) -> impl Iterator<Item = LinkTopic> {
        LinkTopic::ALL
            .into_iter()
            .filter(move |t| Direction::of(*t) == self)
    }
}
