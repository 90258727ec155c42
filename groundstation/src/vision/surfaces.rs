//! Two surfaces under `cam_d`, expressed at the sonar's depth (not in the paper; issue 24).
//!
//! Why. A flow is −f V / Z: one speed gives as many flows as there are depths in view. Past
//! the far edge of a low wall at 2.8 m (`course-plain`, seed 2), `cam_d` saw the wall's top
//! 1 m below behind it and the floor beyond, and the gate's median went from one surface
//! to the other from frame to frame: −20 to −74 px/s at one speed. The reference, scaled to
//! the floor's height, asked for a third of the cruise of the top's flow; the speed loop,
//! its gains scaled to the sonar's range, braked and surged between 0 and 0.6 m/s, and the
//! path's η read a side wall 0.5 m away as ahead (a false S_o).
//!
//! How. Over a step of the surface the ground station knows both depths
//! ([`crate::perception`]): the sonar's range Z_s to the surface it sees, and Z_o, the
//! other surface's (the floor, from the steps added up; after the step back down, the top
//! just left). A point on the other surface flows Z_s / Z_o times what it would on the
//! sonar's, so along the median flow's direction u the logarithms ln(d_i · u) of the
//! derotated flows fall in two windows L = |ln(Z_o / Z_s)| apart. Each window is L / 4 wide
//! either side of its centre (the two never overlap); the pair of windows that holds the
//! most points places each point on its surface, and each point's translational flow is
//! expressed at the sonar's depth (times Z_o / Z_s on the other surface). Then the flow,
//! the references the navigation scales to the height and the vehicle's gains, scaled to
//! its sonar, all take the one depth. When one window holds fewer than [`MIN_SHARE`] of the
//! points (or fewer than `min_points`), one surface is seen, and which one the speed tells:
//! of the two speeds it could mean, the one nearer the last estimate's (the Kalman filter's
//! state, rescaled to the sonar's depth): a speed does not change threefold in a frame.
//! `cam_d`'s points are not spread over its view (they drift with the flow until the
//! tracker finds new ones), and when the sonar met the low wall's top the points saw the
//! floor alone; taken as the sonar's surface, the floor's flow read a third of the speed and
//! the vehicle sped up to 1.1 m/s over the wall. Taken as the farther (so that an unsure
//! reading slows the vehicle), the top that filled the view past the far edge read three
//! times the speed, and the vehicle braked at 0.8 rad/s of pitch. Without an estimate with a
//! direction, the surface is the sonar's. Points in neither window are
//! left as they are (the gate rejects them). Nothing changes while the median flow is below
//! `floor_px_s` (a hover: no direction) or while the two depths are within 1 + σ of each
//! other (the gate's disc already holds both surfaces).

use nalgebra::{Vector2, Vector3};

use super::FlowSample;
use super::rotation::{derotate, rotational_flow_matrix};

/// The least share of the points the smaller surface must hold to be a surface: with
/// fewer, a few stray points at the other depth's flow would decide which surface the
/// rest lie on. A tenth: at a step the other surface holds about a third of the view.
pub const MIN_SHARE: f64 = 0.1;

/// The depths of the two surfaces below, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Depths {
    /// The surface the sonar sees: the depth the flows are expressed at.
    pub sonar_m: f64,
    /// The other surface.
    pub other_m: f64,
}

/// What [`at_sonar_depth`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Split {
    /// Points placed on the sonar's surface.
    pub on_sonar: usize,
    /// Points placed on the other surface (their flows rescaled).
    pub on_other: usize,
}

/// `samples` (raw flows, positions from the principal point) with each point's
/// translational flow at rates `rates_rad_s` expressed at `depths.sonar_m`, and how the
/// points were placed; `expected_px_s` is the translational flow the last estimate gives at
/// the sonar's depth. The samples unchanged (and an empty split) when nothing applies.
pub fn at_sonar_depth(
    samples: &[FlowSample],
    focal_px: f64,
    rates_rad_s: Vector3<f64>,
    depths: Depths,
    expected_px_s: Option<Vector2<f64>>,
    config: &SplitConfig,
) -> (Vec<FlowSample>, Split) {
    let unchanged = (samples.to_vec(), Split::default());
    let Depths { sonar_m, other_m } = depths;
    if !(sonar_m > 0.0 && other_m > 0.0 && sonar_m.is_finite() && other_m.is_finite()) {
        return unchanged;
    }
    let ratio = other_m / sonar_m;
    let gap = ratio.ln().abs();
    if gap <= (1.0 + config.sigma).ln() {
        return unchanged;
    }
    let derotated: Vec<Vector2<f64>> = samples
        .iter()
        .map(|s| derotate(s.position_px, s.flow_px_s, focal_px, rates_rad_s))
        .collect();
    let Some(direction) = median_direction(&derotated, config.floor_px_s) else {
        return unchanged;
    };
    let logs: Vec<Option<f64>> = derotated
        .iter()
        .map(|d| Some(d.dot(&direction)).filter(|s| *s > 0.0).map(f64::ln))
        .collect();
    // The farther surface flows slower: the lower window.
    let other_is_farther = ratio > 1.0;
    let Some(windows) = place(&logs, gap, config.min_points) else {
        let along = expected_px_s
            .map(|e| e.dot(&direction))
            .filter(|e| *e > 0.0);
        let seen: Vec<f64> = logs.iter().flatten().copied().collect();
        return match along {
            Some(expected) if !seen.is_empty() => {
                let log = super::median(seen);
                let miss = |factor: f64| (log + factor.ln() - expected.ln()).abs();
                if miss(ratio) < miss(1.0) {
                    let all = rescaled(samples, &derotated, focal_px, rates_rad_s, |_| ratio);
                    let split = Split {
                        on_sonar: 0,
                        on_other: samples.len(),
                    };
                    (all, split)
                } else {
                    let split = Split {
                        on_sonar: samples.len(),
                        on_other: 0,
                    };
                    (samples.to_vec(), split)
                }
            }
            _ => unchanged,
        };
    };
    let on_other: Vec<Option<bool>> = logs
        .iter()
        .map(|log| {
            log.and_then(|l| windows.window_of(l))
                .map(|farther| farther == other_is_farther)
        })
        .collect();
    let split = Split {
        on_sonar: on_other.iter().filter(|o| **o == Some(false)).count(),
        on_other: on_other.iter().filter(|o| **o == Some(true)).count(),
    };
    let factor = |i: usize| {
        if on_other[i] == Some(true) {
            ratio
        } else {
            1.0
        }
    };
    (
        rescaled(samples, &derotated, focal_px, rates_rad_s, factor),
        split,
    )
}

/// `samples` with point i's translational flow (`derotated[i]`) times `factor(i)`.
fn rescaled(
    samples: &[FlowSample],
    derotated: &[Vector2<f64>],
    focal_px: f64,
    rates_rad_s: Vector3<f64>,
    factor: impl Fn(usize) -> f64,
) -> Vec<FlowSample> {
    samples
        .iter()
        .zip(derotated)
        .enumerate()
        .map(|(i, (s, d))| FlowSample {
            position_px: s.position_px,
            flow_px_s: rotational_flow_matrix(s.position_px, focal_px) * rates_rad_s
                + d * factor(i),
        })
        .collect()
}

/// What [`at_sonar_depth`] needs of the gate's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitConfig {
    /// The gate's σ: depths nearer than 1 + σ are left to it.
    pub sigma: f64,
    /// A median flow slower than this has no direction, px/s.
    pub floor_px_s: f64,
    /// The fewest points a surface needs.
    pub min_points: usize,
}

/// The unit direction of the componentwise median of `flows`; `None` below `floor_px_s`.
fn median_direction(flows: &[Vector2<f64>], floor_px_s: f64) -> Option<Vector2<f64>> {
    if flows.is_empty() {
        return None;
    }
    let x = super::median(flows.iter().map(|d| d.x).collect());
    let y = super::median(flows.iter().map(|d| d.y).collect());
    let m = Vector2::new(x, y);
    let speed = m.norm();
    (speed >= floor_px_s && speed > 0.0).then(|| m / speed)
}

/// The two windows, on the logarithm of the flow along the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Windows {
    /// The farther surface's centre (the slower flow).
    farther: f64,
    /// The distance to the nearer surface's centre.
    gap: f64,
}

impl Windows {
    /// Whether `log` lies on the farther surface (`Some(true)`), the nearer (`Some(false)`)
    /// or in neither window.
    fn window_of(&self, log: f64) -> Option<bool> {
        let half = self.gap / 4.0;
        if (log - self.farther).abs() <= half {
            Some(true)
        } else if (log - self.farther - self.gap).abs() <= half {
            Some(false)
        } else {
            None
        }
    }
}

/// The pair of windows `gap` apart that holds the most of `logs`, when both hold at
/// least `min_points` and [`MIN_SHARE`] of the points with a flow along the motion;
/// `None` when one surface is seen.
fn place(logs: &[Option<f64>], gap: f64, min_points: usize) -> Option<Windows> {
    let mut sorted: Vec<f64> = logs.iter().flatten().copied().collect();
    sorted.sort_by(f64::total_cmp);
    let half = gap / 4.0;
    let within = |centre: f64| {
        sorted.partition_point(|l| *l <= centre + half)
            - sorted.partition_point(|l| *l < centre - half)
    };
    let (farther, counts) = sorted
        .iter()
        .flat_map(|l| [*l, *l - gap])
        .map(|centre| (centre, (within(centre), within(centre + gap))))
        .max_by_key(|(_, (far, near))| far + near)?;
    let least = (MIN_SHARE * sorted.len() as f64).max(min_points as f64);
    (counts.0.min(counts.1) as f64 >= least).then_some(Windows { farther, gap })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{Noise, grid};

    const F: f64 = 160.0;

    fn config() -> SplitConfig {
        SplitConfig {
            sigma: 0.5,
            floor_px_s: 5.0,
            min_points: 5,
        }
    }

    /// A grid flying forward at `speed_m_s` over a floor `floor_m` below, the points with
    /// x above `edge_px` on a top `top_m` below, rotating at `rates`; noisy.
    fn field(
        speed_m_s: f64,
        floor_m: f64,
        top_m: f64,
        edge_px: f64,
        rates: Vector3<f64>,
    ) -> Vec<FlowSample> {
        let mut noise = Noise::new(7);
        grid(10, 10, 20.0, [0.0, 0.0])
            .into_iter()
            .map(|p| {
                let p = Vector2::from(p);
                let depth = if p.x > edge_px { top_m } else { floor_m };
                let translational = Vector2::new(-F * speed_m_s / depth, 0.0);
                let rotational = rotational_flow_matrix(p, F) * rates;
                let jitter = Vector2::new(noise.gauss(0.5), noise.gauss(0.5));
                FlowSample {
                    position_px: p,
                    flow_px_s: translational + rotational + jitter,
                }
            })
            .collect()
    }

    /// Checks that every point's translational flow along x is `expected_px_s` within
    /// four standard deviations of the noise times the largest factor (2.8 or 3), and their
    /// mean within a tenth of that.
    fn assert_flows(samples: &[FlowSample], rates: Vector3<f64>, expected_px_s: f64) {
        let bound = 4.0 * 0.5 * 3.0;
        let flows: Vec<f64> = samples
            .iter()
            .map(|s| derotate(s.position_px, s.flow_px_s, F, rates).x)
            .collect();
        for x in &flows {
            assert!(
                (x - expected_px_s).abs() < bound,
                "{x} against {expected_px_s}"
            );
        }
        let mean = flows.iter().sum::<f64>() / flows.len() as f64;
        assert!((mean - expected_px_s).abs() < bound / 10.0, "mean {mean}");
    }

    #[test]
    fn the_floor_beside_a_top_reads_at_the_tops_depth() {
        let rates = Vector3::new(0.05, -0.1, 0.02);
        // The top, 1 m below, under 40 % of the view; the floor 2.8 m below.
        let samples = field(0.4, 2.8, 1.0, 20.0, rates);
        let depths = Depths {
            sonar_m: 1.0,
            other_m: 2.8,
        };
        let (expressed, split) = at_sonar_depth(&samples, F, rates, depths, None, &config());
        assert!(split.on_other > 0 && split.on_sonar > 0, "{split:?}");
        assert_eq!(split.on_other + split.on_sonar, samples.len());
        assert_flows(&expressed, rates, -F * 0.4 / 1.0);
    }

    #[test]
    fn the_top_behind_reads_at_the_floors_depth_after_the_step_down() {
        let rates = Vector3::zeros();
        let samples = field(0.4, 2.8, 1.0, 20.0, rates);
        let depths = Depths {
            sonar_m: 2.8,
            other_m: 1.0,
        };
        let (expressed, split) = at_sonar_depth(&samples, F, rates, depths, None, &config());
        assert!(split.on_other > 0 && split.on_sonar > 0, "{split:?}");
        assert_flows(&expressed, rates, -F * 0.4 / 2.8);
    }

    #[test]
    fn one_surface_seen_is_the_one_the_last_speed_tells() {
        let rates = Vector3::zeros();
        // The floor alone in view, 2.7 m below, while the sonar already reads a top 0.9 m
        // below. At 0.4 m/s the last estimate, at the top's depth, is −F 0.4 / 0.9: the
        // floor's flows are expressed at 0.9 m.
        let floor = field(0.4, 2.7, 2.7, f64::INFINITY, rates);
        let at_top = Depths {
            sonar_m: 0.9,
            other_m: 2.7,
        };
        let fast = Vector2::new(-F * 0.4 / 0.9, 0.0);
        let (expressed, split) = at_sonar_depth(&floor, F, rates, at_top, Some(fast), &config());
        assert_eq!(split.on_other, floor.len());
        assert_flows(&expressed, rates, -F * 0.4 / 0.9);
        // The last speed a third of that: the surface in view is the top, unchanged.
        let slow = fast / 3.0;
        let (expressed, split) = at_sonar_depth(&floor, F, rates, at_top, Some(slow), &config());
        assert_eq!(split.on_sonar, floor.len());
        assert_eq!(expressed, floor);
        // No estimate, or one without a direction along the motion: the sonar's surface.
        for expected in [None, Some(Vector2::zeros()), Some(-fast)] {
            let (expressed, split) = at_sonar_depth(&floor, F, rates, at_top, expected, &config());
            assert_eq!(split, Split::default());
            assert_eq!(expressed, floor);
        }
    }

    #[test]
    fn a_few_stray_points_are_no_surface() {
        let rates = Vector3::zeros();
        // Nine points of a hundred at the top's flow, the sonar on the top: one surface,
        // the top's, the nine left to the gate.
        let mut samples = field(0.4, 2.8, 2.8, f64::INFINITY, rates);
        for s in samples.iter_mut().take(9) {
            s.flow_px_s.x *= 2.8;
        }
        let depths = Depths {
            sonar_m: 1.0,
            other_m: 2.8,
        };
        let (expressed, split) = at_sonar_depth(&samples, F, rates, depths, None, &config());
        assert_eq!(split, Split::default());
        assert_eq!(expressed, samples);
        // Eleven: two surfaces, the floor's flows at the top's depth.
        for s in samples.iter_mut().skip(9).take(2) {
            s.flow_px_s.x *= 2.8;
        }
        let (expressed, split) = at_sonar_depth(&samples, F, rates, depths, None, &config());
        assert_eq!((split.on_sonar, split.on_other), (11, 89));
        assert_flows(&expressed, rates, -F * 0.4 / 1.0);
    }

    #[test]
    fn a_hover_close_depths_or_bad_depths_change_nothing() {
        let rates = Vector3::zeros();
        let hover = field(0.0, 2.8, 1.0, 20.0, rates);
        let depths = Depths {
            sonar_m: 1.0,
            other_m: 2.8,
        };
        assert_eq!(
            at_sonar_depth(&hover, F, rates, depths, None, &config()).0,
            hover
        );
        let moving = field(0.4, 2.8, 1.0, 20.0, rates);
        for (sonar_m, other_m) in [(1.0, 1.3), (0.0, 2.8), (f64::NAN, 2.8), (1.0, -1.0)] {
            let depths = Depths { sonar_m, other_m };
            let (expressed, split) = at_sonar_depth(&moving, F, rates, depths, None, &config());
            assert_eq!(expressed, moving);
            assert_eq!(split, Split::default());
        }
    }
}
