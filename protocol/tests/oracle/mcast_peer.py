"""A pydronecan node on the DroneCAN UDP multicast bus, the oracle for our mcast backend.

Usage: mcast_peer.py BUS NODE_ID SECONDS

For SECONDS it broadcasts uavcan.equipment.esc.Status (esc_index 2, rpm 1234, voltage 12.5)
at 20 Hz through pydronecan's own `mcast:` driver, and prints one JSON line per
uavcan.equipment.esc.RawCommand it receives: {"source": N, "cmd": [...]}. It asks the first
node it hears a command from for its uavcan.protocol.GetNodeInfo, and prints the answer:
{"node_info": {"source": N, "name": "...", "software": [major, minor], "unique_id": [...],
"uptime_sec": N}}.

The bus stays on this machine, as our backend's does by default (scripts/pydronecan_loopback.py).
"""

import json
import os
import sys
import time

import dronecan

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "scripts"))
from pydronecan_loopback import use_loopback  # noqa: E402

use_loopback()


def main():
    bus, node_id, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    node = dronecan.make_node("mcast:" + bus, node_id=node_id)

    asked = set()

    def on_info(event):
        if event is None:
            print(json.dumps({"node_info": None}), flush=True)
            return
        info = event.response
        print(json.dumps({"node_info": {
            "source": event.transfer.source_node_id,
            "name": bytes(info.name).decode(),
            "software": [info.software_version.major, info.software_version.minor],
            "unique_id": list(info.hardware_version.unique_id),
            "uptime_sec": info.status.uptime_sec,
        }}), flush=True)

    def on_command(event):
        source = event.transfer.source_node_id
        line = {"source": source, "cmd": list(event.message.cmd)}
        print(json.dumps(line), flush=True)
        if source not in asked:
            asked.add(source)
            node.request(dronecan.uavcan.protocol.GetNodeInfo.Request(), source, on_info)

    node.add_handler(dronecan.uavcan.equipment.esc.RawCommand, on_command)
    status = dronecan.uavcan.equipment.esc.Status(
        error_count=7, voltage=12.5, current=1.5, temperature=300.0,
        rpm=1234, power_rating_pct=40, esc_index=2)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        node.broadcast(status)
        node.spin(0.05)
    print(json.dumps({"done": True}), flush=True)


if __name__ == "__main__":
    main()
