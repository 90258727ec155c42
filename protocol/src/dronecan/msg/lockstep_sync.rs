//! `tauflow.sim.LockstepSync` (vendor message 20990): the vehicle tells a lockstep bench how
//! many samples it has published on its link (zenoh) keys, so that the bench waits for them
//! before letting simulation time pass their stamps. Sent before the esc.RawCommand of a
//! control step that published something; CAN keeps the two in order.
//!
//! Definition (`protocol/dsdl/tauflow/sim/20990.LockstepSync.uavcan`, for pydronecan's
//! `load_dsdl` and the DroneCAN GUI Tool):
//!
//! ```text
//! uint32 link_sent   # samples published on the vehicle's tx keys since it started
//! ```

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError, Message};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `tauflow.sim.LockstepSync` (4 bytes, single frame).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct LockstepSync {
    /// Samples published on the vehicle's `tx` keys so far (wraps at 2^32).
    pub link_sent: u32,
}

impl DataType for LockstepSync {
    const FULL_NAME: &'static str = "tauflow.sim.LockstepSync";
    const NORMALIZED_DEFINITION: &'static str =
        "tauflow.sim.LockstepSync\nsaturated uint32 link_sent";
    const SIGNATURE: u64 = 0x2918_302B_8050_B474;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        w.write_uint(u64::from(self.link_sent), 32);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            link_sent: r.read_bits(32, "link_sent")? as u32,
        })
    }
}

impl Message for LockstepSync {
    /// In the vendor range of DroneCAN message IDs (20000–21000), and given to no type of the
    /// public DSDL set (20500, its first ID, is ArduPilot's BatteryTag; the pydronecan test
    /// `vendor_ids_are_free_in_the_public_dsdl` checks this).
    const DEFAULT_ID: u16 = 20990;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let m = LockstepSync {
            link_sent: 0xDEAD_BEEF,
        };
        let payload = m.to_payload().unwrap();
        assert_eq!(payload, 0xDEAD_BEEFu32.to_le_bytes());
        assert_eq!(LockstepSync::from_payload(&payload).unwrap(), m);
    }
}
