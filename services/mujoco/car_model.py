"""A MuSHR-like car in MuJoCo, driven by the kinematic car's control (v, delta).

Built from the MuSHR facts in the shared dynamics notes: a box chassis (3.54 kg) on four
ellipsoid wheels (radius 0.0488 m, 0.499 kg, friction 2); front axle +0.1385 m, rear axle
-0.158 m from the chassis origin (wheelbase 0.2965 m), track +-0.115 m. Each front wheel
steers on a hinge (+-0.38 rad) driven by a position actuator (kp 25); an equality
constraint couples the right hinge to the left one in Ackermann geometry. Throttle: a
velocity actuator (kv 100, gear 0.04) on a tendon over the four wheel joints.

The planner's state (x, y, theta) is the rear axle's: the chassis origin minus 0.158 m
along the heading. `control(v, delta)` maps the bicycle control to the actuators' ctrl,
`state()` reads the rear axle, `place()` puts the car at a state at rest.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

WHEELBASE = 0.2965  # m: rear axle to front axle
FRONT = 0.1385  # m: front axle ahead of the chassis origin
REAR = -0.158  # m: rear axle behind it (the state's reference point)
HALF_TRACK = 0.115  # m
WHEEL_RADIUS = 0.0488  # m
WHEEL_HALF_WIDTH = 0.0225  # m
WHEEL_MASS = 0.499  # kg
CHASSIS_MASS = 3.54  # kg
CHASSIS_HALF = (0.22, 0.08, 0.035)  # m: half sizes of the chassis box
WHEEL_FRICTION = 2.0
STEER_LIMIT = 0.38  # rad, each steering hinge
STEER_KP = 25.0
THROTTLE_KV = 100.0
THROTTLE_GEAR = 0.04
# The reference maps throttle = (v / r) 0.08 = 2 gear v / r: its tendon is twice the mean
# wheel angle (0.5 per wheel). A mean (0.25) would make the drive 4x softer: 0.08 s to 63 %
# of a speed step instead of 0.04 s (measured), and the car falls behind every plan.
TENDON_COEF = 0.5
TIMESTEP = 0.002  # s
SETTLE_S = 0.3  # s the car rests after `place`, so that the wheels settle on the floor

# ctrl of the velocity actuator per m/s of mean wheel speed: the actuator's velocity is
# gear x tendon rate, and the tendon rate is 4 coef x the mean wheel rate (speed / r):
# 0.08 / r, the reference's map.
THROTTLE_PER_MPS = THROTTLE_GEAR * 4 * TENDON_COEF / WHEEL_RADIUS
# Steering: each hinge's target is its own Ackermann angle. The MuSHR reference maps
# steering ctrl = 1.1 delta; here both hinges reach their targets (measured: the yaw rate
# is within 0.5 % of v tan(delta) / L, see test_bus_layout.CarModelTest), so no extra gain.


def wheel_angles(delta: float) -> tuple[float, float]:
    """The left and right front wheel angles of a bicycle steering angle (Ackermann)."""
    t = math.tan(delta)
    left = math.atan2(WHEELBASE * t, WHEELBASE - HALF_TRACK * t)
    right = math.atan2(WHEELBASE * t, WHEELBASE + HALF_TRACK * t)
    return left, right


def mean_wheel_speed(v: float, delta: float) -> float:
    """The mean ground speed of the four wheels when the rear axle moves at v with steering
    delta: in a turn the front wheels run on wider circles than the rear axle, so the
    throttle (which drives the mean wheel rate) must ask for more than v."""
    k = math.tan(delta) / WHEELBASE  # curvature of the rear axle's path
    rear = 1.0  # the rear wheels' speeds, v(1 -+ k w), average to v
    front = sum(math.hypot(1.0 - s * k * HALF_TRACK, k * WHEELBASE) for s in (1.0, -1.0)) / 2.0
    return v * (rear + front) / 2.0


def _ackermann_polycoef() -> list[float]:
    """Right hinge angle as a polynomial (degree 4) of the left one, fitted over the range."""
    deltas = np.linspace(-0.33, 0.33, 201)  # the bicycle angles whose wheels stay in range
    left, right = np.array([wheel_angles(d) for d in deltas]).T
    return list(np.polynomial.polynomial.polyfit(left, right, 4))


def car_xml() -> str:
    """The MJCF of the car on a floor, as a string (no assets)."""
    hx, hy, hz = CHASSIS_HALF
    r, w = WHEEL_RADIUS, WHEEL_HALF_WIDTH
    poly = " ".join(f"{c:.9g}" for c in _ackermann_polycoef())
    wheel_geom = (
        f'<geom type="ellipsoid" size="{r} {w} {r}" mass="{WHEEL_MASS}" '
        f'friction="{WHEEL_FRICTION} 0.005 0.0001" contype="1" conaffinity="1"/>'
    )
    # Steering knuckles carry no geometry; MuJoCo needs some mass on a moving body.
    knuckle = '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>'

    def front(name: str, y: float) -> str:
        return f"""
      <body name="steer_{name}" pos="{FRONT} {y} 0">
        {knuckle}
        <joint name="steer_{name}" type="hinge" axis="0 0 1" range="-{STEER_LIMIT} {STEER_LIMIT}" damping="0.5"/>
        <body name="wheel_{name}">
          <joint name="wheel_{name}" type="hinge" axis="0 1 0"/>
          {wheel_geom}
        </body>
      </body>"""

    def rear(name: str, y: float) -> str:
        return f"""
      <body name="wheel_{name}" pos="{REAR} {y} 0">
        <joint name="wheel_{name}" type="hinge" axis="0 1 0"/>
        {wheel_geom}
      </body>"""

    wheels = ["fl", "fr", "rl", "rr"]
    tendon = "".join(f'<joint joint="wheel_{n}" coef="{TENDON_COEF}"/>' for n in wheels)
    return f"""
<mujoco model="mushr_like_car">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic"/>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="1"
          friction="1 0.005 0.0001"/>
    <body name="chassis" pos="0 0 {r}">
      <freejoint name="chassis"/>
      <geom name="chassis" type="box" size="{hx} {hy} {hz}" mass="{CHASSIS_MASS}"
            contype="0" conaffinity="0"/>
      {front("fl", HALF_TRACK)}{front("fr", -HALF_TRACK)}{rear("rl", HALF_TRACK)}{rear("rr", -HALF_TRACK)}
    </body>
  </worldbody>
  <tendon><fixed name="throttle">{tendon}</fixed></tendon>
  <equality>
    <joint name="ackermann" joint1="steer_fr" joint2="steer_fl" polycoef="{poly}"/>
  </equality>
  <actuator>
    <position name="steer_fl" joint="steer_fl" kp="{STEER_KP}" ctrlrange="-{STEER_LIMIT} {STEER_LIMIT}"/>
    <position name="steer_fr" joint="steer_fr" kp="{STEER_KP}" ctrlrange="-{STEER_LIMIT} {STEER_LIMIT}"/>
    <velocity name="throttle" tendon="throttle" kv="{THROTTLE_KV}" gear="{THROTTLE_GEAR}"/>
  </actuator>
</mujoco>
"""


class Car:
    """The car's model and data, with the kinematic car's control and state."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(car_xml())
        self.data = mujoco.MjData(self.model)
        self._chassis = self.model.body("chassis").id
        self._act = [self.model.actuator(n).id for n in ("steer_fl", "steer_fr", "throttle")]

    def place(self, x: float, y: float, theta: float) -> None:
        """Puts the rear axle at (x, y) heading theta, at rest, and lets the contacts settle."""
        mujoco.mj_resetData(self.model, self.data)
        c, s = math.cos(theta), math.sin(theta)
        q = self.data.qpos
        q[0:3] = (x - REAR * c, y - REAR * s, WHEEL_RADIUS)
        q[3:7] = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
        self.control(0.0, 0.0)
        self.step(SETTLE_S)

    def control(self, v: float, delta: float) -> None:
        """Sets the actuators for speed v (m/s) and bicycle steering angle delta (rad)."""
        left, right = wheel_angles(delta)
        ctrl = self.data.ctrl
        ctrl[self._act[0]] = left
        ctrl[self._act[1]] = right
        ctrl[self._act[2]] = THROTTLE_PER_MPS * mean_wheel_speed(v, delta)

    def step(self, seconds: float) -> None:
        """Advances the simulation by `seconds` (whole time steps, at least none)."""
        n = round(seconds / self.model.opt.timestep)
        if n > 0:
            mujoco.mj_step(self.model, self.data, nstep=n)

    def heading(self) -> float:
        w, x, y, z = self.data.xquat[self._chassis]
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def state(self) -> tuple[float, float, float]:
        """(x, y, theta) of the rear axle, theta in (-pi, pi]."""
        th = self.heading()
        px, py, _ = self.data.xpos[self._chassis]
        return px + REAR * math.cos(th), py + REAR * math.sin(th), th

    def yaw_rate(self) -> float:
        return float(self.data.qvel[5])

    def speed(self) -> float:
        """Forward speed of the rear axle along the heading (m/s)."""
        th = self.heading()
        vx, vy = self.data.qvel[0], self.data.qvel[1]
        wz = self.data.qvel[5]
        # The rear axle moves with the chassis origin plus omega x (rear offset).
        rx, ry = REAR * math.cos(th), REAR * math.sin(th)
        return (vx - wz * ry) * math.cos(th) + (vy + wz * rx) * math.sin(th)
