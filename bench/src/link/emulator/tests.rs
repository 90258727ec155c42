//! The emulator's acceptance tests. Long runs print their figures (`--nocapture`).

use std::f64::consts::SQRT_2;

use protocol::link::CameraId;

use super::*;
use crate::link::{BurstConfig, DirectionConfig, Jitter, LatencySummary};

const MS: u64 = 1_000;

fn at_ms(ms: u64) -> SimTime {
    SimTime::from_micros(ms * MS)
}

fn downlink(d: DirectionConfig) -> LinkConfig {
    LinkConfig {
        downlink: d,
        ..LinkConfig::direct()
    }
}

fn emulator(config: LinkConfig, seed: u64) -> LinkEmulator {
    LinkEmulator::new(config, seed).unwrap()
}

/// Every message due by `now`, handed over (counted as delivered).
fn pop_due(link: &mut LinkEmulator, now: SimTime) -> Vec<Delivery> {
    let due = link.take_due(now, None);
    for delivery in &due {
        link.count_delivered(delivery);
    }
    due
}

fn scheduled(s: Submitted) -> SimTime {
    match s {
        Submitted::Scheduled { deliver_at } => deliver_at,
        Submitted::Dropped(cause) => panic!("dropped: {cause:?}"),
    }
}

/// The submission number carried in a payload.
fn index(d: &Delivery) -> u32 {
    u32::from_le_bytes([d.payload[0], d.payload[1], d.payload[2], d.payload[3]])
}

fn numbered(k: u32) -> Vec<u8> {
    k.to_le_bytes().to_vec()
}

fn telemetry(stats: &LinkStats) -> &TopicStats {
    &stats.downlink.topics["telemetry"]
}

/// Standard normal CDF, by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
fn phi(x: f64) -> f64 {
    let z = x.abs() / SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

/// The Kolmogorov–Smirnov distance between the sample and `cdf`.
fn ks_distance(sample: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let mut sorted = sample.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    sorted
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let f = cdf(x);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max)
}

/// 200 000 telemetry messages 1 ms apart through `d` (with `reorder`, so the ordering rule
/// does not bend the distribution): the delays, ms, and the emulator's summary.
fn delays(d: DirectionConfig) -> (Vec<f64>, LatencySummary) {
    let d = DirectionConfig { reorder: true, ..d };
    let mut link = emulator(downlink(d), 42);
    let delays_ms: Vec<f64> = (0..200_000)
        .map(|k| {
            let t = at_ms(k);
            let deliver_at = scheduled(link.submit(t, LinkTopic::Telemetry, vec![0; 8]));
            (deliver_at.as_micros() - t.as_micros()) as f64 / 1e3
        })
        .collect();
    let delivered = pop_due(&mut link, SimTime::from_micros(u64::MAX));
    assert_eq!(delivered.len(), delays_ms.len());
    let summary = telemetry(&link.stats()).latency.unwrap();
    (delays_ms, summary)
}

/// Checks the summary's mean, deviation, median and 99th percentile against the expected
/// values within 2 %, and its quantiles against the exact ones of the sample within 0.3 %.
fn check_summary(name: &str, sample: &[f64], s: &LatencySummary, expected: [f64; 4]) {
    let mut sorted = sample.to_vec();
    sorted.sort_by(f64::total_cmp);
    let exact = |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).max(1) - 1];
    let measured = [s.mean_ms, s.std_ms, s.p50_ms, s.p99_ms];
    println!("{name}: measured [mean, std, p50, p99] {measured:.4?} ms, expected {expected:.4?}");
    for (label, (m, e)) in ["mean", "std", "p50", "p99"]
        .iter()
        .zip(measured.iter().zip(expected))
    {
        assert!((m / e - 1.0).abs() < 0.02, "{name} {label}: {m} vs {e}");
    }
    assert!((s.p50_ms / exact(0.50) - 1.0).abs() < 3e-3);
    assert!((s.p99_ms / exact(0.99) - 1.0).abs() < 3e-3);
    assert_eq!(s.count, sample.len() as u64);
}

/// The KS distance must stay under 0.005 (≈ α = 0.1 % for 200 000 draws).
const KS_LIMIT: f64 = 0.005;

#[test]
fn without_impairment_delivers_immediately_and_in_order() {
    let mut link = emulator(LinkConfig::direct(), 1);
    let topics = [
        LinkTopic::Telemetry,
        LinkTopic::Command,
        LinkTopic::Camera(CameraId::Down),
        LinkTopic::Guidance,
        LinkTopic::Event,
    ];
    let mut k = 0;
    for t_ms in [0, 0, 3, 3, 3, 10] {
        for topic in topics {
            let t = at_ms(t_ms);
            assert_eq!(
                link.submit(t, topic, numbered(k)),
                Submitted::Scheduled { deliver_at: t }
            );
            k += 1;
        }
    }
    assert_eq!(link.next_delivery(None), Some(at_ms(0)));
    assert_eq!(pop_due(&mut link, at_ms(0)).len(), 10);
    let rest = pop_due(&mut link, at_ms(10));
    assert_eq!(rest.len(), 20);
    let order: Vec<u32> = rest.iter().map(index).collect();
    assert_eq!(order, (10..30).collect::<Vec<_>>());
    assert!(rest.iter().all(|d| d.deliver_at == d.t_sent));
    assert_eq!(rest[0].topic, LinkTopic::Telemetry);
    assert_eq!(link.next_delivery(None), None);
    assert!(pop_due(&mut link, at_ms(99)).is_empty());
    let s = telemetry(&link.stats()).clone();
    assert_eq!((s.sent, s.delivered, s.in_flight_messages), (6, 6, 0));
    assert_eq!(s.latency.unwrap().max_ms, 0.0);
}

#[test]
fn a_direction_kept_in_flight_is_neither_popped_nor_due() {
    let mut link = emulator(LinkConfig::direct(), 1);
    link.submit(at_ms(1), LinkTopic::Telemetry, numbered(0));
    link.submit(at_ms(2), LinkTopic::Guidance, numbered(1));
    let kept = Some(Direction::Downlink);
    assert_eq!(link.next_delivery(kept), Some(at_ms(2)));
    let due = link.take_due(at_ms(5), kept);
    assert_eq!(due.iter().map(index).collect::<Vec<_>>(), [1]);
    assert_eq!(link.next_delivery(kept), None);
    let s = telemetry(&link.stats()).clone();
    assert_eq!((s.sent, s.delivered, s.in_flight_messages), (1, 0, 1));
    assert_eq!(
        pop_due(&mut link, at_ms(5)).len(),
        1,
        "still there for another"
    );
}

#[test]
fn a_message_taken_counts_as_delivered_only_once_handed_over() {
    let mut link = emulator(LinkConfig::direct(), 1);
    link.submit(at_ms(1), LinkTopic::Telemetry, numbered(0));
    link.submit(at_ms(1), LinkTopic::Telemetry, numbered(1));
    let due = link.take_due(at_ms(1), None);
    assert_eq!(due.len(), 2);
    link.count_delivered(&due[0]);
    let s = telemetry(&link.stats()).clone();
    assert_eq!(
        (s.delivered, s.in_flight_messages),
        (1, 1),
        "the other never handed over"
    );
    assert_eq!(s.latency.unwrap().count, 1);
}

#[test]
fn fixed_latency_is_exact() {
    let config = LinkConfig {
        downlink: DirectionConfig {
            latency_ms: 12.5,
            ..Default::default()
        },
        uplink: DirectionConfig {
            latency_ms: 3.0,
            ..Default::default()
        },
    };
    let mut link = emulator(config, 1);
    for k in 0..100 {
        let t = SimTime::from_micros(k * 777);
        assert_eq!(
            scheduled(link.submit(t, LinkTopic::Event, vec![1; 100])),
            SimTime::from_micros(t.as_micros() + 12_500)
        );
        assert_eq!(
            scheduled(link.submit(t, LinkTopic::Command, vec![1; 100])),
            SimTime::from_micros(t.as_micros() + 3_000)
        );
    }
    assert!(
        pop_due(&mut link, at_ms(12))
            .iter()
            .all(|d| d.topic == LinkTopic::Command)
    );
    pop_due(&mut link, at_ms(1_000));
    let stats = link.stats();
    let event = stats.downlink.topics["event"].latency.unwrap();
    let command = stats.uplink.topics["command"].latency.unwrap();
    assert_eq!(
        (event.min_ms, event.max_ms, event.p50_ms),
        (12.5, 12.5, 12.5)
    );
    assert_eq!(
        (command.min_ms, command.max_ms, command.std_ms),
        (3.0, 3.0, 0.0)
    );
}

#[test]
fn normal_jitter_matches_its_distribution() {
    let (latency_ms, sigma_ms) = (50.0, 5.0);
    let (sample, s) = delays(DirectionConfig {
        latency_ms,
        jitter: Jitter::Normal { sigma_ms },
        ..Default::default()
    });
    let p99 = latency_ms + 2.326_348 * sigma_ms;
    check_summary(
        "normal",
        &sample,
        &s,
        [latency_ms, sigma_ms, latency_ms, p99],
    );
    let d = ks_distance(&sample, |x| phi((x - latency_ms) / sigma_ms));
    println!("normal: KS distance {d:.5}");
    assert!(d < KS_LIMIT, "KS {d}");
}

#[test]
fn normal_jitter_is_truncated_at_zero_delay() {
    let (latency_ms, sigma_ms) = (2.0, 5.0);
    let (sample, s) = delays(DirectionConfig {
        latency_ms,
        jitter: Jitter::Normal { sigma_ms },
        ..Default::default()
    });
    assert!(s.min_ms >= 0.0);
    let below = phi(-latency_ms / sigma_ms);
    let d = ks_distance(&sample, |x| {
        (phi((x - latency_ms) / sigma_ms) - below) / (1.0 - below)
    });
    println!("truncated normal: min {} ms, KS distance {d:.5}", s.min_ms);
    assert!(d < KS_LIMIT, "KS {d}");
}

#[test]
fn lognormal_jitter_matches_its_distribution() {
    let (latency_ms, median_ms, sigma) = (20.0, 10.0, 0.5);
    let (sample, s) = delays(DirectionConfig {
        latency_ms,
        jitter: Jitter::LogNormal { median_ms, sigma },
        ..Default::default()
    });
    let tail_mean = median_ms * (sigma * sigma / 2.0).exp();
    let std = tail_mean * ((sigma * sigma).exp() - 1.0).sqrt();
    let p99 = latency_ms + median_ms * (2.326_348 * sigma).exp();
    check_summary(
        "lognormal",
        &sample,
        &s,
        [latency_ms + tail_mean, std, latency_ms + median_ms, p99],
    );
    let d = ks_distance(&sample, |x| {
        if x <= latency_ms {
            0.0
        } else {
            phi(((x - latency_ms) / median_ms).ln() / sigma)
        }
    });
    println!("lognormal: KS distance {d:.5}");
    assert!(d < KS_LIMIT, "KS {d}");
}

#[test]
fn pareto_jitter_matches_its_distribution() {
    let (latency_ms, scale_ms, shape) = (5.0, 10.0, 3.0);
    let (sample, s) = delays(DirectionConfig {
        latency_ms,
        jitter: Jitter::Pareto { scale_ms, shape },
        ..Default::default()
    });
    let median = latency_ms + scale_ms * (2f64.powf(1.0 / shape) - 1.0);
    let mean = latency_ms + scale_ms / (shape - 1.0);
    let p99 = latency_ms + scale_ms * (100f64.powf(1.0 / shape) - 1.0);
    println!(
        "pareto: measured [mean, p50, p99] [{:.4}, {:.4}, {:.4}] ms, expected [{mean:.4}, {median:.4}, {p99:.4}]",
        s.mean_ms, s.p50_ms, s.p99_ms
    );
    assert!((s.mean_ms / mean - 1.0).abs() < 0.02);
    assert!((s.p50_ms / median - 1.0).abs() < 0.02);
    assert!((s.p99_ms / p99 - 1.0).abs() < 0.02);
    assert!(s.min_ms >= latency_ms);
    let d = ks_distance(&sample, |x| {
        1.0 - (1.0 + (x - latency_ms).max(0.0) / scale_ms).powf(-shape)
    });
    println!("pareto: KS distance {d:.5}");
    assert!(d < KS_LIMIT, "KS {d}");
}

/// Submits `n` telemetry messages 1 ms apart; the drop causes, `None` for the kept ones.
fn drops(config: DirectionConfig, n: u64, seed: u64) -> (Vec<Option<DropCause>>, LinkStats) {
    let mut link = emulator(downlink(config), seed);
    let outcomes = (0..n)
        .map(
            |k| match link.submit(at_ms(k), LinkTopic::Telemetry, vec![0; 4]) {
                Submitted::Scheduled { .. } => None,
                Submitted::Dropped(cause) => Some(cause),
            },
        )
        .collect();
    (outcomes, link.stats())
}

#[test]
fn independent_loss_rate() {
    let n = 200_000;
    let (outcomes, stats) = drops(
        DirectionConfig {
            loss: 0.1,
            ..Default::default()
        },
        n,
        3,
    );
    let lost = outcomes.iter().filter(|o| o.is_some()).count();
    assert!(outcomes.iter().flatten().all(|c| *c == DropCause::Loss));
    let rate = lost as f64 / n as f64;
    println!("independent loss: {:.3} % (expected 10 %)", rate * 100.0);
    assert!((rate - 0.1).abs() < 0.005, "{rate}");
    let t = telemetry(&stats);
    assert_eq!(t.dropped.loss, lost as u64);
    assert_eq!(t.dropped.total(), lost as u64);
    assert_eq!(t.sent, n);
    assert_eq!(t.in_flight_messages, n - lost as u64);
}

/// Lengths of the runs of consecutive burst drops.
fn burst_runs(outcomes: &[Option<DropCause>]) -> Vec<usize> {
    let mut runs = Vec::new();
    let mut run = 0;
    for o in outcomes {
        if *o == Some(DropCause::Burst) {
            run += 1;
        } else if run > 0 {
            runs.push(run);
            run = 0;
        }
    }
    runs
}

#[test]
fn gilbert_elliott_long_run_loss_is_the_stationary_value() {
    let burst = BurstConfig {
        p_good_to_bad: 0.02,
        p_bad_to_good: 0.2,
        loss_in_bad: 0.7,
        loss_in_good: 0.01,
    };
    let expected = 0.02 / (0.02 + 0.2) * 0.7 + 0.2 / (0.02 + 0.2) * 0.01;
    assert!((burst.stationary_loss() - expected).abs() < 1e-12);
    let n = 500_000;
    let (outcomes, stats) = drops(
        DirectionConfig {
            burst: Some(burst),
            ..Default::default()
        },
        n,
        4,
    );
    let lost = outcomes.iter().flatten().count();
    let rate = lost as f64 / n as f64;
    println!(
        "Gilbert–Elliott: loss {:.3} % (stationary {:.3} %)",
        rate * 100.0,
        expected * 100.0
    );
    assert!((rate / expected - 1.0).abs() < 0.05, "{rate} vs {expected}");
    assert_eq!(telemetry(&stats).dropped.burst, lost as u64);
}

#[test]
fn gilbert_elliott_bursts_last_one_over_p_bad_to_good() {
    let burst = BurstConfig {
        p_good_to_bad: 0.01,
        p_bad_to_good: 0.1,
        ..BurstConfig::default()
    };
    let n = 500_000;
    let (outcomes, _) = drops(
        DirectionConfig {
            burst: Some(burst),
            ..Default::default()
        },
        n,
        5,
    );
    let runs = burst_runs(&outcomes);
    let mean = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
    let rate = outcomes.iter().flatten().count() as f64 / n as f64;
    println!(
        "Gilbert–Elliott: {} bursts, mean length {mean:.3} (expected 10), loss {:.3} % (expected {:.3} %)",
        runs.len(),
        rate * 100.0,
        burst.stationary_loss() * 100.0
    );
    assert!((mean / 10.0 - 1.0).abs() < 0.05, "{mean}");
    assert!(
        (rate / burst.stationary_loss() - 1.0).abs() < 0.05,
        "{rate}"
    );
}

#[test]
fn burst_and_independent_loss_combine() {
    let (outcomes, stats) = drops(
        DirectionConfig {
            loss: 0.1,
            burst: Some(BurstConfig {
                p_good_to_bad: 0.05,
                p_bad_to_good: 0.05,
                ..BurstConfig::default()
            }),
            ..Default::default()
        },
        200_000,
        6,
    );
    let rate = outcomes.iter().flatten().count() as f64 / outcomes.len() as f64;
    // Half the time Bad (all lost), the rest lost at 10 %.
    assert!((rate - 0.55).abs() < 0.03, "{rate}");
    let t = telemetry(&stats);
    assert!(t.dropped.loss > 0 && t.dropped.burst > t.dropped.loss);
}

fn bandwidth_10k(queue_limit_bytes: u64) -> LinkEmulator {
    emulator(
        downlink(DirectionConfig {
            bandwidth_bytes_s: 100_000.0,
            queue_limit_bytes,
            ..Default::default()
        }),
        1,
    )
}

#[test]
fn bandwidth_spaces_messages_by_their_air_time() {
    let mut link = bandwidth_10k(0);
    let times: Vec<SimTime> = (0..100)
        .map(|k| {
            scheduled(link.submit(
                SimTime::ZERO,
                LinkTopic::Camera(CameraId::Front),
                numbered(k).repeat(2_500),
            ))
        })
        .collect();
    for (k, t) in times.iter().enumerate() {
        assert_eq!(*t, at_ms(100 * (k as u64 + 1)));
    }
    let stats = link.stats();
    assert_eq!(
        (stats.downlink.queued_messages, stats.downlink.queued_bytes),
        (100, 1_000_000)
    );
    assert_eq!(pop_due(&mut link, at_ms(5_000)).len(), 50);
    let stats = link.stats();
    assert_eq!(
        (stats.downlink.queued_messages, stats.downlink.queued_bytes),
        (50, 500_000)
    );
    let front = &stats.downlink.topics["camera/front"];
    assert_eq!(
        (front.in_flight_messages, front.in_flight_bytes),
        (50, 500_000)
    );
    // The channel is busy until 10 s: a message sent at 2 s waits for it.
    let late = link.submit(at_ms(2_000), LinkTopic::Telemetry, vec![0; 1_000]);
    assert_eq!(
        late,
        Submitted::Scheduled {
            deliver_at: at_ms(10_010)
        }
    );
    // An idle channel sends at once.
    let idle = link.submit(at_ms(20_000), LinkTopic::Telemetry, vec![0; 1_000]);
    assert_eq!(
        idle,
        Submitted::Scheduled {
            deliver_at: at_ms(20_010)
        }
    );
    // The uplink is not limited.
    let up = link.submit(at_ms(1), LinkTopic::Command, vec![0; 100_000]);
    assert_eq!(
        up,
        Submitted::Scheduled {
            deliver_at: at_ms(1)
        }
    );
}

#[test]
fn queue_limit_drops_the_overflow() {
    let mut link = bandwidth_10k(50_000);
    let outcomes: Vec<Submitted> = (0..100)
        .map(|_| link.submit(SimTime::ZERO, LinkTopic::Telemetry, vec![0; 10_000]))
        .collect();
    for (k, o) in outcomes.iter().enumerate() {
        if k < 5 {
            assert_eq!(
                *o,
                Submitted::Scheduled {
                    deliver_at: at_ms(100 * (k as u64 + 1))
                }
            );
        } else {
            assert_eq!(*o, Submitted::Dropped(DropCause::QueueFull));
        }
    }
    // At 0.25 s two messages have left: 30 kB queued, room for two more.
    let t = at_ms(250);
    let later: Vec<Submitted> = (0..3)
        .map(|_| link.submit(t, LinkTopic::Telemetry, vec![0; 10_000]))
        .collect();
    assert_eq!(
        later[0],
        Submitted::Scheduled {
            deliver_at: at_ms(600)
        }
    );
    assert_eq!(
        later[1],
        Submitted::Scheduled {
            deliver_at: at_ms(700)
        }
    );
    assert_eq!(later[2], Submitted::Dropped(DropCause::QueueFull));
    // A message larger than the whole queue never fits.
    let huge = link.submit(at_ms(10_000), LinkTopic::Telemetry, vec![0; 50_001]);
    assert_eq!(huge, Submitted::Dropped(DropCause::QueueFull));
    let t = telemetry(&link.stats()).clone();
    assert_eq!(
        (t.sent, t.dropped.queue_full, t.in_flight_messages),
        (104, 97, 7)
    );
}

/// 10 000 messages 1 ms apart with 100 ± 50 ms of delay: the delivered order.
fn jittered_order(reorder: bool) -> Vec<Delivery> {
    let mut link = emulator(
        downlink(DirectionConfig {
            latency_ms: 100.0,
            jitter: Jitter::Normal { sigma_ms: 50.0 },
            reorder,
            ..Default::default()
        }),
        9,
    );
    for k in 0..10_000 {
        link.submit(at_ms(u64::from(k)), LinkTopic::Telemetry, numbered(k));
    }
    pop_due(&mut link, SimTime::from_micros(u64::MAX))
}

#[test]
fn without_reorder_nothing_overtakes_even_with_large_jitter() {
    let delivered = jittered_order(false);
    assert_eq!(delivered.len(), 10_000);
    let order: Vec<u32> = delivered.iter().map(index).collect();
    assert_eq!(order, (0..10_000).collect::<Vec<_>>());
    assert!(
        delivered
            .windows(2)
            .all(|w| w[0].deliver_at <= w[1].deliver_at)
    );
}

#[test]
fn with_reorder_messages_overtake() {
    let delivered = jittered_order(true);
    assert_eq!(delivered.len(), 10_000);
    let mut highest = 0;
    let overtaken = delivered
        .iter()
        .filter(|d| {
            let k = index(d);
            highest = highest.max(k);
            k < highest
        })
        .count();
    println!("reorder: {overtaken} of 10000 messages arrive after a later one");
    assert!(overtaken > 5_000, "{overtaken}");
    assert!(
        delivered
            .windows(2)
            .all(|w| w[0].deliver_at <= w[1].deliver_at)
    );
}

fn impaired() -> LinkConfig {
    let d = DirectionConfig {
        latency_ms: 30.0,
        jitter: Jitter::LogNormal {
            median_ms: 5.0,
            sigma: 0.8,
        },
        loss: 0.05,
        burst: Some(BurstConfig {
            p_good_to_bad: 0.02,
            p_bad_to_good: 0.3,
            ..BurstConfig::default()
        }),
        bandwidth_bytes_s: 200_000.0,
        queue_limit_bytes: 20_000,
        reorder: false,
    };
    LinkConfig {
        downlink: d,
        uplink: DirectionConfig {
            reorder: true,
            bandwidth_bytes_s: 0.0,
            ..d
        },
    }
}

/// A mixed run over both directions: every outcome and every delivery.
fn run(config: LinkConfig, seed: u64) -> (Vec<Submitted>, Vec<Delivery>) {
    let mut link = emulator(config, seed);
    let mut outcomes = Vec::new();
    let mut delivered = Vec::new();
    for k in 0..5_000u32 {
        let t = at_ms(u64::from(k) * 2);
        let topic = LinkTopic::ALL[k as usize % LinkTopic::ALL.len()];
        let bytes = 200 + (k as usize * 37) % 3_000;
        outcomes.push(link.submit(t, topic, numbered(k).repeat(bytes / 4)));
        delivered.extend(pop_due(&mut link, t));
    }
    delivered.extend(pop_due(&mut link, SimTime::from_micros(u64::MAX)));
    (outcomes, delivered)
}

#[test]
fn same_seed_same_run_different_seed_different() {
    let (outcomes, delivered) = run(impaired(), 7);
    assert!(delivered.len() > 3_000);
    assert_eq!(run(impaired(), 7), (outcomes.clone(), delivered.clone()));
    let (other_outcomes, other_delivered) = run(impaired(), 8);
    assert_ne!(other_outcomes, outcomes);
    assert_ne!(other_delivered, delivered);
}

/// The downlink's outcomes in `run`.
fn downlink_outcomes(config: LinkConfig) -> Vec<Submitted> {
    let (outcomes, _) = run(config, 7);
    outcomes
        .into_iter()
        .enumerate()
        .filter(|(k, _)| {
            Direction::of(LinkTopic::ALL[k % LinkTopic::ALL.len()]) == Direction::Downlink
        })
        .map(|(_, o)| o)
        .collect()
}

#[test]
fn directions_draw_from_their_own_streams() {
    let base = impaired();
    let changed = LinkConfig {
        uplink: DirectionConfig {
            loss: 0.5,
            jitter: Jitter::Pareto {
                scale_ms: 3.0,
                shape: 1.5,
            },
            ..base.uplink
        },
        ..base
    };
    assert_eq!(downlink_outcomes(base), downlink_outcomes(changed));
    assert_ne!(run(base, 7).0, run(changed, 7).0);
}

#[test]
fn loss_does_not_shift_the_delay_draws() {
    let jittered = DirectionConfig {
        latency_ms: 10.0,
        jitter: Jitter::Normal { sigma_ms: 3.0 },
        reorder: true,
        ..Default::default()
    };
    let lossy = DirectionConfig {
        loss: 0.3,
        ..jittered
    };
    let mut a = emulator(downlink(jittered), 11);
    let mut b = emulator(downlink(lossy), 11);
    let mut kept = 0;
    for k in 0..1_000 {
        let t = at_ms(k);
        let in_a = scheduled(a.submit(t, LinkTopic::Event, vec![0; 10]));
        if let Submitted::Scheduled { deliver_at } = b.submit(t, LinkTopic::Event, vec![0; 10]) {
            kept += 1;
            assert_eq!(deliver_at, in_a);
        }
    }
    assert!((600..800).contains(&kept), "{kept}");
}

#[test]
fn set_config_applies_to_later_messages_only() {
    let fixed = |latency_ms| {
        downlink(DirectionConfig {
            latency_ms,
            ..Default::default()
        })
    };
    let mut link = emulator(fixed(10.0), 1);
    let first = scheduled(link.submit(at_ms(0), LinkTopic::Telemetry, numbered(0)));
    assert_eq!(first, at_ms(10));
    link.set_config(fixed(100.0)).unwrap();
    assert_eq!(link.config().downlink.latency_ms, 100.0);
    let second = scheduled(link.submit(at_ms(1), LinkTopic::Telemetry, numbered(1)));
    assert_eq!(second, at_ms(101));
    // Back to 10 ms: without reorder the next one waits for the one before.
    link.set_config(fixed(10.0)).unwrap();
    let third = scheduled(link.submit(at_ms(2), LinkTopic::Telemetry, numbered(2)));
    assert_eq!(third, at_ms(101));
    let fourth = scheduled(link.submit(at_ms(200), LinkTopic::Telemetry, numbered(3)));
    assert_eq!(fourth, at_ms(210));
    let due = pop_due(&mut link, at_ms(101));
    let got: Vec<(u32, SimTime)> = due.iter().map(|d| (index(d), d.deliver_at)).collect();
    assert_eq!(got, vec![(0, at_ms(10)), (1, at_ms(101)), (2, at_ms(101))]);
    // A bad configuration is refused and the old one stays.
    let bad = fixed(-5.0);
    assert!(link.set_config(bad).is_err());
    assert_eq!(link.config().downlink.latency_ms, 10.0);
}

#[test]
fn earlier_submissions_are_clamped_and_counted() {
    let mut link = emulator(
        LinkConfig {
            downlink: DirectionConfig {
                latency_ms: 1.0,
                ..Default::default()
            },
            ..LinkConfig::direct()
        },
        1,
    );
    link.submit(at_ms(10), LinkTopic::Telemetry, vec![1]);
    let back = link.submit(at_ms(5), LinkTopic::Event, vec![2]);
    assert_eq!(
        back,
        Submitted::Scheduled {
            deliver_at: at_ms(11)
        }
    );
    // The uplink keeps its own order.
    assert_eq!(
        link.submit(at_ms(3), LinkTopic::Command, vec![3]),
        Submitted::Scheduled {
            deliver_at: at_ms(3)
        }
    );
    let due = pop_due(&mut link, at_ms(20));
    assert_eq!(due[2].t_sent, at_ms(10));
    let stats = link.stats();
    assert_eq!(stats.downlink.out_of_order_submissions, 1);
    assert_eq!(stats.uplink.out_of_order_submissions, 0);
}

#[test]
fn bad_configs_are_refused_naming_the_field() {
    let cases = [
        (
            DirectionConfig {
                latency_ms: -1.0,
                ..Default::default()
            },
            "downlink.latency_ms",
        ),
        (
            DirectionConfig {
                loss: 1.5,
                ..Default::default()
            },
            "downlink.loss",
        ),
        (
            DirectionConfig {
                jitter: Jitter::LogNormal {
                    median_ms: 1.0,
                    sigma: f64::NAN,
                },
                ..Default::default()
            },
            "downlink.jitter.sigma",
        ),
    ];
    for (d, field) in cases {
        let message = LinkEmulator::new(downlink(d), 0).unwrap_err().to_string();
        assert!(
            message.starts_with(&format!("{field} must be")),
            "{message}"
        );
    }
}

#[test]
fn stats_serialise_per_direction_and_topic() {
    let mut link = emulator(impaired(), 3);
    link.submit(at_ms(0), LinkTopic::Telemetry, vec![0; 10]);
    let json = serde_json::to_value(link.stats()).unwrap();
    for (name, direction) in [
        ("downlink", Direction::Downlink),
        ("uplink", Direction::Uplink),
    ] {
        let keys: Vec<&String> = json[name]["topics"].as_object().unwrap().keys().collect();
        let mut expected: Vec<String> = direction.topics().map(LinkTopic::suffix).collect();
        expected.sort();
        assert_eq!(keys, expected.iter().collect::<Vec<_>>());
    }
    let downlink_topics = json["downlink"]["topics"].as_object().unwrap();
    assert!(
        downlink_topics.contains_key("camera/front") && downlink_topics.contains_key("telemetry")
    );
    assert!(json["uplink"]["topics"].get("command").is_some());
    assert_eq!(json["downlink"]["topics"]["telemetry"]["sent"], 1);
    assert!(json["downlink"]["topics"]["telemetry"]["latency"].is_null());
    assert_eq!(
        json["downlink"]["topics"]["event"]["dropped"]["queue_full"],
        0
    );
    pop_due(&mut link, at_ms(10_000));
    let json = serde_json::to_value(link.stats()).unwrap();
    let t = &json["downlink"]["topics"]["telemetry"];
    if t["delivered"] == 1 {
        assert_eq!(t["latency"]["count"], 1);
    }
}
