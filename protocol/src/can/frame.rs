//! A CAN frame: an 11- or 29-bit identifier and up to 8 data bytes (classic CAN 2.0), or up
//! to 64 in one of CAN FD's lengths (0–8, 12, 16, 20, 24, 32, 48, 64).

use thiserror::Error;

/// A classic CAN 2.0 frame or a CAN FD frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    fd: bool,
    len: u8,
    data: [u8; 64],
}

/// A frame that CAN 2.0 cannot carry.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// More than 8 data bytes.
    #[error("a classic CAN frame carries at most 8 data bytes, not {0}")]
    TooLong(usize),
    /// Not one of CAN FD's lengths.
    #[error("a CAN FD frame carries 0-8, 12, 16, 20, 24, 32, 48 or 64 data bytes, not {0}")]
    FdLength(usize),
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
    /// The most data bytes in a CAN FD frame.
    pub const MAX_FD_DATA: usize = 64;
    /// The data lengths a CAN FD frame can have beyond 8 (its DLC codes 9 to 15).
    pub const FD_LENGTHS: [usize; 7] = [12, 16, 20, 24, 32, 48, 64];

    /// The shortest CAN FD length that holds `len` bytes; `None` beyond 64.
    pub fn fd_length_for(len: usize) -> Option<usize> {
        if len <= 8 {
            return Some(len);
        }
        Self::FD_LENGTHS.into_iter().find(|&l| l >= len)
    }

    /// A CAN FD frame with a 29-bit identifier, as DroneCAN FD sends; `data` must have one
    /// of CAN FD's lengths.
    pub fn fd_extended(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        Self::new_fd(id, true, data)
    }

    /// A CAN FD frame with the given identifier width.
    pub fn new_fd(id: u32, extended: bool, data: &[u8]) -> Result<Self, FrameError> {
        if Self::fd_length_for(data.len()) != Some(data.len()) {
            return Err(FrameError::FdLength(data.len()));
        }
        Self::build(id, extended, true, data)
    }

    /// A frame with a 29-bit identifier, the kind DroneCAN uses.
    pub fn extended(id: u32, data: &[u8]) -> Result<Self, FrameError> {
        Self::new(id, true, data)
    }

    /// A classic frame with the given identifier width.
    pub fn new(id: u32, extended: bool, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > Self::MAX_DATA {
            return Err(FrameError::TooLong(data.len()));
        }
        Self::build(id, extended, false, data)
    }

    fn build(id: u32, extended: bool, fd: bool, data: &[u8]) -> Result<Self, FrameError> {
        let max_id = if extended { 0x1FFF_FFFF } else { 0x7FF };
        if id > max_id {
            return Err(FrameError::IdTooWide { id, extended });
        }
        let mut bytes = [0u8; 64];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended,
            fd,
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

    /// True for a CAN FD frame.
    pub fn is_fd(&self) -> bool {
        self.fd
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

impl std::fmt::Display for CanFrame {
    /// candump's format: `1801552A#0403020150EFBE`; a CAN FD frame `1801552A##1...`, its
    /// flags digit 1 (the bit rate switched for the data, as ours always is).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.extended {
            write!(f, "{:08X}#", self.id)?;
        } else {
            write!(f, "{:03X}#", self.id)?;
        }
        if self.fd {
            write!(f, "#1")?;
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
        for len in [0, 8, 12, 16, 20, 24, 32, 48, 64] {
            let frame = CanFrame::fd_extended(1, &vec![7; len]).unwrap();
            assert!(frame.is_fd());
            assert_eq!(frame.data().len(), len);
        }
        for len in [9, 13, 63, 65] {
            assert_eq!(
                CanFrame::fd_extended(1, &vec![0; len]),
                Err(FrameError::FdLength(len))
            );
        }
        assert_eq!(CanFrame::fd_length_for(9), Some(12));
        assert_eq!(CanFrame::fd_length_for(49), Some(64));
        assert_eq!(CanFrame::fd_length_for(65), None);
        assert!(!CanFrame::extended(1, &[]).unwrap().is_fd());
    }

    #[test]
    fn displays_like_candump() {
        let f = CanFrame::extended(0x1801_552A, &[0x04, 0xC0]).unwrap();
        assert_eq!(f.to_string(), "1801552A#04C0");
        let s = CanFrame::new(0x123, false, &[]).unwrap();
        assert_eq!(s.to_string(), "123#");
        let fd = CanFrame::fd_extended(0x1801_552A, &[0xAB; 12]).unwrap();
        assert_eq!(fd.to_string(), format!("1801552A##1{}", "AB".repeat(12)));
    }
}
