//! η of what lies in the vehicle's path, not only of the mesh's dominant surface (not in the
//! paper; issue 24).
//!
//! Why. Eq. 16 is fitted on the surface most of `cam_f`'s mesh points agree on
//! ([`super::ttc`]). A pillar 0.3 m wide 2 m ahead covers two of the mesh's twelve columns:
//! the far background wins the fit, η stays small, S_o never rises, and the vehicle flies
//! into the pillar (tuning world `corridors-62`).
//!
//! How. Flying ahead, every point's flow points away from the focus of expansion at the rate
//! of its own surface (eq. 18 point by point): OF_i = η_i (p_i − p_foe), so
//! η_i = OF_i · (p_i − p_foe) / |p_i − p_foe|², with the focus from the dominant fit, or
//! with `focus_from_flows` where the flows point from ([`super::focus`]: that one depends
//! on the motion only, not on the depths, where the fit's tilts over surfaces at different
//! depths). With the forward speed V (from `cam_d`'s
//! flow and the altitude) the point's depth is Z_i = V / η_i, and its place across the way
//! is (x_i, y_i) Z_i / f. The points within the vehicle's cross-section grown by a margin
//! (`half_width_m`, `half_height_m`) are in its path; the path's η is the median of their
//! η_i when there are `min_points` of them or more. (The path narrows in the image as 1 / Z,
//! so its points are mostly on the nearest surface in it; a high rank of the η_i instead
//! read a plain wall's η high by its noise, S_o 1.2 m from a wall for a stop at 1 m.) It
//! replaces the dominant surface's η only where it shows a nearer surface (`nearer_ratio`:
//! over fewer points, it is the noisier measure of one and the same wall). Points
//! nearer the focus than `min_offset_px` are left out (their flow is too small to tell η
//! from the noise), and so are points whose flow is not radial within `max_flow_angle_rad`
//! (tracking errors, as at an occluding edge: beside the `lateral` box, through 100 ms and
//! 5 % loss, such points read η 0.4–0.9 /s in single frames, a false S_o).
//!
//! Beside the path. The other way round, the dominant surface may lie beside the path: in a
//! gap 1.4 m wide between a box and a side wall, the fit settled on the surfaces at the
//! mesh's sides (η 0.27 /s, 1.9 m at 0.5 m/s) while nothing lay ahead (η 0.02 /s in truth),
//! and S_o stopped the vehicle in the gap, twice, until it climbed the box instead
//! (evaluation world `corridors-1049`). The fit's own points tell: at its own depth V / η_i
//! each lies (x_i, y_i) V / (η_i f) across; when fewer than `min_points` of them are within
//! the cross-section, the surface is beside the path ([`surface_in_path`]), and S_o takes
//! the path's η alone (none: S_o keeps its state). Only points whose own η_i is the
//! surface's count: near the focus every fit keeps a far surface's small flows. The η sent
//! for eq. 41 stays the dominant surface's, so the vehicle still slows between the two.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::{ConfigError, FlowSample, at_least, median, positive, within};

const SECTION: &str = "vision.path";

/// The `[vision.path]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathConfig {
    /// Whether η takes the path into account (false: the dominant surface's η alone, as in
    /// the paper). On by default: over 60 evaluation worlds nobody had looked at (seeds
    /// 1060–1119) it took success from 49 to 53 and crash-free from 52 to 57, mostly
    /// pillars met head-on, which fill too little of the view to be the dominant surface
    /// (README).
    pub enabled: bool,
    /// Half the width of the way the vehicle sweeps, its reach and a margin, m.
    pub half_width_m: f64,
    /// Half its height, m: the same reach and margin, as the passage's cross-section (the
    /// score's collision radius is a sphere). At 0.3 m, the reach alone, a box's top 0.27 m
    /// under the flight height after a climb lay in the path over a strip too thin for the
    /// mesh's rows, and the vehicle flew over it within its reach (evaluation world
    /// `corridors-1155`).
    pub half_height_m: f64,
    /// Points in the path needed for its η to count.
    pub min_points: usize,
    /// Points nearer the focus of expansion than this are left out, px.
    pub min_offset_px: f64,
    /// Below this forward speed the path is not judged, m/s.
    pub min_speed_m_s: f64,
    /// The path is judged only while the vehicle flies ahead: its speed across the optical
    /// axis (the slide and the climb together) at most this share of its forward speed. A
    /// take-off climbs at 0.5 m/s with a forward speed of a few cm/s from the floor's
    /// noise: every point's η_i then measures the climb, not a depth ahead (tuning worlds
    /// `corridors-14`, `-15`, `-17`: S_o during the take-off).
    pub max_crossing_ratio: f64,
    /// A point whose flow turns more than this from the radial is left out, rad.
    pub max_flow_angle_rad: f64,
    /// The path's η replaces the dominant surface's when it is this many times larger:
    /// a surface in the path at two thirds of the dominant one's depth or nearer (within
    /// that, the two are one surface and the dominant fit, over many more points, is the
    /// better measure).
    pub nearer_ratio: f64,
    /// Whether the points are placed about the focus where the flows point from
    /// ([`super::focus`]) rather than the dominant fit's (eq. 17), which tilts over
    /// surfaces at different depths. Off by default until measured on the evaluation set:
    /// on, it turned the side `course-plain` seed 2 chose at its plain wall, and the slide
    /// ended 0.46 m from the side wall, which the frontal displacement after the climb read
    /// inside the path (0.43–0.45 m: S_o, and the operator's stop came over the wall).
    pub focus_from_flows: bool,
    /// A point is left out of that focus's least squares when its residual is beyond this
    /// many of their robust σ.
    pub focus_residual_sigmas: f64,
    /// That focus stands when its standard error is within this on both axes, px.
    pub max_focus_std_px: f64,
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            half_width_m: 0.45,
            half_height_m: 0.45,
            min_points: 4,
            min_offset_px: 10.0,
            min_speed_m_s: 0.1,
            max_crossing_ratio: 0.5,
            max_flow_angle_rad: 0.35,
            nearer_ratio: 1.5,
            focus_from_flows: false,
            focus_residual_sigmas: 3.0,
            max_focus_std_px: 5.0,
        }
    }
}

impl PathConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "half_width_m", self.half_width_m)?;
        positive(SECTION, "half_height_m", self.half_height_m)?;
        at_least(SECTION, "min_points", self.min_points, 1)?;
        positive(SECTION, "min_offset_px", self.min_offset_px)?;
        positive(SECTION, "min_speed_m_s", self.min_speed_m_s)?;
        within(
            SECTION,
            "max_crossing_ratio",
            self.max_crossing_ratio,
            0.0,
            10.0,
        )?;
        within(
            SECTION,
            "max_flow_angle_rad",
            self.max_flow_angle_rad,
            0.0,
            1.5,
        )?;
        within(SECTION, "nearer_ratio", self.nearer_ratio, 1.0, 100.0)?;
        positive(SECTION, "focus_residual_sigmas", self.focus_residual_sigmas)?;
        positive(SECTION, "max_focus_std_px", self.max_focus_std_px)
    }
}

/// The vehicle's speed in `cam_f`'s frame: ahead along the optical axis, and across it
/// (the slide and the climb), m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Velocity {
    /// Along the optical axis, m/s.
    pub forward_m_s: f64,
    /// Across it, m/s (its sign does not matter).
    pub crossing_m_s: [f64; 2],
}

impl Velocity {
    /// Whether the vehicle flies ahead, fast enough and straight enough to judge its path.
    pub(super) fn ahead(&self, config: &PathConfig) -> bool {
        let [a, b] = self.crossing_m_s;
        let crossing = a.hypot(b);
        self.forward_m_s.is_finite()
            && crossing.is_finite()
            && self.forward_m_s >= config.min_speed_m_s
            && crossing <= config.max_crossing_ratio * self.forward_m_s
    }
}

/// A point's own η_i = (F · d) / |d|² (eq. 18: each flow radial from the focus, d the
/// point's offset from it) and the angle of its flow F from d, rad; `None` within
/// `min_offset_px` of the focus or when not finite.
fn radial_eta(s: &FlowSample, focus_px: Vector2<f64>, config: &PathConfig) -> Option<(f64, f64)> {
    let offset = s.position_px - focus_px;
    let distance2 = offset.norm_squared();
    if distance2 < config.min_offset_px * config.min_offset_px {
        return None;
    }
    let radial = s.flow_px_s.dot(&offset);
    let eta = radial / distance2;
    eta.is_finite()
        .then(|| (eta, s.flow_px_s.perp(&offset).abs().atan2(radial)))
}

/// A point seen flying ahead at `speed_m_s`: its own η_i and the angle of its flow from the
/// radial ([`radial_eta`]), and its place across the way at its own depth V / η_i,
/// (x_i, y_i) V / (η_i f), m (the image's axes: x right, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Placed {
    pub eta_per_s: f64,
    pub angle_rad: f64,
    pub across_m: Vector2<f64>,
}

impl Placed {
    /// Whether the point closes in with its flow radial from the focus within
    /// `max_flow_angle_rad` (eq. 18; one that is not is a tracking error, as at an
    /// occluding edge).
    pub(super) fn radial(&self, config: &PathConfig) -> bool {
        self.eta_per_s > 0.0 && self.angle_rad <= config.max_flow_angle_rad
    }
}

/// `s` placed ([`Placed`]); `None` where [`radial_eta`] is.
pub(super) fn place(
    s: &FlowSample,
    focus_px: Vector2<f64>,
    focal_px: f64,
    speed_m_s: f64,
    config: &PathConfig,
) -> Option<Placed> {
    let (eta_per_s, angle_rad) = radial_eta(s, focus_px, config)?;
    Some(Placed {
        eta_per_s,
        angle_rad,
        across_m: s.position_px * (speed_m_s / eta_per_s / focal_px),
    })
}

/// Whether a place across the way lies within the path's cross-section.
fn in_cross_section(across_m: Vector2<f64>, config: &PathConfig) -> bool {
    across_m.x.abs() <= config.half_width_m && across_m.y.abs() <= config.half_height_m
}

/// The path's η, 1/s, from the derotated flows `samples` (positions from the principal
/// point), the focus of expansion `focus_px`, the focal length and the vehicle's velocity;
/// `None` when too few points lie in the path or the vehicle is not flying ahead.
pub fn path_eta(
    samples: &[FlowSample],
    focus_px: Vector2<f64>,
    focal_px: f64,
    velocity: Velocity,
    config: &PathConfig,
) -> Option<f64> {
    if !(velocity.ahead(config) && focal_px > 0.0) {
        return None;
    }
    let speed_m_s = velocity.forward_m_s;
    let in_path: Vec<f64> = samples
        .iter()
        .filter_map(|s| {
            let p = place(s, focus_px, focal_px, speed_m_s, config)?;
            (p.radial(config) && in_cross_section(p.across_m, config)).then_some(p.eta_per_s)
        })
        .collect();
    if in_path.len() < config.min_points {
        return None;
    }
    Some(median(in_path))
}

/// Whether the dominant surface (η `eta_per_s`, its points `inliers` of `samples`, the focus
/// `focus_px`) lies in the vehicle's path: `min_points` of its points or more within the
/// cross-section, each at its own depth V / η_i (as in [`path_eta`]); `None` when the
/// vehicle is not flying ahead or the surface is not closing. A point counts as the
/// surface's only where its own η_i is within `nearer_ratio` of the surface's: near the
/// focus a far surface's flows are as small as any fit expects there, and so are kept by
/// every fit (in `corridors-1049` the far end wall's points in the middle of the view were
/// kept by the fit of the surfaces at the sides, and the surface read as in the path).
/// Each point at its own depth, not the surface's: a side wall spans depths, and its
/// points up to `nearer_ratio` farther than the fit's depth, placed at that depth, come
/// nearer the axis by as much (in `corridors-1132` a side wall 0.53 m aside read 0.44 m
/// aside, inside the cross-section, and S_o stopped the vehicle in a gap 1.37 m wide).
pub fn surface_in_path(
    samples: &[FlowSample],
    inliers: &[bool],
    eta_per_s: f64,
    focus_px: Vector2<f64>,
    focal_px: f64,
    velocity: Velocity,
    config: &PathConfig,
) -> Option<bool> {
    if !(velocity.ahead(config) && focal_px > 0.0 && eta_per_s.is_finite() && eta_per_s > 0.0) {
        return None;
    }
    let speed_m_s = velocity.forward_m_s;
    let inside = samples
        .iter()
        .zip(inliers)
        .filter(|(s, kept)| {
            **kept
                && place(s, focus_px, focal_px, speed_m_s, config).is_some_and(|p| {
                    p.eta_per_s * config.nearer_ratio >= eta_per_s
                        && in_cross_section(p.across_m, config)
                })
        })
        .count();
    Some(inside >= config.min_points)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::vision::testing::ahead_mesh as mesh;
    use crate::vision::testing::{FRONT_FOCAL_PX as FOCAL_PX, FRONT_SPEED_M_S as SPEED_M_S};

    /// Flying straight ahead at `SPEED_M_S`.
    const AHEAD: Velocity = Velocity {
        forward_m_s: SPEED_M_S,
        crossing_m_s: [0.0, 0.0],
    };

    /// `cam_f`'s mesh flying ahead at 1 m between two side walls `walls_y_m` across (left
    /// negative), the floor below and a far wall `far_m` ahead.
    fn corridor(far_m: f64, walls_y_m: [f64; 2]) -> Vec<FlowSample> {
        mesh(far_m, f64::INFINITY, [0.0, 0.0])
            .into_iter()
            .map(|s| {
                let p = s.position_px;
                let wall_y_m = if p.x < 0.0 {
                    walls_y_m[0]
                } else {
                    walls_y_m[1]
                };
                let wall_m = FOCAL_PX * wall_y_m / p.x;
                let depth = SPEED_M_S / (s.flow_px_s.dot(&p) / p.norm_squared());
                FlowSample {
                    position_px: p,
                    flow_px_s: p * (SPEED_M_S / depth.min(wall_m)),
                }
            })
            .collect()
    }

    #[test]
    fn a_pillar_in_the_path_is_seen_where_the_dominant_surface_is_far() {
        // A pillar 0.3 m wide, 2 m ahead, in front of the vehicle; the far wall at 12 m.
        let samples = mesh(12.0, 2.0, [-0.1, 0.2]);
        let eta = path_eta(
            &samples,
            Vector2::zeros(),
            FOCAL_PX,
            AHEAD,
            &PathConfig::default(),
        )
        .unwrap();
        assert!((eta - SPEED_M_S / 2.0).abs() < 1e-9, "{eta}");
    }

    #[test]
    fn beside_the_path_or_below_it_nothing_is_seen_nearer() {
        // The same pillar 1 m to the right of the path: only the far wall is in it.
        // (At 12 m the path is narrower than the mesh's columns: no point is in it.)
        let samples = mesh(12.0, 2.0, [0.9, 1.2]);
        let config = PathConfig::default();
        assert_eq!(
            path_eta(&samples, Vector2::zeros(), FOCAL_PX, AHEAD, &config),
            None
        );
        // The far wall at 3 m is seen.
        let samples = mesh(3.0, 2.0, [0.9, 1.2]);
        let eta = path_eta(&samples, Vector2::zeros(), FOCAL_PX, AHEAD, &config).unwrap();
        assert!((eta - SPEED_M_S / 3.0).abs() < 1e-9, "{eta}");
        // The floor (1 m below) never counts, however near.
        let floor_only = mesh(f64::INFINITY, f64::INFINITY, [0.0, 0.0]);
        assert_eq!(
            path_eta(
                &floor_only,
                Vector2::zeros(),
                FOCAL_PX,
                AHEAD,
                &PathConfig::default()
            ),
            None
        );
    }

    #[test]
    fn a_surface_ahead_is_in_the_path_and_one_beside_it_is_not() {
        let config = PathConfig::default();
        let judge = |samples: &[FlowSample], inliers: &[bool], eta: f64, velocity: Velocity| {
            surface_in_path(
                samples,
                inliers,
                eta,
                Vector2::zeros(),
                FOCAL_PX,
                velocity,
                &config,
            )
        };
        let all = |samples: &[FlowSample]| vec![true; samples.len()];
        // A wall across the way 2 m ahead: its points in the middle are in the path.
        let wall = mesh(2.0, f64::INFINITY, [0.0, 0.0]);
        let eta = SPEED_M_S / 2.0;
        let inliers = all(&wall);
        assert_eq!(judge(&wall, &inliers, eta, AHEAD), Some(true));
        // The same surface, its points only those more than 60 px to the side (a side wall
        // and a box's face at the mesh's rims, the middle far): beside the path.
        let inliers: Vec<bool> = wall.iter().map(|s| s.position_px.x.abs() > 60.0).collect();
        assert_eq!(judge(&wall, &inliers, eta, AHEAD), Some(false));
        // Nearer, the same columns are within the cross-section (0.45 m at 0.7 m is 103 px).
        let near = mesh(0.7, f64::INFINITY, [0.0, 0.0]);
        assert_eq!(judge(&near, &inliers, SPEED_M_S / 0.7, AHEAD), Some(true));
        // A pillar 2 m ahead beside the path, the far wall at 12 m behind: a fit of the
        // pillar that also keeps the middle's points (their flows are small, as any fit
        // expects near the focus) is still beside the path.
        let pillar = mesh(12.0, 2.0, [0.9, 1.2]);
        let kept: Vec<bool> = pillar
            .iter()
            .map(|s| s.position_px.x > 60.0 || s.position_px.norm() < 40.0)
            .collect();
        assert_eq!(judge(&pillar, &kept, eta, AHEAD), Some(false));
        // In a gap between two side walls, 0.5 m to the left and 0.8 m to the right, the far
        // wall at 12 m: a fit at 1.33 m keeps the walls' points from 0.89 m to 2 m deep
        // (η_i within 1.5 of its η). At the fit's depth the left wall's column 1.83 m deep
        // would lie 0.36 m aside; at its own depth it is 0.5 m aside, beside the path.
        let gap = corridor(12.0, [-0.5, 0.8]);
        let eta = SPEED_M_S / 1.33;
        let kept: Vec<bool> = gap
            .iter()
            .map(|s| {
                let own = s.flow_px_s.dot(&s.position_px) / s.position_px.norm_squared();
                own * config.nearer_ratio >= eta && own <= eta * config.nearer_ratio
            })
            .collect();
        assert!(kept.iter().filter(|k| **k).count() >= 2 * config.min_points);
        assert_eq!(judge(&gap, &kept, eta, AHEAD), Some(false));
        // Not flying ahead, or a surface that is not closing: not judged.
        let climbing = Velocity {
            crossing_m_s: [0.0, 0.5],
            ..AHEAD
        };
        assert_eq!(judge(&wall, &inliers, eta, climbing), None);
        assert_eq!(judge(&wall, &inliers, 0.0, AHEAD), None);
    }

    #[test]
    fn flows_that_are_not_radial_are_tracking_errors() {
        // The pillar's points flow sideways, as Lucas–Kanade's do on an occluding edge.
        let mut samples = mesh(12.0, 2.0, [-0.1, 0.2]);
        for s in &mut samples {
            if s.position_px.x.abs() < 12.0 {
                s.flow_px_s = Vector2::new(-s.flow_px_s.y, s.flow_px_s.x) * 2.0;
            }
        }
        let config = PathConfig::default();
        assert_eq!(
            path_eta(&samples, Vector2::zeros(), FOCAL_PX, AHEAD, &config),
            None
        );
    }

    #[test]
    fn hovering_or_too_few_points_judges_nothing() {
        let samples = mesh(12.0, 2.0, [-0.1, 0.2]);
        let config = PathConfig::default();
        assert_eq!(
            path_eta(
                &samples,
                Vector2::zeros(),
                FOCAL_PX,
                Velocity {
                    forward_m_s: 0.05,
                    ..AHEAD
                },
                &config
            ),
            None
        );
        // A take-off: climbing at 0.5 m/s with a forward speed of the floor's noise, or a
        // slide with some forward drift, is not flying ahead.
        for crossing_m_s in [[0.0, 0.5], [0.3, 0.0]] {
            let motion = Velocity {
                crossing_m_s,
                ..AHEAD
            };
            assert_eq!(
                path_eta(&samples, Vector2::zeros(), FOCAL_PX, motion, &config),
                None,
                "{crossing_m_s:?}"
            );
        }
        // Within the share, the path is judged.
        let motion = Velocity {
            crossing_m_s: [0.1, 0.1],
            ..AHEAD
        };
        assert!(path_eta(&samples, Vector2::zeros(), FOCAL_PX, motion, &config).is_some());
        let few = PathConfig {
            min_points: 1000,
            ..config
        };
        assert_eq!(
            path_eta(&samples, Vector2::zeros(), FOCAL_PX, AHEAD, &few),
            None
        );
    }
}
