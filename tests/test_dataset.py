"""The rollout dataset: round trip, resume, kill -9 mid-append, and the errors it promises."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import zarr

from mjx_preafford.data.dataset import Column, Dataset, DatasetError, DatasetWriter, check_resumable, open_dataset

CONFIG = {"scene": "edge", "sim": {"n_envs": 64, "steps": [10, 20]}, "cells": 4}
# Small chunks so that a few hundred records span several chunks and shards (pos: 4-record
# chunks, 256-record shards; cloud: unsharded 8-record chunks).
COLUMNS = {
    "pos": Column("float32", (3,), chunk=4),
    "ok": Column("bool"),
    "cell": Column("int32", chunk=16),
    "cloud": Column("float16", (64, 4), chunk=8),
}
SIZES = [300, 200, 0, 150]  # batch sizes; batch 2 is empty


def make_batch(i: int, n: int | None = None, offset: float = 0.0) -> dict[str, np.ndarray]:
    """Batch `i` as a deterministic collector would produce it (float64 to exercise the cast)."""
    n = SIZES[i] if n is None else n
    rng = np.random.default_rng(i)
    return {"pos": rng.normal(size=(n, 3)) + offset, "ok": rng.random(n) < 0.5,
            "cell": rng.integers(0, 4, n), "cloud": rng.normal(size=(n, 64, 4)).astype(np.float32)}


def counts_after(i: int) -> dict:
    return {"batches": i + 1, "per_cell": [[i, 2 * i]] * 4, "invalid": i}


def write(path, batches, **kw) -> DatasetWriter:
    w = DatasetWriter(path, CONFIG, COLUMNS, seed=7, meta={"objects": ["phone", "box"]}, **kw)
    for i in batches:
        w.append(i, make_batch(i), counts_after(i))
    return w


def reference(batches) -> dict[str, np.ndarray]:
    out = {}
    for name, col in COLUMNS.items():
        out[name] = np.concatenate([make_batch(i)[name].astype(col.dtype) for i in batches]).reshape(-1, *col.shape)
    return out


def store_files(path: Path) -> dict[str, bytes]:
    root = path / "records.zarr"
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_round_trip(tmp_path):
    with write(tmp_path / "ds", range(4)) as w:
        assert (w.committed, w.next_batch, w.counts) == (sum(SIZES), 4, counts_after(3))
    ds = open_dataset(tmp_path / "ds")
    ref = reference(range(4))
    assert len(ds) == sum(SIZES) and ds.columns == list(COLUMNS)
    for name in COLUMNS:
        got = ds[name]
        assert got.dtype == ref[name].dtype and got.shape == ref[name].shape
        np.testing.assert_array_equal(got, ref[name])
        np.testing.assert_array_equal(ds.read(name, 250, 510), ref[name][250:510])
    assert ds.read("pos", 640).shape == (10, 3) and ds.read("pos", 700).shape == (0, 3)
    m = ds.manifest
    assert m["config"] == json.loads(json.dumps(CONFIG)) and m["seed"] == 7
    assert m["meta"] == {"objects": ["phone", "box"]} and m["complete"] is False
    assert {"numpy", "zarr", "python"} <= set(m["versions"]) and m["created"]
    assert m["columns"]["cloud"] == {"dtype": "float16", "shape": [64, 4], "chunk": 8}
    with pytest.raises(DatasetError, match="no column 'nope'"):
        ds["nope"]


def test_layout_on_disk(tmp_path):
    """Small records are sharded (few files), big ones get chunks of <= 16 MiB; all zstd."""
    assert Column("float32", (3,)).layout() == (4096, 4096 * 64)
    chunk, shard = Column("float32", (8192, 4)).layout()
    assert shard is None and chunk * 8192 * 4 * 4 <= 16 << 20 and chunk == 128
    assert Column("float32", (8192, 4), chunk=16).layout() == (16, None)
    write(tmp_path / "ds", range(2)).close()
    with DatasetWriter(tmp_path / "big", {}, {"cloud": Column("float32", (8192, 4))}, seed=0) as w:
        w.append(0, {"cloud": np.ones((3, 8192, 4))}, {})
    np.testing.assert_array_equal(Dataset(tmp_path / "big")["cloud"], np.ones((3, 8192, 4), np.float32))
    for path, name, sharded in [("ds", "pos", True), ("ds", "ok", True), ("ds", "cloud", True),
                                ("big", "cloud", False)]:
        meta = json.loads((tmp_path / path / "records.zarr" / name / "zarr.json").read_text())
        codecs = json.dumps(meta["codecs"])
        assert ("sharding_indexed" in codecs) == sharded and "zstd" in codecs, codecs
        chunks = meta["chunk_grid"]["configuration"]["chunk_shape"]
        assert chunks == ([128, 8192, 4] if path == "big" else [COLUMNS[name].chunk * 64, *COLUMNS[name].shape]), chunks
    # 500 rows of pos in 256-row shards: 2 files, not 125 chunk files.
    files = [p for p in (tmp_path / "ds" / "records.zarr" / "pos" / "c").rglob("*") if p.is_file()]
    assert len(files) == 2, files


def test_resume_continues(tmp_path):
    write(tmp_path / "ds", range(2)).close()
    w = DatasetWriter(tmp_path / "ds", json.loads(json.dumps(CONFIG)), COLUMNS, seed=7, meta={"other": 1},
                      session={"devices": 4})
    assert (w.next_batch, w.committed, w.counts) == (2, 500, counts_after(1))
    w.append(2, make_batch(2), counts_after(2))
    w.append(3, make_batch(3), counts_after(3))
    w.done({"records": w.committed})
    w.close()
    ds = Dataset(tmp_path / "ds")
    assert ds.manifest["complete"] and ds.manifest["summary"] == {"records": 650}
    assert ds.manifest["meta"] == {"objects": ["phone", "box"]}  # meta of the creation is kept
    assert [s.get("devices") for s in ds.manifest["sessions"]] == [None, 4]  # each session its own
    for name, ref in reference(range(4)).items():
        np.testing.assert_array_equal(ds[name], ref)
    with DatasetWriter(tmp_path / "ds", CONFIG, COLUMNS, seed=7) as w, \
            pytest.raises(DatasetError, match="complete"):
        assert w.complete
        w.append(4, make_batch(0, 1), {})


CHILD = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, sys.argv[2])
    from tests.test_dataset import COLUMNS, CONFIG, counts_after, make_batch
    from mjx_preafford.data.dataset import DatasetWriter
    w = DatasetWriter(sys.argv[1], CONFIG, COLUMNS, seed=7, meta={"objects": ["phone", "box"]})
    w.append(0, make_batch(0), counts_after(0))
    # Batch 1 as a nondeterministic collector might write it (other values, more rows): its rows
    # reach the arrays, then the process dies where the manifest commit would start.
    w._commit = lambda **changes: os.kill(os.getpid(), signal.SIGKILL)
    w.append(1, make_batch(1, n=230, offset=1000.0), counts_after(1))
    print("not killed")
""")


def test_kill9_mid_append_loses_and_duplicates_nothing(tmp_path):
    path = tmp_path / "ds"
    repo = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path), str(repo)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    torn = zarr.open_group(path / "records.zarr", mode="r")
    assert torn["pos"].shape[0] == 300 + 230  # the torn rows really reached the arrays
    ds = Dataset(path)  # the reader ignores them
    assert len(ds) == 300 and ds["pos"].shape == (300, 3)
    np.testing.assert_array_equal(ds["cloud"], reference([0])["cloud"])

    w = DatasetWriter(path, CONFIG, COLUMNS, seed=7, meta={"objects": ["phone", "box"]})
    assert (w.committed, w.next_batch, w.counts) == (300, 1, counts_after(0))
    assert zarr.open_group(path / "records.zarr", mode="r")["pos"].shape[0] == 300  # truncated
    clean = write(tmp_path / "clean", [0])
    for i in (1, 2, 3):
        w.append(i, make_batch(i), counts_after(i))
        clean.append(i, make_batch(i), counts_after(i))
        resumed, uninterrupted = Dataset(path), Dataset(tmp_path / "clean")
        assert len(resumed) == len(uninterrupted) == sum(SIZES[:i + 1])
        for name in COLUMNS:
            assert resumed[name].tobytes() == uninterrupted[name].tobytes(), (i, name)
        # Stronger: the chunk/shard files are byte-identical, so no torn row hides in a boundary
        # chunk (zarr's resize keeps them there; after batch 2 rows 500..512 of pos's shard 1 would
        # still hold batch 1's torn rows, and a later grow of the array would show them again).
        assert store_files(path) == store_files(tmp_path / "clean"), i
    w.close()
    clean.close()


def test_other_config_names_the_keys(tmp_path):
    write(tmp_path / "ds", range(1)).close()
    other = {**CONFIG, "sim": {"n_envs": 128, "steps": [10, 20]}}
    with pytest.raises(DatasetError, match=r"sim\.n_envs: old 64, new 128") as err:
        DatasetWriter(tmp_path / "ds", other, COLUMNS, seed=7)
    assert "steps" not in str(err.value) and str(tmp_path / "ds") in str(err.value)
    with pytest.raises(DatasetError, match="seed: old 7, new 8"):
        DatasetWriter(tmp_path / "ds", CONFIG, COLUMNS, seed=8)
    # The same config with other columns: records of another version of the package.
    other_version = r"holds a dataset of this config written by another version of mjx_preafford: it "
    with pytest.raises(DatasetError, match=other_version + r"stores differently \['pos'\]; collect into a new"):
        DatasetWriter(tmp_path / "ds", CONFIG, {**COLUMNS, "pos": Column("float16", (3,), chunk=4)}, seed=7)
    with pytest.raises(DatasetError, match=other_version + r"lacks the columns \['extra'\]; it has the columns no "
                                                           r"longer stored \['ok'\]; collect"):
        DatasetWriter(tmp_path / "ds", CONFIG, {**{k: c for k, c in COLUMNS.items() if k != "ok"},
                                                "extra": Column("int8")}, seed=7)
    with pytest.raises(DatasetError, match=r"another config; differing keys: .*columns\.extra: old <absent>"):
        DatasetWriter(tmp_path / "ds", {**CONFIG, "cells": 5}, {**COLUMNS, "extra": Column("int8")}, seed=7)
    with pytest.raises(DatasetError, match=r"extra: old <absent>, new 1"):
        DatasetWriter(tmp_path / "ds", {**CONFIG, "extra": 1}, COLUMNS, seed=7)
    assert len(Dataset(tmp_path / "ds")) == 300  # the failed opens changed nothing


def test_check_resumable_reads_only_the_manifest(tmp_path):
    from mjx_preafford.data.dataset import check_resumable

    write(tmp_path / "ds", [0]).close()
    check_resumable(tmp_path / "ds", CONFIG, COLUMNS, seed=7)
    check_resumable(tmp_path / "none", CONFIG, COLUMNS, seed=7)  # nothing there yet: the writer decides
    with pytest.raises(DatasetError, match=r"another config; differing keys: config.cells: old 4, new 5"):
        check_resumable(tmp_path / "ds", {**CONFIG, "cells": 5}, COLUMNS, seed=7)
    with pytest.raises(DatasetError, match="seed: old 7, new 8"):
        check_resumable(tmp_path / "ds", CONFIG, COLUMNS, seed=8)


def test_a_dataset_without_records_gives_its_folder_to_another_config(tmp_path):
    """With replace_empty, a dataset of another config that committed no record (a run that
    stopped before its first: out of memory, say) is replaced and the writer says so; one with
    a record, or without replace_empty, still refuses, and the same config still resumes."""
    other = {**CONFIG, "cells": 5}
    with write(tmp_path / "ds", []) as w:  # a batch run, nothing committed
        w.append(0, make_batch(2), counts_after(0))
    with pytest.raises(DatasetError, match="another config"):
        DatasetWriter(tmp_path / "ds", other, COLUMNS, seed=7)
    check_resumable(tmp_path / "ds", other, COLUMNS, seed=7, replace_empty=True)
    with pytest.raises(DatasetError, match="another config"):
        check_resumable(tmp_path / "ds", other, COLUMNS, seed=7)
    with DatasetWriter(tmp_path / "ds", CONFIG, COLUMNS, seed=7, replace_empty=True) as same:
        assert same.replaced is None and same.next_batch == 1  # the same config resumes
    with DatasetWriter(tmp_path / "ds", other, COLUMNS, seed=8, replace_empty=True) as new:
        assert new.replaced == (f"{tmp_path / 'ds'} held a dataset of another config without a committed record "
                                "(1 batch(es) run); replaced by this one")
        assert new.next_batch == 0 and new.committed == 0 and len(new.manifest["sessions"]) == 1
        new.append(0, make_batch(1), counts_after(0))
    ds = Dataset(tmp_path / "ds")
    assert ds.manifest["config"] == other and ds.manifest["seed"] == 8 and len(ds) == SIZES[1]
    np.testing.assert_array_equal(ds["pos"], make_batch(1)["pos"].astype(np.float32))
    with pytest.raises(DatasetError, match="another config"):  # now it holds records
        DatasetWriter(tmp_path / "ds", CONFIG, COLUMNS, seed=7, replace_empty=True)
    with pytest.raises(DatasetError, match="another config"):
        check_resumable(tmp_path / "ds", CONFIG, COLUMNS, seed=7, replace_empty=True)


def test_a_summary_of_an_unfinished_dataset_lasts_until_the_next_append(tmp_path):
    with write(tmp_path / "ds", [0]) as w:
        w.summarize({"stored": 300, "stopped": "at --max-batches 1"})
        assert not w.complete and w.summary == {"stored": 300, "stopped": "at --max-batches 1"}
    manifest = Dataset(tmp_path / "ds").manifest
    assert not manifest["complete"] and manifest["summary"]["stopped"] == "at --max-batches 1"
    with write(tmp_path / "ds", [1]) as w:  # resumed: the old summary no longer describes it
        assert w.summary is None and Dataset(tmp_path / "ds").manifest["summary"] is None
        w.done({"stored": 500})
    assert Dataset(tmp_path / "ds").manifest["summary"] == {"stored": 500}


def test_batch_index_must_be_next(tmp_path):
    with write(tmp_path / "ds", []) as w:
        with pytest.raises(DatasetError, match="batch 1 .* expects batch 0"):
            w.append(1, make_batch(1), {})
        w.append(0, make_batch(0), counts_after(0))
        with pytest.raises(DatasetError, match="batch 0 .* expects batch 1"):
            w.append(0, make_batch(0), counts_after(0))  # a duplicate
    assert len(Dataset(tmp_path / "ds")) == 300


def test_bad_records_name_the_column(tmp_path):
    with write(tmp_path / "ds", []) as w:
        bad = {**make_batch(0), "cloud": np.zeros((300, 64, 3), np.float32)}
        with pytest.raises(DatasetError, match=r"column 'cloud': records of shape \(300, 64, 3\).*\(64, 4\)"):
            w.append(0, bad, {})
        with pytest.raises(DatasetError, match=r"column 'ok': records of shape \(299,\)"):
            w.append(0, {**make_batch(0), "ok": np.zeros(299, bool)}, {})
        with pytest.raises(DatasetError, match=r"lacks columns \['cell'\]"):
            w.append(0, {k: v for k, v in make_batch(0).items() if k != "cell"}, {})
        with pytest.raises(DatasetError, match="column 'cell': float64 cannot be stored as int32"):
            w.append(0, {**make_batch(0), "cell": np.zeros(300)}, {})
        with pytest.raises(DatasetError, match="counts must be JSON"):
            w.append(0, make_batch(0), {"x": object()})
        assert (w.committed, w.next_batch) == (0, 0)
    with pytest.raises(DatasetError, match="not a numpy dtype"):
        Column("float99")


def test_unwritable_path_is_named(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(DatasetError, match=str(blocker / "ds")):
        write(blocker / "ds", [])
    with pytest.raises(DatasetError, match=f"{blocker} is a file"):
        write(blocker, [])


def test_a_path_that_cannot_be_looked_at_is_named(tmp_path):
    """A name the file system refuses (too long: ENAMETOOLONG, an error pathlib passes on, as
    it does EACCES for a folder on the way we may not enter) is a DatasetError naming it."""
    bad = tmp_path / ("x" * 300) / "ds"
    for attempt in (lambda: write(bad, []), lambda: open_dataset(bad),
                    lambda: check_resumable(bad, CONFIG, COLUMNS, seed=7)):
        with pytest.raises(DatasetError, match="cannot look at .*xxxx.*: File name too long"):
            attempt()


def test_a_manifest_without_its_counters_is_named_damaged(tmp_path):
    write(tmp_path / "ds", [0]).close()
    path = tmp_path / "ds" / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["committed"]
    path.write_text(json.dumps(manifest))
    for attempt in (lambda: open_dataset(tmp_path / "ds"), lambda: write(tmp_path / "ds", [])):
        with pytest.raises(DatasetError, match=r"manifest.json is damaged: it lacks \['committed'\]"):
            attempt()


def test_appends_fsync_every_new_folder_of_a_chunk_key(tmp_path, monkeypatch):
    """The cloud column's shard keys are c/<i>/0/0 (one 512-record shard here): every folder
    on the way (c/0/0, c/0, and c, which gained the entry 0) is synced, as are the shard file
    and the array's folder."""
    import mjx_preafford.data.dataset as dataset_module

    w = write(tmp_path / "ds", [])
    synced = []
    real = dataset_module._fsync
    monkeypatch.setattr(dataset_module, "_fsync", lambda path, directory=False: (synced.append(Path(path)),
                                                                                 real(path, directory)))
    w.append(0, make_batch(0), counts_after(0))
    w.close()
    cloud = tmp_path / "ds" / "records.zarr" / "cloud"
    c = cloud / "c"
    assert {c / "0" / "0" / "0", c / "0" / "0", c / "0", c, cloud} <= set(synced)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through chmod 0o500")
def test_read_only_folder_is_named(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    try:
        with pytest.raises(DatasetError, match=str(ro / "ds")):
            write(ro / "ds", [])
    finally:
        ro.chmod(0o700)


def test_not_a_dataset(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        Dataset(tmp_path / "missing")
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "notes.txt").write_text("x")
    with pytest.raises(DatasetError, match="not a dataset"):
        open_dataset(tmp_path / "stuff")
    with pytest.raises(DatasetError, match="not a dataset"):
        write(tmp_path / "stuff", [])
    (tmp_path / "stuff" / "manifest.json").write_text('{"hello": 1}')
    with pytest.raises(DatasetError, match="not a mjx_preafford.dataset manifest"):
        open_dataset(tmp_path / "stuff")
    (tmp_path / "empty").mkdir()  # an empty folder is fine to create a dataset in
    write(tmp_path / "empty", [0]).close()
    assert len(Dataset(tmp_path / "empty")) == 300


def test_one_writer_at_a_time(tmp_path):
    w = write(tmp_path / "ds", [0])
    with pytest.raises(DatasetError, match="another writer"):
        write(tmp_path / "ds", [])
    w.close()
    with pytest.raises(DatasetError, match="closed"):
        w.append(1, make_batch(1), {})
    with write(tmp_path / "ds", []) as w2:
        assert w2.next_batch == 1


def test_failed_commit_keeps_the_writer_consistent(tmp_path):
    """A manifest write that fails (disk full) leaves the batch uncommitted and its rows dropped."""
    w = write(tmp_path / "ds", [0])

    def fail(**changes):
        raise DatasetError("disk full")

    w._commit = fail
    with pytest.raises(DatasetError, match="disk full"):
        w.append(1, make_batch(1, n=230, offset=1000.0), counts_after(1))
    assert (w.committed, w.next_batch, w.counts) == (300, 1, counts_after(0))
    assert zarr.open_group(tmp_path / "ds" / "records.zarr", mode="r")["pos"].shape[0] == 300
    del w._commit
    for i in (1, 2, 3):
        w.append(i, make_batch(i), counts_after(i))
    w.close()
    write(tmp_path / "clean", range(4)).close()
    assert store_files(tmp_path / "ds") == store_files(tmp_path / "clean")


def test_interrupt_after_the_manifest_was_replaced_keeps_the_batch(tmp_path, monkeypatch):
    """Ctrl-C between os.replace of the manifest and the folder fsync: the batch is committed on
    disk, so its rows must stay (cutting them would leave a manifest no array can satisfy)."""
    import mjx_preafford.data.dataset as dataset_module

    w = write(tmp_path / "ds", [0])
    real = dataset_module._fsync

    def interrupted(path, directory=False):
        if Path(path) == tmp_path / "ds":  # the folder fsync right after the manifest's os.replace
            raise KeyboardInterrupt
        real(path, directory)

    monkeypatch.setattr(dataset_module, "_fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        w.append(1, make_batch(1), counts_after(1))
    monkeypatch.setattr(dataset_module, "_fsync", real)
    assert (w.committed, w.next_batch, w.counts) == (500, 2, counts_after(1))
    w.close()
    w = write(tmp_path / "ds", [])  # resumes at batch 2
    for i in (2, 3):
        w.append(i, make_batch(i), counts_after(i))
    w.close()
    write(tmp_path / "clean", range(4)).close()
    assert store_files(tmp_path / "ds") == store_files(tmp_path / "clean")


def test_all_fill_records_and_empty_batches_append(tmp_path):
    """Zarr writes no file for an all-fill chunk: committing zeros must still work."""
    from mjx_preafford.data.dataset import Column, DatasetWriter, open_dataset
    with DatasetWriter(tmp_path / "z", {"a": 1}, {"x": Column("int32"), "y": Column("float32", (3,))}, seed=0) as w:
        w.append(0, {"x": np.zeros(0, np.int32), "y": np.zeros((0, 3), np.float32)}, {})
        w.append(1, {"x": np.zeros(2, np.int32), "y": np.zeros((2, 3), np.float32)}, {})
    ds = open_dataset(tmp_path / "z")
    assert len(ds) == 2 and (ds["x"] == 0).all() and ds["y"].shape == (2, 3)
