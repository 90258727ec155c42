//! `uavcan.protocol.SoftwareVersion`: a node's firmware version, nested in the GetNodeInfo
//! response.

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.protocol.SoftwareVersion` (nested type, 15 bytes).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct SoftwareVersion {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
    /// Which of the optional fields are set: [`Self::FLAG_VCS_COMMIT`], [`Self::FLAG_IMAGE_CRC`].
    pub optional_field_flags: u8,
    /// The version control commit the firmware was built from (e.g. a git hash's first 32 bits).
    pub vcs_commit: u32,
    /// A CRC-64-WE of the firmware image.
    pub image_crc: u64,
}

impl SoftwareVersion {
    /// `vcs_commit` is set.
    pub const FLAG_VCS_COMMIT: u8 = 1;
    /// `image_crc` is set.
    pub const FLAG_IMAGE_CRC: u8 = 2;
}

impl DataType for SoftwareVersion {
    const FULL_NAME: &'static str = "uavcan.protocol.SoftwareVersion";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.protocol.SoftwareVersion\nsaturated uint8 major\nsaturated uint8 minor\nsaturated uint8 optional_field_flags\nsaturated uint32 vcs_commit\nsaturated uint64 image_crc";
    const SIGNATURE: u64 = 0xDD46_FD37_6527_FEA1;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        w.write_uint(u64::from(self.major), 8);
        w.write_uint(u64::from(self.minor), 8);
        w.write_uint(u64::from(self.optional_field_flags), 8);
        w.write_uint(u64::from(self.vcs_commit), 32);
        w.write_uint(self.image_crc, 64);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            major: r.read_bits(8, "software_version.major")? as u8,
            minor: r.read_bits(8, "software_version.minor")? as u8,
            optional_field_flags: r.read_bits(8, "software_version.optional_field_flags")? as u8,
            vcs_commit: r.read_bits(32, "software_version.vcs_commit")? as u32,
            image_crc: r.read_bits(64, "software_version.image_crc")?,
        })
    }
}
