//! The flow at the rim of `cam_f`'s mesh: the watch on the side of motion during a lateral
//! or altitude displacement (not in the paper; issue 24).
//!
//! Why. S2 and S4 (eq. 24, 26) see a nearer surface only once it takes the middle of the
//! view. A plain wall across the way meets the side walls at right angles, and the side
//! wall the vehicle slides towards never reaches the middle of `cam_f`'s view before the
//! vehicle reaches it. It does reach the rim first: in a pure translation V along the
//! image's x (a slide), every point's flow is −f V / Z, Z its depth, whatever surface it is
//! on; a side wall at a distance d shows at image column x at depth Z = f d / |x|, nearer
//! than the wall ahead (at Z_w) once |x| > f d / Z_w. The rim's flow over the reference
//! flow (the WMA of eq. 21, the dominant surface's) is then Z_w / Z = |x| Z_w / (f d),
//! which grows as d shrinks: with the mesh's rim at 88 px, f = 160 px and the wall ahead at
//! 1.5 m, 1.3 times the reference is a side wall 0.63 m away. Likewise the top rows for a
//! climb under a ceiling or an overhang.
//!
//! What. The median flow component along each axis over the points in the outer sixth of
//! the mesh's extent on each side (two columns of the default 12), derotated; `None` for a
//! rim with fewer than [`MIN_RIM_POINTS`] tracked points.

use super::FlowSample;

/// The fewest tracked points a rim's median is taken over.
pub const MIN_RIM_POINTS: usize = 3;

/// The share of the mesh's extent on each side that is its rim.
const RIM_SHARE: f64 = 1.0 / 6.0;

/// The flow at the four rims of the mesh, px/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RimFlows {
    /// The x component (along the image's width) at the left rim (x < 0, body −Y for
    /// `cam_f`) and at the right rim.
    pub x_px_s: [Option<f64>; 2],
    /// The y component (along the image's height) at the top rim (y < 0, up) and at the
    /// bottom rim.
    pub y_px_s: [Option<f64>; 2],
}

/// The rims' flows of `samples` (positions relative to the principal point); `None` when
/// there are no samples.
pub fn rim_flows(samples: &[FlowSample]) -> Option<RimFlows> {
    let along = |axis: usize| -> [Option<f64>; 2] {
        let (low, high) = samples
            .iter()
            .map(|s| s.position_px[axis])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p), hi.max(p))
            });
        let depth = (high - low) * RIM_SHARE;
        let rim = |inside: &dyn Fn(f64) -> bool| {
            let mut flows: Vec<f64> = samples
                .iter()
                .filter(|s| inside(s.position_px[axis]))
                .map(|s| s.flow_px_s[axis])
                .collect();
            (flows.len() >= MIN_RIM_POINTS).then(|| median(&mut flows))
        };
        [rim(&|p| p <= low + depth), rim(&|p| p >= high - depth)]
    };
    (!samples.is_empty()).then(|| RimFlows {
        x_px_s: along(0),
        y_px_s: along(1),
    })
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FOCAL_PX: f64 = 160.0;

    /// `cam_f`'s mesh (12 × 9 over ±96 × ±36 px) sliding right at `speed_m_s` towards a side
    /// wall `side_m` away, in front of a wall across the way `ahead_m` away: each point's
    /// flow is −f V / Z at the nearer of the two surfaces along its ray.
    fn sliding(speed_m_s: f64, ahead_m: f64, side_m: f64) -> Vec<FlowSample> {
        let mut samples = Vec::new();
        for row in 0..9 {
            for col in 0..12 {
                let x = -96.0 + 192.0 * f64::from(col) / 11.0;
                let y = -36.0 + 72.0 * f64::from(row) / 8.0;
                let side_depth_m = if x > 0.0 {
                    FOCAL_PX * side_m / x
                } else {
                    f64::INFINITY
                };
                let depth_m = ahead_m.min(side_depth_m);
                samples.push(FlowSample::new(
                    [x, y],
                    [-FOCAL_PX * speed_m_s / depth_m, 0.0],
                ));
            }
        }
        samples
    }

    #[test]
    fn a_side_wall_near_the_side_of_motion_raises_that_rim_s_flow() {
        let reference = -FOCAL_PX * 0.2 / 1.5;
        // Far: the rims see the wall ahead, as the middle does.
        let far = rim_flows(&sliding(0.2, 1.5, 2.0)).unwrap();
        for rim in far.x_px_s {
            assert!((rim.unwrap() - reference).abs() < 1e-9, "{rim:?}");
        }
        // 0.5 m away: the right rim (two columns at 79 and 96 px) sees the side wall at
        // depths 1.02 and 0.83 m, the median 1.64 times the reference.
        let near = rim_flows(&sliding(0.2, 1.5, 0.5)).unwrap();
        let ratio = near.x_px_s[1].unwrap() / reference;
        let expected = ((-96.0 + 192.0 * 10.0 / 11.0) + 96.0) / 2.0 * 1.5 / (FOCAL_PX * 0.5);
        assert!((ratio - expected).abs() < 1e-9, "{ratio} vs {expected}");
        assert!(ratio > 1.6, "{ratio}");
        assert!((near.x_px_s[0].unwrap() - reference).abs() < 1e-9);
        // Nothing moves along y.
        assert_eq!(near.y_px_s, [Some(0.0), Some(0.0)]);
    }

    #[test]
    fn a_rim_with_too_few_points_is_unknown() {
        // A column of points at x = 0 and one at x = 90: the left "rim" is the column at 0
        // itself, the right one a single point.
        let mut samples: Vec<FlowSample> = (0..5)
            .map(|k| FlowSample::new([0.0, f64::from(k)], [1.0, 2.0]))
            .collect();
        samples.push(FlowSample::new([90.0, 2.0], [7.0, 2.0]));
        let rims = rim_flows(&samples).unwrap();
        assert_eq!(rims.x_px_s, [Some(1.0), None]);
        assert!(rim_flows(&[]).is_none());
    }
}
