//! The forward camera's focus of expansion, inverse time-to-contact η and obstacle alarm
//! S_o: eq. 16–20.
//!
//! Model (eq. 16). Derotated, the flow at mesh point p_i is OF_i = V̄ + η p_i: the
//! translational flow V̄ = (V̄_OFy, V̄_OFz) of the optical axis plus the expansion at the
//! rate η = V̄_OFx, the inverse time-to-contact (eq. 7 for this camera, V_x / depth). The
//! focus of expansion is where the flow vanishes, p_foe = −V̄ / η (eq. 17), so that
//! OF_i = η (p_i − p_foe) (eq. 18).
//!
//! Fit. Eq. 16 is linear in (V̄, η): with the centroid p̄ and mean flow OF̄ of the points
//! used, the least squares are
//!
//!   η = mean((p_i − p̄) · (OF_i − OF̄)) / K_η²,   K_η² = mean |p_i − p̄|²,   V̄ = OF̄ − η p̄,
//!
//! i.e. eq. 19 with the mean flow and mean position taken out: eq. 18 averaged gives
//! OF̄ = η (p̄ − p_foe), the paper's K_η = |p̄ − p_foe|, which is 0/0 flying straight at a
//! wall with a centred mesh, the case that matters; about the centroid, K_η is the mesh's
//! own RMS spread and never zero. For a fronto-parallel wall at depth D this is exactly
//! η = V_x / D, signed (negative moving away), and a pure sideways translation gives η = 0
//! and V̄ its flow with no special case. The focus is reported only when η differs from
//! zero by more than three of its standard errors (otherwise it is at infinity).
//!
//! Outliers (eq. 13–14 for this camera). Eq. 16 holds for one surface; the mesh also sees
//! the floor below a far wall (at 1 m above it, anything more than f/d px below the
//! axis, expanding faster than the wall: with a mesh over the whole image, least squares
//! over every point read η 16 % high at 3 m, 31 % at 4 m, 90 % at 6 m), the background
//! past an obstacle's edge, and points Lucas–Kanade lost on an edge.
//! So the fit is on the points of the dominant surface, the one most points agree on. Seven
//! candidate fits are made: over every point and over each third of the mesh by x and by
//! y (an obstacle's edge or the floor's line splits the mesh along one axis, so one third
//! at least lies on a single surface). The flow's noise σ is read off the candidate that
//! fits best, from the quarter of its points it fits best (a Rayleigh quantile: robust to
//! the three quarters lying elsewhere), and a point agrees with a fit when its residual
//! |OF_i − V̄ − η p_i| is within `residual_sigmas` σ (or `min_residual_bound_px_s`,
//! whichever is larger). The candidate most points agree with starts the fit (ties: the
//! one with the smaller quarter residual); the least squares are then redone on the points
//! that agree, up to [`FIT_ITERATIONS`] times or until the set stops changing. The
//! majority wins: beside an obstacle's edge, V̄ switches from the obstacle's flow to the
//! background's in one frame, when the edge crosses the middle of the mesh, the optical
//! axis, which is what the avoidance alarms need (eq. 23–26); and the fit does not bridge
//! the two with a false expansion.
//!
//! Continuity. Where an edge stays in the middle of the mesh (climbing beside a vertical
//! edge, a slide stopped at one), the two surfaces hold about half the points each, and the
//! majority flips with the noise from frame to frame: V̄ then jumps between the two
//! surfaces' flows, which the avoidance alarms read as rises and falls. So the start
//! nearest the previous frame's fit keeps its surface while its points are at least
//! 1 / (1 + `hold_margin`) of the most any other start has: a surface taking over must
//! hold `hold_margin` more points than the one held (50 %: 60 % of the points, an edge
//! moving across the mesh past its middle by a tenth of its width; 25 % still let a drift
//! of a few centimetres beside a recess's edge switch surfaces, which read as S4 on the
//! course's low wall, seed 3). The held start is the one whose V̄ and η are nearest the
//! previous fit's, this frame's own fit of that surface (its flow may have moved past the
//! residual bound since); a stale fit (after a gap) matches no start well and costs only
//! the margin.
//!
//! Latency. The flows are means over the tracker's baseline, so the fit gives η at the
//! middle of it. At constant speed, the paper's premise for η (section V: "the
//! time-to-contact has not the same signification when the forward velocity is not
//! constant"), the time-to-contact 1/η decreases by one second per second, so η at the
//! frame, Δ later, is η / (1 − η Δ) ([`eta_ahead`]). Decelerating, this reads high: on the
//! safe side for S_o.
//!
//! Alarm S_o (eq. 20: "∃T, η(T) > ε_obs"). Raised once η has exceeded ε_obs on
//! `confirm_samples` consecutive samples, none more than `max_gap_s` after the previous
//! one (a single noisy frame does not stop the vehicle); then latched, as the ∃ of
//! eq. 20 reads, until [`ObstacleAlarm::reset`]. So that the confirmation does not make
//! the alarm late, each sample is compared as η will be `confirm_samples` sample
//! intervals later ([`eta_ahead`]): at constant speed the alarm rises just before η itself
//! reaches ε_obs, i.e. just before the obstacle is V/ε_obs away.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::{
    ConfigError, FlowSample, InputError, SampleError, at_least, check_samples, positive, within,
};

const SECTION: &str = "vision.obstacle";
const FIT_SECTION: &str = "vision.ttc";

/// The most rounds of rejection and refit.
pub const FIT_ITERATIONS: usize = 4;

/// The quarter quantile of a Rayleigh distribution of unit σ, √(−2 ln 0.75).
const RAYLEIGH_QUARTER: f64 = 0.758_528_4;

/// The `q` quantile of some values, at least one (the nearest rank below).
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut values = values.to_vec();
    let rank = ((values.len() - 1) as f64 * q) as usize;
    *values.select_nth_unstable_by(rank, f64::total_cmp).1
}

/// The `[vision.ttc]` section: the outlier rejection of the fit of eq. 16.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TtcConfig {
    /// A point is kept while its residual is within this many σ of the flow's noise (3.5
    /// keeps 99.8 % of the good points).
    pub residual_sigmas: f64,
    /// The smallest residual bound, px/s.
    pub min_residual_bound_px_s: f64,
    /// Fewer points kept than this and the frame gives no fit.
    pub min_inliers: usize,
    /// How many more points (a share) another surface must hold to take over from the one
    /// the previous frame's fit was on.
    pub hold_margin: f64,
}

impl Default for TtcConfig {
    fn default() -> Self {
        Self {
            residual_sigmas: 3.5,
            min_residual_bound_px_s: 0.5,
            min_inliers: 10,
            hold_margin: 0.5,
        }
    }
}

impl TtcConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        within(
            FIT_SECTION,
            "residual_sigmas",
            self.residual_sigmas,
            1.0,
            f64::INFINITY,
        )?;
        positive(
            FIT_SECTION,
            "min_residual_bound_px_s",
            self.min_residual_bound_px_s,
        )?;
        at_least(FIT_SECTION, "min_inliers", self.min_inliers, 3)?;
        within(FIT_SECTION, "hold_margin", self.hold_margin, 0.0, 10.0)
    }
}

/// Eq. 16–19 on one pair of frames.
#[derive(Debug, Clone, PartialEq)]
pub struct TtcEstimate {
    /// η = V̄_OFx, the inverse time-to-contact at the middle of the pair, 1/s: positive
    /// when closing in.
    pub eta_per_s: f64,
    /// η's standard error, 1/s.
    pub eta_std_per_s: f64,
    /// V̄ = (V̄_OFy, V̄_OFz), the translational flow at the principal point, px/s.
    pub translation_px_s: Vector2<f64>,
    /// p_foe = −V̄ / η, px from the principal point; `None` when η is not significant.
    pub focus_px: Option<Vector2<f64>>,
    /// K_η, the RMS distance of the points kept from their centroid, px.
    pub k_eta_px: f64,
    /// √(mean |OF_i − V̄ − η p_i|²) over the points kept, px/s.
    pub residual_rms_px_s: f64,
    /// Whether each input point was kept.
    pub inliers: Vec<bool>,
}

impl TtcEstimate {
    /// How many points were kept.
    pub fn inlier_count(&self) -> usize {
        self.inliers.iter().filter(|&&kept| kept).count()
    }
}

/// Eq. 16's least squares over the points `kept`: (η, V̄, K_η², Σ|r|², n).
fn least_squares(
    samples: &[FlowSample],
    kept: &[bool],
) -> Result<(f64, Vector2<f64>, f64, f64, usize), InputError> {
    let used = || {
        samples
            .iter()
            .zip(kept)
            .filter(|(_, k)| **k)
            .map(|(s, _)| s)
    };
    let n = used().count();
    let count = n as f64;
    let mean_p = used().map(|s| s.position_px).sum::<Vector2<f64>>() / count;
    let mean_f = used().map(|s| s.flow_px_s).sum::<Vector2<f64>>() / count;
    let (spp, spf) = used().fold((0.0, 0.0), |(spp, spf), s| {
        let dp = s.position_px - mean_p;
        (
            spp + dp.norm_squared(),
            spf + dp.dot(&(s.flow_px_s - mean_f)),
        )
    });
    if spp <= 1e-12 * count * mean_p.norm_squared().max(1.0) {
        return Err(InputError::CoincidentPoints);
    }
    let eta = spf / spp;
    let translation = mean_f - eta * mean_p;
    let residual2 = used()
        .map(|s| (s.flow_px_s - translation - eta * s.position_px).norm_squared())
        .sum();
    Ok((eta, translation, spp / count, residual2, n))
}

/// Which points lie in each third of the mesh by x, then each third by y (sorted by
/// position): the blocks the robust start is sought in.
fn thirds(samples: &[FlowSample]) -> Vec<Vec<bool>> {
    let n = samples.len();
    let mut blocks = Vec::with_capacity(6);
    for axis in 0..2 {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            samples[a].position_px[axis].total_cmp(&samples[b].position_px[axis])
        });
        for third in 0..3 {
            let mut mask = vec![false; n];
            for &i in &order[third * n / 3..(third + 1) * n / 3] {
                mask[i] = true;
            }
            blocks.push(mask);
        }
    }
    blocks
}

/// The residual norms |OF_i − V̄ − η p_i|.
fn residuals(samples: &[FlowSample], eta: f64, translation: Vector2<f64>) -> Vec<f64> {
    samples
        .iter()
        .map(|s| (s.flow_px_s - translation - eta * s.position_px).norm())
        .collect()
}

/// Fits eq. 16 to the derotated flows on the mesh, on the points of the dominant surface;
/// `previous`, the last frame's fit, keeps its surface unless another holds `hold_margin`
/// more points.
pub fn estimate_ttc(
    samples: &[FlowSample],
    config: &TtcConfig,
    previous: Option<&TtcEstimate>,
) -> Result<TtcEstimate, InputError> {
    check_samples(samples, config.min_inliers.max(3))?;
    let too_few = |got| InputError::TooFewPoints {
        got,
        needed: config.min_inliers,
    };
    // The noise: the best-fitting start's best quarter of residuals, as a Rayleigh
    // distribution's quarter quantile (σ √(−2 ln 0.75)).
    let starts: Vec<(f64, Vector2<f64>, Vec<f64>, f64)> =
        std::iter::once(vec![true; samples.len()])
            .chain(thirds(samples))
            .filter_map(|mask| least_squares(samples, &mask).ok())
            .map(|(eta, translation, ..)| {
                let r = residuals(samples, eta, translation);
                let quarter = quantile(&r, 0.25);
                (eta, translation, r, quarter)
            })
            .collect();
    let sigma = starts.iter().map(|s| s.3).fold(f64::INFINITY, f64::min) / RAYLEIGH_QUARTER;
    if !sigma.is_finite() {
        return Err(InputError::CoincidentPoints);
    }
    let bound = (config.residual_sigmas * sigma).max(config.min_residual_bound_px_s);
    // The start: the most points within the bound (the held surface's counted 1 + margin
    // times), then the least quarter residual. The held surface is the start whose flow
    // is nearest the previous fit's over the mesh (|ΔV̄| + K_η |Δη|): this frame's own
    // fit of it, as its flow may have moved past the bound since.
    let held = previous.and_then(|fit| {
        let distance = |(eta, translation, ..): &(f64, Vector2<f64>, Vec<f64>, f64)| {
            (translation - fit.translation_px_s).norm() + fit.k_eta_px * (eta - fit.eta_per_s).abs()
        };
        (0..starts.len()).min_by(|&a, &b| distance(&starts[a]).total_cmp(&distance(&starts[b])))
    });
    let Some((_, _, mut eta, mut translation)) = starts
        .into_iter()
        .enumerate()
        .map(|(k, (eta, translation, r, quarter))| {
            let weight = if held == Some(k) {
                1.0 + config.hold_margin
            } else {
                1.0
            };
            let consensus = r.iter().filter(|&&r| r <= bound).count() as f64 * weight;
            (consensus, quarter, eta, translation)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)))
    else {
        return Err(InputError::CoincidentPoints);
    };
    let mut kept = vec![true; samples.len()];
    let mut fit = None;
    for _ in 0..FIT_ITERATIONS {
        let next: Vec<bool> = residuals(samples, eta, translation)
            .iter()
            .map(|&r| r <= bound)
            .collect();
        if fit.is_some() && next == kept {
            break;
        }
        kept = next;
        let n = kept.iter().filter(|&&k| k).count();
        if n < config.min_inliers {
            return Err(too_few(n));
        }
        let result = least_squares(samples, &kept)?;
        (eta, translation) = (result.0, result.1);
        fit = Some(result);
    }
    let Some((eta, translation, k_eta2, residual2, n)) = fit else {
        return Err(too_few(0));
    };
    // Three parameters from 2n residual components.
    let sigma2 = residual2 / (2 * n).saturating_sub(3).max(1) as f64;
    let eta_std = (sigma2 / (k_eta2 * n as f64)).sqrt();
    Ok(TtcEstimate {
        eta_per_s: eta,
        eta_std_per_s: eta_std,
        translation_px_s: translation,
        focus_px: (eta.abs() > 3.0 * eta_std).then(|| -translation / eta),
        k_eta_px: k_eta2.sqrt(),
        residual_rms_px_s: (residual2 / n as f64).sqrt(),
        inliers: kept,
    })
}

/// η of the left (image x < 0: body −Y) and right halves of the mesh, each fitted on all of
/// its own points with eq. 16's least squares: which side is nearer, for the choice of the
/// avoidance side (section IV-C). `None` when a half has fewer than three points or no
/// spread.
pub fn half_etas(samples: &[FlowSample]) -> Option<[f64; 2]> {
    let fit = |left: bool| {
        let mask: Vec<bool> = samples
            .iter()
            .map(|s| (s.position_px.x < 0.0) == left)
            .collect();
        if mask.iter().filter(|&&m| m).count() < 3 {
            return None;
        }
        least_squares(samples, &mask).ok().map(|r| r.0)
    };
    Some([fit(true)?, fit(false)?])
}

/// η `ahead_s` after the time it was measured for, at constant speed (1/η, the
/// time-to-contact, decreasing at 1 s/s): η / (1 − η Δ). Within a time-to-contact of 2 Δ
/// the extrapolation is not trusted further: η is at most doubled.
pub fn eta_ahead(eta_per_s: f64, ahead_s: f64) -> f64 {
    eta_per_s / (1.0 - eta_per_s * ahead_s).max(0.5)
}

/// The `[vision.obstacle]` section: S_o of eq. 20.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleAlarmConfig {
    /// ε_obs: the η above which an obstacle is too close, 1/s.
    pub eta_threshold_per_s: f64,
    /// Consecutive samples above ε_obs that raise S_o.
    pub confirm_samples: usize,
    /// A longer gap between samples restarts the count, s.
    pub max_gap_s: f64,
    /// A fit whose η has a standard error above this share of ε_obs gives no η (unknown):
    /// within two such errors it could not tell η = 0 from the alarm.
    pub max_eta_std_ratio: f64,
}

impl Default for ObstacleAlarmConfig {
    fn default() -> Self {
        Self {
            eta_threshold_per_s: 0.25,
            confirm_samples: 3,
            max_gap_s: 0.2,
            max_eta_std_ratio: 0.25,
        }
    }
}

impl ObstacleAlarmConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "eta_threshold_per_s", self.eta_threshold_per_s)?;
        at_least(SECTION, "confirm_samples", self.confirm_samples, 1)?;
        positive(SECTION, "max_gap_s", self.max_gap_s)?;
        positive(SECTION, "max_eta_std_ratio", self.max_eta_std_ratio)
    }
}

/// S_o of eq. 20, fed one η at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleAlarm {
    config: ObstacleAlarmConfig,
    last_t_s: Option<f64>,
    above: usize,
    raised: bool,
}

impl ObstacleAlarm {
    /// A lowered alarm.
    pub fn new(config: ObstacleAlarmConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            last_t_s: None,
            above: 0,
            raised: false,
        })
    }

    /// Takes η at `t_s`; gives whether S_o is raised. A rejected sample changes nothing.
    pub fn update(&mut self, t_s: f64, eta_per_s: f64) -> Result<bool, SampleError> {
        if !t_s.is_finite() || !eta_per_s.is_finite() {
            return Err(SampleError::NonFinite);
        }
        let mut interval_s = 0.0;
        if let Some(previous_s) = self.last_t_s {
            if t_s <= previous_s {
                return Err(SampleError::TimeNotIncreasing { t_s, previous_s });
            }
            interval_s = t_s - previous_s;
            if interval_s > self.config.max_gap_s {
                self.above = 0;
                interval_s = 0.0;
            }
        }
        self.last_t_s = Some(t_s);
        let confirm_s = self.config.confirm_samples as f64 * interval_s;
        self.above = if eta_ahead(eta_per_s, confirm_s) > self.config.eta_threshold_per_s {
            self.above + 1
        } else {
            0
        };
        self.raised |= self.above >= self.config.confirm_samples;
        Ok(self.raised)
    }

    /// Whether S_o is raised.
    pub fn is_raised(&self) -> bool {
        self.raised
    }

    /// Lowers the alarm and forgets the samples (a new frontal displacement).
    pub fn reset(&mut self) {
        self.last_t_s = None;
        self.above = 0;
        self.raised = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{Noise, grid};

    const F: f64 = 200.0;

    /// Eq. 2 for a fronto-parallel wall at `depth_m`: the camera moves at `v_m_s` (x, y in
    /// the image plane, z along the optical axis).
    fn wall(v_m_s: [f64; 3], depth_m: f64, noise_px_s: f64, seed: u64) -> Vec<FlowSample> {
        let mut noise = Noise::new(seed);
        let [vx, vy, vz] = v_m_s;
        grid(9, 7, 20.0, [0.0, 0.0])
            .into_iter()
            .map(|[x, y]| {
                let flow = [
                    (-F * vx + x * vz) / depth_m + noise.gauss(noise_px_s),
                    (-F * vy + y * vz) / depth_m + noise.gauss(noise_px_s),
                ];
                FlowSample::new([x, y], flow)
            })
            .collect()
    }

    fn fit(samples: &[FlowSample]) -> TtcEstimate {
        estimate_ttc(samples, &TtcConfig::default(), None).unwrap()
    }

    #[test]
    fn a_wall_gives_its_focus_and_time_to_contact() {
        // 2 m/s at a wall 4 m away: TTC 2 s. The focus is f (V_x, V_y) / V_z = (30, −20) px.
        let e = fit(&wall([0.3, -0.2, 2.0], 4.0, 0.2, 1));
        let focus = e.focus_px.unwrap();
        assert!((focus - Vector2::new(30.0, -20.0)).norm() < 1.0, "{e:?}");
        assert!((e.eta_per_s / 0.5 - 1.0).abs() < 0.01, "{e:?}");
        assert!(e.eta_std_per_s < 0.005, "{e:?}");
        assert!(e.residual_rms_px_s < 0.5, "{e:?}");
        // V̄ of eq. 16 is −f V / D along the image axes.
        assert!(
            (e.translation_px_s - Vector2::new(-15.0, 10.0)).norm() < 0.2,
            "{e:?}"
        );
        assert_eq!(e.inlier_count(), 63);
    }

    #[test]
    fn k_eta_is_the_mesh_spread_so_a_centred_focus_is_exact() {
        let e = fit(&wall([0.0, 0.0, 1.5], 3.0, 0.0, 2));
        assert!(e.focus_px.unwrap().norm() < 1e-9, "{e:?}");
        assert!((e.eta_per_s - 0.5).abs() < 1e-12, "{e:?}");
        let points = grid(9, 7, 20.0, [0.0, 0.0]);
        let rms = (points.iter().map(|[x, y]| x * x + y * y).sum::<f64>() / 63.0).sqrt();
        assert!((e.k_eta_px - rms).abs() < 1e-9);
        // Off-centre too.
        let e = fit(&wall([0.5, 0.25, 1.0], 2.0, 0.0, 3));
        assert!((e.eta_per_s - 0.5).abs() < 1e-12, "{e:?}");
        assert!((e.focus_px.unwrap() - Vector2::new(100.0, 50.0)).norm() < 1e-9);
    }

    #[test]
    fn moving_away_is_negative_and_sideways_has_no_focus() {
        let e = fit(&wall([0.0, 0.0, -1.0], 2.0, 0.0, 4));
        assert!((e.eta_per_s + 0.5).abs() < 1e-12, "{e:?}");
        let e = fit(&wall([1.0, 0.0, 0.0], 2.0, 0.3, 5));
        assert!(e.eta_per_s.abs() < 3.0 * e.eta_std_per_s, "{e:?}");
        assert_eq!(e.focus_px, None);
        assert!((e.translation_px_s - Vector2::new(-100.0, 0.0)).norm() < 0.2);
        let still = vec![FlowSample::new([1.0, 1.0], [0.0, 0.0]); 12];
        assert_eq!(
            estimate_ttc(&still, &TtcConfig::default(), None),
            Err(InputError::CoincidentPoints)
        );
    }

    #[test]
    fn the_floor_below_a_far_wall_is_left_out() {
        // 1 m above the floor, 4 m from the wall at 0.5 m/s: the wall's foot is f/4 = 50 px
        // below the axis, and a floor point y px below it is at depth f/y, expanding at
        // V y / f, faster than the wall's V / 4.
        let (v, d, h) = (0.5, 4.0, 1.0);
        let mut noise = Noise::new(6);
        let samples: Vec<FlowSample> = grid(12, 9, 16.0, [0.0, 20.0])
            .into_iter()
            .map(|[x, y]| {
                let eta = if y > F * h / d {
                    v * y / (F * h)
                } else {
                    v / d
                };
                FlowSample::new(
                    [x, y],
                    [eta * x + noise.gauss(0.1), eta * y + noise.gauss(0.1)],
                )
            })
            .collect();
        let e = fit(&samples);
        assert!((e.eta_per_s / (v / d) - 1.0).abs() < 0.01, "{e:?}");
        // The two rows well below the foot are out; the wall's rows are in.
        for (s, kept) in samples.iter().zip(&e.inliers) {
            assert!(s.position_px.y < 60.0 || !kept, "{s:?}");
            assert!(s.position_px.y > 50.0 || *kept, "{s:?}");
        }
        // Least squares over every point read about 20 % high.
        let all = least_squares(&samples, &vec![true; samples.len()])
            .unwrap()
            .0;
        assert!(all / (v / d) > 1.15, "{all}");
    }

    /// A 12 × 9 mesh sliding past a box's edge: the box (−40 px/s) on the columns left of
    /// `edge_px`, the far background (−8 px/s) right of it, noise of `seed`.
    fn beside_an_edge(edge_px: f64, seed: u64) -> Vec<FlowSample> {
        let mut noise = Noise::new(seed);
        grid(12, 9, 16.0, [0.0, 0.0])
            .into_iter()
            .map(|[x, y]| {
                let flow = if x < edge_px { -40.0 } else { -8.0 };
                FlowSample::new([x, y], [flow + noise.gauss(0.3), noise.gauss(0.3)])
            })
            .collect()
    }

    #[test]
    fn beside_an_edge_the_larger_surface_gives_the_flow_with_no_false_expansion() {
        for (edge_px, near) in [(24.0, true), (8.0, true), (-8.0, false), (-40.0, false)] {
            let e = fit(&beside_an_edge(edge_px, 7));
            let want = if near { -40.0 } else { -8.0 };
            assert!(
                (e.translation_px_s.x - want).abs() < 0.2,
                "{edge_px}: {e:?}"
            );
            assert!(e.eta_per_s.abs() < 0.005, "{edge_px}: {e:?}");
        }
    }

    #[test]
    fn an_edge_held_in_the_middle_keeps_its_surface_until_another_takes_over() {
        // A box (−40 px/s) left of the mesh's two middle columns, the background (−8 px/s)
        // right of them; each of the middle columns' 18 points sees either (the edge is
        // between them, under the trackers' windows), at random each frame. Both flows grow
        // by 5 % a frame (the vehicle speeding up): more than the residual bound.
        let frame = |edge_px: f64, seed: u64| -> Vec<FlowSample> {
            let mut noise = Noise::new(seed);
            grid(12, 9, 16.0, [0.0, 0.0])
                .into_iter()
                .map(|[x, y]| {
                    let near = if x.abs() < edge_px {
                        noise.gauss(1.0) < 0.0
                    } else {
                        x < 0.0
                    };
                    let flow = if near { -40.0 } else { -8.0 } * 1.05f64.powi(seed as i32);
                    FlowSample::new([x, y], [flow + noise.gauss(0.3), noise.gauss(0.3)])
                })
                .collect()
        };
        let config = TtcConfig::default();
        let surfaces = |held: bool| {
            let mut previous: Option<TtcEstimate> = None;
            (0..40)
                .map(|seed| {
                    let fit = estimate_ttc(&frame(10.0, seed), &config, previous.as_ref()).unwrap();
                    let flow = fit.translation_px_s.x;
                    if held {
                        previous = Some(fit);
                    }
                    flow
                })
                .collect::<Vec<f64>>()
        };
        let changes = |flows: &[f64]| {
            flows
                .windows(2)
                .filter(|w| !(2.0 / 3.0..1.5).contains(&(w[1] / w[0])))
                .count()
        };
        // Frame by frame the majority flips; held, it stays on the first frame's surface.
        assert!(changes(&surfaces(false)) >= 10, "{:?}", surfaces(false));
        let held = surfaces(true);
        assert_eq!(changes(&held), 0, "{held:?}");
        // Once the other surface holds a clear majority (8 columns of 12, 9 of 12), it
        // takes over.
        let first = estimate_ttc(&frame(10.0, 0), &config, None).unwrap();
        let (edge_px, other) = if first.translation_px_s.x < -24.0 {
            (-40.0, -8.0)
        } else {
            (40.0, -40.0)
        };
        let taken = estimate_ttc(&beside_an_edge(edge_px, 50), &config, Some(&first)).unwrap();
        assert!((taken.translation_px_s.x - other).abs() < 0.5, "{taken:?}");
    }

    #[test]
    fn bad_meshes_are_errors() {
        let config = TtcConfig::default();
        assert_eq!(
            estimate_ttc(&wall([0.0, 0.0, 1.0], 2.0, 0.0, 6)[..9], &config, None),
            Err(InputError::TooFewPoints {
                got: 9,
                needed: config.min_inliers
            })
        );
        let mut nan = wall([0.0, 0.0, 1.0], 2.0, 0.0, 6);
        nan[0].flow_px_s.y = f64::NAN;
        assert_eq!(
            estimate_ttc(&nan, &config, None),
            Err(InputError::NonFinite)
        );
        let bad = TtcConfig {
            residual_sigmas: 0.5,
            ..config
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn eta_ahead_is_exact_at_constant_speed() {
        // 0.5 m/s at a wall 4 m away at t = 0: η(t) = V / (4 − V t).
        let eta = |t: f64| 0.5 / (4.0 - 0.5 * t);
        for (t, ahead) in [(0.0, 0.133), (5.0, 0.05), (7.0, 0.017)] {
            assert!((eta_ahead(eta(t), ahead) - eta(t + ahead)).abs() < 1e-12);
        }
        // Moving away, and nothing ahead.
        assert!((eta_ahead(-0.25, 0.1) + 0.25 / 1.025).abs() < 1e-12);
        assert_eq!(eta_ahead(0.0, 0.1), 0.0);
        // Within twice the delay of contact: doubled at most.
        assert_eq!(eta_ahead(8.0, 0.1), 16.0);
    }

    #[test]
    fn s_o_waits_for_the_confirmation_count_then_latches() {
        let config = ObstacleAlarmConfig::default();
        let mut alarm = ObstacleAlarm::new(config).unwrap();
        let dt = 1.0 / 30.0;
        let high = config.eta_threshold_per_s * 1.2;
        let mut t = 0.0;
        let mut feed = |alarm: &mut ObstacleAlarm, eta: f64| {
            t += dt;
            alarm.update(t, eta).unwrap()
        };
        // Above, above, a dip: the count restarts.
        assert!(!feed(&mut alarm, high));
        assert!(!feed(&mut alarm, high));
        assert!(!feed(&mut alarm, config.eta_threshold_per_s * 0.9));
        for _ in 1..config.confirm_samples {
            assert!(!feed(&mut alarm, high));
        }
        assert!(feed(&mut alarm, high));
        assert!(feed(&mut alarm, 0.0), "S_o latches");
        alarm.reset();
        assert!(!alarm.is_raised());
        assert!(!feed(&mut alarm, high));
    }

    #[test]
    fn each_half_of_the_mesh_gets_its_own_eta() {
        // A wall at 2 m on the left half, a box at 1 m on the right, closing in at 0.5 m/s:
        // η = V/d on each side.
        let samples: Vec<FlowSample> = grid(8, 6, 20.0, [0.0, 0.0])
            .into_iter()
            .map(|p| {
                let eta = if p[0] < 0.0 { 0.25 } else { 0.5 };
                FlowSample::new(p, [eta * p[0], eta * p[1]])
            })
            .collect();
        let [left, right] = half_etas(&samples).unwrap();
        assert!(
            (left - 0.25).abs() < 1e-9 && (right - 0.5).abs() < 1e-9,
            "{left} {right}"
        );
        assert_eq!(half_etas(&samples[..2]), None);
    }

    #[test]
    fn s_o_anticipates_its_confirmation_and_rises_just_before_the_stop_distance() {
        let config = ObstacleAlarmConfig::default();
        let (speed_m_s, dt) = (0.5, 1.0 / 30.0);
        let stop_m = speed_m_s / config.eta_threshold_per_s;
        let mut alarm = ObstacleAlarm::new(config).unwrap();
        let distance = |k: usize| 3.0 - speed_m_s * dt * k as f64;
        let raised = (1..200)
            .find(|&k| {
                alarm
                    .update(k as f64 * dt, speed_m_s / distance(k))
                    .unwrap()
            })
            .unwrap();
        let at_m = distance(raised);
        assert!(
            at_m >= stop_m && at_m < stop_m + speed_m_s * dt,
            "raised at {at_m} m"
        );
    }

    #[test]
    fn s_o_restarts_its_count_after_a_gap_and_rejects_bad_samples() {
        let config = ObstacleAlarmConfig::default();
        let mut alarm = ObstacleAlarm::new(config).unwrap();
        let high = config.eta_threshold_per_s * 2.0;
        assert!(!alarm.update(0.0, high).unwrap());
        assert!(!alarm.update(0.03, high).unwrap());
        assert!(!alarm.update(0.03 + config.max_gap_s * 1.5, high).unwrap());
        assert_eq!(
            alarm.update(0.3, high),
            Err(SampleError::TimeNotIncreasing {
                t_s: 0.3,
                previous_s: 0.03 + config.max_gap_s * 1.5
            })
        );
        assert_eq!(alarm.update(1.0, f64::NAN), Err(SampleError::NonFinite));
        assert!(!alarm.update(0.36, high).unwrap());
        assert!(alarm.update(0.39, high).unwrap());
    }
}
