//! The two CRCs of DroneCAN v0: the 16-bit transfer CRC (spec 4.1, "Transfer CRC") and the
//! 64-bit data type signature hash (spec 3, "Signature hash function").
//!
//! Both are standard catalogue algorithms, so they come from the `crc` crate: CRC-16-CCITT-FALSE
//! is the catalogue's `CRC_16_IBM_3740`, and the signature hash is `CRC_64_WE`.

use crc::{CRC_16_IBM_3740, CRC_64_WE, Crc};

const TRANSFER_CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);
const SIGNATURE_HASH: Crc<u64> = Crc::<u64>::new(&CRC_64_WE);

/// CRC-16-CCITT-FALSE (init 0xFFFF, poly 0x1021, no reflection, no output XOR) of `bytes`.
///
/// This is also the checksum of the UDP multicast bus datagram (spec 4.2).
pub fn crc16_ccitt_false(bytes: &[u8]) -> u16 {
    TRANSFER_CRC.checksum(bytes)
}

/// The transfer CRC of a multi-frame transfer: the CRC over the data type signature
/// (8 bytes, little-endian) followed by the payload.
pub fn transfer_crc(data_type_signature: u64, payload: &[u8]) -> u16 {
    let mut digest = TRANSFER_CRC.digest();
    digest.update(&data_type_signature.to_le_bytes());
    digest.update(payload);
    digest.finalize()
}

/// The signature hash (CRC-64-WE) of `bytes`: the DSDL signature of a normalized definition.
pub fn signature_hash(bytes: &[u8]) -> u64 {
    SIGNATURE_HASH.checksum(bytes)
}

/// Extends a signature with a nested type's signature (spec 3, "The hash extension
/// algorithm"): the hash continues from `current`, is fed `extension` then `current`,
/// each as 8 bytes LSB first.
pub fn signature_extend(current: u64, extension: u64) -> u64 {
    // The register continues from the un-XORed output of the previous hash.
    let mut digest = SIGNATURE_HASH.digest_with_initial(current ^ u64::MAX);
    digest.update(&extension.to_le_bytes());
    digest.update(&current.to_le_bytes());
    digest.finalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_values_of_the_catalogue() {
        assert_eq!(crc16_ccitt_false(b"123456789"), 0x29B1);
        assert_eq!(signature_hash(b"123456789"), 0x62EC_59E3_F1A4_F00A);
    }

    #[test]
    fn transfer_crc_is_the_crc_over_signature_then_payload() {
        let signature = 0x0123_4567_89AB_CDEFu64;
        let mut joined = signature.to_le_bytes().to_vec();
        joined.extend_from_slice(b"payload");
        assert_eq!(
            transfer_crc(signature, b"payload"),
            crc16_ccitt_false(&joined)
        );
    }
}
