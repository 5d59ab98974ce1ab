# Shared shell helpers for the entry scripts (tools/run-tests, tools/run-sil, tools/run-bench).
# Source it; it defines functions only.

IMPTRACK_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"

log() { printf '[imptrack] %s\n' "$*" >&2; }
die() { printf '[imptrack] error: %s\n' "$*" >&2; exit 1; }

# Installs the Debian packages of tools/lib/debian-packages.txt that are missing. Quick when
# nothing is missing: one dpkg-query call, no apt-get.
ensure_packages() {
  local list="$IMPTRACK_ROOT/tools/lib/debian-packages.txt" missing=() pkg status
  while read -r pkg; do
    [ -z "$pkg" ] && continue
    case "$pkg" in \#*) continue ;; esac
    status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
    case "$status" in *"install ok installed"*) ;; *) missing+=("$pkg") ;; esac
  done < "$list"
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" != 0 ]; then
    die "missing Debian packages (run as root to install them): ${missing[*]}"
  fi
  log "installing missing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq || die "apt-get update failed"
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
    || die "apt-get install failed for: ${missing[*]}"
}

# Configures (when needed) and builds a preset. Ninja rebuilds only what is stale.
build_preset() {
  local preset="$1"
  cd "$IMPTRACK_ROOT" || die "cannot enter $IMPTRACK_ROOT"
  if [ ! -f "build/$preset/build.ninja" ]; then
    log "configuring preset $preset"
    cmake --preset "$preset" >/dev/null || die "cmake configure failed for preset $preset"
  fi
  log "building preset $preset"
  local blog status
  blog=$(mktemp)
  cmake --build --preset "$preset" -- -j"$(nproc)" > "$blog" 2>&1
  status=$?
  grep -Ev '^\[[0-9]+/[0-9]+\] ' "$blog" | grep -Ev '^ninja: (no work to do|Entering)' || true
  rm -f "$blog"
  [ "$status" -eq 0 ] || die "build failed for preset $preset"
}
