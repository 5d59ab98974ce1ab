"""SIL scenarios on an existing CAN interface (tools/run-sil runs it inside sil/bus/with-vcan,
so the interface is a real kernel vcan). One bus session for the whole run: candump records
every frame with kernel timestamps; per scenario the firmware and then the plant are started,
each waited for by its --ready-fd handshake, the plant runs to its end, the firmware is
stopped, and their outputs are kept.

Outputs in OUT: candump.log, candump.err, backend, <name>.csv, <name>.plant.json,
<name>.fw.json, <name>.log (plant stderr), <name>.fw.log (firmware stderr).
Exit status: 0 every plant run succeeded, 1 one failed (or a program did not start), 2 bad
usage, 125 candump (the bus machinery) could not be started.
"""
import argparse
import os
import socket
import subprocess
import sys
import time

from .session import EXIT_BUS, BusSession, LaunchError

PROG = "sil-launch scenarios"


def _priority(v):
    if not v.isdigit() or not 1 <= int(v) <= 99:
        raise argparse.ArgumentTypeError(f"'{v}': must be an integer 1..99")
    return int(v)


def parser():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True, help="build tree (sil/plant/imptrack-plant, sil/fw-sil/imptrack-fw-sil)")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--bus", default=os.environ.get("IMPTRACK_BUS", "vcan0"), help="CAN interface")
    ap.add_argument("--rate", default="1000", help="control rate, Hz")
    ap.add_argument("--duration", default="60", help="plant seconds per scenario")
    ap.add_argument("--delay", default="1", help="lockstep command delay, samples")
    ap.add_argument("--realtime", action="store_true", help="plant on absolute deadlines")
    ap.add_argument("--arith", default="double", help="firmware scalar type")
    ap.add_argument("--plant", choices=["linear", "nonlinear"], default="linear",
                    help="plant model (imptrack-plant --plant; default linear)")
    ap.add_argument("--plant-arg", action="append", default=[], metavar="OPTION=VALUE",
                    help="an option passed to the plant as is (e.g. --plant-arg=--spool-freq=50: "
                         "the nonlinear plant's parameters); repeatable")
    ap.add_argument("--params", default="hydraulic_1khz",
                    help="the firmware's parameter set (imptrack-fw-sil --params)")
    ap.add_argument("--spec", help="a design spec: the plant's (imptrack-plant --spec; --plant "
                    "must be linear) and checked by the firmware (imptrack-fw-sil --spec)")
    ap.add_argument("--sensor-set", help="the SENSOR layout on the bus, passed to plant and "
                    "firmware (--sensor-set of both; default: the parameter set's layout)")
    ap.add_argument("--sched-fifo", metavar="PRIO", type=_priority,
                    help="SCHED_FIFO priority 1..99, passed to plant and firmware")
    ap.add_argument("--mlockall", action="store_true", help="passed to plant and firmware")
    ap.add_argument("--ready-timeout", type=float, default=30.0,
                    help="seconds each program has to become ready (default 30)")
    ap.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                    help="NAME (min, nominal, max, v0..v7) or NAME=beta,ktp,kf")
    return ap


def param_set_layout(fw, params):
    """The SENSOR layout of the firmware's parameter set (imptrack-fw-sil --list-params), or
    None with the reason."""
    r = subprocess.run([fw, "--params", params, "--list-params"], capture_output=True, text=True)
    if r.returncode != 0:
        return None, r.stderr.strip()
    for line in r.stdout.splitlines():
        f = line.split()
        if f and f[0] == params:
            for x in f[1:]:
                if x.startswith("layout="):
                    return x[len("layout="):], ""
    return None, f"imptrack-fw-sil --list-params names no layout for '{params}'"


def main(argv):
    a = parser().parse_args(argv)
    if not a.scenarios:
        print(f"{PROG}: no scenario given", file=sys.stderr)
        return 2
    plant = os.path.join(a.bin, "sil", "plant", "imptrack-plant")
    fw = os.path.join(a.bin, "sil", "fw-sil", "imptrack-fw-sil")
    for b in (plant, fw):
        if not os.access(b, os.X_OK):
            print(f"{PROG}: missing binary {b}", file=sys.stderr)
            return 2
    try:
        socket.if_nametoindex(a.bus)
    except OSError:
        print(f"{PROG}: interface {a.bus} does not exist", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "backend"), "w") as fh:  # set by sil/bus/with-vcan
        fh.write(os.environ.get("IMPTRACK_BUS_BACKEND", "native") + "\n")

    substeps = os.environ.get("IMPTRACK_SUBSTEPS", "10")
    fw_args = ["--bus", a.bus, "--arith", a.arith, "--idle-timeout", "30"]
    if a.params != "hydraulic_1khz" or a.spec:
        fw_args += ["--params", a.params]
    spec_args = ["--spec", a.spec] if a.spec else []
    # The bus's sensor set: the one given, else the parameter set's layout, told to both programs
    # (the plant alone would send its own plant's full layout).
    sensor_set = a.sensor_set
    if not sensor_set:
        sensor_set, why = param_set_layout(fw, a.params)
        if sensor_set is None:
            print(f"{PROG}: --params {a.params}: {why}", file=sys.stderr)
            return 2
    spec_args += ["--sensor-set", sensor_set]
    fw_args += spec_args
    if a.realtime:
        mode_args = ["--realtime", "--substeps", substeps]
        fw_args += ["--realtime", "--rate", a.rate]
    else:
        mode_args = ["--delay", a.delay]

    status = 0
    total = len(a.scenarios)
    try:
        with BusSession(a.out, candump=[a.bus], sched_fifo=a.sched_fifo, mlockall=a.mlockall,
                        ready_timeout_s=a.ready_timeout) as s:
            for i, sc in enumerate(a.scenarios, 1):
                name = sc.split("=", 1)[0]
                q_args = ["--q", sc.split("=", 1)[1], "--name", name] if "=" in sc else ["--scenario", name]
                out = lambda ext: os.path.join(a.out, name + ext)  # noqa: E731
                start = time.monotonic()
                result = "ok"
                try:
                    # The firmware first, as a controller comes up before the machine moves: the
                    # plant starts its cycle on a STATUS (the boot-up, or the 10 Hz announcement
                    # an idle firmware repeats for a plant that starts later).
                    f = s.start("firmware", [fw] + fw_args + ["--stats", out(".fw.json")],
                                stderr=out(".fw.log"), rt=True)
                    p = s.start("plant", [plant, "--bus", a.bus] + q_args +
                                ["--rate", a.rate, "--duration", a.duration, "--plant", a.plant] + a.plant_arg + mode_args +
                                spec_args +
                                ["--csv", out(".csv"), "--summary", out(".plant.json")],
                                stderr=out(".log"), rt=True)
                    _, early = s.run_until([p], watch=[f])
                    if p.returncode != 0:
                        result = "FAILED"
                    if early is not None:
                        s.note(f"{name}: firmware ended before the plant ({early.returncode}); "
                               f"its stderr ends with: {early.stderr_tail(lines=1)}")
                    s.stop(f)
                except LaunchError as e:
                    result = "FAILED"
                    s.note(f"{name}: {e}")
                    for q in reversed(s.procs):
                        s.stop(q)
                if result != "ok":
                    status = 1
                last = ""
                try:
                    with open(out(".log"), "rb") as fh:
                        lines = fh.read().decode("utf-8", "replace").splitlines()
                        last = lines[-1] if lines else ""
                except OSError:
                    pass
                print(f"[{i}/{total}] {name:<10} {result:<6} {time.monotonic() - start:6.1f} s  {last}",
                      file=sys.stderr, flush=True)
    except LaunchError as e:  # candump: the bus machinery
        print(f"{PROG}: {e}", file=sys.stderr)
        return EXIT_BUS
    except KeyboardInterrupt as e:
        print(f"{PROG}: stopped ({e})", file=sys.stderr)
        return 1
    return status
