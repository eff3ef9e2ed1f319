"""Rotation helpers against scipy and hand-computed cases."""

import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from mjx_preafford.sim.kinematics import (approach_axis, euler_zyx_to_mat, look_rotation, mat_to_euler_zyx,
                                          mat_to_quat, quat_angle, quat_to_mat)


def test_euler_matches_scipy_intrinsic_zyx():
    rng = np.random.default_rng(0)
    e = rng.uniform(-1.5, 1.5, (64, 3))
    ref = Rotation.from_euler("ZYX", e).as_matrix()  # capitals: intrinsic
    np.testing.assert_allclose(np.asarray(euler_zyx_to_mat(jnp.asarray(e, jnp.float32))), ref, atol=1e-5)
    back = np.asarray(mat_to_euler_zyx(jnp.asarray(ref, jnp.float32)))
    np.testing.assert_allclose(back, e, atol=1e-4)


def test_quaternions_match_scipy():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(32, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(np.asarray(quat_to_mat(jnp.asarray(q, jnp.float32))), ref, atol=1e-5)
    back = np.stack([np.asarray(mat_to_quat(jnp.asarray(r, jnp.float32))) for r in ref])
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-5)  # w >= 0 form
    r1, r2 = Rotation.from_quat(q[:16, [1, 2, 3, 0]]), Rotation.from_quat(q[16:, [1, 2, 3, 0]])
    angle = (r1.inv() * r2).magnitude()
    np.testing.assert_allclose(np.asarray(quat_angle(jnp.asarray(q[:16]), jnp.asarray(q[16:]))), angle, atol=1e-3)


def test_zero_euler_points_down_and_look_rotation_is_proper():
    np.testing.assert_allclose(np.asarray(approach_axis(jnp.zeros(3))), [0, 0, -1], atol=1e-7)
    rot = np.asarray(look_rotation(jnp.array([-1.0, 0.0, 0.0]), jnp.array([0.0, 0.2, 1.0])))
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-6)
    assert np.linalg.det(rot) > 0.999
    np.testing.assert_allclose(-rot[:, 2], [-1, 0, 0], atol=1e-6)  # approach
    assert rot[2, 1] > 0.97  # fingers open (nearly) vertically


def test_box_overlap_matches_sampling():
    """The separating-axis test against dense point sampling of random box pairs."""
    from mjx_preafford.sim.actions import boxes_overlap
    rng = np.random.default_rng(3)
    agree = 0
    for _ in range(60):
        ha, hb = rng.uniform(0.01, 0.05, 3), rng.uniform(0.005, 0.05, 3)
        ra, rb = Rotation.random(random_state=rng).as_matrix(), Rotation.random(random_state=rng).as_matrix()
        ca, cb = np.zeros(3), rng.uniform(-0.08, 0.08, 3)
        got = bool(boxes_overlap(*(jnp.asarray(x, jnp.float32) for x in (ca, ra, ha, cb, rb, hb))))
        pts = cb + (rng.uniform(-1, 1, (20000, 3)) * hb) @ rb.T  # points of box b
        local = (pts - ca) @ ra
        sampled = bool(np.any(np.all(np.abs(local) <= ha, axis=1)))
        if sampled:
            assert got  # a point of b inside a: they intersect
        agree += got == sampled
    assert agree >= 57  # sampling can miss a thin overlap sliver; SAT is exact


def test_push_plan_shortens_pushes_longer_than_max_push():
    """A push of 0.6 m along (3, 4)/5 ends max_push (0.35 m) past its contact, same direction;
    one of 0.2 m is kept as it is (hand-computed)."""
    from mjx_preafford.sim.config import PushConfig
    from mjx_preafford.sim.primitives import push_plan

    cfg = PushConfig()
    for length, expect in ((0.6, cfg.max_push), (0.2, 0.2)):
        d = np.array([0.6, 0.8]) * length
        plan = push_plan(jnp.asarray([0.1, 0.2, 0.8, *d], jnp.float32), 0.75, cfg)
        moved = np.asarray(plan.waypoints[2] - plan.waypoints[1])
        np.testing.assert_allclose(moved, [0.6 * expect, 0.8 * expect, 0.0], atol=1e-6)
