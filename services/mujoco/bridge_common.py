"""What every MuJoCo bridge shares (car_bridge.py, push_bridge.py): the supervisor's
arguments, the body checks of an actuation, the serve loop of the built-in bridge's protocol
around a plant, and the process's entry point (parent-death signal, loud non-zero exits).

A plant is an object with `apply(control, seconds)`, `hold(seconds)`, `safe_hold()` and
`state()`; see docs/bridges.md for what each mode means.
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

import bus
from bus import log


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


def serve(args: dict, system: str, nu: int, make_plant, banner: str) -> str:
    """Runs the protocol around the plant `make_plant(scene)` for a scene of `system` with
    nu controls; `banner` names the bridge in its first log line."""
    run_dir = Path(args["run_dir"])
    scenario = tomllib.loads((run_dir / "scenario.toml").read_text())
    scene = json.loads((run_dir / "scene.json").read_text())
    if scene["system"] != system:
        raise bus.ProtocolError(f"this bridge simulates the {system} system, not {scene['system']}")
    max_cycles = int(scenario["max_cycles"])
    plant = make_plant(scene)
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

    log(f"INFO {banner}: MuJoCo {mujoco.__version__}, start {plant.state()}, pid {os.getpid()}")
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
                plant.apply(a.control.values(), a.duration_s)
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


def main(serve_args) -> int:
    """The process: `serve_args(args)` with the supervisor's arguments; 0 on a stop, 1 with
    the reason on stderr on anything else."""
    # The supervisor's death must end us too (as the Rust modules: parent-death SIGTERM).
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    supervisor = os.environ.get("AURA_SUPERVISOR_PID")
    if supervisor and supervisor.isdigit() and int(supervisor) != os.getppid():
        log("aura-bridge: no supervisor (parent exited)")
        return 1
    try:
        exit_ = serve_args(parse_args(sys.argv[1:]))
    except SystemExit as e:
        log(f"aura-bridge: error: {e}")
        return 1
    except Exception as e:  # a protocol error, or anything else: loud and non-zero
        log(f"ERROR aura-bridge: error: {type(e).__name__}: {e}")
        return 1
    log(f"INFO exiting module=bridge exit={exit_}")
    return 0
