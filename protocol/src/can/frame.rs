//! A classic CAN frame: an 11- or 29-bit identifier and up to 8 data bytes.

use thiserror::Error;

/// A classic CAN 2.0 frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    len: u8,
    data: [u8; 8],
}

/// A frame that CAN 2.0 cannot carry.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// More than 8 data bytes.
    #[error("a classic CAN frame carries at most 8 data bytes, not {0}")]
    TooLong(usize),
    /// The identifier does not fit 11 (standard) or 29 (extended) bits.
    #[error("identifier {id:#x} does not fit a {} frame", if *.extended { "29-bit extended" } else { "11-bit standard" })]
    IdTooWide {
        /// The identifier.
        id: u32,
        /// Whether a 29-bit identifier was meant.
        extended: bool,
    },
}

impl CanFrame {
    /// The most data bytes in a classic frame.
    pub const MAX_DATA: usize = 8;

    /// A frame with a 29-bit identifier, the kind DroneCAN uses.
    pub fn extended(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        Self::new(id, true, data)
    }

    /// A frame with the given identifier width.
    pub fn new(id: u32, extended: bool, data: &[u8]) -> Result<Self, FrameError> {
        let max_id = if extended { 0x1FFF_FFFF } else { 0x7FF };
        if id > max_id {
            return Err(FrameError::IdTooWide { id, extended });
        }
        if data.len() > Self::MAX_DATA {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// The identifier.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// True for a 29-bit identifier.
    pub fn is_extended(&self) -> bool {
        self.extended
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

impl std::fmt::Display for CanFrame {
    /// candump's format: `1801552A#0403020150EFBE`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.extended {
            write!(f, "{:08X}#", self.id)?;
        } else {
            write!(f, "{:03X}#", self.id)?;
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_are_checked() {
        assert!(CanFrame::extended(0x1FFF_FFFF, &[0; 8]).is_ok());
        assert_eq!(
            CanFrame::extended(0x2000_0000, &[]),
            Err(FrameError::IdTooWide {
                id: 0x2000_0000,
                extended: true
            })
        );
        assert!(CanFrame::new(0x800, false, &[]).is_err());
        assert_eq!(CanFrame::extended(1, &[0; 9]), Err(FrameError::TooLong(9)));
    }

    #[test]
    fn displays_like_candump() {
        let f = CanFrame::extended(0x1801_552A, &[0x04, 0xC0]).unwrap();
        assert_eq!(f.to_string(), "1801552A#04C0");
        let s = CanFrame::new(0x123, false, &[]).unwrap();
        assert_eq!(s.to_string(), "123#");
    }
}
