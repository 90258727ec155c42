//! `uavcan.protocol.NodeStatus` (341): the heartbeat every node publishes at 1 Hz or faster.

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError, Message};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.protocol.NodeStatus` (7 bytes, single frame).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct NodeStatus {
    /// Seconds since the node started.
    pub uptime_sec: u32,
    /// One of the `HEALTH_*` values (`uint2`).
    pub health: u8,
    /// One of the `MODE_*` values (`uint3`).
    pub mode: u8,
    /// Unused; zero (`uint3`).
    pub sub_mode: u8,
    /// Vendor-specific status code.
    pub vendor_specific_status_code: u16,
}

impl NodeStatus {
    /// The node works properly.
    pub const HEALTH_OK: u8 = 0;
    /// A minor failure.
    pub const HEALTH_WARNING: u8 = 1;
    /// A major failure.
    pub const HEALTH_ERROR: u8 = 2;
    /// A fatal malfunction.
    pub const HEALTH_CRITICAL: u8 = 3;
    /// Normal operation.
    pub const MODE_OPERATIONAL: u8 = 0;
    /// Starting up.
    pub const MODE_INITIALIZATION: u8 = 1;
    /// Maintenance, e.g. calibration.
    pub const MODE_MAINTENANCE: u8 = 2;
    /// Firmware update.
    pub const MODE_SOFTWARE_UPDATE: u8 = 3;
    /// About to shut down.
    pub const MODE_OFFLINE: u8 = 7;
    /// Publication period bound.
    pub const MAX_BROADCASTING_PERIOD_MS: u16 = 1000;
    /// A node silent this long is offline.
    pub const OFFLINE_TIMEOUT_MS: u16 = 3000;
}

impl DataType for NodeStatus {
    const FULL_NAME: &'static str = "uavcan.protocol.NodeStatus";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.protocol.NodeStatus\nsaturated uint32 uptime_sec\nsaturated uint2 health\nsaturated uint3 mode\nsaturated uint3 sub_mode\nsaturated uint16 vendor_specific_status_code";
    const SIGNATURE: u64 = 0x0F08_68D0_C1A7_C6F1;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        w.write_uint(u64::from(self.uptime_sec), 32);
        w.write_uint(u64::from(self.health), 2);
        w.write_uint(u64::from(self.mode), 3);
        w.write_uint(u64::from(self.sub_mode), 3);
        w.write_uint(u64::from(self.vendor_specific_status_code), 16);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            uptime_sec: r.read_bits(32, "uptime_sec")? as u32,
            health: r.read_bits(2, "health")? as u8,
            mode: r.read_bits(3, "mode")? as u8,
            sub_mode: r.read_bits(3, "sub_mode")? as u8,
            vendor_specific_status_code: r.read_bits(16, "vendor_specific_status_code")? as u16,
        })
    }
}

impl Message for NodeStatus {
    const DEFAULT_ID: u16 = 341;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout() {
        let m = NodeStatus {
            uptime_sec: 0x0102_0304,
            health: NodeStatus::HEALTH_WARNING,
            mode: NodeStatus::MODE_MAINTENANCE,
            sub_mode: 0,
            vendor_specific_status_code: 0xBEEF,
        };
        let payload = m.to_payload().unwrap();
        // uptime LE, then 01 010 000, then the code LE.
        assert_eq!(
            payload,
            vec![0x04, 0x03, 0x02, 0x01, 0b0101_0000, 0xEF, 0xBE]
        );
        assert_eq!(NodeStatus::from_payload(&payload).unwrap(), m);
    }

    #[test]
    fn fields_saturate() {
        let m = NodeStatus {
            health: 9,
            mode: 9,
            ..Default::default()
        };
        let back = NodeStatus::from_payload(&m.to_payload().unwrap()).unwrap();
        assert_eq!((back.health, back.mode), (3, 7));
    }
}
