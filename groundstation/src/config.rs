//! The ground station's TOML (`--config`): the vision's parameters (`[vision]`, eq. 4–26),
//! how its output goes on the link (`[perception]`) and the navigation (`[navigation]`,
//! Fig. 3). Every section and field is optional.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::navigation::NavigationConfig;
use crate::perception::PerceptionConfig;
use crate::vision::VisionConfig;

/// A configuration that cannot be used; the message names the file and the field.
pub use protocol::config_file::ConfigFileError as ConfigError;

/// The ground station's settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GcsConfig {
    /// Stamping and staleness of the guidance.
    pub perception: PerceptionConfig,
    /// The vision pipeline.
    pub vision: VisionConfig,
    /// The navigation state machine (Fig. 3) and its references.
    pub navigation: NavigationConfig,
}

impl GcsConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        self.perception.validate().map_err(|e| e.to_string())?;
        self.navigation.validate().map_err(|e| e.to_string())?;
        self.vision.validate().map_err(|e| e.to_string())
    }

    /// Reads and checks a ground-station TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        protocol::config_file::load(path, Self::validate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::flow::FlowConfig;

    fn load(text: &str) -> Result<GcsConfig, ConfigError> {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        GcsConfig::load(file.path())
    }

    #[test]
    fn the_shipped_config_is_the_defaults() {
        let shipped = Path::new(
            &std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        )
        .join("../config/groundstation.toml");
        assert_eq!(GcsConfig::load(&shipped).unwrap(), GcsConfig::default());
    }

    #[test]
    fn errors_name_the_field() {
        assert_eq!(load("").unwrap(), GcsConfig::default());
        let err = load("[perception]\nlatency = 3\n").unwrap_err().to_string();
        assert!(err.contains("latency"), "{err}");
        let err = load("[perception]\nframe_timeout_ms = -1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("frame_timeout_ms"), "{err}");
        let err = load("[vision.obstacle]\neta_threshold_per_s = 0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("eta_threshold_per_s"), "{err}");
        let err = load("[vision.down]\nwindow_px = 20\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("vision.down.window_px must be odd"), "{err}");
        let err = load("[vision.front]\nmax_features = 0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("vision.front.max_features"), "{err}");
        let err = load("[vision.front]\nwindows = 21\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("windows"), "{err}");
    }

    #[test]
    fn a_tracker_section_changes_only_the_fields_it_gives() {
        let config =
            load("[vision.down]\nmax_features = 400\n[vision.front]\nwindow_px = 21\n").unwrap();
        let (down, front) = (config.vision.down, config.vision.front);
        assert_eq!(down.max_features, 400);
        assert_eq!(down.points, crate::vision::flow::PointSource::Features);
        // The mesh keeps its own defaults, not the corners'.
        assert_eq!(front.window_px, 21);
        assert_eq!(
            FlowConfig {
                window_px: 15,
                ..front
            },
            FlowConfig::front()
        );
    }
}
