"""stewart_fk's analysis plug-in: what analysis/report.py and analysis/compare.py know of this
problem (the contract: analysis/README.md). Loaded by file path from the problem id; it may
import kbanalysis and kbplot (analysis/)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, then the largest
# leg-length residual.
MAIN_METRICS = ["objective_gap", "leg_max"]

# Estimation accuracy against the generator's true pose.
TRUTH_METRICS = ["position_error", "rotation_error_deg"]


def init_factor(init: str) -> float:
    """The distance factor of a truth-perturbed start (truth-perturbed:F; 1 without F)."""
    if init.startswith("truth-perturbed"):
        _, _, f = init.partition(":")
        try:
            return float(f) if f else 1.0
        except ValueError:
            return math.nan
    return math.nan


def plot_init(g: pd.DataFrame, path: Path) -> bool:
    """Success of the iterative solvers against how far from the truth they start."""
    h = g[g["init"].str.startswith("truth-perturbed:")].copy()
    if h.empty:
        return False
    h["factor"] = h["init"].map(init_factor)
    cases = set(h["case"])
    rate = h.groupby(["solver", "formulation", "factor"])["ok"].mean().unstack("factor")
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for (solver, formulation), r in rate.iterrows():
        ax.plot(5 * r.index, 100 * r.values, marker="o", label=f"{solver} {formulation}"
                if formulation != "closed_form" else solver)
    paper = g[(g["solver"] == "paper") & g["case"].isin(cases)]["ok"]
    if len(paper):
        ax.axhline(100 * paper.mean(), color="k", linestyle="--", label="paper (needs no start)")
    ax.set_xscale("log")
    ax.set_xlabel("start's distance from the truth: % of the mean leg length, and degrees")
    ax.set_ylabel("ok (reference reached), % of instances")
    ax.set_ylim(-2, 102)
    ax.set_title("stewart_fk: iterative solvers against how far they start")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    kbplot.save(fig, path)
    return True


FIGURES = [("stewart_fk_init_distance", plot_init, "init distance")]
