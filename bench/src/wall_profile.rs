//! Where a run's wall time goes (issue 25, profile first): the bench's loop timed by what it
//! does or waits for. The wall clock here is read for the run's summary only; nothing the
//! loop decides depends on it.

use std::time::Instant;

use protocol::link::Side;
use serde::Serialize;

/// A run's wall time by what the bench was doing, s; what is left of the run's wall time
/// went to the rest of the loop (the schedule, the progress bar, NodeStatus).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct WallProfile {
    /// Rendering the cameras.
    pub render_s: f64,
    /// Handing the link's deliveries out (its batches and markers on zenoh).
    pub link_deliver_s: f64,
    /// Lockstep: waiting for the ground station's answers to its link batches.
    pub gcs_answers_s: f64,
    /// Lockstep: waiting for the vehicle's answers to its link batches and for the link
    /// samples it sent in a step.
    pub vehicle_link_s: f64,
    /// Publishing the CAN sensors and waiting for the vehicle's ESC command (in real time,
    /// the pacing's sleep as well).
    pub vehicle_can_s: f64,
    /// Integrating the dynamics and sampling the sensors.
    pub physics_s: f64,
    /// Writing the truth and the recording.
    pub records_s: f64,
}

impl WallProfile {
    /// Adds the time since `since` to `slot`.
    pub fn add(slot: &mut f64, since: Instant) {
        *slot += since.elapsed().as_secs_f64();
    }

    /// The slot of the answers of `side`.
    pub fn answers(&mut self, side: Side) -> &mut f64 {
        match side {
            Side::Gcs => &mut self.gcs_answers_s,
            Side::Vehicle => &mut self.vehicle_link_s,
        }
    }

    /// The sum of the slots, s.
    pub fn total_s(&self) -> f64 {
        self.render_s
            + self.link_deliver_s
            + self.gcs_answers_s
            + self.vehicle_link_s
            + self.vehicle_can_s
            + self.physics_s
            + self.records_s
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    #[test]
    fn slots_add_up_and_answers_go_to_their_side() {
        let mut p = WallProfile::default();
        *p.answers(Side::Gcs) += 1.5;
        *p.answers(Side::Vehicle) += 0.25;
        p.render_s += 0.5;
        let since = Instant::now();
        std::thread::sleep(Duration::from_millis(20));
        WallProfile::add(&mut p.physics_s, since);
        assert_eq!((p.gcs_answers_s, p.vehicle_link_s), (1.5, 0.25));
        assert!(p.physics_s >= 0.02, "{p:?}");
        assert!((p.total_s() - 2.25 - p.physics_s).abs() < 1e-12);
    }
}
