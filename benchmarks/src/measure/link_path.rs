//! The link path through the real binaries in real time (`scenarios/hover.toml`, the bench
//! the zenoh hub and link emulator), watched by a zenoh client of the bench's:
//!
//! - the path's own latency, with no emulated delay: from a camera frame's delivery to the
//!   ground station (`gcs/rx/camera/*`) to the delivery to the vehicle of the guidance the
//!   ground station made from that frame (`vehicle/rx/guidance`, by camera and frame
//!   number): zenoh twice each way, the vision, the emulator's scheduling;
//! - the emulator's accuracy, with a configured delay: each telemetry message's time from
//!   the vehicle's publication (`vehicle/tx/telemetry`) to its delivery
//!   (`gcs/rx/telemetry`), against the delay configured.

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use protocol::link::codec::decode_json;
use protocol::link::gcs_to_vehicle::Guidance;
use protocol::link::session::{DefaultRole, SessionArgs};
use protocol::link::vehicle_to_gcs::Telemetry;
use protocol::link::{CameraFrame, CameraId, Keys, LinkTopic};
use serde::{Deserialize, Serialize};

use crate::quantiles::Quantiles;

/// What the watcher saw of one run.
#[derive(Debug, Clone, Default)]
pub struct Watched {
    /// Frame delivered → its guidance delivered, ms.
    pub frame_to_guidance_ms: Vec<f64>,
    /// Telemetry published → delivered, ms.
    pub telemetry_delay_ms: Vec<f64>,
}

/// Follows the keys of one run by arrival, in one place so that the arithmetic is tested.
#[derive(Debug, Default)]
pub struct Watcher {
    frames: HashMap<(CameraId, u32), Instant>,
    guided: std::collections::HashSet<(CameraId, u32)>,
    telemetry_sent: HashMap<u64, Instant>,
    watched: Watched,
}

impl Watcher {
    /// A sample on `key` at `at`; unreadable ones are left out.
    pub fn on_sample(&mut self, keys: &Keys, key: &str, payload: &[u8], at: Instant) {
        let delivered = |topic| keys.rx(topic) == key;
        if key == keys.tx(LinkTopic::Telemetry) {
            if let Ok(t) = decode_json::<Telemetry>(payload) {
                self.telemetry_sent.insert(t.seq, at);
            }
        } else if delivered(LinkTopic::Telemetry) {
            if let Ok(t) = decode_json::<Telemetry>(payload)
                && let Some(sent) = self.telemetry_sent.remove(&t.seq)
            {
                self.watched
                    .telemetry_delay_ms
                    .push(at.duration_since(sent).as_secs_f64() * 1e3);
            }
        } else if delivered(LinkTopic::Camera(CameraId::Front))
            || delivered(LinkTopic::Camera(CameraId::Down))
        {
            if let Ok(frame) = CameraFrame::decode(payload) {
                self.frames.insert((frame.camera, frame.seq), at);
            }
        } else if delivered(LinkTopic::Guidance)
            && let Ok(g) = decode_json::<Guidance>(payload)
            && let Some(delivered) = self.frames.get(&(g.camera, g.frame_seq))
            && self.guided.insert((g.camera, g.frame_seq))
        {
            self.watched
                .frame_to_guidance_ms
                .push(at.duration_since(*delivered).as_secs_f64() * 1e3);
        }
    }
}

/// The link path's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkPath {
    /// Frame delivered → guidance delivered, no emulated delay.
    pub frame_to_guidance: Option<Quantiles>,
    /// The delay configured for the accuracy run, ms.
    pub configured_delay_ms: f64,
    /// The applied delay minus the configured one, absolute, ms, over the telemetry of the
    /// accuracy run.
    pub delay_error: Option<Quantiles>,
}

/// Runs `scenarios/hover.toml` in real time with `latency_ms` on both directions in `dir`,
/// watching the link.
fn watch_run(dir: &Path, latency_ms: f64, bus: u8) -> anyhow::Result<Watched> {
    let endpoint = super::free_endpoint()?;
    let mut bench = super::command("bench", dir, "bench.log")?
        .arg("run")
        .arg(crate::workspace_dir().join("scenarios/hover.toml"))
        .args(["--mode", "real-time", "--no-record"])
        .args(["--can", &format!("mcast:{bus}")])
        .args(["--zenoh-listen", &endpoint])
        .args(["--latency-ms", &format!("{latency_ms}")])
        .arg("--out")
        .arg(dir.join("runs"))
        .spawn()
        .context("starting the bench")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let watched = runtime.block_on(async {
        let config = SessionArgs {
            connect: vec![endpoint.clone()],
            ..SessionArgs::default()
        }
        .to_config(DefaultRole::Spoke)?;
        let give_up = Instant::now() + Duration::from_secs(30);
        let session = loop {
            match zenoh::open(config.clone()).await {
                Ok(s) => break s,
                Err(_) if Instant::now() < give_up => {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(e) => anyhow::bail!("cannot reach the bench at {endpoint}: {e}"),
            }
        };
        let keys = Keys::new(Keys::DEFAULT_VEHICLE)?;
        let all = session
            .declare_subscriber(format!("{}/**", protocol::link::keys::ROOT))
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut watcher = Watcher::default();
        loop {
            match tokio::time::timeout(Duration::from_millis(200), all.recv_async()).await {
                Ok(Ok(sample)) => watcher.on_sample(
                    &keys,
                    sample.key_expr().as_str(),
                    &sample.payload().to_bytes(),
                    Instant::now(),
                ),
                Ok(Err(_)) => break,
                Err(_) => {
                    if bench.try_wait()?.is_some() {
                        break;
                    }
                }
            }
        }
        let _ = session.close().await;
        Ok(watcher.watched)
    });
    let _ = bench.kill();
    let _ = bench.wait();
    watched
}

/// Both runs in `dir`: the path with no delay, then the emulator with `delay_ms`.
pub fn run(dir: &Path, delay_ms: f64, bus: u8) -> anyhow::Result<LinkPath> {
    let bare = dir.join("no-delay");
    let delayed = dir.join("delayed");
    std::fs::create_dir_all(&bare)?;
    std::fs::create_dir_all(&delayed)?;
    let path = watch_run(&bare, 0.0, bus)?;
    let accuracy = watch_run(&delayed, delay_ms, bus)?;
    Ok(LinkPath {
        frame_to_guidance: Quantiles::of_ms(path.frame_to_guidance_ms),
        configured_delay_ms: delay_ms,
        delay_error: Quantiles::of_ms(
            accuracy
                .telemetry_delay_ms
                .iter()
                .map(|d| (d - delay_ms).abs())
                .collect(),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::link::Intrinsics;

    const GUIDANCE: &str = r#"{"t_us":2000,"camera":"front","frame_seq":7,"capture_us":0,"staleness_us":0,"state":"hover","flow_x_px_s":null,"flow_y_px_s":null,"flow_ref_x_px_s":0.0,"flow_ref_y_px_s":0.0,"climb_rate_ref_m_s":0.0,"down_focal_px":null,"divergence_per_s":null,"eta_per_s":null,"front_flow_px_s":null,"front_wma_px_s":null,"alarms":{"s_o":false,"s1":false,"s2":false,"s3":false,"s4":false}}"#;

    fn telemetry(seq: u64) -> Vec<u8> {
        format!(
            r#"{{"t_us":0,"seq":{seq},"attitude_rad":[0.0,0.0,0.0],"body_rates_rad_s":[0.0,0.0,0.0],"altitude_m":0.05,"vertical_speed_m_s":0.0,"mode":"disarmed","armed":false,"failsafe":"none","last_command":null,"loop_stats":{{"control_steps":1,"imu_rejected":0,"range_rejected":0,"link_rejected":0,"max_step_gap_us":0}}}}"#
        )
        .into_bytes()
    }

    #[test]
    fn a_frame_is_matched_to_its_first_guidance_and_telemetry_to_its_delivery() {
        let keys = Keys::new(Keys::DEFAULT_VEHICLE).unwrap();
        let mut w = Watcher::default();
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let frame = CameraFrame {
            camera: CameraId::Front,
            seq: 7,
            capture: protocol::SimTime::ZERO,
            width: 4,
            height: 2,
            intrinsics: Intrinsics {
                fx_px: 2.0,
                fy_px: 2.0,
                cx_px: 1.5,
                cy_px: 0.5,
            },
            pixels: vec![0; 8],
        };
        w.on_sample(
            &keys,
            &keys.rx(LinkTopic::Camera(CameraId::Front)),
            &frame.encode(),
            at(10),
        );
        w.on_sample(
            &keys,
            &keys.rx(LinkTopic::Guidance),
            GUIDANCE.as_bytes(),
            at(14),
        );
        // The same guidance again (a resend), and one of an unseen frame: not counted.
        w.on_sample(
            &keys,
            &keys.rx(LinkTopic::Guidance),
            GUIDANCE.as_bytes(),
            at(20),
        );
        let other = GUIDANCE.replace("\"frame_seq\":7", "\"frame_seq\":8");
        w.on_sample(
            &keys,
            &keys.rx(LinkTopic::Guidance),
            other.as_bytes(),
            at(21),
        );
        w.on_sample(&keys, &keys.tx(LinkTopic::Telemetry), &telemetry(3), at(30));
        w.on_sample(&keys, &keys.rx(LinkTopic::Telemetry), &telemetry(3), at(81));
        // Garbage and a delivery never seen sent: left out.
        w.on_sample(&keys, &keys.rx(LinkTopic::Telemetry), b"not json", at(90));
        w.on_sample(&keys, &keys.rx(LinkTopic::Telemetry), &telemetry(4), at(91));
        let round = |v: &[f64]| v.iter().map(|x| x.round()).collect::<Vec<_>>();
        assert_eq!(round(&w.watched.frame_to_guidance_ms), [4.0]);
        assert_eq!(round(&w.watched.telemetry_delay_ms), [51.0]);
    }
}
