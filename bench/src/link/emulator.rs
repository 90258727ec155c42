//! [`LinkEmulator`]: both directions of the link and the messages in flight.
//!
//! The caller submits each message with its send time as it leaves its sender, and, as
//! simulation time advances, takes the messages due and forwards them to the receiver,
//! counting each as delivered when it hands it over. A message's direction is its topic's:
//! downlink when the vehicle sends it.

use std::collections::BTreeMap;

use protocol::SimTime;
use protocol::link::LinkTopic;

use super::Direction;
use super::channel::Channel;
use super::config::{LinkConfig, LinkConfigError};
use super::latency::LatencyHistogram;
use super::stats::{DirectionStats, DropCounts, LinkStats, TopicStats};

/// Why a message was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DropCause {
    /// Independent loss (`loss`).
    Loss,
    /// The Gilbert–Elliott chain (`burst`).
    Burst,
    /// The transmit queue was full (`queue_limit_bytes`).
    QueueFull,
}

/// The fate of a submitted message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Submitted {
    /// It will be delivered at `deliver_at`.
    Scheduled {
        /// When `take_due` hands it out.
        deliver_at: SimTime,
    },
    /// It never arrives.
    Dropped(DropCause),
}

/// A message handed to its receiver.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Delivery {
    /// Its topic.
    pub topic: LinkTopic,
    /// Its bytes, unchanged.
    pub payload: Vec<u8>,
    /// When it was sent (clamped to the previous submission's time if it was earlier).
    pub t_sent: SimTime,
    /// When it arrives.
    pub deliver_at: SimTime,
}

/// A scheduled message.
#[derive(Debug, Clone, PartialEq)]
struct InFlight {
    topic: LinkTopic,
    payload: Vec<u8>,
    t_sent: SimTime,
}

/// The counters of one topic.
#[derive(Debug, Clone, PartialEq, Default)]
struct TopicRecord {
    sent: u64,
    delivered: u64,
    dropped: DropCounts,
    in_flight_messages: u64,
    in_flight_bytes: u64,
    latency: LatencyHistogram,
}

/// One direction: its impairments and the counters of its topics.
#[derive(Debug, Clone, PartialEq)]
struct DirectionState {
    channel: Channel,
    topics: Vec<(LinkTopic, TopicRecord)>,
}

impl DirectionState {
    fn new(direction: Direction, config: &LinkConfig, seed: u64, index: u64) -> Self {
        Self {
            channel: Channel::new(*config.direction(direction), seed, index),
            topics: direction
                .topics()
                .map(|t| (t, TopicRecord::default()))
                .collect(),
        }
    }

    fn record(&mut self, topic: LinkTopic) -> &mut TopicRecord {
        let at = match self.topics.iter().position(|(t, _)| *t == topic) {
            Some(at) => at,
            None => {
                self.topics.push((topic, TopicRecord::default()));
                self.topics.len() - 1
            }
        };
        &mut self.topics[at].1
    }

    fn stats(&self, now: SimTime) -> DirectionStats {
        let (queued_messages, queued_bytes) = self.channel.queued(now);
        let topics = self
            .topics
            .iter()
            .map(|(topic, r)| {
                let stats = TopicStats {
                    sent: r.sent,
                    delivered: r.delivered,
                    dropped: r.dropped,
                    in_flight_messages: r.in_flight_messages,
                    in_flight_bytes: r.in_flight_bytes,
                    latency: r.latency.summary(),
                };
                (topic.suffix(), stats)
            })
            .collect();
        DirectionStats {
            out_of_order_submissions: self.channel.out_of_order(),
            queued_messages,
            queued_bytes,
            topics,
        }
    }
}

/// The radio-link emulator: seeded, deterministic, in simulation time.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkEmulator {
    config: LinkConfig,
    downlink: DirectionState,
    uplink: DirectionState,
    /// Keyed by delivery time, then the order of scheduling.
    in_flight: BTreeMap<(SimTime, u64), InFlight>,
    sequence: u64,
    /// The latest time submitted or popped at.
    now: SimTime,
}

impl LinkEmulator {
    /// An emulator with a validated `config`; each direction draws from its own streams of
    /// `seed`, so changing one direction does not change the other's draws.
    pub fn new(config: LinkConfig, seed: u64) -> Result<Self, LinkConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            downlink: DirectionState::new(Direction::Downlink, &config, seed, 0),
            uplink: DirectionState::new(Direction::Uplink, &config, seed, 1),
            in_flight: BTreeMap::new(),
            sequence: 0,
            now: SimTime::ZERO,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    /// Replaces the configuration (validated) for the messages submitted from now on; those
    /// already scheduled keep their delivery time.
    pub fn set_config(&mut self, config: LinkConfig) -> Result<(), LinkConfigError> {
        config.validate()?;
        self.config = config;
        self.downlink.channel.set_config(config.downlink);
        self.uplink.channel.set_config(config.uplink);
        Ok(())
    }

    /// Submits `payload` on `topic`, sent at `t_sent`. Send times must not decrease within a
    /// direction; an earlier one is taken as the previous one's and counted.
    pub fn submit(&mut self, t_sent: SimTime, topic: LinkTopic, payload: Vec<u8>) -> Submitted {
        let state = match Direction::of(topic) {
            Direction::Downlink => &mut self.downlink,
            Direction::Uplink => &mut self.uplink,
        };
        let t_sent = state.channel.clamp_sent(t_sent);
        let bytes = payload.len() as u64;
        let outcome = state.channel.schedule(t_sent, bytes);
        let record = state.record(topic);
        record.sent += 1;
        self.now = self.now.max(t_sent);
        match outcome {
            Ok(deliver_at) => {
                record.in_flight_messages += 1;
                record.in_flight_bytes += bytes;
                self.in_flight.insert(
                    (deliver_at, self.sequence),
                    InFlight {
                        topic,
                        payload,
                        t_sent,
                    },
                );
                self.sequence += 1;
                Submitted::Scheduled { deliver_at }
            }
            Err(cause) => {
                let dropped = &mut record.dropped;
                match cause {
                    DropCause::Loss => dropped.loss += 1,
                    DropCause::Burst => dropped.burst += 1,
                    DropCause::QueueFull => dropped.queue_full += 1,
                }
                Submitted::Dropped(cause)
            }
        }
    }

    /// Every message due by `now` (delivery time ≤ `now`), by delivery time and then
    /// submission order, leaving in flight what is due in direction `kept` (its receiver is
    /// gone: as when a run ends). Each counts as delivered once handed over
    /// ([`LinkEmulator::count_delivered`]); one never handed over stays in flight in the
    /// counters.
    pub fn take_due(&mut self, now: SimTime, kept: Option<Direction>) -> Vec<Delivery> {
        self.now = self.now.max(now);
        let keys: Vec<(SimTime, u64)> = self
            .in_flight
            .range(..=(now, u64::MAX))
            .filter(|(_, m)| Some(Direction::of(m.topic)) != kept)
            .map(|(key, _)| *key)
            .collect();
        keys.into_iter()
            .filter_map(|key| {
                let m = self.in_flight.remove(&key)?;
                Some(Delivery {
                    topic: m.topic,
                    payload: m.payload,
                    t_sent: m.t_sent,
                    deliver_at: key.0,
                })
            })
            .collect()
    }

    /// Counts a message taken with [`LinkEmulator::take_due`] as handed to its receiver.
    pub fn count_delivered(&mut self, delivery: &Delivery) {
        let state = match Direction::of(delivery.topic) {
            Direction::Downlink => &mut self.downlink,
            Direction::Uplink => &mut self.uplink,
        };
        let record = state.record(delivery.topic);
        record.delivered += 1;
        record.in_flight_messages -= 1;
        record.in_flight_bytes -= delivery.payload.len() as u64;
        record.latency.record(
            delivery
                .deliver_at
                .as_micros()
                .saturating_sub(delivery.t_sent.as_micros()),
        );
    }

    /// When the next message is due, if any is in flight, leaving out direction `kept`.
    pub fn next_delivery(&self, kept: Option<Direction>) -> Option<SimTime> {
        self.in_flight
            .iter()
            .find(|(_, m)| Some(Direction::of(m.topic)) != kept)
            .map(|((t, _), _)| *t)
    }

    /// The counters so far; queues as of the latest time submitted or popped at.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            downlink: self.downlink.stats(self.now),
            uplink: self.uplink.stats(self.now),
        }
    }
}

#[cfg(test)]
mod tests;
