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
//! How near. A ratio alone reads the wall ahead's own rim as a side wall when the reference
//! is far (the obstacle being avoided was seen in the path, not as the dominant surface:
//! a pillar before a far background). With the speed of the translation (from `cam_d` and
//! the altitude, or the climb rate) the rim's surface lies offset × V / flow across
//! ([`Rim::distance_m`]): a side wall's own distance; the watch also asks that it be near.
//!
//! A face, not a wall beside. The rim's flow over the reference says that the rim sees a
//! nearer surface than the dominant one, not which: a face across the way nearer than the
//! dominant surface (a box beside the gap the vehicle climbs in, 0.9 m ahead) flows as fast
//! at the rim as in the band inside it, and its rim "lies" o Z / f = 0.2 m across; the climb
//! ended in a false dead end (evaluation world `corridors-1021`). A surface along the motion
//! (a side wall in a slide, a ceiling in a climb) flows V o / d, faster at the rim than
//! inside it by the offsets' ratio (1.7 here), and more when only the rim sees it. So the
//! band inside the rim (the next sixth) is measured too, and the watch asks the rim to
//! outflow it as it asks it to outflow the reference.
//!
//! Across the whole rim. A surface above (a ceiling, an overhang) spans the top rows from
//! side to side; a side wall seen above a low wall fills only the half of the top rows on
//! its side, the far background the other half too far to be tracked. Climbing 0.42 m from
//! a side wall over the plain low wall of `course-plain`, the top rows' median was the side
//! wall's (39 px/s against a reference of 30, "0.17 m above"), and the watch above declared
//! a false dead end. So a top or bottom band's flow is that of the slower of its two halves
//! (left and right of the principal point), each over enough points: a surface that does
//! not span the rim is not the rim's.
//!
//! At the image's edge. The mesh's rim sees a side wall too late: with the wall ahead 1.3 m
//! away, 1.3 times the reference is a side wall 0.55 m away at 88 px, and the confirmation
//! and the braking took 0.1 m more; slides ended 0.35-0.46 m from the side wall, inside the
//! path's cross-section (0.45 m, [`super::path`]), and after the climb every frontal
//! displacement read the side wall as an obstacle ahead (`course-plain` seed 2, evaluation
//! worlds 1127, 1152, 1197). So along x there is a second rim at the image's edge, where
//! edge columns are tracked ([`super::flow::FlowConfig::edge_cols`]: two columns a window
//! from each edge, at 137 px for a 320 px image), the band inside it the mesh's rim: at 137
//! px the same ratio is a side wall 0.86 m away, before the watch's own distance. It is a
//! second rim, not the mesh's replaced: a face across the way that steps nearer (a wall set
//! back, as in the `altitude` scenario) flows alike at the edge and at the mesh's rim, and
//! only the mesh's rim, with the farther face inside it, tells the step; on the edge's rim
//! alone the slide went past the step and the climb met the wall's nearer part.
//!
//! What. The median flow component along each axis over the points in the outer sixth of
//! the mesh's extent on each side (two columns of the default 12), derotated, and their
//! median offset, and the same over the next sixth inwards (along y, of the slower half);
//! `None` for a band (along y, a half) with fewer than [`MIN_RIM_POINTS`] tracked points.
//! At the edge, the same over the edge columns on each side, with the mesh's outer sixth as
//! the band inside; `None` with fewer than [`MIN_RIM_POINTS`] tracked points.

use super::{FlowSample, median};

/// The fewest tracked points a rim's median is taken over.
pub const MIN_RIM_POINTS: usize = 3;

/// The share of the mesh's extent on each side that is its rim.
const RIM_SHARE: f64 = 1.0 / 6.0;

/// A band of the mesh along one axis: where it is and how fast it flows along the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// The median distance of its points from the principal point along the axis, px.
    pub offset_px: f64,
    /// The median flow along the axis, px/s.
    pub flow_px_s: f64,
}

impl Band {
    /// How far across (along the axis) the surface the band sees lies, in a translation at
    /// `speed_m_s` along the axis: at depth Z = f V / flow, offset Z / f = offset V / flow, m
    /// (a side wall's distance itself). Infinite when the band does not flow.
    pub fn distance_m(&self, speed_m_s: f64) -> f64 {
        let distance = self.offset_px * speed_m_s.abs() / self.flow_px_s.abs();
        if distance.is_nan() {
            f64::INFINITY
        } else {
            distance
        }
    }
}

/// One rim: the outer band, and the band inside it when it has enough points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rim {
    /// The outer sixth.
    pub outer: Band,
    /// The next sixth inwards.
    pub inner: Option<Band>,
}

impl Rim {
    /// The rim's flow, px/s.
    pub fn flow_px_s(&self) -> f64 {
        self.outer.flow_px_s
    }

    /// How far across the surface the rim sees lies, at `speed_m_s` ([`Band::distance_m`]).
    pub fn distance_m(&self, speed_m_s: f64) -> f64 {
        self.outer.distance_m(speed_m_s)
    }

    /// Whether the rim flows `ratio` times as fast as the band inside it, or more: a surface
    /// along the motion, not a face across it. True when the band inside is unknown (the
    /// watch then goes by the reference alone).
    pub fn outflows_inside(&self, ratio: f64) -> bool {
        self.inner
            .is_none_or(|inner| self.outer.flow_px_s.abs() >= ratio * inner.flow_px_s.abs())
    }
}

/// The flow at the four rims of the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RimFlows {
    /// Along x (the image's width): the left rim (x < 0, body −Y for `cam_f`) and the
    /// right rim.
    pub x: [Option<Rim>; 2],
    /// Along y (the image's height): the top rim (y < 0, up) and the bottom rim.
    pub y: [Option<Rim>; 2],
    /// Along x at the image's edge (the edge columns, the band inside them the mesh's rim):
    /// left and right; `None` without edge columns.
    pub edge_x: [Option<Rim>; 2],
}

/// The band of the `samples` that `keep` keeps along `axis`: their median offset and flow;
/// `None` with fewer than [`MIN_RIM_POINTS`].
fn median_band(
    samples: &[FlowSample],
    axis: usize,
    keep: &dyn Fn(&FlowSample) -> bool,
) -> Option<Band> {
    let (offsets, flows): (Vec<f64>, Vec<f64>) = samples
        .iter()
        .filter(|s| keep(s))
        .map(|s| (s.position_px[axis].abs(), s.flow_px_s[axis]))
        .unzip();
    (flows.len() >= MIN_RIM_POINTS).then(|| Band {
        offset_px: median(offsets),
        flow_px_s: median(flows),
    })
}

/// The rims' flows of the mesh's `samples` and the edge columns' `edge` (positions relative
/// to the principal point); `None` when there are no mesh samples.
pub fn rim_flows(samples: &[FlowSample], edge: &[FlowSample]) -> Option<RimFlows> {
    let along = |axis: usize| -> [Option<Rim>; 2] {
        let (low, high) = samples
            .iter()
            .map(|s| s.position_px[axis])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p), hi.max(p))
            });
        let depth = (high - low) * RIM_SHARE;
        let median_band = |keep: &dyn Fn(&FlowSample) -> bool| median_band(samples, axis, keep);
        let band = |inside: &dyn Fn(f64) -> bool| {
            let in_band = |s: &FlowSample| inside(s.position_px[axis]);
            if axis == 0 {
                return median_band(&in_band);
            }
            let halves = [
                median_band(&|s| in_band(s) && s.position_px.x < 0.0),
                median_band(&|s| in_band(s) && s.position_px.x >= 0.0),
            ];
            match halves {
                [Some(a), Some(b)] => Some(if a.flow_px_s.abs() <= b.flow_px_s.abs() {
                    a
                } else {
                    b
                }),
                _ => None,
            }
        };
        let rim =
            |outer: Option<Band>, inner: Option<Band>| outer.map(|outer| Rim { outer, inner });
        [
            rim(
                band(&|p| p <= low + depth),
                band(&|p| p > low + depth && p <= low + 2.0 * depth),
            ),
            rim(
                band(&|p| p >= high - depth),
                band(&|p| p < high - depth && p >= high - 2.0 * depth),
            ),
        ]
    };
    let x = along(0);
    let edges = [
        median_band(edge, 0, &|s| s.position_px.x < 0.0),
        median_band(edge, 0, &|s| s.position_px.x > 0.0),
    ];
    let edge_x = [0, 1].map(|side| {
        edges[side].map(|outer| Rim {
            outer,
            inner: x[side].map(|mesh| mesh.outer),
        })
    });
    (!samples.is_empty()).then(|| RimFlows {
        x,
        y: along(1),
        edge_x,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::front_mesh;

    const FOCAL_PX: f64 = 160.0;

    /// The rims of a mesh alone.
    fn rim_flows_of(samples: &[FlowSample]) -> Option<RimFlows> {
        rim_flows(samples, &[])
    }

    /// `cam_f`'s mesh (12 × 9 over ±96 × ±36 px) sliding right at `speed_m_s` towards a side
    /// wall `side_m` away, in front of a wall across the way `ahead_m` away: each point's
    /// flow is −f V / Z at the nearer of the two surfaces along its ray.
    fn sliding(speed_m_s: f64, ahead_m: f64, side_m: f64) -> Vec<FlowSample> {
        front_mesh(|x, _| {
            let side_depth_m = if x > 0.0 {
                FOCAL_PX * side_m / x
            } else {
                f64::INFINITY
            };
            [-FOCAL_PX * speed_m_s / ahead_m.min(side_depth_m), 0.0]
        })
    }

    #[test]
    fn a_side_wall_near_the_side_of_motion_raises_that_rim_s_flow() {
        let reference = -FOCAL_PX * 0.2 / 1.5;
        // Far: the rims see the wall ahead, as the middle does.
        let far = rim_flows_of(&sliding(0.2, 1.5, 2.0)).unwrap();
        for rim in far.x {
            assert!(
                (rim.unwrap().flow_px_s() - reference).abs() < 1e-9,
                "{rim:?}"
            );
        }
        // 0.5 m away: the right rim (two columns at 79 and 96 px) sees the side wall at
        // depths 1.02 and 0.83 m, the median 1.64 times the reference.
        let near = rim_flows_of(&sliding(0.2, 1.5, 0.5)).unwrap();
        let right = near.x[1].unwrap();
        let ratio = right.flow_px_s() / reference;
        let expected = ((-96.0 + 192.0 * 10.0 / 11.0) + 96.0) / 2.0 * 1.5 / (FOCAL_PX * 0.5);
        assert!((ratio - expected).abs() < 1e-9, "{ratio} vs {expected}");
        assert!(ratio > 1.6, "{ratio}");
        assert!((near.x[0].unwrap().flow_px_s() - reference).abs() < 1e-9);
        // Seen at the rim, the side wall is about as far as it is (the median's two columns
        // give 0.5 m exactly); the wall ahead, seen at the left rim, 0.82 m across.
        assert!(
            (right.distance_m(0.2) - 0.5).abs() < 1e-9,
            "{}",
            right.distance_m(0.2)
        );
        let left = near.x[0].unwrap().distance_m(0.2);
        assert!((left - 87.27 * 1.5 / FOCAL_PX).abs() < 1e-3, "{left}");
        // Nothing moves along y: nothing seen there.
        assert_eq!(near.y[0].unwrap().flow_px_s(), 0.0);
        assert_eq!(near.y[0].unwrap().distance_m(0.2), f64::INFINITY);
    }

    #[test]
    fn the_edge_columns_see_a_side_wall_the_mesh_s_rim_does_not_yet() {
        // 0.75 m from the side wall, 1.3 m from the wall ahead: the mesh's rim (at 79 and 96
        // px) sees the wall ahead and the side wall 1.25 m deep, 1.02 times the reference;
        // the edge columns of a 320 px image, at 129 and 145 px, see the side wall at depths
        // 0.93 and 0.83 m.
        let (speed_m_s, ahead_m, side_m): (f64, f64, f64) = (0.2, 1.3, 0.75);
        let flow = |x: f64| {
            let side_depth_m = if x > 0.0 {
                FOCAL_PX * side_m / x
            } else {
                f64::INFINITY
            };
            -FOCAL_PX * speed_m_s / ahead_m.min(side_depth_m)
        };
        let mesh = sliding(speed_m_s, ahead_m, side_m);
        let edge: Vec<FlowSample> = [-145.0, -129.0, 129.0, 145.0]
            .into_iter()
            .flat_map(|x| (0..9).map(move |row| (x, -36.0 + 9.0 * f64::from(row))))
            .map(|(x, y)| FlowSample::new([x, y], [flow(x), 0.0]))
            .collect();
        let reference = flow(0.0);
        let mesh_rim = rim_flows_of(&mesh).unwrap().x[1].unwrap();
        let ratio = mesh_rim.flow_px_s() / reference;
        assert!((ratio - 1.02).abs() < 0.005, "{ratio}");
        let rims = rim_flows(&mesh, &edge).unwrap();
        assert_eq!(rims.x[1], Some(mesh_rim));
        let right = rims.edge_x[1].unwrap();
        assert!(right.flow_px_s() / reference > 1.3, "{right:?}");
        assert!(right.outflows_inside(1.3), "{right:?}");
        assert!(
            (right.distance_m(speed_m_s) - side_m).abs() < 1e-9,
            "{right:?}"
        );
        // The band inside is the mesh's rim; on the left, the wall ahead alike at both.
        assert_eq!(right.inner, Some(mesh_rim.outer));
        let left = rims.edge_x[0].unwrap();
        assert!((left.flow_px_s() / reference - 1.0).abs() < 1e-9);
        assert!(!left.outflows_inside(1.3));
        // Too few edge points on a side: no edge rim there; the mesh's rims are as without.
        let rims = rim_flows(&mesh, &edge[..2]).unwrap();
        assert_eq!(rims.edge_x, [None, None]);
        let alone = rim_flows_of(&mesh).unwrap();
        assert_eq!((rims.x, rims.y), (alone.x, alone.y));
    }

    #[test]
    fn a_side_wall_outflows_the_band_inside_the_rim_and_a_face_does_not() {
        // The side wall 0.5 m away covers the right rim and half the band inside it (columns
        // at 44 and 61 px): the rim flows 1.3 times that band or more.
        let near = rim_flows_of(&sliding(0.2, 1.5, 0.5)).unwrap().x[1].unwrap();
        let inner = near.inner.unwrap();
        assert!(
            (inner.offset_px - (43.64 + 61.09) / 2.0).abs() < 0.01,
            "{inner:?}"
        );
        assert!(near.outflows_inside(1.3), "{near:?}");
        // A face 0.9 m ahead, nearer than the wall ahead, filling the right half of the view:
        // rim and band flow alike, however near its rim "lies" across.
        let face = front_mesh(|x, _| [-FOCAL_PX * 0.2 / if x > 0.0 { 0.9 } else { 3.0 }, 0.0]);
        let right = rim_flows_of(&face).unwrap().x[1].unwrap();
        assert!(right.distance_m(0.2) < 0.6, "{}", right.distance_m(0.2));
        assert!(!right.outflows_inside(1.3), "{right:?}");
        // No band inside known: the watch goes by the reference alone.
        let alone = Rim {
            inner: None,
            ..right
        };
        assert!(alone.outflows_inside(1.3));
    }

    #[test]
    fn above_a_low_wall_a_side_wall_is_not_the_top_rims_surface_and_a_ceiling_is() {
        // Climbing at 0.25 m/s, 0.42 m from a side wall on the left, above a low wall: the
        // top rows see the side wall on the left and the far background, untracked, on the
        // right. The top rim has no surface across it: unknown, not the side wall's flow.
        let tracked = front_mesh(|x, _| {
            let depth_m = if x < 0.0 { FOCAL_PX * 0.42 / -x } else { 30.0 };
            [0.0, FOCAL_PX * 0.25 / depth_m]
        });
        let climbing: Vec<FlowSample> = tracked
            .iter()
            .copied()
            .filter(|s| s.position_px.x < 0.0 || s.position_px.y > 20.0)
            .collect();
        let rims = rim_flows_of(&climbing).unwrap();
        assert_eq!(rims.y[0], None, "{:?}", rims.y[0]);
        // Tracked, the far background is the slower half: the top rim's flow is its own.
        let top = rim_flows_of(&tracked).unwrap().y[0].unwrap();
        assert!(
            (top.flow_px_s() - FOCAL_PX * 0.25 / 30.0).abs() < 1e-9,
            "{top:?}"
        );
        // A ceiling 0.5 m above the top rows spans them: the top rim sees it.
        let ceiling = front_mesh(|_, y| {
            let depth_m = if y < -20.0 { 0.5 } else { 3.0 };
            [0.0, FOCAL_PX * 0.25 / depth_m]
        });
        let top = rim_flows_of(&ceiling).unwrap().y[0].unwrap();
        assert!(
            (top.flow_px_s() - FOCAL_PX * 0.25 / 0.5).abs() < 1e-9,
            "{top:?}"
        );
    }

    #[test]
    fn a_rim_with_too_few_points_is_unknown() {
        // A column of points at x = 0 and one at x = 90: the left "rim" is the column at 0
        // itself, the right one a single point.
        let mut samples: Vec<FlowSample> = (0..5)
            .map(|k| FlowSample::new([0.0, f64::from(k)], [1.0, 2.0]))
            .collect();
        samples.push(FlowSample::new([90.0, 2.0], [7.0, 2.0]));
        let rims = rim_flows_of(&samples).unwrap();
        assert_eq!(rims.x[0].map(|r| r.flow_px_s()), Some(1.0));
        assert_eq!(rims.x[1], None);
        assert!(rim_flows_of(&[]).is_none());
    }
}
