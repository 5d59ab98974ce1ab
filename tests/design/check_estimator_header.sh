#!/usr/bin/env bash
# The observer set's headers in the tree (controller and estimator) must equal what
# `imptrack-design analyze` writes for the observer spec with the shipped controller header's
# gains; the observer spec must be the shipped spec with only its name, its opening comment and
# the [sensors] table added.
set -euo pipefail
tool=$1 spec=$2 base=$3 ctrl_header=$4 tree_ctrl=$5 tree=$6
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# the spec without its added opening comment (up to the base's first line), name and [sensors]
first=$(head -1 "$base")
awk -v first="$first" 'found || $0 == first { found = 1 } found' "$spec" |
  sed '0,/^name = .*/s//name = "hydraulic"/' | sed '/^# Output feedback:/,$d' | sed '${/^$/d}' > "$tmp/stripped.toml"
if ! cmp -s "$tmp/stripped.toml" "$base"; then
  echo "$spec is not $base plus name and [sensors]:"; diff "$base" "$tmp/stripped.toml" | head -20; exit 1
fi
gains=$(sed -n 's/^inline constexpr double kGains\[[0-9]*\] = {\(.*\)};$/\1/p' "$ctrl_header" | tr -d ' ')
[ -n "$gains" ] || { echo "no kGains in $ctrl_header"; exit 1; }
"$tool" analyze --spec "$spec" --gains="$gains" --rate 1000 --delay 1 --no-min-rate --no-min-spool \
  --header "$tmp/c.hpp" --estimator-header "$tmp/e.hpp" > "$tmp/log"
if ! cmp -s "$tmp/c.hpp" "$tree_ctrl"; then
  echo "generated controller header differs from $tree_ctrl:"; diff "$tree_ctrl" "$tmp/c.hpp" | head -40; exit 1
fi
if ! cmp -s "$tmp/e.hpp" "$tree"; then
  echo "generated estimator header differs from $tree:"; diff "$tree" "$tmp/e.hpp" | head -40; exit 1
fi
# the controller's coefficients are the shipped header's (only names and provenance differ)
if ! diff <(sed '1,3d;s/hydraulic_observer_1khz/X/' "$tree_ctrl") <(sed '1,3d;s/hydraulic_1khz/X/' "$ctrl_header") > /dev/null; then
  echo "the observer set's controller header differs from $ctrl_header beyond its name"; exit 1
fi
echo "controller and estimator headers in the tree equal the tool's output (gains $gains)"
