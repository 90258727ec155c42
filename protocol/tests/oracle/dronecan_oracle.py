#!/usr/bin/env python3
"""pydronecan as an oracle for tauflow's DroneCAN v0 codec (protocol/tests/pydronecan_codec.rs).

Reads JSON lines on stdin and writes one JSON line on stdout per input line, in order:

  encode      {"type": "<DSDL full name>", "fields": {...}, "source": N, "transfer_id": N,
               "priority": N, "canfd": false}
              -> {"frames": [{"id": <29-bit CAN ID>, "data": "<hex>", "fd": false}, ...]}
              ("canfd": true: DroneCAN FD framing, in CAN FD frames)
  decode      {"frames": [{"id": N, "data": "<hex>", "fd": false}, ...]}
              -> {"type": "<full name>", "type_id": N, "source": N, "transfer_id": N,
                  "priority": N, "fields": {...}}
  signatures  (no input) -> one object {"<full name>": {"id": <default ID or null>,
                                                        "signature": N}, ...}
  vendor_ids  (no input) -> one object {"<full name>": {"id": N, "kind": "message"|"service",
                                                        "taken_by": "<full name>" or null}}
              for every type of ours in protocol/dsdl: the type of the public DSDL set that
              pydronecan ships under the same ID and kind, if any.

Our vendor types are loaded from protocol/dsdl (tauflow/, one root namespace), as a user of
pydronecan or of the DroneCAN GUI Tool would (`dronecan.load_dsdl(".../protocol/dsdl/tauflow")`
or ~/dronecan_vendor_specific_types/tauflow).

Fields are plain JSON with the DSDL field names: nested types are objects, arrays are lists,
and the non-finite floats are the strings "NaN", "Infinity" and "-Infinity" (both ways).
A line that cannot be encoded or decoded gives {"error": "..."} instead, so that one bad
case neither stops the batch nor shifts the answers of the others.

Needs pydronecan (`pip install dronecan`); tested with dronecan 1.0.27 on Python 3.11.
"""

import json
import math
import os
import sys

import dronecan
from dronecan import dsdl, transport

# The public DSDL set as shipped, before ours is loaded: (default ID, kind) -> full name.
SHIPPED = {key: dtype.full_name for key, dtype in dronecan.DATATYPES.items()}
OUR_DSDL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "dsdl", "tauflow")
OUR_VENDOR_TYPES = [t.full_name for t in dsdl.parse_namespaces([OUR_DSDL])]
dronecan.load_dsdl(OUR_DSDL)

# The types tauflow implements: its messages, the service it answers and the nested types.
OUR_TYPES = [
    "tauflow.sim.LockstepSync",
    "uavcan.protocol.GetNodeInfo",
    "uavcan.protocol.SoftwareVersion",
    "uavcan.protocol.HardwareVersion",
    "uavcan.protocol.NodeStatus",
    "uavcan.equipment.ahrs.RawIMU",
    "uavcan.equipment.range_sensor.Measurement",
    "uavcan.equipment.esc.RawCommand",
    "uavcan.equipment.esc.Status",
    "uavcan.Timestamp",
    "uavcan.CoarseOrientation",
]

NON_FINITE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


# ---- JSON -> pydronecan ---------------------------------------------------------------------


def primitive_from_json(value, ptype):
    """A JSON value as the Python value a pydronecan primitive field of type `ptype` takes."""
    if ptype.kind == dsdl.PrimitiveType.KIND_BOOLEAN:
        if not isinstance(value, bool):
            raise ValueError(f"expected a bool, found {value!r}")
        return value
    if ptype.kind == dsdl.PrimitiveType.KIND_FLOAT:
        if isinstance(value, str):
            if value not in NON_FINITE:
                raise ValueError(f"expected a number or one of {list(NON_FINITE)}, found {value!r}")
            return NON_FINITE[value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"expected a number, found {value!r}")
        return float(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"expected an integer, found {value!r}")
    return value


def item_from_json(value, item_type):
    """One array item: a primitive value, or a new compound value filled from `value`."""
    if isinstance(item_type, dsdl.PrimitiveType):
        return primitive_from_json(value, item_type)
    if isinstance(item_type, dsdl.CompoundType):
        item = transport.CompoundValue(item_type)
        fill_compound(item, value)
        return item
    raise ValueError(f"unsupported array item type {item_type!r}")


def fill_array(array, values):
    """Replaces the items of a pydronecan array with `values` (a JSON list)."""
    if not isinstance(values, list):
        raise ValueError(f"expected a list, found {values!r}")
    max_size = transport.get_dronecan_data_type(array).max_size
    if len(values) > max_size:
        raise ValueError(f"{len(values)} items, more than the capacity of {max_size}")
    item_type = transport.get_dronecan_data_type(array).value_type
    array.clear()
    for value in values:
        array.append(item_from_json(value, item_type))


def fill_compound(obj, fields):
    """Sets the fields of a pydronecan compound value from a JSON object, recursively.

    Every name must be a field of the type: a misspelt name is an error, not ignored.
    """
    if not isinstance(fields, dict):
        raise ValueError(f"expected an object, found {fields!r}")
    known = transport.get_fields(obj)
    for name, value in fields.items():
        if name not in known or name.startswith("_"):
            full_name = transport.get_dronecan_data_type(obj).full_name
            raise ValueError(f"{full_name} has no field {name!r}")
        field = known[name]
        try:
            if isinstance(field, transport.PrimitiveValue):
                setattr(obj, name, primitive_from_json(value, transport.get_dronecan_data_type(field)))
            elif isinstance(field, transport.ArrayValue):
                fill_array(getattr(obj, name), value)
            elif isinstance(field, transport.CompoundValue):
                fill_compound(getattr(obj, name), value)
            else:
                raise ValueError(f"unsupported field kind {type(field).__name__}")
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from None


def encode(request):
    """An `encode` line -> the frames pydronecan sends for it."""
    full_name = request["type"]
    if full_name not in dronecan.TYPENAMES:
        raise ValueError(f"unknown type {full_name!r}")
    message = dronecan.TYPENAMES[full_name]()
    fill_compound(message, request["fields"])
    transfer = transport.Transfer(
        payload=message,
        source_node_id=request["source"],
        transfer_id=request["transfer_id"],
        transfer_priority=request["priority"],
        canfd=request.get("canfd", False),
    )
    return {
        "frames": [
            {"id": frame.message_id, "data": bytes(frame.bytes).hex(), "fd": frame.canfd}
            for frame in transfer.to_frames()
        ]
    }


# ---- pydronecan -> JSON ---------------------------------------------------------------------


def to_json(value):
    """A decoded pydronecan value as plain JSON: objects, lists, numbers, strings for non-finite floats."""
    if isinstance(value, transport.CompoundValue):
        fields = transport.get_fields(value)
        if transport.is_union(value):
            names = [transport.get_active_union_field(value) or next(iter(fields))]
        else:
            names = [name for name in fields if not name.startswith("_void_")]
        return {name: to_json(getattr(value, name)) for name in names}
    if isinstance(value, transport.ArrayValue):
        return [to_json(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, (bool, int, float)):
        return value
    raise ValueError(f"unexpected decoded value {value!r}")


def decode(request):
    """A `decode` line -> what pydronecan makes of the frames."""
    frames = [transport.Frame(f["id"], bytes.fromhex(f["data"]), canfd=f.get("fd", False))
              for f in request["frames"]]
    if not frames:
        raise ValueError("no frames")
    transfer = transport.Transfer()
    transfer.from_frames(frames)
    return {
        "type": transport.get_dronecan_data_type(transfer.payload).full_name,
        "type_id": transfer.data_type_id,
        "source": transfer.source_node_id,
        "transfer_id": transfer.transfer_id,
        "priority": transfer.transfer_priority,
        "fields": to_json(transfer.payload),
    }


# ---- main -----------------------------------------------------------------------------------


def signatures():
    out = {}
    for name in OUR_TYPES:
        dtype = dronecan.TYPENAMES[name]
        out[name] = {"id": dtype.default_dtid, "signature": dtype.get_data_type_signature()}
    return out


def vendor_ids():
    out = {}
    for name in OUR_VENDOR_TYPES:
        dtype = dronecan.TYPENAMES[name]
        kind = "service" if dtype.kind == dtype.KIND_SERVICE else "message"
        out[name] = {
            "id": dtype.default_dtid,
            "kind": kind,
            "taken_by": SHIPPED.get((dtype.default_dtid, dtype.kind)),
        }
    return out


def emit(obj):
    # allow_nan=False: a bare NaN token is not JSON; every non-finite float must be a string.
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")


def run_lines(handler):
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            result = handler(json.loads(line))
        except Exception as e:  # noqa: BLE001 - any failure is reported for its line
            result = {"error": f"{type(e).__name__}: {e}"}
        emit(result)
    sys.stdout.flush()


def main(argv):
    commands = {"encode": encode, "decode": decode}
    if len(argv) == 2 and argv[1] in commands:
        run_lines(commands[argv[1]])
    elif len(argv) == 2 and argv[1] == "signatures":
        emit(signatures())
    elif len(argv) == 2 and argv[1] == "vendor_ids":
        emit(vendor_ids())
    else:
        sys.stderr.write(__doc__)
        sys.stderr.write(f"\nusage: {argv[0]} encode|decode|signatures|vendor_ids\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
