//! A transfer: one payload sent as one or more frames under one CAN ID and transfer ID.

use super::id::CanId;
use super::tail::TransferId;

/// A whole transfer, before it is split into frames or after it was reassembled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transfer {
    /// What the transfer is and who sent it.
    pub can_id: CanId,
    /// The transfer ID.
    pub transfer_id: TransferId,
    /// The serialised payload (without the transfer CRC).
    pub payload: Vec<u8>,
    /// Carried in CAN FD frames: the payload has no tail array optimisation and may end in
    /// zero bytes of padding (DroneCAN FD, as pydronecan and libcanard frame it).
    pub fd: bool,
}
