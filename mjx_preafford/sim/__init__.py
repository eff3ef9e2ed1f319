"""Batched push and grasp primitives in MJX, outcome labels, and the MuJoCo C reference."""

from mjx_preafford.sim.config import GraspConfig, OutcomeConfig, PushConfig
from mjx_preafford.sim.rollout import Episodes, GraspOutcome, PushOutcome, Simulator, SimulatorView

__all__ = ["Episodes", "GraspConfig", "GraspOutcome", "OutcomeConfig", "PushConfig", "PushOutcome", "Simulator", "SimulatorView"]
