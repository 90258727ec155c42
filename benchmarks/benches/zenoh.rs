//! The baseline of the link path: a bare zenoh put and subscribe round trip between two
//! sessions on loopback TCP (one listening, one connected, as the bench and a side are),
//! no emulation: a ping published by one, answered by the other's subscriber, received
//! back. A small message (telemetry-sized) and a camera frame's 76.8 kB.

use std::time::{Duration, Instant};

use benchmarks::iterations::Iterations;
use criterion::{Criterion, criterion_group, criterion_main};
use protocol::link::session::{DefaultRole, SessionArgs};

fn round_trip(c: &mut Criterion) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let endpoint = benchmarks::measure::free_endpoint().expect("an ephemeral port");
    let (pinger, _ponger) = runtime.block_on(async {
        let hub = SessionArgs {
            listen: vec![endpoint.clone()],
            ..SessionArgs::default()
        };
        let spoke = SessionArgs {
            connect: vec![endpoint.clone()],
            ..SessionArgs::default()
        };
        let ponger = zenoh::open(hub.to_config(DefaultRole::Hub).unwrap())
            .await
            .unwrap();
        let pinger = zenoh::open(spoke.to_config(DefaultRole::Spoke).unwrap())
            .await
            .unwrap();
        let pings = ponger.declare_subscriber("bench/ping").await.unwrap();
        let pong = ponger.declare_publisher("bench/pong").await.unwrap();
        tokio::spawn(async move {
            while let Ok(sample) = pings.recv_async().await {
                pong.put(sample.payload().clone()).await.unwrap();
            }
        });
        (pinger, ponger)
    });
    let (ping, pongs) = runtime.block_on(async {
        let ping = pinger.declare_publisher("bench/ping").await.unwrap();
        let pongs = pinger.declare_subscriber("bench/pong").await.unwrap();
        // Until the routes are up both ways.
        loop {
            ping.put(vec![0u8]).await.unwrap();
            if tokio::time::timeout(Duration::from_millis(100), pongs.recv_async())
                .await
                .is_ok()
            {
                break;
            }
        }
        while pongs.try_recv().ok().flatten().is_some() {}
        (ping, pongs)
    });
    let mut g = c.benchmark_group("zenoh");
    for (name, size) in [("round_trip_64B", 64), ("round_trip_76800B", 76_800)] {
        let payload = vec![0x5Au8; size];
        let mut iterations = Iterations::new(&format!("zenoh/{name}"));
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                runtime.block_on(async {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        let start = Instant::now();
                        ping.put(payload.clone()).await.unwrap();
                        let back = pongs.recv_async().await.unwrap();
                        total += iterations.record(start.elapsed());
                        assert_eq!(back.payload().len(), size);
                    }
                    total
                })
            })
        });
        iterations.write().expect("write the iterations");
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = round_trip
}
criterion_main!(benches);
