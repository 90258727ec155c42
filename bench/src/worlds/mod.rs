//! Generated worlds (`bench worlds FAMILY.toml --seeds A-B --out DIR`): a family describes
//! ranges (corridor widths, obstacle kinds, sizes, offsets and spacings), and each seed
//! draws one world from it, written as a scenario file that `bench run` and `bench sweep`
//! take like the shipped ones. Each world carries expectations from its geometry alone,
//! never from what the navigation is known to do ([`mod@generate`]).
//!
//! ```toml
//! name = "corridors"
//! description = "Corridors with boxes, pillars and walls across the way."
//! tuning_seeds = [1, 99]           # for tuning the method: never for its figures
//! evaluation_seeds = [1000, 1199]  # for the figures only
//!
//! [corridor]
//! width_m = [2.5, 10.0]
//! length_m = 30.0
//! wall_height_m = 3.0
//!
//! [obstacles]
//! count = [0, 3]                   # in a row along the corridor
//! first_at_m = [5.0, 7.0]          # the first one's near face, x
//! spacing_m = [5.0, 8.0]           # from one's far face to the next one's near face
//! # relative weights of the kinds drawn
//! kinds = { box = 2.0, pillar = 1.0, low_wall = 1.0, opening = 1.0, full_wall = 0.5 }
//!
//! [flight]
//! altitude_m = 1.0
//! margin_m = 0.3                   # the least distance to any obstacle a run must keep
//! ```
//!
//! The kinds (world frame: x ahead, y right, z down, the floor at z = 0):
//! - `box`: a full-height box of random width and depth, offset so that at least one side
//!   leaves a gap of [`MIN_GAP_M`] to the corridor's wall: passable by the side.
//! - `pillar`: a narrow full-height box anywhere across the way (at least one side leaves
//!   the same gap).
//! - `low_wall`: a wall across the whole way, low enough to climb at the family's flight
//!   altitude plus the navigation's default climb bound (`max_climb_m`, 2 m) less the
//!   margin: passable over the top.
//! - `opening`: a full-height wall across the whole way with an opening at least
//!   [`MIN_GAP_M`] wide: passable by the side.
//! - `full_wall`: a full-height wall across the whole way: a dead end. Always the last
//!   obstacle drawn (nothing beyond it can be reached).
//!
//! Tuning and evaluation worlds come from the family's disjoint seed ranges; the generator
//! refuses a family whose ranges overlap.

pub mod generate;
pub mod write;

use std::path::Path;

use protocol::config_file::ConfigFileError;
use serde::{Deserialize, Serialize};

pub use generate::{GeneratedWorld, Obstacle, ObstacleKind, generate};
pub use write::write_worlds;

/// The least gap a passable obstacle leaves beside it, m: the vehicle's span (about 0.5 m
/// with its propellers) plus 0.35 m each side.
pub const MIN_GAP_M: f64 = 1.2;

/// The navigation's default bound on a climb (`groundstation` `[navigation] max_climb_m`),
/// m: a low wall is passable when its top is below the flight altitude plus this, less the
/// margin.
pub const MAX_CLIMB_M: f64 = 2.0;

/// `[corridor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorridorRanges {
    /// Between the side walls' inner faces, m: [least, most].
    pub width_m: [f64; 2],
    /// Its length from the start, m.
    pub length_m: f64,
    /// The side walls' height, m (also the height of full-height obstacles).
    pub wall_height_m: f64,
}

/// The relative weights of the obstacle kinds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KindWeights {
    /// A box passable by the side.
    #[serde(rename = "box")]
    pub box_: f64,
    /// A pillar.
    pub pillar: f64,
    /// A low wall across the way.
    pub low_wall: f64,
    /// A full-height wall across the way with an opening.
    pub opening: f64,
    /// A full-height wall across the way: a dead end.
    pub full_wall: f64,
}

/// `[obstacles]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleRanges {
    /// How many, in a row: [least, most].
    pub count: [usize; 2],
    /// The first one's near face, x, m: [least, most].
    pub first_at_m: [f64; 2],
    /// From one's far face to the next one's near face, m: [least, most].
    pub spacing_m: [f64; 2],
    /// The kinds' weights.
    pub kinds: KindWeights,
}

/// `[flight]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightSettings {
    /// The take-off altitude, m.
    pub altitude_m: f64,
    /// The least distance to any obstacle a run must keep, m.
    pub margin_m: f64,
}

/// A family of worlds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    /// Its name: the worlds are `<name>-<seed>`.
    pub name: String,
    /// What it holds.
    #[serde(default)]
    pub description: String,
    /// The seeds for tuning the method, [first, last].
    pub tuning_seeds: [u64; 2],
    /// The seeds for its figures, [first, last]; disjoint from the tuning seeds.
    pub evaluation_seeds: [u64; 2],
    /// The corridor.
    pub corridor: CorridorRanges,
    /// The obstacles.
    pub obstacles: ObstacleRanges,
    /// The flight.
    pub flight: FlightSettings,
}

impl Family {
    /// Parses a family from `text`; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, ConfigFileError> {
        let invalid = |message: String| ConfigFileError::invalid(path, message);
        let family: Family = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        family.validate().map_err(invalid)?;
        Ok(family)
    }

    /// Reads a family file.
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        let text = protocol::config_file::read(path)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Checks every field; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        let range = |field: &str, [low, high]: [f64; 2], least: f64| {
            if low.is_finite() && high.is_finite() && low >= least && low <= high {
                Ok(())
            } else {
                Err(format!(
                    "{field} must be [least, most] with {least} <= least <= most, not [{low}, {high}]"
                ))
            }
        };
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(format!(
                "name {:?}: letters, digits, - and _ only",
                self.name
            ));
        }
        for (field, [first, last]) in [
            ("tuning_seeds", self.tuning_seeds),
            ("evaluation_seeds", self.evaluation_seeds),
        ] {
            if first > last {
                return Err(format!(
                    "{field} must be [first, last], not [{first}, {last}]"
                ));
            }
        }
        let [t0, t1] = self.tuning_seeds;
        let [e0, e1] = self.evaluation_seeds;
        if t0 <= e1 && e0 <= t1 {
            return Err(format!(
                "tuning_seeds [{t0}, {t1}] and evaluation_seeds [{e0}, {e1}] overlap: a world tuned on cannot judge the method"
            ));
        }
        let f = &self.flight;
        if !(f.altitude_m.is_finite() && f.altitude_m >= 0.5) {
            return Err(format!(
                "flight.altitude_m must be at least 0.5, not {}",
                f.altitude_m
            ));
        }
        if !(f.margin_m.is_finite() && f.margin_m > 0.0) {
            return Err(format!(
                "flight.margin_m must be positive, not {}",
                f.margin_m
            ));
        }
        let c = &self.corridor;
        range("corridor.width_m", c.width_m, MIN_GAP_M + 0.3)?;
        if !(c.wall_height_m.is_finite() && c.wall_height_m > f.altitude_m + MAX_CLIMB_M) {
            return Err(format!(
                "corridor.wall_height_m must be above the flight altitude plus the climb bound ({} m), not {}",
                f.altitude_m + MAX_CLIMB_M,
                c.wall_height_m
            ));
        }
        let o = &self.obstacles;
        if o.count[0] > o.count[1] || o.count[1] > 8 {
            return Err(format!(
                "obstacles.count must be [least, most] with most <= 8, not {:?}",
                o.count
            ));
        }
        range("obstacles.first_at_m", o.first_at_m, 3.0)?;
        range("obstacles.spacing_m", o.spacing_m, 3.0)?;
        let k = &o.kinds;
        let weights = [k.box_, k.pillar, k.low_wall, k.opening, k.full_wall];
        if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
            || weights.iter().sum::<f64>() <= 0.0
        {
            return Err("obstacles.kinds: weights must be non-negative, and one positive".into());
        }
        // The longest row must fit in the corridor with room to reach beyond it.
        let longest = o.first_at_m[1]
            + o.count[1] as f64 * generate::MAX_DEPTH_M
            + o.count[1].saturating_sub(1) as f64 * o.spacing_m[1]
            + generate::GOAL_BEYOND_M;
        if c.length_m < longest {
            return Err(format!(
                "corridor.length_m {} is shorter than the longest row of obstacles and the goal beyond ({longest:.1} m)",
                c.length_m
            ));
        }
        Ok(())
    }
}

/// Parses `A-B` (or `A`): the seeds A to B.
pub fn parse_seeds(text: &str) -> Result<[u64; 2], String> {
    let (a, b) = text.split_once('-').unwrap_or((text, text));
    let parse = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|e| format!("{s:?} is not a seed: {e}"))
    };
    let (a, b) = (parse(a)?, parse(b)?);
    if a > b {
        return Err(format!("{a}-{b}: the first seed is after the last"));
    }
    Ok([a, b])
}

#[cfg(test)]
mod tests;
