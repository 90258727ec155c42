//! The bus in simulation time: the frames the nodes have queued, arbitration by identifier,
//! and when each frame goes on the bus and when the receivers take it.
//!
//! When the bus falls idle (after a frame's intermission), every frame queued by then
//! contends, and the lowest arbitration field wins: the identifier, MSB first, with a
//! standard frame ahead of an extended one of the same base identifier (its RTR and IDE bits
//! are dominant where the extended frame's SRR and IDE are recessive). DroneCAN's priority is
//! the identifier's top five bits, so it decides first. Each node offers its lowest
//! identifier first, in the order queued among equal ones (a transfer's frames share one
//! identifier, and keep their order), as a priority-ordered transmit queue does
//! (libcanard's, canadensis'). No frame is lost to errors: the bus is otherwise ideal.
//!
//! Times are picoseconds, so that a bit at every usual bitrate is a whole number of them.

use protocol::can::CanFrame;

use super::frame_bits::{FrameBits, frame_bits};

/// Picoseconds in a second.
pub const PS_PER_S: u64 = 1_000_000_000_000;

/// A frame as the bus carried it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transmission {
    /// The node that queued it.
    pub node: u8,
    /// The frame.
    pub frame: CanFrame,
    /// Its bits.
    pub bits: FrameBits,
    /// When it was queued, ps.
    pub queued_ps: u64,
    /// When its start of frame went on the bus, ps.
    pub start_ps: u64,
    /// When the receivers took it (the end of its end of frame), ps.
    pub delivered_ps: u64,
    /// When the bus fell idle after it (the end of its intermission), ps.
    pub idle_ps: u64,
}

#[derive(Debug, Clone, Copy)]
struct Queued {
    node: u8,
    frame: CanFrame,
    queued_ps: u64,
    order: u64,
}

/// The field arbitration compares, lower winning: 11 base identifier bits, then SRR (or
/// RTR), IDE, and for an extended frame its 18 identifier bits and RTR.
fn arbitration_field(frame: &CanFrame) -> u64 {
    let id = u64::from(frame.id());
    if frame.is_extended() {
        (id >> 18) << 21 | 1 << 20 | 1 << 19 | (id & 0x3_FFFF) << 1
    } else {
        id << 21
    }
}

/// The bus: a bitrate, the frames queued, and the time it falls idle.
#[derive(Debug, Clone)]
pub struct Arbiter {
    bit_ps: u64,
    data_bit_ps: u64,
    idle_at_ps: u64,
    last_start_ps: u64,
    queued: Vec<Queued>,
    order: u64,
    late: u64,
}

impl Arbiter {
    /// A bus at `bitrate_bps`, which must divide 10¹² (every usual bitrate does).
    pub fn new(bitrate_bps: u64) -> Option<Self> {
        (bitrate_bps > 0 && PS_PER_S.is_multiple_of(bitrate_bps)).then(|| Self {
            bit_ps: PS_PER_S / bitrate_bps,
            data_bit_ps: PS_PER_S / bitrate_bps,
            idle_at_ps: 0,
            last_start_ps: 0,
            queued: Vec::new(),
            order: 0,
            late: 0,
        })
    }

    /// The same bus carrying the data phase of CAN FD frames at `data_bitrate_bps` (which
    /// must divide 10¹² too); without it they keep the nominal bitrate throughout.
    pub fn with_data_bitrate(mut self, data_bitrate_bps: u64) -> Option<Self> {
        (data_bitrate_bps > 0 && PS_PER_S.is_multiple_of(data_bitrate_bps)).then(|| {
            self.data_bit_ps = PS_PER_S / data_bitrate_bps;
            self
        })
    }

    /// One bit, ps.
    pub fn bit_ps(&self) -> u64 {
        self.bit_ps
    }

    /// The time `bits` take, `data_phase` of them at the data bitrate.
    fn duration_ps(&self, bits: u32, data_phase: u32) -> u64 {
        u64::from(bits - data_phase) * self.bit_ps + u64::from(data_phase) * self.data_bit_ps
    }

    /// Queues `frame` from `node` at `at_ps`. A frame queued before the start of the last
    /// frame decided is queued at that start instead, and counted ([`Arbiter::late`]): the
    /// bus has already given that slot away.
    pub fn enqueue(&mut self, node: u8, frame: CanFrame, at_ps: u64) {
        if at_ps < self.last_start_ps {
            self.late += 1;
        }
        self.queued.push(Queued {
            node,
            frame,
            queued_ps: at_ps.max(self.last_start_ps),
            order: self.order,
        });
        self.order += 1;
    }

    /// Frames queued and not yet sent.
    pub fn pending(&self) -> usize {
        self.queued.len()
    }

    /// Frames that were queued too late to contend where they should have.
    pub fn late(&self) -> u64 {
        self.late
    }

    /// When the next frame would start, of those queued so far.
    pub fn next_start(&self) -> Option<u64> {
        let earliest = self.queued.iter().map(|q| q.queued_ps).min()?;
        Some(self.idle_at_ps.max(earliest))
    }

    /// Carries the next frame, of those queued so far; `None` when none is queued.
    pub fn carry_next(&mut self) -> Option<Transmission> {
        let start_ps = self.next_start()?;
        let (index, _) = self
            .queued
            .iter()
            .enumerate()
            .filter(|(_, q)| q.queued_ps <= start_ps)
            .min_by_key(|(_, q)| (arbitration_field(&q.frame), q.order))?;
        let q = self.queued.remove(index);
        let bits = frame_bits(&q.frame);
        let delivered_ps = start_ps + self.duration_ps(bits.to_end_of_frame, bits.data_phase);
        self.idle_at_ps = start_ps + self.duration_ps(bits.with_intermission, bits.data_phase);
        self.last_start_ps = start_ps;
        Some(Transmission {
            node: q.node,
            frame: q.frame,
            bits,
            queued_ps: q.queued_ps,
            start_ps,
            delivered_ps,
            idle_ps: self.idle_at_ps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: u64 = 1_000_000;

    fn frame(id: u32) -> CanFrame {
        CanFrame::extended(id, &[0x55; 8]).unwrap()
    }

    #[test]
    fn a_frame_on_an_idle_bus_is_delivered_its_bits_later() {
        let mut bus = Arbiter::new(1_000_000).unwrap();
        let f = frame(0x0803_EB0A);
        bus.enqueue(10, f, 5 * US);
        let t = bus.carry_next().unwrap();
        let bits = frame_bits(&f);
        assert_eq!(t.start_ps, 5 * US);
        assert_eq!(
            t.delivered_ps,
            5 * US + u64::from(bits.to_end_of_frame) * US
        );
        assert!(bus.carry_next().is_none());
        // At 125 kbit/s, eight times as long.
        let mut slow = Arbiter::new(125_000).unwrap();
        slow.enqueue(10, f, 0);
        assert_eq!(
            slow.carry_next().unwrap().delivered_ps,
            8 * u64::from(bits.to_end_of_frame) * US
        );
        assert!(Arbiter::new(0).is_none());
        assert!(Arbiter::new(3_000_000).is_none(), "a bit of 333.3 ps");
    }

    #[test]
    fn a_can_fd_frame_s_data_goes_at_the_data_bitrate() {
        let imu = CanFrame::fd_extended(8 << 24 | 1003 << 8 | 100, &[0x55; 64]).unwrap();
        let bits = frame_bits(&imu);
        let nominal = u64::from(bits.to_end_of_frame - bits.data_phase);
        let mut bus = Arbiter::new(1_000_000)
            .unwrap()
            .with_data_bitrate(5_000_000)
            .unwrap();
        bus.enqueue(100, imu, 0);
        let t = bus.carry_next().unwrap();
        assert_eq!(
            t.delivered_ps,
            nominal * US + u64::from(bits.data_phase) * US / 5
        );
        // 64 bytes in about 160 µs, where eight classic frames would take a millisecond.
        assert!((130 * US..190 * US).contains(&t.delivered_ps), "{t:?}");
        assert!(
            Arbiter::new(1_000_000)
                .unwrap()
                .with_data_bitrate(3_000_000)
                .is_none()
        );
    }

    #[test]
    fn frames_queued_together_go_lowest_identifier_first_back_to_back() {
        let mut bus = Arbiter::new(1_000_000).unwrap();
        // NodeStatus (priority 31) queued before RawIMU (priority 8), both at 0.
        let status = frame(31 << 24 | 341 << 8 | 100);
        let imu = frame(8 << 24 | 1003 << 8 | 100);
        bus.enqueue(100, status, 0);
        bus.enqueue(100, imu, 0);
        let first = bus.carry_next().unwrap();
        let second = bus.carry_next().unwrap();
        assert_eq!(first.frame, imu);
        assert_eq!(second.frame, status);
        assert_eq!(
            second.start_ps,
            u64::from(first.bits.with_intermission) * US,
            "right after the first frame's intermission"
        );
    }

    #[test]
    fn a_frame_under_way_is_not_preempted_and_equal_identifiers_keep_their_order() {
        let mut bus = Arbiter::new(1_000_000).unwrap();
        let status = frame(31 << 24 | 341 << 8 | 100);
        bus.enqueue(100, status, 0);
        let imu = [
            frame(8 << 24 | 1003 << 8 | 100),
            frame(8 << 24 | 1003 << 8 | 100),
        ];
        bus.enqueue(100, imu[0], 10 * US);
        bus.enqueue(100, imu[1], 10 * US);
        assert_eq!(
            bus.carry_next().unwrap().frame,
            status,
            "alone on the bus at 0"
        );
        let a = bus.carry_next().unwrap();
        let b = bus.carry_next().unwrap();
        assert!(a.start_ps > 10 * US && b.start_ps > a.start_ps);
        assert_eq!((a.queued_ps, b.queued_ps), (10 * US, 10 * US));
    }

    #[test]
    fn a_standard_frame_beats_an_extended_one_of_the_same_base_identifier() {
        let standard = CanFrame::new(0x123, false, &[]).unwrap();
        let extended = CanFrame::extended(0x123 << 18, &[]).unwrap();
        assert!(arbitration_field(&standard) < arbitration_field(&extended));
        assert!(arbitration_field(&frame(0)) < arbitration_field(&frame(1)));
    }

    #[test]
    fn a_frame_queued_in_the_past_contends_from_the_last_start_and_is_counted() {
        let mut bus = Arbiter::new(1_000_000).unwrap();
        bus.enqueue(100, frame(0x1000), 100 * US);
        bus.carry_next().unwrap();
        bus.enqueue(10, frame(0x10), 50 * US);
        assert_eq!(bus.late(), 1);
        let t = bus.carry_next().unwrap();
        assert!(t.start_ps > 100 * US);
        assert_eq!(t.queued_ps, 100 * US);
    }
}
