//! Linux SocketCAN through the `socketcan` crate, for `vcan0` or real hardware.
//!
//! The socket is always a CAN FD one (`CAN_RAW_FD_FRAMES`), which reads and writes classic
//! frames too. Whether the interface carries FD frames is its MTU: 72 (`CANFD_MTU`, e.g.
//! `ip link set vcan0 mtu 72`) for an FD interface, 16 (`CAN_MTU`) for a classic one, where
//! the kernel refuses FD frames. FD frames go out with the bit rate switch set, as the
//! bench's bus model times them (arbitration at the nominal bitrate, data at the data
//! bitrate).

use socketcan::id::FdFlags;
use socketcan::{CanAnyFrame, CanFdFrame, EmbeddedFrame, ExtendedId, Id, StandardId};

use super::bus::{BusError, BusStats, CanBus, Counters};
use super::frame::CanFrame;

/// `socket(AF_CAN)` fails with this errno where the kernel has no CAN.
const EAFNOSUPPORT: i32 = 97;
/// The interface does not exist.
const ENODEV: i32 = 19;

/// `PF_CAN`, and `CAN_RAW` within it.
const PF_CAN: i32 = 29;
const CAN_RAW: i32 = 1;

/// The MTU of an interface that carries CAN FD frames (`sizeof(struct canfd_frame)`).
const CANFD_MTU: u32 = 72;

/// The MTU of interface `iface`, from sysfs; `None` where it cannot be read.
fn interface_mtu(iface: &str) -> Option<u32> {
    std::fs::read_to_string(format!("/sys/class/net/{iface}/mtu"))
        .ok()?
        .trim()
        .parse()
        .ok()
}

/// True when the kernel refuses to make a raw CAN socket at all.
fn kernel_lacks_can() -> bool {
    use socket2::{Domain, Protocol, Socket, Type};
    match Socket::new(
        Domain::from(PF_CAN),
        Type::RAW,
        Some(Protocol::from(CAN_RAW)),
    ) {
        Ok(_) => false,
        Err(e) => e.raw_os_error() == Some(EAFNOSUPPORT),
    }
}

/// A handle on one SocketCAN interface.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: socketcan::tokio::CanFdSocket,
    iface: String,
    carries_fd: bool,
    counters: Counters,
}

impl SocketCanBus {
    /// Opens interface `iface` (e.g. `vcan0`). Call it inside a tokio runtime.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        let socket = socketcan::tokio::CanFdSocket::open(iface).map_err(|source| {
            let iface = iface.to_string();
            match source.raw_os_error() {
                Some(EAFNOSUPPORT) => BusError::SocketCanUnavailable { iface, source },
                // The interface is looked up before the socket is made, so a kernel without
                // CAN first answers "no such device": ask it for a CAN socket to tell which.
                Some(ENODEV) if kernel_lacks_can() => {
                    BusError::SocketCanUnavailable { iface, source }
                }
                Some(ENODEV) => BusError::NoSuchInterface { iface, source },
                _ => BusError::io(format!("opening socketcan:{iface}"), source),
            }
        })?;
        Ok(Self {
            socket,
            carries_fd: interface_mtu(iface) == Some(CANFD_MTU),
            iface: iface.into(),
            counters: Counters::default(),
        })
    }

    /// The error for CAN FD frames on this interface when it carries classic frames only
    /// (its MTU is not 72); `None` when it carries them.
    pub fn refuse_fd(&self) -> Option<BusError> {
        (!self.carries_fd).then(|| BusError::FdUnsupported {
            iface: self.iface.clone(),
        })
    }

    fn to_socketcan(frame: &CanFrame) -> Option<CanAnyFrame> {
        let id: Id = if frame.is_extended() {
            ExtendedId::new(frame.id())?.into()
        } else {
            StandardId::new(u16::try_from(frame.id()).ok()?)?.into()
        };
        if frame.is_fd() {
            CanFdFrame::with_flags(id, frame.data(), FdFlags::BRS).map(Into::into)
        } else {
            socketcan::CanFrame::new(id, frame.data()).map(Into::into)
        }
    }

    fn from_socketcan(frame: &CanAnyFrame) -> Option<CanFrame> {
        let (id, data, fd) = match frame {
            CanAnyFrame::Normal(data) => (data.id(), data.data(), false),
            CanAnyFrame::Fd(data) => (data.id(), data.data(), true),
            CanAnyFrame::Remote(_) | CanAnyFrame::Error(_) => return None,
        };
        let (id, extended) = match id {
            Id::Standard(id) => (u32::from(id.as_raw()), false),
            Id::Extended(id) => (id.as_raw(), true),
        };
        if fd {
            CanFrame::new_fd(id, extended, data).ok()
        } else {
            CanFrame::new(id, extended, data).ok()
        }
    }
}

impl CanBus for SocketCanBus {
    async fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        if frame.is_fd()
            && let Some(refusal) = self.refuse_fd()
        {
            return Err(refusal);
        }
        let Some(out) = Self::to_socketcan(frame) else {
            Counters::bump(&self.counters.unsupported);
            return Ok(());
        };
        self.socket
            .write_frame(&out)
            .await
            .map_err(|e| BusError::io(format!("socketcan:{}: sending a frame", self.iface), e))?;
        Counters::bump(&self.counters.sent);
        Ok(())
    }

    async fn recv(&self) -> Result<CanFrame, BusError> {
        loop {
            let raw = self
                .socket
                .read_frame()
                .await
                .map_err(|e| BusError::io(format!("socketcan:{}: receiving", self.iface), e))?;
            match Self::from_socketcan(&raw) {
                Some(frame) => {
                    Counters::bump(&self.counters.received);
                    return Ok(frame);
                }
                None => Counters::bump(&self.counters.unsupported),
            }
        }
    }

    fn stats(&self) -> BusStats {
        self.counters.snapshot()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_convert_both_ways() {
        let fd_data: Vec<u8> = (0..48).collect();
        for frame in [
            CanFrame::extended(0x1801_552A, &[1, 2, 3, 0xC0]).unwrap(),
            CanFrame::new(0x7FF, false, &[]).unwrap(),
            CanFrame::fd_extended(0x0803_EB64, &fd_data).unwrap(),
            CanFrame::new_fd(0x123, false, &[0xDE, 0xAD]).unwrap(),
        ] {
            let theirs = SocketCanBus::to_socketcan(&frame).unwrap();
            if let CanAnyFrame::Fd(fd) = &theirs {
                assert!(fd.is_brs(), "an FD frame without the bit rate switch");
            }
            assert_eq!(
                matches!(theirs, CanAnyFrame::Fd(_)),
                frame.is_fd(),
                "{frame}"
            );
            assert_eq!(SocketCanBus::from_socketcan(&theirs), Some(frame));
        }
    }

    #[tokio::test]
    async fn opening_without_kernel_can_says_how_to_fall_back() {
        // On a kernel with CAN but no such interface the error names the interface instead.
        let lacks_can = kernel_lacks_can();
        match SocketCanBus::open("tauflowtest9") {
            Err(e @ BusError::SocketCanUnavailable { .. }) => {
                assert!(lacks_can);
                assert!(e.to_string().contains("mcast:0"), "{e}")
            }
            Err(e @ BusError::NoSuchInterface { .. }) => {
                assert!(!lacks_can);
                assert!(e.to_string().contains("ip link add"), "{e}")
            }
            other => panic!("unexpected: {other:?}"),
        }
    }
}
