"""PreAfford networks (paper Sec. III-C, III-E): affordance, cVAE proposal, critic.

ONE definition, :class:`ModuleNets`, serves both modules; the static
:class:`ModuleNetConfig` picks the action kind:

* ``"push"`` (module 1, pre-grasping): action ``M = (dx, dy)``, a planar push
  displacement in metres (2-d).  The critic C1 is real-valued (relay targets
  can be negative), so its head is linear, *not* squashed.
* ``"grasp"`` (module 2): action ``M`` = gripper orientation in the 6-D
  rotation representation of Zhou et al. (CVPR 2019), as in the original code:
  ``M = concat(R[:, 0], R[:, 1])`` (the first two columns of the rotation
  matrix ``R`` in the cloud frame, ``frames.grasp_to_cloud``), 6-d.  Arbitrary 6-vectors are mapped to a
  rotation by Gram-Schmidt (:func:`rotation_6d_to_matrix`).  We chose 6-D over
  the paper's Euler angles because it is continuous (no gimbal lock / wrap
  around), which matters for regression by the cVAE decoder and for the
  geodesic loss.  The critic C2 is a success probability in [0, 1] (sigmoid).

Shared pieces, per module: one PointNet++ backbone (per-point 160-d map; f_s is
its row at the contact point p), one contact-point encoder (xyz -> 32, f_p) and
one action encoder (M -> 32, f_M), single linear layers as in the original.
With ``separate_backbones`` (the authors' released code) each of the three
networks has its own backbone and encoders instead (:data:`NETWORKS` names their
parameters): ``features`` then returns the three 160-d maps side by side
``[critic | proposal | affordance]`` (480-d), and each head reads its own third,
so every caller handles the feature map alike.
Heads (hidden width 128, leaky-ReLU like the original):

* affordance ``A(p | O, E) = sigmoid(MLP(f_s, f_p))`` in [0, 1];
* critic ``C(f_s, f_p, f_M)``: one hidden layer;
* proposal cVAE, latent 32: encoder ``(f_s, f_p, f_M) -> (mu, logvar)``,
  decoder ``(f_s, f_p, z) -> M``.  (Unlike the original decoder, which stacks
  two Linear layers with no non-linearity in between, ours has leaky-ReLUs.)

Point cloud input: ``xyz (B, N, 3)`` metres and ``flag (B, N)`` (1 = object,
0 = environment); the backbone sees the per-point features ``(xyz, flag)``.  Every length the
networks read or write (positions, contact points, push displacements) passes through them in
units of ``backbone.length_unit`` (0.1 m; pointnet2's docstring says why); the methods take and
return metres.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Optional

import flax.linen as nn
import jax
import jax.numpy as jnp

from mjx_preafford.nets.pointnet2 import BackboneConfig, PointNet2SSG, gather_points

__all__ = [
    "ACTION_DIMS",
    "NETWORKS",
    "ModuleNetConfig",
    "ModuleNets",
    "canonical_action",
    "dummy_inputs",
    "init_params",
    "matrix_to_rotation_6d",
    "rotation_6d_to_matrix",
]

ACTION_DIMS = {"push": 2, "grasp": 6}
# The top-level parameter collections of each network with separate backbones (the authors'
# three networks); training one of them alone leaves the others' untouched.
NETWORKS = {
    "critic": ("backbone_critic", "point_encoder_critic", "action_encoder_critic", "critic_head"),
    "proposal": ("backbone_proposal", "point_encoder_proposal", "action_encoder_proposal", "proposal_encoder",
                 "proposal_decoder"),
    "affordance": ("backbone_affordance", "point_encoder_affordance", "affordance_head"),
}


# --------------------------------------------------------------------------- #
# Rotation representation
# --------------------------------------------------------------------------- #


def _normalize(v: jax.Array, eps: float = 1e-8) -> jax.Array:
    return v / jnp.sqrt(jnp.sum(v * v, axis=-1, keepdims=True) + eps * eps)


def rotation_6d_to_matrix(x6: jax.Array) -> jax.Array:
    """Gram-Schmidt: ``(..., 6) -> (..., 3, 3)`` rotation matrices.

    ``x6 = concat(a1, a2)``; ``b1 = a1/|a1|``, ``b2`` = normalised part of ``a2``
    orthogonal to ``b1``, ``b3 = b1 x b2``; the columns of the result are
    ``(b1, b2, b3)``.  Exact inverse of :func:`matrix_to_rotation_6d` on SO(3).
    """
    a1, a2 = x6[..., :3], x6[..., 3:]
    b1 = _normalize(a1)
    b2 = _normalize(a2 - jnp.sum(b1 * a2, axis=-1, keepdims=True) * b1)
    b3 = jnp.cross(b1, b2)
    return jnp.stack([b1, b2, b3], axis=-1)


def matrix_to_rotation_6d(rot: jax.Array) -> jax.Array:
    """``(..., 3, 3) -> (..., 6)``: the first two columns, concatenated."""
    return jnp.concatenate([rot[..., :, 0], rot[..., :, 1]], axis=-1)


def canonical_action(action: jax.Array, kind: str) -> jax.Array:
    """Push: unchanged ``(..., 2)``.  Grasp: Gram-Schmidt-orthonormalised ``(..., 6)``."""
    if kind == "grasp":
        return matrix_to_rotation_6d(rotation_6d_to_matrix(action))
    return action


# --------------------------------------------------------------------------- #
# Config and modules
# --------------------------------------------------------------------------- #


@dataclasses.dataclass(frozen=True)
class ModuleNetConfig:
    """Static hyper-parameters of one module's three networks.

    Attributes:
      action: ``"push"`` (module 1, C1 real-valued) or ``"grasp"`` (module 2,
        C2 in [0, 1]).
      backbone: PointNet++ configuration (per-point ``feat_dim`` = 160).
      enc_dim: width of the contact-point and action encodings (32).
      latent_dim: cVAE latent size (32).
      hidden_dim: hidden width of the heads (128, as the original).
      separate_backbones: each network (critic, proposal, affordance) has its own
        backbone and encoders, as in the authors' code (False: one shared set).
    """

    action: str = "grasp"
    backbone: BackboneConfig = dataclasses.field(default_factory=BackboneConfig)
    enc_dim: int = 32
    latent_dim: int = 32
    hidden_dim: int = 128
    separate_backbones: bool = False

    def __post_init__(self):
        if self.action not in ACTION_DIMS:
            raise ValueError(f"action must be 'push' or 'grasp', got {self.action!r}")

    @property
    def action_dim(self) -> int:
        return ACTION_DIMS[self.action]

    @property
    def squash_critic(self) -> bool:
        """C2 (grasp) is a probability; C1 (push) regresses relay targets."""
        return self.action == "grasp"

    @property
    def feature_dim(self) -> int:
        """Width of `ModuleNets.features`' map: 160, or 3 x 160 with separate backbones."""
        return self.backbone.feat_dim * (3 if self.separate_backbones else 1)

    @classmethod
    def cpu(cls, action: str = "grasp", **kw) -> "ModuleNetConfig":
        """CPU-trainable sizes (BackboneConfig.cpu; heads halved, the paper's 32-d latent)."""
        return cls(action=action, backbone=BackboneConfig.cpu(), enc_dim=16, latent_dim=32, hidden_dim=64, **kw)

    @classmethod
    def smoke(cls, action: str = "grasp", **kw) -> "ModuleNetConfig":
        """Tiny sizes for CPU tests (use with ~128-point clouds)."""
        return cls(action=action, backbone=BackboneConfig.smoke(),
                   enc_dim=8, latent_dim=8, hidden_dim=32, **kw)


class _MLP(nn.Module):
    """Dense layers with leaky-ReLU in between (none after the last)."""

    features: tuple[int, ...]

    @nn.compact
    def __call__(self, x):
        for i, c in enumerate(self.features):
            x = nn.Dense(c, name=f"dense_{i}")(x)
            if i < len(self.features) - 1:
                x = nn.leaky_relu(x)
        return x


class ProposalEncoder(nn.Module):
    """``(f_s, f_p, f_M) -> (mu, logvar)``, each ``(..., latent_dim)``."""

    hidden_dim: int
    latent_dim: int

    @nn.compact
    def __call__(self, x):
        h = nn.leaky_relu(_MLP((self.hidden_dim, self.hidden_dim), name="trunk")(x))
        return (nn.Dense(self.latent_dim, name="mu")(h),
                nn.Dense(self.latent_dim, name="logvar")(h))


class ModuleNets(nn.Module):
    """Backbone + encoders + affordance, proposal (cVAE) and critic of one module.

    All heads broadcast over leading dims.  Shapes below use ``B`` batch, ``N``
    points, ``F = config.feature_dim`` (160; 480 with separate backbones, each
    head reading its third), ``E = enc_dim``, ``L = latent_dim``,
    ``A = action_dim``.  Call the methods with ``model.apply(params, ...,
    method=ModuleNets.<name>)``; :meth:`__call__` runs everything (for init).
    """

    config: ModuleNetConfig

    def setup(self):
        cfg = self.config
        if cfg.separate_backbones:  # attribute names = parameter names (NETWORKS)
            self.backbone_critic = PointNet2SSG(cfg.backbone)
            self.backbone_proposal = PointNet2SSG(cfg.backbone)
            self.backbone_affordance = PointNet2SSG(cfg.backbone)
            self.point_encoder_critic = nn.Dense(cfg.enc_dim)
            self.point_encoder_proposal = nn.Dense(cfg.enc_dim)
            self.point_encoder_affordance = nn.Dense(cfg.enc_dim)
            self.action_encoder_critic = nn.Dense(cfg.enc_dim)
            self.action_encoder_proposal = nn.Dense(cfg.enc_dim)
        else:
            self.backbone = PointNet2SSG(cfg.backbone)
            self.point_encoder = nn.Dense(cfg.enc_dim)
            self.action_encoder = nn.Dense(cfg.enc_dim)
        self.affordance_head = _MLP((cfg.hidden_dim, 1))
        self.critic_head = _MLP((cfg.hidden_dim, 1))
        self.proposal_encoder = ProposalEncoder(cfg.hidden_dim, cfg.latent_dim)
        self.proposal_decoder = _MLP((cfg.hidden_dim, cfg.hidden_dim, cfg.action_dim))

    def _own(self, network: str, f_s, p, action=None):
        """The network's part of the features, its encoding of the point (and of the action):
        ``f_s (..., F), p (..., 3), action (..., A) -> [(..., F / 3 or F), (..., E), (..., E)]``."""
        if self.config.separate_backbones:
            i, f = list(NETWORKS).index(network), self.config.backbone.feat_dim  # features' order
            f_s = f_s[..., i * f:(i + 1) * f]
            point_encoder = getattr(self, f"point_encoder_{network}")
            action_encoder = getattr(self, f"action_encoder_{network}", None)  # none for the affordance
        else:
            point_encoder, action_encoder = self.point_encoder, self.action_encoder
        parts = [f_s, point_encoder(p / self.config.backbone.length_unit)]
        if action is not None:
            parts.append(action_encoder(canonical_action(action, self.config.action) / self._action_unit))
        return parts

    @property
    def _action_unit(self) -> float:
        """The unit the networks read and write actions in: a push's (dx, dy) in the backbone's
        length unit (m), a grasp's 6-D rotation as it is (1)."""
        return self.config.backbone.length_unit if self.config.action == "push" else 1.0

    # -- backbone ------------------------------------------------------------
    def features(self, xyz, flag, valid=None):
        """``xyz (B, N, 3)`` m, ``flag (B, N)`` or ``(B, N, 1)`` -> ``(B, N, F)``."""
        flag = jnp.asarray(flag, jnp.float32)
        if flag.ndim == 2:
            flag = flag[..., None]
        x = jnp.concatenate([xyz / self.config.backbone.length_unit, flag], axis=-1)  # lengths in the unit
        if self.config.separate_backbones:
            return jnp.concatenate([getattr(self, f"backbone_{n}")(xyz, x, valid) for n in NETWORKS], axis=-1)
        return self.backbone(xyz, x, valid)

    # -- affordance ----------------------------------------------------------
    def affordance_logit(self, f_s, p):
        """``f_s (..., F)``, ``p (..., 3)`` m -> ``(...)`` logit."""
        return self.affordance_head(jnp.concatenate(self._own("affordance", f_s, p), axis=-1))[..., 0]

    def affordance(self, f_s, p):
        """A(p | O, E) in [0, 1]: ``(..., F), (..., 3) -> (...)``."""
        return jax.nn.sigmoid(self.affordance_logit(f_s, p))

    def affordance_map(self, feats, xyz):
        """Whole-cloud map from ONE backbone pass: ``(B, N, F), (B, N, 3) -> (B, N)``."""
        return self.affordance(feats, xyz)

    # -- critic --------------------------------------------------------------
    def critic(self, f_s, p, action):
        """Raw critic output ``(...)``: a logit for grasp (C2), the value for push (C1).

        ``f_s (..., F)``, ``p (..., 3)`` m, ``action (..., A)``.
        """
        return self.critic_head(jnp.concatenate(self._own("critic", f_s, p, action), -1))[..., 0]

    def critic_score(self, f_s, p, action):
        """C2 = sigmoid(logit) in [0, 1] for grasp; C1 = the unbounded value for push."""
        out = self.critic(f_s, p, action)
        return jax.nn.sigmoid(out) if self.config.squash_critic else out

    # -- proposal (cVAE) -----------------------------------------------------
    def encode(self, f_s, p, action):
        """``(..., F), (..., 3), (..., A) -> mu (..., L), logvar (..., L)``."""
        return self.proposal_encoder(jnp.concatenate(self._own("proposal", f_s, p, action), -1))

    def decode_raw(self, f_s, p, z):
        """``(..., F), (..., 3), (..., L) -> (..., A)`` raw (not orthonormalised; a push in m)."""
        out = self.proposal_decoder(jnp.concatenate([*self._own("proposal", f_s, p), z], axis=-1))
        return out * self._action_unit  # a push: unit -> m

    def decode(self, f_s, p, z):
        """Decoded action ``(..., A)``: push (dx, dy) m / grasp orthonormal 6-D."""
        return canonical_action(self.decode_raw(f_s, p, z), self.config.action)

    def sample(self, f_s, p, key, n: int):
        """``n`` proposals per sample with ``z ~ N(0, I)`` from ``key``.

        ``f_s (B, F)``, ``p (B, 3)`` -> ``(B, n, A)``.
        """
        z = jax.random.normal(key, f_s.shape[:-1] + (n, self.config.latent_dim))
        f_s = jnp.broadcast_to(f_s[..., None, :], z.shape[:-1] + f_s.shape[-1:])
        p = jnp.broadcast_to(p[..., None, :], z.shape[:-1] + p.shape[-1:])
        return self.decode(f_s, p, z)

    # -- everything (init / inspection) ---------------------------------------
    def __call__(self, xyz, flag, contact_idx, action, key, valid=None):
        """Run every sub-network once.

        ``xyz (B, N, 3)``, ``flag (B, N)``, ``contact_idx (B,)`` int,
        ``action (B, A)``, ``key`` PRNG key for the reparameterisation.
        Returns a dict of ``feats (B, N, F)``, ``affordance_map (B, N)``,
        ``critic (B,)``, ``mu``/``logvar (B, L)``, ``recon (B, A)``.
        """
        feats = self.features(xyz, flag, valid)
        f_s = gather_points(feats, contact_idx)
        p = gather_points(xyz, contact_idx)
        mu, logvar = self.encode(f_s, p, action)
        z = mu + jnp.exp(0.5 * logvar) * jax.random.normal(key, mu.shape)
        return dict(feats=feats, affordance_map=self.affordance_map(feats, xyz),
                    critic=self.critic(f_s, p, action), mu=mu, logvar=logvar,
                    recon=self.decode(f_s, p, z))


def dummy_inputs(config: ModuleNetConfig, batch: int = 1,
                 n_points: Optional[int] = None):
    """Zero-valued inputs with the right shapes for :meth:`ModuleNets.__call__`."""
    n = n_points or config.backbone.n_centres[0]
    action = jnp.zeros((batch, config.action_dim), jnp.float32)
    if config.action == "grasp":  # identity rotation, so Gram-Schmidt is well posed
        action = action.at[:, 0].set(1.0).at[:, 4].set(1.0)
    xyz = jnp.zeros((batch, n, 3), jnp.float32)
    return xyz, jnp.zeros((batch, n), jnp.float32), jnp.zeros((batch,), jnp.int32), action


@functools.partial(jax.jit, static_argnums=0)
def init_params(config: ModuleNetConfig, key: jax.Array):
    """Initial parameters (a pytree) of :class:`ModuleNets` for ``config``.

    Pure; already jitted (``config`` is static: a frozen, hashable dataclass),
    because running the init forward pass op by op is several times slower
    than compiling it.  Parameter shapes do not depend on the number of points.
    """
    k_param, k_noise = jax.random.split(key)
    return ModuleNets(config).init(k_param, *dummy_inputs(config), k_noise)
