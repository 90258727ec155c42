//! A wall-clock deadline with microsecond resolution for the real-time pacing. tokio's
//! timers round every deadline up to its 1 ms wheel, so a 1 kHz IMU paced by them came out
//! up to a millisecond late (p99 of the period error 0.99 ms, `make bench`); a Linux
//! timerfd, read through tokio's reactor, wakes within tens of µs of the deadline.

use std::io;
use std::os::fd::{AsFd, AsRawFd, RawFd};
use std::time::Duration;

use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};
use tokio::io::Interest;
use tokio::io::unix::AsyncFd;
use tokio::time::Instant;

/// One reusable deadline timer on `CLOCK_MONOTONIC` (the clock of [`Instant`]).
pub struct WallTimer {
    fd: AsyncFd<Timer>,
}

/// The timerfd as tokio's reactor takes it (nix gives it `AsFd` only).
struct Timer(TimerFd);

impl AsRawFd for Timer {
    fn as_raw_fd(&self) -> RawFd {
        self.0.as_fd().as_raw_fd()
    }
}

impl std::fmt::Debug for WallTimer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WallTimer").finish_non_exhaustive()
    }
}

impl WallTimer {
    /// A timer; call it inside a tokio runtime.
    pub fn new() -> io::Result<Self> {
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )?;
        Ok(Self {
            // SAFETY: the timerfd is owned by `Timer`, open until the `AsyncFd` drops it,
            // and `as_raw_fd` always returns that same descriptor.
            fd: unsafe { AsyncFd::register_with_interest(Timer(timer), Interest::READABLE)? },
        })
    }

    /// Waits until `deadline` (at once when it has passed). Cancel-safe: a later call sets
    /// the timer anew.
    pub async fn sleep_until(&self, deadline: Instant) -> io::Result<()> {
        let wait = deadline.saturating_duration_since(Instant::now());
        if wait.is_zero() {
            return Ok(());
        }
        // A zero expiration would disarm the timer: at least 1 ns.
        let wait = wait.max(Duration::from_nanos(1));
        self.fd.get_ref().0.set(
            Expiration::OneShot(TimeSpec::from_duration(wait)),
            TimerSetTimeFlags::empty(),
        )?;
        loop {
            let mut ready = self.fd.readable().await?;
            match self.fd.get_ref().0.wait() {
                Ok(()) => return Ok(()),
                Err(nix::errno::Errno::EAGAIN) => ready.clear_ready(),
                Err(e) => return Err(e.into()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn it_never_wakes_early_and_a_cancelled_wait_leaves_it_usable() {
        // Its resolution is a benchmark figure (make bench: the IMU's jitter), not asserted.
        let timer = WallTimer::new().unwrap();
        for k in 0..50u64 {
            let deadline = Instant::now() + Duration::from_micros(200 + k % 7 * 50);
            timer.sleep_until(deadline).await.unwrap();
            assert!(Instant::now() >= deadline);
        }
        let far = Instant::now() + Duration::from_secs(60);
        tokio::select! {
            _ = timer.sleep_until(far) => panic!("a minute passed"),
            _ = tokio::time::sleep(Duration::from_millis(5)) => {}
        }
        let deadline = Instant::now() + Duration::from_millis(2);
        timer.sleep_until(deadline).await.unwrap();
        assert!(Instant::now() >= deadline);
        let before = Instant::now();
        timer
            .sleep_until(before - Duration::from_millis(1))
            .await
            .unwrap();
        assert!(before.elapsed() < Duration::from_secs(1));
    }
}
