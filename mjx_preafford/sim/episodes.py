"""What one batch of episodes is, whichever engine runs it: its inputs (`Episodes`), what a
simulated episode records (`Trace`), the labelled outcomes of a push and a grasp, the action
carried along with the settling object, and the speed past which the physics blew up.

Apart from the engines (`rollout.py` for MJX, `reference.py` for MuJoCo C) so that both, and the
scene's physics key, read one definition without importing each other.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from mjx_preafford.sim.kinematics import euler_zyx_to_mat, mat_to_euler_zyx, quat_to_mat

# A joint speed above this (m/s or rad/s) is a physics blow-up, not motion: the gripper
# moves at < 0.5 m/s and a falling object reaches 4 m/s after a 0.75 m drop.
MAX_SPEED = 100.0


class Episodes(NamedTuple):
    """A batch of episodes (leading axis B).

    object_id: (B,) int32, index into the simulator's ObjectBank;
    object_pos: (B, 3) float32, world position of the object frame (m);
    object_quat: (B, 4) float32, its orientation (wxyz);
    action: (B, 5) push (p1 xyz, dx, dy) or (B, 6) grasp (p2 xyz, yaw, pitch, roll), m / rad.
    """

    object_id: jnp.ndarray
    object_pos: jnp.ndarray
    object_quat: jnp.ndarray
    action: jnp.ndarray


class Trace(NamedTuple):
    """What one simulated episode records for its labels.

    snapshots: (S, nq) qpos after the snapshot step counts of the primitive (0 = its start, after
    settling); nonfinite / unstable: bool, at any step; unsafe: bool, a gripper geom touched a
    wall or slope at any step; penetration: (m) deepest object-scenery penetration as placed;
    gripper_contact: bool, the gripper started the primitive touching something;
    saturated: bool, at some step every contact slot the solver got was penetrating, so the
    contact cap (scene.MAX_CONTACTS) may have dropped real contacts; in Warp, contacts or
    constraint rows were dropped (its overflow bits); always False in MuJoCo C.
    """

    snapshots: jnp.ndarray
    nonfinite: jnp.ndarray
    unstable: jnp.ndarray
    unsafe: jnp.ndarray
    penetration: jnp.ndarray
    gripper_contact: jnp.ndarray
    saturated: jnp.ndarray


class PushOutcome(NamedTuple):
    """Per-episode push results, each with leading axis B. Positions m, angles rad.

    object_displacement: after - before (3,); gripper_displacement: the TCP's actual motion
    during the push phase (3,); object_push_displacement: the object's motion during that same
    phase (3,): its difference from gripper_displacement is the paper's Delta x_go (for p_d);
    rotation: angle between the object's orientations before and after (for p_r);
    fell: the object ended below the table; unsafe: the gripper touched the wall or slope (p_s).
    invalid: dropped from datasets (see Simulator.invalid); start_contact: the invalid ones whose
    only fault is the gripper starting in contact, with physics that stayed sound: an action
    problem rather than a simulation one (evaluation scores it as the policy's failure).
    "before" is the settled pose the push starts from; action: (5,) the push as executed, in
    the world frame (the input action carried along with the object while it settled).
    """

    object_pos_before: jnp.ndarray
    object_quat_before: jnp.ndarray
    object_pos_after: jnp.ndarray
    object_quat_after: jnp.ndarray
    object_displacement: jnp.ndarray
    gripper_displacement: jnp.ndarray
    object_push_displacement: jnp.ndarray
    rotation: jnp.ndarray
    fell: jnp.ndarray
    unsafe: jnp.ndarray
    invalid: jnp.ndarray
    action: jnp.ndarray
    start_contact: jnp.ndarray


class GraspOutcome(NamedTuple):
    """Per-episode grasp results (leading axis B).

    lift: object rise (m) from the end of closing to the end of the hold; rotation: its turn
    (rad) over that time; drift: its motion (m) in the gripper frame over that time;
    invalid, start_contact: as PushOutcome; action: (6,) the grasp as executed (world frame, after settling).
    """

    object_pos_before: jnp.ndarray
    object_quat_before: jnp.ndarray
    object_pos_after: jnp.ndarray
    object_quat_after: jnp.ndarray
    lift: jnp.ndarray
    rotation: jnp.ndarray
    drift: jnp.ndarray
    success: jnp.ndarray
    fell: jnp.ndarray
    unsafe: jnp.ndarray
    invalid: jnp.ndarray
    action: jnp.ndarray
    start_contact: jnp.ndarray


def carry_action(action: jnp.ndarray, pos0, quat0, pos1, quat1, kind: str) -> jnp.ndarray:
    """Moves an action sampled on the object at pose 0 with the object to pose 1.

    The contact point moves rigidly with the object. A push keeps its length and turns its
    horizontal direction with the object's turn; a grasp orientation turns with the object.
    """
    rel = quat_to_mat(quat1) @ quat_to_mat(quat0).T
    point = rel @ (action[:3] - pos0) + pos1
    if kind == "push":
        d = jnp.concatenate([action[3:5], jnp.zeros(1)])
        turned = (rel @ d)[:2]
        turned = turned * jnp.linalg.norm(action[3:5]) / jnp.maximum(jnp.linalg.norm(turned), 1e-9)
        return jnp.concatenate([point, turned])
    return jnp.concatenate([point, mat_to_euler_zyx(rel @ euler_zyx_to_mat(action[3:6]))])
