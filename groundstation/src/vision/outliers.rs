//! The outlier gate of eq. 13–14 and the flow's measurement covariance, eq. 12.
//!
//! Gate (eq. 13–14). Each point's flow is derotated with its own eq. 3 matrix at the
//! given body rates (the paper subtracts the mean terms K ω; the pointwise form is exact
//! and costs no more here). A rigid scene gives every point nearly the same derotated
//! flow, so a point is kept when its derotated flow d_i lies within
//!
//!   |d_i − Ṽ| ≤ max(σ |Ṽ|, min_bound_px_s)
//!
//! of the spatial mean Ṽ. Choices: Ṽ is estimated by the componentwise median of the d_i
//! (the sample mean is dragged by the very outliers being removed, and the filter's
//! prediction lags); the bound is one disc of radius σ |Ṽ| rather than eq. 13–14's two
//! per-axis bounds σ Ṽ_x, σ Ṽ_y (a component near zero would otherwise reject every point
//! on that axis); and `min_bound_px_s` is the floor that keeps a near-zero mean flow (a
//! hover) from rejecting everything.
//!
//! Divergence. Climbing or descending adds D (p_i − p̃) to each flow (eq. 2, 9: D = V̄_OFz,
//! the expansion about the principal point), a spread no constant bound covers: from 1 m
//! at 0.3 m/s, 30 px/s at 100 px from the middle, six times the floor, and the gate kept
//! too few points for two seconds of every climb's start. So the gate is about that model:
//! D is the median over the points of their radial rates about the medians,
//! (d_i − d̃) · (p_i − p̃) / |p_i − p̃|² (those at least a quarter of the median distance
//! from p̃), Ṽ the componentwise median of d_i − D (p_i − p̃), and a point is kept when
//! |d_i − Ṽ − D (p_i − p̃)| is within the bound. Level flight has D ≈ 0 and the gate of
//! eq. 13–14.
//!
//! Across the motion (not in the paper). A step in depth along the motion makes the flows
//! on its near side faster than those on its far side, which along the motion reads as an
//! expansion: flying level at 3.4 m past a box's end 2.4 m below, the fit read 0.4–1.3 /s
//! where the truth was 0.02, and with it taken out of the mean, forward flight read as
//! backward; the vehicle pitched down and ran into the side wall at 2 m/s (evaluation world
//! `corridors-1197`). Depth scales a translational flow along the motion only, and a
//! divergence moves every point away from the middle, across the motion too; so while
//! the median flow d̃ is at least `min_bound_px_s` (below it the flow has no direction, and
//! a hover no depth to confuse), D is measured on the components across it: the median
//! slope of n · d_i against n · o_i over pairs of points (Theil–Sen), n d̃'s direction
//! turned a quarter ([`across_motion`]); the refit over the inliers in the pipeline the same
//! ([`super::egomotion::divergence_across_per_s`]).
//!
//! Covariance (eq. 12, the form of f). With n = N_d − n_d inliers whose derotated flows
//! have the sample variance s² per axis about the gate's model (the divergence's spread
//! is not noise: the ground station takes eq. 9's divergence term out of the mean), the
//! mean flow's covariance is
//!
//!   f(σ, n_d, N_d) = diag(s_x², s_y²) / n · N_d / n,
//!
//! the variance of a mean of n samples, inflated by N_d / n for the share of the points
//! rejected (a frame that lost half its points is trusted half as much). σ enters through
//! the gate: it bounds the inliers' spread. Each variance is floored at
//! `min_flow_variance_px2_s2` so that a noiseless frame does not claim a perfect mean.

use nalgebra::{Matrix2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::rotation::{RotationConstants, derotate};
use super::{
    ConfigError, FlowSample, InputError, at_least, check_focal, check_samples, median, positive,
};

const SECTION: &str = "vision.outliers";

/// The `[vision.outliers]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutlierConfig {
    /// σ_i^o of eq. 13–14: the bound on a point's distance from the mean flow, as a share
    /// of the mean flow's magnitude.
    pub sigma: f64,
    /// The smallest bound, px/s, whatever the mean flow.
    pub min_bound_px_s: f64,
    /// Fewer inliers than this and the frame gives no measurement.
    pub min_inliers: usize,
    /// The floor of the per-axis sample variance in eq. 12, (px/s)².
    pub min_flow_variance_px2_s2: f64,
}

impl Default for OutlierConfig {
    fn default() -> Self {
        Self {
            sigma: 0.5,
            min_bound_px_s: 5.0,
            min_inliers: 5,
            min_flow_variance_px2_s2: 0.01,
        }
    }
}

impl OutlierConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "sigma", self.sigma)?;
        positive(SECTION, "min_bound_px_s", self.min_bound_px_s)?;
        at_least(SECTION, "min_inliers", self.min_inliers, 2)?;
        positive(
            SECTION,
            "min_flow_variance_px2_s2",
            self.min_flow_variance_px2_s2,
        )
    }
}

/// Why a frame gives no measurement.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OutlierError {
    /// The points, flows, rates or focal length are unusable.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The gate left too few points.
    #[error("{inliers} of {total} points within the bound, at least {needed} needed")]
    TooFewInliers {
        /// Points kept.
        inliers: usize,
        /// N_d.
        total: usize,
        /// The configured minimum.
        needed: usize,
    },
}

/// The points the gate kept and what the filter needs from them.
#[derive(Debug, Clone, PartialEq)]
pub struct InlierSet {
    /// Indices of the kept points in the input.
    pub indices: Vec<usize>,
    /// The kept points with their derotated flows (the input of eq. 15–18).
    pub derotated: Vec<FlowSample>,
    /// N_d: every point given.
    pub total: usize,
    /// n_d: the points rejected.
    pub rejected: usize,
    /// The gate's centre Ṽ, the median derotated flow less the divergence's part, px/s.
    pub centre_px_s: Vector2<f64>,
    /// The gate's divergence D, 1/s.
    pub divergence_per_s: f64,
    /// The unit vector across the motion D was measured along; `None` when the flow was
    /// too slow to have a direction and D was measured on the whole offsets.
    pub across_motion: Option<Vector2<f64>>,
    /// The gate's radius, px/s.
    pub bound_px_s: f64,
    /// The inliers' mean raw flow, the OF̄ of eq. 11, px/s.
    pub mean_flow_px_s: Vector2<f64>,
    /// The inliers' mean derotated flow, px/s.
    pub mean_derotated_px_s: Vector2<f64>,
    /// Eq. 12's f(σ, n_d, N_d): the covariance of `mean_flow_px_s`, (px/s)².
    pub flow_covariance_px2_s2: Matrix2<f64>,
    /// Eq. 4 over the inliers, for K_R of eq. 11.
    pub rotation: RotationConstants,
}

/// Applies the gate of eq. 13–14 to `samples` derotated at `rates_rad_s` (camera axes) and
/// gives eq. 12's covariance over the points kept.
pub fn select_inliers(
    samples: &[FlowSample],
    focal_px: f64,
    rates_rad_s: Vector3<f64>,
    config: &OutlierConfig,
) -> Result<InlierSet, OutlierError> {
    check_focal(focal_px)?;
    check_samples(samples, config.min_inliers)?;
    if !rates_rad_s.iter().all(|r| r.is_finite()) {
        return Err(InputError::NonFinite.into());
    }
    let derotated: Vec<Vector2<f64>> = samples
        .iter()
        .map(|s| derotate(s.position_px, s.flow_px_s, focal_px, rates_rad_s))
        .collect();
    let medians = |v: &mut dyn Iterator<Item = Vector2<f64>>| {
        let (x, y): (Vec<f64>, Vec<f64>) = v.map(|d| (d.x, d.y)).unzip();
        Vector2::new(median(x), median(y))
    };
    let middle_px = medians(&mut samples.iter().map(|s| s.position_px));
    let offsets: Vec<Vector2<f64>> = samples.iter().map(|s| s.position_px - middle_px).collect();
    let median_flow = medians(&mut derotated.iter().copied());
    let across = across_motion(median_flow, config.min_bound_px_s);
    let divergence_per_s = divergence(&derotated, &offsets, median_flow, across);
    // The flows less the divergence's part.
    let residuals: Vec<Vector2<f64>> = derotated
        .iter()
        .zip(&offsets)
        .map(|(d, o)| d - divergence_per_s * o)
        .collect();
    let centre = medians(&mut residuals.iter().copied());
    let bound = (config.sigma * centre.norm()).max(config.min_bound_px_s);
    let indices: Vec<usize> = (0..samples.len())
        .filter(|&i| (residuals[i] - centre).norm() <= bound)
        .collect();
    let n = indices.len();
    if n < config.min_inliers {
        return Err(OutlierError::TooFewInliers {
            inliers: n,
            total: samples.len(),
            needed: config.min_inliers,
        });
    }
    let kept: Vec<FlowSample> = indices
        .iter()
        .map(|&i| FlowSample {
            position_px: samples[i].position_px,
            flow_px_s: derotated[i],
        })
        .collect();
    let count = n as f64;
    let mean_of = |v: &mut dyn Iterator<Item = Vector2<f64>>| v.sum::<Vector2<f64>>() / count;
    let mean_flow = mean_of(&mut indices.iter().map(|&i| samples[i].flow_px_s));
    let mean_derotated = mean_of(&mut kept.iter().map(|s| s.flow_px_s));
    let mean_residual = mean_of(&mut indices.iter().map(|&i| residuals[i]));
    let variance = indices
        .iter()
        .map(|&i| (residuals[i] - mean_residual).map(|e| e * e))
        .sum::<Vector2<f64>>()
        / (count - 1.0);
    let inflation = samples.len() as f64 / count;
    let covariance = Matrix2::from_diagonal(
        &variance.map(|v| v.max(config.min_flow_variance_px2_s2) / count * inflation),
    );
    let positions: Vec<Vector2<f64>> = kept.iter().map(|s| s.position_px).collect();
    Ok(InlierSet {
        rotation: RotationConstants::from_points(&positions, focal_px)?,
        indices,
        derotated: kept,
        total: samples.len(),
        rejected: samples.len() - n,
        centre_px_s: centre,
        divergence_per_s,
        across_motion: across,
        bound_px_s: bound,
        mean_flow_px_s: mean_flow,
        mean_derotated_px_s: mean_derotated,
        flow_covariance_px2_s2: covariance,
    })
}

/// The unit vector across the motion of a median flow: `flow_px_s`'s direction turned a
/// quarter; `None` when the flow is slower than `floor_px_s`.
pub fn across_motion(flow_px_s: Vector2<f64>, floor_px_s: f64) -> Option<Vector2<f64>> {
    let speed = flow_px_s.norm();
    (speed >= floor_px_s && speed > 0.0).then(|| Vector2::new(-flow_px_s.y, flow_px_s.x) / speed)
}

/// D of the divergence model. Without a direction: the median radial rate
/// (d_i − d̃) · o_i / |o_i|² of the points whose offset o_i from the median position is at
/// least a quarter of the median offset. With a direction `across` the motion: the
/// median slope (Theil–Sen) of n · d_i against n · o_i over the pairs of points at least a
/// quarter of the median |n · o_i| apart across it, which no centre enters (a few outliers
/// move the median flow d̃, and with it every rate of a point near the middle). 0 with
/// fewer than three rates.
fn divergence(
    derotated: &[Vector2<f64>],
    offsets: &[Vector2<f64>],
    centre: Vector2<f64>,
    across: Option<Vector2<f64>>,
) -> f64 {
    let rates: Vec<f64> = match across {
        None => {
            let reach = median(offsets.iter().map(|o| o.norm()).collect()) / 4.0;
            derotated
                .iter()
                .zip(offsets)
                .filter(|(_, o)| {
                    let distance = o.norm();
                    distance >= reach && distance > 0.0
                })
                .map(|(d, o)| (d - centre).dot(o) / o.norm_squared())
                .collect()
        }
        Some(n) => {
            let projected: Vec<(f64, f64)> = derotated
                .iter()
                .zip(offsets)
                .map(|(d, o)| (n.dot(o), n.dot(d)))
                .collect();
            let reach = median(projected.iter().map(|(u, _)| u.abs()).collect()) / 4.0;
            let mut slopes = Vec::new();
            for (k, (u_i, v_i)) in projected.iter().enumerate() {
                for (u_j, v_j) in &projected[k + 1..] {
                    let du = u_i - u_j;
                    if du.abs() >= reach && du != 0.0 {
                        slopes.push((v_i - v_j) / du);
                    }
                }
            }
            slopes
        }
    };
    if rates.len() < 3 { 0.0 } else { median(rates) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::rotation::rotational_flow_matrix;
    use crate::vision::testing::{Noise, grid};

    const F: f64 = 200.0;

    /// A 7 × 5 mesh moving at `flow` plus noise, rotating at `omega`.
    fn frame(flow: [f64; 2], omega: Vector3<f64>, noise: &mut Noise) -> Vec<FlowSample> {
        grid(7, 5, 25.0, [0.0, 0.0])
            .into_iter()
            .map(|p| {
                let p = Vector2::from(p);
                let f = Vector2::new(flow[0] + noise.gauss(0.5), flow[1] + noise.gauss(0.5))
                    + rotational_flow_matrix(p, F) * omega;
                FlowSample {
                    position_px: p,
                    flow_px_s: f,
                }
            })
            .collect()
    }

    #[test]
    fn injected_outliers_are_removed() {
        let omega = Vector3::new(0.1, -0.2, 0.3);
        let mut samples = frame([20.0, -10.0], omega, &mut Noise::new(1));
        let bad = [3, 11, 17, 30];
        for (k, &i) in bad.iter().enumerate() {
            samples[i].flow_px_s += Vector2::new(40.0 * (k as f64 + 1.0), -30.0);
        }
        let set = select_inliers(&samples, F, omega, &OutlierConfig::default()).unwrap();
        assert_eq!(set.rejected, bad.len());
        assert_eq!(set.total, samples.len());
        assert!(bad.iter().all(|i| !set.indices.contains(i)));
        assert!((set.mean_derotated_px_s - Vector2::new(20.0, -10.0)).norm() < 0.5);
        // The raw mean is the derotated mean plus K_R ω over the same points (eq. 4).
        let expected = set.mean_derotated_px_s + set.rotation.k_r() * omega;
        assert!((set.mean_flow_px_s - expected).norm() < 1e-9);
    }

    #[test]
    fn a_climb_keeps_its_points_and_still_loses_the_outliers() {
        // Climbing at 0.4 m/s from 1 m: 0.4 /s of divergence, 30 px/s at the mesh's corners
        // (six times the gate's floor), over a slow drift, rolling.
        let omega = Vector3::new(0.1, -0.05, 0.0);
        let mut samples = frame([2.0, -1.0], omega, &mut Noise::new(5));
        for s in &mut samples {
            s.flow_px_s += 0.4 * s.position_px;
        }
        let bad = [4, 20, 33];
        for &i in &bad {
            samples[i].flow_px_s += Vector2::new(-25.0, 25.0);
        }
        let set = select_inliers(&samples, F, omega, &OutlierConfig::default()).unwrap();
        assert_eq!(set.rejected, bad.len(), "{set:?}");
        assert!(bad.iter().all(|i| !set.indices.contains(i)));
        assert!((set.divergence_per_s - 0.4).abs() < 0.02, "{set:?}");
        assert!(
            (set.centre_px_s - Vector2::new(2.0, -1.0)).norm() < 0.5,
            "{set:?}"
        );
        // The divergence's spread is not counted as noise: 0.5 px/s over 32 points.
        let r = set.flow_covariance_px2_s2;
        assert!(r[(0, 0)] < 2.0 * 0.25 / 32.0 * 35.0 / 32.0, "{r}");
        // A descent the same.
        for s in &mut samples {
            s.flow_px_s -= 0.8 * s.position_px;
        }
        let set = select_inliers(&samples, F, omega, &OutlierConfig::default()).unwrap();
        assert_eq!(set.rejected, bad.len(), "{set:?}");
        assert!((set.divergence_per_s + 0.4).abs() < 0.02, "{set:?}");
    }

    #[test]
    fn the_covariance_grows_with_the_rejected_points() {
        let omega = Vector3::zeros();
        let clean = frame([20.0, -10.0], omega, &mut Noise::new(2));
        let config = OutlierConfig::default();
        let r0 = select_inliers(&clean, F, omega, &config)
            .unwrap()
            .flow_covariance_px2_s2;
        // The variance of a mean of 0.5 px/s noise over 35 points.
        assert!((r0[(0, 0)] / (0.25 / 35.0) - 1.0).abs() < 0.5, "{r0}");
        for n_d in 1..=10 {
            let mut samples = clean.clone();
            samples.extend((0..n_d).map(|k| FlowSample::new([k as f64, 0.0], [300.0, 0.0])));
            let set = select_inliers(&samples, F, omega, &config).unwrap();
            assert_eq!(set.rejected, n_d);
            let inflation = (clean.len() + n_d) as f64 / clean.len() as f64;
            // (The outliers move the divergence's median a little, and the residuals.)
            let expected = r0 * inflation;
            assert!(
                (set.flow_covariance_px2_s2 - expected).norm() < 0.05 * expected.norm(),
                "{n_d}: {} {expected}",
                set.flow_covariance_px2_s2
            );
        }
        // Losing inliers to outliers costs twice: fewer points in the mean, and the N_d / n.
        let mut samples = clean.clone();
        for sample in samples.iter_mut().take(10) {
            sample.flow_px_s += Vector2::new(300.0, 0.0);
        }
        let r = select_inliers(&samples, F, omega, &config)
            .unwrap()
            .flow_covariance_px2_s2;
        assert!(r[(0, 0)] > r0[(0, 0)] * 1.5 && r[(1, 1)] > r0[(1, 1)] * 1.5);
    }

    #[test]
    fn a_depth_that_varies_along_the_motion_is_no_divergence() {
        // corridors-1197: level over a surface nearer towards the image's rear (a box's end
        // passing under cam_d), the flow along the motion grows across the image (eq. 9, 1/Z
        // linear in x); nothing moves across the motion.
        let mut noise = Noise::new(5);
        let samples: Vec<FlowSample> = grid(7, 5, 25.0, [0.0, 0.0])
            .into_iter()
            .map(|p| {
                let flow = [-20.0 + 0.2 * p[0] + noise.gauss(0.5), noise.gauss(0.5)];
                FlowSample::new(p, flow)
            })
            .collect();
        let set = select_inliers(&samples, F, Vector3::zeros(), &OutlierConfig::default()).unwrap();
        assert!(set.divergence_per_s.abs() < 0.02, "{set:?}");
        let across = set.across_motion.unwrap();
        assert!(
            across.x.abs() < 0.05 && (across.y.abs() - 1.0).abs() < 1e-3,
            "{across}"
        );
        // The gate keeps the points near the median flow, in the middle five columns.
        assert!(set.rejected >= 10, "{set:?}");
        let kept_x = set.indices.iter().map(|&i| samples[i].position_px.x.abs());
        assert!(kept_x.fold(0.0, f64::max) <= 50.0, "{set:?}");
        // A true divergence while moving is measured across the motion as well.
        let mut samples = frame([20.0, -10.0], Vector3::zeros(), &mut Noise::new(6));
        for s in &mut samples {
            s.flow_px_s += 0.4 * s.position_px;
        }
        let set = select_inliers(&samples, F, Vector3::zeros(), &OutlierConfig::default()).unwrap();
        assert!(set.across_motion.is_some());
        assert!((set.divergence_per_s - 0.4).abs() < 0.03, "{set:?}");
        assert_eq!(set.rejected, 0);
    }

    #[test]
    fn a_hover_keeps_its_points() {
        let samples = frame([0.0, 0.0], Vector3::zeros(), &mut Noise::new(3));
        let set = select_inliers(&samples, F, Vector3::zeros(), &OutlierConfig::default()).unwrap();
        assert_eq!(set.rejected, 0);
        assert_eq!(set.across_motion, None);
        assert_eq!(set.bound_px_s, OutlierConfig::default().min_bound_px_s);
    }

    #[test]
    fn a_noiseless_frame_has_the_floor_variance() {
        let samples = frame([10.0, 0.0], Vector3::zeros(), &mut Noise::new(4))
            .into_iter()
            .map(|s| FlowSample::new([s.position_px.x, s.position_px.y], [10.0, 0.0]))
            .collect::<Vec<_>>();
        let config = OutlierConfig::default();
        let set = select_inliers(&samples, F, Vector3::zeros(), &config).unwrap();
        let expected = config.min_flow_variance_px2_s2 / samples.len() as f64;
        assert!((set.flow_covariance_px2_s2[(0, 0)] - expected).abs() < 1e-15);
    }

    #[test]
    fn too_few_points_or_inliers_are_errors() {
        let config = OutlierConfig::default();
        let few = vec![FlowSample::new([0.0, 0.0], [1.0, 0.0]); 3];
        assert_eq!(
            select_inliers(&few, F, Vector3::zeros(), &config),
            Err(OutlierError::Input(InputError::TooFewPoints {
                got: 3,
                needed: 5
            }))
        );
        let scattered: Vec<FlowSample> = (0..9)
            .map(|i| FlowSample::new([i as f64, 0.0], [10.0 * (-2f64).powi(i), 0.0]))
            .collect();
        assert!(matches!(
            select_inliers(&scattered, F, Vector3::zeros(), &config),
            Err(OutlierError::TooFewInliers { total: 9, .. })
        ));
        let mut nan = few.repeat(2);
        nan[0].flow_px_s.x = f64::NAN;
        assert_eq!(
            select_inliers(&nan, F, Vector3::zeros(), &config),
            Err(OutlierError::Input(InputError::NonFinite))
        );
    }
}
