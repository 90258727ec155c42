//! The DroneCAN UDP multicast bus (spec 4.2).
//!
//! Each CAN frame is one datagram to group 239.65.82.N, port 57732, all fields little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 0–1 | magic 0x2934 |
//! | 2–3 | CRC-16-CCITT-FALSE of bytes 4.. |
//! | 4–5 | flags (bit 0: CAN FD) |
//! | 6–9 | CAN ID; bit 31 set for a 29-bit identifier |
//! | 10.. | data |
//!
//! Every node has its own sending socket; a receiver drops the datagrams whose source is its
//! own sending socket, so a node never hears itself (pydronecan's driver does the same); a
//! socket filter has the kernel drop them before they wake the receiver.
//! Sending and joining happen on one interface, loopback unless the URI says otherwise; on
//! loopback the TTL is 0, so the bus never leaves the machine.

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};

use socket2::{Domain, Protocol, Socket, Type};
use thiserror::Error;
use tokio::net::UdpSocket;

use super::bus::{BusError, BusStats, CanBus, Counters};
use super::frame::CanFrame;
use crate::dronecan::crc::crc16_ccitt_false;

/// The datagram's first two bytes.
pub const MAGIC: u16 = 0x2934;
/// The UDP port of every bus.
pub const PORT: u16 = 57732;
/// Flag bit of a CAN FD frame.
pub const FLAG_CANFD: u16 = 0x0001;
/// Bytes before the data.
pub const HEADER_LEN: usize = 10;
/// The receive buffer asked of the kernel.
const RECV_BUFFER_BYTES: usize = 4 << 20;

/// The multicast group of bus `bus`: 239.65.82.`bus`.
pub fn group(bus: u8) -> Ipv4Addr {
    Ipv4Addr::new(239, 65, 82, bus)
}

/// A datagram that carries no frame we accept.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum McastDatagramError {
    /// Shorter than the header.
    #[error("datagram of {0} bytes is shorter than the 10-byte header")]
    Truncated(usize),
    /// Not 0x2934.
    #[error("wrong magic {0:#06x}")]
    BadMagic(u16),
    /// The CRC does not match.
    #[error("CRC {received:#06x} does not match {computed:#06x}")]
    BadCrc {
        /// In the datagram.
        received: u16,
        /// Over its bytes.
        computed: u16,
    },
    /// More data bytes than its format carries, or an identifier too wide for it.
    #[error("not a CAN frame: {0}")]
    Unsupported(String),
}

/// The datagram that carries `frame`.
pub fn encode_datagram(frame: &CanFrame) -> Vec<u8> {
    let id = frame.id() | if frame.is_extended() { 1 << 31 } else { 0 };
    let mut body = Vec::with_capacity(HEADER_LEN + frame.data().len());
    let flags = if frame.is_fd() { FLAG_CANFD } else { 0 };
    body.extend_from_slice(&flags.to_le_bytes());
    body.extend_from_slice(&id.to_le_bytes());
    body.extend_from_slice(frame.data());
    let mut datagram = Vec::with_capacity(HEADER_LEN + frame.data().len());
    datagram.extend_from_slice(&MAGIC.to_le_bytes());
    datagram.extend_from_slice(&crc16_ccitt_false(&body).to_le_bytes());
    datagram.extend_from_slice(&body);
    datagram
}

/// The frame a datagram carries.
pub fn decode_datagram(datagram: &[u8]) -> Result<CanFrame, McastDatagramError> {
    if datagram.len() < HEADER_LEN {
        return Err(McastDatagramError::Truncated(datagram.len()));
    }
    let u16_at = |i: usize| u16::from_le_bytes([datagram[i], datagram[i + 1]]);
    let magic = u16_at(0);
    if magic != MAGIC {
        return Err(McastDatagramError::BadMagic(magic));
    }
    let received = u16_at(2);
    let computed = crc16_ccitt_false(&datagram[4..]);
    if received != computed {
        return Err(McastDatagramError::BadCrc { received, computed });
    }
    let raw_id = u32::from_le_bytes([datagram[6], datagram[7], datagram[8], datagram[9]]);
    let extended = raw_id & (1 << 31) != 0;
    let (id, data) = (raw_id & 0x1FFF_FFFF, &datagram[HEADER_LEN..]);
    if u16_at(4) & FLAG_CANFD != 0 {
        CanFrame::new_fd(id, extended, data)
    } else {
        CanFrame::new(id, extended, data)
    }
    .map_err(|e| McastDatagramError::Unsupported(e.to_string()))
}

/// A handle on one multicast bus.
#[derive(Debug)]
pub struct McastBus {
    rx: UdpSocket,
    tx: UdpSocket,
    own_source: SocketAddr,
    counters: Counters,
}

impl McastBus {
    /// Joins bus `bus` on the interface with address `iface`.
    pub fn open(bus: u8, iface: Ipv4Addr) -> Result<Self, BusError> {
        let group = group(bus);
        let ctx = |what: &str| format!("mcast:{bus} on {iface}: {what}");
        let io = |what: &str| {
            let context = ctx(what);
            move |e| BusError::io(context, e)
        };

        let rx = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
            .map_err(io("creating the receive socket"))?;
        rx.set_reuse_address(true)
            .map_err(io("setting SO_REUSEADDR"))?;
        rx.bind(&SocketAddrV4::new(group, PORT).into())
            .map_err(io("binding the receive socket"))?;
        rx.join_multicast_v4(&group, &iface)
            .map_err(io("joining the multicast group"))?;
        // Room for bursts (a 500 Hz IMU is 4000 datagrams/s): the kernel caps it at rmem_max.
        rx.set_recv_buffer_size(RECV_BUFFER_BYTES)
            .map_err(io("setting the receive buffer"))?;
        rx.set_nonblocking(true)
            .map_err(io("setting non-blocking"))?;

        let tx = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
            .map_err(io("creating the send socket"))?;
        tx.bind(&SocketAddrV4::new(iface, 0).into())
            .map_err(io("binding the send socket"))?;
        tx.set_multicast_if_v4(&iface)
            .map_err(io("choosing the multicast interface"))?;
        tx.set_multicast_loop_v4(true)
            .map_err(io("enabling multicast loopback"))?;
        let ttl = if iface.is_loopback() { 0 } else { 1 };
        tx.set_multicast_ttl_v4(ttl)
            .map_err(io("setting the multicast TTL"))?;
        tx.connect(&SocketAddrV4::new(group, PORT).into())
            .map_err(io("connecting the send socket"))?;
        tx.set_nonblocking(true)
            .map_err(io("setting non-blocking"))?;
        let own_source = tx
            .local_addr()
            .map_err(io("reading the send socket's address"))?
            .as_socket()
            .ok_or_else(|| BusError::io(ctx("send socket"), std::io::ErrorKind::Other.into()))?;

        if let Err(error) = drop_own_datagrams(&rx, own_source) {
            // The receiver drops them itself all the same, a system call each.
            tracing::debug!(%error, "mcast: no socket filter for our own datagrams");
        }

        Ok(Self {
            rx: UdpSocket::from_std(rx.into()).map_err(io("registering the receive socket"))?,
            tx: UdpSocket::from_std(tx.into()).map_err(io("registering the send socket"))?,
            own_source,
            counters: Counters::default(),
        })
    }

    /// The address this handle sends from.
    pub fn local_source(&self) -> SocketAddr {
        self.own_source
    }
}

/// Has the kernel drop, before they reach `rx`, the datagrams sent from `own` (the node's own
/// frames, which multicast loopback hands to every member on the host): half of what a node
/// on a two-node bus receives, each a wake-up and a system call. A classic BPF socket filter
/// of six instructions (written by hand: socket2 attaches it, no maintained crate assembles
/// classic BPF): on a UDP socket the program sees the packet from the UDP header, the IP
/// header at `SKF_NET_OFF`.
fn drop_own_datagrams(rx: &Socket, own: SocketAddr) -> std::io::Result<()> {
    let SocketAddr::V4(own) = own else {
        return Ok(());
    };
    let op = |code: u32, jt: u8, jf: u8, k: u32| libc::sock_filter {
        code: code as u16,
        jt,
        jf,
        k,
    };
    let source_ip = (libc::SKF_NET_OFF + 12) as u32;
    let program = [
        // The UDP source port; not ours: keep.
        op(libc::BPF_LD | libc::BPF_H | libc::BPF_ABS, 0, 0, 0),
        op(
            libc::BPF_JMP | libc::BPF_JEQ | libc::BPF_K,
            0,
            3,
            u32::from(own.port()),
        ),
        // The IPv4 source address; not ours: keep.
        op(libc::BPF_LD | libc::BPF_W | libc::BPF_ABS, 0, 0, source_ip),
        op(
            libc::BPF_JMP | libc::BPF_JEQ | libc::BPF_K,
            0,
            1,
            u32::from(*own.ip()),
        ),
        // Ours: drop.
        op(libc::BPF_RET | libc::BPF_K, 0, 0, 0),
        op(libc::BPF_RET | libc::BPF_K, 0, 0, u32::MAX),
    ];
    rx.attach_filter(&program)
}

impl CanBus for McastBus {
    async fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        self.tx
            .send(&encode_datagram(frame))
            .await
            .map_err(|e| BusError::io("mcast: sending a frame", e))?;
        Counters::bump(&self.counters.sent);
        Ok(())
    }

    async fn recv(&self) -> Result<CanFrame, BusError> {
        let mut buf = [0u8; 2048];
        loop {
            let (len, from) = self
                .rx
                .recv_from(&mut buf)
                .await
                .map_err(|e| BusError::io("mcast: receiving", e))?;
            if from == self.own_source {
                continue;
            }
            match decode_datagram(&buf[..len]) {
                Ok(frame) => {
                    Counters::bump(&self.counters.received);
                    return Ok(frame);
                }
                Err(error) => {
                    tracing::debug!(%from, %error, "dropped a multicast datagram");
                    let c = &self.counters;
                    Counters::bump(match error {
                        McastDatagramError::Truncated(_) => &c.truncated,
                        McastDatagramError::BadMagic(_) => &c.bad_magic,
                        McastDatagramError::BadCrc { .. } => &c.bad_crc,
                        McastDatagramError::Unsupported(_) => &c.unsupported,
                    });
                }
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
    fn datagram_layout() {
        let frame = CanFrame::extended(0x1801_552A, &[1, 2, 3]).unwrap();
        let d = encode_datagram(&frame);
        assert_eq!(&d[0..2], &[0x34, 0x29]);
        assert_eq!(&d[4..6], &[0, 0]);
        assert_eq!(&d[6..10], &(0x1801_552Au32 | 1 << 31).to_le_bytes());
        assert_eq!(&d[10..], &[1, 2, 3]);
        assert_eq!(u16::from_le_bytes([d[2], d[3]]), crc16_ccitt_false(&d[4..]));
        assert_eq!(decode_datagram(&d), Ok(frame));
        let standard = CanFrame::new(0x123, false, &[]).unwrap();
        assert_eq!(decode_datagram(&encode_datagram(&standard)), Ok(standard));
    }

    #[tokio::test]
    async fn the_kernel_drops_a_node_s_own_datagrams_and_keeps_the_others() {
        let bus = 211;
        let me = McastBus::open(bus, Ipv4Addr::LOCALHOST).unwrap();
        let other = McastBus::open(bus, Ipv4Addr::LOCALHOST).unwrap();
        me.send(&CanFrame::extended(1, &[1]).unwrap())
            .await
            .unwrap();
        other
            .send(&CanFrame::extended(2, &[2]).unwrap())
            .await
            .unwrap();
        // Read the socket itself, under the receiver's own check: the first datagram that
        // reaches it is the other node's.
        let mut buf = [0u8; 64];
        let (len, from) =
            tokio::time::timeout(std::time::Duration::from_secs(2), me.rx.recv_from(&mut buf))
                .await
                .expect("the other node's frame")
                .unwrap();
        assert_eq!(from, other.local_source());
        assert_eq!(decode_datagram(&buf[..len]).unwrap().data(), &[2]);
        assert!(
            me.rx.try_recv_from(&mut buf).is_err(),
            "nothing else queued"
        );
        let frame = other.recv().await.unwrap();
        assert_eq!(frame.data(), &[1], "the others still hear it");
    }

    #[test]
    fn bad_datagrams_are_errors() {
        let good = encode_datagram(&CanFrame::extended(5, &[9; 8]).unwrap());
        assert_eq!(
            decode_datagram(&good[..9]),
            Err(McastDatagramError::Truncated(9))
        );
        let mut bad_magic = good.clone();
        bad_magic[0] = 0;
        assert!(matches!(
            decode_datagram(&bad_magic),
            Err(McastDatagramError::BadMagic(_))
        ));
        let mut bad_crc = good.clone();
        bad_crc[12] ^= 0xFF;
        assert!(matches!(
            decode_datagram(&bad_crc),
            Err(McastDatagramError::BadCrc { .. })
        ));
        // A 9-byte payload with a valid CRC is not a classic frame.
        let mut long = good.clone();
        long.push(0);
        let crc = crc16_ccitt_false(&long[4..]).to_le_bytes();
        long[2..4].copy_from_slice(&crc);
        assert!(matches!(
            decode_datagram(&long),
            Err(McastDatagramError::Unsupported(_))
        ));
        // Flagged CAN FD, 9 bytes is not one of its lengths either.
        long[4] = FLAG_CANFD as u8;
        let crc = crc16_ccitt_false(&long[4..]).to_le_bytes();
        long[2..4].copy_from_slice(&crc);
        assert!(matches!(
            decode_datagram(&long),
            Err(McastDatagramError::Unsupported(_))
        ));
    }

    #[test]
    fn can_fd_frames_go_in_datagrams_flagged_fd() {
        let frame = CanFrame::fd_extended(0x1003_EB64, &[0x5A; 48]).unwrap();
        let datagram = encode_datagram(&frame);
        assert_eq!(datagram.len(), HEADER_LEN + 48);
        assert_eq!(u16::from_le_bytes([datagram[4], datagram[5]]), FLAG_CANFD);
        assert_eq!(decode_datagram(&datagram), Ok(frame));
        let classic = CanFrame::extended(0x1003_EB64, &[0x5A; 8]).unwrap();
        assert_eq!(decode_datagram(&encode_datagram(&classic)), Ok(classic));
    }
}
