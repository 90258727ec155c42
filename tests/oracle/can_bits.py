#!/usr/bin/env python3
"""The bits of CAN data frames on the wire, classic and CAN FD, counted one by one: an oracle
for the bench's bus model (bench/src/can_bus/frame_bits.rs), written apart from it from
ISO 11898-1:2015.

Reads `candump -L` lines on stdin, e.g. `(0000000001.000000) can0 0803EB64#0102030405060708`
(classic) or `... can0 0803EB64##1<data>` (CAN FD, the bit rate switched), and prints one
JSON line each: {"stuff": N, "to_end_of_frame": N, "with_intermission": N, "data_phase": N}.

Each frame is laid out as a string of '0' and '1' and stuffed as a transmitter would:
- classic: SOF, arbitration, control, data and CRC-15, stuffed dynamically (a bit of the other
  value after five equal ones); then the fixed tail: CRC delimiter, ACK slot and delimiter,
  7 bits of end of frame; then the 3-bit intermission.
- CAN FD: SOF, arbitration (RRS), FDF, res, BRS, ESI, DLC and data, stuffed dynamically; then
  the stuff count (the dynamic stuff bits modulo 8, Gray-coded, and its parity) and the
  CRC-17 (up to 16 data bytes) or CRC-21, with a fixed stuff bit before the stuff count and
  after every fourth bit (whatever the values, so the CRC's value, computed here over the
  stuffed bits, does not change the length); then the tail and the intermission.
  `data_phase` counts the bits sent at the data bitrate: those after BRS through the CRC
  delimiter.
"""

import json
import sys

CRC15_POLY = 0x4599
CRC17_POLY = 0x1685B
CRC21_POLY = 0x102899
FD_LENGTHS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]


def crc(bits, poly, width, init=0):
    value = init
    for b in bits:
        top = (value >> (width - 1)) & 1
        value = (value << 1) & ((1 << width) - 1)
        if int(b) ^ top:
            value ^= poly
    return value


def field(value, width):
    return format(value, "0{}b".format(width))


def stuffed(s):
    """`s` with dynamic stuff bits inserted: one of the other value after five equal bits,
    which counts toward the next run."""
    out = []
    run_bit, run = None, 0
    for b in s:
        out.append(b)
        if b == run_bit:
            run += 1
        else:
            run_bit, run = b, 1
        if run == 5:
            stuff = "1" if b == "0" else "0"
            out.append(stuff)
            run_bit, run = stuff, 1
    return "".join(out)


def classic(can_id, extended, data):
    s = "0"  # SOF
    if extended:
        s += field(can_id >> 18, 11) + "1" + "1" + field(can_id & 0x3FFFF, 18) + "0" + "00"
    else:
        s += field(can_id, 11) + "0" + "0" + "0"
    s += field(len(data), 4)
    s += "".join(field(b, 8) for b in data)
    raw = s + field(crc(s, CRC15_POLY, 15), 15)
    on_wire = stuffed(raw)
    to_end = len(on_wire) + 1 + 2 + 7
    return len(on_wire) - len(raw), to_end, 0


GRAY = [0b000, 0b001, 0b011, 0b010, 0b110, 0b111, 0b101, 0b100]


def fd(can_id, extended, data):
    if len(data) not in FD_LENGTHS:
        raise ValueError("not a CAN FD length: {}".format(len(data)))
    arbitration = "0"  # SOF
    if extended:
        arbitration += field(can_id >> 18, 11) + "1" + "1" + field(can_id & 0x3FFFF, 18) + "0"
    else:
        arbitration += field(can_id, 11) + "0" + "0"
    arbitration += "1" + "0" + "1"  # FDF, res, BRS
    data_bits = "0" + field(FD_LENGTHS.index(len(data)), 4)  # ESI, DLC
    data_bits += "".join(field(b, 8) for b in data)
    # Dynamic stuffing runs across the switch: stuff the whole, then split it at BRS.
    whole = stuffed(arbitration + data_bits)
    # The stuffed arbitration is a prefix of the whole; where it ends, so does BRS.
    head = stuffed(arbitration)
    assert whole.startswith(head)
    dynamic = len(whole) - len(arbitration) - len(data_bits)
    count = GRAY[dynamic % 8]
    stuff_count = field(count, 3) + str(bin(count).count("1") % 2)
    crc_width, poly = (17, CRC17_POLY) if len(data) <= 16 else (21, CRC21_POLY)
    crc_bits = field(crc(whole + stuff_count, poly, crc_width, 1 << (crc_width - 1)), crc_width)
    # The fixed stuff bits: one before the stuff count, one after every fourth bit.
    tail = stuff_count + crc_bits
    fixed_out = []
    previous = whole[-1]
    for i, b in enumerate(tail):
        if i % 4 == 0:
            fixed_out.append("1" if previous == "0" else "0")
        fixed_out.append(b)
        previous = b
    fixed = len(fixed_out) - len(tail)
    on_wire = whole + "".join(fixed_out) + "1"  # ... CRC delimiter
    to_end = len(on_wire) + 2 + 7
    data_phase = len(on_wire) - len(head)
    return dynamic + fixed, to_end, data_phase


def main():
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        frame = line.split()[2]
        can_id, rest = frame.split("#", 1)
        is_fd = rest.startswith("#")
        data = bytes.fromhex(rest[2:] if is_fd else rest)
        count = fd if is_fd else classic
        stuff, to_end, data_phase = count(int(can_id, 16), len(can_id) == 8, data)
        print(json.dumps({
            "stuff": stuff,
            "to_end_of_frame": to_end,
            "with_intermission": to_end + 3,
            "data_phase": data_phase,
        }))


if __name__ == "__main__":
    main()
