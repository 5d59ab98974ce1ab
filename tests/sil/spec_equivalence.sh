#!/usr/bin/env bash
# The spec-driven SIL over a real kernel vcan against the in-process SIL (ctest
# sil_spec_equivalence), for every shipped reference class beyond the paper's and the second
# plant, 20 s each:
#   step + sine (hydraulic_step_sine, r = 3)  nominal and v2
#   two tones   (hydraulic_two_tone, r = 4)   v5
#   DC motor    (dc_motor, r = 3, its own SENSOR layout, firmware/protocol/imptrack_dc_motor.dbc)
#                                             v2 (the point whose start-up touches the 12 V limit)
# run as two processes inside one boot of sil/bus/with-vcan (the VM where the host kernel has no
# CAN), then in one process; sil/inprocess/compare.py requires byte-identical CSVs and
# frame-for-frame identical logs per set, and every run tracks: max |e| over the last 10 s within
# the spec's tail_error_limit, peak |u| within its u_limit (below it for the hydraulic sets).
# The full 60 s matrix over every point runs in process (tests/sil/test_sil_spec.cpp).
# Usage: spec_equivalence.sh ROOT BIN OUT
set -uo pipefail
root=$1 bin=$2 out=$3
sets=("hydraulic_step_sine hydraulic_step_sine_1khz nominal v2"
      "hydraulic_two_tone hydraulic_two_tone_1khz v5"
      "dc_motor dc_motor_1khz v2")
rm -rf "$out" && mkdir -p "$out" || exit 1
launch=()  # one sil-launch per set, in one VM boot
for s in "${sets[@]}"; do
  read -r spec params scenarios <<< "$s"
  mkdir -p "$out/$spec/vcan" || exit 1
  cp "$root/tools/design/specs/$spec.toml" "$out/$spec/spec.toml" || exit 1
  launch+=("\"$root/sil/launch/sil-launch\" scenarios --bin \"$bin\" --out \"$out/$spec/vcan\""
           "--rate 1000 --delay 1 --duration 20 --params $params --spec \"$out/$spec/spec.toml\""
           "-- $scenarios || exit 1;")
done
export IMPTRACK_VM_MEM=${IMPTRACK_VM_MEM:-1536}
start=$(date +%s)
"$root/sil/bus/with-vcan" --rw "$out" --smp 1 --sched throughput --timeout 900 --console-log "$out/vm-console.log" -- \
  /bin/bash -c "${launch[*]}" || exit 1
echo "spec_equivalence: VM boot and runs $(($(date +%s) - start)) s"
status=0
for s in "${sets[@]}"; do
  read -r spec params scenarios <<< "$s"
  # shellcheck disable=SC2086  # the scenario names are words
  "$bin/sil/inprocess/imptrack-sil-inprocess" --out "$out/$spec/inprocess" --rate 1000 --delay 1 \
    --duration 20 --params "$params" --spec "$out/$spec/spec.toml" $scenarios || exit 1
  for sc in $scenarios; do
    /usr/bin/python3 - "$out/$spec/spec.toml" "$out/$spec/vcan/$sc.plant.json" \
      "$out/$spec/inprocess/$sc.plant.json" <<'PY' || status=1
import json, sys, tomllib
spec = tomllib.load(open(sys.argv[1], "rb"))
limit = spec["synthesis"]["tail_error_limit"]
u_limit = spec.get("target", {}).get("u_limit", 10.0)
for path in sys.argv[2:]:
    j = json.load(open(path))
    unit = j.get("units", {}).get("error", "m")
    e = j["max_abs_error_m_last_10s"] if unit == "m" else j["max_abs_error_last_10s"]
    u = j["peak_abs_voltage_v"]
    print(f"{path}: spec {j['spec']['name']}, max|e| last 10 s = {e:.4g} {unit} "
          f"(limit {limit:g}), peak |u| = {u:.4g} V (limit {u_limit:g})")
    if j["status"] != "ok" or not e <= limit or not u <= u_limit:
        sys.exit(1)
PY
  done
  # shellcheck disable=SC2086
  /usr/bin/python3 "$root/sil/inprocess/compare.py" --steps 20000 "$out/$spec/inprocess" \
    "$out/$spec/vcan" $scenarios || status=1
done
exit $status
