//! The vehicle's TOML (`--config`): the airframe (shared with the bench, which simulates it),
//! the estimators, the gains of every loop, the modes and the failsafes. Every section and
//! every field is optional; unknown names and unphysical values are errors that name them.

use std::path::Path;

use protocol::airframe::Airframe;
use serde::{Deserialize, Serialize};

use crate::altitude_estimator::AltitudeEstimatorConfig;
use crate::control::altitude::AltitudeGains;
use crate::control::altitude_trim::AltitudeTrimConfig;
use crate::control::anti_collision::AntiCollisionGains;
use crate::control::attitude::AttitudeGains;
use crate::control::attitude_trim::TrimConfig;
use crate::control::flow_speed::FlowSpeedGains;
use crate::control::level_observer::LevelObserverConfig;
use crate::control::position_hold::PositionHoldConfig;
use crate::estimator::EstimatorConfig;
use crate::failsafe::FailsafeConfig;
use crate::guidance::GuidanceConfig;
use crate::modes::ModeConfig;

/// A configuration that cannot be used; the message names the file and the field.
pub use protocol::config_file::ConfigFileError as VehicleConfigError;

/// Everything the vehicle is configured with.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// `[airframe]`: what the mixer inverts.
    pub airframe: Airframe,
    /// `[estimator]`: the attitude filter.
    pub estimator: EstimatorConfig,
    /// `[altitude_estimator]`: the altitude filter.
    pub altitude_estimator: AltitudeEstimatorConfig,
    /// `[attitude]`: eq. 33–35.
    pub attitude: AttitudeGains,
    /// `[attitude_trim]`: the bounded integral added to eq. 33–35.
    pub attitude_trim: TrimConfig,
    /// `[altitude]`: eq. 38.
    pub altitude: AltitudeGains,
    /// `[altitude_trim]`: the bounded integral added to eq. 38.
    pub altitude_trim: AltitudeTrimConfig,
    /// `[flow_speed]`: eq. 40.
    pub flow_speed: FlowSpeedGains,
    /// `[position_hold]`: the place held around eq. 40 on a zero reference.
    pub position_hold: PositionHoldConfig,
    /// `[anti_collision]`: eq. 41.
    pub anti_collision: AntiCollisionGains,
    /// `[guidance]`: which of the ground station's measurements the loops use.
    pub guidance: GuidanceConfig,
    /// `[level_observer]`: the level the delay prediction learns in flight.
    pub level_observer: LevelObserverConfig,
    /// `[modes]`: take-off and landing.
    pub modes: ModeConfig,
    /// `[failsafe]`: the IMU bounds.
    pub failsafe: FailsafeConfig,
}

impl VehicleConfig {
    /// Checks every section; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        self.airframe.validate()?;
        let sections = [
            self.estimator.validate(),
            self.altitude_estimator.validate(),
            self.attitude.validate(),
            self.attitude_trim.validate(),
            self.altitude.validate(),
            self.altitude_trim.validate(),
            self.flow_speed.validate(),
            self.position_hold.validate(),
            self.anti_collision.validate(),
            self.guidance.validate(),
            self.level_observer.validate(),
            self.modes.validate(),
            self.failsafe.validate(),
        ];
        sections
            .into_iter()
            .collect::<Result<Vec<()>, _>>()
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// Reads and checks a vehicle TOML file.
    pub fn load(path: &Path) -> Result<Self, VehicleConfigError> {
        protocol::config_file::load(path, Self::validate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<VehicleConfig, VehicleConfigError> {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        VehicleConfig::load(file.path())
    }

    #[test]
    fn the_shipped_config_is_the_defaults() {
        let shipped = Path::new(
            &std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
        )
        .join("../config/vehicle.toml");
        assert_eq!(
            VehicleConfig::load(&shipped).unwrap(),
            VehicleConfig::default()
        );
    }

    #[test]
    fn errors_name_the_field() {
        let err = load("[altitude]\nk1_per_ss = 3\n").unwrap_err().to_string();
        assert!(err.contains("k1_per_ss"), "{err}");
        let err = load("[modes]\nclimb_rate_m_s = -1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("climb_rate_m_s"), "{err}");
        let err = load("[airframe]\nmass_kg = 0\n").unwrap_err().to_string();
        assert!(err.contains("mass_kg"), "{err}");
        assert_eq!(load("").unwrap(), VehicleConfig::default());
    }
}
