//! The radio link between the vehicle and the ground station, carried by zenoh: the key
//! layout, the messages grouped by who sends them, their encodings, their QoS, and session
//! configuration. `protocol/README.md` is the reference for clients in other languages.

pub mod batch_gate;
pub mod bench;
pub mod camera_frame;
pub mod codec;
pub mod diagnostics;
pub mod gcs_to_vehicle;
pub mod keys;
pub mod lookahead;
pub mod qos;
pub mod recording;
pub mod session;
pub mod vehicle_to_gcs;

pub use camera_frame::{CameraFrame, CameraId, Intrinsics};
pub use codec::LinkDecodeError;
pub use keys::{BenchTopic, KeyError, Keys, LinkMode, LinkTopic, Side};
pub use qos::Qos;
pub use session::{SessionArgs, SessionError};
