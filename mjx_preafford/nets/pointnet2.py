"""PointNet++ single-scale-grouping (SSG) segmentation backbone in JAX / Flax.

Geometry primitives (all pure, jit-able, static shapes, float32):

* :func:`farthest_point_sample` -- FPS with an optional validity mask.
* :func:`ball_query` -- first ``K`` neighbours inside a radius, in index order,
  padded with the first one found (the semantics of the ``pointnet2_ops`` CUDA op).
* :func:`three_nn_interpolate` -- inverse-distance 3-NN feature interpolation.
* :func:`gather_points` -- batched index gather.

The backbone :class:`PointNet2SSG` follows the PreAfford / where2act
``PointNet2SemSegSSG``: four set-abstraction levels (1024 / 256 / 64 / 16
centres, radii 0.1 / 0.2 / 0.4 / 0.8 m, 32 neighbours, MLPs 32-32-64 /
64-64-128 / 128-128-256 / 256-256-512), four feature-propagation levels
(outputs 128 / 128 / 256 / 256, finest first) and a final per-point linear
layer 128 -> ``feat_dim`` (160) + norm + ReLU, the original's bias-free
``Conv1d(128, feat_dim, 1) + BatchNorm1d + ReLU``.

Input features: the original feeds ``(xyz, flag)`` as point features (4
channels) *and* uses ``use_xyz=True``, so the first SA MLP sees
``3 (xyz relative to the centre) + 4`` channels and the finest FP layer
concatenates these 4 raw channels (``128 + 4``).  :class:`PointNet2SSG` takes the
per-point features as an argument; ``networks.ModuleNets`` passes
``concat(xyz, flag)`` exactly like the original.

Normalisation: the original uses BatchNorm, which keeps mutable batch statistics.  Ours has
none by default (``BackboneConfig.norm = "none"``), so ``apply`` stays a pure function of
``params`` and the train step needs no ``batch_stats`` collection; ``"layer"`` (LayerNorm over
channels, per point) is kept as an option.  LayerNorm is not a stand-in for BatchNorm here: it
rescales each point's channel vector to unit variance, and a grouped neighbour's input is
metre-scale geometry (~0.05) beside the 0/1 object flag, so the geometry that tells a phone
lying flat from one overhanging an edge is squeezed out at the first layer.  Measured on the
CPU preset's grasp data (scripts/study_grasp_critic.py, docs/cpu-preset.md "The third run"):
the grasp critic alone at 1000 steps reaches a validation BCE of 0.40 without normalisation
against 0.57 with LayerNorm (the base rate's entropy 0.59), and with LayerNorm it does not
separate flat from overhanging pinches at all.

Lengths: the geometry (sampling, ball query, interpolation) runs in metres, but every length an
MLP reads is in units of ``BackboneConfig.length_unit`` (0.1 m): neighbour offsets of a few
centimetres then enter as ~0.5, beside the object flag's 1, instead of ~0.05.  The same
measurement: 0.32 validation BCE at 1250 steps in decimetres against 0.36 in metres.
(``networks.ModuleNets`` feeds the point positions and encodes contact points and push
displacements in the same unit.)
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax

__all__ = [
    "BackboneConfig",
    "PointNet2SSG",
    "SharedMLP",
    "ball_query",
    "farthest_point_sample",
    "gather_points",
    "three_nn_interpolate",
]


# --------------------------------------------------------------------------- #
# Geometry primitives
# --------------------------------------------------------------------------- #


def gather_points(x: jax.Array, idx: jax.Array) -> jax.Array:
    """Batched gather along the point axis.

    Args:
      x: ``(B, N, C)`` (or ``(B, N)``) per-point values.
      idx: ``(B, *M)`` int indices in ``[0, N)``.

    Returns:
      ``(B, *M, C)`` (or ``(B, *M)``): ``out[b, m] = x[b, idx[b, m]]``.
    """
    return jax.vmap(lambda a, i: a[i])(x, idx)


def _sq_dist(a: jax.Array, b: jax.Array) -> jax.Array:
    """Squared distances ``(B, M, 3), (B, N, 3) -> (B, M, N)``.

    Written as an explicit difference rather than ``|a|^2 + |b|^2 - 2 a.b``:
    the matmul form would run in TF32 on Ampere/Hopper GPUs by default, with
    errors around 1e-3 m^2 -- as large as the 0.1 m ball radius squared.  XLA
    fuses the broadcast-subtract-square-sum, so the (B, M, N, 3) intermediate
    is never materialised.
    """
    diff = a[:, :, None, :] - b[:, None, :, :]
    return jnp.sum(diff * diff, axis=-1)


def farthest_point_sample(
    points: jax.Array,
    n_samples: int,
    start_index=None,
    *,
    key: Optional[jax.Array] = None,
    valid: Optional[jax.Array] = None,
) -> jax.Array:
    """Iterative farthest point sampling.

    Args:
      points: ``(B, N, 3)`` or ``(N, 3)`` float32, metres.
      n_samples: ``S``, number of indices to return (static int).
      start_index: first selected index: an int, a ``(B,)`` int array, or None
        (default) meaning "the lowest-index valid point" (index 0 without a mask).
      key: optional PRNG key; if given (and ``start_index`` is None) the start
        point is drawn uniformly among the valid points of each cloud.
      valid: optional ``(B, N)`` (or ``(N,)``) bool; False marks padding.

    Returns:
      ``(B, S)`` (or ``(S,)``) int32 indices.  Index ``s`` is the point whose
      distance to its nearest already-selected point is largest (squared
      Euclidean); ties go to the lowest index.  Deterministic given the start.

    Validity mask: padded points are never selected while an unselected valid
    point remains.  If a cloud has fewer than ``S`` valid points, the remaining
    slots repeat the lowest-index valid point (all valid points then have
    distance 0; without a mask this is index 0, like the CUDA op).  Padded points
    are selected only if the start index itself is padding or no point is valid.

    Cost: ``S`` sequential steps (``lax.scan``), each O(B*N) work; memory O(B*N).
    No gradient flows through the indices (inputs are stop-gradient'ed).
    """
    points = lax.stop_gradient(jnp.asarray(points, jnp.float32))
    unbatched = points.ndim == 2
    if unbatched:
        points = points[None]
        if valid is not None:
            valid = jnp.asarray(valid)[None]
    b, n, _ = points.shape
    valid_b = jnp.ones((b, n), bool) if valid is None else jnp.asarray(valid, bool)

    if start_index is not None:
        start = jnp.broadcast_to(jnp.asarray(start_index, jnp.int32), (b,))
    elif key is not None:
        logits = jnp.where(valid_b, 0.0, -jnp.inf)
        start = jax.random.categorical(key, logits, axis=-1).astype(jnp.int32)
    else:
        start = jnp.argmax(valid_b, axis=-1).astype(jnp.int32)

    # Padded points start (and stay) at -1 < 0 <= any valid distance, so argmax
    # never prefers them; valid points start at +inf (not yet covered).
    min_d0 = jnp.where(valid_b, jnp.inf, -1.0).astype(jnp.float32)

    def step(carry, _):
        min_d, last = carry
        p = jnp.take_along_axis(points, last[:, None, None], axis=1)  # (B, 1, 3)
        d = jnp.sum((points - p) ** 2, axis=-1)  # (B, N)
        min_d = jnp.minimum(min_d, d)  # padding stays at -1
        nxt = jnp.argmax(min_d, axis=-1).astype(jnp.int32)
        return (min_d, nxt), last

    _, idx = lax.scan(step, (min_d0, start), None, length=n_samples)
    idx = jnp.swapaxes(idx, 0, 1)  # (S, B) -> (B, S)
    return idx[0] if unbatched else idx


def _lower_bound(sorted_vals: jax.Array, targets: jax.Array) -> jax.Array:
    """Vectorised ``searchsorted(side='left')`` along the last axis.

    ``sorted_vals``: ``(..., N)`` non-decreasing ints; ``targets``: ``(K,)``.
    Returns ``(..., K)``: smallest ``n`` with ``sorted_vals[..., n] >= t``, or N.
    Binary search: ``ceil(log2(N+1))`` steps of ``(..., K)`` gathers, far cheaper
    than a ``(..., K, N)`` comparison or a ``top_k``/sort over N.  A ``fori_loop``
    rather than a Python loop keeps the HLO (and CPU compile time) small.
    """
    n = sorted_vals.shape[-1]
    shape = sorted_vals.shape[:-1] + targets.shape

    def body(_, carry):
        lo, hi = carry
        mid = (lo + hi) // 2
        v = jnp.take_along_axis(sorted_vals, jnp.minimum(mid, n - 1), axis=-1)
        active = lo < hi
        right = v < targets
        return (jnp.where(active & right, mid + 1, lo),
                jnp.where(active & ~right, mid, hi))

    init = (jnp.zeros(shape, jnp.int32), jnp.full(shape, n, jnp.int32))
    return lax.fori_loop(0, int(n).bit_length(), body, init)[0]


def ball_query(
    points: jax.Array,
    centres: jax.Array,
    radius: float,
    n_neighbours: int,
    valid: Optional[jax.Array] = None,
) -> jax.Array:
    """Ball query with the semantics of the ``pointnet2_ops`` CUDA kernel.

    For each centre, the first ``K`` point indices (in increasing index order)
    with squared distance ``< radius**2`` (strict); if fewer than ``K`` are
    found the rest is padded with the first one found; if none is found the
    row is all zeros.  When the centres are points of the cloud (FPS output)
    the centre itself is always found.

    Args:
      points: ``(B, N, 3)`` float32, metres.
      centres: ``(B, S, 3)`` float32, metres.
      radius: metres (static Python float).
      n_neighbours: ``K`` (static int).
      valid: optional ``(B, N)`` bool; padded points are never neighbours.

    Returns:
      ``(B, S, K)`` int32 indices into ``points``.

    Complexity: O(B*S*N) work and memory -- the in-ball mask is prefix-summed
    along N into a ``(B, S, N)`` int32 array (2 GiB at B=64, S=1024, N=8192;
    the distances themselves are fused and never stored), then each of the K
    slots is located by a binary search (O(B*S*K*log N) gathers).
    """
    points = lax.stop_gradient(points)
    centres = lax.stop_gradient(centres)
    inside = _sq_dist(centres, points) < radius * radius  # (B, S, N)
    if valid is not None:
        inside = inside & valid[:, None, :]
    counts = jnp.cumsum(inside.astype(jnp.int32), axis=-1)  # (B, S, N)
    total = counts[..., -1:]  # (B, S, 1)
    slot = jnp.arange(n_neighbours, dtype=jnp.int32)
    idx = _lower_bound(counts, slot + 1)  # (B, S, K); N where slot >= total
    idx = jnp.where(slot < total, idx, idx[..., :1])  # pad with first found
    idx = jnp.where(total > 0, idx, 0)  # nothing found: zeros, like the CUDA op
    return idx.astype(jnp.int32)


def three_nn_interpolate(
    query_xyz: jax.Array,
    known_xyz: jax.Array,
    known_feats: jax.Array,
    eps: float = 1e-8,
) -> jax.Array:
    """Inverse-distance-weighted interpolation from the 3 nearest known points.

    Args:
      query_xyz: ``(B, N, 3)`` float32, metres (the finer level).
      known_xyz: ``(B, S, 3)`` float32, metres (the coarser level, ``S >= 3``).
      known_feats: ``(B, S, C)`` features at the known points.
      eps: added to the (Euclidean, not squared) distance, as in pointnet2_ops.

    Returns:
      ``(B, N, C)``: ``sum_j w_j f_j`` with ``w_j = (1/(d_j+eps)) / sum_k 1/(d_k+eps)``
      over the 3 nearest known points.  Gradients flow into ``known_feats`` only.

    Memory: a ``(B, N, S)`` float32 distance matrix (2 GiB at B=64, N=8192, S=1024).
    """
    d2 = _sq_dist(lax.stop_gradient(query_xyz), lax.stop_gradient(known_xyz))
    neg_d2, idx = lax.top_k(-d2, 3)  # (B, N, 3), nearest first
    dist = jnp.sqrt(jnp.maximum(-neg_d2, 0.0))
    recip = 1.0 / (dist + eps)
    w = lax.stop_gradient(recip / jnp.sum(recip, axis=-1, keepdims=True))
    nbr = gather_points(known_feats, idx)  # (B, N, 3, C)
    return jnp.einsum("bnk,bnkc->bnc", w, nbr)


# --------------------------------------------------------------------------- #
# Flax modules
# --------------------------------------------------------------------------- #


@dataclasses.dataclass(frozen=True)
class BackboneConfig:
    """Static PointNet++ SSG hyper-parameters (defaults: PreAfford's values).

    ``fp_mlps[l]`` is the MLP that produces the level-``l`` features (finest
    first, like the original's ``FP_modules``).  Lengths: metres.
    """

    n_centres: tuple[int, ...] = (1024, 256, 64, 16)
    radii: tuple[float, ...] = (0.1, 0.2, 0.4, 0.8)
    n_neighbours: tuple[int, ...] = (32, 32, 32, 32)
    sa_mlps: tuple[tuple[int, ...], ...] = (
        (32, 32, 64), (64, 64, 128), (128, 128, 256), (256, 256, 512))
    fp_mlps: tuple[tuple[int, ...], ...] = (
        (128, 128, 128), (256, 128), (256, 256), (256, 256))
    feat_dim: int = 160
    norm: str = "none"  # "none" or "layer" (LayerNorm over channels): see the module docstring
    length_unit: float = 0.1  # m: the MLPs read lengths in this unit (see the module docstring)

    def __post_init__(self):
        n = len(self.n_centres)
        if not (len(self.radii) == len(self.n_neighbours) == len(self.sa_mlps)
                == len(self.fp_mlps) == n):
            raise ValueError("all per-level tuples must have the same length")
        if self.norm not in ("layer", "none"):
            raise ValueError(f"norm must be 'layer' or 'none', got {self.norm!r}")
        if not self.length_unit > 0:
            raise ValueError(f"length_unit must be a positive length in m, got {self.length_unit!r}")
        if min(self.n_centres) < 3:
            raise ValueError("3-NN interpolation needs >= 3 centres per level")

    @classmethod
    def cpu(cls) -> "BackboneConfig":
        """A 2-core CPU's backbone for ~1024-point clouds: a quarter of the centres, 16
        neighbours, the MLPs halved, 64-d features (25.8 train samples/s at batch 16 with 20
        proposals per affordance target on 2 cores, against 1.1 for the paper's: MJX-NOTES)."""
        return cls(
            n_centres=(256, 64, 16, 8),
            n_neighbours=(16, 16, 16, 16),
            sa_mlps=((16, 16, 32), (32, 32, 64), (64, 64, 128), (128, 128, 256)),
            fp_mlps=((64, 64, 64), (128, 64), (128, 128), (128, 128)),
            feat_dim=64,
        )

    @classmethod
    def smoke(cls) -> "BackboneConfig":
        """Tiny sizes for CPU tests: ~128-point clouds in a unit box."""
        return cls(
            n_centres=(64, 32, 16, 8),
            radii=(0.2, 0.4, 0.8, 1.6),
            n_neighbours=(8, 8, 8, 8),
            sa_mlps=((8, 16), (16, 32), (32, 32), (32, 64)),
            fp_mlps=((16, 16), (32, 16), (32, 32), (32, 32)),
            feat_dim=16,
        )


class SharedMLP(nn.Module):
    """Point-wise MLP (the 1x1 convolutions of the original): Dense-(norm)-ReLU."""

    features: Sequence[int]
    norm: str = "none"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for i, c in enumerate(self.features):
            x = nn.Dense(c, name=f"dense_{i}")(x)
            if self.norm == "layer":
                x = nn.LayerNorm(name=f"norm_{i}")(x)
            x = nn.relu(x)
        return x


class PointNet2SSG(nn.Module):
    """PointNet++ SSG segmentation backbone: per-point ``feat_dim`` features.

    ``__call__(xyz (B, N, 3) metres, feats (B, N, C_in), valid (B, N) bool | None)
    -> (B, N, feat_dim)``.  FPS starts at the lowest-index valid point (index 0)
    at every level, so the first point of the cloud is always a level-1 centre
    (the original code places the contact point there).  ``valid`` is used at
    the first level only: deeper levels sample from level-1 centres, all valid.
    """

    config: BackboneConfig

    @nn.compact
    def __call__(self, xyz: jax.Array, feats: jax.Array,
                 valid: Optional[jax.Array] = None) -> jax.Array:
        cfg = self.config
        xyz = jnp.asarray(xyz, jnp.float32)
        feats = jnp.asarray(feats, jnp.float32)
        l_xyz, l_feats = [xyz], [feats]
        for lvl in range(len(cfg.n_centres)):
            src_xyz, src_feats = l_xyz[-1], l_feats[-1]
            v = valid if lvl == 0 else None
            centre_idx = farthest_point_sample(src_xyz, cfg.n_centres[lvl], valid=v)
            centres = gather_points(src_xyz, centre_idx)  # (B, S, 3)
            nbr = ball_query(src_xyz, centres, cfg.radii[lvl], cfg.n_neighbours[lvl], v)
            rel = (gather_points(src_xyz, nbr) - centres[:, :, None, :]) / cfg.length_unit  # (B, S, K, 3)
            grouped = jnp.concatenate([rel, gather_points(src_feats, nbr)], axis=-1)
            h = SharedMLP(cfg.sa_mlps[lvl], cfg.norm, name=f"sa_{lvl}")(grouped)
            l_xyz.append(centres)
            l_feats.append(jnp.max(h, axis=2))  # max-pool over the K neighbours
        for lvl in reversed(range(len(cfg.n_centres))):
            interp = three_nn_interpolate(l_xyz[lvl], l_xyz[lvl + 1], l_feats[lvl + 1])
            x = jnp.concatenate([interp, l_feats[lvl]], axis=-1)
            l_feats[lvl] = SharedMLP(cfg.fp_mlps[lvl], cfg.norm, name=f"fp_{lvl}")(x)
        out = nn.Dense(cfg.feat_dim, use_bias=False, name="head")(l_feats[0])
        if cfg.norm == "layer":
            out = nn.LayerNorm(name="head_norm")(out)
        return nn.relu(out)
