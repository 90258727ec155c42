//! Every JSON message of the zenoh link (`protocol::link`, and the bench's `LinkConfig` on
//! `bench/link/config`): the same bytes offered to each decoder, and to `message_time` for
//! every topic. A decoder returns a value or an error; a decoded message re-encodes to JSON
//! that decodes to the same message (`tauflow_fuzz::json_round_trip`). A decoded link
//! configuration is checked and given to a link emulator, as the bench does.

#![no_main]

use bench::link::{LinkConfig, LinkEmulator};
use libfuzzer_sys::fuzz_target;
use protocol::SimTime;
use protocol::dronecan::msg::AnyMessage;
use protocol::link::LinkTopic;
use protocol::link::bench::{Delivered, FrameTruth, LinkFate, Processed, VehicleTruth};
use protocol::link::codec::{decode_json, encode_json, message_time};
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Command, Guidance, Heartbeat, OperatorCommand};
use protocol::link::vehicle_to_gcs::{Event, Telemetry};
use tauflow_fuzz::json_round_trip;

fn seeds() -> Vec<Vec<u8>> {
    let t = SimTime::from_micros(1_200_000);
    vec![
        encode_json(&OperatorCommand {
            seq: 3,
            t_us: t,
            command: Command::TakeOff { altitude_m: 1.0 },
        })
        .unwrap(),
        encode_json(&Heartbeat { t_us: t, seq: 9 }).unwrap(),
        encode_json(&Delivered {
            t_us: t,
            delivered: 4,
        })
        .unwrap(),
        encode_json(&LinkConfig::default()).unwrap(),
    ]
}

/// Decodes `bytes` as a `T`; round-trips what decodes.
fn check<T>(bytes: &[u8]) -> Option<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let value = decode_json::<T>(bytes).ok()?;
    json_round_trip(&value);
    Some(value)
}

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(seeds);
    },
    |data: &[u8]| {
        for topic in LinkTopic::ALL {
            let _ = message_time(topic, data);
        }
        if let Some(command) = check::<OperatorCommand>(data) {
            assert_eq!(message_time(LinkTopic::Command, data).unwrap(), command.t_us);
        }
        if let Some(telemetry) = check::<Telemetry>(data) {
            assert_eq!(message_time(LinkTopic::Telemetry, data).unwrap(), telemetry.t_us);
        }
        check::<Event>(data);
        check::<Guidance>(data);
        check::<Heartbeat>(data);
        check::<Delivered>(data);
        check::<Processed>(data);
        check::<VehicleTruth>(data);
        check::<FrameTruth>(data);
        check::<LinkFate>(data);
        check::<FrameDiagnostics>(data);
        check::<NavTransition>(data);
        check::<AnyMessage>(data);
        if let Some(config) = check::<LinkConfig>(data)
            && config.validate().is_ok()
        {
            let mut emulator = LinkEmulator::new(LinkConfig::default(), 1).unwrap();
            emulator.set_config(config).expect("a valid configuration is taken");
            LinkEmulator::new(config, 1).expect("a valid configuration is taken");
        }
    }
);
