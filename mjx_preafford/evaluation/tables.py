"""The evaluation's rows into tables: the calibration row of a cell, and the markdown of
tables.md from results.json's rows.

Table II: grasp success per method (rows) and scene (columns) with an Avg column, per split.
Table IV (the paper's compatibility table): on the multi scene, PreAfford's pre-grasping rate
and success rate for easy and hard categories of the seen and unseen splits. Table S (this
project's addition): the pre-grasp module in front of a geometric grasp sampler. Calibration:
the necessity score binned against the direct grasp's outcome. Every rate carries its 95 %
Wilson interval; counts are of valid episodes.
"""

from __future__ import annotations

import numpy as np

from mjx_preafford.core.stats import wilson

TITLES = {"2": "Table II: grasp success %",
          "sampler": "Table S: pre-grasping before a geometric grasp sampler, grasp success % (this project's addition)"}


CALIBRATION_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def calibration_row(split: str, scene: str, score, success, threshold: float, difficulty: str = "hard") -> dict:
    """The necessity score's reliability in one cell: the grasp module's score (mean C2 over its
    proposals) on the first cloud, binned, against whether the direct grasp succeeded. A
    calibrated score has each bin's success rate inside it; a threshold no score reaches makes
    the closed loop always spend its pushes. -> a results.json row (table "calibration")."""
    score, success = np.asarray(score, float), np.asarray(success, bool)
    bins = []
    for lo, hi in zip(CALIBRATION_BINS[:-1], CALIBRATION_BINS[1:]):
        sel = (score >= lo) & ((score < hi) if hi < 1.0 else (score <= hi))
        n, k = int(sel.sum()), int(success[sel].sum())
        bins.append(dict(lo=lo, hi=hi, episodes=n, direct_successes=k, success_rate=k / n if n else None,
                         ci95=wilson(k, n), mean_score=float(score[sel].mean()) if n else None))
    return dict(table="calibration", split=split, difficulty=difficulty, scene=scene, threshold=threshold,
                episodes=int(len(score)), mean_score=float(score.mean()) if len(score) else None,
                above_threshold=int((score >= threshold).sum()), bins=bins)


def rate(k: int, n: int) -> str:
    """'rate [lo, hi]' in percent, '-' without episodes."""
    if not n:
        return "-"
    lo, hi = wilson(k, n)
    return f"{100 * k / n:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def cell(k: int, n: int, invalid: int) -> str:
    """A Table II cell: success % [95 % Wilson interval] (valid n, invalid)."""
    inv = f", {invalid} invalid" if invalid else ""
    if not n:
        return f"- (n=0{inv})"
    return f"{rate(k, n)} (n={n}{inv})"


def _method_table(rows: list[dict], table: str) -> list[str]:
    out = []
    for split in dict.fromkeys(r["split"] for r in rows if r["table"] == table):
        sub = [r for r in rows if r["table"] == table and r["split"] == split]
        scenes = list(dict.fromkeys(r["scene"] for r in sub))
        out.append(f"### {TITLES.get(table, 'Table ' + table)} ({split} categories)\n")
        out.append("| method | " + " | ".join(scenes) + " | Avg |")
        out.append("|---|" + "---|" * (len(scenes) + 1))
        for key in dict.fromkeys((r["method"], r["grasper"]) for r in sub):
            mine = [next(x for x in sub if (x["method"], x["grasper"]) == key and x["scene"] == s) for s in scenes]
            cells = [cell(r["successes"], r["valid"], r["invalid"]) for r in mine]
            # Avg: the mean of the scenes' rates (the paper's), its interval from the pooled counts.
            rates = [r["success_rate"] for r in mine if r["success_rate"] is not None]
            k, n = sum(r["successes"] for r in mine), sum(r["valid"] for r in mine)
            lo, hi = wilson(k, n)
            cells.append("-" if not rates else f"{100 * np.mean(rates):.1f} [{100 * lo:.1f}, {100 * hi:.1f}]")
            out.append(f"| {key[0]}{'' if key[1] == 'module' else ' + sampler'} | " + " | ".join(cells) + " |")
        out.append("\nCells: success % [95 % Wilson interval] (valid episodes). Failures include objects "
                   "pushed off the table or out of view and grippers touching the wall or slope.")
        if any(r.get("paired_valid", r["valid"]) != r["valid"] for r in sub):
            out.append("\nThe methods lost different episodes to unsound physics: results.json's "
                       "`paired_success_rate` scores each on the episodes valid for all of them.")
        out.append("")
    return out


def _table_iv(rows: list[dict]) -> list[str]:
    """Columns (split, difficulty); rows: pre-grasping rate and success rate."""
    sub = [r for r in rows if r["table"] == "4"]
    cols = list(dict.fromkeys((r["split"], r["difficulty"]) for r in sub))
    by = {(r["split"], r["difficulty"]): r for r in sub}
    scene = sub[0]["scene"]
    out = [f"### Table IV: compatibility on the {scene} scene, PreAfford (%)\n",
           "| | " + " | ".join(f"{s} {d}" for s, d in cols) + " |", "|---|" + "---|" * len(cols)]
    out.append("| pre-grasping rate | " + " | ".join(
        rate(by[c]["pregrasp_episodes"], by[c]["valid"]) for c in cols) + " |")
    out.append("| success rate | " + " | ".join(rate(by[c]["successes"], by[c]["valid"]) for c in cols) + " |")
    out.append("| valid episodes | " + " | ".join(str(by[c]["valid"]) for c in cols) + " |")
    out.append("\nPre-grasping rate: the share of episodes in which the necessity check asked for at least "
               "one push (easy objects should need none). 95 % Wilson intervals.\n")
    return out


def _calibration(calibration: list[dict]) -> list[str]:
    out = ["### Necessity score against the direct grasp (calibration)\n",
           "| split | scene | episodes | mean score | >= threshold | "
           + " | ".join(f"{b['lo']:.1f}-{b['hi']:.1f}" for b in calibration[0]["bins"]) + " |",
           "|---|---|---|---|---|" + "---|" * len(calibration[0]["bins"])]
    for c in calibration:
        bins = [f"{b['direct_successes']}/{b['episodes']}" for b in c["bins"]]
        mean = "-" if c["mean_score"] is None else f"{c['mean_score']:.2f}"
        label = c["split"] + ("" if c.get("difficulty", "hard") == "hard" else f" {c['difficulty']}")
        out.append(f"| {label} | {c['scene']} | {c['episodes']} | {mean} | {c['above_threshold']} | "
                   + " | ".join(bins) + " |")
    out.append("\nBins of the grasp module's score on the first cloud: direct-grasp successes / episodes "
               f"(threshold {calibration[0]['threshold']}).\n")
    return out


def format_tables(rows: list[dict]) -> str:
    """Markdown of every table the rows hold (Table II, IV, S, calibration, in that order)."""
    out = []
    tables = {r["table"] for r in rows}
    for table in ("2", "4", "sampler"):
        if table not in tables:
            continue
        out += _table_iv(rows) if table == "4" else _method_table(rows, table)
    calibration = [r for r in rows if r["table"] == "calibration"]
    if calibration:
        out += _calibration(calibration)
    return "\n".join(out)
