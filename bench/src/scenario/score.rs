//! A scenario run's score, pure: from the bench's truth, the truth of each camera capture,
//! the ground station's guidance and the vehicle's telemetry (as the runner recorded them),
//! and its check against the scenario's expectations.
//!
//! Definitions.
//! - A collision: the vehicle's centre coming within `collision_radius_m` (its arm plus a
//!   propeller) of a box; each entry counts once.
//! - The stop distance: the distance along the heading to the obstacle ahead when the vehicle
//!   first comes to rest (speed below 0.05 m/s) after the ground station raised S_o.
//! - The states: the navigation state of each guidance message, consecutive repeats merged;
//!   the modes: the same without the brief hovers between two displacement modes.
//! - The hover drift: the largest horizontal distance from where the vehicle first flew
//!   (above `AIRBORNE_M`) while airborne, before the first frontal displacement (or to the
//!   end of a flight without one).
//! - The sides: of each lateral displacement, the sign of the truth's travel along the body
//!   Y axis (right positive) from its start to its end.
//! - The speed: in the first frontal displacement, the true forward flow of `cam_d`
//!   (−f V_x / Z at each capture) against its reference; settled once it stays within the
//!   tolerance to the end of that displacement (less its last 0.5 s, where the operator's
//!   stop already acts).

use nalgebra::Vector3;
use protocol::SimTime;
use protocol::link::bench::{FrameTruth, VehicleTruth};
use protocol::link::gcs_to_vehicle::{Guidance, NavState};
use protocol::link::vehicle_to_gcs::{Failsafe, Telemetry};
use serde::{Deserialize, Serialize};

use super::Expectations;
use crate::camera::World;

/// The end of the frontal displacement left out of the speed score: the operator's stop has
/// reached the vehicle before the ground station sees it leave displacement.
const END_MARGIN: std::time::Duration = std::time::Duration::from_millis(500);

/// Below this speed the vehicle is at rest, m/s.
const AT_REST_M_S: f64 = 0.05;

/// Above this altitude the vehicle is airborne, for the hover drift, m.
const AIRBORNE_M: f64 = 0.5;

/// A side of the vehicle, as the score tells it from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Towards body −Y.
    Left,
    /// Towards body +Y.
    Right,
}

/// How the frontal displacement held its speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedScore {
    /// The forward flow reference, px/s.
    pub reference_px_s: f64,
    /// Time from the start of the frontal displacement until the flow stays within the
    /// tolerance, s; `None` if it never does.
    pub settle_time_s: Option<f64>,
    /// RMS of the relative error once settled (or over the whole displacement), %.
    pub tracking_error_rms_pct: f64,
    /// How long the frontal displacement lasted, s.
    pub duration_s: f64,
}

/// What one run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunScore {
    /// The variant.
    pub variant: String,
    /// The seed.
    pub seed: u64,
    /// Simulation time run, s.
    pub sim_time_s: f64,
    /// Entries within the collision radius of a box.
    pub collisions: u64,
    /// A crash on the floor.
    pub crashed: bool,
    /// The least distance from the vehicle's centre to any box, m.
    pub min_obstacle_distance_m: Option<f64>,
    /// The distance to the obstacle ahead at the first stop after S_o, m.
    pub stop_distance_m: Option<f64>,
    /// When S_o was first raised (the guidance's time), s.
    pub obstacle_alarm_s: Option<f64>,
    /// The navigation states, in order.
    pub states: Vec<NavState>,
    /// The same without the hovers between displacement modes.
    pub modes: Vec<NavState>,
    /// The first frontal displacement's speed.
    pub speed: Option<SpeedScore>,
    /// The horizontal drift while hovering before the first frontal displacement, m.
    /// (Absent from the scores of earlier versions, as the next two.)
    #[serde(default)]
    pub hover_drift_m: Option<f64>,
    /// Where the vehicle ended the run, m (world frame).
    #[serde(default)]
    pub final_position_m: Option<[f64; 3]>,
    /// The side of each lateral displacement, in order.
    #[serde(default)]
    pub sides: Vec<Side>,
    /// The mission's script finished.
    pub completed: bool,
    /// When it finished, s of simulation time.
    pub time_to_complete_s: Option<f64>,
    /// Failsafes the vehicle reported.
    pub failsafes: u64,
    /// The expectations this run missed, in words.
    pub failures: Vec<String>,
}

/// What the runner recorded of one run.
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// The truth at every IMU sample.
    pub truth: &'a [VehicleTruth],
    /// The truth of every capture.
    pub frames: &'a [FrameTruth],
    /// The ground station's guidance, in order.
    pub guidance: &'a [Guidance],
    /// The vehicle's telemetry as the ground station received it.
    pub telemetry: &'a [Telemetry],
    /// The world.
    pub world: &'a World,
    /// The vehicle's reach from its centre, m.
    pub collision_radius_m: f64,
    /// Whether the script finished, and when (simulation time, s).
    pub completed: Option<f64>,
    /// Whether the bench saw a crash.
    pub crashed: bool,
}

fn position(t: &VehicleTruth) -> Vector3<f64> {
    Vector3::from(t.position_m)
}

/// The states with the hovers between two displacement modes left out, and a mode resumed
/// after such a hover counted once (a slide back after the side watch, a frontal
/// displacement held while η was unknown: one avoidance, one displacement).
pub fn modes(states: &[NavState]) -> Vec<NavState> {
    let mut modes: Vec<NavState> = states
        .iter()
        .enumerate()
        .filter(|&(i, s)| {
            *s != NavState::Hover
                || i == 0
                || i + 1 == states.len()
                || states[i + 1] == NavState::Hover
        })
        .map(|(_, s)| *s)
        .collect();
    modes.dedup();
    modes
}

fn speed_score(r: &Recorded<'_>, tolerance: f64) -> Option<SpeedScore> {
    let start = r
        .guidance
        .iter()
        .position(|g| g.state == NavState::Frontal)?;
    let start_t = r.guidance[start].t_us;
    // The end: the first guidance of another state, less the time it takes the vehicle's
    // mode change (the operator's stop) to come back in telemetry and the vision.
    let end_t = r.guidance[start..]
        .iter()
        .find(|g| g.state != NavState::Frontal)
        .map(|g| {
            SimTime::from_micros(
                g.t_us
                    .as_micros()
                    .saturating_sub(END_MARGIN.as_micros() as u64),
            )
        });
    // The set point: the reference once ramped up, at the end of the displacement.
    let reference_px_s = r.guidance[start..]
        .iter()
        .take_while(|g| g.state == NavState::Frontal)
        .last()?
        .flow_ref_x_px_s;
    let samples: Vec<(f64, f64)> = r
        .frames
        .iter()
        .filter(|f| f.capture_us >= start_t && end_t.is_none_or(|e| f.capture_us < e))
        .filter_map(|f| {
            f.flow_down_px_s
                .map(|flow| (f.capture_us.as_secs_f64(), flow[0]))
        })
        .collect();
    let (first, last) = (samples.first()?.0, samples.last()?.0);
    let relative = |flow: f64| (flow - reference_px_s).abs() / reference_px_s.abs().max(1e-9);
    let settled_from = samples
        .iter()
        .rposition(|&(_, flow)| relative(flow) > tolerance)
        .map_or(Some(0), |i| (i + 1 < samples.len()).then_some(i + 1));
    let tail = &samples[settled_from.unwrap_or(0)..];
    let rms =
        (tail.iter().map(|&(_, f)| relative(f).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
    Some(SpeedScore {
        reference_px_s,
        settle_time_s: settled_from.map(|i| samples[i].0 - start_t.as_secs_f64()),
        tracking_error_rms_pct: 100.0 * rms,
        duration_s: last - first,
    })
}

fn hover_drift(r: &Recorded<'_>) -> Option<f64> {
    let end = r
        .guidance
        .iter()
        .find(|g| g.state == NavState::Frontal)
        .map(|g| g.t_us);
    let airborne = |t: &&VehicleTruth| -t.position_m[2] > AIRBORNE_M;
    let mut hovering = r
        .truth
        .iter()
        .take_while(|t| end.is_none_or(|e| t.t_us < e))
        .filter(airborne);
    let first = position(hovering.next()?);
    Some(hovering.fold(0.0, |drift: f64, t| {
        drift.max((position(t) - first).xy().norm())
    }))
}

fn sides(r: &Recorded<'_>) -> Vec<Side> {
    let mut sides = Vec::new();
    let mut start: Option<&VehicleTruth> = None;
    let at = |t_us: SimTime| r.truth.iter().find(|t| t.t_us >= t_us).or(r.truth.last());
    let mut previous = None;
    for g in r.guidance {
        let lateral = g.state == NavState::Lateral;
        if lateral && previous != Some(NavState::Lateral) {
            start = at(g.t_us);
        } else if !lateral && previous == Some(NavState::Lateral) {
            sides.extend(start.zip(at(g.t_us)).map(|(a, b)| side_of(a, b)));
            start = None;
        }
        previous = Some(g.state);
    }
    sides.extend(start.zip(r.truth.last()).map(|(a, b)| side_of(a, b)));
    sides
}

/// The side of the travel from `a` to `b` along `a`'s body Y axis.
fn side_of(a: &VehicleTruth, b: &VehicleTruth) -> Side {
    let yaw = a.attitude_rad[2];
    let right = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    if (position(b) - position(a)).dot(&right) >= 0.0 {
        Side::Right
    } else {
        Side::Left
    }
}

fn stop_distance(r: &Recorded<'_>) -> (Option<f64>, Option<f64>) {
    let Some(alarm) = r.guidance.iter().find(|g| g.alarms.s_o) else {
        return (None, None);
    };
    let stop = r
        .truth
        .iter()
        .find(|t| t.t_us >= alarm.t_us && Vector3::from(t.velocity_m_s).norm() < AT_REST_M_S);
    let distance = stop.and_then(|t| {
        let yaw = t.attitude_rad[2];
        r.world
            .frontal_distance(position(t), Vector3::new(yaw.cos(), yaw.sin(), 0.0))
    });
    (distance, Some(alarm.t_us.as_secs_f64()))
}

/// Scores one run.
pub fn score(variant: &str, seed: u64, r: &Recorded<'_>, expect: &Expectations) -> RunScore {
    let mut collisions = 0;
    let mut inside = false;
    let mut min_distance: Option<f64> = None;
    for t in r.truth {
        if let Some(d) = r.world.distance_to_nearest_box(position(t)) {
            min_distance = Some(min_distance.map_or(d, |m: f64| m.min(d)));
            let now_inside = d < r.collision_radius_m;
            collisions += u64::from(now_inside && !inside);
            inside = now_inside;
        }
    }
    let mut states: Vec<NavState> = Vec::new();
    for g in r.guidance {
        if states.last() != Some(&g.state) {
            states.push(g.state);
        }
    }
    let failsafes = r
        .telemetry
        .windows(2)
        .filter(|w| w[0].failsafe != w[1].failsafe && w[1].failsafe != Failsafe::None)
        .count() as u64;
    let (stop_distance_m, obstacle_alarm_s) = stop_distance(r);
    let mut score = RunScore {
        variant: variant.to_owned(),
        seed,
        sim_time_s: r.truth.last().map_or(0.0, |t| t.t_us.as_secs_f64()),
        collisions,
        crashed: r.crashed,
        min_obstacle_distance_m: min_distance,
        stop_distance_m,
        obstacle_alarm_s,
        modes: modes(&states),
        states,
        speed: speed_score(r, expect.speed_tolerance.unwrap_or(0.1)),
        hover_drift_m: hover_drift(r),
        final_position_m: r.truth.last().map(|t| t.position_m),
        sides: sides(r),
        completed: r.completed.is_some(),
        time_to_complete_s: r.completed,
        failsafes,
        failures: Vec::new(),
    };
    score.failures = check(expect, &score);
    score
}

fn state_name(s: NavState) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// The expectations `score` misses, in words.
pub fn check(expect: &Expectations, score: &RunScore) -> Vec<String> {
    let mut failures = Vec::new();
    if let Some(max) = expect.collisions
        && (score.collisions > max || score.crashed)
    {
        failures.push(format!(
            "{} collisions{} (at most {max})",
            score.collisions,
            if score.crashed { " and a crash" } else { "" }
        ));
    }
    if let Some(min) = expect.min_obstacle_distance_m {
        match score.min_obstacle_distance_m {
            Some(d) if d < min => failures.push(format!(
                "came within {d:.2} m of an obstacle (at least {min} m)"
            )),
            _ => {}
        }
    }
    if let Some(want) = &expect.states {
        let got: Vec<String> = score.modes.iter().map(|s| state_name(*s)).collect();
        if &got != want {
            failures.push(format!("states {got:?}, expected {want:?}"));
        }
    }
    if let Some(limit) = expect.speed_settle_s {
        match &score.speed {
            Some(SpeedScore {
                settle_time_s: Some(t),
                ..
            }) if *t <= limit => {}
            Some(s) => failures.push(format!(
                "the frontal flow settled in {} (at most {limit} s)",
                measured(s.settle_time_s, "s")
            )),
            None => failures.push("no frontal displacement".into()),
        }
    }
    if let Some(min) = expect.stop_distance_min_m {
        match score.stop_distance_m {
            Some(d) if d >= min => {}
            other => failures.push(format!(
                "stopped {} from the obstacle (at least {min:.2} m)",
                measured(other, "m")
            )),
        }
    }
    if let Some(max) = expect.stop_distance_max_m {
        match score.stop_distance_m {
            Some(d) if d <= max => {}
            other => failures.push(format!(
                "stopped {} from the obstacle (at most {max:.2} m)",
                measured(other, "m")
            )),
        }
    }
    if let Some(max) = expect.speed_rms_max_pct {
        match &score.speed {
            Some(s) if s.tracking_error_rms_pct <= max => {}
            Some(s) => failures.push(format!(
                "the frontal flow's RMS error {:.1} % (at most {max} %)",
                s.tracking_error_rms_pct
            )),
            None => failures.push("no frontal displacement".into()),
        }
    }
    if let Some(max) = expect.hover_drift_max_m {
        match score.hover_drift_m {
            Some(d) if d <= max => {}
            other => failures.push(format!(
                "drifted {} while hovering (at most {max:.2} m)",
                measured(other, "m")
            )),
        }
    }
    if let Some(min) = expect.final_x_min_m {
        match score.final_position_m {
            Some([x, ..]) if x >= min => {}
            other => failures.push(format!(
                "ended at {} (x at least {min:.2} m: past the obstacles)",
                match other {
                    Some([x, y, z]) => format!("({x:.2}, {y:.2}, {z:.2}) m"),
                    None => "an unknown position".into(),
                }
            )),
        }
    }
    if let Some(want) = &expect.sides {
        let got: Vec<String> = score
            .sides
            .iter()
            .map(|s| match s {
                Side::Left => "left".to_owned(),
                Side::Right => "right".to_owned(),
            })
            .collect();
        if !got.starts_with(want) {
            failures.push(format!("lateral sides {got:?}, expected {want:?} first"));
        }
    }
    if let Some(want) = expect.dead_end {
        let declared = score.states.contains(&NavState::DeadEnd);
        if declared != want {
            failures.push(if declared {
                "declared a dead end where the way is open".into()
            } else {
                "declared no dead end where the way is closed".into()
            });
        }
    }
    if let Some(want) = expect.obstacle_alarm {
        let raised = score.obstacle_alarm_s.is_some();
        if raised != want {
            failures.push(match score.obstacle_alarm_s {
                Some(t) => format!("S_o raised at {t:.1} s with no obstacle ahead"),
                None => "S_o never raised".into(),
            });
        }
    }
    if expect.completes == Some(true) && !score.completed {
        failures.push("the mission's script did not finish".into());
    }
    if let Some(max) = expect.failsafes
        && score.failsafes > max
    {
        failures.push(format!("{} failsafes (at most {max})", score.failsafes));
    }
    failures
}

/// A measurement in a message: two decimals and its unit, or that there was none.
fn measured(value: Option<f64>, unit: &str) -> String {
    value.map_or_else(|| "unmeasured".into(), |v| format!("{v:.2} {unit}"))
}

/// Across variants (in file order, one seed): the stop distances must grow.
pub fn check_stop_distances(runs: &[RunScore]) -> Option<String> {
    let distances: Vec<Option<f64>> = runs.iter().map(|r| r.stop_distance_m).collect();
    let increasing = distances
        .windows(2)
        .all(|w| matches!((w[0], w[1]), (Some(a), Some(b)) if b > a));
    (!increasing)
        .then(|| format!("stop distances {distances:?} do not increase from variant to variant"))
}

#[cfg(test)]
mod tests;
