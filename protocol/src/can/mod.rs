//! CAN buses: one async interface ([`CanBus`]) over classic frames, with two backends chosen
//! by a URI ([`BusUri`]):
//!
//! - `mcast:N` — the DroneCAN UDP multicast bus (spec 4.2) on group 239.65.82.N, port 57732,
//!   the bus of ArduPilot SITL and pydronecan's `mcast:` driver. It needs no kernel CAN support.
//! - `socketcan:IFACE` — Linux SocketCAN, for `vcan0` or real hardware.
//!
//! [`candump`] reads and writes can-utils' `candump -L` logs.

mod bus;
pub mod candump;
mod frame;
mod mcast;
mod socketcan;
mod uri;

pub use bus::{AnyBus, BusError, BusStats, CanBus};
pub use frame::{CanFrame, FrameError};
pub use mcast::{
    McastBus, McastDatagramError, PORT as MCAST_PORT, decode_datagram, encode_datagram,
    group as mcast_group,
};
pub use socketcan::SocketCanBus;
pub use uri::{BusUri, UriError};
