#!/usr/bin/env bash
# tools/run-sil --spec records the run's firmware parameter set and the spec (name, the file
# given, the sha256 of the copy the programs read) in the run-level summary.json (ctest
# sil_run_spec_summary; in process, no VM): the two-tone spec, nominal, 12 s.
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
      and s.get("spec", {}).get("name") == "hydraulic_two_tone"
      and s["spec"].get("file") == sys.argv[2] and s["spec"].get("sha256") == want)
sys.exit(0 if ok else 1)
PY
