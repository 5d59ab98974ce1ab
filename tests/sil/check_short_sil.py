#!/usr/bin/python3
"""Checks of a short lockstep SIL run (a few seconds of plant time), for sil_user_paths:

  check_short_sil.py DIR [SETTLE_S]

tests/sil/check_sil.py's box checks (every step run and answered, firmware stats, every
SENSOR and COMMAND in the candump log, each COMMAND echoing its SENSOR's counter, |u| <= 10 V),
except its tracking bound, which is over the plant's last-10-s window: in a run shorter than
10 s that window starts at t = 0 and holds the start-up transient (about 1e-4 m in the first
milliseconds, the plant at rest while y_r starts moving at 4 mm/s). Here the same 20 um bound
applies to every step after SETTLE_S (default 1 s), from the signals CSV.
"""
import csv
import glob
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check_sil  # noqa: E402

d = sys.argv[1]
settle = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
bound = check_sil.MAX_ERROR_M
check_sil.MAX_ERROR_M = float("inf")  # the window check is replaced by the one below
check_sil.box(d)
for path in sorted(glob.glob(os.path.join(d, "*.csv"))):
    peak, peak_settled, n = 0.0, 0.0, 0
    with open(path) as f:
        for row in csv.DictReader(f):
            e = abs(float(row["e_m"]))
            peak = max(peak, e)
            if float(row["t_s"]) >= settle:
                peak_settled = max(peak_settled, e)
                n += 1
    print(f"{os.path.basename(path)}: max |e| {peak:.3e} m over the run, {peak_settled:.3e} m over "
          f"{n} steps after {settle:g} s (bound {bound:g} m)")
    if n == 0:
        check_sil.fail(f"{path}: no step after {settle:g} s")
    elif not peak_settled <= bound:
        check_sil.fail(f"{path}: max |e| after {settle:g} s {peak_settled:.3e} m > {bound:g} m")
if check_sil.failures:
    sys.exit(f"{len(check_sil.failures)} check(s) failed")
print("all checks passed")
