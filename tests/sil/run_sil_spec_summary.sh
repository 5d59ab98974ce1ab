#!/usr/bin/env bash
# tools/run-sil --spec records the run's firmware parameter set and the spec (name, the file
# given, the sha256 of the copy the programs read) in the run-level summary.json (ctest
# sil_run_spec_summary; in process, no VM): the two-tone spec, nominal, 12 s; and the DC motor
# (nominal, v2, 12 s) with its report and figures.
# Usage: run_sil_spec_summary.sh ROOT OUT
set -uo pipefail
root=$1 out=$2
rm -rf "$out"
spec="$root/tools/design/specs/hydraulic_two_tone.toml"
"$root/tools/run-sil" --bus inprocess --spec "$spec" --params hydraulic_two_tone_1khz \
  --scenario nominal --duration 12 --no-plots --out "$out" > "$out.log" 2>&1 \
  || { cat "$out.log"; exit 1; }
/usr/bin/python3 - "$out/summary.json" "$spec" <<'PY'
import hashlib, json, sys
s = json.load(open(sys.argv[1]))
want = hashlib.sha256(open(sys.argv[2], "rb").read()).hexdigest()
print(f"summary.json: status {s['status']}, params {s.get('params')}, spec {s.get('spec')}")
ok = (s["status"] == "ok" and s.get("params") == "hydraulic_two_tone_1khz"
      and s.get("sensor_set") == "hydraulic"
      and s.get("spec", {}).get("name") == "hydraulic_two_tone"
      and s["spec"].get("file") == sys.argv[2] and s["spec"].get("sha256") == want)
sys.exit(0 if ok else 1)
PY
[ $? -eq 0 ] || exit 1

# The DC motor end to end through tools/run-sil, figures included: the report judges it on its
# spec's requirements (1 mrad over the last 10 s, 12 V), in rad, with its own figure labels.
motor="$root/tools/design/specs/dc_motor.toml"
"$root/tools/run-sil" --bus inprocess --spec "$motor" --params dc_motor_1khz \
  --scenario nominal,v2 --duration 12 --out "$out/motor" > "$out.motor.log" 2>&1 \
  || { cat "$out.motor.log"; exit 1; }
/usr/bin/python3 - "$out/motor/summary.json" "$out.motor.log" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
log = open(sys.argv[2]).read()
req = s["requirements"]
print(f"motor summary.json: status {s['status']}, requirements {req}, figures {len(s['figures'])}")
sc = {x["name"]: x for x in s["scenarios"]}
for name, x in sc.items():
    print(f"  {name}: max|e| last 10 s {x['max_abs_error_last_10s']:.4g} {x['units']['error']}, "
          f"peak |u| {x['peak_abs_voltage_v']:.4g} V, q {x['spec']['q']}")
ok = (s["status"] == "ok" and s.get("params") == "dc_motor_1khz"
      and s.get("sensor_set") == "dc_motor"
      and all(x["sensors"]["set"] == "dc_motor" for x in sc.values())
      and req == {"max_abs_error_last_10s": 1e-3, "error_unit": "rad", "peak_abs_voltage_v": 12.0}
      and set(sc) == {"nominal", "v2"}
      and all(x["max_abs_error_last_10s"] <= 1e-3 and x["peak_abs_voltage_v"] <= 12.0
              for x in sc.values())
      and len(s["figures"]) == 7 and "figure_problems" not in s
      and "max|e| 10s (rad)" in log and "jinv" in log)
sys.exit(0 if ok else 1)
PY
