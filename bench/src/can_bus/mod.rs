//! The CAN bus as a real one: a bitrate, frames of their exact length on the wire
//! ([`frame_bits`]), arbitration by identifier ([`arbiter`]), and in a run the time each
//! frame reaches the other node and the load it puts on the bus ([`timing`]). mcast and vcan
//! carry any number of frames at once; this is what a 1 Mbit/s bus would have made of them.
//!
//! `[can_bus]` of the bench's TOML: `bitrate_bps` (default 1 000 000, classic CAN from
//! 10 000), `ideal = true` for the bus without timing (a study's switch). A configuration the
//! bus cannot carry is refused before the run, with its figures ([`Budget`]); one it carries
//! only without stuffing, or above 80 %, is warned about.

pub mod arbiter;
pub mod frame_bits;
pub mod tap;
pub mod timing;

use protocol::can::CanFrame;
use protocol::dronecan::msg::DataType;
use protocol::dronecan::msg::{
    EscRawCommand, EscStatus, LockstepSync, NodeStatus, RangeMeasurement, RawImu,
};
use protocol::dronecan::tx::Transmitter;
use protocol::dronecan::{NodeId, Priority};
use serde::{Deserialize, Serialize};

use arbiter::PS_PER_S;
use frame_bits::frame_bits;

/// The vehicle's LockstepSync rate the budget assumes: at most one a control step that
/// published on the link, so its telemetry rate (the vehicle's default, 50 Hz).
pub const LOCKSTEP_SYNC_RATE_HZ: f64 = 50.0;

/// `[can_bus]` of the bench's TOML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanBusConfig {
    /// Bits per second (classic CAN, 10 000 to 1 000 000, dividing 10¹²). Default 1 000 000.
    pub bitrate_bps: u64,
    /// Every frame delivered the moment it is sent, no load counted. Default false.
    pub ideal: bool,
}

impl Default for CanBusConfig {
    fn default() -> Self {
        Self {
            bitrate_bps: 1_000_000,
            ideal: false,
        }
    }
}

impl CanBusConfig {
    /// Checks the bitrate.
    pub fn validate(&self) -> Result<(), String> {
        if !(10_000..=1_000_000).contains(&self.bitrate_bps)
            || !PS_PER_S.is_multiple_of(self.bitrate_bps)
        {
            return Err(format!(
                "bitrate_bps must be a classic CAN bitrate from 10000 to 1000000 that divides 10^12 (125000, 250000, 500000, 1000000, ...), not {}",
                self.bitrate_bps
            ));
        }
        Ok(())
    }
}

/// The traffic a run puts on the bus, frame by frame, at the configured rates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Budget {
    /// The bitrate.
    pub bitrate_bps: u64,
    /// The load without stuff bits, 0 to 1 (and beyond: the bus cannot carry it).
    pub nominal_load: f64,
    /// The load were every frame stuffed as much as its bits allow.
    pub worst_load: f64,
    /// By data type: (name, transfers per second, frames a transfer, bits per second
    /// without stuffing).
    pub by_type: Vec<(&'static str, f64, usize, f64)>,
}

/// Transfers per second of each kind the bus carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// RawIMU, and the vehicle's RawCommand answering each.
    pub imu_hz: f64,
    /// Range Measurement.
    pub range_hz: f64,
    /// esc.Status, each of the 4 ESCs.
    pub esc_status_hz: f64,
    /// The vehicle's LockstepSync at most (one a control step that published on the link:
    /// its telemetry rate, 50 Hz by default, with the events).
    pub lockstep_sync_hz: f64,
}

impl Budget {
    /// The budget of `rates` on a bus at `bitrate_bps`, from the frames our nodes send.
    pub fn of(rates: Rates, bitrate_bps: u64) -> Self {
        let mut bench = Transmitter::new(NodeId::new(100).expect("a node ID"));
        let mut vehicle = Transmitter::new(NodeId::new(10).expect("a node ID"));
        let motors = EscRawCommand { cmd: vec![4000; 4] };
        let imu = bench.message(Priority::HIGH, &RawImu::default());
        let range = bench.message(Priority::MEDIUM, &RangeMeasurement::default());
        let status = bench.message(Priority::MEDIUM, &EscStatus::default());
        let heartbeat = bench.message(Priority::LOWEST, &NodeStatus::default());
        let command = vehicle.message(Priority::HIGH, &motors);
        let sync = vehicle.message(Priority::HIGH, &LockstepSync::default());
        let [imu, range, status, heartbeat, command, sync] =
            [imu, range, status, heartbeat, command, sync].map(|f| f.expect("our messages frame"));
        let kinds: [(&'static str, f64, &[CanFrame]); 6] = [
            (RawImu::FULL_NAME, rates.imu_hz, &imu),
            (EscRawCommand::FULL_NAME, rates.imu_hz, &command),
            (RangeMeasurement::FULL_NAME, rates.range_hz, &range),
            (EscStatus::FULL_NAME, 4.0 * rates.esc_status_hz, &status),
            (LockstepSync::FULL_NAME, rates.lockstep_sync_hz, &sync),
            (NodeStatus::FULL_NAME, 2.0, &heartbeat),
        ];
        let bitrate = bitrate_bps as f64;
        let mut nominal = 0.0;
        let mut worst = 0.0;
        let mut by_type = Vec::new();
        for (name, hz, frames) in kinds {
            let bits: u32 = frames
                .iter()
                .map(|f| {
                    let b = frame_bits(f);
                    b.with_intermission - b.stuff
                })
                .sum();
            let most: u32 = frames
                .iter()
                .map(|f| {
                    let b = frame_bits(f);
                    b.with_intermission - b.stuff + (b.stuffed_region - 1) / 4
                })
                .sum();
            nominal += hz * f64::from(bits) / bitrate;
            worst += hz * f64::from(most) / bitrate;
            by_type.push((name, hz, frames.len(), hz * f64::from(bits)));
        }
        Self {
            bitrate_bps,
            nominal_load: nominal,
            worst_load: worst,
            by_type,
        }
    }

    /// Why the bus cannot carry this, when it cannot: its load before stuffing reaches 100 %.
    pub fn refusal(&self) -> Option<String> {
        (self.nominal_load >= 1.0)
            .then(|| format!("{}; a real bus cannot carry it", self.figures()))
    }

    /// A warning, when the bus carries this only in part of its cases or with little room.
    pub fn warning(&self) -> Option<String> {
        (self.worst_load >= 1.0 || self.nominal_load > 0.8).then(|| {
            format!(
                "{}; frames will queue and answers come late",
                self.figures()
            )
        })
    }

    /// The load and what makes it up.
    pub fn figures(&self) -> String {
        let parts: Vec<String> = self
            .by_type
            .iter()
            .filter(|(_, hz, ..)| *hz > 0.0)
            .map(|(name, hz, frames, bits_s)| {
                let short = name.rsplit('.').next().unwrap_or(name);
                let plural = if *frames == 1 { "" } else { "s" };
                format!(
                    "{short} {hz:.0}/s x {frames} frame{plural} = {:.0} kbit/s",
                    bits_s / 1e3
                )
            })
            .collect();
        format!(
            "the CAN bus at {} kbit/s would be {:.0} % loaded ({:.0} % with the most stuff bits): {}",
            self.bitrate_bps / 1000,
            100.0 * self.nominal_load,
            100.0 * self.worst_load,
            parts.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rates(imu_hz: f64) -> Rates {
        Rates {
            imu_hz,
            range_hz: 50.0,
            esc_status_hz: 10.0,
            lockstep_sync_hz: 50.0,
        }
    }

    #[test]
    fn the_imu_at_500_hz_takes_half_of_a_1_mbit_bus_and_1_khz_does_not_fit() {
        let at_500 = Budget::of(rates(500.0), 1_000_000);
        // By hand: RawIMU, 47 bytes and the 2-byte CRC in 7 full frames of 131 bits; the
        // command, 4 × 14 bits in 1 frame of 8 bytes (131): 500 × 8 × 131 = 524 kbit/s.
        let imu_and_command: f64 = at_500.by_type[..2].iter().map(|t| t.3).sum();
        assert_eq!(imu_and_command, 500.0 * 8.0 * 131.0);
        assert!(
            at_500.refusal().is_none() && at_500.warning().is_none(),
            "{}",
            at_500.figures()
        );
        assert!(
            (0.5..0.7).contains(&at_500.nominal_load),
            "{}",
            at_500.figures()
        );
        let at_1k = Budget::of(rates(1000.0), 1_000_000);
        let refusal = at_1k.refusal().expect("1 kHz does not fit");
        assert!(
            refusal.contains("RawIMU 1000/s x 7 frames = 917 kbit/s"),
            "{refusal}"
        );
        // At 500 kbit/s the 500 Hz IMU does not fit either.
        assert!(Budget::of(rates(500.0), 500_000).refusal().is_some());
    }

    #[test]
    fn bitrates_are_checked() {
        assert!(CanBusConfig::default().validate().is_ok());
        for bad in [0, 5_000, 2_000_000, 300_000 + 1] {
            let config = CanBusConfig {
                bitrate_bps: bad,
                ..Default::default()
            };
            assert!(config.validate().is_err(), "{bad}");
        }
    }
}
