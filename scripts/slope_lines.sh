#!/usr/bin/env bash
# Along-track slopes must not pose as a lever arm (issue of the terrain at the footprints):
# 20 simulated lines, flat seafloor with an along-track slope of 0.1–1% of either sign, 20–150 m
# deep, α over ±3°, no lever arm error; `estimate --joint` on each. Prints one row a line and
# how many report a lever arm component as present (the answer should be none).
# Usage: scripts/slope_lines.sh [path/to/mrualign]
set -euo pipefail
bin=${1:-target/release/mrualign}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
depths=(20 24 28 33 38 44 51 59 68 79 91 100 106 113 120 127 134 140 145 150)
printf '%-5s %7s %9s %8s %10s %10s %10s  %s\n' line depth_m slope_pct alpha dx_m dy_m dz_m present

for i in $(seq 0 19); do
    depth=${depths[$i]}
    slope=$(python3 -c "print(((-1) ** $i) * (0.001 + 0.009 * $i / 19))")
    alpha=$(python3 -c "print(round(3.0 * ((($i * 7) % 11) / 5.0 - 1.0), 3))")
    "$bin" simulate --out "$dir/l.gsf" --terrain flat --slope-along "$slope" --depth "$depth" \
        --pings 1200 --seed $((40 + i)) --alpha-deg "$alpha" >/dev/null
    "$bin" estimate "$dir/l.gsf" --joint --json "$dir/j.json" >/dev/null
    python3 - "$dir/j.json" "$i" "$depth" "$slope" "$alpha" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
p = {q["name"]: q for q in e["parameters"]}
print("%-5s %7s %9.3f %8s %10.4f %10.4f %10.4f  %s" % (sys.argv[2], sys.argv[3], 100 * float(sys.argv[4]),
      sys.argv[5], p["lever_dx_m"]["value"], p["lever_dy_m"]["value"], p["lever_dz_m"]["value"],
      ",".join(e["present"]) or "none"))

PY

done 2>&1 | tee "$dir/rows"
n_lever=$(awk 'NR > 1 && /lever_d/' "$dir/rows" | wc -l)
echo "lines reporting a lever arm component as present: $n_lever of 20"
