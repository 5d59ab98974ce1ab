#!/usr/bin/env bash
# Observer designs (correction channel x bandwidth) in the SIL with realistic sensors: for each
# CHANNEL:BANDWIDTH_HZ, write the observer set's estimator header for that design (imptrack-design
# analyze on tools/design/specs/hydraulic_observer.toml with its two [sensors] keys replaced), rebuild
# imptrack-sil-inprocess, and run the observer set (double, delay 1, 60 s) at nominal and
# v0..v7 on the linear and the nonlinear plant, with exact sensors and with the realistic ones of
# tests/sil/test_sil_sensor_set (1 um position resolution + 0.5 um rms, P_L offset 0.2 MPa +
# 20 kPa rms, seed 11). Prints per design the observer loop's margin and minimum rates and the
# worst tail error (and how many of 9 points meet 20 um) per plant and sensor model. At exit the
# shipped header is written back by the tool from the unchanged spec.
# Usage (from the checkout, host preset built): tools/design/results/observer_sweep.sh x_p:5 P_L:20 ...
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 CHANNEL:BANDWIDTH_HZ ..." >&2; exit 2; }
root=$(git rev-parse --show-toplevel)
cd "$root"
tool=build/host/tools/design/imptrack-design
sil=build/host/sil/inprocess/imptrack-sil-inprocess
spec=tools/design/specs/hydraulic_observer.toml
header=firmware/include/imptrack/params/hydraulic_observer_1khz_estimator.hpp
gains=$(sed -n 's/^inline constexpr double kGains\[[0-9]*\] = {\(.*\)};$/\1/p' \
  firmware/include/imptrack/params/hydraulic_1khz.hpp | tr -d ' ')
tmp=$(mktemp -d)
restore() {
  "$tool" analyze --spec "$spec" --gains="$gains" --rate 1000 --delay 1 --no-min-rate \
    --no-min-spool --estimator-header "$header" > /dev/null
  rm -rf "$tmp"
}
trap restore EXIT
real=(--position-resolution 1e-6 --noise-position 0.5e-6 --pressure-offset 2e5
      --noise-pressure 2e4 --noise-seed 11)
for d in "$@"; do
  ch=${d%%:*} bw=${d#*:}
  { sed '/^observer_bandwidth_hz =/d; /^observer_channel =/d' "$spec"
    printf 'observer_bandwidth_hz = %s\nobserver_channel = "%s"\n' "$bw" "$ch"; } > "$tmp/s.toml"
  "$tool" analyze --spec "$tmp/s.toml" --gains="$gains" --rate 1000 --delay 1 --no-min-spool \
    --estimator-header "$header" > "$tmp/analyze.txt"
  cmake --build --preset host -j2 --target imptrack-sil-inprocess > "$tmp/build.log" ||
    { cat "$tmp/build.log"; exit 1; }
  echo "== $ch $bw Hz"
  grep -A3 "reduced-order observer:" "$tmp/analyze.txt" | sed -n '3,4p'
  for plant in linear nonlinear; do
    for sensors in exact realistic; do
      opts=(); [ "$sensors" = realistic ] && opts=("${real[@]}")
      "$sil" --out "$tmp/run" --params hydraulic_observer_1khz --delay 1 --plant "$plant" \
        --no-log --no-csv "${opts[@]}" nominal v0 v1 v2 v3 v4 v5 v6 v7 2>&1 |
        awk -v k="$plant $sensors" '/max\|e\|/ { split($0, a, "= "); split(a[2], b, " ");
          e = b[1] + 0; if (e > w) { w = e; wq = $2 } if (e <= 20e-6) m++ }
          / FAILED / { f++ }
          END { printf "  %-20s worst %.3e m (%s), 20 um met at %d of 9%s\n", k, w, wq, m,
                f ? ", " f " runs FAILED" : "" }'
    done
  done
done
