"""circle_fit's analysis plug-in: what analysis/report.py and analysis/compare.py know of this
problem (the contract: analysis/README.md). Loaded by file path from the problem id; it may
import kbanalysis and kbplot (analysis/)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, the RMS distance of
# the points between from the circle, and the larger distance of start and end from it.
MAIN_METRICS = ["objective_gap", "rms_distance", "endpoint_error"]

# Estimation accuracy against the generator's true circle.
TRUTH_METRICS = ["center_error", "radius_error", "normal_error_deg"]


def plot_sweep(g: pd.DataFrame, path: Path) -> bool:
    """Endpoint error and RMS distance against the sweep, for the closed forms and the best
    geometric fits; None of it without generated arcs."""
    if "param_sweep_deg" not in g or g["param_sweep_deg"].isna().all():
        return False
    configs = ["paper", "paper:raw", "direct", "ceres reduced", "ipopt constrained"]
    h = g[g["param_sweep_deg"].notna() & g["config"].isin(configs) & g["objective"].notna()]
    if h.empty:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, metric in zip(axes, ["endpoint_error", "rms_distance"]):
        for c, x in h.groupby("config"):
            m = x.groupby("param_sweep_deg")["metric_" + metric].median()
            ax.plot(m.index, np.maximum(m.values, 1e-17), marker="o", label=c)
        ax.set_yscale("log")
        ax.set_xlabel("arc sweep, degrees")
        ax.set_ylabel(f"median {metric} (radius 1; rows with a circle)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("circle_fit: exact start and end? and how well the points between fit")
    kbplot.save(fig, path)
    return True


FIGURES = [("circle_fit_sweep", plot_sweep, "sweep")]
