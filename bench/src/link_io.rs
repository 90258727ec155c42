//! The link emulator on zenoh: the bench's second I/O edge (the first is `node.rs`, CAN).
//!
//! It subscribes to both sides' `tx` keys, stamps each sample with the simulation time it
//! carries and submits it to the [`LinkEmulator`]; it publishes each delivery on the
//! receiver's `rx` key, byte for byte, followed by a [`Delivered`] batch marker (also sent
//! every 100 ms as the receivers' clock). In lockstep the node then waits for each side's
//! [`Processed`] answer, and for the samples that answer says were sent, before simulation
//! time goes on. A `LinkConfig` as JSON on `bench/link/config` replaces the impairments
//! during a run; the counters go out on `bench/link/stats` every second.
//!
//! With [`LinkIo::record`] it also keeps what it saw for the run's recording
//! ([`LinkIo::take_records`]): each message as sent with its fate, each delivery, the
//! counters, and the ground station's diagnostics (`gcs/diag/**`).

use std::time::Duration;

use protocol::SimTime;
use protocol::link::bench::{Delivered, FrameTruth, LinkFate, Processed};
use protocol::link::codec::{decode_json, encode_json, message_time};
use protocol::link::diagnostics::DiagTopic;
use protocol::link::lookahead::{AnswerWindow, WindowStats};
use protocol::link::qos::declare_publisher;
use protocol::link::{BenchTopic, Keys, LinkTopic, Side};
use thiserror::Error;
use tokio::time::Instant;

use crate::link::{
    Delivery, Direction, DropCause, LinkConfig, LinkEmulator, LinkSchedule, LinkStats, Submitted,
};

/// How often each side gets a batch marker when nothing is delivered to it.
pub const MARKER_PERIOD: Duration = Duration::from_millis(100);
/// How often the counters are published.
const STATS_PERIOD: Duration = Duration::from_secs(1);

/// A failure of the link side.
#[derive(Debug, Error)]
pub enum LinkIoError {
    /// zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// Lockstep: a side did not answer a batch.
    #[error("lockstep: the {side} did not answer the link batch at {t} within {timeout:?}; {hint}")]
    NoAnswer {
        /// `vehicle` or `ground station`.
        side: &'static str,
        /// The batch's time.
        t: SimTime,
        /// The bound.
        timeout: Duration,
        /// What to do.
        hint: &'static str,
    },
}

fn zenoh_error(e: impl std::fmt::Display) -> LinkIoError {
    LinkIoError::Zenoh(e.to_string())
}

fn index(side: Side) -> usize {
    match side {
        Side::Vehicle => 0,
        Side::Gcs => 1,
    }
}

fn describe(side: Side) -> (&'static str, &'static str) {
    match side {
        Side::Vehicle => (
            "vehicle",
            "is it running with --link emulated on this zenoh network?",
        ),
        Side::Gcs => (
            "ground station",
            "start the groundstation on this zenoh network, or run the bench with --link off",
        ),
    }
}

/// Something the link saw, for the run's recording.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkRecord {
    /// A message as its sender sent it, and what the emulator did with it.
    Sent {
        /// Its topic.
        topic: LinkTopic,
        /// Its bytes.
        payload: Vec<u8>,
        /// Its delay or loss.
        fate: LinkFate,
    },
    /// A message handed to its receiver at `t`.
    Delivered {
        /// When.
        t: SimTime,
        /// Its topic.
        topic: LinkTopic,
        /// Its bytes.
        payload: Vec<u8>,
    },
    /// A ground-station diagnostics message (stamped inside).
    Diag {
        /// Its topic.
        topic: DiagTopic,
        /// Its bytes.
        payload: Vec<u8>,
    },
    /// The counters at `t`.
    Stats {
        /// When.
        t: SimTime,
        /// The counters.
        stats: LinkStats,
    },
}

fn fate(t_sent: SimTime, topic: LinkTopic, bytes: usize, submitted: Submitted) -> LinkFate {
    let (deliver_at_us, dropped) = match submitted {
        Submitted::Scheduled { deliver_at } => (Some(deliver_at), None),
        Submitted::Dropped(cause) => (
            None,
            Some(
                match cause {
                    DropCause::Loss => "loss",
                    DropCause::Burst => "burst",
                    DropCause::QueueFull => "queue_full",
                }
                .to_owned(),
            ),
        ),
    };
    LinkFate {
        t_sent_us: t_sent,
        topic: topic.suffix(),
        downlink: topic.sender() == Side::Vehicle,
        bytes: bytes as u64,
        deliver_at_us,
        dropped,
    }
}

/// A batch for the ground station that waits behind the one outstanding (lookahead rule 1):
/// its deliveries and its marker, published together.
#[derive(Debug, Clone, PartialEq)]
struct HeldBatch {
    deliveries: Vec<Delivery>,
    marker: Delivered,
}

type Subscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The emulator and its zenoh endpoints.
pub struct LinkIo {
    keys: Keys,
    emulator: LinkEmulator,
    session: zenoh::Session,
    tx: [Subscriber; 2],
    processed: Subscriber,
    config: Subscriber,
    rx: Vec<(LinkTopic, zenoh::pubsub::Publisher<'static>)>,
    delivered_pub: [zenoh::pubsub::Publisher<'static>; 2],
    stats_pub: zenoh::pubsub::Publisher<'static>,
    frame_truth_pub: zenoh::pubsub::Publisher<'static>,
    received: [u64; 2],
    /// What the side's earlier processes sent: a side started again counts from zero.
    sent_before: [u64; 2],
    delivered: [u64; 2],
    next_marker: [SimTime; 2],
    next_stats: SimTime,
    unstamped: u64,
    answers: [Option<Processed>; 2],
    marked: [u64; 2],
    /// What each side sent and is not yet submitted.
    incoming: [Vec<(SimTime, LinkTopic, Vec<u8>)>; 2],
    /// Lockstep: the ground station's batches between the bench and its answers; `None` in
    /// real time, where nothing waits for an answer.
    gcs_window: Option<AnswerWindow<HeldBatch>>,
    /// Whether the bench runs ahead of the ground station's answers by the uplink's least
    /// delay (lockstep), or waits for each at once (a serial bench).
    lookahead: bool,
    /// The latest time drained or delivered at.
    clock: SimTime,
    alive_sub: Subscriber,
    alive: [bool; 2],
    seen: [bool; 2],
    schedule: LinkSchedule,
    records: Option<Vec<LinkRecord>>,
    diag: Option<Subscriber>,
}

impl LinkIo {
    /// Declares every subscriber and publisher on `session`.
    pub async fn open(
        session: zenoh::Session,
        keys: Keys,
        emulator: LinkEmulator,
    ) -> Result<Self, LinkIoError> {
        let sub = |key: String| {
            let session = &session;
            async move { session.declare_subscriber(key).await.map_err(zenoh_error) }
        };
        let tx = [
            sub(keys.tx_all(Side::Vehicle)).await?,
            sub(keys.tx_all(Side::Gcs)).await?,
        ];
        let processed = sub(format!("{}/*/processed", keys.bench_prefix())).await?;
        let config = sub(keys.bench(BenchTopic::LinkConfig)).await?;
        let alive_sub = session
            .liveliness()
            .declare_subscriber(keys.alive_all())
            .history(true)
            .await
            .map_err(zenoh_error)?;
        let mut rx = Vec::new();
        for topic in LinkTopic::ALL {
            rx.push((
                topic,
                declare_publisher(&session, keys.rx(topic), topic.qos())
                    .await
                    .map_err(zenoh_error)?,
            ));
        }
        let marker = |side: Side| {
            let topic = BenchTopic::Delivered(side);
            declare_publisher(&session, keys.bench(topic), topic.qos())
        };
        let delivered_pub = [
            marker(Side::Vehicle).await.map_err(zenoh_error)?,
            marker(Side::Gcs).await.map_err(zenoh_error)?,
        ];
        let stats_pub = declare_publisher(
            &session,
            keys.bench(BenchTopic::LinkStats),
            BenchTopic::LinkStats.qos(),
        )
        .await
        .map_err(zenoh_error)?;
        let frame_truth_pub = declare_publisher(
            &session,
            keys.bench(BenchTopic::FrameTruth),
            BenchTopic::FrameTruth.qos(),
        )
        .await
        .map_err(zenoh_error)?;
        Ok(Self {
            keys,
            emulator,
            session,
            tx,
            processed,
            config,
            rx,
            delivered_pub,
            stats_pub,
            frame_truth_pub,
            received: [0; 2],
            delivered: [0; 2],
            next_marker: [SimTime::ZERO; 2],
            next_stats: SimTime::ZERO,
            unstamped: 0,
            answers: [None, None],
            sent_before: [0, 0],
            marked: [0; 2],
            incoming: [Vec::new(), Vec::new()],
            gcs_window: None,
            lookahead: true,
            clock: SimTime::ZERO,
            alive_sub,
            alive: [false; 2],
            seen: [false; 2],
            schedule: LinkSchedule::default(),
            records: None,
            diag: None,
        })
    }

    /// Keeps what the link sees for [`LinkIo::take_records`], and subscribes to the ground
    /// station's diagnostics (only then: a subscriber nobody drains would fill up and hold
    /// the ground station's publisher).
    pub async fn record(&mut self) -> Result<(), LinkIoError> {
        let diag = self
            .session
            .declare_subscriber(self.keys.diag_all())
            .await
            .map_err(zenoh_error)?;
        self.diag = Some(diag);
        self.records = Some(Vec::new());
        Ok(())
    }

    /// What the link saw since the last call, in order; the ground station's diagnostics
    /// that have arrived are taken in first.
    pub fn take_records(&mut self) -> Vec<LinkRecord> {
        while let Some(Ok(Some(sample))) = self.diag.as_ref().map(|d| d.try_recv()) {
            let topic = self.keys.parse_diag(sample.key_expr().as_str());
            if let (Some(topic), Some(records)) = (topic, self.records.as_mut()) {
                records.push(LinkRecord::Diag {
                    topic,
                    payload: sample.payload().to_bytes().into_owned(),
                });
            }
        }
        self.records
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn submit(&mut self, t_sent: SimTime, topic: LinkTopic, payload: Vec<u8>) {
        let kept = self.records.is_some().then(|| payload.clone());
        let submitted = self.emulator.submit(t_sent, topic, payload);
        if let Submitted::Dropped(cause) = submitted {
            tracing::trace!(?topic, ?cause, "link dropped a sample");
        }
        if let (Some(records), Some(payload)) = (self.records.as_mut(), kept) {
            records.push(LinkRecord::Sent {
                topic,
                fate: fate(t_sent, topic, payload.len(), submitted),
                payload,
            });
        }
    }

    /// Changes the impairments at set times of the run.
    pub fn with_schedule(mut self, schedule: LinkSchedule) -> Self {
        self.schedule = schedule;
        self
    }

    /// Applies the scheduled changes due at `now`, before anything is sent at `now`.
    pub fn apply_schedule(&mut self, now: SimTime) {
        if let Some(config) = self.schedule.due(now, *self.emulator.config()) {
            match self.emulator.set_config(config) {
                Ok(()) => tracing::info!(t = %now, config = ?config, "scheduled link change"),
                Err(error) => tracing::warn!(%error, "rejected a scheduled link change"),
            }
        }
    }

    /// The emulator's counters.
    pub fn stats(&self) -> LinkStats {
        self.emulator.stats()
    }

    /// Samples that carried no readable time and were stamped with the bench's.
    pub fn unstamped(&self) -> u64 {
        self.unstamped
    }

    fn take(&mut self, sender: Side, sample: &zenoh::sample::Sample, now: SimTime) {
        self.received[index(sender)] += 1;
        let Some(topic) = self
            .keys
            .parse_tx(sample.key_expr().as_str())
            .filter(|t| t.sender() == sender)
        else {
            return;
        };
        let payload = sample.payload().to_bytes().into_owned();
        let t_sent = match message_time(topic, &payload) {
            Ok(t) => t,
            Err(_) => {
                // Forwarded all the same (the receiver counts it as malformed), at our time.
                self.unstamped += 1;
                now
            }
        };
        self.incoming[index(sender)].push((t_sent, topic, payload));
    }

    /// Submits what was taken in from `sender`, in a fixed order (stamp, topic, bytes) rather
    /// than the order zenoh delivered it in: topics of different priorities may overtake one
    /// another on the way, and the emulator's draws go by submission order. (The sides send
    /// on different directions, whose draws are independent.)
    fn submit_incoming(&mut self, sender: Side) {
        let order = |topic: &LinkTopic| LinkTopic::ALL.iter().position(|t| t == topic);
        let mut incoming = std::mem::take(&mut self.incoming[index(sender)]);
        incoming.sort_by(|a, b| (a.0, order(&a.1), &a.2).cmp(&(b.0, order(&b.1), &b.2)));
        for (t_sent, topic, payload) in incoming {
            self.submit(t_sent, topic, payload);
        }
    }

    /// Submits a sample that the bench itself sends as the vehicle (its cameras' frames),
    /// stamped `t`.
    pub fn submit_local(&mut self, t: SimTime, topic: LinkTopic, payload: Vec<u8>) {
        self.submit(t, topic, payload);
    }

    /// Publishes the truth of a camera capture on `bench/truth/frame`.
    pub async fn publish_frame_truth(&self, truth: &FrameTruth) -> Result<(), LinkIoError> {
        let bytes = encode_json(truth).map_err(zenoh_error)?;
        self.frame_truth_pub.put(bytes).await.map_err(zenoh_error)
    }

    /// Takes in every sample that has arrived, and any new configuration. In lockstep the
    /// ground station's samples are submitted with the answer that counts them (lookahead
    /// rule 3), never a part of them.
    pub fn drain(&mut self, now: SimTime) {
        self.clock = now;
        for sender in [Side::Vehicle, Side::Gcs] {
            while let Ok(Some(sample)) = self.tx[index(sender)].try_recv() {
                self.take(sender, &sample, now);
            }
        }
        self.submit_incoming(Side::Vehicle);
        if self.gcs_window.is_none() {
            self.submit_incoming(Side::Gcs);
        }
        while let Ok(Some(sample)) = self.config.try_recv() {
            match decode_json::<LinkConfig>(&sample.payload().to_bytes())
                .map_err(|e| e.to_string())
                .and_then(|c| self.emulator.set_config(c).map_err(|e| e.to_string()))
            {
                Ok(()) => {
                    tracing::info!(config = ?self.emulator.config(), "link impairments changed");
                    self.refresh_lookahead();
                }
                Err(error) => tracing::warn!(%error, "rejected a link configuration"),
            }
        }
    }

    /// Waits until `count` samples in all have arrived from `sender`'s process (counted
    /// from its start: what the processes before it sent comes on top).
    pub async fn wait_received(
        &mut self,
        sender: Side,
        count: u64,
        now: SimTime,
        timeout: Duration,
    ) -> Result<(), LinkIoError> {
        let deadline = Instant::now() + timeout;
        let count = self.sent_before[index(sender)] + count;
        while self.received[index(sender)] < count {
            let sample = tokio::time::timeout_at(deadline, self.tx[index(sender)].recv_async())
                .await
                .map_err(|_| {
                    let (side, hint) = describe(sender);
                    LinkIoError::NoAnswer {
                        side,
                        t: now,
                        timeout,
                        hint,
                    }
                })?
                .map_err(zenoh_error)?;
            self.take(sender, &sample, now);
        }
        self.submit_incoming(sender);
        Ok(())
    }

    /// Publishes everything due at `now`, then a batch marker to each side that got
    /// something or whose marker is due. Returns the sides that got a marker and whose
    /// answer the caller awaits: in lockstep the ground station's batches go through its
    /// window instead (held while one is outstanding; [`LinkIo::settle_to_deliver`]).
    pub async fn deliver(&mut self, now: SimTime) -> Result<Vec<Side>, LinkIoError> {
        let due = self.emulator.take_due(now, self.kept_in_flight());
        let mut got = [false; 2];
        let mut to_gcs = Vec::new();
        for delivery in due {
            let receiver = delivery.topic.sender().other();
            self.delivered[index(receiver)] += 1;
            got[index(receiver)] = true;
            match receiver {
                Side::Vehicle => self.put_rx(now, delivery).await?,
                Side::Gcs => to_gcs.push(delivery),
            }
        }
        let mut marked = Vec::new();
        for side in [Side::Vehicle, Side::Gcs] {
            let i = index(side);
            if !(got[i] || now >= self.next_marker[i]) {
                continue;
            }
            let marker = Delivered {
                t_us: now,
                delivered: self.delivered[i],
            };
            self.next_marker[i] = now + MARKER_PERIOD;
            let batch = HeldBatch {
                deliveries: match side {
                    Side::Vehicle => Vec::new(),
                    Side::Gcs => std::mem::take(&mut to_gcs),
                },
                marker,
            };
            let batch = match (side, self.gcs_window.as_mut()) {
                (Side::Gcs, Some(window)) => window.offer(now, batch),
                _ => {
                    marked.push(side);
                    Some(batch)
                }
            };
            if let Some(batch) = batch {
                self.publish_batch(side, batch).await?;
            }
        }
        if now >= self.next_stats {
            let stats = self.emulator.stats();
            let bytes = encode_json(&stats).map_err(zenoh_error)?;
            if let Some(records) = self.records.as_mut() {
                records.push(LinkRecord::Stats { t: now, stats });
            }
            self.stats_pub.put(bytes).await.map_err(zenoh_error)?;
            self.next_stats = now + STATS_PERIOD;
        }
        Ok(marked)
    }

    /// Publishes a delivery due at `t` to its receiver; only then does the emulator count it
    /// as delivered and the recording keep it, so that a batch held for a ground station that
    /// leaves meanwhile is neither (its messages stay in flight, as at a run's end).
    async fn put_rx(&mut self, t: SimTime, delivery: Delivery) -> Result<(), LinkIoError> {
        self.emulator.count_delivered(&delivery);
        let Delivery { topic, payload, .. } = delivery;
        if let Some(records) = self.records.as_mut() {
            records.push(LinkRecord::Delivered {
                t,
                topic,
                payload: payload.clone(),
            });
        }
        if let Some((_, publisher)) = self.rx.iter().find(|(t, _)| *t == topic) {
            publisher.put(payload).await.map_err(zenoh_error)?;
        }
        Ok(())
    }

    /// Publishes a batch to `side`: its deliveries, then its marker.
    async fn publish_batch(&mut self, side: Side, batch: HeldBatch) -> Result<(), LinkIoError> {
        for delivery in batch.deliveries {
            self.put_rx(batch.marker.t_us, delivery).await?;
        }
        self.publish_marker(side, batch.marker).await
    }

    async fn publish_marker(&mut self, side: Side, marker: Delivered) -> Result<(), LinkIoError> {
        self.delivered_pub[index(side)]
            .put(encode_json(&marker).map_err(zenoh_error)?)
            .await
            .map_err(zenoh_error)?;
        self.marked[index(side)] = marker.delivered;
        Ok(())
    }

    async fn mark(&mut self, side: Side, now: SimTime) -> Result<(), LinkIoError> {
        let marker = Delivered {
            t_us: now,
            delivered: self.delivered[index(side)],
        };
        self.next_marker[index(side)] = now + MARKER_PERIOD;
        self.publish_marker(side, marker).await
    }

    /// The least delay of the uplink, now and in every scheduled change: nothing the
    /// ground station sends in answer to the batch at t arrives before t + that.
    fn uplink_least_delay(&self) -> Duration {
        self.schedule
            .uplinks()
            .chain(std::iter::once(self.emulator.config().uplink))
            .map(|uplink| uplink.least_delay())
            .min()
            .unwrap_or(Duration::ZERO)
    }

    fn refresh_lookahead(&mut self) {
        let least_delay = self.uplink_least_delay();
        if let Some(window) = self.gcs_window.as_mut() {
            window.set_least_delay(least_delay);
        }
    }

    /// Runs ahead of the ground station's answers by the uplink's least delay (the default),
    /// or, with `false`, waits for each answer at once; lockstep only.
    pub fn with_lookahead(mut self, lookahead: bool) -> Self {
        self.lookahead = lookahead;
        self
    }

    /// Lockstep: takes in the ground station's answers and samples that have arrived, and
    /// completes what it can (rules 1 and 3, [`LinkIo::complete_gcs`]). Never waits.
    async fn pump_gcs(&mut self, now: SimTime) -> Result<(), LinkIoError> {
        while let Ok(Some(sample)) = self.processed.try_recv() {
            self.take_answer(&sample);
        }
        while let Ok(Some(sample)) = self.tx[index(Side::Gcs)].try_recv() {
            self.take(Side::Gcs, &sample, now);
        }
        while let Some(batch) = self.complete_gcs() {
            self.publish_batch(Side::Gcs, batch).await?;
        }
        while let Ok(Some(sample)) = self.alive_sub.try_recv() {
            self.take_liveliness(&sample);
        }
        // A side that is not on the link is not waited for (it is again once it is back).
        if let (Some(window), false) = (self.gcs_window.as_mut(), self.alive[index(Side::Gcs)]) {
            window.abandon();
        }
        Ok(())
    }

    /// Lockstep: once the outstanding batch's answer is complete (the answer and the samples
    /// it counts), submits those samples and hands back the next held batch to publish.
    fn complete_gcs(&mut self) -> Option<HeldBatch> {
        let gcs = index(Side::Gcs);
        let window = self.gcs_window.as_mut()?;
        let t = window.outstanding()?;
        let marked = self.marked[gcs];
        let answer = self.answers[gcs]
            .filter(|a| a.t_us >= t && a.delivered >= marked)
            .filter(|a| self.received[gcs] >= self.sent_before[gcs] + a.sent)?;
        let next = window.answered(answer.leaving);
        self.submit_incoming(Side::Gcs);
        next.map(|(_, batch)| batch)
    }

    /// Lockstep: keeps the ground station busy and waits, while `needed` says an answer is,
    /// for its answers (a side that has left is not waited for).
    async fn settle_gcs(
        &mut self,
        now: SimTime,
        timeout: Duration,
        needed: impl Fn(&AnswerWindow<HeldBatch>) -> bool,
    ) -> Result<(), LinkIoError> {
        let deadline = Instant::now() + timeout;
        let gcs = index(Side::Gcs);
        loop {
            self.pump_gcs(now).await?;
            if !self.gcs_window.as_ref().is_some_and(&needed) {
                return Ok(());
            }
            let (side, hint) = describe(Side::Gcs);
            let late = || LinkIoError::NoAnswer {
                side,
                t: now,
                timeout,
                hint,
            };
            tokio::select! {
                sample = tokio::time::timeout_at(deadline, self.processed.recv_async()) => {
                    let sample = sample.map_err(|_| late())?.map_err(zenoh_error)?;
                    self.take_answer(&sample);
                }
                sample = tokio::time::timeout_at(deadline, self.tx[gcs].recv_async()) => {
                    let sample = sample.map_err(|_| late())?.map_err(zenoh_error)?;
                    self.take(Side::Gcs, &sample, now);
                }
                sample = self.alive_sub.recv_async() => {
                    let sample = sample.map_err(zenoh_error)?;
                    self.take_liveliness(&sample);
                }
            }
        }
    }

    /// Lockstep, before delivering at `now`: every answer that may cause a delivery by `now`
    /// is in (lookahead rule 2); the others may still be on their way.
    pub async fn settle_to_deliver(
        &mut self,
        now: SimTime,
        timeout: Duration,
    ) -> Result<(), LinkIoError> {
        self.settle_gcs(now, timeout, |w| w.needed_to_deliver(now))
            .await
    }

    /// Lockstep, before the step at `now`: every answer to a batch at t with t + lookahead
    /// < `now` is in (rule 2), and, when the link's schedule changes at `now`, every answer
    /// to a batch before it (rule 5).
    pub async fn settle_to_step(
        &mut self,
        now: SimTime,
        timeout: Duration,
    ) -> Result<(), LinkIoError> {
        let change = self.schedule.next_at().filter(|at| *at <= now);
        self.settle_gcs(now, timeout, |w| {
            w.needed_to_step(now) || change.is_some_and(|at| w.needed_before_change(at))
        })
        .await?;
        if let Some(window) = self.gcs_window.as_mut() {
            window.stepped(now);
        }
        Ok(())
    }

    /// Lockstep, at the end of the run: every batch is answered, as a serial bench would
    /// have it (held ones are published first).
    pub async fn settle_all(&mut self, now: SimTime, timeout: Duration) -> Result<(), LinkIoError> {
        self.settle_gcs(now, timeout, |w| w.outstanding().is_some())
            .await
    }

    /// Lockstep: how often and how far the bench ran ahead of the ground station.
    pub fn lookahead_stats(&self) -> Option<WindowStats> {
        self.gcs_window.as_ref().map(AnswerWindow::stats)
    }

    /// Whether the run ends before the step at `now` because the ground station is done:
    /// it said it leaves (in lockstep the run ends at the first step after its last batch
    /// and the lookahead, rule 4, whenever its process exits meanwhile; in real time at
    /// once), or it left the link without saying so (killed).
    pub fn gcs_done(&mut self, now: SimTime) -> bool {
        let said = match &self.gcs_window {
            Some(window) => window.left_after().map(|_| window.ends_run(now)),
            None => self.answers[index(Side::Gcs)]
                .is_some_and(|a| a.leaving)
                .then_some(true),
        };
        said.unwrap_or_else(|| self.has_left(Side::Gcs))
    }

    /// Whether a delivery is due at or before `now` (new samples may have been submitted).
    pub fn due(&self, now: SimTime) -> bool {
        self.emulator
            .next_delivery(self.kept_in_flight())
            .is_some_and(|t| t <= now)
    }

    /// Lockstep: the direction whose deliveries stay in flight because their receiver has
    /// said it leaves (the ground station, while the run goes on to its end, rule 4), as
    /// when a run ends.
    fn kept_in_flight(&self) -> Option<Direction> {
        self.gcs_window
            .as_ref()
            .and_then(AnswerWindow::left_after)
            .map(|_| Direction::Downlink)
    }

    fn take_answer(&mut self, sample: &zenoh::sample::Sample) {
        let key = sample.key_expr().as_str();
        let side = [Side::Vehicle, Side::Gcs]
            .into_iter()
            .find(|s| key == self.keys.bench(BenchTopic::Processed(*s)));
        match (side, decode_json::<Processed>(&sample.payload().to_bytes())) {
            (Some(side), Ok(answer)) => self.answers[index(side)] = Some(answer),
            (_, Err(e)) => tracing::warn!(error = %e, "malformed batch answer"),
            _ => {}
        }
    }

    fn take_liveliness(&mut self, sample: &zenoh::sample::Sample) {
        let key = sample.key_expr().as_str();
        for side in [Side::Vehicle, Side::Gcs] {
            if key == self.keys.alive(side) {
                let alive = sample.kind() == zenoh::sample::SampleKind::Put;
                if self.alive[index(side)] != alive {
                    let (name, _) = describe(side);
                    if alive {
                        tracing::info!("the {name} is on the link");
                    } else {
                        tracing::warn!("the {name} left the link; going on without it");
                        if side == Side::Gcs {
                            self.last_of_gcs();
                        }
                        // A process started in its place counts what it sends from zero
                        // (what the old one sent may still be queued: counted, not awaited).
                        self.sent_before[index(side)] = self.received[index(side)];
                        self.answers[index(side)] = None;
                    }
                }
                self.alive[index(side)] = alive;
                self.seen[index(side)] |= alive;
            }
        }
    }

    /// The ground station has left: what it sent before (its last answer, saying it leaves,
    /// and the samples it counts) is here by now, and is taken in before its counts are
    /// reset; nothing more is awaited from it.
    fn last_of_gcs(&mut self) {
        while let Ok(Some(sample)) = self.processed.try_recv() {
            self.take_answer(&sample);
        }
        while let Ok(Some(sample)) = self.tx[index(Side::Gcs)].try_recv() {
            self.take(Side::Gcs, &sample, self.clock);
        }
        // A batch held behind is not sent: nobody would answer it (the next pump abandons
        // what is left).
        while self.complete_gcs().is_some() {}
    }

    /// Real time: takes in the answers and the liveliness changes that have arrived. Nobody
    /// waits for them there, but they must be read all the same: a zenoh subscriber's queue
    /// is bounded (256 samples), and a full one blocks the session's reception, so that after
    /// about 2 s of batches answered and never read the bench would receive nothing more from
    /// either side (their commands, guidance and telemetry included). Lockstep reads them in
    /// [`LinkIo::wait_answer`] instead, answer by answer.
    pub fn take_answers(&mut self) {
        while let Ok(Some(sample)) = self.processed.try_recv() {
            self.take_answer(&sample);
        }
        while let Ok(Some(sample)) = self.alive_sub.try_recv() {
            self.take_liveliness(&sample);
        }
    }

    /// Whether `side` was on the link and has left it (its liveliness token is gone).
    pub fn has_left(&mut self, side: Side) -> bool {
        while let Ok(Some(sample)) = self.alive_sub.try_recv() {
            self.take_liveliness(&sample);
        }
        self.seen[index(side)] && !self.alive[index(side)]
    }

    /// Lockstep: waits for `side`'s answer to the batch at `t` (the last one marked: an
    /// answer that echoes its time and count), then for the samples that answer says it
    /// sent. A side that has left the link (its liveliness token is gone: the
    /// ground station killed in flight) is not waited for; it is again once it is back (a
    /// new process, counting what it sends from zero).
    pub async fn wait_answer(
        &mut self,
        side: Side,
        t: SimTime,
        timeout: Duration,
    ) -> Result<(), LinkIoError> {
        while let Ok(Some(sample)) = self.alive_sub.try_recv() {
            self.take_liveliness(&sample);
        }
        let deadline = Instant::now() + timeout;
        let (name, hint) = describe(side);
        loop {
            if !self.alive[index(side)] {
                // Its last answers may have come before it left.
                while let Ok(Some(sample)) = self.processed.try_recv() {
                    self.take_answer(&sample);
                }
                return Ok(());
            }
            let marked = self.marked[index(side)];
            if let Some(answer) =
                self.answers[index(side)].filter(|a| a.t_us >= t && a.delivered >= marked)
            {
                return self.wait_received(side, answer.sent, t, timeout).await;
            }
            tokio::select! {
                sample = tokio::time::timeout_at(deadline, self.processed.recv_async()) => {
                    let sample = sample
                        .map_err(|_| LinkIoError::NoAnswer { side: name, t, timeout, hint })?
                        .map_err(zenoh_error)?;
                    self.take_answer(&sample);
                }
                sample = self.alive_sub.recv_async() => {
                    let sample = sample.map_err(zenoh_error)?;
                    self.take_liveliness(&sample);
                }
            }
        }
    }

    /// Lockstep start: repeats the batch at time zero to every side until each answers, so
    /// that every subscriber is in place before anything is delivered, then waits for the
    /// samples those answers count.
    pub async fn handshake(&mut self, timeout: Duration) -> Result<(), LinkIoError> {
        let deadline = Instant::now() + timeout;
        let mut resend = tokio::time::interval(Duration::from_millis(200));
        for side in [Side::Vehicle, Side::Gcs] {
            loop {
                while let Ok(Some(sample)) = self.alive_sub.try_recv() {
                    self.take_liveliness(&sample);
                }
                if self.answers[index(side)].is_some() && self.alive[index(side)] {
                    break;
                }
                tokio::select! {
                    _ = resend.tick() => self.mark(side, SimTime::ZERO).await?,
                    sample = tokio::time::timeout_at(deadline, self.processed.recv_async()) => {
                        let (name, hint) = describe(side);
                        let sample = sample
                            .map_err(|_| LinkIoError::NoAnswer { side: name, t: SimTime::ZERO, timeout, hint })?
                            .map_err(zenoh_error)?;
                        self.take_answer(&sample);
                    }
                }
            }
            self.next_marker[index(side)] = SimTime::ZERO;
        }
        // What the sides sent in answer to the batch at zero (the ground station's first
        // commands and heartbeat) is in before time starts, whatever the processes' speed.
        for side in [Side::Vehicle, Side::Gcs] {
            if let Some(answer) = self.answers[index(side)] {
                self.wait_received(side, answer.sent, SimTime::ZERO, timeout)
                    .await?;
            }
        }
        let window = AnswerWindow::new(self.uplink_least_delay(), self.lookahead);
        tracing::info!(
            lookahead_ms = window.lookahead().as_secs_f64() * 1e3,
            "lockstep: the bench runs ahead of the ground station's answers by this much (the uplink's least delay)"
        );
        self.gcs_window = Some(window);
        Ok(())
    }

    /// Closes the session, bounded.
    pub async fn close(self) {
        protocol::link::session::close_bounded(self.session).await;
    }
}
