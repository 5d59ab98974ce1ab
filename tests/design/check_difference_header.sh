#!/usr/bin/env bash
# The filtered difference's header in the tree must equal what `imptrack-design analyze
# --difference-header` writes for the observer spec with the shipped controller header's gains,
# and the controller header that run writes must be the observer set's (the difference set reuses
# it). The same rule as the observer's header: below the loop's minimum stable rate (400 Hz with
# a one-sample delay) the run exits 1 and writes nothing; a file name that is not an identifier
# (the header's namespace) is bad input (exit 2).
set -uo pipefail
tool=$1 spec=$2 ctrl_header=$3 tree_ctrl=$4 tree=$5
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
gains=$(sed -n 's/^inline constexpr double kGains\[[0-9]*\] = {\(.*\)};$/\1/p' "$ctrl_header" | tr -d ' ')
[ -n "$gains" ] || { echo "no kGains in $ctrl_header"; exit 1; }
out="$tmp/$(basename "$tree")"
"$tool" analyze --spec "$spec" --gains="$gains" --rate 1000 --delay 1 --no-min-rate --no-min-spool \
  --header "$tmp/c.hpp" --difference-header "$out" > "$tmp/log" 2>&1
rc=$?
if [ $rc -ne 0 ]; then echo "FAIL: exit $rc"; tail -5 "$tmp/log"; exit 1; fi
if ! cmp -s "$tmp/c.hpp" "$tree_ctrl"; then
  echo "FAIL: the run's controller header differs from $tree_ctrl:"; diff "$tree_ctrl" "$tmp/c.hpp" | head -20; fail=1
fi
if ! cmp -s "$out" "$tree"; then
  echo "FAIL: generated difference header differs from $tree:"; diff "$tree" "$out" | head -40; fail=1
else echo "ok: $tree equals the tool's output (gains $gains)"; fi
bad="$tmp/bad_difference.hpp"
"$tool" analyze --spec "$spec" --gains="$gains" --rate 400 --delay 1 --no-min-rate --no-min-spool \
  --difference-header "$bad" > "$tmp/bad.log" 2>&1
rc=$?
if [ $rc -ne 1 ] || [ -e "$bad" ] || [ -e "$bad.tmp" ] || ! grep -q "difference header NOT written" "$tmp/bad.log"; then
  echo "FAIL not certified (400 Hz): exit $rc (want 1), or a header written"; tail -5 "$tmp/bad.log"; fail=1
else echo "ok not certified (400 Hz): exit 1, nothing written"; fi
"$tool" analyze --spec "$spec" --gains="$gains" --no-min-rate --no-min-spool \
  --difference-header "$tmp/1-bad name.hpp" > "$tmp/name.log" 2>&1
rc=$?
if [ $rc -ne 2 ] || ! grep -q -- "--difference-header: .*<identifier>.hpp" "$tmp/name.log"; then
  echo "FAIL bad file name: exit $rc (want 2)"; cat "$tmp/name.log"; fail=1
else echo "ok bad file name: exit 2, named"; fi
exit $fail
