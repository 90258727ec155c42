//! `uavcan.protocol.GetNodeInfo` (service 1): what a node is. A DroneCAN GUI Tool or an
//! autopilot asks it of every node whose NodeStatus it hears, and lists the node by the
//! `name` of the answer.
//!
//! The request is empty; the response:
//!
//! ```text
//! uavcan.protocol.NodeStatus status
//! uavcan.protocol.SoftwareVersion software_version
//! uavcan.protocol.HardwareVersion hardware_version
//! uint8[<=80] name   # reverse domain notation, e.g. org.tauflow.vehicle
//! ```

use serde::{Deserialize, Serialize};

use super::{
    DataType, EncodeError, HardwareVersion, NodeStatus, Service, SoftwareVersion, check_capacity,
    decode_prefixed_array, decode_tail_array, length_prefix_bits,
};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.protocol.GetNodeInfo`: the service, its empty request, its response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetNodeInfo;

impl Service for GetNodeInfo {
    const FULL_NAME: &'static str = "uavcan.protocol.GetNodeInfo";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.protocol.GetNodeInfo\n---\nuavcan.protocol.NodeStatus status\nuavcan.protocol.SoftwareVersion software_version\nuavcan.protocol.HardwareVersion hardware_version\nsaturated uint8[<=80] name";
    const SIGNATURE: u64 = 0xEE46_8A81_21C4_6A9E;
    const DEFAULT_ID: u8 = 1;
}

/// The answer to a GetNodeInfo request.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct GetNodeInfoResponse {
    /// The node's status when it answered.
    pub status: NodeStatus,
    /// Its software.
    pub software_version: SoftwareVersion,
    /// Its hardware and unique ID.
    pub hardware_version: HardwareVersion,
    /// Its name, ASCII, up to 80 bytes.
    pub name: String,
}

impl GetNodeInfoResponse {
    /// Bytes of the name at most.
    pub const NAME_CAPACITY: usize = 80;

    /// The transfer payload (the name tail-optimised, as the last field of a top-level type).
    pub fn to_payload(&self) -> Result<Vec<u8>, EncodeError> {
        self.to_payload_in(false)
    }

    /// The payload in classic frames, or in CAN FD frames (`fd`: the name with its length).
    pub fn to_payload_in(&self, fd: bool) -> Result<Vec<u8>, EncodeError> {
        let mut w = BitWriter::new();
        self.encode(&mut w, !fd)?;
        Ok(w.into_bytes())
    }

    /// Decodes a whole transfer payload; bytes left over are an error.
    pub fn from_payload(payload: &[u8]) -> Result<Self, DecodeError> {
        Self::from_payload_in(payload, false)
    }

    /// Decodes a payload of classic frames, or of CAN FD frames (`fd`: zero padding allowed).
    pub fn from_payload_in(payload: &[u8], fd: bool) -> Result<Self, DecodeError> {
        let mut r = BitReader::new(payload);
        let value = Self::decode(&mut r, !fd)?;
        if fd {
            r.finish_padded()?;
        } else {
            r.finish()?;
        }
        Ok(value)
    }

    fn encode(&self, w: &mut BitWriter, top_level: bool) -> Result<(), EncodeError> {
        check_capacity("name", self.name.len(), Self::NAME_CAPACITY)?;
        self.status.encode(w, false)?;
        self.software_version.encode(w, false)?;
        self.hardware_version.encode(w, false)?;
        if !top_level {
            w.write_uint(
                self.name.len() as u64,
                length_prefix_bits(Self::NAME_CAPACITY),
            );
        }
        self.name
            .bytes()
            .for_each(|b| w.write_uint(u64::from(b), 8));
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, top_level: bool) -> Result<Self, DecodeError> {
        let status = NodeStatus::decode(r, false)?;
        let software_version = SoftwareVersion::decode(r, false)?;
        let hardware_version = HardwareVersion::decode(r, false)?;
        let read = |r: &mut BitReader<'_>| r.read_bits(8, "name").map(|b| b as u8);
        let name = if top_level {
            decode_tail_array(r, "name", 8, Self::NAME_CAPACITY, read)?
        } else {
            decode_prefixed_array(r, "name", Self::NAME_CAPACITY, read)?
        };
        Ok(Self {
            status,
            software_version,
            hardware_version,
            name: String::from_utf8_lossy(&name).into_owned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn response() -> GetNodeInfoResponse {
        GetNodeInfoResponse {
            status: NodeStatus {
                uptime_sec: 12,
                mode: NodeStatus::MODE_OPERATIONAL,
                ..Default::default()
            },
            software_version: SoftwareVersion {
                major: 0,
                minor: 3,
                ..Default::default()
            },
            hardware_version: HardwareVersion {
                unique_id: [7; 16],
                ..Default::default()
            },
            name: "org.tauflow.vehicle".into(),
        }
    }

    #[test]
    fn round_trip_with_the_name_as_its_tail() {
        let m = response();
        let payload = m.to_payload().unwrap();
        // 7 (status) + 15 (software) + 2 + 16 + 1 (hardware, the certificate's length
        // prefix) + the name's bytes, no length prefix.
        assert_eq!(payload.len(), 7 + 15 + 19 + m.name.len());
        assert!(payload.ends_with(b"org.tauflow.vehicle"));
        assert_eq!(GetNodeInfoResponse::from_payload(&payload).unwrap(), m);
    }

    #[test]
    fn in_can_fd_the_name_has_its_length_and_padding_is_allowed() {
        let m = response();
        let mut payload = m.to_payload_in(true).unwrap();
        assert_eq!(payload.len(), 7 + 15 + 19 + 1 + m.name.len());
        payload.extend([0; 5]);
        assert_eq!(
            GetNodeInfoResponse::from_payload_in(&payload, true).unwrap(),
            m
        );
        // Read as classic, the length and the padding would be taken for the name.
        assert_ne!(GetNodeInfoResponse::from_payload(&payload).ok(), Some(m));
    }

    #[test]
    fn a_name_longer_than_80_bytes_is_refused() {
        let m = GetNodeInfoResponse {
            name: "x".repeat(81),
            ..response()
        };
        assert!(matches!(
            m.to_payload(),
            Err(EncodeError::ArrayTooLong { field: "name", .. })
        ));
    }
}
