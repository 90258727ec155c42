//! The CAN bus as a real one: a bitrate, frames of their exact length on the wire
//! ([`mod@frame_bits`]), arbitration by identifier ([`arbiter`]), and in a run the time each
//! frame reaches the other node and the load it puts on the bus ([`timing`]). mcast and vcan
//! carry any number of frames at once; this is what a 1 Mbit/s bus would have made of them.
//!
//! `[can_bus]` of the bench's TOML: `bitrate_bps` (default 1 000 000, classic CAN from
//! 10 000), `data_bitrate_bps` for CAN FD (its data phase, e.g. 5 000 000: the bench sends
//! DroneCAN FD), `ideal = true` for the bus without timing (a study's switch). A configuration the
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
    /// Bits per second (classic CAN, or CAN FD's arbitration phase: 10 000 to 1 000 000,
    /// dividing 10¹²). Default 1 000 000.
    pub bitrate_bps: u64,
    /// CAN FD: the data phase's bitrate (above `bitrate_bps`, up to 8 000 000, dividing
    /// 10¹²). The bench then sends DroneCAN FD, and the vehicle answers in kind. Default
    /// none: classic CAN.
    pub data_bitrate_bps: Option<u64>,
    /// Every frame delivered the moment it is sent, no load counted. Default false.
    pub ideal: bool,
}

impl Default for CanBusConfig {
    fn default() -> Self {
        Self {
            bitrate_bps: 1_000_000,
            data_bitrate_bps: None,
            ideal: false,
        }
    }
}

impl CanBusConfig {
    /// Checks the bitrates.
    pub fn validate(&self) -> Result<(), String> {
        let divides = |bps: u64| bps > 0 && PS_PER_S.is_multiple_of(bps);
        if !(10_000..=1_000_000).contains(&self.bitrate_bps) || !divides(self.bitrate_bps) {
            return Err(format!(
                "bitrate_bps must be a CAN bitrate from 10000 to 1000000 that divides 10^12 (125000, 250000, 500000, 1000000, ...), not {}",
                self.bitrate_bps
            ));
        }
        if let Some(data) = self.data_bitrate_bps
            && (data <= self.bitrate_bps || data > 8_000_000 || !divides(data))
        {
            return Err(format!(
                "data_bitrate_bps must be a CAN FD data bitrate above bitrate_bps ({}) and at most 8000000 that divides 10^12 (2000000, 4000000, 5000000, 8000000), not {data}",
                self.bitrate_bps
            ));
        }
        Ok(())
    }

    /// Whether the bus is CAN FD.
    pub fn is_fd(&self) -> bool {
        self.data_bitrate_bps.is_some()
    }
}

/// The traffic a run puts on the bus, frame by frame, at the configured rates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Budget {
    /// The bus.
    pub bus: CanBusConfig,
    /// The share of the bus's time the frames take without stuff bits, 0 to 1 (and beyond:
    /// the bus cannot carry it).
    pub nominal_load: f64,
    /// The same were every frame stuffed as much as its bits allow.
    pub worst_load: f64,
    /// By data type: (name, transfers per second, frames a transfer, share of the bus's time
    /// without stuff bits).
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
    /// The budget of `rates` on `bus`, from the frames our nodes send (in CAN FD on an FD
    /// bus: the vehicle answers in the bench's kind).
    pub fn of(rates: Rates, bus: CanBusConfig) -> Self {
        let fd = bus.is_fd();
        let mut bench = Transmitter::new(NodeId::new(100).expect("a node ID")).with_fd(fd);
        let mut vehicle = Transmitter::new(NodeId::new(10).expect("a node ID")).with_fd(fd);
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
        let bit_s = 1.0 / bus.bitrate_bps as f64;
        let data_bit_s = 1.0 / bus.data_bitrate_bps.unwrap_or(bus.bitrate_bps) as f64;
        // A frame's time without its stuff bits, and with the most its bits allow (the extra
        // ones counted at the nominal bitrate).
        let times = |f: &CanFrame| {
            let b = frame_bits(f);
            let nominal_phase_stuff = b.stuff - b.fixed_stuff - b.data_phase_stuff;
            let nominal = f64::from(b.with_intermission - b.data_phase - nominal_phase_stuff)
                * bit_s
                + f64::from(b.data_phase - b.data_phase_stuff) * data_bit_s;
            let most = nominal + f64::from((b.stuffed_region - 1) / 4) * bit_s;
            (nominal, most)
        };
        let mut nominal = 0.0;
        let mut worst = 0.0;
        let mut by_type = Vec::new();
        for (name, hz, frames) in kinds {
            let (t, most) = frames
                .iter()
                .map(times)
                .fold((0.0, 0.0), |(a, b), (t, m)| (a + t, b + m));
            nominal += hz * t;
            worst += hz * most;
            by_type.push((name, hz, frames.len(), hz * t));
        }
        Self {
            bus,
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
            .map(|(name, hz, frames, share)| {
                let short = name.rsplit('.').next().unwrap_or(name);
                let plural = if *frames == 1 { "" } else { "s" };
                format!(
                    "{short} {hz:.0}/s x {frames} frame{plural} = {:.1} %",
                    100.0 * share
                )
            })
            .collect();
        let bus = match self.bus.data_bitrate_bps {
            Some(data) => format!(
                "CAN FD bus at {} kbit/s, data at {} kbit/s,",
                self.bus.bitrate_bps / 1000,
                data / 1000
            ),
            None => format!("CAN bus at {} kbit/s", self.bus.bitrate_bps / 1000),
        };
        format!(
            "the {bus} would be {:.0} % loaded ({:.0} % with the most stuff bits): {}",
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
        let classic = |bitrate_bps| CanBusConfig {
            bitrate_bps,
            ..Default::default()
        };
        let at_500 = Budget::of(rates(500.0), classic(1_000_000));
        // By hand: RawIMU, 47 bytes and the 2-byte CRC in 7 full frames of 131 bits; the
        // command, 4 × 14 bits in 1 frame of 8 bytes (131): 500 × 8 × 131 = 524 kbit/s.
        let imu_and_command: f64 = at_500.by_type[..2].iter().map(|t| t.3).sum();
        assert!((imu_and_command - 500.0 * 8.0 * 131.0 / 1e6).abs() < 1e-9);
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
        let at_1k = Budget::of(rates(1000.0), classic(1_000_000));
        let refusal = at_1k.refusal().expect("1 kHz does not fit");
        assert!(
            refusal.contains("RawIMU 1000/s x 7 frames = 91.7 %"),
            "{refusal}"
        );
        // At 500 kbit/s the 500 Hz IMU does not fit either.
        assert!(
            Budget::of(rates(500.0), classic(500_000))
                .refusal()
                .is_some()
        );
    }

    #[test]
    fn can_fd_at_1_and_5_mbit_carries_the_1_khz_imu_in_one_frame() {
        let fd = CanBusConfig {
            data_bitrate_bps: Some(5_000_000),
            ..Default::default()
        };
        let budget = Budget::of(rates(1000.0), fd);
        let figures = budget.figures();
        assert!(
            budget.refusal().is_none() && budget.warning().is_none(),
            "{figures}"
        );
        assert_eq!(budget.by_type[0].2, 1, "RawIMU in one frame");
        assert!((0.2..0.5).contains(&budget.nominal_load), "{figures}");
        assert!(
            figures.starts_with("the CAN FD bus at 1000 kbit/s, data at 5000 kbit/s,"),
            "{figures}"
        );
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
        for (data, ok) in [
            (5_000_000, true),
            (8_000_000, true),
            (1_000_000, false),
            (10_000_000, false),
            (3_000_000, false),
        ] {
            let config = CanBusConfig {
                data_bitrate_bps: Some(data),
                ..Default::default()
            };
            assert_eq!(config.validate().is_ok(), ok, "{data}");
        }
    }
}
