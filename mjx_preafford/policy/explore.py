"""Notebook helpers: one scene's cloud, its affordance maps and proposals, as arrays and as
plotly figures (plotly is imported only by the figure functions: `pip install -e ".[notebooks]"`).

    from mjx_preafford.policy import explore
    view = explore.scene_view("edge", "phone", resolution=224, points=4096)
    nets = explore.networks(grasp="runs/grasp_model/final", push="runs/push_model/final")
    maps = explore.maps(view, nets)
    explore.cloud_figure(view.points, maps["push_affordance"], "push affordance").show()

Everything here calls the same pieces as collection and evaluation (world.World, policy.*),
so what a notebook shows is what those runs see.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.core import distributed
from mjx_preafford.policy import policy
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.data.world import World, build_world, load_objects


class View(NamedTuple):
    """One placed object and its cloud. points (N, 4) cloud frame (xyz m, object flag);
    rotation (3, 3), origin (3,): p_cloud = rotation @ (p_world - origin); pos (3,), quat (4,):
    the object's world pose; world: the World it came from; object_id: its row there."""

    points: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    world: World
    object_id: int


def scene_view(scene: str = "edge", category: str = "phone", *, instance: int = 0, instances: int = 1,
               seed: int = 0, resolution: int = 448, points: int = 8192, signature: int = 0,
               first_instance: int = 0) -> View:
    """Places object `instance` of `category` (procedural seed first_instance + instance) as
    the evaluation does (flat, at a gap from the scene's feature) and renders one cloud from a
    random camera; `seed` picks both."""
    if not 0 <= instance < instances:  # a jax gather would clamp it: another object, silently
        raise PreAffordError(f"instance {instance} must lie in 0 .. instances - 1 (instances={instances})")
    ccfg = CollectConfig(task="pregrasp", categories=(category,), instances=instances, scenes=(scene,),
                         signature=signature, first_instance=first_instance)
    world = build_world(scene, load_objects(ccfg, (category,)), ccfg, (category,))
    ids = jnp.array([instance], jnp.int32)
    k_place, k_cam, k_cloud = jax.random.split(jax.random.key(seed), 3)
    ep, *_ = world.sample(k_place, ids)
    cams = world.cameras(k_cam, ep.object_pos)
    pc = world.render(k_cloud, np.asarray(ids), ep.object_pos, ep.object_quat, cams, points, resolution)
    return View(np.asarray(pc.points[0]), np.asarray(pc.rotation[0]), np.asarray(pc.origin[0]),
                np.asarray(ep.object_pos[0]), np.asarray(ep.object_quat[0]), world, int(instance))


def networks(grasp=None, push=None, *, seed: int = 0):
    """((grasp net config, params), (push net config, params)) from checkpoints, or untrained
    smoke-sized networks for any that is None (to try the plumbing before training)."""
    from mjx_preafford.learning.checkpoint import load_module
    from mjx_preafford.nets.networks import ModuleNetConfig, init_params
    out = []
    for i, (path, kind) in enumerate(((grasp, "grasp"), (push, "push"))):
        if path is None:
            net = ModuleNetConfig.smoke(kind)
            out.append((net, init_params(net, jax.random.key(seed + i))))
        else:
            net, params, _ = load_module(path)
            out.append((net, params))
    return tuple(out)


def maps(view: View, nets, *, seed: int = 0, cfg: policy.PolicyConfig = policy.PolicyConfig()) -> dict:
    """Both modules on one cloud. -> numpy: grasp_affordance, push_affordance (N,) (NaN on
    environment points), grasp_score () (the necessity check's number), push / grasp choices
    (contact row, cloud-frame action, critic score) and the push proposals (K, P, 2) with their
    scores (K, P) at the top points (K,). One compiled program per (network configs, cfg,
    cloud size): a notebook's later calls (other seeds, views, checkpoints) reuse it."""
    (net_g, params_g), (net_p, params_p) = nets
    # Committed like restored checkpoints, so fresh and loaded networks share the program.
    params_g, params_p, points = distributed.on_local_device((params_g, params_p, view.points[None]))
    out = _maps(net_g, params_g, net_p, params_p, points, jax.random.key(seed), cfg)
    score, prop_g, grasp, prop, push = jax.tree_util.tree_map(lambda a: np.asarray(a)[0], out)  # on the host
    obj = view.points[:, 3] > 0.5
    nan_env = lambda a: np.where(obj, a, np.nan)  # noqa: E731
    return dict(grasp_affordance=nan_env(prop_g.affordance), push_affordance=nan_env(prop.affordance),
                grasp_score=float(score), grasp_idx=int(grasp.idx), grasp_action=grasp.action,
                grasp_critic=float(grasp.score), push_idx=int(push.idx), push_action=push.action,
                push_critic=float(push.score), push_rows=prop.idx, push_proposals=prop.actions,
                push_scores=prop.scores)


@functools.partial(jax.jit, static_argnames=("net_g", "net_p", "cfg"))
def _maps(net_g, params_g, net_p, params_p, points, key, cfg):
    """points (1, N, 4) -> the graspability (1,), the grasp module's proposals and best grasp,
    the push module's proposals and best push (policy.propose / best, as evaluation decides).
    Compiled because op by op these calls compile ~700 one-op programs: 34.6 s the first call,
    4.5 s every later one, against 7.5 s once and then 0.02 s (`python bench/bench_explore.py`,
    2-core AMD EPYC, 2026-12-17)."""
    k_g, k_p = jax.random.split(key)
    prop_g = policy.propose(net_g, params_g, points, k_g, cfg)
    prop_p = policy.propose(net_p, params_p, points, k_p, cfg)
    return (policy.graspability(prop_g), prop_g, policy.best(points, prop_g), prop_p,
            policy.best(points, prop_p))


def cloud_figure(points: np.ndarray, values: np.ndarray | None = None, title: str = "", *, size: float = 2.0):
    """plotly 3-D scatter of a cloud (N, 4): object points coloured by `values` (N,) (NaN:
    grey), environment points light grey."""
    import plotly.graph_objects as go
    obj = points[:, 3] > 0.5
    traces = [go.Scatter3d(x=points[~obj, 0], y=points[~obj, 1], z=points[~obj, 2], mode="markers",
                           marker=dict(size=size * 0.6, color="lightgrey"), name="environment")]
    if values is None:
        traces.append(go.Scatter3d(x=points[obj, 0], y=points[obj, 1], z=points[obj, 2], mode="markers",
                                   marker=dict(size=size, color="steelblue"), name="object"))
    else:
        v = np.asarray(values)[obj]
        traces.append(go.Scatter3d(x=points[obj, 0], y=points[obj, 1], z=points[obj, 2], mode="markers",
                                   marker=dict(size=size, color=v, colorscale="Viridis", cmin=0, cmax=1,
                                               colorbar=dict(title="score")), name="object"))
    fig = go.Figure(traces)
    # The legend lies flat at the bottom left: at its default place (top right) it covered the colour bar.
    fig.update_layout(title=title, scene=dict(aspectmode="data"), margin=dict(l=0, r=0, t=40, b=0),
                      legend=dict(orientation="h", x=0.0, y=0.0, xanchor="left", yanchor="bottom"))
    return fig


def executed_push(d: np.ndarray, max_push: float | None = None) -> np.ndarray:
    """Displacements (..., 2) m as the push primitive executes them (sim.primitives.push_plan):
    one longer than max_push (default PushConfig().max_push, 0.35 m) is shortened to it,
    direction kept. A cVAE proposal is unbounded; drawn raw, untrained ones reach ~1 m."""
    from mjx_preafford.sim.config import PushConfig
    limit = PushConfig().max_push if max_push is None else max_push
    d = np.asarray(d, np.float64)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    return d * np.minimum(1.0, limit / np.maximum(norm, 1e-9))


def add_pushes(fig, points: np.ndarray, rows: np.ndarray, pushes: np.ndarray, scores: np.ndarray | None = None):
    """Draws pushes (K, P, 2) (cloud-frame dx, dy, m) from their contact rows (K,) as lines, at
    the length the simulator executes (`executed_push`)."""
    import plotly.graph_objects as go
    pushes = executed_push(pushes)
    for k, row in enumerate(rows):
        p = points[row, :3]
        for j in range(pushes.shape[1]):
            d = pushes[k, j]
            label = "" if scores is None else f"C1 {scores[k, j]:+.3f}"
            fig.add_trace(go.Scatter3d(x=[p[0], p[0] + d[0]], y=[p[1], p[1] + d[1]], z=[p[2], p[2]], mode="lines",
                                       line=dict(width=3), name=label, showlegend=False, hovertext=label))
    return fig
