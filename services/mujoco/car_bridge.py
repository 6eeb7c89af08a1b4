#!/bin/sh
# Started as a program, this file re-runs itself with the repository's .venv python (the
# line below is a shell command to sh and a string to Python).
''''exec "$(dirname "$0")/../../.venv/bin/python" "$0" "$@" # '''

# The MuJoCo car bridge: the plant of a kinematic-car scenario is a MuSHR-like car in MuJoCo
# (car_model.py) instead of the built-in nominal model + noise. It speaks the built-in
# bridge's protocol (common/runtime/src/bridge.rs) exactly, through the bridge SDK
# (aura_bridge.run: the same services, messages, heartbeats, reports and clock behaviour),
# so no other process can tell the two apart.
#
# Per actuation from the executor: refuse it if it is not valid (counted and reported, as
# the built-in does); a safe hold brakes the car to rest and is not answered; a hold brakes
# for the interval; an applied control (v, delta) is held for duration_s of simulated time.
# The answer (the rear axle's (x, y, theta)) is published at once in lockstep (end_ns = 0)
# and at end_ns on CLOCK_MONOTONIC in realtime. It exits 0 on the supervisor's stop or
# SIGTERM, and non-zero, with the reason on stderr, on any protocol error (another layout
# version, service settings or types the bus refuses, a failed send).
#
# Started by aura-supervisor with --run-dir DIR --run-id N --prefix P --root R; a scenario
# names it as  bridge = ["../../services/mujoco/car_bridge.py"]  (see docs/bridges.md).

import sys
from pathlib import Path

here = Path(__file__).resolve().parent
# The SDK of this checkout first (pip install services/bridge-sdk/python puts it in a venv).
sys.path[:0] = [str(here), str(here.parent / "bridge-sdk" / "python")]
import aura_bridge  # noqa: E402

# How long a safe hold may take to brake the car to rest, and what counts as rest.
BRAKE_MAX_S = 1.0
REST_SPEED = 1e-3  # m/s


class Plant:
    """The MuJoCo car behind the bus: what each actuation mode does to it."""

    def start(self, scene: dict) -> list[float]:
        if scene["system"] != "kinematic_car":
            raise aura_bridge.ProtocolError(f"this bridge simulates the kinematic_car system, not {scene['system']}")
        import car_model  # MuJoCo loads here, after the arguments are known to be good
        import mujoco

        self.car = car_model.Car()
        self.car.place(*scene["start"])
        self.steer = 0.0
        aura_bridge.log(f"INFO mujoco car bridge: MuJoCo {mujoco.__version__}, start {self.state()}")
        return self.state()

    def step(self, control: list[float], seconds: float) -> list[float]:
        v, delta = control[0], control[1]
        self.steer = delta
        self.car.control(v, delta)
        self.car.step(seconds)
        return self.state()

    def hold(self, seconds: float) -> list[float]:
        """The synchroniser's hold: no drive for the interval; the car brakes (its speed
        from the last interval does not vanish at once, as it does in the kinematic model)."""
        return self.step([0.0, self.steer], seconds)

    def safe_hold(self) -> None:
        """The executor's hold: stop the car now, wherever it comes to rest."""
        self.car.control(0.0, self.steer)
        t = 0.0
        while abs(self.car.speed()) > REST_SPEED and t < BRAKE_MAX_S:
            self.car.step(0.02)
            t += 0.02

    def state(self) -> list[float]:
        return [float(x) for x in self.car.state()]


if __name__ == "__main__":
    sys.exit(aura_bridge.run(Plant()))
