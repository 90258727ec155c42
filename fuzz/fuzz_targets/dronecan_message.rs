//! The DroneCAN message decoders (`AnyMessage::decode`): the first byte picks the data type
//! ID (ours and a few others), the rest is the payload. Any payload decodes or fails
//! cleanly; a decoded message encodes, and its payload decodes to a message with the same
//! payload (so NaNs compare equal) and, when it equals itself, the same message.

#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::dronecan::msg::{AnyMessage, EscRawCommand, NodeStatus, RawImu};

/// Our types (341 NodeStatus, 1003 RawIMU, 1050 range Measurement, 1030 esc.RawCommand,
/// 1034 esc.Status, 20990 LockstepSync) and types we do not decode.
const TYPE_IDS: [u16; 10] = [341, 1003, 1050, 1030, 1034, 20990, 20500, 0, 1, 65535];

fn seeds() -> Vec<Vec<u8>> {
    let messages = [
        AnyMessage::NodeStatus(NodeStatus {
            uptime_sec: 12,
            health: 1,
            mode: 2,
            sub_mode: 0,
            vendor_specific_status_code: 7,
        }),
        AnyMessage::EscRawCommand(EscRawCommand {
            cmd: vec![100, -200, 8191, -8192],
        }),
        AnyMessage::RawImu(RawImu::default()),
    ];
    messages
        .iter()
        .map(|m| {
            let index = TYPE_IDS.iter().position(|&t| t == m.type_id()).unwrap() as u8;
            let mut seed = vec![index];
            seed.extend(m.to_payload().unwrap());
            seed
        })
        .collect()
}

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(seeds);
    },
    |data: &[u8]| {
        let Some((&which, payload)) = data.split_first() else {
            return;
        };
        let type_id = TYPE_IDS[usize::from(which) % TYPE_IDS.len()];
        let Ok(Some(message)) = AnyMessage::decode(type_id, payload) else {
            return;
        };
        assert_eq!(message.type_id(), type_id);
        let first = message.to_payload().expect("a decoded message encodes");
        let again = AnyMessage::decode(type_id, &first)
            .expect("an encoded message decodes")
            .expect("of a known type");
        assert_eq!(again.to_payload().unwrap(), first);
        #[allow(clippy::eq_op)]
        if message == message {
            assert_eq!(again, message);
        }
    }
);
