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
  if [ -e "$tmp/out.json" ] || [ -e "$tmp/out.hpp" ]; then echo "FAIL $name: partial output written"; fail=1; fi
  rm -f "$tmp/out.json" "$tmp/out.hpp"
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
expect wrong-gain-count "expected 5" analyze --spec "$spec" --gains=-1,-2,-3
expect nan-gain "not a finite number" analyze --spec "$spec" --gains=-1,-2,nan,-4,-5
expect bad-delay "delay" analyze --spec "$spec" --gains=-1,-2,-3,-4,-5 --delay 2
exit $fail
