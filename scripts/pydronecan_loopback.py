"""Keeps pydronecan's `mcast:` driver on this machine, as tauflow's mcast bus is by default.

pydronecan's driver joins the group on the interface of the default route. `use_loopback()`
gives its sockets the loopback interface (the membership's interface and IP_MULTICAST_IF)
and a TTL of 0. Import this module before making a node.
"""

import socket as _socket
import types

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


def use_loopback():
    """Makes every mcast node made from now on use the loopback interface."""
    shim = types.ModuleType("socket")
    shim.__dict__.update(_socket.__dict__)
    shim.socket = _LoopbackSocket
    mcast_driver.socket = shim
