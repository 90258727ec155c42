//! The three translational flow components by the simplified egomotion of eq. 15.
//!
//! The inliers' derotated flows obey OF_i = c R p_i + t (eq. 15: c = Ṽ_OFz the divergence,
//! R the identity for a rigid scene, t = (Ṽ_OFx, Ṽ_OFy)). The least-squares c, R, t
//! minimising Σ |OF_i − (c R p_i + t)|² come from Umeyama's closed form: with the
//! centroids p̄, OF̄, the spread σ_p² = mean |p_i − p̄|² and the cross-covariance
//! Σ = mean (OF_i − OF̄)(p_i − p̄)ᵀ = U D Vᵀ (SVD, D descending),
//!
//!   R = U S Vᵀ,   c = tr(D S) / σ_p²,   t = OF̄ − c R p̄,
//!
//! with S = diag(1, −1) when det(U) det(Vᵀ) < 0 (the best orthogonal fit would be a
//! reflection) and S = I otherwise, so R is always a proper rotation.
//!
//! Choices. Umeyama's c is never negative: a contracting field (moving away, eq. 7 with
//! V_z < 0) comes out as c > 0 with R a half turn. The divergence reported is therefore
//! c cos θ (θ the angle of R), the expansion part of c R, signed, and equal to c when R is
//! the identity as eq. 15 assumes; θ itself is reported as a check (a large θ means the
//! derotation or the rigid-scene assumption failed). With no spread in the flows (a pure
//! translation, c = 0) R is undefined and is reported as the identity.

use nalgebra::{Matrix2, Rotation2, Vector2};

use super::{FlowSample, InputError, check_samples};

/// Eq. 15's fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimilarityFit {
    /// Umeyama's c ≥ 0, 1/s.
    pub scale_per_s: f64,
    /// The angle of R, rad, in (−π, π].
    pub rotation_rad: f64,
    /// Ṽ_OFz = c cos θ: the signed divergence, positive when expanding, 1/s.
    pub divergence_per_s: f64,
    /// t = (Ṽ_OFx, Ṽ_OFy), px/s.
    pub translation_px_s: Vector2<f64>,
    /// √(mean |OF_i − (c R p_i + t)|²), px/s.
    pub residual_rms_px_s: f64,
}

/// Fits eq. 15 to derotated `samples` (at least two distinct points).
pub fn fit_similarity(samples: &[FlowSample]) -> Result<SimilarityFit, InputError> {
    check_samples(samples, 2)?;
    let n = samples.len() as f64;
    let mean_p = samples.iter().map(|s| s.position_px).sum::<Vector2<f64>>() / n;
    let mean_q = samples.iter().map(|s| s.flow_px_s).sum::<Vector2<f64>>() / n;
    let spread_p2 = samples
        .iter()
        .map(|s| (s.position_px - mean_p).norm_squared())
        .sum::<f64>()
        / n;
    if spread_p2 <= 1e-12 * mean_p.norm_squared().max(1.0) {
        return Err(InputError::CoincidentPoints);
    }
    let spread_q2 = samples
        .iter()
        .map(|s| (s.flow_px_s - mean_q).norm_squared())
        .sum::<f64>()
        / n;
    let cross = samples
        .iter()
        .map(|s| (s.flow_px_s - mean_q) * (s.position_px - mean_p).transpose())
        .sum::<Matrix2<f64>>()
        / n;
    let svd = cross.svd(true, true);
    let d = svd.singular_values;
    let (rotation, trace_ds) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) if d[0] > f64::EPSILON * (spread_p2 * spread_q2).sqrt() => {
            if u.determinant() * v_t.determinant() < 0.0 {
                let s = Matrix2::new(1.0, 0.0, 0.0, -1.0);
                (u * s * v_t, d[0] - d[1])
            } else {
                (u * v_t, d[0] + d[1])
            }
        }
        _ => (Matrix2::identity(), 0.0),
    };
    let scale = trace_ds / spread_p2;
    let rotation_rad = Rotation2::from_matrix_unchecked(rotation).angle();
    let translation = mean_q - scale * rotation * mean_p;
    let residual2 = samples
        .iter()
        .map(|s| (s.flow_px_s - (scale * rotation * s.position_px + translation)).norm_squared())
        .sum::<f64>()
        / n;
    Ok(SimilarityFit {
        scale_per_s: scale,
        rotation_rad,
        divergence_per_s: scale * rotation_rad.cos(),
        translation_px_s: translation,
        residual_rms_px_s: residual2.sqrt(),
    })
}

/// Eq. 15's divergence from the flows' components `across` the motion alone (a unit
/// vector; [`crate::vision::outliers`] says why): the least-squares c of
/// n · (OF_i − OF̄) = c n · (p_i − p̄), where a depth that varies along the motion does not
/// enter.
pub fn divergence_across_per_s(
    samples: &[FlowSample],
    across: Vector2<f64>,
) -> Result<f64, InputError> {
    check_samples(samples, 2)?;
    if !across.iter().all(|a| a.is_finite()) {
        return Err(InputError::NonFinite);
    }
    let n = samples.len() as f64;
    let mean_p = samples.iter().map(|s| s.position_px).sum::<Vector2<f64>>() / n;
    let mean_q = samples.iter().map(|s| s.flow_px_s).sum::<Vector2<f64>>() / n;
    let (moment, spread) = samples.iter().fold((0.0, 0.0), |(m, v), s| {
        let o = across.dot(&(s.position_px - mean_p));
        (m + across.dot(&(s.flow_px_s - mean_q)) * o, v + o * o)
    });
    if spread <= 1e-12 * n * mean_p.norm_squared().max(1.0) {
        return Err(InputError::CoincidentPoints);
    }
    Ok(moment / spread)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{Noise, grid};

    /// Flows c R(θ) p + t (+ noise) on a 7 × 5 mesh off the principal point.
    fn field(c: f64, theta: f64, t: [f64; 2], noise_px_s: f64, seed: u64) -> Vec<FlowSample> {
        let mut noise = Noise::new(seed);
        let r = Rotation2::new(theta);
        grid(7, 5, 30.0, [15.0, -10.0])
            .into_iter()
            .map(|p| {
                let p = Vector2::from(p);
                let n = Vector2::new(noise.gauss(noise_px_s), noise.gauss(noise_px_s));
                FlowSample {
                    position_px: p,
                    flow_px_s: c * (r * p) + Vector2::from(t) + n,
                }
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_scale_and_translation() {
        let fit = fit_similarity(&field(0.8, 0.0, [10.0, -5.0], 0.5, 1)).unwrap();
        assert!((fit.divergence_per_s - 0.8).abs() < 0.01, "{fit:?}");
        assert!(
            (fit.translation_px_s - Vector2::new(10.0, -5.0)).norm() < 0.3,
            "{fit:?}"
        );
        assert!(fit.rotation_rad.abs() < 0.01, "{fit:?}");
        assert!(
            (fit.residual_rms_px_s - 0.5 * 2f64.sqrt()).abs() < 0.15,
            "{fit:?}"
        );
    }

    #[test]
    fn recovers_a_known_small_rotation() {
        let fit = fit_similarity(&field(0.5, 0.05, [-3.0, 7.0], 0.2, 2)).unwrap();
        assert!((fit.rotation_rad - 0.05).abs() < 0.005, "{fit:?}");
        assert!((fit.scale_per_s - 0.5).abs() < 0.005, "{fit:?}");
        assert!(
            (fit.divergence_per_s - 0.5 * 0.05f64.cos()).abs() < 0.005,
            "{fit:?}"
        );
        assert!(
            (fit.translation_px_s - Vector2::new(-3.0, 7.0)).norm() < 0.2,
            "{fit:?}"
        );
    }

    #[test]
    fn a_contraction_has_a_negative_divergence() {
        let fit = fit_similarity(&field(-0.4, 0.0, [2.0, 1.0], 0.0, 3)).unwrap();
        assert!((fit.scale_per_s - 0.4).abs() < 1e-9, "{fit:?}");
        assert!((fit.rotation_rad.abs() - std::f64::consts::PI).abs() < 1e-9);
        assert!((fit.divergence_per_s + 0.4).abs() < 1e-9, "{fit:?}");
        assert!((fit.translation_px_s - Vector2::new(2.0, 1.0)).norm() < 1e-9);
        assert!(fit.residual_rms_px_s < 1e-9);
    }

    #[test]
    fn a_mirrored_field_gets_the_best_proper_rotation() {
        // OF = c diag(1, −1) p + t: a reflection fits exactly, which R may not be.
        let c = 0.6;
        let samples: Vec<FlowSample> = grid(7, 3, 20.0, [0.0, 0.0])
            .into_iter()
            .map(|[x, y]| FlowSample::new([x, y], [c * x + 4.0, -c * y - 2.0]))
            .collect();
        let fit = fit_similarity(&samples).unwrap();
        assert!(
            fit.residual_rms_px_s > 1.0,
            "a reflection slipped through: {fit:?}"
        );
        // Brute force over proper rotations: for each θ the best c ≥ 0 is closed form.
        let n = samples.len() as f64;
        let mean_p = samples.iter().map(|s| s.position_px).sum::<Vector2<f64>>() / n;
        let mean_q = samples.iter().map(|s| s.flow_px_s).sum::<Vector2<f64>>() / n;
        let best = (0..36_000)
            .map(|k| {
                let r = Rotation2::new(k as f64 * std::f64::consts::TAU / 36_000.0);
                let (num, den) = samples.iter().fold((0.0, 0.0), |(a, b), s| {
                    let rp = r * (s.position_px - mean_p);
                    (a + (s.flow_px_s - mean_q).dot(&rp), b + rp.norm_squared())
                });
                let scale = (num / den).max(0.0);
                let rms = samples
                    .iter()
                    .map(|s| {
                        (s.flow_px_s - mean_q - scale * (r * (s.position_px - mean_p)))
                            .norm_squared()
                    })
                    .sum::<f64>()
                    / n;
                rms.sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(fit.residual_rms_px_s <= best + 1e-9, "{fit:?} vs {best}");
        assert!(fit.residual_rms_px_s > best - 1e-3, "{fit:?} vs {best}");
        // x spreads more than y, so the expansion along x wins: R = I, c = c (a−b)/(a+b).
        assert!(fit.rotation_rad.abs() < 1e-9, "{fit:?}");
        // mean x² = 1600 over x ∈ {−60, …, 60}, mean y² = 800/3 over y ∈ {−20, 0, 20}.
        let (a, b) = (1600.0, 800.0 / 3.0);
        assert!(
            (fit.scale_per_s - c * (a - b) / (a + b)).abs() < 1e-9,
            "{fit:?}"
        );
    }

    #[test]
    fn a_pure_translation_has_no_scale() {
        let fit = fit_similarity(&field(0.0, 0.0, [5.0, 6.0], 0.0, 4)).unwrap();
        assert_eq!(fit.scale_per_s, 0.0);
        assert_eq!(fit.rotation_rad, 0.0);
        assert!((fit.translation_px_s - Vector2::new(5.0, 6.0)).norm() < 1e-12);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        assert_eq!(
            fit_similarity(&[FlowSample::new([1.0, 2.0], [0.0, 0.0])]),
            Err(InputError::TooFewPoints { got: 1, needed: 2 })
        );
        let same = vec![FlowSample::new([3.0, 4.0], [1.0, 0.0]); 5];
        assert_eq!(fit_similarity(&same), Err(InputError::CoincidentPoints));
        let mut nan = field(0.5, 0.0, [0.0, 0.0], 0.0, 5);
        nan[2].position_px.y = f64::INFINITY;
        assert_eq!(fit_similarity(&nan), Err(InputError::NonFinite));
    }

    #[test]
    fn the_divergence_across_the_motion_ignores_depth_along_it() {
        let across = Vector2::new(0.6, 0.8);
        let fit = divergence_across_per_s(&field(0.5, 0.0, [10.0, -5.0], 0.2, 5), across).unwrap();
        assert!((fit - 0.5).abs() < 0.02, "{fit}");
        // Level over a surface nearer towards the image's rear: the flow along the motion
        // (x) grows with x, nothing moves across it. The similarity reads an expansion.
        let slanted: Vec<FlowSample> = grid(7, 5, 30.0, [0.0, 0.0])
            .into_iter()
            .map(|p| FlowSample::new(p, [-20.0 + 0.2 * p[0], 0.0]))
            .collect();
        assert!(fit_similarity(&slanted).unwrap().divergence_per_s > 0.05);
        let fit = divergence_across_per_s(&slanted, Vector2::new(0.0, 1.0)).unwrap();
        assert!(fit.abs() < 1e-12, "{fit}");
        // Points in one line along the motion have no spread across it.
        let line: Vec<FlowSample> = (0..5)
            .map(|k| FlowSample::new([10.0 * k as f64, 3.0], [-20.0, 0.0]))
            .collect();
        let judged = divergence_across_per_s(&line, Vector2::new(0.0, 1.0));
        assert_eq!(judged, Err(InputError::CoincidentPoints));
        let judged = divergence_across_per_s(&slanted, Vector2::new(f64::NAN, 1.0));
        assert_eq!(judged, Err(InputError::NonFinite));
    }
}
