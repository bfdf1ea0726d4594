"""Presentation helpers shared by report.py and the problems' analysis plug-ins
(problems/<id>/analysis.py): matplotlib set up for files (Agg, 20 distinguishable colours),
the number formats of REPORT.md, and the step plot of the ECDF and the performance profile.

It imports neither report.py nor a plug-in, so both can import it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Up to 20 distinguishable lines (the default cycle repeats after 10).
plt.rcParams["axes.prop_cycle"] = plt.cycler(color=plt.get_cmap("tab20").colors)

DPI = 110


def save(fig, path: Path) -> None:
    """Lay the figure out, write it as `path` and free it."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fmt_time(s: float) -> str:
    if not np.isfinite(s):
        return "–"
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def fmt(x: float, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


def pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f} %"


def md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def step_plot(x, curves: dict, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    """Fractions against a log axis, one step line per configuration, the best covered first
    in the legend (outside, right)."""
    fig, ax = plt.subplots(figsize=(10, 4.8))
    for c in sorted(curves, key=lambda c: -np.trapz(np.nan_to_num(curves[c]), np.log(x))):
        ax.step(x, curves[c], where="post", label=c, linewidth=1.4)
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    save(fig, path)
