//! The bus as a recorder sees it: every frame the bench sent or heard, raw, and the
//! transfers they make, reassembled and decoded (DroneCAN spec 4.1), in simulation time.

use protocol::SimTime;
use protocol::can::CanFrame;
use protocol::dronecan::msg::AnyMessage;
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::{CanId, TappedFrame};
use serde::Serialize;

/// One raw frame, on `can/frames`:
/// `{"t_us": 2000, "id": 403705356, "data": [1, 2, 3, 192], "sent_by_bench": true}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct RawFrame {
    /// When the bench sent or heard it.
    pub t_us: SimTime,
    /// The 29-bit identifier.
    pub id: u32,
    /// The data bytes (at most 8; the last is the tail byte).
    pub data: Vec<u8>,
    /// Sent by the bench (true) or heard from the vehicle (false).
    pub sent_by_bench: bool,
}

/// One decoded message transfer, on `can/<data type name>`:
/// `{"t_us": 2000, "source_node_id": 100, "priority": 8, "transfer_id": 3,
/// "message": {"type": "uavcan.equipment.ahrs.RawIMU", "fields": {...}}}`.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct DecodedTransfer {
    /// When its last frame was sent or heard.
    pub t_us: SimTime,
    /// The sender.
    pub source_node_id: u8,
    /// Its priority, 0 (highest) to 31.
    pub priority: u8,
    /// Its transfer ID, 0 to 31.
    pub transfer_id: u8,
    /// The message, tagged with its type.
    pub message: AnyMessage,
}

/// Reassembles the tapped frames into transfers.
#[derive(Debug, Default)]
pub struct CanDecoder {
    rx: Reassembler,
    /// Transfers of types we do not know, or whose payload does not decode.
    pub undecoded: u64,
}

impl CanDecoder {
    /// The raw form of `frame` at `t`, and the transfer it completes, if it does and decodes.
    pub fn accept(
        &mut self,
        t: SimTime,
        tapped: &TappedFrame,
    ) -> (RawFrame, Option<DecodedTransfer>) {
        let frame: &CanFrame = &tapped.frame;
        let raw = RawFrame {
            t_us: t,
            id: frame.id(),
            data: frame.data().to_vec(),
            sent_by_bench: tapped.sent,
        };
        let decoded = match self.rx.accept(frame, t.as_micros()) {
            RxOutcome::Complete(transfer) => match transfer.can_id {
                CanId::Message { type_id, .. } => {
                    match AnyMessage::decode_in(type_id, &transfer.payload, transfer.fd) {
                        Ok(Some(message)) => Some(DecodedTransfer {
                            t_us: t,
                            source_node_id: transfer.can_id.source().map_or(0, |n| n.value()),
                            priority: transfer.can_id.priority().value(),
                            transfer_id: transfer.transfer_id.value(),
                            message,
                        }),
                        _ => {
                            self.undecoded += 1;
                            None
                        }
                    }
                }
                _ => {
                    self.undecoded += 1;
                    None
                }
            },
            _ => None,
        };
        (raw, decoded)
    }
}

#[cfg(test)]
mod tests {
    use protocol::dronecan::msg::{NodeStatus, RawImu};
    use protocol::dronecan::tx::Transmitter;
    use protocol::dronecan::{NodeId, Priority};

    use super::*;

    #[test]
    fn frames_make_decoded_transfers() {
        let mut tx = Transmitter::new(NodeId::new(100).unwrap());
        let imu = RawImu {
            rate_gyro_latest: [0.125, -0.25, 0.5],
            ..Default::default()
        };
        let frames = tx.message(Priority::HIGH, &imu).unwrap();
        assert!(frames.len() > 1, "RawIMU is a multi-frame transfer");
        let mut decoder = CanDecoder::default();
        let t = SimTime::from_micros(2000);
        let mut decoded = Vec::new();
        for frame in &frames {
            let (raw, transfer) = decoder.accept(
                t,
                &TappedFrame {
                    sent: true,
                    frame: *frame,
                },
            );
            assert_eq!(raw.id, frame.id());
            assert!(raw.sent_by_bench);
            decoded.extend(transfer);
        }
        assert_eq!(decoded.len(), 1);
        assert_eq!(decoded[0].source_node_id, 100);
        assert_eq!(decoded[0].message, AnyMessage::RawImu(imu));
        let json = serde_json::to_value(&decoded[0]).unwrap();
        assert_eq!(json["message"]["type"], "uavcan.equipment.ahrs.RawIMU");
        // A single-frame transfer from another node.
        let mut vehicle = Transmitter::new(NodeId::new(10).unwrap());
        let status = vehicle
            .message(Priority::LOWEST, &NodeStatus::default())
            .unwrap();
        let (_, transfer) = decoder.accept(
            t,
            &TappedFrame {
                sent: false,
                frame: status[0],
            },
        );
        assert_eq!(transfer.unwrap().source_node_id, 10);
        assert_eq!(decoder.undecoded, 0);
    }
}
