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


def compose(pose, change):
    """pose (+) change: an object-frame SE(2) change applied at a world pose."""
    x, y, th = pose
    dx, dy, dth = change
    c, s = math.cos(th), math.sin(th)
    return x + c * dx - s * dy, y + s * dx + c * dy, push_scene.wrap_angle(th + dth)


class PoseRelativePushTest(unittest.TestCase):
    """push_from: the push in the box's frame at its current pose, without a reset."""

    @classmethod
    def setUpClass(cls):
        cls.model, cls.data = push_scene.make_model()

    def assertPoseNear(self, a, b, pos=1e-6, ang=1e-6):
        self.assertLess(math.hypot(a[0] - b[0], a[1] - b[1]), pos, f"{a} vs {b}")
        self.assertLess(abs(push_scene.wrap_angle(a[2] - b[2])), ang, f"{a} vs {b}")

    def test_place_and_read_pose(self):
        push_scene.place_box(self.model, self.data, -0.6, 0.3, 2.5)
        self.assertPoseNear(push_scene.box_pose(self.model, self.data), (-0.6, 0.3, 2.5), 1e-12, 1e-12)

    def test_from_the_origin_is_push(self):
        want = push_scene.push(self.model, self.data, 0.25, 0.17, 0.09)
        push_scene.place_box(self.model, self.data, 0.0, 0.0, 0.0)
        self.assertEqual(push_scene.push_from(self.model, self.data, 0.25, 0.17, 0.09), want)

    def test_from_any_pose_is_the_same_push_in_the_box_frame(self):
        for face, side, dist in ((0.0, 0.3, 0.1), (0.25, 0.17, 0.09), (0.5, -0.35, 0.12), (0.75, 0.0, 0.06)):
            change = push_scene.push(self.model, self.data, face, side, dist)
            for pose in ((-0.6, -0.6, 1.0), (0.4, -0.5, -2.8), (0.1, 0.2, math.pi)):
                push_scene.place_box(self.model, self.data, *pose)
                got = push_scene.push_from(self.model, self.data, face, side, dist)
                self.assertPoseNear(got, compose(pose, change), 1e-5, 1e-4)

    def test_pushes_chain_without_reset(self):
        # A second push starts from where the first left the box (settled, rod backed off):
        # it is that push's change from the new pose, as the planner's Γ = x (+) f(u) assumes.
        second = push_scene.push(self.model, self.data, 0.0, 0.0, 0.05)
        push_scene.place_box(self.model, self.data, -0.6, -0.6, 1.0)
        mid = push_scene.push_from(self.model, self.data, 0.25, 0.17, 0.09)
        end = push_scene.push_from(self.model, self.data, 0.0, 0.0, 0.05)
        self.assertPoseNear(end, compose(mid, second), 2e-4, 2e-3)
        self.assertGreater(math.hypot(end[0] - mid[0], end[1] - mid[1]), 0.03)

    def test_rest_leaves_the_box_where_it_is(self):
        push_scene.place_box(self.model, self.data, 0.2, -0.4, 0.7)
        pose = push_scene.push_from(self.model, self.data, 0.5, 0.2, 0.08)
        push_scene.rest(self.model, self.data, 1.0)
        self.assertPoseNear(push_scene.box_pose(self.model, self.data), pose, 1e-4, 1e-3)


class PushBridgeTest(unittest.TestCase):
    """push_bridge.py's plant and its clamping of a control (as pushing.rs clamps it)."""

    def test_clamp_control(self):
        import push_bridge

        side, dist = [-0.4, 0.4], [0.0, 0.13]
        self.assertEqual(push_bridge.clamp_control([0.26, 0.1, 0.05], side, dist), (0.25, 0.1, 0.05))
        self.assertEqual(push_bridge.clamp_control([0.9, -0.7, 0.2], side, dist), (0.75, -0.4, 0.13))
        self.assertEqual(push_bridge.clamp_control([-0.2, 0.5, -0.1], side, dist), (0.0, 0.4, 0.0))

    def test_plant_pushes_from_the_start(self):
        import push_bridge

        scene = {"system": "pushing", "start": [-0.6, -0.6, 0.0], "control_duration": 1.0,
                 "dynamics": {"side": [-0.4, 0.4], "distance": [0.0, 0.13]}}
        plant = push_bridge.Plant()
        self.assertEqual(plant.start(scene), [-0.6, -0.6, 0.0])
        model, data = push_scene.make_model()
        change = push_scene.push(model, data, 0.5, 0.0, 0.1)
        got = plant.step([0.5, 0.0, 0.1], 1.0)
        want = compose((-0.6, -0.6, 0.0), change)
        self.assertLess(math.hypot(got[0] - want[0], got[1] - want[1]), 1e-6)
        plant.hold(1.0)
        plant.safe_hold()
        self.assertLess(math.hypot(plant.state()[0] - got[0], plant.state()[1] - got[1]), 1e-4)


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
