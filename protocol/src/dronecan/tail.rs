//! The tail byte that ends every DroneCAN frame (spec 4.1, "Payload"): start of transfer,
//! end of transfer, toggle and the 5-bit transfer ID, from the most significant bit.

/// A 5-bit transfer ID, 0 to 31, that wraps on increment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TransferId(u8);

impl TransferId {
    /// The largest value, 31.
    pub const MAX: u8 = 31;

    /// Keeps the five low bits of `value`.
    pub fn new(value: u8) -> Self {
        Self(value & Self::MAX)
    }

    /// The numeric value, 0 to 31.
    pub fn value(self) -> u8 {
        self.0
    }

    /// The next ID, rolling over from 31 to 0.
    pub fn next(self) -> Self {
        Self::new(self.0.wrapping_add(1))
    }

    /// The number of increments that take `self` to `other` (spec 4.1, "Transfer ID comparison").
    pub fn forward_distance(self, other: Self) -> u8 {
        other.0.wrapping_sub(self.0) & Self::MAX
    }
}

/// The decoded tail byte of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TailByte {
    /// First frame of its transfer.
    pub start: bool,
    /// Last frame of its transfer.
    pub end: bool,
    /// Alternates from 0 on the first frame of a multi-frame transfer.
    pub toggle: bool,
    /// The transfer ID.
    pub transfer_id: TransferId,
}

impl TailByte {
    /// The tail of a single-frame transfer.
    pub fn single(transfer_id: TransferId) -> Self {
        Self {
            start: true,
            end: true,
            toggle: false,
            transfer_id,
        }
    }

    /// Packs the fields into one byte.
    pub fn to_byte(self) -> u8 {
        (u8::from(self.start) << 7)
            | (u8::from(self.end) << 6)
            | (u8::from(self.toggle) << 5)
            | self.transfer_id.value()
    }

    /// Unpacks a tail byte; every byte is a valid tail.
    pub fn from_byte(byte: u8) -> Self {
        Self {
            start: byte & 0x80 != 0,
            end: byte & 0x40 != 0,
            toggle: byte & 0x20 != 0,
            transfer_id: TransferId::new(byte),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_distance_matches_the_spec_examples() {
        let d = |a, b| TransferId::new(a).forward_distance(TransferId::new(b));
        assert_eq!(d(0, 0), 0);
        assert_eq!(d(0, 5), 5);
        assert_eq!(d(0, 7), 7);
        assert_eq!(d(31, 30), 31);
        assert_eq!(d(31, 0), 1);
    }

    #[test]
    fn tail_byte_round_trips_every_value() {
        for byte in 0..=u8::MAX {
            assert_eq!(TailByte::from_byte(byte).to_byte(), byte);
        }
        assert_eq!(TailByte::single(TransferId::new(3)).to_byte(), 0xC3);
    }

    #[test]
    fn transfer_id_wraps() {
        assert_eq!(TransferId::new(31).next(), TransferId::new(0));
        assert_eq!(TransferId::new(40).value(), 8);
    }
}
