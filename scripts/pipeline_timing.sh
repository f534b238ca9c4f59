#!/usr/bin/env bash
# What the inverse pipeline costs on this machine, end to end, as one markdown table: the
# 1500-pair flat + sharp training set on the fast mesh, the fast-to-balanced mesh pairs of
# the measurement model, the training of the flat + sharp network, and two calibrations
# with all six parameters unknown (flat only, and a flat + sharp pair).
#
# Usage: scripts/pipeline_timing.sh [WORKDIR]
# Environment:
#   SAMPLES  oocytes of the training set (default 1500, the shipped networks' count)
#   PAIRS    fast/balanced mesh pairs (default 150)
#   THREADS  dataset threads (default 2)
#
# Commands, as the README and the models' READMEs give them (WORKDIR default: a new
# temporary directory):
#   oocyte dataset examples/datasets/oocyte_flat_sharp.toml (templates flat:fast, sharp:fast)
#   oocyte dataset examples/datasets/oocyte_pairs_balanced.toml --samples PAIRS
#   oocyte train SET --mesh-pairs PAIRS_SET
#   oocyte calibrate examples/experiments/oocyte3.csv --model models/oocyte-flat
#   oocyte calibrate examples/experiments/oocyte4.csv --sharp examples/experiments/oocyte4_sharp.csv
#       --model models/oocyte-flat-sharp
# Wall, user + system CPU seconds and peak resident memory of each (GNU time where it is
# installed, else bash's `time` without the memory).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
samples=${SAMPLES:-1500}
pairs=${PAIRS:-150}
threads=${THREADS:-2}

cargo build --release --quiet --manifest-path "$root/Cargo.toml" --bin oocyte
bin=${CARGO_TARGET_DIR:-$root/target}/release/oocyte
cd "$root"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)

# measure LABEL COUNT CMD...: runs CMD (its output to stderr), appends a table row
rows=()
measure() {
    local label=$1 count=$2 t
    shift 2
    if [[ -x /usr/bin/time ]]; then
        /usr/bin/time -f '%e %U %S %M' -o "$work/time.txt" "$@" >&2
        read -r wall user sys kib <"$work/time.txt"
        t=$(awk -v w="$wall" -v u="$user" -v s="$sys" -v k="$kib" \
            'BEGIN { printf "%.1f | %.1f | %.0f", w, u + s, k / 1024 }')
    else
        local TIMEFORMAT='%R %U %S'
        { time "$@" >&2 2>/dev/null; } 2>"$work/time.txt"
        read -r wall user sys <"$work/time.txt"
        t=$(awk -v w="$wall" -v u="$user" -v s="$sys" 'BEGIN { printf "%.1f | %.1f | -", w, u + s }')
    fi
    rows+=("| $label | $count | $t |")
}

# samples with a force history of every template (a failed sample has none)
ok_samples() { grep -c '"outputs"' "$1/samples.jsonl" || true; }

sed 's/^templates = .*/templates = ["flat:fast", "sharp:fast"]/' \
    examples/datasets/oocyte_flat_sharp.toml >"$work/flat_sharp.toml"
rm -rf "$work/set" "$work/pairs" "$work/model" "$work/c3" "$work/c4"
measure "training set: flat + sharp, fast mesh, $threads threads" "$samples pairs" \
    "$bin" dataset "$work/flat_sharp.toml" --out "$work/set" --samples "$samples" --threads "$threads"
set_ok=$(ok_samples "$work/set")
measure "mesh pairs: fast and balanced, $threads threads" "$pairs pairs" \
    "$bin" dataset examples/datasets/oocyte_pairs_balanced.toml --out "$work/pairs" --samples "$pairs" --threads "$threads"
measure "training: flat + sharp network" "$set_ok pairs" \
    "$bin" train "$work/set" --out "$work/model" --mesh-pairs "$work/pairs"
measure "calibration, flat, all six unknown (oocyte3)" "1 curve" \
    "$bin" calibrate examples/experiments/oocyte3.csv --model models/oocyte-flat --out "$work/c3"
measure "calibration, flat + sharp, all six unknown (oocyte4)" "2 curves" \
    "$bin" calibrate examples/experiments/oocyte4.csv --sharp examples/experiments/oocyte4_sharp.csv \
    --model models/oocyte-flat-sharp --out "$work/c4"

sims() { grep -o '"simulations": *[0-9]*' "$1" | head -1 | grep -o '[0-9]*$' || echo "-"; }
echo "| step | size | wall s | CPU s | peak MiB |"
echo "|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "Training set: $set_ok of $samples pairs with both curves. Calibrations:" \
    "$(sims "$work/c3/calibration.json") and $(sims "$work/c4/calibration.json") simulations." \
    "Load average before: $load_before, after: $(cut -d' ' -f1-3 /proc/loadavg)."
