#!/usr/bin/env bash
# The paper's section 5, Fig. 6, one command: predicted against true for the six parameters
# of the default flat scene (10 um at 1 um/s, 50 s hold), with the paper's network and ours,
# on two training spaces of 1500 Latin-hypercube samples each on the fast mesh:
#   linear  the paper's style: linear-uniform over literature ranges widened 1.5x
#           (examples/datasets/paper_fig6_linear.toml, its sources in its header)
#   log     our default space, log-uniform (examples/datasets/oocyte_flat_fast.toml)
# The paper's network is `oocyte train --preset paper --measurement none` (its
# architecture, 10 epochs of Adam on 85 % of the clean set); ours the default preset (a
# mixture density network) through the measurement model, with the fast-to-balanced mesh
# discrepancy of 150 pairs (paper_fig6_pairs_balanced.toml, oocyte_pairs_balanced.toml).
#
# Usage: scripts/fig6_study.sh [WORKDIR]
# Environment: THREADS (dataset threads, default 2), HIDDEN (hidden samples, default 48),
# SEEDS (seeds of the paper's network, default 5).
#
# Prints (markdown, the block in docs/studies.md) the cost of each step; R^2 on each
# network's own held-out split of its training set, in the space's own coordinates (the
# paper's protocol: the paper network's split is clean, ours one noisy draw each, and ours
# trained and tested without measurement effects beside them); then R^2
# and 90 % coverage on HIDDEN oocytes simulated on the balanced mesh from each space (a
# Halton design) and calibrated surrogate-only through `oocyte calibrate`'s path, noise-free
# and with 1 % force noise, offset, drift and half the records with an approach. Writes the
# figures docs/figures/fig6_<space>.png (noise-free hidden oocytes, top row ours, bottom row
# the paper's network). WORKDIR (default: a new temporary directory) keeps the sets, so a
# second run resumes them.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
threads=${THREADS:-2}
hidden=${HIDDEN:-48}
seeds=${SEEDS:-5}

cd "$root"
cargo build --release --quiet --bin oocyte
cargo build --release --quiet -p calib --example contour_validation
target=${CARGO_TARGET_DIR:-$root/target}/release
bin=$target/oocyte

# shellcheck source=lib/steps.sh
source "$root/scripts/lib/steps.sh"

declare -A spec=([linear]=paper_fig6_linear.toml [log]=oocyte_flat_fast.toml)
declare -A pairs=([linear]=paper_fig6_pairs_balanced.toml [log]=oocyte_pairs_balanced.toml)
spaces=(linear log)
for s in "${spaces[@]}"; do
    step "training set, $s space (${spec[$s]}, $threads threads)" "" \
        "$bin" dataset "examples/datasets/${spec[$s]}" --out "$work/$s" --threads "$threads" --resume
    step "mesh pairs, $s space (first 150 of ${pairs[$s]})" "" \
        "$bin" dataset "examples/datasets/${pairs[$s]}" --out "$work/${s}_pairs" --samples 150 \
        --threads "$threads" --resume
done
# final_loss MODEL_DIR: the training loss at the end, from model.json
final_loss() { grep -o '"final_train_loss": *[^,}]*' "$1/model.json" | sed 's/.*: *//'; }
for s in "${spaces[@]}"; do
    rm -rf "$work/$s-ours" "$work/$s-paper" "$work/$s-paper-seed"*
    step "training, ours, $s space" "$work/$s-ours.txt" \
        "$bin" train "$work/$s" --out "$work/$s-ours" --mesh-pairs "$work/${s}_pairs"
    rm -rf "$work/$s-ours-clean"
    step "training, ours without measurement effects, $s space" "$work/$s-ours-clean.txt" \
        "$bin" train "$work/$s" --out "$work/$s-ours-clean" --measurement none
    # The paper's recipe (10 epochs) often ends at the mean of the box: train it from
    # $seeds seeds and keep the one with the lowest training loss (not chosen on the test split).
    best=""
    for k in $(seq 0 $((seeds - 1))); do
        step "training, the paper's network, $s space, seed $k" "$work/$s-paper-seed$k.txt" \
            "$bin" train "$work/$s" --out "$work/$s-paper-seed$k" --preset paper \
            --measurement none --seed "$k"
        if [[ -z $best ]] || awk -v a="$(final_loss "$work/$s-paper-seed$k")" \
            -v b="$(final_loss "$work/$s-paper-seed$best")" 'BEGIN { exit !(a < b) }'; then
            best=$k
        fi
    done
    cp -r "$work/$s-paper-seed$best" "$work/$s-paper"
    cp "$work/$s-paper-seed$best.txt" "$work/$s-paper.txt"
    echo "$best" >"$work/$s-paper-best"
    step "hidden oocytes ($s space, balanced mesh), noise-free validation" "$work/$s-clean.md" \
        "$target/examples/contour_validation" "$work/$s-ours" "$work/$s-paper" --n "$hidden" \
        --out "$work/validation-$s" --figure "docs/figures/fig6_$s.png"
    step "validation with 1 % force noise, $s space" "$work/$s-noisy.md" \
        "$target/examples/contour_validation" "$work/$s-ours" "$work/$s-paper" --n "$hidden" \
        --out "$work/validation-$s" --noise 0 --figure "$work/fig6_${s}_noisy.png"
done

# held_out FILE: the R^2 column of `oocyte train`'s table, in parameter order
held_out() { awk '$1 ~ /^(g_zs|g_zd|k_z|kappa_z|g_c|k_c)$/ { printf " %s |", $2 }' "$1"; }

echo "| step | wall s |"
echo "|---|---|"
printf '%s\n' "${rows[@]}"
echo
for s in "${spaces[@]}"; do
    echo "Training set, $s space: $(ok_samples "$work/$s") samples ok of" \
        "$(wc -l <"$work/$s/samples.jsonl"); mesh pairs: $(ok_samples "$work/${s}_pairs") ok."
done
echo
echo "R^2 on each network's held-out split of its own training set (225 oocytes, fast mesh):"
echo
echo "| space | network | g_zs | g_zd | k_z | kappa_z | g_c | k_c |"
echo "|---|---|---|---|---|---|---|---|"
echo "| the paper's (COMSOL, its space) | the paper's | 0.92 | 0.82 | 0.76 | < 0 | < 0 | < 0 |"
for s in "${spaces[@]}"; do
    for k in $(seq 0 $((seeds - 1))); do
        mark=""
        [[ $k == "$(cat "$work/$s-paper-best")" ]] && mark=" (lowest training loss: validated below)"
        echo "| $s | the paper's, seed $k$mark, clean split |$(held_out "$work/$s-paper-seed$k.txt")"
    done
    echo "| $s | ours without measurement effects, clean split |$(held_out "$work/$s-ours-clean.txt")"
    echo "| $s | ours, one noisy draw each |$(held_out "$work/$s-ours.txt")"
done
for s in "${spaces[@]}"; do
    echo
    echo "Hidden oocytes of the $s space, noise-free (\`$s-ours\`: ours; \`$s-paper\`: the paper's network):"
    echo
    cat "$work/$s-clean.md"
    echo
    echo "The same with 1 % force noise (offset, drift, approach):"
    echo
    cat "$work/$s-noisy.md"
done
