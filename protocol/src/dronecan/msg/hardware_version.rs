//! `uavcan.protocol.HardwareVersion`: a node's hardware version and 128-bit unique ID,
//! nested in the GetNodeInfo response.

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError, check_capacity, decode_prefixed_array, length_prefix_bits};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.protocol.HardwareVersion` (nested type, 19 to 274 bytes).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct HardwareVersion {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// The node's unique ID: the same from one start to the next, different from every other
    /// node's (on hardware, the MCU's serial number).
    pub unique_id: [u8; 16],
    /// A certificate of authenticity, up to 255 bytes; usually empty.
    pub certificate_of_authenticity: Vec<u8>,
}

impl HardwareVersion {
    /// Bytes of the certificate at most.
    pub const CERTIFICATE_CAPACITY: usize = 255;
}

impl DataType for HardwareVersion {
    const FULL_NAME: &'static str = "uavcan.protocol.HardwareVersion";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.protocol.HardwareVersion\nsaturated uint8 major\nsaturated uint8 minor\nsaturated uint8[16] unique_id\nsaturated uint8[<=255] certificate_of_authenticity";
    const SIGNATURE: u64 = 0x0AD5_C4C9_33F4_A0C4;

    fn encode(&self, w: &mut BitWriter, top_level: bool) -> Result<(), EncodeError> {
        let certificate = &self.certificate_of_authenticity;
        check_capacity(
            "certificate_of_authenticity",
            certificate.len(),
            Self::CERTIFICATE_CAPACITY,
        )?;
        w.write_uint(u64::from(self.major), 8);
        w.write_uint(u64::from(self.minor), 8);
        self.unique_id
            .iter()
            .for_each(|&b| w.write_uint(u64::from(b), 8));
        if !top_level {
            w.write_uint(
                certificate.len() as u64,
                length_prefix_bits(Self::CERTIFICATE_CAPACITY),
            );
        }
        certificate
            .iter()
            .for_each(|&b| w.write_uint(u64::from(b), 8));
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, top_level: bool) -> Result<Self, DecodeError> {
        let major = r.read_bits(8, "hardware_version.major")? as u8;
        let minor = r.read_bits(8, "hardware_version.minor")? as u8;
        let mut unique_id = [0u8; 16];
        for byte in &mut unique_id {
            *byte = r.read_bits(8, "hardware_version.unique_id")? as u8;
        }
        let read = |r: &mut BitReader<'_>| {
            r.read_bits(8, "hardware_version.certificate_of_authenticity")
                .map(|b| b as u8)
        };
        let field = "certificate_of_authenticity";
        let certificate_of_authenticity = if top_level {
            super::decode_tail_array(r, field, 8, Self::CERTIFICATE_CAPACITY, read)?
        } else {
            decode_prefixed_array(r, field, Self::CERTIFICATE_CAPACITY, read)?
        };
        Ok(Self {
            major,
            minor,
            unique_id,
            certificate_of_authenticity,
        })
    }
}
