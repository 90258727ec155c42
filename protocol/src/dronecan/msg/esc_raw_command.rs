//! `uavcan.equipment.esc.RawCommand` (1030): the motor commands, normalised to −8192..8191.

use serde::{Deserialize, Serialize};

use super::{
    DataType, EncodeError, Message, check_capacity, decode_prefixed_array, decode_tail_array,
    length_prefix_bits,
};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.equipment.esc.RawCommand`: one `int14` per ESC, up to 20.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EscRawCommand {
    /// Setpoints; 0 stops the motor, 8191 is full forward. Values saturate to `int14`.
    pub cmd: Vec<i16>,
}

impl EscRawCommand {
    /// The largest setpoint.
    pub const CMD_MAX: i16 = 8191;
    /// The smallest setpoint.
    pub const CMD_MIN: i16 = -8192;
    /// The most ESCs one message commands.
    pub const CAPACITY: usize = 20;
}

impl DataType for EscRawCommand {
    const FULL_NAME: &'static str = "uavcan.equipment.esc.RawCommand";
    const NORMALIZED_DEFINITION: &'static str =
        "uavcan.equipment.esc.RawCommand\nsaturated int14[<=20] cmd";
    const SIGNATURE: u64 = 0x217F_5C87_D7EC_951D;

    fn encode(&self, w: &mut BitWriter, top_level: bool) -> Result<(), EncodeError> {
        check_capacity("cmd", self.cmd.len(), Self::CAPACITY)?;
        if !top_level {
            w.write_uint(self.cmd.len() as u64, length_prefix_bits(Self::CAPACITY));
        }
        for &c in &self.cmd {
            w.write_int(i64::from(c), 14);
        }
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, top_level: bool) -> Result<Self, DecodeError> {
        let read = |r: &mut BitReader<'_>| r.read_int(14, "cmd").map(|v| v as i16);
        let cmd = if top_level {
            decode_tail_array(r, "cmd", 14, Self::CAPACITY, read)?
        } else {
            decode_prefixed_array(r, "cmd", Self::CAPACITY, read)?
        };
        Ok(Self { cmd })
    }
}

impl Message for EscRawCommand {
    const DEFAULT_ID: u16 = 1030;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tail_array_has_no_length_prefix() {
        let m = EscRawCommand {
            cmd: vec![0, 8191, -8192, 100],
        };
        let payload = m.to_payload().unwrap();
        assert_eq!(payload.len(), 7); // 4 × 14 bits
        assert_eq!(EscRawCommand::from_payload(&payload).unwrap(), m);
        // Three items: 42 bits in 6 bytes; the 6 padding bits are not an item.
        let three = EscRawCommand { cmd: vec![1, 2, 3] };
        let payload = three.to_payload().unwrap();
        assert_eq!(payload.len(), 6);
        assert_eq!(EscRawCommand::from_payload(&payload).unwrap(), three);
    }

    #[test]
    fn int14_limits_saturate_and_capacity_is_checked() {
        let m = EscRawCommand {
            cmd: vec![i16::MAX, i16::MIN],
        };
        let back = EscRawCommand::from_payload(&m.to_payload().unwrap()).unwrap();
        assert_eq!(back.cmd, vec![8191, -8192]);
        let too_many = EscRawCommand { cmd: vec![0; 21] };
        assert!(matches!(
            too_many.to_payload(),
            Err(EncodeError::ArrayTooLong { len: 21, .. })
        ));
        assert!(matches!(
            EscRawCommand::from_payload(&[0u8; 40]),
            Err(DecodeError::ArrayTooLong { .. })
        ));
    }

    #[test]
    fn nested_form_has_a_length_prefix() {
        let m = EscRawCommand { cmd: vec![5, -5] };
        let mut w = BitWriter::new();
        m.encode(&mut w, false).unwrap();
        assert_eq!(w.bit_len(), 5 + 28);
        let bytes = w.into_bytes();
        let mut r = BitReader::new(&bytes);
        assert_eq!(EscRawCommand::decode(&mut r, false).unwrap(), m);
    }
}
