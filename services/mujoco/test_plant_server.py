"""The tracking experiment's MuJoCo plant server: reset and apply answer states, a bad
request answers an error and ends the server."""
import io
import json
import math
import unittest

import plant_server

CAR = {"system": "kinematic_car", "start": [0.0, 0.0, 0.0], "control_duration": 1.0}


def run(scene, *requests):
    out = io.StringIO()
    code = plant_server.serve(scene, [json.dumps(r) + "\n" for r in requests], out)
    return code, [json.loads(line) for line in out.getvalue().splitlines()]


class PlantServerTest(unittest.TestCase):
    def test_the_car_is_put_at_a_state_and_driven(self):
        code, replies = run(CAR, {"reset": [1.0, 2.0, 0.5]}, {"apply": [0.5, 0.0], "seconds": 1.0},
                            {"reset": [1.0, 2.0, 0.5]})
        self.assertEqual(code, 0)
        self.assertEqual(replies[0], {"ready": "kinematic_car"})
        (x0, y0, t0), (x1, y1, _), again = (r["state"] for r in replies[1:])
        self.assertAlmostEqual(x0, 1.0, places=2)
        self.assertAlmostEqual(t0, 0.5, places=2)
        moved = math.hypot(x1 - x0, y1 - y0)
        self.assertGreater(moved, 0.3, "about 0.5 m straight ahead")
        self.assertLess(moved, 0.7)
        self.assertAlmostEqual(again[0], x0, places=6, msg="a reset is the same state again")

    def test_a_bad_request_is_answered_and_ends_the_server(self):
        code, replies = run(CAR, {"apply": [0.5]}, {"reset": [0.0, 0.0, 0.0]})
        self.assertEqual(code, 1)
        self.assertEqual(len(replies), 2)
        self.assertIn("2 numbers", replies[1]["error"])

    def test_a_system_without_a_mujoco_plant_is_refused_before_any_request(self):
        code, replies = run({"system": "double_integrator", "start": [0.0] * 6}, {"reset": [0.0] * 6})
        self.assertEqual(code, 1)
        self.assertEqual(len(replies), 1)
        self.assertIn("no MuJoCo plant for the system `double_integrator`", replies[0]["error"])


if __name__ == "__main__":
    unittest.main()
