"""`python -m mjx_preafford.collect` at tiny sizes: runs finish, balancing holds, resuming
equals an uninterrupted run, two processes of two fake devices each (jax.distributed) equal one
device, bad inputs are clear errors."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil
import subprocess
import sys

import jax
import mujoco
import numpy as np
import pytest

from mjx_preafford.data.collect import Quotas, accept, cell_weights, collect, parse
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.dataset import open_dataset
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.sim.placement import CLEARANCE
from mjx_preafford.sim.scene import scenes_dir
from mjx_preafford.core.stats import wilson
from tests.compiles import backend_compiles

# Half the flat objects' grasps are rim pinches (as against 0.75 by default), so the six
# records hold both kinds (tests of the pinch column).
TINY = CollectConfig(engine="mjx", task="grasp", batch=8, successes=2, failures=4, scenes=("edge",), categories=("phone", "book"),
                     instances=2, signature=1, max_batches=3, progress=False, grasp_pinch=0.5)


def _columns(path):
    ds = open_dataset(path)
    return {c: ds[c] for c in ds.columns}


@pytest.fixture(scope="module")
def grasp_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasp") / "ds"
    counts = collect(dataclasses.replace(TINY, out=out))
    return out, counts


def test_grasp_collection_finishes_balanced(grasp_run):
    out, counts = grasp_run
    ds = open_dataset(out)
    assert counts["episodes"] == 3 * 8 or all(
        c["success"] == 1 and c["failure"] == 2 for c in counts["cells"].values())
    cat = ds["category"]
    success = ds["success"]
    for i, name in enumerate(["phone", "book"]):
        cell = counts["cells"][f"{name}/edge"]
        assert cell["success"] <= 1 and cell["failure"] <= 2  # quotas: ceil(2/2), ceil(4/2)
        assert (success[cat == i]).sum() == cell["success"]
        assert (~success[cat == i]).sum() == cell["failure"]
    assert len(ds) == sum(sum(c.values()) for c in counts["cells"].values())
    # Every record is a physical episode: valid poses, executed actions on the object.
    assert np.isfinite(ds["pos_before"]).all() and np.isfinite(ds["action"]).all()
    assert (np.abs(ds["pos_before"][:, 2] - 0.75) < 0.1).all()
    rows = ds["batch"] * 8 + ds["episode"]
    assert len(np.unique(rows)) == len(rows)  # no duplicates


def test_the_executed_action_is_the_sampled_one_carried_with_the_settling_object(grasp_run):
    """Records store the sampled action (placed pose) and the executed one (settled pose): the
    contact point moves rigidly and the gripper turns with the object (scipy, hand-written)."""
    from scipy.spatial.transform import Rotation

    ds = open_dataset(grasp_run[0])
    rot = lambda q: Rotation.from_quat(np.asarray(q, np.float64)[:, [1, 2, 3, 0]])  # noqa: E731 (wxyz)
    rel = rot(ds["quat_before"]) * rot(ds["placed_quat"]).inv()
    sampled, done = ds["action_sampled"].astype(np.float64), ds["action"].astype(np.float64)
    point = rel.apply(sampled[:, :3] - ds["placed_pos"]) + ds["pos_before"]
    np.testing.assert_allclose(done[:, :3], point, atol=2e-5)
    turned = (rel * Rotation.from_euler("ZYX", sampled[:, 3:6])).as_matrix()
    np.testing.assert_allclose(Rotation.from_euler("ZYX", done[:, 3:6]).as_matrix(), turned, atol=2e-4)
    assert np.abs(ds["pos_before"] - ds["placed_pos"]).max() > 1e-4  # the objects did settle


def test_grasps_marked_as_pinches_close_across_the_objects_thickness(grasp_run):
    """The `pinch` column: a marked grasp closes across the flat object's thickness, the
    fingers opening within 40 deg of its thin (smallest-extent) axis in the world (scipy on the
    stored placed pose and sampled action); fewer of the unmarked grasps (drawn in the
    hemisphere above the surface) do."""
    from scipy.spatial.transform import Rotation
    from mjx_preafford.data.world import load_objects

    ds = open_dataset(grasp_run[0])
    objects = load_objects(TINY, TINY.categories)
    thin = np.eye(3)[[int(np.argmin(objects[i].extents)) for i in ds["object"]]]
    placed = Rotation.from_quat(np.asarray(ds["placed_quat"], np.float64)[:, [1, 2, 3, 0]])
    opening = Rotation.from_euler("ZYX", ds["action_sampled"][:, 3:6].astype(np.float64)).as_matrix()[:, :, 1]
    across = np.abs(np.sum(opening * placed.apply(thin), axis=1)) > np.cos(np.deg2rad(40))
    pinch = ds["pinch"]
    assert pinch.any() and (~pinch).any() and across[pinch].all()
    assert across[~pinch].mean() < across[pinch].mean()
    # The closing summary's line on them, counted by hand from the columns.
    from mjx_preafford.data.collect import format_modes
    k, won = int(pinch.sum()), ds["success"]
    assert format_modes(grasp_run[0], "grasp") == (
        f"rim pinches: {k} of {len(ds)} records ({100 * won[pinch].sum() / k:.1f} % succeed); "
        f"other grasps: {len(ds) - k} ({100 * won[~pinch].sum() / (len(ds) - k):.1f} % succeed)")


def test_resumed_run_equals_uninterrupted(grasp_run, tmp_path):
    out_full, _ = grasp_run
    part = tmp_path / "ds"
    collect(dataclasses.replace(TINY, out=part, max_batches=1))  # "interrupted" after one batch
    assert open_dataset(part).manifest["next_batch"] == 1
    collect(dataclasses.replace(TINY, out=part))  # resumed
    sessions = open_dataset(part).manifest["sessions"]
    assert [(s["committed"] > 0, s["devices"], s["processes"]) for s in sessions] == [(False, 1, 1), (True, 1, 1)]
    a, b = _columns(out_full), _columns(part)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_collector_grasps_get_the_same_labels_from_both_engines(grasp_run):
    """The MJX program of the tiny collection and MuJoCo C (the c engine's code path, contact
    sensors included) on 32 collector grasps of phones and books at the edge, half of them rim
    pinches: success and invalid agree on >= 95 % (31 of 32), and both engines lift some."""
    from mjx_preafford.data.groups import Groups
    from mjx_preafford.sim.reference import c_outcomes
    from mjx_preafford.data.world import load_objects
    objects = load_objects(TINY, TINY.category_list())
    mix = Groups(TINY, objects, TINY.category_list()).groups[0].mix
    sim = mix.first.sim.shared
    assert sim.engine == "mjx"
    agree, successes = {"success": 0, "invalid": 0}, []
    for k in range(4):  # batches of 8: the compiled program of the run
        ep, _, _ = mix.sample(jax.random.key(100 + k), np.zeros(8, np.int32), np.arange(8, dtype=np.int32) % 4)
        out = mix.simulate(ep, np.zeros(8, np.int32))
        ref = c_outcomes(sim, sim.c_models, ep, "grasp")
        for f in agree:
            agree[f] += int((np.asarray(getattr(out, f)) == getattr(ref, f)).sum())
        successes.append((int(np.asarray(out.success).sum()), int(ref.success.sum())))
    assert all(n >= 31 for n in agree.values()), agree
    assert sum(m for m, _ in successes) >= 2 and sum(c for _, c in successes) >= 2, successes


def test_a_c_engine_collection_records_its_engine_and_is_read_like_an_mjx_one(grasp_run, tmp_path):
    """--engine c: the same episodes (placements, actions, cameras) as the MJX run's first batch,
    every column of the same dtype and shape, the engine named in the manifest's meta and
    session, and the training loader reads it unchanged."""
    from mjx_preafford.learning import samples
    out_mjx, _ = grasp_run
    out = tmp_path / "c"
    collect(dataclasses.replace(TINY, out=out, engine="c", max_batches=1))
    ds, ref = open_dataset(out), open_dataset(out_mjx)
    assert ds.manifest["meta"]["engine"] == "c" and [s["engine"] for s in ds.manifest["sessions"]] == ["c"]
    assert ref.manifest["meta"]["engine"] == "mjx"
    a, b = _columns(out), _columns(out_mjx)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape[1:] == b[k].shape[1:], k
    # The first batch's episodes are the same whatever the engine (sampling is engine-free).
    first = b["batch"] == 0
    both = np.intersect1d(a["episode"], b["episode"][first])
    assert len(both) >= 4
    ia, ib = (np.searchsorted(x, both) for x in (a["episode"], b["episode"][first]))
    for k in ("object", "placed_pos", "placed_quat", "action_sampled"):
        np.testing.assert_array_equal(a[k][ia], b[k][first][ib], err_msg=k)
    rec = samples.load_records(out, task="grasp")
    assert len(rec) == len(ds)


def test_a_label_is_given_up_when_even_the_wilson_upper_rate_cannot_fill_it_in_budget():
    """Quotas against the hand-computed rule: 250 successes + 750 failures per cell, budget
    10 x 1000 episodes; with no success in n episodes the Wilson upper rate is z^2 / (n + z^2),
    so successes are given up once n + 250 (n + z^2) / z^2 > 10,000; failures go on to 750."""
    cfg = CollectConfig(engine="mjx", task="grasp", categories=("phone",), scenes=("edge",), successes=250, failures=750)
    q = Quotas(cfg, ("phone",))
    assert q.target == {"success": 250, "failure": 750} and q.budget == 10_000
    z2 = 1.96 ** 2
    n_star = next(n for n in range(1, 10_000) if n + 250 * (n + z2) / z2 > 10_000)
    assert n_star == 148  # 66.08 n > 9,750
    for n in (n_star - 1, n_star, 750):
        counts = q.empty()
        counts["tried"]["phone/edge"] = n
        counts["seen"]["phone/edge"]["failure"] = n
        counts["cells"]["phone/edge"]["failure"] = n
        assert q.given_up_labels(counts, "phone", "edge") == ([] if n < n_star else ["success"]), n
        assert q.remaining(counts, "phone", "edge") == (750 - n if n >= n_star else 1000 - n)
        assert q.done(counts) == (n == 750)
    assert q.short_cells(counts) == {"phone/edge": ["success"]}
    # A cell that produces both labels keeps going; a full one has nothing given up; nor an untried one.
    counts = q.empty()
    counts["tried"]["phone/edge"], counts["seen"]["phone/edge"] = 400, {"success": 40, "failure": 360}
    assert q.given_up_labels(counts, "phone", "edge") == []
    counts["cells"]["phone/edge"] = {"success": 250, "failure": 750}
    assert q.given_up_labels(counts, "phone", "edge") == [] and q.done(counts)
    assert q.given_up_labels(q.empty(), "phone", "edge") == []


def _cell(counts, name, tried, seen, have):
    counts["tried"][name], counts["seen"][name], counts["cells"][name] = tried, dict(seen), dict(have)


def test_what_given_up_cells_leave_missing_raises_the_cells_that_can_fill_it():
    """Water-filling against hand-computed levels. Two cells of a 500-success, 1500-failure
    grasp dataset (shares 250 / 750, budget 10 x 1000 episodes): a phone with no success in 200
    tries gives its successes up (200 >= 148, the test above), so the bowl's target rises to 500
    (0 + max(40, L) >= 500) and the totals still hold; the failures stay at 750 each."""
    cfg = CollectConfig(engine="mjx", task="grasp", categories=("phone", "bowl"), scenes=("edge",), successes=500, failures=1500)
    q = Quotas(cfg, ("phone", "bowl"))
    counts = q.empty()
    _cell(counts, "phone/edge", 200, {"success": 0, "failure": 200}, {"success": 0, "failure": 200})
    _cell(counts, "bowl/edge", 200, {"success": 40, "failure": 160}, {"success": 40, "failure": 160})
    plan = q.plan(counts)
    assert plan["level"] == {"success": 500, "failure": 750}
    assert plan["targets"] == {"phone/edge": {"success": 250, "failure": 750},
                               "bowl/edge": {"success": 500, "failure": 750}}
    assert q.short_cells(counts) == {"phone/edge": ["success"]}
    assert q.remaining(counts, "phone", "edge") == 750 - 200
    assert q.remaining(counts, "bowl", "edge") == (500 - 40) + (750 - 160)
    # A bowl at 2 % (20 of 1000; Wilson upper rate u) can fill its share (1000 + 230 / u <= 10,000)
    # but not the raised level (1000 + 480 / u > 10,000): it keeps its share, and is not short.
    assert 230 / 9000 < wilson(20, 1000)[1] < 480 / 9000
    _cell(counts, "bowl/edge", 1000, {"success": 20, "failure": 980}, {"success": 20, "failure": 750})
    plan = q.plan(counts)
    assert plan["targets"]["bowl/edge"] == {"success": 250, "failure": 750}
    assert q.short_cells(counts) == {"phone/edge": ["success"]}
    assert q.remaining(counts, "bowl", "edge") == 230 and not q.done(counts)


def test_the_level_is_the_smallest_that_makes_up_the_total():
    """Three cells, 900 successes and 3000 failures (shares 300 / 1000, budget 13,000
    episodes): the phone gives up with none, the bowl already holds 500 (surplus of an earlier
    level), the mug 100: max(500, L) + max(100, L) >= 900 first at L = 400, so the mug's target
    is 400 (1000 + 300 / 0.12 episodes: within budget) and the bowl, above it, needs nothing more."""
    cats = ("phone", "bowl", "mug")
    cfg = CollectConfig(engine="mjx", task="grasp", categories=cats, scenes=("edge",), successes=900, failures=3000)
    q = Quotas(cfg, cats)
    assert q.target == {"success": 300, "failure": 1000} and q.budget == 13_000
    counts = q.empty()
    full = 1000
    _cell(counts, "phone/edge", 1000, {"success": 0, "failure": 1000}, {"success": 0, "failure": full})
    _cell(counts, "bowl/edge", 1000, {"success": 500, "failure": 500}, {"success": 500, "failure": full})
    _cell(counts, "mug/edge", 1000, {"success": 100, "failure": 900}, {"success": 100, "failure": full})
    plan = q.plan(counts)
    assert plan["level"]["success"] == 400
    assert [plan["targets"][f"{c}/edge"]["success"] for c in cats] == [300, 400, 400]
    assert [q.remaining(counts, c, "edge") for c in cats] == [0, 0, 300]
    counts["cells"]["mug/edge"]["success"] = 400
    assert q.done(counts) and sum(c["success"] for c in counts["cells"].values()) == 900


def test_totals_the_cells_do_not_divide_are_stored_exactly():
    """4 successes and 5 failures over 3 cells (shares ceil(4/3) = ceil(5/3) = 2): the labels
    stop at 4 and 5 records (the shares alone stored 6 and 6), the cells one record apart at
    most; what comes after is surplus. Fed by hand-made episodes, every cell both labels."""
    import types
    cats = ("phone", "book", "mug")
    q = Quotas(CollectConfig(engine="mjx", task="grasp", categories=cats, scenes=("edge",), successes=4, failures=5), cats)
    assert q.target == {"success": 2, "failure": 2}
    groups = types.SimpleNamespace(category_of=list(cats), scenes=["edge"])
    counts = q.empty()
    for _ in range(3):  # each batch: every cell a success and a failure
        out = dict(object=np.repeat(np.arange(3), 2), scene=np.zeros(6, int), invalid=np.zeros(6, bool),
                   success=np.tile([True, False], 3))
        keep = accept(out, q, counts, groups)
        assert keep.sum() == 6 or q.done(counts)
    cells = [counts["cells"][f"{c}/edge"] for c in cats]
    assert sum(c["success"] for c in cells) == 4 and sum(c["failure"] for c in cells) == 5, cells
    assert all(c["success"] in (1, 2) and c["failure"] in (1, 2) for c in cells), cells
    assert q.done(counts) and counts["surplus"] == 18 - 9
    assert all(q.remaining(counts, c, "edge") == 0 for c in cats)


def test_a_total_the_cells_do_not_divide_leaves_no_cell_behind_in_the_last_batch():
    """5 failures over 4 cells (share 2) from hand-made episodes: a first batch with 2 of the
    phone, 2 of the book and 1 of the mug, then 2 of the can. First come, first served stored
    2 / 2 / 1 / 0 (the can left out); the cut targets are 2 / 1 / 1 / 1 (the spare record to the
    first cell), so the can gets its record and the book's second is surplus."""
    import types
    cats = ("phone", "book", "mug", "can")
    q = Quotas(CollectConfig(engine="mjx", task="pregrasp", categories=cats, scenes=("edge",), successes=0, failures=5), cats)
    assert q.target == {"record": 2}
    assert [q.plan(q.empty())["targets"][f"{c}/edge"]["record"] for c in cats] == [2, 1, 1, 1]
    groups = types.SimpleNamespace(category_of=list(cats), scenes=["edge"])
    counts = q.empty()
    for objects in ([0, 0, 1, 1, 2], [3, 3]):
        n = len(objects)
        accept(dict(object=np.array(objects), scene=np.zeros(n, int), invalid=np.zeros(n, bool),
                    success=np.zeros(n, bool)), q, counts, groups)
    assert [counts["cells"][f"{c}/edge"]["record"] for c in cats] == [2, 1, 1, 1]
    assert q.done(counts) and counts["surplus"] == 2


def test_a_run_makes_up_a_given_up_cell_from_the_others(grasp_run, tmp_path, monkeypatch):
    """The collector's loop with the labels fixed (the real episodes, success overridden: the
    phone never succeeds, the book on every second episode): the phone gives its success up and
    the book holds both of the dataset's successes, so the stored totals equal the flags."""
    import mjx_preafford.data.collect as C
    real = C.run_batch

    def labelled(group, cfg, key, scene_ids, ids):
        rec = real(group, cfg, key, scene_ids, ids)
        w = group.mix.first  # ids are the collection's, the group's objects are its own
        book = np.array([w.category_names[w.category_of[group.local[i]]] == "book" for i in ids])
        rec["success"] = book & (np.arange(len(ids)) % 2 == 0)
        rec["invalid"] = np.zeros(len(ids), bool)
        return rec

    monkeypatch.setattr(C, "run_batch", labelled)
    cfg = dataclasses.replace(TINY, out=tmp_path / "ds", cell_budget=3.0, max_batches=6)
    counts = collect(cfg)
    ds = open_dataset(cfg.out)
    summary = ds.manifest["summary"]
    assert summary["given_up"] == {"phone/edge": ["success"]}
    assert counts["cells"]["book/edge"] == {"success": 2, "failure": 2}
    assert counts["cells"]["phone/edge"] == {"success": 0, "failure": 2}
    assert summary["labels"] == {"success": 2, "failure": 4} == summary["totals"]
    assert summary["targets"] == {"success": 1, "failure": 2}  # the even share the book was raised above
    cat = ds["category"]
    assert ds["success"].sum() == 2 and (ds["success"] <= (cat == 1)).all()  # book = category 1


def test_a_batch_is_shared_by_the_episodes_each_cell_still_needs():
    """cell_weights against hand-computed numbers: an untried phone cell missing 100 + 100
    counts 2 episodes a record (200); a bowl with 9 successes and 89 failures in 98 tries is
    missing 91 successes at (98 + 2) / (9 + 1) = 10 episodes each (910), more than its 11
    failures need; a full cell needs none."""
    cfg = CollectConfig(engine="mjx", task="grasp", categories=("phone", "bowl", "mug"), scenes=("edge",), successes=300,
                        failures=300)
    q = Quotas(cfg, ("phone", "bowl", "mug"))
    counts = q.empty()
    _cell(counts, "bowl/edge", 98, {"success": 9, "failure": 89}, {"success": 9, "failure": 89})
    _cell(counts, "mug/edge", 300, {"success": 120, "failure": 170}, {"success": 100, "failure": 100})
    np.testing.assert_allclose(cell_weights(q, counts), np.array([200, 910, 0]) / 1110)


def test_a_batch_spreads_over_the_cells_of_every_scene(tmp_path):
    """Two scenes in one program: the first batch already holds records of both, each placed at
    its own scene's feature (edge: feature 0; wall: feature 1)."""
    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("phone",), instances=1, signature=1, scenes=("edge", "wall"),
                        batch=8, successes=4, failures=4, max_batches=3, progress=False, out=tmp_path / "mix")
    counts = collect(cfg)
    ds = open_dataset(cfg.out)
    scene = ds["scene"]
    assert set(scene[ds["batch"] == 0]) == {0, 1}
    np.testing.assert_array_equal(ds["feature"], scene)
    assert counts["cells"] == {"phone/edge": {"record": 4}, "phone/wall": {"record": 4}}


def test_cells_that_cannot_succeed_are_given_up_and_the_run_ends(grasp_run, tmp_path):
    """Uniform random grasps (no rim pinches: the paper's rule) of flat phones and books on the
    edge table (TINY) practically never succeed: with a budget of 1 x the quota both cells give
    up their success after the first batch, which filled their failures, so the run ends (not
    at --max-batches), the summary and manifest name them, and a rerun adds nothing."""
    out = tmp_path / "ds"
    cfg = dataclasses.replace(TINY, out=out, cell_budget=1.0, max_batches=5, grasp_pinch=0.0)
    counts = collect(cfg)
    ds = open_dataset(out)
    assert counts["episodes"] == 8 and ds.manifest["next_batch"] == 1
    assert ds.manifest["summary"]["given_up"] == {"phone/edge": ["success"], "book/edge": ["success"]}
    assert all(counts["cells"][c]["failure"] == 2 for c in ("book/edge", "phone/edge"))
    assert all(counts["cells"][c]["success"] == 0 for c in ("book/edge", "phone/edge"))
    assert sum(counts["tried"].values()) == 8 and sum(sum(v.values()) for v in counts["seen"].values()) == 8 - counts["invalid"]
    assert collect(cfg) == counts and len(open_dataset(out)) == len(ds)


def test_pregrasp_collection_finishes(tmp_path, monkeypatch):
    cfg = dataclasses.replace(TINY, task="pregrasp", out=tmp_path / "pg", successes=3, failures=3, max_batches=2)
    # Killed after the last batch's records were committed, before the manifest was marked
    # complete: the rerun finds the quotas full, simulates nothing and completes it.
    from mjx_preafford.data.dataset import DatasetWriter
    real_done = DatasetWriter.done

    def killed(self, summary):
        raise KeyboardInterrupt

    monkeypatch.setattr(DatasetWriter, "done", killed)
    with pytest.raises(KeyboardInterrupt):
        collect(cfg)
    assert not open_dataset(cfg.out).manifest["complete"]
    monkeypatch.setattr(DatasetWriter, "done", real_done)
    with backend_compiles() as compiled:
        counts = collect(cfg)
    assert not compiled, compiled
    ds = open_dataset(cfg.out)
    assert ds.manifest["complete"] and ds.manifest["summary"]["episodes"] == counts["episodes"]
    assert len(ds) == sum(c["record"] for c in counts["cells"].values()) > 0
    assert all(c["record"] <= 3 for c in counts["cells"].values())  # ceil(6 / 2 cells)
    push = ds["action"][:, 3:5]
    # Pushes into the surface are at most 0.30 m (actions.PUSH_LENGTH); toward the feature, as long
    # as the gap needs, up to what the push primitive executes.
    from mjx_preafford.sim.actions import PUSH_LENGTH
    from mjx_preafford.sim.config import PushConfig
    limit = np.where(ds["toward_feature"], PushConfig().max_push, PUSH_LENGTH[3])
    assert (np.linalg.norm(push, axis=1) <= limit + 1e-6).all()
    from mjx_preafford.data.collect import format_modes
    k = int(ds["toward_feature"].sum())
    assert format_modes(cfg.out, "pregrasp") == (f"pushes toward the feature: {k} of {len(ds)} records "
                                                 f"({100 * k / len(ds):.1f} %)")
    assert np.isfinite(ds["object_displacement"]).all()
    # The flat pre-grasp placement is at rest: settling drops it by the 0.5 mm placement clearance
    # and hardly turns it. Evaluation renders its first cloud from the placed pose on this ground.
    drop = ds["placed_pos"][:, 2] - ds["pos_before"][:, 2]
    assert np.abs(ds["placed_pos"][:, :2] - ds["pos_before"][:, :2]).max() < 2e-4
    assert (np.abs(drop - CLEARANCE) < 2e-4).all(), drop
    turn = 2 * np.degrees(np.arccos(np.clip(np.abs((ds["placed_quat"] * ds["quat_before"]).sum(1)), 0, 1)))
    assert turn.max() < 0.5, turn


def test_another_config_in_the_same_out_is_a_clear_error(grasp_run, monkeypatch):
    out, _ = grasp_run
    # Said before any object is built (ShapeNet models would first take minutes of coacd).
    monkeypatch.setattr("mjx_preafford.data.collect.load_objects", lambda *a: pytest.fail("objects were built"))
    with pytest.raises(PreAffordError, match="successes"):
        collect(dataclasses.replace(TINY, out=out, successes=5))


def test_a_dataset_of_other_physics_is_not_resumed(grasp_run, tmp_path, monkeypatch):
    """The same flags, but scene XMLs with another timestep: the stored physics key differs."""
    out, _ = grasp_run
    scenes = tmp_path / "scenes"
    shutil.copytree(scenes_dir(), scenes)
    common = scenes / "common.xml"
    assert 'timestep="0.004"' in common.read_text()
    common.write_text(common.read_text().replace('timestep="0.004"', 'timestep="0.003"'))
    monkeypatch.setenv("MJX_PREAFFORD_SCENES", str(scenes))
    with pytest.raises(PreAffordError, match="physics.scenes_xml_sha256"):
        collect(dataclasses.replace(TINY, out=out))


def test_a_dataset_of_other_object_geometry_is_neither_resumed_nor_trained_on(grasp_run, tmp_path):
    """Objects rebuilt under the same names but with another geometry (a changed generator, a
    ShapeNet model replaced in the user's folder): the stored fingerprints differ, so neither
    a resumed collection nor training (which re-renders clouds from the objects) uses the
    records; training reads the visual fields alone (its clouds; not the collision parts or
    mass). A table of names alone (datasets written before fingerprints) still loads."""
    from mjx_preafford.learning.samples import load_records
    out, _ = grasp_run
    ds = tmp_path / "ds"
    shutil.copytree(out, ds)
    manifest = json.loads((ds / "manifest.json").read_text())
    table = manifest["meta"]["objects"]
    assert [row["name"] for row in table] == ["phone_000", "phone_001", "book_000", "book_001"]
    assert load_records(ds).objects[0].fingerprint() == table[0]["fingerprint"]
    table[1]["fingerprint"]["extents"][0] *= 1.01  # phone_001 1 % longer then
    table[2]["fingerprint"]["mass"] *= 1.01  # book_000's collision parts or mass: the physics alone
    (ds / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(PreAffordError, match=r"holds records of other objects .*phone_001: extents \[0\.1.*"
                                             r"book_000: mass"):
        collect(dataclasses.replace(TINY, out=ds))
    assert json.loads((ds / "manifest.json").read_text()) == manifest  # the refused resume wrote no session
    with pytest.raises(PreAffordError, match="not the ones it was collected with: phone_001: extents [^;]*$"):
        load_records(ds)  # the clouds depend on the visual mesh alone
    table[1]["fingerprint"]["extents"][0] /= 1.01
    (ds / "manifest.json").write_text(json.dumps(manifest))
    assert len(load_records(ds)) == len(open_dataset(out))
    for row in table:
        del row["fingerprint"]
    (ds / "manifest.json").write_text(json.dumps(manifest))
    assert len(load_records(ds)) == len(open_dataset(out))


def test_the_physics_key_ignores_comments_and_layout_of_the_scene_xmls(tmp_path, monkeypatch):
    """A comment added and the indentation changed: the same physics, the same key; one
    attribute changed (a friction): another key."""
    from mjx_preafford.sim.scene import physics_key
    key = physics_key()
    scenes = tmp_path / "scenes"
    shutil.copytree(scenes_dir(), scenes)
    monkeypatch.setenv("MJX_PREAFFORD_SCENES", str(scenes))
    edge = scenes / "edge.xml"
    text = edge.read_text()
    edge.write_text("<!-- a note -->\n" + text.replace("\n  <", "\n\t\t<").replace("/>", "  />"))
    assert edge.read_text() != text and physics_key() == key
    common = scenes / "common.xml"
    assert 'friction="0.5 0.005' in common.read_text()
    common.write_text(common.read_text().replace('friction="0.5 0.005', 'friction="0.6 0.005', 1))
    assert physics_key()["scenes_xml_sha256"] != key["scenes_xml_sha256"]


def test_signature_zero_pads_objects_to_the_smallest_signature_that_fits_them_all():
    from mjx_preafford.data.world import build_worlds, load_objects
    for cats, boxes in ((("phone",), 1), (("phone", "laptop"), 4)):  # laptops have 2 parts
        cfg = CollectConfig(engine="mjx", task="pregrasp", categories=cats, instances=1, scenes=("edge",))
        assert cfg.signature == 0
        world = build_worlds(cfg, load_objects(cfg, cats), cats)["edge"]
        assert len(world.sim.index.object_geoms) == boxes
    cfg = CollectConfig(engine="mjx", task="pregrasp", categories=("laptop",), instances=1, scenes=("edge",), signature=1)
    with pytest.raises(PreAffordError, match="laptop_000 has 2 parts, more than --signature 1"):
        build_worlds(cfg, load_objects(cfg, ("laptop",)), ("laptop",))


@pytest.mark.parametrize("flags, message", [
    (["--categories", "spoon"], "unknown object category 'spoon'"),
    (["--scenes", "ramp"], "unknown scene 'ramp'"),
    (["--scenes", "edge", "slot", "edge"], "--scenes names 'edge' twice: edge slot edge"),
    (["--categories", "mug", "plate", "mug", "mug"], "--categories names 'mug' 3 times"),
    (["--shapenet-root", "/nonexistent/shapenet"], "does not exist"),
    (["--signature", "3"], "--signature must be 0 \\(automatic\\) or one of"),
    (["--max-contacts", "-1"], "--max-contacts must be >= 0"),
    (["--seed", "-1"], "--seed must lie in 0 .. 4294967295, got -1"),
    (["--seed", str(2**32 + 5)], "--seed must lie in 0 .. 4294967295, got 4294967301"),  # not seed 5's data
    (["--max-batches", "-1"], "--max-batches must be >= 0, got -1"),
    (["--grasp-pinch", "1.5"], "--grasp-pinch must lie in \\[0, 1\\], got 1.5"),
    (["--num-processes", "2"], "--num-processes 2 needs --coordinator host:port"),
    (["--coordinator", "node0"], "--coordinator 'node0': expected host:port or auto"),
    (["--coordinator", "node0:1234", "--num-processes", "2", "--process-id", "2"], "--process-id 2 must lie in"),
])
def test_bad_flags_are_clear_errors(tmp_path, flags, message):
    with pytest.raises(PreAffordError, match=message):
        collect(parse(["--out", str(tmp_path / "x"), "--no-progress"] + flags))


def test_a_batch_the_devices_do_not_divide_is_named_as_asked(tmp_path, monkeypatch):
    """--batch 0 resolves to the CPU's 16 episodes, which 3 devices do not divide: the error says
    that the automatic batch is meant (the user never typed 16); an explicit batch is named as is."""
    import mjx_preafford.data.collect as collect_module
    monkeypatch.setattr(collect_module.jax, "device_count", lambda: 3)
    with pytest.raises(PreAffordError, match=r"^--batch 0 \(automatic\) = 16 is not divisible by the 3 local "
                                             r"devices; use --batch with a multiple of 3$"):
        collect(dataclasses.replace(TINY, out=tmp_path / "a", batch=0))
    with pytest.raises(PreAffordError, match=r"^--batch 8 is not divisible by the 3 local devices"):
        collect(dataclasses.replace(TINY, out=tmp_path / "b", batch=8))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_unwritable_out_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(PreAffordError, match=str(blocker)):
        collect(dataclasses.replace(TINY, out=blocker / "ds"))


def test_an_out_that_cannot_be_looked_at_and_file_errors_end_in_one_line(tmp_path):
    """`--out` with a name the file system refuses (ENAMETOOLONG, which pathlib raises as EACCES
    for a folder one may not enter) ends in `error: ...` naming it, before any object is built;
    cli.run turns any OSError about a named file into such a line, and leaves others alone."""
    from mjx_preafford.core import cli
    from mjx_preafford.data.collect import main
    bad = tmp_path / ("x" * 300) / "ds"
    with pytest.raises(SystemExit, match="error: cannot look at .*xxxx.*: File name too long"):
        main(["--preset", "smoke", "--out", str(bad), "--no-progress"])
    with pytest.raises(SystemExit, match=f"error: {tmp_path / 'no' / 'f'}: No such file or directory"):
        cli.run(lambda: open(tmp_path / "no" / "f"))
    with pytest.raises(OSError, match="no file named"):
        cli.run(lambda: (_ for _ in ()).throw(OSError("no file named")))


def _config_json(out) -> str:
    cfg = {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in dataclasses.asdict(TINY).items()}
    cfg["out"] = str(out)
    return json.dumps({k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()})


def _assert_same_records(out_a, out_b):
    a, b = _columns(out_a), _columns(out_b)
    np.testing.assert_array_equal(a["fell"], b["fell"])
    stay = ~a["fell"]
    for k in a:
        # The same records: identical episodes, ids and labels, the same inputs up to float32
        # rounding (XLA sums in another order once the batch is split over devices). States after
        # gripper contact amplify that rounding (contact dynamics are chaotic: MJX and MuJoCo C
        # differ by ~1 mm, cm at worst), so they are compared to 2 cm / 0.02 rad, and where a
        # fallen object lands on the floor not at all.
        if a[k].dtype.kind == "f":
            after = k in ("pos_after", "quat_after", "rotation", "lift", "drift")
            rows = stay if after else slice(None)
            np.testing.assert_allclose(a[k][rows], b[k][rows], atol=0.02 if after else 1e-4, err_msg=k)
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


TWO_HOSTS = """
import dataclasses, json, sys
from mjx_preafford.data.collect import collect
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError
cfg = CollectConfig(**json.loads(sys.argv[1]))
cfg = dataclasses.replace(cfg, coordinator=sys.argv[2], num_processes=2, process_id=int(sys.argv[3]))
try:
    collect(dataclasses.replace(cfg, batch=6))
except PreAffordError as exc:
    print("ERROR:", exc)
counts = collect(cfg)
import jax
assert jax.process_count() == 2 and jax.device_count() == 4 and jax.local_device_count() == 2, jax.devices()
print("COUNTS", json.dumps(counts, sort_keys=True))
# Clouds of a batch that both processes hold: each renders its own half (the spy counts the
# episodes it renders), and every process gets the whole batch's clouds.
import jax
import numpy as np
from mjx_preafford.data import world as world_module
from mjx_preafford.perception.camera import Camera
from mjx_preafford.data.groups import Groups
from mjx_preafford.data.world import load_objects
rendered, render_clouds = [], world_module.render_clouds
def spy(*args, **kwargs):
    rendered.append(args[2].shape[0])  # (object bank, scene bank, ids (B,), ...)
    return render_clouds(*args, **kwargs)
world_module.render_clouds = spy
x = np.load(sys.argv[4])
group = Groups(cfg, load_objects(cfg, cfg.category_list()), cfg.category_list()).groups[0]
cloud = group.mix.clouds(jax.random.key(7), x["scene"], group.local[x["object"]], x["pos_before"], x["quat_before"],
                         Camera(x["camera_rotation"], x["camera_position"]), 32, 16)
assert rendered == [len(x["object"]) // 2] and cloud.shape == (len(x["object"]), 32, 4), (rendered, cloud.shape)
np.save(f"{sys.argv[5]}{jax.process_index()}.npy", cloud)
# A write that fails on process 0 (a full disk) stops both processes with its error, at once.
import pathlib, time
from mjx_preafford.data.dataset import DatasetWriter
def disk_full(self, *args, **kwargs):
    raise OSError(28, "No space left on device")
DatasetWriter._sync_rows = disk_full  # inside append, after the rows are written
start = time.perf_counter()
try:
    collect(dataclasses.replace(cfg, out=pathlib.Path(str(cfg.out) + "-full")))
except Exception as exc:
    print("WRITE FAILED", type(exc).__name__, exc, f"after {time.perf_counter() - start:.0f} s")
"""


def test_two_process_run_through_jax_distributed_equals_one_device(grasp_run, tmp_path):
    """Two processes of 2 fake CPU devices each, joined by jax.distributed (gloo collectives):
    each process shards its half of every batch over its 2 devices, process 0 writes, and the
    dataset equals the one-device run's; both processes end with the same counts. A batch the
    4 devices do not divide is a clear error on both. Clouds (--clouds): each process renders
    its half of a batch, and both get the clouds that one device renders for the whole batch.
    A write failing on process 0 stops the other process with process 0's error."""
    import socket

    import jax

    from mjx_preafford.perception.camera import Camera
    from mjx_preafford.data.groups import Groups
    from mjx_preafford.data.world import load_objects

    out_one, _ = grasp_run
    out = tmp_path / "hosts"
    # Four of the one-device run's records (poses, cameras) of the first program group, to render.
    cats = TINY.category_list()
    group = Groups(TINY, load_objects(TINY, cats), cats).groups[0]
    ds = _columns(out_one)
    rows = np.resize(np.flatnonzero(group.local[ds["object"]] >= 0), 4)
    inputs = {k: ds[k][rows] for k in ("object", "scene", "pos_before", "quat_before", "camera_rotation",
                                         "camera_position")}
    np.savez(tmp_path / "inputs.npz", **inputs)
    reference = group.mix.clouds(jax.random.key(7), inputs["scene"], group.local[inputs["object"]],
                                 inputs["pos_before"], inputs["quat_before"],
                                 Camera(inputs["camera_rotation"], inputs["camera_position"]), 32, 16)
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    procs = [subprocess.Popen([sys.executable, "-c", TWO_HOSTS, _config_json(out), f"localhost:{port}", str(i),
                               str(tmp_path / "inputs.npz"), str(tmp_path / "clouds")],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in (0, 1)]
    results = []
    try:
        for p in procs:
            stdout, stderr = p.communicate(timeout=900)
            results.append((p.returncode, stdout, stderr))
    finally:
        for p in procs:
            p.kill()
    for rc, stdout, stderr in results:
        assert rc == 0, stderr[-3000:]
    for r in results:
        assert "ERROR: --batch 6 is not divisible by the 4 devices of 2 processes" in r[1]
    failed = [next(line for line in r[1].splitlines() if line.startswith("WRITE FAILED")) for r in results]
    why = f"cannot write records to {out}-full/records.zarr: [Errno 28] No space left on device"
    assert failed[0].startswith(f"WRITE FAILED DatasetError {why}"), failed[0]
    assert failed[1].startswith(f"WRITE FAILED PreAffordError process 0 could not write batch 0 to {out}-full: "
                                + why), failed[1]
    # ...at once (a peer left waiting would sit at the next barrier for half an hour).
    assert float(failed[1].split(" after ")[1].split()[0]) < 120, failed[1]
    assert len(open_dataset(f"{out}-full")) == 0  # the torn rows were dropped: it reopens, empty
    counts = [next(line for line in r[1].splitlines() if line.startswith("COUNTS")) for r in results]
    assert counts[0] == counts[1]
    assert "episodes" in counts[0]
    _assert_same_records(out_one, out)
    # The same points (float16 rounding), up to order: a half batch vectorises differently, and
    # near-tied scene points may then come out in another order (measured: 5 of 512 values).
    ref = reference.astype(np.float32)
    for i in (0, 1):
        got = np.load(tmp_path / f"clouds{i}.npy").astype(np.float32)
        assert got.shape == ref.shape
        for a, b in zip(got, ref):
            gap = np.linalg.norm(a[:, None] - b[None], axis=-1)  # (N, N), the flag a 4th coordinate
            assert gap.min(axis=0).max() < 1e-3 and gap.min(axis=1).max() < 1e-3


def test_clouds_are_stored_on_request(tmp_path):
    """--clouds adds each record's cloud: object points first, on the record's own object."""
    cfg = dataclasses.replace(TINY, out=tmp_path / "c", clouds=True, cloud_points=64, camera_resolution=48,
                              max_batches=1)
    collect(cfg)
    ds = open_dataset(cfg.out)
    assert "cloud" not in _columns_of(TINY)
    cloud = ds["cloud"].astype(np.float32)
    assert cloud.shape == (len(ds), 64, 4) and len(ds) > 0
    flag = cloud[..., 3]
    assert set(np.unique(flag)) <= {0.0, 1.0}
    assert (flag.sum(axis=1) > 0).all()  # every stored cloud sees its object
    # Object points first, and they lie within the object's size of the crop centre.
    for row in cloud:
        n = int(row[:, 3].sum())
        assert (row[:n, 3] == 1).all()
        assert np.linalg.norm(row[:n, :3], axis=1).max() < 0.3


def _columns_of(cfg):
    from mjx_preafford.data.collect import columns
    return columns(cfg)


def test_importing_the_package_does_not_start_jax():
    """jax.distributed must be initialised before the XLA backend starts, so no module may
    create a jax array at import time."""
    code = ("import importlib, pkgutil, mjx_preafford\n"
            "from jax._src import xla_bridge\n"
            "for m in pkgutil.walk_packages(mjx_preafford.__path__, 'mjx_preafford.'):\n"
            "    if not m.name.endswith('__main__'):  # that one runs the CLI\n"
            "        importlib.import_module(m.name)\n"
            "        assert not xla_bridge._backends, m.name\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_each_signature_group_compiles_once_and_simulates_whole_batches_of_its_objects(tmp_path, monkeypatch):
    """With --signature 0 phones and books (1 box) and caps (7 parts: 8 boxes) get a program pair
    per group (groups.py). collect builds every group's sampler and simulator ahead of its first
    batch (Groups.precompile) on inputs placed as the batches place theirs, so no batch compiles
    one again (a mismatch in placement or dtype would compile it a second time); every batch is
    one group's; the records' object ids are the manifest's, of the right category. The 1-box
    group is TINY's world, whose programs grasp_run may have left in this process or the run's
    persistent cache: it then compiles nothing, the cap group once."""
    from mjx_preafford.data.groups import Groups
    from mjx_preafford.data.world import load_objects

    cats = ("phone", "book", "cap")
    # 3 cells: 1 success and 2 failures each (with TINY's 2 and 4 the 1-box cells alone could fill them).
    cfg = dataclasses.replace(TINY, categories=cats, signature=0, instances=2, max_batches=4, successes=3,
                              failures=6, out=tmp_path / "ds")
    groups = Groups(cfg, load_objects(cfg, cfg.categories), cfg.categories)
    assert [g.boxes for g in groups.groups] == [1, 8]
    assert [groups.category_of[g.ids].tolist() for g in groups.groups] == [["phone", "phone", "book", "book"],
                                                                           ["cap", "cap"]]
    # Groups.choose by hand: the group whose cells still need the most; a tie goes to fewer boxes.
    cells = [("phone", "edge"), ("book", "edge"), ("cap", "edge")]
    g, p = groups.choose(np.array([0.1, 0.2, 0.7]), cells)
    assert g == 1 and p.tolist() == [0.0, 0.0, 1.0]
    assert groups.choose(np.array([0.25, 0.25, 0.5]), cells)[0] == 0
    precompile = Groups.precompile
    with backend_compiles() as names:
        def marked(self, *args, **kwargs):
            out = precompile(self, *args, **kwargs)
            names.append("<precompiled>")
            return out

        monkeypatch.setattr(Groups, "precompile", marked)
        collect(cfg)
    cut = names.index("<precompiled>")
    for program in ("_sample_mixed", "_grasp_batch"):
        assert 1 <= sum(program in n for n in names[:cut]) <= 2, names  # the cap group's at least
        assert not any(program in n for n in names[cut:]), names  # no batch compiled one again
    ds = open_dataset(cfg.out)
    objects = ds.manifest["meta"]["objects"]
    assert ds.manifest["meta"]["program_groups"] == [g.ids.tolist() for g in groups.groups]
    cat = np.array(cfg.categories)[ds["category"]]
    assert [objects[i]["category"] for i in ds["object"]] == cat.tolist()
    group_of = {"phone": 0, "book": 0, "cap": 1}
    per_batch = {b: {group_of[c] for c in cat[ds["batch"] == b]} for b in np.unique(ds["batch"])}
    assert all(len(g) == 1 for g in per_batch.values()), per_batch  # each batch one group's
    assert set().union(*per_batch.values()) == {0, 1}  # both groups got batches


def test_one_program_pads_every_object_to_the_largest_signature():
    from mjx_preafford.data.groups import Groups
    from mjx_preafford.data.world import load_objects

    for cfg in (dataclasses.replace(TINY, categories=("phone", "cap"), signature=0, split_signatures=False),
                dataclasses.replace(TINY, categories=("phone", "cap"), signature=8)):
        groups = Groups(cfg, load_objects(cfg, cfg.categories), cfg.categories)
        assert [g.boxes for g in groups.groups] == [8]


def test_a_cell_that_gave_up_a_label_others_made_up_is_not_called_given_up():
    """The summary's wording against hand-made counts: 3 failures over two cells (share 2); the
    phone saw 1 failure in 100 tries, so it gives its failures up (the Wilson upper rate
    cannot bring the second within the 30-episode budget); the book holds 2. With the total
    reached the phone holds its final target: the others made it up. With the book at 1 the
    total is short: then the phone's failures are given up."""
    from mjx_preafford.data.collect import format_summary
    cfg = CollectConfig(engine="mjx", task="grasp", categories=("phone", "book"), scenes=("edge",), successes=2,
                        failures=3, cell_budget=10.0)
    q = Quotas(cfg, ("phone", "book"))
    counts = q.empty()
    _cell(counts, "phone/edge", 100, {"success": 1, "failure": 1}, {"success": 1, "failure": 1})
    _cell(counts, "book/edge", 4, {"success": 1, "failure": 3}, {"success": 1, "failure": 2})
    text = format_summary(counts, q, 13, 20)
    phone = next(line for line in text.splitlines() if line.startswith("phone/edge"))
    assert phone.endswith("failure short of the share 2: others made up the total"), phone
    assert "given up" not in phone
    _cell(counts, "book/edge", 4, {"success": 1, "failure": 1}, {"success": 1, "failure": 1})
    phone = next(line for line in format_summary(counts, q, 13, 20).splitlines() if line.startswith("phone/edge"))
    assert phone.endswith("failure short of the share 2: given up"), phone


def test_a_batch_that_cannot_fit_is_refused_before_any_program_compiles(tmp_path, monkeypatch):
    """The estimate of memory.collection_bytes against 1 GiB (the host's, monkeypatched): a
    batch past it is a one-line error naming the batch that fits, before the dataset folder is
    made and before the sampler or the simulator compiles."""
    from mjx_preafford.data import memory
    monkeypatch.setattr(memory, "available", lambda device=None: (1 << 30, "the host has"))
    monkeypatch.setattr(memory, "host_ram", lambda: 1 << 30)
    out = tmp_path / "ds"
    with backend_compiles() as compiled:
        with pytest.raises(PreAffordError, match=r"^--batch 100,000 needs about \d+\.\d GiB \([\d,]+ KiB per episode, "
                                                 r"estimated from the model sizes\) but the host has 1\.0 GiB free: "
                                                 r"use --batch ([\d,]+) or less$") as err:
            collect(dataclasses.replace(TINY, batch=100_000, out=out))
    assert not out.exists()
    assert not any("_sample" in n or "_batch" in n for n in compiled), compiled
    fits = int(str(err.value).rsplit("--batch ", 1)[1].split()[0].replace(",", ""))
    kib = float(str(err.value).split("(")[1].split()[0].replace(",", ""))  # rounded to a KiB
    assert fits * (kib - 0.5) * 1024 <= 1 << 30 < (fits + 1) * (kib + 0.5) * 1024


@pytest.mark.slow
def test_the_memory_estimate_puts_jitted_engines_on_the_device_and_c_on_the_host():
    """memory.collection_bytes by engine, hand-checked against its parts: mjx and warp run a
    jitted rollout on the device (the larger of sampler and simulator, nothing on the host); c
    keeps only the sampler on the device and its trajectories in the host's RAM."""
    import types
    from mjx_preafford.data import memory
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    sim = lambda engine: types.SimpleNamespace(engine=engine, settle_steps=10, grasp_steps=20, push_steps=30,
                                               index=types.SimpleNamespace(object_geoms=np.arange(4)), c_models=[m])
    for engine in ("mjx", "warp"):
        out = memory.collection_bytes(sim(engine), "grasp", 0, 0)
        assert out["simulator"] == memory.mjx_bytes(4) and out["host"] == 0.0
        assert out["device"] == max(memory.sampler_bytes("grasp", 4), memory.mjx_bytes(4))
    out = memory.collection_bytes(sim("c"), "grasp", 0, 0)
    assert out["host"] == out["simulator"] == memory.c_bytes(m, 30)
    assert out["device"] == memory.sampler_bytes("grasp", 4)


def test_the_memory_estimate_tracks_what_xla_allocates():
    """memory.collection_bytes against XLA's own accounting (temp + output bytes per episode at
    batch 8) of TINY's pre-grasp sampler (1 box: one of the two points of its fit, so a sampler
    that grows is caught) and MJX push rollout (not fitted: the fit is of grasp rollouts).
    test_pregrasp_collection_finishes compiled them, so the persistent cache serves them. The
    estimate must lie within a factor of 2 either way of each."""
    from mjx_preafford.data import memory
    from mjx_preafford.data.groups import Groups
    from mjx_preafford.data.world import load_objects
    cfg = dataclasses.replace(TINY, task="pregrasp")
    mix = Groups(cfg, load_objects(cfg, cfg.categories), cfg.categories).groups[0].mix
    estimate = memory.collection_bytes(mix.first.sim.shared, "pregrasp", 0, 0)
    for program, compile_program in mix.compile_jobs(8).items():
        stats = compile_program().memory_analysis()
        measured = (stats.temp_size_in_bytes + stats.output_size_in_bytes) / 8
        assert 0.5 < estimate[program] / measured < 2.0, (program, estimate[program], measured)


def test_a_stopped_run_says_what_it_holds_and_a_rerun_that_it_resumes(grasp_run, tmp_path, capsys):
    """TINY's programs (grasp_run compiled them). The folder first holds an empty dataset of
    another config, which the run replaces (a one-line note); 20 successes cannot come from one
    batch of 8, so the run stops at --max-batches 1 with a summary in the manifest (complete
    false); the rerun says from how many records it resumes."""
    from mjx_preafford.data.dataset import Column, DatasetWriter
    out = tmp_path / "ds"
    DatasetWriter(out, {"another": "config"}, {"x": Column("int8")}, seed=0).close()
    cfg = dataclasses.replace(TINY, out=out, successes=20, max_batches=1)
    collect(cfg)
    err = capsys.readouterr().err
    assert f"note: {out} held a dataset of another config without a committed record (0 batch(es) run); replaced " \
           "by this one" in err
    assert "compiling the sampler and MJX simulator of 1 object group(s) for batches of 8" in err
    ds = open_dataset(out)
    summary = ds.manifest["summary"]
    assert not ds.manifest["complete"] and summary["stored"] == len(ds) > 0
    assert summary["stopped"].startswith("at --max-batches 1 before every cell was full")
    collect(dataclasses.replace(cfg, max_batches=2))
    captured = capsys.readouterr()
    assert f"{out}: {len(ds):,} of 24 records already committed in 1 batch(es); resuming at batch 1" in captured.err
    assert "stopped at --max-batches 2" in captured.out
    assert open_dataset(out).manifest["summary"]["stopped"].startswith("at --max-batches 2")
