//! The zenoh side of the link: sessions from [`SessionArgs`], the documented keys and
//! encodings, large camera frames under the chosen QoS, and a Python eclipse-zenoh client
//! that knows only the documented schema.

mod common;

use std::time::Duration;

use protocol::SimTime;
use protocol::link::codec::{decode_json, encode_json};
use protocol::link::gcs_to_vehicle::{Command, OperatorCommand};
use protocol::link::qos::declare_publisher;
use protocol::link::session::{DefaultRole, close_bounded};
use protocol::link::vehicle_to_gcs::{Failsafe, FlightMode, LoopStats, Telemetry};
use protocol::link::{CameraFrame, CameraId, Intrinsics, Keys, LinkMode, LinkTopic, SessionArgs};
use tokio::time::timeout;

fn free_endpoint() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    format!("tcp/127.0.0.1:{}", listener.local_addr().unwrap().port())
}

fn hub_args(endpoint: &str) -> SessionArgs {
    SessionArgs {
        listen: vec![endpoint.into()],
        ..Default::default()
    }
}

fn spoke_args(endpoint: &str) -> SessionArgs {
    SessionArgs {
        connect: vec![endpoint.into()],
        ..Default::default()
    }
}

fn frame(seq: u32) -> CameraFrame {
    CameraFrame {
        camera: CameraId::Down,
        seq,
        capture: SimTime::from_micros(u64::from(seq) * 33_333),
        width: 320,
        height: 240,
        intrinsics: Intrinsics {
            fx_px: 160.0,
            fy_px: 160.0,
            cx_px: 159.5,
            cy_px: 119.5,
        },
        pixels: (0..320 * 240)
            .map(|i| ((i * 7 + seq as usize) % 256) as u8)
            .collect(),
    }
}

fn telemetry(seq: u64) -> Telemetry {
    Telemetry {
        t_us: SimTime::from_micros(seq * 20_000),
        seq,
        attitude_rad: [0.0; 3],
        body_rates_rad_s: [0.0; 3],
        altitude_m: 1.0,
        vertical_speed_m_s: 0.0,
        mode: FlightMode::Hovering,
        armed: true,
        failsafe: Failsafe::None,
        last_command: None,
        loop_stats: LoopStats::default(),
    }
}

type Subscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Subscribes where the receiver of `topic` listens without an emulator.
async fn subscribe(session: &zenoh::Session, keys: &Keys, topic: LinkTopic) -> Subscriber {
    session
        .declare_subscriber(keys.receive(topic, LinkMode::Direct))
        .await
        .unwrap()
}

/// A publisher of `topic` with its QoS.
async fn publisher(
    session: &zenoh::Session,
    keys: &Keys,
    topic: LinkTopic,
) -> zenoh::pubsub::Publisher<'static> {
    declare_publisher(session, keys.tx(topic), topic.qos())
        .await
        .unwrap()
}

/// A vehicle session listening on `endpoint` and a ground station session connected to it.
async fn connected_pair(endpoint: &str) -> (zenoh::Session, zenoh::Session) {
    let vehicle = hub_args(endpoint).open(DefaultRole::Hub).await.unwrap();
    let gcs = spoke_args(endpoint).open(DefaultRole::Spoke).await.unwrap();
    (vehicle, gcs)
}

/// Waits until a subscriber on the other session sees what `publish` keeps sending.
async fn settle() {
    tokio::time::sleep(Duration::from_millis(500)).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_burst_of_large_frames_arrives_whole_and_in_order() {
    let endpoint = free_endpoint();
    let (vehicle, gcs) = connected_pair(&endpoint).await;
    let keys = Keys::new("burst").unwrap();
    let topic = LinkTopic::Camera(CameraId::Down);
    let subscriber = subscribe(&gcs, &keys, topic).await;
    let frames_pub = publisher(&vehicle, &keys, topic).await;
    settle().await;

    const FRAMES: u32 = 60;
    for seq in 0..FRAMES {
        frames_pub.put(frame(seq).encode()).await.unwrap();
    }
    for seq in 0..FRAMES {
        let sample = timeout(Duration::from_secs(10), subscriber.recv_async())
            .await
            .expect("a frame was lost")
            .unwrap();
        assert_eq!(sample.key_expr().as_str(), keys.tx(topic));
        let got = CameraFrame::decode(&sample.payload().to_bytes()).unwrap();
        assert_eq!(got, frame(seq));
    }
    close_bounded(gcs).await;
    close_bounded(vehicle).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn telemetry_and_commands_round_trip_between_sessions() {
    let endpoint = free_endpoint();
    let (vehicle, gcs) = connected_pair(&endpoint).await;
    let keys = Keys::new("uav1").unwrap();

    let telemetry_sub = subscribe(&gcs, &keys, LinkTopic::Telemetry).await;
    let command_sub = subscribe(&vehicle, &keys, LinkTopic::Command).await;
    let telemetry_pub = publisher(&vehicle, &keys, LinkTopic::Telemetry).await;
    let command_pub = publisher(&gcs, &keys, LinkTopic::Command).await;
    settle().await;

    telemetry_pub
        .put(encode_json(&telemetry(5)).unwrap())
        .await
        .unwrap();
    let command = OperatorCommand {
        seq: 9,
        t_us: SimTime::from_micros(100),
        command: Command::TakeOff { altitude_m: 1.0 },
    };
    command_pub
        .put(encode_json(&command).unwrap())
        .await
        .unwrap();

    let sample = timeout(Duration::from_secs(5), telemetry_sub.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        decode_json::<Telemetry>(&sample.payload().to_bytes()).unwrap(),
        telemetry(5)
    );
    let sample = timeout(Duration::from_secs(5), command_sub.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        decode_json::<OperatorCommand>(&sample.payload().to_bytes()).unwrap(),
        command
    );

    // A malformed payload on the same key is an error, not a panic.
    command_pub.put(b"{\"seq\": \"x\"}".to_vec()).await.unwrap();
    let sample = timeout(Duration::from_secs(5), command_sub.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert!(decode_json::<OperatorCommand>(&sample.payload().to_bytes()).is_err());
    close_bounded(gcs).await;
    close_bounded(vehicle).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_python_client_decodes_telemetry_and_frames_and_sends_commands() {
    let endpoint = free_endpoint();
    let vehicle = hub_args(&endpoint).open(DefaultRole::Hub).await.unwrap();
    let keys = Keys::new("py1").unwrap();
    let command_sub = subscribe(&vehicle, &keys, LinkTopic::Command).await;
    let telemetry_pub = publisher(&vehicle, &keys, LinkTopic::Telemetry).await;
    let camera = LinkTopic::Camera(CameraId::Down);
    let camera_pub = publisher(&vehicle, &keys, camera).await;

    let (mut client, reader) =
        common::spawn_oracle("zenoh_client.py", &[endpoint.as_str(), "py1", "4"]);

    // The client's command proves it is connected; then send it telemetry and frames.
    let sample = timeout(Duration::from_secs(10), command_sub.recv_async())
        .await
        .unwrap()
        .unwrap();
    let command: OperatorCommand = decode_json(&sample.payload().to_bytes()).unwrap();
    assert_eq!((command.seq, command.command), (1, Command::Start));
    tokio::time::sleep(Duration::from_millis(300)).await;
    for seq in 0..5u32 {
        telemetry_pub
            .put(encode_json(&telemetry(u64::from(seq))).unwrap())
            .await
            .unwrap();
        camera_pub.put(frame(seq).encode()).await.unwrap();
    }
    let lines = reader.join().unwrap();
    assert!(client.wait().unwrap().success());

    let telemetry_seen: Vec<_> = lines.iter().filter_map(|l| l.get("telemetry")).collect();
    assert_eq!(telemetry_seen.len(), 5, "{lines:?}");
    assert_eq!(telemetry_seen[3]["t_us"], 60_000);
    assert_eq!(telemetry_seen[3]["mode"], "hovering");
    let frames_seen: Vec<_> = lines.iter().filter_map(|l| l.get("frame")).collect();
    assert_eq!(frames_seen.len(), 5, "{lines:?}");
    for (seq, f) in frames_seen.iter().enumerate() {
        let expected = frame(seq as u32);
        let checksum: u64 = expected.pixels.iter().map(|&p| u64::from(p)).sum::<u64>() % 65521;
        assert_eq!(f["magic"], "TFCF");
        assert_eq!(
            (f["version"].as_u64(), f["camera"].as_u64()),
            (Some(1), Some(1))
        );
        assert_eq!(f["seq"].as_u64(), Some(seq as u64));
        assert_eq!(f["capture_us"].as_u64(), Some(expected.capture.as_micros()));
        assert_eq!(
            (f["width"].as_u64(), f["height"].as_u64()),
            (Some(320), Some(240))
        );
        assert_eq!(f["fx"].as_f64(), Some(160.0));
        assert_eq!(f["pixels"].as_u64(), Some(76_800));
        assert_eq!(f["checksum"].as_u64(), Some(checksum));
    }
    close_bounded(vehicle).await;
}
