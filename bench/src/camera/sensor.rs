//! The sensor between the ideal image and the frame: exposure gain, then Gaussian noise,
//! rounded and saturated to grey levels.
//!
//! The noise is the photon-transfer model of a CMOS sensor: at a level of S grey levels
//! (after the exposure gain) its variance is K·S + (K·σ_read)² + σ_extra², shot noise, read
//! noise and any extra noise of a study, where K = 255·g / μ_sat grey levels per electron
//! maps the saturation capacity μ_sat to full scale at the analog gain g. Defaults: the
//! Sony IMX255 global-shutter sensor as a camera maker gives it (Matrix Vision
//! mvBlueFOX3 manual, IMX255: SNR 40.3 dB, dynamic range 71.3 dB, so μ_sat = 10^4.03 ≈
//! 10 700 e⁻ and σ_read = μ_sat / 10^(71.3/20) ≈ 2.9 e⁻), at an analog gain of 4 (12 dB),
//! as for short exposures under indoor light: 3.5 grey levels at mid-grey, 4.9 near
//! white. `photon_noise = false` turns the model off (only `noise_sigma` is left).
//!
//! The exposure (default 4 ms, what that gain allows indoors) blurs the image with the
//! motion: the rig averages `blur_samples` renders over it (default 2; 1 is no blur). At the
//! cruise of 0.375 m/s 1 m over the floor the blur is 0.24 px on `cam_d`; at 1 rad/s of
//! roll, 0.64 px.
//!
//! The noise is the standard normal quantised to 2¹⁶ equally likely values, the midpoints'
//! quantiles Φ⁻¹((c + ½) / 2¹⁶), drawn with 16 bits of a ChaCha8 stream a pixel: the top bit
//! the sign, the other 15 the index of a magnitude in a table of the upper half (built once,
//! by Newton's method on `libm`'s erfc). Its variance is 1 − 2·10⁻⁵, its tails stop at
//! 4.32 σ (a deviate beyond has a chance of 1.5·10⁻⁵). Why not `rand_distr`'s ziggurat: with
//! its random words and the loop it cost 81 instructions a pixel (callgrind), 15 % of a
//! camera's frame; the table's loop costs 35, or 11 compiled for AVX2 where the CPU has it
//! ([`super::vector_unit`]). The table takes about 4 ms to build.

use std::sync::OnceLock;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::vector_unit::VectorUnit;
use super::{CameraError, non_negative, positive};

/// Magnitudes in the table: the upper half of the 2¹⁶ quantiles.
const MAGNITUDES: usize = 1 << 15;

/// Pixels whose noise is drawn at once (the random bytes stay in L1).
const CHUNK_PX: usize = 2048;

/// The sensor's gain and noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// 1σ of extra additive Gaussian noise, grey levels. Default 0.
    pub noise_sigma: f64,
    /// Factor on every grey level, before the noise. Default 1.
    pub exposure_gain: f64,
    /// The photon-transfer model's shot and read noise. Default true.
    pub photon_noise: bool,
    /// Saturation capacity, electrons (full scale at unit analog gain). Default 10 700.
    pub full_well_e: f64,
    /// Read noise, electrons. Default 2.9.
    pub read_noise_e: f64,
    /// Analog gain. Default 4.
    pub analog_gain: f64,
    /// The exposure time, s, over which motion blurs the image. Default 0.004.
    pub exposure_s: f64,
    /// Renders averaged over the exposure for motion blur (1: none). Default 2.
    pub blur_samples: u8,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            noise_sigma: 0.0,
            exposure_gain: 1.0,
            photon_noise: true,
            full_well_e: 10_700.0,
            read_noise_e: 2.9,
            analog_gain: 4.0,
            exposure_s: 0.004,
            blur_samples: 2,
        }
    }
}

impl RenderConfig {
    /// The ideal sensor: no noise, unit gain, no motion blur.
    pub fn ideal() -> Self {
        Self {
            photon_noise: false,
            blur_samples: 1,
            ..Self::default()
        }
    }

    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), CameraError> {
        non_negative("noise_sigma", self.noise_sigma)?;
        positive("exposure_gain", self.exposure_gain)?;
        positive("full_well_e", self.full_well_e)?;
        non_negative("read_noise_e", self.read_noise_e)?;
        positive("analog_gain", self.analog_gain)?;
        non_negative("exposure_s", self.exposure_s)?;
        if self.exposure_s > 0.1 {
            return Err(CameraError::Parameter {
                field: "exposure_s".into(),
                requirement: "at most 0.1 s",
                value: self.exposure_s,
            });
        }
        if self.blur_samples == 0 || self.blur_samples > 16 {
            return Err(CameraError::Parameter {
                field: "blur_samples".into(),
                requirement: "from 1 to 16",
                value: f64::from(self.blur_samples),
            });
        }
        Ok(())
    }

    /// 1σ of the noise at `level` grey levels (before rounding), grey levels.
    pub fn noise_sigma_at(&self, level: f64) -> f64 {
        let extra = self.noise_sigma * self.noise_sigma;
        if !self.photon_noise {
            return extra.sqrt();
        }
        let k = 255.0 * self.analog_gain / self.full_well_e;
        let read = k * self.read_noise_e;
        (k * level.clamp(0.0, 255.0) + read * read + extra).sqrt()
    }

    /// Each input grey level's level after the gain and its noise's σ.
    fn tables(&self) -> ([f32; 256], [f32; 256]) {
        let mut level = [0.0f32; 256];
        let mut sigma = [0.0f32; 256];
        for p in 0..256 {
            let l = p as f64 * self.exposure_gain;
            level[p] = l as f32;
            sigma[p] = self.noise_sigma_at(l) as f32;
        }
        (level, sigma)
    }

    /// Applies the gain and the noise to a rendered image, rounding and saturating at 0 and
    /// 255. The noise is drawn from `seed` and `frame` alone: the same pair, the same noise.
    pub fn apply(&self, pixels: &mut [u8], seed: u64, frame: u64) -> Result<(), CameraError> {
        self.apply_on(VectorUnit::detected(), pixels, seed, frame)
    }

    /// [`RenderConfig::apply`] with the loop on `vector_unit` (the frame is the same on each).
    fn apply_on(
        &self,
        vector_unit: VectorUnit,
        pixels: &mut [u8],
        seed: u64,
        frame: u64,
    ) -> Result<(), CameraError> {
        self.validate()?;
        let gain = self.exposure_gain;
        if self.noise_sigma == 0.0 && !self.photon_noise {
            for pixel in pixels.iter_mut() {
                *pixel = grey_level(f64::from(*pixel) * gain);
            }
            return Ok(());
        }
        let (levels, sigmas) = self.tables();
        let magnitudes = magnitudes();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(frame);
        let mut codes = [0u8; 2 * CHUNK_PX];
        for chunk in pixels.chunks_mut(CHUNK_PX) {
            let codes = &mut codes[..2 * chunk.len()];
            rng.fill_bytes(codes);
            #[cfg(target_arch = "x86_64")]
            if vector_unit.is_avx2() {
                // SAFETY: only detection gives AVX2, and only on a CPU that has it.
                unsafe { add_noise_avx2(chunk, codes, magnitudes, &levels, &sigmas) };
                continue;
            }
            add_noise(chunk, codes, magnitudes, &levels, &sigmas);
        }
        Ok(())
    }
}

/// The gain (`levels`, by input grey level) and the noise (`sigmas`, by input grey level)
/// of the deviates of `codes` (two bytes a pixel) on `pixels`.
#[inline(always)]
fn add_noise(
    pixels: &mut [u8],
    codes: &[u8],
    magnitudes: &[f32; MAGNITUDES],
    levels: &[f32; 256],
    sigmas: &[f32; 256],
) {
    for (pixel, code) in pixels.iter_mut().zip(codes.chunks_exact(2)) {
        let deviate = deviate(magnitudes, u16::from_le_bytes([code[0], code[1]]));
        let p = usize::from(*pixel);
        *pixel = grey_level(f64::from(levels[p]) + f64::from(sigmas[p]) * deviate);
    }
}

/// [`add_noise`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn add_noise_avx2(
    pixels: &mut [u8],
    codes: &[u8],
    magnitudes: &[f32; MAGNITUDES],
    levels: &[f32; 256],
    sigmas: &[f32; 256],
) {
    add_noise(pixels, codes, magnitudes, levels, sigmas)
}

/// A level as a grey level: saturated at 0 and 255, rounded to nearest.
#[inline(always)]
fn grey_level(level: f64) -> u8 {
    (level.clamp(0.0, 255.0) + 0.5) as u8
}

/// The standard normal deviate of `code`: the magnitude at its low 15 bits, the sign its top
/// bit (set into the float's sign bit: a branch on a random bit would be mispredicted half
/// the time).
#[inline(always)]
fn deviate(magnitudes: &[f32; MAGNITUDES], code: u16) -> f64 {
    let magnitude = f64::from(magnitudes[usize::from(code) & (MAGNITUDES - 1)]);
    f64::from_bits(magnitude.to_bits() | u64::from(code >> 15) << 63)
}

/// Φ⁻¹(½ + (k + ½) / 2¹⁶) for k below 2¹⁵, built on first use.
fn magnitudes() -> &'static [f32; MAGNITUDES] {
    static MAGNITUDES_TABLE: OnceLock<Box<[f32; MAGNITUDES]>> = OnceLock::new();
    MAGNITUDES_TABLE.get_or_init(|| {
        let mut table = Box::new([0.0f32; MAGNITUDES]);
        let mut x = 0.0;
        for (k, magnitude) in table.iter_mut().enumerate() {
            // The upper tail Q(x) = erfc(x / √2) / 2 the quantile leaves above it.
            let tail = (MAGNITUDES as f64 - 0.5 - k as f64) / (2 * MAGNITUDES) as f64;
            x = upper_quantile(tail, x);
            *magnitude = x as f32;
        }
        table
    })
}

/// The x ≥ `below` whose upper tail Q(x) is `tail`, from `below` (at or below the root):
/// Newton's steps on the convex, falling Q never overshoot, so they climb to the root.
fn upper_quantile(tail: f64, below: f64) -> f64 {
    let per_sqrt_2pi = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    let mut x = below;
    for _ in 0..100 {
        let excess = 0.5 * libm::erfc(x * std::f64::consts::FRAC_1_SQRT_2) - tail;
        let step = excess / (per_sqrt_2pi * (-0.5 * x * x).exp());
        x += step;
        if step.abs() < 1e-14 * x.max(1.0) {
            break;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::raycast::tests::std_dev;

    #[test]
    fn the_table_holds_the_normal_quantiles() {
        // Python's statistics.NormalDist().inv_cdf(0.5 + (k + 0.5) / 65536).
        let table = magnitudes();
        for (k, expected) in [
            (0, 1.912_405_605_151_208_3e-5),
            (1, 5.737_216_818_251_318e-5),
            (100, 0.003_843_944_732_396_251_5),
            (16384, 0.674_513_759_065_716),
            (31129, 1.959_937_877_293_150_4),
            (32000, 2.266_476_225_066_334_4),
            (32767, 4.324_919_040_826_044),
        ] {
            let got = f64::from(table[k]);
            assert!(
                (got - expected).abs() <= 1e-6 * expected,
                "{k}: {got} {expected}"
            );
        }
        assert!(table.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn the_deviates_are_a_symmetric_unit_normal() {
        let table = magnitudes();
        let deviates: Vec<f64> = (0..=u16::MAX).map(|code| deviate(table, code)).collect();
        assert_eq!(deviates[5], -deviates[5 | 0x8000]);
        let n = deviates.len() as f64;
        let mean = deviates.iter().sum::<f64>() / n;
        let variance = deviates.iter().map(|d| d * d).sum::<f64>() / n;
        let fourth = deviates.iter().map(|d| d.powi(4)).sum::<f64>() / n;
        assert!(mean.abs() < 1e-12, "{mean}");
        // 0.99997972 by Python; the normal's kurtosis is 3.
        assert!((variance - 0.999_979_7).abs() < 1e-6, "{variance}");
        assert!((fourth - 3.0).abs() < 0.01, "{fourth}");
        let within_1 = deviates.iter().filter(|d| d.abs() < 1.0).count() as f64 / n;
        assert!((within_1 - 0.682_689).abs() < 1e-4, "{within_1}");
    }

    #[test]
    fn gain_and_noise_are_deterministic_per_seed_and_frame() {
        let flat = vec![100u8; 320 * 240];
        let apply = |config: RenderConfig, seed, frame| {
            let mut pixels = flat.clone();
            config.apply(&mut pixels, seed, frame).unwrap();
            pixels
        };
        assert_eq!(apply(RenderConfig::ideal(), 1, 2), flat);
        let bright = RenderConfig {
            exposure_gain: 3.0,
            ..RenderConfig::ideal()
        };
        assert!(apply(bright, 1, 2).iter().all(|&p| p == 255));
        let noisy = RenderConfig {
            noise_sigma: 5.0,
            exposure_gain: 1.2,
            ..RenderConfig::ideal()
        };
        let a = apply(noisy, 1, 2);
        assert_eq!(a, apply(noisy, 1, 2));
        assert_ne!(a, apply(noisy, 1, 3));
        assert_ne!(a, apply(noisy, 2, 2));
        let mean = a.iter().map(|&p| f64::from(p)).sum::<f64>() / a.len() as f64;
        assert!((mean - 120.0).abs() < 0.1, "{mean}");
        assert!((std_dev(&a) - 5.0).abs() < 0.1, "{}", std_dev(&a));
        // Neighbouring pixels' noise is independent.
        let lag_1 = a
            .windows(2)
            .map(|w| (f64::from(w[0]) - mean) * (f64::from(w[1]) - mean))
            .sum::<f64>()
            / (a.len() - 1) as f64
            / std_dev(&a).powi(2);
        assert!(lag_1.abs() < 0.02, "{lag_1}");
        let bad = RenderConfig {
            noise_sigma: -1.0,
            ..RenderConfig::ideal()
        };
        let mut pixels = flat.clone();
        match bad.apply(&mut pixels, 0, 0) {
            Err(CameraError::Parameter { field, .. }) => assert_eq!(field, "noise_sigma"),
            other => panic!("{other:?}"),
        }
        assert!(toml::from_str::<RenderConfig>("noise_sigma = 2.0").is_ok());
        assert!(toml::from_str::<RenderConfig>("gain = 2.0").is_err());
    }

    #[test]
    fn the_photon_noise_follows_the_transfer_curve() {
        // The defaults' σ: 3.5 at mid-grey, 4.9 near white, √((K σ_read)²) in the dark.
        let sensor = RenderConfig::default();
        let k = 255.0 * 4.0 / 10_700.0;
        assert!(
            (sensor.noise_sigma_at(128.0) - (k * 128.0 + (k * 2.9f64).powi(2)).sqrt()).abs()
                < 1e-12
        );
        assert!((sensor.noise_sigma_at(128.0) - 3.5).abs() < 0.05);
        assert!((sensor.noise_sigma_at(250.0) - 4.9).abs() < 0.05);
        assert!((sensor.noise_sigma_at(0.0) - k * 2.9).abs() < 1e-12);
        // Measured on flat frames: the variance grows with the level.
        for level in [40u8, 128, 200] {
            let mut pixels = vec![level; 320 * 240];
            sensor.apply(&mut pixels, 5, 1).unwrap();
            let expected = sensor.noise_sigma_at(f64::from(level));
            let measured = std_dev(&pixels);
            // Rounding to grey levels adds 1/12 to the variance.
            let with_rounding = (expected * expected + 1.0 / 12.0).sqrt();
            assert!(
                (measured / with_rounding - 1.0).abs() < 0.03,
                "{level}: {measured} {with_rounding}"
            );
        }
        let extra = RenderConfig {
            noise_sigma: 4.0,
            ..RenderConfig::default()
        };
        let both = (sensor.noise_sigma_at(100.0).powi(2) + 16.0).sqrt();
        assert!(
            (extra.noise_sigma_at(100.0) - both).abs() < 1e-12,
            "in quadrature"
        );
        assert_eq!(RenderConfig::ideal().noise_sigma_at(100.0), 0.0);
        let bad = RenderConfig {
            full_well_e: 0.0,
            ..RenderConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn every_vector_unit_adds_the_same_noise() {
        // A ramp of every grey level, saturating at both ends with this gain and noise; an
        // odd length, so that the last chunk is short.
        let ramp: Vec<u8> = (0..3 * CHUNK_PX + 77).map(|k| (k % 256) as u8).collect();
        let noisy = RenderConfig {
            noise_sigma: 7.5,
            exposure_gain: 1.1,
            ..RenderConfig::default()
        };
        let units = VectorUnit::every_detected();
        let frames: Vec<_> = units
            .iter()
            .map(|&unit| {
                let mut pixels = ramp.clone();
                noisy.apply_on(unit, &mut pixels, 3, 9).unwrap();
                pixels
            })
            .collect();
        let baseline = &frames[0];
        assert_ne!(*baseline, ramp);
        assert!(baseline.contains(&0) && baseline.contains(&255));
        for (unit, frame) in units.iter().zip(&frames) {
            assert_eq!(baseline, frame, "{unit:?}");
        }
    }
}
