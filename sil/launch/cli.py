"""sil-launch: the SIL launcher's command line.

  sil-launch scenarios --bin BUILD --out DIR [options] -- SCENARIO...   SIL scenarios (tools/run-sil)
  sil-launch candump-ready --iface IFACE [--count N] [--timeout S]    wait for N raw receivers
  sil-launch -h | SUBCOMMAND -h
"""
import argparse
import sys
import time

from . import candump as cdm
from . import scenarios


def candump_ready(argv):
    """Waits until the kernel lists at least --count raw receivers (bound CAN_RAW sockets) on
    --iface: the readiness of candump watchers started outside a session. Exit 0 ready, 1
    timed out, 2 bad usage; without /proc/net/can a bounded wait of 0.5 s with a warning."""
    ap = argparse.ArgumentParser(prog="sil-launch candump-ready", description=candump_ready.__doc__)
    ap.add_argument("--iface", required=True)
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=10.0)
    a = ap.parse_args(argv)
    if not 1 <= a.count <= 1000:
        ap.error(f"--count {a.count}: must be 1..1000")
    if not 0 < a.timeout <= 3600:
        ap.error(f"--timeout {a.timeout:g}: must be 0 < S <= 3600")
    if not cdm.available():
        print("sil-launch: warning: the kernel has no /proc/net/can receive lists: a bounded "
              "wait of 0.5 s", file=sys.stderr)
        time.sleep(0.5)
        return 0
    t_end = time.monotonic() + a.timeout
    while True:
        n = len({s for d, s in cdm.raw_sockets(cdm.receivers()) if d == a.iface})
        if n >= a.count:
            return 0
        if time.monotonic() > t_end:
            print(f"sil-launch candump-ready: {n} of {a.count} receivers on {a.iface} after "
                  f"{a.timeout:g} s", file=sys.stderr)
            return 1
        time.sleep(0.005)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    cmds = {"scenarios": scenarios.main, "candump-ready": candump_ready}
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv else 2
    if argv[0] not in cmds:
        print(f"sil-launch: unknown subcommand '{argv[0]}' (allowed: {', '.join(cmds)})",
              file=sys.stderr)
        return 2
    return cmds[argv[0]](argv[1:])
