#!/usr/bin/env bash
# Regenerates the measured tables of the docs: every block between
#
#   <!-- generated: COMMAND -->
#   ...
#   <!-- end generated -->
#
# is replaced by what COMMAND prints on standard output, run by bash from the repository's
# root (its standard error, progress and cargo's messages, goes to the terminal). A block
# opened by `<!-- generated if TOOL: COMMAND -->` runs only where TOOL is on the PATH and is
# kept as it is elsewhere. A command that fails leaves its block as it was; the script then
# ends with exit 1 after the other blocks. Each file is rewritten once, at its end.
#
# Usage: scripts/docs.sh [--list | --check] [--only TEXT] [FILE ...]
#   FILE       markdown files (default docs/performance.md docs/verification.md)
#   --list     print each block's command, run nothing
#   --check    check that the markers pair up and that every script and example a command
#              names exists; run nothing (CI runs this)
#   --only T   regenerate only the blocks whose command contains T
#
# Timings depend on the machine and its load: run it on an otherwise idle machine. The
# commands build what they need (`cargo run --release`); a whole run of both default files
# takes about an hour on 2 cores.
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root" || exit 1
mode=run
only=""
files=()
while (($#)); do
    case $1 in
    --list) mode=list ;;
    --check) mode=check ;;
    --only)
        [[ $# -ge 2 ]] || { echo "docs.sh: --only needs a text" >&2; exit 2; }
        only=$2
        shift
        ;;
    -h | --help) sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "docs.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) files+=("$1") ;;
    esac
    shift
done
((${#files[@]})) || files=(docs/performance.md docs/verification.md)

open_re='^<!-- generated( if ([A-Za-z0-9_.-]+))?: (.*) -->$'
close='<!-- end generated -->'
status=0

# The scripts and examples a command names must exist.
check_command() {
    local cmd=$1 where=$2 word ex pkg
    for word in $cmd; do
        if [[ $word == scripts/* && ! -f $word ]]; then
            echo "$where: $word does not exist" >&2
            status=1
        fi
    done
    if [[ $cmd =~ -p\ ([a-z_-]+)\ --example\ ([a-z_]+) ]]; then
        pkg=${BASH_REMATCH[1]}
        ex=${BASH_REMATCH[2]}
        if [[ ! -f crates/$pkg/examples/$ex.rs ]]; then
            echo "$where: example $ex of $pkg does not exist (crates/$pkg/examples/$ex.rs)" >&2
            status=1
        fi
    fi
}

for file in "${files[@]}"; do
    if [[ ! -f $file ]]; then
        echo "docs.sh: $file: no such file" >&2
        status=1
        continue
    fi
    out=$(mktemp)
    inside=0 line_no=0 opened=0 blocks=0
    keep=()
    while IFS= read -r line || [[ -n $line ]]; do
        line_no=$((line_no + 1))
        if ((inside == 0)) && [[ $line =~ $open_re ]]; then
            tool=${BASH_REMATCH[2]}
            cmd=${BASH_REMATCH[3]}
            inside=1 opened=$line_no keep=()
            blocks=$((blocks + 1))
            printf '%s\n' "$line" >>"$out"
            continue
        fi
        if ((inside == 1)); then
            if [[ $line == "$close" ]]; then
                inside=0
                run=1
                [[ $mode != run ]] && run=0
                [[ -n $only && $cmd != *"$only"* ]] && run=0
                if [[ $mode == list ]]; then
                    echo "$file:$opened: ${tool:+[if $tool] }$cmd"
                elif [[ $mode == check ]]; then
                    check_command "$cmd" "$file:$opened"
                fi
                if ((run == 1)) && [[ -n $tool ]] && ! command -v "$tool" >/dev/null 2>&1; then
                    echo "docs.sh: $file:$opened: $tool is not installed: block kept" >&2
                    run=0
                fi
                if ((run == 1)); then
                    echo "docs.sh: $file:$opened: $cmd" >&2
                    start=$(date +%s)
                    body=$(mktemp)
                    if bash -c "set -o pipefail; $cmd" >"$body"; then
                        cat "$body" >>"$out"
                        echo "docs.sh: done in $(($(date +%s) - start)) s" >&2
                    else
                        echo "docs.sh: $file:$opened: the command failed: block kept" >&2
                        ((${#keep[@]})) && printf '%s\n' "${keep[@]}" >>"$out"
                        status=1
                    fi
                    rm -f "$body"
                elif ((${#keep[@]})); then
                    printf '%s\n' "${keep[@]}" >>"$out"
                fi
                printf '%s\n' "$line" >>"$out"
            else
                keep+=("$line")
            fi
            continue
        fi
        if [[ $line == "$close" ]]; then
            echo "$file:$line_no: '$close' without a block opened before it" >&2
            status=1
        fi
        printf '%s\n' "$line" >>"$out"
    done <"$file"
    if ((inside == 1)); then
        echo "$file:$opened: block not closed by '$close'" >&2
        status=1
    fi
    if [[ $mode == check ]]; then
        ((blocks > 0)) || { echo "$file: no generated block" >&2; status=1; }
        echo "$file: $blocks generated blocks"
    fi
    # in place, keeping the file's mode
    [[ $mode == run ]] && cat "$out" >"$file"
    rm -f "$out"
done
exit $status
