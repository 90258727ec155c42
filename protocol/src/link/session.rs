//! zenoh session configuration shared by every binary: peer mode, loopback endpoints by
//! default, multicast scouting off by default, and a JSON5 config file for a real network.
//!
//! By default the bench is the hub: it listens on [`DEFAULT_ENDPOINT`] and the vehicle and
//! the ground station connect to it (peers then reach each other through gossip). Flags
//! override the defaults; a `--zenoh-config` file is the base the flags are applied to. A
//! relative path inside the file (the user/password dictionary, keys and certificates) is
//! taken from the file's directory, not from the working directory. `config/zenoh/` has the
//! files for a real network, with authentication and access control.

use std::path::{Path, PathBuf};
use std::time::Duration;

use thiserror::Error;

/// Where the hub listens unless told otherwise: loopback only.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// How long closing a session may take before it is abandoned (zenoh issue #2675: a close
/// can block for about 10 s under bursty loss).
pub const CLOSE_TIMEOUT: Duration = Duration::from_secs(2);

/// The settings that name a file, each resolved against the config file's directory when
/// relative.
const PATH_SETTINGS: [&str; 9] = [
    "transport/auth/usrpwd/dictionary_file",
    "transport/auth/pubkey/public_key_file",
    "transport/auth/pubkey/private_key_file",
    "transport/auth/pubkey/known_keys_file",
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/connect_private_key",
    "transport/link/tls/connect_certificate",
];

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

/// The string value of `key`, if it is set to one.
fn string_setting(config: &zenoh::Config, key: &str) -> Option<String> {
    let json = config.get_json(key).ok()?;
    serde_json::from_str::<Option<String>>(&json).ok().flatten()
}

/// Loads config file `path`: its relative file settings are made relative to its directory,
/// and each file they name must exist (zenoh's own error does not say which file).
fn load_file(path: &Path) -> Result<zenoh::Config, SessionError> {
    let error = |message: String| SessionError::ConfigFile {
        path: path.to_path_buf(),
        message,
    };
    let mut config = zenoh::Config::from_file(path).map_err(|e| error(e.to_string()))?;
    let dir = path.parent().unwrap_or(Path::new(""));
    for key in PATH_SETTINGS {
        let Some(value) = string_setting(&config, key) else {
            continue;
        };
        let file = dir.join(&value);
        if !file.is_file() {
            return Err(error(format!("{key}: no file {}", file.display())));
        }
        if Path::new(&value).is_relative() {
            let json = serde_json::to_string(&file.to_string_lossy()).unwrap_or_default();
            config
                .insert_json5(key, &json)
                .map_err(|e| error(format!("{key}: {e}")))?;
        }
    }
    Ok(config)
}

/// zenoh's reason for not opening, with what to check when the session authenticates: a hub
/// that refuses the credentials looks, to the client, like a hub that never answers.
fn open_failure(user: Option<String>, reason: String) -> SessionError {
    match user {
        Some(user) => SessionError::Open(format!(
            "{reason} (this session authenticates as user `{user}`: is the hub running at its \
             connect endpoints, and does its dictionary have this user with this password?)"
        )),
        None => SessionError::Open(reason),
    }
}

impl SessionArgs {
    /// The zenoh configuration these options describe, for a process of `role`.
    pub fn to_config(&self, role: DefaultRole) -> Result<zenoh::Config, SessionError> {
        let mut config = match &self.config_file {
            Some(path) => load_file(path)?,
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
        let user = string_setting(&config, "transport/auth/usrpwd/user");
        zenoh::open(config)
            .await
            .map_err(|e| open_failure(user, e.to_string()))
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

    #[test]
    fn a_relative_dictionary_is_found_next_to_its_config_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hub.json5");
        std::fs::write(
            &path,
            r#"{ transport: { auth: { usrpwd: { dictionary_file: "users.txt" } } } }"#,
        )
        .unwrap();
        let args = SessionArgs {
            config_file: Some(path),
            ..Default::default()
        };
        // Missing: the error names the setting and the file it looked for.
        let err = args.to_config(DefaultRole::Hub).unwrap_err().to_string();
        assert!(err.contains("dictionary_file"), "{err}");
        assert!(
            err.contains(&dir.path().join("users.txt").display().to_string()),
            "{err}"
        );
        std::fs::write(dir.path().join("users.txt"), "gcs:secret\n").unwrap();
        let config = args.to_config(DefaultRole::Hub).unwrap();
        assert_eq!(
            get(&config, "transport/auth/usrpwd/dictionary_file"),
            dir.path().join("users.txt").to_string_lossy().as_ref()
        );
    }

    #[test]
    fn the_shipped_real_network_configs_load() {
        // The crate's directory as cargo gives it to the running test (a test binary kept
        // in a target directory shared with another clone holds that clone's path).
        let manifest = std::env::var("CARGO_MANIFEST_DIR")
            .unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_owned());
        let dir = Path::new(&manifest).join("../config/zenoh");
        let load = |name: &str| {
            SessionArgs {
                config_file: Some(dir.join(name)),
                ..Default::default()
            }
            .to_config(DefaultRole::Spoke)
            .unwrap_or_else(|e| panic!("{e}"))
        };
        let bench = load("bench.json5");
        assert_eq!(get(&bench, "mode"), "router");
        assert_eq!(get(&bench, "access_control/enabled"), true);
        for (name, user) in [
            ("vehicle.json5", "vehicle"),
            ("groundstation.json5", "gcs"),
            ("viewer.json5", "viewer"),
        ] {
            let client = load(name);
            assert_eq!(get(&client, "mode"), "client", "{name}");
            assert_eq!(get(&client, "transport/auth/usrpwd/user"), user, "{name}");
        }
    }
}
