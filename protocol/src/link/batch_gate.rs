//! When a side may answer the bench's [`Delivered`] batch: once every delivery the batch
//! counts is here. Both the vehicle and the ground station hold their batch in a
//! [`BatchGate`]; it is pure, the node passes in how many deliveries it has received.
//!
//! Two corrections to the bench's cumulative count (deliveries since the start of the run):
//! - A process started mid-run (in place of one that died, or after the bench) cannot have
//!   received what was delivered before it: its first batch's count, less what it has
//!   received, is its start.
//! - Only a real-time bench sends a batch before the last one is answered (lockstep waits
//!   for each answer, so its batches stay complete and this never applies). There the
//!   marker, on the first priority lane, may overtake the data, or the data may never come;
//!   with a cumulative count one sample missed would hold every later batch for good. So
//!   when batches have kept replacing one another unanswered for [`LATE_BATCH`] of batch
//!   time, what is missing of the replaced one is written off; what arrives late is handled
//!   with a later batch.

use std::time::Duration;

use super::bench::Delivered;
use crate::SimTime;

/// How long (batch time) batches may keep replacing one another unanswered before what is
/// missing of them is written off.
pub const LATE_BATCH: Duration = Duration::from_millis(200);

/// The batch waiting for its deliveries, and the corrections to the bench's count.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BatchGate {
    batch: Option<Delivered>,
    /// Deliveries counted by the bench that this process will not receive; `None` until
    /// the first batch.
    delivered_before: Option<u64>,
    /// The time of the oldest batch still unanswered.
    waiting_since: Option<SimTime>,
}

impl BatchGate {
    /// Takes the bench's next batch, `received` deliveries being here.
    pub fn on_batch(&mut self, batch: Delivered, received: u64) {
        let before = self
            .delivered_before
            .get_or_insert(batch.delivered.saturating_sub(received));
        if let Some(earlier) = self.batch.replace(batch) {
            let since = *self.waiting_since.get_or_insert(earlier.t_us);
            if batch.t_us >= since + LATE_BATCH {
                *before = (*before).max(earlier.delivered.saturating_sub(received));
                self.waiting_since = None;
            }
        }
    }

    /// The batch, taken, once all of it is here (`received` deliveries in all).
    pub fn complete(&mut self, received: u64) -> Option<Delivered> {
        let before = self.delivered_before.unwrap_or(0);
        let batch = self.batch.filter(|b| received + before >= b.delivered)?;
        self.batch = None;
        self.waiting_since = None;
        Some(batch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(t_ms: u64, delivered: u64) -> Delivered {
        Delivered {
            t_us: SimTime::from_micros(t_ms * 1000),
            delivered,
        }
    }

    #[test]
    fn a_batch_is_complete_once_its_deliveries_are_here() {
        let mut gate = BatchGate::default();
        gate.on_batch(batch(0, 0), 0);
        assert_eq!(gate.complete(0), Some(batch(0, 0)));
        gate.on_batch(batch(100, 3), 1);
        assert_eq!(gate.complete(2), None);
        assert_eq!(gate.complete(3), Some(batch(100, 3)));
        assert_eq!(gate.complete(3), None, "taken once");
    }

    #[test]
    fn a_process_started_mid_run_counts_from_its_first_batch() {
        let mut gate = BatchGate::default();
        gate.on_batch(batch(5000, 400), 2);
        assert_eq!(gate.complete(2), Some(batch(5000, 400)));
        gate.on_batch(batch(5100, 405), 2);
        assert_eq!(gate.complete(6), None);
        assert_eq!(gate.complete(7), Some(batch(5100, 405)));
    }

    #[test]
    fn what_is_missing_of_batches_replaced_for_200_ms_is_written_off() {
        let mut gate = BatchGate::default();
        gate.on_batch(batch(0, 0), 0);
        assert!(gate.complete(0).is_some());
        // 10 delivered by 100 ms, 7 here; batches keep coming, unanswered.
        gate.on_batch(batch(100, 10), 7);
        gate.on_batch(batch(200, 12), 7);
        assert_eq!(gate.complete(7), None, "not yet 200 ms");
        gate.on_batch(batch(300, 14), 9);
        // The 3 missing of the batch at 200 ms (12 - 9) are written off: 14 needs 11.
        assert_eq!(gate.complete(10), None);
        assert_eq!(gate.complete(11), Some(batch(300, 14)));
        // What comes late is handled with a later batch.
        gate.on_batch(batch(400, 16), 13);
        assert_eq!(gate.complete(13), Some(batch(400, 16)));
    }
}
