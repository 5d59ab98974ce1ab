#!/usr/bin/env bash
# The spec-driven SIL's bad input: each case exits 2 with one line naming the field, before any
# bus is opened or file written. Arguments: BUILD_DIR SOURCE_DIR.
set -uo pipefail
bin=$1 src=$2
plant=$bin/sil/plant/imptrack-plant fw=$bin/sil/fw-sil/imptrack-fw-sil
inproc=$bin/sil/inprocess/imptrack-sil-inprocess
specs=$src/tools/design/specs two=$src/tests/sil/data/two_state.toml
tmp=$(mktemp -d) && trap 'rm -rf "$tmp"' EXIT
fail=0
# expect WORDS -- COMMAND...: exit 2 and stderr containing WORDS.
expect() {
  local want=$1
  shift 2
  "$@" > "$tmp/out" 2> "$tmp/err"
  local rc=$?
  if ((rc != 2)) || ! grep -qF -- "$want" "$tmp/err"; then
    printf 'FAIL (rc %d, want 2 and "%s"): %s\n  stderr: %s\n' "$rc" "$want" "$*" "$(head -c 400 "$tmp/err")"
    fail=1
  else
    printf 'ok: %s -> %s\n' "${*:2}" "$(head -n 1 "$tmp/err")"
  fi
}
ss=$specs/hydraulic_step_sine.toml tt=$specs/hydraulic_two_tone.toml
expect "plant.states" -- "$plant" --spec "$two"
expect "q.beta" -- "$plant" --spec "$ss" --q beta=1e9
expect "unknown parameter 'gamma'" -- "$plant" --spec "$ss" --q gamma=1
expect "not name=value" -- "$plant" --spec "$ss" --q 7e8,0,1.02
expect "--ref-omega does not apply with --spec" -- "$plant" --spec "$ss" --ref-omega 0.5
expect "a spec's plant is linear" -- "$plant" --spec "$ss" --plant nonlinear
expect "plant_model: a spec's plant is linear" -- \
  "$inproc" --out "$tmp/o4" --spec "$ss" --params hydraulic_step_sine_1khz --plant nonlinear nominal
expect "v0..v7" -- "$plant" --spec "$ss" --scenario v8
expect "--list prints the paper's scenarios" -- "$plant" --spec "$ss" --list vertices
expect "--spec '$tmp/none.toml'" -- "$plant" --spec "$tmp/none.toml"
expect "known: hydraulic_1khz, hydraulic_step_sine_1khz, hydraulic_two_tone_1khz" -- "$fw" --params nope
expect "name: the parameters were synthesised for spec 'hydraulic'" -- "$fw" --spec "$tt"
expect "name: the parameters were synthesised for spec 'hydraulic_step_sine'" -- \
  "$fw" --params hydraulic_step_sine_1khz --spec "$tt"
expect "plant.states" -- "$inproc" --out "$tmp/o1" --spec "$two" nominal
expect "q.ktp" -- "$inproc" --out "$tmp/o2" --spec "$ss" --params hydraulic_step_sine_1khz a=ktp=1
expect "params: unknown parameter set 'bogus'" -- "$inproc" --out "$tmp/o3" --params bogus nominal
# The step + sine spec renamed: the name matches the two-tone set, the order r does not.
sed '0,/^name = .*/s//name = "hydraulic_two_tone"/' "$ss" > "$tmp/renamed.toml"
expect "r: the spec's internal model has order 3, the parameters' 4" -- \
  "$fw" --params hydraulic_two_tone_1khz --spec "$tmp/renamed.toml"
[[ ! -e $tmp/o1 && ! -e $tmp/o2 && ! -e $tmp/o3 && ! -e $tmp/o4 ]] || { echo "FAIL: a refused run wrote its --out"; fail=1; }
# The DC motor's set runs its own SENSOR layout: not on the paper's plant, not with a hydraulic
# spec.
expect "params: the set 'dc_motor_1khz' is for the SENSOR layout 'dc_motor'" -- \
  "$inproc" --out "$tmp/o5" --params dc_motor_1khz nominal
expect "name: the parameters were synthesised for spec 'dc_motor'" -- \
  "$fw" --params dc_motor_1khz --spec "$ss"
[[ ! -e $tmp/o5 ]] || { echo "FAIL: a refused run wrote its --out"; fail=1; }
# The listing: one line per set with n, r, rate, delay, the spec's name and the SENSOR layout.
"$fw" --list-params > "$tmp/list" || fail=1
grep -qx 'hydraulic_two_tone_1khz n=3 r=4 rate=1000 delay=1 spec=hydraulic_two_tone layout=hydraulic' "$tmp/list" \
  || { echo "FAIL: --list-params:"; cat "$tmp/list"; fail=1; }
grep -qx 'dc_motor_1khz n=3 r=3 rate=1000 delay=1 spec=dc_motor layout=dc_motor' "$tmp/list" \
  || { echo "FAIL: --list-params:"; cat "$tmp/list"; fail=1; }
# Each set's spec name is the one its generated headers state (its controller header <name>.hpp
# if it has its own, its estimator header if it has the estimator stage).
while read -r name _ _ _ _ spec _ est; do
  hdrs=()
  [[ -e $src/firmware/include/imptrack/params/$name.hpp ]] && hdrs+=("$name.hpp")
  [[ $est == estimator=* ]] && hdrs+=("${est#estimator=}.hpp")
  [[ ${#hdrs[@]} -gt 0 ]] || { echo "FAIL: no generated header for the set $name"; fail=1; }
  for h in "${hdrs[@]}"; do
    grep -q "(spec '${spec#spec=}')" "$src/firmware/include/imptrack/params/$h" \
      || { echo "FAIL: $h does not state spec '${spec#spec=}'"; fail=1; }
  done
done < "$tmp/list"
exit $fail
