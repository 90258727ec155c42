//! The log format of can-utils' `candump -L` (and what `canplayer -I` reads): one frame a
//! line, `(SECONDS.MICROS) IFACE FRAME`, where FRAME is the frame as [`CanFrame`] displays
//! it: the identifier in hex (3 digits for an 11-bit one, 8 for a 29-bit one), `#`, then the
//! data bytes in hex.
//!
//! ```text
//! (1797206405.694781) vcan0 1F01550A#00000000080000C0
//! (0000000002.000000) can0 123#
//! ```
//!
//! The reader takes data frames, classic and CAN FD (`ID##F` then the data, F the flags digit:
//! bit 0 the bit rate switch, bit 1 the error state indicator, which it does not keep). A line
//! of another kind (a remote frame `123#R`, an error frame) is an error that says what the
//! line holds and where it is.

use thiserror::Error;

use super::frame::{CanFrame, FrameError};

/// One line of a log: when, on which interface, what. Written as candump writes it (the
/// seconds padded to ten digits).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// The time stamp, µs (wall time since the epoch for candump; simulation time for the
    /// bench's recordings).
    pub t_us: u64,
    /// The interface name, e.g. `vcan0`.
    pub iface: String,
    /// The frame.
    pub frame: CanFrame,
}

impl LogLine {
    /// The line, without its newline.
    pub fn to_line(&self) -> String {
        Line {
            t_us: self.t_us,
            iface: &self.iface,
            frame: &self.frame,
        }
        .to_string()
    }
}

/// A line to write, borrowing its parts (a writer's line a frame, with no copy of the
/// interface's name); it displays without its newline.
#[derive(Debug, Clone, Copy)]
pub struct Line<'a> {
    /// The time stamp, µs.
    pub t_us: u64,
    /// The interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: &'a CanFrame,
}

impl std::fmt::Display for Line<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "({:010}.{:06}) {} {}",
            self.t_us / 1_000_000,
            self.t_us % 1_000_000,
            self.iface,
            self.frame
        )
    }
}

/// Why a line is not a classic data frame of a `candump -L` log.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CandumpError {
    /// The line is not `(SECONDS.MICROS) IFACE FRAME`.
    #[error("line {line}: expected `(SECONDS.MICROS) IFACE ID#DATA`, found {text:?}")]
    Shape {
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
    /// A field does not parse.
    #[error("line {line}: {what}: {text:?}")]
    Field {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        what: &'static str,
        /// The field.
        text: String,
    },
    /// A remote, error or CAN FD frame.
    #[error(
        "line {line}: {kind} frames are not read (a DroneCAN v0 bus carries classic data frames): {text:?}"
    )]
    Unsupported {
        /// 1-based line number.
        line: usize,
        /// The kind of frame.
        kind: &'static str,
        /// The line.
        text: String,
    },
    /// The identifier or the data do not make a frame.
    #[error("line {line}: {source}")]
    Frame {
        /// 1-based line number.
        line: usize,
        /// Why.
        source: FrameError,
    },
}

/// Parses line number `line` (1-based, for the errors) of a log.
pub fn parse_line(text: &str, line: usize) -> Result<LogLine, CandumpError> {
    let shape = || CandumpError::Shape {
        line,
        text: text.to_owned(),
    };
    let field = |what, text: &str| CandumpError::Field {
        line,
        what,
        text: text.to_owned(),
    };
    let (time, rest) = text
        .trim_end()
        .strip_prefix('(')
        .and_then(|t| t.split_once(") "))
        .ok_or_else(shape)?;
    let (seconds, micros) = time.split_once('.').ok_or_else(shape)?;
    let seconds: u64 = seconds
        .parse()
        .map_err(|_| field("the seconds are not a number", seconds))?;
    if micros.len() != 6 || !micros.bytes().all(|b| b.is_ascii_digit()) {
        return Err(field("the fraction is not six digits", micros));
    }
    let micros: u64 = micros.parse().expect("six digits");
    let (iface, frame) = rest.split_once(' ').ok_or_else(shape)?;
    let (id, data) = frame.split_once('#').ok_or_else(shape)?;
    let unsupported = |kind| CandumpError::Unsupported {
        line,
        kind,
        text: text.to_owned(),
    };
    let (fd, data) = match data.strip_prefix('#') {
        Some(flags_and_data) => {
            let mut chars = flags_and_data.chars();
            match chars.next() {
                Some(c) if c.is_ascii_hexdigit() => (true, chars.as_str()),
                _ => return Err(field("a CAN FD frame's flags are not one hex digit", data)),
            }
        }
        None => (false, data),
    };
    if data.starts_with(['R', 'r']) {
        return Err(unsupported("remote"));
    }
    let extended = match id.len() {
        3 => false,
        8 => true,
        _ => return Err(field("the identifier is not 3 or 8 hex digits", id)),
    };
    let id = u32::from_str_radix(id, 16).map_err(|_| field("the identifier is not hex", id))?;
    if extended && id & 0x2000_0000 != 0 {
        return Err(unsupported("error"));
    }
    if data.len() % 2 != 0 {
        return Err(field("the data are not whole bytes of hex", data));
    }
    let bytes = (0..data.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&data[i..i + 2], 16))
        .collect::<Result<Vec<u8>, _>>()
        .map_err(|_| field("the data are not hex", data))?;
    let frame = if fd {
        CanFrame::new_fd(id, extended, &bytes)
    } else {
        CanFrame::new(id, extended, &bytes)
    }
    .map_err(|source| CandumpError::Frame { line, source })?;
    Ok(LogLine {
        t_us: seconds * 1_000_000 + micros,
        iface: iface.to_owned(),
        frame,
    })
}

/// Parses a whole log; blank lines are skipped. The first bad line is the error.
pub fn parse_log(text: &str) -> Result<Vec<LogLine>, CandumpError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_line(l, i + 1))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candump_lines_round_trip() {
        for text in [
            "(1797206405.694781) vcan0 1F01550A#00000000080000C0",
            "(0000000000.000002) can0 123#",
            "(0000000012.345678) can0 0801E60A#0102030405060708",
            "(0000000012.345679) can0 0803EB64##1000102030405060708090A0B",
        ] {
            let line = parse_line(text, 1).unwrap();
            assert_eq!(line.to_line(), text);
        }
        let line = parse_line("(1797206405.694781) vcan0 1F01550A#00000000080000C0", 1).unwrap();
        assert_eq!(line.t_us, 1_797_206_405_694_781);
        assert_eq!(line.iface, "vcan0");
        assert!(line.frame.is_extended());
        assert_eq!(line.frame.id(), 0x1F01_550A);
        assert_eq!(line.frame.data(), [0, 0, 0, 0, 8, 0, 0, 0xC0]);
        let standard = parse_line("(2.000000) vcan0 001#", 1).unwrap();
        assert!(!standard.frame.is_extended());
        assert!(standard.frame.data().is_empty());
    }

    #[test]
    fn bad_lines_say_what_and_where() {
        let err = |text| parse_line(text, 7).unwrap_err();
        assert!(matches!(
            err("1797206405.694781 vcan0 123#"),
            CandumpError::Shape { line: 7, .. }
        ));
        assert!(matches!(
            err("(1.5) vcan0 123#"),
            CandumpError::Field {
                what: "the fraction is not six digits",
                ..
            }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 12#00"),
            CandumpError::Field {
                what: "the identifier is not 3 or 8 hex digits",
                ..
            }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123#0"),
            CandumpError::Field {
                what: "the data are not whole bytes of hex",
                ..
            }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123#GG"),
            CandumpError::Field {
                what: "the data are not hex",
                ..
            }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123#R"),
            CandumpError::Unsupported { kind: "remote", .. }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123##1DEADBEEF0011223344"),
            CandumpError::Frame {
                source: FrameError::FdLength(9),
                ..
            }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123##"),
            CandumpError::Field {
                what: "a CAN FD frame's flags are not one hex digit",
                ..
            }
        ));
        let fd = parse_line("(1.000000) vcan0 123##3DEADBEEF", 1).unwrap();
        assert!(fd.frame.is_fd());
        assert_eq!(fd.frame.data(), [0xDE, 0xAD, 0xBE, 0xEF]);
        assert!(matches!(
            err("(1.000000) vcan0 20000004#0004000000000000"),
            CandumpError::Unsupported { kind: "error", .. }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 800#"),
            CandumpError::Frame { line: 7, .. }
        ));
        assert!(matches!(
            err("(1.000000) vcan0 123#000102030405060708"),
            CandumpError::Frame { .. }
        ));
        assert!(err("(1.5) vcan0 123#").to_string().starts_with("line 7: "));
    }

    #[test]
    fn a_log_skips_blank_lines_and_stops_at_the_first_bad_one() {
        let log = "(1.000000) can0 123#01\n\n(1.000100) can0 0801E60A#C0\n";
        let lines = parse_log(log).unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[1].t_us, 1_000_100);
        let bad = "(1.000000) can0 123#01\nnot a frame\n";
        assert!(matches!(
            parse_log(bad),
            Err(CandumpError::Shape { line: 2, .. })
        ));
    }
}
