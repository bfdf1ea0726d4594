"""rigid_correction's analysis plug-in: what analysis/report.py and analysis/compare.py know
of this problem (the contract: analysis/README.md). Loaded by file path from the problem id;
it may import kbanalysis and kbplot (analysis/)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, then how far the
# corrected poses are from rigid (the largest change of a pairwise distance).
MAIN_METRICS = ["objective_gap", "max_distance_mismatch"]

# Estimation accuracy against the generator's true motion.
TRUTH_METRICS = ["point_error", "rotation_error_deg"]


def plot_gap(g: pd.DataFrame, path: Path) -> bool:
    """The objective gap of 3-marker answers (where Choo's closed form applies) against noise."""
    if "param_points" not in g:
        return False
    h = g[(g["param_points"] == 3) & g["noise_value"].notna() & g["gap_best"].notna()]
    configs = [c for c in ["paper", "ceres reduced", "nlopt reduced", "ipopt constrained"]
               if (h["config"] == c).any()]
    if not configs:
        return False
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for c in configs:
        m = h[h["config"] == c].groupby("noise_value")["gap_best"].median()
        ax.plot(m.index, np.maximum(m.values, 1e-17), marker="o", label=c)
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("marker noise σ (body in a cube of edge 1), 3 markers")
    ax.set_ylabel("median objective gap to kabsch's optimum")
    ax.set_title("rigid_correction: how far above the optimum F0* each answer is")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    kbplot.save(fig, path)
    return True


FIGURES = [("rigid_correction_gap", plot_gap, "objective gap, 3 markers")]
