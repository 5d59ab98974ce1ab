#!/usr/bin/python3
"""Merges the per-scenario results of a SIL run into summary.json, draws the paper's Figures 3-8
(reference, disturbance, position, velocity, pressure, valve voltage; min dotted, intermediate
solid, max dashed, as in the paper) plus the tracking error on a log scale, and prints the
results table. Called by tools/run-sil; usable on any run directory:

    /usr/bin/python3 tools/sil/sil-report.py --out out/sil/latest [--no-plots]

Also merges shard summaries of a sweep: --merge SUMMARY.json... --out DIR.
"""
import argparse
import csv
import glob
import json
import math
import os
import sys

REQUIRED_ERROR_M = 20e-6
REQUIRED_VOLTAGE_V = 10.0


def load_scenarios(out):
    scenarios = []
    for path in sorted(glob.glob(os.path.join(out, "*.plant.json"))):
        with open(path) as f:
            s = json.load(f)
        name = os.path.basename(path)[: -len(".plant.json")]
        fw_path = os.path.join(out, name + ".fw.json")
        if os.path.exists(fw_path):
            with open(fw_path) as f:
                s["firmware"] = json.load(f)
        scenarios.append(s)
    order = {"min": 0, "nominal": 1, "max": 2}
    scenarios.sort(key=lambda s: (order.get(s["name"], 3), s["name"]))
    return scenarios


def table(scenarios):
    lines = []
    hdr = f"{'scenario':<10} {'beta (Pa)':>10} {'K_tp':>9} {'K_f':>5} {'steps':>7} " \
          f"{'max|e| 10s (m)':>15} {'rms e 10s (m)':>14} {'peak|u| (V)':>11} {'SENSOR':>7} {'COMMAND':>7}  ok"
    lines.append(hdr)
    lines.append("-" * len(hdr))
    for s in scenarios:
        q = s["q"]
        ok = (s["max_abs_error_m_last_10s"] <= REQUIRED_ERROR_M
              and s["peak_abs_voltage_v"] <= REQUIRED_VOLTAGE_V
              and s["steps"] == s.get("steps_requested", s["steps"]))
        lines.append(
            f"{s['name']:<10} {q['beta']:>10.4g} {q['ktp']:>9.3g} {q['kf']:>5.3g} {s['steps']:>7d} "
            f"{s['max_abs_error_m_last_10s']:>15.3e} {s['rms_error_m_last_10s']:>14.3e} "
            f"{s['peak_abs_voltage_v']:>11.3f} {s['sensor_frames']:>7d} {s['command_frames']:>7d}  "
            f"{'yes' if ok else 'NO'}")
    return "\n".join(lines)


def read_csv(path, stride):
    cols = {}
    with open(path) as f:
        r = csv.DictReader(f)
        for i, row in enumerate(r):
            if i % stride:
                continue
            for k, v in row.items():
                cols.setdefault(k, []).append(float(v) if v not in ("nan", "") else math.nan)
    return cols


def plots(out, scenarios):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("sil-report: matplotlib missing (python3-matplotlib): no figures", file=sys.stderr)
        return []
    style = {"min": ":", "nominal": "-", "max": "--"}
    data = {}
    for s in scenarios:
        path = os.path.join(out, s["name"] + ".csv")
        if os.path.exists(path):
            steps = max(1, s["steps"])
            data[s["name"]] = read_csv(path, max(1, steps // 6000))
    if not data:
        return []
    figures = [
        ("fig3_reference.png", "Reference signal", "y_r_m", "y_r (m)", 1.0),
        ("fig4_disturbance.png", "External disturbance (our choice: 1000 sin(0.2 t) N)", "f_l_n", "F_L (N)", 1.0),
        ("fig5_position.png", "Piston position", "x_p_m", "x_p (m)", 1.0),
        ("fig6_velocity.png", "Piston velocity", "v_p_mps", "v_p (m/s)", 1.0),
        ("fig7_pressure.png", "Hydraulic pressure", "p_l_pa", "P_L (MPa)", 1e-6),
        ("fig8_voltage.png", "Input voltage of the solenoid", "u_applied_v", "v_in (V)", 1.0),
    ]
    written = []
    for fname, title, col, ylabel, scale in figures:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        for name, cols in data.items():
            ax.plot(cols["t_s"], [v * scale for v in cols[col]], style.get(name, "-."),
                    linewidth=1.0, label=name)
        ax.set_title(title)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, fname), dpi=110)
        plt.close(fig)
        written.append(fname)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, cols in data.items():
        ax.semilogy(cols["t_s"], [max(abs(v), 1e-12) for v in cols["e_m"]], style.get(name, "-."),
                    linewidth=1.0, label=name)
    ax.axhline(REQUIRED_ERROR_M, color="r", linewidth=0.8, label="20 um")
    ax.set_title("Tracking error |y - y_r|")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|e| (m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "tracking_error_log.png"), dpi=110)
    plt.close(fig)
    written.append("tracking_error_log.png")
    return written


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--mode", default="lockstep")
    ap.add_argument("--delay", type=int, default=1)
    ap.add_argument("--bus", default="vcan0")
    ap.add_argument("--backend", default="unknown")
    ap.add_argument("--arith", default="double")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--merge", nargs="*", help="shard summary.json files to merge into --out")
    a = ap.parse_args()

    if a.merge:
        merged = None
        for path in a.merge:
            with open(path) as f:
                s = json.load(f)
            if merged is None:
                merged = {k: v for k, v in s.items() if k != "scenarios"}
                merged["scenarios"] = []
                merged["shards"] = []
            merged["scenarios"].extend(s["scenarios"])
            merged["shards"].append(s.get("shard", path))
        merged["scenarios"].sort(key=lambda s: s["name"])
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "summary.json"), "w") as f:
            json.dump(merged, f, indent=2)
        print(table(merged["scenarios"]))
        return 0 if all_ok(merged["scenarios"]) else 1

    scenarios = load_scenarios(a.out)
    summary = {
        "rate_hz": a.rate,
        "mode": a.mode,
        "delay_samples": a.delay if a.mode == "lockstep" else None,
        "bus": a.bus,
        "bus_backend": a.backend,
        "arith": a.arith,
        "requirements": {"max_abs_error_m_last_10s": REQUIRED_ERROR_M, "peak_abs_voltage_v": REQUIRED_VOLTAGE_V},
        "scenarios": scenarios,
    }
    shard = os.environ.get("IMPTRACK_SHARD")
    if shard:
        summary["shard"] = shard
    figures = [] if a.no_plots else plots(a.out, scenarios)
    summary["figures"] = figures
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(table(scenarios))
    return 0 if all_ok(scenarios) else 1


def all_ok(scenarios):
    return bool(scenarios) and all(
        s["max_abs_error_m_last_10s"] <= REQUIRED_ERROR_M and s["peak_abs_voltage_v"] <= REQUIRED_VOLTAGE_V
        for s in scenarios)


if __name__ == "__main__":
    sys.exit(main())
