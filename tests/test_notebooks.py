"""Every notebook in notebooks/ executed by nbclient as Jupyter runs it: a fresh kernel whose
working folder is notebooks/, this checkout's package first on its path. Each must open with
a markdown cell saying what it shows, run top to bottom on a CPU without an error and show its
figures inline. A file of its own, so that `-n 2 --dist loadgroup` runs it beside the longest
unit of the suite (conftest). The kernels read the run's compilation cache (conftest), so they
load any program an earlier test of the same shapes compiled."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
PLOTLY = "application/vnd.plotly.v1+json"


def execute(path: pathlib.Path, monkeypatch):
    """The notebook at `path`, executed (nbformat NotebookNode with outputs)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    if os.environ.get("MJX_PREAFFORD_TEST_XLA_DIR"):
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", os.environ["MJX_PREAFFORD_TEST_XLA_DIR"])
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=540, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    return nb


def outputs(nb) -> list:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]


def test_the_notebooks_are_found():  # else the test below would be parametrized over nothing
    assert "affordance_maps.ipynb" in [p.name for p in NOTEBOOKS]


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_a_notebook_runs_top_to_bottom(path, monkeypatch):
    pytest.importorskip("plotly")
    nb = execute(path, monkeypatch)
    assert nb.cells[0].cell_type == "markdown" and "**What this shows.**" in nb.cells[0].source
    out = outputs(nb)
    assert not [o for o in out if o.output_type == "error"]
    assert any(PLOTLY in o.get("data", {}) or "image/png" in o.get("data", {}) for o in out)
    if path.name == "affordance_maps.ipynb":
        assert sum(PLOTLY in o.get("data", {}) for o in out) == 4  # the cloud, both maps, the proposals...
        text = "".join(o.get("text", "") for o in out if o.output_type == "stream")
        assert f"repository root: {ROOT}" in text  # found from notebooks/, where the kernel ran
        drawn = [line for line in text.splitlines() if line.startswith("proposal lengths")]
        assert drawn and float(drawn[0].rsplit("..", 1)[1].split()[0]) <= 0.35  # ...drawn as executed
        for method in ("no_pregrasp", "preafford"):
            assert f"{method:12s} success [" in text
