#!/usr/bin/env python3
"""What pydronecan, a peer DroneCAN implementation, makes of a tauflow bus.

Usage: dronecan_survey.py [BUS] [--node-id N] [--seconds S] [--json]

Listens on BUS (default mcast:0; socketcan:IFACE works too) as pydronecan node N (default
125) with tauflow's vendor types loaded from protocol/dsdl, as the DroneCAN GUI Tool would
(~/dronecan_vendor_specific_types/tauflow). Like the GUI Tool's node list, it asks every node
whose NodeStatus it hears for its uavcan.protocol.GetNodeInfo (pydronecan's NodeMonitor).
Every transfer is decoded; one pydronecan cannot decode is counted with its error.

It stops after S seconds, or on SIGINT or SIGTERM, and prints what it heard: each node with
its name and software version, the transfers by type, and the errors. With --json, one JSON
object: {"nodes": {"<id>": {"name": ..., "software": [major, minor], "unique_id": "<hex>"}},
"transfers": {"<type>": N}, "errors": N, "first_errors": [...]}. The exit status is 1 when
some transfer did not decode.
"""

import argparse
import json
import os
import signal
import sys
import time
from collections import Counter

import dronecan
from dronecan.app import node_monitor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pydronecan_loopback import use_loopback  # noqa: E402

OUR_DSDL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "protocol", "dsdl", "tauflow")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bus", nargs="?", default="mcast:0", help="mcast:N or socketcan:IFACE")
    parser.add_argument("--node-id", type=int, default=125, help="this listener's node ID")
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of text")
    args = parser.parse_args()

    dronecan.load_dsdl(OUR_DSDL)
    # load_dsdl makes every type anew; pydronecan's NodeMonitor, imported with the package,
    # would name the old ones in its handlers and never match a transfer.
    node_monitor.uavcan = dronecan.uavcan
    if args.bus.startswith("mcast:"):
        use_loopback()
    elif args.bus.startswith("socketcan:"):
        args.bus = args.bus[len("socketcan:"):]
    node = dronecan.make_node(args.bus, node_id=args.node_id)
    print(f"listening on {args.bus} as node {args.node_id}", file=sys.stderr, flush=True)
    monitor = node_monitor.NodeMonitor(node)
    # Kept as they come: the monitor forgets a node 3 s after its last NodeStatus.
    nodes = {}

    def on_update(event):
        entry = event.entry
        if entry.node_id == args.node_id:
            return
        info = entry.info
        if info is not None:
            nodes[str(entry.node_id)] = {
                "name": bytes(info.name).decode(),
                "software": [info.software_version.major, info.software_version.minor],
                "unique_id": bytes(info.hardware_version.unique_id).hex(),
            }
        else:
            nodes.setdefault(str(entry.node_id), None)

    monitor.add_update_handler(on_update)

    transfers = Counter()
    errors = []
    receive_frame = node._recv_frame

    def counted(frame):
        # pydronecan decodes a transfer as its last frame arrives, inside _recv_frame; a
        # transfer it cannot decode raises there (the error that ends a plain node.spin()).
        try:
            receive_frame(frame)
        except Exception as e:  # noqa: BLE001 - every failure is counted and reported
            errors.append(f"frame {frame.id:#010x}: {type(e).__name__}: {e}")

    node._recv_frame = counted

    def count(transfer):
        if transfer.direction != "rx" or transfer.source_node_id == args.node_id:
            return
        name = dronecan.get_dronecan_data_type(transfer.payload).full_name
        if transfer.service_not_message:
            name += " request" if transfer.request_not_response else " response"
        transfers[name] += 1

    node.add_transfer_hook(count)

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    end = time.monotonic() + args.seconds if args.seconds is not None else float("inf")
    while not stop and time.monotonic() < end:
        node.spin(0.05)
    node.close()

    nodes = dict(sorted(nodes.items(), key=lambda item: int(item[0])))
    if args.json:
        print(json.dumps({"nodes": nodes, "transfers": dict(transfers), "errors": len(errors),
                          "first_errors": errors[:10]}))
    else:
        for node_id, info in nodes.items():
            if info is None:
                print(f"  node {node_id:>3}: did not answer GetNodeInfo")
            else:
                print(f"  node {node_id:>3}: {info['name']} {info['software'][0]}.{info['software'][1]}"
                      f" (unique ID {info['unique_id']})")
        total = sum(transfers.values())
        print(f"  {total} transfers decoded, {len(errors)} that pydronecan could not decode")
        for name, n in transfers.most_common():
            print(f"    {n:>8}  {name}")
        for error in errors[:10]:
            print(f"  error: {error}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
