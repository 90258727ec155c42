//! How far a slide to either side must go for the way ahead to clear what lies in it: the
//! side of the lateral displacement (not in the paper; issue 24).
//!
//! Why. Section IV-C avoids by the side that looks farther. The half-mesh η that measures
//! it ([`super::ttc::half_etas`]) sums every surface of a half: in a corridor 3.3 m wide, a
//! pillar 0.3 m wide 1.3 m ahead, its edge 0.23 m right of the path, raised the right
//! half's η less than the side wall 1.4 m to the left raised the left's (0.10 against
//! 0.13 /s). The slide went right, 1.1 m across the pillar's face where 0.24 m to the left
//! cleared it; the pillar crossed the middle of the view and read as S2 (evaluation world
//! `corridors-1070`).
//!
//! How. Flying ahead, each point's own η_i about the focus (eq. 18, as in
//! [`super::path`]) gives its depth V / η_i and its place across the way,
//! X_i = x_i V / (η_i f) (right positive). The points of the obstacle are those within the
//! path's height at their depth and as near as the surface ahead or nearer
//! (η_i ≥ η / `nearer_ratio`, η the nearest of the dominant surface's and the path's). A
//! slide to s leaves the way blocked while `min_points` of them or more lie within
//! `half_width_m` of s (the path's cross-section, [`super::path::PathConfig`]). For each
//! side the least |s| not blocked, in steps of [`STEP_M`], is the slide that clears what is
//! seen; it is known only when the cross-section there lies within the view at the
//! obstacle's depth V / η (the mesh's outermost points on that side): beyond, the obstacle
//! may go on unseen. Nothing is known when the points do not show what is ahead (fewer
//! than `min_points` of them in the way at s = 0).
//!
//! The room either side. The slide itself may have no room: past a gap 1.3 m wide the
//! vehicle flew on 0.56 m from a side wall, which read inside the path on three frames (η
//! 0.26 /s); S_o stopped it, the side went to the wall, and the watch on the side of motion,
//! counting once the slide has settled, ended it after the contact (evaluation world
//! `corridors-1071`). The same places tell what lies beside the path: the room to the left
//! and to the right is the least distance across, on that side, of the points beside the
//! cross-section (|X_i| > `half_width_m`) within its height, nearer than a look-ahead and
//! nearer than the surface ahead (η_i ≥ `nearer_ratio` η: an obstacle's own face beside the
//! path is not a side without room, evaluation worlds 1183 and 1193), the `min_points`-th
//! least (a few bad tracks are not a surface); `None` when fewer are
//! seen there. The navigation does not slide where the watch would end the slide before
//! it clears the way.

use nalgebra::Vector2;

use super::path::{PathConfig, Velocity, place};
use super::{FlowSample, nth_least_by_side};

/// The resolution of the slide searched, m.
pub const STEP_M: f64 = 0.02;

/// The least slide to the left and to the right that clears the points of what lies ahead,
/// m (each `None` when it is beyond the view); `None` when the vehicle is not flying ahead,
/// η (`eta_per_s`, of the surface ahead) is not closing, or the points do not show the way
/// blocked. `samples` are the derotated flows (positions from the principal point),
/// `focus_px` the focus of expansion.
pub fn side_clearances_m(
    samples: &[FlowSample],
    focus_px: Vector2<f64>,
    focal_px: f64,
    velocity: Velocity,
    eta_per_s: f64,
    config: &PathConfig,
) -> Option<[Option<f64>; 2]> {
    if !(velocity.ahead(config) && focal_px > 0.0 && eta_per_s.is_finite() && eta_per_s > 0.0) {
        return None;
    }
    let speed_m_s = velocity.forward_m_s;
    let across_m: Vec<f64> = samples
        .iter()
        .filter_map(|s| {
            let p = place(s, focus_px, focal_px, speed_m_s, config)?;
            let obstacle = p.eta_per_s * config.nearer_ratio >= eta_per_s
                && p.angle_rad <= config.max_flow_angle_rad
                && p.across_m.y.abs() <= config.half_height_m;
            obstacle.then_some(p.across_m.x)
        })
        .collect();
    let blocked = |s_m: f64| {
        across_m
            .iter()
            .filter(|x| (*x - s_m).abs() <= config.half_width_m)
            .count()
            >= config.min_points
    };
    if !blocked(0.0) {
        return None;
    }
    // The view at the obstacle's depth, each side: the mesh's outermost points.
    let depth_m = speed_m_s / eta_per_s;
    let view_m = |sign: f64| {
        samples
            .iter()
            .map(|s| sign * s.position_px.x)
            .fold(0.0, f64::max)
            * depth_m
            / focal_px
    };
    let clearance = |sign: f64| {
        let view = view_m(sign);
        (1..)
            .map(|k| f64::from(k) * STEP_M)
            .take_while(|d| d + config.half_width_m <= view)
            .find(|d| !blocked(sign * d))
    };
    Some([clearance(-1.0), clearance(1.0)])
}

/// The room to the left and to the right of the path flying ahead, m from the optical axis
/// (each `None` when fewer than `min_points` points are seen beside the cross-section on
/// that side, within its height, nearer than `look_ahead_m` and nearer than the surface
/// ahead, η `eta_per_s`, by `nearer_ratio`); `None` when the vehicle is not flying ahead.
/// `samples` and `focus_px` as in [`side_clearances_m`].
pub fn side_room_m(
    samples: &[FlowSample],
    focus_px: Vector2<f64>,
    focal_px: f64,
    velocity: Velocity,
    eta_per_s: f64,
    look_ahead_m: f64,
    config: &PathConfig,
) -> Option<[Option<f64>; 2]> {
    if !(velocity.ahead(config) && focal_px > 0.0 && eta_per_s.is_finite()) {
        return None;
    }
    let speed_m_s = velocity.forward_m_s;
    let mut beside_m: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for s in samples {
        let Some(p) = place(s, focus_px, focal_px, speed_m_s, config) else {
            continue;
        };
        let seen = p.radial(config)
            && p.eta_per_s >= config.nearer_ratio * eta_per_s
            && speed_m_s / p.eta_per_s <= look_ahead_m
            && p.across_m.y.abs() <= config.half_height_m
            && p.across_m.x.abs() > config.half_width_m;
        if seen {
            beside_m[usize::from(p.across_m.x > 0.0)].push(p.across_m.x.abs());
        }
    }
    Some(nth_least_by_side(beside_m, config.min_points))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::vision::testing::{FRONT_FOCAL_PX as FOCAL_PX, FRONT_SPEED_M_S as SPEED_M_S};

    const AHEAD: Velocity = Velocity {
        forward_m_s: SPEED_M_S,
        crossing_m_s: [0.0, 0.0],
    };

    /// `cam_f`'s mesh flying ahead, the far wall 12 m ahead and a box `box_m` ahead spanning
    /// `box_y_m` across (right positive).
    fn mesh(box_m: f64, box_y_m: [f64; 2]) -> Vec<FlowSample> {
        crate::vision::testing::ahead_mesh(12.0, box_m, box_y_m)
    }

    fn clearances(samples: &[FlowSample], box_m: f64) -> Option<[Option<f64>; 2]> {
        side_clearances_m(
            samples,
            Vector2::zeros(),
            FOCAL_PX,
            AHEAD,
            SPEED_M_S / box_m,
            &PathConfig::default(),
        )
    }

    #[test]
    fn a_pillar_off_the_middle_is_cleared_on_its_near_side() {
        // corridors-1070: a pillar 0.3 m wide 1.3 m ahead, from 0.23 m to 0.53 m right.
        // Its left edge must pass the cross-section's right side: 0.45 − 0.23 = 0.22 m to
        // the left, less the mesh's column spacing (17.5 px, 0.14 m at 1.3 m: its nearest
        // column is 0.35 m right); to the right it lies beyond the view (±0.78 m).
        let [left, right] = clearances(&mesh(1.3, [0.23, 0.53]), 1.3).unwrap();
        let left = left.unwrap();
        assert!((0.08..=0.24).contains(&left), "{left}");
        assert_eq!(right, None);
        // The mirror image.
        let [left, right] = clearances(&mesh(1.3, [-0.53, -0.23]), 1.3).unwrap();
        assert_eq!(left, None);
        assert!((0.08..=0.24).contains(&right.unwrap()), "{right:?}");
    }

    #[test]
    fn a_box_wider_than_the_view_is_unknown_either_way() {
        let [left, right] = clearances(&mesh(1.5, [-2.0, 2.0]), 1.5).unwrap();
        assert_eq!((left, right), (None, None));
    }

    #[test]
    fn a_box_within_the_view_is_cleared_by_its_nearer_edge() {
        // 2.5 m ahead the view spans ±1.5 m: a box from 0.5 m left to 0.1 m right, 0.55 m
        // to the right and 0.95 m to the left to clear, less the column spacing (0.27 m).
        let [left, right] = clearances(&mesh(2.5, [-0.5, 0.1]), 2.5).unwrap();
        let (left, right) = (left.unwrap(), right.unwrap());
        assert!(right < left, "{left} {right}");
        assert!((0.28..=0.57).contains(&right), "{right}");
        assert!((0.68..=0.97).contains(&left), "{left}");
    }

    /// `cam_f`'s mesh flying ahead in a corridor, the far wall 12 m ahead, the side walls
    /// `left_m` and `right_m` across.
    fn corridor(left_m: f64, right_m: f64) -> Vec<FlowSample> {
        crate::vision::testing::front_mesh(|x, y| {
            let floor_m = if y > 0.0 { FOCAL_PX / y } else { f64::INFINITY };
            let wall_m = if x < 0.0 { left_m } else { right_m } * FOCAL_PX / x.abs();
            let rate = SPEED_M_S / floor_m.min(wall_m).min(12.0);
            [x * rate, y * rate]
        })
    }

    fn room(samples: &[FlowSample]) -> Option<[Option<f64>; 2]> {
        side_room_m(
            samples,
            Vector2::zeros(),
            FOCAL_PX,
            AHEAD,
            SPEED_M_S / 12.0,
            3.0,
            &PathConfig::default(),
        )
    }

    #[test]
    fn the_room_either_side_is_the_nearest_wall_beside_the_path() {
        // corridors-1071: 0.56 m from the left wall, 6.7 m from the right one, which lies
        // beyond the look-ahead within the view.
        let [left, right] = room(&corridor(0.56, 6.7)).unwrap();
        assert!(left.is_some_and(|l| (l - 0.56).abs() < 1e-9), "{left:?}");
        assert_eq!(right, None);
        let [left, right] = room(&corridor(1.2, 0.8)).unwrap();
        assert!(left.is_some_and(|l| (l - 1.2).abs() < 1e-9), "{left:?}");
        assert!(right.is_some_and(|r| (r - 0.8).abs() < 1e-9), "{right:?}");
    }

    #[test]
    fn what_lies_in_the_path_or_far_is_no_room() {
        // A pillar in the middle of the way, the side walls far.
        assert_eq!(room(&mesh(1.3, [-0.3, 0.3])), Some([None, None]));
        // Sliding, the depths are not known.
        let sliding = Velocity {
            crossing_m_s: [0.3, 0.0],
            ..AHEAD
        };
        let config = PathConfig::default();
        let samples = corridor(0.56, 6.7);
        let judged = side_room_m(
            &samples,
            Vector2::zeros(),
            FOCAL_PX,
            sliding,
            0.03,
            3.0,
            &config,
        );
        assert_eq!(judged, None);
        // corridors-1183, approaching: a box's face 2.4 m ahead, wider than the path to the
        // left, is not a side without room; the side wall 0.87 m to the right, nearer, is.
        let samples = crate::vision::testing::front_mesh(|x, y| {
            let floor_m = if y > 0.0 { FOCAL_PX / y } else { f64::INFINITY };
            let face_m = if x * 2.4 / FOCAL_PX <= 0.2 { 2.4 } else { 12.0 };
            let wall_m = if x > 0.0 {
                0.87 * FOCAL_PX / x
            } else {
                f64::INFINITY
            };
            let rate = SPEED_M_S / floor_m.min(face_m).min(wall_m);
            [x * rate, y * rate]
        });
        let judge = |eta| {
            side_room_m(
                &samples,
                Vector2::zeros(),
                FOCAL_PX,
                AHEAD,
                eta,
                3.0,
                &config,
            )
        };
        let [left, right] = judge(SPEED_M_S / 2.4).unwrap();
        assert_eq!(left, None);
        assert!(right.is_some_and(|r| (r - 0.87).abs() < 1e-9), "{right:?}");
    }

    #[test]
    fn nothing_in_the_way_or_not_flying_ahead_tells_nothing() {
        // The pillar beside the path: the way is not blocked at all.
        assert_eq!(clearances(&mesh(1.3, [0.9, 1.2]), 1.3), None);
        let samples = mesh(1.3, [0.23, 0.53]);
        let sliding = Velocity {
            crossing_m_s: [0.3, 0.0],
            ..AHEAD
        };
        let config = PathConfig::default();
        let judge = |velocity, eta| {
            side_clearances_m(&samples, Vector2::zeros(), FOCAL_PX, velocity, eta, &config)
        };
        assert_eq!(judge(sliding, 0.3), None);
        assert_eq!(judge(AHEAD, 0.0), None);
        assert_eq!(judge(AHEAD, f64::NAN), None);
    }
}
