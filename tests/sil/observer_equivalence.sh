#!/usr/bin/env bash
# Output feedback over a real kernel vcan against the in-process SIL (ctest
# sil_observer_equivalence): the observer set (the shipped gains, the velocity estimated from
# position and load pressure) on the nonlinear plant, nominal and v5 (its worst vertex), 20 s,
# run as two processes inside sil/bus/with-vcan (the VM where the host kernel has no CAN), then
# in one process; sil/inprocess/compare.py requires byte-identical CSVs and frame-for-frame
# identical logs. The full 60 s matrix over the box runs in process (test_sil_observer).
# Usage: observer_equivalence.sh ROOT BIN OUT
set -uo pipefail
root=$1 bin=$2 out=$3
rm -rf "$out" && mkdir -p "$out/vcan" || exit 1
set_args=(--duration 20 --params hydraulic_observer_1khz --plant nonlinear)
export IMPTRACK_VM_MEM=${IMPTRACK_VM_MEM:-1536}
"$root/sil/bus/with-vcan" --rw "$out" --smp 1 --sched throughput --timeout 900 --console-log "$out/vm-console.log" -- \
  "$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/vcan" --rate 1000 --delay 1 \
  "${set_args[@]}" -- nominal v5 || exit 1
"$bin/sil/inprocess/imptrack-sil-inprocess" --out "$out/inprocess" --rate 1000 --delay 1 \
  "${set_args[@]}" nominal v5 || exit 1
status=0
for sc in nominal v5; do
  /usr/bin/python3 - "$out/vcan/$sc.plant.json" "$out/inprocess/$sc.plant.json" <<'PY' || status=1
import json, sys
for path in sys.argv[1:]:
    j = json.load(open(path))
    e, u = j["max_abs_error_m_last_10s"], j["peak_abs_voltage_v"]
    print(f"{path}: {j['plant_model']} plant, max|e| last 10 s = {e:.4g} m, peak |u| = {u:.4g} V")
    if j["status"] != "ok" or j["plant_model"] != "nonlinear" or not u <= 10.0:
        sys.exit(1)
PY
done
/usr/bin/python3 "$root/sil/inprocess/compare.py" --steps 20000 "$out/inprocess" "$out/vcan" nominal v5 || status=1
exit $status
