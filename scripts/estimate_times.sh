#!/usr/bin/env bash
# The wall-clock times of the three estimates a careful user runs, from the command line, on
# one line: `estimate`, `estimate --joint` and `estimate --metric robust`, each run RUNS times,
# the three one after the other in turn (a machine that slows down slows all three alike), with
# each one's median and its ratio to least squares. Reading the file is in every time, as it
# is for the user.
#
#   bash scripts/estimate_times.sh [BINARY] [LINE] [RUNS]
#
# BINARY defaults to target/release/mrualign, RUNS to 9. Without LINE, the default simulated
# line (`simulate --alpha-deg 1.5 --roll-scale 0.02 --latency-s 0.05 --seed 21`: 2,400 pings
# × 126 beams) is written to a temporary folder first.
set -euo pipefail

bin=${1:-target/release/mrualign}
line=${2:-}
runs=${3:-9}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ -z "$line" ]; then
    line=$tmp/line.gsf
    "$bin" simulate --alpha-deg 1.5 --roll-scale 0.02 --latency-s 0.05 --seed 21 --out "$line" >/dev/null
fi

for _ in $(seq "$runs"); do
    for name in least_squares joint robust; do
        case $name in
            least_squares) args=() ;;
            joint) args=(--joint) ;;
            robust) args=(--metric robust) ;;
        esac
        start=$(date +%s%N)
        "$bin" estimate "$line" "${args[@]}" >/dev/null 2>"$tmp/stderr" || {
            cat "$tmp/stderr" >&2
            exit 1
        }
        end=$(date +%s%N)
        echo "$name $(((end - start) / 1000))" >>"$tmp/times"
    done
done

median() { grep "^$1 " "$tmp/times" | cut -d' ' -f2 | sort -n | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}'; }
ls=$(median least_squares)
for name in least_squares joint robust; do
    m=$(median "$name")
    all=$(grep "^$name " "$tmp/times" | cut -d' ' -f2 | sort -n | awk '{printf "%.3f ", $1 / 1e6}')
    awk -v n="$name" -v m="$m" -v ls="$ls" -v all="$all" -v r="$runs" \
        'BEGIN {printf "%-14s median %.3f s of %d (%.2f× least squares): %s\n", n, m / 1e6, r, m / ls, all}'
done
