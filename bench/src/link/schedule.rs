//! Changes of the link's impairments at set simulation times: a blackout, a link that gets
//! worse during a mission. The `[[link_schedule]]` array of the bench's TOML, in time order;
//! each change replaces the directions it names and keeps the others:
//!
//! ```toml
//! [[link_schedule]]
//! at_s = 6.0
//! downlink = { loss = 1.0 }   # a downlink blackout from 6 s ...
//!
//! [[link_schedule]]
//! at_s = 6.5
//! downlink = { latency_ms = 150.0, loss = 0.1 }   # ... until 6.5 s
//! ```

use protocol::SimTime;
use serde::{Deserialize, Serialize};

use super::{DirectionConfig, LinkConfig, LinkConfigError};

/// One change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkChange {
    /// When it applies, s of simulation time.
    pub at_s: f64,
    /// The downlink's new impairments; unchanged when absent.
    #[serde(default)]
    pub downlink: Option<DirectionConfig>,
    /// The uplink's new impairments; unchanged when absent.
    #[serde(default)]
    pub uplink: Option<DirectionConfig>,
}

/// The changes still to come.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkSchedule {
    changes: Vec<(SimTime, LinkChange)>,
    next: usize,
}

/// A schedule that cannot be used; `index` is the change's position in the array.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// A time that is negative, not finite, or before the previous change's.
    #[error(
        "[{index}].at_s must be finite, zero or more and not before the previous change's, not {at_s}"
    )]
    Time {
        /// The change.
        index: usize,
        /// Its time.
        at_s: f64,
    },
    /// A direction's impairments are out of range.
    #[error("[{index}].{source}")]
    Link {
        /// The change.
        index: usize,
        /// What is wrong.
        source: LinkConfigError,
    },
}

/// Checks `changes`: times in order, every direction valid.
pub fn validate(changes: &[LinkChange]) -> Result<(), ScheduleError> {
    let mut previous = 0.0;
    for (index, change) in changes.iter().enumerate() {
        if !(change.at_s.is_finite() && change.at_s >= previous) {
            return Err(ScheduleError::Time {
                index,
                at_s: change.at_s,
            });
        }
        previous = change.at_s;
        let config = change.apply(LinkConfig::default());
        config
            .validate()
            .map_err(|source| ScheduleError::Link { index, source })?;
    }
    Ok(())
}

impl LinkChange {
    /// `current` with this change's directions in place.
    pub fn apply(&self, current: LinkConfig) -> LinkConfig {
        LinkConfig {
            downlink: self.downlink.unwrap_or(current.downlink),
            uplink: self.uplink.unwrap_or(current.uplink),
        }
    }
}

impl LinkSchedule {
    /// The schedule of `changes` (checked).
    pub fn new(changes: &[LinkChange]) -> Result<Self, ScheduleError> {
        validate(changes)?;
        Ok(Self {
            changes: changes
                .iter()
                .map(|c| (SimTime::from_secs_f64(c.at_s), *c))
                .collect(),
            next: 0,
        })
    }

    /// When the next change applies.
    pub fn next_at(&self) -> Option<SimTime> {
        self.changes.get(self.next).map(|(at, _)| *at)
    }

    /// The uplinks of the changes still to come.
    pub fn uplinks(&self) -> impl Iterator<Item = DirectionConfig> + '_ {
        self.changes[self.next..]
            .iter()
            .filter_map(|(_, c)| c.uplink)
    }

    /// The configuration to apply at `now`, given the `current` one, when changes are due
    /// (all of those due, in order).
    pub fn due(&mut self, now: SimTime, current: LinkConfig) -> Option<LinkConfig> {
        let mut config = None;
        while let Some((at, change)) = self.changes.get(self.next) {
            if *at > now {
                break;
            }
            config = Some(change.apply(config.unwrap_or(current)));
            self.next += 1;
        }
        config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct File {
        link_schedule: Vec<LinkChange>,
    }

    fn documented() -> Vec<LinkChange> {
        let doc = crate::config::doc_example(include_str!("schedule.rs"), "[[link_schedule]]");
        toml::from_str::<File>(&doc).unwrap().link_schedule
    }

    #[test]
    fn the_documented_blackout_applies_in_order() {
        let changes = documented();
        let start = LinkConfig {
            uplink: DirectionConfig {
                latency_ms: 40.0,
                ..DirectionConfig::default()
            },
            ..LinkConfig::default()
        };
        let mut schedule = LinkSchedule::new(&changes).unwrap();
        assert_eq!(schedule.due(SimTime::from_secs_f64(5.9), start), None);
        let blackout = schedule.due(SimTime::from_secs_f64(6.0), start).unwrap();
        assert_eq!(blackout.downlink.loss, 1.0);
        assert_eq!(blackout.uplink.latency_ms, 40.0, "the uplink is kept");
        assert_eq!(schedule.due(SimTime::from_secs_f64(6.2), blackout), None);
        let after = schedule.due(SimTime::from_secs_f64(7.0), blackout).unwrap();
        assert_eq!(
            (after.downlink.loss, after.downlink.latency_ms),
            (0.1, 150.0)
        );
        assert_eq!(schedule.due(SimTime::from_secs_f64(100.0), after), None);
        // Both at once when time jumps past them.
        let mut schedule = LinkSchedule::new(&changes).unwrap();
        let both = schedule.due(SimTime::from_secs_f64(7.0), start).unwrap();
        assert_eq!(both.downlink.loss, 0.1);
    }

    #[test]
    fn bad_schedules_name_the_change() {
        let mut changes = documented();
        changes[1].at_s = 5.0;
        assert_eq!(
            validate(&changes),
            Err(ScheduleError::Time {
                index: 1,
                at_s: 5.0
            })
        );
        let mut changes = documented();
        changes[0].downlink = Some(DirectionConfig {
            loss: 2.0,
            ..DirectionConfig::default()
        });
        let error = validate(&changes).unwrap_err().to_string();
        assert!(error.starts_with("[0].downlink.loss"), "{error}");
    }
}
