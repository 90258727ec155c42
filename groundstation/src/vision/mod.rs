//! The vision math of section II (eq. 1–26), pure: inputs are tracked points and their
//! flow vectors, no images, no clock. A frame goes through it as
//!
//! 1. [`outliers::select_inliers`]: derotate each point's flow with eq. 3, drop the points
//!    too far from the spatial mean (eq. 13–14) and give the measurement covariance of
//!    eq. 12 and the rotation constants of eq. 4 ([`rotation`]) over the inliers;
//! 2. [`kalman::FlowKalman`]: fuse the inliers' mean flow with the gyro (eq. 8–11),
//!    giving the derotated mean flow Ṽ_OF and the body rates W;
//! 3. [`egomotion::fit_similarity`]: the three translational flow components (eq. 15);
//! 4. forward camera, instead of 1–3 once each point is derotated with eq. 3:
//!    [`ttc::estimate_ttc`] (the translational flow, the focus of expansion and the
//!    inverse time-to-contact η on the mesh's dominant surface, eq. 16–19), the obstacle
//!    alarm S_o ([`ttc::ObstacleAlarm`], eq. 20), the weighted moving average of the
//!    lateral and vertical flows ([`wma`], eq. 21–22), taken at the manoeuvre's average
//!    speed ([`speed_compensation`], a departure), and the avoidance alarms S1–S4
//!    ([`alarms`], eq. 23–26); beside them, the way ahead during a slide or a climb from
//!    each point's parallax ([`passage`], a departure).
//!
//! Frames. Every function uses the camera frame of eq. 1–3: image coordinates (x, y) in
//! pixels relative to the principal point, the optical axis z, flows in px/s and body
//! rates (ω_x, ω_y, ω_z) about those same camera axes, rad/s. The downward camera's (X_d,
//! Y_d) map to (x, y) directly; the forward camera's (Y_f, Z_f) of eq. 16–18 map to (x, y)
//! in that order, with its optical axis X_f as z. Rotating the IMU's body rates into a
//! camera's axes is the caller's job.

pub mod alarms;
pub mod egomotion;
pub mod flow;
pub mod focus;
pub mod kalman;
pub mod outliers;
pub mod passage;
pub mod path;
pub mod pipeline;
pub mod rim;
pub mod rotation;
pub mod sidestep;
pub mod speed_compensation;
pub mod surfaces;
pub mod texture;
pub mod trailing;
pub mod ttc;
pub mod wma;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// One tracked point: where it is and how fast it moves in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowSample {
    /// (x, y), px from the principal point.
    pub position_px: Vector2<f64>,
    /// (OF_x, OF_y), px/s.
    pub flow_px_s: Vector2<f64>,
}

impl FlowSample {
    /// A point at `position_px` moving at `flow_px_s`.
    pub fn new(position_px: [f64; 2], flow_px_s: [f64; 2]) -> Self {
        Self {
            position_px: Vector2::from(position_px),
            flow_px_s: Vector2::from(flow_px_s),
        }
    }

    fn is_finite(&self) -> bool {
        self.position_px
            .iter()
            .chain(self.flow_px_s.iter())
            .all(|v| v.is_finite())
    }
}

/// Why a set of points gives no answer.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum InputError {
    /// A NaN or infinite coordinate, flow, rate or focal length.
    #[error("a point, flow, rate or focal length is NaN or infinite")]
    NonFinite,
    /// The focal length is not positive.
    #[error("the focal length must be positive, not {focal_px} px")]
    FocalLength {
        /// What it was.
        focal_px: f64,
    },
    /// Too few points for the estimate.
    #[error("{got} points, at least {needed} needed")]
    TooFewPoints {
        /// How many there were.
        got: usize,
        /// How many the estimate needs.
        needed: usize,
    },
    /// The points all lie at one place: no scale or divergence can be fitted.
    #[error("the points coincide: no spread to fit a divergence on")]
    CoincidentPoints,
}

/// Why a sample fed to an alarm or an average was not taken; nothing changes.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum SampleError {
    /// A NaN or infinite value or time.
    #[error("the sample or its time is NaN or infinite")]
    NonFinite,
    /// The sample is not after the previous one.
    #[error("sample at {t_s} s is not after the previous one at {previous_s} s")]
    TimeNotIncreasing {
        /// This sample's time, s.
        t_s: f64,
        /// The previous sample's time, s.
        previous_s: f64,
    },
}

/// Checks that there are `needed` samples, all finite.
fn check_samples(samples: &[FlowSample], needed: usize) -> Result<(), InputError> {
    if samples.len() < needed {
        return Err(InputError::TooFewPoints {
            got: samples.len(),
            needed,
        });
    }
    if samples.iter().all(FlowSample::is_finite) {
        Ok(())
    } else {
        Err(InputError::NonFinite)
    }
}

/// A speed over the floor from `cam_d`'s flow along one axis, eq. 5–6 solved for it:
/// V = −flow Z / f, with Z the altitude; `None` without a positive altitude and focal length.
pub fn ground_speed_m_s(
    flow_px_s: f64,
    altitude_m: Option<f64>,
    focal_px: Option<f64>,
) -> Option<f64> {
    let altitude = altitude_m.filter(|a| *a > 0.0)?;
    let focal = focal_px.filter(|f| *f > 0.0)?;
    Some(-flow_px_s * altitude / focal)
}

/// The median of values, at least one and none NaN (the mean of the middle two for an
/// even count; infinite values sort last).
pub(crate) fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len().is_multiple_of(2) {
        (values[mid - 1] + values[mid]) / 2.0
    } else {
        values[mid]
    }
}

/// Each side's `n`-th least distance across (1: the least), m; `None` for a side with fewer
/// (a few bad tracks are not a surface): the room either side ([`passage`], [`sidestep`]).
pub(crate) fn nth_least_by_side(across_m_by_side: [Vec<f64>; 2], n: usize) -> [Option<f64>; 2] {
    across_m_by_side.map(|mut across_m| {
        (n >= 1 && across_m.len() >= n)
            .then(|| *across_m.select_nth_unstable_by(n - 1, f64::total_cmp).1)
    })
}

fn check_focal(focal_px: f64) -> Result<(), InputError> {
    if !focal_px.is_finite() {
        Err(InputError::NonFinite)
    } else if focal_px > 0.0 {
        Ok(())
    } else {
        Err(InputError::FocalLength { focal_px })
    }
}

/// A parameter the vision cannot work with; names the field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A value that must be greater than zero (and finite) is not.
    #[error("{section}.{field} must be a positive number, not {value}")]
    NotPositive {
        /// The TOML section, e.g. `vision.kalman`.
        section: &'static str,
        /// The field.
        field: &'static str,
        /// What it was set to.
        value: f64,
    },
    /// A window side that must be odd is even.
    #[error("{section}.{field} must be odd, not {value}")]
    NotOdd {
        /// The TOML section.
        section: &'static str,
        /// The field.
        field: &'static str,
        /// What it was set to.
        value: i64,
    },
    /// A value outside the range the math assumes.
    #[error("{section}.{field} must be between {min} and {max}, not {value}")]
    OutOfRange {
        /// The TOML section.
        section: &'static str,
        /// The field.
        field: &'static str,
        /// What it was set to.
        value: f64,
        /// The smallest accepted value.
        min: f64,
        /// The largest accepted value.
        max: f64,
    },
}

/// `value` positive and finite, or [`ConfigError::NotPositive`] naming `section.field`.
pub(crate) fn positive(
    section: &'static str,
    field: &'static str,
    value: f64,
) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::NotPositive {
            section,
            field,
            value,
        })
    }
}

fn within(
    section: &'static str,
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), ConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            section,
            field,
            value,
            min,
            max,
        })
    }
}

/// Counts are checked as reals so that the error has one shape.
fn at_least(
    section: &'static str,
    field: &'static str,
    value: usize,
    min: usize,
) -> Result<(), ConfigError> {
    within(section, field, value as f64, min as f64, f64::INFINITY)
}

/// The `[vision]` section: every stage's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// `[vision.down]`, `cam_d`'s tracker (section II-A): its fields replace those of
    /// [`flow::FlowConfig::default`].
    pub down: flow::FlowConfig,
    /// `[vision.front]`, `cam_f`'s tracker: its fields replace those of
    /// [`flow::FlowConfig::front`] (a field left out keeps the mesh's value, not the corners').
    #[serde(deserialize_with = "flow::FlowConfig::deserialize_front")]
    pub front: flow::FlowConfig,
    /// `[vision.outliers]`, eq. 12–14.
    pub outliers: outliers::OutlierConfig,
    /// `[vision.kalman]`, eq. 8–11.
    pub kalman: kalman::KalmanConfig,
    /// `[vision.ttc]`, eq. 16–19.
    pub ttc: ttc::TtcConfig,
    /// `[vision.obstacle]`, eq. 20.
    pub obstacle: ttc::ObstacleAlarmConfig,
    /// `[vision.wma]`, eq. 21–22.
    pub wma: wma::WmaConfig,
    /// `[vision.avoidance]`, eq. 23–26.
    pub avoidance: alarms::AvoidanceConfig,
    /// `[vision.path]`, η of what lies in the vehicle's path ([`path`]).
    pub path: path::PathConfig,
    /// `[vision.passage]`, the way ahead during a slide or a climb ([`passage`]).
    pub passage: passage::PassageConfig,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            down: flow::FlowConfig::default(),
            front: flow::FlowConfig::front(),
            outliers: Default::default(),
            kalman: Default::default(),
            ttc: Default::default(),
            obstacle: Default::default(),
            wma: Default::default(),
            avoidance: Default::default(),
            path: Default::default(),
            passage: Default::default(),
        }
    }
}

impl VisionConfig {
    /// Checks every section; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.down.validate("vision.down")?;
        self.front.validate("vision.front")?;
        self.outliers.validate()?;
        self.kalman.validate()?;
        self.ttc.validate()?;
        self.obstacle.validate()?;
        self.wma.validate()?;
        self.avoidance.validate()?;
        self.path.validate()?;
        self.passage.validate()
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! A seeded Gaussian source for the tests (no dependency for it), and `cam_f`'s mesh
    //! flying ahead.

    use super::FlowSample;

    /// [`ahead_mesh`]'s focal length, px.
    pub const FRONT_FOCAL_PX: f64 = 160.0;
    /// [`ahead_mesh`]'s forward speed, m/s.
    pub const FRONT_SPEED_M_S: f64 = 0.4;

    /// [`front_mesh`] flying ahead at [`FRONT_SPEED_M_S`], 1 m above the floor, a far wall
    /// `far_m` ahead, and a pillar or box `pillar_m` ahead spanning `pillar_y_m` across
    /// (right positive).
    pub fn ahead_mesh(far_m: f64, pillar_m: f64, pillar_y_m: [f64; 2]) -> Vec<FlowSample> {
        front_mesh(|x, y| {
            // The floor 1 m below (image y > 0 is down).
            let floor_m = if y > 0.0 {
                FRONT_FOCAL_PX / y
            } else {
                f64::INFINITY
            };
            let across_at_pillar = x * pillar_m / FRONT_FOCAL_PX;
            let pillar = if (pillar_y_m[0]..=pillar_y_m[1]).contains(&across_at_pillar) {
                pillar_m
            } else {
                f64::INFINITY
            };
            let rate = FRONT_SPEED_M_S / far_m.min(floor_m).min(pillar);
            [x * rate, y * rate]
        })
    }

    /// splitmix64 and Box–Muller: deterministic across platforms.
    pub struct Noise {
        state: u64,
    }

    impl Noise {
        pub fn new(seed: u64) -> Self {
            Self { state: seed }
        }

        /// Uniform in (0, 1].
        fn uniform(&mut self) -> f64 {
            self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            ((z >> 11) as f64 + 1.0) / (1u64 << 53) as f64
        }

        /// Normal with standard deviation `std`.
        pub fn gauss(&mut self, std: f64) -> f64 {
            let (u1, u2) = (self.uniform(), self.uniform());
            std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    /// `cam_f`'s mesh as the pipeline tracks it at 320 × 240 px (12 × 9 points over ±96 ×
    /// ±36 px from the principal point), each point's flow `flow_px_s(x, y)`.
    pub fn front_mesh(flow_px_s: impl Fn(f64, f64) -> [f64; 2]) -> Vec<super::FlowSample> {
        let mut samples = Vec::with_capacity(12 * 9);
        for row in 0..9 {
            for col in 0..12 {
                let x = -96.0 + 192.0 * f64::from(col) / 11.0;
                let y = -36.0 + 72.0 * f64::from(row) / 8.0;
                samples.push(super::FlowSample::new([x, y], flow_px_s(x, y)));
            }
        }
        samples
    }

    /// A `cols × rows` mesh with `step_px` spacing centred on `centre_px`.
    pub fn grid(cols: usize, rows: usize, step_px: f64, centre_px: [f64; 2]) -> Vec<[f64; 2]> {
        let mut points = Vec::with_capacity(cols * rows);
        for r in 0..rows {
            for c in 0..cols {
                points.push([
                    centre_px[0] + (c as f64 - (cols as f64 - 1.0) / 2.0) * step_px,
                    centre_px[1] + (r as f64 - (rows as f64 - 1.0) / 2.0) * step_px,
                ]);
            }
        }
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_round_trip_through_toml() {
        let config = VisionConfig::default();
        config.validate().unwrap();
        let text = toml::to_string(&config).unwrap();
        assert_eq!(toml::from_str::<VisionConfig>(&text).unwrap(), config);
        assert_eq!(toml::from_str::<VisionConfig>("").unwrap(), config);
    }

    #[test]
    fn a_bad_field_is_named() {
        let mut config = VisionConfig::default();
        config.kalman.gyro_noise_rad_s = -1.0;
        let message = config.validate().unwrap_err().to_string();
        assert!(
            message.contains("vision.kalman.gyro_noise_rad_s"),
            "{message}"
        );
    }
}
