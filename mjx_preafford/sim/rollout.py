"""Batched push and grasp rollouts in MJX (its JAX or its Warp implementation) with outcome labels.

`Simulator` owns one compiled program per (scene, object signature): an ObjectBank of objects
that share a model structure (scene.py, batched.py), the MuJoCo ids resolved once on the host
(ModelIndex), and the primitive configs. `sim.push(episodes)` and `sim.grasp(episodes)` are
jit-compiled over a batch: vmap over episodes, lax.scan over steps. A second batch of the
same size reuses the program (tests count traces).

Invalid episodes: non-finite or runaway state at any step, initial penetration deeper than
the tolerance, a saturated contact cap (Warp: dropped contacts or constraint rows), or a
gripper that starts in contact with anything. They are flagged `invalid`
and must be dropped: an invalid episode is never a success, and its failure is not a label.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_preafford.core.warp_quiet import mjx  # mujoco.mjx, without its two lines about Warp
from mjx_preafford.sim.batched import ObjectBank
from mjx_preafford.core.distributed import on_local_device
from mjx_preafford.sim.scene import HOME_GRIPPER, ModelIndex
from mjx_preafford.sim import primitives as prim
from mjx_preafford.sim import warp_engine
from mjx_preafford.sim.config import GraspConfig, OutcomeConfig, PushConfig, steps
from mjx_preafford.sim.episodes import MAX_SPEED, Episodes, GraspOutcome, PushOutcome, Trace, carry_action
from mjx_preafford.sim.kinematics import euler_zyx_to_mat, quat_angle
from mjx_preafford.sim.reference import c_outcomes

# The physics engines behind one set of episode definitions: "mjx" (MJX's JAX implementation),
# "warp" (MJX's Warp implementation, MuJoCo Warp behind the same mjx.step; needs warp-lang) and
# "c" (MuJoCo C through mujoco.rollout on every core, the CPU engine).
ENGINES = ("mjx", "warp", "c")
# The mjx.put_model / make_data implementation of each engine that runs a jitted program.
IMPLS = {"mjx": "jax", "warp": "warp"}


def resolve_engine(engine: str) -> str:
    """The engine a flag names. "auto": where JAX has a GPU, warp when warp-lang is installed and
    the batch stays on one device (Warp's does), else mjx; without a GPU, c. Measured (one H200
    against MuJoCo C on its host's 16 cores, bench/bench_engines.py, BENCHMARKS.md): warp ran the
    collector's episodes 2.7-4.3x C and 1.7-2.4x MJX-JAX with labels agreeing on >= 97 %; on a
    2-core CPU MuJoCo C ran them 30-100x faster than MJX. "warp" without warp-lang installed
    is a one-line error naming the fix."""
    if engine == "auto":
        if jax.default_backend() not in ("gpu", "cuda", "rocm"):
            return "c"
        return "warp" if warp_engine.warp_installed() and jax.local_device_count() == 1 else "mjx"
    if engine not in ENGINES:
        raise ValueError(f"engine must be auto or one of {ENGINES}, got {engine!r}")
    if engine == "warp":
        warp_engine.check_warp()
    return engine


def _pair_mask(geom: jnp.ndarray, a: np.ndarray, b: np.ndarray) -> jnp.ndarray:
    """Contacts (C, 2 geom ids) between a geom of set a and one of set b, either order."""
    in_a = lambda g: jnp.isin(g, jnp.asarray(a)) if len(a) else jnp.zeros(g.shape, bool)
    in_b = lambda g: jnp.isin(g, jnp.asarray(b)) if len(b) else jnp.zeros(g.shape, bool)
    return (in_a(geom[:, 0]) & in_b(geom[:, 1])) | (in_b(geom[:, 0]) & in_a(geom[:, 1]))


def _slot_flags(d: mjx.Data, unsafe_geoms: jnp.ndarray, gripper: np.ndarray, obj: np.ndarray,
                scenery: np.ndarray) -> tuple[jnp.ndarray, ...]:
    """One episode's contact flags after a step of MJX's JAX implementation, from its own
    contact slots; -> as warp_engine.pool_flags (placed_depth m, start_contact, unsafe_touch,
    saturated: every slot the solver got penetrates, so the cap may have dropped one).

    MJX allocates contact slots statically, but under a contact cap (max_contact_points) the
    slots are the nearest candidates of this step, gathered: the geoms change from step to
    step, so the masks are looked up per step (a gather on small tables)."""
    geom, dist = d._impl.contact.geom, d._impl.contact.dist
    placed_slots = _pair_mask(geom, obj, scenery)
    start_slots = _pair_mask(geom, gripper, np.concatenate([scenery, obj]))
    unsafe_slots = _pair_mask(geom, gripper, np.arange(unsafe_geoms.shape[0])) & (
        unsafe_geoms[geom[:, 0]] | unsafe_geoms[geom[:, 1]])
    depth = jnp.maximum(0.0, -jnp.min(jnp.where(placed_slots, dist, jnp.inf), initial=jnp.inf))
    return depth, jnp.any(start_slots & (dist < 0)), jnp.any(unsafe_slots & (dist < 0)), jnp.all(dist < 0)


class Simulator:
    """Push and grasp rollouts for one scene and one ObjectBank (one compiled program each).

    Args:
      mj_model: any one of the bank's MjModels (all share the structure): the data template.
      bank: the objects (its models put with the engine's implementation, IMPLS: the mjx and
        warp engines); index: ids of that model (ModelIndex.from_model).
      unsafe_geoms: (bank.size, ngeom) bool, per bank entry the geoms that a gripper must not
        touch (p_s); default: index.feature_geoms for every entry. Entries may come from
        different scenes of one structure (scene.build_spec's env_slots; see `SimulatorView`).
    """

    def __init__(self, mj_model: mujoco.MjModel, bank: ObjectBank | None, index: ModelIndex,
                 push: PushConfig = PushConfig(), grasp: GraspConfig = GraspConfig(),
                 outcome: OutcomeConfig = OutcomeConfig(), unsafe_geoms: np.ndarray | None = None,
                 engine: str = "mjx", c_models: list[mujoco.MjModel] | None = None):
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if engine in IMPLS and bank is None:
            raise ValueError(f"the {engine} engine needs an ObjectBank")
        if engine in IMPLS and bank.model.impl.value != IMPLS[engine]:
            raise ValueError(f"the {engine} engine needs an ObjectBank put with impl={IMPLS[engine]!r}, "
                             f"got {bank.model.impl.value!r} (batched.stack_models' impl)")
        if engine == "c" and c_models is None:
            raise ValueError("the c engine needs the bank's MjModels with contact sensors (c_models)")
        if engine == "warp":
            warp_engine.check_warp()
            bank = dataclasses.replace(bank, model=warp_engine.quiet(bank.model), axes=warp_engine.quiet(bank.axes))
        self.bank, self.index, self.engine, self.c_models = bank, index, engine, c_models
        self.size = bank.size if bank is not None else len(c_models)
        if unsafe_geoms is None:
            unsafe_geoms = np.zeros((self.size, mj_model.ngeom), bool)
            unsafe_geoms[:, index.feature_geoms] = True
        if np.shape(unsafe_geoms) != (self.size, mj_model.ngeom):
            raise ValueError(f"unsafe_geoms has shape {np.shape(unsafe_geoms)}, expected {(self.size, mj_model.ngeom)}")
        self.unsafe_geoms = jnp.asarray(unsafe_geoms, bool)
        self.push_cfg, self.grasp_cfg, self.outcome_cfg = push, grasp, outcome
        self.dt = float(mj_model.opt.timestep)
        self.nq, self.nu = mj_model.nq, mj_model.nu
        # On this process's device: MJX would pick jax.devices()[0], process 0's in a multi-host run.
        self._data0 = mjx.make_data(mj_model, device=jax.local_devices()[0]) if engine == "mjx" else None
        # Warp's contact pool spans the batch, so its first state depends on the batch size.
        self._mj_model, self._warp_data0 = mj_model, {}
        self.traces = {"push": 0, "grasp": 0}  # Python-side trace counts (recompilation checks)
        dt = self.dt
        self.settle_steps = steps(outcome.settle_time, dt)
        self.push_steps = steps(prim.push_duration(push), dt)
        self.grasp_steps = steps(prim.grasp_duration(grasp), dt)
        # Snapshot step counts: push -> start of the push phase, its end, the end of the episode;
        # grasp -> end of closing, end of the episode.
        self.push_snaps = (0, steps(push.approach_time, dt), steps(push.approach_time + push.push_time, dt),
                           self.push_steps)
        self.grasp_snaps = (0, steps(grasp.approach_time + grasp.close_time, dt), self.grasp_steps)
        self.push_program = jax.jit(self._push_batch)  # the jitted programs (`.lower` for AOT timing)
        self.grasp_program = jax.jit(self._grasp_batch)

    def push(self, ep: Episodes) -> PushOutcome:
        """Push rollouts of a batch (leading axis B): mjx and warp, one compiled program per batch
        shape (jax arrays); c, MuJoCo C on every core (numpy arrays)."""
        if self.engine == "c":
            return self._c_outcomes(ep, "push")
        return self.push_program(on_local_device(ep))

    def grasp(self, ep: Episodes) -> GraspOutcome:
        """Grasp rollouts of a batch (leading axis B), as `push`."""
        if self.engine == "c":
            return self._c_outcomes(ep, "grasp")
        return self.grasp_program(on_local_device(ep))

    def _c_outcomes(self, ep: Episodes, kind: str):
        return c_outcomes(self, self.c_models, jax.tree_util.tree_map(np.asarray, ep), kind)

    def compile(self, kind: str, ep: Episodes):
        """Compiles (ahead of time) the program that `push` or `grasp` (kind) runs on batches like
        ep, placed as those calls place it; their calls then reuse it. -> the jax Compiled
        (None for the c engine, which compiles nothing)."""
        if self.engine == "c":
            return None
        program = self.push_program if kind == "push" else self.grasp_program
        return program.lower(on_local_device(ep)).compile()

    # ---- pure pieces ---------------------------------------------------------------------
    def ctrl(self, plan: prim.Plan, t: jnp.ndarray) -> jnp.ndarray:
        """Actuator targets (nu,) at time t (s)."""
        pos, finger = prim.targets(plan, t)
        u = jnp.zeros(self.nu)
        u = u.at[self.index.gripper_act].set(jnp.concatenate([pos, plan.euler]))
        return u.at[self.index.finger_act].set(finger)

    def controls(self, plan: prim.Plan, n_steps: int) -> jnp.ndarray:
        """The whole control sequence (n_steps, nu): what MuJoCo C replays for the same episode."""
        return jax.vmap(lambda i: self.ctrl(plan, i * self.dt))(jnp.arange(n_steps))

    def data_template(self, batch: int) -> mjx.Data:
        """The engine's blank Data for a batch of `batch` episodes (mjx: one for every batch;
        warp: its contact pool sized for the batch, warp_engine.data_template)."""
        if self.engine != "warp":
            return self._data0
        if batch not in self._warp_data0:
            # Made while a program is traced, but cached for the next: concrete arrays, not
            # that trace's values (a tracer kept here broke the simulator's second program).
            with jax.ensure_compile_time_eval():
                self._warp_data0[batch] = warp_engine.data_template(self._mj_model, batch, jax.local_devices()[0])
        return self._warp_data0[batch]

    def initial_data(self, object_pos: jnp.ndarray, object_quat: jnp.ndarray, data0: mjx.Data | None = None) -> mjx.Data:
        """The episode's first state: the object placed at rest, the gripper parked at home.
        data0: the blank Data to start from (default: the mjx engine's)."""
        idx = self.index
        data0 = self._data0 if data0 is None else data0
        home = jnp.asarray(HOME_GRIPPER)
        q = jnp.zeros(self.nq).at[idx.gripper_qpos].set(home[:6]).at[idx.finger_qpos].set(home[6:])
        q = q.at[idx.object_qpos:idx.object_qpos + 7].set(jnp.concatenate([object_pos, object_quat]))
        return data0.replace(qpos=q, qvel=jnp.zeros_like(data0.qvel), ctrl=self.home_ctrl())

    def home_ctrl(self) -> jnp.ndarray:
        home = jnp.asarray(HOME_GRIPPER)
        return jnp.zeros(self.nu).at[self.index.gripper_act].set(home[:6]).at[self.index.finger_act].set(home[6:])

    def episode(self, model, object_pos, object_quat, action, kind: str, unsafe_geoms: jnp.ndarray,
                world: jnp.ndarray | None = None, n_worlds: int = 1) -> tuple[Trace, jnp.ndarray]:
        """Settle, carry the action along with the object, run the primitive. -> (trace, world action).

        The object is placed and settles for `settle_steps` with the gripper parked; then the
        action is carried along with the object (`carry_action`), the gripper is put at the
        plan's start at rest, and the primitive's controls run for its n_steps. All of it is one
        lax.scan over mjx.step, switching phase at step settle_steps, so the program holds a
        single copy of the step (compile time scales with the copies; an explicit mjx.forward
        per phase would add two more). Contacts that a step reports were computed at the state
        it started from, so the first step's give the placement's penetration and the first
        primitive step's give the gripper's start contact.

        unsafe_geoms: (ngeom,) bool, the geoms a gripper contact with which is unsafe (this
        episode's bank entry's row of `self.unsafe_geoms`). world, n_worlds (warp): the
        episode's position in its batch of n_worlds (the worlds of Warp's shared contact pool).
        """
        idx = self.index
        gripper, obj = idx.gripper_geoms, idx.object_geoms
        scenery = np.concatenate([idx.env_geoms, [idx.floor_geom]])
        o = idx.object_qpos
        n_settle = self.settle_steps
        n_steps, snaps = (self.push_steps, self.push_snaps) if kind == "push" else (self.grasp_steps, self.grasp_snaps)
        make_plan = self.push_plan if kind == "push" else self.grasp_plan
        d = self.initial_data(object_pos, object_quat, self.data_template(n_worlds))
        snap_steps = jnp.asarray(snaps)
        plan0 = make_plan(action)  # a placeholder of the right structure until the settle ends
        zero = jnp.array(False)
        init = dict(d=d, plan=plan0, action=action, snapshots=jnp.zeros((len(snaps), self.nq)),
                    nonfinite=~jnp.all(jnp.isfinite(d.qpos)), unstable=zero, unsafe=zero,
                    penetration=jnp.array(0.0), gripper_contact=zero, saturated=zero)

        def body(c, i):
            d = c["d"]
            begin = i == n_settle
            # At the end of the settle: carry the action, plan, put the gripper at the start.
            act = carry_action(action, object_pos, object_quat, d.qpos[o:o + 3], d.qpos[o + 3:o + 7], kind)
            act = jnp.where(begin, act, c["action"])
            plan = jax.tree_util.tree_map(lambda new, old: jnp.where(begin, new, old), make_plan(act), c["plan"])
            q0 = d.qpos.at[idx.gripper_qpos].set(jnp.concatenate([plan.waypoints[0], plan.euler]))
            q0 = q0.at[idx.finger_qpos].set(plan.finger_start)
            v0 = d.qvel.at[idx.gripper_dof].set(0.0).at[idx.finger_dof].set(0.0)
            d = d.replace(qpos=jnp.where(begin, q0, d.qpos), qvel=jnp.where(begin, v0, d.qvel))
            snapshots = jnp.where(begin & (snap_steps == 0)[:, None], d.qpos[None], c["snapshots"])
            k = i - n_settle  # primitive step, negative while settling
            ctrl = jnp.where(k >= 0, self.ctrl(plan, k * self.dt), self.home_ctrl())
            d = mjx.step(model, d.replace(ctrl=ctrl))
            if self.engine == "warp":
                depth, start, touch, full = warp_engine.pool_flags(d, world, n_worlds, unsafe_geoms, gripper, obj, scenery)
            else:
                depth, start, touch, full = _slot_flags(d, unsafe_geoms, gripper, obj, scenery)
            penetration = jnp.where(i == 0, depth, c["penetration"])
            gripper_contact = jnp.where(begin, start, c["gripper_contact"])
            unsafe = c["unsafe"] | ((k >= 0) & touch)
            nonfinite = c["nonfinite"] | ~(jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel)))
            unstable = c["unstable"] | jnp.any(jnp.abs(d.qvel) > MAX_SPEED)
            saturated = c["saturated"] | full
            snapshots = jnp.where((snap_steps == k + 1)[:, None], d.qpos[None], snapshots)
            return dict(d=d, plan=plan, action=act, snapshots=snapshots, nonfinite=nonfinite, unstable=unstable,
                        unsafe=unsafe, penetration=penetration, gripper_contact=gripper_contact,
                        saturated=saturated), None

        c, _ = jax.lax.scan(body, init, jnp.arange(n_settle + n_steps))
        trace = Trace(c["snapshots"], c["nonfinite"], c["unstable"], c["unsafe"], c["penetration"],
                      c["gripper_contact"], c["saturated"])
        return trace, c["action"]

    def unsound(self, trace: Trace) -> jnp.ndarray:
        """Physics not to be trusted: non-finite or runaway state, initial penetration, or a
        saturated contact cap."""
        tol = self.outcome_cfg.penetration_tolerance
        return trace.nonfinite | trace.unstable | (trace.penetration > tol) | trace.saturated

    def invalid(self, trace: Trace) -> jnp.ndarray:
        """Dropped from datasets: unsound physics, or the gripper starting in contact."""
        return self.unsound(trace) | trace.gripper_contact

    def push_labels(self, trace: Trace, action: jnp.ndarray) -> PushOutcome:
        """Push outcome from a trace (MJX or MuJoCo C: the same function labels both)."""
        o, g = self.index.object_qpos, self.index.gripper_qpos[:3]
        before, push_start, push_end, after = (trace.snapshots[i] for i in range(4))
        invalid = self.invalid(trace)
        fell = after[o + 2] < self.index.table_top - self.outcome_cfg.fell_drop
        return PushOutcome(
            object_pos_before=before[o:o + 3], object_quat_before=before[o + 3:o + 7],
            object_pos_after=after[o:o + 3], object_quat_after=after[o + 3:o + 7],
            object_displacement=after[o:o + 3] - before[o:o + 3],
            gripper_displacement=push_end[g] - push_start[g],
            object_push_displacement=push_end[o:o + 3] - push_start[o:o + 3],
            rotation=quat_angle(before[o + 3:o + 7], after[o + 3:o + 7]),
            fell=fell & ~invalid, unsafe=trace.unsafe & ~invalid, invalid=invalid, action=action,
            start_contact=trace.gripper_contact & ~self.unsound(trace))

    def grasp_labels(self, trace: Trace, action: jnp.ndarray) -> GraspOutcome:
        cfg = self.grasp_cfg
        o, g = self.index.object_qpos, self.index.gripper_qpos
        before, closed, after = (trace.snapshots[i] for i in range(3))
        invalid = self.invalid(trace)

        def in_gripper(q):
            rot = euler_zyx_to_mat(q[g[3:]])
            return rot.T @ (q[o:o + 3] - q[g[:3]])

        lift = after[o + 2] - closed[o + 2]
        rotation = quat_angle(closed[o + 3:o + 7], after[o + 3:o + 7])
        drift = jnp.linalg.norm(in_gripper(after) - in_gripper(closed))
        success = ((lift >= cfg.min_lift_fraction * cfg.lift_height) & (rotation < jnp.deg2rad(cfg.max_rotation_deg))
                   & (drift < cfg.max_drift) & ~invalid)
        fell = after[o + 2] < self.index.table_top - self.outcome_cfg.fell_drop
        return GraspOutcome(
            object_pos_before=before[o:o + 3], object_quat_before=before[o + 3:o + 7],
            object_pos_after=after[o:o + 3], object_quat_after=after[o + 3:o + 7],
            lift=lift, rotation=rotation, drift=drift, success=success, fell=fell & ~invalid,
            unsafe=trace.unsafe & ~invalid, invalid=invalid, action=action,
            start_contact=trace.gripper_contact & ~self.unsound(trace))

    # ---- one episode, then the batch ------------------------------------------------------
    def push_plan(self, action):
        return prim.push_plan(action, self.index.table_top, self.push_cfg)

    def grasp_plan(self, action):
        return prim.grasp_plan(action, self.grasp_cfg)

    def _push_one(self, model, object_pos, object_quat, action, unsafe_geoms, world, n_worlds) -> PushOutcome:
        trace, action = self.episode(model, object_pos, object_quat, action, "push", unsafe_geoms, world, n_worlds)
        return self.push_labels(trace, action)

    def _grasp_one(self, model, object_pos, object_quat, action, unsafe_geoms, world, n_worlds) -> GraspOutcome:
        trace, action = self.episode(model, object_pos, object_quat, action, "grasp", unsafe_geoms, world, n_worlds)
        return self.grasp_labels(trace, action)

    def _batch(self, one, ep: Episodes):
        models = self.bank.take(ep.object_id)
        unsafe = jnp.take(self.unsafe_geoms, ep.object_id, axis=0)
        n = ep.object_id.shape[0]
        # world: each episode's position in the batch, Warp's world index of its contacts.
        return jax.vmap(functools.partial(one, n_worlds=n), in_axes=(self.bank.axes, 0, 0, 0, 0, 0))(
            models, ep.object_pos, ep.object_quat, ep.action, unsafe, jnp.arange(n, dtype=jnp.int32))

    def _push_batch(self, ep: Episodes) -> PushOutcome:
        self.traces["push"] += 1
        return self._batch(self._push_one, ep)

    def _grasp_batch(self, ep: Episodes) -> GraspOutcome:
        self.traces["grasp"] += 1
        return self._batch(self._grasp_one, ep)


class SimulatorView:
    """One scene's part of a Simulator whose bank holds several scenes' models.

    Episodes index the view's objects (0 .. n-1); `push` / `grasp` shift them by `offset` into
    the shared bank and run the shared, once-compiled program. `index` is this scene's own
    ModelIndex (the same ids as the shared one; its feature geoms are this scene's). Everything
    else (configs, step counts, labels, trace counts) is the shared simulator's.
    """

    def __init__(self, sim: Simulator, offset: int, index: ModelIndex, size: int | None = None):
        self.shared, self.offset, self.index = sim, offset, index
        self.size = sim.size - offset if size is None else size

    @property
    def unsafe_geoms(self) -> jnp.ndarray:
        """(size, ngeom) bool: this scene's rows of the shared table (its own object ids)."""
        return self.shared.unsafe_geoms[self.offset:self.offset + self.size]

    @property
    def c_models(self) -> list | None:
        """This scene's MuJoCo C models (its own object ids), as `unsafe_geoms`."""
        c = self.shared.c_models
        return None if c is None else c[self.offset:self.offset + self.size]

    def shift(self, ep: Episodes) -> Episodes:
        """The episodes with object ids into the shared bank (what `shared.push` takes)."""
        return ep._replace(object_id=jnp.asarray(ep.object_id, jnp.int32) + self.offset)

    def push(self, ep: Episodes) -> PushOutcome:
        return self.shared.push(self.shift(ep))

    def grasp(self, ep: Episodes) -> GraspOutcome:
        return self.shared.grasp(self.shift(ep))

    def __getattr__(self, name):
        return getattr(self.shared, name)
