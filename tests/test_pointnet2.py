"""PointNet++ primitives against explicit-loop numpy references, and backbone properties."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.nets.pointnet2 import (BackboneConfig, PointNet2SSG, ball_query,
                                     farthest_point_sample, gather_points,
                                     three_nn_interpolate)

SEEDS = [0, 1, 2, 3]


def _cloud(rng, b, n, scale=1.0):
    return (rng.uniform(-0.5, 0.5, (b, n, 3)) * scale).astype(np.float32)


# --------------------------------------------------------------------------- #
# numpy references (deliberately naive: explicit loops, float64)
# --------------------------------------------------------------------------- #


def fps_ref(pts, n_samples, start, valid=None):
    """Greedy FPS by definition: next = the unselected valid point whose distance
    to its nearest selected point is largest (lowest index on ties); once every
    valid point is selected, repeat the lowest-index valid point."""
    pts = pts.astype(np.float64)
    n = len(pts)
    valid = np.ones(n, bool) if valid is None else valid
    sel = [start]
    while len(sel) < n_samples:
        best, best_d = None, -1.0
        for i in range(n):
            if not valid[i] or i in sel:
                continue
            d = min(float(np.sum((pts[i] - pts[j]) ** 2)) for j in sel)
            if d > best_d:
                best, best_d = i, d
        sel.append(best if best is not None else int(np.flatnonzero(valid)[0]))
    return np.array(sel)


def ball_query_ref(pts, centres, radius, k, valid=None):
    """The pointnet2_ops CUDA kernel, transcribed."""
    pts, centres = pts.astype(np.float64), centres.astype(np.float64)
    n = len(pts)
    valid = np.ones(n, bool) if valid is None else valid
    out = np.zeros((len(centres), k), np.int64)
    for s, c in enumerate(centres):
        cnt = 0
        for i in range(n):
            if cnt == k:
                break
            if valid[i] and np.sum((pts[i] - c) ** 2) < radius ** 2:
                if cnt == 0:
                    out[s, :] = i
                out[s, cnt] = i
                cnt += 1
    return out


def three_nn_ref(query, known, feats, eps=1e-8):
    query, known, feats = (a.astype(np.float64) for a in (query, known, feats))
    out = np.zeros((len(query), feats.shape[1]))
    for q in range(len(query)):
        d = np.sqrt(np.sum((known - query[q]) ** 2, axis=1))
        nn3 = np.argsort(d, kind="stable")[:3]
        w = 1.0 / (d[nn3] + eps)
        w = w / w.sum()
        for j, i in enumerate(nn3):
            out[q] += w[j] * feats[i]
    return out


# --------------------------------------------------------------------------- #
# FPS
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("seed", SEEDS)
def test_fps_matches_reference(seed):
    rng = np.random.default_rng(seed)
    pts = _cloud(rng, 2, 150)
    start = rng.integers(0, 150, 2).astype(np.int32)
    got = np.asarray(farthest_point_sample(jnp.asarray(pts), 24, start_index=jnp.asarray(start)))
    assert got.shape == (2, 24) and got.dtype == np.int32
    for b in range(2):
        np.testing.assert_array_equal(got[b], fps_ref(pts[b], 24, int(start[b])))
    # default start: index 0; unbatched input gives unbatched output
    got0 = np.asarray(farthest_point_sample(jnp.asarray(pts[0]), 24))
    np.testing.assert_array_equal(got0, fps_ref(pts[0], 24, 0))


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_fps_valid_mask_never_picks_padding(seed):
    rng = np.random.default_rng(seed)
    n = 120
    pts = _cloud(rng, 2, n)
    valid = rng.uniform(size=(2, n)) < 0.7
    valid[:, 0] = False  # the default start must skip to the first valid point
    pts[~valid] = 100.0 + rng.uniform(size=(int((~valid).sum()), 3))  # far: tempting
    got = np.asarray(farthest_point_sample(jnp.asarray(pts), 20, valid=jnp.asarray(valid)))
    for b in range(2):
        assert valid[b, got[b]].all()
        first = int(np.flatnonzero(valid[b])[0])
        np.testing.assert_array_equal(got[b], fps_ref(pts[b], 20, first, valid[b]))
    # unmasked FPS does pick the far padding: the mask test above is meaningful
    unmasked = np.asarray(farthest_point_sample(jnp.asarray(pts), 20))
    assert not valid[0, unmasked[0]].all()


def test_fps_fewer_valid_than_requested():
    rng = np.random.default_rng(7)
    pts = _cloud(rng, 1, 64)
    valid = np.zeros((1, 64), bool)
    valid[0, [5, 9, 17, 30, 41]] = True
    got = np.asarray(farthest_point_sample(jnp.asarray(pts), 12, valid=jnp.asarray(valid)))[0]
    assert sorted(got[:5].tolist()) == [5, 9, 17, 30, 41]
    np.testing.assert_array_equal(got[5:], 5)  # repeats the lowest-index valid point
    np.testing.assert_array_equal(got, fps_ref(pts[0], 12, 5, valid[0]))


def test_fps_random_start_from_key():
    rng = np.random.default_rng(3)
    pts = jnp.asarray(_cloud(rng, 4, 100))
    valid = jnp.asarray(rng.uniform(size=(4, 100)) < 0.5)
    a = np.asarray(farthest_point_sample(pts, 10, key=jax.random.PRNGKey(0), valid=valid))
    b = np.asarray(farthest_point_sample(pts, 10, key=jax.random.PRNGKey(0), valid=valid))
    np.testing.assert_array_equal(a, b)
    assert np.asarray(valid)[np.arange(4)[:, None], a].all()
    for i in range(4):
        np.testing.assert_array_equal(
            a[i], fps_ref(np.asarray(pts[i]), 10, int(a[i, 0]), np.asarray(valid[i])))


# --------------------------------------------------------------------------- #
# Ball query
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("seed", SEEDS)
def test_ball_query_matches_reference(seed):
    rng = np.random.default_rng(seed)
    n, s, k, radius = 300, 40, 8, 0.2
    pts = _cloud(rng, 2, n)
    cidx = rng.integers(0, n, (2, s))
    centres = pts[np.arange(2)[:, None], cidx]
    centres[:, -3:] += 5.0  # a few centres with no neighbour at all
    got = np.asarray(ball_query(jnp.asarray(pts), jnp.asarray(centres), radius, k))
    assert got.shape == (2, s, k) and got.dtype == np.int32
    for b in range(2):
        np.testing.assert_array_equal(got[b], ball_query_ref(pts[b], centres[b], radius, k))
    n_in = (((pts[:, None] - centres[:, :, None]) ** 2).sum(-1) < radius ** 2).sum(-1)
    assert (n_in > k).any() and (n_in < k).any()  # both overflow and padding exercised
    # the centre itself is always found (its own index is among the neighbours
    # unless K earlier-index points filled the ball)
    assert (got[:, :-3, 0] <= cidx[:, :-3]).all()
    np.testing.assert_array_equal(got[:, -3:], 0)


def test_ball_query_radius_is_strict():
    """Points exactly at the radius are outside (``d^2 < r^2``, like the CUDA op)."""
    line = np.zeros((1, 9, 3), np.float32)
    line[0, :, 0] = np.arange(9) * 0.25  # exact in float32, as are 0.25^2 and 0.5^2
    got = np.asarray(ball_query(jnp.asarray(line), jnp.asarray(line[:, 4:5]), 0.5, 4))
    np.testing.assert_array_equal(got[0, 0], [3, 4, 5, 3])  # 2 and 6 lie at exactly 0.5 m


def test_ball_query_valid_mask():
    rng = np.random.default_rng(11)
    pts = _cloud(rng, 2, 200)
    valid = rng.uniform(size=(2, 200)) < 0.6
    centres = pts[:, :30]
    got = np.asarray(ball_query(jnp.asarray(pts), jnp.asarray(centres), 0.25, 12,
                                valid=jnp.asarray(valid)))
    for b in range(2):
        np.testing.assert_array_equal(got[b], ball_query_ref(pts[b], centres[b], 0.25, 12, valid[b]))


# --------------------------------------------------------------------------- #
# 3-NN interpolation
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("seed", SEEDS)
def test_three_nn_interpolate_matches_reference(seed):
    rng = np.random.default_rng(seed)
    q = _cloud(rng, 2, 90)
    known = _cloud(rng, 2, 17)
    known[:, 0] = q[:, 0]  # an exact hit: distance 0, weight ~1 (eps path)
    feats = rng.normal(size=(2, 17, 5)).astype(np.float32)
    got = np.asarray(three_nn_interpolate(jnp.asarray(q), jnp.asarray(known), jnp.asarray(feats)))
    assert got.shape == (2, 90, 5)
    for b in range(2):
        np.testing.assert_allclose(got[b], three_nn_ref(q[b], known[b], feats[b]),
                                   rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(got[:, 0], feats[:, 0], atol=1e-5)


def test_gather_points():
    x = jnp.arange(2 * 5 * 3).reshape(2, 5, 3)
    idx = jnp.array([[4, 0], [1, 1]])
    np.testing.assert_array_equal(gather_points(x, idx), np.asarray(x)[[[0], [1]], idx])


# --------------------------------------------------------------------------- #
# Backbone
# --------------------------------------------------------------------------- #


_INIT_WITH_OUTPUT = {}


def _features(cfg, xyz, flag, valid=None, seed=0):
    """Backbone output with parameters from ``PRNGKey(seed)`` (the same for every
    call with the same seed); one compilation per config serves init and apply."""
    if cfg not in _INIT_WITH_OUTPUT:
        _INIT_WITH_OUTPUT[cfg] = jax.jit(PointNet2SSG(cfg).init_with_output)
    feats = jnp.concatenate([xyz, flag[..., None]], axis=-1)
    out, _ = _INIT_WITH_OUTPUT[cfg](jax.random.PRNGKey(seed), xyz, feats, valid)
    return out


def test_backbone_permutation_equivariance():
    """Permuting the input points permutes the per-point features.

    Two parts of PointNet++ depend on the index order, so the test neutralises
    them (both are faithful to the CUDA original, not bugs):
      * FPS starts at index 0, so the permutation fixes index 0; later FPS picks
        are argmaxes over distances and hence order-free (no ties in random data);
      * the ball query keeps the FIRST K in-radius points in index order, which
        is not permutation-invariant when a ball holds more than K points; with
        K >= N every in-ball point is kept (padding duplicates do not change the
        max-pool), so grouping is order-free.
    """
    n = 128
    cfg = dataclasses.replace(BackboneConfig.smoke(), n_neighbours=(n, n, n, n))
    rng = np.random.default_rng(0)
    xyz = jnp.asarray(_cloud(rng, 2, n))
    flag = jnp.asarray((rng.uniform(size=(2, n)) < 0.5).astype(np.float32))
    perm = np.concatenate([[0], 1 + rng.permutation(n - 1)])
    out = np.asarray(_features(cfg, xyz, flag))
    out_p = np.asarray(_features(cfg, xyz[:, perm], flag[:, perm]))
    assert out.shape == (2, n, cfg.feat_dim)
    assert np.abs(out).max() > 1e-3  # not trivially zero
    np.testing.assert_allclose(out_p, out[:, perm], rtol=1e-4, atol=1e-5)


def test_backbone_padding_does_not_leak():
    """With a validity mask, features of valid points ignore the padded points."""
    cfg = BackboneConfig.smoke()
    rng = np.random.default_rng(1)
    n, n_valid = 128, 100
    xyz = _cloud(rng, 2, n)
    flag = (rng.uniform(size=(2, n)) < 0.5).astype(np.float32)
    valid = np.arange(n)[None].repeat(2, 0) < n_valid
    xyz2, flag2 = xyz.copy(), flag.copy()
    xyz2[:, n_valid:] = rng.uniform(-3, 3, (2, n - n_valid, 3))
    flag2[:, n_valid:] = 1.0 - flag2[:, n_valid:]
    a = np.asarray(_features(cfg, jnp.asarray(xyz), jnp.asarray(flag), jnp.asarray(valid)))
    b = np.asarray(_features(cfg, jnp.asarray(xyz2), jnp.asarray(flag2), jnp.asarray(valid)))
    assert np.isfinite(a).all() and (a >= 0).all()  # ReLU output
    np.testing.assert_allclose(a[:, :n_valid], b[:, :n_valid], rtol=1e-5, atol=1e-6)
    assert np.abs(a[:, n_valid:] - b[:, n_valid:]).max() > 1e-4  # padding itself differs


def test_backbone_paper_config_shapes():
    """The paper's configuration wires up (shapes only, abstract evaluation)."""
    cfg = BackboneConfig()
    model = PointNet2SSG(cfg)
    xyz = jax.ShapeDtypeStruct((2, 2048, 3), jnp.float32)
    feats = jax.ShapeDtypeStruct((2, 2048, 4), jnp.float32)
    params = jax.eval_shape(model.init, jax.random.PRNGKey(0), xyz, feats)
    out = jax.eval_shape(model.apply, params, xyz, feats)
    assert out.shape == (2, 2048, 160)
    p = params["params"]
    assert p["sa_0"]["dense_0"]["kernel"].shape == (7, 32)  # 3 rel-xyz + xyz + flag
    assert p["sa_3"]["dense_2"]["kernel"].shape == (256, 512)
    assert p["fp_0"]["dense_0"]["kernel"].shape == (128 + 4, 128)
    assert p["fp_3"]["dense_0"]["kernel"].shape == (512 + 256, 256)
    assert p["head"]["kernel"].shape == (128, 160)
