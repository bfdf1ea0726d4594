"""rigid_correction's analysis plug-in: what analysis/report.py and analysis/compare.py know
of this problem (the contract: analysis/README.md). Loaded by file path from the problem id;
it may import kbanalysis and kbplot (analysis/). It names no solver: which lines a figure
draws comes from the rows (kbanalysis.best_per_solver), their colours from the report's
palette."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import kbanalysis as kb
import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, then how far the
# corrected poses are from rigid (the largest change of a pairwise distance).
MAIN_METRICS = ["objective_gap", "max_distance_mismatch"]

# Estimation accuracy against the generator's true motion.
TRUTH_METRICS = ["point_error", "rotation_error_deg"]


def plot_gap(g: pd.DataFrame, path: Path) -> bool:
    """The objective gap of 3-marker answers (the size of Choo's closed form) against noise:
    per solver, its best configuration on those rows (kbanalysis.best_per_solver). Without
    such rows, kbplot.skip with the reason."""
    if "param_points" not in g or not (g["param_points"] == 3).any():
        return kbplot.skip("no rows with param_points = 3")
    h = g[(g["param_points"] == 3) & g["noise_value"].notna() & g["gap_best"].notna()]
    if h.empty:
        return kbplot.skip("no row with param_points = 3, a noise value and an answer")
    h = kb.best_per_solver(h)
    styles = kbplot.style(h[["label", "solver"]].drop_duplicates().itertuples(index=False))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for label, x in h.groupby("label"):
        m = x.groupby("noise_value")["gap_best"].median()
        ax.plot(m.index, np.maximum(m.values, 1e-17), label=label, markersize=4,
                **styles[label])
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("marker noise σ (body in a cube of edge 1), 3 markers")
    ax.set_ylabel("median objective gap to the best known F0")
    ax.set_title("rigid_correction: how far above the optimum F0* each answer is\n"
                 "(each solver's best configuration)", fontsize=10)
    ax.grid(alpha=0.3)
    kbplot.legend_outside(ax, 8)
    kbplot.save(fig, path)
    return True


FIGURES = [("rigid_correction_gap", plot_gap, "objective gap, 3 markers")]
