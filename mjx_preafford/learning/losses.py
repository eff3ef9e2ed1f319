"""PreAfford training objectives (paper eqs. 6-10) and optax train steps.

Pure loss functions (shapes in the docstrings), then :func:`make_train_step`,
which trains one module's backbone, critic, proposal and affordance jointly
with one optimiser, as where2act does (the authors' PreAfford code instead trains the
critic, then the proposal, then the affordance, each with its own backbone; not
reproduced here: README "Known limitations"):

    L = w_c * L_critic + w_geo * L_geo + w_kl * L_KL + w_a * L_aff

* critic: C2 (grasp) binary cross-entropy on the success label (eq. 6);
  C1 (push) L1 to the relay target (eq. 7);
* proposal: geometric loss + KL (eq. 8-9).  Push: ``||pred - target||_2^1.6``
  (the original's ``sum((pred-gt)**2)**0.8``; for a 1-d error it is
  ``|d|^1.6``).  Grasp: geodesic angle between the Gram-Schmidt rotations;
* affordance: L1 to the mean critic score over ``n`` proposals sampled from the
  current cVAE at the same point (stop-gradient target, eq. 10), at the record's
  contact point and ``affordance_points`` more object points drawn at random from
  its cloud (as the authors' loader does), since inference ranks every object point
  by A, not only points like the sampled contacts. A is a
  score in [0, 1] and C1's values are relay gains in about [-1, 1], so the push
  module's target is clipped to [0, 1]: a point whose pushes are expected to spoil
  the grasp is as unafforded as one whose pushes change nothing (the sigmoid
  could not reach a negative target; its logit only ran away).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import optax

from mjx_preafford.nets.networks import (NETWORKS, ModuleNetConfig, ModuleNets, init_params,
                                    rotation_6d_to_matrix)
from mjx_preafford.nets.pointnet2 import gather_points

__all__ = [
    "LossWeights",
    "TrainConfig",
    "affordance_loss",
    "affordance_target",
    "bce_with_logits",
    "critic_loss",
    "geodesic_angle",
    "init_train_state",
    "kl_divergence",
    "l1_loss",
    "make_loss_fn",
    "make_optimizer",
    "make_train_step",
    "proposal_geometric_loss",
    "push_geometric_loss",
    "rotation_geometric_loss",
    "weighted_mean",
]

TERMS = ("critic", "proposal", "affordance")


# --------------------------------------------------------------------------- #
# Pure losses
# --------------------------------------------------------------------------- #


def weighted_mean(x: jax.Array, weight: Optional[jax.Array] = None) -> jax.Array:
    """``sum(w * x) / sum(w)`` over all elements (plain mean if ``weight`` is None).

    ``x, weight``: same shape.  Returns 0 when all weights are 0.
    """
    if weight is None:
        return jnp.mean(x)
    weight = jnp.asarray(weight, x.dtype)
    return jnp.sum(weight * x) / jnp.maximum(jnp.sum(weight), 1e-8)


def bce_with_logits(logits: jax.Array, labels: jax.Array) -> jax.Array:
    """Element-wise binary cross-entropy on logits, numerically stable.

    ``logits, labels (...)`` -> ``(...)``: ``-y log s(x) - (1-y) log(1-s(x))``.
    """
    return jnp.maximum(logits, 0.0) - logits * labels + jnp.log1p(jnp.exp(-jnp.abs(logits)))


def l1_loss(pred: jax.Array, target: jax.Array,
            weight: Optional[jax.Array] = None) -> jax.Array:
    """Mean absolute error: ``(...), (...) -> ()``."""
    return weighted_mean(jnp.abs(pred - target), weight)


def critic_loss(critic_out: jax.Array, target: jax.Array, kind: str,
                weight: Optional[jax.Array] = None) -> jax.Array:
    """Critic loss ``(B,), (B,) -> ()``, a ``weight (B,)``-weighted mean if given.

    Grasp (C2, eq. 6): BCE of the logit vs the success label in {0, 1}.
    Push (C1, eq. 7): L1 between the (unsquashed) output and the relay target.
    """
    if kind == "grasp":
        return weighted_mean(bce_with_logits(critic_out, target), weight)
    return l1_loss(critic_out, target, weight)


def push_geometric_loss(pred: jax.Array, target: jax.Array,
                        power: float = 1.6) -> jax.Array:
    """``||pred - target||_2 ** power``: ``(..., D), (..., D) -> (...)``, metres^power.

    Gradient-safe at zero error (the gradient there is 0 for ``power > 1``).
    """
    d = pred - target
    sq = jnp.sum(d * d, axis=-1)
    pos = sq > 0
    safe = jnp.where(pos, sq, 1.0)  # double-where: no inf * 0 in the backward pass
    return jnp.where(pos, safe ** (0.5 * power), 0.0)


def geodesic_angle(rot_a: jax.Array, rot_b: jax.Array, eps: float = 1e-6) -> jax.Array:
    """Rotation angle of ``rot_a^T rot_b``: ``(..., 3, 3) x2 -> (...)`` radians.

    ``arccos(clip((tr - 1) / 2, -1 + eps, 1 - eps))`` as in the original code:
    the clip keeps the gradient finite at identical rotations (bias ~1.4e-3 rad).
    """
    tr = jnp.sum(rot_a * rot_b, axis=(-2, -1))  # trace(A^T B)
    return jnp.arccos(jnp.clip(0.5 * (tr - 1.0), -1.0 + eps, 1.0 - eps))


def rotation_geometric_loss(pred6: jax.Array, target6: jax.Array) -> jax.Array:
    """Geodesic angle between 6-D rotations: ``(..., 6), (..., 6) -> (...)`` rad."""
    return geodesic_angle(rotation_6d_to_matrix(target6), rotation_6d_to_matrix(pred6))


def proposal_geometric_loss(pred: jax.Array, target: jax.Array, kind: str,
                            push_power: float = 1.6) -> jax.Array:
    """Per-sample geometric loss ``(..., A), (..., A) -> (...)`` for ``kind``."""
    if kind == "grasp":
        return rotation_geometric_loss(pred, target)
    return push_geometric_loss(pred, target, push_power)


def kl_divergence(mu: jax.Array, logvar: jax.Array) -> jax.Array:
    """``KL(N(mu, exp(logvar)) || N(0, I))``: ``(..., L) x2 -> (...)`` nats."""
    return 0.5 * jnp.sum(mu * mu + jnp.exp(logvar) - 1.0 - logvar, axis=-1)


def affordance_target(critic_scores: jax.Array, topk: int = 0) -> jax.Array:
    """Eq. 10 target: mean critic score over proposals, stop-gradient; ``topk > 0``: over the
    ``topk`` best only (the authors' released training code's ``--topk``: a point is as good
    as its good proposals, not dragged down by a multimodal cVAE's poor ones).

    ``critic_scores (B, n)`` -> ``(B,)``.
    """
    if topk:
        critic_scores = jax.lax.top_k(critic_scores, topk)[0]
    return jax.lax.stop_gradient(jnp.mean(critic_scores, axis=-1))


def affordance_loss(pred: jax.Array, target: jax.Array,
                    weight: Optional[jax.Array] = None) -> jax.Array:
    """L1 between predicted affordance ``(B,)`` in [0, 1] and its target ``(B,)``
    (a ``weight (B,)``-weighted mean if given)."""
    return l1_loss(pred, jax.lax.stop_gradient(target), weight)


# --------------------------------------------------------------------------- #
# Training
# --------------------------------------------------------------------------- #


@dataclasses.dataclass(frozen=True)
class LossWeights:
    """Loss weights (defaults: the original code).  ``kl`` was 0.025-0.03 there."""

    critic: float = 1.0
    geometric: float = 5.0
    kl: float = 0.025
    affordance: float = 1.0
    push_power: float = 1.6


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Static optimisation settings.

    Attributes:
      learning_rate, weight_decay: Adam with L2 weight decay added to the
        gradient, as ``torch.optim.Adam(weight_decay=...)`` in the original.
      lr_decay, lr_decay_every: the step size is multiplied by lr_decay every
        lr_decay_every steps (a staircase, as the original's ``StepLR``;
        lr_decay_every 0: constant).
      n_affordance_samples: proposals per contact point for the eq. 10 target.
      affordance_points: random object points per cloud that the affordance term
        also trains at, besides the contact point (0: the contact point only).
      affordance_topk: 0 = the target is the mean critic score of all of them
        (eq. 10); k in 1 .. n_affordance_samples = the mean of the k best.
      terms: which of ``("critic", "proposal", "affordance")`` are trained.
      only_terms_networks: train the parameters of the networks of ``terms``
        alone (``networks.NETWORKS``; needs separate backbones): the others get
        neither gradient nor weight decay, so they stay exactly as they are (the
        authors' stages: critic, then proposal, then affordance, earlier ones frozen).
    """

    learning_rate: float = 1e-3
    weight_decay: float = 1e-5
    lr_decay: float = 0.9
    lr_decay_every: int = 5000
    n_affordance_samples: int = 100
    affordance_points: int = 4
    affordance_topk: int = 0
    weights: LossWeights = dataclasses.field(default_factory=LossWeights)
    terms: tuple[str, ...] = TERMS
    only_terms_networks: bool = False

    def __post_init__(self):
        bad = set(self.terms) - set(TERMS)
        if bad or not self.terms:
            raise ValueError(f"terms must be a non-empty subset of {TERMS}, got {self.terms}")
        if self.affordance_points < 0:
            raise ValueError(f"affordance_points must be >= 0, got {self.affordance_points}")
        if self.n_affordance_samples < 1:
            raise ValueError(f"n_affordance_samples must be >= 1, got {self.n_affordance_samples}")
        if not 0 < self.lr_decay <= 1 or self.lr_decay_every < 0:
            raise ValueError(f"lr_decay must lie in (0, 1] and lr_decay_every be >= 0, got {self.lr_decay}, "
                             f"{self.lr_decay_every}")
        if not 0 <= self.affordance_topk <= self.n_affordance_samples:
            raise ValueError(f"affordance_topk must lie in 0 .. n_affordance_samples ({self.n_affordance_samples}), "
                             f"got {self.affordance_topk}")

    @classmethod
    def cpu(cls, **kw) -> "TrainConfig":
        """20 proposals per affordance target (the paper's 100 cost 5x the critic passes)."""
        kw.setdefault("n_affordance_samples", 20)
        return cls(**kw)

    @classmethod
    def smoke(cls, **kw) -> "TrainConfig":
        kw.setdefault("n_affordance_samples", 8)
        return cls(**kw)


def make_optimizer(train: TrainConfig = TrainConfig()) -> optax.GradientTransformation:
    """Adam (+ coupled L2 weight decay, like torch's Adam ``weight_decay``), its step size
    decayed in a staircase (``TrainConfig.lr_decay``)."""
    lr = train.learning_rate
    if train.lr_decay_every and train.lr_decay < 1:
        lr = optax.exponential_decay(lr, train.lr_decay_every, train.lr_decay, staircase=True)
    return optax.chain(optax.add_decayed_weights(train.weight_decay), optax.adam(lr))


def init_train_state(config: ModuleNetConfig, key: jax.Array,
                     train: TrainConfig = TrainConfig(),
                     optimizer: Optional[optax.GradientTransformation] = None):
    """``-> (params, opt_state)``; pure (jit with ``static_argnums=(0, 2, 3)``)."""
    params = init_params(config, key)
    tx = optimizer or make_optimizer(train)
    return params, tx.init(params)


def make_loss_fn(config: ModuleNetConfig, train: TrainConfig = TrainConfig()) -> Callable:
    """``loss_fn(params, batch, key) -> (loss, metrics)`` for one module.

    ``batch`` (a dict; ``B`` samples of ``N`` points):
      * ``xyz (B, N, 3)`` float32 metres; ``flag (B, N)`` float32 (1 object, 0 env);
      * ``contact_idx (B,)`` int32: index of the contact point p in the cloud;
      * ``action (B, A)``: push (dx, dy) metres / grasp 6-D rotation;
      * ``target (B,)``: grasp success label {0, 1} / push relay target (real);
      * optional ``weight (B,)``: per-sample weight of every term (0 masks a
        sample out, e.g. one whose contact is off the cloud); default all 1;
      * optional ``proposal_weight (B,)``: which samples train the cVAE
        (e.g. the successful ones), multiplied by ``weight``; default all;
      * optional ``affordance_target (B,)``: replaces the critic-based eq. 10
        target (precomputed targets, tests);
      * optional ``valid (B, N)`` bool: padding mask.

    ``metrics``: ``loss`` and the unweighted ``critic``, ``geometric``, ``kl``,
    ``affordance`` terms that were computed.
    """
    model = ModuleNets(config)
    kind = config.action
    w = train.weights

    def apply(params, method, *args):
        return model.apply(params, *args, method=method)

    def loss_fn(params, batch, key):
        xyz, idx = batch["xyz"], batch["contact_idx"]
        feats = apply(params, ModuleNets.features, xyz, batch["flag"], batch.get("valid"))
        f_s = gather_points(feats, idx)  # (B, F): backbone feature at p
        p = gather_points(xyz, idx)  # (B, 3)
        k_z, k_aff, k_pts = jax.random.split(key, 3)
        sw = batch.get("weight")  # None: unweighted, exactly as before
        metrics, total = {}, 0.0
        if "critic" in train.terms:
            out = apply(params, ModuleNets.critic, f_s, p, batch["action"])
            metrics["critic"] = critic_loss(out, batch["target"], kind, sw)
            total = total + w.critic * metrics["critic"]
        if "proposal" in train.terms:
            mu, logvar = apply(params, ModuleNets.encode, f_s, p, batch["action"])
            z = mu + jnp.exp(0.5 * logvar) * jax.random.normal(k_z, mu.shape)
            recon = apply(params, ModuleNets.decode_raw, f_s, p, z)
            pw = batch.get("proposal_weight")
            if sw is not None:
                pw = sw if pw is None else pw * sw
            geo = proposal_geometric_loss(recon, batch["action"], kind, w.push_power)
            metrics["geometric"] = weighted_mean(geo, pw)
            metrics["kl"] = weighted_mean(kl_divergence(mu, logvar), pw)
            total = total + w.geometric * metrics["geometric"] + w.kl * metrics["kl"]
        if "affordance" in train.terms:
            if "affordance_target" in batch:  # given per record: at its contact point only
                f_a, p_a, tgt = f_s[:, None], p[:, None], batch["affordance_target"][:, None]
            else:
                f_a, p_a = _affordance_points(feats, xyz, batch, idx, k_pts, train.affordance_points)  # (B, M, .)
                n = train.n_affordance_samples
                sg = jax.lax.stop_gradient
                acts = apply(params, ModuleNets.sample, sg(f_a), p_a, k_aff, n)  # (B, M, n, A)
                lead = acts.shape[:-1]
                scores = apply(params, ModuleNets.critic_score, jnp.broadcast_to(sg(f_a)[:, :, None], lead + f_a.shape[-1:]),
                               jnp.broadcast_to(p_a[:, :, None], lead + (3,)), acts)
                tgt = affordance_target(scores, train.affordance_topk)  # (B, M)
            if kind == "push":  # C1 gains may be negative; A lies in [0, 1] (module doc)
                tgt = jnp.clip(tgt, 0.0, 1.0)
            pred = apply(params, ModuleNets.affordance, f_a, p_a)  # (B, M)
            m = pred.shape[1]
            metrics["affordance"] = affordance_loss(pred.reshape(-1), tgt.reshape(-1),
                                                    None if sw is None else jnp.repeat(sw, m))
            total = total + w.affordance * metrics["affordance"]
        metrics["loss"] = total
        return total, metrics

    return loss_fn


def _affordance_points(feats, xyz, batch, idx, key, extra: int):
    """Where the affordance term trains: each record's contact point, then `extra` object points
    of its cloud drawn uniformly (with replacement; a cloud without object points repeats its
    contact, and such a record is masked anyway). feats (B, N, F), xyz (B, N, 3), idx (B,)
    -> features (B, 1 + extra, F), points (B, 1 + extra, 3) m."""
    points = idx[:, None]
    if extra:
        obj = batch["flag"] > 0.5
        if batch.get("valid") is not None:
            obj &= batch["valid"]
        logits = jnp.where(obj, 0.0, -jnp.inf)
        drawn = jax.random.categorical(key, logits[:, None, :], shape=(idx.shape[0], extra))  # (B, extra)
        drawn = jnp.where(jnp.any(obj, axis=1, keepdims=True), drawn, idx[:, None])
        points = jnp.concatenate([points, drawn.astype(idx.dtype)], axis=1)
    return gather_points(feats, points), gather_points(xyz, points)


def _global_norm(tree) -> jax.Array:
    # optax.global_norm is deprecated in new optax, optax.tree.norm missing in old.
    return jnp.sqrt(sum(jnp.sum(jnp.square(g)) for g in jax.tree_util.tree_leaves(tree)))


def make_train_step(config: ModuleNetConfig, train: TrainConfig = TrainConfig(),
                    optimizer: Optional[optax.GradientTransformation] = None) -> Callable:
    """``train_step(params, opt_state, batch, key) -> (params, opt_state, metrics)``.

    Pure; wrap it in ``jax.jit`` (``donate_argnums=(0, 1)`` is safe).  ``batch``
    as in :func:`make_loss_fn`; ``metrics`` adds ``grad_norm``.  Initialise with
    :func:`init_train_state` using the same ``train`` / ``optimizer``.
    """
    loss_fn = make_loss_fn(config, train)
    tx = optimizer or make_optimizer(train)
    if train.only_terms_networks and not config.separate_backbones:
        raise ValueError("only_terms_networks needs separate backbones (ModuleNetConfig.separate_backbones): "
                         "a shared backbone belongs to every network")
    own = {name for t in train.terms for name in NETWORKS[t]}

    def keep_own(tree):  # zeros outside the trained networks (tree: like params)
        return {**tree, "params": {k: v if k in own else jax.tree_util.tree_map(jnp.zeros_like, v)
                                   for k, v in tree["params"].items()}}

    def train_step(params, opt_state, batch, key):
        (_, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, batch, key)
        if train.only_terms_networks:  # before the optimiser too: its moments see no stray gradient
            grads = keep_own(grads)
        updates, opt_state = tx.update(grads, opt_state, params)
        if train.only_terms_networks:  # weight decay would still move a zero-gradient parameter
            updates = keep_own(updates)
        params = optax.apply_updates(params, updates)
        metrics = dict(metrics, grad_norm=_global_norm(grads))
        return params, opt_state, metrics

    return train_step
