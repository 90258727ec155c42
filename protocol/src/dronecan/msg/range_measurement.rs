//! `uavcan.equipment.range_sensor.Measurement` (1050): one reading of a narrow-beam range
//! sensor, such as the vehicle's downward sonar.

use serde::{Deserialize, Serialize};

use super::{CoarseOrientation, DataType, EncodeError, Message, Timestamp};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};
use crate::json_float;

/// `uavcan.equipment.range_sensor.Measurement` (15 bytes, a three-frame transfer).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RangeMeasurement {
    /// When the reading was taken, in the bus time base.
    pub timestamp: Timestamp,
    /// Which sensor of the node.
    pub sensor_id: u8,
    /// Where the beam points.
    pub beam_orientation_in_body_frame: CoarseOrientation,
    /// Beam width, rad.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub field_of_view: f32,
    /// One of the `SENSOR_TYPE_*` values (`uint5`).
    pub sensor_type: u8,
    /// One of the `READING_TYPE_*` values (`uint3`).
    pub reading_type: u8,
    /// Metres; see `reading_type` for what it means.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub range: f32,
}

impl RangeMeasurement {
    /// Unknown sensor type.
    pub const SENSOR_TYPE_UNDEFINED: u8 = 0;
    /// Ultrasonic.
    pub const SENSOR_TYPE_SONAR: u8 = 1;
    /// Laser.
    pub const SENSOR_TYPE_LIDAR: u8 = 2;
    /// Radio.
    pub const SENSOR_TYPE_RADAR: u8 = 3;
    /// The range is unknown.
    pub const READING_TYPE_UNDEFINED: u8 = 0;
    /// `range` holds a valid distance.
    pub const READING_TYPE_VALID_RANGE: u8 = 1;
    /// Closer than the sensor measures; `range` holds its minimum.
    pub const READING_TYPE_TOO_CLOSE: u8 = 2;
    /// Farther than the sensor measures; `range` holds its maximum.
    pub const READING_TYPE_TOO_FAR: u8 = 3;
}

impl DataType for RangeMeasurement {
    const FULL_NAME: &'static str = "uavcan.equipment.range_sensor.Measurement";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.equipment.range_sensor.Measurement\nuavcan.Timestamp timestamp\nsaturated uint8 sensor_id\nuavcan.CoarseOrientation beam_orientation_in_body_frame\nsaturated float16 field_of_view\nsaturated uint5 sensor_type\nsaturated uint3 reading_type\nsaturated float16 range";
    const SIGNATURE: u64 = 0x68FF_FE70_FC77_1952;

    fn encode(&self, w: &mut BitWriter, _top_level: bool) -> Result<(), EncodeError> {
        self.timestamp.encode(w, false)?;
        w.write_uint(u64::from(self.sensor_id), 8);
        self.beam_orientation_in_body_frame.encode(w, false)?;
        w.write_f16(self.field_of_view);
        w.write_uint(u64::from(self.sensor_type), 5);
        w.write_uint(u64::from(self.reading_type), 3);
        w.write_f16(self.range);
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, _top_level: bool) -> Result<Self, DecodeError> {
        Ok(Self {
            timestamp: Timestamp::decode(r, false)?,
            sensor_id: r.read_bits(8, "sensor_id")? as u8,
            beam_orientation_in_body_frame: CoarseOrientation::decode(r, false)?,
            field_of_view: r.read_f16("field_of_view")?,
            sensor_type: r.read_bits(5, "sensor_type")? as u8,
            reading_type: r.read_bits(3, "reading_type")? as u8,
            range: r.read_f16("range")?,
        })
    }
}

impl Message for RangeMeasurement {
    const DEFAULT_ID: u16 = 1050;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_15_bytes() {
        let m = RangeMeasurement {
            timestamp: Timestamp { usec: 42 },
            sensor_id: 1,
            beam_orientation_in_body_frame: CoarseOrientation::pointing_down(),
            field_of_view: 0.5,
            sensor_type: RangeMeasurement::SENSOR_TYPE_SONAR,
            reading_type: RangeMeasurement::READING_TYPE_TOO_FAR,
            range: 4.0,
        };
        let payload = m.to_payload().unwrap();
        assert_eq!(payload.len(), 15);
        assert_eq!(RangeMeasurement::from_payload(&payload).unwrap(), m);
    }
}
