#!/usr/bin/env bash
# How the time and the peak memory of one `oocyte simulate` run grow with the number of dofs
# and with the indentation depth (docs/performance.md, "Scaling").
#
# Usage: scripts/scaling.sh [WORKDIR]
# Environment:
#   FACTORS  element-size factors applied to the balanced preset's pole and far sizes
#            (1.0 / 12 um), coarse to fine                  (default "1.4 1 0.7 0.5 0.35 0.25 0.2")
#   DEPTHS   indentation depths (um) of the depth series, on the balanced mesh
#                                                           (default "5 10 20 30 40")
#   RUNS     timed runs of each scene, the median is printed (default 3)
#
# The scene is examples/scenes/oocyte_flat.toml (10 um at 1 um/s, 50 s hold, samples every
# 0.5 s) with those sizes or depths, run on one thread, one process per run. Prints two
# markdown tables: dofs, median wall seconds, time per dof and peak memory (the summary's
# `peak_memory_bytes`, the process's high-water mark), steps and Newton iterations.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d)}
mkdir -p "$work"
factors=${FACTORS:-"1.4 1 0.7 0.5 0.35 0.25 0.2"}
depths=${DEPTHS:-"5 10 20 30 40"}
runs=${RUNS:-3}

cargo build --release --quiet --manifest-path "$root/Cargo.toml" --bin oocyte
bin=${CARGO_TARGET_DIR:-$root/target}/release/oocyte
base=$root/examples/scenes/oocyte_flat.toml
load_before=$(cut -d' ' -f1-3 /proc/loadavg)

# field NAME of a summary.json (numbers only)
field() { grep -o "\"$1\": *[0-9.e+-]*" "$2" | head -1 | sed 's/.*: *//'; }

# runs SCENE RUNS times; prints "dofs median_wall peak_bytes steps newton"
measure() {
    local scene=$1 walls=() out
    for ((i = 0; i < runs; i++)); do
        out="$work/out_$(basename "$scene" .toml)_$i"
        "$bin" simulate "$scene" --out "$out" --threads 1 >/dev/null
        walls+=("$(field wall_seconds "$out/summary.json")")
    done
    local median
    median=$(printf '%s\n' "${walls[@]}" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}')
    echo "$(field dofs "$out/summary.json") $median $(field peak_memory_bytes "$out/summary.json") $(field steps "$out/summary.json") $(field newton_iterations "$out/summary.json")"
}

row() { # label dofs wall peak steps newton
    awk -v l="$1" -v d="$2" -v w="$3" -v p="$4" -v s="$5" -v n="$6" \
        'BEGIN { printf "| %s | %d | %.2f | %.0f | %.1f | %d | %d |\n", l, d, w, 1e6 * w / d, p / 1048576, s, n }'
}

echo "Flat scene, balanced preset with pole / far sizes scaled, $runs runs each, one thread:"
echo
echo "| sizes (pole / far um) | dofs | wall s (median) | us per dof | peak MiB | steps | Newton its |"
echo "|---|---|---|---|---|---|---|"
for f in $factors; do
    pole=$(awk -v f="$f" 'BEGIN { printf "%.3g", 1.0 * f }')
    far=$(awk -v f="$f" 'BEGIN { printf "%.3g", 12.0 * f }')
    scene="$work/size_$f.toml"
    sed -e "s/^preset = \"balanced\"/preset = \"balanced\"\nsize_at_pole_um = $pole\nsize_far_um = $far/" \
        "$base" >"$scene"
    read -r dofs wall peak steps newton < <(measure "$scene")
    row "$pole / $far" "$dofs" "$wall" "$peak" "$steps" "$newton"
done
echo
echo "Flat scene, balanced preset, depth varied at 1 um/s (50 s hold), $runs runs each, one thread:"
echo
echo "| depth um | dofs | wall s (median) | us per dof | peak MiB | steps | Newton its |"
echo "|---|---|---|---|---|---|---|"
for d in $depths; do
    scene="$work/depth_$d.toml"
    sed -e "s/^depth_um = 10.0/depth_um = $d/" "$base" >"$scene"
    read -r dofs wall peak steps newton < <(measure "$scene")
    row "$d" "$dofs" "$wall" "$peak" "$steps" "$newton"
done
echo
echo "Load average before: $load_before, after: $(cut -d' ' -f1-3 /proc/loadavg)."
