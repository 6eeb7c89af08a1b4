#!/usr/bin/env bash
# AO-RRT first solutions over 16 seeds, 40 000 iterations each: "scene seed first_solution_iterations cost_at_40k"
#   results/bench_planners/ao_rrt_stalled_goal/first_solutions.sh [AURA_BINARY] > OUT.txt
bin=${1:-target/release/aura}
for scene in di_boxes car_two_routes; do
  for s in $(seq 0 15); do
    $bin plan --scene config/scenes/$scene.toml --planner ao-rrt --seed $s --iterations 40000 --out /tmp/aorrt/$scene-$s --quiet >/dev/null 2>&1
    python3 -c "import json;d=json.load(open('/tmp/aorrt/$scene-$s/plan.json'));print('$scene',$s,d['first_solution_iterations'],round(d['cost'],3) if d['cost'] else None)"
  done
done
