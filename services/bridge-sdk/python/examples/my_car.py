"""A kinematic car as an AURA bridge, written only against aura_bridge (docs/bridges.md)."""
import math
import sys

import aura_bridge


class Car:
    def start(self, scene):
        self.wheelbase = scene["dynamics"]["wheelbase"]
        self.x, self.y, self.th = scene["start"]
        return [self.x, self.y, self.th]

    def step(self, control, dt):
        v, delta = control
        h = dt / 100  # 100 Euler steps per interval
        for _ in range(100):
            self.x += v * math.cos(self.th) * h
            self.y += v * math.sin(self.th) * h
            self.th += v * math.tan(delta) / self.wheelbase * h
        self.th = math.atan2(math.sin(self.th), math.cos(self.th))
        return [self.x, self.y, self.th]


if __name__ == "__main__":
    sys.exit(aura_bridge.run(Car()))
