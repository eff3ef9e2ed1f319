"""Measuring the pre-grasp mechanisms: the collector's pushes toward a feature and whether the
states they leave are graspable by the collector's own grasps, in MuJoCo C.

Used by `bench/bench_mechanisms.py` (the BENCHMARKS.md table) and `tests/test_mechanisms.py`.
A state is graspable when the best of `grasps` collector grasps (`World.grasp_actions`: rim
pinches for hard objects) succeeds; that is the question the push module's training asks of a
push (relay.py scores graspability with the grasp module instead).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.sim import Episodes
from mjx_preafford.sim.reference import c_outcomes


def toward_pushes(world, category: str, n: int, key: jax.Array, with_feature: bool = False):
    """n pre-grasp episodes (numpy Episodes) of `category` in `world` whose push goes toward the
    feature, from the collector's own sampler (`World.sample`, a pre-grasp world): batches are
    drawn and their toward-feature pushes kept, so the pushes follow the collector's
    toward-feature distribution (the placement's gap included). with_feature: also return each
    episode's feature (n,) int32, an index into placement.FEATURES (the multi scene draws one of
    four per episode): -> (Episodes, feature)."""
    if world.task != "pregrasp":
        raise ValueError(f"toward_pushes needs a pre-grasp world, got task {world.task!r}")
    kept, features, have, i = [], [], 0, 0
    seed = int(jax.random.randint(key, (), 0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    while have < n:
        ids = jnp.asarray(rng.choice(world.objects_of[category], 4 * n).astype(np.int32))
        ep, feature, toward = world.sample(jax.random.fold_in(key, i), ids)
        keep = np.flatnonzero(np.asarray(toward))[:n - have]
        kept.append(jax.tree_util.tree_map(lambda x: np.asarray(x)[keep], ep))
        features.append(np.asarray(feature)[keep].astype(np.int32))
        have, i = have + len(keep), i + 1
    episodes = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *kept)
    return (episodes, np.concatenate(features)) if with_feature else episodes


def best_of(world, ids, pos, quat, grasps: int, key: jax.Array, nthread: int | None = None):
    """The collector's grasps of objects ids (B,) at poses pos (B, 3) m, quat (B, 4) wxyz:
    `grasps` per state, simulated in MuJoCo C (the world's C models). -> (graspable (B,) bool:
    some valid grasp succeeded, single-grasp success (B,) float: successes / valid grasps,
    valid grasps (B,) int)."""
    b = len(ids)
    rep = lambda x, t: np.repeat(np.asarray(x), grasps, axis=0).astype(t)
    ids_r, pos_r, quat_r = rep(ids, np.int32), rep(pos, np.float32), rep(quat, np.float32)
    acts = np.asarray(world.grasp_actions(key, jnp.asarray(ids_r), jnp.asarray(pos_r), jnp.asarray(quat_r)))
    out = c_outcomes(world.sim, world.models, Episodes(ids_r, pos_r, quat_r, acts), "grasp", nthread)
    valid = ~np.asarray(out.invalid)
    ok = (np.asarray(out.success) & valid).reshape(b, grasps)
    n_valid = valid.reshape(b, grasps).sum(1)
    return ok.any(1), ok.sum(1) / np.maximum(n_valid, 1), n_valid
