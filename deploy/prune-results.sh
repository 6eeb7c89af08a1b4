#!/usr/bin/env bash
# Shrinks an experiment directory to what results/ commits: per trial the scenario, the
# launch log and the run's summary.json and trajectory.csv. Dropped: pictures (they draw
# the whole tree, half a megabyte each), process logs, cycles.csv and the scene copy.
# trials.csv, summary.* and the experiment's pictures are kept as they are.
#   deploy/prune-results.sh results/cost
set -euo pipefail
dir="${1:?usage: deploy/prune-results.sh EXPERIMENT_DIR}"
[ -f "$dir/trials.csv" ] || { echo "$dir: no trials.csv (not an experiment directory)" >&2; exit 2; }
find "$dir/runs" -path '*/run/*' \( -name picture.svg -o -name cycles.csv -o -name scene.json \
    -o -name processes.csv \) -delete
find "$dir/runs" -type d -path '*/run/logs' -prune -exec rm -rf {} +
du -sh "$dir"
