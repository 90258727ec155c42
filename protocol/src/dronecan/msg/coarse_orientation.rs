//! `uavcan.CoarseOrientation`: a 3D orientation as fixed-axis roll, pitch and yaw in steps of
//! π/12 rad (15°).

use serde::{Deserialize, Serialize};

use super::{DataType, EncodeError};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};

/// `uavcan.CoarseOrientation` (nested type, 16 bits).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct CoarseOrientation {
    /// Roll, pitch, yaw as multiples of π/12 rad, each `int5` (−16 to 15).
    pub fixed_axis_roll_pitch_yaw: [i8; 3],
    /// False when the orientation is not defined.
    pub orientation_defined: bool,
}

impl CoarseOrientation {
    /// Radians to the coarse representation: 12 / π.
    pub const ANGLE_MULTIPLIER: f32 = 12.0 / std::f32::consts::PI;

    /// The orientation of a sensor whose beam points along the body's +Z (down) axis:
    /// pitch −90° rotates body +X onto +Z.
    pub fn pointing_down() -> Self {
        Self {
            fixed_axis_roll_pitch_yaw: [0, -6, 0],
            orientation_defined: true,
        }
    }
}

impl DataType for CoarseOrientation {
    const FULL_NAME: &'static str = "uavcan.CoarseOrientation";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.CoarseOrientation\nsaturated int5[3] fixed_axis_roll_pitch_yaw\nsaturated bool orientation_defined";
    const SIGNATURE: u64 = 0x271B_A10B_0DAC_9E52;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        for axis in self.fixed_axis_roll_pitch_yaw {
            w.write_int(i64::from(axis), 5);
        }
        w.write_bool(self.orientation_defined);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        let mut axes = [0i8; 3];
        for axis in &mut axes {
            *axis = r.read_int(5, "fixed_axis_roll_pitch_yaw")? as i8;
        }
        Ok(Self {
            fixed_axis_roll_pitch_yaw: axes,
            orientation_defined: r.read_bool("orientation_defined")?,
        })
    }
}
