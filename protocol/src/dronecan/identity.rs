//! What a node says of itself when asked (`uavcan.protocol.GetNodeInfo`): its name, its
//! software version and its hardware's unique ID.

use super::crc::signature_hash;
use super::id::NodeId;
use super::msg::{GetNodeInfoResponse, HardwareVersion, NodeStatus, SoftwareVersion};

/// A node's identity, the fixed part of its GetNodeInfo answer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Reverse domain notation, at most 80 ASCII bytes.
    pub name: String,
    /// The software.
    pub software_version: SoftwareVersion,
    /// The hardware and its unique ID.
    pub hardware_version: HardwareVersion,
}

impl NodeIdentity {
    /// One of this project's programs, `org.tauflow.<program>`: `version` (a crate's
    /// `major.minor.patch`) as the software version, hardware version 0.0 (simulated), and a
    /// unique ID from the name and the node ID, so that the same node on the same bus keeps
    /// it from one start to the next and two nodes never share it.
    pub fn tauflow(program: &str, version: &str, node_id: NodeId) -> Self {
        let name = format!("org.tauflow.{program}");
        let mut numbers = version.split('.').map(|n| n.parse::<u8>().unwrap_or(0));
        let software_version = SoftwareVersion {
            major: numbers.next().unwrap_or(0),
            minor: numbers.next().unwrap_or(0),
            ..Default::default()
        };
        let mut unique_id = [0u8; 16];
        for (half, bytes) in unique_id.chunks_exact_mut(8).enumerate() {
            let seed = format!("{name}/{node_id}/{half}");
            bytes.copy_from_slice(&signature_hash(seed.as_bytes()).to_le_bytes());
        }
        Self {
            name,
            software_version,
            hardware_version: HardwareVersion {
                unique_id,
                ..Default::default()
            },
        }
    }

    /// The answer to a GetNodeInfo request while the node's status is `status`.
    pub fn response(&self, status: NodeStatus) -> GetNodeInfoResponse {
        GetNodeInfoResponse {
            status,
            software_version: self.software_version,
            hardware_version: self.hardware_version.clone(),
            name: self.name.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_versions_and_ids_of_our_nodes() {
        let node = |id| NodeId::new(id).unwrap();
        let vehicle = NodeIdentity::tauflow("vehicle", "0.3.1", node(10));
        assert_eq!(vehicle.name, "org.tauflow.vehicle");
        assert_eq!(
            (
                vehicle.software_version.major,
                vehicle.software_version.minor
            ),
            (0, 3)
        );
        assert_eq!(vehicle, NodeIdentity::tauflow("vehicle", "0.3.1", node(10)));
        let ids = [
            vehicle.hardware_version.unique_id,
            NodeIdentity::tauflow("vehicle", "0.3.1", node(11))
                .hardware_version
                .unique_id,
            NodeIdentity::tauflow("bench", "0.3.1", node(10))
                .hardware_version
                .unique_id,
        ];
        assert_ne!(ids[0], ids[1]);
        assert_ne!(ids[0], ids[2]);
        assert_ne!(ids[0][..8], ids[0][8..], "two halves of their own");
        let answer = vehicle.response(NodeStatus {
            uptime_sec: 5,
            ..Default::default()
        });
        assert_eq!(answer.status.uptime_sec, 5);
        assert_eq!(answer.name, "org.tauflow.vehicle");
    }
}
