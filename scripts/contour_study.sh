#!/usr/bin/env bash
# A contour study of the paper, one command: its resumable training set and mesh pairs, the
# network with contours (shipped as models/<model>; for flat40, whose 18 contours give 1152
# inputs, whitened to 64 principal components) and without (same set, force only), and
# both validated surrogate-only on hidden samples simulated on the balanced mesh from the
# model's own scene file, noise-free and with 1 % force noise plus 0.3 um contour noise.
#
# Usage: scripts/contour_study.sh flat40|sphere|twolayer [WORKDIR]
#   flat40  section 6.3, Fig. 11: the oocyte pressed 40 um by the flat punch
#           (examples/datasets/oocyte_flat40_contours.toml -> models/oocyte-flat40-contours)
#   sphere  section 6.1, Fig. 9b: a compressible sphere pressed to the depth R by a sphere
#           of R/2 (examples/datasets/sphere_contours.toml -> models/sphere-contours)
#   twolayer section 6.2, Fig. 10b: a two-layer viscoelastic sphere, its shell's and core's
#           relaxation rates (examples/datasets/two_layer_contours.toml ->
#           models/two-layer-contours)
# Environment: THREADS (dataset threads, default 2), HIDDEN (hidden samples, default 48),
# NOISES (below), SIZES (training-set sizes below the whole set, default "375 750").
#
# Then the gain against the contours' pixel noise: for each NOISES level s (um, default
# "0 0.1 0.3 1"), a network trained with contour noise s (`--contour-noise-um s`) and
# validated on the same hidden samples with 1 % force noise and contour noise s. And the
# training-set size: for each SIZES N and the whole set, the contour network trained on the
# first N samples with no measurement effects, R^2 on its own held-out split; for flat40
# also on the set joined with a second design of 1500 (oocyte_flat40_contours_more.toml,
# about 30 min more on 2 threads).
#
# Prints the cost of each step (wall s) and the validation tables (markdown, the ones in
# docs/studies.md); writes the figures docs/figures/<study>_contours.png (noise-free),
# docs/figures/<study>_contours_noisy.png and docs/figures/<study>_noise_curve.png (R^2
# against the contour noise, examples/noise_curve.rs). WORKDIR (default: a new temporary directory)
# keeps the sets, so a second run resumes them.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
study=${1:?usage: scripts/contour_study.sh flat40|sphere|twolayer [WORKDIR]}
case $study in
flat40) spec=oocyte_flat40_contours.toml pairs=oocyte_flat40_pairs_balanced.toml model=oocyte-flat40-contours pca="--pca-components 64" more=oocyte_flat40_contours_more.toml ;;
sphere) spec=sphere_contours.toml pairs=sphere_pairs_balanced.toml model=sphere-contours pca="" more="" ;;
twolayer) spec=two_layer_contours.toml pairs=two_layer_pairs_balanced.toml model=two-layer-contours pca="" more="" ;;
*)
    echo "unknown study \`$study\`: use flat40, sphere or twolayer" >&2
    exit 2
    ;;
esac
work=${2:-$(mktemp -d)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
threads=${THREADS:-2}
hidden=${HIDDEN:-48}
noises=${NOISES:-0 0.1 0.3 1}
sizes=${SIZES:-375 750}

cd "$root"
cargo build --release --quiet --bin oocyte
cargo build --release --quiet -p calib --example contour_validation --example noise_curve
target=${CARGO_TARGET_DIR:-$root/target}/release
bin=$target/oocyte

# shellcheck source=lib/steps.sh
source "$root/scripts/lib/steps.sh"

step "training set ($spec, $threads threads)" "" \
    "$bin" dataset "examples/datasets/$spec" --out "$work/set" --threads "$threads" --resume
step "mesh pairs (first 150 of $pairs)" "" \
    "$bin" dataset "examples/datasets/$pairs" --out "$work/pairs" --samples 150 --threads "$threads" --resume
# new_set DIR: an empty set folder DIR (and no DIR-model) with the first set's spec and
# scene files, for a samples.jsonl of the caller's
new_set() {
    rm -rf "$1" "$1-model"
    mkdir -p "$1"
    find "$work/set" -maxdepth 1 -type f ! -name samples.jsonl -exec cp {} "$1/" \;
}
# flat40 trains on its set joined with a second design of the same space (the ids of the
# second renumbered after the first set's)
train_set=$work/set
if [[ -n $more ]]; then
    step "second training set ($more, $threads threads)" "" \
        "$bin" dataset "examples/datasets/$more" --out "$work/set_more" --threads "$threads" --resume
    train_set=$work/size_joined
    new_set "$train_set"
    offset=$(grep -o '^count *= *[0-9]*' "examples/datasets/$spec" | grep -o '[0-9]*$')
    { cat "$work/set/samples.jsonl"; awk -v off="$offset" 'match($0, /^\{"id":[0-9]+/) {
        print "{\"id\":" (substr($0, 7, RLENGTH - 6) + off) substr($0, RLENGTH + 1) }' \
        "$work/set_more/samples.jsonl"; } >"$train_set/samples.jsonl"
fi
rm -rf "$work/force-only"
step "training with contours (models/$model)" "" \
    "$bin" train "$train_set" --out "models/$model" --mesh-pairs "$work/pairs" --contours $pca
step "training without contours (force only)" "" \
    "$bin" train "$train_set" --out "$work/force-only" --mesh-pairs "$work/pairs"
step "hidden samples (balanced mesh) and noise-free validation" "$work/clean.md" \
    "$target/examples/contour_validation" "models/$model" "$work/force-only" --n "$hidden" \
    --out "$work/validation" --figure "docs/figures/${study}_contours.png"
step "validation with noise" "$work/noisy.md" \
    "$target/examples/contour_validation" "models/$model" "$work/force-only" --n "$hidden" \
    --out "$work/validation" --noise 0.3 --figure "docs/figures/${study}_contours_noisy.png"
cp "$work/validation/report.json" "$work/noisy.json"

for s in $noises; do
    step "noise curve: training and validation at $s um" "" bash -c '
        "$1" train "$7" --out "$2/noise_$3" --mesh-pairs "$2/pairs" --contours $6 --contour-noise-um "$3" &&
        "$4" "$2/noise_$3" --n "$5" --out "$2/validation" --noise "$3" --figure "$2/noise_$3.png" >"$2/noise_$3.md" &&
        cp "$2/validation/report.json" "$2/noise_$3.json"' \
        _ "$bin" "$work" "$s" "$target/examples/contour_validation" "$hidden" "$pca" "$train_set"
done

# The training-set size: the contour network trained on the first N samples of the set with
# no measurement effects at all (clean curves and contours), R^2 on its own held-out split
# of the fast mesh: what the set can tell at best, before noise and another mesh. For
# flat40, also on the set joined with a second design of the same space (its ids
# renumbered after the first set's).
total=$(wc -l <"$work/set/samples.jsonl")
sets=()
for n in $sizes $total; do
    sub=$work/size_$n
    new_set "$sub"
    head -n "$n" "$work/set/samples.jsonl" >"$sub/samples.jsonl"
    sets+=("$sub")
done
if [[ -n $more ]]; then
    sets+=("$work/size_joined")
fi
for sub in "${sets[@]}"; do
    step "training-set size: $(ok_samples "$sub") samples, no measurement effects" "$sub.txt" \
        "$bin" train "$sub" --out "$sub-model" --contours $pca --measurement none
done

curve=()
for s in $noises; do curve+=("$s=$work/noise_$s.json"); done
"$target/examples/noise_curve" --out "docs/figures/${study}_noise_curve.png" \
    --force-only "$work/noisy.json" "${curve[@]}" >"$work/curve.md"

echo "| step | wall s |"
echo "|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "Training set: $(ok_samples "$work/set") samples ok of $(wc -l <"$work/set/samples.jsonl");" \
    "mesh pairs: $(ok_samples "$work/pairs") ok."
if [[ -n $more ]]; then
    echo "Second design: $(ok_samples "$work/set_more") ok of $(wc -l <"$work/set_more/samples.jsonl");" \
        "the networks below are trained on both ($(ok_samples "$train_set") samples)."
fi
echo
echo "Noise-free hidden samples:"
echo
cat "$work/clean.md"
echo
echo "With 1 % force noise (offset, drift, approach) and 0.3 um contour noise:"
echo
cat "$work/noisy.md"
echo
echo "Contour pixel noise in training and in the hidden samples (1 % force noise too):"
for s in $noises; do
    echo
    echo "$s um:"
    echo
    cat "$work/noise_$s.md"
done
echo
echo "R^2 against the contour noise (figure docs/figures/${study}_noise_curve.png; force only:"
echo "the force-only network on the noisy samples above, 0.3 um):"
echo
cat "$work/curve.md"
echo
echo "Training-set size: the contour network with no measurement effects (clean curves and"
echo "contours), R^2 on its own held-out split (15 %, fast mesh):"
echo
# the parameter names and R^2 column of \`oocyte train\`'s table
params() { awk '$1 == "param" { go = 1; next } $1 == "coverage90" { go = 0 } go { printf " %s |", $1 }' "$1"; }
r2s() { awk '$1 == "param" { go = 1; next } $1 == "coverage90" { go = 0 } go { printf " %s |", $2 }' "$1"; }
echo "| samples (ok) |$(params "$work/size_$total.txt")"
echo "|---|$(params "$work/size_$total.txt" | sed 's/[^|]*|/---|/g')"
for sub in "${sets[@]}"; do
    echo "| $(ok_samples "$sub") |$(r2s "$sub.txt")"
done
