"""The same episodes in MuJoCo C (`mujoco.rollout`, multi-threaded): the `c` engine of the
Simulator, the reference of the label-agreement tests and the CPU baseline of the benchmarks.

Each episode runs as in MJX (`Simulator.episode`): the object is placed and settles with the
gripper parked (one rollout), the action is carried along with the object, the gripper is put at
the primitive's start and the primitive's controls (`Simulator.controls`, the MJX simulator's
own) are replayed (a second rollout). Labels come from the same `push_labels` / `grasp_labels`.
What the episode definition leaves to the engine is only the stepping: plans, controls, carried
actions and labels are the Simulator's jitted functions, so the two engines cannot drift apart.

MuJoCo C state trajectories hold no contacts, so the C models carry contact sensors
(`scene.build_spec(contact_sensors=True)`): per scenery box, whether a contact between the
gripper's subtree and it was found and its deepest distance, at every step. `unsafe` is a found
contact with negative distance with one of the episode's unsafe geoms (wall, slope) during the
primitive, as MJX reads it from its contact slots. MuJoCo C has no contact cap, so `saturated`
is always False.
"""

from __future__ import annotations

import functools
import os
import time
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import mujoco
import mujoco.rollout
import numpy as np

from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.sim.scene import HOME_GRIPPER
from mjx_preafford.sim.episodes import MAX_SPEED, Episodes, GraspOutcome, PushOutcome, Trace, carry_action

if TYPE_CHECKING:  # annotations only: the Simulator imports this module as its c engine
    from mjx_preafford.sim.rollout import Simulator

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
TOUCH_PREFIX = "gripper_touch_"  # scene.build_spec's contact sensor names


def _get_state(m, d) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, state, STATE_SPEC)
    return state


def _contacts(d, a: set, b: set) -> list:
    return [c for c in d.contact[:d.ncon] if ({int(c.geom[0])} & a and {int(c.geom[1])} & b)
            or ({int(c.geom[1])} & a and {int(c.geom[0])} & b)]


def touch_sensors(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The gripper-scenery contact sensors of a C model: (geom ids (S,), sensordata addresses
    (S,) of each sensor's (found, dist) pair). A model built without them is a clear error:
    the C engine would not see `unsafe` contacts."""
    ids = [i for i in range(m.nsensor)
           if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) or "").startswith(TOUCH_PREFIX)]
    if not ids:
        raise PreAffordError("the MuJoCo C engine needs models built with scene.build_model(..., contact_sensors=True): "
                             "without them it cannot see gripper-wall/slope contacts (unsafe)")
    return np.asarray(m.sensor_refid[ids]), np.asarray(m.sensor_adr[ids])


_POOLS: dict[int, mujoco.rollout.Rollout] = {}


def _pool(nthread: int) -> mujoco.rollout.Rollout:
    """A persistent rollout thread pool per thread count (starting threads costs per call)."""
    if nthread not in _POOLS:
        _POOLS[nthread] = mujoco.rollout.Rollout(nthread=nthread)
    return _POOLS[nthread]


def _rollout(models, states, controls, nthread, clock: list):
    datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    t0 = time.perf_counter()
    out, sensors = _pool(nthread).rollout(models, datas, np.stack(states), controls)
    clock.append(time.perf_counter() - t0)
    return out, sensors


def _reset(out: np.ndarray, dt: float) -> np.ndarray:
    # MuJoCo C does not propagate NaN: it warns and resets the data, after which time restarts.
    t = out[:, :, 0]
    return (np.diff(t, axis=1) < 0).any(axis=1) | (t[:, 0] < t[:, 0].max() - 0.5 * dt)


def c_traces(sim: Simulator, models: list[mujoco.MjModel], ep: Episodes, kind: str,
             nthread: int | None = None, timings: dict | None = None) -> tuple[Trace, np.ndarray]:
    """Traces (leading axis B) of the episodes `ep` in MuJoCo C, and the executed actions.

    models: MjModels with contact sensors, indexed by ep.object_id (the simulator's bank order).
    kind: "push" or "grasp". timings: if given, receives "rollout_s", the wall time of the
    multi-threaded rollouts alone.
    """
    if kind not in ("push", "grasp"):
        raise ValueError(f"kind must be 'push' or 'grasp', got {kind!r}")
    nthread = nthread or os.cpu_count() or 1
    idx = sim.index
    object_id = np.asarray(ep.object_id)
    batch_models = [models[i] for i in object_id]
    n = len(batch_models)
    touch_geoms, touch_adr = touch_sensors(batch_models[0])
    # Per episode and sensor: is that sensor's scenery box one the gripper must not touch.
    unsafe_mask = np.asarray(sim.unsafe_geoms)[object_id][:, touch_geoms]
    obj, gripper = set(idx.object_geoms.tolist()), set(idx.gripper_geoms.tolist())
    scenery = set(idx.env_geoms.tolist()) | {idx.floor_geom}
    pos0, quat0 = np.asarray(ep.object_pos, np.float64), np.asarray(ep.object_quat, np.float64)
    clock: list[float] = []
    # Stage 1: place, check penetration, settle with the gripper parked.
    states, penetration, bad_start = [], [], []
    for e, m in enumerate(batch_models):
        d = parked_data(m, idx, pos0[e], quat0[e])
        bad_start.append(not np.isfinite(d.qpos).all())
        mujoco.mj_forward(m, d)
        penetration.append(max([0.0] + [-float(c.dist) for c in _contacts(d, obj, scenery)]))
        states.append(_get_state(m, d))
    ctrl_home = np.broadcast_to(np.asarray(sim.home_ctrl(), np.float64), (n, sim.settle_steps, sim.nu))
    settle, _ = _rollout(batch_models, states, ctrl_home, nthread, clock)
    nq, nv = sim.nq, batch_models[0].nv
    settled = settle[:, -1]
    o = idx.object_qpos
    q_settled = settled[:, 1:1 + nq]
    action, controls, start, fingers = (np.asarray(x) for x in _primitive_inputs(
        sim, kind, jnp.asarray(ep.action), jnp.asarray(pos0, jnp.float32), jnp.asarray(quat0, jnp.float32),
        jnp.asarray(q_settled[:, o:o + 3], jnp.float32), jnp.asarray(q_settled[:, o + 3:o + 7], jnp.float32)))
    controls, start, fingers = (x.astype(np.float64) for x in (controls, start, fingers))
    # Stage 2: the gripper at the primitive's start, then the primitive's controls.
    snaps = sim.push_snaps if kind == "push" else sim.grasp_snaps
    states2, gripper_contact, qpos_start = [], [], []
    for e, m in enumerate(batch_models):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, settled[e], STATE_SPEC)
        d.qpos[idx.gripper_qpos] = start[e]
        d.qpos[idx.finger_qpos] = fingers[e]
        d.qvel[idx.gripper_dof] = 0.0
        d.qvel[idx.finger_dof] = 0.0
        d.ctrl[:] = controls[e, 0]
        mujoco.mj_forward(m, d)
        gripper_contact.append(any(c.dist < 0 for c in _contacts(d, gripper, scenery | obj)))
        qpos_start.append(d.qpos.copy())
        states2.append(_get_state(m, d))
    out, sensors = _rollout(batch_models, states2, controls, nthread, clock)
    if timings is not None:
        timings["rollout_s"] = sum(clock)
    qpos, qvel = out[:, :, 1:1 + nq], out[:, :, 1 + nq:1 + nq + nv]
    q0 = np.stack(qpos_start)
    snapshots = np.stack([q0 if s == 0 else qpos[:, s - 1] for s in snaps], axis=1)
    finite = (np.isfinite(out).all(axis=(1, 2)) & np.isfinite(settle).all(axis=(1, 2)) & ~np.array(bad_start)
              & ~_reset(out, sim.dt) & ~_reset(settle, sim.dt))
    speeds = np.concatenate([np.abs(settle[:, :, 1 + nq:1 + nq + nv]), np.abs(qvel)], axis=1)
    # Sensors at step t report the contacts of the state that step started from, as MJX's
    # contact slots do: a touch is a found contact (count > 0) that penetrates (dist < 0).
    found, dist = sensors[:, :, touch_adr] > 0, sensors[:, :, touch_adr + 1]
    touching = (found & (dist < 0)).any(axis=1)  # (B, S)
    trace = Trace(snapshots=snapshots.astype(np.float32), nonfinite=~finite,
                  unstable=~(np.nan_to_num(speeds, nan=np.inf) <= MAX_SPEED).all(axis=(1, 2)),
                  unsafe=(touching & unsafe_mask).any(axis=1), penetration=np.array(penetration, np.float32),
                  gripper_contact=np.array(gripper_contact), saturated=np.zeros(n, bool))
    return trace, action


def parked_data(m: mujoco.MjModel, idx, pos, quat) -> mujoco.MjData:
    """MuJoCo C data of model m (its scene.ModelIndex idx) with the gripper parked at home, its
    controls holding it there, and the object at pos (3,) m, quat (4,) wxyz: where every C
    episode starts before it settles."""
    d = mujoco.MjData(m)
    home = np.asarray(HOME_GRIPPER)
    d.qpos[idx.gripper_qpos], d.qpos[idx.finger_qpos] = home[:6], home[6:]
    d.qpos[idx.object_qpos:idx.object_qpos + 7] = np.r_[pos, quat]
    d.ctrl[idx.gripper_act], d.ctrl[idx.finger_act] = home[:6], home[6:]
    return d


def c_outcomes(sim: Simulator, models: list[mujoco.MjModel], ep: Episodes, kind: str,
               nthread: int | None = None, timings: dict | None = None) -> PushOutcome | GraspOutcome:
    """Outcomes (numpy, leading axis B) of the episodes in MuJoCo C, labelled by the
    simulator's own label functions."""
    trace, action = c_traces(sim, models, ep, kind, nthread, timings)
    return jax.tree_util.tree_map(np.asarray, _labels(sim, kind, trace, action))


# The simulator's own action, plan and label functions, compiled (per simulator and kind): run
# op by op they compiled ~100 one-op programs per call (~10 s in the test suite, 2-core AMD EPYC,
# 2026-12-17).
@functools.partial(jax.jit, static_argnums=(0, 1))
def _primitive_inputs(sim: Simulator, kind: str, action, pos0, quat0, pos1, quat1):
    """Actions (B, A) carried from the placed pose (pos0, quat0) to the settled one (pos1,
    quat1) as in MJX, and their primitive's controls (B, T, nu), gripper start (B, 6) and
    finger start (B,) (m, each finger's slide)."""
    action = jax.vmap(lambda a, p0, q0, p1, q1: carry_action(a, p0, q0, p1, q1, kind))(action, pos0, quat0, pos1,
                                                                                       quat1)
    plans = jax.vmap(sim.push_plan if kind == "push" else sim.grasp_plan)(action)
    n_steps = sim.push_steps if kind == "push" else sim.grasp_steps
    controls = jax.vmap(lambda p: sim.controls(p, n_steps))(plans)
    start = jax.vmap(lambda p: jnp.concatenate([p.waypoints[0], p.euler]))(plans)
    return action, controls, start, plans.finger_start


@functools.partial(jax.jit, static_argnums=(0, 1))
def _labels(sim: Simulator, kind: str, trace: Trace, action):
    return jax.vmap(sim.push_labels if kind == "push" else sim.grasp_labels)(trace, action)
