"""AURA bridge SDK: put your own simulator or robot behind an AURA group.

    import sys, aura_bridge

    class Plant:
        def start(self, scene):          # scene.json as a dict -> the start state
            ...
        def step(self, control, dt):     # apply control for dt s of plant time -> the new state
            ...

    sys.exit(aura_bridge.run(Plant()))

Optional: `hold(dt) -> state` and `safe_hold()` (docs/bridges.md). The wire layer (layouts,
service settings, `Member`) is `aura_bridge.bus`.
"""

from . import bus
from .bus import ProtocolError, log, monotonic_ns
from .runner import CONTROL_DIMS, PlantError, actuation_problem, checked_state, parse_args, run

__version__ = "0.1.0"
__all__ = ["run", "bus", "log", "monotonic_ns", "ProtocolError", "PlantError", "CONTROL_DIMS",
           "actuation_problem", "checked_state", "parse_args"]
