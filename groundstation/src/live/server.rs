//! The live view's I/O: a Foxglove context of its own, its channels and the WebSocket server.
//!
//! Logging never blocks: a channel without a subscribed client encodes nothing, and the server
//! queues each message for each client without waiting (a full queue drops the oldest).

use std::sync::Arc;
use std::time::Duration;

use foxglove::messages::{CameraCalibration, FrameTransform, ImageAnnotations, Log, RawImage};
use foxglove::websocket::Capability;
use foxglove::{
    Channel, Context, Encode, FoxgloveError, PartialMetadata, RawChannel, WebSocketServerHandle,
};
use protocol::SimTime;
use protocol::foxglove::{
    Severity, camera_calibration, flow_annotations, log, raw_image, static_transforms,
};
use protocol::link::codec::encode_json;
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::vehicle_to_gcs::{Event, Telemetry};
use protocol::link::{CameraFrame, CameraId};
use serde::Serialize;
use thiserror::Error;

use super::topics::{
    LiveClock, LiveTopic, STATION_NAME, body_pose, event_log, nanos, transition_log,
};

/// How long [`LiveView::stop`] waits for the clients' connections to close, wall time.
const STOP_TIMEOUT: Duration = Duration::from_secs(2);

/// Why the live view did not start.
#[derive(Debug, Error)]
pub enum LiveError {
    /// The server could not listen.
    #[error("live view: cannot serve on {address}: {source}")]
    Start {
        /// `host:port` as asked.
        address: String,
        /// Why.
        source: FoxgloveError,
    },
    /// A channel could not be made.
    #[error("live view: cannot open {topic}: {source}")]
    Channel {
        /// The topic.
        topic: String,
        /// Why.
        source: FoxgloveError,
    },
    /// The `--live-view` flag is not `[ADDR:]PORT`.
    #[error("live view address `{0}` is not [ADDR:]PORT")]
    Address(String),
}

/// One camera's channels.
struct CameraChannels {
    image: Channel<RawImage>,
    calibration: Channel<CameraCalibration>,
    flow: Channel<ImageAnnotations>,
    diagnostics: Arc<RawChannel>,
}

impl CameraChannels {
    fn new(context: &Arc<Context>, camera: CameraId) -> Result<Self, LiveError> {
        Ok(Self {
            image: typed(context, LiveTopic::Image(camera)),
            calibration: typed(context, LiveTopic::Calibration(camera)),
            flow: typed(context, LiveTopic::Flow(camera)),
            diagnostics: json(context, LiveTopic::FrameDiagnostics(camera))?,
        })
    }
}

fn typed<T: Encode>(context: &Arc<Context>, topic: LiveTopic) -> Channel<T> {
    context.channel_builder(topic.name()).build()
}

fn json(context: &Arc<Context>, topic: LiveTopic) -> Result<Arc<RawChannel>, LiveError> {
    context
        .channel_builder(topic.name())
        .message_encoding("json")
        .schema(topic.json_schema())
        .build_raw()
        .map_err(|source| LiveError::Channel {
            topic: topic.name(),
            source,
        })
}

/// Log time `t`: simulation time, never the wall clock.
fn at(t: SimTime) -> PartialMetadata {
    PartialMetadata {
        log_time: Some(nanos(t)),
    }
}

/// Logs `make()` at `t` if a client listens on `channel`.
fn send<T: Encode>(channel: &Channel<T>, t: SimTime, make: impl FnOnce() -> T) {
    if channel.has_sinks() {
        channel.log_with_meta(&make(), at(t));
    }
}

/// Logs `message` as JSON at `t` if a client listens on `channel`.
fn send_json<T: Serialize>(channel: &RawChannel, t: SimTime, message: &T) {
    if !channel.has_sinks() {
        return;
    }
    match encode_json(message) {
        Ok(bytes) => channel.log_with_meta(&bytes, at(t)),
        Err(e) => tracing::warn!(topic = channel.topic(), error = %e, "live view: not encoded"),
    }
}

/// The live view: the server and what the node tells it. Stopped by [`LiveView::stop`] or
/// when dropped.
pub struct LiveView {
    /// Kept alive here: the channels and the server hold it weakly.
    _context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    port: u16,
    front: CameraChannels,
    down: CameraChannels,
    guidance: Arc<RawChannel>,
    telemetry: Arc<RawChannel>,
    transition: Arc<RawChannel>,
    transforms: Channel<FrameTransform>,
    log: Channel<Log>,
    clock: LiveClock,
}

impl LiveView {
    /// Listens on `bind:port` (port 0: any free one) on the current tokio runtime.
    pub async fn start(bind: &str, port: u16) -> Result<LiveView, LiveError> {
        let context = Context::new();
        let front = CameraChannels::new(&context, CameraId::Front)?;
        let down = CameraChannels::new(&context, CameraId::Down)?;
        let guidance = json(&context, LiveTopic::Guidance)?;
        let telemetry = json(&context, LiveTopic::Telemetry)?;
        let transition = json(&context, LiveTopic::Transition)?;
        let transforms = typed(&context, LiveTopic::Transforms);
        let log = typed(&context, LiveTopic::Log);
        let server = context
            .websocket_server()
            .name("tauflow ground station")
            .bind(bind, port)
            .capabilities([Capability::Time])
            .start()
            .await
            .map_err(|source| LiveError::Start {
                address: format!("{bind}:{port}"),
                source,
            })?;
        let port = server.port();
        tracing::info!("live view on ws://{bind}:{port}");
        Ok(LiveView {
            _context: context,
            server: Some(server),
            port,
            front,
            down,
            guidance,
            telemetry,
            transition,
            transforms,
            log,
            clock: LiveClock::default(),
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// A camera frame as received: the image and its intrinsics, at its capture time.
    pub fn on_frame(&mut self, frame: &CameraFrame) {
        self.tick(frame.capture);
        let channels = self.camera(frame.camera);
        send(&channels.image, frame.capture, || raw_image(frame));
        send(&channels.calibration, frame.capture, || {
            camera_calibration(frame)
        });
    }

    /// What the vision measured on a frame: its flow field over the image, and as JSON.
    pub fn on_diagnostics(&mut self, diagnostics: &FrameDiagnostics) {
        let t = diagnostics.t_us;
        self.tick(t);
        let channels = self.camera(diagnostics.camera);
        send(&channels.flow, t, || flow_annotations(diagnostics));
        send_json(&channels.diagnostics, t, diagnostics);
    }

    /// A guidance message sent up.
    pub fn on_guidance(&mut self, guidance: &Guidance) {
        self.tick(guidance.t_us);
        send_json(&self.guidance, guidance.t_us, guidance);
    }

    /// A telemetry message received: as JSON, and the body's pose.
    pub fn on_telemetry(&mut self, telemetry: &Telemetry) {
        let t = telemetry.t_us;
        self.tick(t);
        send_json(&self.telemetry, t, telemetry);
        if self.transforms.has_sinks()
            && let Some(pose) = body_pose(telemetry)
        {
            self.transforms.log_with_meta(&pose, at(t));
        }
    }

    /// A navigation transition: a log line, and as JSON.
    pub fn on_transition(&mut self, transition: &NavTransition) {
        let t = transition.t_us;
        self.tick(t);
        send(&self.log, t, || transition_log(transition));
        send_json(&self.transition, t, transition);
    }

    /// A vehicle event: a log line.
    pub fn on_event(&mut self, event: &Event) {
        self.tick(event.t_us);
        send(&self.log, event.t_us, || event_log(event));
    }

    /// A line of the station's own (an operator command's outcome, the script's end).
    pub fn on_log(&mut self, t: SimTime, severity: Severity, text: impl Into<String>) {
        self.tick(t);
        send(&self.log, t, || log(t, severity, STATION_NAME, text.into()));
    }

    /// Closes the clients' connections and the listener, waiting a little for them.
    pub async fn stop(mut self) {
        if let Some(server) = self.server.take()
            && tokio::time::timeout(STOP_TIMEOUT, server.stop().wait())
                .await
                .is_err()
        {
            tracing::warn!("live view: clients not closed in time");
        }
    }

    fn camera(&self, camera: CameraId) -> &CameraChannels {
        match camera {
            CameraId::Front => &self.front,
            CameraId::Down => &self.down,
        }
    }

    /// Moves the clients' clock to `t` if it is later, and resends the fixed transforms when
    /// due (stamped at 0: they hold from the start).
    fn tick(&mut self, t: SimTime) {
        let tick = self.clock.observe(t);
        if let (Some(now), Some(server)) = (tick.advanced_to, &self.server) {
            server.broadcast_time(nanos(now));
        }
        if tick.fixed_transforms_due && self.transforms.has_sinks() {
            for fixed in static_transforms(SimTime::ZERO) {
                self.transforms.log_with_meta(&fixed, at(t));
            }
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().detach_all();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::{HashMap, HashSet};

    use foxglove::Decode;
    use protocol::link::Intrinsics;
    use protocol::link::gcs_to_vehicle::{Alarms, NavState};
    use protocol::link::vehicle_to_gcs::FlightMode;
    use serde_json::{Value, json};
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use tokio::net::TcpStream;

    use super::*;
    use crate::testing::telemetry;

    /// A message from the server.
    #[derive(Debug)]
    enum Incoming {
        Text(String),
        Binary(Vec<u8>),
        Closed,
    }

    /// Just enough of a WebSocket client (RFC 6455) to speak `foxglove.sdk.v1`.
    struct Client {
        stream: TcpStream,
    }

    impl Client {
        async fn connect(port: u16) -> Self {
            let mut stream = TcpStream::connect(("127.0.0.1", port)).await.unwrap();
            let request = format!(
                "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n\
                 Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
                 Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            );
            stream.write_all(request.as_bytes()).await.unwrap();
            let mut head = Vec::new();
            while !head.ends_with(b"\r\n\r\n") {
                head.push(stream.read_u8().await.unwrap());
            }
            let head = String::from_utf8_lossy(&head).to_ascii_lowercase();
            assert!(head.starts_with("http/1.1 101"), "{head}");
            assert!(
                head.contains("sec-websocket-protocol: foxglove.sdk.v1\r\n"),
                "{head}"
            );
            Self { stream }
        }

        /// The next data message, its fragments joined; pings and pongs skipped.
        async fn recv(&mut self) -> Incoming {
            let mut message = Vec::new();
            let mut text = false;
            loop {
                let Ok(b0) = self.stream.read_u8().await else {
                    return Incoming::Closed;
                };
                let b1 = self.stream.read_u8().await.unwrap();
                assert_eq!(b1 & 0x80, 0, "a server does not mask its frames");
                let len = match b1 & 0x7f {
                    126 => u64::from(self.stream.read_u16().await.unwrap()),
                    127 => self.stream.read_u64().await.unwrap(),
                    n => u64::from(n),
                };
                let mut payload = vec![0; usize::try_from(len).unwrap()];
                self.stream.read_exact(&mut payload).await.unwrap();
                match b0 & 0x0f {
                    0x0 => message.extend(payload),
                    0x1 | 0x2 => {
                        text = b0 & 0x0f == 0x1;
                        message = payload;
                    }
                    0x8 => return Incoming::Closed,
                    _ => continue,
                }
                if b0 & 0x80 != 0 {
                    return match text {
                        true => Incoming::Text(String::from_utf8(message).unwrap()),
                        false => Incoming::Binary(message),
                    };
                }
            }
        }

        /// Sends one masked text frame.
        async fn send_text(&mut self, text: &str) {
            let mask = [0x12, 0x34, 0x56, 0x78];
            let bytes = text.as_bytes();
            let mut frame = vec![0x81];
            match u8::try_from(bytes.len()) {
                Ok(n) if n < 126 => frame.push(0x80 | n),
                _ => {
                    frame.push(0x80 | 126);
                    frame.extend(u16::try_from(bytes.len()).unwrap().to_be_bytes());
                }
            }
            frame.extend(mask);
            frame.extend(bytes.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
            self.stream.write_all(&frame).await.unwrap();
        }

        /// The server's capabilities and its channels by topic, once it has advertised
        /// every live topic.
        async fn advertised(&mut self) -> (HashSet<String>, HashMap<String, Value>) {
            let mut capabilities = None;
            let mut channels = HashMap::new();
            while capabilities.is_none() || channels.len() < LiveTopic::ALL.len() {
                let Incoming::Text(text) = self.recv().await else {
                    continue;
                };
                let message: Value = serde_json::from_str(&text).unwrap();
                match message["op"].as_str() {
                    Some("serverInfo") => {
                        capabilities =
                            Some(serde_json::from_value(message["capabilities"].clone()).unwrap());
                    }
                    Some("advertise") => {
                        for channel in message["channels"].as_array().unwrap() {
                            let topic = channel["topic"].as_str().unwrap().to_string();
                            channels.insert(topic, channel.clone());
                        }
                    }
                    _ => {}
                }
            }
            (capabilities.unwrap_or_default(), channels)
        }
    }

    fn frame(camera: CameraId, capture_us: u64) -> CameraFrame {
        CameraFrame {
            camera,
            seq: 45,
            capture: SimTime::from_micros(capture_us),
            width: 4,
            height: 2,
            intrinsics: Intrinsics {
                fx_px: 2.0,
                fy_px: 2.0,
                cx_px: 2.0,
                cy_px: 1.0,
            },
            pixels: (10..18).collect(),
        }
    }

    fn guidance(t_us: u64) -> Guidance {
        Guidance {
            t_us: SimTime::from_micros(t_us),
            camera: CameraId::Front,
            frame_seq: 45,
            capture_us: SimTime::from_micros(t_us - 50_000),
            staleness_us: 0,
            state: NavState::Frontal,
            flow_x_px_s: Some(58.5),
            flow_y_px_s: Some(-1.0),
            flow_ref_x_px_s: 60.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: Some(0.21),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Alarms::default(),
        }
    }

    /// A message data (opcode 1) as (subscription, log time ns, payload), or a time
    /// (opcode 2) as its ns.
    enum Binary {
        Data(u32, u64, Vec<u8>),
        Time(u64),
    }

    fn parse_binary(bytes: &[u8]) -> Binary {
        let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
        match bytes[0] {
            1 => Binary::Data(
                u32::from_le_bytes(bytes[1..5].try_into().unwrap()),
                u64_at(5),
                bytes[13..].to_vec(),
            ),
            2 => Binary::Time(u64_at(1)),
            op => panic!("binary opcode {op}"),
        }
    }

    #[tokio::test]
    async fn live_clients_see_the_channels_and_get_messages_at_simulation_time() {
        let run = async {
            let mut live = LiveView::start("127.0.0.1", 0).await.unwrap();
            assert_ne!(live.port(), 0);
            let mut client = Client::connect(live.port()).await;
            let (capabilities, channels) = client.advertised().await;
            assert!(capabilities.contains("time"), "{capabilities:?}");
            for topic in LiveTopic::ALL {
                let channel = &channels[&topic.name()];
                assert_eq!(channel["schemaName"], topic.schema_name(), "{channel}");
                let schema = channel["schema"].as_str().unwrap();
                if topic.json_schema().is_some() {
                    assert_eq!(channel["encoding"], "json");
                    assert_eq!(channel["schemaEncoding"], "jsonschema");
                    let schema: Value = serde_json::from_str(schema).unwrap();
                    assert_eq!(schema["type"], "object");
                } else {
                    assert_eq!(channel["encoding"], "protobuf");
                    assert_eq!(channel["schemaEncoding"], "protobuf");
                    assert!(!schema.is_empty(), "{channel}");
                }
            }
            let id = |topic: LiveTopic| channels[&topic.name()]["id"].clone();
            let subscribe = json!({"op": "subscribe", "subscriptions": [
                {"id": 7, "channelId": id(LiveTopic::Image(CameraId::Front))},
                {"id": 8, "channelId": id(LiveTopic::Guidance)},
                {"id": 9, "channelId": id(LiveTopic::Transforms)},
            ]});
            client.send_text(&subscribe.to_string()).await;
            while !(live.front.image.has_sinks()
                && live.guidance.has_sinks()
                && live.transforms.has_sinks())
            {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }

            let mut t = telemetry(1_000_000, FlightMode::Displacement);
            t.altitude_m = 1.25;
            live.on_telemetry(&t);
            live.on_guidance(&guidance(1_550_000));
            live.on_frame(&frame(CameraId::Down, 1_400_000));
            let front = frame(CameraId::Front, 1_500_250);
            live.on_frame(&front);

            let (mut data, mut times) = (Vec::new(), Vec::new());
            while data.len() < 6 || times.len() < 2 {
                match client.recv().await {
                    Incoming::Binary(bytes) => match parse_binary(&bytes) {
                        Binary::Data(sub, log_ns, payload) => data.push((sub, log_ns, payload)),
                        Binary::Time(ns) => times.push(ns),
                    },
                    Incoming::Text(_) => {}
                    Incoming::Closed => panic!("closed"),
                }
            }
            // Only what was subscribed, in order: the fixed frames with the first message,
            // the body's pose, the guidance, the front image (not the down one).
            let subs: Vec<u32> = data.iter().map(|d| d.0).collect();
            assert_eq!(subs, [9, 9, 9, 9, 8, 7]);
            let log_ns: Vec<u64> = data.iter().map(|d| d.1).collect();
            assert_eq!(
                log_ns,
                [
                    1_000_000_000,
                    1_000_000_000,
                    1_000_000_000,
                    1_000_000_000,
                    1_550_000_000,
                    1_500_250_000
                ]
            );
            // The clock moves with the messages and never back (the frames were older).
            assert_eq!(times, [1_000_000_000, 1_550_000_000]);

            let fixed = FrameTransform::decode(data[0].2.as_slice()).unwrap();
            assert_eq!(fixed.child_frame_id, "world");
            let pose = FrameTransform::decode(data[3].2.as_slice()).unwrap();
            assert_eq!(pose.child_frame_id, "base_link");
            assert_eq!(pose.translation.unwrap().z, -1.25);
            let sent: Guidance = serde_json::from_slice(&data[4].2).unwrap();
            assert_eq!(sent, guidance(1_550_000));
            let image = RawImage::decode(data[5].2.as_slice()).unwrap();
            let stamp = image.timestamp.unwrap();
            assert_eq!((stamp.sec(), stamp.nsec()), (1, 500_250_000));
            assert_eq!(image.frame_id, "cam_front");
            assert_eq!(image.data.as_ref(), front.pixels.as_slice());
            live.stop().await;
        };
        tokio::time::timeout(Duration::from_secs(30), run)
            .await
            .expect("the live view did not answer in time");
    }

    #[tokio::test]
    async fn live_views_run_side_by_side_and_stop_closes_their_clients() {
        let run = async {
            let a = LiveView::start("127.0.0.1", 0).await.unwrap();
            let b = LiveView::start("127.0.0.1", 0).await.unwrap();
            assert_ne!(a.port(), b.port());
            let mut client = Client::connect(a.port()).await;
            client.advertised().await;
            a.stop().await;
            while !matches!(client.recv().await, Incoming::Closed) {}
            let mut other = Client::connect(b.port()).await;
            let (_, channels) = other.advertised().await;
            assert_eq!(channels.len(), LiveTopic::ALL.len());
        };
        tokio::time::timeout(Duration::from_secs(30), run)
            .await
            .expect("the live view did not answer in time");
    }

    #[tokio::test]
    async fn a_port_in_use_is_an_error_that_names_it() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = taken.local_addr().unwrap().port();
        let err = LiveView::start("127.0.0.1", port).await.err().unwrap();
        assert!(matches!(err, LiveError::Start { .. }), "{err}");
        assert!(
            err.to_string().contains(&format!("127.0.0.1:{port}")),
            "{err}"
        );
    }
}
