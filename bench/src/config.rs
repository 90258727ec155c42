//! The bench's configuration: its own TOML (`--config`, every section optional) and the
//! `[airframe]` section of the vehicle's TOML (`--vehicle-config`), the one description of
//! the airframe that both the bench and the vehicle read.

use std::path::Path;

use protocol::airframe::Airframe;
use protocol::config_file;
use serde::{Deserialize, Serialize};

use crate::camera::{CamerasConfig, World};
use crate::can_bus::{Budget, CanBusConfig, LOCKSTEP_SYNC_RATE_HZ, Rates};
use crate::dynamics::{CrashLimits, EscConfig, PlantConfig};
use crate::link::{LinkChange, LinkConfig};
use crate::sensors::{ImuConfig, RangeConfig};

/// A configuration that cannot be used; the message names the file and the field.
pub use protocol::config_file::ConfigFileError as ConfigError;

/// The bench's own settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BenchConfig {
    /// Rate of the rigid-body integration, Hz (rounded so a whole number of steps fits
    /// between two IMU samples).
    pub physics_rate_hz: f64,
    /// The IMU model.
    pub imu: ImuConfig,
    /// The downward range sensor.
    pub range: RangeConfig,
    /// When a touchdown is a crash.
    pub crash: CrashLimits,
    /// The radio link's impairments, `[link.downlink]` and `[link.uplink]`.
    pub link: LinkConfig,
    /// Changes of the link's impairments during the run, `[[link_schedule]]`.
    pub link_schedule: Vec<LinkChange>,
    /// The two cameras.
    pub cameras: CamerasConfig,
    /// What the cameras see: the floor, an optional ceiling, boxes.
    pub world: World,
    /// How far the airframe flown is from the vehicle's, `[plant]`.
    pub plant: PlantConfig,
    /// The ESC chain's delay, `[esc]`.
    pub esc: EscConfig,
    /// The CAN bus's bitrate, `[can_bus]`.
    pub can_bus: CanBusConfig,
}

impl Default for BenchConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 1000.0,
            imu: ImuConfig::default(),
            range: RangeConfig::default(),
            crash: CrashLimits::default(),
            link: LinkConfig::default(),
            link_schedule: Vec::new(),
            cameras: CamerasConfig::default(),
            world: World::open_floor(),
            plant: PlantConfig::default(),
            esc: EscConfig::default(),
            can_bus: CanBusConfig::default(),
        }
    }
}

impl BenchConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.physics_rate_hz.is_finite() && self.physics_rate_hz >= self.imu.rate_hz) {
            return Err(format!(
                "physics_rate_hz must be at least imu.rate_hz ({}), not {}",
                self.imu.rate_hz, self.physics_rate_hz
            ));
        }
        if self.range.rate_hz > self.imu.rate_hz {
            return Err(format!(
                "range.rate_hz ({}) must not exceed imu.rate_hz ({}): readings go out with IMU samples",
                self.range.rate_hz, self.imu.rate_hz
            ));
        }
        self.imu.validate().map_err(|e| format!("imu.{e}"))?;
        self.range.validate().map_err(|e| format!("range.{e}"))?;
        self.crash.validate().map_err(|e| format!("crash.{e}"))?;
        self.link.validate().map_err(|e| format!("link.{e}"))?;
        crate::link::schedule::validate(&self.link_schedule)
            .map_err(|e| format!("link_schedule{e}"))?;
        self.cameras
            .validate()
            .map_err(|e| format!("cameras.{e}"))?;
        self.world.validate().map_err(|e| format!("world.{e}"))?;
        self.can_bus
            .validate()
            .map_err(|e| format!("can_bus.{e}"))?;
        if let Some(refusal) = self.bus_budget().and_then(|b| b.refusal()) {
            return Err(format!("can_bus: {refusal}"));
        }
        self.plant.validate()
    }

    /// Logs what the configured rates put on the CAN bus: a warning when the bus carries it
    /// only with little room (a refusal is [`BenchConfig::validate`]'s).
    pub fn log_bus_budget(&self) {
        let Some(budget) = self.bus_budget() else {
            tracing::info!("the ideal CAN bus: every frame delivered when sent");
            return;
        };
        match budget.warning() {
            Some(warning) => tracing::warn!("{warning}"),
            None => tracing::info!("{}", budget.figures()),
        }
    }

    /// What the configured rates put on the CAN bus; `None` on the ideal bus.
    pub fn bus_budget(&self) -> Option<Budget> {
        let rates = Rates {
            imu_hz: self.imu.rate_hz,
            range_hz: self.range.rate_hz,
            esc_status_hz: 1.0 / crate::node::ESC_STATUS_PERIOD.as_secs_f64(),
            lockstep_sync_hz: LOCKSTEP_SYNC_RATE_HZ,
        };
        (!self.can_bus.ideal).then(|| Budget::of(rates, self.can_bus))
    }

    /// Reads and checks a bench TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        config_file::load(path, Self::validate)
    }
}

#[derive(Deserialize)]
struct VehicleFileAirframe {
    #[serde(default)]
    airframe: Airframe,
}

/// Reads the `[airframe]` section of the vehicle's TOML (the other sections are the
/// vehicle's business) and checks it.
pub fn load_airframe(path: &Path) -> Result<Airframe, ConfigError> {
    config_file::load(path, |f: &VehicleFileAirframe| f.airframe.validate()).map(|f| f.airframe)
}

/// The TOML example in the module documentation `source` (a file's text, by
/// `include_str!`): the `//!` lines from the first that starts with `first` to the closing
/// fence. For the tests that check each documented example parses.
#[cfg(test)]
pub(crate) fn doc_example(source: &str, first: &str) -> String {
    source
        .lines()
        .filter_map(|l| l.strip_prefix("//! ").or(l.strip_prefix("//!")))
        .skip_while(|l| !l.starts_with(first))
        .take_while(|l| !l.starts_with("```"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        file
    }

    #[test]
    fn an_empty_file_is_the_defaults() {
        let file = write("");
        assert_eq!(
            BenchConfig::load(file.path()).unwrap(),
            BenchConfig::default()
        );
        BenchConfig::default().validate().unwrap();
    }

    #[test]
    fn the_shipped_config_is_the_defaults() {
        let shipped = Path::new(
            &std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        )
        .join("../config/bench.toml");
        assert_eq!(BenchConfig::load(&shipped).unwrap(), BenchConfig::default());
    }

    #[test]
    fn a_link_schedule_and_a_world_are_read_and_checked() {
        let file = write(
            "[[link_schedule]]\nat_s = 2.0\ndownlink = { loss = 1.0 }\n\n[world]\nboxes = [{ min_m = [4, -2, -3], max_m = [4.2, 2, 0] }]\n",
        );
        let config = BenchConfig::load(file.path()).unwrap();
        assert_eq!(config.link_schedule[0].downlink.unwrap().loss, 1.0);
        assert_eq!(config.world.boxes.len(), 1);
        let bad = write("[[link_schedule]]\nat_s = -1.0\n");
        let err = BenchConfig::load(bad.path()).unwrap_err().to_string();
        assert!(err.contains("link_schedule[0].at_s"), "{err}");
        let bad = write("[world]\nboxes = [{ min_m = [4, -2, -3], max_m = [3, 2, 0] }]\n");
        let err = BenchConfig::load(bad.path()).unwrap_err().to_string();
        assert!(err.contains("world.boxes[0].max_m[0]"), "{err}");
        let bad = write("[cameras]\nrate_hz = 0\n");
        let err = BenchConfig::load(bad.path()).unwrap_err().to_string();
        assert!(err.contains("cameras.rate_hz"), "{err}");
    }

    #[test]
    fn errors_name_the_field() {
        let unknown = write("[imu]\nrate_hzz = 100\n");
        let err = BenchConfig::load(unknown.path()).unwrap_err().to_string();
        assert!(err.contains("rate_hzz"), "{err}");
        let bad_type = write("physics_rate_hz = \"fast\"\n");
        let err = BenchConfig::load(bad_type.path()).unwrap_err().to_string();
        assert!(err.contains("physics_rate_hz"), "{err}");
        let slow = write("physics_rate_hz = 100\n");
        let err = BenchConfig::load(slow.path()).unwrap_err().to_string();
        assert!(err.contains("physics_rate_hz"), "{err}");
        let missing = BenchConfig::load(Path::new("/nonexistent/bench.toml")).unwrap_err();
        assert!(missing.to_string().contains("/nonexistent/bench.toml"));
    }

    #[test]
    fn an_imu_rate_the_can_bus_cannot_carry_is_refused_with_its_figures() {
        let fast = write("[imu]\nrate_hz = 1000.0\n");
        let err = BenchConfig::load(fast.path()).unwrap_err().to_string();
        assert!(
            err.contains("can_bus: the CAN bus at 1000 kbit/s would be 109 % loaded"),
            "{err}"
        );
        assert!(err.contains("a real bus cannot carry it"), "{err}");
        // On CAN FD, or on the ideal bus, it flies.
        for bus in ["data_bitrate_bps = 5000000", "ideal = true"] {
            let ok = write(&format!("[imu]\nrate_hz = 1000.0\n[can_bus]\n{bus}\n"));
            BenchConfig::load(ok.path()).unwrap();
        }
        let bad = write("[can_bus]\ndata_bitrate_bps = 3000000\n");
        let err = BenchConfig::load(bad.path()).unwrap_err().to_string();
        assert!(err.contains("can_bus.data_bitrate_bps"), "{err}");
    }

    #[test]
    fn the_airframe_comes_from_the_vehicle_file() {
        let file = write("[airframe]\nmass_kg = 1.5\n\n[attitude]\nanything = 1\n");
        assert_eq!(load_airframe(file.path()).unwrap().mass_kg, 1.5);
        let bad = write("[airframe]\nmass_kg = -1\n");
        let err = load_airframe(bad.path()).unwrap_err().to_string();
        assert!(err.contains("mass_kg"), "{err}");
    }
}
