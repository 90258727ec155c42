//! The navigation state machine of section IV-C and Fig. 3, pure: the alarms and flows of
//! the vision in, the navigation state and the flow references of eq. 40 and 42 out, every
//! transition with its cause and time.
//!
//! ```text
//!   Hover ──(vehicle in displacement: the operator's start)──▶ Frontal
//!   Frontal ──S_o──▶ hover ──stopped──▶ Lateral
//!   Lateral ──S1──▶ hover ──▶ Frontal          Lateral ──S2──▶ hover ──▶ Altitude
//!   Altitude ──S3──▶ hover ──▶ Frontal         Altitude ──S4──▶ DeadEnd (back down, hover)
//!   Frontal ──η unknown──▶ hover ──η known, stopped──▶ Frontal
//!   Lateral ──bound or side watch──▶ hover ──▶ Altitude
//!   Lateral ──side watch, too near (slide_back)──▶ hover ──▶ Lateral back ──▶ hover ──▶ Altitude
//!   Lateral ──way ahead open──▶ hover ──▶ Frontal
//!   Altitude ──way ahead open──▶ hover ──▶ Frontal
//!   Altitude ──bound or watch above──▶ DeadEnd (back down, hover; search_other_side off)
//!   Altitude ──S4, bound or watch above──▶ back down ──▶ hover ──▶ Lateral, the other way
//!   Lateral, the other way ──S2, bound or side watch──▶ DeadEnd (hover)
//!   any ──(vehicle leaves displacement: stop, kill, link-loss hover)──▶ Hover
//! ```
//!
//! Who decides. The operator's start and stop go to the vehicle, whose mode is the
//! authority: the machine leaves Hover when the vehicle reports `displacement` and returns
//! to it whenever the vehicle reports anything else, so a link-loss hover or the operator's
//! stop end the manoeuvre however they arrive. A dead end stays until then.
//!
//! After a dead end (not in the paper). A climb that ends in a dead end comes back down to
//! the altitude it started from (at `climb_rate_m_s`, slowing over the last metre), then
//! hovers with references zero. A flow is a speed over the height, so the same flow error
//! is three times the drift at 3 m: hovering there for the operator, a vehicle 0.47 m from a
//! side wall drifted 0.3 m in 110 s and touched the wall on the way down (evaluation world
//! `corridors-1029`). It came up through that space, so the way down is clear.
//!
//! The brief hovers of the paper ("smooth transitions by brief instants of hovering
//! flight"): between two displacement modes the references are zero for at least
//! `pause_s`, and until the downward flow has stayed below `stopped_flow_px_s` for
//! `stopped_for_s` (the vehicle has stopped), before the next mode starts.
//!
//! Clearance. S1 and S3 rise as the optical axis clears the obstacle's edge, when the
//! vehicle's body has not yet: the displacement goes on for `clearance_s` (references
//! unchanged, the state still Lateral or Altitude) before its brief hover, so the frontal
//! displacement that follows passes with room. A slide's clearance ends sooner where the
//! room across on the side of motion has fallen to the room behind ([`crate::vision::passage`]:
//! the nearest surface across either side within the look-ahead) for `passage_confirm_s`: in
//! a gap the vehicle stops in the middle, not by the next surface (not in the paper).
//!
//! Alarms. The vision's S_o and S1–S4 are latched until reset ([`crate::vision`]); the
//! machine asks for a reset ([`Step::reset_alarms`]) when Frontal starts (S_o) and once a
//! lateral or altitude displacement has reached its speed (`lateral_settle_s` or
//! `altitude_settle_s` after it starts), as
//! the avoidance alarms' derivative test needs (eq. 23–26 assume t > 0 at a steady speed).
//!
//! References (flows of `cam_d`, −f·V/Z, so forward and rightward motion give negative
//! flows):
//! - Frontal: V̄_OFx^d ref = −`cruise_flow_px_s`, V̄_OFy^d ref = 0 (eq. 40); the vehicle adds
//!   the anti-collision pitch of eq. 41 on board.
//! - Lateral: V̄_OFx^d ref = 0 and V̄_OFy^d ref = ∓(`lateral_flow_px_s` + V̄_av ref), with eq.
//!   42's deceleration V̄_av ref = −k_av ‖V̄_OFy^f − WMA‖, floored at zero speed; the sign of
//!   the side chosen.
//! - Altitude: both flows zero, and a climb rate `climb_rate_m_s` decelerated the same way by
//!   k_av^z ‖V̄_OFz^f − WMA‖ (m/s per px/s), floored at zero.
//!
//! Speed at height (not in the paper, which flies at one height). A flow is a speed over the
//! height, so after a climb over a low wall the same references would fly 2.6 times as fast,
//! and stop 2.6² times as far; above `speed_height_m` the frontal and lateral references
//! shrink by `speed_height_m` / altitude, so the speeds stay those of that height. The
//! altitude there is the sonar's range, the depth `cam_d`'s flows are expressed at
//! ([`crate::vision::surfaces`]): over a low wall's top, the top's.
//!
//! Unknown η. Where the vision is unsure the vehicle slows and holds: once η has been unknown
//! (the fit of eq. 16 failed or is unsure, or no `cam_f` frame came) for longer than
//! `eta_unknown_hold_s`, the frontal displacement stops (its brief hover, cause
//! `eta_unknown`), and a frontal displacement starts only while η is known. The vehicle
//! does the same on board when its η goes stale (`vehicle/src/flight.rs`).
//!
//! Bounds (not in the paper, which relies on S2 and S4 alone). A lateral displacement ends
//! after `max_lateral_m` of travel (integrated from `cam_d`'s flow and the vehicle's
//! altitude, V = −flow Z / f) or `max_lateral_s`, and when the watch on the side of motion
//! sees a nearer surface coming ([`crate::vision::rim`]: the leading rim of `cam_f`'s mesh,
//! or of the image's edge, flowing `side_flow_ratio` times the reference, the WMA of eq.
//! 21, and times the band inside it (a surface along the motion, not a face across it), its
//! surface within `watch_clearance_m` across, for `side_confirm_s`);
//! each as S2 would (the altitude displacement follows). An altitude displacement ends
//! after `max_climb_m` of climb or `max_altitude_s`, at `ceiling_m` (the climb, or S3's
//! clearance, goes no higher than the vehicle can), and when the top rim sees a surface
//! above coming, each as S4 would (a dead end). The watches count once the displacement has
//! settled, as S1–S4 do.
//!
//! The slide back (not in the paper; `slide_back`, off by default). The side watch on the
//! mesh's rim saw a side wall only once the wall was nearer than the surface ahead along
//! the rim's line of sight (the edge columns see it sooner, [`crate::vision::rim`]): a wall
//! ahead at Z_w shows a side wall at d in the rim (offset o) only for d < o Z_w / f, at 1.3
//! times the reference for d < o Z_w / (1.3 f). With the wall ahead 1.3 m away that is 0.49 m, less than
//! `watch_clearance_m`, and the confirmation and the braking add 0.1 m more: the slide of
//! `course-plain` ended 0.42 m from the side wall, evaluation world `corridors-1127` 0.35 m,
//! inside the path's cross-section (reach and margin, 0.45 m: [`crate::vision::path`]), so
//! that after the climb the frontal displacement read the side wall as an obstacle ahead.
//! So while the watch holds it places the surface it sees (the vehicle's lateral position,
//! integrated from `cam_d`'s flow and the altitude, plus the rim's distance across,
//! [`Rim::distance_m`], the nearest so far); when the watch ends the slide and the vehicle
//! has stopped nearer than `watch_clearance_m` to that place, it slides back the other way
//! (through the space it came through) until it is that far, then hovers (cause
//! `BackedOff`) before the climb. The slide back ends at `max_lateral_s` too. Off by
//! default: over the evaluation worlds 1060–1179 it let `course-plain` and two worlds pass,
//! and turned five false dead ends in the 1.3 m gaps between a box and a side wall into
//! contacts (README): back in the gap, the climb found the way ahead open at once, and the
//! vehicle went on, through false S_o in the gap, to climb the box with 0.1 m to spare.
//!
//! The other side (not in the paper; `search_other_side`, on by default). The side is chosen
//! from what the view showed while approaching, and an obstacle wider than the view, or a
//! choice the noise decided, sends the slide the wrong way: in a corridor 9.3 m wide the
//! slide went 3 m one way, the climb found no way over, and a dead end was declared with an
//! opening 2.5 m the other side of the start (evaluation world 1065). So a climb that
//! ends without a way (S4, its bounds, the watch above, the ceiling, and the ceiling met by
//! the clearance after S3 or the way seen open: the body cannot clear what the optical axis
//! did; evaluation worlds 1155 and 1197, each beside a box whose way round lay the other
//! side) comes back down to the
//! altitude it started from (state Altitude, cause of the climb's end; then `BackDown`), and
//! slides the other way, once, with the bounds grown by the first slide's travel (so that it
//! searches as far beyond the start as the first did: `max_lateral_m` plus that travel, and
//! `max_lateral_s` in proportion); that slide ends as any other does, except that what
//! blocks it (S2, its bounds, the side watch) is the dead end, at that altitude, with no
//! second climb.
//!
//! The way ahead (not in the paper either; `[vision.passage] enabled`, on by default).
//! S1 and S3 read the crossing from the dominant surface's flow, which through a narrow gap
//! stays a side wall's; so a slide or a climb also ends once the way ahead has been open
//! for `passage_confirm_s` after the displacement settled ([`crate::vision::passage`]: the
//! vehicle's cross-section grown by a margin clear of every surface nearer than a
//! look-ahead depth, from each point's parallax). Both are followed by S1's and S3's
//! clearance: the margin of the cross-section alone (0.15 m over the vehicle's reach) let
//! box edges be grazed on the way past, and the mesh is a band ±0.3 m tall at 1.3 m, so a
//! wall's top leaves it before it leaves the margin.
//!
//! The side. Chosen when S_o stops the frontal displacement, from the frontal flow. First
//! by the least slide either side that clears what lies ahead, seen from each point's
//! depth ([`crate::vision::sidestep`]), over the frames of the last `side_average_s`: the
//! median of each side's, a side beyond the view counting as infinite. The side whose
//! median is the smaller and within the view is the way round. When neither side's is
//! (an obstacle wider than the view), by η of the left and right halves of `cam_f`'s mesh
//! while approaching, each averaged over the last `side_average_s` (an exponential
//! average); the half with the smaller η sees farther surfaces and is the way round.
//! Ties, or no measurement, go to `preferred_side`. (Not the last measurement alone: as
//! the obstacle fills the view both halves see mostly it, and at S_o their η are within
//! noise of each other; seconds before, the half beside the nearer edge measured a third
//! of the other's.)
//! Before either, a side with no room for the slide is not taken when the other has it:
//! one where the room beside the path ([`crate::vision::sidestep::side_room_m`]: what lies
//! beside it nearer than the surface ahead, so an obstacle's own face is not a wall; the
//! median over the same frames, nothing seen counting as infinite) is less than the slide that
//! clears the way (none where that is not known) plus `watch_clearance_m`, so that the watch
//! on the side of motion would end the slide before it clears (evaluation world
//! `corridors-1071`: 0.56 m from a side wall, the slide went to it).

use std::collections::VecDeque;

use protocol::SimTime;
use protocol::link::gcs_to_vehicle::{Alarms, NavState};
use protocol::link::vehicle_to_gcs::FlightMode;
use serde::{Deserialize, Serialize};

use crate::vision::rim::{Rim, RimFlows};
use crate::vision::{ConfigError, ground_speed_m_s, median};

const SECTION: &str = "navigation";

/// A side of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Towards body −Y.
    Left,
    /// Towards body +Y.
    Right,
}

impl Side {
    /// The sign of body Y on this side.
    fn sign(self) -> f64 {
        match self {
            Side::Left => -1.0,
            Side::Right => 1.0,
        }
    }

    /// The index of this side in a left-right pair.
    fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// The side opposite.
    fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// The `[navigation]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigationConfig {
    /// Frontal displacement's forward flow, px/s (the reference is its negative).
    pub cruise_flow_px_s: f64,
    /// Lateral displacement's flow before deceleration, px/s.
    pub lateral_flow_px_s: f64,
    /// Altitude displacement's climb rate before deceleration, m/s.
    pub climb_rate_m_s: f64,
    /// k_av of eq. 42 on the lateral axis, px/s of reference per px/s of deviation.
    pub k_av_lateral: f64,
    /// k_av of eq. 42 on the vertical axis, m/s of climb per px/s of deviation.
    pub k_av_vertical_m_s_per_px_s: f64,
    /// The least hover between two displacement modes, s.
    pub pause_s: f64,
    /// Below this downward flow (both axes) the vehicle counts as stopped, px/s.
    pub stopped_flow_px_s: f64,
    /// For this long, s.
    pub stopped_for_s: f64,
    /// Time for a lateral displacement to reach its speed (the flow loop's overshoot on
    /// starting the slide would read as a rise), after which S1 and S2 count, s.
    pub lateral_settle_s: f64,
    /// The same for the altitude displacement, S3 and S4, s.
    pub altitude_settle_s: f64,
    /// The side to avoid by when the frontal flow does not tell.
    pub preferred_side: Side,
    /// The time constant of the half-mesh η's average that chooses the side, s.
    pub side_average_s: f64,
    /// The frontal and lateral references rise from zero to their flows over this long, s (a
    /// ramp for a smooth start without overshoot, as the paper's Fig. 5 shows; through a
    /// delayed link a step overshoots by half and is still ringing when the alarms start).
    pub ramp_s: f64,
    /// After S1 or S3 the displacement goes on this long before its hover, s.
    pub clearance_s: f64,
    /// The frontal displacement holds once η has been unknown this long, s.
    pub eta_unknown_hold_s: f64,
    /// A lateral displacement ends after this much travel, m.
    pub max_lateral_m: f64,
    /// Or after this long, s.
    pub max_lateral_s: f64,
    /// An altitude displacement ends after this much climb, m.
    pub max_climb_m: f64,
    /// Or after this long, s.
    pub max_altitude_s: f64,
    /// The highest altitude a climb may reach: under the vehicle's own ceiling (its `[modes]
    /// max_altitude_m`, 3.5 m, where its altitude reference stops), so that a climb the
    /// vehicle cannot continue, or a clearance it cannot fly, ends in a dead end, m.
    pub ceiling_m: f64,
    /// The watch on the side of motion: the leading rim's flow over the reference that
    /// means a nearer surface is coming.
    pub side_flow_ratio: f64,
    /// For this long, s.
    pub side_confirm_s: f64,
    /// And the surface the rim sees within this distance across (the vehicle's reach, 0.3
    /// m, and a margin), m.
    pub watch_clearance_m: f64,
    /// A slide the side watch ends nearer than `watch_clearance_m` to its surface slides back
    /// to that distance before the climb (off: the climb starts where the slide stopped).
    pub slide_back: bool,
    /// The way ahead must stay open this long to end a slide or a climb, s.
    pub passage_confirm_s: f64,
    /// A climb that finds no way comes back down and slides the other way before the dead
    /// end (off: the dead end at once, the paper's S4).
    pub search_other_side: bool,
    /// The height at which the frontal and lateral flows give their speeds: higher, the
    /// references shrink by this over the altitude, so that a climb does not speed the
    /// vehicle up (a flow is a speed over the height), m.
    pub speed_height_m: f64,
}

impl Default for NavigationConfig {
    fn default() -> Self {
        Self {
            cruise_flow_px_s: 60.0,
            lateral_flow_px_s: 25.0,
            climb_rate_m_s: 0.3,
            k_av_lateral: 0.5,
            k_av_vertical_m_s_per_px_s: 0.005,
            pause_s: 1.0,
            stopped_flow_px_s: 10.0,
            stopped_for_s: 0.3,
            lateral_settle_s: 3.0,
            altitude_settle_s: 2.0,
            preferred_side: Side::Left,
            side_average_s: 2.0,
            ramp_s: 1.0,
            clearance_s: 2.0,
            eta_unknown_hold_s: 0.3,
            max_lateral_m: 3.0,
            max_lateral_s: 30.0,
            max_climb_m: 2.0,
            max_altitude_s: 20.0,
            ceiling_m: 3.4,
            side_flow_ratio: 1.3,
            side_confirm_s: 0.3,
            watch_clearance_m: 0.6,
            slide_back: false,
            passage_confirm_s: 0.2,
            search_other_side: true,
            speed_height_m: 1.0,
        }
    }
}

impl NavigationConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::NotPositive {
                    section: SECTION,
                    field,
                    value,
                })
            }
        };
        positive("cruise_flow_px_s", self.cruise_flow_px_s)?;
        positive("lateral_flow_px_s", self.lateral_flow_px_s)?;
        positive("climb_rate_m_s", self.climb_rate_m_s)?;
        positive("stopped_flow_px_s", self.stopped_flow_px_s)?;
        positive("side_average_s", self.side_average_s)?;
        positive("max_lateral_m", self.max_lateral_m)?;
        positive("max_lateral_s", self.max_lateral_s)?;
        positive("max_climb_m", self.max_climb_m)?;
        positive("max_altitude_s", self.max_altitude_s)?;
        positive("ceiling_m", self.ceiling_m)?;
        positive("watch_clearance_m", self.watch_clearance_m)?;
        positive("speed_height_m", self.speed_height_m)?;
        if !(self.side_flow_ratio.is_finite() && self.side_flow_ratio > 1.0) {
            return Err(ConfigError::OutOfRange {
                section: SECTION,
                field: "side_flow_ratio",
                value: self.side_flow_ratio,
                min: 1.0,
                max: f64::INFINITY,
            });
        }
        for (field, value) in [
            ("k_av_lateral", self.k_av_lateral),
            (
                "k_av_vertical_m_s_per_px_s",
                self.k_av_vertical_m_s_per_px_s,
            ),
            ("pause_s", self.pause_s),
            ("stopped_for_s", self.stopped_for_s),
            ("lateral_settle_s", self.lateral_settle_s),
            ("altitude_settle_s", self.altitude_settle_s),
            ("ramp_s", self.ramp_s),
            ("clearance_s", self.clearance_s),
            ("eta_unknown_hold_s", self.eta_unknown_hold_s),
            ("side_confirm_s", self.side_confirm_s),
            ("passage_confirm_s", self.passage_confirm_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::NotPositive {
                    section: SECTION,
                    field,
                    value,
                });
            }
        }
        Ok(())
    }
}

/// Why the state changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// The vehicle entered displacement (the operator's start).
    Start,
    /// The vehicle left displacement (the operator's stop or kill, a failsafe).
    VehicleLeftDisplacement,
    /// S_o: an obstacle ahead (eq. 20).
    ObstacleAhead,
    /// S1: crossed laterally (eq. 23).
    CrossedLaterally,
    /// S2: lateral avoidance impossible (eq. 24).
    BlockedLaterally,
    /// S3: crossed in altitude (eq. 25).
    CrossedInAltitude,
    /// S4: a dead end (eq. 26).
    DeadEnd,
    /// The hover between two modes is over and the vehicle has stopped.
    Stopped,
    /// η unknown for longer than `eta_unknown_hold_s`.
    EtaUnknown,
    /// The lateral displacement travelled `max_lateral_m`.
    LateralDistanceBound,
    /// The lateral displacement lasted `max_lateral_s`.
    LateralTimeBound,
    /// The watch on the side of motion saw a nearer surface coming.
    SideObstacle,
    /// The slide back after the side watch is `watch_clearance_m` from the surface it saw.
    BackedOff,
    /// The altitude displacement climbed `max_climb_m`.
    ClimbBound,
    /// The altitude displacement lasted `max_altitude_s`.
    AltitudeTimeBound,
    /// The climb, or the clearance after S3, reached `ceiling_m`.
    Ceiling,
    /// The watch above saw a surface coming.
    ObstacleAbove,
    /// The way ahead opened during the slide ([`crate::vision::passage`]).
    PassageBeside,
    /// The way ahead opened during the climb.
    PassageAbove,
    /// Back down after a climb that found no way, before the slide the other way.
    BackDown,
}

/// A state change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// When (station time).
    pub t_us: SimTime,
    /// From.
    pub from: NavState,
    /// To.
    pub to: NavState,
    /// Why.
    pub cause: Cause,
}

/// What the vision says at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavInputs {
    /// The vehicle's mode from its last telemetry.
    pub vehicle_mode: Option<FlightMode>,
    /// S_o and S1–S4.
    pub alarms: Alarms,
    /// `cam_d`'s flows (V̄_OFx^d, V̄_OFy^d), px/s, when fresh.
    pub down_flow_px_s: Option<[f64; 2]>,
    /// `cam_f`'s flows minus their WMA (V̄_OFy^f − WMA, V̄_OFz^f − WMA), px/s.
    pub front_deviation_px_s: Option<[f64; 2]>,
    /// η of the left and right halves of `cam_f`'s mesh, 1/s.
    pub half_eta_per_s: Option<[f64; 2]>,
    /// The least slide to the left and to the right that clears what lies ahead, m (each
    /// `None` beyond the view; [`crate::vision::sidestep`]), from a fresh `cam_f` frame.
    pub side_clearance_m: Option<[Option<f64>; 2]>,
    /// The room to the left and to the right of the path flying ahead, m (each `None` when
    /// nothing is seen beside it; [`crate::vision::sidestep::side_room_m`]), from a fresh
    /// `cam_f` frame.
    pub side_room_m: Option<[Option<f64>; 2]>,
    /// The WMA of `cam_f`'s flows (eq. 21–22), px/s.
    pub front_wma_px_s: Option<[f64; 2]>,
    /// The flow at the rims of `cam_f`'s mesh.
    pub rim_flow_px_s: Option<RimFlows>,
    /// Whether the way ahead is open during a slide and during a climb
    /// ([`crate::vision::passage`]), from a fresh `cam_f` frame; `false` when unknown.
    pub passage_open: [bool; 2],
    /// The room to the left and to the right in a slide, m ([`crate::vision::passage`]),
    /// from a fresh `cam_f` frame; `None` when unknown or nothing is seen on that side.
    pub passage_room_m: [Option<f64>; 2],
    /// How long η has been unknown, s (0: known now; infinite: never known).
    pub eta_unknown_s: f64,
    /// The vehicle's altitude, m.
    pub altitude_m: Option<f64>,
    /// The sonar's range, the depth `cam_d`'s flows are expressed at
    /// ([`crate::vision::surfaces`]), m.
    pub flow_depth_m: Option<f64>,
    /// `cam_d`'s focal length, px.
    pub down_focal_px: Option<f64>,
    /// The vehicle's climb rate, m/s (up positive).
    pub climb_rate_m_s: Option<f64>,
}

/// The references of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct References {
    /// V̄_OFx^d ref, px/s.
    pub flow_x_px_s: f64,
    /// V̄_OFy^d ref, px/s.
    pub flow_y_px_s: f64,
    /// Climb rate, m/s, positive up.
    pub climb_rate_m_s: f64,
}

/// What one step gives.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Step {
    /// The transitions of the step, in order.
    pub transitions: Vec<Transition>,
    /// Reset the latched alarms now.
    pub reset_alarms: bool,
}

/// Where the machine is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not displacing: the vehicle is not in displacement mode.
    Idle,
    Frontal,
    /// The hover between two modes, then `next`.
    Pause {
        next: NavState,
        until: SimTime,
    },
    Lateral {
        side: Side,
        since: SimTime,
        settled: bool,
        /// The travel so far, m.
        travel_m: f64,
        /// Since when the watch on the side of motion has seen a nearer surface.
        watch_since: Option<SimTime>,
        /// Where, while it has: the nearest lateral position of the surface, m.
        surface_at_m: Option<f64>,
        /// Since when the way ahead has been open.
        open_since: Option<SimTime>,
    },
    /// After a climb that found no way, back down to `to_m` (when known) before the slide
    /// the other way.
    Descent {
        to_m: Option<f64>,
    },
    /// After the side watch, back `towards` the other side, to the lateral position `to_m`.
    Back {
        towards: Side,
        to_m: f64,
        since: SimTime,
    },
    Altitude {
        since: SimTime,
        settled: bool,
        /// The altitude it started from, m.
        from_m: Option<f64>,
        /// Since when the watch above has seen a surface coming.
        watch_since: Option<SimTime>,
        /// Since when the way ahead has been open.
        open_since: Option<SimTime>,
    },
    /// S1 or S3 has risen: the avoidance `of` goes on until `until`, then the hover
    /// (cause `cause`) before the frontal displacement.
    Clearing {
        of: Avoidance,
        until: SimTime,
        cause: Cause,
        /// Since when a slide's room ahead across has been no more than the room behind.
        even_since: Option<SimTime>,
    },
    /// A dead end: hover, back down at the altitude the climb started from (`return_to_m`,
    /// when known) first.
    DeadEnd {
        return_to_m: Option<f64>,
    },
}

/// Which avoidance a clearance continues.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Avoidance {
    Lateral(Side),
    /// A climb, from `from_m` (when known).
    Altitude {
        from_m: Option<f64>,
    },
}

/// The state machine.
#[derive(Debug, Clone)]
pub struct Navigator {
    config: NavigationConfig,
    phase: Phase,
    side: Side,
    /// The half-mesh η's average, and the time of its last sample.
    half_eta: Option<([f64; 2], SimTime)>,
    /// The slides that clear the way ahead over the last `side_average_s`, m (infinite
    /// beyond the view), with their times.
    clearances: VecDeque<(SimTime, [f64; 2])>,
    /// The room either side of the path over the last `side_average_s`, m (infinite where
    /// nothing is seen beside it), with their times.
    rooms: VecDeque<(SimTime, [f64; 2])>,
    stopped_since: Option<SimTime>,
    deviation: [f64; 2],
    displacement_since: SimTime,
    ramp: f64,
    /// The vehicle's altitude at the last step, m.
    altitude_m: Option<f64>,
    /// The depth `cam_d`'s flows are expressed at at the last step, m.
    flow_depth_m: Option<f64>,
    /// The vehicle's lateral position along body +Y since the start, m, integrated from
    /// `cam_d`'s flow and the altitude.
    lateral_m: f64,
    /// Where the slide back after the side watch ends, when the vehicle is nearer than
    /// `watch_clearance_m` to the surface it saw (lateral position, m, and the side back).
    back_to: Option<(Side, f64)>,
    /// The time of the last step.
    last_step: Option<SimTime>,
    /// The avoidance under way: whether its slide is the search of the other side, and the
    /// travel of its first slide, m.
    other_side: bool,
    first_slide_m: f64,
}

/// Below this reference flow (|WMA|) the watch on the side of motion says nothing: the
/// displacement has stopped, and no ratio to it means anything, px/s.
const MIN_WATCH_REFERENCE_PX_S: f64 = 1.0;

fn seconds(s: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(s)
}

impl Navigator {
    /// In Hover, once `config` is checked.
    pub fn new(config: NavigationConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            side: config.preferred_side,
            config,
            phase: Phase::Idle,
            half_eta: None,
            clearances: VecDeque::new(),
            rooms: VecDeque::new(),
            stopped_since: None,
            deviation: [0.0; 2],
            displacement_since: SimTime::ZERO,
            ramp: 1.0,
            altitude_m: None,
            flow_depth_m: None,
            lateral_m: 0.0,
            back_to: None,
            last_step: None,
            other_side: false,
            first_slide_m: 0.0,
        })
    }

    /// The navigation state.
    pub fn state(&self) -> NavState {
        match self.phase {
            Phase::Idle | Phase::Pause { .. } => NavState::Hover,
            Phase::Frontal => NavState::Frontal,
            Phase::Lateral { .. }
            | Phase::Back { .. }
            | Phase::Clearing {
                of: Avoidance::Lateral(_),
                ..
            } => NavState::Lateral,
            Phase::Altitude { .. }
            | Phase::Descent { .. }
            | Phase::Clearing {
                of: Avoidance::Altitude { .. },
                ..
            } => NavState::Altitude,
            Phase::DeadEnd { .. } => NavState::DeadEnd,
        }
    }

    /// The side of the current or last lateral avoidance.
    pub fn side(&self) -> Side {
        self.side
    }

    /// The references of the current state (eq. 40 and 42).
    pub fn references(&self) -> References {
        let c = &self.config;
        match self.phase {
            Phase::Frontal => References {
                flow_x_px_s: -c.cruise_flow_px_s * self.ramp * self.height_scale(),
                ..References::default()
            },
            Phase::Lateral { side, .. }
            | Phase::Clearing {
                of: Avoidance::Lateral(side),
                ..
            } => self.slide(side, c.k_av_lateral * self.deviation[0].abs()),
            // Back through the space it came through: no deceleration.
            Phase::Back { towards, .. } => self.slide(towards, 0.0),
            Phase::Altitude { .. }
            | Phase::Clearing {
                of: Avoidance::Altitude { .. },
                ..
            } => References {
                climb_rate_m_s: (c.climb_rate_m_s
                    - c.k_av_vertical_m_s_per_px_s * self.deviation[1].abs())
                .max(0.0),
                ..References::default()
            },
            Phase::DeadEnd {
                return_to_m: Some(to),
            }
            | Phase::Descent { to_m: Some(to) } => References {
                climb_rate_m_s: -return_rate_m_s(c.climb_rate_m_s, self.altitude_m, to),
                ..References::default()
            },
            Phase::Idle
            | Phase::Pause { .. }
            | Phase::Descent { to_m: None }
            | Phase::DeadEnd { .. } => References::default(),
        }
    }

    /// A slide's references towards `side`: `lateral_flow_px_s` (ramped, at height) less
    /// `deceleration_px_s` (eq. 42), floored at zero speed.
    fn slide(&self, side: Side, deceleration_px_s: f64) -> References {
        let flow_px_s = (self.config.lateral_flow_px_s * self.ramp * self.height_scale()
            - deceleration_px_s)
            .max(0.0);
        References {
            flow_y_px_s: -side.sign() * flow_px_s,
            ..References::default()
        }
    }

    /// The factor of the lateral bounds: 1, and for the search of the other side 1 plus the
    /// first slide's travel over `max_lateral_m`.
    fn bound_scale(&self) -> f64 {
        if self.other_side {
            1.0 + self.first_slide_m / self.config.max_lateral_m
        } else {
            1.0
        }
    }

    /// Whether the lateral position has reached `to_m`, going `towards` a side.
    fn reached(&self, towards: Side, to_m: f64) -> bool {
        (self.lateral_m - to_m) * towards.sign() >= 0.0
    }

    /// The references' factor at the depth the flows are expressed at: `speed_height_m` over
    /// it, at most 1 (1 before it is known).
    fn height_scale(&self) -> f64 {
        self.flow_depth_m
            .map_or(1.0, |h| (self.config.speed_height_m / h).min(1.0))
    }

    /// One step at station time `t`.
    pub fn update(&mut self, t: SimTime, inputs: &NavInputs) -> Step {
        let mut step = Step::default();
        if let Some(d) = inputs.front_deviation_px_s {
            self.deviation = d;
        }
        self.track_stop(t, inputs.down_flow_px_s);
        if let Some(h) = inputs.altitude_m.filter(|h| h.is_finite() && *h > 0.0) {
            self.altitude_m = Some(h);
        }
        if let Some(h) = inputs.flow_depth_m.filter(|h| h.is_finite() && *h > 0.0) {
            self.flow_depth_m = Some(h);
        }
        let dt_s = self
            .last_step
            .map_or(0.0, |last| t.saturating_since(last).as_secs_f64());
        self.last_step = Some(t);
        self.lateral_m += lateral_velocity_m_s(inputs).unwrap_or(0.0) * dt_s;
        let displacing = inputs.vehicle_mode == Some(FlightMode::Displacement);
        if !displacing {
            if self.phase != Phase::Idle {
                self.go(t, Phase::Idle, Cause::VehicleLeftDisplacement, &mut step);
            }
            return step;
        }
        let a = inputs.alarms;
        let step = self.transition(t, dt_s, inputs, a, step);
        if matches!(
            self.phase,
            Phase::Frontal | Phase::Lateral { .. } | Phase::Back { .. }
        ) {
            if step
                .transitions
                .last()
                .is_some_and(|tr| matches!(tr.to, NavState::Frontal | NavState::Lateral))
            {
                self.displacement_since = t;
            }
            let elapsed_s = t.as_secs_f64() - self.displacement_since.as_secs_f64();
            self.ramp = if self.config.ramp_s > 0.0 {
                (elapsed_s / self.config.ramp_s).clamp(0.0, 1.0)
            } else {
                1.0
            };
        }
        step
    }

    fn transition(
        &mut self,
        t: SimTime,
        dt_s: f64,
        inputs: &NavInputs,
        a: Alarms,
        mut step: Step,
    ) -> Step {
        let eta_known = inputs.eta_unknown_s <= self.config.eta_unknown_hold_s;
        match self.phase {
            Phase::Idle => {
                self.go(t, Phase::Frontal, Cause::Start, &mut step);
                step.reset_alarms = true;
            }
            Phase::Frontal => {
                if let Some(h) = inputs
                    .half_eta_per_s
                    .filter(|h| h.iter().all(|v| v.is_finite()))
                {
                    self.half_eta = Some(match self.half_eta {
                        Some((average, last)) => {
                            let dt_s = t.saturating_since(last).as_secs_f64();
                            let weight = 1.0 - (-dt_s / self.config.side_average_s).exp();
                            ([0, 1].map(|k| average[k] + weight * (h[k] - average[k])), t)
                        }
                        None => (h, t),
                    });
                }
                let span = seconds(self.config.side_average_s);
                if let Some(c) = inputs.side_clearance_m {
                    push_recent(&mut self.clearances, t, c, span);
                }
                if let Some(r) = inputs.side_room_m {
                    push_recent(&mut self.rooms, t, r, span);
                }
                if a.s_o {
                    self.side = self.choose_side();
                    self.other_side = false;
                    self.pause(t, NavState::Lateral, Cause::ObstacleAhead, &mut step);
                } else if !eta_known {
                    self.pause(t, NavState::Frontal, Cause::EtaUnknown, &mut step);
                }
            }
            Phase::Pause { next, until } => {
                let stopped = self
                    .stopped_since
                    .is_some_and(|s| t >= s + seconds(self.config.stopped_for_s));
                if t >= until && stopped && (next != NavState::Frontal || eta_known) {
                    if next == NavState::Altitude
                        && let Some((towards, to_m)) = self.back_to.take()
                        && !self.reached(towards, to_m)
                    {
                        let phase = Phase::Back {
                            towards,
                            to_m,
                            since: t,
                        };
                        self.go(t, phase, Cause::Stopped, &mut step);
                        return step;
                    }
                    let phase = match next {
                        NavState::Lateral => Phase::Lateral {
                            side: self.side,
                            since: t,
                            settled: false,
                            travel_m: 0.0,
                            watch_since: None,
                            surface_at_m: None,
                            open_since: None,
                        },
                        NavState::Altitude => Phase::Altitude {
                            since: t,
                            settled: false,
                            from_m: inputs.altitude_m,
                            watch_since: None,
                            open_since: None,
                        },
                        _ => Phase::Frontal,
                    };
                    self.go(t, phase, Cause::Stopped, &mut step);
                    step.reset_alarms = true;
                }
            }
            Phase::Lateral {
                side,
                since,
                settled,
                travel_m,
                watch_since,
                surface_at_m,
                open_since,
            } => {
                let c = self.config;
                let (open_since, open) = held(
                    t,
                    settled && inputs.passage_open[0],
                    open_since,
                    c.passage_confirm_s,
                );
                let travel_m = travel_m + lateral_speed_m_s(inputs).unwrap_or(0.0) * dt_s;
                let settled_now = settled || t >= since + seconds(c.lateral_settle_s);
                let reference = inputs.front_wma_px_s.map(|w| w[0]);
                let speed_m_s = lateral_speed_m_s(inputs);
                // The leading rims: the image's edge's where it sees a nearer surface, else
                // the mesh's ([`crate::vision::rim`]).
                let rims = inputs
                    .rim_flow_px_s
                    .map_or([None; 2], |r| [r.edge_x[side.index()], r.x[side.index()]]);
                let near_rim = rims
                    .into_iter()
                    .find(|&r| c.sees_near(r, reference, speed_m_s));
                let rim = near_rim.unwrap_or(rims[1]);
                let (watch_since, watched) =
                    c.watch(t, settled_now, near_rim.is_some(), watch_since);
                // Where the watch's surface lies, the nearest placing while it holds.
                let surface_at_m = watch_since.and_then(|_| {
                    let here = rim
                        .zip(speed_m_s)
                        .map(|(r, v)| self.lateral_m + side.sign() * r.distance_m(v));
                    match (surface_at_m, here.filter(|s| s.is_finite())) {
                        (Some(a), Some(b)) if (b - a) * side.sign() < 0.0 => Some(b),
                        (Some(a), _) => Some(a),
                        (None, b) => b,
                    }
                });
                self.phase = Phase::Lateral {
                    side,
                    since,
                    settled: settled_now,
                    travel_m,
                    watch_since,
                    surface_at_m,
                    open_since,
                };
                if settled_now && !settled {
                    step.reset_alarms = true;
                } else if settled && (a.s1 || open) {
                    let cause = if a.s1 {
                        Cause::CrossedLaterally
                    } else {
                        Cause::PassageBeside
                    };
                    self.clear(t, Avoidance::Lateral(side), cause, &mut step);
                    return step;
                }
                let blocked = if settled && a.s2 {
                    Some(Cause::BlockedLaterally)
                } else if watched {
                    Some(Cause::SideObstacle)
                } else if travel_m >= c.max_lateral_m * self.bound_scale() {
                    Some(Cause::LateralDistanceBound)
                } else if t >= since + seconds(c.max_lateral_s * self.bound_scale()) {
                    Some(Cause::LateralTimeBound)
                } else {
                    None
                };
                match blocked {
                    Some(cause) if self.other_side => {
                        self.go(t, Phase::DeadEnd { return_to_m: None }, cause, &mut step);
                    }
                    Some(cause) => {
                        self.first_slide_m = travel_m;
                        self.back_to = surface_at_m
                            .filter(|_| c.slide_back && cause == Cause::SideObstacle)
                            .map(|s| (side.other(), s - side.sign() * c.watch_clearance_m));
                        self.pause(t, NavState::Altitude, cause, &mut step);
                    }
                    None => {}
                }
            }
            Phase::Back {
                towards,
                to_m,
                since,
            } => {
                if self.reached(towards, to_m) || t >= since + seconds(self.config.max_lateral_s) {
                    self.pause(t, NavState::Altitude, Cause::BackedOff, &mut step);
                }
            }
            Phase::Altitude {
                since,
                settled,
                from_m,
                watch_since,
                open_since,
            } => {
                let c = self.config;
                let (open_since, open) = held(
                    t,
                    settled && inputs.passage_open[1],
                    open_since,
                    c.passage_confirm_s,
                );
                let from_m = from_m.or(inputs.altitude_m);
                let settled_now = settled || t >= since + seconds(c.altitude_settle_s);
                let rim = inputs.rim_flow_px_s.and_then(|r| r.y[0]);
                let reference = inputs.front_wma_px_s.map(|w| w[1]);
                let near = c.sees_near(rim, reference, inputs.climb_rate_m_s);
                let (watch_since, watched) = c.watch(t, settled_now, near, watch_since);
                let climbed_m = match (from_m, inputs.altitude_m) {
                    (Some(from), Some(now)) => now - from,
                    _ => 0.0,
                };
                self.phase = Phase::Altitude {
                    since,
                    settled: settled_now,
                    from_m,
                    watch_since,
                    open_since,
                };
                if settled_now && !settled {
                    step.reset_alarms = true;
                } else if settled && (a.s3 || open) {
                    let cause = if a.s3 {
                        Cause::CrossedInAltitude
                    } else {
                        Cause::PassageAbove
                    };
                    self.clear(t, Avoidance::Altitude { from_m }, cause, &mut step);
                    return step;
                }
                let dead_end = if settled && a.s4 {
                    Some(Cause::DeadEnd)
                } else if watched {
                    Some(Cause::ObstacleAbove)
                } else if c.at_ceiling(inputs.altitude_m) {
                    Some(Cause::Ceiling)
                } else if climbed_m >= c.max_climb_m {
                    Some(Cause::ClimbBound)
                } else if t >= since + seconds(c.max_altitude_s) {
                    Some(Cause::AltitudeTimeBound)
                } else {
                    None
                };
                if let Some(cause) = dead_end {
                    let phase = self.no_way_above(from_m);
                    self.go(t, phase, cause, &mut step);
                }
            }
            Phase::Descent { to_m } => {
                let rate_m_s = to_m.map_or(0.0, |to| {
                    return_rate_m_s(self.config.climb_rate_m_s, self.altitude_m, to)
                });
                if rate_m_s == 0.0 {
                    self.pause(t, NavState::Lateral, Cause::BackDown, &mut step);
                }
            }
            Phase::Clearing {
                of: Avoidance::Altitude { from_m },
                ..
            } if self.config.at_ceiling(inputs.altitude_m) => {
                let phase = self.no_way_above(from_m);
                self.go(t, phase, Cause::Ceiling, &mut step);
            }
            Phase::Clearing {
                of: Avoidance::Lateral(side),
                until,
                cause,
                even_since,
            } => {
                let room_m = inputs.passage_room_m;
                let (ahead, behind) = (room_m[side.index()], room_m[side.other().index()]);
                let even = ahead.zip(behind).is_some_and(|(a, b)| a <= b);
                let (even_since, centred) =
                    held(t, even, even_since, self.config.passage_confirm_s);
                self.phase = Phase::Clearing {
                    of: Avoidance::Lateral(side),
                    until: if centred { until.min(t) } else { until },
                    cause,
                    even_since,
                };
                self.end_clearance(t, &mut step);
            }
            Phase::Clearing { .. } => self.end_clearance(t, &mut step),
            Phase::DeadEnd { .. } => {}
        }
        step
    }

    /// S1 or S3: the avoidance goes on for `clearance_s`, then its hover.
    fn clear(&mut self, t: SimTime, of: Avoidance, cause: Cause, step: &mut Step) {
        self.phase = Phase::Clearing {
            of,
            until: t + seconds(self.config.clearance_s),
            cause,
            even_since: None,
        };
        self.end_clearance(t, step);
    }

    /// A climb from `from_m` that found no way over, or could not clear it: back down and
    /// the other way, once (`search_other_side`); else the dead end, back down to `from_m`.
    fn no_way_above(&mut self, from_m: Option<f64>) -> Phase {
        if self.config.search_other_side && !self.other_side {
            self.other_side = true;
            self.side = self.side.other();
            Phase::Descent { to_m: from_m }
        } else {
            Phase::DeadEnd {
                return_to_m: from_m,
            }
        }
    }

    /// Once the clearance is over, the hover before the frontal displacement.
    fn end_clearance(&mut self, t: SimTime, step: &mut Step) {
        if let Phase::Clearing { until, cause, .. } = self.phase
            && t >= until
        {
            self.half_eta = None;
            self.clearances.clear();
            self.rooms.clear();
            self.pause(t, NavState::Frontal, cause, step);
        }
    }

    fn choose_side(&self) -> Side {
        let recent_m = |of: &VecDeque<(SimTime, [f64; 2])>, k: usize| {
            let values: Vec<f64> = of.iter().map(|(_, c)| c[k]).collect();
            (!values.is_empty()).then(|| median(values))
        };
        let clearance_m = |k: usize| recent_m(&self.clearances, k);
        // A side whose slide the watch would end before it clears the way (the room there
        // within `watch_clearance_m` of the clearance, or of none when that is not known).
        let walled = |k: usize| {
            let needed_m = clearance_m(k).filter(|c| c.is_finite()).unwrap_or(0.0);
            recent_m(&self.rooms, k).is_some_and(|r| r < needed_m + self.config.watch_clearance_m)
        };
        match [walled(0), walled(1)] {
            [true, false] => return Side::Right,
            [false, true] => return Side::Left,
            _ => {}
        }
        match [clearance_m(0), clearance_m(1)] {
            [Some(left), Some(right)] if left < right && left.is_finite() => return Side::Left,
            [Some(left), Some(right)] if right < left && right.is_finite() => return Side::Right,
            _ => {}
        }
        match self.half_eta {
            Some(([left, right], _)) if left < right => Side::Left,
            Some(([left, right], _)) if right < left => Side::Right,
            _ => self.config.preferred_side,
        }
    }

    fn track_stop(&mut self, t: SimTime, flow: Option<[f64; 2]>) {
        let limit = self.config.stopped_flow_px_s;
        match flow {
            Some([x, y]) if x.abs() < limit && y.abs() < limit => {
                self.stopped_since.get_or_insert(t);
            }
            _ => self.stopped_since = None,
        }
    }

    fn pause(&mut self, t: SimTime, next: NavState, cause: Cause, step: &mut Step) {
        let until = t + seconds(self.config.pause_s);
        self.go(t, Phase::Pause { next, until }, cause, step);
    }

    fn go(&mut self, t: SimTime, phase: Phase, cause: Cause, step: &mut Step) {
        let from = self.state();
        self.phase = phase;
        step.transitions.push(Transition {
            t_us: t,
            from,
            to: self.state(),
            cause,
        });
    }
}

impl NavigationConfig {
    /// Whether `altitude_m` is at or above `ceiling_m` (unknown: not).
    fn at_ceiling(&self, altitude_m: Option<f64>) -> bool {
        altitude_m.is_some_and(|h| h >= self.ceiling_m)
    }

    /// The watch on the side of motion at `t`: since when a leading rim has seen a nearer
    /// surface (`near`, [`Self::sees_near`]), counted once `settled` from `since`; and
    /// whether for `side_confirm_s`.
    fn watch(
        &self,
        t: SimTime,
        settled: bool,
        near: bool,
        since: Option<SimTime>,
    ) -> (Option<SimTime>, bool) {
        held(t, settled && near, since, self.side_confirm_s)
    }

    /// Whether `rim` has flowed `side_flow_ratio` times the reference, and the band inside
    /// it, or more (a surface along the motion, not a face across the way:
    /// [`crate::vision::rim`]) with its surface within `watch_clearance_m` (at the
    /// displacement's `speed_m_s`; unknown speed: the ratio alone).
    fn sees_near(&self, rim: Option<Rim>, reference: Option<f64>, speed_m_s: Option<f64>) -> bool {
        rim.is_some_and(|r| {
            nearer(r.flow_px_s(), reference, self.side_flow_ratio)
                && r.outflows_inside(self.side_flow_ratio)
                && speed_m_s.is_none_or(|v| r.distance_m(v) <= self.watch_clearance_m)
        })
    }
}

/// `value` (each side's, `None` as infinite) at `t` into `recent`, which keeps the last
/// `span`.
fn push_recent(
    recent: &mut VecDeque<(SimTime, [f64; 2])>,
    t: SimTime,
    value: [Option<f64>; 2],
    span: std::time::Duration,
) {
    while recent.front().is_some_and(|(u, _)| *u + span < t) {
        recent.pop_front();
    }
    recent.push_back((t, value.map(|d| d.unwrap_or(f64::INFINITY))));
}

/// A condition that must hold for `for_s` at `t`: since when it has held (`None` when it
/// does not now, `since` the previous answer), and whether for that long.
fn held(t: SimTime, holding: bool, since: Option<SimTime>, for_s: f64) -> (Option<SimTime>, bool) {
    let since = holding.then(|| since.unwrap_or(t));
    (since, since.is_some_and(|s| t >= s + seconds(for_s)))
}

/// Within this of the altitude a dead end returns to, the return is over, m.
const RETURN_TOLERANCE_M: f64 = 0.05;

/// The rate down, m/s, from `altitude_m` back to `to_m` after a dead end: `rate_m_s`, slowing
/// over the last metre (1/s of the altitude left), and none within [`RETURN_TOLERANCE_M`]
/// or before the altitude is known.
fn return_rate_m_s(rate_m_s: f64, altitude_m: Option<f64>, to_m: f64) -> f64 {
    match altitude_m {
        Some(h) if h - to_m > RETURN_TOLERANCE_M => (h - to_m).min(rate_m_s),
        _ => 0.0,
    }
}

/// The vehicle's lateral velocity V_y (body +Y, rightwards) from `cam_d`'s flow, m/s.
fn lateral_velocity_m_s(inputs: &NavInputs) -> Option<f64> {
    let [_, flow_y] = inputs.down_flow_px_s?;
    ground_speed_m_s(flow_y, inputs.altitude_m, inputs.down_focal_px)
}

/// Its speed |V_y|, m/s.
fn lateral_speed_m_s(inputs: &NavInputs) -> Option<f64> {
    lateral_velocity_m_s(inputs).map(f64::abs)
}

/// The watch on the side of motion: whether the leading rim's flow is `ratio` times the
/// reference (along the reference's own direction) or more.
fn nearer(rim_px_s: f64, reference_px_s: Option<f64>, ratio: f64) -> bool {
    reference_px_s.is_some_and(|reference| {
        reference.abs() >= MIN_WATCH_REFERENCE_PX_S
            && rim_px_s * reference.signum() >= ratio * reference.abs()
    })
}

#[cfg(test)]
mod tests;
