#!/usr/bin/env bash
# Which control sources a strategy executes: the test-sized lockstep car and double
# integrator scenarios (plant noise on) once per seed, one row per run in sources.csv with
# the summary's control_sources (trajectory.csv's source column, counted). The replan-only
# ablation must show only planner and hold.
#   deploy/strategy-sources.sh [STRATEGY] [SEEDS] [OUT_DIR]   (default replan-only, 10, results/strategy_sources/STRATEGY)
# AURA_PROFILE=dev uses the dev build (lockstep runs are the same bits in either profile).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
strategy="${1:-replan-only}"
seeds="${2:-10}"
out="${3:-$here/results/strategy_sources/$strategy}"
profile="${AURA_PROFILE:-release}"
bin="$here/target/$([ "$profile" = dev ] && echo debug || echo "$profile")"
cargo build --profile "$profile" -p aura -p aura-supervisor -p aura-executor -p aura-replanner \
    -p aura-optimiser -p aura-synchroniser -p aura-sim-bridge >&2
mkdir -p "$out"
work="$(mktemp -d "${TMPDIR:-/tmp}/aura-sources.XXXXXX")"
trap 'rm -rf -- "$work"' EXIT
commit="$(git -C "$here" rev-parse --short=12 HEAD)$(git -C "$here" diff --quiet HEAD -- . ':!results' || echo +dirty)"
sources="optimised planner hold repair approach mppi"
echo "system,seed,strategy,exit,outcome,reached_goal,cycles,${sources// /,},commit" > "$out/sources.csv"
for scene in car_two_routes di_boxes; do
    for seed in $(seq 1 "$seeds"); do
        s="$work/$scene-$seed.toml"
        { echo "strategy = \"$strategy\""
          sed -e "s|^scene = \"\.\./\.\./|scene = \"$here/|" -e "s/^seed = .*/seed = $seed/" \
              -e "s/^name = .*/name = \"${scene}_$seed\"/" "$here/tests/scenarios/$scene.toml"; } > "$s"
        code=0
        AURA_NO_PROGRESS=1 "$bin/aura" launch "$s" --out "$work/run-$scene-$seed" > "$work/log" 2>&1 || code=$?
        python3 - "$work/run-$scene-$seed/summary.json" "$scene,$seed,$strategy,$code" "$sources" "$commit" >> "$out/sources.csv" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
counts = s.get("control_sources", {})
row = [sys.argv[2], str(s.get("outcome")), str(s["reached_goal"]).lower(), str(s["cycles"])]
row += [str(counts.get(name, 0)) for name in sys.argv[3].split()] + [sys.argv[4]]
print(",".join(row))
PY
    done
done
cat "$out/sources.csv"
