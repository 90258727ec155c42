//! `uavcan.equipment.esc.Status` (1034): what one ESC reports about its motor.

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError, Message};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};
use crate::json_float;

/// `uavcan.equipment.esc.Status` (110 bits in 14 bytes, a three-frame transfer).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EscStatus {
    /// Errors since the motor started.
    pub error_count: u32,
    /// Volts; NaN when unknown.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub voltage: f32,
    /// Amperes; NaN when unknown.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub current: f32,
    /// Kelvin; NaN when unknown.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub temperature: f32,
    /// Revolutions per minute (`int18`).
    pub rpm: i32,
    /// Demand in percent of maximum power (`uint7`, 0 to 127).
    pub power_rating_pct: u8,
    /// The index of this ESC in `RawCommand.cmd` (`uint5`).
    pub esc_index: u8,
}

impl DataType for EscStatus {
    const FULL_NAME: &'static str = "uavcan.equipment.esc.Status";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.equipment.esc.Status\nsaturated uint32 error_count\nsaturated float16 voltage\nsaturated float16 current\nsaturated float16 temperature\nsaturated int18 rpm\nsaturated uint7 power_rating_pct\nsaturated uint5 esc_index";
    const SIGNATURE: u64 = 0xA9AF_28AE_A2FB_B254;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        w.write_uint(u64::from(self.error_count), 32);
        w.write_f16(self.voltage);
        w.write_f16(self.current);
        w.write_f16(self.temperature);
        w.write_int(i64::from(self.rpm), 18);
        w.write_uint(u64::from(self.power_rating_pct), 7);
        w.write_uint(u64::from(self.esc_index), 5);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            error_count: r.read_bits(32, "error_count")? as u32,
            voltage: r.read_f16("voltage")?,
            current: r.read_f16("current")?,
            temperature: r.read_f16("temperature")?,
            rpm: r.read_int(18, "rpm")? as i32,
            power_rating_pct: r.read_bits(7, "power_rating_pct")? as u8,
            esc_index: r.read_bits(5, "esc_index")? as u8,
        })
    }
}

impl Message for EscStatus {
    const DEFAULT_ID: u16 = 1034;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_saturation() {
        let m = EscStatus {
            error_count: 7,
            voltage: 12.5,
            current: -3.25,
            temperature: f32::NAN,
            rpm: 200_000,
            power_rating_pct: 200,
            esc_index: 3,
        };
        let payload = m.to_payload().unwrap();
        assert_eq!(payload.len(), 14);
        let back = EscStatus::from_payload(&payload).unwrap();
        assert_eq!(back.rpm, 131_071);
        assert_eq!(back.power_rating_pct, 127);
        assert_eq!(
            (back.voltage, back.current, back.esc_index),
            (12.5, -3.25, 3)
        );
        assert!(back.temperature.is_nan());
    }
}
