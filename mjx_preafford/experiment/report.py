"""`python -m mjx_preafford.report --run runs/cpu --out results/cpu`: a pipeline run's results,
ready to commit: the evaluation's tables.md and results.json, learning curves (PNG) of both
modules, the relay's push targets over every push round (relay.png), affordance maps (PNG) of
both modules on evaluation-like scenes, and run.md with the command, commit, machine and wall
time of every stage (from the run's pipeline_runs.jsonl) and the push rounds (push_rounds.json:
how many ran, their records and successes, whether the push module's target was reached).

Needs matplotlib (`pip install -e ".[report]"`). Reads only what the pipeline wrote; the maps
render fresh clouds of held-out instances (--first-instance, the evaluation's default 10).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import shutil

import numpy as np

from mjx_preafford.core import cli
from mjx_preafford.core.errors import PreAffordError


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """Collect a pipeline run's results into one folder."""

    run: pathlib.Path = pathlib.Path("runs/cpu")
    """The pipeline's --out."""
    out: pathlib.Path = pathlib.Path("results/cpu")
    """Folder to write (tables.md, results.json, curves.png, relay.png, maps_*.png, run.md)."""
    scenes: tuple[str, ...] = ("edge", "slot")
    """Scenes of the affordance maps."""
    categories: tuple[str, ...] = ("phone", "book")
    """Categories of the affordance maps (one map per scene and category)."""
    first_instance: int = 10
    """Procedural instance of the maps' objects (10: past the collector's default instances)."""
    seed: int = 0
    """Seed of the maps' placement, camera and proposals."""


def curves(run: pathlib.Path, path: pathlib.Path) -> None:
    """Training loss (smoothed) and validation loss and critic metric of both modules -> PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for row, (name, metric, label) in enumerate((("grasp_model", "accuracy", "critic accuracy (C2 > 0.5 vs success)"),
                                                 ("push_model", "l1", "critic L1 to the relay target (C1)"))):
        lines = [json.loads(x) for x in (run / name / "metrics.jsonl").read_text().splitlines() if x.strip()]
        train = [x for x in lines if x.get("split") == "train" and x.get("loss") is not None]
        val = [x for x in lines if x.get("split") == "val"]
        ax = axes[row, 0]
        if train:
            steps, loss = np.array([x["step"] for x in train]), np.array([x["loss"] for x in train])
            k = max(1, len(loss) // 50)
            smooth = np.convolve(loss, np.ones(k) / k, mode="valid")
            ax.plot(steps, loss, color="0.8", lw=0.5, label="train (logged)")
            ax.plot(steps[k - 1:], smooth, color="C0", label=f"train (mean of {k})")
        if val:
            ax.plot([x["step"] for x in val], [x["loss"] for x in val], "o-", color="C1", label="validation (held-out objects)")
            for term, c in (("critic", "C2"), ("affordance", "C3")):
                ax.plot([x["step"] for x in val], [x.get(term) for x in val], "--", color=c, label=f"val {term} term")
            axes[row, 1].plot([x["step"] for x in val], [x.get(metric) for x in val], "o-", color="C1")
        ax.set_title(f"{name}: loss"), ax.set_xlabel("step"), ax.set_yscale("log"), ax.legend(fontsize=7)
        axes[row, 1].set_title(f"{name}: {label}"), axes[row, 1].set_xlabel("step")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def affordance_map(view, out: dict, path: pathlib.Path, title: str) -> None:
    """Top-down (world x, y) scatter of one cloud: environment points grey, object points
    coloured by the push module's affordance A1 (left) and the grasp module's A2 (right); the
    chosen push drawn as an arrow on A1, the chosen grasp point marked on A2."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pts = view.points
    world = pts[:, :3] @ view.rotation + view.origin  # p_cloud = R (p_world - origin)
    obj = pts[:, 3] > 0.5
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, key, name in ((axes[0], "push_affordance", "A1 (push affordance)"),
                          (axes[1], "grasp_affordance", "A2 (grasp affordance)")):
        ax.scatter(world[~obj, 0], world[~obj, 1], s=2, c="0.8", label="environment")
        sc = ax.scatter(world[obj, 0], world[obj, 1], s=6, c=out[key][obj], cmap="viridis", vmin=0, vmax=1)
        fig.colorbar(sc, ax=ax, fraction=0.046, pad=0.04)
        ax.set_aspect("equal"), ax.set_xlabel("world x (m)"), ax.set_ylabel("world y (m)"), ax.set_title(name)
    p = world[out["push_idx"]]
    d = np.concatenate([out["push_action"], [0.0]]) @ view.rotation  # cloud-frame (dx, dy, 0) to world
    axes[0].annotate("", xy=(p[0] + d[0], p[1] + d[1]), xytext=(p[0], p[1]),
                     arrowprops=dict(arrowstyle="->", color="red", lw=2))
    g = world[out["grasp_idx"]]
    axes[1].plot(g[0], g[1], "r*", ms=14, label="chosen grasp point")
    axes[1].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"{title}: graspability {out['grasp_score']:.2f}, push critic {out['push_critic']:+.3f}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def push_rounds(run: pathlib.Path) -> dict | None:
    """The run's push_rounds.json (pipeline.push_rounds), or None for a run from before the push
    rounds (its one relay is OUT/relay)."""
    from mjx_preafford.experiment.pipeline import ROUNDS_FILE
    path = run / ROUNDS_FILE
    return json.loads(path.read_text()) if path.exists() else None


def rounds_line(run: pathlib.Path) -> str:
    """Markdown: how many push rounds ran, their records and successes, and whether the push
    module's target (--push-model.push-successes) was reached; one line per round after it."""
    s = push_rounds(run)
    if s is None:
        return "Push rounds: no push_rounds.json (a run from before the push rounds: one push collection and relay)."
    n = len(s["rounds"])
    verdict = "reached" if s["reached"] else f"not reached ({s['stopped'] or 'the rounds were still running'})"
    rows = "".join(f"\n- round {x['round']} (`{x['push_data']}`, `{x['relay']}`): {x['records']:,} records, "
                   f"{x['valid']:,} valid, successes: {x['successes']:,}" for x in s["rounds"])
    return (f"Push rounds: {n} of at most {s['max_rounds']} (`--push-rounds`), {s['records']:,} push records, "
            f"{s['successes']:,} relay successes of the {s['target']:,} asked (`--push-model.push-successes`): "
            f"target {verdict}.{rows}")


def relay_figure(run: pathlib.Path, path: pathlib.Path) -> str:
    """The relay's push targets over every push round: a histogram of C1's target over the
    valid push records and the grasp module's score after against before, successes marked ->
    PNG; -> a markdown line with the counts (valid, successes, mean target)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mjx_preafford.data.dataset import DatasetChain
    rounds = push_rounds(run)
    rd = DatasetChain([run / x["relay"] for x in rounds["rounds"]] if rounds and rounds["rounds"] else [run / "relay"])
    valid, success = rd["valid"].astype(bool), rd["success"].astype(bool)
    target, before, after = rd["target"][valid], rd["score_before"][valid], rd["score_after"][valid]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].hist(target, bins=60, color="C0")
    axes[0].set_yscale("log")
    axes[0].set(xlabel="relay target p_d p_r p_s (c2_after - c2_before)", ylabel="push records",
                title=f"C1's targets ({int(valid.sum())} valid records)")
    ok = success[valid]
    axes[1].scatter(before[~ok], after[~ok], s=2, color="0.6", label="failure")
    axes[1].scatter(before[ok], after[ok], s=4, color="C3", label=f"success ({int(ok.sum())})")
    axes[1].plot([0, 1], [0, 1], "k:", lw=0.8)
    axes[1].set(xlabel="grasp score before the push (c2_before)", ylabel="after (c2_after)", xlim=(0, 1), ylim=(0, 1),
                title="the grasp module's score around each push")
    axes[1].legend(loc="upper left", markerscale=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    where = f" in {len(rd.parts)} push rounds" if len(rd.parts) > 1 else ""
    return (f"Relay: {len(valid)} push records{where}, {int(valid.sum())} valid, {int(ok.sum())} successes "
            f"({100 * ok.mean():.1f} % of valid); target mean {target.mean():.4f}, "
            f"{int((target > 0).sum())} above 0; c2_before mean {before.mean():.3f}.")


def run_table(run: pathlib.Path) -> str:
    """Markdown: every session's command, commit and machine, and each stage's wall time."""
    path = run / "pipeline_runs.jsonl"
    if not path.exists():
        raise PreAffordError(f"{path} does not exist: not a pipeline run folder (python -m mjx_preafford.pipeline)")
    events = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    out = ["| stage | started (UTC) | wall time (s) | command | commit | machine |", "|---|---|---|---|---|---|"]
    open_ = {}
    for e in events:
        if e["event"] == "start":
            open_[e["stage"]] = e
        elif e["stage"] in open_:
            s = open_.pop(e["stage"])
            commit = (s.get("commit") or "?")[:7] + (" (dirty)" if s.get("dirty") else "")
            machine = f"{s.get('cpu')}, {s.get('cores')} cores, {s.get('device')}"
            out.append(f"| {e['stage']} | {s['time']} | {e['seconds']:.0f} | `{s['command']}` | {commit} | {machine} |")
    for stage, s in open_.items():
        out.append(f"| {stage} | {s['time']} | (interrupted) | `{s['command']}` | {(s.get('commit') or '?')[:7]} | |")
    return "\n".join(out)


def report(cfg: ReportConfig) -> list[pathlib.Path]:
    """Writes the report folder. -> the files written."""
    from mjx_preafford.policy import explore
    from mjx_preafford.learning.checkpoint import load_module_meta, trained_cloud
    run, out = cfg.run, cfg.out
    ev = run / "evaluate"
    for f in ("tables.md", "results.json"):
        if not (ev / f).exists():
            raise PreAffordError(f"{ev / f} does not exist: the run's evaluate stage has not finished")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for f in ("tables.md", "results.json"):
        shutil.copyfile(ev / f, out / f)
        written.append(out / f)
    curves(run, out / "curves.png")
    relay_line = relay_figure(run, out / "relay.png")
    written += [out / "curves.png", out / "relay.png"]
    grasp, push = run / "grasp_model" / "final", run / "push_model" / "final"
    points, resolution = trained_cloud(load_module_meta(grasp))
    nets = explore.networks(grasp, push)
    for scene in cfg.scenes:
        for cat in cfg.categories:
            view = explore.scene_view(scene, cat, seed=cfg.seed, resolution=resolution, points=points,
                                      first_instance=cfg.first_instance)
            m = explore.maps(view, nets, seed=cfg.seed)
            path = out / f"maps_{scene}_{cat}.png"
            affordance_map(view, m, path, f"{cat} (instance {cfg.first_instance}) in the {scene} scene")
            written.append(path)
    (out / "run.md").write_text(f"# Run `{run}`\n\nStages as pipeline_runs.jsonl recorded them (a resumed stage "
                                "has one row per session).\n\n" + run_table(run) + "\n\n" + rounds_line(run) + "\n\n"
                                + relay_line + "\n\nRegenerate this folder: "
                                f"`python -m mjx_preafford.report --run {run} --out {out}`.\n")
    written.append(out / "run.md")
    return written


def main(argv=None) -> None:
    import tyro
    cfg = cli.run(lambda: tyro.cli(ReportConfig, args=argv, prog="python -m mjx_preafford.report",
                                   description=__doc__.splitlines()[0]))
    for p in cli.run(lambda: report(cfg)):
        print(p)


if __name__ == "__main__":
    main()
