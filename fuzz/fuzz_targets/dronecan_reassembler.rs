//! The DroneCAN reassembler (`protocol::dronecan::rx`) fed the frames read from the bytes
//! (`tauflow_fuzz::frames`): it never panics, never completes a payload over its bound,
//! and a completed transfer split into frames again (`tx::split_into_frames`) reassembles
//! to the same transfer. The transfers of our types decode or fail cleanly, and a decoded
//! message round-trips through its payload.

#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::dronecan::msg::{AnyMessage, EscRawCommand, NodeStatus, RawImu};
use protocol::dronecan::rx::{MAX_TRANSFER_PAYLOAD, Reassembler, RxOutcome};
use protocol::dronecan::tx::{Transmitter, split_into_frames};
use protocol::dronecan::{CanId, NodeId, Priority};
use tauflow_fuzz::{frame_record, frames};

fn seeds() -> Vec<Vec<u8>> {
    let mut tx = Transmitter::new(NodeId::new(10).unwrap());
    let messages = [
        AnyMessage::NodeStatus(NodeStatus {
            uptime_sec: 12,
            health: 0,
            mode: 0,
            sub_mode: 0,
            vendor_specific_status_code: 7,
        }),
        AnyMessage::EscRawCommand(EscRawCommand {
            cmd: vec![100, -200, 8191, -8192, 0, 1],
        }),
        AnyMessage::RawImu(RawImu::default()),
    ];
    messages
        .iter()
        .map(|m| {
            tx.any(Priority::MEDIUM, m)
                .unwrap()
                .iter()
                .flat_map(|f| frame_record(f, 1000))
                .collect()
        })
        .collect()
}

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(seeds);
    },
    |data: &[u8]| {
        let mut rx = Reassembler::default();
        for (frame, now_us) in frames(data) {
            let RxOutcome::Complete(transfer) = rx.accept(&frame, now_us) else {
                continue;
            };
            assert!(transfer.payload.len() <= MAX_TRANSFER_PAYLOAD);
            let type_id = match transfer.can_id {
                CanId::Message { type_id, .. } => Some(type_id),
                _ => None,
            };
            // Split again and reassembled by a fresh receiver: the same transfer.
            let signature = type_id.and_then(AnyMessage::signature_of).unwrap_or(0);
            let resent = split_into_frames(&transfer, signature)
                .expect("a received transfer can be sent again");
            let mut again = Reassembler::default();
            let outcomes: Vec<RxOutcome> = resent.iter().map(|f| again.accept(f, 0)).collect();
            assert_eq!(
                outcomes.last(),
                Some(&RxOutcome::Complete(transfer.clone())),
                "{resent:?}"
            );
            // Our messages decode or fail cleanly; a decoded one round-trips.
            if let Some(Ok(Some(message))) = type_id.map(|t| AnyMessage::decode(t, &transfer.payload)) {
                let payload = message.to_payload().expect("a decoded message encodes");
                let decoded = AnyMessage::decode(message.type_id(), &payload)
                    .expect("an encoded message decodes")
                    .expect("of a known type");
                assert_eq!(decoded.to_payload().unwrap(), payload);
            }
        }
    }
);
