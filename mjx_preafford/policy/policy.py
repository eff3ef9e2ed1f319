"""PreAfford inference on point clouds (paper Sec. III-D): pure, jit-able, batched.

Both modules act the same way on a cloud (B, N, 4) (xyz in its cloud frame, object flag):
one backbone pass gives the affordance map; the `top_points` object points of highest
affordance each get `proposals` cVAE samples (z ~ N(0, I)); the critic scores every
(point, proposal) pair. From those scores:

  grasp module: `score` = the mean C2 over all pairs (the graspability of the scene, used by
    the necessity check `score >= necessity_threshold` and to stop the closed loop), and the
    grasp to execute = the argmax pair;
  push module: the push to execute = the argmax C1 pair.

Baselines of the paper's Table II that change one choice of the push module:
  random direction: the affordance-chosen point, the direction uniform in the plane, the
    length of the chosen proposal (ablates the proposal network);
  centre point: the object point nearest the centroid of the object points, pushed with the
    best-scored proposal there (ablates the affordance network).
All three are one computation with the method as (possibly traced) data: one compiled program.

Everything is in the cloud frame (frames.py converts to world actions). Parameters are
explicit arguments; configurations are static (hashable frozen dataclasses).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.nets.networks import ModuleNetConfig, ModuleNets
from mjx_preafford.nets.pointnet2 import gather_points

PUSH_METHODS = ("preafford", "random_direction", "center_point")


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Inference settings (the original: 10 points x 10 proposals; threshold 0.8).

    top_points: object points of highest affordance considered; proposals: cVAE samples per
    point; necessity_threshold: mean-C2 score at or above which no push is needed;
    max_pushes: closed-loop push steps before the grasp is tried regardless.
    """

    top_points: int = 10
    proposals: int = 10
    necessity_threshold: float = 0.8
    max_pushes: int = 3

    def __post_init__(self):
        for name in ("top_points", "proposals", "max_pushes"):
            low = 0 if name == "max_pushes" else 1
            if getattr(self, name) < low:
                raise PreAffordError(f"PolicyConfig.{name} must be >= {low}, got {getattr(self, name)}")
        if not 0.0 <= self.necessity_threshold <= 1.0:
            raise PreAffordError(f"necessity_threshold must lie in [0, 1], got {self.necessity_threshold}")

    def check_cloud(self, points: int) -> None:
        """A clear error where a cloud of `points` points has fewer than the top points ranked
        (lax.top_k would fail inside the compiled decision, after the worlds are built)."""
        if points < self.top_points:
            raise PreAffordError(f"--top-points {self.top_points} exceeds the {points} points per cloud")

    def sampling_only(self) -> "PolicyConfig":
        """The sizes alone (threshold and push count at their defaults): what a compiled
        decision reads. As a jit static argument it keeps a sweep over thresholds or push
        counts, which the host loop applies, from compiling the networks again."""
        return PolicyConfig(top_points=self.top_points, proposals=self.proposals)


class Proposals(NamedTuple):
    """Scored proposals of one module. idx (B, K) cloud rows of the candidate points;
    actions (B, K, P, A) cloud-frame actions; scores (B, K, P) critic scores (C2 in [0, 1] or
    C1; -inf where no candidate: a row off the object, when the cloud has fewer than K object
    rows, or the centre-point baseline's repeats); affordance (B, N) the map (non-object rows -1)."""

    idx: jnp.ndarray
    actions: jnp.ndarray
    scores: jnp.ndarray
    affordance: jnp.ndarray


class Choice(NamedTuple):
    """One action per cloud: idx (B,) its contact row, point (B, 3) m, action (B, A), score (B,)."""

    idx: jnp.ndarray
    point: jnp.ndarray
    action: jnp.ndarray
    score: jnp.ndarray


def affordance_map(net: ModuleNetConfig, params, points):
    """(B, N, 4) -> features (B, N, F) and the affordance (B, N), -1 on environment rows."""
    model = ModuleNets(net)
    xyz, flag = points[..., :3], points[..., 3]
    feats = model.apply(params, xyz, flag, method=ModuleNets.features)
    aff = model.apply(params, feats, xyz, method=ModuleNets.affordance_map)
    return feats, jnp.where(flag > 0.5, aff, -1.0)


def score_at(net: ModuleNetConfig, params, feats, xyz, idx, key, n: int):
    """cVAE proposals and their critic scores at cloud rows idx (B, K).
    -> actions (B, K, n, A), scores (B, K, n)."""
    model = ModuleNets(net)
    f_s, p = gather_points(feats, idx), gather_points(xyz, idx)  # (B, K, F), (B, K, 3)
    acts = model.apply(params, f_s, p, key, n, method=ModuleNets.sample)
    rep = lambda x: jnp.broadcast_to(x[..., None, :], x.shape[:-1] + (n, x.shape[-1]))  # noqa: E731
    return acts, model.apply(params, rep(f_s), rep(p), acts, method=ModuleNets.critic_score)


def propose(net: ModuleNetConfig, params, points, key, cfg: PolicyConfig, centre=False) -> Proposals:
    """Top-affordance object points, their proposals and critic scores (module docstring).

    centre (bool, may be traced): instead, the object row nearest the centroid, repeated over the
    top_points candidate rows with only the first row's `proposals` scores kept (-inf elsewhere):
    the same candidates as scoring that row alone, in the shapes of the top-affordance ones, so
    that the centre-point baseline shares choose_push's one program."""
    feats, aff = affordance_map(net, params, points)
    _, idx = jax.lax.top_k(aff, cfg.top_points)
    if centre is not False:
        idx = jnp.where(centre, centroid_row(points)[:, None], idx)  # (B, K)
    acts, scores = score_at(net, params, feats, points[..., :3], idx, key, cfg.proposals)
    # A cloud with fewer object rows than top_points fills the top k with environment rows
    # (affordance -1): they are no candidates, neither for the argmax nor for the mean.
    off_object = jnp.take_along_axis(points[..., 3], idx, axis=1) <= 0.5
    scores = jnp.where(off_object[..., None], -jnp.inf, scores)
    if centre is not False:
        repeated = (jnp.arange(cfg.top_points) > 0)[None, :, None]
        scores = jnp.where(centre & repeated, -jnp.inf, scores)
    return Proposals(idx.astype(jnp.int32), acts, scores, aff)


def best(points, prop: Proposals) -> Choice:
    """The argmax (point, proposal) pair of each cloud."""
    b, k, p = prop.scores.shape
    flat = jnp.argmax(prop.scores.reshape(b, k * p), axis=-1)
    ki, pi = flat // p, flat % p
    rows = jnp.arange(b)
    idx = prop.idx[rows, ki]
    return Choice(idx, points[rows, idx, :3], prop.actions[rows, ki, pi], prop.scores[rows, ki, pi])


def graspability(prop: Proposals):
    """(B,) the mean C2 over the grasp module's scored proposals (those of object rows; 0 for a
    cloud without any): the necessity check's score."""
    real = ~jnp.isneginf(prop.scores)  # a NaN score stays in, and shows
    total = jnp.sum(jnp.where(real, prop.scores, 0.0), axis=(1, 2))
    return total / jnp.maximum(jnp.sum(real, axis=(1, 2)), 1)


def grasp_score(net: ModuleNetConfig, params, points, key, cfg: PolicyConfig):
    """Graspability (B,) = mean C2 over the top points' proposals, and the best grasp (Choice)."""
    prop = propose(net, params, points, key, cfg)
    return graspability(prop), best(points, prop)


def centroid_row(points):
    """(B, N, 4) -> (B,) the object row nearest the centroid of the object rows."""
    obj = points[..., 3] > 0.5
    w = obj.astype(points.dtype)
    centre = jnp.sum(points[..., :3] * w[..., None], 1) / jnp.maximum(jnp.sum(w, 1), 1.0)[:, None]
    d2 = jnp.where(obj, jnp.sum((points[..., :3] - centre[:, None]) ** 2, -1), jnp.inf)
    return jnp.argmin(d2, axis=-1).astype(jnp.int32)


def push_method_id(method: str) -> int:
    """The index of a push method name in PUSH_METHODS (what choose_push takes traced)."""
    if method not in PUSH_METHODS:
        raise ValueError(f"push method must be one of {PUSH_METHODS}, got {method!r}")
    return PUSH_METHODS.index(method)


def choose_push(net: ModuleNetConfig, params, points, key, cfg: PolicyConfig, method="preafford") -> Choice:
    """The push (cloud frame: action (B, 2) = (dx, dy) m) of `method`: a name of PUSH_METHODS, or
    its index (push_method_id) as an int32 scalar, which may be traced (a traced index is not
    checked: callers take it from push_method_id).

    The three methods are one computation with the method as data, so that one compiled program
    serves a whole Table II sweep (on the 2-core CPU each variant of this program compiled in
    10-40 s): propose's candidates (the centre point's with `centre`), their best, which random
    direction then turns.
    """
    if isinstance(method, str):
        method = push_method_id(method)
    elif isinstance(method, (int, np.integer)) and not 0 <= int(method) < len(PUSH_METHODS):
        raise ValueError(f"push method index must lie in [0, {len(PUSH_METHODS)}), got {method}")
    method = jnp.asarray(method, jnp.int32)
    k_prop, k_dir = jax.random.split(key)
    choice = best(points, propose(net, params, points, k_prop, cfg, centre=method == push_method_id("center_point")))
    random_dir = method == push_method_id("random_direction")
    angle = jax.random.uniform(k_dir, choice.score.shape, minval=-jnp.pi, maxval=jnp.pi)
    length = jnp.linalg.norm(choice.action, axis=-1)
    turned = jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1) * length[:, None]
    return choice._replace(action=jnp.where(random_dir, turned, choice.action))
