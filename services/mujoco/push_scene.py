"""MuJoCo planar-pushing scene: a rod pusher pushes a cracker box across a table.

The training data of the learned pushing model (issue 13) comes from `push()`; see
generate_pushes.py for the dataset and config/models/pushing/README.md for its use.

Scene: a table plane, a cracker box 0.1636 x 0.2138 x 0.0717 m (free joint, 0.4 kg),
and a vertical capsule rod (radius 0.01 m) on two horizontal slide joints (x, y),
each driven by a position actuator plus a velocity actuator (a PD tracker of the
commanded rod trajectory). Gravity is on. Only explicit contact pairs collide:
box-table (friction 0.4) and rod-box (friction 0.25); the rod hovers 5 mm above the
table and never touches it.

Control convention:
  `face` in {0, 0.25, 0.5, 0.75} is the fraction of a full turn of the face's outward
  normal measured from the box's +x axis (0: the +x face, pushed towards -x; 0.25: the
  +y face; 0.5: -x; 0.75: -y); `side` in [-0.4, 0.4] is the contact point's offset
  along the face as a fraction of the face's full length, measured counter-clockwise
  around the box; `distance` in [0, 0.13] m is the pusher's travel along the inward
  normal after first contact (the rod starts 5 mm off the face and those 5 mm are
  added to the travel).

`push(model, data, face, side, distance)` resets the box to the origin at theta = 0,
places the rod 5 mm off the chosen face, moves it along the face's inward normal by
distance + 5 mm with the velocity profile v(t) proportional to sin(pi t / T),
T = 2 s (so the integrated displacement is exactly the travel), then backs the rod
off 10 mm (0.1 s) and lets the box settle (until it is still, at most 1 s), and returns the box's SE(2) change (dx, dy, dtheta) in the box's
initial frame (= the world frame, since it starts at the origin with theta = 0),
dtheta wrapped to (-pi, pi].

`push_from(model, data, face, side, distance)` is the same push from wherever the box is
now (no reset; the controls in the box's current frame), returning its new world pose;
`place_box` puts it at rest at a pose, `box_pose` reads it (the pushing bridge's plant).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

# Box: a cracker box (YCB 003), full sizes in metres.
BOX_SIZE = (0.1636, 0.2138, 0.0717)
BOX_MASS = 0.4  # kg
TABLE_FRICTION = 0.4  # box-table sliding friction coefficient
PUSHER_FRICTION = 0.25  # rod-box sliding friction coefficient
ROD_RADIUS = 0.01  # m
ROD_MASS = 0.5  # kg (moving mass of the x-y stage)
ROD_KP = 4000.0  # N/m, position gain of the rod's PD tracker
ROD_KV = 2.0 * math.sqrt(ROD_KP * ROD_MASS)  # N s/m, critically damped
TIMESTEP = 0.002  # s
PUSH_DURATION = 2.0  # s, T of the sinusoidal velocity profile
STANDOFF = 0.005  # m, gap between the rod and the face at the start
RETRACT = 0.01  # m, the rod backs off this far after the push ...
RETRACT_TIME = 0.1  # s, ... over this time, then the box settles free
SETTLE_MIN = 0.1  # s, minimum settle time after the push (>= RETRACT_TIME)
SETTLE_MAX = 1.0  # s, maximum settle time after the push
SETTLE_LIN_VEL = 1e-4  # m/s, box counted as settled below this speed ...
SETTLE_ANG_VEL = 1e-3  # rad/s, ... and this angular speed

FACES = (0.0, 0.25, 0.5, 0.75)
SIDE_LIMIT = 0.4
DISTANCE_MAX = 0.13


def scene_xml() -> str:
    """The MJCF of the pushing scene, as a string (no external assets)."""
    hx, hy, hz = (s / 2 for s in BOX_SIZE)
    rod_lo = 0.005 + ROD_RADIUS  # capsule end-cap centre heights: rod bottom 5 mm up
    rod_hi = 2 * hz + 0.03
    return f"""
<mujoco model="planar_push">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" gravity="0 0 -9.81" integrator="implicitfast"
          solver="Newton" iterations="50" tolerance="1e-10" cone="elliptic"/>
  <default>
    <geom contype="0" conaffinity="0" condim="3"/>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="table" type="plane" size="2 2 0.05" rgba="0.6 0.5 0.4 1"/>
    <body name="box" pos="0 0 {hz}">
      <freejoint name="box"/>
      <geom name="box" type="box" size="{hx} {hy} {hz}" mass="{BOX_MASS}"
            rgba="0.8 0.2 0.1 1"/>
    </body>
    <body name="rod" pos="0 0 0">
      <joint name="rod_x" type="slide" axis="1 0 0"/>
      <joint name="rod_y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 {(rod_lo + rod_hi) / 2}" mass="{ROD_MASS}"
                diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="rod" type="capsule" fromto="0 0 {rod_lo} 0 0 {rod_hi}"
            size="{ROD_RADIUS}" mass="0" rgba="0.2 0.2 0.8 1"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="box" geom2="table" condim="3"
          friction="{TABLE_FRICTION} {TABLE_FRICTION} 0.005 0.0001 0.0001"
          solref="0.01 1"/>
    <pair geom1="rod" geom2="box" condim="3"
          friction="{PUSHER_FRICTION} {PUSHER_FRICTION} 0.005 0.0001 0.0001"
          solref="0.01 1"/>
  </contact>
  <actuator>
    <position name="rod_x_pos" joint="rod_x" kp="{ROD_KP}"/>
    <position name="rod_y_pos" joint="rod_y" kp="{ROD_KP}"/>
    <velocity name="rod_x_vel" joint="rod_x" kv="{ROD_KV}"/>
    <velocity name="rod_y_vel" joint="rod_y" kv="{ROD_KV}"/>
  </actuator>
</mujoco>
"""


def make_model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile the scene; returns (model, data)."""
    model = mujoco.MjModel.from_xml_string(scene_xml())
    return model, mujoco.MjData(model)


def face_geometry(face: float, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Contact point on the box (box frame) and the face's outward unit normal."""
    if not any(abs(face - f) < 1e-9 for f in FACES):
        raise ValueError(f"face must be one of {FACES}, got {face!r}")
    if not -SIDE_LIMIT - 1e-12 <= side <= SIDE_LIMIT + 1e-12:
        raise ValueError(f"side must be in [-{SIDE_LIMIT}, {SIDE_LIMIT}], got {side!r}")
    quarter = int(round(face * 4)) % 4
    normal = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]][quarter])
    tangent = np.array([-normal[1], normal[0]])  # counter-clockwise around the box
    hx, hy = BOX_SIZE[0] / 2, BOX_SIZE[1] / 2
    half_depth, length = (hx, BOX_SIZE[1]) if quarter % 2 == 0 else (hy, BOX_SIZE[0])
    return normal * half_depth + tangent * side * length, normal


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    w = math.remainder(a, 2 * math.pi)  # in [-pi, pi]
    return math.pi if w <= -math.pi else w


def _yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def push(model: mujoco.MjModel, data: mujoco.MjData, face: float, side: float,
         distance: float, monitor=None) -> tuple[float, float, float]:
    """Push the box once; returns its SE(2) change (dx, dy, dtheta), see the module doc.

    `monitor`, if given, is called as monitor(model, data) after every step (used by
    the physics sanity checks; it must not change the state).
    """
    if not 0.0 <= distance <= DISTANCE_MAX + 1e-12:
        raise ValueError(f"distance must be in [0, {DISTANCE_MAX}] m, got {distance!r}")
    contact, normal = face_geometry(face, side)
    start = contact + normal * (ROD_RADIUS + STANDOFF)
    travel = distance + STANDOFF
    direction = -normal

    mujoco.mj_resetData(model, data)
    box_q = model.jnt_qposadr[model.joint("box").id]
    rod_x = model.jnt_qposadr[model.joint("rod_x").id]
    rod_y = model.jnt_qposadr[model.joint("rod_y").id]
    box_z = BOX_SIZE[2] / 2
    data.qpos[box_q:box_q + 7] = (0.0, 0.0, box_z, 1.0, 0.0, 0.0, 0.0)
    data.qpos[rod_x], data.qpos[rod_y] = start
    mujoco.mj_forward(model, data)
    _drive(model, data, start, direction, travel, monitor)
    q = data.qpos[box_q:box_q + 7]
    return float(q[0]), float(q[1]), wrap_angle(_yaw(q[3:7]))


def _drive(model: mujoco.MjModel, data: mujoco.MjData, start: np.ndarray,
           direction: np.ndarray, travel: float, monitor=None) -> None:
    """The rod's stroke from `start` (world frame) by `travel` along the unit `direction`,
    its retreat and the box's settling (see the module doc), from the data's state as it is."""
    dt = model.opt.timestep
    n_push = int(round(PUSH_DURATION / dt))
    T = n_push * dt
    ctrl = data.ctrl
    # Velocity v(t) = (pi travel / 2T) sin(pi t / T); position s(t) = travel (1 - cos(pi t / T)) / 2.
    for k in range(1, n_push + 1):
        t = k * dt  # target at the end of this step
        s = travel * 0.5 * (1.0 - math.cos(math.pi * t / T))
        v = travel * math.pi / (2.0 * T) * math.sin(math.pi * t / T)
        ctrl[0] = start[0] + direction[0] * s
        ctrl[1] = start[1] + direction[1] * s
        ctrl[2] = direction[0] * v
        ctrl[3] = direction[1] * v
        mujoco.mj_step(model, data)
        if monitor is not None:
            monitor(model, data)
    # Release: back the rod off by RETRACT along the outward normal over RETRACT_TIME
    # (cosine profile), so the box settles free instead of creeping against the rod.
    end = start + direction * travel
    n_back = int(round(RETRACT_TIME / dt))
    box_v = model.jnt_dofadr[model.joint("box").id]
    for k in range(int(round(SETTLE_MAX / dt))):
        j = min(k + 1, n_back)
        s = RETRACT * 0.5 * (1.0 - math.cos(math.pi * j / n_back))
        v = RETRACT * math.pi / (2.0 * n_back * dt) * math.sin(math.pi * j / n_back)
        ctrl[0] = end[0] - direction[0] * s
        ctrl[1] = end[1] - direction[1] * s
        ctrl[2] = -direction[0] * v
        ctrl[3] = -direction[1] * v
        mujoco.mj_step(model, data)
        if monitor is not None:
            monitor(model, data)
        if (k + 1) * dt >= SETTLE_MIN:
            lin = math.hypot(data.qvel[box_v], data.qvel[box_v + 1])
            if lin < SETTLE_LIN_VEL and abs(data.qvel[box_v + 5]) < SETTLE_ANG_VEL:
                break


def box_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, float, float]:
    """The box's planar pose (x, y, theta) in the world frame, theta wrapped to (-pi, pi]."""
    box_q = model.jnt_qposadr[model.joint("box").id]
    q = data.qpos[box_q:box_q + 7]
    return float(q[0]), float(q[1]), wrap_angle(_yaw(q[3:7]))


def place_box(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float,
              theta: float) -> None:
    """Reset the scene with the box at rest, flat on the table at (x, y, theta), and the
    rod 0.5 m off it along -x (out of contact; `push_from` moves it before each push)."""
    mujoco.mj_resetData(model, data)
    box_q = model.jnt_qposadr[model.joint("box").id]
    half = 0.5 * theta
    data.qpos[box_q:box_q + 7] = (x, y, BOX_SIZE[2] / 2, math.cos(half), 0.0, 0.0, math.sin(half))
    data.qpos[model.jnt_qposadr[model.joint("rod_x").id]] = x - 0.5
    data.qpos[model.jnt_qposadr[model.joint("rod_y").id]] = y
    mujoco.mj_forward(model, data)


def push_from(model: mujoco.MjModel, data: mujoco.MjData, face: float, side: float,
              distance: float, monitor=None) -> tuple[float, float, float]:
    """One push from the box's CURRENT state (no reset): face, side and distance are in the
    box's frame at its present pose, so the rod is placed 5 mm off that face of the box
    wherever it lies, then the stroke, retreat and settling are those of `push()`. Returns
    the box's new world pose (x, y, theta). From the box at the origin (theta = 0) it is
    `push()`'s change."""
    if not 0.0 <= distance <= DISTANCE_MAX + 1e-12:
        raise ValueError(f"distance must be in [0, {DISTANCE_MAX}] m, got {distance!r}")
    contact, normal = face_geometry(face, side)
    x, y, theta = box_pose(model, data)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    start = np.array([x, y]) + rot @ (contact + normal * (ROD_RADIUS + STANDOFF))
    direction = rot @ -normal
    rod_x = model.jnt_qposadr[model.joint("rod_x").id]
    rod_y = model.jnt_qposadr[model.joint("rod_y").id]
    data.qpos[rod_x], data.qpos[rod_y] = start
    data.qvel[model.jnt_dofadr[model.joint("rod_x").id]] = 0.0
    data.qvel[model.jnt_dofadr[model.joint("rod_y").id]] = 0.0
    mujoco.mj_forward(model, data)
    _drive(model, data, start, direction, distance + STANDOFF, monitor)
    return box_pose(model, data)


def rest(model: mujoco.MjModel, data: mujoco.MjData, seconds: float) -> None:
    """Let `seconds` of time pass with the rod held where it is (no push)."""
    rod_x = model.jnt_qposadr[model.joint("rod_x").id]
    rod_y = model.jnt_qposadr[model.joint("rod_y").id]
    data.ctrl[:] = (data.qpos[rod_x], data.qpos[rod_y], 0.0, 0.0)
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
