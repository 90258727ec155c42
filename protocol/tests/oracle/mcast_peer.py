"""A pydronecan node on the DroneCAN UDP multicast bus, the oracle for our mcast backend.

Usage: mcast_peer.py BUS NODE_ID SECONDS

For SECONDS it broadcasts uavcan.equipment.esc.Status (esc_index 2, rpm 1234, voltage 12.5)
at 20 Hz through pydronecan's own `mcast:` driver, and prints one JSON line per
uavcan.equipment.esc.RawCommand it receives: {"source": N, "cmd": [...]}.

pydronecan's driver joins the group on the interface of the default route. The test keeps
the bus on this machine, as our backend does by default: the driver's sockets are given the
loopback interface (IP_MULTICAST_IF, and the membership's interface) and a TTL of 0.
"""

import json
import socket as _socket
import sys
import time
import types

import dronecan
import dronecan.driver.mcast as mcast_driver

LOOPBACK = _socket.inet_aton("127.0.0.1")


class _LoopbackSocket(_socket.socket):
    def setsockopt(self, level, option, value, *rest):
        if level == _socket.IPPROTO_IP and option == _socket.IP_ADD_MEMBERSHIP:
            value = bytes(value[:4]) + LOOPBACK  # struct ip_mreq: group, interface
        return super().setsockopt(level, option, value, *rest)

    def connect(self, address):
        super().setsockopt(_socket.IPPROTO_IP, _socket.IP_MULTICAST_IF, LOOPBACK)
        super().setsockopt(_socket.IPPROTO_IP, _socket.IP_MULTICAST_TTL, 0)
        return super().connect(address)


_shim = types.ModuleType("socket")
_shim.__dict__.update(_socket.__dict__)
_shim.socket = _LoopbackSocket
mcast_driver.socket = _shim


def main():
    bus, node_id, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    node = dronecan.make_node("mcast:" + bus, node_id=node_id)

    def on_command(event):
        line = {"source": event.transfer.source_node_id, "cmd": list(event.message.cmd)}
        print(json.dumps(line), flush=True)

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
