#!/usr/bin/env bash
# Bad input: clear one-line message naming the field or option, exit status 2, no output files
# (and no hang: every run is bounded by a timeout). One case per class at least.
set -uo pipefail
tool=$1 spec=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
expect() {  # name, expected field text, args...
  local name=$1 field=$2 before=$fail; shift 2
  fail=0
  timeout 60 "$tool" "$@" --json "$tmp/out.json" --header "$tmp/out.hpp" > "$tmp/stdout" 2> "$tmp/stderr"
  local rc=$?
  if [ $rc -ne 2 ]; then echo "FAIL $name: exit $rc, want 2"; fail=1; fi
  if [ "$(wc -l < "$tmp/stderr")" -ne 1 ]; then echo "FAIL $name: stderr is not one line"; fail=1; fi
  if ! grep -Eq -- "$field" "$tmp/stderr"; then echo "FAIL $name: stderr lacks '$field':"; cat "$tmp/stderr"; fail=1; fi
  if [ -e "$tmp/out.json" ] || [ -e "$tmp/out.hpp" ] || compgen -G "$tmp/*.tmp" > /dev/null; then
    echo "FAIL $name: partial output written"; fail=1
  fi
  rm -f "$tmp/out.json" "$tmp/out.hpp" "$tmp"/*.tmp
  [ $fail -eq 0 ] && echo "ok $name: $(head -1 "$tmp/stderr")"
  [ $before -eq 0 ] || fail=1
}
# expect_out NAME FIELD FILE ARGS...: as expect, for cases that name their own output FILE.
expect_out() {
  local name=$1 field=$2 file=$3 before=$fail; shift 3
  fail=0
  timeout 60 "$tool" "$@" > "$tmp/stdout" 2> "$tmp/stderr"
  local rc=$?
  if [ $rc -ne 2 ]; then echo "FAIL $name: exit $rc, want 2"; fail=1; fi
  if ! grep -Eq -- "$field" "$tmp/stderr"; then echo "FAIL $name: stderr lacks '$field':"; cat "$tmp/stderr"; fail=1; fi
  if [ -f "$file" ] || [ -e "$file.tmp" ]; then echo "FAIL $name: output written"; fail=1; fi
  [ $fail -eq 0 ] && echo "ok $name: $(head -1 "$tmp/stderr")"
  [ $before -eq 0 ] || fail=1
}
mk() { sed "$1" "$spec" > "$tmp/$2.toml"; }
mk 's/^max = 895e6/max = 1e6/' inverted;      expect inverted-box "uncertain\[0\].min" synthesize --spec "$tmp/inverted.toml"
mk 's/^min = 1.02/min = nan/' nan;            expect nan "uncertain\[2\].min" synthesize --spec "$tmp/nan.toml"
mk 's/^d = \[0.0, 0.04\]/d = []/' r0;         expect r0 "reference.d" synthesize --spec "$tmp/r0.toml"
mk 's/^b = \["0", "0", "4\*beta\*kf\*kv\/V"\]/b = ["0", "0", "4*beta*kf*kv\/"]/' expr; expect bad-expression "plant.b\[2\]" synthesize --spec "$tmp/expr.toml"
mk 's/^\[plant\]/[plant/' malformed;          expect malformed "malformed TOML" synthesize --spec "$tmp/malformed.toml"
awk '/^\[\[uncertain\]\]/{skip=1} /^\[reference\]/{skip=0} !skip' "$spec" > "$tmp/empty.toml"
expect empty-box "uncertain" synthesize --spec "$tmp/empty.toml"
# Theorem 2: a plant zero at the reference model's pole (c adj(sI - A) b = s, step reference)
printf '%s\n' '[plant]' 'states = ["x1", "x2"]' 'A = [["0", "1"], ["-2*k", "-3"]]' 'b = [0, 1]' 'c = [0, 1]' \
  'd = [0, 1]' '[[uncertain]]' 'name = "k"' 'min = 1' 'max = 2' '[reference]' 'd = [0.0]' > "$tmp/thm2.toml"
expect theorem2 "reference.d" synthesize --spec "$tmp/thm2.toml"
# Reference / disturbance classes given as modes (exit 2, field named)
printf '%s\n' '[plant]' 'states = ["x1", "x2"]' 'A = [["0", "1"], ["-2*k", "-3"]]' 'b = [0, 1]' 'c = [0, 1]' \
  'd = [0, 1]' '[[uncertain]]' 'name = "k"' 'min = 1' 'max = 2' '[reference]' 'modes = [{sine = {omega = 0.2}}]' \
  '[disturbance]' 'modes = ["step"]' > "$tmp/zero-mode.toml"
expect mode-at-plant-zero "disturbance.modes\[0\]'.*mode step.*transmission zero" synthesize --spec "$tmp/zero-mode.toml"
cls=$(dirname "$spec")/hydraulic_step_sine.toml
sed 's/omega = 0.2, amplitude = 0.02/omega = 0.0, amplitude = 0.02/' "$cls" > "$tmp/w0.toml"
expect mode-zero-frequency "reference.modes\[1\].sine.omega.*must be > 0" synthesize --spec "$tmp/w0.toml"
sed 's/^modes = \[{step = {value = 0.01}}, {sine = {omega = 0.2, amplitude = 0.02}}\]/modes = ["step", {sine = {omega = 0.2}}]\nx0 = [0.0, 0.004]/' "$cls" > "$tmp/x0.toml"
expect modes-x0-mismatch "reference.x0.*r = 3 entries" synthesize --spec "$tmp/x0.toml"
sed 's/modes = \[{sine = {omega = 0.2, amplitude = 0.02}}, {sine = {omega = 1.0, amplitude = 0.005}}\]/modes = [{sine = {omega = 0.2}}, {sine = {omega = 0.2}}]/' \
  "$(dirname "$spec")/hydraulic_two_tone.toml" > "$tmp/rep.toml"
expect repeated-sine "reference.modes\[1\].*repeated mode" synthesize --spec "$tmp/rep.toml"
mk 's/"-4\*beta\*ktp\/V"/"0"/' unused; expect unused-parameter "uncertain\[1\].name.*appears nowhere" synthesize --spec "$tmp/unused.toml"
echo '{"plant": {"states": ["x"],' > "$tmp/malformed.json"
expect malformed-json "malformed JSON" synthesize --spec "$tmp/malformed.json"
expect missing-spec "cannot open" synthesize --spec "$tmp/does-not-exist.toml"
expect wrong-gain-count "expected 5" analyze --spec "$spec" --gains=-1,-2,-3
expect nan-gain "not a finite number" analyze --spec "$spec" --gains=-1,-2,nan,-4,-5
expect bad-delay "delay" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --delay 2
expect negative-delay "delay" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --delay -1
expect zero-rate "rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 0
expect nan-rate "rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate nan
# ---- [actuator]: the spool's natural frequency (Hz) and damping, each named with its range
g=--gains=-1,-2,-3,-4,-5
mk 's/^spool_natural_freq_hz = 100.0/spool_natural_freq_hz = 0.0/' spool0;   expect spool-zero-freq "actuator.spool_natural_freq_hz.*\(0, 100000\] Hz" analyze --spec "$tmp/spool0.toml" $g
mk 's/^spool_natural_freq_hz = 100.0/spool_natural_freq_hz = -50.0/' spooln; expect spool-negative-freq "actuator.spool_natural_freq_hz" analyze --spec "$tmp/spooln.toml" $g
mk 's/^spool_natural_freq_hz = 100.0/spool_natural_freq_hz = 1e9/' spoolbig; expect spool-absurd-freq "actuator.spool_natural_freq_hz" synthesize --spec "$tmp/spoolbig.toml"
mk 's/^spool_natural_freq_hz = 100.0/spool_natural_freq_hz = nan/' spoolnan; expect spool-nan-freq "actuator.spool_natural_freq_hz" analyze --spec "$tmp/spoolnan.toml" $g
mk 's/^spool_damping = 0.5/spool_damping = 0.0/' damp0;                      expect spool-zero-damping "actuator.spool_damping.*\(0, 10\]" analyze --spec "$tmp/damp0.toml" $g
mk 's/^spool_damping = 0.5/spool_damping = 50.0/' damp50;                    expect spool-absurd-damping "actuator.spool_damping" synthesize --spec "$tmp/damp50.toml"
mk '/^spool_damping = 0.5/d' dampmiss;                                       expect spool-missing-damping "actuator.spool_damping.*missing" analyze --spec "$tmp/dampmiss.toml" $g
mk '/^spool_natural_freq_hz = 100.0/d' freqmiss;                             expect spool-missing-freq "actuator.spool_natural_freq_hz.*missing" synthesize --spec "$tmp/freqmiss.toml"
mk 's/^spool_damping = 0.5/spool_dampng = 0.5/' damptypo;                   expect spool-unknown-key "actuator.spool_dampng.*did you mean 'spool_damping'" analyze --spec "$tmp/damptypo.toml" $g
mk 's/^spool_damping_max = 0.9/spool_damping_max = 0.4/' dampmax; expect spool-damping-max-below "actuator.spool_damping_max.*\[0.5, 10\]" synthesize --spec "$tmp/dampmax.toml"
# ---- [robustness]: the design box (margin, per-parameter limits and extensions), each named
mk 's/^margin = 1.5/margin = 0.5/' rm05;                 expect robust-margin-below-1 "robustness.margin.*\[1, 10\]" synthesize --spec "$tmp/rm05.toml"
mk 's/^margin = 1.5/margin = 20.0/' rm20;                expect robust-margin-absurd "robustness.margin" analyze --spec "$tmp/rm20.toml" $g
mk 's/^margin = 1.5/margin = "1.5"/' rmstr;              expect robust-margin-string "robustness.margin.*must be a number" synthesize --spec "$tmp/rmstr.toml"
mk 's/^design_min = { beta = 350e6 }/design_min = { betta = 350e6 }/' rmname; expect robust-unknown-param "robustness.design_min.betta.*did you mean 'beta'" synthesize --spec "$tmp/rmname.toml"
mk 's/^design_min = { beta = 350e6 }/design_min = { beta = 600e6 }/' rmin;   expect robust-design-min-inside "robustness.design_min.beta.*\[0, 5.5e\+08\]" synthesize --spec "$tmp/rmin.toml"
mk 's/^design_min = { beta = 350e6 }/design_min = { beta = -1e6 }/' rmneg;   expect robust-design-min-below-physical "robustness.design_min.beta" analyze --spec "$tmp/rmneg.toml" $g
mk 's/^physical_min = { beta = 0.0, ktp = 0.0, kf = 0.0 }/physical_min = { beta = 0.0, ktp = 1e-11, kf = 0.0 }/' rmphys; expect robust-physical-min-inside-box "robustness.physical_min.ktp.*<= the box's min" synthesize --spec "$tmp/rmphys.toml"
mk 's/^design_min = { beta = 350e6 }/design_min = { beta = 350e6 }\ndesign_max = { kf = 1.0 }/' rmmax; expect robust-design-max-inside "robustness.design_max.kf" synthesize --spec "$tmp/rmmax.toml"
mk 's/^design_min = { beta = 350e6 }/design_min = 350e6/' rmtab;             expect robust-design-min-not-table "robustness.design_min.*must be a table" synthesize --spec "$tmp/rmtab.toml"
mk 's/^margin = 1.5/marign = 1.5/' rmkey;                expect robust-unknown-key "robustness.marign.*did you mean 'margin'" synthesize --spec "$tmp/rmkey.toml"
# ---- expression parser: bounded recursion, exponent and degree
deep=$(printf '(%.0s' $(seq 5000))beta$(printf ')%.0s' $(seq 5000))
mk "s|\"-4\*beta\*Ap/V\"|\"$deep\"|" deep;     expect deep-parentheses "plant.A\[2\]\[1\].*parentheses nested deeper than 64" synthesize --spec "$tmp/deep.toml"
mk 's|"4\*beta\*kf\*kv/V"|"beta^99999999999999999999"|' bigexp; expect huge-exponent "plant.b\[2\].*exponent above 16" synthesize --spec "$tmp/bigexp.toml"
mk 's|"4\*beta\*kf\*kv/V"|"(beta*kf)^4*ktp"|' degree; expect degree "plant.b\[2\].*degree above 8" synthesize --spec "$tmp/degree.toml"
mk 's|"4\*beta\*kf\*kv/V"|"1e200*1e200*kf"|' overflow; expect overflow "plant.b\[2\].*overflows" synthesize --spec "$tmp/overflow.toml"
mk 's|"4\*beta\*kf\*kv/V"|"4*beta*kff*kv/V"|' unknown-name; expect unknown-name "unknown name 'kff' \(did you mean 'kf'\?\)" synthesize --spec "$tmp/unknown-name.toml"
# 5001 unary minus signs in a row: read in a loop, no stack used; -(-b/m) 5001 times is -b/m, so
# the spec is the shipped one and `paper` prints exactly what it prints for it
minus=$(printf -- '-%.0s' $(seq 5001))
mk "s|\"-b/m\"|\"${minus}b/m\"|" minus
if timeout 60 "$tool" paper --spec "$tmp/minus.toml" > "$tmp/minus.out" 2> "$tmp/stderr" \
   && timeout 60 "$tool" paper --spec "$spec" > "$tmp/plain.out" 2>/dev/null && cmp -s "$tmp/minus.out" "$tmp/plain.out"; then
  echo "ok unary-minus-chain: 5001 signs, same output as the shipped spec"
else
  echo "FAIL unary-minus-chain"; cat "$tmp/stderr"; fail=1
fi

# ---- unknown keys (every table), with "did you mean"; wrong types of tables
mk 's/^u_limit = 10.0/u_limt = 2.0/' u_limt;  expect misspelt-key "target.u_limt': unknown key \(did you mean 'u_limit'\?\)" synthesize --spec "$tmp/u_limt.toml"
mk 's/^\[synthesis\]/[synthesys]/' table;     expect misspelt-table "'synthesys': unknown key \(did you mean 'synthesis'\?\)" synthesize --spec "$tmp/table.toml"
mk 's/^nominal = 689e6/nomnal = 689e6/' unc;  expect misspelt-uncertain "uncertain\[0\].nomnal': unknown key \(did you mean 'nominal'\?\)" synthesize --spec "$tmp/unc.toml"
mk 's/^states = /stats = /' plantkey;         expect misspelt-plant "plant.stats': unknown key \(did you mean 'states'\?\)" synthesize --spec "$tmp/plantkey.toml"
mk 's/^x0 = \[0.0, 200.0\]/xo = [0.0, 200.0]/' dist; expect misspelt-disturbance "disturbance.xo': unknown key \(did you mean 'x0'\?\)" synthesize --spec "$tmp/dist.toml"
mk 's/^output_range = 0.2/output_rnge = 0.2/' fp; expect misspelt-fixed-point "fixed_point.output_rnge': unknown key" synthesize --spec "$tmp/fp.toml"
mk 's/^eps = \[/esp = [/' paper;               expect misspelt-paper "paper.esp': unknown key \(did you mean 'eps'\?\)" synthesize --spec "$tmp/paper.toml"
mk 's/^x0 = \[0.0, 0.004\]/x00 = [0.0, 0.004]/' ref; expect misspelt-reference "reference.x00': unknown key \(did you mean 'x0'\?\)" synthesize --spec "$tmp/ref.toml"
mk 's/^rate_hz = 1000.0/zzz = 1/' unrelated;   expect unknown-key-no-near-miss "target.zzz': unknown key; allowed in 'target': rate_hz, delay_samples, u_limit" synthesize --spec "$tmp/unrelated.toml"
# an empty key (top level, in a table) or one with control characters is named printably, never
# as an empty field
{ echo '"" = 1'; cat "$spec"; } > "$tmp/empty-key.toml"
expect empty-key "spec field '\"\"': unknown key" synthesize --spec "$tmp/empty-key.toml"
mk 's/^rate_hz = 1000.0/rate_hz = 1000.0\n"" = 1/' empty-key-target
expect empty-key-in-table "spec field 'target.\"\"': unknown key" synthesize --spec "$tmp/empty-key-target.toml"
mk 's/^rate_hz = 1000.0/rate_hz = 1000.0\n"a\\nb" = 1/' newline-key
expect newline-key "spec field 'target.a\?b': unknown key" synthesize --spec "$tmp/newline-key.toml"
# units: a string of 1-16 characters from letters, digits and / ^ * . _ % -
mk 's/^output_unit = "m" .*/output_unit = 5/' unit-type
expect unit-type "spec field 'plant.output_unit': must be a string" synthesize --spec "$tmp/unit-type.toml"
mk 's/^output_unit = "m" .*/output_unit = ""/' unit-empty
expect unit-empty "spec field 'plant.output_unit': must be 1 to 16 characters" synthesize --spec "$tmp/unit-empty.toml"
mk 's/^input_unit = "V" .*/input_unit = "V\\nx"/' unit-newline
expect unit-newline "spec field 'plant.input_unit': 'V\?x': a unit is letters" synthesize --spec "$tmp/unit-newline.toml"
{ echo 'target = 5'; grep -v '^\[target\]\|^rate_hz\|^delay_samples\|^u_limit' "$spec"; } > "$tmp/target-type.toml"
expect table-type "'target': must be a table" synthesize --spec "$tmp/target-type.toml"
mk 's/^name = "hydraulic"/name = "my plant"/' name; expect name-not-identifier "field 'name'" synthesize --spec "$tmp/name.toml"

# ---- the spec file itself: a directory, empty, a JSON spec with an unknown key
expect spec-directory "'$tmp' is a directory, not a spec file" synthesize --spec "$tmp"
: > "$tmp/empty-file.toml"
expect spec-empty "is empty" synthesize --spec "$tmp/empty-file.toml"
mk 's/^name = "hydraulic"/name = "hydraulic" # \xc3\xa9/' non-ascii; expect non-ascii "non-ASCII character at line 5, column 22" synthesize --spec "$tmp/non-ascii.toml"
/usr/bin/python3 -c 'import json, sys, toml; d = toml.load(sys.argv[1]); d["target"]["u_limt"] = 2.0; json.dump(d, open(sys.argv[2], "w"))' \
  "$spec" "$tmp/typo.json" 2>/dev/null && expect json-misspelt-key "target.u_limt': unknown key" synthesize --spec "$tmp/typo.json"

# ---- sample rates: a documented range, a hang (1e-305) and silent nonsense (1e-30) before
mk 's/^rate_hz = 1000.0/rate_hz = 1e-30/' spec-rate; expect spec-rate "target.rate_hz.*must be a finite rate in" synthesize --spec "$tmp/spec-rate.toml"
expect rate-1e-305 "--rate 1e-305: must be a finite rate in \(0.063662, 1e\+06\] Hz" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 1e-305
expect rate-1e-30 "--rate 1e-30: must be a finite rate in" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 1e-30
expect rate-below-nyquist "lower end: the reference model's Nyquist rate, 0.2 rad/s / pi" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 0.06
expect rate-too-high "--rate 2e\+06: must be a finite rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 2e6
expect rate-inf "--rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate inf
expect rate-not-a-number "--rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate abc
expect synthesis-too-long "simulates synthesis.duration_s = 60 s at 100000 Hz" synthesize --spec "$spec" --rate 1e5
expect margin-below-nyquist "rate / synthesis.rate_margin" synthesize --spec "$spec" --rate 0.08

# ---- usage: unknown subcommand, none, unknown option; CLI11's own codes are mapped to 2
expect unknown-subcommand "unknown subcommand 'frobnicate' \(valid: paper, analyze, synthesize" frobnicate
expect unknown-option "--frobnicate" analyze --gains=-1,-2,-3,-4,-5 --frobnicate
timeout 10 "$tool" > /dev/null 2> "$tmp/stderr"; rc=$?
if [ $rc -ne 2 ] || ! grep -q "a subcommand is required (paper, analyze, synthesize)" "$tmp/stderr"; then
  echo "FAIL no-subcommand: exit $rc"; cat "$tmp/stderr"; fail=1
else
  echo "ok no-subcommand: $(head -1 "$tmp/stderr")"
fi
for h in "" analyze; do
  timeout 10 "$tool" $h --help > "$tmp/help" 2>&1; rc=$?
  if [ $rc -ne 0 ] || ! grep -q "Exit status: 0 ok; 1 run failed" "$tmp/help"; then
    echo "FAIL help '$h': exit $rc, no exit-code contract"; fail=1
  else
    echo "ok help '$h': states the exit-code contract"
  fi
done

# ---- [sensors]: measured states named, observability over the box
sensors() { { cat "$spec"; printf '\n[sensors]\n'; printf '%s\n' "$@"; } > "$tmp/sensors.toml"; }
sensors 'measured = ["x_p", "v"]';      expect sensors-unknown "sensors.measured\[1\]'.*unknown state 'v'" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = []';                expect sensors-empty "sensors.measured'.*empty" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["x_p", "x_p"]';    expect sensors-duplicate "sensors.measured\[1\]'.*duplicate state 'x_p'" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = "x_p"';             expect sensors-not-array "sensors.measured'.*array" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["P_L"]';           expect sensors-unobservable "sensors.measured'.*not observable from the measured states \[P_L\] at q = \(beta=" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["x_p"]' 'observer_bandwidth_hz = 500'; expect sensors-bandwidth-nyquist "sensors.observer_bandwidth_hz'.*Nyquist" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["x_p"]' 'difference_cutoff_hz = 0'; expect sensors-cutoff "sensors.difference_cutoff_hz'.*must be > 0" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["x_p", "P_L"]' 'observer_channel = "v_p"'; expect sensors-channel-unmeasured "sensors.observer_channel'.*'v_p' is not a measured state \(one of: x_p, P_L\)" synthesize --spec "$tmp/sensors.toml"
sensors 'measured = ["x_p", "P_L"]' 'observer_channel = 1'; expect sensors-channel-not-string "sensors.observer_channel'.*must be a measured state's name" synthesize --spec "$tmp/sensors.toml"
# unobservable only at some q of the box (p = 0, a vertex; observable at the nominal p = 0.5): that q is named
printf '%s\n' '[plant]' 'states = ["x1", "x2"]' 'A = [["0", "p"], ["0", "-1"]]' 'b = [1, 1]' 'c = [1, 0]' \
  'd = [0, 1]' '[[uncertain]]' 'name = "p"' 'min = 0' 'nominal = 0.5' 'max = 1' '[reference]' 'd = [0.0]' \
  '[sensors]' 'measured = ["x1"]' > "$tmp/unobs.toml"
expect sensors-unobservable-at-q "sensors.measured'.*not observable .* at q = \(p=0\)" synthesize --spec "$tmp/unobs.toml"

# ---- outputs: a file that cannot be created is found before the computation, nothing written
expect_out output-unwritable "--json: cannot create '/proc/imptrack-x.json.tmp'" /proc/imptrack-x.json \
  analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --json /proc/imptrack-x.json
mkdir -p "$tmp/adir"
expect_out output-directory "--header: '$tmp/adir' is a directory" "$tmp/adir/x" \
  analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --header "$tmp/adir"
expect_out output-same-file "--json and --header name the same file" "$tmp/same" \
  analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --json "$tmp/same" --header "$tmp/same"
# an output directory that does not exist: refused before any computation, nothing written
"$tool" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --json "$tmp/out.json" --header "$tmp/no-such-dir/out.hpp" \
  > "$tmp/stdout" 2> "$tmp/stderr"
rc=$?
if [ $rc -ne 2 ] || ! grep -q -- "--header" "$tmp/stderr" || [ -e "$tmp/out.json" ]; then
  echo "FAIL missing-output-dir: exit $rc"; cat "$tmp/stderr"; fail=1
else
  echo "ok missing-output-dir: $(head -1 "$tmp/stderr")"
fi
exit $fail
