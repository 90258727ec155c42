//! Camera frames: a fixed little-endian header and the raw mono8 pixels.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `TFCF` (ASCII) |
//! | 4 | 1 | version, 1 |
//! | 5 | 1 | camera: 0 front (`cam_f`), 1 down (`cam_d`) |
//! | 6 | 2 | reserved, 0 |
//! | 8 | 4 | sequence number (u32, per camera) |
//! | 12 | 8 | capture time, µs of simulation time (u64) |
//! | 20 | 2 | width, px (u16) |
//! | 22 | 2 | height, px (u16) |
//! | 24 | 16 | fx, fy, cx, cy, px (four f32) |
//! | 40 | width × height | pixels, row-major, one byte each, no padding |
//!
//! In Python: `struct.unpack_from("<4sBBHIQHHffff", payload)` then `payload[40:]`.

use thiserror::Error;

use crate::time::SimTime;

/// The two cameras of the paper's Fig. 1.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum CameraId {
    /// `cam_f`: optical axis along the roll axis X_r.
    Front,
    /// `cam_d`: optical axis along the yaw axis Z_r, pointing down.
    Down,
}

impl CameraId {
    /// The key segment: `front` or `down`.
    pub fn name(self) -> &'static str {
        match self {
            CameraId::Front => "front",
            CameraId::Down => "down",
        }
    }

    /// Its place in per-camera arrays: 0 for `front`, 1 for `down`.
    pub fn index(self) -> usize {
        usize::from(self.code())
    }

    fn code(self) -> u8 {
        match self {
            CameraId::Front => 0,
            CameraId::Down => 1,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(CameraId::Front),
            1 => Some(CameraId::Down),
            _ => None,
        }
    }
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx_px: f32,
    /// Focal length along y, px.
    pub fy_px: f32,
    /// Principal point x, px.
    pub cx_px: f32,
    /// Principal point y, px.
    pub cy_px: f32,
}

/// One frame of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Which camera.
    pub camera: CameraId,
    /// Sequence number, counting from 0 per camera.
    pub seq: u32,
    /// When the frame was captured.
    pub capture: SimTime,
    /// Width, px.
    pub width: u16,
    /// Height, px.
    pub height: u16,
    /// The camera's intrinsics.
    pub intrinsics: Intrinsics,
    /// `width × height` bytes, row-major.
    pub pixels: Vec<u8>,
}

/// A payload that is not a camera frame.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CameraFrameError {
    /// Shorter than the header.
    #[error("camera frame of {0} bytes is shorter than its 40-byte header")]
    Truncated(usize),
    /// Not `TFCF`.
    #[error("camera frame has magic {0:?}, not \"TFCF\"")]
    BadMagic([u8; 4]),
    /// A version we do not read.
    #[error("camera frame version {0} is not 1")]
    Version(u8),
    /// A camera code other than 0 and 1.
    #[error("camera code {0} is neither 0 (front) nor 1 (down)")]
    Camera(u8),
    /// The pixel bytes do not match width × height.
    #[error("camera frame of {width}×{height} needs {expected} pixel bytes, found {found}")]
    Size {
        /// Width, px.
        width: u16,
        /// Height, px.
        height: u16,
        /// width × height.
        expected: usize,
        /// Bytes after the header.
        found: usize,
    },
}

impl CameraFrame {
    /// The header's size.
    pub const HEADER_LEN: usize = 40;
    /// The header's first bytes.
    pub const MAGIC: [u8; 4] = *b"TFCF";
    /// The version written.
    pub const VERSION: u8 = 1;

    /// The wire form.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(Self::HEADER_LEN + self.pixels.len());
        out.extend_from_slice(&Self::MAGIC);
        out.push(Self::VERSION);
        out.push(self.camera.code());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(&self.seq.to_le_bytes());
        out.extend_from_slice(&self.capture.as_micros().to_le_bytes());
        out.extend_from_slice(&self.width.to_le_bytes());
        out.extend_from_slice(&self.height.to_le_bytes());
        let k = &self.intrinsics;
        for v in [k.fx_px, k.fy_px, k.cx_px, k.cy_px] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.pixels);
        out
    }

    /// Reads the wire form; anything but exactly one whole frame is an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, CameraFrameError> {
        if bytes.len() < Self::HEADER_LEN {
            return Err(CameraFrameError::Truncated(bytes.len()));
        }
        let magic = [bytes[0], bytes[1], bytes[2], bytes[3]];
        if magic != Self::MAGIC {
            return Err(CameraFrameError::BadMagic(magic));
        }
        if bytes[4] != Self::VERSION {
            return Err(CameraFrameError::Version(bytes[4]));
        }
        let camera = CameraId::from_code(bytes[5]).ok_or(CameraFrameError::Camera(bytes[5]))?;
        let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
        let f32_at = |i: usize| f32::from_bits(u32_at(i));
        let capture = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
        let (width, height) = (u16_at(20), u16_at(22));
        let expected = usize::from(width) * usize::from(height);
        let found = bytes.len() - Self::HEADER_LEN;
        if found != expected {
            return Err(CameraFrameError::Size {
                width,
                height,
                expected,
                found,
            });
        }
        Ok(Self {
            camera,
            seq: u32_at(8),
            capture: SimTime::from_micros(capture),
            width,
            height,
            intrinsics: Intrinsics {
                fx_px: f32_at(24),
                fy_px: f32_at(28),
                cx_px: f32_at(32),
                cy_px: f32_at(36),
            },
            pixels: bytes[Self::HEADER_LEN..].to_vec(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample(width: u16, height: u16) -> CameraFrame {
        CameraFrame {
            camera: CameraId::Down,
            seq: 7,
            capture: SimTime::from_micros(33_333),
            width,
            height,
            intrinsics: Intrinsics {
                fx_px: 160.0,
                fy_px: 160.0,
                cx_px: 159.5,
                cy_px: 119.5,
            },
            pixels: (0..usize::from(width) * usize::from(height))
                .map(|i| (i % 251) as u8)
                .collect(),
        }
    }

    #[test]
    fn round_trip_and_layout() {
        let f = sample(320, 240);
        let bytes = f.encode();
        assert_eq!(bytes.len(), 40 + 76_800);
        assert_eq!(&bytes[..6], b"TFCF\x01\x01");
        assert_eq!(&bytes[8..12], &7u32.to_le_bytes());
        assert_eq!(CameraFrame::decode(&bytes).unwrap(), f);
    }

    #[test]
    fn bad_frames_are_errors() {
        let bytes = sample(4, 3).encode();
        assert_eq!(
            CameraFrame::decode(&bytes[..10]),
            Err(CameraFrameError::Truncated(10))
        );
        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(matches!(
            CameraFrame::decode(&b),
            Err(CameraFrameError::BadMagic(_))
        ));
        let mut b = bytes.clone();
        b[4] = 2;
        assert_eq!(CameraFrame::decode(&b), Err(CameraFrameError::Version(2)));
        let mut b = bytes.clone();
        b[5] = 9;
        assert_eq!(CameraFrame::decode(&b), Err(CameraFrameError::Camera(9)));
        let mut b = bytes.clone();
        b.push(0);
        assert!(matches!(
            CameraFrame::decode(&b),
            Err(CameraFrameError::Size { found: 13, .. })
        ));
        assert!(matches!(
            CameraFrame::decode(&bytes[..bytes.len() - 1]),
            Err(CameraFrameError::Size { found: 11, .. })
        ));
    }
}
