//! Whether the way ahead is open during a sideways or upward displacement: the vehicle's
//! cross-section, grown by a margin, clear of every surface `cam_f` sees nearer than a
//! look-ahead depth (not in the paper; issue 24).
//!
//! Why. S1 and S3 (eq. 23, 25) read the crossing from the flow of the mesh's dominant
//! surface falling as the far background replaces the obstacle in the middle of the view.
//! Through a narrow gap there is no far background to take over: past a box's edge, 1.4 m
//! from a side wall, the dominant surface became the side wall, whose flow is half the
//! box's; the fall was −0.35 of the WMA, not the −0.8 that tells an edge from a recess
//! (tuning world `corridors-8`), the slide went on to the side wall and the vehicle climbed a
//! box it could not clear. And S1 rises as the optical axis clears the edge, not the body,
//! so the paper's crossing needs a clearance time after it.
//!
//! How. In a translation at speed V along one image axis every point's flow along it is
//! f V / Z, Z its depth, whatever surface it lies on (motion parallax); so each tracked
//! point has its depth Z_i = f |V| / |OF_i| and its place across the way,
//! (x_i, y_i) Z_i / f = (x_i, y_i) |V| / |OF_i|. A point nearer than the look-ahead D within
//! the cross-section (`half_width_m` either side, `half_height_m` above and below the
//! optical axis) is in the way. The way is open when at most `max_blocking` points are in
//! it, and unknown (never open) unless at least `min_seen` points were seen in the middle
//! of the view, where every ray runs inside the cross-section out to D (|x| ≤ f
//! `half_width_m` / D, the same for y): what lies straight ahead must have been seen, far,
//! or seen blank ([`super::texture`]: a surface with no texture, or the sky, which the
//! frontal displacement's S_o cannot see either), not merely lost. A point flowing against
//! the motion is a tracking error (as at an occluding edge): it is neither seen nor in the
//! way. Below `min_speed_m_s` the depths are not told from the noise: unknown.
//!
//! The room either side (a slide only). Through a gap the clearance after the way opens
//! must not carry the vehicle into the next surface across: past a box's edge 1.25 m from a
//! side wall, the two seconds of clearance took the vehicle to 0.39 m of the wall, inside
//! the cross-section, and every frontal displacement read the wall as an obstacle ahead;
//! the slides back and forth that followed crept past the box's face and touched it
//! (evaluation worlds 1183 and 1193). So the same parallax places what lies either side:
//! the room to the left and to the right is the least distance across, on that side of the
//! optical axis, of the points nearer than the look-ahead within the cross-section's
//! height, the `max_blocking` + 1-th least (a few bad tracks are not a surface); `None`
//! when fewer are seen. The navigation ends the clearance where the two are even.
//!
//! The look-ahead grows with the height: D = `look_ahead_per_height` × the height above the
//! surface below. The frontal displacement's cruise is a flow (eq. 40), so its speed, and
//! the distance at which S_o stops it before an obstacle, grow with the height too: after a
//! climb to 2.5 m, S_o stopped the vehicle 4-5 m from a full wall, beyond a fixed 3 m
//! look-ahead, and every slide read the way open at once (evaluation world 1003).

use serde::{Deserialize, Serialize};

use super::{ConfigError, FlowSample, at_least, nth_least_by_side, positive};

const SECTION: &str = "vision.passage";

/// The `[vision.passage]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PassageConfig {
    /// Whether a slide or a climb ends on the way ahead seen open (`false`: S1-S4, the
    /// watches and the bounds alone, for a study of the paper's method).
    pub enabled: bool,
    /// Half the width of the cross-section the way must leave open: the vehicle's reach
    /// (0.3 m, its arm and a propeller) and a margin, m.
    pub half_width_m: f64,
    /// Half its height, m (the same reach: the score's collision radius is a sphere).
    pub half_height_m: f64,
    /// How far ahead the way must be open, per metre of height above the surface below:
    /// past the farthest stop before an obstacle (1.8 m at 1 m high), so that the obstacle
    /// being avoided is always within it; what lies beyond is the next frontal
    /// displacement's S_o.
    pub look_ahead_per_height: f64,
    /// Points in the middle of the view needed for an answer.
    pub min_seen: usize,
    /// Points in the way still read as open: a few bad tracks are not a surface (before
    /// blank points were left untracked, the sky beyond a gap put two or three in the way
    /// on most frames; at an occluding edge a track can still slip), where a pillar 0.3 m
    /// wide 1.5 m ahead holds 18.
    pub max_blocking: usize,
    /// Below this speed the way is unknown, m/s.
    pub min_speed_m_s: f64,
}

impl Default for PassageConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            half_width_m: 0.45,
            half_height_m: 0.45,
            look_ahead_per_height: 3.0,
            min_seen: 4,
            max_blocking: 3,
            min_speed_m_s: 0.05,
        }
    }
}

impl PassageConfig {
    /// The look-ahead at `height_m` above the surface below, m.
    pub fn look_ahead_m(&self, height_m: f64) -> f64 {
        self.look_ahead_per_height * height_m
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "half_width_m", self.half_width_m)?;
        positive(SECTION, "half_height_m", self.half_height_m)?;
        positive(SECTION, "look_ahead_per_height", self.look_ahead_per_height)?;
        at_least(SECTION, "min_seen", self.min_seen, 1)?;
        positive(SECTION, "min_speed_m_s", self.min_speed_m_s)
    }
}

/// The image axis a displacement moves the view along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// A slide at a speed along body +Y (right positive): `cam_f`'s flow along x is
    /// −f V / Z.
    Lateral,
    /// A climb at a speed up (positive): `cam_f`'s flow along y (down) is +f V / Z.
    Climb,
}

impl Motion {
    /// The image axis (0: x, 1: y) and the sign of the flow along it at `speed_m_s`: the
    /// way the view moves, towards the trailing side.
    pub fn flow_direction(self, speed_m_s: f64) -> (usize, f64) {
        match self {
            Motion::Lateral => (0, -speed_m_s.signum()),
            Motion::Climb => (1, speed_m_s.signum()),
        }
    }
}

/// What the way ahead looks like on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passage {
    /// Points tracked, or seen blank, in the middle of the view.
    pub seen: usize,
    /// Points in the way.
    pub blocking: usize,
    /// The room to the left and to the right in a slide, m from the optical axis (`None`:
    /// nothing seen on that side, or a climb).
    pub room_m: [Option<f64>; 2],
}

impl Passage {
    /// Open: enough seen, at most `max_blocking` in the way. `false` when unknown.
    pub fn is_open(&self, config: &PassageConfig) -> bool {
        self.seen >= config.min_seen && self.blocking <= config.max_blocking
    }
}

/// The way ahead from the derotated flows `samples` and the mesh's `blank_px` points
/// (positions from the principal point) in a `motion` at `speed_m_s`, `height_m` above the
/// surface below, with `cam_f`'s focal length; `None` below `min_speed_m_s` or with no
/// height.
pub fn passage(
    samples: &[FlowSample],
    blank_px: &[[f64; 2]],
    focal_px: f64,
    motion: Motion,
    speed_m_s: f64,
    height_m: f64,
    config: &PassageConfig,
) -> Option<Passage> {
    let look_ahead_m = config.look_ahead_m(height_m);
    if !(speed_m_s.is_finite()
        && speed_m_s.abs() >= config.min_speed_m_s
        && focal_px > 0.0
        && look_ahead_m.is_finite()
        && look_ahead_m > 0.0)
    {
        return None;
    }
    let (axis, sign) = motion.flow_direction(speed_m_s);
    let middle = [config.half_width_m, config.half_height_m].map(|h| focal_px * h / look_ahead_m);
    let in_middle = |x: f64, y: f64| x.abs() <= middle[0] && y.abs() <= middle[1];
    let mut result = Passage {
        seen: blank_px.iter().filter(|p| in_middle(p[0], p[1])).count(),
        blocking: 0,
        room_m: [None; 2],
    };
    let mut across_m_by_side = [Vec::new(), Vec::new()];
    for s in samples {
        let flow = s.flow_px_s[axis] * sign;
        if !flow.is_finite() || flow < 0.0 {
            continue;
        }
        let [x, y] = [s.position_px.x, s.position_px.y];
        if in_middle(x, y) {
            result.seen += 1;
        }
        // Depth and place across, with a flow of zero at infinity.
        let scale_m_per_px = speed_m_s.abs() / flow;
        let depth_m = focal_px * scale_m_per_px;
        let (across_m, below_m) = (x * scale_m_per_px, y * scale_m_per_px);
        if depth_m > look_ahead_m || below_m.abs() > config.half_height_m {
            continue;
        }
        if across_m.abs() <= config.half_width_m {
            result.blocking += 1;
        }
        if motion == Motion::Lateral && across_m != 0.0 {
            across_m_by_side[usize::from(across_m > 0.0)].push(across_m.abs());
        }
    }
    result.room_m = nth_least_by_side(across_m_by_side, config.max_blocking + 1);
    Some(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::front_mesh;

    const FOCAL_PX: f64 = 160.0;

    /// `cam_f`'s mesh (12 × 9 over ±96 × ±36 px) sliding at `speed_m_s` (right positive)
    /// beside a box `ahead_m` away whose edge is `edge_m` to the left of the optical axis
    /// (the box to the right of it), with a far background `far_m` away and a side wall
    /// `side_m` to the left: each point's flow is −f V / Z at the nearest surface on its ray.
    fn sliding(
        speed_m_s: f64,
        ahead_m: f64,
        edge_m: f64,
        far_m: f64,
        side_m: f64,
    ) -> Vec<FlowSample> {
        front_mesh(|x, _| {
            // Where the ray meets each surface: the box plane, if right of its edge; the
            // side wall, if to the left; the background.
            let on_box = x * ahead_m / FOCAL_PX >= -edge_m;
            let mut depth = if on_box { ahead_m } else { far_m };
            if x < 0.0 {
                depth = depth.min(FOCAL_PX * side_m / -x);
            }
            [-FOCAL_PX * speed_m_s / depth, 0.0]
        })
    }

    /// At 1 m above the floor: a look-ahead of 3 m.
    fn open(samples: &[FlowSample], motion: Motion, speed_m_s: f64) -> Option<bool> {
        open_at(samples, &[], motion, speed_m_s, 1.0)
    }

    fn open_at(
        samples: &[FlowSample],
        blank_px: &[[f64; 2]],
        motion: Motion,
        speed_m_s: f64,
        height_m: f64,
    ) -> Option<bool> {
        let config = PassageConfig::default();
        passage(
            samples, blank_px, FOCAL_PX, motion, speed_m_s, height_m, &config,
        )
        .map(|p| p.is_open(&config))
    }

    #[test]
    fn a_box_ahead_blocks_until_the_cross_section_has_cleared_its_edge() {
        // Sliding left (V < 0) past a box 1.3 m ahead, 1.4 m from a side wall, with no far
        // background but a floor 9 m away: the dominant surface's fall is small here.
        let speed = -0.156;
        for (edge_m, want) in [
            (-0.5, false),
            (0.0, false),
            (0.3, false),
            (0.5, true),
            (0.9, true),
        ] {
            // edge_m: how far the edge lies to the right of the axis (the vehicle has
            // passed it by that much).
            let samples = sliding(speed, 1.3, -edge_m, 9.0, 1.4 - edge_m.max(0.0));
            assert_eq!(
                open(&samples, Motion::Lateral, speed),
                Some(want),
                "edge {edge_m} m"
            );
        }
    }

    #[test]
    fn a_side_wall_beside_the_way_does_not_block_it() {
        // Past the edge, the side wall 0.6 m to the left takes most of the view.
        let samples = sliding(-0.156, 1.3, -0.6, 30.0, 0.6);
        assert_eq!(open(&samples, Motion::Lateral, -0.156), Some(true));
        // One 0.3 m away is in the way.
        let samples = sliding(-0.156, 1.3, -0.6, 30.0, 0.3);
        assert_eq!(open(&samples, Motion::Lateral, -0.156), Some(false));
    }

    fn room(samples: &[FlowSample], motion: Motion, speed_m_s: f64) -> [Option<f64>; 2] {
        let config = PassageConfig::default();
        passage(samples, &[], FOCAL_PX, motion, speed_m_s, 1.0, &config)
            .unwrap()
            .room_m
    }

    #[test]
    fn the_room_either_side_is_the_nearest_surface_across() {
        // Sliding left, 0.5 m past a box's edge 1.3 m ahead, a side wall 0.8 m to the left.
        // Each ray meets the side wall at its distance across; the box's face, only at the
        // mesh's columns, 17.5 px apart (0.14 m at 1.3 m), the nearest beyond its edge.
        let near = |room: Option<f64>, want: f64, within: f64| {
            room.is_some_and(|r| r >= want - 0.01 && r <= want + within)
        };
        let column_m = 192.0 / 11.0 * 1.3 / FOCAL_PX;
        for speed in [-0.156, 0.156] {
            let [left, right] = room(
                &sliding(speed, 1.3, -0.5, 30.0, 0.8),
                Motion::Lateral,
                speed,
            );
            assert!(near(left, 0.8, 0.01), "{left:?}");
            assert!(near(right, 0.5, column_m), "{right:?}");
        }
        // Nothing within the look-ahead: no room is known.
        let samples = sliding(0.156, 3.5, 10.0, 30.0, 10.0);
        assert_eq!(room(&samples, Motion::Lateral, 0.156), [None, None]);
        // A climb has none.
        let samples = sliding(-0.156, 1.3, -0.5, 30.0, 0.8);
        assert_eq!(room(&samples, Motion::Climb, 0.3), [None, None]);
    }

    #[test]
    fn what_lies_beyond_the_look_ahead_depth_does_not_block() {
        let samples = sliding(0.156, 3.5, 10.0, 30.0, 10.0);
        assert_eq!(open(&samples, Motion::Lateral, 0.156), Some(true));
        let samples = sliding(0.156, 2.5, 10.0, 30.0, 10.0);
        assert_eq!(open(&samples, Motion::Lateral, 0.156), Some(false));
    }

    #[test]
    fn the_look_ahead_grows_with_the_height() {
        // A wall 4.5 m ahead, as S_o leaves it after a climb to 2.5 m: beyond 3 m, within
        // 7.5 m (the flow of the slide, 25 px/s at 1 m, is 0.39 m/s at 2.5 m).
        let samples = sliding(0.39, 4.5, 10.0, 30.0, 10.0);
        assert_eq!(
            open_at(&samples, &[], Motion::Lateral, 0.39, 1.0),
            Some(true)
        );
        assert_eq!(
            open_at(&samples, &[], Motion::Lateral, 0.39, 2.5),
            Some(false)
        );
        assert_eq!(
            open_at(&samples, &[], Motion::Lateral, 0.39, f64::NAN),
            None
        );
    }

    #[test]
    fn unknown_when_slow_or_when_the_middle_of_the_view_is_not_seen() {
        let samples = sliding(0.156, 3.5, 10.0, 30.0, 10.0);
        assert_eq!(open(&samples, Motion::Lateral, 0.02), None);
        // The middle lost (tracks failed): not open, however far the rest.
        let (middle, rim): (Vec<FlowSample>, Vec<FlowSample>) =
            samples.iter().partition(|s| s.position_px.x.abs() <= 30.0);
        assert_eq!(open(&rim, Motion::Lateral, 0.156), Some(false));
        // The middle seen blank (the sky beyond a gap): as open as the rest says.
        let blank: Vec<[f64; 2]> = middle
            .iter()
            .map(|s| [s.position_px.x, s.position_px.y])
            .collect();
        assert_eq!(
            open_at(&rim, &blank, Motion::Lateral, 0.156, 1.0),
            Some(true)
        );
        // Flows against the motion are tracking errors: not seen.
        let backwards: Vec<FlowSample> = samples
            .iter()
            .map(|s| FlowSample {
                position_px: s.position_px,
                flow_px_s: -s.flow_px_s,
            })
            .collect();
        let p = passage(
            &backwards,
            &[],
            FOCAL_PX,
            Motion::Lateral,
            0.156,
            1.0,
            &PassageConfig::default(),
        )
        .unwrap();
        assert_eq!((p.seen, p.blocking, p.room_m), (0, 0, [None, None]));
    }

    #[test]
    fn a_climb_clears_a_wall_once_its_top_is_below_the_cross_section() {
        // Climbing at 0.3 m/s before a wall 1.3 m ahead whose top is `below_m` under the
        // optical axis (negative: above it); the flow along y is +f V / Z.
        let climb = |below_m: f64| {
            front_mesh(|_, y| {
                let on_wall = y * 1.3 / FOCAL_PX >= below_m;
                let depth = if on_wall { 1.3 } else { 20.0 };
                [0.0, FOCAL_PX * 0.3 / depth]
            })
        };
        assert_eq!(open(&climb(-0.2), Motion::Climb, 0.3), Some(false));
        assert_eq!(open(&climb(0.2), Motion::Climb, 0.3), Some(false));
        assert_eq!(open(&climb(0.5), Motion::Climb, 0.3), Some(true));
    }

    #[test]
    fn the_config_is_checked() {
        let bad = PassageConfig {
            look_ahead_per_height: 0.0,
            ..PassageConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("look_ahead_per_height")
        );
        let bad = PassageConfig {
            min_seen: 0,
            ..PassageConfig::default()
        };
        assert!(bad.validate().is_err());
        PassageConfig::default().validate().unwrap();
    }
}
