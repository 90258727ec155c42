//! The focus of expansion from where the flows point, for placing each point across the way
//! (not in the paper; issue 24).
//!
//! Why. Eq. 17 puts the focus at −V̄ / η of the dominant fit (eq. 16), which is exact for
//! one fronto-parallel surface. Over surfaces at different depths the fit tilts: a side
//! wall's depth grows towards the middle of the view, and its flow with it falls off as
//! x² rather than x. Flying straight beside one wall 0.6 m aside, the fit put the focus
//! 12 px from the true one (median over 9 s; 8–14 px), away from the wall, where the flows'
//! lines met within 1.5 px of it (a rendered flight, `bench render`); in a gap beside a
//! box, 7 px towards the side wall (evaluation world `corridors-1171`). Each point is
//! placed across the way from its own η_i about the focus ([`super::path`]): the column
//! 40 px out, with the focus 7 px towards it, read its η_i a fifth high, the wall 0.63 m
//! aside 0.5 m aside, inside the path, and S_o stopped the vehicle in the gap.
//!
//! How. With the rotation taken out, every flow points away from the focus whatever the
//! depth (eq. 18: OF_i = η_i (p_i − p_foe)), so the focus is where the flows' lines meet.
//! It minimises Σ r_i², r_i = OF_i × (p_i − p_foe) / |p_i − p_foe| the flow's component
//! across the direction from the focus to p_i, whose error is the flow's noise across, the
//! same for a near point and a far one. r_i is linear in p_foe but for its denominator,
//! taken from the estimate before: the least squares are redone [`ROUNDS`] times from the
//! dominant fit's focus, each round on the points flowing away from the focus, and from the
//! second on without those whose |r_i| is beyond `focus_residual_sigmas` of the residuals'
//! robust σ (median |r_i| / 0.6745: tracking errors, as at an occluding edge). The focus is
//! kept when its standard error is within `max_focus_std_px` on both axes (about 1 px
//! flying ahead at 0.45 m/s; hovering, there is no focus to find), else the fit's stands.

use nalgebra::{Matrix2, Vector2};

use super::FlowSample;
use super::path::PathConfig;

/// Rounds of the least squares.
pub const ROUNDS: usize = 4;

/// Fewer points kept than this and there is no focus.
pub const MIN_POINTS: usize = 8;

/// The median of |r| over the σ of a normal distribution.
const MAD_PER_SIGMA: f64 = 0.674_489_75;

/// Point `s`'s row of the least squares about the focus `focus_px`: r = a · p_foe − c,
/// with a = (OF_y, −OF_x) / |d| and c = (OF_y x − OF_x y) / |d|, d = p − `focus_px` (at
/// least `min_offset_px` long); and whether the flow points away from the focus.
fn row(s: &FlowSample, focus_px: Vector2<f64>, min_offset_px: f64) -> (Vector2<f64>, f64, bool) {
    let (p, flow) = (s.position_px, s.flow_px_s);
    let offset = p - focus_px;
    let per_length = 1.0 / offset.norm().max(min_offset_px);
    let a = Vector2::new(flow.y, -flow.x) * per_length;
    let c = (flow.y * p.x - flow.x * p.y) * per_length;
    (a, c, flow.dot(&offset) > 0.0)
}

/// The focus of expansion, px from the principal point, where the derotated flows
/// `samples` point from, starting from `start_px` (the dominant fit's focus); `None` when
/// too few points flow away from it or it is not known to `max_focus_std_px`.
pub fn focus_of_flows(
    samples: &[FlowSample],
    start_px: Vector2<f64>,
    config: &PathConfig,
) -> Option<Vector2<f64>> {
    let mut focus = start_px;
    let mut bound = f64::INFINITY;
    let mut fit = None;
    for round in 0..ROUNDS {
        let rows: Vec<_> = samples
            .iter()
            .map(|s| row(s, focus, config.min_offset_px))
            .filter(|(a, c, away)| *away && (a.dot(&focus) - c).abs() <= bound)
            .map(|(a, c, _)| (a, c))
            .collect();
        if rows.len() < MIN_POINTS {
            return None;
        }
        let normal: Matrix2<f64> = rows.iter().map(|(a, _)| a * a.transpose()).sum();
        let right: Vector2<f64> = rows.iter().map(|(a, c)| a * *c).sum();
        let inverse = normal.try_inverse()?;
        focus = inverse * right;
        let residuals: Vec<f64> = rows.iter().map(|(a, c)| a.dot(&focus) - c).collect();
        if round + 1 < ROUNDS {
            let mut magnitudes: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
            let mid = magnitudes.len() / 2;
            let median = *magnitudes.select_nth_unstable_by(mid, f64::total_cmp).1;
            bound = config.focus_residual_sigmas * median / MAD_PER_SIGMA;
        }
        fit = Some((inverse, residuals));
    }
    let (inverse, residuals) = fit?;
    let variance = residuals.iter().map(|r| r * r).sum::<f64>() / (residuals.len() - 2) as f64;
    let known = (0..2).all(|k| (variance * inverse[(k, k)]).sqrt() <= config.max_focus_std_px);
    (known && focus.iter().all(|v| v.is_finite())).then_some(focus)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::vision::testing::FRONT_FOCAL_PX as FOCAL_PX;

    /// `cam_f`'s mesh (every 16 px, ±88 by ±32 px) flying through a corridor with the focus
    /// at `focus_px`: side walls `walls_m` aside (left, right), a far wall 8 m ahead, the
    /// floor 1 m below, at 0.5 m/s ahead. Each point's flow is η_i (p_i − p_foe), η_i its
    /// own surface's (the walls' depths from the ray through p_i).
    fn corridor(focus_px: Vector2<f64>, walls_m: [f64; 2]) -> Vec<FlowSample> {
        let mut samples = Vec::new();
        for i in -5..=5 {
            for j in -2..=2 {
                let p = Vector2::new(8.0 + 16.0 * f64::from(i), 16.0 * f64::from(j));
                let wall_m = if p.x < 0.0 { walls_m[0] } else { walls_m[1] };
                let depths = [
                    8.0,
                    FOCAL_PX * wall_m / p.x.abs(),
                    if p.y > 0.0 {
                        FOCAL_PX / p.y
                    } else {
                        f64::INFINITY
                    },
                ];
                let depth = depths.into_iter().fold(f64::INFINITY, f64::min);
                samples.push(FlowSample {
                    position_px: p,
                    flow_px_s: (p - focus_px) * (0.5 / depth),
                });
            }
        }
        samples
    }

    #[test]
    fn the_flows_meet_at_the_focus_whatever_the_depths() {
        let config = PathConfig::default();
        for focus in [Vector2::zeros(), Vector2::new(12.0, -8.0)] {
            let samples = corridor(focus, [0.6, 1.5]);
            // From a start as far off as the dominant fit's was beside a wall.
            let found = focus_of_flows(&samples, focus + Vector2::new(-14.0, 3.0), &config)
                .expect("a focus");
            assert!((found - focus).norm() < 1e-6, "{found} for {focus}");
        }
    }

    #[test]
    fn tracking_errors_and_noise_move_it_little() {
        let config = PathConfig::default();
        let focus = Vector2::new(5.0, -10.0);
        let mut samples = corridor(focus, [0.6, 0.6]);
        // Noise of 0.3 px/s, a fixed pseudo-random sequence, and every seventh point's flow
        // turned across, as Lucas–Kanade's are on an occluding edge.
        let mut state = 12_345_u64;
        let mut noise = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.6
        };
        for (k, s) in samples.iter_mut().enumerate() {
            s.flow_px_s += Vector2::new(noise(), noise());
            if k % 7 == 0 {
                s.flow_px_s = Vector2::new(-s.flow_px_s.y, s.flow_px_s.x) * 3.0;
            }
        }
        let found = focus_of_flows(&samples, Vector2::zeros(), &config).expect("a focus");
        assert!((found - focus).norm() < 1.5, "{found}");
    }

    #[test]
    fn hovering_or_too_few_points_there_is_none() {
        let config = PathConfig::default();
        // Hovering: the flows are the noise alone.
        let mut state = 7_u64;
        let still: Vec<FlowSample> = corridor(Vector2::zeros(), [0.6, 0.6])
            .into_iter()
            .map(|s| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                let a = (state >> 11) as f64 / (1u64 << 53) as f64;
                FlowSample {
                    flow_px_s: Vector2::new(a - 0.5, 0.5 - a * a) * 0.4,
                    ..s
                }
            })
            .collect();
        assert_eq!(focus_of_flows(&still, Vector2::zeros(), &config), None);
        let few = &corridor(Vector2::zeros(), [0.6, 0.6])[..MIN_POINTS - 1];
        assert_eq!(focus_of_flows(few, Vector2::zeros(), &config), None);
    }
}
