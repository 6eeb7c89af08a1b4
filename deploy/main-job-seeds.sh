#!/usr/bin/env bash
# The main job over seeds: `aura launch SCENARIO` once per seed (default
# config/scenarios/car_two_routes.toml, seeds 1..10), one row per run in seeds.csv:
# outcome, cycles, executed cost against the first plan's, tracking error, fallbacks.
#   deploy/main-job-seeds.sh [OUT_DIR] [SCENARIO] [SEEDS]   (default results/main_job)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$here/results/main_job}"
scenario="${2:-$here/config/scenarios/car_two_routes.toml}"
seeds="${3:-10}"
cargo build --release -p aura -p aura-supervisor -p aura-executor -p aura-replanner \
    -p aura-optimiser -p aura-synchroniser -p aura-sim-bridge -p aura-mppi-service >&2
mkdir -p "$out"
# A number from summary.json (flat keys only; null when absent).
field() { grep -o "\"$2\": [^,}]*" "$1" | head -1 | sed 's/.*: //; s/"//g'; }
commit="$(git -C "$here" rev-parse --short=12 HEAD)$(git -C "$here" diff --quiet HEAD -- . ':!results' || echo +dirty)"
echo "seed,outcome,cycles,cost,first_plan_cost,cost_below_first_plan,mean_tracking_error,fallbacks,restart_plans,wall_time_s,commit" > "$out/seeds.csv"
below=0
for seed in $(seq 1 "$seeds"); do
    dir="$out/seed-$seed"
    mkdir -p "$dir"
    sed -e "s|^scene = \"\.\./scenes/|scene = \"$(dirname "$scenario")/../scenes/|" -e "s/^seed = .*/seed = $seed/" \
        "$scenario" > "$dir/scenario.toml"
    AURA_NO_PROGRESS=1 "$here/target/release/aura" launch "$dir/scenario.toml" --out "$dir/run" --replace \
        > "$dir/launch.log" 2>&1 || true
    s="$dir/run/summary.json"
    cost=$(field "$s" cost); first=$(field "$s" first_plan_cost)
    better=$(awk -v a="$cost" -v b="$first" 'BEGIN { print (b != "null" && a + 0 < b + 0) ? "true" : "false" }')
    [ "$better" = true ] && below=$((below + 1))
    echo "$seed,$(field "$s" outcome),$(field "$s" cycles),$cost,$first,$better,$(field "$s" mean_tracking_error),$(field "$s" fallbacks),$(field "$s" restart_plans),$(field "$s" wall_time_s),$commit" >> "$out/seeds.csv"
    # Keep the records, not the logs: the run is in seeds.csv and trajectory.csv.
    # The picture (half a megabyte: it draws the tree) only for the first seed.
    rm -rf "$dir/run/logs"
    if [ "$seed" -gt 1 ]; then rm -f "$dir/run/picture.svg"; fi
done
echo "executed cost below the first plan's on $below of $seeds seeds ($out/seeds.csv)"
