#!/usr/bin/env bash
# How long the documented builds take, as one markdown table: a cold `cargo build --release`
# of a fresh clone, then `cargo build --release -p calib --example accuracy_cost` (which
# should reuse the main build's artifacts).
#
# Usage: scripts/build_timing.sh [WORKDIR]
#
# Clones the repository's committed HEAD into WORKDIR (default: a new temporary directory)
# and builds there with its own target directory, so nothing of an earlier build is reused;
# the crates' sources come from cargo's registry cache (`cargo fetch` first where it is
# empty). Counts the crates compiled from cargo's "Compiling" lines.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
rm -rf "$work/clone"
git clone --quiet "$root" "$work/clone"
cd "$work/clone"
cargo fetch --quiet
export CARGO_TARGET_DIR="$work/clone/target" CARGO_TERM_COLOR=never
load_before=$(cut -d' ' -f1-3 /proc/loadavg)

rows=()
build() {
    local label=$1 t
    shift
    /usr/bin/time -f '%e %U %S' -o "$work/time.txt" "$@" 2>"$work/log.txt" >&2 || {
        cat "$work/log.txt" >&2
        return 1
    }
    cat "$work/log.txt" >&2
    local crates
    crates=$(grep -c '^ *Compiling ' "$work/log.txt" || true)
    read -r wall user sys <"$work/time.txt"
    t=$(awk -v w="$wall" -v u="$user" -v s="$sys" 'BEGIN { printf "%.0f | %.0f", w, u + s }')
    rows+=("| $label | $crates | $t |")
}
build "\`cargo build --release\` (cold)" cargo build --release
build "then \`cargo build --release -p calib --example accuracy_cost\`" \
    cargo build --release -p calib --example accuracy_cost

echo "| command | crates compiled | wall s | CPU s |"
echo "|---|---|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "Commit $(git rev-parse --short HEAD), $(nproc) cores; load average before: $load_before," \
    "after: $(cut -d' ' -f1-3 /proc/loadavg)."
