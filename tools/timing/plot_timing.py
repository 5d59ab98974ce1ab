#!/usr/bin/python3
"""Period and latency histograms from an imptrack-timing JSON report.

usage: plot_timing.py REPORT.json OUT.png

One panel per CAN ID (period) plus one for the sensor-to-command latency. The histograms come
from the report's "histograms" section ([lower_us, width_us, count] per non-empty bucket of the
tool's log-linear histogram), so no per-frame data is needed.
"""
import json
import math
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402


def panel(ax, buckets, title, xlabel, marks=()):
    if not buckets:
        ax.set_title(title + " (no samples)", fontsize=9)
        ax.set_axis_off()
        return
    # Re-bin the tool's non-empty histogram buckets (given as [lower, width, count]) into at most
    # 200 bins: one artist, fast for any number of buckets. Wide distributions get a log axis.
    mids = np.array([b[0] + b[1] / 2.0 for b in buckets])
    counts = np.array([b[2] for b in buckets], dtype=float)
    lo, hi = buckets[0][0], buckets[-1][0] + buckets[-1][1]
    logx = lo > 0 and hi / lo > 50
    if hi - lo < 2.0:
        centre = (lo + hi) / 2.0
        lo, hi = centre - 1.0, centre + 1.0
    edges = np.geomspace(lo, hi, 201) if logx else np.linspace(lo, hi, 201)
    n, _ = np.histogram(np.clip(mids, lo, hi), bins=edges, weights=counts)
    ax.stairs(n, edges, fill=True, color="tab:blue")
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.8)
    ax.yaxis.set_minor_locator(NullLocator())  # minor log ticks dominate the drawing time
    if logx:
        ax.set_xscale("log")
    else:
        ax.ticklabel_format(axis="x", useOffset=False, style="plain")
    for value, label, color in marks:
        ax.axvline(value, color=color, linestyle="--", linewidth=1, label=label)
    if marks:
        ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("count", fontsize=8)
    ax.tick_params(labelsize=7)


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    with open(sys.argv[1]) as f:
        r = json.load(f)
    hist = r["histograms"]
    ids = sorted(hist["period_us"].keys())
    n = len(ids) + 1
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 3.2 * rows), squeeze=False)
    flat = [a for row in axes for a in row]
    for ax, key in zip(flat, ids):
        info = r["ids"][key]
        p = info["period_us"]
        name = info.get("name", "")
        marks = [(p["p50"], "p50 %.1f us" % p["p50"], "tab:green"), (p["p99"], "p99 %.1f us" % p["p99"], "tab:orange")]
        panel(ax, hist["period_us"][key], "period %s %s (n=%d, gaps=%d)" % (key, name, p["count"], info["gaps"]),
              "period [us]", marks)
    lat = r["latency_us"]
    marks = [(lat["p50"], "p50 %.1f us" % lat["p50"], "tab:green"), (lat["p99"], "p99 %.1f us" % lat["p99"], "tab:orange")]
    if lat.get("budget_us") is not None:
        marks.append((lat["budget_us"], "budget %.0f us" % lat["budget_us"], "tab:red"))
    panel(flat[len(ids)], hist["latency_us"],
          "latency %s -> %s (n=%d, misses=%d)" % (lat["sensor_id"], lat["command_id"], lat["count"], r["deadline_misses"]),
          "latency [us]", marks)
    for ax in flat[n:]:
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=100)
    return 0


if __name__ == "__main__":
    sys.exit(main())
