//! The operator's console as a terminal UI (ratatui): the vehicle's mode and attitude, the
//! navigation state and its last transition, the alarms, η and the flows with their last
//! 20 s plotted, the link's latency, loss and age (LINK LOST across the screen when it is
//! lost), the log of the operator's commands and the keys that send them.
//!
//! [`model`], [`keys`] and [`view`] are pure; [`terminal`] is the I/O: it owns the terminal
//! on its own thread, and the node talks to it only through channels, so neither waits on
//! the other. The node updates the model ([`Console::update`] with the
//! `ConsoleModel::on_*` methods) and takes the operator's actions ([`Console::action`]).

pub mod keys;
pub mod model;
pub mod terminal;
pub mod view;

pub use keys::{ConsoleAction, KeyMap};
pub use model::{ConsoleModel, ConsoleSettings, LinkState};
pub use terminal::{Console, TuiError};
pub use view::render;

#[cfg(test)]
pub(crate) mod testing {
    use protocol::SimTime;
    use protocol::link::CameraId;
    use protocol::link::gcs_to_vehicle::{Alarms, Guidance, NavState};

    /// Guidance at `t_us` from `camera`: Frontal, S_o raised, η 0.31 /s, forward flow −58
    /// px/s on a reference of −60.
    pub fn guidance(t_us: u64, camera: CameraId) -> Guidance {
        Guidance {
            t_us: SimTime::from_micros(t_us),
            camera,
            frame_seq: 0,
            capture_us: SimTime::from_micros(t_us.saturating_sub(2_000)),
            staleness_us: 0,
            state: NavState::Frontal,
            flow_x_px_s: Some(-58.0),
            flow_y_px_s: Some(1.5),
            flow_ref_x_px_s: -60.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: Some(0.0),
            eta_per_s: Some(0.31),
            front_flow_px_s: Some([0.0, 0.0]),
            front_wma_px_s: Some([0.0, 0.0]),
            alarms: Alarms {
                s_o: true,
                ..Alarms::default()
            },
        }
    }
}
