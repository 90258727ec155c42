//! One direction of the link: the fate of each message, in submission order.
//!
//! For a message of n bytes sent at t: the burst chain and then independent loss may drop it;
//! with a bandwidth B it waits for the channel, is dropped if the queue would pass its limit,
//! and is on the air until `finish = max(t, previous finish) + n/B`; it arrives at
//! `finish + latency + jitter`, or, without `reorder`, no earlier than any message before it.
//!
//! Every message draws the same number of values from each of two generators, one for the
//! loss decisions and one for the delay, so changing one impairment does not shift the draws
//! of another.

use std::collections::VecDeque;

use protocol::SimTime;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::DirectionConfig;
use super::emulator::DropCause;
use super::gilbert_elliott::GilbertElliott;

/// A message on the air or waiting for it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Queued {
    /// When its transmission ends, µs.
    finish_us: f64,
    bytes: u64,
}

/// One direction's configuration and state.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Channel {
    config: DirectionConfig,
    loss_rng: ChaCha8Rng,
    delay_rng: ChaCha8Rng,
    chain: GilbertElliott,
    last_sent: SimTime,
    out_of_order: u64,
    /// When the channel is next free, µs.
    busy_until_us: f64,
    queue: VecDeque<Queued>,
    queued_bytes: u64,
    latest_delivery: SimTime,
}

impl Channel {
    /// A channel whose generators are streams `2·index` and `2·index + 1` of `seed`.
    pub(super) fn new(config: DirectionConfig, seed: u64, index: u64) -> Self {
        let stream = |id: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(id);
            rng
        };
        Self {
            config,
            loss_rng: stream(2 * index),
            delay_rng: stream(2 * index + 1),
            chain: GilbertElliott::default(),
            last_sent: SimTime::ZERO,
            out_of_order: 0,
            busy_until_us: 0.0,
            queue: VecDeque::new(),
            queued_bytes: 0,
            latest_delivery: SimTime::ZERO,
        }
    }

    /// Replaces the configuration (validated) for the messages that follow; the queue, the
    /// chain's state and the generators carry on.
    pub(super) fn set_config(&mut self, config: DirectionConfig) {
        self.config = config;
    }

    /// The send time to use for a message sent at `t_sent`: the previous one's if `t_sent`
    /// is earlier (counted).
    pub(super) fn clamp_sent(&mut self, t_sent: SimTime) -> SimTime {
        if t_sent < self.last_sent {
            self.out_of_order += 1;
        }
        self.last_sent = self.last_sent.max(t_sent);
        self.last_sent
    }

    /// Submissions that were earlier than the one before.
    pub(super) fn out_of_order(&self) -> u64 {
        self.out_of_order
    }

    /// The delivery time of a message of `bytes` sent at `t_sent` (already clamped), or why
    /// it is dropped.
    pub(super) fn schedule(&mut self, t_sent: SimTime, bytes: u64) -> Result<SimTime, DropCause> {
        let c = self.config;
        let delay_ms = c.jitter.delay_ms(c.latency_ms, &mut self.delay_rng);
        let [u_burst_loss, u_burst_move, u_loss]: [f64; 3] =
            std::array::from_fn(|_| self.loss_rng.random());
        if let Some(burst) = &c.burst
            && self.chain.step(burst, u_burst_loss, u_burst_move)
        {
            return Err(DropCause::Burst);
        }
        if u_loss < c.loss {
            return Err(DropCause::Loss);
        }
        let t_us = t_sent.as_micros() as f64;
        while let Some(done) = self.queue.front().filter(|q| q.finish_us <= t_us) {
            self.queued_bytes -= done.bytes;
            self.queue.pop_front();
        }
        let finish_us = if c.bandwidth_bytes_s > 0.0 {
            if c.queue_limit_bytes > 0 && self.queued_bytes + bytes > c.queue_limit_bytes {
                return Err(DropCause::QueueFull);
            }
            let finish_us = t_us.max(self.busy_until_us) + bytes as f64 * 1e6 / c.bandwidth_bytes_s;
            self.busy_until_us = finish_us;
            self.queue.push_back(Queued { finish_us, bytes });
            self.queued_bytes += bytes;
            finish_us
        } else {
            t_us
        };
        let own = SimTime::from_micros((finish_us + delay_ms * 1e3).round() as u64);
        let deliver_at = if c.reorder {
            own
        } else {
            own.max(self.latest_delivery)
        };
        self.latest_delivery = self.latest_delivery.max(deliver_at);
        Ok(deliver_at)
    }

    /// Messages and bytes waiting for or on the air at `t`.
    pub(super) fn queued(&self, t: SimTime) -> (u64, u64) {
        let t_us = t.as_micros() as f64;
        self.queue
            .iter()
            .filter(|q| q.finish_us > t_us)
            .fold((0, 0), |(n, bytes), q| (n + 1, bytes + q.bytes))
    }
}
