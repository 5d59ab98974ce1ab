#!/usr/bin/env bash
# Performance measurement of imptrack-timing (a note, not a timed test): a 1-hour log at 1 kHz
# with 3 frames per cycle, about 10.8 million lines, analysed with /usr/bin/time -v.
#
#   tests/timing/perf_10m.sh [BUILD_DIR] [CYCLES]     (defaults: /work/build-timing, 3600000)
set -euo pipefail
build=${1:-/work/build-timing}
cycles=${2:-3600000}
here=$(cd "$(dirname "$0")" && pwd)
tool="$build/tools/timing/imptrack-timing"
gen="$build/tests/timing/timing_gen_log"
for f in "$tool" "$gen"; do
  [ -x "$f" ] || { echo "missing $f: ninja -C $build imptrack-timing timing_gen_log" >&2; exit 1; }
done
work=$(mktemp -d /tmp/imptrack-timing-perf.XXXXXX)
trap 'rm -rf "$work"' EXIT
log="$work/1h.log"

echo "generating $cycles cycles into $log"
/usr/bin/time -f "generator: %e s, %M KiB peak RSS" "$gen" "$cycles" "$log"
echo "log: $(wc -l < "$log") lines, $(du -h "$log" | cut -f1)"

echo "analysing (table, JSON; no --plot)"
/usr/bin/time -v "$tool" "$log" --dbc "$here/data/imptrack_test.dbc" --budget-us 400 --json "$work/timing.json" \
  >"$work/table.txt" 2>"$work/time.txt"
cat "$work/table.txt"
grep -E "Elapsed \(wall clock\)|Maximum resident set size|User time|System time" "$work/time.txt"
/usr/bin/python3 - "$work/timing.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("frames", r["frames"], "malformed", r["malformed_lines"], "lost", r["lost"],
      "latency p50/p99/max", r["latency_us"]["p50"], r["latency_us"]["p99"], r["latency_us"]["max"])
PY
