"""Physics configuration of the push and grasp primitives (frozen; never inside traced pytrees).

Times in seconds, lengths in metres, angles in degrees where the name says so. The simulator
timestep (4 ms) lives in the scene XML; step counts are derived from it (`steps`).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class PushConfig:
    """The push primitive (paper eq. 1): P = (p1, dx, dy).

    The gripper, fingers closed, starts `standoff` behind p1 along an approach axis tilted
    `approach_angle_deg` below the horizontal in the push direction (the original code: 30
    degrees, from 0.33 m back; 0.10 m is clear of every flat object here and saves 60% of the
    approach steps), moves its fingertip to p1, translates by (dx, dy) at constant speed over
    `push_time`, retreats `retreat_distance` back along the approach axis, and the object settles.
    The phases are 1.45 s in all (0.3 + 0.7 + 0.15 + 0.3; the longest push, 0.35 m, runs at
    0.5 m/s): with 2.0 s of them and a 2 ms step, pushed objects ended 1.5 mm (median) from
    where these end (`bench/bench_physics.py`), and an episode costs 2.7x fewer steps.
    """

    approach_angle_deg: float = 30.0
    standoff: float = 0.10
    approach_time: float = 0.3
    push_time: float = 0.7
    retreat_distance: float = 0.05
    retreat_time: float = 0.15
    settle_time: float = 0.3
    # The fingertip's lowest point stays this far above the table top while pushing, so the
    # tilted fingertip does not plough into the table.
    tip_clearance: float = 0.001
    # Largest horizontal push (m): push_plan shortens longer (dx, dy) to it, so a proposal of
    # any length keeps the push's speed within max_push / push_time (0.5 m/s).
    max_push: float = 0.35


@dataclasses.dataclass(frozen=True)
class GraspConfig:
    """The grasp primitive (paper eq. 2): G = (p2, alpha, beta, gamma).

    Euler angles are the gripper's intrinsic z-y-x angles (yaw, pitch, roll), the hinge order
    of gripper.xml; at zero the fingers point down. The gripper starts `standoff` back along its
    approach axis (local -z), moves the TCP to `depth` past p2, closes (each pad pressing with
    its 25 N force cap: `primitives.FINGER_SQUEEZE`), lifts `lift_height` and holds. The
    original code lifted 0.45 m and held 2 s; 0.20 m and 0.3 s tell the same story (a slipping
    grasp drops the object within the first few centimetres) in a fraction of the steps (1.3 s
    of phases; against 1.8 s at a 2 ms step, 98.6 % of the labels agreed, measured before the
    full grip: `bench/bench_physics.py`). Success: the object rose at least `min_lift_fraction` of the lift, turned less
    than `max_rotation_deg` and drifted less than `max_drift` in the gripper frame between the
    end of closing and the end of the hold (the original: >= 0.40 of 0.45 m, < 45 deg, < 0.08 m).
    """

    standoff: float = 0.10
    approach_time: float = 0.3
    depth: float = 0.01
    close_time: float = 0.3
    lift_height: float = 0.20
    lift_time: float = 0.4
    hold_time: float = 0.3
    min_lift_fraction: float = 0.75
    max_rotation_deg: float = 45.0
    max_drift: float = 0.08


@dataclasses.dataclass(frozen=True)
class OutcomeConfig:
    """Thresholds shared by both primitives."""

    # An object whose origin ends this far below the table top fell off (the floor is 0.75 m down).
    fell_drop: float = 0.10
    # Initial penetration deeper than this (m) makes an episode invalid.
    penetration_tolerance: float = 0.002
    # Before every primitive the object settles this long (s) with the gripper parked above
    # the table, so a pose placed upon or against a feature (leaning on the wall, tilted in the
    # slot) becomes a resting pose. The action, sampled on the object as placed, moves with it.
    settle_time: float = 0.2


def steps(seconds: float, dt: float) -> int:
    """Number of simulator steps covering `seconds` (at least one)."""
    return max(1, int(round(seconds / dt)))
