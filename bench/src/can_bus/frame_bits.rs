//! The length of a classic CAN frame on the wire, bit for bit (ISO 11898-1): the fields from
//! the start of frame to the CRC, with the stuff bits their values call for, then the CRC
//! delimiter, the ACK slot and delimiter, the end of frame and the intermission.
//!
//! ```text
//! extended data frame: SOF 1 · ID 11 · SRR 1 · IDE 1 · ID 18 · RTR 1 · r1 r0 2 · DLC 4 ·
//!                      data 8n · CRC 15 | CRC delim 1 · ACK 2 · EOF 7 | IFS 3
//! standard data frame: SOF 1 · ID 11 · RTR 1 · IDE 1 · r0 1 · DLC 4 · data 8n · CRC 15 | ...
//! ```
//!
//! Stuffing: after five equal bits in a row, from the SOF through the CRC, the transmitter
//! inserts one of the other value, which counts toward the next run. An extended frame with
//! 8 data bytes is 131 bits before stuffing (intermission included) and at most 160 with it.
//!
//! A CAN FD frame (ISO 11898-1:2015) switches to the data bitrate after its BRS bit and back
//! at its CRC delimiter:
//!
//! ```text
//! extended FD frame: SOF 1 · ID 11 · SRR 1 · IDE 1 · ID 18 · RRS 1 · FDF 1 · res 1 · BRS 1 |
//!                    ESI 1 · DLC 4 · data 8n · stuff count 4 · CRC 17 (n ≤ 16) or 21 ·
//!                    CRC delim 1 | ACK 2 · EOF 7 | IFS 3
//! ```
//!
//! Its stuffing is dynamic from the SOF through the data, then fixed: a stuff bit before the
//! stuff count and after every fourth bit of the stuff count and the CRC (6 with CRC-17, 7
//! with CRC-21), whatever their values.

use protocol::can::CanFrame;

/// The bits of one frame on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameBits {
    /// The bits stuffed dynamically, before stuffing: from the SOF through the CRC (classic),
    /// through the data (CAN FD).
    pub stuffed_region: u32,
    /// Stuff bits inserted (a CAN FD frame's fixed ones included).
    pub stuff: u32,
    /// Of them, a CAN FD frame's fixed stuff bits (0 for a classic frame).
    pub fixed_stuff: u32,
    /// Of them, the dynamic ones after the bit rate switch (0 for a classic frame).
    pub data_phase_stuff: u32,
    /// Of [`FrameBits::to_end_of_frame`], the bits at the data bitrate (0 for a classic frame).
    pub data_phase: u32,
    /// Bits until the receivers take the frame: everything up to the end of frame.
    pub to_end_of_frame: u32,
    /// Bits the bus is busy for: up to the end of frame, then the 3-bit intermission.
    pub with_intermission: u32,
}

/// The fixed tail after the CRC: delimiter 1, ACK slot 1, ACK delimiter 1, end of frame 7.
const TAIL_BITS: u32 = 10;
/// The intermission between frames.
const INTERMISSION_BITS: u32 = 3;

/// The bits of `frame` as a data frame.
pub fn frame_bits(frame: &CanFrame) -> FrameBits {
    if frame.is_fd() {
        return fd_frame_bits(frame);
    }
    let bits = stuffed_region(frame);
    let stuff = stuff_bits(&bits);
    let stuffed_region = bits.len() as u32;
    let to_end_of_frame = stuffed_region + stuff + TAIL_BITS;
    FrameBits {
        stuffed_region,
        stuff,
        fixed_stuff: 0,
        data_phase_stuff: 0,
        data_phase: 0,
        to_end_of_frame,
        with_intermission: to_end_of_frame + INTERMISSION_BITS,
    }
}

/// A CAN FD frame's DLC code for its data length.
fn fd_dlc(len: usize) -> u32 {
    match len {
        0..=8 => len as u32,
        _ => {
            8 + CanFrame::FD_LENGTHS
                .iter()
                .position(|&l| l == len)
                .expect("an FD length") as u32
                + 1
        }
    }
}

/// [`frame_bits`] of a CAN FD frame, its bit rate switched after BRS.
fn fd_frame_bits(frame: &CanFrame) -> FrameBits {
    let mut bits = Vec::with_capacity(600);
    push_identifier(&mut bits, frame);
    push(&mut bits, 0b101, 3); // FDF recessive, res dominant, BRS recessive
    let arbitration = bits.len();
    push(&mut bits, 0, 1); // ESI: error active
    push(&mut bits, fd_dlc(frame.data().len()), 4);
    push_data(&mut bits, frame.data());
    // Where the dynamic stuff bits fall: before the switch, or after it.
    let (nominal_stuff, all_stuff) = (stuff_bits(&bits[..arbitration]), stuff_bits(&bits));
    let crc_bits: u32 = if frame.data().len() <= 16 { 17 } else { 21 };
    let fixed_stuff = 1 + (4 + crc_bits) / 4;
    let stuffed_region = bits.len() as u32;
    let data_phase = (stuffed_region - arbitration as u32)
        + (all_stuff - nominal_stuff)
        + 4
        + crc_bits
        + fixed_stuff
        + 1;
    let to_end_of_frame = stuffed_region + all_stuff + 4 + crc_bits + fixed_stuff + TAIL_BITS;
    FrameBits {
        stuffed_region,
        stuff: all_stuff + fixed_stuff,
        fixed_stuff,
        data_phase_stuff: all_stuff - nominal_stuff,
        data_phase,
        to_end_of_frame,
        with_intermission: to_end_of_frame + INTERMISSION_BITS,
    }
}

/// The bits from the SOF through the CRC, in the order they go on the bus (true: recessive 1).
fn stuffed_region(frame: &CanFrame) -> Vec<bool> {
    let mut bits = Vec::with_capacity(128);
    push_identifier(&mut bits, frame);
    // The reserved bits, dominant: r1 and r0 (extended), r0 (standard).
    push(&mut bits, 0, if frame.is_extended() { 2 } else { 1 });
    push(&mut bits, frame.data().len() as u32, 4);
    push_data(&mut bits, frame.data());
    let crc = crc15(&bits);
    push(&mut bits, u32::from(crc), 15);
    bits
}

/// The `width` low bits of `value`, most significant first.
fn push(bits: &mut Vec<bool>, value: u32, width: u32) {
    bits.extend((0..width).rev().map(|i| value >> i & 1 == 1));
}

/// The SOF and the arbitration field, classic and CAN FD alike: the identifier, SRR and IDE
/// (recessive) of an extended frame, and the RTR (classic) or RRS (CAN FD) bit, dominant.
fn push_identifier(bits: &mut Vec<bool>, frame: &CanFrame) {
    let id = frame.id();
    push(bits, 0, 1); // SOF, dominant
    if frame.is_extended() {
        push(bits, id >> 18, 11);
        push(bits, 0b11, 2); // SRR, IDE: recessive
        push(bits, id & 0x3_FFFF, 18);
        push(bits, 0, 1); // RTR or RRS
    } else {
        push(bits, id, 11);
        push(bits, 0, 1); // RTR or RRS
        push(bits, 0, 1); // IDE, dominant: standard
    }
}

/// The data bytes, each most significant bit first.
fn push_data(bits: &mut Vec<bool>, data: &[u8]) {
    for &byte in data {
        push(bits, u32::from(byte), 8);
    }
}

/// The CAN CRC-15 (x¹⁵ + x¹⁴ + x¹⁰ + x⁸ + x⁷ + x⁴ + x³ + 1, register from 0) of `bits`.
fn crc15(bits: &[bool]) -> u16 {
    let mut crc: u16 = 0;
    for &bit in bits {
        let next = bit ^ (crc >> 14 & 1 == 1);
        crc = (crc << 1) & 0x7FFF;
        if next {
            crc ^= 0x4599;
        }
    }
    crc
}

/// The stuff bits a transmitter inserts in `bits`.
fn stuff_bits(bits: &[bool]) -> u32 {
    let mut stuff = 0;
    let mut last = None;
    let mut run = 0;
    for &bit in bits {
        if Some(bit) == last {
            run += 1;
        } else {
            last = Some(bit);
            run = 1;
        }
        if run == 5 {
            // The inserted bit is the other value, and starts the next run.
            stuff += 1;
            last = Some(!bit);
            run = 1;
        }
    }
    stuff
}

#[cfg(test)]
mod tests {
    use super::*;

    fn extended(id: u32, data: &[u8]) -> FrameBits {
        frame_bits(&CanFrame::extended(id, data).unwrap())
    }

    #[test]
    fn lengths_before_stuffing_are_the_fields() {
        // Extended: 54 + 8n from the SOF through the CRC; 67 + 8n with the tail and the
        // intermission (131 for 8 bytes).
        for n in 0..=8 {
            let bits = extended(0x1F01_550A, &vec![0x55; n]);
            assert_eq!(bits.stuffed_region, 54 + 8 * n as u32);
            assert_eq!(bits.with_intermission - bits.stuff, 67 + 8 * n as u32);
        }
        let standard = frame_bits(&CanFrame::new(0x123, false, &[0x55; 8]).unwrap());
        assert_eq!(standard.stuffed_region, 34 + 64);
        assert_eq!(standard.with_intermission - standard.stuff, 47 + 64);
    }

    #[test]
    fn a_can_fd_frame_has_its_fields_and_fixed_stuff_bits() {
        for (len, crc) in [(0usize, 17u32), (16, 17), (20, 21), (64, 21)] {
            let frame = CanFrame::fd_extended(0x1003_EB64, &vec![0x55; len]).unwrap();
            let bits = frame_bits(&frame);
            // SOF to BRS 36, ESI 1, DLC 4, data: the dynamic region.
            assert_eq!(bits.stuffed_region, 41 + 8 * len as u32, "{len}");
            let fixed = if crc == 17 { 6 } else { 7 };
            assert!(bits.stuff >= fixed, "{len}: {bits:?}");
            // ESI, DLC, data, stuff count, CRC, its fixed stuff, CRC delimiter, and the data's
            // dynamic stuff bits: at the data bitrate.
            let dynamic_after_brs =
                bits.data_phase - (1 + 4 + 8 * len as u32 + 4 + crc + fixed + 1);
            assert!(dynamic_after_brs <= bits.stuff - fixed, "{len}: {bits:?}");
            assert_eq!(
                bits.to_end_of_frame,
                bits.stuffed_region + bits.stuff + 4 + crc + 10,
                "{len}"
            );
        }
        assert_eq!(fd_dlc(12), 9);
        assert_eq!(fd_dlc(64), 15);
        assert_eq!(fd_dlc(7), 7);
    }

    #[test]
    fn the_crc_is_can_s_crc_15() {
        assert_eq!(crc15(&[false; 19]), 0);
        // One set bit leaves the polynomial in the register.
        assert_eq!(crc15(&[true]), 0x4599);
        // A frame's bits with their CRC after them divide by the polynomial.
        for data in [&[][..], &[0x12, 0x34], &[0xFF; 8]] {
            let bits = stuffed_region(&CanFrame::extended(0x1F01_550A, data).unwrap());
            assert_eq!(crc15(&bits), 0, "{data:?}");
        }
    }

    #[test]
    fn stuffing_counts_runs_of_five_including_the_stuff_bits() {
        assert_eq!(stuff_bits(&[false; 4]), 0);
        assert_eq!(stuff_bits(&[false; 5]), 1);
        // 0000 0|1 0000: the stuff bit (1) and the next four zeros make no run of five.
        // 00000 (1) 0000: after the stuff bit, four zeros are no run of five; a fifth is.
        assert_eq!(stuff_bits(&[false; 9]), 1);
        assert_eq!(stuff_bits(&[false; 10]), 2);
        assert_eq!(stuff_bits(&[true, false, true, false, true]), 0);
        // A stuffed 1 after five 0s, then four 1s: the 1s run with it to five.
        let mut bits = vec![false; 5];
        bits.extend([true; 4]);
        assert_eq!(stuff_bits(&bits), 2);
    }

    #[test]
    fn stuffing_depends_on_the_bits() {
        // All-zero data stuff a bit every four data bits; alternating data none.
        let zeros = extended(0x0803_EB64, &[0; 8]);
        let alternating = extended(0x0803_EB64, &[0x55; 8]);
        assert!(zeros.stuff >= 64 / 4, "{zeros:?}");
        assert!(alternating.stuff < zeros.stuff);
        // The worst case bounds every frame: ⌊(54 + 64 − 1) / 4⌋ = 29 stuff bits, 160 in all.
        for id in [0, 0x1FFF_FFFF, 0x0803_EB64, 0x1F01_550A] {
            for data in [[0u8; 8], [0xFF; 8], [0x0F; 8], [0xF0; 8]] {
                let bits = extended(id, &data);
                assert!(bits.stuff <= 29, "{id:#x} {data:?}: {bits:?}");
                assert!(bits.with_intermission <= 160);
            }
        }
    }
}
