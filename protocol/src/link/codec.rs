//! The encoding of every JSON message on the link: one UTF-8 JSON object per zenoh sample,
//! nothing before or after it. Field names carry their units (`_m`, `_rad_s`, `_us`).

use serde::Serialize;
use serde::de::DeserializeOwned;
use thiserror::Error;

use super::camera_frame::CameraFrameError;

/// A payload that is not the message its key promises.
#[derive(Debug, Error)]
pub enum LinkDecodeError {
    /// Not valid JSON, or JSON of another shape.
    #[error("bad {what} JSON: {source}")]
    Json {
        /// The message type expected.
        what: &'static str,
        /// serde_json's description, with line and column.
        #[source]
        source: serde_json::Error,
    },
    /// A bad camera frame.
    #[error(transparent)]
    Camera(#[from] CameraFrameError),
}

/// Encodes a message as JSON.
pub fn encode_json<T: Serialize>(message: &T) -> Result<Vec<u8>, serde_json::Error> {
    serde_json::to_vec(message)
}

/// Decodes a JSON message of type `T`; trailing bytes other than white space are an error.
pub fn decode_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, LinkDecodeError> {
    serde_json::from_slice(bytes).map_err(|source| LinkDecodeError::Json {
        what: std::any::type_name::<T>()
            .rsplit("::")
            .next()
            .unwrap_or("message"),
        source,
    })
}

/// The simulation time a sample on `topic` carries: the `t_us` field of a JSON message, the
/// capture time of a camera frame. The link emulator stamps what it forwards with it.
pub fn message_time(
    topic: super::LinkTopic,
    payload: &[u8],
) -> Result<crate::SimTime, LinkDecodeError> {
    #[derive(serde::Deserialize)]
    struct Stamp {
        t_us: crate::SimTime,
    }
    match topic {
        super::LinkTopic::Camera(_) => Ok(super::CameraFrame::decode(payload)?.capture),
        _ => decode_json::<Stamp>(payload).map(|s| s.t_us),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{CameraId, LinkTopic};

    #[test]
    fn message_time_reads_the_stamp_of_every_kind() {
        let json = br#"{"t_us": 1234, "seq": 1, "other": [1, 2]}"#;
        assert_eq!(
            message_time(LinkTopic::Telemetry, json)
                .unwrap()
                .as_micros(),
            1234
        );
        assert!(message_time(LinkTopic::Command, b"{}").is_err());
        assert!(message_time(LinkTopic::Camera(CameraId::Front), json).is_err());
    }
}
