#!/usr/bin/python3
"""The SIL part of tools/run-bench, run on a real kernel vcan (inside sil/bus/with-vcan: one VM
boot for every part). Each part is one bus session of the SIL launcher (sil/launch): candump for
the part, per scenario imptrack-plant and then imptrack-fw-sil, each waited for by its ready
handshake, the plant run to its end, the firmware stopped.

  sil_job.py --bin BUILD --out DIR [--bus IFACE] [--lockstep-duration S] [--sweep-duration S]
             [--sweeps N,N,...] [--realtime-duration S] [--no-realtime] [--no-fifo] [--fifo-prio P]

Parts (each in DIR/NAME): lockstep (nominal q, --delay 1), sweep-N (N scenarios: 1 nominal,
8 the box's vertices, else random:N:1), realtime-plain (--realtime at 1 kHz, default
scheduling) and realtime-fifo (the same with --sched-fifo P --mlockall for plant and firmware;
what each was granted is the "realtime" object of its stats JSON).
Per part, for tools/bench/report.py: candump.log, <name>.csv / .plant.json / .fw.json / .log /
.fw.log, backend, run.err (one line per scenario: "[i/n] name ok|FAILED seconds  last plant
line"), plant-times (per plant run: start ns, end ns, exit code; CLOCK_REALTIME in the guest),
plant-cpu (per plant run: wall, user and system seconds of the plant process alone), launch.json
(the session's timings), part.json (wall time, exit status, guest /proc/stat before and after).
DIR/markers gets "start NAME" / "end NAME" lines (epoch s) for the host's load log.
Exit status: 0 every part ran, 1 a part failed, 2 bad usage, 125 the bus machinery (candump).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "sil"))
from launch import EXIT_BUS, BusSession, LaunchError  # noqa: E402

PROG = "sil_job"


def positive(v):
    x = float(v)
    if not 0 < x <= 86400:
        raise argparse.ArgumentTypeError(f"'{v}': must be 0 < S <= 86400")
    return v


def sizes(v):
    try:
        n = [int(x) for x in v.split(",")] if v else []
    except ValueError:
        n = None
    if n is None or any(not 1 <= x <= 100000 for x in n):
        raise argparse.ArgumentTypeError(f"'{v}': must be a comma list of integers 1..100000")
    return n


def prio(v):
    if not v.isdigit() or not 1 <= int(v) <= 99:
        raise argparse.ArgumentTypeError(f"'{v}': must be an integer 1..99")
    return int(v)


def mark(out, what):
    with open(os.path.join(out, "markers"), "a") as fh:
        fh.write(f"{int(time.time())} {what}\n")


def read_text(path):
    try:
        with open(path) as fh:
            return fh.read()
    except OSError:
        return ""


def cpu_line():
    return read_text("/proc/stat").splitlines()[0]


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime, r.ru_stime


def run_part(a, name, scenarios, realtime, duration, fifo):
    """One part: one launcher session over the scenarios; writes the part's files."""
    d = os.path.join(a.out, name)
    os.makedirs(d, exist_ok=True)
    plant_bin = os.path.join(a.bin, "sil", "plant", "imptrack-plant")
    fw_bin = os.path.join(a.bin, "sil", "fw-sil", "imptrack-fw-sil")
    with open(os.path.join(d, "backend"), "w") as fh:  # set by sil/bus/with-vcan
        fh.write(os.environ.get("IMPTRACK_BUS_BACKEND", "native") + "\n")
    # The same programs and options as tools/run-sil's scenarios (sil-launch scenarios).
    fw_args = ["--bus", a.bus, "--arith", "double", "--idle-timeout", "30"]
    if realtime:
        mode_args = ["--realtime", "--substeps", os.environ.get("IMPTRACK_SUBSTEPS", "10")]
        fw_args += ["--realtime", "--rate", "1000"]
    else:
        mode_args = ["--delay", "1"]
    mark(a.out, f"start {name}")
    c0, t0 = cpu_line(), time.time_ns()
    status = 0
    err = open(os.path.join(d, "run.err"), "w")
    times = open(os.path.join(d, "plant-times"), "w")
    cpu = open(os.path.join(d, "plant-cpu"), "w")
    launch = {}
    try:
        with BusSession(d, candump=[a.bus], sched_fifo=a.fifo_prio if fifo else None,
                        mlockall=fifo, ready_timeout_s=30.0, log=err) as s:
            for i, sc in enumerate(scenarios, 1):
                sname = sc.split("=", 1)[0]
                q_args = (["--q", sc.split("=", 1)[1], "--name", sname] if "=" in sc
                          else ["--scenario", sname])
                out = lambda ext: os.path.join(d, sname + ext)  # noqa: E731
                t_mono, result = time.monotonic(), "ok"
                # The plant's own CPU time: RUSAGE_CHILDREN grows by a child's usage when it is
                # reaped, and the plant is the only child reaped between the two readings (the
                # firmware and candump are stopped later).
                u0, s0 = children_cpu()
                u1, s1 = u0, s0
                p_t0 = time.time_ns()
                p = f = None
                try:
                    # The firmware first, as tools/run-sil does (sil-launch scenarios): the plant
                    # starts its cycle on a STATUS from it (the idle firmware repeats it at
                    # 10 Hz), and its wall time is the plant's own run, as it always was.
                    f = s.start("firmware", [fw_bin] + fw_args + ["--stats", out(".fw.json")],
                                stderr=out(".fw.log"), rt=True)
                    p_t0 = time.time_ns()
                    p = s.start("plant", [plant_bin, "--bus", a.bus] + q_args +
                                ["--rate", "1000", "--duration", duration] + mode_args +
                                ["--csv", out(".csv"), "--summary", out(".plant.json")],
                                stderr=out(".log"), rt=True)
                    _, early = s.run_until([p], watch=[f])
                    if early is not None:
                        s.note(f"{sname}: firmware ended before the plant ({early.returncode})")
                    # RUSAGE_CHILDREN now holds the plant (reaped by run_until), not the firmware.
                    u1, s1 = children_cpu()
                except LaunchError as e:
                    s.note(f"{sname}: {e}")
                    if p is not None:
                        s.stop(p)
                p_t1 = time.time_ns()
                if p is None or p.returncode is None:
                    u1, s1 = u0, s0
                if f is not None:
                    s.stop(f)
                rc = p.returncode if p is not None else -1
                if rc != 0:
                    result, status = "FAILED", 1
                times.write(f"{p_t0} {p_t1} {rc}\n")
                times.flush()
                if p is not None and p.t_end is not None:
                    cpu.write(f"{p.t_end - p.t_start:.2f} {u1 - u0:.2f} {s1 - s0:.2f}\n")
                    cpu.flush()
                last = (read_text(out(".log")).splitlines() or [""])[-1]
                print(f"[{i}/{len(scenarios)}] {sname:<10} {result:<6} "
                      f"{time.monotonic() - t_mono:6.1f} s  {last}", file=err, flush=True)
        launch = s.stats()
    except LaunchError as e:  # candump: the bus machinery
        print(f"{PROG}: {name}: {e}", file=err, flush=True)
        status = EXIT_BUS
    except KeyboardInterrupt as e:
        print(f"{PROG}: {name}: stopped ({e})", file=err, flush=True)
        status = 1
    finally:
        err.close()
        times.close()
        cpu.close()
    t1, c1 = time.time_ns(), cpu_line()
    with open(os.path.join(d, "launch.json"), "w") as fh:
        json.dump(launch, fh, indent=2)
    # Guest CPU time over the part (USER_HZ ticks: cpu user nice system idle iowait irq softirq
    # steal), read by report.py's guest_cpu().
    with open(os.path.join(d, "part.json"), "w") as fh:
        json.dump({"wall_ns": t1 - t0, "rc": status, "nproc": os.cpu_count(),
                   "load": " ".join(read_text("/proc/loadavg").split()[:3]),
                   "clk_tck": os.sysconf("SC_CLK_TCK"), "stat_before": c0, "stat_after": c1}, fh)
        fh.write("\n")
    mark(a.out, f"end {name}")
    return status


def main():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--bus", default=os.environ.get("IMPTRACK_BUS", "vcan0"))
    ap.add_argument("--lockstep-duration", type=positive, default="30")
    ap.add_argument("--sweep-duration", type=positive, default="1")
    ap.add_argument("--sweeps", type=sizes, default=[1, 8, 64])
    ap.add_argument("--realtime-duration", type=positive, default="60")
    ap.add_argument("--no-realtime", action="store_true")
    ap.add_argument("--no-fifo", action="store_true")
    ap.add_argument("--fifo-prio", type=prio, default=80)
    a = ap.parse_args()
    plant_bin = os.path.join(a.bin, "sil", "plant", "imptrack-plant")
    for b in (plant_bin, os.path.join(a.bin, "sil", "fw-sil", "imptrack-fw-sil")):
        if not os.access(b, os.X_OK):
            print(f"{PROG}: missing binary {b}", file=sys.stderr)
            return 2
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "guest-uptime-at-job-start"), "w") as fh:
        fh.write(read_text("/proc/uptime").split()[0] + "\n")
    parts = [("lockstep", ["nominal"], False, a.lockstep_duration, False)]
    for n in a.sweeps:
        spec = {1: "nominal", 8: "vertices"}.get(n, f"random:{n}:1")
        listed = subprocess.run([plant_bin, "--list", spec], capture_output=True, text=True)
        scen = listed.stdout.split()
        if listed.returncode != 0 or len(scen) != n:
            print(f"{PROG}: imptrack-plant --list {spec} gave {len(scen)} scenarios (exit "
                  f"{listed.returncode}), expected {n}", file=sys.stderr)
            return 1
        parts.append((f"sweep-{n}", scen, False, a.sweep_duration, False))
    if not a.no_realtime:
        parts.append(("realtime-plain", ["nominal"], True, a.realtime_duration, False))
        if not a.no_fifo:
            parts.append(("realtime-fifo", ["nominal"], True, a.realtime_duration, True))
    status = 0
    for name, scen, realtime, duration, fifo in parts:
        rc = run_part(a, name, scen, realtime, duration, fifo)
        if rc == EXIT_BUS:
            return EXIT_BUS
        status = status or rc
    mark(a.out, "end job")
    return status


if __name__ == "__main__":
    sys.exit(main())
