//! What this machine gives by itself, with none of our code in the way: the floors under two
//! end-to-end rows, measured in the same run.
//!
//! - Waking: one thread sleeping to absolute 1 kHz deadlines (`clock_nanosleep`,
//!   `TIMER_ABSTIME`), its period error as [`super::imu_jitter`] computes the IMU's. No
//!   pacing of ours can wake more punctually than this.
//! - Passing: two threads handing an 8-byte datagram back and forth on loopback, blocking
//!   receives: the round trip of a lockstep step's exchange (the bench's IMU out, the
//!   vehicle's command back) with nothing computed and one datagram each way. At an IMU of
//!   `imu_rate_hz`, a round trip per step bounds the lockstep factor at
//!   1 / (`imu_rate_hz` × mean round trip), whatever the cameras cost.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};
use serde::{Deserialize, Serialize};

use super::imu_jitter::{ImuJitter, summarise};

/// The machine's floors.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MachineFloor {
    /// A bare thread's wake-ups at 1 kHz, summarised as the IMU's arrivals are (no sample
    /// can be lost: `lost` is 0).
    pub waking: ImuJitter,
    /// Round trips of a datagram between two threads measured.
    pub round_trips: u64,
    /// Median round trip, µs.
    pub round_trip_p50_us: f64,
    /// 99th percentile, µs.
    pub round_trip_p99_us: f64,
    /// Mean, µs: what a run of exchanges costs.
    pub round_trip_mean_us: f64,
}

impl MachineFloor {
    /// The lockstep factor that one round trip per IMU step allows at `imu_rate_hz`.
    pub fn lockstep_bound(&self, imu_rate_hz: f64) -> f64 {
        1e6 / (imu_rate_hz * self.round_trip_mean_us)
    }
}

/// Measures both floors: `span_s` of wake-ups, then `round_trips` round trips.
pub fn run(span_s: f64, round_trips: u64) -> anyhow::Result<MachineFloor> {
    let waking = wake_ups(Duration::from_secs_f64(span_s))?;
    let trips_us = round_trips_us(round_trips)?;
    let mean_us = trips_us.iter().sum::<f64>() / trips_us.len().max(1) as f64;
    let q = crate::quantiles::Quantiles::of_ms(trips_us.iter().map(|us| us / 1e3).collect())
        .context("no round trip measured")?;
    Ok(MachineFloor {
        waking,
        round_trips: q.count,
        round_trip_p50_us: q.p50_ms * 1e3,
        round_trip_p99_us: q.p99_ms * 1e3,
        round_trip_mean_us: mean_us,
    })
}

/// `CLOCK_MONOTONIC` now, µs.
fn monotonic_us() -> anyhow::Result<u64> {
    let now = clock_gettime(ClockId::CLOCK_MONOTONIC).context("reading CLOCK_MONOTONIC")?;
    Ok(now.tv_sec() as u64 * 1_000_000 + now.tv_nsec() as u64 / 1_000)
}

/// Sleeps to every millisecond's deadline for `span`; the wake-ups summarised.
fn wake_ups(span: Duration) -> anyhow::Result<ImuJitter> {
    let period_us = (1e6 / super::imu_jitter::RATE_HZ) as u64;
    let start_us = monotonic_us()?;
    let count = (span.as_micros() as u64 / period_us).max(2);
    let mut wakes_us = Vec::with_capacity(count as usize);
    for k in 1..=count {
        let deadline_us = start_us + k * period_us;
        let deadline = TimeSpec::from_duration(Duration::from_micros(deadline_us));
        // An interrupted sleep (a signal) sleeps again to the same deadline.
        while clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &deadline,
        )
        .is_err()
        {}
        wakes_us.push(monotonic_us()?);
    }
    // The deadlines are the samples' stamps: one a period, none lost.
    let stamps_us: Vec<u64> = (1..=count).map(|k| k * period_us).collect();
    summarise(&wakes_us, &stamps_us).context("no wake-up measured")
}

/// `n` round trips of a datagram between this thread and an echoing one, µs each.
fn round_trips_us(n: u64) -> anyhow::Result<Vec<f64>> {
    let here = UdpSocket::bind("127.0.0.1:0").context("binding a loopback socket")?;
    let echo = UdpSocket::bind("127.0.0.1:0").context("binding a loopback socket")?;
    here.connect(echo.local_addr()?)?;
    echo.connect(here.local_addr()?)?;
    for socket in [&here, &echo] {
        socket.set_read_timeout(Some(Duration::from_secs(5)))?;
    }
    let echoing = std::thread::spawn(move || -> std::io::Result<()> {
        let mut buf = [0u8; 16];
        for _ in 0..n {
            let len = echo.recv(&mut buf)?;
            echo.send(&buf[..len])?;
        }
        Ok(())
    });
    let mut trips_us = Vec::with_capacity(n as usize);
    let mut buf = [0u8; 16];
    for k in 0..n {
        let sent = Instant::now();
        here.send(&k.to_le_bytes())?;
        let len = here.recv(&mut buf).context("no echo within 5 s")?;
        anyhow::ensure!(
            buf[..len] == k.to_le_bytes(),
            "the echo of round trip {k} is another datagram"
        );
        trips_us.push(sent.elapsed().as_secs_f64() * 1e6);
    }
    echoing
        .join()
        .map_err(|_| anyhow::anyhow!("the echoing thread panicked"))??;
    Ok(trips_us)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floors_are_measured() {
        let floor = run(0.2, 200).unwrap();
        assert_eq!(floor.round_trips, 200);
        assert_eq!(floor.waking.lost, 0);
        // 0.2 s of wake-ups at 1 kHz: 200 of them, over 199 periods.
        assert_eq!(floor.waking.samples, 200);
        assert!(floor.waking.duration_s > 0.19, "{floor:?}");
        assert!(floor.round_trip_p50_us > 0.0);
        assert!(floor.round_trip_p50_us <= floor.round_trip_p99_us);
        let bound = floor.lockstep_bound(500.0);
        assert!(
            (bound * 500.0 * floor.round_trip_mean_us - 1e6).abs() < 1e-3,
            "{bound}"
        );
    }
}
