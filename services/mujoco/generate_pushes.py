#!/usr/bin/env python3
"""Generate the planar-pushing dataset (training data of the learned pushing model).

Each row is one MuJoCo push of a cracker box by a rod (see push_scene.py for the scene
and the control convention): face is drawn uniformly from {0, 0.25, 0.5, 0.75}, side
uniformly from [-0.4, 0.4], distance uniformly from [0, 0.13] m, all from
numpy.random.default_rng(seed), so a seed gives the same file. The CSV has the header
face,side,distance,dx,dy,dtheta (floats at full precision, repr); (dx, dy, dtheta) is
the box's SE(2) change in its initial frame, dtheta in (-pi, pi]. A metadata file with
the same name and a .json suffix is written next to it.

    .venv/bin/python services/mujoco/generate_pushes.py [--count N] [--seed S] [--out CSV]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import push_scene  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = "config/models/pushing/pushes.csv"
HEADER = ("face", "side", "distance", "dx", "dy", "dtheta")


def sample_inputs(count: int, seed: int) -> list[tuple[float, float, float]]:
    """The (face, side, distance) of each push, deterministic for a seed."""
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, len(push_scene.FACES), size=count)
    sides = rng.uniform(-push_scene.SIDE_LIMIT, push_scene.SIDE_LIMIT, size=count)
    distances = rng.uniform(0.0, push_scene.DISTANCE_MAX, size=count)
    return [(push_scene.FACES[int(f)], float(s), float(d))
            for f, s, d in zip(faces, sides, distances)]


def write_csv(path: Path, rows) -> None:
    """Write rows of 6 floats under HEADER, full precision, atomically (tmp + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(HEADER)
        for row in rows:
            if len(row) != len(HEADER):
                raise ValueError(f"row has {len(row)} fields, expected {len(HEADER)}")
            w.writerow([repr(float(x)) for x in row])
    os.replace(tmp, path)


def read_csv(path: Path) -> list[tuple[float, ...]]:
    """Read a file written by write_csv; checks the header."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        if tuple(header) != HEADER:
            raise ValueError(f"{path}: header {header}, expected {list(HEADER)}")
        return [tuple(float(x) for x in row) for row in r]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=(
            "Generate planar pushes of a cracker box by a rod in MuJoCo (the training "
            "data of the learned pushing model). Each push draws face uniformly from "
            "{0, 0.25, 0.5, 0.75} (fraction of a turn of the face's outward normal from "
            "the box's +x axis), side uniformly from [-0.4, 0.4] (contact offset along "
            "the face, fraction of its length, counter-clockwise) and distance uniformly "
            "from [0, 0.13] m (rod travel after first contact), and records the box's "
            "SE(2) change (dx, dy, dtheta) in its initial frame. Writes the CSV and, "
            "next to it, a .json metadata file. Deterministic for a seed."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--count", type=int, default=1200, help="number of pushes (>= 1)")
    p.add_argument("--seed", type=int, default=0, help="random seed (>= 0)")
    p.add_argument("--out", default=DEFAULT_OUT,
                   help="output CSV (relative paths are taken from the repo root); "
                        "the metadata goes to the same path with a .json suffix")
    p.add_argument("--quiet", action="store_true", help="no progress counter on stderr")
    args = p.parse_args(argv)
    if args.count < 1:
        p.error(f"--count must be >= 1, got {args.count}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    out = Path(args.out)
    if not out.is_absolute():
        out = REPO / out
    if out.suffix.lower() != ".csv":
        p.error(f"--out must name a .csv file, got {args.out!r}")
    if out.exists() and out.is_dir():
        p.error(f"--out names a directory: {args.out!r}")
    args.out = out
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import mujoco

    model, data = push_scene.make_model()
    inputs = sample_inputs(args.count, args.seed)
    rows = []
    t0 = time.perf_counter()
    for i, (face, side, distance) in enumerate(inputs, 1):
        dx, dy, dtheta = push_scene.push(model, data, face, side, distance)
        rows.append((face, side, distance, dx, dy, dtheta))
        if not args.quiet and (i % 50 == 0 or i == args.count):
            el = time.perf_counter() - t0
            print(f"\rpush {i}/{args.count}  {el:6.1f} s  {i / el:6.1f} pushes/s",
                  end="" if i < args.count else "\n", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - t0
    write_csv(args.out, rows)

    disp = np.array([math.hypot(r[3], r[4]) for r in rows])
    dth = np.abs(np.array([r[5] for r in rows]))
    meta = {
        "generator": "services/mujoco/generate_pushes.py",
        "mujoco_version": mujoco.__version__,
        "numpy_version": np.__version__,
        "seed": args.seed,
        "count": args.count,
        "csv": args.out.name,
        "columns": list(HEADER),
        "box_size_m": list(push_scene.BOX_SIZE),
        "box_mass_kg": push_scene.BOX_MASS,
        "friction_box_table": push_scene.TABLE_FRICTION,
        "friction_rod_box": push_scene.PUSHER_FRICTION,
        "rod_radius_m": push_scene.ROD_RADIUS,
        "timestep_s": push_scene.TIMESTEP,
        "push_duration_s": push_scene.PUSH_DURATION,
        "standoff_m": push_scene.STANDOFF,
        "retract_m": push_scene.RETRACT,
        "settle_max_s": push_scene.SETTLE_MAX,
        "side_range": [-push_scene.SIDE_LIMIT, push_scene.SIDE_LIMIT],
        "distance_range_m": [0.0, push_scene.DISTANCE_MAX],
        "mean_push_displacement_m": float(disp.mean()),
        "max_push_displacement_m": float(disp.max()),
        "mean_abs_dtheta_rad": float(dth.mean()),
        "median_abs_dtheta_rad": float(np.median(dth)),
        "max_abs_dtheta_rad": float(dth.max()),
        "generation_time_s": round(elapsed, 2),
        "pushes_per_s": round(args.count / elapsed, 1),
    }
    meta_path = args.out.with_suffix(".json")
    tmp = meta_path.with_name(meta_path.name + ".tmp")
    tmp.write_text(json.dumps(meta, indent=2) + "\n")
    os.replace(tmp, meta_path)
    if not args.quiet:
        print(f"wrote {args.out} ({args.count} pushes, mean |(dx,dy)| {disp.mean():.4f} m, "
              f"mean |dtheta| {dth.mean():.4f} rad) and {meta_path.name} in {elapsed:.1f} s",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
