#!/usr/bin/env python3
"""The bits of classic CAN data frames on the wire, counted one by one: an oracle for the
bench's bus model (bench/src/can_bus/frame_bits.rs), written apart from it from ISO 11898-1.

Reads `candump -L` lines on stdin, e.g. `(0000000001.000000) can0 0803EB64#0102030405060708`,
and prints one JSON line each: {"stuff": N, "to_end_of_frame": N, "with_intermission": N}.
The frame is laid out as a string of '0' and '1' (SOF, arbitration, control, data, CRC-15),
stuff bits are inserted into that string as a transmitter would, and the fixed tail (CRC
delimiter, ACK slot and delimiter, 7 bits of end of frame) and the 3-bit intermission added.
"""

import json
import sys

CRC15_POLY = 0x4599


def crc15(bits):
    crc = 0
    for b in bits:
        top = (crc >> 14) & 1
        crc = (crc << 1) & 0x7FFF
        if int(b) ^ top:
            crc ^= CRC15_POLY
    return crc


def field(value, width):
    return format(value, "0{}b".format(width))


def frame_string(can_id, extended, data):
    s = "0"  # SOF
    if extended:
        s += field(can_id >> 18, 11) + "1" + "1" + field(can_id & 0x3FFFF, 18) + "0" + "00"
    else:
        s += field(can_id, 11) + "0" + "0" + "0"
    s += field(len(data), 4)
    s += "".join(field(b, 8) for b in data)
    return s + field(crc15(s), 15)


def stuffed(s):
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


def main():
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        frame = line.split()[2]
        can_id, data = frame.split("#")
        data = bytes.fromhex(data)
        raw = frame_string(int(can_id, 16), len(can_id) == 8, data)
        on_wire = stuffed(raw)
        to_end = len(on_wire) + 1 + 2 + 7
        print(json.dumps({
            "stuff": len(on_wire) - len(raw),
            "to_end_of_frame": to_end,
            "with_intermission": to_end + 3,
        }))


if __name__ == "__main__":
    main()
