#!/bin/sh
# Started as a program, this file re-runs itself with the repository's .venv python (the
# line below is a shell command to sh and a string to Python).
''''exec "$(dirname "$0")/../../.venv/bin/python" "$0" "$@" # '''

# The MuJoCo pushing bridge: the plant of a pushing scenario is the MuJoCo scene the learned
# model was trained on (push_scene.py: a cracker box on a table, pushed by a rod) instead of
# the built-in learned model + Gaussian noise. It speaks the built-in bridge's protocol
# (common/runtime/src/bridge.rs, docs/bridges.md) through the bridge SDK (aura_bridge), as car_bridge.py.
#
# Per applied control (face, side, distance), in the box's frame at its CURRENT pose: one push
# (push_scene.push_from: the rod 5 mm off that face wherever the box lies, the 2 s stroke, the
# retreat, the box settling), and the answer is the box's settled pose (x, y, theta). The
# control is clamped as the Rust model clamps it (face snapped to the nearest of the four,
# side to +-0.4, distance to [0, 0.13] m); an interval shorter than the scene's
# control_duration pushes that fraction of the distance. A hold lets the interval pass with
# the rod still; a safe hold has nothing to stop (the rod has already backed off) and is
# not answered. Timing, heartbeats, stop and errors: as car_bridge.py.
#
# Started by aura-supervisor with --run-dir DIR --run-id N --prefix P --root R; a scenario
# names it as  bridge = ["../../services/mujoco/push_bridge.py"]  (see docs/bridges.md).

import sys
from pathlib import Path

here = Path(__file__).resolve().parent
# The SDK of this checkout first (pip install services/bridge-sdk/python puts it in a venv).
sys.path[:0] = [str(here), str(here.parent / "bridge-sdk" / "python")]
import aura_bridge  # noqa: E402

FACES = (0.0, 0.25, 0.5, 0.75)


def clamp_control(control: list[float], side: list[float], distance: list[float]) -> tuple[float, float, float]:
    """pushing.rs `clamp_control`: the face clamped to [0, 0.75] and snapped to the nearest
    of FACES, side and distance clamped to the scene's bounds."""
    f = min(max(control[0], FACES[0]), FACES[-1])
    face = min(FACES, key=lambda c: abs(f - c))
    s = min(max(control[1], side[0]), side[1])
    d = min(max(control[2], distance[0]), distance[1])
    return face, s, d


class Plant:
    """The MuJoCo pushing scene behind the bus: what each actuation mode does to the box."""

    def start(self, scene: dict) -> list[float]:
        if scene["system"] != "pushing":
            raise aura_bridge.ProtocolError(f"this bridge simulates the pushing system, not {scene['system']}")
        import mujoco
        import push_scene  # MuJoCo loads here, after the arguments are known to be good

        self.scene = push_scene
        self.model, self.data = push_scene.make_model()
        dyn = scene.get("dynamics", {})
        self.side = [max(v, -push_scene.SIDE_LIMIT) if i == 0 else min(v, push_scene.SIDE_LIMIT)
                     for i, v in enumerate(dyn.get("side", [-push_scene.SIDE_LIMIT, push_scene.SIDE_LIMIT]))]
        self.distance = [max(v, 0.0) if i == 0 else min(v, push_scene.DISTANCE_MAX)
                         for i, v in enumerate(dyn.get("distance", [0.0, push_scene.DISTANCE_MAX]))]
        self.push_s = float(scene.get("control_duration", 1.0))
        push_scene.place_box(self.model, self.data, *scene["start"])
        aura_bridge.log(f"INFO mujoco push bridge: MuJoCo {mujoco.__version__}, start {self.state()}")
        return self.state()

    def step(self, control: list[float], seconds: float) -> list[float]:
        face, side, distance = clamp_control(control, self.side, self.distance)
        distance *= min(1.0, seconds / self.push_s)
        self.scene.push_from(self.model, self.data, face, side, distance)
        return self.state()

    def hold(self, seconds: float) -> list[float]:
        """The synchroniser's hold: no push for the interval, the rod held still."""
        self.scene.rest(self.model, self.data, min(seconds, 1.0))
        return self.state()

    def safe_hold(self) -> None:
        """The executor's hold: a push always ends with the rod backed off and the box at
        rest, so there is nothing to stop."""

    def state(self) -> list[float]:
        return list(self.scene.box_pose(self.model, self.data))


if __name__ == "__main__":
    sys.exit(aura_bridge.run(Plant()))
