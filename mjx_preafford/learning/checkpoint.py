"""Checkpoints: one trained module for inference, and resumable training states (orbax).

A module folder (`save_module` / `load_module`)::

    path/module.json   format, the ModuleNetConfig as JSON, meta (train config, dataset paths,
                       step, package versions)
    path/params/       orbax StandardCheckpointer tree of the Flax params
    path/opt_state/    (optional) the optimiser state

A training-state folder (`save_train_state` / `latest_train_state` / `load_train_state`) holds
one sub-folder per saved step, `<dir>/<step:09d>/` with `state.json` (step, the host state such
as the numpy Generator of the sampler, the config it was trained with) and `arrays/` (params and
opt_state). Each is written under a temporary name and renamed once complete, so a folder with a
step name is always whole; a kill mid-save leaves only a temporary folder, ignored and cleaned.

Restoring needs the tree structure: `load_module` builds it from the stored config with
`jax.eval_shape(init_params, ...)`; `load_train_state` takes it (`like`) from the caller. Arrays
are restored onto the first local device whatever device saved them. Only plain orbax APIs
(`StandardCheckpointer.save / restore / wait_until_finished`) are used: they exist unchanged
from orbax-checkpoint 0.11 to 0.12.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any, NamedTuple

import jax

from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.nets.networks import ModuleNetConfig, init_params
from mjx_preafford.nets.pointnet2 import BackboneConfig
from mjx_preafford.core.versions import package_versions

__all__ = ["CheckpointError", "TrainState", "latest_train_state", "load_module", "load_module_opt_state",
           "load_train_state", "net_config_from_json", "net_config_to_json", "read_train_state_info",
           "save_module", "save_train_state"]

MODULE_FORMAT, STATE_FORMAT, FORMAT_VERSION = "mjx_preafford.module", "mjx_preafford.train_state", 1
MODULE_JSON, STATE_JSON = "module.json", "state.json"
_STEP_DIR = re.compile(r"^\d{9}$")
_PACKAGES = ("jax", "jaxlib", "flax", "optax", "orbax-checkpoint", "numpy", "mujoco", "mujoco-mjx")


class CheckpointError(PreAffordError):
    """A missing, incomplete or corrupt checkpoint, or one that does not fit the config."""


# --------------------------------------------------------------------------- config <-> JSON


def _tuples(x):
    """JSON lists back to the tuples the frozen configs hold (nested: sa_mlps)."""
    return tuple(_tuples(v) for v in x) if isinstance(x, list) else x


def _build(cls, d: dict, what: str):
    if not isinstance(d, dict):
        raise CheckpointError(f"{what} must be a JSON object, got {type(d).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    if unknown := sorted(set(d) - names):
        raise CheckpointError(f"{what} has fields {unknown} that {cls.__name__} does not know "
                              "(written by another version of mjx_preafford?)")
    try:
        return cls(**{k: _tuples(v) for k, v in d.items()})
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{what} is not a valid {cls.__name__}: {exc}") from exc


def net_config_to_json(config: ModuleNetConfig) -> dict:
    """JSON object of a ModuleNetConfig (tuples become lists; floats keep their repr)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def net_config_from_json(d: dict) -> ModuleNetConfig:
    """Inverse of `net_config_to_json`: equal (and equally hashed) to the config saved."""
    d = dict(d)
    stored = d.pop("backbone", {})
    if isinstance(stored, dict) and "length_unit" not in stored:  # saved before the unit existed: metres
        stored = dict(stored, length_unit=1.0)
    backbone = _build(BackboneConfig, stored, "net_config.backbone")
    return dataclasses.replace(_build(ModuleNetConfig, d, "net_config"), backbone=backbone)


# --------------------------------------------------------------------------- helpers


def _versions() -> dict[str, str]:
    return package_versions(_PACKAGES)


def _jsonable(value: Any, what: str) -> Any:
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{what} must be JSON-serialisable: {exc}") from exc


def _write_json(path: Path, obj: dict) -> None:
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.flush()
        os.fsync(f.fileno())


def _read_json(path: Path, fmt: str, what: str) -> dict:
    folder = path.parent
    if not folder.exists():
        raise CheckpointError(f"no {what} at {folder}: the path does not exist")
    if not folder.is_dir():
        raise CheckpointError(f"{folder} is a file, not a {what} folder")
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{folder} is not a {what} (no {path.name})") from None
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path} is corrupt: {exc}") from exc
    if not isinstance(d, dict) or d.get("format") != fmt or d.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{path} is not a {fmt} v{FORMAT_VERSION} file")
    return d


def _save_tree(path: Path, tree) -> None:
    import orbax.checkpoint as ocp
    ckpt = ocp.StandardCheckpointer()
    try:
        ckpt.save(path.resolve(), tree)
        ckpt.wait_until_finished()  # the folder is renamed next: every file must be there
    finally:
        ckpt.close()


def _spec(tree) -> dict:
    """{key path: [shape, dtype]} of every leaf: checked before orbax sees a mismatched tree."""
    leaves = jax.tree_util.tree_leaves_with_path(tree)
    return {jax.tree_util.keystr(k): [list(x.shape), str(x.dtype)] for k, x in leaves}


def _check_spec(saved: dict | None, like, path: Path, what: str) -> None:
    if saved is None:
        return
    want = _spec(like)
    diffs = [f"{k}: saved {saved.get(k, '<absent>')}, expected {want.get(k, '<absent>')}"
             for k in sorted(set(saved) | set(want)) if saved.get(k) != want.get(k)]
    if diffs:
        more = f" and {len(diffs) - 5} more" if len(diffs) > 5 else ""
        raise CheckpointError(f"{path} holds {what} of another structure (saved for another network or "
                              f"optimiser?): {'; '.join(diffs[:5])}{more}")


def _abstract(tree):
    """ShapeDtypeStructs on the first local device: a tree saved on a GPU restores on a CPU."""
    sharding = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    return jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), tree)


def _restore_tree(path: Path, like, what: str, spec: dict | None = None):
    import orbax.checkpoint as ocp
    if not path.is_dir():
        raise CheckpointError(f"{what} at {path} is missing (incomplete checkpoint)")
    _check_spec(spec, like, path, what)
    ckpt = ocp.StandardCheckpointer()
    try:
        return ckpt.restore(path.resolve(), _abstract(like))
    except Exception as exc:  # orbax raises ValueError, KeyError, FileNotFoundError, tensorstore errors
        raise CheckpointError(f"cannot restore {what} from {path} (corrupt, or saved for another "
                              f"network or optimiser): {type(exc).__name__}: {exc}") from exc
    finally:
        ckpt.close()


def _commit_folder(tmp: Path, final: Path) -> None:
    """Put the complete folder `tmp` at `final`, replacing what was there."""
    old = final.with_name(f".{final.name}.old-{os.getpid()}")
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def _mkdir(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CheckpointError(f"cannot create the checkpoint folder {path}: {exc.strerror or exc}") from exc


# --------------------------------------------------------------------------- one module


def save_module(path, params, net_config: ModuleNetConfig, *, step: int, meta: dict, opt_state=None) -> Path:
    """Write a trained module to the folder `path` (replaced if it exists). -> path.

    params: the Flax params of `networks.ModuleNets(net_config)`; meta: JSON (train config,
    dataset paths, ...), stored with `step` and the package versions added.
    """
    path = Path(path)
    _mkdir(path.parent)
    doc = {"format": MODULE_FORMAT, "format_version": FORMAT_VERSION, "net_config": net_config_to_json(net_config),
           "meta": {**_jsonable(meta, "meta"), "step": int(step), "versions": _versions()},
           "saved": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "has_opt_state": opt_state is not None,
           "params_spec": _spec(params), "opt_state_spec": None if opt_state is None else _spec(opt_state)}
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir()
        _save_tree(tmp / "params", params)
        if opt_state is not None:
            _save_tree(tmp / "opt_state", opt_state)
        _write_json(tmp / MODULE_JSON, doc)
        _commit_folder(tmp, path)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CheckpointError(f"cannot write the module checkpoint {path}: {exc.strerror or exc}") from exc
    return path


def load_module(path) -> tuple[ModuleNetConfig, Any, dict]:
    """The module saved at `path`: (ModuleNetConfig, params, meta with 'step' and 'versions')."""
    path = Path(path)
    doc = _read_json(path / MODULE_JSON, MODULE_FORMAT, "module checkpoint")
    config = net_config_from_json(doc.get("net_config", {}))
    like = jax.eval_shape(lambda k: init_params(config, k), jax.random.key(0))
    params = _restore_tree(path / "params", like, "params", doc.get("params_spec"))
    return config, params, doc["meta"]


def load_module_meta(path) -> dict:
    """The meta of the module saved at `path` (train config, trained objects, ...), without its
    parameters."""
    path = Path(path)
    return _read_json(path / MODULE_JSON, MODULE_FORMAT, "module checkpoint")["meta"]


def trained_cloud(meta: dict) -> tuple[int, int]:
    """(points, resolution) of the clouds a module was trained on, from its meta; train.py's
    defaults (8192 points, 448 px) where the meta has none (e.g. {} for untrained networks)."""
    trained = meta.get("train_config", {})
    return int(trained.get("points", 8192)), int(trained.get("resolution", 448))


def load_module_opt_state(path, like):
    """The optimiser state saved with a module (`like`: a tree of the same structure)."""
    path = Path(path)
    doc = _read_json(path / MODULE_JSON, MODULE_FORMAT, "module checkpoint")
    if not doc.get("has_opt_state"):
        raise CheckpointError(f"the module checkpoint {path} was saved without an optimiser state")
    return _restore_tree(path / "opt_state", like, "opt_state", doc.get("opt_state_spec"))


# --------------------------------------------------------------------------- training states


class TrainState(NamedTuple):
    step: int
    params: Any
    opt_state: Any
    host: dict  # JSON: sampler position, numpy Generator state, counters
    config: dict  # JSON: what the run was trained with (compared on resume)


def save_train_state(directory, *, step: int, params, opt_state, host: dict, config: dict, keep: int = 2) -> Path:
    """Save a resumable state as `<directory>/<step:09d>` and keep only the `keep` newest. -> its path."""
    directory = Path(directory)
    _mkdir(directory)
    final = directory / f"{int(step):09d}"
    tmp = directory / f".tmp-{int(step):09d}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    doc = {"format": STATE_FORMAT, "format_version": FORMAT_VERSION, "step": int(step),
           "host": _jsonable(host, "host state"), "config": _jsonable(config, "config"), "versions": _versions(),
           "arrays_spec": _spec({"params": params, "opt_state": opt_state})}
    try:
        tmp.mkdir()
        _save_tree(tmp / "arrays", {"params": params, "opt_state": opt_state})
        _write_json(tmp / STATE_JSON, doc)
        _commit_folder(tmp, final)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CheckpointError(f"cannot write the training state {final}: {exc.strerror or exc}") from exc
    for p in directory.iterdir():  # temporary folders of killed saves, and states beyond `keep`
        if p.name.startswith(".tmp-"):
            shutil.rmtree(p, ignore_errors=True)
    for p in _step_dirs(directory)[:-keep]:
        shutil.rmtree(p, ignore_errors=True)
    return final


def _step_dirs(directory: Path) -> list[Path]:
    return sorted(p for p in directory.iterdir() if p.is_dir() and _STEP_DIR.match(p.name))


def latest_train_state(directory) -> Path | None:
    """The newest complete training state in `directory`, or None when there is none."""
    directory = Path(directory)
    if not directory.is_dir():
        return None
    dirs = _step_dirs(directory)
    return dirs[-1] if dirs else None


def read_train_state_info(path) -> dict:
    """state.json of a training state (step, host, config, versions) without its arrays."""
    return _read_json(Path(path) / STATE_JSON, STATE_FORMAT, "training state")


def load_train_state(path, like) -> TrainState:
    """Restore the state at `path`; `like` = (params, opt_state) of the same structure
    (arrays or `jax.eval_shape` results)."""
    path = Path(path)
    doc = read_train_state_info(path)
    params, opt_state = like
    tree = _restore_tree(path / "arrays", {"params": params, "opt_state": opt_state}, "training state",
                         doc.get("arrays_spec"))
    return TrainState(int(doc["step"]), tree["params"], tree["opt_state"], doc["host"], doc["config"])
