"""Many objects in one compiled MJX program (the "boxes" representation).

Objects whose models have the same structure (same scene, same box count k) differ only in
array values: geom sizes and poses, body mass and inertia, and the quantities MuJoCo derives
from them at compile time (bounding spheres and boxes, dof_M0, inverse weights...). We compile
each object's MjModel in C (milliseconds), put each through `mjx.put_model`, and stack every
leaf whose values differ across objects, so that vmapping over episodes with `in_axes` picks
each episode's own object. Leaves equal for all objects stay unbatched. Stacking *every*
differing leaf, not a hand-picked list, keeps derived quantities consistent (MJX-NOTES).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_preafford.core.warp_quiet import mjx  # mujoco.mjx, without its two lines about Warp
from mjx_preafford.core.errors import SceneError


@dataclasses.dataclass(frozen=True)
class ObjectBank:
    """A stacked mjx.Model for n objects and the vmap axes that select one.

    model: mjx.Model whose batched leaves have a leading axis of size n (objects);
    axes: pytree like `model` with 0 on batched leaves and None elsewhere;
    names: (n,) object names in stacking order.
    """

    model: mjx.Model
    axes: mjx.Model
    names: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.names)

    def take(self, object_ids: jax.Array) -> mjx.Model:
        """A per-episode model: batched leaves gathered at object_ids (B,) int32 -> leading axis B.

        Jit-able; use with `jax.vmap(fn, in_axes=(bank.axes, ...))`.
        """
        return jax.tree_util.tree_map(lambda x, a: x if a is None else jnp.take(x, object_ids, axis=0),
                                      self.model, self.axes, is_leaf=lambda x: x is None)


def _leaves(model: mjx.Model):
    return jax.tree_util.tree_flatten(model)


def _general_frames(mj_models: list[mujoco.MjModel]) -> list[mujoco.MjModel]:
    """Copies of the models in which body/geom frame shortcuts agree across objects.

    MuJoCo flags a body or geom whose frame coincides with its parent's ("sameframe") so that
    kinematics can skip a transform; the flag is static in MJX. One object's diagonal inertia
    may earn a shortcut another's does not. Where the flags disagree we set them to 0 (none),
    the general path, which is exact for every object.
    """
    import copy

    out = [copy.copy(m) for m in mj_models]
    for field in ("body_sameframe", "geom_sameframe", "site_sameframe"):
        flags = np.stack([getattr(m, field) for m in out])
        mixed = (flags != flags[0]).any(axis=0)
        for m in out:
            getattr(m, field)[mixed] = 0
    return out


def _unify_static(mx: list[mjx.Model]) -> list[mjx.Model]:
    """Makes the numpy (static, treedef) fields that may differ harmlessly equal across objects.

    Keyframes and names (models of different scenes name their scenery differently) are host
    data the simulator never reads from the model. geom_rbound_hfield (JAX implementation) is
    read only by height-field collisions (none here); its elementwise maximum is a safe bound.
    dof_length (Warp implementation) is read only by body sleeping (disabled here). Any other
    static difference is left alone and then rejected by `stack_models`.
    """
    first = mx[0]
    host = [f.name for f in dataclasses.fields(first) if f.name.startswith(("key_", "name_")) or f.name == "names"]
    shared = {f: getattr(first, f) for f in host}
    if not hasattr(first._impl, "geom_rbound_hfield"):
        # The Warp implementation: it has no geom_rbound_hfield, and keeps dof_length (a
        # free body's rotational dofs carry its size) as static host data, read only by body
        # sleeping, which the scenes leave disabled: the first object's stands for all.
        return [m.replace(**shared, _impl=m._impl.replace(dof_length=first._impl.dof_length)) for m in mx]
    rbound = np.max([np.asarray(m._impl.geom_rbound_hfield) for m in mx], axis=0)
    return [m.replace(**shared, _impl=m._impl.replace(geom_rbound_hfield=rbound)) for m in mx]


def stack_models(mj_models: list[mujoco.MjModel], names: list[str], impl: str = "jax") -> ObjectBank:
    """Stacks structurally identical MjModels into one ObjectBank (impl: MJX's "jax" or "warp"
    implementation, as mjx.put_model).

    Raises SceneError naming the first object whose structure differs (another box count or
    scene), since those cannot share a program.
    """
    if not mj_models:
        raise SceneError("stack_models needs at least one model")
    for name, m in zip(names[1:], mj_models[1:]):
        same = all(getattr(m, f) == getattr(mj_models[0], f) for f in ("nq", "nv", "nu", "nbody", "ngeom", "nmesh"))
        if not same or not np.array_equal(m.geom_type, mj_models[0].geom_type):
            raise SceneError(f"object {name!r} has a different model structure from {names[0]!r} "
                             "(another box count, scene or representation): it needs its own ObjectBank")
    mj_models = _general_frames(mj_models)
    device = jax.local_devices()[0]  # MJX would pick jax.devices()[0]: process 0's in a multi-host run
    # Each model is converted on the host's CPU backend and only the stacked leaves go to the
    # device: putting 400 models (100 objects x 4 scenes) on the device one by one costs
    # ~50,000 small transfers and dispatches (18 s of the grasp world's 25 s build on a 2-core CPU).
    cpu = jax.local_devices(backend="cpu")[0]  # this process's own: jax.devices() spans all processes
    kw = {}
    if impl == "warp" and device.platform != "cpu":
        # Put on the CPU, MJX would choose the CPU's graph mode; the program runs on `device`:
        # MJX's choice for a GPU (Warp captures CUDA graphs and replays them).
        from mujoco.mjx.warp import types as mjx_warp_types
        kw["graph_mode"] = mjx_warp_types.GraphMode.WARP
    mx = _unify_static([mjx.put_model(m, device=cpu, impl=impl, **kw) for m in mj_models])
    leaves0, treedef0 = _leaves(mx[0])
    all_leaves = [leaves0]
    for name, m in zip(names[1:], mx[1:]):
        leaves, treedef = _leaves(m)
        if treedef != treedef0 or any(np.shape(a) != np.shape(b) for a, b in zip(leaves, leaves0)):
            raise SceneError(f"object {name!r} has a different model structure from {names[0]!r} "
                             "(another box count, scene or representation): it needs its own ObjectBank")
        all_leaves.append(leaves)
    stacked, axes = [], []
    for i, leaf0 in enumerate(leaves0):
        values = [np.asarray(lv[i]) for lv in all_leaves]
        if all(np.array_equal(v, values[0]) for v in values[1:]):
            stacked.append(jax.device_put(leaf0, device))
            axes.append(None)
        else:
            stacked.append(jax.device_put(np.stack(values), device))
            axes.append(0)
    model = jax.tree_util.tree_unflatten(treedef0, stacked)
    axes_tree = jax.tree_util.tree_unflatten(treedef0, axes)
    return ObjectBank(model=model, axes=axes_tree, names=tuple(names))
