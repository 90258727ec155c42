//! zenoh session configuration shared by every binary: peer mode, loopback endpoints by
//! default, multicast scouting off by default, and a JSON5 config file for a real network.
//!
//! By default the bench is the hub: it listens on [`DEFAULT_ENDPOINT`] and the vehicle and
//! the ground station connect to it (peers then reach each other through gossip). Flags
//! override the defaults; a `--zenoh-config` file is the base the flags are applied to.

use std::path::PathBuf;
use std::time::Duration;

use thiserror::Error;

/// Where the hub listens unless told otherwise: loopback only.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// How long closing a session may take before it is abandoned (zenoh issue #2675: a close
/// can block for about 10 s under bursty loss).
pub const CLOSE_TIMEOUT: Duration = Duration::from_secs(2);

/// A session that cannot be configured or opened.
#[derive(Debug, Error)]
pub enum SessionError {
    /// The config file does not load.
    #[error("cannot load zenoh config {path}: {message}")]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// zenoh's reason.
        message: String,
    },
    /// A flag's value is not accepted.
    #[error("bad zenoh setting {key} = {value}: {message}")]
    Setting {
        /// The config key.
        key: String,
        /// The value.
        value: String,
        /// zenoh's reason.
        message: String,
    },
    /// zenoh refused to open.
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
}

/// Whether a process listens or connects when no endpoint flag is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DefaultRole {
    /// Listen on [`DEFAULT_ENDPOINT`].
    Hub,
    /// Connect to [`DEFAULT_ENDPOINT`], listening only on an ephemeral loopback port.
    Spoke,
}

/// zenoh options, as command-line flags (`#[command(flatten)]` them into a binary's args).
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct SessionArgs {
    /// zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// zenoh JSON5 configuration file for a real network; the other --zenoh-* flags are
    /// applied on top of it
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub config_file: Option<PathBuf>,
    /// Enable zenoh multicast scouting (off by default: endpoints are explicit)
    #[arg(long = "zenoh-multicast-scouting")]
    pub multicast_scouting: bool,
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

impl SessionArgs {
    /// The zenoh configuration these options describe, for a process of `role`.
    pub fn to_config(&self, role: DefaultRole) -> Result<zenoh::Config, SessionError> {
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| SessionError::ConfigFile {
                path: path.clone(),
                message: e.to_string(),
            })?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| SessionError::Setting {
                    key: key.into(),
                    value: value.clone(),
                    message: e.to_string(),
                })
        };
        // Without a file, the defaults: a loopback peer with multicast scouting off. With one,
        // the file decides and only the flags given change it.
        let from_file = self.config_file.is_some();
        if !from_file {
            set("mode", "\"peer\"".into())?;
        }
        if !from_file || self.multicast_scouting {
            set(
                "scouting/multicast/enabled",
                self.multicast_scouting.to_string(),
            )?;
        }
        let ephemeral = || vec!["tcp/127.0.0.1:0".to_string()];
        let (listen, connect) = if self.listen.is_empty() && self.connect.is_empty() {
            match (from_file, role) {
                (true, _) => (vec![], vec![]),
                (false, DefaultRole::Hub) => (vec![DEFAULT_ENDPOINT.to_string()], vec![]),
                (false, DefaultRole::Spoke) => (ephemeral(), vec![DEFAULT_ENDPOINT.to_string()]),
            }
        } else if self.listen.is_empty() && !from_file {
            (ephemeral(), self.connect.clone())
        } else {
            (self.listen.clone(), self.connect.clone())
        };
        if !listen.is_empty() {
            set("listen/endpoints", json_list(&listen))?;
        }
        if !connect.is_empty() {
            set("connect/endpoints", json_list(&connect))?;
        }
        Ok(config)
    }

    /// Opens a session for a process of `role`.
    pub async fn open(&self, role: DefaultRole) -> Result<zenoh::Session, SessionError> {
        let config = self.to_config(role)?;
        zenoh::open(config)
            .await
            .map_err(|e| SessionError::Open(e.to_string()))
    }
}

/// Closes a session, giving up after [`CLOSE_TIMEOUT`]. Returns false when it timed out.
pub async fn close_bounded(session: zenoh::Session) -> bool {
    match tokio::time::timeout(CLOSE_TIMEOUT, session.close()).await {
        Ok(Ok(())) => true,
        Ok(Err(e)) => {
            tracing::warn!(error = %e, "closing the zenoh session failed");
            true
        }
        Err(_) => {
            tracing::warn!("closing the zenoh session timed out");
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(config: &zenoh::Config, key: &str) -> serde_json::Value {
        serde_json::from_str(&config.get_json(key).unwrap()).unwrap()
    }

    #[test]
    fn defaults_are_loopback_peers_without_multicast() {
        let hub = SessionArgs::default().to_config(DefaultRole::Hub).unwrap();
        assert_eq!(get(&hub, "mode"), "peer");
        assert_eq!(get(&hub, "scouting/multicast/enabled"), false);
        assert_eq!(
            get(&hub, "listen/endpoints"),
            serde_json::json!([DEFAULT_ENDPOINT])
        );
        let spoke = SessionArgs::default()
            .to_config(DefaultRole::Spoke)
            .unwrap();
        assert_eq!(
            get(&spoke, "connect/endpoints"),
            serde_json::json!([DEFAULT_ENDPOINT])
        );
        assert_eq!(
            get(&spoke, "listen/endpoints"),
            serde_json::json!(["tcp/127.0.0.1:0"])
        );
    }

    #[test]
    fn flags_override_and_a_file_is_the_base() {
        let args = SessionArgs {
            connect: vec!["tcp/127.0.0.1:9000".into()],
            multicast_scouting: true,
            ..Default::default()
        };
        let config = args.to_config(DefaultRole::Hub).unwrap();
        assert_eq!(
            get(&config, "connect/endpoints"),
            serde_json::json!(["tcp/127.0.0.1:9000"])
        );
        assert_eq!(get(&config, "scouting/multicast/enabled"), true);

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zenoh.json5");
        std::fs::write(
            &path,
            r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7500"] } }"#,
        )
        .unwrap();
        let from_file = SessionArgs {
            config_file: Some(path),
            ..Default::default()
        };
        let config = from_file.to_config(DefaultRole::Spoke).unwrap();
        assert_eq!(get(&config, "mode"), "client");
        assert_eq!(
            get(&config, "connect/endpoints"),
            serde_json::json!(["tcp/127.0.0.1:7500"])
        );
    }

    #[test]
    fn bad_files_and_endpoints_are_clear_errors() {
        let missing = SessionArgs {
            config_file: Some("/nonexistent/zenoh.json5".into()),
            ..Default::default()
        };
        let err = missing.to_config(DefaultRole::Hub).unwrap_err();
        assert!(
            err.to_string().contains("/nonexistent/zenoh.json5"),
            "{err}"
        );
        let bad = SessionArgs {
            listen: vec!["not an endpoint".into()],
            ..Default::default()
        };
        assert!(matches!(
            bad.to_config(DefaultRole::Hub),
            Err(SessionError::Setting { .. })
        ));
    }
}
