#!/usr/bin/env bash
# Bad input: clear message naming the field, exit status 2, no partial output files.
set -uo pipefail
tool=$1 spec=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
expect() {  # name, expected field text, args...
  local name=$1 field=$2; shift 2
  "$tool" "$@" --json "$tmp/out.json" --header "$tmp/out.hpp" > "$tmp/stdout" 2> "$tmp/stderr"
  local rc=$?
  if [ $rc -ne 2 ]; then echo "FAIL $name: exit $rc, want 2"; fail=1; fi
  if ! grep -q -- "$field" "$tmp/stderr"; then echo "FAIL $name: stderr lacks '$field':"; cat "$tmp/stderr"; fail=1; fi
  if [ -e "$tmp/out.json" ] || [ -e "$tmp/out.hpp" ] || compgen -G "$tmp/*.tmp" > /dev/null; then
    echo "FAIL $name: partial output written"; fail=1
  fi
  rm -f "$tmp/out.json" "$tmp/out.hpp" "$tmp"/*.tmp
  echo "ok $name: $(head -1 "$tmp/stderr")"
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
echo '{"plant": {"states": ["x"],' > "$tmp/malformed.json"
expect malformed-json "malformed JSON" synthesize --spec "$tmp/malformed.json"
expect missing-spec "cannot open" synthesize --spec "$tmp/does-not-exist.toml"
expect wrong-gain-count "expected 5" analyze --spec "$spec" --gains=-1,-2,-3
expect nan-gain "not a finite number" analyze --spec "$spec" --gains=-1,-2,nan,-4,-5
expect bad-delay "delay" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --delay 2
expect negative-delay "delay" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --delay -1
expect zero-rate "rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate 0
expect nan-rate "rate" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --rate nan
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
