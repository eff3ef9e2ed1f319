"""On-disk rollout records: an appendable, resumable, compressed column store (zarr v3).

Layout of a dataset folder::

    path/manifest.json      config, columns, seed, meta, package versions, counts, committed
    path/records.zarr/      zarr v3 group, one array per column, shape (N, *column.shape)
    path/.lock              flock'd while a writer is open (two collectors on one folder fail)

Commit protocol (why a kill -9 loses nothing and duplicates nothing): `DatasetWriter.append`
grows every array and writes the batch's rows, then replaces `manifest.json` atomically
(temp file + fsync + os.replace) with the new `committed` count and `next_batch`. The manifest
is the only source of truth: rows beyond `committed` belong to a torn batch, `Dataset` never
shows them and a resuming writer cuts them off before the collector re-collects that batch.
Zarr (>= 3.1.3, pinned) writes every chunk / shard file by temp file + rename, so a killed write leaves the
old file or the new one, never half of one; both hold the committed rows intact.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import math
import os
import stat
import time
from pathlib import Path
from typing import Any

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.core.versions import package_versions

__all__ = ["Column", "Dataset", "DatasetChain", "DatasetError", "DatasetWriter", "open_dataset"]

FORMAT = "mjx_preafford.dataset"
FORMAT_VERSION = 1
MANIFEST, RECORDS, LOCK = "manifest.json", "records.zarr", ".lock"
_CHUNK_BYTES = 16 << 20  # a chunk holds at most ~16 MiB uncompressed (one read = one decode)
_SHARD_CHUNKS = 64  # chunks per shard file for small records: 64x fewer files
_SHARD_BYTES = 16 << 20  # ... unless the shard would exceed this (appends rewrite the last shard)
_ZSTD_LEVEL = 3
_PACKAGES = ("numpy", "zarr", "jax", "jaxlib", "mujoco", "mujoco-mjx", "flax")


class DatasetError(PreAffordError):
    """A path that cannot hold or is not a dataset, a config that differs, a bad record batch."""


@dataclasses.dataclass(frozen=True)
class Column:
    """One record field: `dtype` (numpy dtype string: "float32", "int32", "bool", "float16", ...),
    per-record `shape` (() scalar, (3,) position, (8192, 4) cloud) and records per `chunk`.

    The stored chunk is cut below `chunk` records when one would exceed ~16 MiB (see `layout`).
    """

    dtype: str
    shape: tuple[int, ...] = ()
    chunk: int = 4096

    def __post_init__(self):
        try:
            dt = np.dtype(self.dtype)
        except TypeError as exc:
            raise DatasetError(f"Column dtype {self.dtype!r} is not a numpy dtype") from exc
        if dt.kind not in "biuf":
            raise DatasetError(f"Column dtype {self.dtype!r}: only bool, int, uint and float are stored")
        shape = tuple(int(s) for s in self.shape)
        if any(s < 0 for s in shape) or int(self.chunk) < 1:
            raise DatasetError(f"Column shape {self.shape!r} / chunk {self.chunk!r}: need sizes >= 0, chunk >= 1")
        object.__setattr__(self, "dtype", dt.name)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "chunk", int(self.chunk))

    def to_json(self) -> dict:
        return {"dtype": self.dtype, "shape": list(self.shape), "chunk": self.chunk}

    def layout(self) -> tuple[int, int | None]:
        """(records per chunk, records per shard or None for no sharding)."""
        rec_bytes = max(1, np.dtype(self.dtype).itemsize * math.prod(self.shape))
        chunk = max(1, min(self.chunk, _CHUNK_BYTES // rec_bytes))
        shard = chunk * _SHARD_CHUNKS if chunk * rec_bytes * _SHARD_CHUNKS <= _SHARD_BYTES else None
        return chunk, shard


def _jsonable(value: Any, what: str) -> Any:
    """`value` as JSON would give it back (tuples become lists), or DatasetError."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{what} must be JSON-serialisable: {exc}") from exc


def _diff(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted keys where `old` and `new` differ, as 'key: old X, new Y'."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in old:
                out.append(f"{key}: old <absent>, new {json.dumps(new[k])}")
            elif k not in new:
                out.append(f"{key}: old {json.dumps(old[k])}, new <absent>")
            else:
                out += _diff(old[k], new[k], key)
        return out
    return [] if old == new else [f"{prefix or '<root>'}: old {json.dumps(old)}, new {json.dumps(new)}"]


def _versions() -> dict[str, str]:
    return package_versions(_PACKAGES)


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _fsync(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _kind(path: Path) -> str | None:
    """"dir", "file" or None (nothing there); a path that cannot even be looked at (a folder on
    the way we may not enter, a name too long) is a DatasetError naming it, not an OSError
    from deep inside pathlib (Path.exists raises those on Python 3.11)."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise DatasetError(f"cannot look at {path}: {exc.strerror or exc}") from None
    return "dir" if stat.S_ISDIR(st.st_mode) else "file"


_MANIFEST_KEYS = ("committed", "next_batch", "counts", "complete", "columns")


def _read_manifest(path: Path) -> dict:
    """The manifest of the dataset at `path`, or DatasetError saying why `path` is not one."""
    kind = _kind(path)
    if kind is None:
        raise DatasetError(f"no dataset at {path}: the path does not exist")
    if kind != "dir":
        raise DatasetError(f"{path} is a file, not a dataset folder")
    try:
        manifest = json.loads((path / MANIFEST).read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path} exists but is not a dataset (no {MANIFEST})") from None
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path / MANIFEST} cannot be read as JSON: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise DatasetError(f"{path / MANIFEST} is not a {FORMAT} manifest")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{path}: format_version {manifest.get('format_version')} is not {FORMAT_VERSION}")
    if missing := [k for k in _MANIFEST_KEYS if k not in manifest]:
        raise DatasetError(f"{path / MANIFEST} is damaged: it lacks {missing}")
    return manifest


def _spec(config: dict, columns: dict[str, "Column"], seed: int) -> dict:
    """What a resumed dataset must hold as it is (manifest keys -> values)."""
    return {"config": _jsonable(config, "config"), "seed": int(seed),
            "columns": {str(k): c.to_json() for k, c in columns.items()}}


def _check_spec(path: Path, manifest: dict, spec: dict) -> None:
    old = {k: manifest.get(k) for k in spec}
    if not (diffs := _diff(old, spec)):
        return
    if all(old[k] == spec[k] for k in spec if k != "columns"):
        # Same config and seed: the records of another version of the package (columns added,
        # removed or retyped); resuming would mix what the records hold.
        have, want = old["columns"] or {}, spec["columns"]
        parts = [f"{what} {names}" for what, names in (
            ("lacks the columns", sorted(set(want) - set(have))),
            ("has the columns no longer stored", sorted(set(have) - set(want))),
            ("stores differently", sorted(k for k in set(have) & set(want) if have[k] != want[k]))) if names]
        raise DatasetError(f"{path} holds a dataset of this config written by another version of mjx_preafford: "
                           f"it {'; it '.join(parts)}; collect into a new --out")
    raise DatasetError(f"{path} holds a dataset of another config; differing keys: " + "; ".join(diffs))


def check_resumable(path, config: dict, columns: dict[str, "Column"], *, seed: int,
                    replace_empty: bool = False) -> None:
    """The DatasetError a DatasetWriter would raise for a dataset at `path` of another config,
    from its manifest alone: a caller checks this before slow setup (objects, compiles). A path
    without a manifest passes (the writer decides on it), and so, with replace_empty, does a
    dataset without a committed record (the writer replaces it)."""
    path = Path(path)
    if _kind(path / MANIFEST) == "file":
        manifest = _read_manifest(path)
        if replace_empty and int(manifest["committed"]) == 0:
            return
        _check_spec(path, manifest, _spec(config, columns, seed))


class DatasetWriter:
    """Creates the dataset at `path` or resumes the one there; appends batches of records.

    `config` (JSON) describes what is collected; resuming requires it, `seed` and `columns` to
    equal what the dataset holds. `meta` (JSON: object table, device, ...) is stored, not compared;
    `check_resume(manifest)`, when given, may refuse a resume by raising: it runs on the manifest
    found, under the lock, before this session is written into it. `session` (JSON) is stored in
    this session's entry of the manifest's `sessions` (e.g. the devices that wrote it).

    `replace_empty`: a dataset of another config without a committed record (a run that
    stopped before its first record, say out of memory) is replaced instead of refused: it holds
    nothing to lose, and keeping it would block its folder. `replaced` then says what was there
    (one line), else it is None.

    Attributes (as of the last commit): `committed` records, `next_batch` (batches count from 0),
    `counts` (collector-defined JSON counters), `complete` (set by `done`), `summary` (set by
    `done` or `summarize`, cleared by `append`).
    """

    def __init__(self, path, config: dict, columns: dict[str, Column], *, seed: int, meta: dict | None = None,
                 check_resume=None, session: dict | None = None, replace_empty: bool = False):
        self.path = Path(path)
        self._lock_fd: int | None = None
        self.replaced: str | None = None
        self.columns = {str(k): v for k, v in columns.items()}
        if not self.columns or not all(isinstance(c, Column) for c in self.columns.values()):
            raise DatasetError("columns must be a non-empty dict of name -> Column")
        if bad := [k for k in self.columns if not k or "/" in k or k.startswith(".")]:
            raise DatasetError(f"column names {bad}: need non-empty names without '/' or a leading '.'")
        spec = _spec(config, self.columns, seed)
        if _kind(self.path) == "file":
            raise DatasetError(f"{self.path} is a file, not a dataset folder")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # permission denied, a file on the way, read-only file system
            raise DatasetError(f"cannot create the dataset folder {self.path}: {exc.strerror or exc}") from exc
        fresh = _kind(self.path / MANIFEST) is None
        try:
            foreign = fresh and any(p.name not in (LOCK, f"{MANIFEST}.tmp") for p in self.path.iterdir())
        except OSError as exc:  # a folder we may create but not list
            raise DatasetError(f"cannot read the dataset folder {self.path}: {exc.strerror or exc}") from exc
        if foreign:
            raise DatasetError(f"{self.path} exists but is not a dataset (no {MANIFEST}) and is not empty")
        self._lock()
        try:
            fresh = _kind(self.path / MANIFEST) is None  # again under the lock: a writer may just have made it
            if fresh:
                self.manifest = self._empty_manifest(spec, meta)
            else:
                self.manifest = _read_manifest(self.path)
                try:
                    _check_spec(self.path, self.manifest, spec)
                except DatasetError:
                    if not (replace_empty and int(self.manifest["committed"]) == 0):
                        raise
                    self.replaced = (f"{self.path} held a dataset of another config without a committed record "
                                     f"({self.manifest['next_batch']} batch(es) run); replaced by this one")
                    self.manifest = self._empty_manifest(spec, meta)
                    self._remove_records()
                if check_resume is not None and self.replaced is None:
                    check_resume(self.manifest)
            entry = {"started": _now(), "committed": self.manifest["committed"], "versions": _versions(),
                     **_jsonable(session or {}, "session")}
            self.manifest.setdefault("sessions", []).append(entry)
            self._commit()  # manifest first: a kill before the arrays exist still leaves a dataset
            try:
                self._open_arrays()
            except OSError as exc:
                raise DatasetError(f"cannot open the arrays in {self.path / RECORDS}: {exc}") from exc
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _empty_manifest(spec: dict, meta: dict | None) -> dict:
        return {"format": FORMAT, "format_version": FORMAT_VERSION, **spec, "meta": _jsonable(meta, "meta"),
                "versions": _versions(), "created": _now(), "committed": 0, "next_batch": 0, "counts": {},
                "complete": False, "summary": None, "sessions": []}

    def _remove_records(self) -> None:
        """Deletes the records folder of a replaced dataset (no row of it is committed)."""
        import shutil
        try:
            if (self.path / RECORDS).exists():
                shutil.rmtree(self.path / RECORDS)
        except OSError as exc:
            raise DatasetError(f"cannot remove {self.path / RECORDS} to replace it: {exc.strerror or exc}") from exc

    # ---- state -------------------------------------------------------------------------------
    committed = property(lambda self: int(self.manifest["committed"]), doc="records committed so far")
    next_batch = property(lambda self: int(self.manifest["next_batch"]), doc="index of the next batch")
    counts = property(lambda self: json.loads(json.dumps(self.manifest["counts"])), doc="counters (a copy)")
    complete = property(lambda self: bool(self.manifest["complete"]), doc="True once `done` ran")
    summary = property(lambda self: self.manifest.get("summary"), doc="the last summary stored (or None)")

    def _lock(self) -> None:
        try:
            fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise DatasetError(f"cannot write in the dataset folder {self.path}: {exc.strerror or exc}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise DatasetError(f"{self.path} is open in another writer (flock on {LOCK})") from None
        self._lock_fd = fd

    def _commit(self, **changes) -> None:
        """Replace the manifest atomically (temp file, fsync, os.replace, fsync the folder) with
        `changes` applied; `self.manifest` takes them only once that succeeded."""
        manifest = {**self.manifest, **changes, "updated": _now()}
        tmp = self.path / f"{MANIFEST}.tmp"
        try:
            with open(tmp, "w") as f:
                json.dump(manifest, f, indent=1)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path / MANIFEST)
            _fsync(self.path, directory=True)
        except OSError as exc:
            raise DatasetError(f"cannot write {self.path / MANIFEST}: {exc.strerror or exc}") from exc
        self.manifest = manifest

    def _open_arrays(self) -> None:
        """Open (or create) one array per column, then cut every array to `committed` rows."""
        root = self.path / RECORDS
        for p in root.rglob("*.partial"):  # temp files of a zarr write killed mid-way
            p.unlink(missing_ok=True)
        group = zarr.open_group(root, mode="a", zarr_format=3)
        self._arrays: dict[str, zarr.Array] = {}
        for name, col in self.columns.items():
            if name in group:
                arr = group[name]
            elif self.committed == 0:
                chunk, shard = col.layout()
                arr = group.create_array(
                    name, shape=(0, *col.shape), dtype=col.dtype, chunks=(chunk, *col.shape),
                    shards=None if shard is None else (shard, *col.shape),
                    compressors=[ZstdCodec(level=_ZSTD_LEVEL)], fill_value=0)
            else:
                raise DatasetError(f"{root} has no array {name!r} but {self.committed} records are committed")
            self._truncate(name, arr, self.committed)
            self._arrays[name] = arr
        for f in (root / "zarr.json", root):
            _fsync(f, directory=f.is_dir())

    def _truncate(self, name: str, arr, n: int) -> None:
        """Cut `arr` to `n` rows, clearing torn rows in the boundary chunk too: zarr's resize keeps
        them in that chunk, and a later resize that grows the array would show them again."""
        old = arr.shape[0]
        if old < n:
            raise DatasetError(f"{self.path}: column {name!r} has {old} rows, the manifest commits {n}")
        if old == n:
            return
        outer = (arr.shards or arr.chunks)[0]
        start, end = n // outer * outer, min(old, n // outer * outer + outer)
        if start < n:  # rewrite the boundary chunk/shard whole (one atomic file replace): committed
            block = arr[start:end]  # rows stay, torn rows become fill; a kill leaves old or new file
            block[n - start:] = arr.fill_value
            arr[start:end] = block
        arr.resize((n, *arr.shape[1:]))

    def _sync_rows(self, arr, lo: int, hi: int) -> None:
        """fsync the chunk/shard files holding rows [lo, hi) and the array's metadata, so that the
        manifest commit that follows never promises rows still only in the page cache."""
        base = self.path / RECORDS / arr.basename
        outer = (arr.shards or arr.chunks)[0]
        files = [base / "zarr.json"] + [
            base / arr.metadata.encode_chunk_key((i,) + (0,) * (arr.ndim - 1))
            for i in range(lo // outer, (hi - 1) // outer + 1)]
        for f in files:
            if f.exists():  # an all-fill chunk is not written at all
                _fsync(f)
        # Every folder from the chunk's up to the array's: a new chunk key c/<i>/0 also makes a
        # new entry <i> in c, which only c's fsync makes durable.
        dirs = {d for f in files for d in (f.parent, *f.parent.parents) if d == base or base in d.parents}
        for d in sorted(dirs, key=lambda d: -len(d.parts)):
            if d.exists():  # no chunk written yet below it (all fill so far)
                _fsync(d, directory=True)

    # ---- writing -----------------------------------------------------------------------------
    def append(self, batch_index: int, records: dict[str, np.ndarray], counts: dict) -> None:
        """Append batch `batch_index` (must equal `next_batch`): `records[name]` is (n, *shape),
        castable to the column's dtype (same kind: float64 -> float32 yes, float -> int no); n may
        be 0. Then commits: `committed += n`, `next_batch = batch_index + 1`, `counts` (JSON)."""
        if self._lock_fd is None:
            raise DatasetError(f"the writer of {self.path} is closed")
        if self.complete:
            raise DatasetError(f"{self.path} is marked complete (done() ran); nothing more is appended")
        if int(batch_index) != self.next_batch:
            raise DatasetError(f"batch {batch_index} appended to {self.path}, which expects batch "
                               f"{self.next_batch} next (batches already committed are not re-appended)")
        if missing := sorted(set(self.columns) - set(records)):
            raise DatasetError(f"batch {batch_index} lacks columns {missing}")
        if extra := sorted(set(records) - set(self.columns)):
            raise DatasetError(f"batch {batch_index} has columns {extra} that the dataset does not define")
        counts = _jsonable(counts, "counts")
        data, n = {}, None
        for name, col in self.columns.items():
            x = np.asarray(records[name])
            if x.ndim < 1 or x.shape[1:] != col.shape or (n is not None and x.shape[0] != n):
                raise DatasetError(f"column {name!r}: records of shape {x.shape}, expected (n, *{col.shape}) "
                                   f"with n = {n if n is not None else 'the same for every column'}")
            try:
                data[name] = x.astype(col.dtype, casting="same_kind", copy=False)
            except TypeError as exc:
                raise DatasetError(f"column {name!r}: {x.dtype} cannot be stored as {col.dtype}") from exc
            n = x.shape[0]
        lo, hi = self.committed, self.committed + n
        try:
            if n:
                for name, arr in self._arrays.items():
                    arr.resize((hi, *arr.shape[1:]))  # grow first: rows past `committed` are torn until
                    arr[lo:hi] = data[name]  # ...the manifest below commits them
                    self._sync_rows(arr, lo, hi)
            # A summary describes the dataset when its last session ended: none while one is writing.
            self._commit(committed=hi, next_batch=int(batch_index) + 1, counts=counts, summary=None)
        except BaseException as exc:  # disk full, Ctrl-C: drop the torn rows now (a resume would too)...
            disk = self._manifest_on_disk()
            if n and disk is not None and int(disk.get("committed", -1)) == hi:
                # ...unless the manifest committing them already replaced the old one (an interrupt
                # or a failed folder fsync after os.replace): the rows are records now, keep them.
                self.manifest = disk
            else:
                with contextlib.suppress(Exception):
                    for name, arr in self._arrays.items():
                        self._truncate(name, arr, lo)
            if isinstance(exc, OSError):
                raise DatasetError(f"cannot write records to {self.path / RECORDS}: {exc}") from exc
            raise

    def _manifest_on_disk(self) -> dict | None:
        """The manifest file now on disk (None if unreadable)."""
        try:
            return _read_manifest(self.path)
        except Exception:
            return None

    def done(self, summary: dict) -> None:
        """Mark the dataset complete (`complete: true`) with a JSON `summary` in the manifest."""
        if self._lock_fd is None:
            raise DatasetError(f"the writer of {self.path} is closed")
        self._commit(complete=True, summary=_jsonable(summary, "summary"))

    def summarize(self, summary: dict) -> None:
        """Store a JSON `summary` of an unfinished dataset (`complete` stays false): what it holds
        when a session stops short of its goal (the next `append` clears it)."""
        if self._lock_fd is None:
            raise DatasetError(f"the writer of {self.path} is closed")
        self._commit(summary=_jsonable(summary, "summary"))

    def close(self) -> None:
        """Release the folder's lock. Committed records are already on disk; nothing else is."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the fd drops the flock
            self._lock_fd = None

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Dataset:
    """Read side: the committed records of the dataset at `path` (as of opening).

    `manifest` (dict), `columns` (names), `len(ds)` committed records, `ds[name]` the whole
    column as numpy (N, *shape), `ds.read(name, start, stop)` a slice of records (Python slicing).
    Rows beyond the committed count (a torn batch of a killed writer) are never returned.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.manifest = _read_manifest(self.path)
        self.columns = list(self.manifest["columns"])
        self._n = int(self.manifest["committed"])
        try:
            self._group = zarr.open_group(self.path / RECORDS, mode="r", zarr_format=3)
        except FileNotFoundError as exc:
            if self._n:
                raise DatasetError(f"{self.path} commits {self._n} records but has no {RECORDS}") from exc
            self._group = None

    def __len__(self) -> int:
        return self._n

    def __contains__(self, name) -> bool:
        return name in self.columns

    def _array(self, name):
        if name not in self.columns:
            raise DatasetError(f"{self.path} has no column {name!r}; columns: {self.columns}")
        if self._group is None or name not in self._group:
            return None
        arr = self._group[name]
        if arr.shape[0] < self._n:
            raise DatasetError(f"{self.path}: column {name!r} has {arr.shape[0]} rows, {self._n} committed")
        return arr

    def read(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Records [start, stop) of column `name` (clipped to the committed count): (n, *shape)."""
        lo, hi, _ = slice(start, stop).indices(self._n)
        arr = self._array(name)
        if arr is None or hi <= lo:
            col = self.manifest["columns"][name]
            return np.zeros((max(0, hi - lo), *col["shape"]), col["dtype"])
        return arr[lo:hi]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.read(name)


def open_dataset(path) -> Dataset:
    """The dataset at `path` for reading; DatasetError if `path` is missing or not a dataset."""
    return Dataset(path)


class DatasetChain:
    """Read side of several datasets of the same columns as one: their committed records one
    after another (record i of part k is record offsets[k] + i of the chain).

    `parts` (the Datasets), `path` and `manifest` (the first part's: what the columns are),
    `columns`, `len(chain)`, `chain[name]`, `chain.read(name, start, stop)` as `Dataset`'s; a
    slice across parts is read from each. The pipeline's push rounds are such parts (one
    collection each, experiment/pipeline.py)."""

    def __init__(self, parts):
        self.parts = [p if isinstance(p, Dataset) else Dataset(p) for p in parts]
        if not self.parts:
            raise DatasetError("a dataset chain needs at least one dataset")
        first = self.parts[0]
        for p in self.parts[1:]:
            if p.manifest["columns"] != first.manifest["columns"]:
                diffs = _diff(first.manifest["columns"], p.manifest["columns"])
                raise DatasetError(f"{p.path} stores other columns than {first.path}: " + "; ".join(diffs))
        self.path, self.manifest, self.columns = first.path, first.manifest, first.columns
        self.offsets = np.cumsum([0] + [len(p) for p in self.parts])  # (parts + 1,) int

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def __contains__(self, name) -> bool:
        return name in self.columns

    def read(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Records [start, stop) of column `name` over the chain (clipped to its length): (n, *shape)."""
        lo, hi, _ = slice(start, stop).indices(len(self))
        pieces = [p.read(name, max(lo, a) - a, min(hi, b) - a)
                  for p, a, b in zip(self.parts, self.offsets[:-1], self.offsets[1:]) if max(lo, a) < min(hi, b)]
        if not pieces:
            return self.parts[0].read(name, 0, 0)
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.read(name)
