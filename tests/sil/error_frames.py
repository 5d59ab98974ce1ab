#!/usr/bin/python3
"""Error frames on a real kernel (ctest sil_error_frames): a virtual CAN interface never raises
bus errors by itself, so this injects them: cansend with an ID carrying CAN_ERR_FLAG
(0x20000000) writes a real error frame into the kernel's vcan, which loops it back to every raw
socket whose CAN_RAW_ERR_FILTER admits its class. imptrack-fw-sil must count each one (stats
error_frames), ignore it for control, and keep running; candump (with an error filter
#FFFFFFFF) must see the same.

  error_frames.py WITH_VCAN FW_SIL OUTDIR

Runs itself inside sil/bus/with-vcan (one bus session of sil/launch: candump ready by the
kernel's receive lists, the firmware by its --ready-fd handshake), then checks on the host.
"""
import json
import os
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "sil"))
from launch import BusSession, LaunchError  # noqa: E402


def inside(fw, out):
    with BusSession(out, candump=["vcan0,0:0,#FFFFFFFF"]) as s:  # all IDs and every error class
        f = s.start("firmware", [fw, "--bus", "vcan0", "--idle-timeout", "20", "--stats",
                                 f"{out}/fw.json"], stderr=f"{out}/fw.log")
        # CAN_ERR_CRTL (controller problems) with RX overflow, CAN_ERR_PROT (protocol
        # violation), CAN_ERR_BUSOFF: three classes, five frames.
        for frame in ("20000004#0001000000000000", "20000004#0001000000000000",
                      "20000008#0002000000000000", "20000040#0000000000000000",
                      "20000008#0004000000000000"):
            c = s.start("injector", ["cansend", "vcan0", frame], ready=None)
            s.run_until([c], deadline_s=10)
            if c.returncode != 0:
                raise LaunchError(c, f"cansend {frame}: exit {c.returncode}")
        time.sleep(1)  # the firmware's cycle takes them in
        rc = s.stop(f)
    with open(f"{out}/rc.txt", "w") as fh:
        fh.write(f"fw_rc={rc}\n")
    return 0


def main():
    if sys.argv[1] == "--inside":
        try:
            return inside(sys.argv[2], sys.argv[3])
        except LaunchError as e:
            print(f"error_frames.py: {e}", file=sys.stderr)
            return 1
    wv, fw, out = sys.argv[1:4]
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    with open(f"{out}/with-vcan.stderr", "wb") as err:
        rc = subprocess.call([wv, "--ifaces", "vcan0", "--rw", out, "--timeout", "200", "--",
                              "/usr/bin/python3", os.path.abspath(__file__), "--inside", fw, out],
                             stderr=err)
    if rc != 0:
        print(f"FAIL with-vcan exit {rc}")
        print(open(f"{out}/with-vcan.stderr").read())
        return 1
    fails = 0

    def check(ok, what):
        nonlocal fails
        print(("ok   " if ok else "FAIL ") + what)
        fails += not ok

    rc = open(f"{out}/rc.txt").read().strip()
    check(rc == "fw_rc=0", f"firmware exits cleanly after SIGTERM ({rc})")
    st = json.load(open(f"{out}/fw.json"))
    check(st["error_frames"] == 5, f"firmware counted {st['error_frames']} error frames (want 5)")
    check(st["foreign_ids"] == 0 and st["crc_errors"] == 0,
          f"error frames are not data frames (foreign {st['foreign_ids']}, crc {st['crc_errors']})")
    log = open(f"{out}/candump.log").read()
    n = len(re.findall(r"\s200000(04|08|40)#", log))
    check(n == 5, f"candump recorded {n} error frames (want 5)")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
