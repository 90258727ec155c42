//! `uavcan.Timestamp`: a 56-bit microsecond timestamp in the bus's shared time base.
//! On our buses that time base is the bench's simulation time.

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.Timestamp` (nested type, 7 bytes).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct Timestamp {
    /// Microseconds; `truncated uint56`, so values wrap at 2^56. 0 means unknown.
    pub usec: u64,
}

impl DataType for Timestamp {
    const FULL_NAME: &'static str = "uavcan.Timestamp";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.Timestamp\ntruncated uint56 usec";
    const SIGNATURE: u64 = 0x05BD_0B5C_8108_7E0D;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        w.write_uint_truncated(self.usec, 56);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            usec: r.read_bits(56, "timestamp.usec")?,
        })
    }
}
