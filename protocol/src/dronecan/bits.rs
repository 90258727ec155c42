//! DSDL bit packing (spec 3, "Byte order and bit order"): fields follow each other with no
//! alignment, bits fill each byte from the most significant; a scalar of more than 8 bits goes
//! least significant byte first, and its last, partial byte carries the value's top bits.
//!
//! Casts follow the `saturated` mode, the default of every field we use: integers clamp to
//! their range, float16 clamps finite values to ±65504 and keeps infinities and NaN.

use half::f16;
use thiserror::Error;

/// A payload that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The payload ends inside a field.
    #[error("payload ends inside field `{field}` ({needed} bits needed, {left} left)")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bits the field needs.
        needed: usize,
        /// Bits that were left.
        left: usize,
    },
    /// A dynamic array's length prefix exceeds its capacity.
    #[error("array `{field}` claims {len} items, more than its capacity of {max}")]
    ArrayTooLong {
        /// The array field.
        field: &'static str,
        /// The claimed length.
        len: usize,
        /// The capacity.
        max: usize,
    },
    /// Whole bytes are left after the last field.
    #[error("{0} bytes left after the last field")]
    TrailingBytes(usize),
}

/// Writes DSDL fields into a byte buffer.
#[derive(Debug, Default, Clone)]
pub struct BitWriter {
    bytes: Vec<u8>,
    bit_len: usize,
}

impl BitWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    fn push_bits_msb_first(&mut self, value: u8, count: usize) {
        for i in (0..count).rev() {
            if self.bit_len.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if (value >> i) & 1 == 1 {
                let last = self.bytes.len() - 1;
                self.bytes[last] |= 0x80 >> (self.bit_len % 8);
            }
            self.bit_len += 1;
        }
    }

    /// Writes the `bits` low bits of `value` (1 to 64 bits) as an unsigned integer.
    pub fn write_bits(&mut self, value: u64, bits: usize) {
        debug_assert!((1..=64).contains(&bits));
        let mut left = bits;
        let mut rest = value;
        while left >= 8 {
            self.push_bits_msb_first((rest & 0xFF) as u8, 8);
            rest >>= 8;
            left -= 8;
        }
        if left > 0 {
            self.push_bits_msb_first((rest & ((1 << left) - 1)) as u8, left);
        }
    }

    /// Writes an unsigned integer of `bits` bits, saturated to its range.
    pub fn write_uint(&mut self, value: u64, bits: usize) {
        let max = if bits == 64 {
            u64::MAX
        } else {
            (1 << bits) - 1
        };
        self.write_bits(value.min(max), bits);
    }

    /// Writes an unsigned integer of `bits` bits, truncated (high bits dropped).
    pub fn write_uint_truncated(&mut self, value: u64, bits: usize) {
        self.write_bits(value, bits);
    }

    /// Writes a two's complement integer of `bits` bits, saturated to its range.
    pub fn write_int(&mut self, value: i64, bits: usize) {
        let max = if bits == 64 {
            i64::MAX
        } else {
            (1 << (bits - 1)) - 1
        };
        let min = -max - 1;
        self.write_bits(value.clamp(min, max) as u64, bits);
    }

    /// Writes a bool as one bit.
    pub fn write_bool(&mut self, value: bool) {
        self.write_bits(u64::from(value), 1);
    }

    /// Writes `bits` zero bits (a `voidN` field).
    pub fn write_void(&mut self, bits: usize) {
        for _ in 0..bits {
            self.write_bits(0, 1);
        }
    }

    /// Writes a float16, saturated: finite values beyond ±65504 become ±65504.
    pub fn write_f16(&mut self, value: f32) {
        let max = f16::MAX.to_f32();
        let saturated = if value.is_finite() {
            value.clamp(-max, max)
        } else {
            value
        };
        self.write_bits(u64::from(f16::from_f32(saturated).to_bits()), 16);
    }

    /// Writes a float32.
    pub fn write_f32(&mut self, value: f32) {
        self.write_bits(u64::from(value.to_bits()), 32);
    }

    /// The number of bits written.
    pub fn bit_len(&self) -> usize {
        self.bit_len
    }

    /// The payload, padded with zero bits to a whole byte.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads DSDL fields from a payload.
#[derive(Debug, Clone)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    bit_pos: usize,
}

impl<'a> BitReader<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, bit_pos: 0 }
    }

    /// Bits not read yet.
    pub fn bits_left(&self) -> usize {
        self.bytes.len() * 8 - self.bit_pos
    }

    fn take_msb_first(&mut self, count: usize) -> u8 {
        let mut out = 0u8;
        for _ in 0..count {
            let byte = self.bytes[self.bit_pos / 8];
            let bit = (byte >> (7 - self.bit_pos % 8)) & 1;
            out = (out << 1) | bit;
            self.bit_pos += 1;
        }
        out
    }

    /// Reads `bits` bits (1 to 64) as an unsigned integer.
    pub fn read_bits(&mut self, bits: usize, field: &'static str) -> Result<u64, DecodeError> {
        debug_assert!((1..=64).contains(&bits));
        if bits > self.bits_left() {
            return Err(DecodeError::Truncated {
                field,
                needed: bits,
                left: self.bits_left(),
            });
        }
        let mut value = 0u64;
        let mut shift = 0;
        let mut left = bits;
        while left >= 8 {
            value |= u64::from(self.take_msb_first(8)) << shift;
            shift += 8;
            left -= 8;
        }
        if left > 0 {
            value |= u64::from(self.take_msb_first(left)) << shift;
        }
        Ok(value)
    }

    /// Reads a two's complement integer of `bits` bits.
    pub fn read_int(&mut self, bits: usize, field: &'static str) -> Result<i64, DecodeError> {
        let raw = self.read_bits(bits, field)?;
        let shift = 64 - bits;
        Ok(((raw << shift) as i64) >> shift)
    }

    /// Reads one bit as a bool.
    pub fn read_bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        Ok(self.read_bits(1, field)? == 1)
    }

    /// Skips a `voidN` field.
    pub fn skip(&mut self, bits: usize, field: &'static str) -> Result<(), DecodeError> {
        if bits > self.bits_left() {
            return Err(DecodeError::Truncated {
                field,
                needed: bits,
                left: self.bits_left(),
            });
        }
        self.bit_pos += bits;
        Ok(())
    }

    /// Reads a float16.
    pub fn read_f16(&mut self, field: &'static str) -> Result<f32, DecodeError> {
        Ok(f16::from_bits(self.read_bits(16, field)? as u16).to_f32())
    }

    /// Reads a float32.
    pub fn read_f32(&mut self, field: &'static str) -> Result<f32, DecodeError> {
        Ok(f32::from_bits(self.read_bits(32, field)? as u32))
    }

    /// Succeeds when only the padding of the last byte is left.
    pub fn finish(&self) -> Result<(), DecodeError> {
        match self.bits_left() / 8 {
            0 => Ok(()),
            extra => Err(DecodeError::TrailingBytes(extra)),
        }
    }

    /// As [`BitReader::finish`] for a CAN FD payload: the bytes after the fields must be zero
    /// (the padding to a CAN FD length), at most a frame's worth of them.
    pub fn finish_padded(&mut self) -> Result<(), DecodeError> {
        let left = self.bits_left();
        let padding_bytes = left / 8;
        if padding_bytes >= 64 {
            return Err(DecodeError::TrailingBytes(padding_bytes));
        }
        let mut rest = left;
        while rest > 0 {
            let bits = rest.min(64);
            if self.read_bits(bits, "padding")? != 0 {
                return Err(DecodeError::TrailingBytes(padding_bytes.max(1)));
            }
            rest -= bits;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example of spec 3, "Byte order and bit order".
    #[test]
    fn spec_bit_order_example() {
        let mut w = BitWriter::new();
        w.write_uint_truncated(0xBEDA, 12);
        w.write_int(-1, 3);
        w.write_int(-5, 4);
        w.write_int(-1, 2);
        w.write_uint_truncated(0x88, 4);
        assert_eq!(w.bit_len(), 25);
        // 11011010 1110 111 1011 11 1000, padded: 11011010 11101111 01111100 00000000
        assert_eq!(w.into_bytes(), vec![0xDA, 0xEF, 0x7C, 0x00]);

        let bytes = [0xDA, 0xEF, 0x7C, 0x00];
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.read_bits(12, "a").unwrap(), 0xEDA);
        assert_eq!(r.read_int(3, "b").unwrap(), -1);
        assert_eq!(r.read_int(4, "c").unwrap(), -5);
        assert_eq!(r.read_int(2, "d").unwrap(), -1);
        assert_eq!(r.read_bits(4, "e").unwrap(), 0x8);
        r.finish().unwrap();
    }

    /// The union example of spec 3: tag 1 in two bits, then uint8 7.
    #[test]
    fn spec_union_example() {
        let mut w = BitWriter::new();
        w.write_uint(1, 2);
        w.write_uint(7, 8);
        assert_eq!(w.into_bytes(), vec![0b0100_0001, 0b1100_0000]);
    }

    #[test]
    fn integers_saturate() {
        let mut w = BitWriter::new();
        w.write_int(10_000, 14);
        w.write_int(-10_000, 14);
        w.write_uint(0x44, 4);
        let bytes = w.into_bytes();
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.read_int(14, "a").unwrap(), 8191);
        assert_eq!(r.read_int(14, "b").unwrap(), -8192);
        assert_eq!(r.read_bits(4, "c").unwrap(), 0xF);
    }

    #[test]
    fn float16_saturates_finite_values_and_keeps_the_rest() {
        let mut w = BitWriter::new();
        for v in [
            1e6f32,
            -1e6,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            0.5,
        ] {
            w.write_f16(v);
        }
        let bytes = w.into_bytes();
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.read_f16("a").unwrap(), 65504.0);
        assert_eq!(r.read_f16("b").unwrap(), -65504.0);
        assert_eq!(r.read_f16("c").unwrap(), f32::INFINITY);
        assert_eq!(r.read_f16("d").unwrap(), f32::NEG_INFINITY);
        assert!(r.read_f16("e").unwrap().is_nan());
        assert_eq!(r.read_f16("f").unwrap(), 0.5);
    }

    #[test]
    fn truncation_and_trailing_bytes_are_errors() {
        let mut r = BitReader::new(&[0xFF]);
        assert!(matches!(
            r.read_bits(16, "x"),
            Err(DecodeError::Truncated { field: "x", .. })
        ));
        let r = BitReader::new(&[0, 0]);
        assert_eq!(r.finish(), Err(DecodeError::TrailingBytes(2)));
    }
}
