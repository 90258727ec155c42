//! `groundstation --live-view`: the real binary serves the Foxglove WebSocket protocol on the
//! port given, and advertises its channels with their schemas to a client that connects.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tests::{ChildGuard, binary, free_tcp_endpoint};

/// Reads one WebSocket frame sent by the server (never masked): its opcode and payload.
fn read_frame(stream: &mut impl Read) -> (u8, Vec<u8>) {
    let mut head = [0u8; 2];
    stream.read_exact(&mut head).unwrap();
    let len = match head[1] & 0x7F {
        126 => {
            let mut b = [0u8; 2];
            stream.read_exact(&mut b).unwrap();
            u64::from(u16::from_be_bytes(b))
        }
        127 => {
            let mut b = [0u8; 8];
            stream.read_exact(&mut b).unwrap();
            u64::from_be_bytes(b)
        }
        n => u64::from(n),
    };
    let mut payload = vec![0u8; len as usize];
    stream.read_exact(&mut payload).unwrap();
    (head[0] & 0x0F, payload)
}

#[test]
fn the_live_view_advertises_its_channels_to_a_foxglove_client() {
    let port = free_tcp_endpoint().rsplit(':').next().unwrap().to_owned();
    let _gcs = ChildGuard::spawn(
        Command::new(binary("groundstation"))
            .args(["--no-console", "--live-view", &format!("127.0.0.1:{port}")])
            .args(["--zenoh-connect", &free_tcp_endpoint()])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let start = Instant::now();
    let mut stream = loop {
        match TcpStream::connect(format!("127.0.0.1:{port}")) {
            Ok(s) => break s,
            Err(e) => {
                assert!(
                    start.elapsed() < Duration::from_secs(20),
                    "no live view: {e}"
                );
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    write!(
        stream,
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
    )
    .unwrap();
    let mut reader = BufReader::new(stream);
    let mut status = String::new();
    reader.read_line(&mut status).unwrap();
    assert!(status.contains("101"), "{status}");
    loop {
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        if line.trim().is_empty() {
            break;
        }
    }
    // serverInfo, then the advertisement of every channel.
    let mut advertised = Vec::new();
    let mut server_info = None;
    while advertised.is_empty() {
        let (opcode, payload) = read_frame(&mut reader);
        if opcode != 1 {
            continue;
        }
        let message: serde_json::Value = serde_json::from_slice(&payload).unwrap();
        match message["op"].as_str() {
            Some("serverInfo") => server_info = Some(message),
            Some("advertise") => advertised = message["channels"].as_array().unwrap().clone(),
            _ => {}
        }
    }
    let info = server_info.expect("serverInfo first");
    assert!(
        info["capabilities"].to_string().contains("time"),
        "the server publishes simulation time: {info}"
    );
    let schema_of = |topic: &str| {
        advertised
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {advertised:?}"))["schemaName"]
            .as_str()
            .unwrap()
            .to_owned()
    };
    assert_eq!(schema_of("camera/front/image"), "foxglove.RawImage");
    assert_eq!(schema_of("camera/down/flow"), "foxglove.ImageAnnotations");
    assert_eq!(schema_of("tf"), "foxglove.FrameTransform");
    assert_eq!(schema_of("log"), "foxglove.Log");
    assert_eq!(schema_of("gcs/tx/guidance"), "Guidance");
}
