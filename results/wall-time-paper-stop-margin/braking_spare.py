"""How close each trial's states came to being unable to brake clear of the obstacles.

For every cycle of every trial's trajectory.csv: the spare braking clearance of a state is
the distance from its full-braking box (each axis at the full deceleration, as
DoubleIntegrator::stopping_box) to the nearest obstacle, minus the robot's radius, or to
the nearest bound; below 0 the robot cannot brake to a stop clear of everything. Printed
per run directory: the smallest and the median of the trials' minima, for the planned
states (the `nominal` columns of cycles driven by a plan or a recovery control) and for the
observed ones.
  python3 results/wall-time-paper-stop-margin/braking_spare.py config/scenes/di_boxes.toml DIR...
"""
import csv
import glob
import math
import statistics
import sys
import tomllib


def spare(x, scene):
    (amin, amax), r = scene["dynamics"]["acceleration"], scene["robot_radius"]
    lo, hi = list(x[:3]), list(x[:3])
    for i in range(3):
        v = x[3 + i]
        if v > 0:
            hi[i] += v * v / (2 * -amin)
        elif v < 0:
            lo[i] -= v * v / (2 * amax)
    best = min(min(lo[i] - scene["bounds"]["min"][i], scene["bounds"]["max"][i] - hi[i]) for i in range(3))
    for o in scene.get("obstacles", []):
        b = o["box"]
        gap = math.sqrt(sum(max(b["min"][i] - hi[i], lo[i] - b["max"][i], 0) ** 2 for i in range(3)))
        best = min(best, gap - r)
    return best


def main():
    scene = tomllib.load(open(sys.argv[1], "rb"))
    for d in sys.argv[2:]:
        planned, observed = [], []
        for f in sorted(glob.glob(f"{d}/trial-*/run/trajectory.csv")):
            rows = list(csv.DictReader(open(f)))
            state = lambda row, col: [float(row[f"{col}{i}"]) for i in range(6)]
            planned.append(min(spare(state(row, "nominal"), scene) for row in rows if row["source"] != "2"))
            observed.append(min(spare(state(row, "x"), scene) for row in rows))
        for name, v in [("planned", planned), ("observed", observed)]:
            print(f"{d}: {len(v)} trials, {name} states: smallest spare {min(v):.4f} m, median of the trials' "
                  f"minima {statistics.median(v):.4f} m, trials with a state that cannot brake clear: "
                  f"{sum(m < 0 for m in v)}")


main()
