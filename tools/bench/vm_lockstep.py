#!/usr/bin/python3
"""SIL lockstep steps/s in the QEMU VM (sil/bus/with-vcan --backend vm), the VM's previous
configuration against its current one, alternated boot by boot in one run (so the ratio holds on
a loaded machine). Run on the host, one VM at a time (hold the machine's VM lock around it).

  vm_lockstep.py --bin BUILD [--bin-before BUILD] [--with-vcan-before PATH] --out DIR
                 [--reps N] [--duration S] [--also-cpu MODEL ...] [--also-env NAME=VALUE ...]
                 [--also-smp N ...] [--also-latency]

Configurations (each boot runs tools/bench/sil_job.py's lockstep part: imptrack-fw-sil,
imptrack-plant nominal --delay 1 for S simulated seconds, candump recording):
  before   2 vCPUs, the programs of --bin-before (default --bin), candump at nice 0. The
           original programs, with the outputs of the current ones: a build of the current tree
           with tools/bench/vm_lockstep_before.patch applied (`git apply`; the plant and the
           firmware without the batched SocketCAN send/receive); with --with-vcan-before, the
           VM started by that script (an earlier sil/bus/with-vcan, e.g. `git show
           REV:sil/bus/with-vcan` placed in that tree's sil/bus/)
  after    1 vCPU (with-vcan's default), the guest scheduler tools/run-sil asks for in lockstep
           (with-vcan --sched throughput), the programs of --bin, candump as sil/launch starts it
  after-latency  (--also-latency) as after, with the guest kernel's own scheduler (--sched
           latency: a woken task may preempt the running one)
  after-MODEL  (--also-cpu MODEL) as after, with the guest CPU model MODEL (IMPTRACK_VM_CPU)
  after-smpN   (--also-smp N, repeatable) as after, with N vCPUs (with-vcan --smp N)
  after-env    (--also-env NAME=VALUE, repeatable) as after, with these variables in the
               environment (with-vcan exports the caller's environment into the guest, so e.g.
               GLIBC_TUNABLES reaches plant, firmware and candump there)
Order per repetition: before, after[, after-MODEL]; then the reverse; and so on.

Writes DIR/result.json (per run: steps/s = plant steps / plant wall time in the guest, guest
CPU split from /proc/stat, the plant's user/system seconds, host load) and DIR/<config>-<rep>/.
Outputs are compared across every run: the signals CSV byte for byte and the candump log's
REFERENCE / SENSOR / COMMAND frames in order (STATUS frames of the idle firmware before and
after the run depend on the timing). Prints one line per run and the summary.
Exit status: 0 every run ran and the outputs are identical, 1 otherwise, 2 bad usage.
"""
import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
STATUS_ID = "6F0"

CONFIGS = {
    "before": {"smp": "2", "env": {"IMPTRACK_SIL_CANDUMP_NICE": "0"}},
    "after": {"smp": None, "env": {}, "sched": "throughput"},
}


def loadavg():
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


def read_json(path):
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def guest_cpu(part):
    a = [int(x) for x in part["stat_before"].split()[1:9]]
    b = [int(x) for x in part["stat_after"].split()[1:9]]
    d = [y - x for x, y in zip(a, b)]
    tot = sum(d) or 1
    names = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
    return {n + "_percent": round(100.0 * v / tot, 1) for n, v in zip(names, d)}


def frames_digest(path):
    """sha256 of the log's non-STATUS frames (id#data), each ID's frames in their order, and
    their count. Per ID, not interleaved: across IDs candump's order may differ from the causal
    one with more than one vCPU (the vcan loopback runs on the sending CPU's backlog)."""
    per_id = {}
    with open(path) as fh:
        for line in fh:
            parts = line.split()
            if len(parts) < 3 or parts[2].startswith(STATUS_ID + "#"):
                continue
            per_id.setdefault(parts[2].split("#", 1)[0], []).append(parts[2])
    h = hashlib.sha256()
    for i in sorted(per_id):
        h.update(("\n".join(per_id[i]) + "\n").encode())
    return h.hexdigest(), sum(len(v) for v in per_id.values())


def one_run(a, name, rep, bin_dir):
    # QEMU's -virtfs cannot take a path with a comma, which CPU models with features have.
    d = os.path.join(a.out, f"{name}-{rep}".replace(",", "_"))
    os.makedirs(d, exist_ok=True)
    cfg = CONFIGS[name]
    with_vcan = (a.with_vcan_before if name == "before" and a.with_vcan_before
                 else os.path.join(ROOT, "sil", "bus", "with-vcan"))
    cmd = [with_vcan, "--backend", "vm", "--rw", d,
           "--console-log", os.path.join(d, "vm-console.log"), "--timeout", "600"]
    if cfg["smp"]:
        cmd += ["--smp", cfg["smp"]]
    if cfg.get("sched"):
        cmd += ["--sched", cfg["sched"]]
    cmd += ["--", "/usr/bin/python3", os.path.join(ROOT, "tools", "bench", "sil_job.py"),
            "--bin", bin_dir, "--out", d, "--lockstep-duration", a.duration, "--sweeps", "",
            "--no-realtime"]
    env = dict(os.environ, **cfg["env"])
    l0, t0 = loadavg(), time.monotonic()
    with open(os.path.join(d, "with-vcan.out"), "w") as o, \
            open(os.path.join(d, "with-vcan.err"), "w") as e:
        rc = subprocess.call(cmd, stdout=o, stderr=e, env=env)
    r = {"config": name, "rep": rep, "bin": bin_dir, "rc": rc, "smp": cfg["smp"] or "default",
         "sched": cfg.get("sched") or "default",
         "env": cfg["env"], "host_wall_s": round(time.monotonic() - t0, 1),
         "load_before": l0, "load_after": loadavg()}
    ls = os.path.join(d, "lockstep")
    try:
        with open(os.path.join(ls, "plant-times")) as fh:
            p0, p1, prc = fh.read().split()[:3]
        plant = read_json(os.path.join(ls, "nominal.plant.json")) or {}
        wall = (int(p1) - int(p0)) / 1e9
        r.update({"plant_rc": int(prc), "steps": plant.get("steps"), "plant_wall_s": wall,
                  "steps_per_s": plant["steps"] / wall if wall > 0 else None})
        part = read_json(os.path.join(ls, "part.json"))
        if part:
            r["guest_cpu"] = guest_cpu(part)
        with open(os.path.join(ls, "plant-cpu")) as fh:
            w, u, s = (float(x) for x in fh.read().split()[:3])
        r["plant_cpu_s"] = {"user": u, "system": s}
        launch = read_json(os.path.join(ls, "launch.json")) or {}
        r["candump"] = {k: v for k, v in (launch.get("candump") or {}).items() if k != "argv"}
        with open(os.path.join(ls, "nominal.csv"), "rb") as fh:
            r["csv_sha256"] = hashlib.sha256(fh.read()).hexdigest()
        r["frames_sha256"], r["frames"] = frames_digest(os.path.join(ls, "candump.log"))
    except (OSError, ValueError, KeyError, TypeError) as ex:
        r["error"] = f"{type(ex).__name__}: {ex}"
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--bin-before")
    ap.add_argument("--with-vcan-before", metavar="PATH",
                    help="the with-vcan script of the before configuration (default: this tree's)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--duration", default="3")
    ap.add_argument("--also-cpu", metavar="MODEL", action="append", default=[],
                    help="a configuration: after, with QEMU's -cpu MODEL (repeatable)")
    ap.add_argument("--also-env", metavar="NAME=VALUE", action="append", default=[],
                    help="a configuration: after, with NAME=VALUE in the environment (repeatable)")
    ap.add_argument("--also-smp", type=int, metavar="N", action="append", default=[],
                    help="a configuration: after, with N vCPUs (repeatable)")
    ap.add_argument("--also-latency", action="store_true",
                    help="a configuration: after, with the guest kernel's own scheduler")
    a = ap.parse_args()
    if a.also_latency:
        CONFIGS["after-latency"] = {"smp": None, "env": {}, "sched": "latency"}
    for n in a.also_smp:
        if not 1 <= n <= 8:
            ap.error(f"--also-smp {n}: must be 1..8")
        CONFIGS[f"after-smp{n}"] = {"smp": str(n), "env": {}, "sched": "throughput"}
    if a.also_env:
        env = {}
        for kv in a.also_env:
            name, eq, value = kv.partition("=")
            if not eq or not name.replace("_", "").isalnum() or name[0].isdigit():
                ap.error(f"--also-env '{kv}': must be NAME=VALUE with NAME a variable name")
            env[name] = value
        CONFIGS["after-env"] = {"smp": None, "env": env, "sched": "throughput"}
    for model in a.also_cpu:
        if not model.replace("-", "").replace(",", "").replace("+", "").replace(
                "_", "").replace(".", "").replace("=", "").isalnum():
            ap.error(f"--also-cpu '{model}': must be a QEMU CPU model name with features")
        CONFIGS[f"after-{model}"] = {"smp": None, "env": {"IMPTRACK_VM_CPU": model},
                                     "sched": "throughput"}
    if not 1 <= a.reps <= 20:
        ap.error("--reps must be 1..20")
    try:
        if not 0 < float(a.duration) <= 600:
            raise ValueError
    except ValueError:
        ap.error("--duration must be seconds, 0 < S <= 600")
    bins = {name: os.path.abspath(a.bin) for name in CONFIGS}
    bins["before"] = os.path.abspath(a.bin_before or a.bin)
    for b in bins.values():
        for p in ("sil/plant/imptrack-plant", "sil/fw-sil/imptrack-fw-sil"):
            if not os.access(os.path.join(b, p), os.X_OK):
                ap.error(f"missing {os.path.join(b, p)}")
    os.makedirs(a.out, exist_ok=True)
    a.out = os.path.abspath(a.out)
    runs = []
    for rep in range(1, a.reps + 1):
        order = tuple(CONFIGS) if rep % 2 else tuple(reversed(CONFIGS))
        for name in order:
            r = one_run(a, name, rep, bins[name])
            runs.append(r)
            sps = r.get("steps_per_s")
            print(f"vm-lockstep: {name:<6} rep {rep}: "
                  f"{'-' if sps is None else f'{sps:.0f}'} steps/s, boot+run {r['host_wall_s']} s, "
                  f"load {r['load_before']} -> {r['load_after']}"
                  f"{'; ' + r['error'] if 'error' in r else ''}", flush=True)
    summary = {}
    for name in CONFIGS:
        xs = [r["steps_per_s"] for r in runs if r["config"] == name and r.get("steps_per_s")]
        summary[name] = {"runs": len(xs), "mean_steps_per_s": sum(xs) / len(xs) if xs else None,
                         "min": min(xs) if xs else None, "max": max(xs) if xs else None}
    b, f = summary["before"]["mean_steps_per_s"], summary["after"]["mean_steps_per_s"]
    ok = all(r["rc"] == 0 and r.get("plant_rc") == 0 and "error" not in r for r in runs)
    same = ok and len({r["csv_sha256"] for r in runs}) == 1 and \
        len({r["frames_sha256"] for r in runs}) == 1
    res = {"what": "imptrack-plant steps / plant wall time in the guest, lockstep nominal, delay 1, "
                   f"{a.duration} s simulated, imptrack-fw-sil and candump on the VM's vcan",
           "configs": {k: dict(v, bin=bins[k]) for k, v in CONFIGS.items()},
           "summary": summary, "ratio_after_before": f / b if b and f else None,
           "ratios_to_before": {k: v["mean_steps_per_s"] / b for k, v in summary.items()
                                if b and v["mean_steps_per_s"]},
           "outputs_identical": same, "all_ok": ok, "runs": runs}
    with open(os.path.join(a.out, "result.json"), "w") as fh:
        json.dump(res, fh, indent=2)
        fh.write("\n")
    print(f"vm-lockstep: before {'-' if b is None else f'{b:.0f}'} steps/s, after "
          f"{'-' if f is None else f'{f:.0f}'} steps/s, ratio "
          f"{'-' if not (b and f) else f'{f / b:.2f}'}; outputs identical: {same}")
    for k in list(CONFIGS)[2:]:
        x = summary[k]["mean_steps_per_s"]
        print(f"vm-lockstep: {k} {'-' if x is None else f'{x:.0f}'} steps/s, ratio "
              f"{'-' if not (b and x) else f'{x / b:.2f}'}")
    return 0 if ok and same else 1


if __name__ == "__main__":
    sys.exit(main())
