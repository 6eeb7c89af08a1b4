#!/bin/sh
# Started as a program, this file re-runs itself with the repository's .venv python (the
# line below is a shell command to sh and a string to Python).
''''exec "$(dirname "$0")/../../.venv/bin/python" "$0" "$@" # '''

# The MuJoCo plant of the tracking experiment (`aura experiment tracking --environment
# mujoco`): the same simulations as the bridges (car_bridge.Plant, push_bridge.Plant), driven
# over stdin/stdout instead of the bus, because a trial puts the plant back at its start
# for each method. One JSON object per line each way; the first line in is the scene
# (the neutral JSON of aura's Scene), then:
#
#   {"reset": [x, ...]}                 -> {"state": [...]}   the plant at rest at x
#   {"apply": [u, ...], "seconds": dt}  -> {"state": [...]}   one control interval
#
# First it says {"ready": system} once its plant is built, or {"error": "..."} and exits 1.
# Anything else, or a failure, answers {"error": "..."} and exits 1. End of input exits 0.

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def make_plant(scene: dict):
    """The bridge's plant for the scene's system, and how to put it at a state."""
    system = scene["system"]
    if system == "kinematic_car":
        import car_bridge

        plant = car_bridge.Plant()
        plant.start(scene)

        def reset(x):
            plant.car.place(*x)
            plant.steer = 0.0

        return plant, reset, 2
    if system == "pushing":
        import push_bridge
        import push_scene

        plant = push_bridge.Plant()
        plant.start(scene)

        def reset(x):
            push_scene.place_box(plant.model, plant.data, *x)

        return plant, reset, 3
    raise ValueError(f"no MuJoCo plant for the system `{system}` (kinematic_car and pushing have one)")


def numbers(value, n: int, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n or not all(isinstance(v, (int, float)) for v in value):
        raise ValueError(f"{what} must be a list of {n} numbers, got {value!r}")
    return [float(v) for v in value]


def answer(out, message: dict) -> None:
    out.write(json.dumps(message) + "\n")
    out.flush()


def serve(scene: dict, lines, out) -> int:
    try:
        plant, reset, nu = make_plant(scene)
    except Exception as e:
        answer(out, {"error": f"{type(e).__name__}: {e}"})
        return 1
    answer(out, {"ready": scene["system"]})
    nx = len(scene["start"])
    for line in lines:
        if not line.strip():
            continue
        try:
            request = json.loads(line)
            if "reset" in request:
                reset(numbers(request["reset"], nx, "reset"))
            elif "apply" in request:
                seconds = float(request.get("seconds", scene["control_duration"]))
                plant.step(numbers(request["apply"], nu, "apply"), seconds)
            else:
                raise ValueError(f"unknown request {line.strip()!r}: expected `reset` or `apply`")
            answer(out, {"state": plant.state()})
        except Exception as e:  # answered, then fatal: the caller names it
            answer(out, {"error": f"{type(e).__name__}: {e}"})
            return 1
    return 0


def main(argv: list[str]) -> int:
    if argv:
        print("usage: plant_server.py  (the scene, then requests, one JSON line each on stdin)", file=sys.stderr)
        return 2
    try:
        scene = json.loads(sys.stdin.readline())
    except json.JSONDecodeError as e:
        answer(sys.stdout, {"error": f"the first line is not a scene: {e}"})
        return 1
    return serve(scene, sys.stdin, sys.stdout)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
