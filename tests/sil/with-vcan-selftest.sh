#!/usr/bin/env bash
# Self-test of sil/bus/with-vcan (ctest sil_with_vcan_selftest):
#   with-vcan-selftest.sh WITH_VCAN OUTDIR
# Checks: exit status propagation, IMPTRACK_BUS_* in the environment, --rw at the same path,
# working directory kept, two interfaces, a cansend -> candump exchange, host interfaces
# untouched, --timeout (124; in the VM enforced by the guest, and by the host when the guest is
# unresponsive), a VM that cannot boot (clear error naming the console log, 125, no hang),
# missing binary, missing or non-CAN --bus interface, bad --sched (125); --sched throughput set in
# the VM's guest kernel and a no-op with a note on the host's kernel.
set -uo pipefail
wv=$1 out=$2
rm -rf "$out"; mkdir -p "$out"
fails=0
pass() { echo "ok   $*"; }
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
expect_rc() { # want got what
  if [[ $1 == "$2" ]]; then pass "$3 (exit $2)"; else fail "$3: exit $2, want $1"; fi
}
host_links_before=$(ip -o link show 2>/dev/null | awk -F': ' '{print $2}' | sort)

# 1. The main run: everything a SIL run needs.
cd "$out" || exit 1
t0=$(date +%s%N)
"$wv" --ifaces vcan0,vcan1 --rw "$out" --timeout 120 -- bash -c '
  set -u
  echo "backend=$IMPTRACK_BUS_BACKEND bus=$IMPTRACK_BUS ifaces=$IMPTRACK_BUS_IFACES" > result.txt
  echo "cwd=$PWD" >> result.txt
  ip -o link show vcan0 > /dev/null && ip -o link show vcan1 > /dev/null && echo "links=ok" >> result.txt
  candump -L vcan1 > dump.log &
  pid=$!
  # Ready when candump has recorded a sync frame; done when it has recorded the end marker.
  for i in $(seq 1 200); do cansend vcan1 7F0#00; grep -q "7F0#00" dump.log && break; sleep 0.05; done
  cansend vcan1 123#DEADBEEF; cansend vcan1 12345678#01; cansend vcan1 7FF#
  for i in $(seq 1 200); do cansend vcan1 7F1#EE; grep -q "7F1#EE" dump.log && break; sleep 0.05; done
  kill $pid; wait $pid
  grep -v "7F[01]#" dump.log > dump3.log
  exit 7' 2> "$out/run1.stderr"
rc=$?
t1=$(date +%s%N)
expect_rc 7 "$rc" "exit status of COMMAND propagates"
cat "$out/run1.stderr"
if grep -Eq '^backend=(netns|vm|native) bus=vcan0 ifaces=vcan0,vcan1$' result.txt 2>/dev/null; then
  pass "environment: $(head -1 result.txt)"
else fail "environment: $(cat result.txt 2>/dev/null)"; fi
grep -qx "cwd=$out" result.txt && pass "working directory kept, --rw written back" || fail "cwd/--rw: $(cat result.txt 2>/dev/null)"
grep -qx "links=ok" result.txt && pass "two interfaces up" || fail "vcan0/vcan1 missing"
if [[ $(grep -c 'vcan1' dump3.log 2>/dev/null) == 3 ]] && grep -q '123#DEADBEEF' dump3.log && grep -q '12345678#01' dump3.log && grep -q '7FF#$' dump3.log; then
  pass "cansend -> candump over vcan1: $(tr '\n' ' ' < dump3.log)"
else fail "candump log: $(cat dump.log 2>/dev/null)"; fi
grep -Eq 'with-vcan: backend (netns|vm|native)' "$out/run1.stderr" && pass "backend printed on stderr" || fail "backend not printed"
echo "     run with 2 interfaces + exchange took $(( (t1 - t0) / 1000000 )) ms"
host_links_after=$(ip -o link show 2>/dev/null | awk -F': ' '{print $2}' | sort)
[[ $host_links_before == "$host_links_after" ]] && pass "host interfaces untouched" || fail "host interfaces changed"
backend=$(sed -n 's/^backend=\([a-z]*\).*/\1/p' result.txt)

# 2. --timeout kills a hanging command.
t0=$(date +%s)
"$wv" --quiet --timeout 3 -- sleep 300 2> "$out/run2.stderr"
rc=$?
t1=$(date +%s)
expect_rc 124 "$rc" "--timeout 3 on 'sleep 300' ($((t1 - t0)) s)"
grep -q 'timed out' "$out/run2.stderr" && pass "timeout reported" || fail "timeout not reported: $(cat "$out/run2.stderr")"
# In the VM the guest itself stops COMMAND (a clean power-off, outputs kept); the host's kill of
# QEMU is only the backstop for a guest that no longer responds (case 5).
if [[ $backend == vm ]]; then
  grep -q 'QEMU killed' "$out/run2.stderr" && fail "the guest did not enforce --timeout itself: $(cat "$out/run2.stderr")" \
    || pass "--timeout enforced inside the guest"
fi

# 3. Bad input: missing binary, missing --bus interface, bad option. Fast, no VM.
"$wv" --quiet -- /nonexistent/binary 2> "$out/run3.stderr"; expect_rc 125 $? "missing binary"
"$wv" --bus nosuchcan9 -- true 2> "$out/run4.stderr"; expect_rc 125 $? "missing --bus interface"
grep -q "nosuchcan9" "$out/run4.stderr" && pass "missing interface named in the error" || fail "$(cat "$out/run4.stderr")"
"$wv" --frobnicate -- true 2> /dev/null; expect_rc 125 $? "unknown option"
"$wv" --bus lo -- true 2> "$out/run4b.stderr"; expect_rc 125 $? "--bus on a non-CAN interface"
grep -q "'lo' is not a CAN interface" "$out/run4b.stderr" && pass "non-CAN interface named in the error" || fail "$(cat "$out/run4b.stderr")"
"$wv" --timeout 1e3 -- true 2> /dev/null; expect_rc 125 $? "--timeout 1e3"
"$wv" --sched fast -- true 2> "$out/run4c.stderr"; expect_rc 125 $? "--sched fast"
grep -q "latency or throughput, not 'fast'" "$out/run4c.stderr" && pass "bad --sched value named" || fail "$(cat "$out/run4c.stderr")"

# 3b. --sched throughput: set in the VM's guest kernel; on the host's own kernel (netns,
#     native) it changes nothing and says so.
if [[ $backend == vm ]]; then
  "$wv" --quiet --backend vm --sched throughput -- sh -c 'tr " " "\n" < /sys/kernel/debug/sched/features' > "$out/sched.txt" 2> "$out/run4d.stderr"
  expect_rc 0 $? "--sched throughput in the VM"
  grep -qx NO_WAKEUP_PREEMPTION "$out/sched.txt" && pass "guest scheduler: NO_WAKEUP_PREEMPTION" \
    || fail "guest sched features: $(tr '\n' ' ' < "$out/sched.txt") $(cat "$out/run4d.stderr")"
elif [[ $backend == netns ]]; then
  before=$(cat /sys/kernel/debug/sched/features 2> /dev/null)
  "$wv" --backend netns --sched throughput -- true 2> "$out/run4d.stderr"; expect_rc 0 $? "--sched throughput on netns"
  grep -q "no effect on the netns backend" "$out/run4d.stderr" && pass "--sched throughput: no-effect note on netns" \
    || fail "netns --sched note: $(cat "$out/run4d.stderr")"
  [[ $(cat /sys/kernel/debug/sched/features 2> /dev/null) == "$before" ]] && pass "host scheduler untouched" \
    || fail "host sched features changed"
fi

# 4. Where the kernel has CAN (netns backend): the native backend creates and removes a
#    missing interface, and --bus uses an existing one as is.
if [[ $backend == netns && $(id -u) == 0 ]]; then
  "$wv" --quiet --backend native --ifaces wvtest7 -- sh -c 'ip -o link show wvtest7 > /dev/null && echo "$IMPTRACK_BUS_BACKEND"' > native.txt
  expect_rc 0 $? "native backend creates a missing vcan"
  grep -qx native native.txt && pass "native: IMPTRACK_BUS_BACKEND=native" || fail "native env: $(cat native.txt)"
  ip link show wvtest7 > /dev/null 2>&1 && { fail "native backend left wvtest7 behind"; ip link del wvtest7; } || pass "native backend removed what it created"
  ip link add dev wvtest8 type vcan && ip link set wvtest8 up
  "$wv" --quiet --bus wvtest8 -- sh -c 'echo "$IMPTRACK_BUS $IMPTRACK_BUS_BACKEND"' > bus.txt
  expect_rc 0 $? "--bus on an existing interface"
  grep -qx "wvtest8 native" bus.txt && pass "--bus: interface used as is" || fail "--bus env: $(cat bus.txt)"
  ip link show wvtest8 > /dev/null 2>&1 && pass "--bus left the interface alone" || fail "--bus removed the interface"
  ip link del wvtest8 2> /dev/null
fi

# 5. A VM that cannot boot: clear error naming the console log, no hang.
if [[ ${IMPTRACK_SELFTEST_NO_VM:-0} != 1 ]] && command -v qemu-system-x86_64 > /dev/null; then
  t0=$(date +%s)
  IMPTRACK_VM_BOOT_TIMEOUT=1 "$wv" --backend vm --quiet --console-log "$out/boot-timeout.log" -- true 2> "$out/run5.stderr"
  rc=$?
  t1=$(date +%s)
  expect_rc 125 "$rc" "VM boot timeout of 1 s ($((t1 - t0)) s)"
  grep -q "console log: $out/boot-timeout.log" "$out/run5.stderr" && pass "boot failure points to the console log" \
    || fail "boot failure message: $(cat "$out/run5.stderr")"
  head -c 4096 /dev/urandom > "$out/bogus-vmlinuz"
  t0=$(date +%s)
  IMPTRACK_VM_KERNEL=$out/bogus-vmlinuz IMPTRACK_VM_BOOT_TIMEOUT=30 "$wv" --backend vm --quiet -- true 2> "$out/run6.stderr"
  rc=$?
  t1=$(date +%s)
  expect_rc 125 "$rc" "unbootable kernel ($((t1 - t0)) s)"
  grep -q "console log" "$out/run6.stderr" && pass "unbootable kernel points to the console log" \
    || fail "unbootable kernel message: $(cat "$out/run6.stderr")"
  # A runaway command in a guest that no longer runs user space (as in a frame storm): it stops
  # every other process, the guest's own `timeout` included, and spins. The host must kill the
  # VM --timeout + IMPTRACK_VM_TIMEOUT_GRACE s after the boot.
  t0=$(date +%s)
  IMPTRACK_VM_TIMEOUT_GRACE=5 "$wv" --backend vm --quiet --timeout 3 -- bash -c 'kill -STOP -1; while :; do :; done' \
    2> "$out/run7.stderr"
  rc=$?
  t1=$(date +%s)
  expect_rc 124 "$rc" "--timeout 3 on a guest whose timeout cannot fire ($((t1 - t0)) s incl. boot)"
  grep -q 'guest unresponsive.*QEMU killed' "$out/run7.stderr" && pass "host-side kill reported: $(head -1 "$out/run7.stderr")" \
    || fail "host-side kill message: $(cat "$out/run7.stderr")"
fi

# 6. Where the host has no CAN (vm backend): run this self-test again inside the VM, whose
#    kernel has CAN, so that the netns and native backends are exercised for real too.
if [[ $backend == vm && ${IMPTRACK_SELFTEST_NO_VM:-0} != 1 ]]; then
  echo "---- nested: the same self-test inside the VM (netns and native backends)"
  IMPTRACK_SELFTEST_NO_VM=1 "$wv" --quiet --backend vm --rw "$out" --timeout 300 -- "$0" "$wv" "$out/nested" 2>&1 | sed 's/^/  | /'
  rc=${PIPESTATUS[0]}
  expect_rc 0 "$rc" "nested self-test in the VM"
  grep -q 'backend netns' "$out/nested/run1.stderr" 2> /dev/null && pass "nested run used the netns backend" || fail "nested backend: $(cat "$out/nested/run1.stderr" 2> /dev/null)"
fi

echo "with-vcan self-test: $fails failure(s) (backend $backend)"
((fails == 0))
