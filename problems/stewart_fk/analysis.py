"""stewart_fk's analysis plug-in: what analysis/report.py and analysis/compare.py know of this
problem (the contract: analysis/README.md). Loaded by file path from the problem id; it may
import kbanalysis and kbplot (analysis/). It names no solver: which lines a figure draws comes
from the rows (kbanalysis.best_per_solver; a solver that takes no start is one whose rows have
init `none`), their colours from the report's palette."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

import kbanalysis as kb
import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, then the largest
# leg-length residual.
MAIN_METRICS = ["objective_gap", "leg_max"]

# Estimation accuracy against the generator's true pose.
TRUTH_METRICS = ["position_error", "rotation_error_deg"]

# The starts at a chosen distance from the truth: truth-perturbed:F, F times the default
# perturbation (docs/csv-schema.md, init).
PERTURBED = "truth-perturbed:"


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
    """Success of the solvers that take a start against how far from the truth they start:
    per solver, its best formulation (and options) over the truth-perturbed:F rows
    (kbanalysis.best_per_solver, the start left out: it is the x-axis); each solver that takes
    no start (init `none`) as a dashed line, over the same instances. Without
    truth-perturbed:F rows, kbplot.skip with the reason."""
    h = g[g["init"].str.startswith(PERTURBED)]
    h = h.assign(factor=h["init"].map(init_factor).astype(float))
    h = h[np.isfinite(h["factor"]) & (h["factor"] > 0)]
    if h.empty:
        return kbplot.skip(f"no rows with init {PERTURBED}F (a start F times the default "
                           f"distance from the truth)")
    h = kb.best_per_solver(h, keys=("formulation", "solver_options"))
    cases = set(h["case"])
    fixed = g[(g["init"] == "none") & g["case"].isin(cases)]
    pairs = list(h[["label", "solver"]].drop_duplicates().itertuples(index=False))
    styles = kbplot.style(pairs + [(s + " (needs no start)", s)
                                   for s in sorted(set(fixed["solver"]))])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, x in h.groupby("label"):
        rate = x.groupby("factor")["ok"].mean()
        ax.plot(5 * rate.index, 100 * rate.values, label=label, markersize=4, **styles[label])
    for solver, x in fixed.groupby("solver"):
        s = styles[solver + " (needs no start)"]
        ax.axhline(100 * x["ok"].mean(), color=s["color"], linestyle="--", gid=solver,
                   label=solver + " (needs no start)")
    ax.set_xscale("log")
    ax.set_xlabel("start's distance from the truth: % of the mean leg length, and degrees")
    ax.set_ylabel("ok (reference reached), % of instances")
    ax.set_ylim(-2, 102)
    ax.set_title("stewart_fk: solvers against how far they start\n"
                 "(each solver's best formulation)", fontsize=10)
    ax.grid(alpha=0.3)
    kbplot.legend_outside(ax)
    kbplot.save(fig, path)
    return True


FIGURES = [("stewart_fk_init_distance", plot_init, "init distance")]
