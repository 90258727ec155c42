//! The flight controller: one control step per IMU sample, on that sample's timestamp.
//! Estimators → mode machine → attitude (eq. 33–35) and altitude (eq. 38, tilt-compensated)
//! laws → mixer. The speed loop of eq. 40 sets θ_ref and φ_ref from the ground station's
//! flow measurements (held between frames, [`crate::guidance`]): towards its references in
//! displacement, towards zero flow (holding position) in hover, taking off and landing (the
//! ground station takes the divergence out of the flow, eq. 9); with no fresh measurement
//! (no ground station, a link loss, below the guidance's least altitude) they are zero. In
//! the ground station's frontal state the anti-collision law of eq. 41 adds its prevention
//! pitch; without a fresh η there it cannot, so the vehicle holds position instead of
//! flying ahead (an event says when, and when η is back).
//! Pure: the node gives it messages and sends what it returns.

use protocol::SimTime;
use protocol::dronecan::msg::{RangeMeasurement, RawImu};
use protocol::link::CameraId;
use protocol::link::gcs_to_vehicle::{Command, Guidance, NavState, OperatorCommand};
use protocol::link::vehicle_to_gcs::{CommandAck, Failsafe, FlightMode, LoopStats, Telemetry};

use crate::altitude_estimator::{AltitudeEstimate, AltitudeEstimator, vertical_accel_up_m_s2};
use crate::commands::{CommandGate, Verdict};
use crate::config::VehicleConfig;
use crate::control::altitude::{tilt_compensated_n, vertical_thrust_n};
use crate::control::altitude_trim::AltitudeTrim;
use crate::control::anti_collision::prevented_pitch_rad;
use crate::control::attitude::{AttitudeReference, angle_errors_rad, torques_nm};
use crate::control::attitude_trim::AttitudeTrim;
use crate::control::flow_prediction::{TiltIntegral, drag_per_s};
use crate::control::flow_speed::FlowSpeedController;
use crate::control::level_observer::LevelObserver;
use crate::control::mixer::{Mixer, Wrench};
use crate::control::position_hold::PositionHold;
use crate::estimator::{AttitudeEstimate, AttitudeEstimator, ImuSample};
use crate::failsafe::{ImuGapWatch, SilenceAction, SilenceWatch};
use crate::guidance::GuidanceHold;
use crate::modes::{ModeRequest, Modes};

/// Something worth a line in the log and, later, an event on the link.
#[derive(Debug, Clone, PartialEq)]
pub enum FlightEvent {
    /// The mode changed.
    Mode {
        /// When.
        t: SimTime,
        /// From.
        from: FlightMode,
        /// To.
        to: FlightMode,
    },
    /// An uplink message was refused (replayed, out of date).
    Rejected {
        /// When.
        t: SimTime,
        /// Why.
        reason: String,
    },
    /// The frontal displacement held (`held`) because η had gone stale, or let go again.
    FrontalHold {
        /// When.
        t: SimTime,
        /// Held from now on, or let go.
        held: bool,
    },
    /// A failsafe took over (or, with `Failsafe::None`, ended).
    Failsafe {
        /// When.
        t: SimTime,
        /// Which.
        failsafe: Failsafe,
        /// Why, in words.
        reason: String,
    },
}

/// The state a telemetry message reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightStatus {
    /// Time of the last control step.
    pub t: SimTime,
    /// Attitude estimate.
    pub attitude: AttitudeEstimate,
    /// Altitude estimate.
    pub altitude: AltitudeEstimate,
    /// Mode.
    pub mode: FlightMode,
    /// Failsafe in force.
    pub failsafe: Failsafe,
    /// Counters.
    pub stats: LoopStats,
}

/// The vehicle's control logic.
#[derive(Debug, Clone)]
pub struct FlightController {
    config: VehicleConfig,
    attitude_estimator: AttitudeEstimator,
    altitude_estimator: AltitudeEstimator,
    flow_speed: FlowSpeedController,
    trim: AttitudeTrim,
    altitude_trim: AltitudeTrim,
    guidance: GuidanceHold,
    tilt: TiltIntegral,
    level: LevelObserver,
    position_hold: PositionHold,
    mixer: Mixer,
    modes: Modes,
    gaps: ImuGapWatch,
    link: SilenceWatch,
    /// When the last valid uplink message was applied.
    link_heard_at: Option<SimTime>,
    guidance_watch: SilenceWatch,
    /// When the uplink came back after a loss: the guidance watch counts from then.
    link_back_at: Option<SimTime>,
    commands_gate: CommandGate,
    attitude: AttitudeEstimate,
    yaw_ref_rad: f64,
    failsafe: Failsafe,
    last_t: Option<SimTime>,
    clock: SimTime,
    commands: [i16; 4],
    stats: LoopStats,
    events: Vec<FlightEvent>,
    /// Holding the frontal displacement for want of a fresh η.
    frontal_held: bool,
}

impl FlightController {
    /// A disarmed controller for `config` (already validated by [`VehicleConfig::load`]).
    pub fn new(config: VehicleConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(Self {
            attitude_estimator: AttitudeEstimator::new(config.estimator.clone())
                .map_err(|e| e.to_string())?,
            altitude_estimator: AltitudeEstimator::new(config.altitude_estimator.clone())
                .map_err(|e| e.to_string())?,
            flow_speed: FlowSpeedController::new(config.flow_speed).map_err(|e| e.to_string())?,
            trim: AttitudeTrim::default(),
            altitude_trim: AltitudeTrim::default(),
            guidance: GuidanceHold::new(config.guidance, drag_per_s(&config.airframe)),
            tilt: TiltIntegral::new(config.guidance.max_age_s),
            level: LevelObserver::new(config.level_observer, drag_per_s(&config.airframe)),
            position_hold: PositionHold::new(config.position_hold),
            mixer: Mixer::new(&config.airframe).map_err(|e| e.to_string())?,
            modes: Modes::new(config.modes).map_err(|e| e.to_string())?,
            gaps: ImuGapWatch::new(&config.failsafe),
            link: SilenceWatch::link(&config.failsafe),
            link_heard_at: None,
            guidance_watch: SilenceWatch::guidance(&config.failsafe),
            link_back_at: None,
            commands_gate: CommandGate::default(),
            attitude: AttitudeEstimate::default(),
            yaw_ref_rad: 0.0,
            failsafe: Failsafe::None,
            last_t: None,
            clock: SimTime::ZERO,
            commands: [0; 4],
            stats: LoopStats::default(),
            events: Vec::new(),
            frontal_held: false,
            config,
        })
    }

    /// The time of the last IMU sample, if any.
    pub fn now(&self) -> Option<SimTime> {
        self.last_t
    }

    /// Starts the control step at `t`: what is applied before [`FlightController::on_imu`]
    /// (uplink commands) takes effect, and is stamped, at this step's time.
    pub fn begin_step(&mut self, t: SimTime) {
        self.clock = self.clock.max(t);
    }

    /// Applies a mode request; refused requests say why.
    pub fn request(&mut self, request: ModeRequest) -> Result<FlightMode, String> {
        let from = self.modes.mode();
        let altitude_m = self.altitude_estimator.estimate().altitude_m;
        let to = self.modes.request(request, altitude_m)?;
        if matches!(request, ModeRequest::TakeOff { .. }) && from == FlightMode::Armed {
            self.yaw_ref_rad = self.attitude.yaw_rad;
        }
        if request == ModeRequest::Kill {
            self.set_failsafe(Failsafe::Killed, "killed by the operator".into());
        } else if request == ModeRequest::Arm {
            self.failsafe = Failsafe::None;
        }
        self.note_mode(from, to);
        Ok(to)
    }

    /// Applies an operator command at the vehicle's current time and returns its ack (also
    /// reported in telemetry). Resends are acknowledged again without acting twice.
    pub fn on_command(&mut self, command: &OperatorCommand) -> Option<CommandAck> {
        let now = self.clock;
        match self
            .commands_gate
            .judge(command, now, self.config.failsafe.max_command_age_s)
        {
            Verdict::Resent(ack) => Some(ack),
            Verdict::Refused(reason) => {
                self.stats.link_rejected += 1;
                self.events.push(FlightEvent::Rejected { t: now, reason });
                None
            }
            Verdict::Apply => {
                let request = match command.command {
                    Command::Arm => ModeRequest::Arm,
                    Command::TakeOff { altitude_m } => ModeRequest::TakeOff { altitude_m },
                    Command::Start => ModeRequest::Start,
                    Command::Stop => ModeRequest::Land,
                    Command::Kill => ModeRequest::Kill,
                };
                let ack = match self.request(request) {
                    Ok(_) => CommandAck {
                        seq: command.seq,
                        accepted: true,
                        reason: String::new(),
                    },
                    Err(reason) => CommandAck {
                        seq: command.seq,
                        accepted: false,
                        reason,
                    },
                };
                self.commands_gate.acked(ack.clone());
                Some(ack)
            }
        }
    }

    /// Takes the ground station's guidance (applied at the current step); false when it is
    /// older than the guidance held and was ignored.
    pub fn on_guidance(&mut self, guidance: &Guidance) -> bool {
        let applied = self.guidance.on_guidance(guidance);
        // A flow measured in this frame (not the Kalman filter's prediction), in flight where
        // the loop uses it: the level observer compares it with the last, the position hold
        // integrates it.
        let depth_m = self.altitude_estimator.estimate().height_above_surface_m();
        if applied
            && self.flying()
            && depth_m >= self.config.guidance.min_altitude_m
            && guidance.camera == CameraId::Down
            && guidance.staleness_us == 0
            && let (Some(x), Some(y), Some(f)) = (
                guidance.flow_x_px_s,
                guidance.flow_y_px_s,
                guidance.down_focal_px,
            )
        {
            self.level
                .on_flow(guidance.capture_us, (x, y), &self.tilt, f, depth_m);
            self.position_hold
                .on_flow(guidance.capture_us, (x, y), f, depth_m);
        }
        applied
    }

    /// A malformed or unusable uplink message was dropped.
    pub fn uplink_rejected(&mut self) {
        self.stats.link_rejected += 1;
    }

    /// A valid uplink message (command, guidance or heartbeat) was applied now: the link to
    /// the ground station is alive.
    pub fn uplink_heard(&mut self) {
        let now = self.clock;
        self.link_heard_at = Some(now);
        if self.link.check(now, self.link_heard_at, true) == Some(SilenceAction::Recovered) {
            self.link_back_at = Some(now);
            let altitude_m = self.altitude_estimator.estimate().altitude_m;
            let from = self.modes.mode();
            if matches!(
                self.failsafe,
                Failsafe::LinkLostLand | Failsafe::LinkLostHover
            ) {
                // Only a landing the link loss started is called off; the operator's stands.
                if from == FlightMode::Landing && self.failsafe == Failsafe::LinkLostLand {
                    let _ = self.modes.request(ModeRequest::Hold, altitude_m);
                    self.note_mode(from, self.modes.mode());
                }
                self.failsafe = Failsafe::None;
                self.events.push(FlightEvent::Failsafe {
                    t: now,
                    failsafe: Failsafe::None,
                    reason: "uplink back: hovering, waiting for the operator".into(),
                });
            }
        }
    }

    /// In an airborne mode (taking off, hovering, in displacement, landing).
    fn flying(&self) -> bool {
        !matches!(self.modes.mode(), FlightMode::Disarmed | FlightMode::Armed)
    }

    fn check_link(&mut self, t: SimTime) {
        let flying = self.flying();
        let Some(action) = self.link.check(t, self.link_heard_at, true) else {
            return;
        };
        if !flying {
            return;
        }
        let altitude_m = self.altitude_estimator.estimate().altitude_m;
        let from = self.modes.mode();
        let (request, failsafe, reason) = match action {
            SilenceAction::Hover => (
                ModeRequest::Hold,
                Failsafe::LinkLostHover,
                format!(
                    "no uplink for {:.1} s: hovering",
                    self.config.failsafe.link_hover_after_s
                ),
            ),
            SilenceAction::Land => (
                ModeRequest::Land,
                Failsafe::LinkLostLand,
                format!(
                    "no uplink for {:.1} s: landing",
                    self.config.failsafe.link_land_after_s
                ),
            ),
            SilenceAction::Recovered => return,
        };
        if self.modes.request(request, altitude_m).is_ok() {
            self.note_mode_at(t, from, self.modes.mode());
        }
        self.set_failsafe(failsafe, reason);
    }

    fn check_guidance(&mut self, t: SimTime) {
        let mode = self.modes.mode();
        let watching = matches!(mode, FlightMode::Hovering | FlightMode::Displacement)
            && !self.link.state().lost();
        let fresh_since = self
            .guidance
            .flow_captured()
            .map(|c| self.link_back_at.map_or(c, |back| back.max(c)));
        let Some(action) = self.guidance_watch.check(t, fresh_since, watching) else {
            return;
        };
        let ours = matches!(
            self.failsafe,
            Failsafe::GuidanceLostHover | Failsafe::GuidanceLostLand
        );
        let altitude_m = self.altitude_estimator.estimate().altitude_m;
        let c = self.config.failsafe;
        let (request, failsafe, reason) = match action {
            SilenceAction::Hover if self.failsafe == Failsafe::None => (
                ModeRequest::Hold,
                Failsafe::GuidanceLostHover,
                format!(
                    "no fresh flow from the ground station for {:.1} s: hovering",
                    c.guidance_hover_after_s
                ),
            ),
            SilenceAction::Land if ours => (
                ModeRequest::Land,
                Failsafe::GuidanceLostLand,
                format!(
                    "no fresh flow from the ground station for {:.1} s: landing",
                    c.guidance_land_after_s
                ),
            ),
            SilenceAction::Recovered if ours => {
                // Only a landing this watch started is called off; the operator's stands.
                if mode == FlightMode::Landing && self.failsafe == Failsafe::GuidanceLostLand {
                    let _ = self.modes.request(ModeRequest::Hold, altitude_m);
                    self.note_mode_at(t, mode, self.modes.mode());
                }
                self.set_failsafe(
                    Failsafe::None,
                    "fresh flow from the ground station again: hovering, waiting for the operator"
                        .into(),
                );
                return;
            }
            _ => return,
        };
        if self.modes.request(request, altitude_m).is_ok() {
            self.note_mode_at(t, mode, self.modes.mode());
        }
        self.set_failsafe(failsafe, reason);
    }

    /// The telemetry message of the last control step.
    pub fn telemetry(&self, seq: u64) -> Telemetry {
        let s = self.status();
        Telemetry {
            t_us: s.t,
            seq,
            attitude_rad: [
                s.attitude.roll_rad,
                s.attitude.pitch_rad,
                s.attitude.yaw_rad,
            ],
            body_rates_rad_s: s.attitude.rates_rad_s,
            altitude_m: s.altitude.height_above_surface_m(),
            vertical_speed_m_s: s.altitude.vertical_speed_m_s,
            mode: s.mode,
            armed: !matches!(s.mode, FlightMode::Disarmed),
            failsafe: s.failsafe,
            last_command: self.commands_gate.last_ack().cloned(),
            loop_stats: s.stats,
        }
    }

    /// Takes a range reading. Readings out of the sensor's range are not fused: TOO_CLOSE
    /// counts as the sensor's minimum, TOO_FAR and undefined readings are skipped.
    pub fn on_range(&mut self, m: &RangeMeasurement) {
        let range_m = match m.reading_type {
            RangeMeasurement::READING_TYPE_VALID_RANGE => f64::from(m.range),
            // Closer than the sensor sees: at most its minimum (float16 may round it below).
            RangeMeasurement::READING_TYPE_TOO_CLOSE => self.config.altitude_estimator.min_range_m,
            _ => return,
        };
        if self
            .altitude_estimator
            .update_range(range_m, self.attitude.roll_rad, self.attitude.pitch_rad)
            .is_err()
        {
            self.stats.range_rejected = self.altitude_estimator.rejected();
        }
    }

    /// One control step on an IMU sample; returns the ESC commands to send (exactly one set
    /// per sample, the previous one again when the sample is rejected).
    pub fn on_imu(&mut self, m: &RawImu) -> [i16; 4] {
        let t = SimTime::from_micros(m.timestamp.usec);
        let sample = ImuSample {
            t,
            gyro_rad_s: m.rate_gyro_latest.map(f64::from),
            accel_m_s2: m.accelerometer_latest.map(f64::from),
        };
        self.attitude_estimator
            .set_resting(self.modes.mode() == FlightMode::Disarmed);
        // Off the floor as the trim reckons it (the last step's altitude).
        self.attitude_estimator.set_airborne(
            self.flying()
                && self.altitude_estimator.estimate().altitude_m
                    > self.config.attitude_trim.min_altitude_m,
        );
        let attitude = match self.attitude_estimator.update(&sample) {
            Ok(a) => a,
            Err(_) => {
                self.stats.imu_rejected = self.attitude_estimator.rejected();
                return self.commands;
            }
        };
        if let Some(last) = self.last_t {
            let gap = t.as_micros().saturating_sub(last.as_micros());
            self.stats.max_step_gap_us = self.stats.max_step_gap_us.max(gap);
        }
        self.last_t = Some(t);
        self.clock = self.clock.max(t);
        self.stats.control_steps += 1;
        self.attitude = attitude;
        if let Some(gap_us) = self.gaps.sample(t)
            && self.modes.mode() != FlightMode::Disarmed
        {
            self.cut(
                t,
                Failsafe::ImuLost,
                format!("IMU samples jumped {gap_us} µs"),
            );
        }

        self.check_link(t);
        self.check_guidance(t);
        let accel_up =
            vertical_accel_up_m_s2(attitude.accel_m_s2, attitude.roll_rad, attitude.pitch_rad);
        if self
            .altitude_estimator
            .predict(accel_up, attitude.dt_s)
            .is_err()
        {
            self.stats.range_rejected = self.altitude_estimator.rejected();
        }
        self.tilt.push(t, attitude.roll_rad, attitude.pitch_rad);
        self.modes
            .climb(self.guidance.climb_rate_m_s(t), attitude.dt_s);
        let altitude = self.altitude_estimator.estimate();
        let from = self.modes.mode();
        let out = self.modes.update(
            attitude.dt_s,
            altitude.altitude_m,
            altitude.height_above_surface_m(),
            altitude.vertical_speed_m_s,
        );
        self.note_mode(from, out.mode);

        self.commands = if out.motors_on {
            let displacing = out.mode == FlightMode::Displacement;
            let frontal = displacing && self.guidance.state() == Some(NavState::Frontal);
            let eta_per_s = self.guidance.eta_per_s(t);
            // Flying ahead blind is not flying ahead: without a fresh η, eq. 41 cannot
            // brake, so the frontal displacement holds position until η comes back.
            let held = frontal && eta_per_s.is_none();
            if held != self.frontal_held {
                self.frontal_held = held;
                self.events.push(FlightEvent::FrontalHold { t, held });
            }
            // The flows are of the surface under the vehicle, at this depth.
            let depth_m = altitude.height_above_surface_m();
            // In every airborne mode, taking off and landing too: the attitude estimate
            // drifts after a hard braking, and with no flow to hold on, so would the vehicle.
            let input = self.guidance.flow_input(
                t,
                depth_m,
                !displacing || held,
                &self.tilt,
                self.level.level(),
            );
            let input = self
                .position_hold
                .apply(input, self.guidance.focal_px(), depth_m);
            let tilt = self.flow_speed.update(&input, attitude.dt_s, depth_m);
            let pitch_rad = if frontal {
                prevented_pitch_rad(
                    &self.config.anti_collision,
                    tilt.pitch_rad,
                    eta_per_s,
                    self.config.flow_speed.max_tilt_rad,
                )
            } else {
                tilt.pitch_rad
            };
            let reference = AttitudeReference {
                roll_rad: tilt.roll_rad,
                pitch_rad,
                yaw_rad: self.yaw_ref_rad,
            };
            let trim_nm = self.trim.update(
                &self.config.attitude_trim,
                angle_errors_rad(&attitude, &reference),
                attitude.dt_s,
                altitude.altitude_m,
            );
            let pd_nm = torques_nm(&self.config.attitude, &attitude, &reference);
            let torque_nm = std::array::from_fn(|i| pd_nm[i] + trim_nm[i]);
            let trim_m_s2 = self.altitude_trim.update(
                &self.config.altitude_trim,
                altitude.altitude_m,
                out.altitude_ref_m,
                attitude.dt_s,
            );
            let vertical = vertical_thrust_n(
                &self.config.altitude,
                self.config.airframe.mass_kg,
                &altitude,
                out.altitude_ref_m,
                out.climb_rate_ref_m_s,
            ) + self.config.airframe.mass_kg * trim_m_s2;
            let thrust_n = tilt_compensated_n(
                &self.config.altitude,
                vertical,
                attitude.roll_rad,
                attitude.pitch_rad,
            );
            match self.mixer.mix(&Wrench {
                thrust_n,
                torque_nm,
            }) {
                Ok(mix) => mix.commands,
                Err(e) => {
                    self.cut(t, Failsafe::ImuLost, format!("the mixer refused: {e}"));
                    [0; 4]
                }
            }
        } else {
            self.flow_speed.reset();
            self.trim.reset();
            self.altitude_trim.reset();
            self.level.reset();
            self.position_hold.reset();
            [0; 4]
        };
        self.commands
    }

    /// The node's watchdog saw no IMU sample for too long: motors off.
    pub fn imu_silent(&mut self, silent_s: f64) -> [i16; 4] {
        let t = self.clock;
        if self.modes.mode() != FlightMode::Disarmed {
            self.cut(
                t,
                Failsafe::ImuLost,
                format!("no IMU sample for {silent_s:.2} s"),
            );
        }
        self.commands = [0; 4];
        self.commands
    }

    fn cut(&mut self, t: SimTime, failsafe: Failsafe, reason: String) {
        let from = self.modes.mode();
        let altitude_m = self.altitude_estimator.estimate().altitude_m;
        // Kill is accepted in every mode.
        let _ = self.modes.request(ModeRequest::Kill, altitude_m);
        self.note_mode_at(t, from, self.modes.mode());
        self.set_failsafe(failsafe, reason);
    }

    fn set_failsafe(&mut self, failsafe: Failsafe, reason: String) {
        self.failsafe = failsafe;
        let t = self.clock;
        self.events.push(FlightEvent::Failsafe {
            t,
            failsafe,
            reason,
        });
    }

    fn note_mode(&mut self, from: FlightMode, to: FlightMode) {
        let t = self.clock;
        self.note_mode_at(t, from, to);
    }

    fn note_mode_at(&mut self, t: SimTime, from: FlightMode, to: FlightMode) {
        if from != to {
            self.events.push(FlightEvent::Mode { t, from, to });
        }
    }

    /// The events since the last call.
    pub fn take_events(&mut self) -> Vec<FlightEvent> {
        std::mem::take(&mut self.events)
    }

    /// The state for telemetry.
    pub fn status(&self) -> FlightStatus {
        FlightStatus {
            t: self.clock,
            attitude: self.attitude,
            altitude: self.altitude_estimator.estimate(),
            mode: self.modes.mode(),
            failsafe: self.failsafe,
            stats: self.stats,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::dronecan::msg::Timestamp;

    fn level_imu(t_us: u64) -> RawImu {
        RawImu {
            timestamp: Timestamp { usec: t_us },
            accelerometer_latest: [0.0, 0.0, -9.80665],
            ..Default::default()
        }
    }

    fn controller() -> FlightController {
        FlightController::new(VehicleConfig::default()).unwrap()
    }

    #[test]
    fn disarmed_it_answers_every_sample_with_zeros() {
        let mut f = controller();
        for k in 0..10 {
            assert_eq!(f.on_imu(&level_imu(k * 2000)), [0; 4]);
        }
        assert_eq!(f.status().stats.control_steps, 10);
    }

    #[test]
    fn taking_off_spins_the_motors_above_hover() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.request(ModeRequest::Arm).unwrap();
        f.request(ModeRequest::TakeOff { altitude_m: 1.0 }).unwrap();
        let mut commands = [0; 4];
        for k in 1..50 {
            commands = f.on_imu(&level_imu(k * 2000));
        }
        let hover =
            protocol::airframe::Airframe::default().hover_rotor_speed_rad_s() / 1000.0 * 8191.0;
        assert!(
            commands.iter().all(|&c| f64::from(c) > hover),
            "{commands:?} vs {hover}"
        );
        let events = f.take_events();
        assert!(events.iter().any(|e| matches!(
            e,
            FlightEvent::Mode {
                to: FlightMode::TakingOff,
                ..
            }
        )));
    }

    #[test]
    fn bad_samples_are_counted_and_answered_with_the_last_commands() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        let mut bad = level_imu(2000);
        bad.rate_gyro_latest = [f32::NAN, 0.0, 0.0];
        assert_eq!(f.on_imu(&bad), [0; 4]);
        assert_eq!(f.status().stats.imu_rejected, 1);
        assert_eq!(f.status().stats.control_steps, 1);
    }

    fn command(seq: u64, t_us: u64, command: Command) -> OperatorCommand {
        OperatorCommand {
            seq,
            t_us: SimTime::from_micros(t_us),
            command,
        }
    }

    /// Steps `f` from `from_us` to `to_us` at 500 Hz on a level, still IMU, with the sonar
    /// reading 1 m at 50 Hz.
    fn fly(f: &mut FlightController, from_us: u64, to_us: u64) {
        for t in (from_us..to_us).step_by(2000) {
            if t % 20_000 == 0 {
                f.on_range(&RangeMeasurement {
                    timestamp: Timestamp { usec: t },
                    reading_type: RangeMeasurement::READING_TYPE_VALID_RANGE,
                    range: 1.0,
                    ..Default::default()
                });
            }
            f.on_imu(&level_imu(t));
        }
    }

    #[test]
    fn commands_are_acked_once_and_resends_are_not_applied_twice() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        let ack = f.on_command(&command(1, 0, Command::Arm)).unwrap();
        assert!(ack.accepted);
        assert_eq!(f.status().mode, FlightMode::Armed);
        // The resend is acked again; arming twice would have been refused.
        assert_eq!(f.on_command(&command(1, 0, Command::Arm)), Some(ack));
        let refused = f.on_command(&command(2, 0, Command::Start)).unwrap();
        assert!(
            !refused.accepted && refused.reason.contains("hover first"),
            "{refused:?}"
        );
        assert_eq!(f.telemetry(7).last_command, Some(refused));
        // A replay is refused without an ack and counted.
        assert_eq!(f.on_command(&command(1, 0, Command::Kill)), None);
        assert_eq!(f.status().stats.link_rejected, 1);
        assert_eq!(f.status().mode, FlightMode::Armed);
    }

    #[test]
    fn kill_stops_the_motors_at_the_next_step() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.on_command(&command(1, 0, Command::Arm));
        f.on_command(&command(2, 0, Command::TakeOff { altitude_m: 1.0 }));
        assert_ne!(f.on_imu(&level_imu(2000)), [0; 4]);
        assert!(
            f.on_command(&command(3, 2000, Command::Kill))
                .unwrap()
                .accepted
        );
        assert_eq!(f.on_imu(&level_imu(4000)), [0; 4]);
        assert_eq!(f.telemetry(0).failsafe, Failsafe::Killed);
    }

    #[test]
    fn a_silent_uplink_hovers_then_lands_and_a_live_one_recovers() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.on_command(&command(1, 0, Command::Arm));
        f.uplink_heard();
        f.on_command(&command(2, 0, Command::TakeOff { altitude_m: 1.0 }));
        fly(&mut f, 2000, 900_000);
        assert_eq!(f.status().failsafe, Failsafe::None);
        fly(&mut f, 900_000, 1_100_000);
        assert_eq!(f.status().failsafe, Failsafe::LinkLostHover);
        assert_eq!(f.status().mode, FlightMode::Hovering);
        fly(&mut f, 1_100_000, 5_100_000);
        assert_eq!(f.status().failsafe, Failsafe::LinkLostLand);
        assert_eq!(f.status().mode, FlightMode::Landing);
        f.uplink_heard();
        assert_eq!(f.status().failsafe, Failsafe::None);
        assert_eq!(f.status().mode, FlightMode::Hovering);
    }

    #[test]
    fn the_link_coming_back_does_not_call_off_the_operators_landing() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.on_command(&command(1, 0, Command::Arm));
        f.uplink_heard();
        f.on_command(&command(2, 0, Command::TakeOff { altitude_m: 1.0 }));
        fly(&mut f, 2000, 1_100_000);
        assert_eq!(f.status().failsafe, Failsafe::LinkLostHover);
        f.on_command(&command(3, 1_100_000, Command::Stop));
        assert_eq!(f.status().mode, FlightMode::Landing);
        f.uplink_heard();
        assert_eq!(f.status().failsafe, Failsafe::None);
        assert_eq!(f.status().mode, FlightMode::Landing);
    }

    #[test]
    fn without_a_ground_station_the_link_failsafe_stays_off() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.request(ModeRequest::Arm).unwrap();
        f.request(ModeRequest::TakeOff { altitude_m: 1.0 }).unwrap();
        fly(&mut f, 2000, 10_000_000);
        assert_eq!(f.status().failsafe, Failsafe::None);
    }

    /// The ground station's frontal guidance for `cam_f`'s frame captured at `t_us`, with
    /// η when `eta`.
    fn frontal_guidance(t_us: u64, eta: bool) -> Guidance {
        Guidance {
            t_us: SimTime::from_micros(t_us + 2000),
            camera: protocol::link::CameraId::Front,
            frame_seq: (t_us / 33_333) as u32,
            capture_us: SimTime::from_micros(t_us),
            staleness_us: 0,
            state: NavState::Frontal,
            flow_x_px_s: Some(0.0),
            flow_y_px_s: Some(0.0),
            flow_ref_x_px_s: -60.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: eta.then_some(0.05),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: protocol::link::gcs_to_vehicle::Alarms::default(),
        }
    }

    /// The same for `cam_d`'s frame captured at `t_us`: the flow's frames.
    fn down_guidance(t_us: u64) -> Guidance {
        Guidance {
            camera: protocol::link::CameraId::Down,
            eta_per_s: None,
            ..frontal_guidance(t_us, false)
        }
    }

    fn frontal_holds(f: &mut FlightController) -> Vec<bool> {
        f.take_events()
            .into_iter()
            .filter_map(|e| match e {
                FlightEvent::FrontalHold { held, .. } => Some(held),
                _ => None,
            })
            .collect()
    }

    /// Taken off to 1 m and started: in displacement at 6 s.
    fn displacing() -> FlightController {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.request(ModeRequest::Arm).unwrap();
        f.request(ModeRequest::TakeOff { altitude_m: 1.0 }).unwrap();
        fly(&mut f, 2000, 6_000_000);
        assert_eq!(f.request(ModeRequest::Start), Ok(FlightMode::Displacement));
        f
    }

    /// A frame of each camera every 34 ms from `t_us` to `until_us`, heard, flying between:
    /// `cam_f`'s with η when `eta`, `cam_d`'s with its flow when `flow`.
    fn frames(f: &mut FlightController, t_us: &mut u64, until_us: u64, eta: bool, flow: bool) {
        while *t_us < until_us {
            f.on_guidance(&frontal_guidance(*t_us, eta));
            let mut g = down_guidance(*t_us + 1000);
            if !flow {
                (g.flow_x_px_s, g.flow_y_px_s) = (None, None);
            }
            f.on_guidance(&g);
            f.uplink_heard();
            fly(f, *t_us, *t_us + 34_000);
            *t_us += 34_000;
        }
    }

    #[test]
    fn a_frontal_displacement_without_a_fresh_eta_holds_until_eta_is_back() {
        let mut f = displacing();
        // Frames with η: flying ahead.
        let mut t_us = 6_000_000;
        frames(&mut f, &mut t_us, 7_000_000, true, true);
        assert!(frontal_holds(&mut f).is_empty());
        // η unknown from now on: once the last η is older than max_age_s (0.5 s), hold.
        frames(&mut f, &mut t_us, 7_400_000, false, true);
        assert!(frontal_holds(&mut f).is_empty(), "held before η went stale");
        frames(&mut f, &mut t_us, 8_000_000, false, true);
        assert_eq!(frontal_holds(&mut f), [true]);
        assert_eq!(f.status().mode, FlightMode::Displacement);
        // η back: on again.
        frames(&mut f, &mut t_us, 8_200_000, true, true);
        assert_eq!(frontal_holds(&mut f), [false]);
    }

    #[test]
    fn a_station_heard_without_fresh_flow_makes_the_vehicle_hover_then_land() {
        let mut f = displacing();
        // Frames heard with the flow of cam_d, then without it (the vision stalled, the
        // station still sending).
        let mut t_us = 6_000_000;
        let mut step = |f: &mut FlightController, until_us: u64, flow: bool| {
            frames(f, &mut t_us, until_us, true, flow);
        };
        step(&mut f, 7_000_000, true);
        step(&mut f, 8_900_000, false);
        assert_eq!(f.status().failsafe, Failsafe::None);
        assert_eq!(f.status().mode, FlightMode::Displacement);
        // 2 s after the last flow's capture: the displacement ends in a hover.
        step(&mut f, 9_100_000, false);
        assert_eq!(f.status().failsafe, Failsafe::GuidanceLostHover);
        assert_eq!(f.status().mode, FlightMode::Hovering);
        // 10 s after: landing.
        step(&mut f, 16_900_000, false);
        assert_eq!(f.status().mode, FlightMode::Hovering);
        step(&mut f, 17_100_000, false);
        assert_eq!(f.status().failsafe, Failsafe::GuidanceLostLand);
        assert_eq!(f.status().mode, FlightMode::Landing);
        // The flow back: the landing is called off, the vehicle hovers and waits.
        step(&mut f, 17_200_000, true);
        assert_eq!(f.status().failsafe, Failsafe::None);
        assert_eq!(f.status().mode, FlightMode::Hovering);
        let failsafes: Vec<Failsafe> = f
            .take_events()
            .into_iter()
            .filter_map(|e| match e {
                FlightEvent::Failsafe { failsafe, .. } => Some(failsafe),
                _ => None,
            })
            .collect();
        assert_eq!(
            failsafes,
            [
                Failsafe::GuidanceLostHover,
                Failsafe::GuidanceLostLand,
                Failsafe::None
            ]
        );
    }

    #[test]
    fn the_guidance_watch_counts_from_the_uplinks_return_after_a_loss() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.on_command(&command(1, 0, Command::Arm));
        f.uplink_heard();
        f.on_command(&command(2, 0, Command::TakeOff { altitude_m: 1.0 }));
        f.on_guidance(&down_guidance(2000));
        fly(&mut f, 2000, 3_000_000);
        assert_eq!(f.status().failsafe, Failsafe::LinkLostHover);
        // The link back at 3 s, the first flow 0.5 s later: no guidance failsafe between.
        f.uplink_heard();
        assert_eq!(f.status().failsafe, Failsafe::None);
        fly(&mut f, 3_000_000, 3_500_000);
        f.on_guidance(&down_guidance(3_450_000));
        f.uplink_heard();
        fly(&mut f, 3_500_000, 4_000_000);
        assert_eq!(f.status().failsafe, Failsafe::None);
    }

    #[test]
    fn an_imu_gap_or_silence_in_flight_cuts_the_motors() {
        let mut f = controller();
        f.on_imu(&level_imu(0));
        f.request(ModeRequest::Arm).unwrap();
        f.request(ModeRequest::TakeOff { altitude_m: 1.0 }).unwrap();
        f.on_imu(&level_imu(2000));
        assert_eq!(f.on_imu(&level_imu(500_000)), [0; 4]);
        assert_eq!(f.status().failsafe, Failsafe::ImuLost);
        assert_eq!(f.status().mode, FlightMode::Disarmed);

        let mut g = controller();
        g.on_imu(&level_imu(0));
        g.request(ModeRequest::Arm).unwrap();
        g.request(ModeRequest::TakeOff { altitude_m: 1.0 }).unwrap();
        assert_ne!(g.on_imu(&level_imu(2000)), [0; 4]);
        assert_eq!(g.imu_silent(0.6), [0; 4]);
        assert_eq!(g.status().failsafe, Failsafe::ImuLost);
        assert!(g.take_events().iter().any(
            |e| matches!(e, FlightEvent::Failsafe { reason, .. } if reason.contains("0.60 s"))
        ));
    }
}
