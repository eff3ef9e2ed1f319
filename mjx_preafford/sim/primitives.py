"""Push and grasp primitives as pure functions: action -> start pose and time -> actuator targets.

Gripper pose convention (gripper.xml): TCP world position (x, y, z) in metres and intrinsic
z-y-x Euler angles (yaw, pitch, roll) in radians; the approach axis is the gripper's local -z;
the fingertips are TIP_OFFSET beyond the TCP along it.

Each primitive returns a `Plan` of waypoints; `targets(plan, t)` is the piecewise-linear TCP
target at time t (s) and is evaluated inside the simulation scan, so the plan is a small
pytree of per-episode numbers and no control sequence is ever materialised on the device.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from mjx_preafford.sim.config import GraspConfig, PushConfig
from mjx_preafford.sim.kinematics import euler_zyx_to_mat

# The gripper's geometry in its TCP frame (gripper.xml; tests/test_scenes.py checks every number
# against the compiled MuJoCo model). Boxes: centre (3,) and half extents (3,), metres.
PALM_BOX = np.array([0.0, 0.0, 0.085, 0.03, 0.05, 0.02])
PAD_BOX = np.array([0.0, 0.006, 0.0275, 0.01, 0.006, 0.0375])  # left pad, fingers closed
FINGER_OPEN = 0.035  # m per finger (slide along +-y): 70 mm stroke
FINGER_CLOSED = 0.0
# A grasp drives the finger targets past closed, to this (m; gripper.xml's ctrlrange allows it),
# so that whatever the pads hold they press with their force cap (25 N): a position target of 0
# pressed with kp x half the object's thickness, 2.4 N on an 8 mm phone and 5.4 N on a 1.8 cm
# laptop, not the gripper's rated grip. 600 N/m x 0.045 m = 27 N > 25 N even with the pads shut
# (pads that close on nothing stop at the joint limit, <= 1 mm past closed: gripper.xml).
FINGER_SQUEEZE = -0.045
# The share of the grasp's closing time over which the finger targets move from open to
# FINGER_SQUEEZE (0.33 m/s); the rest lets the grip force settle before the lift.
SQUEEZE_BY = 0.8
TIP_OFFSET = float(PAD_BOX[5] - PAD_BOX[2])  # m, TCP to fingertip along the approach axis (10 mm)
TIP_HALF_WIDTH = float(PAD_BOX[3])  # m, half the pad width (local x)
TIP_HALF_CLOSED = float(PAD_BOX[1] + PAD_BOX[4])  # m, half the closed pair's thickness (local y: two 12 mm pads)
_MIRROR = np.array([1.0, -1.0, 1.0, 1.0, 1.0, 1.0])
_OPEN = np.array([0.0, FINGER_OPEN, 0.0, 0.0, 0.0, 0.0])
# The open gripper's three boxes (palm, left pad, right pad): what the collector's start-pose
# check keeps clear of the object.
GRIPPER_BOXES_OPEN = np.stack([PALM_BOX, PAD_BOX + _OPEN, (PAD_BOX + _OPEN) * _MIRROR]).astype(np.float32)
# ... and closed, as the push primitive holds them.
GRIPPER_BOXES_CLOSED = np.stack([PALM_BOX, PAD_BOX, PAD_BOX * _MIRROR]).astype(np.float32)


class Plan(NamedTuple):
    """Waypoints of one episode. waypoints: (W, 3) TCP positions (m); times: (W,) arrival times
    (s, increasing, times[0] = 0); euler: (3,) constant orientation (rad); finger_times: (2,)
    the times (s) between which the fingers move from finger_start to finger_end (m)."""

    waypoints: jnp.ndarray
    times: jnp.ndarray
    euler: jnp.ndarray
    finger_start: jnp.ndarray
    finger_end: jnp.ndarray
    finger_times: jnp.ndarray


def targets(plan: Plan, t: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """TCP target (3,) and per-finger target (scalar) at time t (s)."""
    seg = jnp.clip(jnp.searchsorted(plan.times, t, side="right") - 1, 0, plan.times.shape[0] - 2)
    t0, t1 = plan.times[seg], plan.times[seg + 1]
    w = jnp.clip((t - t0) / jnp.maximum(t1 - t0, 1e-9), 0.0, 1.0)
    pos = plan.waypoints[seg] * (1.0 - w) + plan.waypoints[seg + 1] * w
    f0, f1 = plan.finger_times[0], plan.finger_times[1]
    fw = jnp.clip((t - f0) / jnp.maximum(f1 - f0, 1e-9), 0.0, 1.0)
    finger = plan.finger_start * (1.0 - fw) + plan.finger_end * fw
    return pos, finger


def _lowest_tip_offset(rot: jnp.ndarray) -> jnp.ndarray:
    """How far (m) the closed fingertip face reaches below its centre, for orientation rot."""
    return TIP_HALF_WIDTH * jnp.abs(rot[2, 0]) + TIP_HALF_CLOSED * jnp.abs(rot[2, 1])


def push_plan(action: jnp.ndarray, table_top: float, cfg: PushConfig) -> Plan:
    """The push P = (p1, dx, dy): action (5,) = contact point p1 (3,) world m, then dx, dy (m).
    A displacement longer than cfg.max_push is shortened to it, direction kept (a cVAE
    proposal is unbounded; the collector's pushes stay below it)."""
    p1, d = action[:3], action[3:5]
    norm = jnp.linalg.norm(d)
    d = d * jnp.minimum(1.0, cfg.max_push / jnp.maximum(norm, 1e-9))
    u = jnp.where(norm > 1e-6, d / jnp.maximum(norm, 1e-9), jnp.array([1.0, 0.0]))
    theta = jnp.deg2rad(cfg.approach_angle_deg)
    yaw = jnp.arctan2(u[1], u[0])
    # local -z = (cos(yaw) cos(theta), sin(yaw) cos(theta), -sin(theta)) needs pitch = theta - 90 deg.
    euler = jnp.array([yaw, theta - jnp.pi / 2, 0.0])
    rot = euler_zyx_to_mat(euler)
    a = -rot[:, 2]
    contact = p1 - a * TIP_OFFSET
    # Keep the fingertip's lowest corner above the table top.
    min_z = table_top + cfg.tip_clearance + _lowest_tip_offset(rot) - a[2] * TIP_OFFSET
    contact = contact.at[2].set(jnp.maximum(contact[2], min_z))
    start = contact - a * cfg.standoff
    end = contact + jnp.array([d[0], d[1], 0.0])
    retreat = end - a * cfg.retreat_distance
    t1 = cfg.approach_time
    t2 = t1 + cfg.push_time
    t3 = t2 + cfg.retreat_time
    closed = jnp.full((), FINGER_CLOSED)
    return Plan(waypoints=jnp.stack([start, contact, end, retreat]), times=jnp.array([0.0, t1, t2, t3]),
                euler=euler, finger_start=closed, finger_end=closed, finger_times=jnp.array([0.0, 1.0]))


def push_duration(cfg: PushConfig) -> float:
    return cfg.approach_time + cfg.push_time + cfg.retreat_time + cfg.settle_time


def grasp_plan(action: jnp.ndarray, cfg: GraspConfig) -> Plan:
    """The grasp G = (p2, alpha, beta, gamma): action (6,) = grasp point p2 (3,) world m, then
    yaw, pitch, roll (rad) of the gripper."""
    p2, euler = action[:3], action[3:6]
    a = -euler_zyx_to_mat(euler)[:, 2]
    grasp = p2 + a * cfg.depth
    start = grasp - a * cfg.standoff
    lifted = grasp + jnp.array([0.0, 0.0, cfg.lift_height])
    t1 = cfg.approach_time
    t2 = t1 + cfg.close_time
    t3 = t2 + cfg.lift_time
    return Plan(waypoints=jnp.stack([start, grasp, grasp, lifted]), times=jnp.array([0.0, t1, t2, t3]),
                euler=euler, finger_start=jnp.full((), FINGER_OPEN), finger_end=jnp.full((), FINGER_SQUEEZE),
                finger_times=jnp.array([t1, t1 + SQUEEZE_BY * cfg.close_time]))


def grasp_duration(cfg: GraspConfig) -> float:
    return cfg.approach_time + cfg.close_time + cfg.lift_time + cfg.hold_time
