#!/usr/bin/env bash
# The braking margin's cost to the planners: `aura plan` on di_boxes, 5 s per run, six seeds,
# with and without --stop-margin 0.02, the two alternated so that machine drift hits both.
#   results/bench_planners/stop_margin/run.sh   (release build; writes runs.csv beside it)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
aura="${AURA:-target/release/aura}"
tmp="$(mktemp -d)"
echo "planner,seed,margin,iterations_per_second,first_solution_s,first_solution_iterations,cost" > "$here/runs.csv"
for planner in sst ao-rrt ao-est; do
  for seed in 0 1 2 3 4 5; do
    for margin in none 0.02; do
      extra=(); [ "$margin" = none ] || extra=(--stop-margin "$margin")
      out="$tmp/$planner-$seed-$margin"
      "$aura" plan --scene config/scenes/di_boxes.toml --planner "$planner" --time 5 --seed "$seed" \
        --quiet --out "$out" "${extra[@]}" || true
      python3 - "$out/plan.json" "$planner" "$seed" "$margin" >> "$here/runs.csv" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
f = lambda v: "" if v is None else v
print(",".join(str(x) for x in [sys.argv[2], sys.argv[3], sys.argv[4], round(j["iterations_per_second"]),
      f(j["first_solution_s"]), f(j["first_solution_iterations"]), f(j["cost"])]))
PY
    done
  done
done
rm -rf "$tmp"
python3 - "$here/runs.csv" <<'PY' | tee "$here/summary.txt"
import csv, statistics as st, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("di_boxes, 5 s per run, 6 seeds: medians without / with stop_margin 0.02")
for p in ["sst", "ao-rrt", "ao-est"]:
    def med(m, k):
        v = [float(r[k]) for r in rows if r["planner"] == p and r["margin"] == m and r[k]]
        return st.median(v) if v else float("nan"), len(v)
    out = [p]
    for k in ["iterations_per_second", "first_solution_s", "cost"]:
        (a, na), (b, nb) = med("none", k), med("0.02", k)
        out.append(f"{k} {a:.4g} / {b:.4g} ({b / a:.2f}x; solved {na}/{nb})" if k != "iterations_per_second" else f"{k} {a:.0f} / {b:.0f} ({b / a:.2f}x)")
    print("  ".join(out))
PY
