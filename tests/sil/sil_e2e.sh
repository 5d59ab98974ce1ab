#!/usr/bin/env bash
# SIL end-to-end tests (ctest label sil).
# Usage: sil_e2e.sh lockstep_box|lockstep_nonlinear|determinism|realtime OUTDIR
# Runs the SIL launcher (sil/launch/sil-launch scenarios) inside sil/bus/with-vcan and checks the outputs with check_sil.py.
set -uo pipefail
what=$1 out=$2
root=${IMPTRACK_ROOT:?} bin=${IMPTRACK_BIN:?}
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$out"
mkdir -p "$out"
export IMPTRACK_VM_MEM=${IMPTRACK_VM_MEM:-1536}
list() { "$bin/sil/plant/imptrack-plant" --list "$1"; }
# Lockstep on one vCPU with the guest's scheduler letting each process run until it blocks on
# its next frame (with-vcan --sched throughput), as tools/run-sil runs it on a busy host (plant
# and firmware take turns; with two vCPUs every wake-up crosses vCPUs, which under TCG costs
# more than it gains on a loaded host); real time keeps two vCPUs and the kernel's scheduler.
vm_args=(--smp 1 --sched throughput)
[[ $what == realtime ]] && vm_args=(--smp 2)
run() {  # run DIR ARGS... -- SCENARIOS...
  local dir=$1; shift
  mkdir -p "$dir"
  "$root/sil/bus/with-vcan" --rw "$out" "${vm_args[@]}" --timeout 2200 --console-log "$out/vm-console.log" -- \
    "$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$dir" "$@"
}
case "$what" in
  lockstep_box)
    mapfile -t sc < <(list nominal,vertices)
    run "$out/run" --rate 1000 --delay 1 --duration 60 -- "${sc[@]}"
    status=$?
    /usr/bin/python3 "$here/check_sil.py" box "$out/run" || status=1
    ;;
  lockstep_nonlinear)
    # A representative set on the nonlinear plant over the real vcan (the in-process sweeps run
    # the full box; sil_inprocess_equivalence_nonlinear compares these runs with them).
    mapfile -t sc < <(list nominal,v2)
    run "$out/run" --rate 1000 --delay 1 --duration 60 --plant nonlinear -- "${sc[@]}"
    status=$?
    /usr/bin/python3 "$here/check_sil.py" box-nonlinear "$out/run" || status=1
    ;;
  determinism)
    # Lockstep runs of the same scenario must give byte-identical signals CSVs and the same
    # frames: twice in one boot, and once more in a boot whose guest runs the kernel's own
    # scheduler (--sched latency), so that the scheduler the lockstep runs use is shown not to
    # change the outputs.
    cat > "$out/twice.sh" <<EOS
#!/usr/bin/env bash
set -u
"$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/a" --duration 10 -- nominal || exit 1
"$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/b" --duration 10 -- nominal || exit 1
EOS
    chmod +x "$out/twice.sh"
    "$root/sil/bus/with-vcan" --rw "$out" "${vm_args[@]}" --timeout 1200 --console-log "$out/vm-console.log" -- "$out/twice.sh"
    status=$?
    "$root/sil/bus/with-vcan" --rw "$out" --smp 1 --sched latency --timeout 1200 --console-log "$out/vm-console-latency.log" -- \
      "$root/sil/launch/sil-launch" scenarios --bin "$bin" --out "$out/c" --duration 10 -- nominal || status=1
    /usr/bin/python3 "$here/check_sil.py" same "$out/a/nominal.csv" "$out/b/nominal.csv" || status=1
    /usr/bin/python3 "$here/check_sil.py" same "$out/a/nominal.csv" "$out/c/nominal.csv" || status=1
    /usr/bin/python3 "$here/check_sil.py" same-frames "$out/a/candump.log" "$out/c/candump.log" || status=1
    ;;
  realtime)
    run "$out/run" --realtime --rate 1000 --duration 5 -- nominal
    status=$?  # the tracking requirement is for lockstep; here the frames' timing is checked
    /usr/bin/python3 "$here/check_sil.py" realtime "$out/run" 1000 || status=1
    ;;
  *) echo "sil_e2e.sh: unknown test '$what'" >&2; exit 2 ;;
esac
exit $status
