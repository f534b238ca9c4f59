#!/usr/bin/env bash
# The criterion benchmarks of docs/performance.md as one markdown table: axifem's assembly,
# factorization and ramp (`cargo bench -p axifem --bench assembly`) and a whole default scene
# through calib (`cargo bench -p calib --bench scene`).
#
# Usage: scripts/bench_table.sh
# Environment:
#   CARGO_TARGET_DIR  where cargo builds and criterion writes its estimates (default target/)
#
# Runs both benches (their own output goes to standard error), then prints, per benchmark,
# criterion's median and its 95 % confidence interval from
# target/criterion/<group>/<bench>/new/estimates.json (those this run wrote), and the load
# average before and after.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR:-$root/target}
cd "$root"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
stamp=$(mktemp)
cargo bench --quiet -p axifem --bench assembly >&2
cargo bench --quiet -p calib --bench scene >&2
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

# A duration in ns as ms or s with three significant digits.
human() { awk -v ns="$1" 'BEGIN { if (ns >= 1e9) printf "%.3g s", ns / 1e9; else printf "%.3g ms", ns / 1e6 }'; }

# NUMBER after "KEY": inside the "median" object of an estimates.json
median_field() { tr -d ' \n' <"$2" | grep -o '"median":{[^}]*}[^}]*}' | grep -o "\"$1\":[0-9.e+-]*" | head -1 | cut -d: -f2; }

echo "| benchmark | median | 95 % interval of the median |"
echo "|---|---|---|"
find "$target/criterion" -path '*/new/estimates.json' -newer "$stamp" | sort | while read -r estimates; do
    id=$(tr -d '\n' <"${estimates%estimates.json}benchmark.json" | grep -o '"full_id": *"[^"]*"' | sed 's/.*: *"//; s/"$//')
    # only the benches the two commands above run
    case $id in
    assembly/* | factorization/* | ramp/* | scene/*) ;;
    *) continue ;;
    esac
    m=$(median_field point_estimate "$estimates")
    lo=$(median_field lower_bound "$estimates")
    hi=$(median_field upper_bound "$estimates")
    echo "| $id | $(human "$m") | $(human "$lo") - $(human "$hi") |"
done
rm -f "$stamp"
echo
echo "Criterion medians; load average before: $load_before, after: $load_after."
