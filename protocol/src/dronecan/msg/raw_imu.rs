//! `uavcan.equipment.ahrs.RawIMU` (1003): gyro and accelerometer samples in the body frame
//! (X forward, Y right, Z down), with the sample's timestamp.

use serde::{Deserialize, Serialize};

use super::{
    DataType, EncodeError, Message, Timestamp, check_capacity, decode_prefixed_array,
    decode_tail_array, length_prefix_bits,
};
use crate::dronecan::bits::{BitReader, BitWriter, DecodeError};
use crate::json_float;

/// `uavcan.equipment.ahrs.RawIMU` (47 bytes without covariance: a seven-frame transfer).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RawImu {
    /// When the sample was taken, in the bus time base.
    pub timestamp: Timestamp,
    /// Seconds covered by the integrals; ≤ 0 when they are not available.
    #[serde(with = "json_float::scalar")]
    #[schemars(schema_with = "json_float::scalar::schema")]
    pub integration_interval: f32,
    /// Latest angular rate about X, Y, Z, rad/s (float16).
    #[serde(with = "json_float::seq")]
    #[schemars(schema_with = "json_float::seq::schema")]
    pub rate_gyro_latest: [f32; 3],
    /// Angle integrated over the interval, rad.
    #[serde(with = "json_float::seq")]
    #[schemars(schema_with = "json_float::seq::schema")]
    pub rate_gyro_integral: [f32; 3],
    /// Latest specific force along X, Y, Z, m/s² (float16).
    #[serde(with = "json_float::seq")]
    #[schemars(schema_with = "json_float::seq::schema")]
    pub accelerometer_latest: [f32; 3],
    /// Velocity change integrated over the interval, m/s.
    #[serde(with = "json_float::seq")]
    #[schemars(schema_with = "json_float::seq::schema")]
    pub accelerometer_integral: [f32; 3],
    /// Covariance diagonal or matrix, up to 36 float16 values.
    #[serde(with = "json_float::seq")]
    #[schemars(schema_with = "json_float::seq::schema")]
    pub covariance: Vec<f32>,
}

impl RawImu {
    /// The most covariance values.
    pub const COVARIANCE_CAPACITY: usize = 36;
}

impl DataType for RawImu {
    const FULL_NAME: &'static str = "uavcan.equipment.ahrs.RawIMU";
    const NORMALIZED_DEFINITION: &'static str = "uavcan.equipment.ahrs.RawIMU\nuavcan.Timestamp timestamp\nsaturated float32 integration_interval\nsaturated float16[3] rate_gyro_latest\nsaturated float32[3] rate_gyro_integral\nsaturated float16[3] accelerometer_latest\nsaturated float32[3] accelerometer_integral\nsaturated float16[<=36] covariance";
    const SIGNATURE: u64 = 0x8280_632C_40E5_74B5;

    fn encode(&self, w: &mut BitWriter, top_level: bool) -> Result<(), EncodeError> {
        check_capacity(
            "covariance",
            self.covariance.len(),
            Self::COVARIANCE_CAPACITY,
        )?;
        self.timestamp.encode(w, false)?;
        w.write_f32(self.integration_interval);
        self.rate_gyro_latest.iter().for_each(|&v| w.write_f16(v));
        self.rate_gyro_integral.iter().for_each(|&v| w.write_f32(v));
        self.accelerometer_latest
            .iter()
            .for_each(|&v| w.write_f16(v));
        self.accelerometer_integral
            .iter()
            .for_each(|&v| w.write_f32(v));
        if !top_level {
            w.write_uint(
                self.covariance.len() as u64,
                length_prefix_bits(Self::COVARIANCE_CAPACITY),
            );
        }
        self.covariance.iter().for_each(|&v| w.write_f16(v));
        Ok(())
    }

    fn decode(r: &mut BitReader<'_>, top_level: bool) -> Result<Self, DecodeError> {
        let timestamp = Timestamp::decode(r, false)?;
        let integration_interval = r.read_f32("integration_interval")?;
        let triple = |r: &mut BitReader<'_>, f16: bool, field| -> Result<[f32; 3], DecodeError> {
            let mut out = [0f32; 3];
            for v in &mut out {
                *v = if f16 {
                    r.read_f16(field)?
                } else {
                    r.read_f32(field)?
                };
            }
            Ok(out)
        };
        let rate_gyro_latest = triple(r, true, "rate_gyro_latest")?;
        let rate_gyro_integral = triple(r, false, "rate_gyro_integral")?;
        let accelerometer_latest = triple(r, true, "accelerometer_latest")?;
        let accelerometer_integral = triple(r, false, "accelerometer_integral")?;
        let read = |r: &mut BitReader<'_>| r.read_f16("covariance");
        let covariance = if top_level {
            decode_tail_array(r, "covariance", 16, Self::COVARIANCE_CAPACITY, read)?
        } else {
            decode_prefixed_array(r, "covariance", Self::COVARIANCE_CAPACITY, read)?
        };
        Ok(Self {
            timestamp,
            integration_interval,
            rate_gyro_latest,
            rate_gyro_integral,
            accelerometer_latest,
            accelerometer_integral,
            covariance,
        })
    }
}

impl Message for RawImu {
    const DEFAULT_ID: u16 = 1003;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RawImu {
        RawImu {
            timestamp: Timestamp { usec: 1_234_567 },
            integration_interval: 0.002,
            rate_gyro_latest: [0.5, -0.25, 0.125],
            rate_gyro_integral: [0.001, -0.0005, 0.00025],
            accelerometer_latest: [0.0, 0.5, -9.8125],
            accelerometer_integral: [0.0, 0.001, -0.0196],
            covariance: vec![],
        }
    }

    #[test]
    fn round_trip_without_covariance_is_47_bytes() {
        let m = sample();
        let payload = m.to_payload().unwrap();
        assert_eq!(payload.len(), 47);
        assert_eq!(RawImu::from_payload(&payload).unwrap(), m);
    }

    #[test]
    fn covariance_is_a_tail_array() {
        let mut m = sample();
        m.covariance = vec![0.01; 36];
        let payload = m.to_payload().unwrap();
        assert_eq!(payload.len(), 47 + 72);
        let back = RawImu::from_payload(&payload).unwrap();
        assert_eq!(back.covariance.len(), 36);
        // One byte short of a whole item is not an item, but a truncated payload is an error.
        assert!(RawImu::from_payload(&payload[..20]).is_err());
    }
}
