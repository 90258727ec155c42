//! Splitting transfers into frames (spec 4.1, "Payload decomposition"), and the transfer ID
//! map that numbers a node's outgoing transfers.

use std::collections::HashMap;

use thiserror::Error;

use super::crc::transfer_crc;
use super::id::{CanId, NodeId, Priority};
use super::msg::{AnyMessage, EncodeError, Message};
use super::tail::{TailByte, TransferId};
use super::transfer::Transfer;
use crate::can::{CanFrame, FrameError};

/// Bytes of payload a classic frame carries beside its tail byte.
pub const FRAME_PAYLOAD: usize = CanFrame::MAX_DATA - 1;
/// Bytes of payload a CAN FD frame carries beside its tail byte.
pub const FD_FRAME_PAYLOAD: usize = CanFrame::MAX_FD_DATA - 1;

/// A transfer that cannot be sent.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum TxError {
    /// Anonymous transfers must fit one frame (spec 4.1, "Anonymous message broadcasting").
    #[error("an anonymous transfer must fit one frame: {0} payload bytes is more than 7")]
    AnonymousTooLong(usize),
    /// The message does not encode.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// A frame could not be built.
    #[error(transparent)]
    Frame(#[from] FrameError),
}

/// Splits a transfer into frames: one frame when the payload fits 7 bytes; otherwise the
/// transfer CRC (seeded with the data type signature) goes first, every frame but the last is
/// full, and the toggle bit alternates from 0.
///
/// In CAN FD frames (`transfer.fd`) a frame carries 63 bytes and its tail byte, and the
/// payload is padded with zero bytes so that the last frame has one of CAN FD's lengths; the
/// transfer CRC covers the padding (as pydronecan and libcanard frame DroneCAN FD).
pub fn split_into_frames(transfer: &Transfer, signature: u64) -> Result<Vec<CanFrame>, TxError> {
    type Make = fn(u32, &[u8]) -> Result<CanFrame, FrameError>;
    let (per_frame, make): (usize, Make) = if transfer.fd {
        (FD_FRAME_PAYLOAD, CanFrame::fd_extended)
    } else {
        (FRAME_PAYLOAD, CanFrame::extended)
    };
    let raw_id = transfer.can_id.to_raw();
    let mut payload = transfer.payload.clone();
    let single = payload.len() <= per_frame;
    if !single && matches!(transfer.can_id, CanId::Anonymous { .. }) {
        return Err(TxError::AnonymousTooLong(payload.len()));
    }
    if transfer.fd {
        // The last frame's bytes before its tail, padded so that with the tail they make a
        // CAN FD length.
        let carried = payload.len() + if single { 0 } else { 2 };
        let last = match carried % per_frame {
            0 if carried > 0 => per_frame,
            r => r,
        };
        let padded = CanFrame::fd_length_for(last + 1).expect("at most 64 bytes") - 1;
        payload.resize(payload.len() + padded - last, 0);
    }
    if single {
        payload.push(TailByte::single(transfer.transfer_id).to_byte());
        return Ok(vec![make(raw_id, &payload)?]);
    }
    let mut stream = transfer_crc(signature, &payload).to_le_bytes().to_vec();
    stream.extend_from_slice(&payload);
    let chunks: Vec<&[u8]> = stream.chunks(per_frame).collect();
    let last = chunks.len() - 1;
    chunks
        .iter()
        .enumerate()
        .map(|(i, chunk)| {
            let tail = TailByte {
                start: i == 0,
                end: i == last,
                toggle: i % 2 == 1,
                transfer_id: transfer.transfer_id,
            };
            let mut data = chunk.to_vec();
            data.push(tail.to_byte());
            Ok(make(raw_id, &data)?)
        })
        .collect()
}

/// A node's transmit side: its node ID and its transfer ID map (spec 4.1, "Transfer ID
/// computation"), one counter per message type.
#[derive(Debug, Clone)]
pub struct Transmitter {
    node_id: NodeId,
    next_transfer_id: HashMap<u16, TransferId>,
    fd: bool,
}

impl Transmitter {
    /// The transmit side of node `node_id`.
    pub fn new(node_id: NodeId) -> Self {
        Self {
            node_id,
            next_transfer_id: HashMap::new(),
            fd: false,
        }
    }

    /// The same, sending CAN FD frames (`fd`) or classic ones.
    pub fn with_fd(mut self, fd: bool) -> Self {
        self.set_fd(fd);
        self
    }

    /// Sends CAN FD frames (`fd`) or classic ones from now on.
    pub fn set_fd(&mut self, fd: bool) {
        self.fd = fd;
    }

    /// Whether it sends CAN FD frames.
    pub fn is_fd(&self) -> bool {
        self.fd
    }

    /// This node's ID.
    pub fn node_id(&self) -> NodeId {
        self.node_id
    }

    fn take_transfer_id(&mut self, type_id: u16) -> TransferId {
        let slot = self.next_transfer_id.entry(type_id).or_default();
        let id = *slot;
        *slot = id.next();
        id
    }

    fn broadcast(
        &mut self,
        priority: Priority,
        type_id: u16,
        signature: u64,
        payload: Vec<u8>,
    ) -> Result<Vec<CanFrame>, TxError> {
        let transfer = Transfer {
            can_id: CanId::Message {
                priority,
                type_id,
                source: self.node_id,
            },
            transfer_id: self.take_transfer_id(type_id),
            payload,
            fd: self.fd,
        };
        split_into_frames(&transfer, signature)
    }

    /// The frames that broadcast `message`.
    pub fn message<M: Message>(
        &mut self,
        priority: Priority,
        message: &M,
    ) -> Result<Vec<CanFrame>, TxError> {
        let payload = message.to_payload_in(self.fd)?;
        self.broadcast(priority, M::DEFAULT_ID, M::SIGNATURE, payload)
    }

    /// The frames that answer `request`, a service request addressed to this node: the same
    /// service, priority and transfer ID, to the node that asked (spec 4.1, "Service
    /// invocation"), in the frames this transmitter sends (`payload` encoded for them).
    /// `None` when `request` is not a request to this node.
    pub fn response(
        &self,
        request: &Transfer,
        signature: u64,
        payload: Vec<u8>,
    ) -> Option<Result<Vec<CanFrame>, TxError>> {
        let CanId::Service {
            priority,
            type_id,
            request: true,
            destination,
            source,
        } = request.can_id
        else {
            return None;
        };
        if destination != self.node_id {
            return None;
        }
        let transfer = Transfer {
            can_id: CanId::Service {
                priority,
                type_id,
                request: false,
                destination: source,
                source: self.node_id,
            },
            transfer_id: request.transfer_id,
            payload,
            fd: self.fd,
        };
        Some(split_into_frames(&transfer, signature))
    }

    /// The frames that broadcast any of our message types.
    pub fn any(
        &mut self,
        priority: Priority,
        message: &AnyMessage,
    ) -> Result<Vec<CanFrame>, TxError> {
        let payload = message.to_payload_in(self.fd)?;
        self.broadcast(priority, message.type_id(), message.signature(), payload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dronecan::msg::{DataType, EscRawCommand, NodeStatus, RawImu};

    fn node(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn single_frame_transfer() {
        let mut tx = Transmitter::new(node(10));
        let frames = tx
            .message(
                Priority::HIGH,
                &EscRawCommand {
                    cmd: vec![1, 2, 3, 4],
                },
            )
            .unwrap();
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].id(), (8 << 24) | (1030 << 8) | 10);
        assert_eq!(frames[0].data().len(), 8);
        assert_eq!(frames[0].data()[7], 0xC0); // start, end, toggle 0, transfer ID 0
    }

    #[test]
    fn multi_frame_transfer_layout() {
        let mut tx = Transmitter::new(node(10));
        let imu = RawImu::default();
        let payload = imu.to_payload().unwrap();
        let frames = tx.message(Priority::HIGH, &imu).unwrap();
        // 47 payload bytes + 2 CRC bytes in chunks of 7.
        assert_eq!(frames.len(), 7);
        let crc = transfer_crc(RawImu::SIGNATURE, &payload).to_le_bytes();
        assert_eq!(&frames[0].data()[..2], &crc);
        let tails: Vec<u8> = frames.iter().map(|f| *f.data().last().unwrap()).collect();
        assert_eq!(tails, vec![0x80, 0x20, 0x00, 0x20, 0x00, 0x20, 0x40]);
        assert!(frames[..6].iter().all(|f| f.data().len() == 8));
    }

    #[test]
    fn transfer_ids_count_per_type_and_wrap() {
        let mut tx = Transmitter::new(node(3));
        let status = NodeStatus::default();
        for expected in (0..32).chain(0..2) {
            let frames = tx.message(Priority::LOWEST, &status).unwrap();
            assert_eq!(frames[0].data()[7] & 0x1F, expected);
        }
        // Another type has its own counter.
        let frames = tx
            .message(Priority::HIGH, &EscRawCommand::default())
            .unwrap();
        assert_eq!(frames[0].data()[0] & 0x1F, 0);
    }

    #[test]
    fn a_response_goes_back_to_the_asker_with_the_request_s_transfer_id() {
        let tx = Transmitter::new(node(10));
        let request = Transfer {
            can_id: CanId::Service {
                priority: Priority::LOWEST,
                type_id: 1,
                request: true,
                destination: node(10),
                source: node(127),
            },
            transfer_id: TransferId::new(9),
            payload: Vec::new(),
            fd: false,
        };
        let frames = tx.response(&request, 0x1234, vec![0; 20]).unwrap().unwrap();
        let id = CanId::from_raw(frames[0].id()).unwrap();
        assert_eq!(
            id,
            CanId::Service {
                priority: Priority::LOWEST,
                type_id: 1,
                request: false,
                destination: node(127),
                source: node(10),
            }
        );
        assert_eq!(frames.len(), 4, "2 CRC bytes and 20 of payload, 7 a frame");
        assert!(frames.iter().all(|f| f.data().last().unwrap() & 0x1F == 9));
        // Not to this node, or not a request: no answer.
        assert!(
            Transmitter::new(node(11))
                .response(&request, 0, vec![])
                .is_none()
        );
        let mut broadcast = request.clone();
        broadcast.can_id = CanId::Message {
            priority: Priority::LOWEST,
            type_id: 341,
            source: node(127),
        };
        assert!(tx.response(&broadcast, 0, vec![]).is_none());
    }

    #[test]
    fn in_can_fd_a_raw_imu_is_one_frame_and_long_transfers_pad_their_last_frame() {
        let mut tx = Transmitter::new(node(10)).with_fd(true);
        let imu = RawImu::default();
        let frames = tx.message(Priority::HIGH, &imu).unwrap();
        // 47 bytes and the covariance's 6-bit length (no tail array optimisation in FD):
        // 48 bytes, and the tail, padded to 64.
        assert_eq!(frames.len(), 1);
        assert!(frames[0].is_fd());
        assert_eq!(frames[0].data().len(), 64);
        assert_eq!(frames[0].data()[63], 0xC0);
        assert!(frames[0].data()[48..63].iter().all(|&b| b == 0));
        // 100 bytes: the CRC and 61 in the first frame, 39 and 8 of padding in the second,
        // whose 48 bytes are a CAN FD length.
        let transfer = Transfer {
            can_id: CanId::Message {
                priority: Priority::HIGH,
                type_id: 1003,
                source: node(10),
            },
            transfer_id: TransferId::new(1),
            payload: vec![0xAA; 100],
            fd: true,
        };
        let frames = split_into_frames(&transfer, RawImu::SIGNATURE).unwrap();
        let lengths: Vec<usize> = frames.iter().map(|f| f.data().len()).collect();
        assert_eq!(lengths, [64, 48]);
        let mut padded = vec![0xAA; 100];
        padded.resize(108, 0);
        let crc = transfer_crc(RawImu::SIGNATURE, &padded).to_le_bytes();
        assert_eq!(&frames[0].data()[..2], &crc);
        // Short payloads stay classic-sized, padded to a CAN FD length beyond 8.
        for (len, frame_len) in [(0, 1), (7, 8), (8, 12), (11, 12), (12, 16), (63, 64)] {
            let t = Transfer {
                payload: vec![1; len],
                ..transfer.clone()
            };
            let frames = split_into_frames(&t, 0).unwrap();
            assert_eq!(frames.len(), 1, "{len}");
            assert_eq!(frames[0].data().len(), frame_len, "{len}");
        }
    }

    #[test]
    fn anonymous_transfers_must_fit_one_frame() {
        let transfer = Transfer {
            can_id: CanId::Anonymous {
                priority: Priority::LOWEST,
                discriminator: 1,
                type_id_low_bits: 1,
            },
            transfer_id: TransferId::new(0),
            payload: vec![0; 8],
            fd: false,
        };
        assert_eq!(
            split_into_frames(&transfer, 0),
            Err(TxError::AnonymousTooLong(8))
        );
    }
}
