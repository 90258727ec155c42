//! One world of a family, drawn from its seed, pure: the corridor, the obstacles in a row,
//! the textures, and the expectations the geometry alone gives.
//!
//! Expectations (every world): no collision, never nearer an obstacle than the family's
//! margin, the mission's script finished, no failsafe. An open world (every obstacle
//! passable): the run ends past the last obstacle's far face by [`GOAL_PAST_M`], with no
//! dead end declared. A closed world (a full-height wall across the way): a dead end
//! declared. A world without obstacles: no S_o either.
//!
//! The draws come from ChaCha8 seeded with the seed and the family's name, so the same
//! family and seed give the same world on every host.

use rand::distr::Distribution;
use rand::distr::weighted::WeightedIndex;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{Family, MAX_CLIMB_M, MIN_GAP_M};
use crate::camera::{AxisBox, World};
use crate::scenario::{Expectations, Mission};

/// The deepest an obstacle is along the way, m.
pub const MAX_DEPTH_M: f64 = 1.0;

/// The goal region starts this far past the last passable obstacle's far face, m.
pub const GOAL_PAST_M: f64 = 0.5;

/// The corridor reaches at least this far past the last obstacle, m.
pub const GOAL_BEYOND_M: f64 = 4.0;

/// The side walls start this far behind the start, m.
const BEHIND_M: f64 = 2.0;

/// The frontal displacement's ground speed assumed for the script's time budget: the
/// default cruise flow (60 px/s) at 1 m with f = 160 px gives 0.375 m/s; less, for the
/// brief hovers, m/s.
const BUDGET_SPEED_M_S: f64 = 0.25;

/// The time budget of each obstacle's avoidance (stop, slide or climb, hovers), s.
const BUDGET_PER_OBSTACLE_S: f64 = 45.0;

/// And of one search of the other side after a climb that found no way (`groundstation`
/// `[navigation] search_other_side`: 2 m down, a slide of up to 6 m at 0.16 m/s, hovers), s.
const BUDGET_SEARCH_S: f64 = 50.0;

/// What an obstacle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    /// A full-height box, passable by the side.
    Box,
    /// A narrow full-height box.
    Pillar,
    /// A wall across the way, passable over the top.
    LowWall,
    /// A full-height wall across the way with an opening.
    Opening,
    /// A full-height wall across the way: a dead end.
    FullWall,
}

impl ObstacleKind {
    const ALL: [ObstacleKind; 5] = [
        ObstacleKind::Box,
        ObstacleKind::Pillar,
        ObstacleKind::LowWall,
        ObstacleKind::Opening,
        ObstacleKind::FullWall,
    ];

    /// Its name in family files and tables: `box`, `pillar`, `low_wall`, `opening`,
    /// `full_wall`.
    pub fn name(self) -> &'static str {
        match self {
            ObstacleKind::Box => "box",
            ObstacleKind::Pillar => "pillar",
            ObstacleKind::LowWall => "low_wall",
            ObstacleKind::Opening => "opening",
            ObstacleKind::FullWall => "full_wall",
        }
    }

    /// Whether the vehicle can get past it.
    pub fn passable(self) -> bool {
        self != ObstacleKind::FullWall
    }
}

/// One obstacle: its boxes and where it lies along the way.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Obstacle {
    /// What it is.
    pub kind: ObstacleKind,
    /// Its near face, x, m.
    pub near_x_m: f64,
    /// Its far face, x, m.
    pub far_x_m: f64,
    /// The boxes it is made of.
    pub boxes: Vec<AxisBox>,
}

/// A world of a family.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedWorld {
    /// `<family>-<seed>`.
    pub name: String,
    /// The seed it was drawn from.
    pub seed: u64,
    /// The corridor's width, m.
    pub width_m: f64,
    /// The corridor's length, m.
    pub length_m: f64,
    /// The obstacles, in order along the way.
    pub obstacles: Vec<Obstacle>,
    /// The world (side walls first, then the obstacles' boxes).
    pub world: World,
    /// The take-off altitude, m.
    pub altitude_m: f64,
    /// The mission.
    pub mission: Mission,
    /// The longest simulation time of a run, s.
    pub duration_s: f64,
    /// What the geometry says a run must show.
    pub expect: Expectations,
}

impl GeneratedWorld {
    /// Whether a full-height wall closes the way.
    pub fn closed(&self) -> bool {
        self.obstacles.iter().any(|o| !o.kind.passable())
    }

    /// The x from which the goal region starts, when the way is open.
    pub fn goal_x_m(&self) -> Option<f64> {
        (!self.closed()).then(|| {
            self.obstacles
                .last()
                .map_or(GOAL_PAST_M, |o| o.far_x_m + GOAL_PAST_M)
        })
    }

    /// The world as a scenario file (`bench run` reads it).
    pub fn to_scenario_toml(&self) -> String {
        #[derive(Serialize)]
        struct File<'a> {
            name: &'a str,
            description: String,
            duration_s: f64,
            seeds: [u64; 1],
            mission: &'a Mission,
            expect: &'a Expectations,
            world: &'a World,
        }
        let kinds: Vec<String> = self
            .obstacles
            .iter()
            .map(|o| format!("{:?} at {:.1} m", o.kind, o.near_x_m))
            .collect();
        let file = File {
            name: &self.name,
            description: format!(
                "A corridor {:.2} m wide: {}.",
                self.width_m,
                if kinds.is_empty() {
                    "empty".to_owned()
                } else {
                    kinds.join(", ")
                }
            ),
            duration_s: self.duration_s,
            seeds: [1],
            mission: &self.mission,
            expect: &self.expect,
            world: &self.world,
        };
        let body = toml::to_string(&file).unwrap_or_else(|e| format!("# not written: {e}\n"));
        format!(
            "# Generated by `bench worlds` (seed {}): do not edit; generate again instead.\n{body}",
            self.seed
        )
    }
}

/// A stable hash of a family's name (FNV-1a), so that two families' seeds draw apart.
fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A value drawn uniformly from [low, high], to the centimetre (within the range).
fn draw(rng: &mut ChaCha8Rng, [low, high]: [f64; 2]) -> f64 {
    if high > low {
        let value = rng.random_range(low..=high);
        ((value * 100.0).round() / 100.0).clamp(low, high)
    } else {
        low
    }
}

/// World `seed` of `family` (which [`Family::validate`] accepted).
pub fn generate(family: &Family, seed: u64) -> GeneratedWorld {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ name_hash(&family.name));
    let c = &family.corridor;
    let o = &family.obstacles;
    let altitude_m = family.flight.altitude_m;
    let width_m = draw(&mut rng, c.width_m);
    let half = width_m / 2.0;
    let height_m = c.wall_height_m;
    let k = &o.kinds;
    let weights = [k.box_, k.pillar, k.low_wall, k.opening, k.full_wall];
    let kinds = WeightedIndex::new(weights).ok();
    let count = rng.random_range(o.count[0]..=o.count[1]);
    let mut obstacles: Vec<Obstacle> = Vec::with_capacity(count);
    let mut near_x_m = draw(&mut rng, o.first_at_m);
    for _ in 0..count {
        let kind = kinds
            .as_ref()
            .map_or(ObstacleKind::Box, |w| ObstacleKind::ALL[w.sample(&mut rng)]);
        let obstacle = draw_obstacle(
            &mut rng,
            kind,
            near_x_m,
            half,
            height_m,
            altitude_m,
            family.flight.margin_m,
        );
        near_x_m = obstacle.far_x_m + draw(&mut rng, o.spacing_m);
        let last = !obstacle.kind.passable();
        obstacles.push(obstacle);
        if last {
            break;
        }
    }
    let mut boxes = vec![
        AxisBox::new(
            [-BEHIND_M, -half - World::WALL_THICKNESS_M, -height_m],
            [c.length_m, -half, 0.0],
        ),
        AxisBox::new(
            [-BEHIND_M, half, -height_m],
            [c.length_m, half + World::WALL_THICKNESS_M, 0.0],
        ),
    ];
    boxes.extend(obstacles.iter().flat_map(|o| o.boxes.iter().copied()));
    // Seeds within TOML's integers (i64).
    for b in &mut boxes {
        b.texture_seed = Some(u64::from(rng.random::<u32>()));
    }
    let world = World {
        seed: u64::from(rng.random::<u32>()),
        ceiling_height_m: None,
        boxes,
    };
    let reach_x_m = obstacles
        .last()
        .map_or(o.first_at_m[0], |o| o.far_x_m + GOAL_PAST_M);
    let wait_s = (reach_x_m / BUDGET_SPEED_M_S
        + BUDGET_PER_OBSTACLE_S * obstacles.len() as f64
        + BUDGET_SEARCH_S)
        .ceil();
    let mission = Mission {
        script: format!(
            "wait 1s; arm; take_off {altitude_m}; wait hover; wait 3s; start\nwait {wait_s}s\nstop; wait disarmed\n"
        ),
    };
    let mut world = GeneratedWorld {
        name: format!("{}-{seed}", family.name),
        seed,
        width_m,
        length_m: c.length_m,
        obstacles,
        world,
        altitude_m,
        mission,
        duration_s: wait_s + 40.0,
        expect: Expectations::default(),
    };
    world.expect = Expectations {
        collisions: Some(0),
        min_obstacle_distance_m: Some(family.flight.margin_m),
        completes: Some(true),
        failsafes: Some(0),
        final_x_min_m: world.goal_x_m(),
        dead_end: Some(world.closed()),
        obstacle_alarm: world.obstacles.is_empty().then_some(false),
        ..Expectations::default()
    };
    world
}

/// An obstacle of `kind` whose near face is at `near_x_m`, in a corridor `half` m either
/// side of y = 0 with walls `height_m` tall.
fn draw_obstacle(
    rng: &mut ChaCha8Rng,
    kind: ObstacleKind,
    near_x_m: f64,
    half: f64,
    height_m: f64,
    altitude_m: f64,
    margin_m: f64,
) -> Obstacle {
    let width_m = 2.0 * half;
    // Across the way from `left` to `right` (y), from the floor to `top` (m above it).
    let across = |depth_m: f64, left: f64, right: f64, top: f64| {
        AxisBox::new([near_x_m, left, -top], [near_x_m + depth_m, right, 0.0])
    };
    // A box `span` wide beside which one side (drawn) leaves a gap of MIN_GAP_M or more.
    let beside_gap = |rng: &mut ChaCha8Rng, span: f64| -> (f64, f64) {
        let gap = draw(rng, [MIN_GAP_M, width_m - span]);
        if rng.random::<bool>() {
            (-half + gap, -half + gap + span)
        } else {
            (half - gap - span, half - gap)
        }
    };
    let (boxes, depth_m) = match kind {
        ObstacleKind::Box | ObstacleKind::Pillar => {
            let (span_range, depth_range) = if kind == ObstacleKind::Box {
                ([0.6, width_m - MIN_GAP_M - 0.05], [0.3, MAX_DEPTH_M])
            } else {
                ([0.3, 0.6], [0.3, 0.6])
            };
            let max_span = width_m - MIN_GAP_M;
            let span = draw(rng, span_range.map(|s| s.min(max_span)));
            let depth = draw(rng, depth_range);
            let top = draw(rng, [altitude_m + 0.8, height_m]);
            let (left, right) = beside_gap(rng, span);
            (vec![across(depth, left, right, top)], depth)
        }
        ObstacleKind::LowWall => {
            let depth = draw(rng, [0.2, 0.4]);
            let top = draw(rng, [0.4, altitude_m + MAX_CLIMB_M - margin_m - 0.5]);
            (vec![across(depth, -half, half, top)], depth)
        }
        ObstacleKind::Opening => {
            let depth = draw(rng, [0.2, 0.4]);
            let gap = draw(rng, [MIN_GAP_M, (MIN_GAP_M + 0.8).min(width_m - 0.4)]);
            let left_edge = draw(rng, [-half, half - gap]);
            let parts = [(-half, left_edge), (left_edge + gap, half)];
            let boxes = parts
                .into_iter()
                .filter(|(l, r)| r - l > 0.05)
                .map(|(l, r)| across(depth, l, r, height_m))
                .collect();
            (boxes, depth)
        }
        ObstacleKind::FullWall => {
            let depth = draw(rng, [0.2, 0.4]);
            (vec![across(depth, -half, half, height_m)], depth)
        }
    };
    Obstacle {
        kind,
        near_x_m,
        far_x_m: near_x_m + depth_m,
        boxes,
    }
}
