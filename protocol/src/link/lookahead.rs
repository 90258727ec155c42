//! How far a lockstep bench may run ahead of a side's answer (protocol/README.md, section 5):
//! conservative lookahead, as in the lookahead schemes of distributed discrete-event
//! simulation.
//!
//! A side's clock is the batch time: what it sends in answer to the batch at t is stamped t or
//! later, and the link delivers nothing sooner than its least delay L after the stamp. So
//! nothing the answer causes reaches the other side before t + L, and the bench may go on
//! integrating, rendering and delivering to the other side until then while the side works.
//! The rules, which keep a run bit-identical to a strictly serial bench (L = 0):
//! 1. At most one batch is outstanding per side. A batch that falls due meanwhile is held, and
//!    published with its own time and count once the answer before it is complete (the answer
//!    and the samples it counts), so the side sees the batches a serial bench would send.
//! 2. Before the bench delivers at τ, every batch at t with t + L ≤ τ is answered, held ones
//!    included; before it starts the step at τ, every one with t + L < τ.
//! 3. An answer's samples go to the link together, in the fixed order, once all are here.
//! 4. A side that says it leaves after the batch at t gets nothing more; the run ends at the
//!    first step after t + L (for L = 0 the serial bench's end, the step after t).
//! 5. Before a scheduled change of the link at t_c, every batch before t_c is answered, so the
//!    change applies to the same samples as in a serial run.
//!
//! [`AnswerWindow`] keeps rules 1, 2 and 4 for one side; it is pure, the bench's link node
//! moves the bytes.

use std::collections::VecDeque;
use std::time::Duration;

use serde::Serialize;

use crate::SimTime;

/// What a window did: how often, and how far, the bench ran ahead of the side.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct WindowStats {
    /// How far the bench may run ahead, ms.
    pub lookahead_ms: f64,
    /// Batches offered to the side.
    pub batches: u64,
    /// Of those, the batches held behind an outstanding one (the bench ran ahead).
    pub held: u64,
    /// The furthest the bench was ahead of the oldest unanswered batch when it stepped, ms.
    pub max_ahead_ms: f64,
}

/// One side's batches between the bench and its answers: the outstanding one, those held
/// behind it, and whether the side has said it leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct AnswerWindow<B> {
    /// The least delay of what the side's answers cause.
    least_delay: Duration,
    /// Whether the bench runs ahead by the least delay (or not at all: a serial bench).
    run_ahead: bool,
    outstanding: Option<SimTime>,
    held: VecDeque<(SimTime, B)>,
    left_after: Option<SimTime>,
    stats: WindowStats,
}

impl<B> AnswerWindow<B> {
    /// A window whose side's answers cause nothing sooner than `least_delay` after their
    /// batch; the bench runs ahead by that much, or, without `run_ahead`, not at all (a
    /// serial bench: the same run, rule 4's end included).
    pub fn new(least_delay: Duration, run_ahead: bool) -> Self {
        Self {
            least_delay,
            run_ahead,
            outstanding: None,
            held: VecDeque::new(),
            left_after: None,
            stats: WindowStats::default(),
        }
    }

    /// What the window did so far.
    pub fn stats(&self) -> WindowStats {
        WindowStats {
            lookahead_ms: self.lookahead().as_secs_f64() * 1e3,
            ..self.stats
        }
    }

    /// How far the bench runs ahead.
    pub fn lookahead(&self) -> Duration {
        if self.run_ahead {
            self.least_delay
        } else {
            Duration::ZERO
        }
    }

    /// The link's least delay has changed.
    pub fn set_least_delay(&mut self, least_delay: Duration) {
        self.least_delay = least_delay;
    }

    /// A batch at `t` falls due: it is handed back to publish now when none is outstanding,
    /// held otherwise, dropped once the side has said it leaves.
    pub fn offer(&mut self, t: SimTime, batch: B) -> Option<B> {
        if self.left_after.is_some() {
            return None;
        }
        self.stats.batches += 1;
        if self.outstanding.is_none() {
            self.outstanding = Some(t);
            return Some(batch);
        }
        self.stats.held += 1;
        self.held.push_back((t, batch));
        None
    }

    /// The time of the batch whose answer is awaited.
    pub fn outstanding(&self) -> Option<SimTime> {
        self.outstanding
    }

    /// The outstanding batch is answered in full (`leaving`: the side leaves after it); the
    /// next held batch, if any, is handed back to publish, and is outstanding from now on.
    pub fn answered(&mut self, leaving: bool) -> Option<(SimTime, B)> {
        let t = self.outstanding.take()?;
        if leaving {
            self.left_after = Some(t);
            self.held.clear();
            return None;
        }
        let next = self.held.pop_front()?;
        self.outstanding = Some(next.0);
        Some(next)
    }

    /// The side is gone (no answers will come): nothing is awaited or held any more.
    pub fn abandon(&mut self) {
        self.outstanding = None;
        self.held.clear();
    }

    /// The oldest batch without its answer, outstanding or held.
    fn oldest(&self) -> Option<SimTime> {
        self.outstanding
            .or_else(|| self.held.front().map(|(t, _)| *t))
    }

    /// Rule 2, before delivering at `now`: an answer is needed (some batch at t with
    /// t + L ≤ `now` is unanswered).
    pub fn needed_to_deliver(&self, now: SimTime) -> bool {
        self.oldest().is_some_and(|t| t + self.lookahead() <= now)
    }

    /// Rule 2, before starting the step at `now`: an answer is needed (some batch at t with
    /// t + L < `now` is unanswered).
    pub fn needed_to_step(&self, now: SimTime) -> bool {
        self.oldest().is_some_and(|t| t + self.lookahead() < now)
    }

    /// The bench steps at `now`, no answer being needed: how far ahead it is, for the stats.
    pub fn stepped(&mut self, now: SimTime) {
        if let Some(t) = self.oldest() {
            let ahead_ms = now.as_micros().saturating_sub(t.as_micros()) as f64 / 1e3;
            self.stats.max_ahead_ms = self.stats.max_ahead_ms.max(ahead_ms);
        }
    }

    /// Rule 5: an answer is needed before a change of the link at `at` (some batch before it
    /// is unanswered).
    pub fn needed_before_change(&self, at: SimTime) -> bool {
        self.oldest().is_some_and(|t| t < at)
    }

    /// Rule 4: the time of the batch after which the side said it leaves.
    pub fn left_after(&self) -> Option<SimTime> {
        self.left_after
    }

    /// Rule 4: whether the run ends before the step at `now` (after the least delay, with or
    /// without running ahead).
    pub fn ends_run(&self, now: SimTime) -> bool {
        self.left_after.is_some_and(|t| t + self.least_delay < now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(ms: u64) -> SimTime {
        SimTime::from_micros(ms * 1000)
    }

    #[test]
    fn without_lookahead_every_batch_is_answered_in_its_own_step() {
        let mut w = AnswerWindow::new(Duration::ZERO, true);
        assert_eq!(w.offer(ms(2), "a"), Some("a"));
        assert!(w.needed_to_deliver(ms(2)), "its answer may be due at once");
        assert!(!w.needed_to_step(ms(2)));
        assert_eq!(w.answered(false), None);
        assert!(!w.needed_to_deliver(ms(2)));
    }

    #[test]
    fn the_bench_runs_ahead_by_the_lookahead_and_no_further() {
        let mut w = AnswerWindow::new(Duration::from_millis(50), true);
        assert_eq!(w.offer(ms(10), 1), Some(1));
        assert!(!w.needed_to_deliver(ms(59)));
        assert!(!w.needed_to_step(ms(60)));
        assert!(w.needed_to_deliver(ms(60)));
        assert!(w.needed_to_step(ms(61)));
    }

    #[test]
    fn batches_due_meanwhile_are_held_and_go_out_one_by_one_in_order() {
        let mut w = AnswerWindow::new(Duration::from_millis(50), true);
        assert_eq!(w.offer(ms(10), 1), Some(1));
        assert_eq!(w.offer(ms(20), 2), None);
        assert_eq!(w.offer(ms(30), 3), None);
        assert_eq!(w.outstanding(), Some(ms(10)));
        assert_eq!(w.answered(false), Some((ms(20), 2)));
        assert_eq!(w.outstanding(), Some(ms(20)));
        // A held batch counts as unanswered: the bench stops at its time + L.
        assert!(w.needed_to_deliver(ms(70)));
        assert_eq!(w.answered(false), Some((ms(30), 3)));
        assert!(!w.needed_to_deliver(ms(70)));
        assert_eq!(w.answered(false), None);
        assert_eq!(w.outstanding(), None);
        assert_eq!(w.offer(ms(40), 4), Some(4));
        w.stepped(ms(75));
        let stats = w.stats();
        assert_eq!((stats.batches, stats.held), (4, 2));
        assert_eq!((stats.lookahead_ms, stats.max_ahead_ms), (50.0, 35.0));
    }

    #[test]
    fn a_held_batch_is_needed_as_soon_as_its_own_time_is_reached() {
        let mut w = AnswerWindow::new(Duration::from_millis(50), true);
        w.offer(ms(10), 1);
        w.offer(ms(20), 2);
        assert!(
            w.needed_to_deliver(ms(60)),
            "the outstanding one at 10 + 50"
        );
        w.answered(false);
        assert!(!w.needed_to_deliver(ms(69)));
        assert!(w.needed_to_deliver(ms(70)));
    }

    #[test]
    fn a_side_that_leaves_gets_nothing_more_and_ends_the_run_after_the_lookahead() {
        let mut w = AnswerWindow::new(Duration::from_millis(20), true);
        w.offer(ms(10), 1);
        w.offer(ms(12), 2);
        assert_eq!(w.answered(true), None, "the held batch is not sent");
        assert_eq!(w.left_after(), Some(ms(10)));
        assert_eq!(w.offer(ms(14), 3), None);
        assert!(!w.needed_to_deliver(ms(100)), "nothing is awaited");
        assert!(!w.ends_run(ms(30)));
        assert!(w.ends_run(ms(31)));
    }

    #[test]
    fn without_lookahead_the_run_ends_at_the_step_after_the_last_batch() {
        let mut w = AnswerWindow::new(Duration::ZERO, true);
        w.offer(ms(10), ());
        w.answered(true);
        assert!(!w.ends_run(ms(10)));
        assert!(w.ends_run(ms(12)));
    }

    #[test]
    fn a_serial_bench_waits_at_once_and_ends_where_one_running_ahead_does() {
        let mut w = AnswerWindow::new(Duration::from_millis(20), false);
        assert_eq!(w.lookahead(), Duration::ZERO);
        w.offer(ms(10), ());
        assert!(w.needed_to_deliver(ms(10)));
        w.answered(true);
        assert!(!w.ends_run(ms(30)));
        assert!(w.ends_run(ms(31)));
    }

    #[test]
    fn a_new_least_delay_moves_the_lookahead_unless_the_bench_is_serial() {
        let mut ahead = AnswerWindow::<()>::new(Duration::from_millis(20), true);
        ahead.set_least_delay(Duration::from_millis(5));
        assert_eq!(ahead.lookahead(), Duration::from_millis(5));
        let mut serial = AnswerWindow::<()>::new(Duration::ZERO, false);
        serial.set_least_delay(Duration::from_millis(5));
        assert_eq!(serial.lookahead(), Duration::ZERO);
    }

    #[test]
    fn a_change_of_the_link_waits_for_the_batches_before_it() {
        let mut w = AnswerWindow::new(Duration::from_millis(50), true);
        w.offer(ms(10), ());
        assert!(w.needed_before_change(ms(11)));
        assert!(!w.needed_before_change(ms(10)));
        w.answered(false);
        assert!(!w.needed_before_change(ms(11)));
    }

    #[test]
    fn an_abandoned_side_holds_nothing() {
        let mut w = AnswerWindow::new(Duration::from_millis(50), true);
        w.offer(ms(10), 1);
        w.offer(ms(20), 2);
        w.abandon();
        assert!(!w.needed_to_deliver(ms(1000)));
        assert_eq!(w.offer(ms(30), 3), Some(3));
    }
}
