//! The UDP multicast CAN bus datagram parser (`protocol::can::mcast`): any bytes give a
//! frame or an error, and a frame re-encodes to a datagram that decodes to the same frame.

#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::can::{CanFrame, decode_datagram, encode_datagram};

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(|| {
            [
                CanFrame::extended(0x1005_5501, &[1, 2, 3, 4, 5, 6, 7, 0xC0]).unwrap(),
                CanFrame::extended(0x0401_5A7F, &[0xC1]).unwrap(),
                CanFrame::new(0x123, false, &[]).unwrap(),
            ]
            .iter()
            .map(encode_datagram)
            .collect()
        });
    },
    |data: &[u8]| {
        if let Ok(frame) = decode_datagram(data) {
            let again = decode_datagram(&encode_datagram(&frame))
                .expect("a re-encoded datagram decodes");
            assert_eq!(again, frame);
        }
    }
);
