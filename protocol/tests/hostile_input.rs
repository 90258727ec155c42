//! Property tests of every decoder (issue 9, hostile input): arbitrary bytes never panic
//! them (each returns an error or a value), and valid messages round-trip.

use std::io::Cursor;

use proptest::prelude::*;
use protocol::SimTime;
use protocol::can::{CanFrame, decode_datagram, encode_datagram};
use protocol::dronecan::msg::{AnyMessage, EscRawCommand, NodeStatus};
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::tx::Transmitter;
use protocol::dronecan::{NodeId, Priority};
use protocol::link::bench::{Delivered, FrameTruth, LinkFate, Processed, VehicleTruth};
use protocol::link::codec::{decode_json, encode_json, message_time};
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Command, Guidance, Heartbeat, OperatorCommand};
use protocol::link::recording::RecordingReader;
use protocol::link::vehicle_to_gcs::{Event, Telemetry};
use protocol::link::{CameraFrame, CameraId, Intrinsics, LinkTopic};

/// The data type IDs we decode, and a few we do not.
const TYPE_IDS: [u16; 10] = [341, 1003, 1050, 1030, 1034, 20990, 20500, 0, 1, 65535];

/// Bytes that are mostly near-valid JSON, or anything at all.
fn json_like() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..512),
        "[ -~]{0,256}".prop_map(String::into_bytes),
        r#"\{"t_us": ?[0-9-]{0,20}(, "[a-z_]{1,12}": ?("[a-z_]{0,10}"|[0-9.eE+-]{1,12}|null|true|\[\]))*\}"#
            .prop_map(String::into_bytes),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_a_decoder(bytes in json_like()) {
        let _ = decode_datagram(&bytes);
        let _ = CameraFrame::decode(&bytes);
        for topic in LinkTopic::ALL {
            let _ = message_time(topic, &bytes);
        }
        for type_id in TYPE_IDS {
            let _ = AnyMessage::decode(type_id, &bytes);
        }
        let _ = decode_json::<Telemetry>(&bytes);
        let _ = decode_json::<Event>(&bytes);
        let _ = decode_json::<OperatorCommand>(&bytes);
        let _ = decode_json::<Guidance>(&bytes);
        let _ = decode_json::<Heartbeat>(&bytes);
        let _ = decode_json::<Delivered>(&bytes);
        let _ = decode_json::<Processed>(&bytes);
        let _ = decode_json::<VehicleTruth>(&bytes);
        let _ = decode_json::<FrameTruth>(&bytes);
        let _ = decode_json::<LinkFate>(&bytes);
        let _ = decode_json::<FrameDiagnostics>(&bytes);
        let _ = decode_json::<NavTransition>(&bytes);
        if let Ok(reader) = RecordingReader::new(Cursor::new(bytes)) {
            for sample in reader {
                let _ = sample;
            }
        }
    }

    #[test]
    fn any_frame_sequence_never_panics_the_reassembler(
        frames in proptest::collection::vec(
            (0u32..0x2000_0000, proptest::collection::vec(any::<u8>(), 0..=8), 0u64..3_000_000),
            1..200,
        )
    ) {
        let mut rx = Reassembler::default();
        let mut now_us = 0u64;
        for (id, data, dt_us) in frames {
            now_us += dt_us;
            let frame = CanFrame::extended(id, &data).unwrap();
            if let RxOutcome::Complete(transfer) = rx.accept(&frame, now_us) {
                prop_assert!(transfer.payload.len() <= 1024);
            }
        }
    }

    #[test]
    fn datagrams_round_trip(id in 0u32..0x2000_0000, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let frame = CanFrame::extended(id, &data).unwrap();
        prop_assert_eq!(decode_datagram(&encode_datagram(&frame)).unwrap(), frame);
    }

    #[test]
    fn transfers_round_trip_through_frames(
        cmd in proptest::collection::vec(-8192i16..=8191, 0..=20),
        uptime_sec in any::<u32>(),
        health in 0u8..4,
        mode in 0u8..8,
        sub_mode in 0u8..8,
        vendor in any::<u16>(),
        node in 1u8..=127,
    ) {
        let mut tx = Transmitter::new(NodeId::new(node).unwrap());
        let command = AnyMessage::EscRawCommand(EscRawCommand { cmd });
        let status = AnyMessage::NodeStatus(NodeStatus {
            uptime_sec,
            health,
            mode,
            sub_mode,
            vendor_specific_status_code: vendor,
        });
        let mut rx = Reassembler::default();
        for message in [command, status] {
            let mut decoded = None;
            for frame in tx.any(Priority::MEDIUM, &message).unwrap() {
                if let RxOutcome::Complete(transfer) = rx.accept(&frame, 0) {
                    decoded = AnyMessage::decode(message.type_id(), &transfer.payload).unwrap();
                }
            }
            prop_assert_eq!(decoded, Some(message));
        }
    }

    #[test]
    fn camera_frames_round_trip(
        seq in any::<u32>(),
        capture_us in any::<u64>(),
        width in 1u16..24,
        height in 1u16..24,
        front in any::<bool>(),
        fx in 1.0f32..1000.0,
        fill in any::<u8>(),
    ) {
        let frame = CameraFrame {
            camera: if front { CameraId::Front } else { CameraId::Down },
            seq,
            capture: SimTime::from_micros(capture_us),
            width,
            height,
            intrinsics: Intrinsics { fx_px: fx, fy_px: fx, cx_px: 0.5, cy_px: 0.25 },
            pixels: (0..usize::from(width) * usize::from(height)).map(|i| (i as u8) ^ fill).collect(),
        };
        prop_assert_eq!(CameraFrame::decode(&frame.encode()).unwrap(), frame);
    }

    #[test]
    fn commands_round_trip(seq in any::<u64>(), t_us in any::<u64>(), which in 0u8..5, altitude_m in 0.1f64..10.0) {
        // Full precision: serde_json reads floats back exactly (its `float_roundtrip`
        // feature; the default parser can be 1 ulp off).
        let command = match which {
            0 => Command::Arm,
            1 => Command::TakeOff { altitude_m },
            2 => Command::Start,
            3 => Command::Stop,
            _ => Command::Kill,
        };
        let message = OperatorCommand { seq, t_us: SimTime::from_micros(t_us), command };
        let bytes = encode_json(&message).unwrap();
        prop_assert_eq!(decode_json::<OperatorCommand>(&bytes).unwrap(), message);
        prop_assert_eq!(message_time(LinkTopic::Command, &bytes).unwrap(), message.t_us);
    }
}

/// Found by the `recording` fuzz target: an attachment record too short for its own header
/// makes mcap 0.26's summary reader slice past its end; the reader says so instead.
#[test]
fn a_malformed_attachment_is_an_error_not_a_panic() {
    let bytes = include_bytes!("data/mcap-bad-attachment.bin");
    let error = RecordingReader::new(Cursor::new(&bytes[..])).unwrap_err();
    assert!(
        error.to_string().contains("malformed MCAP record"),
        "{error}"
    );
}
