"""Inference choices (policy.py), frame conversions (frames.py) and relay labels (relay.py),
against numpy references and hand-computed numbers. Smoke-sized, untrained networks."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.perception import frames
from mjx_preafford.policy import policy, relay
from mjx_preafford.perception.camera import look_at, world_to_base
from mjx_preafford.nets.networks import ModuleNetConfig, ModuleNets, init_params, rotation_6d_to_matrix
from mjx_preafford.sim.kinematics import euler_zyx_to_mat

B, N = 3, 128
CFG = policy.PolicyConfig(top_points=5, proposals=4)
# Compiled, as evaluation runs them (op by op they compiled ~700 one-op programs, ~70 s); a
# test that compares several calls on one cloud makes them one program (XLA shares the backbone).
propose = jax.jit(policy.propose, static_argnums=(0, 4))
best = jax.jit(policy.best)


def host(tree):
    """Results as numpy, so that the checks below index arrays without dispatching JAX ops."""
    return jax.tree_util.tree_map(np.asarray, tree)


@pytest.fixture(scope="module")
def nets():
    g, p = ModuleNetConfig.smoke("grasp"), ModuleNetConfig.smoke("push")
    return (g, init_params(g, jax.random.key(0))), (p, init_params(p, jax.random.key(1)))


def _clouds(seed=0):
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-0.5, 0.5, (B, N, 3)).astype(np.float32)
    flag = np.zeros((B, N), np.float32)
    flag[:, : N // 4] = 1.0  # object rows first, as the renderer writes them
    return jnp.asarray(np.concatenate([xyz, flag[..., None]], -1))


def test_best_is_the_numpy_argmax(nets):
    (g, pg), _ = nets
    pts = _clouds()
    prop = host(propose(g, pg, pts, jax.random.key(3), CFG))
    assert prop.scores.shape == (B, 5, 4) and prop.actions.shape == (B, 5, 4, 6)
    choice, pts = host(best(pts, prop)), np.asarray(pts)
    s = prop.scores
    for b in range(B):
        k, p = np.unravel_index(np.argmax(s[b]), s[b].shape)
        assert choice.idx[b] == prop.idx[b, k]
        np.testing.assert_allclose(choice.score[b], s[b, k, p])
        np.testing.assert_allclose(choice.action[b], prop.actions[b, k, p])
        np.testing.assert_allclose(choice.point[b], pts[b, prop.idx[b, k], :3])


def test_candidates_are_top_affordance_object_points(nets):
    (g, pg), _ = nets
    pts = _clouds(1)
    prop = host(propose(g, pg, pts, jax.random.key(0), CFG))
    aff = prop.affordance
    assert np.all(aff[:, N // 4:] == -1.0) and np.all((aff[:, : N // 4] >= 0) & (aff[:, : N // 4] <= 1))
    for b in range(B):
        expect = np.argsort(-aff[b], kind="stable")[:5]
        assert set(np.asarray(prop.idx[b]).tolist()) == set(expect.tolist())
        assert np.all(np.asarray(prop.idx[b]) < N // 4)


def test_clouds_with_fewer_object_rows_than_top_points_never_choose_the_environment(nets):
    """3 object rows, 5 top points: the 2 environment rows that fill the top k are no candidates
    (their scores -inf), the best grasp is on the object and the grasp score is the mean over the
    object rows' 3 x 4 proposals alone (numpy); a cloud without object rows scores 0."""
    (g, pg), _ = nets
    pts = np.array(_clouds(3))
    pts[:, :, 3] = 0.0
    pts[:, :3, 3] = 1.0
    pts[-1, :, 3] = 0.0  # the last cloud: no object row at all
    both = jax.jit(lambda pg, pts, key: (policy.grasp_score(g, pg, pts, key, CFG), policy.propose(g, pg, pts, key, CFG)))
    (score, choice), prop = host(both(pg, jnp.asarray(pts), jax.random.key(2)))
    on = pts[np.arange(B)[:, None], prop.idx, 3] > 0.5
    assert on[:-1].sum(axis=1).tolist() == [3] * (B - 1) and not on[-1].any()
    assert np.isneginf(prop.scores[~on]).all() and np.isfinite(prop.scores[on]).all()
    assert (pts[np.arange(B - 1), choice.idx[:-1], 3] == 1.0).all()
    expect = [prop.scores[b][on[b]].mean() for b in range(B - 1)]
    np.testing.assert_allclose(score[:-1], expect, rtol=1e-6)
    assert score[-1] == 0.0


def test_grasp_score_is_mean_c2_and_in_unit_interval(nets):
    (g, pg), _ = nets
    pts, key = _clouds(2), jax.random.key(5)
    both = jax.jit(lambda pg, pts, key: (policy.grasp_score(g, pg, pts, key, CFG), policy.propose(g, pg, pts, key, CFG)))
    (score, choice), prop = host(both(pg, pts, key))
    np.testing.assert_allclose(score, np.asarray(prop.scores).mean(axis=(1, 2)), rtol=1e-6)
    assert np.all((np.asarray(score) >= 0) & (np.asarray(score) <= 1))
    assert np.all(np.asarray(choice.score) >= np.asarray(score))  # the best is at least the mean
    r = rotation_6d_to_matrix(choice.action)  # proposals are proper rotations
    np.testing.assert_allclose(np.asarray(r @ jnp.swapaxes(r, -1, -2)), np.broadcast_to(np.eye(3), (B, 3, 3)),
                               atol=1e-5)


def test_a_staged_module_ranks_by_its_affordance_net_and_scores_by_its_critic():
    """Separate backbones (--schedule staged) in the policy: a changed critic changes the scores
    alone (same candidate points, same proposals), a changed affordance net the ranking alone."""
    from mjx_preafford.nets.networks import NETWORKS
    g = ModuleNetConfig.smoke("grasp", separate_backbones=True)
    pg = init_params(g, jax.random.key(0))

    def changed(network):
        out = dict(pg["params"])
        for name in NETWORKS[network]:
            out[name] = jax.tree_util.tree_map(lambda x: x * 1.5 + 0.05, out[name])
        return {**pg, "params": out}

    pts, key = _clouds(4), jax.random.key(6)
    run = jax.jit(lambda params: propose(g, params, pts, key, CFG))
    base, critic, aff = (host(run(p)) for p in (pg, changed("critic"), changed("affordance")))
    for a, b in ((base.idx, critic.idx), (base.affordance, critic.affordance), (base.actions, critic.actions)):
        np.testing.assert_array_equal(a, b)
    assert np.abs(critic.scores - base.scores).max() > 1e-3
    assert np.abs(aff.affordance - base.affordance).max() > 1e-3


def test_push_baselines(nets):
    _, (p, pp) = nets
    pts, key = _clouds(3), jax.random.key(7)
    methods = ("preafford", "random_direction", "center_point")
    traces = []

    def by_id(pp, pts, key, i):
        traces.append(i)
        return policy.choose_push(p, pp, pts, key, CFG, i)

    # The method is data: one program for all three.
    by_id = jax.jit(by_id)
    pre, rnd, cen = (host(by_id(pp, pts, key, np.int32(policy.push_method_id(m)))) for m in methods)
    assert len(traces) == 1
    # Random direction keeps the affordance point and the proposal's length, not its direction.
    np.testing.assert_array_equal(rnd.idx, pre.idx)
    np.testing.assert_allclose(np.linalg.norm(rnd.action, axis=-1), np.linalg.norm(pre.action, axis=-1), rtol=1e-5)
    assert not np.allclose(rnd.action, pre.action)
    # The references, in one program (op by op they would compile hundreds of one-op programs):
    # propose's candidates, the critic's score of the centre push, and the samples of the
    # centre row repeated as choose_push scores it.
    model = ModuleNets(p)

    @jax.jit
    def references(pp, pts, key, idx, point, action):
        prop = policy.propose(p, pp, pts, key, CFG)
        feats, _ = policy.affordance_map(p, pp, pts)
        critic = model.apply(pp, feats[jnp.arange(B), idx], point, action, method=ModuleNets.critic_score)
        rep = jnp.broadcast_to(idx[:, None], (B, CFG.top_points))
        return prop, critic, policy.score_at(p, pp, feats, pts[..., :3], rep, key, CFG.proposals)

    prop, critic, (acts, scores) = host(references(pp, pts, jax.random.split(key)[0], cen.idx, cen.point, cen.action))
    # PreAfford's push is the best of propose's candidates (the numpy argmax of test_best...).
    np.testing.assert_allclose(pre.score, prop.scores.reshape(B, -1).max(-1), rtol=1e-6)
    x = np.asarray(pts)
    for b in range(B):
        obj = x[b, x[b, :, 3] > 0.5, :3]
        expect = np.argmin(np.linalg.norm(obj - obj.mean(0), axis=1))
        assert cen.idx[b] == expect
        np.testing.assert_allclose(cen.point[b], x[b, expect, :3])
    # The centre push's score is what the critic gives its action at that point ...
    np.testing.assert_allclose(critic, cen.score, rtol=1e-5, atol=1e-6)
    # ... and the best of the `proposals` samples at that one row: the repeated candidate rows
    # (there for the shared program) add no samples.
    first = np.argmax(scores[:, 0], -1)
    np.testing.assert_allclose(cen.score, scores[np.arange(B), 0, first], rtol=1e-6)
    np.testing.assert_allclose(cen.action, acts[np.arange(B), 0, first], rtol=1e-6)
    assert np.any(scores[:, 1:].max((1, 2)) > cen.score)  # other rows' samples score higher
    with pytest.raises(ValueError, match="push method"):
        policy.choose_push(p, pp, pts, key, CFG, "sideways")
    with pytest.raises(ValueError, match=r"push method index must lie in \[0, 3\), got 3"):
        policy.choose_push(p, pp, pts, key, CFG, np.int32(3))


def test_policy_config_errors():
    with pytest.raises(ValueError, match="top_points"):
        policy.PolicyConfig(top_points=0)
    with pytest.raises(ValueError, match="necessity_threshold"):
        policy.PolicyConfig(necessity_threshold=1.5)


def _frame():
    cam = look_at(jnp.array([1.9, -1.2, 2.1]), jnp.array([0.05, 0.1, 0.78]))
    return world_to_base(cam), jnp.array([0.05, 0.1, 0.78])


def test_frames_round_trip_and_numpy_reference():
    rot, origin = _frame()
    r, o = np.asarray(rot, np.float64), np.asarray(origin, np.float64)
    assert np.allclose(r[2], [0, 0, 1], atol=1e-6)  # gravity aligned: pushes stay planar
    push = jnp.array([0.12, -0.03, 0.76, 0.08, -0.05])
    p1, d = frames.push_to_cloud(rot, origin, push)
    np.testing.assert_allclose(p1, r @ (np.asarray(push[:3]) - o), atol=1e-6)
    np.testing.assert_allclose(d, (r @ np.array([0.08, -0.05, 0.0]))[:2], atol=1e-6)
    np.testing.assert_allclose(frames.push_to_world(rot, origin, p1, d), push, atol=1e-6)
    grasp = jnp.array([0.02, 0.04, 0.80, 0.7, -0.4, 1.1])
    p2, r6 = frames.grasp_to_cloud(rot, origin, grasp)
    world_rot = np.asarray(euler_zyx_to_mat(grasp[3:]))
    np.testing.assert_allclose(rotation_6d_to_matrix(r6), r @ world_rot, atol=1e-5)
    np.testing.assert_allclose(frames.grasp_to_world(rot, origin, p2, r6), grasp, atol=1e-5)


def test_nearest_object_point_matches_numpy():
    pts = np.asarray(_clouds(4))
    q = np.random.default_rng(0).uniform(-0.5, 0.5, (B, 3)).astype(np.float32)
    idx, dist = frames.nearest_object_point(jnp.asarray(pts), jnp.asarray(q))
    for b in range(B):
        d = np.linalg.norm(pts[b, :, :3] - q[b], axis=1)
        d[pts[b, :, 3] < 0.5] = np.inf
        assert idx[b] == np.argmin(d)
        np.testing.assert_allclose(dist[b], d.min(), rtol=1e-5)
    env_only = jnp.asarray(pts).at[..., 3].set(0.0)
    _, dist = frames.nearest_object_point(env_only, jnp.asarray(q))
    assert np.all(np.asarray(dist) >= frames.FAR)


def test_relay_target_hand_computed():
    cfg = relay.RelayConfig(displacement_scale=0.5, rotation=True, rotation_scale=math.pi / 2)  # the term is off by default
    t, p_d, p_r, p_s = relay.relay_target(jnp.array([0.2, 0.2, 0.9]), jnp.array([0.9, 0.9, 0.1]),
                                          jnp.array([[0.3, 0.4, 0.1], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]),
                                          jnp.array([math.pi / 2, 0.0, 0.0]),
                                          jnp.array([False, True, False]), jnp.array([False, False, False]), cfg)
    # row 0: |d_xy| = 0.5 -> p_d = e^-1; rotation pi/2 -> p_r = e^-1; gain 0.7
    np.testing.assert_allclose(t[0], math.exp(-2) * 0.7, rtol=1e-6)
    assert float(t[1]) == 0.0 and float(p_s[1]) == 0.0  # fell off the table: no credit
    np.testing.assert_allclose(t[2], math.exp(-0.2) * -0.8, rtol=1e-6)  # a push that spoils a grasp
    assert float(p_d[1]) == 1.0 and float(p_r[1]) == 1.0
    with pytest.raises(ValueError, match="positive"):
        relay.RelayConfig(displacement_scale=0.0)
