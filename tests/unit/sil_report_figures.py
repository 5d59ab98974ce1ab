#!/usr/bin/python3
"""tools/sil/sil-report.py on small synthetic run folders (no bus, no VM, a few seconds): the
plant model in summary.json (per scenario and top level, absent = linear, the nonlinear plant's
extra fields passed through, every field of the plant's summary kept), both plant models drawn
when both ran (one folder, or a second one given with --compare), and what the figures show:
the baseline run with the reference over the position, every other run as its deviation from
the baseline, the rolling-max envelope of |e| against a brute-force rolling max, one name for
the valve voltage, and --compare's bad input (exit 2, one line, nothing written).

    sil_report_figures.py REPO_ROOT [--keep DIR]   (--keep: leave the synthetic runs in DIR)
"""
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = sys.argv[1]
REPORT = os.path.join(ROOT, "tools", "sil", "sil-report.py")
RATE = 200.0        # Hz: 3000 rows per run, below the report's decimation threshold (exact data)
DURATION = 15.0     # s: longer than the 10 s window the requirement is judged on
FAILS = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILS.append(what)


def signals(scale, nonlinear=False):
    """Closed-loop-like signals: the paper's reference, a decaying error that depends on the
    scenario (scale) and, for the nonlinear plant, a slower decay and a pressure offset."""
    k = np.arange(int(DURATION * RATE) + 1)
    t = k / RATE
    y_r = 0.02 * np.sin(0.2 * t)
    decay = 0.5 if nonlinear else 1.0
    e = scale * 1e-5 * np.exp(-decay * t) * np.cos(7.0 * t) + scale * 1e-8 * np.sin(31.0 * t)
    x_p = y_r + e
    v_p = 0.004 * np.cos(0.2 * t) + np.gradient(e, t)
    # rounding-level differences between scenarios, as the exact integration leaves them
    f_l = 1000.0 * np.sin(0.2 * t) + (scale - 1.0) * 1e-8 * np.sin(3.0 * t)
    p_l = 2.0e5 * np.sin(0.2 * t) * (1.0 + 0.02 * scale) + (3e4 if nonlinear else 0.0)
    u = 0.15 * np.cos(0.2 * t) * scale + 0.01 * np.sin(50.0 * t)
    return {"k": k, "t_s": t, "y_r_m": y_r, "x_p_m": x_p, "v_p_mps": v_p, "p_l_pa": p_l,
            "f_l_n": f_l, "u_cmd_v": u, "u_applied_v": u, "e_m": e}


NONLINEAR_FIELDS = {"chamber_a_pressure_pa": {"min": 1.2e6, "max": 9.8e6},
                    "chamber_b_pressure_pa": {"min": 0.9e6, "max": 1.03e7},
                    "spool_at_limit_s": 0.0, "cavitation_s": 0.125, "end_stop_contacts": 0}


def write_run(out, name, scale, model=None):
    """The two files imptrack-plant writes for one scenario (model None: a summary of the
    linear plant as it is written today, without "plant_model")."""
    os.makedirs(out, exist_ok=True)
    cols = signals(scale, nonlinear=(model == "nonlinear"))
    header = ["k", "t_s", "y_r_m", "x_p_m", "v_p_mps", "p_l_pa", "f_l_n", "u_cmd_v", "u_applied_v", "e_m"]
    with open(os.path.join(out, name + ".csv"), "w") as f:
        f.write(",".join(header) + "\n")
        for row in zip(*(cols[h] for h in header)):
            f.write(f"{int(row[0])}," + ",".join(f"{v:.9e}" for v in row[1:]) + "\n")
    steps = len(cols["k"])
    win = cols["t_s"] >= DURATION - 10.0
    s = {"name": name, "q": {"beta": 6.89e8 * scale, "ktp": 0.0, "kf": 1.02}, "mode": "lockstep",
         "rate_hz": RATE, "time_scale": 1.0, "delay_samples": 1, "steps": steps,
         "steps_requested": steps,
         "max_abs_error_m_last_10s": float(np.max(np.abs(cols["e_m"][win]))),
         "rms_error_m_last_10s": float(np.sqrt(np.mean(cols["e_m"][win] ** 2))),
         "peak_abs_voltage_v": float(np.max(np.abs(cols["u_applied_v"]))),
         "sensor_frames": steps, "command_frames": steps, "commands_matched": steps,
         "kernel_drops": 0, "realtime": {"sched_fifo": None}, "status": "ok"}
    if model is not None:
        s["plant_model"] = model
    if model == "nonlinear":
        s.update(NONLINEAR_FIELDS)
    with open(os.path.join(out, name + ".plant.json"), "w") as f:
        json.dump(s, f, indent=2)
    # the values as the CSV holds them (9 significant digits): what the report draws
    data = np.loadtxt(os.path.join(out, name + ".csv"), delimiter=",", skiprows=1)
    return s, {h: data[:, i] for i, h in enumerate(header)}


def report(*args):
    r = subprocess.run(["/usr/bin/python3", REPORT, *args], capture_output=True, text=True, timeout=120)
    return r.returncode, r.stdout, r.stderr


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def is_png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n" and os.path.getsize(path) > 10000


def load_module():
    spec = importlib.util.spec_from_file_location("sil_report", REPORT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def texts(fig):
    """Every string a reader sees on the figure."""
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        out += [t.get_text() for t in ax.texts]
        leg = ax.get_legend()
        if leg:
            out += [t.get_text() for t in leg.get_texts()]
    return out


def line(ax, label):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return found[0] if len(found) == 1 else None


def brute_rolling_max(x, n):
    return np.array([np.max(x[max(0, i - n + 1): i + 1]) for i in range(len(x))])


def main(tmp):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    mod = load_module()

    # -- helpers: the rolling max and the decimation
    rng = np.random.default_rng(7)
    for n_samples, n in ((1, 1), (17, 1), (17, 4), (100, 7), (100, 100), (50, 80), (1000, 33)):
        x = rng.standard_normal(n_samples)
        got, want = mod.rolling_max(x, n), brute_rolling_max(x, min(n, n_samples))
        check(got.shape == want.shape and np.array_equal(got, want),
              f"rolling_max({n_samples} samples, window {n}) equals the brute-force trailing max")
    t = np.arange(100000) / 1000.0
    y = np.sin(t)
    y[54321], y[77777] = 5.0, -4.0
    td, yd = mod.minmax_decimate(t, y)
    check(len(td) <= 2 * mod.PLOT_POINTS + 2 and yd.max() == 5.0 and yd.min() == -4.0
          and td[np.argmax(yd)] == t[54321] and np.all(np.diff(td) >= 0),
          f"minmax_decimate: 100000 -> {len(td)} samples, keeps both spikes at their times, in order")

    # -- one folder, both plant models: min, nominal, max (linear) and nominal.nonlinear
    both = os.path.join(tmp, "both")
    plant = {}
    for name, scale, model in (("min", 0.8, "linear"), ("nominal", 1.0, None),
                               ("max", 1.3, "linear"), ("nominal.nonlinear", 1.0, "nonlinear")):
        plant[name] = write_run(both, name, scale, model)
    rc, stdout, stderr = report("--out", both, "--expect", "min", "nominal", "max", "nominal.nonlinear")
    check(rc == 0, f"report on linear + nonlinear runs: exit {rc} {stderr.strip()}")
    s = summary(both)
    check(s["status"] == "ok", f"status {s['status']}")
    check(s["plant_model"] == "mixed" and s["plant_models"] == ["linear", "nonlinear"],
          f"top level: plant_model {s['plant_model']!r}, plant_models {s['plant_models']}")
    by_name = {sc["name"]: sc for sc in s["scenarios"]}
    check({n: sc["plant_model"] for n, sc in by_name.items()}
          == {"min": "linear", "nominal": "linear", "max": "linear", "nominal.nonlinear": "nonlinear"},
          "per scenario plant_model, absent in nominal.plant.json = linear")
    kept = all(by_name[n][k] == v for n, (ps, _) in plant.items() for k, v in ps.items())
    check(kept, "every field of each plant summary is in summary.json unchanged")
    check(all(by_name["nominal.nonlinear"][k] == v for k, v in NONLINEAR_FIELDS.items()),
          "the nonlinear plant's fields (chamber pressures, spool at limit, cavitation, end stops) passed through")
    check(all(k not in by_name["nominal"] for k in NONLINEAR_FIELDS), "the linear runs gain no nonlinear field")
    figures = ["fig3_reference.png", "fig4_disturbance.png", "fig5_position.png", "fig6_velocity.png",
               "fig7_pressure.png", "fig8_voltage.png", "tracking_error_log.png"]
    check(s["figures"] == figures, f"figures {s['figures']}")
    check(all(is_png(os.path.join(both, f)) for f in figures), "every figure is a PNG of > 10 kB")
    check("plant" in stdout.splitlines()[0] and "cavitation_s 0.125" in stdout
          and "chamber_a_pressure_pa.min" in stdout,
          "the table has the plant column and lists the nonlinear fields")

    # -- what the figures show (the same code path, figures kept open to read them)
    series, problems = mod.load_series([(both, "both", s["scenarios"])])
    check(not problems and len(series) == 4, f"4 series, problems {problems}")
    figs = dict(mod.make_figures(series, mod.Requirements()))
    check(list(figs) == figures, "make_figures draws the same 7 figures")
    every_text = [x for f in figs.values() for x in texts(f)]
    check(not any("v_in" in x for x in every_text), "no figure says v_in")
    f8 = " ".join(texts(figs["fig8_voltage.png"]))
    check("u_applied_v" in f8 and "ValveVoltage" in f8 and "valve voltage u" in f8.lower(),
          "Fig. 8 names the valve voltage u with the CSV's u_applied_v and the DBC's ValveVoltage")
    check(not any("v_in" in x or "Input voltage" in x for x in every_text), "one name for the valve voltage")

    f5 = figs["fig5_position.png"]
    top, rows = f5.axes[0], f5.axes[1:]
    nom = plant["nominal"][1]
    ref = line(top, "reference y_r")
    k_top = 1e3  # x_p peaks at 0.02 m: drawn in mm
    check("(mm)" in top.get_ylabel(), f"Fig. 5 upper panel in mm: {top.get_ylabel()!r}")
    check(ref is not None and np.allclose(ref.get_ydata(), nom["y_r_m"] * k_top, rtol=0, atol=1e-12),
          "Fig. 5 overlays the reference y_r on the position")
    lin_top, nl_top = line(top, "x_p, nominal (linear)"), line(top, "x_p, nominal (nonlinear)")
    check(lin_top is not None and nl_top is not None
          and np.allclose(lin_top.get_ydata(), nom["x_p_m"] * k_top, rtol=1e-8, atol=0)
          and lin_top.get_linestyle() == "-" and nl_top.get_linestyle() == "--",
          "Fig. 5 upper panel: nominal on both plant models, linear solid, nonlinear dashed")
    check("below: each run minus nominal (linear)" in top.get_title(), f"upper panel title {top.get_title()!r}")
    got_rows = [[ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")] for ax in rows]
    check(got_rows == [["nominal (nonlinear)"], ["min (linear)"], ["max (linear)"]],
          f"Fig. 5: one deviation panel per scenario, the model difference of nominal first: {got_rows}")
    scales = {"(nm)": 1e9, "(um)": 1e6, "(mm)": 1e3}
    for ax, (name, label, style) in zip(rows, (("nominal.nonlinear", "nominal (nonlinear)", "--"),
                                               ("min", "min (linear)", "-"), ("max", "max (linear)", "-"))):
        ylab = ax.get_ylabel()
        k_low = scales.get(ylab[ylab.rfind("("):])
        ln = line(ax, label)
        want = (plant[name][1]["x_p_m"] - nom["x_p_m"]) * (k_low or 1.0)
        check(k_low is not None and ln is not None and ln.get_linestyle() == style
              and np.allclose(ln.get_ydata(), want, rtol=1e-6, atol=1e-9 * abs(want).max()),
              f"Fig. 5: {label} drawn as x_p - x_p,nominal in {ylab[ylab.rfind('('):]!r}, style {style!r}")
        # the start-up deviation (1e-5 m, decaying) dwarfs the steady one (1e-8 m): zoomed, said so
        late = nom["t_s"] >= DURATION / 2
        steady = np.max(np.abs(want[late]))
        lo, hi = ax.get_ylim()
        peak_um = np.max(np.abs(want)) / k_low * 1e6
        check(np.isclose(hi, 1.25 * steady, rtol=1e-9) and np.isclose(lo, -1.25 * steady, rtol=1e-9)
              and 1.0 <= 1.25 * steady < 1000.0
              and f"off scale: peaks up to \u00b1{peak_um:.3g} um" in ax.get_title(loc="right"),
              f"Fig. 5 {label}: zoomed to 1.25 x the second half's range (in its unit), the peak named: "
              f"{ax.get_title(loc='right')!r}")
    check(all(line(ax, "nominal (linear)") is None for ax in rows), "the baseline is not drawn against itself")
    check(lin_top.get_color() == line(rows[0], "nominal (nonlinear)").get_color()
          and line(rows[1], "min (linear)").get_color() != line(rows[2], "max (linear)").get_color(),
          "colour names the scenario (the same on both plant models)")

    f3 = figs["fig3_reference.png"]
    check(len(f3.axes) == 1 and "the same in all 4 runs" in f3.axes[0].get_title(),
          f"Fig. 3: one panel, the reference is the same in every run: {f3.axes[0].get_title()!r}")
    f4 = figs["fig4_disturbance.png"]
    check(len(f4.axes) == 1 and "the same in all 4 runs (to 1e-9 of its peak)" in f4.axes[0].get_title(),
          f"Fig. 4: 1e-8 N differences (rounding) are not a deviation: {f4.axes[0].get_title()!r}")
    f7 = figs["fig7_pressure.png"]
    check(len(f7.axes) == 4 and line(f7.axes[1], "nominal (nonlinear)") is not None
          and "(kPa)" in f7.axes[1].get_ylabel(),
          f"Fig. 7: the nonlinear plant's pressure offset in the deviation panel, {f7.axes[1].get_ylabel()!r}")

    fe = figs["tracking_error_log.png"]
    ax = fe.axes[0]
    check("rolling max over 1 s" in ax.get_title() and ax.get_yscale() == "log",
          f"error figure: log scale, window stated: {ax.get_title()!r}")
    n = int(round(1.0 * RATE))
    for name, label, style in (("min", "min (linear)", "-"), ("nominal.nonlinear", "nominal (nonlinear)", "--")):
        e = np.abs(plant[name][1]["e_m"])
        ln = line(ax, label)
        check(ln is not None and ln.get_linestyle() == style
              and np.allclose(ln.get_ydata(), np.maximum(brute_rolling_max(e, n), 1e-12), rtol=1e-12, atol=0),
              f"error figure: {label} is the 1 s rolling max of |e|")
    req = line(ax, "requirement 20 um")
    check(req is not None and np.all(np.asarray(req.get_ydata()) == 2e-5), "the 20 um requirement is drawn")
    check(any("judged: last 10 s" in x for x in texts(fe)), "the judged window (last 10 s) is marked")
    for f in figs.values():
        plt.close(f)

    # -- a linear-only folder written as today: plant_model linear everywhere, no plant column
    lin = os.path.join(tmp, "linear")
    for name, scale in (("min", 0.8), ("nominal", 1.0), ("max", 1.3)):
        write_run(lin, name, scale)
    rc, stdout, stderr = report("--out", lin, "--no-plots", "--expect", "min", "nominal", "max")
    s = summary(lin)
    check(rc == 0 and s["plant_model"] == "linear" and s["plant_models"] == ["linear"]
          and all(sc["plant_model"] == "linear" for sc in s["scenarios"]) and "plant" not in stdout.splitlines()[0],
          f"linear only: plant_model linear at top level and per scenario, table as before (exit {rc})")

    # -- --compare: the same scenarios on the nonlinear plant in a second folder
    nlin = os.path.join(tmp, "nonlinear")
    for name, scale in (("min", 0.8), ("nominal", 1.0), ("max", 1.3)):
        write_run(nlin, name, scale, "nonlinear")
    rc, stdout, stderr = report("--out", lin, "--compare", nlin, "--expect", "min", "nominal", "max")
    s = summary(lin)
    c = s.get("compared_with", {})
    check(rc == 0 and s["plant_model"] == "linear" and c.get("plant_model") == "nonlinear"
          and c.get("out") == os.path.abspath(nlin) and [x["name"] for x in c.get("scenarios", [])] == ["min", "nominal", "max"]
          and "compared with" in stdout,
          f"--compare: summary is the linear run's, compared_with the nonlinear folder (exit {rc} {stderr.strip()})")
    series, _ = mod.load_series([(lin, "linear", s["scenarios"]), (nlin, "nonlinear", c["scenarios"])])
    f5 = mod.signal_figure(series, mod.FIGURES[2])
    labels = [sorted(ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_"))
              for ax in f5.axes[1:]]
    check(labels == [["nominal (nonlinear)"], ["min (linear)", "min (nonlinear)"], ["max (linear)", "max (nonlinear)"]],
          f"--compare: both models of every scenario in its deviation panel: {labels}")
    styles = {ln.get_label(): ln.get_linestyle() for ax in f5.axes[1:] for ln in ax.get_lines()}
    check(styles["min (linear)"] == "-" and styles["min (nonlinear)"] == "--", "--compare: nonlinear dashed")
    plt.close(f5)
    # a sweep of more scenarios than panels: one deviation panel with the range over the runs
    sweep = os.path.join(tmp, "sweep")
    runs = [write_run(sweep, f"r{i}", 0.7 + 0.1 * i) for i in range(mod.MAX_ROWS + 2)]
    series, _ = mod.load_series([(sweep, "sweep", summary_of(sweep))])
    f5 = mod.signal_figure(series, mod.FIGURES[2])
    base = mod.pick_baseline(series)
    others = np.array([c["x_p_m"] - base.cols["x_p_m"] for s, c in runs if s["name"] != base.name])
    hi = line(f5.axes[1], f"min / max over {len(runs) - 1} runs (linear)")
    ylab = f5.axes[1].get_ylabel()
    k = scales.get(ylab[ylab.rfind("("):], 1.0)
    check(len(f5.axes) == 2 and hi is not None and base.name == "r0"
          and np.allclose(hi.get_ydata(), others.max(axis=0) * k, rtol=1e-9, atol=0),
          f"a sweep of {len(runs)} runs: one panel, the pointwise max of the deviations from {base.name}")
    plt.close(f5)
    # the same model in both folders: the folder names tell the line styles apart
    lin2 = os.path.join(tmp, "linear-b")
    write_run(lin2, "nominal", 1.1)
    series, _ = mod.load_series([(lin, "linear", s["scenarios"]), (lin2, "linear-b", summary_of(lin2))])
    check(sorted({x.variant for x in series}) == ["linear, linear", "linear, linear-b"],
          "--compare of two linear folders: variants named by folder")

    # -- bad input: exit 2, one line naming the option, no summary written
    def bad(what, want, *args):
        out = os.path.join(tmp, "bad-" + what)
        os.makedirs(out)
        write_run(out, "nominal", 1.0)
        rc, _, err = report("--out", out, "--no-plots", *args)
        wrote = os.path.exists(os.path.join(out, "summary.json"))
        check(rc == 2 and want in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
              and not wrote, f"bad input {what}: exit {rc}, {err.strip()!r}")
    bad("compare-missing", f"--compare '{tmp}/nope': not a directory", "--compare", f"{tmp}/nope")
    os.makedirs(os.path.join(tmp, "empty"))
    bad("compare-empty", f"--compare '{tmp}/empty': no scenario results", "--compare", f"{tmp}/empty")
    torn = os.path.join(tmp, "torn")
    os.makedirs(torn)
    with open(os.path.join(torn, "max.plant.json"), "w") as f:
        f.write('{"name": "max", "q": {"be')
    bad("compare-torn", f"--compare: scenario summary '{torn}/max.plant.json': not JSON", "--compare", torn)
    rc, _, err = report("--out", lin, "--compare", lin)
    check(rc == 2 and "the same folder as --out" in err, f"--compare of --out itself: exit {rc}, {err.strip()!r}")
    rc, _, err = report("--out", os.path.join(tmp, "m"), "--merge", os.path.join(lin, "summary.json"), "--compare", nlin)
    check(rc == 2 and "not with --merge" in err and not os.path.exists(os.path.join(tmp, "m")),
          f"--compare with --merge: exit {rc}, {err.strip()!r}")

    # -- a plant_model that is not a model name: the scenario is unusable, the run failed
    odd = os.path.join(tmp, "odd")
    ps, _ = write_run(odd, "nominal", 1.0)
    ps["plant_model"] = 3
    with open(os.path.join(odd, "nominal.plant.json"), "w") as f:
        json.dump(ps, f)
    rc, _, _ = report("--out", odd, "--no-plots", "--expect", "nominal")
    s = summary(odd)
    check(rc == 1 and s["status"] == "failed" and "'plant_model' 3 is not a model name" in s["reason"],
          f"plant_model 3: failed, named ({s.get('reason')!r})")

    # -- a torn signals CSV: the figures leave that run out and say so; results unaffected
    cut = os.path.join(tmp, "cut")
    for name, scale in (("min", 0.8), ("nominal", 1.0)):
        write_run(cut, name, scale)
    with open(os.path.join(cut, "min.csv"), "a") as f:
        f.write("3001,15.005,1.0e-2,oops\n")
    rc, _, err = report("--out", cut, "--expect", "min", "nominal")
    s = summary(cut)
    check(rc == 0 and s["status"] == "ok" and len(s["figures"]) == 7
          and any("min.csv" in p for p in s.get("figure_problems", [])) and "warning: not in the figures" in err,
          f"torn CSV: figures without it, figure_problems says so (exit {rc})")

    # -- --merge of shards written before plant_model existed: linear, other fields unchanged
    shards = []
    for i, names in enumerate((["r0", "r2"], ["r1"])):
        d = os.path.join(tmp, f"shard{i}")
        for n in names:
            write_run(d, n, 1.0)
        os.environ["IMPTRACK_SHARD"] = f"{i + 1}/2"
        report("--out", d, "--no-plots", "--rate", str(RATE))
        shards.append(os.path.join(d, "summary.json"))
    os.environ.pop("IMPTRACK_SHARD")
    for p in shards:  # as an older report wrote them
        old = json.load(open(p))
        for k in ("plant_model", "plant_models"):
            old.pop(k)
        for sc in old["scenarios"]:
            sc.pop("plant_model")
        json.dump(old, open(p, "w"))
    rc, _, err = report("--out", os.path.join(tmp, "merged"), "--merge", *shards)
    m = summary(os.path.join(tmp, "merged"))
    check(rc == 0 and m["status"] == "ok" and [x["name"] for x in m["scenarios"]] == ["r0", "r1", "r2"]
          and m["shards"] == ["1/2", "2/2"] and m["plant_model"] == "linear"
          and all(x["plant_model"] == "linear" for x in m["scenarios"]),
          f"--merge of older shards: 3 scenarios, plant_model linear (exit {rc} {err.strip()})")


def summary_of(out):
    return [json.load(open(os.path.join(out, f))) | {"plant_model": "linear"}
            for f in sorted(os.listdir(out)) if f.endswith(".plant.json")]


if __name__ == "__main__":
    keep = sys.argv[sys.argv.index("--keep") + 1] if "--keep" in sys.argv else None
    tmp = keep or tempfile.mkdtemp(prefix="sil-report-figures.")
    if keep:
        shutil.rmtree(keep, ignore_errors=True)
        os.makedirs(keep)
    try:
        main(tmp)
    finally:
        if not keep:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"{'FAILED' if FAILS else 'passed'}: {len(FAILS)} failure(s)")
    sys.exit(1 if FAILS else 0)
