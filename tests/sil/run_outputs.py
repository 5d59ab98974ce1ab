#!/usr/bin/python3
"""Outputs are all or nothing on a real bus (ctest sil_run_outputs): a plant with no firmware on
the bus fails (exit 1), leaves no CSV (nor CSV.partial) and a summary that says "status":
"failed" with the reason, for both ways of finding out (no boot-up STATUS within
--wait-firmware; no COMMAND within --command-timeout); the firmware and the proxy, stopped by
their idle timeout, write their JSON under its own name and leave no .partial behind.

  run_outputs.py WITH_VCAN PLANT FW_SIL PROXY OUTDIR

Runs itself inside sil/bus/with-vcan; each program is one sil/launch session of its own (the
firmware and the proxy waited for by their --ready-fd handshake), then checks on the host.
"""
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "sil"))
from launch import BusSession, LaunchError  # noqa: E402


def inside(plant, fw, proxy, out):
    runs = [
        ("nofw", "plant", [plant, "--bus", "vcan0", "--wait-firmware", "1", "--duration", "1",
                           "--csv", f"{out}/nofw.csv", "--summary", f"{out}/nofw.json"],
         f"{out}/nofw.log", None),
        ("nocmd", "plant", [plant, "--bus", "vcan0", "--wait-firmware", "0", "--command-timeout",
                            "0.5", "--duration", "1", "--csv", f"{out}/nocmd.csv", "--summary",
                            f"{out}/nocmd.json"], f"{out}/nocmd.log", None),
        ("fw", "firmware", [fw, "--bus", "vcan0", "--idle-timeout", "1", "--stats",
                            f"{out}/fw.json"], f"{out}/fw.log", "fd"),
        ("proxy", "proxy", [proxy, "--plant-bus", "vcan0", "--fw-bus", "vcan1", "--idle-timeout",
                            "1", "--json", f"{out}/proxy.json"], f"{out}/proxy.log", "fd"),
    ]
    for name, role, argv, err, ready in runs:
        with BusSession(out) as s:
            try:
                p = s.start(role, argv, stderr=err, ready=ready)
                s.run_until([p], deadline_s=60)
                rc = p.returncode
            except LaunchError as e:
                print(f"run_outputs.py: {e}", file=sys.stderr)
                rc = "not-ready"
        with open(f"{out}/rc.txt", "a") as fh:
            fh.write(f"{name}={rc}\n")
    return 0


def main():
    if sys.argv[1] == "--inside":
        return inside(*sys.argv[2:6])
    wv, plant, fw, proxy, out = sys.argv[1:6]
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    with open(f"{out}/with-vcan.stderr", "wb") as err:
        rc = subprocess.call([wv, "--ifaces", "vcan0,vcan1", "--rw", out, "--timeout", "200", "--",
                              "/usr/bin/python3", os.path.abspath(__file__), "--inside", plant, fw,
                              proxy, out], stderr=err)
    if rc != 0:
        print(f"FAIL with-vcan exit {rc}")
        print(open(f"{out}/with-vcan.stderr").read())
        return 1
    fails = 0

    def check(ok, what):
        nonlocal fails
        print(("ok   " if ok else "FAIL ") + what)
        fails += not ok

    rc = dict(l.strip().split("=") for l in open(f"{out}/rc.txt") if "=" in l)
    print("exit codes:", rc)
    for name, why in (("nofw", "no STATUS frame from the firmware"),
                      ("nocmd", "COMMAND for step 0 not received")):
        check(rc.get(name) == "1", f"plant without firmware ({name}) exits 1, got {rc.get(name)}")
        for f in (f"{name}.csv", f"{name}.csv.partial", f"{name}.json.partial"):
            check(not os.path.exists(f"{out}/{f}"), f"{f} not left behind")
        s = json.load(open(f"{out}/{name}.json"))
        check(s.get("status") == "failed" and why in s.get("reason", ""),
              f"{name}.json says failed: {s.get('status')!r}, {s.get('reason')!r}")
        check(s.get("steps") == 0 and s.get("steps_requested") == 1000, f"{name}.json steps {s.get('steps')}")
    for name, f in (("fw", "fw.json"), ("proxy", "proxy.json")):
        check(rc.get(name) == "0", f"{name} exits 0 after its idle timeout, got {rc.get(name)}")
        check(os.path.exists(f"{out}/{f}") and not os.path.exists(f"{out}/{f}.partial"),
              f"{f} written under its name, no .partial")
        json.load(open(f"{out}/{f}"))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
