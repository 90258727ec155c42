//! The live view: a Foxglove WebSocket server in the ground station, off by default
//! (`groundstation --live-view [ADDR:]PORT`; port [`DEFAULT_PORT`], on 127.0.0.1 unless an
//! address is given).
//!
//! To watch a run, in the Foxglove app: *Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:8765`*, then *Layouts → Import from file…* `foxglove/layout.json` (both
//! cameras with their flow vectors, η against ε_obs, the forward flow against its reference,
//! the navigation state, the 3D scene following `base_link`, the log and the guidance).
//!
//! | topic | schema | what | log time |
//! |---|---|---|---|
//! | `camera/front/image`, `camera/down/image` | `foxglove.RawImage` | the frames, mono8, in `cam_front` / `cam_down` | capture |
//! | `camera/front/calibration`, `camera/down/calibration` | `foxglove.CameraCalibration` | their pinhole intrinsics, with each frame | capture |
//! | `camera/front/flow`, `camera/down/flow` | `foxglove.ImageAnnotations` | tracked points, flow vectors (0.5 s of displacement), the focus of expansion, η and ε_obs (stamped at capture, to match the image) | guidance time |
//! | `gcs/diag/frame/front`, `gcs/diag/frame/down` | JSON `FrameDiagnostics` | the same measurements as numbers | guidance time |
//! | `gcs/tx/guidance` | JSON `Guidance` | every guidance message sent up: flows and references, η, the state, the alarms | guidance time |
//! | `gcs/rx/telemetry` | JSON `Telemetry` | the vehicle's state as received | telemetry time |
//! | `tf` | `foxglove.FrameTransform` | `world → base_link` from each telemetry; the fixed `map → world` and `base_link → cam_*` (stamped 0) with the first message, then every second | the message's that brought them |
//! | `log` | `foxglove.Log` | navigation transitions, vehicle events, operator outcomes | event time |
//! | `gcs/diag/transition` | JSON `NavTransition` | the navigation's transitions | transition time |
//!
//! Frames of reference: [`protocol::foxglove`]. The body's x and y are not known to the ground
//! station and stay 0; its z is the altitude estimate.
//!
//! Every message's log time is its simulation time, never the wall clock, and the server
//! publishes simulation time as its clock (the `time` capability), so the app's timeline is
//! the run's (it reads 1970-01-01 00:00:00 at the run's start). The topics have the names of
//! the same channels in a run's recording (`run.mcap`), so the layout serves both; the JSON
//! topics carry their messages' JSON Schemas (`protocol/README.md`, section 4). A slow client loses messages; the station never waits for
//! one (logging is a non-blocking queue per client, and nothing is encoded without one).

mod server;
pub mod topics;

use std::str::FromStr;

pub use server::{LiveError, LiveView};
pub use topics::LiveTopic;

/// The live view's port when only the flag is given.
pub const DEFAULT_PORT: u16 = 8765;

/// The host the live view binds when the flag gives only a port.
pub const DEFAULT_HOST: &str = "127.0.0.1";

/// Where the live view listens, from `[ADDR:]PORT` (`8765`, `0.0.0.0:8765`, `[::1]:8765`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveAddress {
    /// The host or address to bind, as given (IPv6 in brackets).
    pub host: String,
    /// The TCP port; 0 picks a free one.
    pub port: u16,
}

impl Default for LiveAddress {
    fn default() -> Self {
        Self {
            host: DEFAULT_HOST.into(),
            port: DEFAULT_PORT,
        }
    }
}

impl FromStr for LiveAddress {
    type Err = LiveError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || LiveError::Address(s.into());
        let (host, port) = match s.rsplit_once(':') {
            Some((host, port)) if !host.is_empty() => (host, port),
            Some(_) => return Err(bad()),
            None => (DEFAULT_HOST, s),
        };
        let port = port.parse().map_err(|_| bad())?;
        Ok(Self {
            host: host.into(),
            port,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_are_a_port_or_a_host_and_a_port() {
        let parse = |s: &str| s.parse::<LiveAddress>();
        assert_eq!(parse("8765").unwrap(), LiveAddress::default());
        assert_eq!(
            parse("0.0.0.0:9000").unwrap(),
            LiveAddress {
                host: "0.0.0.0".into(),
                port: 9000
            }
        );
        assert_eq!(parse("[::1]:8765").unwrap().host, "[::1]");
        for bad in ["", "x", ":8765", "localhost:", "localhost:70000", "8765:"] {
            let err = parse(bad).unwrap_err();
            assert!(
                matches!(err, LiveError::Address(ref a) if a == bad),
                "{bad}: {err}"
            );
        }
    }

    /// The `--live-view` flag as `main.rs` declares it: off by default, alone the default
    /// port.
    #[test]
    fn the_flag_is_off_by_default_and_alone_means_the_default_port() {
        use clap::Parser;

        #[derive(Parser)]
        struct Args {
            #[arg(long, value_name = "[ADDR:]PORT", num_args = 0..=1, default_missing_value = "8765")]
            live_view: Option<LiveAddress>,
        }
        let parse = |args: &[&str]| Args::try_parse_from(args).map(|a| a.live_view);
        assert_eq!(parse(&["gcs"]).unwrap(), None);
        assert_eq!(
            parse(&["gcs", "--live-view"]).unwrap(),
            Some(LiveAddress::default())
        );
        assert_eq!(
            parse(&["gcs", "--live-view", "0.0.0.0:9000"]).unwrap(),
            Some("0.0.0.0:9000".parse().unwrap())
        );
        assert!(parse(&["gcs", "--live-view", "nine"]).is_err());
    }
}
