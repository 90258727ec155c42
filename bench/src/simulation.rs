//! The simulated world as one pure object: the quadrotor's dynamics and its sensors on one
//! schedule of simulation time. The bench's node feeds it ESC commands and publishes what it
//! returns; it never reads a clock.
//!
//! Schedule: an IMU sample every 1/`imu.rate_hz` (the control step of the vehicle), a range
//! reading with the IMU sample when one is due, and a whole number of rigid-body steps of at
//! most 1/`physics_rate_hz` between two IMU samples.

use protocol::SimTime;
use protocol::airframe::Airframe;
use protocol::dronecan::msg::{EscRawCommand, EscStatus, RangeMeasurement, RawImu};
use protocol::link::bench::VehicleTruth;
use thiserror::Error;

use crate::camera::World;
use crate::config::BenchConfig;
use crate::dynamics::{Contact, DynamicsError, GroundEvent, Plant, Quadrotor};
use crate::sensors::{ImuModel, RangeSensor, SensorError};

/// A simulation that cannot be built or stepped.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimulationError {
    /// The dynamics refused.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A sensor model refused.
    #[error(transparent)]
    Sensor(#[from] SensorError),
    /// A rate that gives no usable period.
    #[error("{0}")]
    Schedule(String),
    /// A spread of the plant out of range.
    #[error("{0}")]
    Plant(String),
}

/// What the sensors read at one IMU sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The sample time.
    pub t: SimTime,
    /// The range reading, when one is due (published before the IMU sample).
    pub range: Option<RangeMeasurement>,
    /// The IMU sample.
    pub imu: RawImu,
}

/// The world: dynamics, sensors, and simulation time.
#[derive(Debug, Clone)]
pub struct Simulation {
    quad: Quadrotor,
    plant: Plant,
    world: World,
    imu: ImuModel,
    range: RangeSensor,
    now: SimTime,
    imu_period_us: u64,
    range_period_us: u64,
    physics_steps: u32,
    next_range: SimTime,
}

fn period_us(rate_hz: f64, what: &str) -> Result<u64, SimulationError> {
    let period = (1e6 / rate_hz).round();
    if rate_hz.is_finite() && rate_hz > 0.0 && (1.0..=1e7).contains(&period) {
        Ok(period as u64)
    } else {
        Err(SimulationError::Schedule(format!(
            "{what} of {rate_hz} Hz gives no period between 1 µs and 10 s"
        )))
    }
}

impl Simulation {
    /// The vehicle on the floor at the origin, rotors stopped, sensors seeded from `seed`
    /// (the IMU and the range sensor each get their own stream). The airframe flown is
    /// drawn around `airframe`, the vehicle's belief, by `config.plant` and the seed; the
    /// range sensor sees `config.world`.
    pub fn new(
        airframe: &Airframe,
        config: &BenchConfig,
        seed: u64,
    ) -> Result<Self, SimulationError> {
        let imu_period_us = period_us(config.imu.rate_hz, "imu.rate_hz")?;
        let range_period_us = period_us(config.range.rate_hz, "range.rate_hz")?;
        let physics_period_us = period_us(config.physics_rate_hz, "physics_rate_hz")?;
        let physics_steps = imu_period_us.div_ceil(physics_period_us).max(1) as u32;
        config.plant.validate().map_err(SimulationError::Plant)?;
        let plant = config.plant.draw(airframe, seed);
        Ok(Self {
            quad: Quadrotor::new(&plant.airframe)?
                .with_rotor_thrust_scale(plant.rotor_thrust_scale)?
                .with_crash_limits(config.crash)?,
            plant,
            world: config.world.clone(),
            imu: ImuModel::new(config.imu, seed)?,
            range: RangeSensor::new(config.range, seed ^ 0x5EED_0000_0000_0001)?,
            now: SimTime::ZERO,
            imu_period_us,
            range_period_us,
            physics_steps,
            next_range: SimTime::ZERO,
        })
    }

    /// The plant flown.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The current simulation time.
    pub fn now(&self) -> SimTime {
        self.now
    }

    /// The time between two IMU samples, µs.
    pub fn imu_period_us(&self) -> u64 {
        self.imu_period_us
    }

    /// Reads the sensors at the current time. Call it once per time step.
    pub fn sample(&mut self) -> Sample {
        let t = self.now;
        let range = (t >= self.next_range).then(|| {
            self.next_range = t + std::time::Duration::from_micros(self.range_period_us);
            self.range.measure(
                t,
                self.quad.position_m(),
                &self.quad.attitude(),
                &self.world,
            )
        });
        let imu = self.imu.sample(
            t,
            self.quad.body_rates_rad_s().into(),
            self.quad.specific_force_body_m_s2().into(),
            self.imu_period_us as f64 * 1e-6,
        );
        Sample { t, range, imu }
    }

    /// Holds `commands` on the ESCs up to the next IMU sample time; returns the floor
    /// events of the interval.
    pub fn advance(&mut self, commands: [i16; 4]) -> Result<Vec<GroundEvent>, SimulationError> {
        self.quad.set_esc_commands(commands);
        let dt_s = self.imu_period_us as f64 * 1e-6 / f64::from(self.physics_steps);
        let mut events = Vec::new();
        for _ in 0..self.physics_steps {
            if let Some(event) = self.quad.step(dt_s)? {
                events.push(event);
            }
        }
        self.now = self.now + std::time::Duration::from_micros(self.imu_period_us);
        Ok(events)
    }

    /// The vehicle's true state now.
    pub fn truth(&self) -> VehicleTruth {
        let e = self.quad.euler_angles();
        VehicleTruth {
            t_us: self.now,
            position_m: self.quad.position_m().into(),
            velocity_m_s: self.quad.velocity_m_s().into(),
            attitude_rad: [e.roll_rad, e.pitch_rad, e.yaw_rad],
            body_rates_rad_s: self.quad.body_rates_rad_s().into(),
            esc_commands: self.quad.esc_commands(),
        }
    }

    /// The vehicle's contact with the floor.
    pub fn contact(&self) -> Contact {
        self.quad.contact()
    }

    /// What the four ESCs report: rotor speed in rpm and demand in percent; voltage,
    /// current and temperature are not simulated (NaN, as the DSDL asks for unknowns).
    pub fn esc_status(&self) -> [EscStatus; 4] {
        let speeds = self.quad.rotor_speeds_rad_s();
        let commands = self.quad.esc_commands();
        std::array::from_fn(|i| EscStatus {
            error_count: 0,
            voltage: f32::NAN,
            current: f32::NAN,
            temperature: f32::NAN,
            rpm: (speeds[i] * 60.0 / std::f64::consts::TAU).round() as i32,
            power_rating_pct: (f64::from(commands[i].max(0)) * 100.0
                / f64::from(EscRawCommand::CMD_MAX))
            .round() as u8,
            esc_index: i as u8,
        })
    }

    /// The ESC command that holds the vehicle in the air.
    pub fn hover_esc_command(&self) -> i16 {
        self.quad.hover_esc_command()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sim(seed: u64) -> Simulation {
        Simulation::new(&Airframe::default(), &BenchConfig::default(), seed).unwrap()
    }

    /// The vehicle's own airframe, flown exactly.
    fn ideal(seed: u64) -> Simulation {
        let mut config = BenchConfig::default();
        config.plant.randomize = false;
        Simulation::new(&Airframe::default(), &config, seed).unwrap()
    }

    #[test]
    fn the_plant_is_drawn_around_the_belief_unless_ideal() {
        let belief = Airframe::default();
        assert_eq!(ideal(1).plant().airframe, belief);
        let drawn = &sim(1).plant().airframe.clone();
        assert_ne!(*drawn, belief);
        assert_eq!(*drawn, sim(1).plant().airframe);
        assert_ne!(*drawn, sim(2).plant().airframe);
        assert!((drawn.mass_kg / belief.mass_kg - 1.0).abs() < 0.15);
        let mut bad = BenchConfig::default();
        bad.plant.mass = 2.0;
        let error = Simulation::new(&belief, &bad, 1).unwrap_err().to_string();
        assert!(error.contains("plant.mass"), "{error}");
    }

    #[test]
    fn the_sonar_sees_a_box_under_the_vehicle() {
        let mut config = BenchConfig::default();
        config.plant.randomize = false;
        config.range.noise_sigma_m = 0.0;
        // A box 0.5 m tall under the start.
        config.world.boxes = vec![crate::camera::AxisBox::new(
            [-0.5, -0.5, -0.5],
            [0.5, 0.5, 0.0],
        )];
        let mut s = Simulation::new(&Airframe::default(), &config, 1).unwrap();
        let mut lifted = false;
        for _ in 0..400 {
            let sample = s.sample();
            if let Some(range) = sample.range {
                let altitude_m = -s.truth().position_m[2];
                if (1.0..3.0).contains(&altitude_m) {
                    assert_eq!(
                        range.reading_type,
                        RangeMeasurement::READING_TYPE_VALID_RANGE
                    );
                    assert!((f64::from(range.range) - (altitude_m - 0.5)).abs() < 0.02);
                    lifted = true;
                }
            }
            s.advance([8191; 4]).unwrap();
        }
        assert!(lifted);
    }

    #[test]
    fn the_schedule_has_imu_every_2_ms_and_range_every_20_ms() {
        let mut s = sim(1);
        let mut ranges = 0;
        for k in 0..100u64 {
            let sample = s.sample();
            assert_eq!(sample.t.as_micros(), k * 2000);
            assert_eq!(sample.imu.timestamp.usec, k * 2000);
            ranges += usize::from(sample.range.is_some());
            assert_eq!(sample.range.is_some(), k % 10 == 0, "k = {k}");
            s.advance([0; 4]).unwrap();
        }
        assert_eq!(ranges, 10);
        assert_eq!(s.now().as_micros(), 200_000);
    }

    #[test]
    fn at_rest_on_the_floor_the_sensors_read_gravity_and_the_floor() {
        let mut s = sim(2);
        let sample = s.sample();
        let az = sample.imu.accelerometer_latest[2];
        assert!((az + 9.8).abs() < 0.3, "{az}");
        let range = sample.range.unwrap();
        assert_eq!(range.reading_type, RangeMeasurement::READING_TYPE_TOO_CLOSE);
        assert_eq!(s.contact(), Contact::OnGround);
    }

    #[test]
    fn the_same_seed_and_commands_give_the_same_run() {
        let run = |seed| {
            let mut s = sim(seed);
            let hover = s.hover_esc_command() + 200;
            let mut out = Vec::new();
            for _ in 0..500 {
                out.push(format!("{:?}", s.sample()));
                s.advance([hover; 4]).unwrap();
                out.push(format!("{:?}", s.truth()));
            }
            out
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn full_thrust_lifts_off() {
        let mut s = sim(3);
        let mut events = Vec::new();
        for _ in 0..100 {
            s.sample();
            events.extend(s.advance([8191; 4]).unwrap());
        }
        assert_eq!(events, vec![GroundEvent::LiftOff]);
        assert!(s.truth().position_m[2] < -0.1);
    }

    #[test]
    fn the_escs_report_rotor_speed_and_demand() {
        let mut s = ideal(4);
        let hover = s.hover_esc_command();
        for _ in 0..250 {
            s.sample();
            s.advance([hover; 4]).unwrap();
        }
        let hover_rpm =
            Airframe::default().hover_rotor_speed_rad_s() * 60.0 / std::f64::consts::TAU;
        for (i, status) in s.esc_status().iter().enumerate() {
            assert_eq!(usize::from(status.esc_index), i);
            assert!(
                (f64::from(status.rpm) - hover_rpm).abs() < 5.0,
                "{status:?}"
            );
            assert_eq!(status.power_rating_pct, 54);
            assert!(status.voltage.is_nan());
        }
    }

    #[test]
    fn bad_rates_are_errors() {
        let mut config = BenchConfig::default();
        config.imu.rate_hz = 0.0;
        assert!(Simulation::new(&Airframe::default(), &config, 1).is_err());
    }
}
