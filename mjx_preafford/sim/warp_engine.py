"""What the `warp` engine (MJX's Warp implementation, `impl="warp"`) does differently from MJX's
JAX implementation: its data template, where its contacts live, and its overflow flags.

Checked against mujoco-mjx 3.17.0 (its bundled MuJoCo Warp) with warp-lang 1.20.1:

- Per-episode model fields: `mjx.put_model(m, impl="warp")` models of one structure stack into
  an ObjectBank like JAX ones (batched.stack_models); every leaf that differs across the
  objects (geom sizes and poses, bounding boxes, body mass and inertia, inverse weights) is a
  field MuJoCo Warp batches per world, so `jax.vmap(..., in_axes=bank.axes)` gives each world
  its own object. (dof_M0 and the model statistics differ too; MuJoCo Warp reads neither.)
- Contacts are not per episode: one pool of `naconmax` contacts serves every world of a batch
  (`contact__worldid` names each one's world, the first `nacon` are valid). Under vmap the pool
  is an unbatched value, so the per-episode flags are reduced from it once per step per batch
  (`pool_flags`) and each episode reads its own world's row.
- No `max_contact_points`: MuJoCo Warp ignores that numeric. Its caps are the pool size and the
  constraint rows per world (`njmax`); what does not fit is dropped and the world's `overflow`
  bitmask says so. The pool here holds the same number of contacts per episode as the JAX
  implementation's cap (`contacts_per_world`), and a dropping overflow marks the episode
  `saturated` (invalid), as a full cap does in MJX.
- Solver settings (Newton, 5 iterations, 4 line-search steps, pyramidal cones, Euler with
  eulerdamp off) are read from the model as MJX reads them. Reaching the iteration limits sets
  overflow bits too (by design here: `ITERATION_BITS`), which are not a dropped contact.
- Non-finite state: nothing resets a world; NaN stays in its qpos/qvel, and the simulator's
  own finite check flags it as in MJX.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_preafford.core.errors import PreAffordError

INSTALL_HINT = 'pip install -e ".[warp]" (i.e. warp-lang==1.20.1)'

# mujoco_warp's OverflowType bits (tests/test_warp.py checks them against the installed enum):
# contacts or constraint rows dropped -> the episode's physics cannot be trusted.
DROPPING_BITS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 8)  # NEFC NJMAX_NNZ BROAD NARROW CCD EPA
ITERATION_BITS = (1 << 9) | (1 << 10)  # ITERATIONS, LS_ITERATIONS: the solver stopped at its limits

# Contacts per episode when the model sets no max_contact_points (scene.build_spec's max_contacts
# 0): four times the project's cap of 64, above every contact count measured (48 at most).
UNCAPPED_CONTACTS = 256


def warp_installed() -> bool:
    """Whether MJX could import warp-lang (what `impl="warp"` needs)."""
    from mujoco.mjx import warp as mjx_warp
    return bool(mjx_warp.WARP_INSTALLED)


def check_warp() -> None:
    """A one-line error naming the fix when the warp engine is asked for without warp-lang."""
    if not warp_installed():
        raise PreAffordError(f"--engine warp needs the warp-lang package, which is not installed: {INSTALL_HINT}")


def _numeric(mj_model: mujoco.MjModel, name: str) -> float | None:
    i = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    return None if i < 0 else float(mj_model.numeric_data[mj_model.numeric_adr[i]])


def contacts_per_world(mj_model: mujoco.MjModel) -> int:
    """Contacts the pool holds per episode: the model's max_contact_points (MJX's cap), else
    UNCAPPED_CONTACTS."""
    cap = _numeric(mj_model, "max_contact_points")
    return int(cap) if cap and cap > 0 else UNCAPPED_CONTACTS


def constraint_rows(mj_model: mujoco.MjModel, contacts: int) -> int:
    """Constraint rows per world (njmax) that `contacts` contacts of the model's widest condim
    and every joint limit and equality need: a pyramidal contact of condim c has 2 (c - 1) rows
    (1 when c = 1), an elliptic one c."""
    condim = int(mj_model.geom_condim.max()) if mj_model.ngeom else 1
    if mj_model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL:
        per_contact = 1 if condim == 1 else 2 * (condim - 1)
    else:
        per_contact = condim
    limits = int(np.sum(mj_model.jnt_limited)) + int(np.sum(mj_model.tendon_limited))
    return contacts * per_contact + limits + 6 * mj_model.neq + mj_model.nv  # nv: dof friction loss at most


def data_template(mj_model: mujoco.MjModel, batch: int, device=None):
    """The first state of a batch of `batch` worlds: Warp Data whose contact pool holds
    contacts_per_world for each (naconmax is a pool size over all worlds, so the template
    depends on the batch size)."""
    import warp
    from mujoco import mjx
    check_warp()
    # Warp prints a line per kernel module it loads (hundreds for a step) unless quiet.
    warp.config.quiet = True
    contacts = contacts_per_world(mj_model)
    return mjx.make_data(mj_model, device=device, impl="warp", naconmax=batch * contacts,
                         njmax=constraint_rows(mj_model, contacts))


def quiet(model):
    """The mjx.Model (Warp) with MuJoCo Warp's overflow printouts off. Its kernels print one
    warning per world and step for every overflow: at thousands of worlds a flood, and the
    solver's iteration limits are reached by design here. The overflow bits are still set (the
    simulator reads them)."""
    return model.replace(opt=model.opt.replace(_impl=model.opt._impl.replace(warn_overflow=0)))


def _isin(g: jnp.ndarray, ids: np.ndarray) -> jnp.ndarray:
    return jnp.isin(g, jnp.asarray(ids)) if len(ids) else jnp.zeros(g.shape, bool)


def pool_flags(d, world: jnp.ndarray, n_worlds: int, unsafe_geoms: jnp.ndarray, gripper: np.ndarray,
               obj: np.ndarray, scenery: np.ndarray) -> tuple[jnp.ndarray, ...]:
    """One episode's contact flags after a step, from the batch's shared contact pool.

    d: the episode's Warp Data (inside the batch's vmap: its pool is the batch's); world: its
    world index (the position in the batch); unsafe_geoms: (ngeom,) bool, its unsafe geoms;
    gripper, obj, scenery: geom ids. The pool-wide reductions depend on unbatched values only,
    so under vmap they run once per batch (O(pool + worlds x ngeom)), and each episode gathers
    its row. -> (placed_depth (m, deepest object-scenery penetration, >= 0), start_contact (a
    gripper geom penetrates scenery or the object), unsafe_touch (per geom, gripper touching it)
    & unsafe_geoms, saturated (contacts or rows were dropped)).
    """
    impl = d._impl
    geom, dist, wid = impl.contact__geom, impl.contact__dist, impl.contact__worldid
    valid = jnp.arange(dist.shape[0]) < impl.nacon[0]
    wid = jnp.where(valid, wid, n_worlds)  # stale slots go to an extra segment no episode reads
    pen = valid & (dist < 0)
    g0, g1 = geom[:, 0], geom[:, 1]
    placed = (_isin(g0, obj) & _isin(g1, scenery)) | (_isin(g1, obj) & _isin(g0, scenery))
    deepest = jax.ops.segment_min(jnp.where(placed & valid, dist, jnp.inf), wid, num_segments=n_worlds + 1)
    others = np.concatenate([scenery, obj])
    start = (_isin(g0, gripper) & _isin(g1, others)) | (_isin(g1, gripper) & _isin(g0, others))
    started = jax.ops.segment_max((start & pen).astype(jnp.int32), wid, num_segments=n_worlds + 1)
    # Per world and geom: a gripper geom penetrates it (the other geom of the pair).
    ngeom = unsafe_geoms.shape[0]
    touched = jnp.zeros((n_worlds + 1, ngeom), jnp.int32)
    touched = touched.at[wid, g1].max((_isin(g0, gripper) & pen).astype(jnp.int32), mode="drop")
    touched = touched.at[wid, g0].max((_isin(g1, gripper) & pen).astype(jnp.int32), mode="drop")
    placed_depth = jnp.maximum(0.0, -deepest[world])  # an empty segment's minimum is +inf
    unsafe_touch = jnp.any((touched[world] > 0) & unsafe_geoms & ~_isin(jnp.arange(ngeom), gripper))
    saturated = (impl.overflow & DROPPING_BITS) != 0
    return placed_depth, started[world] > 0, unsafe_touch, saturated
