"""Relay labels (paper Sec. III-E): the trained grasp module scores every pre-grasp rollout.

For each push record the grasp module's graspability score (policy.grasp_score: mean C2 over
its top-affordance proposals) is taken on the cloud before the push (c2_before) and after it
(c2_after), each rendered from the record's camera. The pre-grasp critic C1 then learns

    target = p_d * p_r * p_s * (c2_after - c2_before)

with the penalties, each in [0, 1] (RelayConfig):
  p_d = exp(-|object displacement in xy| / displacement_scale): a push that carries the
        object far for the same gain is worth less (longer, riskier motion);
  p_r = exp(-rotation / rotation_scale), rotation = the object's turn (rad): pushes that
        flip or spin the object are unpredictable;
  p_s = 0 if the object fell off the table or the gripper touched the wall or slope (unsafe),
        else 1.

`python -m mjx_preafford.relay --pregrasp DIR --grasp CKPT --out DIR` writes a relay dataset
(dataset.py format) with one record per usable push record: `record` (its row in the
pre-grasp dataset), `target`, the two scores and three penalties, and `valid` (False where a
cloud had no object point: never trained on). train.py reads it with `--relay DIR`.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class RelayConfig:
    """Penalty scales: displacement_scale (m) and rotation_scale (rad)."""

    displacement_scale: float = 0.5
    rotation_scale: float = 1.5707963

    def __post_init__(self):
        if self.displacement_scale <= 0 or self.rotation_scale <= 0:
            raise ValueError(f"penalty scales must be positive, got {self.displacement_scale}, {self.rotation_scale}")


def penalties(displacement, rotation, fell, unsafe, cfg: RelayConfig = RelayConfig()):
    """displacement (..., 3) m, rotation (...) rad, fell/unsafe (...) bool -> p_d, p_r, p_s (...)."""
    p_d = jnp.exp(-jnp.linalg.norm(displacement[..., :2], axis=-1) / cfg.displacement_scale)
    p_r = jnp.exp(-jnp.abs(rotation) / cfg.rotation_scale)
    p_s = jnp.where(fell | unsafe, 0.0, 1.0)
    return p_d, p_r, p_s


def relay_target(score_before, score_after, displacement, rotation, fell, unsafe, cfg: RelayConfig = RelayConfig()):
    """The C1 target (...) and its factors: (target, p_d, p_r, p_s)."""
    p_d, p_r, p_s = penalties(displacement, rotation, fell, unsafe, cfg)
    return p_d * p_r * p_s * (score_after - score_before), p_d, p_r, p_s
