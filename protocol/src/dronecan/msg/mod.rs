//! The DSDL data types the bench and the vehicle exchange, one file each, and [`AnyMessage`],
//! the set of them that a receiver decodes.
//!
//! Field names are the DSDL names, so a message serialised to JSON reads like pydronecan's
//! `dronecan.to_yaml` output. Every type carries its normalized definition (spec 3,
//! "Normalized data type definition") and its data type signature; a test recomputes the
//! signature from the definition.

mod coarse_orientation;
mod esc_raw_command;
mod esc_status;
mod get_node_info;
mod hardware_version;
mod lockstep_sync;
mod node_status;
mod range_measurement;
mod raw_imu;
mod software_version;
mod timestamp;

pub use coarse_orientation::CoarseOrientation;
pub use esc_raw_command::EscRawCommand;
pub use esc_status::EscStatus;
pub use get_node_info::{GetNodeInfo, GetNodeInfoResponse};
pub use hardware_version::HardwareVersion;
pub use lockstep_sync::LockstepSync;
pub use node_status::NodeStatus;
pub use range_measurement::RangeMeasurement;
pub use raw_imu::RawImu;
pub use software_version::SoftwareVersion;
pub use timestamp::Timestamp;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::bits::{BitReader, BitWriter, DecodeError};

/// A value that cannot be encoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// A dynamic array holds more items than its capacity.
    #[error("array `{field}` holds {len} items, more than its capacity of {max}")]
    ArrayTooLong {
        /// The array field.
        field: &'static str,
        /// Its length.
        len: usize,
        /// Its capacity.
        max: usize,
    },
}

/// A DSDL composite type: its name, its signature, and its bit layout.
pub trait DataType: Sized {
    /// Full data type name, e.g. `uavcan.protocol.NodeStatus`.
    const FULL_NAME: &'static str;
    /// The normalized definition the DSDL signature is computed from.
    const NORMALIZED_DEFINITION: &'static str;
    /// The data type signature (DSDL signature extended with the nested types' signatures).
    const SIGNATURE: u64;

    /// Writes the fields. `top_level` enables tail array optimisation of the last field.
    fn encode(&self, w: &mut BitWriter, top_level: bool) -> Result<(), EncodeError>;

    /// Reads the fields. `top_level` as for [`DataType::encode`].
    fn decode(r: &mut BitReader<'_>, top_level: bool) -> Result<Self, DecodeError>;
}

/// A DSDL message type with a default data type ID.
pub trait Message: DataType {
    /// The default data type ID.
    const DEFAULT_ID: u16;

    /// The transfer payload of this message.
    fn to_payload(&self) -> Result<Vec<u8>, EncodeError> {
        self.to_payload_in(false)
    }

    /// Decodes a whole transfer payload; bytes left over are an error.
    fn from_payload(payload: &[u8]) -> Result<Self, DecodeError> {
        let mut r = BitReader::new(payload);
        let value = Self::decode(&mut r, true)?;
        r.finish()?;
        Ok(value)
    }

    /// The payload of this message in classic frames, or in CAN FD frames (`fd`: no tail
    /// array optimisation, as DroneCAN FD has it).
    fn to_payload_in(&self, fd: bool) -> Result<Vec<u8>, EncodeError> {
        let mut w = BitWriter::new();
        self.encode(&mut w, !fd)?;
        Ok(w.into_bytes())
    }

    /// Decodes a payload of classic frames, or of CAN FD frames (`fd`: no tail array
    /// optimisation, and zero bytes of padding allowed after the fields).
    fn from_payload_in(payload: &[u8], fd: bool) -> Result<Self, DecodeError> {
        if !fd {
            return Self::from_payload(payload);
        }
        let mut r = BitReader::new(payload);
        let value = Self::decode(&mut r, false)?;
        r.finish_padded()?;
        Ok(value)
    }
}

/// A DSDL service type: a request and a response under one name, one ID and one signature.
pub trait Service {
    /// Full data type name, e.g. `uavcan.protocol.GetNodeInfo`.
    const FULL_NAME: &'static str;
    /// The normalized definition, the request's fields and the response's around `---`.
    const NORMALIZED_DEFINITION: &'static str;
    /// The data type signature, over the request's and the response's nested types.
    const SIGNATURE: u64;
    /// The default service type ID, 0 to 255.
    const DEFAULT_ID: u8;
}

/// Checks a dynamic array's length against its capacity before encoding.
fn check_capacity(field: &'static str, len: usize, max: usize) -> Result<(), EncodeError> {
    if len > max {
        Err(EncodeError::ArrayTooLong { field, len, max })
    } else {
        Ok(())
    }
}

/// Reads a tail-optimised dynamic array: items until fewer bits than one item are left.
fn decode_tail_array<T>(
    r: &mut BitReader<'_>,
    field: &'static str,
    item_bits: usize,
    max: usize,
    mut read_item: impl FnMut(&mut BitReader<'_>) -> Result<T, DecodeError>,
) -> Result<Vec<T>, DecodeError> {
    let len = r.bits_left() / item_bits;
    if len > max {
        return Err(DecodeError::ArrayTooLong { field, len, max });
    }
    (0..len).map(|_| read_item(r)).collect()
}

/// Bits of the length prefix of a dynamic array of capacity `max`: ⌈log2(max + 1)⌉.
fn length_prefix_bits(max: usize) -> usize {
    (usize::BITS - max.leading_zeros()) as usize
}

/// Reads a dynamic array that is not tail-optimised: a length prefix, then the items.
fn decode_prefixed_array<T>(
    r: &mut BitReader<'_>,
    field: &'static str,
    max: usize,
    mut read_item: impl FnMut(&mut BitReader<'_>) -> Result<T, DecodeError>,
) -> Result<Vec<T>, DecodeError> {
    let len = r.read_bits(length_prefix_bits(max), field)? as usize;
    if len > max {
        return Err(DecodeError::ArrayTooLong { field, len, max });
    }
    (0..len).map(|_| read_item(r)).collect()
}

/// A decoded message of one of the types this project uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "type", content = "fields")]
pub enum AnyMessage {
    /// `uavcan.protocol.NodeStatus` (341).
    #[serde(rename = "uavcan.protocol.NodeStatus")]
    NodeStatus(NodeStatus),
    /// `uavcan.equipment.ahrs.RawIMU` (1003).
    #[serde(rename = "uavcan.equipment.ahrs.RawIMU")]
    RawImu(RawImu),
    /// `uavcan.equipment.range_sensor.Measurement` (1050).
    #[serde(rename = "uavcan.equipment.range_sensor.Measurement")]
    RangeMeasurement(RangeMeasurement),
    /// `uavcan.equipment.esc.RawCommand` (1030).
    #[serde(rename = "uavcan.equipment.esc.RawCommand")]
    EscRawCommand(EscRawCommand),
    /// `uavcan.equipment.esc.Status` (1034).
    #[serde(rename = "uavcan.equipment.esc.Status")]
    EscStatus(EscStatus),
    /// `tauflow.sim.LockstepSync` (20990), our vendor type.
    #[serde(rename = "tauflow.sim.LockstepSync")]
    LockstepSync(LockstepSync),
}

macro_rules! for_each_message {
    ($m:ident) => {
        $m!(
            NodeStatus,
            RawImu,
            RangeMeasurement,
            EscRawCommand,
            EscStatus,
            LockstepSync
        )
    };
}

impl AnyMessage {
    /// The data type signature of the service type with default ID `type_id`, if it is one we
    /// answer or ask.
    pub fn service_signature_of(type_id: u8) -> Option<u64> {
        (type_id == GetNodeInfo::DEFAULT_ID).then_some(GetNodeInfo::SIGNATURE)
    }

    /// The data type signature of the message type with default ID `type_id`, if it is one of ours.
    pub fn signature_of(type_id: u16) -> Option<u64> {
        macro_rules! lookup {
            ($($t:ident),*) => {
                match type_id {
                    $(<$t as Message>::DEFAULT_ID => Some(<$t as DataType>::SIGNATURE),)*
                    _ => None,
                }
            };
        }
        for_each_message!(lookup)
    }

    /// The full name of the message type with default ID `type_id`, if it is one of ours.
    pub fn name_of(type_id: u16) -> Option<&'static str> {
        macro_rules! lookup {
            ($($t:ident),*) => {
                match type_id {
                    $(<$t as Message>::DEFAULT_ID => Some(<$t as DataType>::FULL_NAME),)*
                    _ => None,
                }
            };
        }
        for_each_message!(lookup)
    }

    /// Decodes the payload of a message of type `type_id`; `Ok(None)` when the type is not ours.
    pub fn decode(type_id: u16, payload: &[u8]) -> Result<Option<Self>, DecodeError> {
        Self::decode_in(type_id, payload, false)
    }

    /// [`AnyMessage::decode`] of a transfer in classic frames, or in CAN FD frames (`fd`).
    pub fn decode_in(type_id: u16, payload: &[u8], fd: bool) -> Result<Option<Self>, DecodeError> {
        macro_rules! decode {
            ($($t:ident),*) => {
                match type_id {
                    $(<$t as Message>::DEFAULT_ID => $t::from_payload_in(payload, fd).map(AnyMessage::$t).map(Some),)*
                    _ => Ok(None),
                }
            };
        }
        for_each_message!(decode)
    }

    /// The default data type ID.
    pub fn type_id(&self) -> u16 {
        macro_rules! id {
            ($($t:ident),*) => {
                match self { $(AnyMessage::$t(_) => <$t as Message>::DEFAULT_ID,)* }
            };
        }
        for_each_message!(id)
    }

    /// The data type signature.
    pub fn signature(&self) -> u64 {
        macro_rules! sig {
            ($($t:ident),*) => {
                match self { $(AnyMessage::$t(_) => <$t as DataType>::SIGNATURE,)* }
            };
        }
        for_each_message!(sig)
    }

    /// The full data type name.
    pub fn full_name(&self) -> &'static str {
        macro_rules! name {
            ($($t:ident),*) => {
                match self { $(AnyMessage::$t(_) => <$t as DataType>::FULL_NAME,)* }
            };
        }
        for_each_message!(name)
    }

    /// The transfer payload.
    pub fn to_payload(&self) -> Result<Vec<u8>, EncodeError> {
        self.to_payload_in(false)
    }

    /// The transfer payload in classic frames, or in CAN FD frames (`fd`).
    pub fn to_payload_in(&self, fd: bool) -> Result<Vec<u8>, EncodeError> {
        macro_rules! payload {
            ($($t:ident),*) => {
                match self { $(AnyMessage::$t(m) => m.to_payload_in(fd),)* }
            };
        }
        for_each_message!(payload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dronecan::crc::{signature_extend, signature_hash};

    /// Recomputes a data type signature from its normalized definition and its nested types
    /// (spec 3, "Data type signature").
    fn recompute(definition: &str, nested: &[u64]) -> u64 {
        nested
            .iter()
            .fold(signature_hash(definition.as_bytes()), |sig, &n| {
                signature_extend(sig, n)
            })
    }

    #[test]
    fn signatures_recompute_from_the_normalized_definitions() {
        let ts = Timestamp::SIGNATURE;
        let orient = CoarseOrientation::SIGNATURE;
        assert_eq!(recompute(Timestamp::NORMALIZED_DEFINITION, &[]), ts);
        assert_eq!(
            recompute(CoarseOrientation::NORMALIZED_DEFINITION, &[]),
            orient
        );
        assert_eq!(
            recompute(NodeStatus::NORMALIZED_DEFINITION, &[]),
            NodeStatus::SIGNATURE
        );
        assert_eq!(
            recompute(RawImu::NORMALIZED_DEFINITION, &[ts]),
            RawImu::SIGNATURE
        );
        assert_eq!(
            recompute(RangeMeasurement::NORMALIZED_DEFINITION, &[ts, orient]),
            RangeMeasurement::SIGNATURE
        );
        assert_eq!(
            recompute(EscRawCommand::NORMALIZED_DEFINITION, &[]),
            EscRawCommand::SIGNATURE
        );
        assert_eq!(
            recompute(EscStatus::NORMALIZED_DEFINITION, &[]),
            EscStatus::SIGNATURE
        );
        assert_eq!(
            recompute(LockstepSync::NORMALIZED_DEFINITION, &[]),
            LockstepSync::SIGNATURE
        );
        assert_eq!(
            recompute(SoftwareVersion::NORMALIZED_DEFINITION, &[]),
            SoftwareVersion::SIGNATURE
        );
        assert_eq!(
            recompute(HardwareVersion::NORMALIZED_DEFINITION, &[]),
            HardwareVersion::SIGNATURE
        );
        let versions = [
            NodeStatus::SIGNATURE,
            SoftwareVersion::SIGNATURE,
            HardwareVersion::SIGNATURE,
        ];
        assert_eq!(
            recompute(GetNodeInfo::NORMALIZED_DEFINITION, &versions),
            GetNodeInfo::SIGNATURE
        );
    }

    #[test]
    fn length_prefix_widths() {
        assert_eq!(length_prefix_bits(1), 1);
        assert_eq!(length_prefix_bits(9), 4);
        assert_eq!(length_prefix_bits(20), 5);
        assert_eq!(length_prefix_bits(36), 6);
        assert_eq!(length_prefix_bits(251), 8);
    }

    #[test]
    fn unknown_types_decode_to_none() {
        assert_eq!(AnyMessage::decode(4242, &[1, 2, 3]), Ok(None));
        assert_eq!(AnyMessage::signature_of(4242), None);
        assert_eq!(AnyMessage::service_signature_of(2), None);
        assert_eq!(AnyMessage::name_of(4242), None);
        assert_eq!(
            AnyMessage::name_of(1003),
            Some("uavcan.equipment.ahrs.RawIMU")
        );
    }
}
