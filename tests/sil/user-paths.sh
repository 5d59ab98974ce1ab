#!/usr/bin/env bash
# The paths users take on their own Linux machine, whose kernel has vcan (ctest sil_user_paths):
#   user-paths.sh WITH_VCAN BUILD_DIR OUTDIR
# One with-vcan session (the VM here, a network namespace on a host with CAN) whose kernel has
# CAN, and in it, as a user would run them:
#   1. sil/bus/with-vcan --backend netns  -- sil/launch/sil-launch scenarios ...   (a private namespace)
#   2. sil/bus/with-vcan --backend native -- sil/launch/sil-launch scenarios ...   (creates and removes a vcan)
#   3. with-vcan --bus IFACE on an interface that is missing, down or not CAN: 125, named
#   4. the README's vcan0 workflow: ip link add dev vcan0 type vcan && ip link set vcan0 up;
#      tools/run-sil --bus vcan0; watched meanwhile by `candump -L -r 16777216 vcan0` and by
#      `candump -L -r 16777216 vcan0 | imptrack-timing - --live` ended with Ctrl-C (SIGINT to
#      the pipeline)
# The with-vcan runs are short lockstep scenarios (IMPTRACK_USER_PATHS_DURATION s of plant time,
# default 3; run-sil's is 11 s, see rs_dur) checked by tests/sil/check_short_sil.py (tests/sil/check_sil.py's box checks:
# every step answered, every frame in the candump log, |u| <= 10 V; |e| <= 20 um after the
# first second) plus the outputs written.
set -uo pipefail
wv=$1 bin=$2 out=$3
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
dur=${IMPTRACK_USER_PATHS_DURATION:-3}
# tools/run-sil's verdict is over the plant's last 10 s: 11 s keeps the start-up transient (about
# 1e-4 m in the first milliseconds) out of it.
rs_dur=11

if [[ ${1:-} != --inside ]]; then
  rm -rf "$out"; mkdir -p "$out"
  t0=$(date +%s)
  # The outer session names its own interface so that vcan0 is created by the workflow below.
  "$wv" --ifaces vcanhost0 --rw "$out" --smp 2 --timeout 900 --console-log "$out/vm-console.log" -- \
    "$0" --inside "$wv" "$bin" "$out" "$root"
  rc=$?
  echo "user paths: status $rc, $(( $(date +%s) - t0 )) s including the bus session's start"
  exit $rc
fi

# ------------------------------------------------------------------------- inside the session
shift
wv=$1 bin=$2 out=$3 root=$4
check=(/usr/bin/python3 "$root/tests/sil/check_short_sil.py")
fails=0
pass() { echo "ok   $*"; }
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
expect_rc() { if [[ $1 == "$2" ]]; then pass "$3 (exit $2)"; else fail "$3: exit $2, want $1"; fi; }
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
echo "session backend ${IMPTRACK_BUS_BACKEND:-?}, kernel $(uname -r)"

# Outputs of one launcher output directory beyond check_sil.py: the signals CSV has a row per step.
check_outputs() { # dir name
  local d=$1 n=$2 steps rows
  steps=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['steps'])" "$d/$n.plant.json" 2> /dev/null)
  rows=$(($(wc -l < "$d/$n.csv" 2> /dev/null || echo 1) - 1))
  if [[ -n $steps && $steps -gt 0 && $rows -ge $steps && -s $d/$n.fw.json ]]; then
    pass "$d: $steps steps, $rows CSV rows, firmware stats written"
  else fail "$d: outputs missing (steps '$steps', CSV rows $rows)"; fi
}

# 1. netns backend.
t=$(now)
"$wv" --backend netns --timeout 300 -- "$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/netns" --duration "$dur" -- nominal \
  2> "$out/netns.stderr"
expect_rc 0 $? "with-vcan --backend netns: lockstep SIL, $dur s of plant time ($(secs "$t") s)"
grep -q 'backend netns' "$out/netns.stderr" && [[ $(cat "$out/netns/backend" 2> /dev/null) == netns ]] \
  && pass "netns backend used" || fail "netns backend: $(cat "$out/netns.stderr")"
"${check[@]}" "$out/netns" || fail "netns SIL run checks"
check_outputs "$out/netns" nominal

# 2. native backend: creates the missing interface, removes it afterwards.
t=$(now)
"$wv" --backend native --ifaces wvnative0 --timeout 300 -- "$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/native" \
  --duration "$dur" -- nominal 2> "$out/native.stderr"
expect_rc 0 $? "with-vcan --backend native: lockstep SIL on a created wvnative0 ($(secs "$t") s)"
grep -q 'backend native.*created wvnative0' "$out/native.stderr" && [[ $(cat "$out/native/backend" 2> /dev/null) == native ]] \
  && pass "native backend created wvnative0" || fail "native backend: $(cat "$out/native.stderr")"
ip link show wvnative0 > /dev/null 2>&1 && fail "native backend left wvnative0 behind" || pass "wvnative0 removed on exit"
"${check[@]}" "$out/native" || fail "native SIL run checks"
check_outputs "$out/native" nominal

# 3. --bus on an interface that is missing, down or not CAN.
ip link add dev wvdown0 type vcan
"$wv" --bus wvmissing0 -- true 2> "$out/bus-missing.err"; expect_rc 125 $? "--bus on a missing interface"
grep -q "wvmissing0.*does not exist" "$out/bus-missing.err" && pass "named: $(cat "$out/bus-missing.err")" || fail "$(cat "$out/bus-missing.err")"
"$wv" --bus wvdown0 -- true 2> "$out/bus-down.err"; expect_rc 125 $? "--bus on an interface that is down"
grep -q "wvdown0.*is down" "$out/bus-down.err" && pass "named: $(cat "$out/bus-down.err")" || fail "$(cat "$out/bus-down.err")"
"$wv" --bus lo -- true 2> "$out/bus-lo.err"; expect_rc 125 $? "--bus on a non-CAN interface"
grep -q "'lo' is not a CAN interface" "$out/bus-lo.err" && pass "named: $(cat "$out/bus-lo.err")" || fail "$(cat "$out/bus-lo.err")"
ip link del dev wvdown0

# 4. The README's workflow on the user's own vcan0.
timing=$bin/tools/timing/imptrack-timing
dbc=$root/firmware/protocol/imptrack.dbc
ip link add dev vcan0 type vcan && ip link set vcan0 up
expect_rc 0 $? "ip link add dev vcan0 type vcan && ip link set vcan0 up"
w=$out/watch; mkdir -p "$w"
# -r 16777216 as the README says: with the kernel's default socket buffer (a few hundred CAN
# frames) a candump that is not scheduled for a moment loses frames; in the TCG guest on a loaded
# machine both watchers lost about 100 of 33139 that way, while run-sil's own candump (-r) lost none.
# "Other terminals": each in its own process group, as a shell job is, so that Ctrl-C can be
# delivered to the whole pipeline (candump and imptrack-timing) the way a terminal does.
# The other terminal's log goes to a local file: on the VM's 9p export candump falls behind and
# the kernel drops frames from its socket (4782 of 9048 kept in one run).
localdump=$(mktemp "${TMPDIR:-/tmp}/user-paths-candump.XXXXXX")
setsid candump -L -r 16777216 vcan0 > "$localdump" 2> "$w/candump.err" &
dump_pid=$!
setsid bash -c 'candump -L -r 16777216 vcan0 | "$0" - --live 0.5 --dbc "$1" --bitrate 1M --json "$2/live.json" > "$2/live.txt" 2> "$2/live.err"' \
  "$timing" "$dbc" "$w" &
live_pid=$!
# Both watchers' sockets bound (the kernel's receive lists on vcan0, see sil/launch/candump.py);
# the frame counts below prove nothing was missed.
"$root/sil/launch/sil-launch" candump-ready --iface vcan0 --count 2 --timeout 30 \
  || fail "the watchers' candumps did not bind to vcan0"
t=$(now)
"$root/tools/run-sil" --bus vcan0 --scenario nominal --duration "$rs_dur" --no-plots --out "$out/runsil" > "$out/runsil.stdout" 2> "$out/runsil.stderr"
expect_rc 0 $? "tools/run-sil --bus vcan0 --scenario nominal --duration $rs_dur --no-plots ($(secs "$t") s)"
grep -q 'backend native' "$out/runsil.stderr" && pass "run-sil --bus took the native backend" || fail "run-sil backend: $(grep with-vcan "$out/runsil.stderr")"
sleep 1.5  # at least two idle summaries after the last frame
kill -INT -- -"$dump_pid" -"$live_pid" 2> /dev/null  # Ctrl-C in both terminals
wait "$live_pid"; live_rc=$?
wait "$dump_pid"
mv "$localdump" "$w/candump.log"
expect_rc 0 "$live_rc" "candump -L -r 16777216 vcan0 | imptrack-timing - --live 0.5, ended by Ctrl-C"
"${check[@]}" "$out/runsil" || fail "run-sil SIL run checks"
check_outputs "$out/runsil" nominal
[[ -s $out/runsil/summary.json && -s $out/runsil/timing.json ]] && pass "run-sil wrote summary.json and timing.json" \
  || fail "run-sil outputs: $(ls "$out/runsil")"
grep -q 'frames' "$w/live.txt" && pass "final report printed: $(head -1 "$w/live.txt")" || fail "no final report: $(cat "$w/live.txt" "$w/live.err")"
echo "---- live summaries (stderr), those where the frame count moved, and the last:"
awk '/: live / { n = $5; if (n != last) print "  | " $0; last = n; final = $0; c++ } END { print "  | " final; print "  (" c " summaries)" }' "$w/live.err"
/usr/bin/python3 - "$w" "$out/runsil" <<'EOF' || fail "live report against the recorded frames"
import json, re, sys
w, run = sys.argv[1], sys.argv[2]
bad = []
live = json.load(open(f"{w}/live.json"))
offline = json.load(open(f"{run}/timing.json"))  # run-sil's own analysis of its candump.log
steps = json.load(open(f"{run}/nominal.plant.json"))["steps"]
watched = sum(1 for l in open(f"{w}/candump.log") if "#" in l)
summ = [l for l in open(f"{w}/live.err") if l.startswith("imptrack-timing: live ")]
counts = [int(re.search(r": (\d+) frames", l).group(1)) for l in summ]
final = live["frames"]
during = sorted(set(c for c in counts if 0 < c < final))
print(f"     {len(summ)} summaries; frame counts while frames flowed: {during}; final {final}")
if len(during) < 2:
    bad.append(f"fewer than two summaries while frames came in: {counts}")
if counts != sorted(counts) or (counts and counts[-1] != final):
    bad.append(f"summary frame counts {counts} not rising to the final {final}")
for k in ("frames", "lost", "duplicates", "out_of_order", "malformed_lines"):
    if live[k] != offline[k]:
        bad.append(f"{k}: live {live[k]}, offline on run-sil's candump.log {offline[k]}")
for i, j in offline["ids"].items():
    if live["ids"].get(i, {}).get("count") != j["count"]:
        bad.append(f"{i}: live {live['ids'].get(i, {}).get('count')} frames, offline {j['count']}")
if live["latency_us"]["count"] != steps or offline["latency_us"]["count"] != steps:
    bad.append(f"latency pairs live {live['latency_us']['count']} offline {offline['latency_us']['count']}, steps {steps}")
if live["ids"].get("0x101", {}).get("count") != steps:
    bad.append(f"SENSOR frames {live['ids'].get('0x101', {}).get('count')} for {steps} steps")
if watched != final:
    bad.append(f"candump -L vcan0 in the other terminal: {watched} frames, live report {final}")
print(f"     live report: {final} frames, SENSOR {live['ids']['0x101']['count']}, COMMAND "
      f"{live['ids']['0x180']['count']}, latency pairs {live['latency_us']['count']}, lost {live['lost']}; "
      f"run-sil's candump.log {offline['frames']}; other terminal's candump {watched}; plant steps {steps}")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
EOF
ip link del dev vcan0

echo "user paths: $fails failure(s)"
((fails == 0))
