//! The bus URI: `mcast:N[?iface=ADDR]` or `socketcan:IFACE`.

use std::net::Ipv4Addr;
use std::str::FromStr;

use thiserror::Error;

/// Where a bus is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusUri {
    /// The UDP multicast bus number `bus` (group 239.65.82.`bus`), joined on the interface
    /// with address `iface`: 127.0.0.1 by default, so the traffic stays on this machine.
    Mcast {
        /// Bus number, 0 to 255.
        bus: u8,
        /// Address of the interface to send and join on.
        iface: Ipv4Addr,
    },
    /// A SocketCAN interface, e.g. `vcan0` or `can0`.
    SocketCan {
        /// Interface name.
        iface: String,
    },
}

/// A URI that names no bus.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UriError {
    /// No known scheme.
    #[error(
        "unknown CAN bus `{0}`: expected `mcast:N` (N = 0..255, e.g. mcast:0) or `socketcan:IFACE` (e.g. socketcan:vcan0)"
    )]
    Scheme(String),
    /// A bad bus number.
    #[error("bad multicast bus number in `{0}`: expected 0..255, e.g. mcast:0")]
    BusNumber(String),
    /// A bad option after `?`.
    #[error(
        "bad option `{option}` in `{uri}`: the only option is iface=A.B.C.D (the address of the interface to use)"
    )]
    Option {
        /// The whole URI.
        uri: String,
        /// The option.
        option: String,
    },
    /// An empty or too long interface name.
    #[error(
        "bad SocketCAN interface name in `{0}`: expected 1 to 15 characters, e.g. socketcan:vcan0"
    )]
    Interface(String),
}

impl BusUri {
    /// The default bus: `mcast:0` on loopback.
    pub fn default_mcast() -> Self {
        BusUri::Mcast {
            bus: 0,
            iface: Ipv4Addr::LOCALHOST,
        }
    }
}

impl FromStr for BusUri {
    type Err = UriError;

    fn from_str(uri: &str) -> Result<Self, UriError> {
        if let Some(rest) = uri.strip_prefix("mcast:") {
            let (number, options) = rest.split_once('?').unwrap_or((rest, ""));
            let bus = if number.is_empty() {
                0
            } else {
                number
                    .parse::<u8>()
                    .map_err(|_| UriError::BusNumber(uri.into()))?
            };
            let mut iface = Ipv4Addr::LOCALHOST;
            for option in options.split('&').filter(|o| !o.is_empty()) {
                let bad = || UriError::Option {
                    uri: uri.into(),
                    option: option.into(),
                };
                match option.split_once('=') {
                    Some(("iface", addr)) => iface = addr.parse().map_err(|_| bad())?,
                    _ => return Err(bad()),
                }
            }
            return Ok(BusUri::Mcast { bus, iface });
        }
        if let Some(iface) = uri.strip_prefix("socketcan:") {
            // Linux interface names are at most 15 bytes (IFNAMSIZ - 1).
            if iface.is_empty() || iface.len() > 15 || iface.contains(['/', ' ']) {
                return Err(UriError::Interface(uri.into()));
            }
            return Ok(BusUri::SocketCan {
                iface: iface.into(),
            });
        }
        Err(UriError::Scheme(uri.into()))
    }
}

impl std::fmt::Display for BusUri {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BusUri::Mcast { bus, iface } if *iface == Ipv4Addr::LOCALHOST => {
                write!(f, "mcast:{bus}")
            }
            BusUri::Mcast { bus, iface } => write!(f, "mcast:{bus}?iface={iface}"),
            BusUri::SocketCan { iface } => write!(f, "socketcan:{iface}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_forms() {
        assert_eq!("mcast:0".parse(), Ok(BusUri::default_mcast()));
        assert_eq!("mcast:".parse(), Ok(BusUri::default_mcast()));
        assert_eq!(
            "mcast:3?iface=192.168.1.7".parse(),
            Ok(BusUri::Mcast {
                bus: 3,
                iface: Ipv4Addr::new(192, 168, 1, 7)
            })
        );
        assert_eq!(
            "socketcan:vcan0".parse(),
            Ok(BusUri::SocketCan {
                iface: "vcan0".into()
            })
        );
    }

    #[test]
    fn bad_uris_say_what_is_expected() {
        let err = "can0".parse::<BusUri>().unwrap_err();
        assert!(err.to_string().contains("mcast:N"));
        assert!(matches!(
            "mcast:256".parse::<BusUri>(),
            Err(UriError::BusNumber(_))
        ));
        assert!(matches!(
            "mcast:1?ttl=3".parse::<BusUri>(),
            Err(UriError::Option { .. })
        ));
        assert!(matches!(
            "mcast:1?iface=x".parse::<BusUri>(),
            Err(UriError::Option { .. })
        ));
        assert!(matches!(
            "socketcan:".parse::<BusUri>(),
            Err(UriError::Interface(_))
        ));
        assert!(matches!(
            "socketcan:a_very_long_interface".parse::<BusUri>(),
            Err(UriError::Interface(_))
        ));
    }

    #[test]
    fn displays_back_to_the_uri() {
        for uri in ["mcast:0", "mcast:9?iface=10.0.0.1", "socketcan:vcan0"] {
            assert_eq!(uri.parse::<BusUri>().unwrap().to_string(), uri);
        }
    }
}
