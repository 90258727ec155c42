//! The control laws of the paper's section IV, pure functions of the state, the references
//! and the time step: attitude (eq. 33–35) with its trim (a departure: a bounded integral),
//! altitude (eq. 37–39) with its trim (likewise), optical-flow speed (eq. 40) with the flow carried over the link's
//! delay and the level it learns for that (a departure), the position hold on a zero reference (a
//! departure: a second integrator), anti-collision (eq. 41), the
//! saturation they share (eq. 36), and the mixer that turns thrust and torques into ESC
//! commands.

pub mod altitude;
pub mod altitude_trim;
pub mod anti_collision;
pub mod attitude;
pub mod attitude_trim;
pub mod flow_prediction;
pub mod flow_speed;
pub mod level_observer;
pub mod mixer;
pub mod position_hold;
pub mod saturation;
#[cfg(test)]
mod step_response;
