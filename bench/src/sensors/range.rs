//! The simulated downward range sensor: a sonar whose beam is a cone about body +Z, which
//! reads the nearest echo inside the cone: the floor, or the top (or a face) of a box under
//! the vehicle, such as a low wall it climbs over.
//!
//! The cone ([`Beam::Cone`], the default) is sampled by 17 rays: its axis and two rings of
//! eight at half and all of the half-angle `field_of_view_rad / 2`; the reading is the
//! shortest distance any of them travels to the floor (z = 0) or a box face that echoes.
//! Sound reflects off a flat face as light off a mirror: a face met at more than
//! [`MAX_INCIDENCE_RAD`] from its normal (a wall beside the vehicle, met by the cone's edge
//! almost edge-on) sends the ray's sound away, and that ray hears nothing. (Taken as an
//! echo, a side wall 0.45 m away read a constant 1.8 m as the vehicle climbed beside it,
//! and the altitude loop climbed on to 5 m.) Over a level floor
//! and with a tilt below the half-angle, that is the height itself (the ray nearest the
//! vertical), not height / cos tilt: a vehicle that corrects for its tilt reads a little
//! low, as with a real sonar. [`Beam::Axis`] is the ideal case: one ray along body +Z to
//! the floor, boxes ignored.
//!
//! Gaussian noise is added, then the noisy reading is classified: below `min_range_m` reads
//! TOO_CLOSE with `range = min_range_m`, above `max_range_m` (or no echo at all: a beam
//! pointing up) reads TOO_FAR with `range = max_range_m`, otherwise VALID_RANGE.

use nalgebra::{UnitQuaternion, Vector3};
use protocol::SimTime;
use protocol::dronecan::msg::{CoarseOrientation, RangeMeasurement, Timestamp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::{SensorError, non_negative, positive, to_f16};
use crate::camera::World;

/// What the beam sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Beam {
    /// The nearest echo in the cone: the floor, box tops, faces.
    #[default]
    Cone,
    /// One ray along body +Z onto the floor, boxes ignored (the ideal case).
    Axis,
}

/// Rays in each ring of the sampled cone.
const RING_RAYS: usize = 8;

/// The largest angle between a ray and a face's normal at which the face echoes, rad: a
/// face tilted less than this from facing the sonar returns its sound (45°).
pub const MAX_INCIDENCE_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// The range sensor's parameters; defaults are a small ultrasonic module over a lab floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeConfig {
    /// Measurement rate, Hz. Default 50.
    pub rate_hz: f64,
    /// 1σ of the additive Gaussian noise, m. Default 0.01.
    pub noise_sigma_m: f64,
    /// Shortest measurable range, m. Default 0.05.
    pub min_range_m: f64,
    /// Longest measurable range, m. Default 4.0.
    pub max_range_m: f64,
    /// Beam width (the cone's full angle), rad. Default 0.5.
    pub field_of_view_rad: f64,
    /// What the beam sees. Default `cone`.
    pub beam: Beam,
    /// The `sensor_id` field of each message. Default 0.
    pub sensor_id: u8,
}

impl Default for RangeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            noise_sigma_m: 0.01,
            min_range_m: 0.05,
            max_range_m: 4.0,
            field_of_view_rad: 0.5,
            beam: Beam::Cone,
            sensor_id: 0,
        }
    }
}

impl RangeConfig {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), SensorError> {
        positive("rate_hz", self.rate_hz)?;
        non_negative("noise_sigma_m", self.noise_sigma_m)?;
        non_negative("min_range_m", self.min_range_m)?;
        positive("max_range_m", self.max_range_m)?;
        if self.max_range_m <= self.min_range_m {
            return Err(SensorError::Parameter {
                name: "max_range_m",
                requirement: "greater than min_range_m",
                value: self.max_range_m,
            });
        }
        positive("field_of_view_rad", self.field_of_view_rad)?;
        if self.field_of_view_rad >= std::f64::consts::PI {
            return Err(SensorError::Parameter {
                name: "field_of_view_rad",
                requirement: "less than π",
                value: self.field_of_view_rad,
            });
        }
        Ok(())
    }

    /// The true distance the beam reads from `position_m` (world, z down) with the body's
    /// `attitude` (body to world) in `world`; `None` when it meets nothing (pointing up, or
    /// a non-finite input).
    pub fn echo_m(
        &self,
        position_m: Vector3<f64>,
        attitude: &UnitQuaternion<f64>,
        world: &World,
    ) -> Option<f64> {
        let down = |body: Vector3<f64>| attitude * body;
        let floor = |d: Vector3<f64>| (d.z > 1e-9).then(|| -position_m.z / d.z);
        if !position_m.iter().all(|c| c.is_finite()) {
            return None;
        }
        match self.beam {
            Beam::Axis => floor(down(Vector3::z())),
            Beam::Cone => {
                let half = self.field_of_view_rad / 2.0;
                let rays = std::iter::once(Vector3::z()).chain(
                    [half / 2.0, half].into_iter().flat_map(|angle| {
                        (0..RING_RAYS).map(move |k| {
                            let azimuth = k as f64 * std::f64::consts::TAU / RING_RAYS as f64;
                            Vector3::new(
                                angle.sin() * azimuth.cos(),
                                angle.sin() * azimuth.sin(),
                                angle.cos(),
                            )
                        })
                    }),
                );
                // |d · n| for a face of normal axis k is |d_k|: the cosine of the incidence.
                let echoes =
                    |d: &Vector3<f64>, axis: usize| d[axis].abs() >= MAX_INCIDENCE_RAD.cos();
                rays.map(down)
                    .filter_map(|d| {
                        let face = world.first_face(position_m, d);
                        match (floor(d), face) {
                            (Some(f), Some((b, axis))) if b < f => echoes(&d, axis).then_some(b),
                            (Some(f), _) => echoes(&d, 2).then_some(f),
                            (None, Some((b, axis))) => echoes(&d, axis).then_some(b),
                            (None, None) => None,
                        }
                    })
                    .filter(|t| *t >= 0.0)
                    .min_by(f64::total_cmp)
            }
        }
    }
}

/// The simulated range sensor: its configuration and noise generator.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeSensor {
    config: RangeConfig,
    rng: ChaCha8Rng,
}

impl RangeSensor {
    /// A validated sensor whose noise comes from `seed`.
    pub fn new(config: RangeConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        Ok(Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RangeConfig {
        &self.config
    }

    /// One reading at `t` from `position_m` (world, z down) with the body's `attitude` in
    /// `world` ([`RangeConfig::echo_m`]). One noise draw is taken per call in every case, so
    /// the stream stays aligned whatever the geometry.
    pub fn measure(
        &mut self,
        t: SimTime,
        position_m: Vector3<f64>,
        attitude: &UnitQuaternion<f64>,
        world: &World,
    ) -> RangeMeasurement {
        let echo_m = self.config.echo_m(position_m, attitude, world);
        self.reading(t, echo_m)
    }

    /// The reading at `t` of a true distance `echo_m` (`None`: no echo).
    fn reading(&mut self, t: SimTime, echo_m: Option<f64>) -> RangeMeasurement {
        let c = self.config;
        let noise_m = c.noise_sigma_m * self.rng.sample::<f64, _>(StandardNormal);
        let reading_m = echo_m.map_or(f64::NAN, |e| e + noise_m);
        let (reading_type, range_m) = if !reading_m.is_finite() || reading_m > c.max_range_m {
            (RangeMeasurement::READING_TYPE_TOO_FAR, c.max_range_m)
        } else if reading_m < c.min_range_m {
            (RangeMeasurement::READING_TYPE_TOO_CLOSE, c.min_range_m)
        } else {
            (RangeMeasurement::READING_TYPE_VALID_RANGE, reading_m)
        };
        RangeMeasurement {
            timestamp: Timestamp {
                usec: t.as_micros(),
            },
            sensor_id: c.sensor_id,
            beam_orientation_in_body_frame: CoarseOrientation::pointing_down(),
            field_of_view: to_f16(c.field_of_view_rad),
            sensor_type: RangeMeasurement::SENSOR_TYPE_SONAR,
            reading_type,
            range: to_f16(range_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::AxisBox;

    fn quiet(beam: Beam) -> RangeSensor {
        let config = RangeConfig {
            noise_sigma_m: 0.0,
            beam,
            ..RangeConfig::default()
        };
        RangeSensor::new(config, 0).unwrap()
    }

    /// At `altitude_m` over the origin, rolled and pitched.
    fn at(altitude_m: f64, roll_rad: f64, pitch_rad: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (
            Vector3::new(0.0, 0.0, -altitude_m),
            UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, 0.3),
        )
    }

    fn read(s: &mut RangeSensor, altitude_m: f64, roll: f64, pitch: f64) -> RangeMeasurement {
        let (p, q) = at(altitude_m, roll, pitch);
        s.measure(SimTime::ZERO, p, &q, &World::open_floor())
    }

    #[test]
    fn level_at_one_metre_reads_one_metre() {
        let mut s = RangeSensor::new(RangeConfig::default(), 1).unwrap();
        let (p, q) = at(1.0, 0.0, 0.0);
        let m = s.measure(SimTime::from_micros(20_000), p, &q, &World::open_floor());
        assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_VALID_RANGE);
        assert!((m.range - 1.0).abs() < 0.05, "{}", m.range);
        assert_eq!(m.timestamp.usec, 20_000);
        assert_eq!(m.sensor_type, RangeMeasurement::SENSOR_TYPE_SONAR);
        assert_eq!(
            m.beam_orientation_in_body_frame,
            CoarseOrientation::pointing_down()
        );
        assert_eq!(m.field_of_view, 0.5);
        assert_eq!(m.sensor_id, 0);
        for beam in [Beam::Cone, Beam::Axis] {
            assert_eq!(read(&mut quiet(beam), 1.0, 0.0, 0.0).range, 1.0);
        }
    }

    #[test]
    fn tilt_lengthens_the_axis_but_not_the_cone_within_its_half_angle() {
        let tilt = 20f64.to_radians();
        for (roll, pitch) in [(tilt, 0.0), (0.0, tilt), (-tilt, 0.0)] {
            let axis = read(&mut quiet(Beam::Axis), 1.0, roll, pitch);
            assert_eq!(
                axis.reading_type,
                RangeMeasurement::READING_TYPE_VALID_RANGE
            );
            assert_eq!(axis.range, to_f16(1.0 / tilt.cos()));
            // 20° is beyond the ring at 7.2° but within the 14.3° one's reach of the
            // vertical: the nearest ray is 20° − 14.3° (or less) off it.
            let cone = read(&mut quiet(Beam::Cone), 1.0, roll, pitch);
            let nearest = (tilt - 0.25).cos().recip();
            assert!(f64::from(cone.range) <= nearest + 2e-3, "{}", cone.range);
            assert!(cone.range < axis.range);
        }
    }

    #[test]
    fn the_cone_sees_a_box_top_under_the_vehicle() {
        // A low wall 0.6 m tall across the way, its near face at x = 1.
        let world = World {
            boxes: vec![AxisBox::new([1.0, -2.0, -0.6], [1.3, 2.0, 0.0])],
            ..World::default()
        };
        let level = UnitQuaternion::identity();
        let mut cone = quiet(Beam::Cone);
        let over = |x: f64| Vector3::new(x, 0.0, -1.5);
        let reading = |s: &mut RangeSensor, x| {
            f64::from(s.measure(SimTime::ZERO, over(x), &level, &world).range)
        };
        assert!((reading(&mut cone, 1.15) - 0.9).abs() < 2e-3);
        // Before the wall, the cone's edge (0.25 rad reaches 0.23 m ahead at the top's
        // depth) already meets its top; its near face, met edge-on, does not echo.
        assert!((reading(&mut cone, 0.85) - 0.9 / 0.25f64.cos()).abs() < 3e-3);
        assert!((reading(&mut cone, 0.7) - 1.5).abs() < 2e-3);
        assert!(
            (reading(&mut cone, 0.0) - 1.5).abs() < 2e-3,
            "far from it: the floor"
        );
        let mut axis = quiet(Beam::Axis);
        assert!(
            (reading(&mut axis, 1.15) - 1.5).abs() < 2e-3,
            "the ideal beam sees the floor"
        );
    }

    #[test]
    fn a_wall_beside_the_vehicle_met_edge_on_does_not_echo() {
        // A side wall 0.45 m to the right, 3 m tall; the vehicle climbs beside it.
        let world = World {
            boxes: vec![AxisBox::new([-5.0, 0.45, -3.0], [5.0, 0.65, 0.0])],
            ..World::default()
        };
        let level = UnitQuaternion::identity();
        let mut cone = quiet(Beam::Cone);
        for altitude_m in [1.0, 1.8, 2.5] {
            let p = Vector3::new(0.0, 0.0, -altitude_m);
            let m = cone.measure(SimTime::ZERO, p, &level, &world);
            assert!(
                (f64::from(m.range) - altitude_m).abs() < 3e-3,
                "{altitude_m}: {}",
                m.range
            );
        }
        // Above it, the wall's top echoes.
        let over = Vector3::new(0.0, 0.55, -3.5);
        let m = cone.measure(SimTime::ZERO, over, &level, &world);
        assert!((f64::from(m.range) - 0.5).abs() < 3e-3, "{}", m.range);
    }

    #[test]
    fn out_of_range_and_too_close() {
        for beam in [Beam::Cone, Beam::Axis] {
            let mut s = quiet(beam);
            let far = read(&mut s, 5.0, 0.0, 0.0);
            assert_eq!(far.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
            assert_eq!(far.range, 4.0);
            // 3 m at 60° roll is a 6 m beam on the axis, 4.3 m at the cone's edge.
            let slant = read(&mut s, 3.0, 60f64.to_radians(), 0.0);
            assert_eq!(slant.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
            for tilt in [
                100f64.to_radians(),
                120f64.to_radians(),
                std::f64::consts::PI,
            ] {
                let m = read(&mut s, 1.0, 0.0, tilt);
                assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
                assert_eq!(m.range, 4.0);
            }
            let nan = read(&mut s, f64::NAN, 0.0, 0.0);
            assert_eq!(nan.reading_type, RangeMeasurement::READING_TYPE_TOO_FAR);
            for altitude_m in [0.02, 0.0] {
                let m = read(&mut s, altitude_m, 0.0, 0.0);
                assert_eq!(m.reading_type, RangeMeasurement::READING_TYPE_TOO_CLOSE);
                assert_eq!(m.range, to_f16(0.05));
            }
        }
    }

    #[test]
    fn same_seed_same_readings() {
        let run = |seed| {
            let mut s = RangeSensor::new(RangeConfig::default(), seed).unwrap();
            (0..100u64)
                .map(|k| {
                    let (p, q) = at(1.5, 0.1, -0.05);
                    s.measure(
                        SimTime::from_micros(k * 20_000),
                        p,
                        &q,
                        &World::open_floor(),
                    )
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn noise_has_the_configured_sigma() {
        let config = RangeConfig::default();
        let mut s = RangeSensor::new(config, 9).unwrap();
        let errors: Vec<f64> = (0..20_000)
            .map(|_| f64::from(read(&mut s, 2.0, 0.0, 0.0).range) - 2.0)
            .collect();
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let sigma = config.noise_sigma_m;
        assert!(mean.abs() < 0.05 * sigma, "mean {mean}");
        assert!((std / sigma - 1.0).abs() < 0.05, "std {std}");
    }

    #[test]
    fn validate_names_the_bad_field() {
        let bad = RangeConfig {
            max_range_m: 0.01,
            ..RangeConfig::default()
        };
        assert!(matches!(
            RangeSensor::new(bad, 0),
            Err(SensorError::Parameter {
                name: "max_range_m",
                ..
            })
        ));
        let bad = RangeConfig {
            noise_sigma_m: f64::NAN,
            ..RangeConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("noise_sigma_m")
        );
        let wide = RangeConfig {
            field_of_view_rad: 3.5,
            ..RangeConfig::default()
        };
        assert!(
            wide.validate()
                .unwrap_err()
                .to_string()
                .contains("less than π")
        );
        assert_eq!(RangeConfig::default().validate(), Ok(()));
    }
}
