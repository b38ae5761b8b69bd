#!/usr/bin/env bash
# The outputs of two builds of mrualign, compared: what a change of structure must leave as it
# was. `run` writes, with one binary, the JSON of `estimate`, `estimate --joint`, `estimate
# --metric robust`, `merge`, `report`'s summary.json, the bytes of a partial file and of
# `correct`, on a simulated line, a simulated survey of two lines, a line too small to
# detrend and the shared GSF files, and the exit status and error text of every command;
# `compare` says which of them differ between two such folders. Run-time records (elapsed_s,
# peak_resident_mib) are left out of the comparison: they are not results.
#
#   bash scripts/compare_outputs.sh run OLD_BINARY /tmp/out-old
#   bash scripts/compare_outputs.sh run target/release/mrualign /tmp/out-new
#   bash scripts/compare_outputs.sh compare /tmp/out-old /tmp/out-new
#
# Needs jq. The shared GSF files are read from ../shared/data where that folder exists.
set -uo pipefail

usage() {
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

# One command, its JSON kept: name, then the command line.
step() {
    local name=$1
    shift
    "$@" >"$OUT/$name.stdout" 2>"$OUT/$name.stderr"
    echo $? >"$OUT/$name.rc"
}

run() {
    local bin data
    bin=$(realpath "$1")
    data=$(realpath -q "$(dirname "$0")/../../shared/data")
    mkdir -p "$2"
    OUT=$(realpath "$2")
    rm -rf "${OUT:?}"/*
    # Relative paths from the output folder: the files named in the outputs are the same
    # whichever folder the run writes to.
    cd "$OUT" || exit 1
    OUT=.
    local w=work
    mkdir -p "$w"
    step simulate "$bin" simulate --out "$w/line.gsf" --alpha-deg 1.5 --roll-scale 0.02 --latency-s 0.05 --seed 21
    step simulate_short "$bin" simulate --out "$w/short.csv" --alpha-deg -1 --pings 600 --seed 3
    step simulate_second "$bin" simulate --out "$w/second.gsf" --alpha-deg 1.5 --seed 22
    step simulate_tiny "$bin" simulate --out "$w/tiny.csv" --alpha-deg 1.5 --pings 4 --beams 2 --seed 3
    step estimate "$bin" estimate "$w/line.gsf" --json estimate.json --partial "$w/line.partial"
    step estimate_tiny "$bin" estimate "$w/tiny.csv" --json estimate_tiny.json
    step estimate_joint "$bin" estimate "$w/line.gsf" --joint --json estimate_joint.json
    step estimate_robust "$bin" estimate "$w/short.csv" --metric robust --json estimate_robust.json
    step estimate_survey "$bin" estimate "$w/line.gsf" "$w/second.gsf" --json estimate_survey.json
    step partial_second "$bin" estimate "$w/second.gsf" --partial "$w/second.partial"
    step merge "$bin" merge "$w/line.partial" "$w/second.partial" --json merge.json
    step correct "$bin" correct "$w/line.gsf" --from estimate.json --out "$w/corrected.gsf"
    step report "$bin" report "$w/short.csv" --out "$w/report"
    [ -f "$w/report/summary.json" ] && cp "$w/report/summary.json" report_summary.json
    [ -f "$w/corrected.gsf" ] && sha256sum <"$w/corrected.gsf" >corrected.sha256
    [ -f "$w/line.partial" ] && sha256sum <"$w/line.partial" >line_partial.sha256
    if [ -n "$data" ] && [ -d "$data" ]; then
        local f base
        for f in "$data"/*.gsf; do
            base=$(basename "$f" .gsf)
            step "shared_${base}" "$bin" estimate "$f" --json "shared_${base}.json"
            step "shared_${base}_joint" "$bin" estimate "$f" --joint --json "shared_${base}_joint.json"
            step "shared_${base}_injected" "$bin" inject "$f" --alpha-deg 2 --out "$w/injected.gsf"
            step "shared_${base}_injected_estimate" "$bin" estimate "$w/injected.gsf" --json "shared_${base}_injected.json"
        done
    fi
    rm -rf "$w"
}

# A JSON file without its run-time records, keys sorted.
results_of() {
    jq -S 'walk(if type == "object" then del(.elapsed_s, .peak_resident_mib) else . end)' "$1"
}

compare() {
    local a=$1 b=$2 differ=0 f name
    for f in "$a"/*; do
        name=$(basename "$f")
        if [ ! -e "$b/$name" ]; then
            echo "only in $a: $name"
            differ=1
            continue
        fi
        case $name in
        *.json)
            if ! diff -q <(results_of "$f") <(results_of "$b/$name") >/dev/null; then
                echo "differs: $name"
                diff <(results_of "$f") <(results_of "$b/$name") | head -20
                differ=1
            fi
            ;;
        *.stdout)
            # The terminal summary names the elapsed time and the memory; those lines aside.
            if ! diff -q <(grep -v ' s\b\|MiB' "$f") <(grep -v ' s\b\|MiB' "$b/$name") >/dev/null; then
                echo "differs: $name"
                differ=1
            fi
            ;;
        *)
            if ! cmp -s "$f" "$b/$name"; then
                echo "differs: $name"
                diff "$f" "$b/$name" | head -10
                differ=1
            fi
            ;;
        esac
    done
    for f in "$b"/*; do
        [ -e "$a/$(basename "$f")" ] || {
            echo "only in $b: $(basename "$f")"
            differ=1
        }
    done
    [ $differ = 0 ] && echo "the same: $(ls "$a" | wc -l) outputs"
    return $differ
}

case ${1:-} in
run) [ $# = 3 ] || usage; run "$2" "$3" ;;
compare) [ $# = 3 ] || usage; compare "$2" "$3" ;;
*) usage ;;
esac
