//! DroneCAN v0 (UAVCAN v0) on classic CAN: identifiers, tail bytes, transfer CRC, framing,
//! reassembly and the DSDL types we use. Everything here is pure: no sockets, time passed in.
//! [`node::CanNode`] joins it to a [`crate::can::CanBus`].

pub mod bits;
pub mod crc;
pub mod id;
pub mod identity;
pub mod msg;
pub mod node;
pub mod rx;
pub mod tail;
pub mod transfer;
pub mod tx;

pub use id::{CanId, NodeId, Priority};
pub use identity::NodeIdentity;
pub use msg::{AnyMessage, Message};
pub use node::{CanNode, NodeError, Received, TappedFrame};
pub use tail::TransferId;
pub use transfer::Transfer;
