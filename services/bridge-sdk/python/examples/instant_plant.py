"""A plant that returns at once: what `aura bench bridge` times is then the Python SDK's own
cost per round trip (docs/bridges.md, results/bridge_roundtrip/)."""
import sys

import aura_bridge


class Instant:
    def start(self, scene):
        self.x = list(scene["start"])
        return self.x

    def step(self, control, dt):
        return self.x


if __name__ == "__main__":
    sys.exit(aura_bridge.run(Instant()))
