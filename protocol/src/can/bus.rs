//! The bus interface and the backend chosen by URI.

use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};

use thiserror::Error;

use super::frame::CanFrame;
use super::mcast::McastBus;
use super::socketcan::SocketCanBus;
use super::uri::BusUri;

/// A failure of the bus itself (not of one frame: bad frames are counted and skipped).
#[derive(Debug, Error)]
pub enum BusError {
    /// A socket call failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The kernel has no SocketCAN.
    #[error(
        "cannot open socketcan:{iface}: this kernel has no SocketCAN support ({source}); load the can and can-raw modules, or use the DroneCAN UDP multicast bus mcast:0 instead"
    )]
    SocketCanUnavailable {
        /// The interface asked for.
        iface: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A CAN FD frame on a SocketCAN interface that carries classic frames only.
    #[error(
        "socketcan:{iface} carries classic CAN frames only (its MTU is not 72), and this bus is CAN FD ([can_bus] data_bitrate_bps); make it an FD interface (`ip link set {iface} down && ip link set {iface} mtu 72 up`; for a real controller also `type can bitrate 1000000 dbitrate 5000000 fd on`), or fly a classic bus ([can_bus] without data_bitrate_bps)"
    )]
    FdUnsupported {
        /// The interface.
        iface: String,
    },
    /// The SocketCAN interface does not exist.
    #[error(
        "cannot open socketcan:{iface}: no such interface ({source}); for a virtual bus run `ip link add dev {iface} type vcan && ip link set up {iface}`, or use the UDP multicast bus mcast:0"
    )]
    NoSuchInterface {
        /// The interface asked for.
        iface: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

impl BusError {
    pub(crate) fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        BusError::Io {
            context: context.into(),
            source,
        }
    }
}

/// Counters of one bus handle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames sent.
    pub sent: u64,
    /// Frames received and passed on.
    pub received: u64,
    /// Datagrams shorter than the 10-byte header.
    pub truncated: u64,
    /// Datagrams with the wrong magic number.
    pub bad_magic: u64,
    /// Datagrams whose CRC does not match.
    pub bad_crc: u64,
    /// Frames this backend does not carry (CAN FD, remote or error frames, more than 8 bytes,
    /// an identifier too wide for its format).
    pub unsupported: u64,
}

impl BusStats {
    /// Everything received that was not passed on.
    pub fn dropped(&self) -> u64 {
        self.truncated + self.bad_magic + self.bad_crc + self.unsupported
    }
}

/// Lock-free counters behind [`BusStats`], shared between a bus's send and receive paths.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    pub truncated: AtomicU64,
    pub bad_magic: AtomicU64,
    pub bad_crc: AtomicU64,
    pub unsupported: AtomicU64,
}

impl Counters {
    pub fn bump(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }

    pub fn snapshot(&self) -> BusStats {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        BusStats {
            sent: get(&self.sent),
            received: get(&self.received),
            truncated: get(&self.truncated),
            bad_magic: get(&self.bad_magic),
            bad_crc: get(&self.bad_crc),
            unsupported: get(&self.unsupported),
        }
    }
}

/// A CAN bus of classic frames. A node never receives the frames it sent itself.
pub trait CanBus: Send + Sync {
    /// Sends one frame.
    fn send(&self, frame: &CanFrame) -> impl Future<Output = Result<(), BusError>> + Send;
    /// Waits for the next valid frame from another node.
    fn recv(&self) -> impl Future<Output = Result<CanFrame, BusError>> + Send;
    /// The counters so far.
    fn stats(&self) -> BusStats;
}

/// The backend a [`BusUri`] names.
#[derive(Debug)]
pub enum AnyBus {
    /// The UDP multicast bus.
    Mcast(McastBus),
    /// A SocketCAN interface.
    SocketCan(SocketCanBus),
}

impl AnyBus {
    /// Opens the bus `uri` names. Call it inside a tokio runtime.
    pub fn open(uri: &BusUri) -> Result<Self, BusError> {
        Ok(match uri {
            BusUri::Mcast { bus, iface } => AnyBus::Mcast(McastBus::open(*bus, *iface)?),
            BusUri::SocketCan { iface } => AnyBus::SocketCan(SocketCanBus::open(iface)?),
        })
    }

    /// The error for a CAN FD bus on this backend, when it carries classic frames only (a
    /// SocketCAN interface whose MTU is not 72); `None` when it carries CAN FD (mcast always
    /// does).
    pub fn refuse_fd(&self) -> Option<BusError> {
        match self {
            AnyBus::Mcast(_) => None,
            AnyBus::SocketCan(bus) => bus.refuse_fd(),
        }
    }
}

impl CanBus for AnyBus {
    async fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        match self {
            AnyBus::Mcast(bus) => bus.send(frame).await,
            AnyBus::SocketCan(bus) => bus.send(frame).await,
        }
    }

    async fn recv(&self) -> Result<CanFrame, BusError> {
        match self {
            AnyBus::Mcast(bus) => bus.recv().await,
            AnyBus::SocketCan(bus) => bus.recv().await,
        }
    }

    fn stats(&self) -> BusStats {
        match self {
            AnyBus::Mcast(bus) => bus.stats(),
            AnyBus::SocketCan(bus) => bus.stats(),
        }
    }
}
