"""The same episodes in MuJoCo C (`mujoco.rollout`, multi-threaded): the reference for label
agreement tests and the CPU baseline of the benchmarks.

Controls are the MJX simulator's own (`Simulator.controls`), so both engines replay identical
episodes; labels come from the same `push_labels` / `grasp_labels` functions. MuJoCo C state
trajectories hold no contacts, so the C trace reports `unsafe` as False: compare success,
fell and poses, not the wall/slope-contact flag.
"""

from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import mujoco
import mujoco.rollout
import numpy as np

from mjx_preafford.sim.rollout import MAX_SPEED, Episodes, GraspOutcome, PushOutcome, Simulator, Trace

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def _initial_state(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray,
                   ctrl0: np.ndarray) -> tuple[np.ndarray, mujoco.MjData]:
    """Full physics state for qpos at rest, and the data after mj_forward (its contacts)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = qpos
    d.ctrl[:] = ctrl0
    mujoco.mj_forward(m, d)
    state = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, state, STATE_SPEC)
    return state, d


def c_traces(sim: Simulator, models: list[mujoco.MjModel], ep: Episodes, kind: str,
             nthread: int | None = None, timings: dict | None = None) -> Trace:
    """Traces (leading axis B) of the episodes `ep` in MuJoCo C.

    models: the bank's MjModels, indexed by ep.object_id. kind: "push" or "grasp".
    timings: if given, receives "rollout_s", the wall time of the multi-threaded rollout alone.
    """
    if kind not in ("push", "grasp"):
        raise ValueError(f"kind must be 'push' or 'grasp', got {kind!r}")
    plan_fn = sim.push_plan if kind == "push" else sim.grasp_plan
    n_steps = sim.push_steps if kind == "push" else sim.grasp_steps
    snaps = sim.push_snaps if kind == "push" else sim.grasp_snaps
    plans = jax.vmap(plan_fn)(jnp.asarray(ep.action))
    controls = np.asarray(jax.vmap(lambda p: sim.controls(p, n_steps))(plans), dtype=np.float64)
    qpos0 = np.asarray(jax.vmap(sim.initial_qpos)(plans, jnp.asarray(ep.object_pos), jnp.asarray(ep.object_quat)),
                       dtype=np.float64)
    ids = np.asarray(ep.object_id)
    batch_models = [models[i] for i in ids]
    idx = sim.index
    gripper = set(idx.gripper_geoms.tolist())
    obj = set(idx.object_geoms.tolist())
    scenery = set(idx.env_geoms.tolist()) | {idx.floor_geom}
    states, penetration, gripper_contact = [], [], []
    for e, m in enumerate(batch_models):
        d = mujoco.MjData(m)
        state, d = _initial_state(m, d, qpos0[e], controls[e, 0])
        states.append(state)
        deepest, touch = 0.0, False
        for c in d.contact[:d.ncon]:
            g = {int(c.geom[0]), int(c.geom[1])}
            if (g & obj and g & (scenery | gripper)) or (g & gripper and g & scenery):
                deepest = max(deepest, -float(c.dist))
            if g & gripper and g & (scenery | obj) and c.dist < 0:
                touch = True
        penetration.append(deepest)
        gripper_contact.append(touch)
    nthread = nthread or os.cpu_count() or 1
    datas = [mujoco.MjData(batch_models[0]) for _ in range(nthread)]
    t0 = time.perf_counter()
    out, _ = mujoco.rollout.rollout(batch_models, datas, np.stack(states), controls)
    if timings is not None:
        timings["rollout_s"] = time.perf_counter() - t0
    nq, nv = sim.nq, batch_models[0].nv
    qpos = out[:, :, 1:1 + nq]
    qvel = out[:, :, 1 + nq:1 + nq + nv]
    snapshots = np.stack([qpos0 if s == 0 else qpos[:, s - 1] for s in snaps], axis=1)
    # MuJoCo C does not propagate NaN: it warns and resets the data, after which time restarts
    # at 0. A reset (time going backwards) or a non-finite start is the C form of "nonfinite".
    clock = out[:, :, 0]
    reset = (np.diff(clock, axis=1) < 0).any(axis=1) | (clock[:, 0] < 0.5 * sim.dt)
    finite = np.isfinite(out).all(axis=(1, 2)) & np.isfinite(qpos0).all(axis=1) & ~reset
    return Trace(snapshots=snapshots.astype(np.float32), nonfinite=~finite,
                 unstable=~(np.abs(np.nan_to_num(qvel, nan=np.inf)) <= MAX_SPEED).all(axis=(1, 2)),
                 unsafe=np.zeros(len(ids), bool), penetration=np.array(penetration, np.float32),
                 gripper_contact=np.array(gripper_contact))


def c_outcomes(sim: Simulator, models: list[mujoco.MjModel], ep: Episodes, kind: str,
               nthread: int | None = None) -> PushOutcome | GraspOutcome:
    """Outcomes of the episodes in MuJoCo C, labelled by the simulator's own label functions."""
    trace = c_traces(sim, models, ep, kind, nthread)
    label = sim.push_labels if kind == "push" else sim.grasp_labels
    return jax.tree_util.tree_map(np.asarray, jax.vmap(label)(jax.tree_util.tree_map(jnp.asarray, trace)))
