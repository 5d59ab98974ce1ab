#!/usr/bin/python3
"""Collects the parts of a tools/run-bench run into bench.json and table.md.

  report.py OUTDIR [--mode full|quick] [--total-s S]

Reads what tools/run-bench left in OUTDIR (micro.json, loop/, design/, sil/, parts/, load.log,
machine.txt). Parts that were skipped or failed are null in bench.json and "-" in the table.
Every figure carries the host load (1-minute load average) while it was measured: the machine
is shared, the figures are from a loaded machine.
"""
import argparse
import glob
import json
import math
import os
import platform
import re
import statistics
import sys


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def read_text(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return None


def nearest_rank(sorted_vals, p):
    if not sorted_vals:
        return None
    k = max(1, math.ceil(p / 100.0 * len(sorted_vals)))
    return sorted_vals[k - 1]


# ---------------------------------------------------------------- load
class Load:
    def __init__(self, out):
        self.samples = []  # (t, l1, l5, l15, host_marker, sil_marker)
        for line in (read_text(os.path.join(out, "load.log")) or "").splitlines():
            parts = line.split("|")
            head = parts[0].split()
            if len(head) < 4:
                continue
            hm = parts[1].strip() if len(parts) > 1 else ""
            sm = parts[2].strip() if len(parts) > 2 else ""
            self.samples.append((int(head[0]), float(head[1]), float(head[2]), float(head[3]),
                                 " ".join(hm.split()[1:]), " ".join(sm.split()[1:])))
        self.out = out

    def during(self, part, sil=False):
        want = "start " + part
        l1 = [s[1] for s in self.samples if (s[5] if sil else s[4]) == want]
        meta = read_json(os.path.join(self.out, "parts", part + ".meta.json")) or {}
        d = {"host_load_1min_mean": round(statistics.mean(l1), 2) if l1 else None,
             "host_load_1min_max": max(l1) if l1 else None,
             "samples_5s": len(l1)}
        if meta:
            d["uptime_load_before"] = meta.get("load_before")
            d["uptime_load_after"] = meta.get("load_after")
        return d


# ---------------------------------------------------------------- parts
MICRO_NAMES = ["controller_step/double", "controller_step/float", "controller_step/fixed",
               "axis_cycle/double", "axis_cycle/float", "axis_cycle/fixed",
               "encode/sensor", "encode/command", "decode_e2e/sensor", "plant_step",
               "nonlinear_plant_step"]


def micro(out, load):
    doc = read_json(os.path.join(out, "micro.json"))
    if not doc:
        return None
    res = {}
    have_agg = any(b.get("run_type") == "aggregate" for b in doc["benchmarks"])
    for b in doc["benchmarks"]:
        name = b.get("run_name", b["name"])
        if have_agg:
            if b.get("run_type") != "aggregate":
                continue
            agg = b.get("aggregate_name")
            e = res.setdefault(name, {})
            if agg == "median":
                e["cpu_ns"] = b["cpu_time"]
                e["real_ns"] = b["real_time"]
                e["replay_ok"] = b.get("replay_ok")
                e["repetitions"] = b.get("repetitions")
            elif agg == "cv":
                e["cv_real"] = b["real_time"]
            elif agg == "mean":
                e["mean_real_ns"] = b["real_time"]
        else:
            res[name] = {"cpu_ns": b["cpu_time"], "real_ns": b["real_time"],
                         "replay_ok": b.get("replay_ok"), "repetitions": 1,
                         "iterations": b.get("iterations")}
    ctx = doc.get("context", {})
    return {"stat": "median over repetitions of the per-iteration CPU time (ns)" if have_agg
            else "one run, per-iteration CPU time (ns)",
            "benchmarks": res,
            "context": {k: ctx.get(k) for k in ("num_cpus", "mhz_per_cpu", "cpu_scaling_enabled",
                                                "library_build_type", "load_avg")},
            "load": load.during("micro")}


def closed_loop(out, load):
    cpp = read_json(os.path.join(out, "loop", "cpp.json"))
    sp = read_json(os.path.join(out, "loop", "scipy.json"))
    if not cpp:
        return None
    d = {"steps_per_s": cpp["steps_per_s"],
         "scipy_steps_per_s": sp["steps_per_s"] if sp else None,
         "ratio": cpp["steps_per_s"] / sp["steps_per_s"] if sp else None,
         "max_abs_diff_m": sp["max_abs_diff_m"] if sp else None,
         "duration_s": cpp["duration_s"], "steps": cpp["steps"],
         "cpp_median_s": cpp["median_s"], "scipy_median_s": sp["median_s"] if sp else None,
         "cpp_runs_s": cpp["runs_s"], "scipy_runs_s": sp["runs_s"] if sp else None,
         "matrix_self_check_max_abs_diff_m": cpp.get("matrix_self_check_max_abs_diff_m"),
         "peak_abs_u_v": cpp.get("peak_abs_u_v"),
         "what": cpp.get("what"), "scipy_what": sp.get("what") if sp else None,
         "scipy_version": sp.get("scipy") if sp else None,
         "numpy_version": sp.get("numpy") if sp else None,
         "load": load.during("loop")}
    prof = read_text(os.path.join(out, "loop", "profile.txt"))
    if prof:
        top = []
        for line in prof.splitlines():
            m = re.match(r"\s*([0-9.]+)%\s+\[[.k]\]\s+(.*)$", line)
            if m:
                top.append({"percent": float(m.group(1)), "symbol": m.group(2).strip()[:120]})
        d["profile_top"] = top[:10]
        d["profile_what"] = "perf record -F 4000 of imptrack-bench-loop (one long run), self time by symbol"
    return d


def inprocess(out, load):
    j = read_json(os.path.join(out, "inprocess", "inprocess.json"))
    if not j:
        return None
    d = {k: j.get(k) for k in ("scenario", "duration_s", "repeat")}
    for k, v in j.items():
        if isinstance(v, dict):
            d[k] = v
    d["load"] = load.during("inprocess")
    d["what"] = ("sil::inprocess::run(): plant loop + firmware node/axis over the in-process bus, "
                 "one thread, lockstep, median of the runs")
    return d


def timefile(path):
    t = read_text(path)
    if not t:
        return None, None
    f = t.split()
    try:
        return float(f[0]), int(f[1])
    except (IndexError, ValueError):
        return None, None


def design(out, load):
    dd = os.path.join(out, "design")
    if not os.path.isdir(dd):
        return None, None
    syn_s, syn_kb = timefile(os.path.join(dd, "synthesize.time"))
    an = [timefile(p) for p in sorted(glob.glob(os.path.join(dd, "analyze-*.time")))]
    an_s = [a[0] for a in an if a[0] is not None]
    syn_meta = read_json(os.path.join(out, "parts", "design-synthesize.meta.json")) or {}
    syn_rep = read_json(os.path.join(dd, "synthesize.json")) or {}
    syn_txt = read_text(os.path.join(dd, "synthesize.txt")) or ""
    m = re.search(r"synthesis: ([0-9.eE+-]+) s, (\d+) objective evaluations", syn_txt)
    d = {"analyze": statistics.median(an_s) if an_s else None,
         "synthesize": syn_s,
         "analyze_runs_s": an_s,
         "analyze_max_rss_mb": round(max(a[1] for a in an if a[1]) / 1024, 1) if an_s else None,
         "synthesize_max_rss_mb": round(syn_kb / 1024, 1) if syn_kb else None,
         "synthesize_exit_status": syn_meta.get("status"),
         "synthesize_requirements_met": (syn_rep.get("synthesis") or {}).get("requirements_met"),
         "synthesize_search_s": float(m.group(1)) if m else None,
         "synthesize_evaluations": int(m.group(2)) if m else None,
         "gains": (read_text(os.path.join(dd, "gains.txt")) or "").strip(),
         "commands": ["imptrack-design synthesize --rate 1000 --delay 1 (ulimit -v 6000000)",
                      "imptrack-design analyze --gains <synthesized> --rate 1000 --delay 1"],
         "load_synthesize": load.during("design-synthesize"),
         "load_analyze": load.during("design-analyze")}
    depth = []
    for p in glob.glob(os.path.join(dd, "depth", "box-*.json")):
        if p.endswith(".report.json"):
            continue
        frac = os.path.basename(p)[4:-5]
        wall, kb = timefile(os.path.join(dd, "depth", f"box-{frac}.time"))
        rep = read_json(os.path.join(dd, "depth", f"box-{frac}.report.json")) or {}
        txt = read_text(os.path.join(dd, "depth", f"box-{frac}.txt")) or ""
        ct = re.search(r"max real part over vertices.*\[([0-9.eE+-]+) s\]", txt)
        sd = re.search(r"sampled data at .*\[([0-9.eE+-]+) s\]", txt)
        c = rep.get("continuous") or {}
        pw, _ = timefile(os.path.join(dd, "depth", f"paper-{frac}.time"))
        ptxt = read_text(os.path.join(dd, "depth", f"paper-{frac}.txt")) or ""
        pboxes = [int(x) for x in re.findall(r"\((\d+) boxes\)", ptxt)]
        depth.append({"box_fraction": float(frac), "boxes": c.get("boxes"),
                      "certified": c.get("certified"), "budget_exhausted": c.get("budget_exhausted"),
                      "analyze_wall_s": wall,
                      "certificate_s": float(ct.group(1)) if ct else None,
                      "sampled_data_s": float(sd.group(1)) if sd else None,
                      "paper_wall_s": pw, "paper_step_boxes": pboxes or None,
                      "paper_boxes_total": sum(pboxes) if pboxes else None})
    depth.sort(key=lambda e: e["box_fraction"])
    return d, {"what": "imptrack-design analyze --no-min-rate (the synthesized gains) and paper, on "
                       "the spec with its uncertainty box shrunk around the nominal q to box_fraction "
                       "of Table 2 (the tool exposes no subdivision-depth or box-budget option); "
                       "boxes: sub-boxes the interval certificates used (analyze: continuous.boxes; "
                       "paper: the sum over the eps steps, each attempt capped at 5000 boxes)",
               "points": depth, "load": load.during("design-depth")} if depth else None


def where(out):
    s = os.path.join(out, "sil")
    backend = None
    for p in glob.glob(os.path.join(s, "*", "backend")):
        backend = (read_text(p) or "").strip() or backend
    err = read_text(os.path.join(s, "with-vcan.err")) or ""
    m = re.search(r"backend vm \(QEMU (\w+)", err)
    if backend == "vm":
        return f"qemu-{m.group(1) if m else 'unknown'}-vm"
    if backend in ("netns", "native"):
        return "native"
    return backend


def plant_runs(d):
    runs = []
    for p in sorted(glob.glob(os.path.join(d, "*.plant.json"))):
        j = read_json(p)
        if j:
            runs.append(j)
    return runs


def sil_lockstep(out, load, wh):
    d = os.path.join(out, "sil", "lockstep")
    times = (read_text(os.path.join(d, "plant-times")) or "").split()
    runs = plant_runs(d)
    if len(times) < 3 or not runs:
        return None
    wall = (int(times[1]) - int(times[0])) / 1e9
    steps = runs[0]["steps"]
    span = sensor_span(os.path.join(d, "candump.log"))
    return {"steps_per_s": steps / wall, "where": wh, "ratio_to_realtime": steps / wall / runs[0]["rate_hz"],
            "steps": steps, "steps_requested": runs[0]["steps_requested"],
            "plant_wall_s": wall, "duration_s": steps / runs[0]["rate_hz"],
            "stepping_steps_per_s": (span[0] - 1) / span[1] if span and span[1] > 0 else None,
            "stepping_what": "SENSOR frames / kernel-timestamp span first..last SENSOR in the candump "
                             "log (the stepping rate without process start-up)",
            "frames_ok": runs[0]["commands_matched"] == steps,
            "max_abs_error_m_last_10s": runs[0].get("max_abs_error_m_last_10s"),
            "what": "imptrack-plant wall time (start to exit, in the guest) of one lockstep "
                    "scenario, nominal q, delay 1, 1 kHz, with imptrack-fw-sil and candump on the bus",
            "load": load.during("lockstep", sil=True),
            "guest_cpu": guest_cpu(d)}


def vm_lockstep(out):
    """tools/bench/vm_lockstep.py's result: the VM's lockstep steps/s before / after."""
    r = read_json(os.path.join(out, "vm-lockstep", "result.json"))
    if not r:
        return None
    return {k: r.get(k) for k in ("what", "configs", "summary", "ratio_after_before",
                                  "outputs_identical", "all_ok")}


def sensor_span(path):
    """(SENSOR frames, seconds from the first to the last) from a candump -L log."""
    first = last = None
    n = 0
    try:
        with open(path) as f:
            for line in f:
                if " 101#" not in line:
                    continue
                t = float(line[1:line.index(")")])
                first = t if first is None else first
                last = t
                n += 1
    except (OSError, ValueError):
        return None
    return (n, last - first) if n > 1 else None


def guest_cpu(d):
    """Guest CPU time split over a SIL part, from /proc/stat before/after (in the VM)."""
    part = read_json(os.path.join(d, "part.json")) or {}
    a, b = part.get("stat_before"), part.get("stat_after")
    if not a or not b:
        return None
    x = [int(v) for v in a.split()[1:9]]
    y = [int(v) for v in b.split()[1:9]]
    dl = [q - p for p, q in zip(x, y)]
    tot = sum(dl)
    if tot <= 0:
        return None
    names = ["user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal"]
    res = {f"{n}_percent": round(100.0 * v / tot, 1) for n, v in zip(names, dl)}
    cpu = (read_text(os.path.join(d, "plant-cpu")) or "").split()
    if len(cpu) >= 3:
        try:
            res["plant_process"] = {"wall_s": float(cpu[-3]), "user_s": float(cpu[-2]), "sys_s": float(cpu[-1])}
        except ValueError:
            pass
    res["what"] = ("guest /proc/stat over the part (all vCPUs); plant_process: wall, user and system "
                   "time of the imptrack-plant process alone (last scenario; its rusage when reaped)")
    return res


def sweeps(out, load):
    res = []
    for d in glob.glob(os.path.join(out, "sil", "sweep-*")):
        part = read_json(os.path.join(d, "part.json"))
        if not part:
            continue
        runs = plant_runs(d)
        n = int(os.path.basename(d).split("-")[1])
        times = (read_text(os.path.join(d, "plant-times")) or "").split("\n")
        plant_s = sum((int(t.split()[1]) - int(t.split()[0])) / 1e9 for t in times if len(t.split()) >= 3)
        steps = sum(r["steps"] for r in runs)
        ok = len(runs) == n and all(r["steps"] == r["steps_requested"] for r in runs) and part["rc"] == 0
        wall = part["wall_ns"] / 1e9
        per = [float(x) for x in re.findall(r"^\[\d+/\d+\]\s+\S+\s+\S+\s+([0-9.]+) s",
                                            read_text(os.path.join(d, "run.err")) or "", re.M)]
        res.append({"scenarios": n, "sim_s_each": runs[0]["steps"] / runs[0]["rate_hz"] if runs else None,
                    "wall_s": wall, "plant_s_total": plant_s,
                    "steps": steps, "steps_per_s": steps / wall if wall else None,
                    "per_scenario_s_mean": statistics.mean(per) if per else None,
                    "plant_s_mean": plant_s / n if n else None,
                    "fixed_s": wall - sum(per) if per else None,
                    "what": "wall: the part's SIL launcher session in the guest (tools/bench/sil_job.py: "
                            "candump start, per scenario firmware start + plant start and run + "
                            "firmware stop, log drain and copy), VM boot not included; "
                            "per_scenario: the job's own per-scenario time; fixed: the rest",
                    "all_ok": ok, "load": load.during(os.path.basename(d), sil=True),
                    "guest_cpu": guest_cpu(d)})
    res.sort(key=lambda e: e["scenarios"])
    return res


def jitter_from_log(path, can_id, nominal_us):
    """|period - nominal| percentiles of one ID, periods > 1.5 nominal excluded (as imptrack-timing)."""
    ts = []
    pat = re.compile(r"^\((\d+)\.(\d+)\)\s+\S+\s+([0-9A-Fa-f]+)#")
    try:
        with open(path) as f:
            for line in f:
                m = pat.match(line)
                if m and int(m.group(3), 16) == can_id:
                    ts.append(int(m.group(1)) * 1_000_000 + int(m.group(2).ljust(6, "0")[:6]))
    except OSError:
        return None
    dev = sorted(abs((b - a) - nominal_us) for a, b in zip(ts, ts[1:])
                 if 0 <= b - a <= 1.5 * nominal_us)
    if not dev:
        return None
    return {"p50": nearest_rank(dev, 50), "p99": nearest_rank(dev, 99), "max": dev[-1],
            "samples": len(dev), "frames": len(ts)}


def granted_realtime(d):
    """What each program of a real-time part was granted when asked for --sched-fifo and
    --mlockall: the "realtime" object of its own stats JSON (a refusal is recorded there, the
    run goes on), one entry per program that wrote one."""
    res = []
    for program, path in (("imptrack-plant", "nominal.plant.json"), ("imptrack-fw-sil", "nominal.fw.json")):
        rt = (read_json(os.path.join(d, path)) or {}).get("realtime")
        if isinstance(rt, dict):
            res.append(dict(program=program, **{k: rt.get(k) for k in
                            ("sched_fifo", "priority", "sched_errno", "mlockall", "mlockall_errno")}))
    return res


def realtime(out, load, wh):
    variants = {}
    for name in ("realtime-plain", "realtime-fifo"):
        d = os.path.join(out, "sil", name)
        tj = read_json(os.path.join(d, "timing.json"))
        if not tj:
            continue
        cmd = tj["ids"].get("0x180", {})
        sen = tj["ids"].get("0x101", {})
        lat = tj.get("latency_us") or {}
        own = jitter_from_log(os.path.join(d, "candump.log"), 0x180, 1000.0)
        own_s = jitter_from_log(os.path.join(d, "candump.log"), 0x101, 1000.0)
        cj = cmd.get("jitter_us") or {}
        runs = plant_runs(d)
        fw = read_json(os.path.join(d, "nominal.fw.json")) or {}
        granted = granted_realtime(d) if name == "realtime-fifo" else []
        variants[name] = {
            "jitter_us": {"p50": own["p50"] if own else None, "p99": cj.get("p99_abs"), "max": cj.get("max_abs")},
            "latency_us": {"p50": lat.get("p50"), "p99": lat.get("p99"), "max": lat.get("max")},
            "command_rate_hz": cmd.get("rate_hz"), "sensor_rate_hz": sen.get("rate_hz"),
            "command_gaps": cmd.get("gaps"), "command_missed_cycles": cmd.get("missed_cycles"),
            "sensor_jitter_us": {"p50": own_s["p50"] if own_s else None,
                                 "p99": (sen.get("jitter_us") or {}).get("p99_abs"),
                                 "max": (sen.get("jitter_us") or {}).get("max_abs")},
            "jitter_samples": cj.get("samples"),
            "jitter_check_from_log": own,
            "latency_count": lat.get("count"), "unpaired_commands": lat.get("unpaired_commands"),
            "unanswered_sensors": lat.get("unanswered_sensors"),
            "fw_overruns": fw.get("overruns"), "fw_cycles_without_sensor": fw.get("cycles_without_sensor"),
            "max_abs_error_m_last_10s": runs[0].get("max_abs_error_m_last_10s") if runs else None,
            "duration_s": runs[0]["steps"] / runs[0]["rate_hz"] if runs else None,
            "log_span_s": tj.get("duration_s"),
            "plant_grid_overruns": runs[0].get("grid_overruns") if runs else None,
            "guest_cpu": guest_cpu(d),
            "sched_fifo_mlockall_requested": name == "realtime-fifo",
            "granted": granted or None,
            "load": load.during(name, sil=True)}
    if not variants:
        return None
    head = variants.get("realtime-plain") or variants.get("realtime-fifo")
    fifo = variants.get("realtime-fifo")
    return {"where": wh,
            "config": "as shipped: imptrack-plant --realtime and imptrack-fw-sil --realtime, "
                      "default scheduling, no mlockall (neither --sched-fifo nor --mlockall given)",
            "jitter_us": head["jitter_us"], "latency_us": head["latency_us"],
            "what": "jitter: |period - 1000 us| of COMMAND (0x180, the firmware's control period), "
                    "periods > 1.5 ms counted as gaps and excluded; p99/max from imptrack-timing "
                    "(jitter_us.p99_abs, max_abs), p50 from the same log (imptrack-timing has no "
                    "p50_abs); latency: SENSOR -> COMMAND paired by alive counter (imptrack-timing "
                    "latency_us); candump kernel timestamps",
            "plain": variants.get("realtime-plain"),
            "sched_fifo_mlockall": fifo}


def machine(out):
    t = read_text(os.path.join(out, "machine.txt")) or ""
    g = lambda pat: (re.search(pat, t, re.M).group(1).strip() if re.search(pat, t, re.M) else None)
    mem = g(r"MemTotal:\s+(\d+)")
    return {"cpu": g(r"model name\s*:\s*(.*)$"), "cpus": int(g(r"cpus: (\d+)") or 0),
            "mem_gib": round(int(mem) / 1024 / 1024, 1) if mem else None,
            "kernel": platform.release(), "os": (g(r'PRETTY_NAME="(.*)"') or ""),
            "compiler": g(r"^(c\+\+ .*|g\+\+ .*)$"),
            "build": "release preset (build/release, CMAKE_BUILD_TYPE=Release: -O3 -DNDEBUG; "
                     "-Wno-error=restrict, see tools/run-bench)",
            "kvm": "/dev/kvm" in t and "No such file" not in t,
            "kernel_can": "no (SIL in the with-vcan QEMU VM)" if "qemu" in (where(out) or "") else "yes",
            "load_at_start": g(r"^load: (.*)$"),
            "git_head": g(r"^git head: (\S+)$"),
            "git_modified_files": int(g(r"^git modified files: (\d+)$")) if g(r"^git modified files: (\d+)$") else None,
            "note": "shared machine: other engineers were building and running QEMU VMs at the same "
                    "time; every figure carries the host load while it was measured"}


# ---------------------------------------------------------------- goals and table
def fmt(v, spec="{:.3g}"):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return spec.format(v)


def goals(b):
    g = []
    cs = b.get("controller_step_ns") or {}
    v = cs.get("double")
    g.append({"goal": "controller step (double, host) <= 10 ns", "figure": v,
              "met": (v <= 10) if v is not None else None})
    cl = b.get("closed_loop") or {}
    r, dmax, sps = cl.get("ratio"), cl.get("max_abs_diff_m"), cl.get("steps_per_s")
    # The ratio moves with the CPU (dlsim's Python loop and the C++ loop age differently), so
    # the goal is both: an absolute throughput and a ratio to dlsim in the same run.
    g.append({"goal": "in-process closed loop >= 5e7 steps/s", "figure": sps,
              "met": (sps >= 5e7) if sps is not None else None})
    g.append({"goal": "in-process closed loop >= 200 x scipy dlsim", "figure": r,
              "met": (r >= 200) if r is not None else None})
    g.append({"goal": "agreement with dlsim <= 1e-9 m", "figure": dmax,
              "met": (dmax <= 1e-9) if dmax is not None else None})
    # 1 ms of plant per step: 5000 ns of CPU is 200 x real time.
    v = ((b.get("micro") or {}).get("benchmarks", {}).get("nonlinear_plant_step") or {}).get("cpu_ns")
    g.append({"goal": "nonlinear plant step (1 ms, RK4 with its sub-steps) <= 5000 ns "
              "(200 x real time)", "figure": v, "met": (v <= 5000) if v is not None else None})
    ip = (b.get("inprocess") or {}).get("double") or {}
    v = ip.get("steps_per_cpu_s", ip.get("steps_per_s"))
    g.append({"goal": "in-process SIL (full frame path, double, no outputs) >= 1e6 steps/s per core "
              "(CPU time)", "figure": v, "met": (v >= 1e6) if v is not None else None})
    ls = b.get("sil_lockstep") or {}
    v = ls.get("steps_per_s")
    native = ls.get("where") == "native"
    g.append({"goal": "lockstep SIL >= 20000 steps/s on a native kernel vcan", "figure": v,
              "where": ls.get("where"),
              "met": (v >= 20000) if (native and v is not None) else None,
              "figure_meets_target": (v >= 20000) if v is not None else None,
              "note": None if native or not ls else
              "not verifiable here: no native kernel vcan on this machine, measured in the VM"})
    rt = b.get("realtime") or {}
    best = None
    for k in ("plain", "sched_fifo_mlockall"):
        x = ((rt.get(k) or {}).get("jitter_us") or {}).get("p99")
        if x is not None:
            best = x if best is None else min(best, x)
    rnative = rt.get("where") == "native"
    g.append({"goal": "real-time p99 period jitter <= 100 us on a native stock kernel", "figure": best,
              "where": rt.get("where"),
              "met": (best <= 100) if (rnative and best is not None) else None,
              "figure_meets_target": (best <= 100) if best is not None else None,
              "note": None if rnative or not rt else
              "not verifiable here: no native kernel vcan on this machine, measured in the VM "
              "(best of the two scheduling variants)"})
    vm = b.get("vm_lockstep") or {}
    v = vm.get("ratio_after_before")
    cfg = vm.get("configs") or {}
    # "before" is the original configuration only with the original programs (run-bench
    # --vm-lockstep-before BUILD, a build with tools/bench/vm_lockstep_before.patch); without
    # them it is the current programs on the original VM settings.
    original = bool(cfg) and (cfg.get("before") or {}).get("bin") != (cfg.get("after") or {}).get("bin")
    g.append({"goal": "VM lockstep >= 2 x the original configuration's steps/s (same run)",
              "figure": v, "outputs_identical": vm.get("outputs_identical"),
              "met": (v >= 2 and bool(vm.get("outputs_identical"))) if (original and v is not None) else None,
              "figure_meets_target": (v >= 2) if v is not None else None,
              "note": None if original or not vm else
              "before ran the current programs (no --vm-lockstep-before build of the original ones)"})
    sw = b.get("inprocess_sweep") or {}
    eff = (sw.get("efficiency") or {}).get("efficiency")
    g.append({"goal": "local sweep runner: parallel efficiency on 2 cores >= 90 %", "figure": eff,
              "met": (eff >= 0.9) if eff is not None else None})
    thr = sw.get("throughput") or {}
    x = thr.get("extrapolated_1e4_runs_s")
    g.append({"goal": "10^4 random scenarios x 60 s in < 15 min (2 cores)", "figure": x,
              "met": None, "figure_meets_target": (x < 900) if x is not None else None,
              "note": None if not thr else
              f"not run: extrapolated from {thr.get('runs')} x 60 s at {thr.get('runs_per_s', 0):.2f} runs/s"})
    return g


def table(b):
    L = []
    add = L.append
    m = b["machine"]
    add(f"tools/run-bench ({b['mode']}), {b['date']}; {m.get('cpu')}, {m.get('cpus')} CPUs, "
        f"{m.get('mem_gib')} GiB, {m.get('os')}, kernel {m.get('kernel')}; loaded machine "
        f"(load at start {m.get('load_at_start')})")
    add("")
    add("| figure | value | host load (1 min, mean / max) | goal |")
    add("|---|---|---|---|")

    def ld(d):
        if not d:
            return "-"
        a, mx = d.get("host_load_1min_mean"), d.get("host_load_1min_max")
        if a is None:
            return f"{d.get('uptime_load_before', '-')} (before)"
        return f"{a:.2f} / {mx:.2f}"

    mi = b.get("micro") or {}
    bm = mi.get("benchmarks", {})
    for name, label, goal in [("controller_step/double", "controller step, double", "<= 10 ns"),
                              ("controller_step/float", "controller step, float", ""),
                              ("controller_step/fixed", "controller step, fixed Q23/Q30", ""),
                              ("axis_cycle/double", "axis cycle (decode+E2E+step+encode), double", ""),
                              ("axis_cycle/float", "axis cycle, float", ""),
                              ("axis_cycle/fixed", "axis cycle, fixed", ""),
                              ("encode/sensor", "encode SENSOR (CRC-8)", ""),
                              ("encode/command", "encode COMMAND (CRC-8)", ""),
                              ("decode_e2e/sensor", "decode SENSOR + E2E check", ""),
                              ("plant_step", "plant step (DiscretePlant, 6 states)", ""),
                              ("nonlinear_plant_step", "nonlinear plant step (RK4, 20 sub-steps of 1 ms)",
                               "<= 5000 ns (200 x real time)")]:
        e = bm.get(name)
        if e:
            cv = e.get("cv_real")
            add(f"| {label} | {e['cpu_ns']:.2f} ns{f' (cv {cv*100:.0f} %)' if cv is not None else ''} "
                f"| {ld(mi.get('load'))} | {goal} |")
    ipr = b.get("inprocess") or {}
    for k in ("double", "float", "fixed", "double_with_log_csv"):
        e = ipr.get(k)
        if e:
            cpu = e.get("steps_per_cpu_s")
            add(f"| in-process SIL, {k.replace('_', ' ')}, 1 kHz, 60 s scenario | "
                f"{e['steps_per_s']:.3e} steps/s wall ({e['wall_s_per_60s_scenario'] * 1e3:.1f} ms "
                f"per scenario)" + (f", {cpu:.3e} steps/CPU-s "
                                    f"({e['cpu_s_per_60s_scenario'] * 1e3:.1f} ms CPU)" if cpu else "")
                + f" | {ld(ipr.get('load'))} | {'>= 1e6 steps/s per core' if k == 'double' else ''} |")
    cl = b.get("closed_loop")
    if cl:
        add(f"| closed loop in process, 1 kHz, 60 s simulated | {fmt(cl['steps_per_s'], '{:.3e}')} steps/s "
            f"({cl['cpp_median_s']*1e3:.1f} ms) | {ld(cl.get('load'))} | |")
        add(f"| scipy.signal.dlsim, same matrices | {fmt(cl['scipy_steps_per_s'], '{:.3e}')} steps/s "
            f"({fmt(cl['scipy_median_s'] and cl['scipy_median_s']*1e3, '{:.0f}')} ms) | {ld(cl.get('load'))} | |")
        add(f"| ratio C++ / scipy | {fmt(cl['ratio'], '{:.1f}')} x | | >= 50 x |")
        add(f"| max abs position difference | {fmt(cl['max_abs_diff_m'], '{:.2e}')} m | | <= 1e-9 m |")
        if cl.get("profile_top"):
            add("| ... C++ loop profile (perf, self time) | " +
                ", ".join(f"{p['symbol'].split('(')[0].split('<')[0][-40:]} {p['percent']:.0f} %"
                          for p in cl["profile_top"][:6]) + " | | |")
    ls = b.get("sil_lockstep")
    if ls:
        add(f"| SIL lockstep over vcan ({ls['where']}), {ls['duration_s']:.0f} s simulated | "
            f"{ls['steps_per_s']:.0f} steps/s ({ls['ratio_to_realtime']:.2f} x real time; stepping rate "
            f"{fmt(ls.get('stepping_steps_per_s'), '{:.0f}')}/s) | {ld(ls.get('load'))} "
            f"| >= 20000 steps/s native |")
        gc = ls.get("guest_cpu")
        if gc:
            add(f"| ... guest CPU during lockstep: kernel (system + softirq + irq) / user / idle | "
                f"{gc['system_percent'] + gc['softirq_percent'] + gc['irq_percent']:.0f} % / "
                f"{gc['user_percent'] + gc['nice_percent']:.0f} % / {gc['idle_percent']:.0f} % | | |")
    vm = b.get("vm_lockstep")
    if vm:
        sm = vm["summary"]
        add(f"| SIL lockstep in the QEMU VM (TCG), before / after (alternated boots, "
            f"{sm['before']['runs']} + {sm['after']['runs']} runs): 2 vCPUs, previous programs / "
            f"1 vCPU, batched SocketCAN, guest scheduler without wake-up preemption | "
            f"{fmt(sm['before']['mean_steps_per_s'], '{:.0f}')} / "
            f"{fmt(sm['after']['mean_steps_per_s'], '{:.0f}')} steps/s, ratio "
            f"{fmt(vm.get('ratio_after_before'), '{:.2f}')}; outputs identical: "
            f"{vm.get('outputs_identical')} | | >= 2 x |")
    rt = b.get("realtime")
    if rt:
        for k, label in (("plain", "default scheduling"), ("sched_fifo_mlockall", "SCHED_FIFO 80 + mlockall")):
            v = rt.get(k)
            if not v:
                continue
            gr = ""
            if v.get("granted"):
                ok = all(x.get("sched_fifo") and x.get("mlockall") for x in v["granted"])
                gr = ", granted" if ok else ", NOT granted"
            j, la = v["jitter_us"], v["latency_us"]
            add(f"| real time 1 kHz {fmt(v['duration_s'], '{:.0f}')} s ({rt['where']}, {label}{gr}): period jitter "
                f"p50 / p99 / max | {fmt(j['p50'], '{:.0f}')} / {fmt(j['p99'], '{:.0f}')} / {fmt(j['max'], '{:.0f}')} us; "
                f"COMMAND {fmt(v['command_rate_hz'], '{:.1f}')} Hz, {fmt(v['command_missed_cycles'], '{}')} missed cycles "
                f"| {ld(v.get('load'))} | p99 <= 100 us native |")
            add(f"| ... sensor-to-command latency p50 / p99 / max | {fmt(la['p50'], '{:.0f}')} / "
                f"{fmt(la['p99'], '{:.0f}')} / {fmt(la['max'], '{:.0f}')} us | | |")
    ds = b.get("design_s")
    if ds:
        add(f"| imptrack-design analyze --rate 1000 --delay 1 | {fmt(ds['analyze'], '{:.2f}')} s "
            f"(max RSS {fmt(ds['analyze_max_rss_mb'], '{:.0f}')} MB) | {ld(ds.get('load_analyze'))} | |")
        add(f"| imptrack-design synthesize --rate 1000 --delay 1 | {fmt(ds['synthesize'], '{:.1f}')} s "
            f"(max RSS {fmt(ds['synthesize_max_rss_mb'], '{:.0f}')} MB, exit {ds['synthesize_exit_status']}) "
            f"| {ld(ds.get('load_synthesize'))} | |")
    sc = b.get("scaling") or {}
    for s in sc.get("sil_sweep") or []:
        add(f"| SIL sweep, {s['scenarios']} scenario(s) x {fmt(s['sim_s_each'], '{:.0f}')} s, in the guest | "
            f"{s['wall_s']:.1f} s (per scenario {fmt(s['per_scenario_s_mean'], '{:.2f}')} s, of which plant "
            f"{fmt(s['plant_s_mean'], '{:.2f}')} s; fixed {fmt(s['fixed_s'], '{:.1f}')} s"
            f"{'' if s['all_ok'] else ', FAILED'}) | {ld(s.get('load'))} | |")
    if sc.get("sil_vm_boot_s") is not None:
        add(f"| ... VM boot + teardown (one for all SIL parts) | {sc['sil_vm_boot_s']:.1f} s | | |")
    dd = sc.get("design_depth") or {}
    for p in dd.get("points") or []:
        add(f"| analyze --no-min-rate, box {p['box_fraction']:g} x Table 2 | {fmt(p['analyze_wall_s'], '{:.2f}')} s "
            f"(certificate {fmt(p['certificate_s'], '{:.3f}')} s, {fmt(p['boxes'], '{}')} boxes"
            f"{'' if p['certified'] else ', NOT certified'}); paper (eps-interval certificates) "
            f"{fmt(p['paper_wall_s'], '{:.2f}')} s, {fmt(p['paper_boxes_total'], '{}')} boxes | {ld(dd.get('load'))} | |")
    for p in sc.get("closed_loop") or []:
        add(f"| closed loop C++, {p['duration_s']:g} s simulated | {p['steps_per_s']:.3e} steps/s | | |")
    for p in sc.get("closed_loop_scipy") or []:
        add(f"| closed loop scipy dlsim, {p['duration_s']:g} s simulated | {p['steps_per_s']:.3e} steps/s | | |")
    sw = b.get("inprocess_sweep")
    if sw:
        e, t = sw["efficiency"], sw["throughput"]
        ldw = {"host_load_1min_mean": None, "uptime_load_before": f"{t['load_before']:.1f}"}
        add(f"| in-process sweep, {e['runs']} x {e['duration_s']:g} s in {e['chunks']} chunks (GNU parallel): "
            f"T(1 job) / T(2 jobs) | {e['t1_median_s']:.1f} / {e['t2_median_s']:.1f} s, efficiency "
            f"{e['efficiency'] * 100:.1f} % (CPU time 1 job / 2 jobs {e['cpu1_median_s']:.1f} / "
            f"{e['cpu2_median_s']:.1f} s){'' if e['tables_identical'] else ', TABLES DIFFER'} "
            f"| {ld(sw.get('load'))} | >= 90 % |")
        add(f"| in-process sweep, {t['runs']} random x 60 s, 2 jobs | {t['wall_s']:.1f} s, {t['runs_per_s']:.2f} runs/s "
            f"({t['steps_per_s']:.3g} steps/s; 10^4 at that rate: {t['extrapolated_1e4_runs_s'] / 60:.1f} min, "
            f"not run) | {ld(ldw)} | 10^4 in < 15 min |")
    add("")
    add("Goals:")
    for g in b["goals"]:
        met = {True: "met", False: "MISSED", None: "not verified"}[g["met"]]
        if g["met"] is None and g.get("figure_meets_target") is not None:
            met += f" (the figure here {'meets' if g['figure_meets_target'] else 'misses'} the target)"
        add(f"- {g['goal']}: {met} ({fmt(g['figure'], '{:.4g}')}{', ' + g['where'] if g.get('where') else ''})"
            f"{' - ' + g['note'] if g.get('note') else ''}")
    add(f"\nTotal run-bench time: {b.get('total_s')} s")
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--mode", default="full")
    ap.add_argument("--total-s", type=int)
    a = ap.parse_args()
    out = a.out
    load = Load(out)
    wh = where(out)
    b = {"schema_version": 1, "tool": "tools/run-bench", "mode": a.mode,
         "date": os.path.basename(os.path.realpath(out)), "total_s": a.total_s,
         "machine": machine(out)}
    mi = micro(out, load)
    b["micro"] = mi
    if mi:
        bm = mi["benchmarks"]
        b["controller_step_ns"] = {k: (bm.get(f"controller_step/{k}") or {}).get("cpu_ns")
                                   for k in ("double", "float", "fixed")}
        b["controller_step_ns"]["stat"] = mi["stat"]
    else:
        b["controller_step_ns"] = None
    b["closed_loop"] = closed_loop(out, load)
    b["inprocess"] = inprocess(out, load)
    b["sil_lockstep"] = sil_lockstep(out, load, wh)
    b["realtime"] = realtime(out, load, wh)
    b["vm_lockstep"] = vm_lockstep(out)
    ds, depth = design(out, load)
    b["design_s"] = ds
    cpp = read_json(os.path.join(out, "loop", "cpp.json")) or {}
    sp = read_json(os.path.join(out, "loop", "scipy.json")) or {}
    sw = sweeps(out, load)
    host_ns = read_text(os.path.join(out, "sil", "host-wall-ns"))
    guest = sum((read_json(os.path.join(d, "part.json")) or {}).get("wall_ns", 0)
                for d in glob.glob(os.path.join(out, "sil", "*")) if os.path.isdir(d)) / 1e9
    b["scaling"] = {"sil_sweep": sw or None,
                    "sil_total_host_wall_s": int(host_ns) / 1e9 if host_ns else None,
                    "sil_vm_boot_s": (int(host_ns) / 1e9 - guest) if host_ns and guest else None,
                    "design_depth": depth,
                    "closed_loop": cpp.get("scaling"),
                    "closed_loop_scipy": sp.get("scaling")}
    b["inprocess_sweep"] = read_json(os.path.join(out, "sweep", "sweep.json"))
    if b["inprocess_sweep"]:
        b["inprocess_sweep"]["load"] = load.during("inprocess-sweep")
    b["goals"] = goals(b)
    with open(os.path.join(out, "bench.json"), "w") as f:
        json.dump(b, f, indent=2)
        f.write("\n")
    t = table(b)
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
