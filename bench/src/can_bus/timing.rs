//! The simulated bus in a run: the bench's sensor frames queued at their sample's time, the
//! vehicle's answer queued when the last frame of that sample's RawIMU reaches it (it
//! computes in no simulated time), and the sample from which that answer can drive the
//! rotors: the first at or after its esc.RawCommand has crossed the bus. Every frame's bits
//! are counted, by node and by data type, for the run's load.
//!
//! At 1 Mbit/s and 500 Hz the RawIMU's seven frames and the command take about 1.1 ms of the
//! 2 ms period, so the answer still drives the rotors from the next sample (the ESC chain's
//! default); on a slower or a loaded bus it comes later, as it would on the real one.

use std::collections::{BTreeMap, VecDeque};

use protocol::can::CanFrame;
use protocol::dronecan::CanId;
use protocol::dronecan::msg::{AnyMessage, EscRawCommand, Message, RawImu};
use protocol::dronecan::tail::TailByte;
use serde::Serialize;

use super::CanBusConfig;
use super::arbiter::{Arbiter, PS_PER_S, Transmission};

/// Frames and bits of one node or one data type.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LoadShare {
    /// Frames carried.
    pub frames: u64,
    /// Bits on the bus, stuff bits and intermission included.
    pub bits: u64,
    /// The share of the run's bus time, 0 to 1.
    pub load: f64,
    /// The bus's time they took, ps (the bitrates weigh their bits).
    #[serde(skip)]
    pub busy_ps: u64,
}

/// Quantiles of a latency, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LatencyUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl LatencyUs {
    fn of(mut ps: Vec<u64>) -> Self {
        if ps.is_empty() {
            return Self::default();
        }
        ps.sort_unstable();
        let at = |q: f64| ps[((ps.len() - 1) as f64 * q).round() as usize] as f64 * 1e-6;
        Self {
            p50: at(0.5),
            p99: at(0.99),
            max: at(1.0),
        }
    }
}

/// The bus's part of a run's summary.
#[derive(Debug, Clone, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct BusSummary {
    /// The bitrate (CAN FD's arbitration phase).
    pub bitrate_bps: u64,
    /// CAN FD's data phase bitrate; none on a classic bus.
    pub data_bitrate_bps: Option<u64>,
    /// The share of the run's time the bus carried frames (intermissions included), 0 to 1.
    pub load: f64,
    /// The largest load over one second of simulation time.
    pub peak_load_1s: f64,
    /// Frames carried.
    pub frames: u64,
    /// Their bits.
    pub bits: u64,
    /// Stuff bits among them.
    pub stuff_bits: u64,
    /// By node ID.
    pub by_node: BTreeMap<u8, LoadShare>,
    /// By data type (full name; `service N` and `type N` for types we do not name).
    pub by_type: BTreeMap<String, LoadShare>,
    /// From an IMU sample's time to its last frame's delivery to the vehicle.
    pub imu_latency_us: LatencyUs,
    /// From an IMU sample's time to the delivery of the command that answers it.
    pub command_latency_us: LatencyUs,
    /// Answers the bus could not carry before the next sample (they drive the rotors later).
    pub late_answers: u64,
    /// Frames queued after the bus had given their slot away (an overloaded bus).
    pub late_frames: u64,
    /// The load of each second of simulation time.
    pub load_per_s: Vec<f64>,
    /// The same by data type, for the recording (`bench/can/load`) and the report's plot.
    #[serde(skip)]
    pub seconds: Vec<LoadSecond>,
}

/// One second of the bus, on the recording's `bench/can/load`:
/// `{"t_us": 3000000, "load": 0.609, "by_type": {"uavcan.equipment.ahrs.RawIMU": 0.5, ...}}`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct LoadSecond {
    /// The second's start, µs of simulation time.
    pub t_us: u64,
    /// The share of the second the bus carried frames.
    pub load: f64,
    /// That share by data type.
    pub by_type: BTreeMap<String, f64>,
}

/// What a frame's time is counted under: its data type, named only in the summary (a frame
/// is accounted without an allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum DataType {
    Message(u16),
    Service(u8),
    Anonymous,
    NotDroneCan,
}

impl DataType {
    fn of(frame: &CanFrame) -> Self {
        match CanId::from_raw(frame.id()) {
            Ok(CanId::Message { type_id, .. }) => DataType::Message(type_id),
            Ok(CanId::Service { type_id, .. }) => DataType::Service(type_id),
            Ok(CanId::Anonymous { .. }) => DataType::Anonymous,
            Err(_) => DataType::NotDroneCan,
        }
    }

    /// The name the summary gives it.
    fn name(self) -> String {
        match self {
            DataType::Message(type_id) => AnyMessage::name_of(type_id)
                .map_or_else(|| format!("type {type_id}"), str::to_owned),
            DataType::Service(type_id) => format!("service {type_id}"),
            DataType::Anonymous => "anonymous".to_owned(),
            DataType::NotDroneCan => "not DroneCAN".to_owned(),
        }
    }
}

/// Whether `frame` is the last frame of a transfer of message type `type_id` from `node`.
fn ends_transfer(frame: &CanFrame, type_id: u16, node: u8) -> bool {
    let ends = frame
        .data()
        .last()
        .is_some_and(|&tail| TailByte::from_byte(tail).end);
    ends && matches!(
        CanId::from_raw(frame.id()),
        Ok(CanId::Message { type_id: t, source, .. }) if t == type_id && source.value() == node
    )
}

/// IMU samples delivered and kept for their answers at most (lockstep answers each before
/// the next two are sent; in real time none is).
const MAX_UNANSWERED: usize = 64;

/// The bus of one run.
#[derive(Debug)]
pub struct BusTiming {
    arbiter: Arbiter,
    bus: CanBusConfig,
    period_ps: u64,
    bench: u8,
    vehicle: u8,
    /// IMU samples queued and not yet delivered: (sample, its time).
    imu_queued: VecDeque<(u64, u64)>,
    /// IMU samples delivered, not yet answered: (sample, its time, delivery).
    imu_delivered: VecDeque<(u64, u64, u64)>,
    /// Answers queued: their sample's time, oldest first.
    commands_queued: VecDeque<u64>,
    imu_latency_ps: Vec<u64>,
    command_latency_ps: Vec<u64>,
    late_answers: u64,
    by_node: BTreeMap<u8, LoadShare>,
    by_type: BTreeMap<DataType, LoadShare>,
    stuff_bits: u64,
    /// The bus's time by data type, each second, ps.
    busy_per_s: Vec<BTreeMap<DataType, u64>>,
}

impl BusTiming {
    /// The bus `bus` (its bitrates dividing 10¹²) for a run whose IMU period is `period_us`,
    /// with the bench as node `bench` and the vehicle as `vehicle`.
    pub fn new(bus: CanBusConfig, period_us: u64, bench: u8, vehicle: u8) -> Option<Self> {
        let arbiter = Arbiter::new(bus.bitrate_bps)?;
        let arbiter = match bus.data_bitrate_bps {
            Some(data) => arbiter.with_data_bitrate(data)?,
            None => arbiter,
        };
        Some(Self {
            arbiter,
            bus,
            period_ps: period_us * 1_000_000,
            bench,
            vehicle,
            imu_queued: VecDeque::new(),
            imu_delivered: VecDeque::new(),
            commands_queued: VecDeque::new(),
            imu_latency_ps: Vec::new(),
            command_latency_ps: Vec::new(),
            late_answers: 0,
            by_node: BTreeMap::new(),
            by_type: BTreeMap::new(),
            stuff_bits: 0,
            busy_per_s: Vec::new(),
        })
    }

    /// The bench's frames of sample `k`, sent at `t_us`.
    pub fn sensors(&mut self, k: u64, t_us: u64, frames: &[CanFrame]) {
        let t_ps = t_us * 1_000_000;
        for frame in frames {
            if ends_transfer(frame, RawImu::DEFAULT_ID, self.bench) {
                self.imu_queued.push_back((k, t_ps));
            }
            self.arbiter.enqueue(self.bench, *frame, t_ps);
        }
    }

    /// The vehicle's answer to sample `k` (its frames heard since the last answer, each with
    /// its sender): the sample from which its command can drive the rotors, the first whose
    /// time is at or after the command's delivery. `None` when sample `k`'s IMU was never
    /// sent or the answer holds no command.
    pub fn answer(&mut self, k: u64, frames: &[(u8, CanFrame)]) -> Option<u64> {
        // When the last frame of sample k's RawIMU reached the vehicle.
        let (t_ps, delivered_ps) = loop {
            match self.imu_delivered.front() {
                Some(&(sample, t, d)) if sample == k => break (t, d),
                Some(&(sample, ..)) if sample < k => {
                    self.imu_delivered.pop_front();
                }
                _ => {
                    if self
                        .imu_queued
                        .front()
                        .is_none_or(|&(sample, _)| sample > k)
                    {
                        return None;
                    }
                    let sent = self.arbiter.carry_next()?;
                    self.account(sent);
                }
            }
        };
        self.imu_delivered.pop_front();
        let mut commands = 0;
        for &(node, frame) in frames {
            if ends_transfer(&frame, EscRawCommand::DEFAULT_ID, self.vehicle) {
                self.commands_queued.push_back(t_ps);
                commands += 1;
            }
            self.arbiter.enqueue(node, frame, delivered_ps);
        }
        if commands == 0 {
            return None;
        }
        // Until this answer's command (the last one queued) has crossed the bus.
        let before = self.command_latency_ps.len() + self.commands_queued.len();
        let mut command_delivered_ps = delivered_ps;
        while self.command_latency_ps.len() < before {
            let sent = self.arbiter.carry_next()?;
            if ends_transfer(&sent.frame, EscRawCommand::DEFAULT_ID, self.vehicle) {
                command_delivered_ps = sent.delivered_ps;
            }
            self.account(sent);
        }
        let apply = command_delivered_ps.div_ceil(self.period_ps);
        if apply > k + 1 {
            self.late_answers += 1;
        }
        Some(apply)
    }

    /// Real time: the frames heard from the other nodes at `t_us`, counted as queued then;
    /// and everything that would have started before `t_us` carried.
    pub fn heard(&mut self, t_us: u64, frames: &[(u8, CanFrame)]) {
        let t_ps = t_us * 1_000_000;
        for &(node, frame) in frames {
            self.arbiter.enqueue(node, frame, t_ps);
        }
        while self.arbiter.next_start().is_some_and(|start| start < t_ps) {
            if let Some(sent) = self.arbiter.carry_next() {
                self.account(sent);
            }
        }
    }

    fn account(&mut self, sent: Transmission) {
        if ends_transfer(&sent.frame, RawImu::DEFAULT_ID, self.bench)
            && let Some((k, t_ps)) = self.imu_queued.pop_front()
        {
            self.imu_latency_ps.push(sent.delivered_ps - t_ps);
            self.imu_delivered.push_back((k, t_ps, sent.delivered_ps));
            // In real time no answer takes them: keep the latest few.
            if self.imu_delivered.len() > MAX_UNANSWERED {
                self.imu_delivered.pop_front();
            }
        }
        if ends_transfer(&sent.frame, EscRawCommand::DEFAULT_ID, self.vehicle)
            && let Some(t_ps) = self.commands_queued.pop_front()
        {
            self.command_latency_ps.push(sent.delivered_ps - t_ps);
        }
        let bits = u64::from(sent.bits.with_intermission);
        let busy_ps = sent.idle_ps - sent.start_ps;
        self.stuff_bits += u64::from(sent.bits.stuff);
        let data_type = DataType::of(&sent.frame);
        let second = (sent.start_ps / PS_PER_S) as usize;
        if self.busy_per_s.len() <= second {
            self.busy_per_s.resize_with(second + 1, BTreeMap::new);
        }
        *self.busy_per_s[second].entry(data_type).or_default() += busy_ps;
        for share in [
            self.by_node.entry(sent.node).or_default(),
            self.by_type.entry(data_type).or_default(),
        ] {
            share.frames += 1;
            share.bits += bits;
            share.busy_ps += busy_ps;
        }
    }

    /// Carries what is still queued, and sums the run up over `duration_us`.
    pub fn finish(mut self, duration_us: u64) -> BusSummary {
        while let Some(sent) = self.arbiter.carry_next() {
            self.account(sent);
        }
        let duration_ps = (duration_us as f64 * 1e6).max(1.0);
        let share = |mut s: LoadShare| {
            s.load = s.busy_ps as f64 / duration_ps;
            s
        };
        let by_node: BTreeMap<u8, LoadShare> = self
            .by_node
            .into_iter()
            .map(|(k, s)| (k, share(s)))
            .collect();
        let by_type = self
            .by_type
            .into_iter()
            .map(|(k, s)| (k.name(), share(s)))
            .collect();
        let frames = by_node.values().map(|s| s.frames).sum();
        let bits: u64 = by_node.values().map(|s| s.bits).sum();
        let busy_ps: u64 = by_node.values().map(|s| s.busy_ps).sum();
        // Each second over its own length (the last one may be short).
        let seconds: Vec<LoadSecond> = self
            .busy_per_s
            .iter()
            .enumerate()
            .map(|(i, by_type)| {
                let start_us = i as u64 * 1_000_000;
                let length_ps =
                    (duration_us.saturating_sub(start_us).min(1_000_000) as f64 * 1e6).max(1e6);
                let share = |busy_ps: u64| busy_ps as f64 / length_ps;
                LoadSecond {
                    t_us: start_us,
                    load: share(by_type.values().sum()),
                    by_type: by_type.iter().map(|(k, &b)| (k.name(), share(b))).collect(),
                }
            })
            .collect();
        let load_per_s: Vec<f64> = seconds.iter().map(|s| s.load).collect();
        BusSummary {
            bitrate_bps: self.bus.bitrate_bps,
            data_bitrate_bps: self.bus.data_bitrate_bps,
            load: busy_ps as f64 / duration_ps,
            peak_load_1s: load_per_s.iter().copied().fold(0.0, f64::max),
            frames,
            bits,
            stuff_bits: self.stuff_bits,
            by_node,
            by_type,
            imu_latency_us: LatencyUs::of(self.imu_latency_ps),
            command_latency_us: LatencyUs::of(self.command_latency_ps),
            late_answers: self.late_answers,
            late_frames: self.arbiter.late(),
            load_per_s,
            seconds,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::dronecan::msg::NodeStatus;
    use protocol::dronecan::tx::Transmitter;
    use protocol::dronecan::{NodeId, Priority};

    /// `samples` IMU samples of `period_us` on a bus at `bitrate`, each answered by a command:
    /// the sample each answer drives the rotors from, and the summary.
    fn fly(bitrate: u64, period_us: u64, samples: u64) -> (Vec<u64>, BusSummary) {
        let mut bench = Transmitter::new(NodeId::new(100).unwrap());
        let mut vehicle = Transmitter::new(NodeId::new(10).unwrap());
        let config = CanBusConfig {
            bitrate_bps: bitrate,
            ..Default::default()
        };
        let mut bus = BusTiming::new(config, period_us, 100, 10).unwrap();
        let mut applied = Vec::new();
        for k in 0..samples {
            let mut frames = Vec::new();
            if k % 500 == 0 {
                frames.extend(
                    bench
                        .message(Priority::LOWEST, &NodeStatus::default())
                        .unwrap(),
                );
            }
            frames.extend(bench.message(Priority::HIGH, &RawImu::default()).unwrap());
            bus.sensors(k, k * period_us, &frames);
            let command = EscRawCommand { cmd: vec![4000; 4] };
            let answer: Vec<(u8, CanFrame)> = vehicle
                .message(Priority::HIGH, &command)
                .unwrap()
                .into_iter()
                .map(|f| (10, f))
                .collect();
            applied.push(bus.answer(k, &answer).unwrap());
        }
        (applied, bus.finish(samples * period_us))
    }

    #[test]
    fn at_1_mbit_and_500_hz_every_answer_drives_the_rotors_from_the_next_sample() {
        let (applied, summary) = fly(1_000_000, 2000, 1000);
        assert!(applied.iter().enumerate().all(|(k, &a)| a == k as u64 + 1));
        assert_eq!(summary.late_answers, 0);
        // Seven frames of 131 bits before stuffing, and their stuff bits: about a millisecond.
        let imu = summary.imu_latency_us;
        assert!((917.0..1100.0).contains(&imu.p50), "{imu:?}");
        let command = summary.command_latency_us;
        assert!(command.max < 2000.0 && command.p50 > imu.p50, "{command:?}");
        let imu_load = summary.by_type["uavcan.equipment.ahrs.RawIMU"].load;
        assert!((0.45..0.55).contains(&imu_load), "{imu_load}");
        assert_eq!(summary.load_per_s.len(), 2);
    }

    #[test]
    fn on_a_bus_too_slow_for_the_rate_answers_come_later_and_later() {
        // 500 kbit/s: the RawIMU alone takes about 2 ms of each 2 ms period.
        let (applied, summary) = fly(500_000, 2000, 200);
        assert!(summary.late_answers > 100, "{summary:?}");
        let lag: Vec<u64> = applied
            .iter()
            .enumerate()
            .map(|(k, &a)| a - k as u64)
            .collect();
        assert!(
            lag.windows(2).all(|w| w[1] >= w[0]),
            "the queue only grows: {lag:?}"
        );
        assert!(*lag.last().unwrap() > 10, "{lag:?}");
        assert!(summary.load > 0.99, "{}", summary.load);
    }

    #[test]
    fn under_load_the_imu_goes_ahead_of_a_node_status_queued_with_it() {
        let (_, summary) = fly(1_000_000, 1300, 20);
        // The bus is nearly full (7 + 1 frames in 1.3 ms), yet the first sample's RawIMU is
        // not held up by the NodeStatus queued before it (a frame of about 120 µs): the
        // NodeStatus waits for a gap (the spread left is the stuff bits of the transfer IDs).
        assert!(summary.load > 0.9, "{}", summary.load);
        let imu = summary.imu_latency_us;
        assert!(imu.max - imu.p50 < 60.0, "{imu:?}");
        assert_eq!(summary.late_answers, 0);
        assert_eq!(summary.by_type["uavcan.protocol.NodeStatus"].frames, 1);
    }
}
