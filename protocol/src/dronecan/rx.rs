//! Reassembling transfers from frames (spec 4.1, "Reception", non-redundant interface).
//!
//! One receiver state per transfer descriptor (kind, data type ID, source, destination: the
//! CAN ID without its priority bits). Frames are checked for toggle, transfer ID and, at the
//! end of a multi-frame transfer, the transfer CRC; a transfer left unfinished for more than
//! 2 s is forgotten. Nothing here panics on any input: every frame that is not used is
//! counted under the reason it was dropped.

use std::collections::{BTreeMap, HashMap};

use super::crc::transfer_crc;
use super::id::CanId;
use super::msg::AnyMessage;
use super::tail::{TailByte, TransferId};
use super::transfer::Transfer;
use crate::can::CanFrame;

/// The transfer ID timeout of the spec, µs.
pub const TRANSFER_TIMEOUT_US: u64 = 2_000_000;

/// The largest multi-frame payload accepted, bytes: more than any of our types needs, and a
/// bound on what a hostile sender can make us buffer.
pub const MAX_TRANSFER_PAYLOAD: usize = 1024;

/// Why a frame was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DropReason {
    /// A standard (11-bit) frame: not DroneCAN.
    NotExtended,
    /// No data byte, so no tail byte.
    Empty,
    /// The CAN ID does not decode (a service frame naming node 0).
    BadId,
    /// A multi-frame transfer of a type whose signature we do not know, so its CRC cannot be
    /// checked.
    UnknownType,
    /// A frame of a transfer whose first frame was missed.
    MissedStart,
    /// A toggle bit out of sequence (a duplicated or lost frame).
    UnexpectedToggle,
    /// A transfer ID other than the one in progress.
    UnexpectedTransferId,
    /// The transfer CRC does not match.
    BadCrc,
    /// A multi-frame transfer too short to hold its CRC, or a multi-frame anonymous transfer.
    Malformed,
    /// A multi-frame payload over [`MAX_TRANSFER_PAYLOAD`].
    TooLong,
}

/// What one frame did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RxOutcome {
    /// The frame completed a transfer.
    Complete(Transfer),
    /// The frame was accepted into a transfer still in progress.
    Pending,
    /// The frame was dropped.
    Dropped(DropReason),
}

#[derive(Debug, Clone)]
struct ReceiverState {
    transfer_id: TransferId,
    toggle: bool,
    started_us: u64,
    payload: Vec<u8>,
}

/// Counters of a [`Reassembler`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames offered.
    pub frames: u64,
    /// Transfers completed.
    pub transfers: u64,
    /// Frames dropped, by reason.
    pub dropped: BTreeMap<DropReason, u64>,
}

impl RxStats {
    /// All frames dropped, whatever the reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.values().sum()
    }
}

/// Gives the data type signature of the transfers a receiver accepts.
pub type SignatureLookup = Box<dyn Fn(&CanId) -> Option<u64> + Send>;

/// Turns frames into transfers.
pub struct Reassembler {
    signature_of: SignatureLookup,
    states: HashMap<u32, ReceiverState>,
    stats: RxStats,
}

impl std::fmt::Debug for Reassembler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reassembler")
            .field("states", &self.states.len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl Default for Reassembler {
    /// A reassembler for the message types of [`AnyMessage`] and the services we answer.
    fn default() -> Self {
        Self::new(|id| match id {
            CanId::Message { type_id, .. } => AnyMessage::signature_of(*type_id),
            CanId::Service { type_id, .. } => AnyMessage::service_signature_of(*type_id),
            CanId::Anonymous { .. } => None,
        })
    }
}

impl Reassembler {
    /// A reassembler that checks multi-frame transfers with the signatures `signature_of` knows.
    pub fn new(signature_of: impl Fn(&CanId) -> Option<u64> + Send + 'static) -> Self {
        Self {
            signature_of: Box::new(signature_of),
            states: HashMap::new(),
            stats: RxStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// Offers one frame received at `now_us` (any monotonic microsecond clock).
    pub fn accept(&mut self, frame: &CanFrame, now_us: u64) -> RxOutcome {
        self.stats.frames += 1;
        let outcome = self.process(frame, now_us);
        match &outcome {
            RxOutcome::Complete(_) => self.stats.transfers += 1,
            RxOutcome::Dropped(reason) => *self.stats.dropped.entry(*reason).or_default() += 1,
            RxOutcome::Pending => {}
        }
        outcome
    }

    fn process(&mut self, frame: &CanFrame, now_us: u64) -> RxOutcome {
        use RxOutcome::Dropped;
        if !frame.is_extended() {
            return Dropped(DropReason::NotExtended);
        }
        let Some((&tail_byte, data)) = frame.data().split_last() else {
            return Dropped(DropReason::Empty);
        };
        let Ok(can_id) = CanId::from_raw(frame.id()) else {
            return Dropped(DropReason::BadId);
        };
        let tail = TailByte::from_byte(tail_byte);
        let single = tail.start && tail.end;

        if matches!(can_id, CanId::Anonymous { .. }) {
            // Anonymous transfers are single-frame and have no receiver state.
            return match (single, tail.toggle) {
                (false, _) => Dropped(DropReason::Malformed),
                (true, true) => Dropped(DropReason::UnexpectedToggle),
                (true, false) => RxOutcome::Complete(Transfer {
                    can_id,
                    transfer_id: tail.transfer_id,
                    payload: data.to_vec(),
                    fd: frame.is_fd(),
                }),
            };
        }
        let signature = if single {
            None
        } else {
            match (self.signature_of)(&can_id) {
                Some(signature) => Some(signature),
                None => return Dropped(DropReason::UnknownType),
            }
        };

        // The spec's receiver state update: restart on the first frame ever, after the
        // timeout, or on a first frame whose transfer ID is neither the expected one nor the
        // previous one (a duplicate).
        let key = frame.id() & 0x00FF_FFFF;
        let need_restart = match self.states.get(&key) {
            None => true,
            Some(state) => {
                now_us.saturating_sub(state.started_us) > TRANSFER_TIMEOUT_US
                    || (tail.start && tail.transfer_id.forward_distance(state.transfer_id) > 1)
            }
        };
        let state = self.states.entry(key).or_insert_with(|| ReceiverState {
            transfer_id: tail.transfer_id,
            toggle: false,
            started_us: now_us,
            payload: Vec::new(),
        });
        if need_restart {
            *state = ReceiverState {
                transfer_id: tail.transfer_id,
                toggle: false,
                started_us: now_us,
                payload: Vec::new(),
            };
            if !tail.start {
                state.transfer_id = tail.transfer_id.next();
                return Dropped(DropReason::MissedStart);
            }
        }
        if tail.toggle != state.toggle {
            return Dropped(DropReason::UnexpectedToggle);
        }
        if tail.transfer_id != state.transfer_id {
            return Dropped(DropReason::UnexpectedTransferId);
        }
        if tail.start {
            state.started_us = now_us;
            state.payload.clear();
        } else if state.payload.is_empty() {
            return Dropped(DropReason::MissedStart);
        }
        if state.payload.len() + data.len() > MAX_TRANSFER_PAYLOAD + 2 {
            state.payload.clear();
            state.toggle = false;
            state.transfer_id = state.transfer_id.next();
            return Dropped(DropReason::TooLong);
        }
        state.toggle = !state.toggle;
        state.payload.extend_from_slice(data);
        if !tail.end {
            return RxOutcome::Pending;
        }

        let mut payload = std::mem::take(&mut state.payload);
        let transfer_id = state.transfer_id;
        state.transfer_id = transfer_id.next();
        state.toggle = false;
        if let Some(signature) = signature {
            if payload.len() < 2 {
                return Dropped(DropReason::Malformed);
            }
            let received = u16::from_le_bytes([payload[0], payload[1]]);
            payload.drain(..2);
            if received != transfer_crc(signature, &payload) {
                return Dropped(DropReason::BadCrc);
            }
        }
        RxOutcome::Complete(Transfer {
            can_id,
            transfer_id,
            payload,
            fd: frame.is_fd(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dronecan::id::{NodeId, Priority};
    use crate::dronecan::msg::{EscRawCommand, Message, RawImu};
    use crate::dronecan::tx::Transmitter;

    fn imu_frames(tx: &mut Transmitter) -> (RawImu, Vec<CanFrame>) {
        let imu = RawImu {
            integration_interval: 0.002,
            rate_gyro_latest: [0.125, 0.25, -0.5],
            ..Default::default()
        };
        let frames = tx.message(Priority::HIGH, &imu).unwrap();
        (imu, frames)
    }

    fn transmitter() -> Transmitter {
        Transmitter::new(NodeId::new(10).unwrap())
    }

    fn feed(rx: &mut Reassembler, frames: &[CanFrame], now_us: u64) -> Vec<RxOutcome> {
        frames.iter().map(|f| rx.accept(f, now_us)).collect()
    }

    #[test]
    fn reassembles_a_multi_frame_transfer() {
        let mut tx = transmitter();
        let (imu, frames) = imu_frames(&mut tx);
        let mut rx = Reassembler::default();
        let out = feed(&mut rx, &frames, 0);
        assert!(
            out[..frames.len() - 1]
                .iter()
                .all(|o| *o == RxOutcome::Pending)
        );
        let RxOutcome::Complete(t) = out.last().unwrap() else {
            panic!("not complete: {out:?}")
        };
        assert_eq!(RawImu::from_payload(&t.payload).unwrap(), imu);
        assert_eq!(rx.stats().transfers, 1);
        assert_eq!(rx.stats().dropped_total(), 0);
    }

    #[test]
    fn a_corrupted_byte_fails_the_crc() {
        let mut tx = transmitter();
        let (_, mut frames) = imu_frames(&mut tx);
        let mut data = frames[3].data().to_vec();
        data[2] ^= 0x01;
        frames[3] = CanFrame::extended(frames[3].id(), &data).unwrap();
        let out = feed(&mut Reassembler::default(), &frames, 0);
        assert_eq!(out.last().unwrap(), &RxOutcome::Dropped(DropReason::BadCrc));
    }

    #[test]
    fn a_duplicated_frame_is_dropped_for_its_toggle() {
        let mut tx = transmitter();
        let (imu, frames) = imu_frames(&mut tx);
        let mut with_dup = frames.clone();
        with_dup.insert(2, frames[1]);
        let mut rx = Reassembler::default();
        let out = feed(&mut rx, &with_dup, 0);
        assert_eq!(out[2], RxOutcome::Dropped(DropReason::UnexpectedToggle));
        let RxOutcome::Complete(t) = out.last().unwrap() else {
            panic!("not complete")
        };
        assert_eq!(RawImu::from_payload(&t.payload).unwrap(), imu);
    }

    #[test]
    fn a_lost_frame_loses_the_transfer_but_not_the_next() {
        let mut tx = transmitter();
        let (_, first) = imu_frames(&mut tx);
        let (_, second) = imu_frames(&mut tx);
        let mut rx = Reassembler::default();
        let mut lossy = first.clone();
        lossy.remove(3);
        let out = feed(&mut rx, &lossy, 0);
        assert!(out.iter().all(|o| !matches!(o, RxOutcome::Complete(_))));
        assert!(out.contains(&RxOutcome::Dropped(DropReason::UnexpectedToggle)));
        let out = feed(&mut rx, &second, 1000);
        assert!(matches!(out.last().unwrap(), RxOutcome::Complete(_)));
    }

    #[test]
    fn a_missed_start_is_dropped() {
        let mut tx = transmitter();
        let (_, frames) = imu_frames(&mut tx);
        let mut rx = Reassembler::default();
        let out = feed(&mut rx, &frames[1..], 0);
        assert_eq!(out[0], RxOutcome::Dropped(DropReason::MissedStart));
        assert!(out.iter().all(|o| !matches!(o, RxOutcome::Complete(_))));
    }

    #[test]
    fn a_repeated_single_frame_transfer_is_dropped() {
        let mut tx = transmitter();
        let frames = tx
            .message(Priority::HIGH, &EscRawCommand { cmd: vec![7; 4] })
            .unwrap();
        let mut rx = Reassembler::default();
        assert!(matches!(rx.accept(&frames[0], 0), RxOutcome::Complete(_)));
        assert_eq!(
            rx.accept(&frames[0], 10),
            RxOutcome::Dropped(DropReason::UnexpectedTransferId)
        );
        // After the 2 s timeout the same transfer ID starts a new transfer.
        assert!(matches!(
            rx.accept(&frames[0], 10 + TRANSFER_TIMEOUT_US + 1),
            RxOutcome::Complete(_)
        ));
    }

    #[test]
    fn a_stale_partial_transfer_times_out() {
        let mut tx = transmitter();
        let (_, first) = imu_frames(&mut tx);
        let mut rx = Reassembler::default();
        feed(&mut rx, &first[..3], 0);
        // The rest arrives after the timeout: the transfer is abandoned.
        let out = feed(&mut rx, &first[3..], TRANSFER_TIMEOUT_US + 1);
        assert_eq!(out[0], RxOutcome::Dropped(DropReason::MissedStart));
        assert!(out.iter().all(|o| !matches!(o, RxOutcome::Complete(_))));
    }

    #[test]
    fn bad_frames_are_counted_not_fatal() {
        let mut rx = Reassembler::default();
        let empty = CanFrame::extended(0x1000_0101, &[]).unwrap();
        let standard = CanFrame::new(0x10, false, &[0xC0]).unwrap();
        let bad_service = CanFrame::extended(0x80, &[0xC0]).unwrap();
        let unknown_multi =
            CanFrame::extended((4242 << 8) | 5, &[1, 2, 3, 4, 5, 6, 7, 0x80]).unwrap();
        assert_eq!(rx.accept(&empty, 0), RxOutcome::Dropped(DropReason::Empty));
        assert_eq!(
            rx.accept(&standard, 0),
            RxOutcome::Dropped(DropReason::NotExtended)
        );
        assert_eq!(
            rx.accept(&bad_service, 0),
            RxOutcome::Dropped(DropReason::BadId)
        );
        assert_eq!(
            rx.accept(&unknown_multi, 0),
            RxOutcome::Dropped(DropReason::UnknownType)
        );
        assert_eq!(rx.stats().dropped_total(), 4);
        assert_eq!(rx.stats().frames, 4);
    }

    #[test]
    fn an_endless_transfer_is_cut_off() {
        let mut rx = Reassembler::default();
        let id = (8 << 24) | (1003 << 8) | 10;
        let mut toggle = false;
        let mut outcomes = Vec::new();
        for i in 0..200 {
            let tail = TailByte {
                start: i == 0,
                end: false,
                toggle,
                transfer_id: TransferId::new(0),
            };
            toggle = !toggle;
            let f = CanFrame::extended(id, &[0, 0, 0, 0, 0, 0, 0, tail.to_byte()]).unwrap();
            outcomes.push(rx.accept(&f, 0));
        }
        assert!(outcomes.contains(&RxOutcome::Dropped(DropReason::TooLong)));
    }
}
