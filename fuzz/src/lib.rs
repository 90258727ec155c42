//! What the fuzz targets share: reading CAN frames out of the fuzzer's bytes, the round-trip
//! checks, and the seed inputs each target writes at start-up.
//!
//! Seeds: when `TAUFLOW_FUZZ_SEEDS` names a directory (scripts/fuzz.sh sets it to the
//! target's corpus), a target writes its seeds there before libFuzzer reads the corpus:
//! valid encodings made with the project's own encoders, so the fuzzer starts from inputs
//! that get past the magic numbers and CRCs.

use std::fmt::Debug;

use protocol::can::CanFrame;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Writes `seeds()` as `seed-NN` files into `$TAUFLOW_FUZZ_SEEDS`, when it is set.
pub fn write_seeds(seeds: impl FnOnce() -> Vec<Vec<u8>>) {
    let Some(dir) = std::env::var_os("TAUFLOW_FUZZ_SEEDS") else {
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    std::fs::create_dir_all(&dir).expect("the seed directory can be created");
    for (i, seed) in seeds().into_iter().enumerate() {
        std::fs::write(dir.join(format!("seed-{i:02}")), seed).expect("a seed can be written");
    }
}

/// Bytes of one frame record of [`frames`] before its data.
pub const FRAME_RECORD_HEADER: usize = 7;

/// CAN frames and their reception times (µs) read from the fuzzer's bytes, one record after
/// another: the CAN ID (u32, little-endian; bit 31 set: an 11-bit frame, the low 11 bits),
/// the data length (u8, modulo 9), the time since the previous frame (u16, units of 64 µs,
/// so up to 4.2 s: past the 2 s transfer timeout), then the data.
pub fn frames(mut bytes: &[u8]) -> Vec<(CanFrame, u64)> {
    let mut out = Vec::new();
    let mut now_us = 0u64;
    while bytes.len() >= FRAME_RECORD_HEADER {
        let raw = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        let len = usize::from(bytes[4] % 9);
        now_us += u64::from(u16::from_le_bytes([bytes[5], bytes[6]])) * 64;
        let rest = &bytes[FRAME_RECORD_HEADER..];
        let data = &rest[..len.min(rest.len())];
        let frame = if raw & (1 << 31) != 0 {
            CanFrame::new(raw & 0x7FF, false, data)
        } else {
            CanFrame::extended(raw & 0x1FFF_FFFF, data)
        };
        out.push((frame.expect("IDs and lengths are in range"), now_us));
        bytes = &rest[data.len()..];
    }
    out
}

/// The record of `frame` received `dt_us` after the previous one, as [`frames`] reads it.
pub fn frame_record(frame: &CanFrame, dt_us: u64) -> Vec<u8> {
    let raw = if frame.is_extended() {
        frame.id()
    } else {
        frame.id() | 1 << 31
    };
    let mut out = raw.to_le_bytes().to_vec();
    out.push(frame.data().len() as u8);
    out.extend_from_slice(&u16::try_from(dt_us / 64).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(frame.data());
    out
}

/// `value` encoded, decoded and encoded again: the same encoding (so NaNs compare equal)
/// and, when the value equals itself, the same value.
pub fn json_round_trip<T: Serialize + DeserializeOwned + PartialEq + Debug>(value: &T) {
    let first = protocol::link::codec::encode_json(value).expect("a decoded message encodes");
    let again: T = protocol::link::codec::decode_json(&first).unwrap_or_else(|e| {
        panic!(
            "{} does not decode again: {e}",
            String::from_utf8_lossy(&first)
        )
    });
    let second = protocol::link::codec::encode_json(&again).expect("a decoded message encodes");
    assert_eq!(
        String::from_utf8_lossy(&first),
        String::from_utf8_lossy(&second)
    );
    // A value holding a NaN is not equal to itself: compare only those that are (the JSON
    // above was already compared byte for byte).
    #[allow(clippy::eq_op)]
    if value == value {
        assert_eq!(&again, value);
    }
}

/// A TOML configuration parsed from `text` and checked by `validate`; when it is valid, it
/// is written back (`toml::to_string`), parsed again, still valid, written the same, and
/// equal to itself.
pub fn toml_config<T: Serialize + DeserializeOwned + PartialEq + Debug>(
    text: &str,
    validate: impl Fn(&T) -> Result<(), String>,
) -> Option<T> {
    let value: T = toml::from_str(text).ok()?;
    validate(&value).ok()?;
    let first = toml::to_string(&value).expect("a valid configuration can be written");
    let again: T = toml::from_str(&first)
        .unwrap_or_else(|e| panic!("the written configuration does not parse: {e}\n{first}"));
    if let Err(e) = validate(&again) {
        panic!("the written configuration is not valid: {e}\n{first}");
    }
    let second = toml::to_string(&again).expect("a valid configuration can be written");
    assert_eq!(first, second);
    // A configuration holding a NaN is not equal to itself: compare only those that are
    // (the TOML texts were compared above).
    #[allow(clippy::eq_op)]
    if value == value {
        assert_eq!(again, value);
    }
    Some(value)
}
