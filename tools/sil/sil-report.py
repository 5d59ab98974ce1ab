#!/usr/bin/python3
"""Merges the per-scenario results of a SIL run into summary.json, draws the paper's Figures 3-8
(reference, disturbance, position, velocity, load pressure, valve voltage) and the tracking
error, and prints the results table. Called by tools/run-sil; usable on any run directory:

    /usr/bin/python3 tools/sil/sil-report.py --out out/sil/latest [--no-plots] [--compare DIR]

Figures 3-8: the nominal run (linear plant) in the upper panel, Fig. 5 with the reference y_r
over it, every other run as its deviation from nominal in the lower panel (one panel when all
runs are the same, as the reference is); colour names the scenario, line style the plant model.
The tracking error: the rolling max of |e| over 1 s on a log scale, the 20 um requirement and
the last 10 s it is judged on.

Plant model: each scenario's "plant_model" (absent: "linear") is in summary.json, and at the top
level ("mixed" and the list "plant_models" when they differ). Runs of one scenario on both models
(nominal and nominal.nonlinear in one folder, or a second folder given with --compare) are drawn
in the same figures. The nonlinear plant's own fields are passed through and listed under the
table. A signals CSV that cannot be read leaves its run out of the figures, named in
"figure_problems" (a warning; the results and the status do not depend on the figures).

A run of a design spec's plant (tools/run-sil --spec: spec.toml in the run folder) is judged on
the spec's own requirements, `synthesis.tail_error_limit` in the unit of its output and
`target.u_limit` (the hydraulic specs: 20 um and 10 V, as above); a plant whose output is not in
metres (the DC motor: rad) writes `max_abs_error_last_10s` with a `units` object instead of the
`_m` keys, and its figures are the same six by column position (reference, disturbance, the three
states, the command), named by its CSV's columns and units.

Also merges shard summaries of a sweep: --merge SUMMARY.json... --out DIR.

summary.json says "status": "ok" (every expected scenario has results and meets the
requirements), "requirement_missed", or "failed" with a "reason" (the bus run failed, a scenario
has no or unreadable results). It is written to a temporary and renamed: never half a file.
Exit status: 0 ok, 1 run failed or requirement missed, 2 bad input (a --merge file that is
missing, empty, not JSON, not a summary, a failed run, or from a run with other settings; a
--compare folder that is missing or has no or unreadable results: named, and nothing is written).
"""
import argparse
import glob
import json
import math
import os
import sys

REQUIRED_ERROR_M = 20e-6
REQUIRED_VOLTAGE_V = 10.0
# What the table and the requirement check read from a scenario's summary (the error's keys:
# ERROR_KEYS, either pair).
SCENARIO_KEYS = {"name", "q", "steps", "peak_abs_voltage_v", "sensor_frames", "command_frames"}
# (max, rms) over the last 10 s: in metres (the hydraulic plant), or in the unit the scenario's
# "units"."error" names (a spec plant with another output, e.g. rad)
ERROR_KEYS = [("max_abs_error_m_last_10s", "rms_error_m_last_10s"),
              ("max_abs_error_last_10s", "rms_error_last_10s")]
# The fields of the linear plant's summary (sil/plant/outputs.cpp) and those the report adds; any
# other field of a scenario (the nonlinear plant's pressure ranges, spool-at-limit and cavitation
# times, end-stop contacts) is passed through to summary.json and listed under the table.
PLANT_KEYS = SCENARIO_KEYS | {
    "mode", "rate_hz", "time_scale", "delay_samples", "steps_requested", "commands_matched",
    "commands_unmatched", "command_bad_frames", "foreign_frames", "command_timeouts",
    "cycle_timeouts", "status_bad_frames", "send_failures", "fault_resets", "command_loss_events",
    "fw_fault_commands", "kernel_drops", "grid_overruns", "realtime", "status", "reason",
    "plant_model", "firmware", "max_abs_error_m_last_10s", "rms_error_m_last_10s",
    "max_abs_error_last_10s", "rms_error_last_10s", "units", "spec"}
PLANT_MODEL_DEFAULT = "linear"  # a summary without "plant_model" comes from the linear plant
# Settings every shard of one sweep must share to be merged.
MERGE_KEYS = ("rate_hz", "mode", "delay_samples", "arith", "requirements")


class BadInput(Exception):
    """A file given by the user that cannot be used (exit 2)."""


class Requirements:
    """What a scenario must meet: max |e| over the last 10 s (in `unit`) and peak |u| (V)."""

    def __init__(self, error=REQUIRED_ERROR_M, voltage=REQUIRED_VOLTAGE_V, unit="m"):
        self.error, self.voltage, self.unit = error, voltage, unit

    def as_json(self):
        if self.unit == "m":  # the hydraulic runs' keys, as before
            return {"max_abs_error_m_last_10s": self.error, "peak_abs_voltage_v": self.voltage}
        return {"max_abs_error_last_10s": self.error, "error_unit": self.unit,
                "peak_abs_voltage_v": self.voltage}

    def error_text(self):
        if self.unit == "m" and self.error < 1e-3:
            return f"{self.error * 1e6:g} um"
        return f"{self.error:g} {self.unit}"


def requirements_of(out):
    """The run's requirements: a spec run's (spec.toml in the folder) or the hydraulic default.
    BadInput naming the file when the spec cannot be read or states impossible limits."""
    path = os.path.join(out, "spec.toml")
    if not os.path.exists(path):
        return Requirements()
    import tomllib
    try:
        with open(path, "rb") as f:
            spec = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise BadInput(f"spec '{path}': cannot read ({e})")
    e = spec.get("synthesis", {}).get("tail_error_limit", REQUIRED_ERROR_M)
    u = spec.get("target", {}).get("u_limit", REQUIRED_VOLTAGE_V)
    unit = spec.get("plant", {}).get("output_unit", "m")
    for name, v in (("synthesis.tail_error_limit", e), ("target.u_limit", u)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise BadInput(f"spec '{path}': {name} {json.dumps(v)} is not a positive number")
    return Requirements(float(e), float(u), unit if isinstance(unit, str) and unit else "m")


def error_keys(s):
    """The (max, rms) keys of the scenario's tracking error (ERROR_KEYS), or None."""
    for keys in ERROR_KEYS:
        if all(k in s for k in keys):
            return keys
    return None


def max_error(s):
    return s[error_keys(s)[0]]


def rms_error(s):
    return s[error_keys(s)[1]]


def error_unit(s):
    units = s.get("units")
    return units.get("error", "m") if isinstance(units, dict) else "m"


def q_of(s):
    """The scenario's point of the box: a spec run's parameters, else beta, K_tp, K_f."""
    spec = s.get("spec")
    if isinstance(spec, dict) and isinstance(spec.get("q"), dict):
        return spec["q"]
    return s["q"]


def read_json(path, what):
    """The JSON value of `path`; BadInput naming the file when missing, empty or not JSON."""
    try:
        with open(path) as f:
            text = f.read()
    except FileNotFoundError:
        raise BadInput(f"{what} '{path}': no such file")
    except IsADirectoryError:
        raise BadInput(f"{what} '{path}': is a directory")
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{what} '{path}': cannot read ({e})")
    if not text.strip():
        raise BadInput(f"{what} '{path}': empty file")
    try:
        return json.loads(text)
    except ValueError as e:
        raise BadInput(f"{what} '{path}': not JSON ({e})")


def scenario_problem(s):
    """Why `s` is not a usable scenario summary (None when it is)."""
    if not isinstance(s, dict):
        return "not a JSON object"
    missing = sorted(SCENARIO_KEYS - set(s))
    if error_keys(s) is None:
        missing += [k for k in ERROR_KEYS[0] if k not in s]
    if missing:
        return "lacks " + ", ".join(missing)
    if not isinstance(s["name"], str) or not s["name"]:
        return "'name' is not a non-empty string"
    q = q_of(s)
    if "spec" in s and isinstance(s["spec"], dict) and isinstance(s["spec"].get("q"), dict):
        if not q or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in q.values()):
            return "'spec.q' is not a set of numeric parameters"
    elif not isinstance(q, dict) or not all(isinstance(q.get(k), (int, float)) for k in ("beta", "ktp", "kf")):
        return "'q' lacks numeric beta, ktp, kf"
    for k in ("steps", "sensor_frames", "command_frames"):
        if not isinstance(s[k], int) or isinstance(s[k], bool):
            return f"'{k}' is not an integer"
    for k in error_keys(s) + ("peak_abs_voltage_v",):
        if not isinstance(s[k], (int, float)) or isinstance(s[k], bool):
            return f"'{k}' is not a number"
    model = s.get("plant_model", PLANT_MODEL_DEFAULT)
    if not isinstance(model, str) or not model or not all(c.isalnum() or c in "_-" for c in model):
        return f"'plant_model' {json.dumps(model)} is not a model name (linear, nonlinear)"
    return None


def with_plant_model(s):
    """s with its "plant_model" (absent: the linear plant), placed after "name"."""
    model = s.get("plant_model", PLANT_MODEL_DEFAULT)
    out = {}
    for k, v in s.items():
        if k != "plant_model":
            out[k] = v
        if k == "name":
            out["plant_model"] = model
    out.setdefault("plant_model", model)
    return out


def plant_model_fields(scenarios):
    """The top-level plant fields: "plant_model" is the one model every scenario ran on, "mixed"
    when they differ (then "plant_models" lists them), null without results."""
    models = sorted({s["plant_model"] for s in scenarios})
    one = models[0] if len(models) == 1 else ("mixed" if models else None)
    return {"plant_model": one, "plant_models": models}


def load_scenarios(out):
    """The scenarios with results in `out`, and the problems found (unreadable files)."""
    scenarios, problems = [], []
    for path in sorted(glob.glob(os.path.join(out, "*.plant.json"))):
        name = os.path.basename(path)[: -len(".plant.json")]
        try:
            s = read_json(path, "scenario summary")
            why = scenario_problem(s)
            if why:
                raise BadInput(f"scenario summary '{path}': {why}")
            fw_path = os.path.join(out, name + ".fw.json")
            if os.path.exists(fw_path):
                s["firmware"] = read_json(fw_path, "firmware statistics")
        except BadInput as e:
            problems.append(str(e))
            continue
        scenarios.append(with_plant_model(s))
    order = {"min": 0, "nominal": 1, "max": 2}
    scenarios.sort(key=lambda s: (order.get(s["name"], 3), s["name"]))
    return scenarios, problems


def extra_fields(s, prefix=""):
    """The scenario's fields beyond the linear plant's, flattened: [(dotted key, value)]."""
    out = []
    for k, v in s.items():
        if not prefix and k in PLANT_KEYS:
            continue
        if prefix == "nonlinear." and k == "parameters":  # the run's settings: once, under the table
            continue
        if isinstance(v, dict):
            out += extra_fields(v, prefix + k + ".")
        else:
            out.append((prefix + k, v))
    return out


def table(scenarios, req):
    lines = []
    models = any(s.get("plant_model", PLANT_MODEL_DEFAULT) != PLANT_MODEL_DEFAULT for s in scenarios)
    width = max([10] + [len(s["name"]) for s in scenarios])
    spec_q = "spec" in scenarios[0] and isinstance(scenarios[0]["spec"], dict) and \
        isinstance(scenarios[0]["spec"].get("q"), dict)
    names = list(q_of(scenarios[0])) if spec_q else ["beta", "ktp", "kf"]
    heads = names if spec_q else ["beta (Pa)", "K_tp", "K_f"]
    unit = error_unit(scenarios[0])
    hdr = f"{'scenario':<{width}} " + (f"{'plant':<9} " if models else "") + \
          "".join(f"{h:>10} " for h in heads) + f"{'steps':>7} " \
          f"{f'max|e| 10s ({unit})':>15} {f'rms e 10s ({unit})':>14} {'peak|u| (V)':>11} {'SENSOR':>7} {'COMMAND':>7}  ok"
    lines.append(hdr)
    lines.append("-" * len(hdr))
    for s in scenarios:
        q = q_of(s)
        ok = scenario_ok(s, req)
        lines.append(
            f"{s['name']:<{width}} " + (f"{s.get('plant_model', PLANT_MODEL_DEFAULT):<9} " if models else "") +
            "".join(f"{q.get(k, float('nan')):>10.4g} " for k in names) + f"{s['steps']:>7d} "
            f"{max_error(s):>15.3e} {rms_error(s):>14.3e} "
            f"{s['peak_abs_voltage_v']:>11.3f} {s['sensor_frames']:>7d} {s['command_frames']:>7d}  "
            f"{'yes' if ok else 'NO'}")
    params = {json.dumps(s["nonlinear"]["parameters"], sort_keys=True) for s in scenarios
              if isinstance(s.get("nonlinear"), dict) and "parameters" in s["nonlinear"]}
    for p in sorted(params):
        flat = extra_fields({"parameters": json.loads(p)})
        lines.append("  nonlinear plant: " + ", ".join(
            f"{k.split('.', 1)[1]} {v:.4g}" if isinstance(v, float) else f"{k.split('.', 1)[1]} {json.dumps(v)}"
            for k, v in flat))
    for s in scenarios:
        extra = extra_fields(s)
        if extra:
            lines.append(f"  {s['name']} ({s.get('plant_model', PLANT_MODEL_DEFAULT)} plant): " +
                         ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {json.dumps(v)}"
                                   for k, v in extra))
    return "\n".join(lines)


# -- figures ---------------------------------------------------------------------------------
# Figures 3-8 show one signal each. The scenarios of the uncertainty box differ by far less than
# the signal itself (position: 1e-7 m against 2e-2 m), so curves drawn on one axis lie on top of
# each other: each figure has the baseline run (nominal, linear plant) in its upper panel and
# every other run as its deviation from that baseline in the panels below. Colour names the
# scenario, line style the plant model (or the run folder given with --compare).
FIGURES = [
    # file, title, CSV column, symbol, SI unit (drawn with the prefix that suits the values)
    ("fig3_reference.png", "Fig. 3  Reference signal", "y_r_m", "y_r", "m"),
    ("fig4_disturbance.png", "Fig. 4  External disturbance (our choice: 1000 sin(0.2 t) N)",
     "f_l_n", "F_L", "N"),
    ("fig5_position.png", "Fig. 5  Piston position", "x_p_m", "x_p", "m"),
    ("fig6_velocity.png", "Fig. 6  Piston velocity", "v_p_mps", "v_p", "m/s"),
    ("fig7_pressure.png", "Fig. 7  Load pressure", "p_l_pa", "P_L", "Pa"),
    # The plant's CSV column and the DBC's COMMAND signal carry the same quantity under two
    # fixed names: the label names both, so the figure reads against either.
    ("fig8_voltage.png", "Fig. 8  Valve voltage u (CSV u_applied_v, DBC ValveVoltage)",
     "u_applied_v", "u", "V"),
]
# A spec plant's CSV (sil/plant/spec_plant.cpp) has the hydraulic CSV's columns in the same order
# under its own names: k, t_s, y_r_<unit>, its three states, its disturbance w, u_cmd_v,
# u_applied_v, e_<unit>. The figures read it by position: its columns take these roles.
ROLE_COLUMNS = ["k", "t_s", "y_r_m", "x_p_m", "v_p_mps", "p_l_pa", "f_l_n", "u_cmd_v",
                "u_applied_v", "e_m"]
ERROR_FIGURE = "tracking_error_log.png"
ERROR_ENVELOPE_S = 1.0  # window of the rolling max of |e| in the error figure
MODEL_STYLES = ["-", "--", ":", "-."]  # per plant model / run folder, in order of appearance
SCENARIO_COLOURS = {"min": "tab:blue", "nominal": "black", "max": "tab:red"}
OTHER_COLOURS = ["tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                 "tab:cyan", "tab:gray", "gold", "navy"]
SAME_RELATIVE = 1e-9  # deviations below this fraction of the signal's peak: rounding, not drawn
ZOOM_RATIO = 10.0  # start-up / steady deviation above which the deviation panels zoom in
VARIANT_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:purple"]  # a sweep's bands
MAX_ROWS = 6  # more scenarios than this: one deviation panel with the range over the runs
PLOT_POINTS = 2000  # min/max buckets per trace: keeps every peak of a 1e6-sample run visible


def scenario_base(s):
    """The scenario a run belongs to: its name without a trailing '.<plant_model>' (names like
    nominal and nominal.nonlinear are one scenario run on two plant models)."""
    name, model = s["name"], s["plant_model"]
    for sep in (".", "-", "_"):
        if name.endswith(sep + model) and len(name) > len(model) + 1:
            return name[: -len(model) - 1]
    return name


class Series:
    """One run's signals, named for the figures."""

    def __init__(self, s, cols, variant, figures=FIGURES):
        self.name = s["name"]
        self.figures = figures  # FIGURES, or a spec plant's (spec_figures)
        self.base = scenario_base(s)
        self.model = s["plant_model"]
        self.variant = variant  # the line style's meaning: the plant model, or model + folder
        self.cols = cols


def spec_figures(header, units):
    """Figures 3-8 for a spec plant's CSV header (ROLE_COLUMNS by position), the symbols and
    units from its columns and the scenario's "units" (state name -> unit)."""
    def state(col):  # "omega_rad_per_s" -> ("omega", "rad/s") by the longest state name it starts with
        names = sorted((k for k in units if col.startswith(k + "_")), key=len, reverse=True)
        return (names[0], units[names[0]]) if names else (col, "")
    x = [state(c) for c in header[3:6]]
    e_unit = units.get("error", "")
    return [
        ("fig3_reference.png", "Fig. 3  Reference signal", "y_r_m", "y_r", e_unit),
        ("fig4_disturbance.png", "Fig. 4  External disturbance (the spec's class)", "f_l_n",
         header[6], ""),
        ("fig5_position.png", f"Fig. 5  Output {x[0][0]}", "x_p_m", x[0][0], x[0][1]),
        ("fig6_velocity.png", f"Fig. 6  State {x[1][0]}", "v_p_mps", x[1][0], x[1][1]),
        ("fig7_pressure.png", f"Fig. 7  State {x[2][0]}", "p_l_pa", x[2][0], x[2][1]),
        ("fig8_voltage.png", "Fig. 8  Command u (CSV u_applied_v)", "u_applied_v", "u", "V"),
    ]


def read_signals(path, units=None):
    """(the CSV's columns as float arrays, keyed by their hydraulic names, its figures); a spec
    plant's CSV (`units`: the scenario's "units") by position (ROLE_COLUMNS). BadInput naming
    the file when it cannot be read."""
    import numpy as np
    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
            data = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise BadInput(f"signals CSV '{path}': cannot read ({e})")
    figures = FIGURES
    if isinstance(units, dict) and header != ROLE_COLUMNS:
        if len(header) != len(ROLE_COLUMNS) or header[:2] != ROLE_COLUMNS[:2] \
                or not header[2].startswith("y_r_") or not header[9].startswith("e_"):
            raise BadInput(f"signals CSV '{path}': not a spec plant's columns "
                           f"({', '.join(ROLE_COLUMNS[:2])}, y_r_*, 3 states, w, u_cmd_v, "
                           "u_applied_v, e_*)")
        figures = spec_figures(header, units)
        header = ROLE_COLUMNS
    need = {"t_s", "e_m"} | {f[2] for f in FIGURES}
    missing = sorted(need - set(header))
    if missing:
        raise BadInput(f"signals CSV '{path}': lacks column(s) {', '.join(missing)}")
    if data.shape[0] < 2 or data.shape[1] != len(header):
        raise BadInput(f"signals CSV '{path}': {data.shape[0]} row(s) of {data.shape[1]} "
                       f"column(s), want >= 2 rows of {len(header)}")
    return {k: data[:, i] for i, k in enumerate(header)}, figures


def load_series(groups):
    """groups: [(folder, label or None, scenarios)] -> the Series with a CSV, and the problems.
    A variant is the plant model, qualified by the folder's label when two folders hold the same
    model (a --compare of two linear runs)."""
    found, problems = [], []
    for out, label, scenarios in groups:
        for s in scenarios:
            path = os.path.join(out, s["name"] + ".csv")
            if not os.path.exists(path):
                problems.append(f"scenario {s['name']}: no signals CSV '{path}'")
                continue
            try:
                found.append((s, label, *read_signals(path, s.get("units"))))
            except BadInput as e:
                problems.append(str(e))
    models_per_label = {}
    for s, label, _, _ in found:
        models_per_label.setdefault(s["plant_model"], set()).add(label)
    series = []
    for s, label, cols, figures in found:
        several = len(models_per_label[s["plant_model"]]) > 1
        variant = s["plant_model"] + (f", {label}" if several and label else "")
        series.append(Series(s, cols, variant, figures))
    return series, problems


def order_key(name):
    return ({"min": 0, "nominal": 1, "max": 2}.get(name, 3), name)


def rolling_max(x, n):
    """max(x[i-n+1 .. i]) for every i (a trailing window of n samples; shorter at the start),
    in O(len(x)) (van Herk / Gil-Werman: block prefix and suffix maxima)."""
    import numpy as np
    x = np.asarray(x, dtype=float)
    n = max(1, min(int(n), len(x)))
    if n == 1:
        return x.copy()
    pad = (-len(x)) % n
    xp = np.concatenate([np.full(n - 1, -np.inf), x, np.full(pad, -np.inf)])
    m = len(xp) + ((-len(xp)) % n)
    xp = np.concatenate([xp, np.full(m - len(xp), -np.inf)]).reshape(-1, n)
    prefix = np.maximum.accumulate(xp, axis=1).ravel()
    suffix = np.maximum.accumulate(xp[:, ::-1], axis=1)[:, ::-1].ravel()
    # window ending at j (in padded index) starts at j-n+1: suffix of its start, prefix of its end
    j = np.arange(n - 1, n - 1 + len(x))
    return np.maximum(suffix[j - n + 1], prefix[j])


def minmax_decimate(t, y, points=PLOT_POINTS):
    """At most ~2 * points samples that keep each bucket's minimum and maximum (a plain stride
    would drop the peaks of a fast signal)."""
    import numpy as np
    if len(t) <= 2 * points:
        return t, y
    b = int(math.ceil(len(t) / points))
    n = (len(t) // b) * b
    tb, yb = t[:n].reshape(-1, b), y[:n].reshape(-1, b)
    yb_nan = np.where(np.isnan(yb), np.inf, yb)
    lo = np.argmin(yb_nan, axis=1)
    hi = np.argmax(np.where(np.isnan(yb), -np.inf, yb), axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(len(tb))
    ti = np.stack([tb[rows, first], tb[rows, second]], axis=1).ravel()
    yi = np.stack([yb[rows, first], yb[rows, second]], axis=1).ravel()
    return np.concatenate([ti, t[n:]]), np.concatenate([yi, y[n:]])


def band_decimate(t, lo, hi, points=PLOT_POINTS):
    """A band lo..hi on at most `points` buckets: each bucket's lowest lo and highest hi."""
    if len(t) <= 2 * points:
        return t, lo, hi
    b = int(math.ceil(len(t) / points))
    n = (len(t) // b) * b
    import numpy as np
    tb = t[:n].reshape(-1, b)[:, 0]
    lob = np.nanmin(lo[:n].reshape(-1, b), axis=1)
    hib = np.nanmax(hi[:n].reshape(-1, b), axis=1)
    return (np.concatenate([tb, t[n:]]), np.concatenate([lob, lo[n:]]),
            np.concatenate([hib, hi[n:]]))


def si_scale(values, unit):
    """A power of 1000 and its prefixed unit so the largest |value| reads as 1..1000."""
    import numpy as np
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    peak = float(np.max(np.abs(v))) if v.size else 0.0
    if peak == 0.0:
        return 1.0, unit
    prefixes = [(1e-9, "n"), (1e-6, "u"), (1e-3, "m"), (1.0, ""), (1e3, "k"), (1e6, "M")]
    if unit == "m/s":
        prefixes = [(f, p) for f, p in prefixes if f <= 1.0]  # mm/s, um/s; never km/s
    chosen = prefixes[0]
    for f, p in prefixes:
        if peak >= f:
            chosen = (f, p)
    return 1.0 / chosen[0], chosen[1] + unit


def styles(series):
    variants, colours = [], {}
    for s in series:
        if s.variant not in variants:
            variants.append(s.variant)
    bases = sorted({s.base for s in series}, key=order_key)
    others = iter(OTHER_COLOURS * (len(bases) // len(OTHER_COLOURS) + 1))
    for b in bases:
        colours[b] = SCENARIO_COLOURS.get(b) or next(others)
    style = {v: MODEL_STYLES[i % len(MODEL_STYLES)] for i, v in enumerate(variants)}
    return style, colours, variants


def pick_baseline(series):
    """The run the others are compared with: nominal on the first variant (the linear plant
    when it ran), else the first scenario."""
    _, _, variants = styles(series)
    rank = {v: (0 if v == "linear" else 1, i) for i, v in enumerate(variants)}
    return min(series, key=lambda s: (rank[s.variant], s.base != "nominal", order_key(s.base)))


def on_baseline_grid(base, s, col):
    """s's column on the baseline's time grid (NaN where s has no sample)."""
    import numpy as np
    t0, t = base.cols["t_s"], s.cols["t_s"]
    if len(t) == len(t0) and np.array_equal(t, t0):
        return s.cols[col]
    y = np.interp(t0, t, s.cols[col])
    y[(t0 < t[0]) | (t0 > t[-1])] = np.nan
    return y


def label_of(s, variants):
    return s.base if len(variants) == 1 else f"{s.base} ({s.variant})"


def signal_figure(series, spec):
    """One of Figs. 3-8 (a matplotlib Figure). Upper panel: the baseline run (nominal; on each
    plant model when several ran; Fig. 5 with the reference y_r under it). Below it, one small
    panel per scenario with its deviation from the baseline on every plant model (shared axes),
    or, for a sweep of more than MAX_ROWS scenarios, one panel with the range over the runs.
    One panel only when every run is the same (the reference, the disturbance)."""
    import numpy as np
    import matplotlib.pyplot as plt
    _, title, col, sym, unit = spec
    style, colours, variants = styles(series)
    base = pick_baseline(series)
    bname = label_of(base, variants)
    t0 = base.cols["t_s"]
    devs = [(s, on_baseline_grid(base, s, col) - base.cols[col]) for s in series if s is not base]
    # Runs that differ only by rounding (the disturbance generator is integrated with the plant,
    # whose matrix exponential depends on q: 1e-10 N of 1000 N) are the same signal.
    tol = SAME_RELATIVE * float(np.nanmax(np.abs(base.cols[col]), initial=0.0))
    identical = all(np.nanmax(np.abs(d), initial=0.0) <= tol for _, d in devs)
    # one row per scenario (the baseline's own scenario first: its other plant models)
    rows = sorted({s.base for s, _ in devs}, key=lambda b: (b != base.base, order_key(b)))
    sweep = len(rows) > MAX_ROWS
    n_low = 0 if identical else (1 if sweep else len(rows))
    fig = plt.figure(figsize=(8.6, 3.4 + 1.45 * n_low))
    grid = fig.add_gridspec(1 + n_low, 1, height_ratios=[2.2] + [1.0] * n_low)
    ax_top = fig.add_subplot(grid[0])
    axes = [ax_top]
    for i in range(n_low):
        axes.append(fig.add_subplot(grid[1 + i], sharex=ax_top))  # own y: max's 2 V hides min's mV
    tops = [base] + [s for s, _ in devs if s.base == base.base]
    k, u = si_scale(np.concatenate([s.cols[col] for s in tops]), unit)
    if col == "x_p_m":
        ax_top.plot(t0, base.cols["y_r_m"] * k, color="0.6", linewidth=3.0, alpha=0.6,
                    label="reference y_r", zorder=1)
    for s in tops:
        t, y = minmax_decimate(s.cols["t_s"], s.cols[col] * k)
        ax_top.plot(t, y, style[s.variant], color=colours[s.base], linewidth=1.0,
                    label=f"{sym}, {label_of(s, variants)}", zorder=2)
    ax_top.set_ylabel(f"{sym} ({u})")
    runs = "plant model" if len({s.model for s in tops}) == len(tops) else "plant model and run folder"
    what = bname if len(tops) == 1 else f"{base.base} on each {runs}"
    if identical and len(series) > 1:
        what += f"; the same in all {len(series)} runs (to {SAME_RELATIVE:g} of its peak)".replace("e-0", "e-")
    elif not identical:
        what += "; below: each run minus " + bname
    if col == "x_p_m":
        what += "; reference y_r (grey) under x_p"
    ax_top.set_title(what, fontsize=9)
    late = t0 >= t0[0] + 0.5 * (t0[-1] - t0[0])

    def deviation_axes(ax, ds):
        """The unit of ax and its y range. The start-up transient can exceed the steady deviation
        by orders of magnitude (Fig. 5: 30 um against 0.3 um), leaving the steady part a flat
        line: the axes then show the second half's range (in its unit) and say how far the
        start-up goes off scale."""
        steady = max(float(np.nanmax(np.abs(d[late]), initial=0.0)) for d in ds)
        peak = max(float(np.nanmax(np.abs(d), initial=0.0)) for d in ds)
        zoomed = steady > 0.0 and peak > ZOOM_RATIO * steady
        k, u = si_scale([1.25 * steady] if zoomed else np.concatenate(ds), unit)
        ax.axhline(0.0, color="0.5", linewidth=0.6)
        if zoomed:
            ax.set_ylim(-1.25 * steady * k, 1.25 * steady * k)
            out = np.zeros(len(t0), dtype=bool)
            for d in ds:
                out |= np.abs(d) > 1.25 * steady
            t_off = float(t0[np.nonzero(out)[0][-1]])
            kp, up = si_scale([peak], unit)
            ax.set_title(f"zoomed on the second half's range; off scale: peaks up to "
                         f"\u00b1{peak * kp:.3g} {up}, the last at t = {t_off:.3g} s",
                         fontsize=7, loc="right")
        return k, u

    if n_low:
        if sweep:
            ax = axes[1]
            k, u = deviation_axes(ax, [d for _, d in devs])
            for v in variants:
                ds = np.array([d for s, d in devs if s.variant == v])
                if not len(ds):
                    continue
                c = VARIANT_COLOURS[variants.index(v) % len(VARIANT_COLOURS)]
                lo, hi = np.nanmin(ds, axis=0) * k, np.nanmax(ds, axis=0) * k
                tf, lof, hif = band_decimate(t0, lo, hi)
                ax.fill_between(tf, lof, hif, color=c, alpha=0.2, linewidth=0)
                tl, lo = minmax_decimate(t0, lo)
                th, hi = minmax_decimate(t0, hi)
                ax.plot(tl, lo, style[v], color=c, linewidth=0.8)
                ax.plot(th, hi, style[v], color=c, linewidth=0.8,
                        label=f"min / max over {len(ds)} runs ({v})")
            ax.set_ylabel(f"{sym} - {base.base} ({u})")
        else:
            for ax, b in zip(axes[1:], rows):
                mine = [(s, d) for s, d in devs if s.base == b]
                k, u = deviation_axes(ax, [d for _, d in mine])
                for s, d in mine:
                    t, y = minmax_decimate(t0, d * k)
                    ax.plot(t, y, style[s.variant], color=colours[s.base], linewidth=0.9,
                            label=label_of(s, variants))
                ax.set_ylabel(f"{sym} - {base.base}\n({u})", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def error_figure(series, req, window_s=ERROR_ENVELOPE_S, window_end_s=10.0):
    """|e| on a log scale: per run the rolling max over window_s, the baseline's raw |e| faint
    beneath, the 20 um requirement and the last window_end_s the requirement is judged on."""
    import numpy as np
    import matplotlib.pyplot as plt
    style, colours, variants = styles(series)
    fig, ax = plt.subplots(figsize=(8.6, 4.2))
    floor = 1e-12
    base = pick_baseline(series)
    t_end = max(float(s.cols["t_s"][-1]) for s in series)
    lowest = math.inf
    for s in sorted(series, key=lambda s: (order_key(s.base), variants.index(s.variant))):
        t, e = s.cols["t_s"], np.abs(s.cols["e_m"])
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        env = rolling_max(e, max(1, int(round(window_s / dt))))  # NaN (no sample) stays a gap
        c = colours[s.base]
        if s is base:  # one raw trace: several turn into one coloured band
            tr, er = minmax_decimate(t, np.maximum(e, floor))
            ax.semilogy(tr, er, "-", color="0.55", linewidth=0.4, alpha=0.35, zorder=1,
                        label=f"raw |e|, {label_of(s, variants)}")
        tt, ee = minmax_decimate(t, np.maximum(env, floor))
        ax.semilogy(tt, ee, style[s.variant], color=c, linewidth=1.4, label=label_of(s, variants))
        # the y range from the envelope once a full window has passed (|e| is 0 at step 0)
        finite = ee[np.isfinite(ee) & (tt >= tt[0] + window_s)]
        if finite.size:
            lowest = min(lowest, float(finite.min()))
    # thick and ochre: not to be taken for a scenario's line (max is red)
    ax.axhline(req.error, color="goldenrod", linewidth=2.2, alpha=0.8,
               label=f"requirement {req.error_text()}")
    if t_end > window_end_s:
        ax.axvspan(t_end - window_end_s, t_end, color="0.85", alpha=0.5, zorder=0,
                   label=f"judged: last {window_end_s:g} s")
    if math.isfinite(lowest):
        ax.set_ylim(bottom=max(floor, lowest / 30))
    y = series[0].figures[2][3]  # the output's symbol (x_p for the hydraulic plant)
    ax.set_title(f"Tracking error |e| = |{y} - y_r|: rolling max over {window_s:g} s per run\n"
                 f"grey: raw |e| of {label_of(base, variants)}", fontsize=10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"|e| ({req.unit})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def make_figures(series, req):
    """[(file name, matplotlib Figure)] for the series (at least one)."""
    figs = [(spec[0], signal_figure(series, spec)) for spec in series[0].figures]
    figs.append((ERROR_FIGURE, error_figure(series, req)))
    return figs


def plots(groups, req):
    """Draws the figures into the first group's folder: (written file names, problems)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy  # noqa: F401 (the figures compute on arrays)
    except ImportError as e:
        print(f"sil-report: {e.name} missing (python3-matplotlib, python3-numpy): no figures",
              file=sys.stderr)
        return [], []
    series, problems = load_series(groups)
    if not series:
        return [], problems
    written = []
    for fname, fig in make_figures(series, req):
        fig.savefig(os.path.join(groups[0][0], fname), dpi=110)
        plt.close(fig)
        written.append(fname)
    return written, problems


def write_atomic(path, obj):
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except OSError:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def scenario_ok(s, req):
    return (max_error(s) <= req.error
            and s["peak_abs_voltage_v"] <= req.voltage
            and s["steps"] == s.get("steps_requested", s["steps"]))


def load_shards(paths):
    """Reads and checks every shard summary before anything is merged (BadInput names the file)."""
    shards, names, first = [], {}, None
    for path in paths:
        s = read_json(path, "--merge")
        if not isinstance(s, dict) or not isinstance(s.get("scenarios"), list):
            raise BadInput(f"--merge '{path}': not a SIL summary (no 'scenarios' list)")
        if s.get("status") == "failed":
            raise BadInput(f"--merge '{path}': a failed run ({s.get('reason', 'no reason given')})")
        if not s["scenarios"]:
            raise BadInput(f"--merge '{path}': no scenario results")
        for sc in s["scenarios"]:
            why = scenario_problem(sc)
            if why:
                raise BadInput(f"--merge '{path}': scenario {json.dumps(sc.get('name') if isinstance(sc, dict) else sc)}: {why}")
            if sc["name"] in names:
                raise BadInput(f"--merge '{path}': scenario '{sc['name']}' is also in '{names[sc['name']]}'")
            names[sc["name"]] = path
        if first is None:
            first = (path, s)
        else:
            for k in MERGE_KEYS:
                if s.get(k) != first[1].get(k):
                    raise BadInput(f"--merge '{path}': {k} {json.dumps(s.get(k))} differs from "
                                   f"{json.dumps(first[1].get(k))} in '{first[0]}'")
        shards.append((path, s))
    return shards


def merge(a):
    try:
        shards = load_shards(a.merge)
    except BadInput as e:
        print(f"sil-report: error: {e}", file=sys.stderr)
        return 2
    merged = {k: v for k, v in shards[0][1].items() if k not in ("scenarios", "shard", "figures")}
    merged["scenarios"] = sorted((with_plant_model(sc) for _, s in shards for sc in s["scenarios"]),
                                 key=lambda sc: sc["name"])
    merged.update(plant_model_fields(merged["scenarios"]))
    merged["shards"] = [s.get("shard", path) for path, s in shards]
    req = Requirements()  # sweeps run the hydraulic plant (no --spec)
    ok = all(scenario_ok(sc, req) for sc in merged["scenarios"])
    head = {"status": "ok" if ok else "requirement_missed"}
    if not ok:
        head["reason"] = "scenario(s) missing the requirements: " + ", ".join(
            sc["name"] for sc in merged["scenarios"] if not scenario_ok(sc, req))
    merged.pop("status", None)
    merged.pop("reason", None)
    merged = {**head, **merged}
    try:
        os.makedirs(a.out, exist_ok=True)
        write_atomic(os.path.join(a.out, "summary.json"), merged)
    except OSError as e:
        print(f"sil-report: error: cannot write {a.out}/summary.json: {e}", file=sys.stderr)
        return 1
    print(table(merged["scenarios"], req))
    return 0 if ok else 1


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
    ap.add_argument("--bus-status", type=int, default=0, help="exit status of the bus run (with-vcan)")
    ap.add_argument("--expect", nargs="*", default=[], help="scenario names the run was asked for")
    ap.add_argument("--merge", nargs="*", help="shard summary.json files to merge into --out")
    ap.add_argument("--compare", metavar="DIR",
                    help="another run folder (e.g. the same scenarios on the other plant model): "
                         "its runs are drawn in the figures with a second line style and listed "
                         "in summary.json as compared_with; the requirements are judged on --out")
    try:
        a = ap.parse_args()
    except SystemExit as e:  # argparse: 2 for bad usage, 0 for --help
        return e.code
    if a.merge is not None:
        if not a.merge:
            print("sil-report: error: --merge needs at least one summary.json", file=sys.stderr)
            return 2
        if a.compare is not None:
            print("sil-report: error: --compare draws run folders: not with --merge", file=sys.stderr)
            return 2
        return merge(a)
    if not os.path.isdir(a.out):
        print(f"sil-report: error: --out '{a.out}': not a directory", file=sys.stderr)
        return 2
    compare = None
    if a.compare is not None:
        if not os.path.isdir(a.compare):
            print(f"sil-report: error: --compare '{a.compare}': not a directory", file=sys.stderr)
            return 2
        if os.path.realpath(a.compare) == os.path.realpath(a.out):
            print(f"sil-report: error: --compare '{a.compare}': the same folder as --out", file=sys.stderr)
            return 2
        compare, cproblems = load_scenarios(a.compare)
        if cproblems:
            print(f"sil-report: error: --compare: {cproblems[0]}", file=sys.stderr)
            return 2
        if not compare:
            print(f"sil-report: error: --compare '{a.compare}': no scenario results (*.plant.json)",
                  file=sys.stderr)
            return 2

    try:
        req = requirements_of(a.out)
    except BadInput as e:
        print(f"sil-report: error: {e}", file=sys.stderr)
        return 2
    scenarios, problems = load_scenarios(a.out)
    have = {s["name"] for s in scenarios}
    missing = [n for n in a.expect if n not in have]
    reasons = []
    if a.bus_status != 0:
        reasons.append(f"the bus run exited with status {a.bus_status}"
                       + (" (sil/bus/with-vcan: bus machinery)" if a.bus_status == 125 else "")
                       + (" (timeout)" if a.bus_status == 124 else ""))
    if missing:
        reasons.append("no results for " + ", ".join(missing))
    if not scenarios and not missing:
        reasons.append(f"no scenario results (*.plant.json) in {a.out}")
    for sc in scenarios:  # a scenario that stopped early is a failed run, not a missed requirement
        if sc.get("status") == "failed":
            reasons.append(f"scenario {sc['name']} failed ({sc.get('reason', 'no reason given')})")
        elif sc["steps"] != sc.get("steps_requested", sc["steps"]):
            reasons.append(f"scenario {sc['name']} stopped after {sc['steps']} of {sc['steps_requested']} steps")
    reasons += problems
    summary = {
        "status": "ok",
        "rate_hz": a.rate,
        "mode": a.mode,
        "delay_samples": a.delay if a.mode == "lockstep" else None,
        "bus": a.bus,
        "bus_backend": a.backend,
        "arith": a.arith,
        **plant_model_fields(scenarios),
        "requirements": req.as_json(),
        "scenarios": scenarios,
    }
    if reasons:
        summary["status"] = "failed"
        summary["reason"] = "; ".join(reasons)
    elif not all(scenario_ok(s, req) for s in scenarios):
        summary["status"] = "requirement_missed"
        summary["reason"] = "scenario(s) missing the requirements: " + ", ".join(
            s["name"] for s in scenarios if not scenario_ok(s, req))
    shard = os.environ.get("IMPTRACK_SHARD")
    if shard:
        summary["shard"] = shard
    if compare is not None:
        summary["compared_with"] = {"out": os.path.abspath(a.compare),
                                    **plant_model_fields(compare), "scenarios": compare}
    figures, figure_problems = [], []
    if not a.no_plots and scenarios:
        labels = [os.path.basename(os.path.abspath(a.out))]
        if compare is not None:
            labels.append(os.path.basename(os.path.abspath(a.compare)))
            if labels[0] == labels[1]:  # out/sil/latest against another .../latest
                labels = [os.path.abspath(a.out), os.path.abspath(a.compare)]
        groups = [(a.out, labels[0], scenarios)]
        if compare is not None:
            groups.append((a.compare, labels[1], compare))
        figures, figure_problems = plots(groups, req)
    summary["figures"] = figures
    if figure_problems:  # the figures lack these runs; the results above are not affected
        summary["figure_problems"] = figure_problems
        for p in figure_problems:
            print(f"sil-report: warning: not in the figures: {p}", file=sys.stderr)
    head = {k: summary.pop(k) for k in ("status", "reason") if k in summary}
    summary = {**head, **summary}
    try:
        write_atomic(os.path.join(a.out, "summary.json"), summary)
    except OSError as e:
        print(f"sil-report: error: cannot write {a.out}/summary.json: {e}", file=sys.stderr)
        return 1
    if scenarios:
        print(table(scenarios, req))
    if compare is not None:
        print(f"compared with {a.compare}:")
        print(table(compare, req))
    if summary["status"] != "ok":
        print(f"sil-report: {summary['status']}: {summary.get('reason', '')}", file=sys.stderr)
    return 0 if summary["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
