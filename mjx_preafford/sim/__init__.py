"""Batched push and grasp primitives, outcome labels, and their two engines: MJX and MuJoCo C."""

from mjx_preafford.sim.config import GraspConfig, OutcomeConfig, PushConfig
from mjx_preafford.sim.episodes import Episodes, GraspOutcome, PushOutcome
from mjx_preafford.sim.rollout import ENGINES, Simulator, SimulatorView, resolve_engine

__all__ = ["ENGINES", "Episodes", "GraspConfig", "GraspOutcome", "OutcomeConfig", "PushConfig", "PushOutcome", "Simulator", "SimulatorView",
           "resolve_engine"]
