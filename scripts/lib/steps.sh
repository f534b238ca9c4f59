# Sourced by the study scripts: timed steps and sample counts.
#
# step LABEL OUT CMD...: runs CMD (its output into OUT, or to stderr when OUT is ""), and
# appends the markdown row `| LABEL | wall s |` to the array `rows`.
# ok_samples DIR: how many samples of DIR/samples.jsonl are ok.

rows=()
step() {
    local label=$1 out=$2 start
    shift 2
    start=$(date +%s.%N)
    if [[ -n $out ]]; then
        "$@" >"$out"
    else
        "$@" >&2
    fi
    rows+=("| $label | $(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }') |")
}
ok_samples() { grep -c '"status":"ok"' "$1/samples.jsonl" || true; }
