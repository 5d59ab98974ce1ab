#!/bin/sh
# The guest scheduler's share of the VM lockstep speed, measured inside one boot (so boot-to-boot
# spread does not enter the ratio): a lockstep run of imptrack-plant against imptrack-fw-sil with
# candump recording, alternately with the guest kernel's wake-up preemption on (its default) and
# off (NO_WAKEUP_PREEMPTION, what with-vcan --sched throughput sets at boot).
#
#   sil/bus/with-vcan --backend vm -- tools/bench/vm_sched_ab.sh BUILD [DURATION_S] [REPS]
#
# Runs in the VM (it writes the guest's /sys/kernel/debug/sched/features; refuses to run on a
# host kernel, whose scheduler it must not change). Prints per run: the setting, steps/s (plant
# steps / the plant's wall time, start-up included), the data frames candump logged (STATUS
# aside) and the signals CSV's sha256 prefix, which must be the same in every run.
set -u
bin=${1:?usage: vm_sched_ab.sh BUILD [DURATION_S] [REPS]}
dur=${2:-8} reps=${3:-3}
[ "${IMPTRACK_BUS_BACKEND:-}" = vm ] || { echo "vm_sched_ab.sh: runs inside with-vcan's VM only" >&2; exit 2; }
feat=/sys/kernel/debug/sched/features
[ -w $feat ] || mount -t debugfs debugfs /sys/kernel/debug 2> /dev/null
[ -w $feat ] || { echo "vm_sched_ab.sh: $feat not writable" >&2; exit 2; }
tmp=$(mktemp -d)
run() { # label feature
  echo "$2" > $feat
  rm -rf "$tmp/r"; mkdir -p "$tmp/r"
  candump -L -r 16777216 "${IMPTRACK_BUS:-vcan0}" > "$tmp/r/cd.log" & cd=$!
  sleep 0.5
  "$bin/sil/fw-sil/imptrack-fw-sil" --bus "${IMPTRACK_BUS:-vcan0}" --arith double --idle-timeout 30 \
    2> "$tmp/r/fw.log" & fw=$!
  sleep 0.5
  t0=$(date +%s.%N)
  "$bin/sil/plant/imptrack-plant" --bus "${IMPTRACK_BUS:-vcan0}" --scenario nominal --rate 1000 \
    --duration "$dur" --delay 1 --csv "$tmp/r/n.csv" --summary "$tmp/r/n.json" 2> "$tmp/r/plant.log"
  rc=$?
  t1=$(date +%s.%N)
  kill $fw; wait $fw 2> /dev/null
  sleep 0.5; kill $cd; wait $cd 2> /dev/null
  frames=$(grep -c -v "#6F0#" "$tmp/r/cd.log")
  sps=$(awk -v d="$dur" -v a="$t0" -v b="$t1" 'BEGIN { printf "%.0f", d * 1000 / (b - a) }')
  echo "$1: plant exit $rc, $sps steps/s, frames $frames, csv $(sha256sum "$tmp/r/n.csv" | cut -c1-12)"
}
i=1
while [ $i -le "$reps" ]; do
  run wakeup-preemption WAKEUP_PREEMPTION
  run no-wakeup-preemption NO_WAKEUP_PREEMPTION
  i=$((i + 1))
done
echo WAKEUP_PREEMPTION > $feat
rm -rf "$tmp"
