"""Notebook helpers (explore.py) at CPU size (tests/test_notebooks.py runs the notebooks themselves).
Shares its world (phones, 2 instances, 1 box, edge, pre-grasp placement) with test_evaluate."""

import pathlib

import numpy as np
import pytest

from mjx_preafford.policy import explore

NOTEBOOK = pathlib.Path(__file__).parents[1] / "notebooks" / "affordance_maps.ipynb"


@pytest.fixture(scope="module")
def view():
    return explore.scene_view("edge", "phone", instances=2, resolution=96, points=1024, signature=1)


def test_maps_on_one_view(view):
    obj = view.points[:, 3] > 0.5
    assert obj.sum() > 10 and view.points.shape == (1024, 4)  # a phone 2-3.6 m away covers few 96 px pixels
    assert abs(view.rotation[2] @ [0, 0, 1] - 1) < 1e-5  # gravity-aligned cloud frame
    cfg = explore.policy.PolicyConfig(top_points=4, proposals=4)  # the notebook's SMALL sizes: programs shared
    m = explore.maps(view, explore.networks(), cfg=cfg)
    for name in ("grasp_affordance", "push_affordance"):
        a = m[name]
        assert np.isnan(a[~obj]).all() and ((a[obj] >= 0) & (a[obj] <= 1)).all(), name
    assert obj[m["grasp_idx"]] and obj[m["push_idx"]] and 0 <= m["grasp_score"] <= 1
    # The chosen push is the best-scored proposal at the top-affordance rows.
    k, j = np.unravel_index(np.argmax(m["push_scores"]), m["push_scores"].shape)
    assert m["push_rows"][k] == m["push_idx"]
    np.testing.assert_allclose(m["push_action"], m["push_proposals"][k, j])
    top = np.argsort(-np.nan_to_num(m["push_affordance"], nan=-1.0), kind="stable")[:4]
    assert set(m["push_rows"].tolist()) == set(top.tolist())


def test_later_maps_compile_nothing_and_match_grasp_score(view, tmp_path):
    """One program serves other seeds and checkpoint-loaded networks (restored parameters are
    committed to a device, fresh ones not), and it computes what policy.grasp_score computes
    in a program of its own with the same key stream."""
    import jax

    from mjx_preafford.learning import checkpoint
    from tests.compiles import backend_compiles

    cfg = explore.policy.PolicyConfig(top_points=4, proposals=4)
    nets = explore.networks()
    explore.maps(view, nets, cfg=cfg)
    loaded = []
    for name, (net, params) in zip("gp", nets):
        checkpoint.save_module(tmp_path / name, params, net, step=0, meta={})
        loaded.append(checkpoint.load_module(tmp_path / name)[:2])
    with backend_compiles() as compiled:
        m = explore.maps(view, tuple(loaded), cfg=cfg, seed=3)
    assert "jit(_maps)" not in compiled, compiled
    (net_g, params_g), _ = nets
    pts = jax.numpy.asarray(view.points)[None]
    k_g, _ = jax.random.split(jax.random.key(3))
    score, grasp = jax.jit(explore.policy.grasp_score, static_argnums=(0, 4))(net_g, params_g, pts, k_g, cfg)
    np.testing.assert_allclose(m["grasp_score"], float(score[0]), rtol=1e-5)
    assert m["grasp_idx"] == int(grasp.idx[0])
    np.testing.assert_allclose(m["grasp_action"], np.asarray(grasp.action[0]), rtol=1e-4, atol=1e-5)


def test_an_instance_beyond_the_loaded_ones_is_a_clear_error():
    from mjx_preafford.core.errors import PreAffordError
    with pytest.raises(PreAffordError, match=r"instance 2 must lie in 0 .. instances - 1 \(instances=2\)"):
        explore.scene_view("edge", "phone", instance=2, instances=2, signature=1)


def test_cloud_figure(view):
    pytest.importorskip("plotly")
    values = np.where(view.points[:, 3] > 0.5, 0.5, np.nan)
    fig = explore.cloud_figure(view.points, values, "t")
    assert [t.name for t in fig.data] == ["environment", "object"]
    assert len(fig.data[1].x) == int((view.points[:, 3] > 0.5).sum())
    explore.add_pushes(fig, view.points, np.array([0, 1]), np.zeros((2, 3, 2)), np.ones((2, 3)))
    assert len(fig.data) == 2 + 6


def test_pushes_are_drawn_at_the_length_the_simulator_executes(view):
    """A 1 m proposal is drawn 0.35 m long (PushConfig.max_push), direction kept; a 0.1 m one as
    it is; the legend lies clear of the colour bar (bottom left, horizontal; the bar is at the
    right)."""
    pytest.importorskip("plotly")
    np.testing.assert_allclose(explore.executed_push(np.array([[0.6, 0.8], [0.06, -0.08]])),
                               [[0.21, 0.28], [0.06, -0.08]], atol=1e-12)
    fig = explore.cloud_figure(view.points, np.zeros(len(view.points)), "t")
    explore.add_pushes(fig, view.points, np.array([0]), np.array([[[0.6, 0.8], [0.0, 0.1]]]))
    p = view.points[0, :3]
    lines = fig.data[2:]
    np.testing.assert_allclose([lines[0].x[1] - p[0], lines[0].y[1] - p[1]], [0.21, 0.28], atol=1e-6)
    np.testing.assert_allclose([lines[1].x[1] - p[0], lines[1].y[1] - p[1]], [0.0, 0.1], atol=1e-6)
    legend = fig.layout.legend
    assert legend.orientation == "h" and legend.x == 0 and legend.y == 0 and legend.yanchor == "bottom"
