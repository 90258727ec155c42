//! The bench's camera renderer: pure logic that draws the mono8 image `cam_f` or `cam_d`
//! would see from a pose of the vehicle, one ray per pixel.
//!
//! - [`world`]: the scene (textured floor, optional ceiling, axis-aligned boxes) from a
//!   scenario's TOML, and its ground-truth distances.
//! - [`texture`]: the seeded procedural texture every surface wears.
//! - [`texels`]: the textures sampled on mip-mapped grids, kept between frames.
//! - `footprint`: a pixel's footprint on a slanted face, read as taps along its long axis.
//! - [`pinhole`]: the camera model, its intrinsics and the two mounts of the paper's Fig. 1.
//! - [`raycast`]: rays against the world, the image (a [`Renderer`] per camera) and the
//!   optical axis's depth.
//! - [`sensor`]: the sensor's exposure gain and Gaussian noise on the rendered image.
//! - [`vector_unit`]: the vector instructions the renderer's and the sensor's loops run on.
//! - [`rig`]: both cameras on the simulation's schedule, with the truth of each capture.
//!
//! Nothing here reads a clock or allocates per pixel; the same inputs give the same image
//! byte for byte, whatever a renderer has kept from earlier frames.

mod footprint;
pub mod pinhole;
pub mod raycast;
pub mod rig;
pub mod sensor;
pub mod texels;
pub mod texture;
pub mod vector_unit;
pub mod world;

pub use pinhole::CameraModel;
pub use raycast::{Hit, Renderer, Surface, cast_ray, depth_along_axis, render};
pub use rig::{CameraRig, CamerasConfig, Capture};
pub use sensor::RenderConfig;
pub use texture::Texture;
pub use world::{AxisBox, World};

use thiserror::Error;

/// A camera, world or render configuration that fails validation, or a bad buffer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CameraError {
    /// A parameter is out of its range; `field` is its path, e.g. `boxes[2].max_m[0]`.
    #[error("{field} must be {requirement}, not {value}")]
    Parameter {
        /// The field's path.
        field: String,
        /// What it must be.
        requirement: &'static str,
        /// What it was.
        value: f64,
    },
    /// The pixel buffer does not hold width × height bytes.
    #[error("a {width}×{height} image needs {expected} bytes, the buffer has {found}")]
    BufferSize {
        /// Width, px.
        width: u16,
        /// Height, px.
        height: u16,
        /// width × height.
        expected: usize,
        /// The buffer's length.
        found: usize,
    },
    /// The thread a camera renders on could not start, or has ended.
    #[error("a camera's render thread: {0}")]
    Thread(String),
}

/// Checks that `value` is finite and strictly positive.
fn positive(field: &str, value: f64) -> Result<(), CameraError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CameraError::Parameter {
            field: field.to_owned(),
            requirement: "positive and finite",
            value,
        })
    }
}

/// Checks that `value` is finite and not negative.
fn non_negative(field: &str, value: f64) -> Result<(), CameraError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(CameraError::Parameter {
            field: field.to_owned(),
            requirement: "zero or more and finite",
            value,
        })
    }
}

/// A 64-bit mix of `a` and `b` (a SplitMix64 finaliser): seeds for surfaces and noise.
fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
