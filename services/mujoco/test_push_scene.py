"""Tests of the MuJoCo pushing scene and the dataset writer (plain unittest).

    .venv/bin/python -m unittest discover -s services/mujoco -p 'test_*.py' -v
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import tempfile
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import generate_pushes  # noqa: E402
import push_scene  # noqa: E402


class PushSceneTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.model, cls.data = push_scene.make_model()

    def push(self, face, side, distance):
        return push_scene.push(self.model, self.data, face, side, distance)

    def test_zero_distance_barely_moves(self):
        for face in push_scene.FACES:
            dx, dy, dth = self.push(face, 0.2, 0.0)
            self.assertLess(math.hypot(dx, dy), 1e-3, f"face {face}")
            self.assertLess(abs(dth), 1e-2, f"face {face}")

    def test_centred_push_translates_towards_minus_x(self):
        dx, dy, dth = self.push(0.0, 0.0, 0.1)
        self.assertLess(dx, -0.05)
        self.assertGreater(dx, -0.11)
        self.assertLess(abs(dy), 2e-3)
        self.assertLess(abs(dth), math.radians(1.0))

    def test_faces_push_along_inward_normal(self):
        for face in push_scene.FACES:
            dx, dy, _ = self.push(face, 0.0, 0.08)
            ang = 2 * math.pi * face
            along = -(dx * math.cos(ang) + dy * math.sin(ang))
            self.assertGreater(along, 0.04, f"face {face}")

    def test_off_centre_push_rotates(self):
        # +x face, contact at +y offset, pushed towards -x: counter-clockwise torque.
        _, _, dth = self.push(0.0, 0.3, 0.1)
        self.assertGreater(dth, math.radians(5.0))

    def test_deterministic(self):
        a = self.push(0.25, 0.17, 0.09)
        self.push(0.5, -0.3, 0.12)  # something else in between
        b = self.push(0.25, 0.17, 0.09)
        self.assertEqual(a, b)

    def test_mirror_symmetry(self):
        for s in (0.1, 0.25, 0.4):
            dx1, dy1, dth1 = self.push(0.0, s, 0.12)
            dx2, dy2, dth2 = self.push(0.0, -s, 0.12)
            self.assertAlmostEqual(dx1, dx2, delta=1e-3)
            self.assertAlmostEqual(dy1, -dy2, delta=1e-3)
            self.assertAlmostEqual(dth1, -dth2, delta=math.radians(0.5))

    def test_rejects_bad_inputs(self):
        with self.assertRaises(ValueError):
            self.push(0.1, 0.0, 0.05)
        with self.assertRaises(ValueError):
            self.push(0.0, 0.5, 0.05)
        with self.assertRaises(ValueError):
            self.push(0.0, 0.0, 0.2)

    def test_wrap_angle(self):
        self.assertEqual(push_scene.wrap_angle(math.pi), math.pi)
        self.assertEqual(push_scene.wrap_angle(-math.pi), math.pi)
        self.assertAlmostEqual(push_scene.wrap_angle(3 * math.pi / 2), -math.pi / 2)


class GeneratorTest(unittest.TestCase):
    def test_csv_round_trip(self):
        rows = [(0.0, -0.3999999999999, 0.1234567890123456, -0.1, 1e-17, math.pi),
                (0.75, 0.1, 0.0, 0.0, -2.5e-5, -0.333333333333333)]
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "sub" / "p.csv"
            generate_pushes.write_csv(path, rows)
            self.assertEqual(path.read_text().splitlines()[0],
                             "face,side,distance,dx,dy,dtheta")
            self.assertEqual(generate_pushes.read_csv(path), rows)

    def test_inputs_deterministic_and_in_range(self):
        a = generate_pushes.sample_inputs(200, 7)
        self.assertEqual(a, generate_pushes.sample_inputs(200, 7))
        self.assertNotEqual(a, generate_pushes.sample_inputs(200, 8))
        for face, side, dist in a:
            self.assertIn(face, push_scene.FACES)
            self.assertTrue(-0.4 <= side <= 0.4)
            self.assertTrue(0.0 <= dist <= 0.13)

    def test_small_run_end_to_end(self):
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "p.csv"
            self.assertEqual(generate_pushes.main(
                ["--count", "3", "--seed", "1", "--out", str(out), "--quiet"]), 0)
            rows = generate_pushes.read_csv(out)
            self.assertEqual(len(rows), 3)
            self.assertTrue(out.with_suffix(".json").exists())

    def test_bad_arguments_exit_nonzero(self):
        for argv in (["--count", "0"], ["--seed", "-1"], ["--out", "x.txt"],
                     ["--count", "many"]):
            err = io.StringIO()
            with self.assertRaises(SystemExit) as cm, contextlib.redirect_stderr(err):
                generate_pushes.parse_args(argv)
            self.assertIn("error", err.getvalue())
            self.assertNotEqual(cm.exception.code, 0, argv)


if __name__ == "__main__":
    unittest.main()
