#!/bin/sh
# Started as a program, this file re-runs itself with the repository's .venv python (the
# line below is a shell command to sh and a string to Python).
''''exec "$(dirname "$0")/../../.venv/bin/python" "$0" "$@" # '''

# The MuJoCo car bridge: the plant of a kinematic-car scenario is a MuSHR-like car in MuJoCo
# (car_model.py) instead of the built-in nominal model + noise. It speaks the built-in
# bridge's protocol (common/runtime/src/bridge.rs) exactly: the same services, messages,
# heartbeats, reports and clock behaviour, so no other process can tell the two apart.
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

import ctypes
import json
import math
import os
import signal
import sys
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bus  # noqa: E402
from bus import log  # noqa: E402

# How long a safe hold may take to brake the car to rest, and what counts as rest.
BRAKE_MAX_S = 1.0
REST_SPEED = 1e-3  # m/s


def parse_args(argv: list[str]) -> dict:
    """service.rs `ServiceArgs::parse`: four flags, each with a value."""
    flags = {"--run-dir": "run_dir", "--run-id": "run_id", "--prefix": "prefix", "--root": "root"}
    if len(argv) % 2:
        raise SystemExit(f"{argv[-1]} needs a value")
    out = {}
    for flag, value in zip(argv[::2], argv[1::2]):
        if flag not in flags:
            raise SystemExit(f"unknown argument {flag}")
        out[flags[flag]] = value
    missing = [f for f, k in flags.items() if k not in out]
    if missing:
        raise SystemExit(f"missing {missing[0]} (this program is started by aura-supervisor)")
    out["run_id"] = int(out["run_id"])
    return out


def actuation_problem(a: bus.Actuation, nu: int, max_cycles: int) -> str | None:
    """validate.rs `Validate for Actuation`: why the executor's message cannot be used."""
    if a.header.cycle > max_cycles + 1:
        return f"header.cycle = {a.header.cycle}: beyond the cycle limit {max_cycles} + 1"
    if a.mode not in (bus.MODE_APPLY, bus.MODE_HOLD, bus.MODE_SAFE_HOLD):
        return f"mode = {a.mode}: not one of MODE_APPLY (0), MODE_HOLD (1), MODE_SAFE_HOLD (2)"
    hold = a.mode != bus.MODE_APPLY
    if not (hold and a.control.dim == 0):
        why = bus.vector_problem("control", a.control, nu)
        if why:
            return why
    d = a.duration_s
    if not math.isfinite(d) or d < 0 or (d == 0 and not hold) or d > 1e6:
        return f"duration_s = {d}: a duration must be {'0 or more' if hold else 'positive'} and at most 1e6 s"
    return None


class Plant:
    """The MuJoCo car behind the bus: what each actuation mode does to it."""

    def __init__(self, start: list[float]):
        import car_model  # MuJoCo loads here, after the arguments are known to be good

        self.car = car_model.Car()
        self.car.place(*start)
        self.steer = 0.0

    def apply(self, v: float, delta: float, seconds: float) -> None:
        self.steer = delta
        self.car.control(v, delta)
        self.car.step(seconds)

    def hold(self, seconds: float) -> None:
        """The synchroniser's hold: no drive for the interval; the car brakes (its speed
        from the last interval does not vanish at once, as it does in the kinematic model)."""
        self.apply(0.0, self.steer, seconds)

    def safe_hold(self) -> None:
        """The executor's hold: stop the car now, wherever it comes to rest."""
        self.car.control(0.0, self.steer)
        t = 0.0
        while abs(self.car.speed()) > REST_SPEED and t < BRAKE_MAX_S:
            self.car.step(0.02)
            t += 0.02

    def state(self) -> list[float]:
        return [float(x) for x in self.car.state()]


def serve(args: dict) -> str:
    run_dir = Path(args["run_dir"])
    scenario = tomllib.loads((run_dir / "scenario.toml").read_text())
    scene = json.loads((run_dir / "scene.json").read_text())
    if scene["system"] != "kinematic_car":
        raise bus.ProtocolError(f"this bridge simulates the kinematic car, not a {scene['system']}")
    nx, nu, max_cycles = 3, 2, int(scenario["max_cycles"])
    plant = Plant(scene["start"])
    config = scenario.get("iceoryx2_config")
    member = bus.Member(
        bus.BRIDGE,
        args["run_id"],
        args["prefix"],
        args["root"],
        str(run_dir / config) if config else None,
    )
    actuation = member.inbox(bus.ACTUATION, bus.Actuation)
    out = member.outbox(bus.PLANT_STATE, bus.PlantState)
    import mujoco

    log(f"INFO mujoco car bridge: MuJoCo {mujoco.__version__}, start {plant.state()}, pid {os.getpid()}")
    # Answers not yet due (realtime), in the order they fall due.
    pending: list[tuple[int, bus.PlantState]] = []

    def step():
        while (a := actuation.receive()) is not None:
            received = bus.monotonic_ns()
            if not member.admit("an actuation", a.header, (bus.EXECUTOR,), actuation_problem(a, nu, max_cycles)):
                continue
            cycle = a.header.cycle
            member.report(cycle, bus.HOP_ACTUATION, a.header.stamp_ns, received)
            if a.mode == bus.MODE_SAFE_HOLD:
                log(f"WARN cycle={cycle} safe hold")
                plant.safe_hold()
                continue
            if a.mode == bus.MODE_HOLD:
                plant.hold(a.duration_s)
            else:
                v, delta = a.control.v[0], a.control.v[1]
                plant.apply(v, delta, a.duration_s)
            member.report(cycle, bus.WHAT_WORK, received, bus.monotonic_ns(), done=1)
            msg = bus.PlantState(header=member.header(cycle), state=bus.Vector.of(plant.state()))
            at = sum(1 for due, _ in pending if due <= a.end_ns)
            pending.insert(at, (a.end_ns, msg))
        while pending and bus.monotonic_ns() >= pending[0][0]:
            _, msg = pending.pop(0)
            msg.header = member.header(msg.header.cycle)  # stamped when sent
            out.send(msg)
        if pending:
            return max(pending[0][0], 1), pending[0][1].header.cycle
        return None, 0

    try:
        return member.serve([actuation], step)
    finally:
        member.close()


def main() -> int:
    # The supervisor's death must end us too (as the Rust modules: parent-death SIGTERM).
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    supervisor = os.environ.get("AURA_SUPERVISOR_PID")
    if supervisor and supervisor.isdigit() and int(supervisor) != os.getppid():
        log("aura-bridge: no supervisor (parent exited)")
        return 1
    try:
        exit_ = serve(parse_args(sys.argv[1:]))
    except SystemExit as e:
        log(f"aura-bridge: error: {e}")
        return 1
    except Exception as e:  # a protocol error, or anything else: loud and non-zero
        log(f"ERROR aura-bridge: error: {type(e).__name__}: {e}")
        return 1
    log(f"INFO exiting module=bridge exit={exit_}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
