#!/usr/bin/env bash
# The GPU engine's figures on a real device: beam-candidate evaluations per second for
# 10⁷ beams × 1001 candidates with the data resident (the upload of the beams and of the
# candidates' coefficient differences timed apart from the sweep), the CPU engine of the
# same machine beside it, and the time of a whole estimate of a simulated line on each.
# Writes JSON and a log under $OUT (default out/device). PEAK_TFLOPS: the card's FP32 peak,
# for the fraction of it the sweep reaches (default 66.9, an H100 SXM at boost clock).
# PINGS and LINE_PINGS shrink the two problems for a trial run.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/device}
PEAK_TFLOPS=${PEAK_TFLOPS:-66.9}
PINGS=${PINGS:-79366}
LINE_PINGS=${LINE_PINGS:-24000}
mkdir -p "$OUT"
exec > >(tee "$OUT/log.txt") 2>&1

command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,clocks.max.sm,memory.total --format=csv || true
cargo build --release --locked
BIN=target/release/mrualign

# 79366 pings × 126 beams = 1.0000e7 beams.
$BIN bench --backend gpu --pings "$PINGS" --beams 126 --candidates 1001 --repeat 5 --json "$OUT/bench_gpu.json"
$BIN bench --backend cpu --pings "$PINGS" --beams 126 --candidates 1001 --repeat 1 --json "$OUT/bench_cpu.json"

# A whole estimate: a simulated line of LINE_PINGS pings × 126 beams, 1001 candidates.
$BIN simulate --pings "$LINE_PINGS" --out "$OUT/line.csv"
for backend in gpu cpu; do
    start=$(date +%s%N)
    $BIN estimate "$OUT/line.csv" --backend "$backend" --bootstrap 200 --json "$OUT/estimate_$backend.json"
    echo "estimate --backend $backend: $(( ($(date +%s%N) - start) / 1000000 )) ms wall, reading the line included"
done
$BIN estimate "$OUT/line.csv" --backend gpu --metric robust --alpha-range -5:5:0.05 --bootstrap 200 \
    --json "$OUT/estimate_gpu_robust.json"

# The least-squares kernel does 10 fused multiply-adds and 1 add per beam and candidate
# (6 for Δε, 4 sums of products, 1 sum): 21 FP32 operations.
python3 - "$OUT/bench_gpu.json" "$PEAK_TFLOPS" <<'PY'
import json, sys
row = json.load(open(sys.argv[1]))[0]
rate, peak = row["beam_candidate_evals_per_s"], float(sys.argv[2]) * 1e12
print(f"{row['backend']}: {rate:.3e} evaluations/s = {21 * rate / 1e12:.2f} TFLOP/s "
      f"= {100 * 21 * rate / peak:.1f}% of {peak / 1e12:.1f} TFLOP/s FP32; "
      f"upload: beams {row['upload_beams_s']:.3f} s, candidates {row['upload_candidates_s']:.3f} s")
PY
