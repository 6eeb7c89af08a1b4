"""Tests of the bridge SDK's bus mirror (services/bridge-sdk/python/aura_bridge/bus.py) and
its checks, and of the car model (car_model.py), plain unittest:

    .venv/bin/python -m unittest discover -s services/mujoco -p 'test_*.py' -v

The layouts are pinned here to the numbers the Rust tests pin (common/bus/src/messages.rs);
tests/tests/python_bridge.rs compares them with the Rust types themselves.
"""

import math
import sys
import unittest
from pathlib import Path

here = Path(__file__).resolve().parent
sys.path[:0] = [str(here), str(here.parent / "bridge-sdk" / "python")]
import aura_bridge  # noqa: E402
from aura_bridge import bus  # noqa: E402


class BusLayoutTest(unittest.TestCase):
    def test_sizes_and_offsets_are_the_rust_ones(self):
        got = bus.layouts()
        self.assertEqual(got["Header"]["fields"], {"version": 0, "sender": 4, "run_id": 8, "cycle": 16, "stamp_ns": 24})
        self.assertEqual(got["Vector"]["fields"], {"dim": 0, "_pad": 4, "v": 8})
        act = got["Actuation"]["fields"]
        self.assertEqual([act[f] for f in ("mode", "control", "duration_s", "end_ns")], [32, 40, 112, 120])
        self.assertEqual(got["PlantState"]["fields"]["state"], 32)
        sizes = {name: (t["size"], t["align"]) for name, t in got.items()}
        self.assertEqual(
            sizes,
            {
                "Header": (32, 8),
                "Vector": (72, 8),
                "Actuation": (128, 8),
                "PlantState": (104, 8),
                "Heartbeat": (40, 8),
                "RunControl": (40, 8),
                "Report": (104, 8),
            },
        )

    def test_payload_types_carry_the_rust_type_names(self):
        import iceoryx2 as iox2

        self.assertEqual(iox2.get_type_name(bus.Actuation), "AuraActuation")
        self.assertEqual(iox2.get_type_name(bus.PlantState), "AuraPlantState")

    def test_vector_round_trip(self):
        v = bus.Vector.of([1.0, 2.0, 3.0])
        self.assertEqual((v.dim, v.values()), (3, [1.0, 2.0, 3.0]))
        self.assertIsNone(bus.vector_problem("state", v, 3))
        self.assertIn("expected 2 numbers, got dimension 3", bus.vector_problem("control", v, 2))
        v.v[1] = math.nan
        self.assertIn("component 1 is nan", bus.vector_problem("state", v, 3))


class ActuationCheckTest(unittest.TestCase):
    def test_the_bridge_refuses_what_the_rust_validator_refuses(self):
        ok = bus.Actuation(mode=bus.MODE_APPLY, control=bus.Vector.of([0.5, 0.1]), duration_s=1.0)
        ok.header.cycle = 3
        self.assertIsNone(aura_bridge.actuation_problem(ok, 2, 150))
        hold = bus.Actuation(mode=bus.MODE_SAFE_HOLD, duration_s=0.0)
        self.assertIsNone(aura_bridge.actuation_problem(hold, 2, 150))
        for field, value, why in [
            ("mode", 3, "mode = 3"),
            ("duration_s", 0.0, "duration_s = 0.0"),
            ("duration_s", math.inf, "duration_s = inf"),
        ]:
            bad = bus.Actuation.from_buffer_copy(ok)
            setattr(bad, field, value)
            self.assertIn(why, aura_bridge.actuation_problem(bad, 2, 150))
        late = bus.Actuation.from_buffer_copy(ok)
        late.header.cycle = 152
        self.assertIn("beyond the cycle limit", aura_bridge.actuation_problem(late, 2, 150))

    def test_the_plants_state_is_checked_before_it_is_sent(self):
        self.assertEqual(aura_bridge.checked_state("start", (1, 2.5, 3), 3), [1.0, 2.5, 3.0])
        for state, why in [([1.0, 2.0], "returned 2 numbers"), ([0.0, math.nan, 0.0], "component 1 = nan"),
                           (None, "not a sequence of numbers")]:
            with self.assertRaises(aura_bridge.PlantError) as e:
                aura_bridge.checked_state("step", state, 3)
            self.assertIn(why, str(e.exception))


class CarModelTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        import car_model

        cls.cm = car_model
        cls.car = car_model.Car()

    def steady(self, v, delta, seconds=3.0):
        self.car.place(0.0, 0.0, 0.0)
        self.car.control(v, delta)
        self.car.step(seconds)

    def test_yaw_rate_is_the_bicycle_models_at_steady_state(self):
        for v, delta in [(1.0, 0.2), (0.5, 0.3), (0.95, -0.3)]:
            self.steady(v, delta)
            want = v * math.tan(delta) / 0.2965
            self.assertAlmostEqual(self.car.yaw_rate() / want, 1.0, delta=0.02, msg=f"v={v} delta={delta}")
            self.assertAlmostEqual(self.car.speed() / v, 1.0, delta=0.02, msg=f"v={v} delta={delta}")

    def test_straight_line_and_reverse_track_the_speed(self):
        for v in (0.95, -0.2):
            self.steady(v, 0.0, seconds=2.0)
            x, y, theta = self.car.state()
            self.assertAlmostEqual(self.car.speed(), v, delta=0.01 * abs(v) + 1e-3)
            self.assertLess(abs(y) + abs(theta), 1e-3, "a straight line stays straight")
            self.assertAlmostEqual(x / (2.0 * v), 1.0, delta=0.06, msg="2 s at v, less the start-up lag")

    def test_place_puts_the_rear_axle_at_the_state(self):
        self.car.place(0.5, -5.0, math.pi / 2)
        x, y, theta = self.car.state()
        self.assertAlmostEqual(x, 0.5, places=4)
        self.assertAlmostEqual(y, -5.0, places=4)
        self.assertAlmostEqual(theta, math.pi / 2, places=4)

    def test_ackermann_equality_holds_in_a_turn(self):
        self.steady(0.5, 0.25, seconds=1.0)
        q = self.car.data.qpos
        left = q[self.car.model.joint("steer_fl").qposadr[0]]
        right = q[self.car.model.joint("steer_fr").qposadr[0]]
        want_left, want_right = self.cm.wheel_angles(0.25)
        self.assertAlmostEqual(left, want_left, delta=0.01)
        self.assertAlmostEqual(right, want_right, delta=0.01)


if __name__ == "__main__":
    unittest.main()
