"""The pre-grasp mechanisms happen under the collector's own pushes (MuJoCo C): a flat phone that
no collector grasp lifts is pushed toward the edge or the slot by the collector's toward-feature
pushes (fixed seed) and is then lifted by one of 16 collector grasps; lying flat in the open,
no hard training category is lifted. Rates over many pushes: bench/bench_mechanisms.py."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytestmark = pytest.mark.timeout(900)

HARD = ("phone", "laptop", "keyboard", "book", "cap")


def _world(scene: str, cats: tuple[str, ...], instances: int = 2):
    from mjx_preafford.data.config import CollectConfig
    from mjx_preafford.data.world import build_worlds, load_objects

    cfg = CollectConfig(engine="c", task="pregrasp", categories=cats, instances=instances, scenes=(scene,))
    return build_worlds(cfg, load_objects(cfg, cats), cats)[scene]


def test_toward_push_lengths_carry_the_leading_end_past_the_feature_line():
    """A toward push's length, projected on the feature direction, is the gap from the object's
    leading end to the feature's line plus a share in TOWARD_REACH of its extent along it
    (numpy on the same surface samples), unless clipped; inward pushes keep |N(0.12, 0.05)|."""
    from mjx_preafford.sim.actions import FEATURE_DIRECTIONS, PUSH_LENGTH, TOWARD_REACH, sample_push
    from mjx_preafford.sim.config import PushConfig
    from mjx_preafford.sim.kinematics import quat_to_mat

    world = _world("edge", ("phone",), instances=1)
    n = 64
    ep, feature, _ = world.sample(jax.random.key(4), jnp.zeros(n, jnp.int32))
    line = float(world.feature_lines[0])
    push, toward = jax.jit(jax.vmap(lambda k, p, q: sample_push(
        k, world.surface_points[0], world.surface_normals[0], p, q, jnp.int32(0), world.boxes[0],
        world.features.table_top, scenery=world.scenery, with_mode=True, feature_line=jnp.float32(line))))(
        jax.random.split(jax.random.key(5), n), ep.object_pos, ep.object_quat)
    push, toward = np.asarray(push), np.asarray(toward)
    assert 5 < toward.sum() < n - 5
    f = FEATURE_DIRECTIONS[0]
    pts = np.asarray(world.surface_points[0])
    for e in np.flatnonzero(toward):
        along = (pts @ np.asarray(quat_to_mat(ep.object_quat[e])).T + np.asarray(ep.object_pos[e]))[:, :2] @ f
        d = push[e, 3:5]
        length, cos = np.linalg.norm(d), max(d @ f / np.linalg.norm(d), 0.5)
        if PUSH_LENGTH[2] + 1e-4 < length < PushConfig().max_push - 1e-4:  # not clipped
            share = (length * cos - (line - along.max())) / np.ptp(along)
            assert TOWARD_REACH[0, 0] - 1e-3 <= share <= TOWARD_REACH[0, 1] + 1e-3, (e, share)
    inward = np.linalg.norm(push[~toward, 3:5], axis=1)
    assert PUSH_LENGTH[2] - 1e-6 <= inward.min() and inward.max() <= PUSH_LENGTH[3] + 1e-6


@pytest.mark.parametrize("scene", ["edge", "slot"])
def test_toward_pushes_make_flat_phones_graspable(scene):
    """Edge overhang and slot tip: of 8 collector pushes of phones toward the feature (fixed
    seed), no pushed-from state is graspable (best of 16 collector grasps fails), and at least
    2 of the states they push to are (one of 16 grasps lifts the phone), the push safe and
    the phone still on the table."""
    from mjx_preafford.sim.mechanisms import best_of, toward_pushes
    from mjx_preafford.sim.reference import c_outcomes

    world = _world(scene, ("phone",))
    ep = toward_pushes(world, "phone", 8, jax.random.key(11))
    push = c_outcomes(world.sim, world.models, ep, "push")
    assert not np.asarray(push.invalid).any()
    before, *_ = best_of(world, ep.object_id, push.object_pos_before, push.object_quat_before, 16, jax.random.key(12))
    after, *_ = best_of(world, ep.object_id, push.object_pos_after, push.object_quat_after, 16, jax.random.key(13))
    reached = after & ~np.asarray(push.unsafe) & ~np.asarray(push.fell)
    assert not before.any(), before
    assert reached.sum() >= 2, (after, np.asarray(push.fell))


def test_flat_hard_objects_in_the_open_are_ungraspable():
    """Lying flat in the middle of the table (no feature within 0.2 m), no state of any hard
    training category is lifted by any of 16 collector grasps (rim pinches included: the lower
    finger would be in the table)."""

    n = 3
    graspable, single, valid = _flat_in_the_open(_world("edge", HARD, instances=1), len(HARD), n, 21, 0.15)
    assert (valid > 0).all()
    assert not graspable.any(), {HARD[i // n]: float(s) for i, s in enumerate(single) if s > 0}


def _flat_in_the_open(world, categories: int, n: int, seed: int, spread: float):
    """n collector placements of each of the world's first `categories` objects (one instance
    per category), moved to lie within +-spread m of the table's centre, each tried with the
    best of 16 collector grasps in MuJoCo C. -> mechanisms.best_of's (graspable, single, valid)."""
    from mjx_preafford.sim.mechanisms import best_of
    ids = np.repeat(np.arange(categories), n).astype(np.int32)
    ep, *_ = world.sample(jax.random.key(seed), jnp.asarray(ids))
    pos = np.array(ep.object_pos)
    pos[:, :2] = np.random.default_rng(seed + 1).uniform(-spread, spread, (len(ids), 2))
    return best_of(world, ids, pos, np.asarray(ep.object_quat), 16, jax.random.key(seed + 2))


UNSEEN_NEW = ("tray", "paddle_board", "frisbee")  # the unseen hard generators no training category uses


def test_unseen_hard_objects_are_ungraspable_flat_and_graspable_past_the_edge():
    """The unseen hard shapes keep the paper's premise: lying flat in the middle of the table no
    state (3 per category) is lifted by any of 16 collector grasps, and of 6 collector pushes
    toward the edge (fixed seed) at least one leaves a state that one of 16 collector grasps
    lifts, the push safe and the object on the table (rates: docs/mechanisms.md)."""
    from mjx_preafford.sim.mechanisms import best_of, toward_pushes
    from mjx_preafford.sim.reference import c_outcomes

    world = _world("edge", UNSEEN_NEW, instances=1)
    n = 3
    graspable, single, valid = _flat_in_the_open(world, len(UNSEEN_NEW), n, 31, 0.1)
    assert (valid > 0).all()
    assert not graspable.any(), {UNSEEN_NEW[i // n]: float(s) for i, s in enumerate(single) if s > 0}
    for j, category in enumerate(UNSEEN_NEW):
        push_ep = toward_pushes(world, category, 6, jax.random.fold_in(jax.random.key(34), j))
        push = c_outcomes(world.sim, world.models, push_ep, "push")
        after, *_ = best_of(world, push_ep.object_id, push.object_pos_after, push.object_quat_after, 16,
                            jax.random.fold_in(jax.random.key(35), j))
        reached = after & ~np.asarray(push.invalid) & ~np.asarray(push.unsafe) & ~np.asarray(push.fell)
        assert reached.any(), (category, after, np.asarray(push.fell))
