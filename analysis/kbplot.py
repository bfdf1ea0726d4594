"""Presentation helpers shared by report.py and the problems' analysis plug-ins
(problems/<id>/analysis.py): matplotlib set up for files (Agg), the report's one colour per
solver (solver_palette, set_palette, style), the number formats of REPORT.md, and the step plot
of the ECDF and the performance profile.

It imports neither report.py nor a plug-in, so both can import it. It names no solver: the
palette is built from the solver names of the data.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import ticker  # noqa: E402
import numpy as np  # noqa: E402

# Up to 20 distinguishable lines (the default cycle repeats after 10).
plt.rcParams["axes.prop_cycle"] = plt.cycler(color=plt.get_cmap("tab20").colors)
# Labels are the data's names (solvers, options): text as it is, never TeX ("$" is no math).
plt.rcParams["text.parse_math"] = False

DPI = 110

# ------------------------------------------------------------------------------------------
# One colour per solver across every figure of a report

# tab20's ten dark colours (tab10's) first, then their ten light partners: the first ten
# solvers in name order are the most distinct.
_TAB20 = plt.get_cmap("tab20").colors
PALETTE_COLOURS = list(_TAB20[0::2]) + list(_TAB20[1::2])
# Line styles and markers that tell apart the configurations of one solver (one colour).
LINE_STYLES = ["-", "--", ":", "-."]
MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*"]


def solver_palette(solvers: Iterable[str]) -> dict[str, tuple]:
    """The colour of each solver name (the CSV's `solver` column): the sorted set of names,
    the k-th taking PALETTE_COLOURS[k] (tab10's colours, then their light partners); with
    more than 20 names, evenly spaced colours of the `turbo` map instead, in the same order.
    The same names give the same mapping, whatever figure asks."""
    names = sorted(set(solvers))
    if len(names) <= len(PALETTE_COLOURS):
        return {s: tuple(PALETTE_COLOURS[k]) for k, s in enumerate(names)}
    cmap = plt.get_cmap("turbo")
    return {s: tuple(cmap(x)[:3]) for s, x in zip(names, np.linspace(0.05, 0.95, len(names)))}


# The report's palette: set once (set_palette) from every solver name of the run, before any
# figure is drawn, and used by every figure (colour, style).
_palette: dict[str, tuple] = {}


def set_palette(solvers: Iterable[str]) -> dict[str, tuple]:
    """Make solver_palette(solvers) the colours of every figure drawn from now on; returns
    it."""
    global _palette
    _palette = solver_palette(solvers)
    return dict(_palette)


def palette() -> dict[str, tuple]:
    """The current solver → colour mapping (a copy)."""
    return dict(_palette)


def colour(solver: str) -> tuple:
    """A solver's colour in the current palette. A name the palette lacks (a plug-in's figure
    drawn outside a report) is added with the next colour, leaving the others unchanged."""
    if solver not in _palette:
        _palette[solver] = tuple(PALETTE_COLOURS[len(_palette) % len(PALETTE_COLOURS)])
    return _palette[solver]


def style(label_solvers: Iterable[tuple[str, str]]) -> dict[str, dict]:
    """Matplotlib keyword arguments per line label, from (label, solver) pairs: the solver's
    colour, and among the labels of one solver (in name order) the k-th line style and marker.
    `gid` is the solver, so a figure's artists say whose they are."""
    by_solver: dict[str, list[str]] = {}
    for label, solver in label_solvers:
        by_solver.setdefault(solver, [])
        if label not in by_solver[solver]:
            by_solver[solver].append(label)
    out = {}
    for solver, labels in by_solver.items():
        for k, label in enumerate(sorted(labels)):
            out[label] = {"color": colour(solver), "linestyle": LINE_STYLES[k % len(LINE_STYLES)],
                          "marker": MARKERS[k % len(MARKERS)], "gid": solver}
    return out


class Skipped(str):
    """What a figure function returns when it has nothing to draw: the reason, as text, that
    is false as a truth value (so `if plot(rows, path):` still means "drawn"). It writes no
    file; the report prints the reason in one line instead."""

    def __bool__(self) -> bool:
        return False


def skip(reason: str) -> Skipped:
    """A figure not drawn, and why (e.g. "no rows with init truth-perturbed:F")."""
    return Skipped(reason)


def legend_outside(ax, fontsize: float = 7) -> None:
    """The legend to the right of the axes (many lines would hide the data)."""
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0))


# ------------------------------------------------------------------------------------------
# Files and numbers

def plain_log_ticks(fig) -> None:
    """Log and symlog axes' tick labels as plain text (1e-06): matplotlib's default writes
    them as mathtext, which the report's text.parse_math = False would print as the raw
    `$\\mathdefault{10^{-6}}$`."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() in ("log", "symlog"):
                axis.set_major_formatter(ticker.LogFormatter(labelOnlyBase=True))
                axis.set_minor_formatter(ticker.LogFormatter(labelOnlyBase=False,
                                                             minor_thresholds=(1, 0.4)))


def save(fig, path: Path) -> None:
    """Lay the figure out (log tick labels as plain text), write it as `path` and free it."""
    plain_log_ticks(fig)
    with warnings.catch_warnings():
        # A name with a character the font lacks is drawn as a box, without a warning.
        warnings.filterwarnings("ignore", message="Glyph .* missing from", category=UserWarning)
        fig.tight_layout()
        fig.savefig(path, dpi=DPI)
    plt.close(fig)


# What a table cell holds where there is no value (a sentence says it in words instead).
MISSING = "n/a"


def fmt_time(s: float) -> str:
    if s is None or not np.isfinite(s):
        return MISSING
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def fmt(x: float, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return MISSING
    return f"{x:.{digits}g}"


def pct(x: float) -> str:
    return MISSING if x is None or not np.isfinite(x) else f"{100 * x:.0f} %"


def md_cell(text: str) -> str:
    """A table cell's text: a `|` escaped and line breaks as spaces, so that the data's text
    (a solver's options, a reproduction note) stays in its cell."""
    return " ".join(str(text).replace("|", "\\|").splitlines())


def md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(md_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(md_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def step_plot(x, curves: dict, path: Path, xlabel: str, ylabel: str, title: str,
              solver_of: dict | None = None) -> None:
    """Fractions against a log axis, one step line per configuration, the best covered first
    in the legend (outside, right). solver_of maps a configuration to its solver (its colour;
    by default the configuration is its own solver)."""
    solver_of = solver_of or {}
    styles = style((c, solver_of.get(c, c)) for c in curves)
    fig, ax = plt.subplots(figsize=(10, 4.8))
    every = max(1, len(x) // 12)
    for c in sorted(curves, key=lambda c: -np.trapz(np.nan_to_num(curves[c]), np.log(x))):
        ax.step(x, curves[c], where="post", label=c, linewidth=1.4, markersize=3,
                markevery=every, **styles[c])
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    save(fig, path)
