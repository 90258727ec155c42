//! DroneCAN v0 on the bench's bus: a RawIMU and an esc.RawCommand encoded into frames and
//! reassembled and decoded from them (frames/s), and frames sent and received over the
//! UDP multicast bus on loopback (frames/s, one datagram a frame).

use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use protocol::can::{CanBus, CanFrame, McastBus};
use protocol::dronecan::msg::{EscRawCommand, RawImu, Timestamp};
use protocol::dronecan::rx::{Reassembler, RxOutcome};
use protocol::dronecan::tx::Transmitter;
use protocol::dronecan::{AnyMessage, CanId, Message, NodeId, Priority};

fn imu(k: u64) -> RawImu {
    RawImu {
        timestamp: Timestamp { usec: 2000 * k },
        integration_interval: 0.002,
        rate_gyro_latest: [0.01, -0.02, 0.003],
        rate_gyro_integral: [2e-5, -4e-5, 6e-6],
        accelerometer_latest: [0.1, -0.2, -9.81],
        accelerometer_integral: [2e-4, -4e-4, -0.0196],
        covariance: Vec::new(),
    }
}

fn codec(c: &mut Criterion) {
    let mut tx = Transmitter::new(NodeId::new(100).unwrap());
    let imu_frames = tx.message(Priority::HIGH, &imu(1)).unwrap().len() as u64;
    let esc = EscRawCommand {
        cmd: vec![4000, 4100, 4200, 4300],
    };
    let esc_frames = tx.message(Priority::HIGH, &esc).unwrap().len() as u64;
    let mut g = c.benchmark_group("dronecan");
    g.throughput(Throughput::Elements(imu_frames));
    let mut k = 0;
    g.bench_function("encode_raw_imu", |b| {
        b.iter(|| {
            k += 1;
            tx.message(Priority::HIGH, &imu(k)).unwrap()
        })
    });
    let mut rx = Reassembler::default();
    let mut transfers: Vec<Vec<CanFrame>> = (0..32)
        .map(|k| tx.message(Priority::HIGH, &imu(k)).unwrap())
        .collect();
    let mut now_us = 0;
    g.bench_function("decode_raw_imu", |b| {
        b.iter(|| {
            transfers.rotate_left(1);
            now_us += 2000;
            let mut decoded = None;
            for frame in &transfers[0] {
                if let RxOutcome::Complete(t) = rx.accept(frame, now_us) {
                    let CanId::Message { type_id, .. } = t.can_id else {
                        panic!("a message")
                    };
                    decoded = AnyMessage::decode(type_id, &t.payload).unwrap();
                }
            }
            assert!(matches!(decoded, Some(AnyMessage::RawImu(_))));
        })
    });
    g.throughput(Throughput::Elements(esc_frames));
    g.bench_function("encode_esc_raw_command", |b| {
        b.iter(|| tx.message(Priority::HIGH, &esc).unwrap())
    });
    assert_eq!(RawImu::DEFAULT_ID, 1003);
    g.finish();
}

/// Frames a batch: sent one after the other, then received.
const BATCH: u64 = 64;

fn mcast(c: &mut Criterion) {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let bus = 250;
    let (a, b) = runtime.block_on(async {
        let open = || McastBus::open(bus, std::net::Ipv4Addr::LOCALHOST).expect("the mcast bus");
        (open(), open())
    });
    let frame = CanFrame::extended(0x1003_EB64, &[1, 2, 3, 4, 5, 6, 7, 0xC0]).unwrap();
    let mut lost = 0u64;
    let mut g = c.benchmark_group("mcast");
    g.throughput(Throughput::Elements(BATCH));
    g.bench_function("send_receive_loopback", |bencher| {
        bencher.iter_custom(|iters| {
            runtime.block_on(async {
                let start = Instant::now();
                for _ in 0..iters {
                    for _ in 0..BATCH {
                        a.send(&frame).await.unwrap();
                    }
                    for _ in 0..BATCH {
                        match tokio::time::timeout(Duration::from_millis(100), b.recv()).await {
                            Ok(received) => assert_eq!(received.unwrap(), frame),
                            Err(_) => lost += 1,
                        }
                    }
                }
                start.elapsed()
            })
        })
    });
    g.finish();
    assert_eq!(lost, 0, "datagrams lost on loopback");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = codec, mcast
}
criterion_main!(benches);
