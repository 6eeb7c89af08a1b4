"""`run(plant)`: the whole bridge protocol around a user's plant (docs/bridges.md).

The plant is any object with
    start(scene) -> state           scene: the run's scene.json as a dict; state: floats
    step(control, dt) -> state      apply `control` for `dt` seconds of plant time
and optionally
    hold(dt) -> state               the synchroniser's hold (default: the last state)
    safe_hold() -> None             the executor's hold: stop now; never answered (default: nothing)

Everything else is done here, as the built-in bridge does it (common/runtime/src/bridge.rs):
the supervisor's arguments, joining the group, heartbeats, the checks of each actuation,
answers at their due time (realtime) or at once (lockstep), the stop order, SIGTERM and the
supervisor's death, and a loud non-zero exit with the reason on stderr.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import signal
import sys
import tomllib
from pathlib import Path

from . import bus
from .bus import log

# Control dimension of each system the Rust side knows (aura_model: System<NX, NU>); a
# scene of another system is checked only for finite numbers.
CONTROL_DIMS = {"kinematic_car": 2, "double_integrator": 3, "pushing": 3}


class PlantError(RuntimeError):
    """The plant returned something that cannot be sent (wrong length, NaN, not numbers)."""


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


def actuation_problem(a: bus.Actuation, nu: int | None, max_cycles: int) -> str | None:
    """validate.rs `Validate for Actuation`: why the executor's message cannot be used."""
    if a.header.cycle > max_cycles + 1:
        return f"header.cycle = {a.header.cycle}: beyond the cycle limit {max_cycles} + 1"
    if a.mode not in (bus.MODE_APPLY, bus.MODE_HOLD, bus.MODE_SAFE_HOLD):
        return f"mode = {a.mode}: not one of MODE_APPLY (0), MODE_HOLD (1), MODE_SAFE_HOLD (2)"
    hold = a.mode != bus.MODE_APPLY
    if not (hold and a.control.dim == 0):
        why = bus.vector_problem("control", a.control, nu if nu is not None else min(a.control.dim, bus.MAX_DIM))
        if why:
            return why
    d = a.duration_s
    if not math.isfinite(d) or d < 0 or (d == 0 and not hold) or d > 1e6:
        return f"duration_s = {d}: a duration must be {'0 or more' if hold else 'positive'} and at most 1e6 s"
    return None


def checked_state(what: str, state, nx: int) -> list[float]:
    """The plant's state as nx finite floats, or a PlantError naming `what` returned it."""
    try:
        values = [float(x) for x in state]
    except (TypeError, ValueError) as e:
        raise PlantError(f"{what} returned {state!r}, not a sequence of numbers: {e}") from e
    if len(values) != nx:
        raise PlantError(f"{what} returned {len(values)} numbers; the scene's state has {nx}")
    bad = [i for i, x in enumerate(values) if not math.isfinite(x)]
    if bad:
        raise PlantError(f"{what} returned a state with component {bad[0]} = {values[bad[0]]}")
    return values


def serve(plant, args: dict) -> str:
    """The protocol around `plant` for the group in `args`; "stopped" or "signalled"."""
    run_dir = Path(args["run_dir"])
    scenario = tomllib.loads((run_dir / "scenario.toml").read_text())
    scene = json.loads((run_dir / "scene.json").read_text())
    max_cycles = int(scenario["max_cycles"])
    nx, nu = len(scene["start"]), CONTROL_DIMS.get(scene["system"])
    last = checked_state("start(scene)", plant.start(scene), nx)
    hold = getattr(plant, "hold", None)
    safe_hold = getattr(plant, "safe_hold", None)
    config = scenario.get("iceoryx2_config")
    member = bus.Member(bus.BRIDGE, args["run_id"], args["prefix"], args["root"], str(run_dir / config) if config else None)
    try:
        actuation = member.inbox(bus.ACTUATION, bus.Actuation)
        out = member.outbox(bus.PLANT_STATE, bus.PlantState)
        log(f"INFO aura-bridge: {type(plant).__name__} on {scene['system']}, start {last}, pid {os.getpid()}")
        # Answers not yet due (realtime), in the order they fall due: a second actuation
        # within one interval must not replace the first one's answer.
        pending: list[tuple[int, bus.PlantState]] = []

        def step():
            nonlocal last
            while (a := actuation.receive()) is not None:
                received = bus.monotonic_ns()
                if not member.admit("an actuation", a.header, (bus.EXECUTOR,), actuation_problem(a, nu, max_cycles)):
                    continue
                cycle = a.header.cycle
                member.report(cycle, bus.HOP_ACTUATION, a.header.stamp_ns, received)
                if a.mode == bus.MODE_SAFE_HOLD:
                    log(f"WARN cycle={cycle} safe hold")
                    if safe_hold is not None:
                        safe_hold()
                    continue  # never answered
                if a.mode == bus.MODE_HOLD:
                    if hold is not None:
                        last = checked_state(f"cycle {cycle}: hold({a.duration_s})", hold(a.duration_s), nx)
                else:
                    control = a.control.values()
                    last = checked_state(f"cycle {cycle}: step({control}, {a.duration_s})", plant.step(control, a.duration_s), nx)
                member.report(cycle, bus.WHAT_WORK, received, bus.monotonic_ns(), done=1)
                msg = bus.PlantState(header=member.header(cycle), state=bus.Vector.of(last))
                at = sum(1 for due, _ in pending if due <= a.end_ns)
                pending.insert(at, (a.end_ns, msg))
            while pending and bus.monotonic_ns() >= pending[0][0]:
                _, msg = pending.pop(0)
                msg.header = member.header(msg.header.cycle)  # stamped when sent
                out.send(msg)
            if pending:
                return max(pending[0][0], 1), pending[0][1].header.cycle
            return None, 0

        return member.serve([actuation], step)
    finally:
        member.close()


def run(plant, argv: list[str] | None = None) -> int:
    """Runs `plant` as the group's bridge until the supervisor's stop, SIGTERM/SIGINT or the
    supervisor's death; returns the process exit code: 0 on a stop, 1 (the reason on
    stderr, which the supervisor keeps in RUN_DIR/logs/bridge.log) on anything else.

        sys.exit(aura_bridge.run(MyPlant()))
    """
    # The supervisor's death must end us too (as the Rust modules: parent-death SIGTERM).
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    supervisor = os.environ.get("AURA_SUPERVISOR_PID")
    if supervisor and supervisor.isdigit() and int(supervisor) != os.getppid():
        log("aura-bridge: no supervisor (parent exited)")
        return 1
    try:
        exit_ = serve(plant, parse_args(sys.argv[1:] if argv is None else argv))
    except SystemExit as e:
        log(f"aura-bridge: error: {e}")
        return 1
    except Exception as e:  # a protocol error, a plant error, anything else: loud and non-zero
        log(f"ERROR aura-bridge: error: {type(e).__name__}: {e}")
        return 1
    log(f"INFO exiting module=bridge exit={exit_}")
    return 0
