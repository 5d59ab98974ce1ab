"""candump's readiness, read from the kernel: the CAN core's receive lists.

candump has no ready signal of its own, and a probe frame is not an option (the log must hold
exactly the frames the run sent). The kernel shows every bound CAN_RAW socket's filters in
/proc/net/can/rcvlist_* (one line per filter: device, can_id, mask, function, userdata =
the socket, matches = frames delivered to it, ident "raw"). candump binds each of its sockets
after setting its filters and buffer size, and bind is where the kernel adds the receivers: a
new raw receiver on interface X means candump's socket for X is receiving.

Which receivers are candump's: those that were not there before it was started (their
userdata, the socket's hashed address, differs). The bus session starts candump before any
other process of the run, so nothing of the run can be mistaken for it.
"""
import glob
import os
import re

PROC_CAN = "/proc/net/can"

_DEV_LINE = re.compile(
    r"^\s*(?P<dev>\S+)\s+(?P<id>[0-9A-Fa-f]+)\s+(?P<mask>[0-9A-Fa-f]+)\s+(?P<fn>[0-9A-Fa-f]+)\s+"
    r"(?P<user>[0-9A-Fa-f]+)\s+(?P<matches>\d+)\s+(?P<ident>\S+)\s*$")


def available(proc_can=PROC_CAN):
    """True where the kernel publishes its CAN receive lists."""
    return bool(glob.glob(os.path.join(proc_can, "rcvlist_*")))


def receivers(proc_can=PROC_CAN):
    """Every CAN receiver the kernel lists: a list of dicts (list, dev, can_id, mask, socket,
    matches, ident). The device of a receiver on all interfaces is 'any'."""
    out = []
    for path in sorted(glob.glob(os.path.join(proc_can, "rcvlist_*"))):
        lst = os.path.basename(path)[len("rcvlist_"):]
        try:
            with open(path) as fh:
                lines = fh.read().splitlines()
        except OSError:
            continue
        for line in lines:
            m = _DEV_LINE.match(line)
            if not m or m.group("dev") == "device":
                continue
            out.append({"list": lst, "dev": m.group("dev"), "can_id": m.group("id"),
                        "mask": m.group("mask"), "socket": m.group("user"),
                        "matches": int(m.group("matches")), "ident": m.group("ident")})
    return out


def raw_sockets(rcv):
    """{(dev, socket)} of the raw receivers in a receivers() list."""
    return {(r["dev"], r["socket"]) for r in rcv if r["ident"] == "raw"}


def iface_of(spec):
    """The interface of a candump argument: 'vcan0', 'vcan0,123:7FF', 'any,0:0,#FFFFFFFF'."""
    return spec.split(",", 1)[0]


def new_raw_sockets(before, ifaces, proc_can=PROC_CAN):
    """{iface: {socket}} of the raw sockets on each of ifaces that are not in before (a
    raw_sockets() set), and the receivers read."""
    rcv = receivers(proc_can)
    now = raw_sockets(rcv) - before
    found = {i: {s for d, s in now if d == i} for i in ifaces}
    return found, rcv


def delivered(sockets, rcv):
    """Frames the kernel delivered to the given sockets: the sum of their receivers' matches
    (a frame counts once per filter it matches; candump's default is one filter per socket)."""
    return sum(r["matches"] for r in rcv if r["socket"] in sockets and r["ident"] == "raw")
