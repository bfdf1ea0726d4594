"""circle_fit's analysis plug-in: what analysis/report.py and analysis/compare.py know of this
problem (the contract: analysis/README.md). Loaded by file path from the problem id; it may
import kbanalysis and kbplot (analysis/). It names no solver: which lines a figure draws comes
from the rows (kbanalysis.best_per_solver), their colours from the report's palette."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import kbanalysis as kb
import kbplot
from kbplot import plt

# Quality of an answer (smaller is better): the verdict's objective gap, the RMS distance of
# the points between from the circle, and the larger distance of start and end from it.
MAIN_METRICS = ["objective_gap", "rms_distance", "endpoint_error"]

# Estimation accuracy against the generator's true circle.
TRUTH_METRICS = ["center_error", "radius_error", "normal_error_deg"]

SWEEP_METRICS = ["endpoint_error", "rms_distance"]


def plot_sweep(g: pd.DataFrame, path: Path) -> bool:
    """Endpoint error and RMS distance against the arc's sweep: per solver, its best
    configuration on the generated arcs' rows with a circle (kbanalysis.best_per_solver).
    Without generated arcs or circles, kbplot.skip with the reason."""
    if "param_sweep_deg" not in g or g["param_sweep_deg"].isna().all():
        return kbplot.skip("no generated arcs (no param_sweep_deg values)")
    h = g[g["param_sweep_deg"].notna() & g["objective"].notna()]
    metrics = [m for m in SWEEP_METRICS if "metric_" + m in h and h["metric_" + m].notna().any()]
    if h.empty or not metrics:
        return kbplot.skip("no row of a generated arc with a circle and its distances")
    h = kb.best_per_solver(h)
    styles = kbplot.style(h[["label", "solver"]].drop_duplicates().itertuples(index=False))
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics) + 2.2, 4.2),
                             squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for label, x in h.groupby("label"):
            m = x.groupby("param_sweep_deg")["metric_" + metric].median().dropna()
            if len(m):
                ax.plot(m.index, np.maximum(m.values, 1e-17), label=label, markersize=4,
                        **styles[label])
        ax.set_yscale("log")
        ax.set_xlabel("arc sweep, degrees")
        ax.set_ylabel(f"median {metric} (radius 1; rows with a circle)")
        ax.grid(alpha=0.3)
    kbplot.legend_outside(axes[0][-1])
    fig.suptitle("circle_fit: exact start and end? and how well the points between fit "
                 "(each solver's best configuration)")
    kbplot.save(fig, path)
    return True


FIGURES = [("circle_fit_sweep", plot_sweep, "sweep")]
