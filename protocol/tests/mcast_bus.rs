//! The UDP multicast bus: two handles in one process, two of our processes, and our node
//! against pydronecan's own `mcast:` driver. Each test has its own bus number.

mod common;

use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::process::{Command, Stdio};
use std::time::Duration;

use protocol::can::{CanBus, CanFrame, McastBus, encode_datagram};
use protocol::dronecan::msg::{EscRawCommand, EscStatus, NodeStatus};
use protocol::dronecan::{AnyMessage, CanNode, NodeId, NodeIdentity, Priority};
use tokio::time::timeout;

const WAIT: Duration = Duration::from_secs(5);

fn open(bus: u8) -> McastBus {
    McastBus::open(bus, Ipv4Addr::LOCALHOST).expect("open mcast bus")
}

#[tokio::test(flavor = "multi_thread")]
async fn two_handles_in_one_process_exchange_frames_and_never_hear_themselves() {
    let a = open(201);
    let b = open(201);
    let frames: Vec<CanFrame> = (0..20u8)
        .map(|i| CanFrame::extended(0x1000_0000 | u32::from(i), &[i; 5]).unwrap())
        .collect();
    for f in &frames {
        a.send(f).await.unwrap();
    }
    for f in &frames {
        assert_eq!(timeout(WAIT, b.recv()).await.unwrap().unwrap(), *f);
    }
    // A sent everything and heard none of it.
    assert!(timeout(Duration::from_millis(300), a.recv()).await.is_err());
    b.send(&frames[0]).await.unwrap();
    assert_eq!(timeout(WAIT, a.recv()).await.unwrap().unwrap(), frames[0]);
    assert_eq!(a.stats().sent, 20);
    assert_eq!(b.stats().received, 20);
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_datagrams_are_counted_and_skipped() {
    let rx = open(202);
    let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
    raw.set_multicast_ttl_v4(0).unwrap();
    let group = SocketAddrV4::new(Ipv4Addr::new(239, 65, 82, 202), 57732);
    let good = encode_datagram(&CanFrame::extended(42, &[1, 2, 3]).unwrap());
    let mut bad_crc = good.clone();
    bad_crc[11] ^= 0x55;
    let mut bad_magic = good.clone();
    bad_magic[1] = 0;
    for datagram in [&good[..5], &bad_crc[..], &bad_magic[..], &good[..]] {
        raw.send_to(datagram, group).unwrap();
    }
    let frame = timeout(WAIT, rx.recv()).await.unwrap().unwrap();
    assert_eq!(frame.data(), &[1, 2, 3]);
    let stats = rx.stats();
    assert_eq!((stats.truncated, stats.bad_crc, stats.bad_magic), (1, 1, 1));
    assert_eq!(stats.received, 1);
}

#[test]
fn two_of_our_processes_talk_over_the_bus() {
    let exe = env!("CARGO_BIN_EXE_tauflow-can");
    let monitor = Command::new(exe)
        .args([
            "monitor",
            "mcast:203",
            "--count",
            "5",
            "--duration",
            "10",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let message =
        r#"{"type":"uavcan.equipment.esc.RawCommand","fields":{"cmd":[100,-200,8191,-8192]}}"#;
    let status = Command::new(exe)
        .args([
            "publish",
            "mcast:203",
            "--node-id",
            "33",
            "--rate-hz",
            "20",
            "--count",
            "8",
        ])
        .args(["--message", message])
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let output = monitor.wait_with_output().unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let commands: Vec<_> = lines
        .iter()
        .filter(|l| l["type"] == "uavcan.equipment.esc.RawCommand")
        .collect();
    assert!(commands.len() >= 4, "{lines:?}");
    for c in &commands {
        assert_eq!(c["source"], 33);
        assert_eq!(
            c["fields"]["cmd"],
            serde_json::json!([100, -200, 8191, -8192])
        );
    }
    // Transfer IDs count up from the first one heard.
    let first = commands[0]["transfer_id"].as_u64().unwrap();
    for (i, c) in commands.iter().enumerate() {
        assert_eq!(c["transfer_id"].as_u64().unwrap(), (first + i as u64) % 32);
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn our_node_and_a_pydronecan_node_understand_each_other() {
    let (mut peer, reader) = common::spawn_oracle("mcast_peer.py", &["204", "99", "4"]);

    let node_id = NodeId::new(12).unwrap();
    let identity = NodeIdentity::tauflow("mcast-test", "0.4.2", node_id);
    let unique_id = identity.hardware_version.unique_id;
    let mut node = CanNode::new(open(204), node_id, identity);
    node.publish_status(&NodeStatus {
        uptime_sec: 77,
        ..Default::default()
    })
    .await
    .unwrap();
    let command = EscRawCommand {
        cmd: vec![1000, 2000, 3000, 4000],
    };
    let mut statuses: Vec<EscStatus> = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(3);
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    while tokio::time::Instant::now() < deadline {
        tokio::select! {
            _ = tick.tick() => node.publish(Priority::HIGH, &command).await.unwrap(),
            received = node.receive() => {
                let received = received.unwrap();
                if let Some(Ok(AnyMessage::EscStatus(s))) = received.message {
                    assert_eq!(received.source(), NodeId::new(99).ok());
                    statuses.push(s);
                }
            }
        }
    }
    let peer_lines = reader.join().unwrap();
    assert!(peer.wait().unwrap().success());

    // We decoded pydronecan's multi-frame Status transfers...
    assert!(statuses.len() >= 10, "only {} statuses", statuses.len());
    for s in &statuses {
        assert_eq!(
            (s.error_count, s.rpm, s.power_rating_pct, s.esc_index),
            (7, 1234, 40, 2)
        );
        assert_eq!((s.voltage, s.current, s.temperature), (12.5, 1.5, 300.0));
    }
    // ...and pydronecan decoded our commands.
    let commands: Vec<_> = peer_lines
        .iter()
        .filter(|l| l.get("cmd").is_some())
        .collect();
    assert!(commands.len() >= 10, "pydronecan heard {peer_lines:?}");
    for c in commands {
        assert_eq!(c["source"], 12);
        assert_eq!(c["cmd"], serde_json::json!([1000, 2000, 3000, 4000]));
    }
    // pydronecan asked our node what it is, as the DroneCAN GUI Tool does, and understood.
    let infos: Vec<_> = peer_lines
        .iter()
        .filter_map(|l| l.get("node_info"))
        .collect();
    assert_eq!(
        infos,
        [&serde_json::json!({
            "source": 12,
            "name": "org.tauflow.mcast-test",
            "software": [0, 4],
            "unique_id": unique_id,
            "uptime_sec": 77,
        })],
        "pydronecan heard {peer_lines:?}"
    );
    assert_eq!(node.stats().node_info_requests, 1);
    assert_eq!(node.stats().rx.dropped_total(), 0, "{:?}", node.stats());
}
