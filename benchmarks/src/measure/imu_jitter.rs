//! The IMU's timing in real time: a bench publishing RawIMU at 1 kHz on an mcast bus for a
//! minute, with the vehicle on the bus answering each sample, heard by a third node. The
//! period between arrivals against the nominal 1 ms (the jitter a receiver sees), and the
//! samples lost (gaps in the messages' own timestamps). Every arrival is kept in
//! `imu-arrivals.csv` of the run's directory.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use protocol::can::{AnyBus, BusUri, CanBus};
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::{AnyMessage, CanId};
use serde::{Deserialize, Serialize};

use crate::quantiles::Quantiles;

/// The IMU rate measured, Hz.
pub const RATE_HZ: f64 = 1000.0;

/// What a receiver saw.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ImuJitter {
    /// Samples received.
    pub samples: u64,
    /// Samples missing from the timestamps' sequence.
    pub lost: u64,
    /// |period − 1 ms|: median, µs.
    pub p50_us: f64,
    /// |period − 1 ms|: 99th percentile, µs.
    pub p99_us: f64,
    /// |period − 1 ms|: largest, µs.
    pub max_us: f64,
    /// Seconds measured.
    pub duration_s: f64,
}

/// The summary of arrivals (µs, receiver's clock) and sample timestamps (µs, simulation).
pub fn summarise(arrivals_us: &[u64], stamps_us: &[u64]) -> Option<ImuJitter> {
    let period_us = 1e6 / RATE_HZ;
    let errors_ms: Vec<f64> = arrivals_us
        .windows(2)
        .map(|w| ((w[1] - w[0]) as f64 - period_us).abs() / 1e3)
        .collect();
    let lost = stamps_us
        .windows(2)
        .map(|w| ((w[1].saturating_sub(w[0]) as f64 / period_us).round() as u64).saturating_sub(1))
        .sum();
    let s = Quantiles::of_ms(errors_ms)?;
    Some(ImuJitter {
        samples: arrivals_us.len() as u64,
        lost,
        p50_us: s.p50_ms * 1e3,
        p99_us: s.p99_ms * 1e3,
        max_us: s.max_ms * 1e3,
        duration_s: (arrivals_us.last()? - arrivals_us.first()?) as f64 / 1e6,
    })
}

/// Listens on `bus` for `span` after the first sample; returns the arrivals and stamps.
async fn listen(bus: u8, span: Duration) -> anyhow::Result<(Vec<u64>, Vec<u64>)> {
    let bus = AnyBus::open(&BusUri::Mcast {
        bus,
        iface: std::net::Ipv4Addr::LOCALHOST,
    })?;
    let mut rx = Reassembler::default();
    let start = Instant::now();
    let (mut arrivals, mut stamps) = (Vec::new(), Vec::new());
    let mut first: Option<Instant> = None;
    loop {
        let frame = tokio::time::timeout(Duration::from_secs(30), bus.recv())
            .await
            .context("no frame on the bus for 30 s: did the bench start?")??;
        let now = Instant::now();
        let RxOutcome::Complete(t) =
            rx.accept(&frame, now.duration_since(start).as_micros() as u64)
        else {
            continue;
        };
        let CanId::Message { type_id, .. } = t.can_id else {
            continue;
        };
        if let Ok(Some(AnyMessage::RawImu(imu))) = AnyMessage::decode(type_id, &t.payload) {
            let first = *first.get_or_insert(now);
            if now.duration_since(first) > span {
                return Ok((arrivals, stamps));
            }
            arrivals.push(now.duration_since(start).as_micros() as u64);
            stamps.push(imu.timestamp.usec);
        }
    }
}

/// Runs the bench and the vehicle in real time on mcast bus `bus` in `dir`, the IMU at
/// [`RATE_HZ`], and measures `span_s` of it (after a second of start-up). The simulated bus
/// is the ideal one: a classic 1 Mbit/s bus cannot carry a 1 kHz RawIMU (the bench refuses
/// it), and what is measured here is the bench's pacing, not the bus.
pub fn run(dir: &Path, span_s: f64, bus: u8) -> anyhow::Result<ImuJitter> {
    let config = dir.join("imu-1khz.toml");
    std::fs::write(
        &config,
        format!("[imu]\nrate_hz = {RATE_HZ:.1}\n[can_bus]\nideal = true\n"),
    )?;
    let can = format!("mcast:{bus}");
    let mut vehicle = super::command("vehicle", dir, "vehicle.log")?
        .args(["--can", &can, "--link", "off"])
        .spawn()
        .context("starting the vehicle")?;
    let mut bench = super::command("bench", dir, "bench.log")?
        .args(["run", "--mode", "real-time", "--link", "off", "--can", &can])
        .args(["--duration", &format!("{:.0}", span_s + 5.0)])
        .arg("--config")
        .arg(&config)
        .spawn()
        .context("starting the bench")?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let heard = runtime.block_on(async {
        tokio::time::sleep(Duration::from_secs(1)).await;
        listen(bus, Duration::from_secs_f64(span_s)).await
    });
    let _ = bench.kill();
    let _ = vehicle.kill();
    let _ = bench.wait();
    let _ = vehicle.wait();
    let (arrivals, stamps) = heard?;
    let samples: Vec<String> = arrivals
        .iter()
        .zip(&stamps)
        .map(|(a, s)| format!("{a},{s}"))
        .collect();
    std::fs::write(
        dir.join("imu-arrivals.csv"),
        format!("arrival_us,stamp_us\n{}\n", samples.join("\n")),
    )?;
    summarise(&arrivals, &stamps).context("no IMU sample heard")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_the_period_error_and_gaps_are_lost_samples() {
        let arrivals = [0, 1000, 2100, 2900, 5000];
        let stamps = [0, 1000, 2000, 3000, 5000];
        let j = summarise(&arrivals, &stamps).unwrap();
        assert_eq!((j.samples, j.lost), (5, 1));
        assert!((j.max_us - 1100.0).abs() < 1.0, "{j:?}");
        assert!((j.p50_us - 100.0).abs() < 1.0, "{j:?}");
    }
}
