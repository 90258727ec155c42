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
