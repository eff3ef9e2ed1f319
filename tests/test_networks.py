"""Affordance / proposal / critic networks and the losses (smoke sizes, CPU)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mjx_preafford.learning import losses as L
from mjx_preafford.nets.networks import (ModuleNetConfig, ModuleNets, init_params,
                                    matrix_to_rotation_6d, rotation_6d_to_matrix)
from mjx_preafford.nets.pointnet2 import gather_points
import dataclasses

KINDS = ["push", "grasp"]
B, N = 6, 128


def _rot(axis, angle):
    return Rotation.from_rotvec(angle * np.eye(3)[axis]).as_matrix()


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1).astype(np.float32)


def _batch(kind, seed=0, b=B):
    rng = np.random.default_rng(seed)
    if kind == "grasp":
        action = matrix_to_rotation_6d(jnp.asarray(_random_rotations(rng, b)))
        target = (np.arange(b) % 2).astype(np.float32)
    else:
        action = jnp.asarray(rng.uniform(-0.2, 0.2, (b, 2)), jnp.float32)
        target = rng.uniform(-1.0, 1.0, b).astype(np.float32)  # relay targets, some < 0
    return dict(
        xyz=jnp.asarray(rng.uniform(-0.5, 0.5, (b, N, 3)), jnp.float32),
        flag=jnp.asarray((rng.uniform(size=(b, N)) < 0.5).astype(np.float32)),
        contact_idx=jnp.asarray(rng.integers(0, N, b), jnp.int32),
        action=jnp.asarray(action, jnp.float32),
        target=jnp.asarray(target),
    )


@pytest.fixture(scope="module", params=KINDS)
def setup(request):
    kind = request.param
    cfg = ModuleNetConfig.smoke(kind)
    params = init_params(cfg, jax.random.PRNGKey(0))
    model = ModuleNets(cfg)
    batch = _batch(kind)
    out = jax.jit(model.apply)(params, batch["xyz"], batch["flag"], batch["contact_idx"],
                               batch["action"], jax.random.PRNGKey(1))
    return kind, cfg, model, params, batch, out


def _apply(model, params, method, *args):
    return model.apply(params, *args, method=getattr(ModuleNets, method))


# --------------------------------------------------------------------------- #
# Shapes and ranges
# --------------------------------------------------------------------------- #


def test_outputs_shapes_and_ranges(setup):
    kind, cfg, model, params, batch, out = setup
    a, f, lat = cfg.action_dim, cfg.backbone.feat_dim, cfg.latent_dim
    assert out["feats"].shape == (B, N, f)
    assert out["affordance_map"].shape == (B, N)
    assert out["critic"].shape == (B,)
    assert out["mu"].shape == out["logvar"].shape == (B, lat)
    assert out["recon"].shape == (B, a)
    for v in out.values():
        assert np.isfinite(np.asarray(v)).all()
    amap = np.asarray(out["affordance_map"])
    assert (amap >= 0).all() and (amap <= 1).all() and amap.std() > 0
    if kind == "grasp":  # decoded orientations are proper rotations
        r = np.asarray(rotation_6d_to_matrix(out["recon"]))
        np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.eye(3)[None].repeat(B, 0), atol=1e-5)
        np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)


def test_affordance_map_is_pointwise_affordance(setup):
    """One backbone pass gives every point's A(p); it equals A at the gathered feature."""
    _, _, model, params, batch, out = setup
    f_s = gather_points(out["feats"], batch["contact_idx"])
    p = gather_points(batch["xyz"], batch["contact_idx"])
    a = _apply(model, params, "affordance", f_s, p)
    np.testing.assert_allclose(np.asarray(a), np.asarray(out["affordance_map"])[
        np.arange(B), np.asarray(batch["contact_idx"])], rtol=1e-5, atol=1e-6)


def _with_critic_last_layer(params, scale, bias):
    def edit(path, x):
        keys = [getattr(k, "key", None) for k in path]
        if "critic_head" in keys and "dense_1" in keys:
            return x * scale if keys[-1] == "kernel" else x * scale + bias
        return x
    return jax.tree_util.tree_map_with_path(edit, params)


def test_critic_range(setup):
    """C2 (grasp) is squashed into [0, 1]; C1 (push) is a linear, unbounded head."""
    kind, cfg, model, params, batch, out = setup
    f_s = gather_points(out["feats"], batch["contact_idx"])
    p = gather_points(batch["xyz"], batch["contact_idx"])
    act = batch["action"]
    base = np.asarray(_apply(model, params, "critic_score", f_s, p, act))
    for scale, bias in [(1.0, -50.0), (1.0, 50.0), (100.0, 0.0)]:
        edited = _with_critic_last_layer(params, scale, bias)
        s = np.asarray(_apply(model, edited, "critic_score", f_s, p, act))
        if kind == "grasp":
            assert (s >= 0).all() and (s <= 1).all()
        else:  # exactly the affine map of the unedited output: no squashing
            np.testing.assert_allclose(s, scale * base + bias, rtol=1e-4, atol=1e-3)
    if kind == "push":
        neg = np.asarray(_apply(model, _with_critic_last_layer(params, 1.0, -3.0),
                                "critic_score", f_s, p, act))
        assert (neg < 0).all()


def test_proposal_sampling(setup):
    kind, cfg, model, params, batch, out = setup
    f_s = gather_points(out["feats"], batch["contact_idx"])
    p = gather_points(batch["xyz"], batch["contact_idx"])
    s1 = np.asarray(_apply(model, params, "sample", f_s, p, jax.random.PRNGKey(3), 5))
    s2 = np.asarray(_apply(model, params, "sample", f_s, p, jax.random.PRNGKey(3), 5))
    s3 = np.asarray(_apply(model, params, "sample", f_s, p, jax.random.PRNGKey(4), 5))
    assert s1.shape == (B, 5, cfg.action_dim)
    np.testing.assert_array_equal(s1, s2)  # explicit key: deterministic
    assert np.abs(s1 - s3).max() > 1e-6
    assert np.abs(s1[:, 0] - s1[:, 1]).max() > 1e-6  # different z per proposal
    mu, logvar = _apply(model, params, "encode", f_s, p, batch["action"])
    assert mu.shape == logvar.shape == (B, cfg.latent_dim)
    assert np.isfinite(np.asarray(logvar)).all()


def test_rotation_6d_roundtrip():
    rng = np.random.default_rng(0)
    r = _random_rotations(rng, 20)
    np.testing.assert_allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(jnp.asarray(r))),
                               r, atol=1e-5)
    # Gram-Schmidt of a non-orthonormal 6-vector: columns orthonormal, det +1
    x = jnp.asarray(rng.normal(size=(20, 6)), jnp.float32)
    m = np.asarray(rotation_6d_to_matrix(x))
    np.testing.assert_allclose(m.transpose(0, 2, 1) @ m, np.eye(3)[None].repeat(20, 0), atol=1e-5)
    np.testing.assert_allclose(m[:, :, 0], x[:, :3] / np.linalg.norm(x[:, :3], axis=1,
                                                                      keepdims=True), atol=1e-5)


# --------------------------------------------------------------------------- #
# Losses: hand-computed values
# --------------------------------------------------------------------------- #


def test_bce_and_l1_values():
    logits = jnp.array([0.0, 2.0, -1.0, 30.0])
    labels = jnp.array([1.0, 0.0, 1.0, 1.0])
    expect = [math.log(2.0), math.log(1 + math.e ** 2), math.log(1 + math.e), math.log1p(math.exp(-30))]
    np.testing.assert_allclose(L.bce_with_logits(logits, labels), expect, rtol=1e-6)
    np.testing.assert_allclose(L.critic_loss(logits, labels, "grasp"), np.mean(expect), rtol=1e-6)
    np.testing.assert_allclose(L.l1_loss(jnp.array([1.0, -2.0]), jnp.array([0.5, 1.0])), 1.75)
    # C1: L1 to the relay target, output not squashed
    np.testing.assert_allclose(L.critic_loss(jnp.array([-3.0, 2.0]), jnp.array([-1.0, 2.5]), "push"),
                               1.25)
    np.testing.assert_allclose(L.weighted_mean(jnp.array([1.0, 3.0, 5.0]), jnp.array([1.0, 0.0, 1.0])), 3.0)
    assert float(L.weighted_mean(jnp.array([1.0]), jnp.array([0.0]))) == 0.0


def test_push_geometric_loss_values():
    pred = jnp.array([[0.3, 0.4], [0.2, 0.0], [1.0, 1.0]])
    tgt = jnp.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(L.push_geometric_loss(pred, tgt),
                               [0.5 ** 1.6, 0.2 ** 1.6, 0.0], rtol=1e-5)
    g = jax.grad(lambda x: L.push_geometric_loss(x, tgt).sum())(pred)
    assert np.isfinite(np.asarray(g)).all()
    np.testing.assert_allclose(g[2], 0.0)  # zero error: zero (not NaN) gradient
    np.testing.assert_allclose(g[1, 0], 1.6 * 0.2 ** 0.6, rtol=1e-5)


def test_geodesic_values():
    eye = np.eye(3)
    cases = [(_rot(2, math.pi / 2), eye, math.pi / 2),
             (_rot(0, math.pi / 3), _rot(0, -math.pi / 3), 2 * math.pi / 3),
             (_rot(1, 0.25) @ _rot(2, 1.0), _rot(1, 0.25) @ _rot(2, 0.4), 0.6)]
    a = jnp.asarray(np.stack([c[0] for c in cases]), jnp.float32)
    b = jnp.asarray(np.stack([c[1] for c in cases]), jnp.float32)
    want = [c[2] for c in cases]
    np.testing.assert_allclose(L.geodesic_angle(a, b), want, atol=1e-5)
    np.testing.assert_allclose(L.rotation_geometric_loss(matrix_to_rotation_6d(a),
                                                         matrix_to_rotation_6d(b)), want, atol=1e-5)
    # identical rotations: ~0 (clip bias), finite gradient
    x6 = matrix_to_rotation_6d(a)
    assert float(L.rotation_geometric_loss(x6, x6).max()) < 2e-3
    g = jax.grad(lambda x: L.rotation_geometric_loss(x, x6).sum())(x6)
    assert np.isfinite(np.asarray(g)).all()
    np.testing.assert_allclose(L.proposal_geometric_loss(x6, matrix_to_rotation_6d(b), "grasp"),
                               want, atol=1e-5)


def test_kl_and_affordance_target_values():
    mu = jnp.array([[1.0, 0.0], [0.0, 0.0]])
    logvar = jnp.array([[0.0, math.log(2.0)], [0.0, 0.0]])
    np.testing.assert_allclose(L.kl_divergence(mu, logvar),
                               [0.5 + 0.5 * (1.0 - math.log(2.0)), 0.0], rtol=1e-6)
    scores = jnp.array([[0.2, 0.4, 0.9], [1.0, 0.0, 0.5]])
    np.testing.assert_allclose(L.affordance_target(scores), [0.5, 0.5], rtol=1e-6)
    np.testing.assert_allclose(L.affordance_target(scores, topk=2), [0.65, 0.75], rtol=1e-6)  # best two
    np.testing.assert_allclose(L.affordance_target(scores, topk=3), [0.5, 0.5], rtol=1e-6)
    with pytest.raises(ValueError, match="affordance_topk must lie in 0 .. n_affordance_samples"):
        L.TrainConfig(n_affordance_samples=8, affordance_topk=9)
    g = jax.grad(lambda s: L.affordance_loss(jnp.array([0.1, 0.8]), L.affordance_target(s)))(scores)
    np.testing.assert_array_equal(g, 0.0)  # the target is stop-gradient
    np.testing.assert_allclose(L.affordance_loss(jnp.array([0.1, 0.8]), jnp.array([0.5, 0.5])), 0.35)


# --------------------------------------------------------------------------- #
# Gradients and overfitting
# --------------------------------------------------------------------------- #


def test_gradients_finite_and_connected(setup):
    """Every loss term has finite gradients w.r.t. all params; the total reaches all.

    One backward pass of the total suffices for "every term is finite": the
    total is a sum of the terms with positive weights, and in IEEE arithmetic an
    inf or NaN in any term's gradient makes the sum's gradient inf or NaN.
    """
    kind, cfg, _, params, batch, _ = setup
    train = L.TrainConfig.smoke()
    w = train.weights
    assert min(w.critic, w.geometric, w.kl, w.affordance) > 0
    loss_fn = L.make_loss_fn(cfg, train)
    (loss, metrics), grads = jax.jit(jax.value_and_grad(loss_fn, has_aux=True))(
        params, batch, jax.random.PRNGKey(5))
    assert set(metrics) == {"critic", "geometric", "kl", "affordance", "loss"}
    for v in metrics.values():
        assert np.isfinite(float(v))
    for path, g in jax.tree_util.tree_leaves_with_path(grads):
        g = np.asarray(g)
        assert np.isfinite(g).all(), jax.tree_util.keystr(path)
        assert np.abs(g).max() > 0, f"the loss does not reach {jax.tree_util.keystr(path)}"


def _fit(cfg, train, batch, steps):
    params, opt_state = L.init_train_state(cfg, jax.random.PRNGKey(0), train)
    step = jax.jit(L.make_train_step(cfg, train))
    hist = []
    for i in range(steps):
        params, opt_state, m = step(params, opt_state, batch, jax.random.PRNGKey(i))
        hist.append({k: float(v) for k, v in m.items()})
    return hist


def _assert_falls_10x(hist, term):
    first, last = hist[0][term], min(h[term] for h in hist[-10:])
    assert np.isfinite([h[term] for h in hist]).all()
    assert last < first / 10, (term, first, last)


def test_grasp_critic_and_affordance_overfit():
    """C2 (BCE on success labels) and A2 (L1 to given targets) fit a tiny batch."""
    cfg = ModuleNetConfig.smoke("grasp")
    batch = _batch("grasp", seed=1, b=8)
    batch["affordance_target"] = jnp.asarray(np.linspace(0.1, 0.9, 8), jnp.float32)
    train = L.TrainConfig.smoke(learning_rate=3e-3, terms=("critic", "affordance"))
    hist = _fit(cfg, train, batch, 200)
    _assert_falls_10x(hist, "critic")
    _assert_falls_10x(hist, "affordance")


def test_push_affordance_fits_relay_gains_clipped_to_its_range():
    """A1 lies in [0, 1] while C1's relay gains reach about -1: the targets are clipped to [0, 1],
    so A1 fits gains of -0.8 .. 0.8 (the unclipped negative half left an L1 floor of ~0.2)."""
    cfg = ModuleNetConfig.smoke("push")
    batch = _batch("push", seed=1, b=8)
    batch["affordance_target"] = jnp.asarray(np.linspace(-0.8, 0.8, 8), jnp.float32)
    hist = _fit(cfg, L.TrainConfig.smoke(learning_rate=3e-3, terms=("affordance",)), batch, 200)
    _assert_falls_10x(hist, "affordance")
    assert min(h["affordance"] for h in hist[-10:]) < 0.02


def test_the_affordance_also_trains_at_random_object_points():
    """Besides each record's contact point, `affordance_points` points drawn from its cloud's
    valid object points (never environment or padding); a cloud without any repeats its contact."""
    rng = np.random.default_rng(0)
    flag = (rng.uniform(size=(3, 40)) < 0.3).astype(np.float32)
    flag[2] = 0.0  # no object point at all
    valid = rng.uniform(size=(3, 40)) < 0.8
    xyz = rng.normal(size=(3, 40, 3)).astype(np.float32)
    feats = np.concatenate([xyz, np.arange(40, dtype=np.float32)[None, :, None].repeat(3, 0)], -1)  # row id
    idx = np.array([5, 7, 9], np.int32)
    f, p = L._affordance_points(jnp.asarray(feats), jnp.asarray(xyz), {"flag": jnp.asarray(flag),
                                                                      "valid": jnp.asarray(valid)},
                                jnp.asarray(idx), jax.random.key(0), 16)
    rows = np.asarray(f)[..., 3].astype(int)  # (3, 17) which cloud row each point is
    assert f.shape == (3, 17, 4) and p.shape == (3, 17, 3)
    np.testing.assert_array_equal(rows[:, 0], idx)
    np.testing.assert_allclose(np.asarray(p), np.take_along_axis(xyz, rows[..., None], 1))
    for b in (0, 1):
        assert (flag[b, rows[b, 1:]] == 1).all() and valid[b, rows[b, 1:]].all()
        assert len(set(rows[b, 1:])) > 4  # spread over the object, not one point
    assert (rows[2] == 9).all()


def test_step_size_decays_in_a_staircase():
    """Adam's first updates of a parameter with a constant gradient move it by the step size
    itself (m / sqrt(v) = 1): with lr 0.1 halved every 2 steps, by 0.1, 0.1, 0.05, 0.05, 0.025."""
    tx = L.make_optimizer(L.TrainConfig(learning_rate=0.1, weight_decay=0.0, lr_decay=0.5, lr_decay_every=2))
    x, moves = jnp.zeros(()), []
    state = tx.init(x)
    for _ in range(5):
        updates, state = tx.update(jnp.ones(()), state, x)
        moves.append(-float(updates))
        x = x + updates
    np.testing.assert_allclose(moves, [0.1, 0.1, 0.05, 0.05, 0.025], rtol=1e-4)  # float32 bias correction
    constant = L.make_optimizer(L.TrainConfig(learning_rate=0.1, weight_decay=0.0, lr_decay_every=0))
    state = constant.init(x)
    for _ in range(3):
        updates, state = constant.update(jnp.ones(()), state, x)
    np.testing.assert_allclose(-float(updates), 0.1, rtol=1e-4)


def test_push_critic_overfits():
    """C1 (L1 to real-valued relay targets in [-1, 1]) fits a tiny batch."""
    cfg = ModuleNetConfig.smoke("push")
    train = L.TrainConfig.smoke(learning_rate=3e-3, terms=("critic",))
    hist = _fit(cfg, train, _batch("push", seed=1, b=8), 200)
    _assert_falls_10x(hist, "critic")


# --------------------------------------------------------------------------- #
# Separate backbones and the authors' stages
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def separate():
    cfg = ModuleNetConfig.smoke("grasp", separate_backbones=True)
    return cfg, init_params(cfg, jax.random.PRNGKey(0)), _batch("grasp", seed=2)


def _heads(cfg, params, batch):
    """(critic (B,), proposal mu (B, L) and decoded sample (B, A), affordance map (B, N))."""
    model = ModuleNets(cfg)
    feats = model.apply(params, batch["xyz"], batch["flag"], method=ModuleNets.features)
    f_s, p = gather_points(feats, batch["contact_idx"]), gather_points(batch["xyz"], batch["contact_idx"])
    critic = model.apply(params, f_s, p, batch["action"], method=ModuleNets.critic)
    mu, _ = model.apply(params, f_s, p, batch["action"], method=ModuleNets.encode)
    decoded = model.apply(params, f_s, p, jnp.ones_like(mu), method=ModuleNets.decode_raw)
    aff = model.apply(params, feats, batch["xyz"], method=ModuleNets.affordance_map)
    return {"critic": (critic,), "proposal": (mu, decoded), "affordance": (aff,)}, feats


def _perturbed(params, names, scale=0.5):
    key = jax.random.PRNGKey(9)
    out = dict(params["params"])
    for name in names:
        leaves, tree = jax.tree_util.tree_flatten(out[name])
        keys = jax.random.split(key, len(leaves))
        out[name] = tree.unflatten([x + scale * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)])
    return {**params, "params": out}


def test_separate_backbones_keep_each_network_to_its_own_parameters(separate):
    """Each head reads only its own backbone's third of the 3 x F map and its own encoders:
    changing the other networks' parameters leaves its outputs bit-identical, changing its own
    changes them. The shared layout keeps its parameter names (saved modules still load)."""
    from mjx_preafford.nets.networks import NETWORKS
    cfg, params, batch = separate
    assert sorted(params["params"]) == sorted(n for names in NETWORKS.values() for n in names)
    shared = init_params(ModuleNetConfig.smoke("grasp"), jax.random.PRNGKey(0))
    assert sorted(shared["params"]) == ["action_encoder", "affordance_head", "backbone", "critic_head",
                                        "point_encoder", "proposal_decoder", "proposal_encoder"]
    heads = jax.jit(lambda params: _heads(cfg, params, batch))  # one compile for the 7 calls
    ref, feats = heads(params)
    assert feats.shape == (B, N, 3 * cfg.backbone.feat_dim) and cfg.feature_dim == 3 * cfg.backbone.feat_dim
    for net in NETWORKS:
        others = [n for k, names in NETWORKS.items() if k != net for n in names]
        got, _ = heads(_perturbed(params, others))
        for a, b in zip(got[net], ref[net]):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=net)
        mine, _ = heads(_perturbed(params, NETWORKS[net]))
        assert all(np.abs(np.asarray(a) - np.asarray(b)).max() > 1e-4 for a, b in zip(mine[net], ref[net])), net


def test_a_stage_trains_its_own_network_alone(separate):
    """only_terms_networks: the critic stage lowers the critic loss and leaves every proposal and
    affordance parameter exactly as initialised (weight decay included); the affordance stage
    then moves the affordance network alone. A shared backbone cannot be staged."""
    from mjx_preafford.nets.networks import NETWORKS
    cfg, params0, batch = separate
    batch = dict(batch, affordance_target=jnp.linspace(0.1, 0.9, B))
    for stage, steps in (("critic", 12), ("affordance", 4)):
        train = L.TrainConfig.smoke(learning_rate=3e-3, terms=(stage,), only_terms_networks=True)
        step = jax.jit(L.make_train_step(cfg, train))
        params, opt_state = params0, L.make_optimizer(train).init(params0)
        hist = []
        for i in range(steps):
            params, opt_state, m = step(params, opt_state, batch, jax.random.PRNGKey(i))
            hist.append(float(m[stage]))
        for name, value in params["params"].items():
            moved = max(float(jnp.abs(a - b).max()) for a, b in zip(jax.tree_util.tree_leaves(value),
                                                                   jax.tree_util.tree_leaves(params0["params"][name])))
            assert (moved > 0) == (name in NETWORKS[stage]), (stage, name, moved)
        assert hist[-1] < hist[0], (stage, hist)
    with pytest.raises(ValueError, match="needs separate backbones"):
        L.make_train_step(ModuleNetConfig.smoke("grasp"), L.TrainConfig.smoke(terms=("critic",),
                                                                               only_terms_networks=True))


@pytest.mark.parametrize("kind", KINDS)
def test_networks_read_lengths_in_their_unit(kind):
    """A module whose unit is 0.1 m, given a cloud in metres, computes exactly what the same parameters
    compute in a unit of 1 given the cloud in decimetres with radii in decimetres (geometry is
    scale-free: FPS, ball query and inverse-distance weights), and a push decoded in m is the
    decimetre module's output / 10."""
    cfg = ModuleNetConfig.smoke(kind)
    assert cfg.backbone.length_unit == 0.1
    dm = dataclasses.replace(cfg, backbone=dataclasses.replace(
        cfg.backbone, length_unit=1.0, radii=tuple(10 * r for r in cfg.backbone.radii)))
    params = init_params(cfg, jax.random.key(3))
    b = _batch(kind, seed=4)
    xyz, flag, idx, action = b["xyz"], b["flag"], b["contact_idx"], b["action"]
    act_dm = 10 * action if kind == "push" else action
    f_m = ModuleNets(cfg).apply(params, xyz, flag, method=ModuleNets.features)
    f_dm = ModuleNets(dm).apply(params, 10 * xyz, flag, method=ModuleNets.features)
    np.testing.assert_allclose(f_m, f_dm, rtol=1e-4, atol=1e-5)
    p = gather_points(xyz, idx)
    f_s = gather_points(f_m, idx)
    c_m = ModuleNets(cfg).apply(params, f_s, p, action, method=ModuleNets.critic)
    c_dm = ModuleNets(dm).apply(params, f_s, 10 * p, act_dm, method=ModuleNets.critic)
    np.testing.assert_allclose(c_m, c_dm, rtol=1e-4, atol=1e-5)
    z = jax.random.normal(jax.random.key(5), (len(idx), cfg.latent_dim))
    d_m = ModuleNets(cfg).apply(params, f_s, p, z, method=ModuleNets.decode_raw)
    d_dm = ModuleNets(dm).apply(params, f_s, 10 * p, z, method=ModuleNets.decode_raw)
    np.testing.assert_allclose(d_m, d_dm / 10 if kind == "push" else d_dm, rtol=1e-4, atol=1e-6)
