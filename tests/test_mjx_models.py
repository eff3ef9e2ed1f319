"""Assembled models in MJX: both representations step without NaN, and an ObjectBank (several
objects in one compiled program) reproduces each object's own MuJoCo C model."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_preafford.sim.batched import stack_models
from mjx_preafford.core.errors import SceneError
from mjx_preafford.objects import make_object
from mjx_preafford.sim.scene import ModelIndex, build_model

STEPS = 150  # 0.6 s at the 4 ms step: a drop from 3 cm lands and settles


def _tilted_drop(m: mujoco.MjModel, idx: ModelIndex) -> np.ndarray:
    q = m.key_qpos[0].copy()
    q[idx.object_qpos + 2] += 0.03
    q[idx.object_qpos + 3:idx.object_qpos + 7] = [np.cos(0.2), np.sin(0.2), 0.0, 0.0]  # 23 deg about x
    return q


def _c_rollout(m: mujoco.MjModel, qpos: np.ndarray, steps: int) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.ctrl[:] = m.key_ctrl[0]
    mujoco.mj_step(m, d, steps)
    return d.qpos.copy()


def _mjx_rollout(model, qpos, ctrl, steps):
    d = mjx.make_data(model).replace(qpos=qpos, ctrl=ctrl)

    def body(d, _):
        return mjx.step(model, d), None

    return jax.lax.scan(body, d, None, length=steps)[0].qpos


@pytest.fixture(scope="module")
def bank_case():
    objs = [make_object("phone", 0), make_object("can", 1), make_object("book", 2)]
    models = [build_model("edge", o, "boxes") for o in objs]
    bank = stack_models(models, [o.name for o in objs])
    idx = ModelIndex.from_model(models[0], "edge")
    return objs, models, bank, idx


def test_object_bank_matches_each_objects_own_c_model(bank_case):
    objs, models, bank, idx = bank_case
    ids = jnp.array([0, 1, 2, 1], dtype=jnp.int32)
    qpos = jnp.asarray(np.stack([_tilted_drop(models[i], idx) for i in np.asarray(ids)]))
    ctrl = jnp.asarray(np.tile(models[0].key_ctrl[0], (4, 1)))
    run = jax.jit(lambda ids, q, c: jax.vmap(lambda m, q, c: _mjx_rollout(m, q, c, STEPS),
                                             in_axes=(bank.axes, 0, 0))(bank.take(ids), q, c))
    out = np.asarray(run(ids, qpos, ctrl))
    assert np.isfinite(out).all()
    for e, i in enumerate(np.asarray(ids)):
        ref = _c_rollout(models[i], np.asarray(qpos[e]), STEPS)
        sl = slice(idx.object_qpos, idx.object_qpos + 3)
        # The tilted can slides ~1 cm on landing; MJX and C part by 3 mm there at the 4 ms step
        # (1 mm at 2 ms): one step's contact impulse. Identity is checked by tilt and height.
        np.testing.assert_allclose(out[e, sl], ref[sl], atol=4e-3, err_msg=objs[i].name)
        # Tilt after landing: each object settles according to its own geometry.
        # (The angle of the object's z axis from the vertical: the can's spin about it is chaotic.)
        tilt = lambda q: np.degrees(np.arccos(np.clip(1 - 2 * np.sum(q[idx.object_qpos + 4:idx.object_qpos + 6] ** 2)
                                                      / np.sum(q[idx.object_qpos + 3:idx.object_qpos + 7] ** 2), -1, 1)))
        assert abs(tilt(out[e]) - tilt(ref)) < 2.0, objs[i].name
    # Each episode simulated its own object (not one object for all): every object settles flat
    # on its base, its centre of mass at table height plus its own com height.
    for e, i in enumerate(np.asarray(ids)):
        q = out[e, idx.object_qpos:idx.object_qpos + 7]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q[3:].astype(np.float64) / np.linalg.norm(q[3:]))
        com_z = q[2] + (rot.reshape(3, 3) @ objs[i].com)[2]
        assert com_z == pytest.approx(0.75 + objs[i].com[2], abs=2e-3), objs[i].name


def test_bank_rejects_objects_of_another_signature(bank_case):
    _, models, _, _ = bank_case
    bowl = build_model("edge", make_object("bowl", 0), "boxes")
    with pytest.raises(SceneError, match="bowl_000.*different model structure"):
        stack_models([models[0], bowl], ["phone_000", "bowl_000"])


def test_hull_representation_steps_in_mjx_and_a_flat_phone_stays_put():
    obj = make_object("phone", 4)
    m = build_model("edge", obj, "hulls")
    idx = ModelIndex.from_model(m, "edge")
    model = mjx.put_model(m)
    q0 = jnp.asarray(m.key_qpos[0])
    out = np.asarray(jax.jit(lambda q, c: _mjx_rollout(model, q, c, 1000))(q0, jnp.asarray(m.key_ctrl[0])))
    assert np.isfinite(out).all()
    sl = slice(idx.object_qpos, idx.object_qpos + 3)
    assert np.abs(out[sl] - np.asarray(q0)[sl]).max() < 1e-3
    np.testing.assert_allclose(out[idx.gripper_qpos], m.key_ctrl[0][:6], atol=1e-4)
