//! The 29-bit CAN identifier of DroneCAN v0 (spec 4.1, "ID field"), for message,
//! anonymous message and service frames.
//!
//! ```text
//! bits   28..24    23..8                 7          6..0
//! msg    priority  message type ID (16)  0          source node
//! anon   priority  discriminator (14) | type ID low bits (2)   0   0
//! srv    priority  service type ID (8) | request (1) | destination (7)   1   source node
//! ```

use thiserror::Error;

/// A node ID: 1 to 127 (0 is reserved for anonymous frames and broadcasts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// A node ID, if `value` is in 1..=127.
    pub fn new(value: u8) -> Result<Self, IdError> {
        if (1..=127).contains(&value) {
            Ok(Self(value))
        } else {
            Err(IdError::NodeId(value))
        }
    }

    /// The numeric value.
    pub fn value(self) -> u8 {
        self.0
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// A transfer priority, 0 (highest) to 31 (lowest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Priority(u8);

impl Priority {
    /// The highest priority.
    pub const HIGHEST: Self = Self(0);
    /// The priority of flight-critical traffic (IMU, ESC commands), as libuavcan's "high".
    pub const HIGH: Self = Self(8);
    /// The middle of the range, libuavcan's default.
    pub const MEDIUM: Self = Self(16);
    /// The lowest priority; pydronecan's default.
    pub const LOWEST: Self = Self(31);

    /// A priority, if `value` is in 0..=31.
    pub fn new(value: u8) -> Result<Self, IdError> {
        if value <= 31 {
            Ok(Self(value))
        } else {
            Err(IdError::Priority(value))
        }
    }

    /// The numeric value.
    pub fn value(self) -> u8 {
        self.0
    }
}

/// What a frame carries, decoded from its 29-bit identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CanId {
    /// A broadcast message from a node with an ID.
    Message {
        /// Transfer priority.
        priority: Priority,
        /// Message data type ID, 0 to 65535.
        type_id: u16,
        /// The sender.
        source: NodeId,
    },
    /// A message from a node without an ID (single frame only).
    Anonymous {
        /// Transfer priority.
        priority: Priority,
        /// Random bits that keep equal IDs from carrying different data (14 bits).
        discriminator: u16,
        /// The two low bits of the message data type ID.
        type_id_low_bits: u8,
    },
    /// A service request or response.
    Service {
        /// Transfer priority.
        priority: Priority,
        /// Service data type ID, 0 to 255.
        type_id: u8,
        /// Request (true) or response (false).
        request: bool,
        /// The node addressed.
        destination: NodeId,
        /// The sender.
        source: NodeId,
    },
}

/// A value that does not fit a field of the CAN ID.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum IdError {
    /// Node IDs are 1 to 127.
    #[error("node ID {0} is outside 1..=127")]
    NodeId(u8),
    /// Priorities are 0 to 31.
    #[error("priority {0} is outside 0..=31")]
    Priority(u8),
    /// CAN IDs have 29 bits.
    #[error("CAN ID {0:#x} has more than 29 bits")]
    TooWide(u32),
    /// A service frame names node 0 as its source or destination.
    #[error("service frame {0:#x} names node 0")]
    ServiceNodeZero(u32),
}

impl CanId {
    /// The transfer priority.
    pub fn priority(&self) -> Priority {
        match *self {
            CanId::Message { priority, .. }
            | CanId::Anonymous { priority, .. }
            | CanId::Service { priority, .. } => priority,
        }
    }

    /// The sender's node ID; `None` for anonymous frames.
    pub fn source(&self) -> Option<NodeId> {
        match *self {
            CanId::Message { source, .. } | CanId::Service { source, .. } => Some(source),
            CanId::Anonymous { .. } => None,
        }
    }

    /// The 29-bit identifier.
    pub fn to_raw(&self) -> u32 {
        match *self {
            CanId::Message {
                priority,
                type_id,
                source,
            } => (u32::from(priority.0) << 24) | (u32::from(type_id) << 8) | u32::from(source.0),
            CanId::Anonymous {
                priority,
                discriminator,
                type_id_low_bits,
            } => {
                (u32::from(priority.0) << 24)
                    | (u32::from(discriminator & 0x3FFF) << 10)
                    | (u32::from(type_id_low_bits & 0x3) << 8)
            }
            CanId::Service {
                priority,
                type_id,
                request,
                destination,
                source,
            } => {
                (u32::from(priority.0) << 24)
                    | (u32::from(type_id) << 16)
                    | (u32::from(request) << 15)
                    | (u32::from(destination.0) << 8)
                    | (1 << 7)
                    | u32::from(source.0)
            }
        }
    }

    /// Decodes a 29-bit identifier.
    pub fn from_raw(raw: u32) -> Result<Self, IdError> {
        if raw >> 29 != 0 {
            return Err(IdError::TooWide(raw));
        }
        let priority = Priority(((raw >> 24) & 0x1F) as u8);
        let source = (raw & 0x7F) as u8;
        if raw & (1 << 7) != 0 {
            let destination = ((raw >> 8) & 0x7F) as u8;
            return Ok(CanId::Service {
                priority,
                type_id: ((raw >> 16) & 0xFF) as u8,
                request: raw & (1 << 15) != 0,
                destination: NodeId::new(destination).map_err(|_| IdError::ServiceNodeZero(raw))?,
                source: NodeId::new(source).map_err(|_| IdError::ServiceNodeZero(raw))?,
            });
        }
        Ok(match NodeId::new(source) {
            Ok(source) => CanId::Message {
                priority,
                type_id: ((raw >> 8) & 0xFFFF) as u16,
                source,
            },
            Err(_) => CanId::Anonymous {
                priority,
                discriminator: ((raw >> 10) & 0x3FFF) as u16,
                type_id_low_bits: ((raw >> 8) & 0x3) as u8,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn message_id_layout() {
        let id = CanId::Message {
            priority: Priority::new(24).unwrap(),
            type_id: 341,
            source: node(42),
        };
        // NodeStatus from node 42 at priority 24: 0x18 << 24 | 341 << 8 | 42.
        assert_eq!(id.to_raw(), 0x1801_552A);
        assert_eq!(CanId::from_raw(0x1801_552A).unwrap(), id);
    }

    #[test]
    fn service_id_layout() {
        let id = CanId::Service {
            priority: Priority::new(30).unwrap(),
            type_id: 1,
            request: true,
            destination: node(100),
            source: node(127),
        };
        assert_eq!(
            id.to_raw(),
            (30 << 24) | (1 << 16) | (1 << 15) | (100 << 8) | 0x80 | 127
        );
        assert_eq!(CanId::from_raw(id.to_raw()).unwrap(), id);
    }

    #[test]
    fn anonymous_id_layout() {
        let id = CanId::Anonymous {
            priority: Priority::LOWEST,
            discriminator: 0x3ABC,
            type_id_low_bits: 1,
        };
        assert_eq!(id.to_raw(), (31 << 24) | (0x3ABC << 10) | (1 << 8));
        assert_eq!(CanId::from_raw(id.to_raw()).unwrap(), id);
        assert_eq!(id.source(), None);
    }

    #[test]
    fn rejects_bad_values() {
        assert_eq!(NodeId::new(0), Err(IdError::NodeId(0)));
        assert_eq!(NodeId::new(128), Err(IdError::NodeId(128)));
        assert_eq!(Priority::new(32), Err(IdError::Priority(32)));
        assert!(matches!(CanId::from_raw(1 << 29), Err(IdError::TooWide(_))));
        // A service frame from node 0.
        assert!(matches!(
            CanId::from_raw((1 << 7) | (5 << 8)),
            Err(IdError::ServiceNodeZero(_))
        ));
    }

    #[test]
    fn every_valid_message_id_round_trips() {
        for type_id in [0u16, 1, 341, 1003, 65535] {
            for source in [1u8, 64, 127] {
                for priority in [0u8, 16, 31] {
                    let id = CanId::Message {
                        priority: Priority::new(priority).unwrap(),
                        type_id,
                        source: node(source),
                    };
                    assert_eq!(CanId::from_raw(id.to_raw()).unwrap(), id);
                }
            }
        }
    }
}
