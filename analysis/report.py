#!/usr/bin/env python3
"""kinbench report: RESULTS_DIR (results.csv, traces.csv, meta.json, reproduction.csv) -> REPORT.md
and PNGs.

    python3 analysis/report.py results --out results [--scale results/scale]

Reads only the CSVs and meta.json. Sections: the machine; which method to use per problem
(derived from this run's numbers); the verdicts and the references they are judged against;
the reproduction of every printed figure; per problem a solver table (share of each verdict,
charged times, objective gap to the best known value), a COCO-style runtime ECDF over the
targets 1e-1 ... 1e-8, a Dolan–Moré performance profile, estimation accuracy against the
truth (a different question from solver success), solve-time distributions and the problem's
own figures where its rows are there. With traces.csv (each row's traced replay): the ECDF
from the trace's hitting times against time and evaluations, convergence curves and
Moré–Wild data profiles (docs/benchmarking.md, "Trace figures"); the tables' success rates and
median times carry 95 % bootstrap intervals. No solver is named here: per solver, a figure's line
is chosen from the data (kbanalysis.best_per_solver), every figure gives a solver the same
colour (kbplot.set_palette, from the sorted solver names of the run and the scale run), and a
figure with nothing to draw is not written but one line saying why. With --scale DIR, the results of a separate scale run:
per problem and configuration, cost (setup + solve) against the instance size (the param_
column with the most distinct values), its fitted log-log exponent and a figure.

What is particular to a problem (its quality and truth metrics, its own figures, how its rows
split into regimes for the recommendation) comes from its analysis plug-in,
problems/<id>/analysis.py (analysis/README.md). A problem of the CSV without one still gets
its generic section, measured by the objective gap alone; the report and stderr say so.

Every input is read and checked before anything is written (analysis/README.md, "Reading and
writing, checked"); REPORT.md and the figures are written to a temporary directory and moved
into --out only when complete.

Exit codes: 0 the report was written, 2 unusable input (a file, an option, an --out that
cannot be written) or an analysis plug-in that declares too little or raises (one line on
stderr, --out untouched), 1 a closed stdout or stderr.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kbanalysis as kb  # noqa: E402
import kbplot  # noqa: E402
from kbplot import fmt, fmt_time, md_table, pct, plt, step_plot  # noqa: E402


def machine_section(meta: dict) -> str:
    if not meta:
        return "_No meta.json beside the results: machine and build unknown._"
    git = meta.get("git", {})
    v = meta.get("versions", {})
    cpu = meta.get("cpu", {})
    suite = meta.get("suite", {})
    # The whole run, over its sessions (a --resume is one more; issue 28): every row the CSV
    # holds and the sum of the sessions' wall times, not the last session's alone.
    totals = meta.get("totals") if isinstance(meta.get("totals"), dict) else {}
    wall = totals.get("wall_time_s", meta.get("wall_time_s"))
    rows = meta.get("csv_rows", meta.get("rows_written", "?"))
    sessions = totals.get("sessions", 1)
    in_sessions = (f" in {sessions} sessions" if isinstance(sessions, int) and sessions > 1
                   else "")
    lines = [
        f"* suite `{suite.get('name', '?')}` ({suite.get('hash', '?')}), "
        f"{rows} rows, status {meta.get('status', '?')}, "
        f"wall time {fmt(wall, 3) if isinstance(wall, (int, float)) else '?'} s{in_sessions}, "
        f"started {meta.get('started', '?')}",
        f"* commit `{str(git.get('commit'))[:12]}`{' (dirty tree)' if git.get('dirty') else ''}, "
        f"{meta.get('compiler', '?')}, `{str(meta.get('flags', '')).strip()}`, "
        f"{meta.get('build_type', '?')}",
        "* " + (", ".join(f"{k} {v[k]}" for k in sorted(v)) if isinstance(v, dict) and v
                else "library versions not recorded"),
        f"* {cpu.get('model', '?')}, {cpu.get('cores', '?')} cores, governor "
        f"{cpu.get('governor') or 'not exposed'}, {meta.get('os', '?')}; "
        f"{meta.get('jobs', {}).get('workers', '?')} worker(s), "
        f"{meta.get('repeats', '?')} timed solves per row after one warm-up (median reported), "
        f"verdict target {meta.get('target_gap', '?')}",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Verdicts and references

def verdict_section(frame: pd.DataFrame, meta: dict) -> str:
    problems = list(dict.fromkeys(frame["problem"]))
    statuses = [s for s in kb.STATUSES if (frame["status"] == s).any()]
    rows = []
    for p in problems:
        g = frame[frame["problem"] == p]
        rows.append([p, str(len(g))] + [str(int((g["status"] == s).sum())) for s in statuses])
    refs = meta.get("references", {})
    ref_rows = []
    for p in problems:
        r = refs.get(p)
        cases = frame[frame["problem"] == p]
        improved = 0
        if "reference_objective" in cases:
            reference = cases.groupby("case")["reference_objective"].min()
            improved = int((kb.best_known(cases, meta.get("target_gap", kb.DEFAULT_TARGET_GAP)) < reference).sum())
        if r:
            ref_rows.append([p, str(r.get("instances", "?")), str(r.get("certified", "?")),
                             fmt_time(r.get("mean_time_s", math.nan)),
                             fmt_time(r.get("max_time_s", math.nan)),
                             fmt_time(r.get("total_time_s", math.nan)), str(improved)])
        else:
            ref_rows.append([p, str(cases["case"].nunique()), "?", kbplot.MISSING, kbplot.MISSING,
                             kbplot.MISSING, str(improved)])
    out = [
        "A row is `ok` when kinbench found its answer feasible and within the target of the "
        "instance's reference optimum (objective gap = (objective − reference) / max(reference, "
        "1e-12 · scale²)), `inaccurate` when feasible, near the reference and in its basin (a "
        "local polish from it reaches the reference) but above the target, `wrong_solution` "
        "when infeasible, far from the reference or at another minimum; every other status is "
        "the solver's own stop (docs/design.md, Verdicts).", "",
        md_table(["problem", "rows"] + statuses, rows), "",
        "References (computed once per instance, outside every timing, in the first worker "
        "that needs it under the watchdog, so their times include that fresh process's first "
        "calls and page faults: upper bounds; *certified*: a closed "
        "form or an objective zero to rounding; the others are the best of a multi-start or "
        "grid search; *improved*: instances where an `ok` row went below a reference, whose "
        "objective the analysis then uses, as COCO's best-known value):", "",
        md_table(["problem", "instances", "certified", "mean time", "max time", "total time",
                  "improved"], ref_rows)]
    return "\n".join(out)


def reproduction_section(rep: pd.DataFrame | None) -> str:
    if rep is None:
        return "_No reproduction.csv (run `kinbench reproduce --out RESULTS/reproduction.csv`)._"
    counts = rep["verdict"].value_counts()
    out = [
        f"{len(rep)} figures: {counts.get('agree', 0)} agree, {counts.get('disagree', 0)} "
        f"disagree (each explained), {counts.get('n/a', 0)} where the paper prints only a plot. "
        "*Agree* means within half a unit of the last printed digit (or the tolerance in the "
        "note).", ""]
    rows = []
    previous_note = None
    for _, r in rep.iterrows():
        note = "(as above)" if r["note"] and r["note"] == previous_note else r["note"]
        previous_note = r["note"]
        kin = r["kinbench"]
        try:
            kin = f"{float(kin):.10g}"
        except ValueError:
            pass
        diff = r["difference"]
        try:
            diff = f"{float(diff):.1e}"
        except ValueError:
            pass
        rows.append([r["source"], r["figure"], r["printed"], kin, diff, r["verdict"], note])
    out.append(md_table(["source", "figure", "printed", "kinbench", "difference", "verdict",
                         "note"], rows))
    return "\n".join(out)


def overhead_section(anchors: pd.DataFrame | None) -> str:
    if anchors is None:
        return ("_No micro.json beside the results (./scripts/bench writes it with "
                "`kinbench_micro`): no framework overhead measured._")
    if anchors.empty:
        return "_micro.json holds no anchor pairs (`anchor/<case>/kinbench` and `/reference`)._"
    rows = [[r.case, fmt_time(r.kinbench_s), fmt_time(r.reference_s), f"{r.ratio:.2f}",
             f"≤ {r.goal:.2f}", "met" if r.ratio <= r.goal else "**not met**"]
            for r in anchors.itertuples()]
    met = int((anchors["ratio"] <= anchors["goal"]).sum())
    return "\n".join([
        "Each case times kinbench's path and a hand-wired use of the same library on the same "
        "data, with the same options, interleaved in one `kinbench_micro` process (medians of "
        "its repetitions; docs/benchmarking.md, \"Anchors\", says what each side times). A ratio "
        f"above 1 is kinbench's own cost. {met} of {len(anchors)} cases meet their goal.", "",
        md_table(["case", "kinbench", "reference", "ratio", "goal", ""], rows)])


# ------------------------------------------------------------------------------------------
# Bootstrap intervals of the tables' success rates and median times

def with_ci(value: str, lo: str, hi: str) -> str:
    """A table's value and its 95 % bootstrap interval: `97 % [94 %, 99 %]`."""
    return value if value == kbplot.MISSING else f"{value} [{lo}, {hi}]"


def success_ci(r, ci: pd.DataFrame) -> str:
    """A configuration's share of ok rows with its interval (ci: kb.summary_intervals)."""
    c = ci.set_index("config").loc[r["config"]]
    return with_ci(pct(r["success"]), pct(c["success_lo"]), pct(c["success_hi"]))


def median_time_ci(r, ci: pd.DataFrame) -> str:
    """A configuration's median charged time with its interval."""
    c = ci.set_index("config").loc[r["config"]]
    return with_ci(fmt_time(r["median_time_s"]), fmt_time(c["median_time_lo"]),
                   fmt_time(c["median_time_hi"]))


# ------------------------------------------------------------------------------------------
# Which method to use

def candidates(table: pd.DataFrame, g: pd.DataFrame) -> pd.DataFrame:
    """The configurations that ran on (nearly) every case of these rows: a recommendation must
    not rest on a subset."""
    per = g.groupby("config")["case"].nunique()
    keep = per[per >= 0.9 * per.max()].index
    return table[table["config"].isin(keep)]


def gap_words(r) -> str:
    """`median objective gap X`, or in words why there is none."""
    gap = r["objective_gap_median"]
    return (f"median objective gap {fmt(gap)}" if np.isfinite(gap)
            else "no row with an answer, so no objective gap")


def direct_solvers_sentence(table: pd.DataFrame, rows: pd.DataFrame, skip: set,
                            limit: float = kb.DEFAULT_TIME_LIMIT_S) -> str:
    """The direct solvers of these rows (formulation closed_form) other than those in `skip`
    (already named), each in its best configuration (kb.best_per_solver): their verdicts; ""
    without any."""
    direct = rows[(rows["formulation"] == "closed_form") & ~rows["solver"].isin(skip)]
    if direct.empty:
        return ""
    best = kb.best_per_solver(direct, keys=("init",))
    t = table.set_index("config")
    ci = kb.summary_intervals(rows[rows["config"].isin(best["config"])], limit)
    parts = []
    for config in dict.fromkeys(best["config"]):
        if config not in t.index:
            continue
        r = t.loc[config].copy()
        r["config"] = config
        parts.append(f"`{config}` ok {success_ci(r, ci)}, inaccurate {pct(r['inaccurate'])}, "
                     f"wrong {pct(r['wrong'])}, other {pct(r['other'])}, {gap_words(r)}")
    if not parts:
        return ""
    what = "The direct solver" if len(parts) == 1 else "The direct solvers"
    return (f" {what} (formulation closed_form; of one with several starts, the start with "
            f"the most ok rows): " + "; ".join(parts) + ".")


def recommendation(problem: str, g: pd.DataFrame, limit: float) -> str:
    lines = []
    for label, rows in kb.regimes(problem, g):
        if rows.empty:
            lines.append(f"* **{problem}, {label}:** no rows.")
            continue
        table = kb.summary_table(rows, limit)
        best = kb.recommend(candidates(table, rows))
        if best is None:
            lines.append(f"* **{problem}, {label}:** no configuration reached the reference "
                         f"on any of its {rows['case'].nunique()} instances.")
            continue
        ci = kb.summary_intervals(rows[rows["config"] == best["config"]], limit)
        text = (f"* **{problem}, {label}: use `{best['config']}`.** It reached the reference "
                f"(`ok`) on {success_ci(best, ci)} of its {int(best['rows'])} rows "
                f"(inaccurate {pct(best['inaccurate'])}, wrong {pct(best['wrong'])}) in a median "
                f"{median_time_ci(best, ci)} (95 % bootstrap intervals); {gap_words(best)}.")
        others = candidates(table, rows)
        others = others[others["config"] != best["config"]]
        named = {best["config"]}
        if len(others):
            second = kb.recommend(others)
            if second is not None:
                named.add(second["config"])
                ci2 = kb.summary_intervals(rows[rows["config"] == second["config"]], limit)
                text += (f" Next: `{second['config']}`, ok on {success_ci(second, ci2)}, at "
                         f"{fmt(second['sgm_time_s'] / best['sgm_time_s'], 3)}× its time "
                         f"(shifted geometric means, failures charged the time limit).")
        text += direct_solvers_sentence(
            table, rows, set(rows.loc[rows["config"].isin(named), "solver"]), limit)
        lines.append(text)
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Per problem

def problem_table(g: pd.DataFrame, limit: float) -> tuple[str, pd.DataFrame]:
    t = kb.summary_table(g, limit)
    ci = kb.summary_intervals(g, limit)
    problem = g["problem"].iloc[0]
    metrics = kb.main_metrics(problem)
    reached = {c: float(np.mean([kb.reached(x, tau).mean() for tau in kb.TARGETS]))
               for c, x in g.groupby("config")}
    header = ["solver", "rows", "ok", "inaccurate", "wrong", "other", "targets reached",
              "median time", "rel.", "SGM time", "rel."]
    for m in metrics:
        header += [f"{m} median", f"{m} p95"]
    rows = []
    for _, r in t.iterrows():
        row = [r["config"], str(r["rows"]), success_ci(r, ci), pct(r["inaccurate"]),
               pct(r["wrong"]), pct(r["other"]), pct(reached.get(r["config"], math.nan)),
               median_time_ci(r, ci), f"{r['median_rel']:.3g}", fmt_time(r["sgm_time_s"]),
               f"{r['sgm_rel']:.3g}"]
        for m in metrics:
            row += [fmt(r[m + "_median"]), fmt(r[m + "_p95"])]
        rows.append(row)
    return md_table(header, rows), t


def common_cases(g: pd.DataFrame) -> pd.DataFrame:
    """The configurations that ran on the most cases, restricted to their common cases."""
    if g.empty:
        return g
    per = g.groupby("config")["case"].nunique()
    keep = per[per == per.max()].index
    h = g[g["config"].isin(keep)]
    common = set.intersection(*(set(x["case"]) for _, x in h.groupby("config")))
    return h[h["case"].isin(common)]


def solvers_of(g: pd.DataFrame) -> dict:
    """Each configuration's solver (its colour in every figure)."""
    return g.groupby("config")["solver"].first().to_dict()


def plot_profile(g: pd.DataFrame, path: Path, title: str) -> tuple[int, str]:
    """The performance profile over the common cases: (their number, "" or why nothing was
    drawn)."""
    h = common_cases(g)
    n = h["case"].nunique()
    if not h["ok"].any():
        return n, f"no ok row on the {n} instances the configurations with the most rows all ran"
    taus, prof = kb.performance_profile(h)
    step_plot(taus, prof, path, "τ: within this factor of the fastest on the instance",
              "fraction of instances solved (status ok)", title, solvers_of(h))
    return n, ""


def plot_ecdf(g: pd.DataFrame, path: Path, title: str) -> tuple[int, str]:
    """The runtime ECDF over the common cases: (their number, "" or why nothing was drawn)."""
    h = common_cases(g)
    n = h["case"].nunique()
    hit = (h["solve_time_s"].notna() & kb.reached(h, max(kb.TARGETS))) if len(h) else h["ok"]
    if not hit.any():
        return n, (f"no row with a solve time reached even the loosest target "
                   f"({max(kb.TARGETS):g}) on the {n} instances the configurations with the "
                   f"most rows all ran")
    times = h["solve_time_s"].replace([np.inf, -np.inf], np.nan).dropna()
    times = times[times > 0]
    # From half the shortest time to twice the longest, in decades (times near the ends of
    # the doubles' range must not round to 0 or ∞).
    lo = math.log10(times.min()) - math.log10(2) if len(times) else -7.0
    hi = math.log10(times.max()) + math.log10(2) if len(times) else 0.0
    budgets = np.logspace(max(lo, -300.0), min(hi, 300.0), 200)
    step_plot(budgets, kb.ecdf(h, budgets), path, "time budget, s (each row's solve time)",
              "fraction of (instance, target) pairs reached", title, solvers_of(h))
    return n, ""


# ------------------------------------------------------------------------------------------
# The trace figures (traces.csv beside the results; docs/benchmarking.md, "Trace figures")

# At most this many lines in the convergence curves and data profiles (each solver's best
# configuration, kb.best_per_solver; the solvers with the most ok rows first).
MAX_TRACE_LINES = 8


def traced_rows(traces: pd.DataFrame, frame: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """The trace points of the rows of `frame`, with each row's config, case and solver (the
    join on the row key), and how many trace lines belong to no row of it."""
    key = kb._key_frame(frame).assign(config=frame["config"].to_numpy(),
                                      case=frame["case"].to_numpy())
    points = traces.drop(columns=[c for c in ("config", "case") if c in traces])
    joined = points.merge(key, on=kb.ROW_KEY, how="left", indicator=True)
    orphans = int((joined["_merge"] == "left_only").sum())
    return joined[joined["_merge"] == "both"].drop(columns="_merge"), orphans


def log_grid(values, points: int = 200) -> np.ndarray:
    """A log-spaced grid from half the smallest positive finite value to twice the largest
    (one decade around a single value; 1e-7 … 1 without any)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    lo = math.log10(v.min() / 2) if len(v) else -7.0
    hi = math.log10(v.max() * 2) if len(v) else 0.0
    if hi - lo < 1:
        lo, hi = lo - 0.5, hi + 0.5
    return np.logspace(max(lo, -300.0), min(hi, 300.0), points)


def plot_traced_ecdf(g: pd.DataFrame, tr: pd.DataFrame, paths: tuple[Path, Path],
                     problem: str) -> tuple[int, str]:
    """The fixed-target ECDFs over the common cases, against time and against evaluations:
    (the number of cases, "" or why nothing was drawn)."""
    h = common_cases(g)
    n = h["case"].nunique()
    pairs = kb.rows_hitting(h, kb.hitting_times(tr[tr["case"].isin(set(h["case"]))]))
    if not np.isfinite(pairs["time_s"]).any():
        return n, (f"no trace reached even the loosest target ({max(kb.TARGETS):g}) on the {n} "
                   f"instances the configurations with the most rows all ran")
    solver_of = solvers_of(h)
    for by, path, xlabel in (
            ("time_s", paths[0], "time since the solve began, s (the traced replay's clock)"),
            ("evaluations", paths[1], "function evaluations (cumulative; a count of 0 is "
                                      "reached at every budget)")):
        budgets = log_grid(pairs[by])
        what = "time" if by == "time_s" else "evaluations"
        step_plot(budgets, kb.traced_ecdf(pairs, budgets, by), path, xlabel,
                  "fraction of (row, target) pairs reached",
                  f"{problem}: fixed-target ECDF against {what}, targets 1e-1…1e-8", solver_of)
    return n, ""


def trace_lines(g: pd.DataFrame) -> pd.DataFrame:
    """The rows the convergence curves and data profiles draw: each solver's best configuration
    (kb.best_per_solver: the most ok rows, then the lowest median solve time), at most
    MAX_TRACE_LINES of them (the most ok rows first, then the lowest median time), with
    `config` set to its label."""
    best = kb.best_per_solver(g)
    if best.empty:
        return best
    score = []
    for label, x in best.groupby("label"):
        ok = x.loc[x["ok"], "solve_time_s"].dropna()
        score.append((-int(x["ok"].sum()), float(ok.median()) if len(ok) else math.inf, label))
    keep = [label for _, _, label in sorted(score)[:MAX_TRACE_LINES]]
    return best[best["label"].isin(keep)].assign(config=lambda d: d["label"])


def line_styles(labels, solver_of: dict) -> dict:
    """Each line's solver colour (as in every figure), and its own line style and marker by
    rank, so that lines tell apart without colour too."""
    styles = kbplot.style((c, solver_of[c]) for c in labels)
    for k, c in enumerate(labels):
        styles[c] = dict(styles[c], linestyle=kbplot.LINE_STYLES[k % len(kbplot.LINE_STYLES)],
                         marker=kbplot.MARKERS[k % len(kbplot.MARKERS)])
    return styles


def plot_convergence(lines: pd.DataFrame, tr: pd.DataFrame, path: Path, problem: str) -> str:
    """Best-so-far objective gap against time and against evaluations: median and quartile
    band per line over its traced rows. "" when drawn, else why not."""
    pts, _ = traced_rows(tr, lines)
    if pts.empty:
        return "no row of the lines drawn has a trace"
    feasible = pts[(pts["feasible"] == 1) & pts["objective_gap"].notna()]
    if feasible.empty:
        return "no trace of the lines drawn has a feasible point"
    labels = list(dict.fromkeys(lines.sort_values("config")["config"]))
    labels = [c for c in labels if c in set(pts["config"])]
    solver_of = solvers_of(lines)
    styles = line_styles(labels, solver_of)
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.8), sharey=True)
    for ax, by, xlabel in ((axes[0], "time_s", "time since the solve began, s"),
                           (axes[1], "evaluations", "function evaluations (cumulative)")):
        grid = log_grid(pts[by])
        curves = kb.convergence(pts, grid, by)
        for c in labels:
            q = curves[curves["config"] == c]
            finite = lambda v: np.where(np.isfinite(v), v, np.nan)
            st = styles[c]
            ax.plot(q["x"], finite(q["median"]), linewidth=1.4, markersize=3,
                    markevery=max(1, len(grid) // 10),
                    label=f"{c} ({int(q['rows'].iloc[0])} rows)" if ax is axes[0] else None, **st)
            ax.fill_between(q["x"], finite(q["q1"]), finite(q["q3"]), color=st["color"],
                            alpha=0.15, linewidth=0, gid=st["gid"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylabel(f"best-so-far objective gap (feasible points; clipped at {kb.GAP_FLOOR:g})")
    fig.suptitle(f"{problem}: convergence, median and quartiles over each configuration's "
                 f"traced rows", fontsize=10)
    handles, names = axes[0].get_legend_handles_labels()
    axes[1].legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    kbplot.save(fig, path)
    return ""


def fmt_taus(values) -> str:
    """The tolerances a set of rows was judged at, in words."""
    taus = sorted(set(float(v) for v in values))
    return ", ".join(f"{t:g}" for t in taus)


def plot_data_profile(lines: pd.DataFrame, tr: pd.DataFrame, path: Path, problem: str,
                      target: float) -> str:
    """Moré–Wild data profiles of the lines, at each row's target_gap and at
    kb.DATA_PROFILE_TOLERANCE. "" when drawn, else why not."""
    pts, _ = traced_rows(tr, lines)
    if pts.empty:
        return "no row of the lines drawn has a trace"
    labels = [c for c in dict.fromkeys(lines.sort_values("config")["config"])]
    styles = line_styles(labels, solvers_of(lines))
    own = kb.row_target(lines, target)
    own = own if isinstance(own, pd.Series) else pd.Series(own, index=lines.index)
    tolerances = ((None, f"τ = each row's target_gap ({fmt_taus(own)})"),
                  (kb.DATA_PROFILE_TOLERANCE, f"τ = {kb.DATA_PROFILE_TOLERANCE:g}"))
    n = pts.groupby(kb.ROW_KEY)["parameters"].first()
    e = pts["evaluations"].to_numpy(float)
    scale = float(n.min()) + 1 if len(n) else 1.0
    alphas = log_grid(np.r_[e[e > 0] / scale, e[e > 0] / (float(n.max()) + 1)])
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.8), sharey=True)
    for ax, (tol, title) in zip(axes, tolerances):
        prof = kb.data_profile(lines, pts, alphas, tolerance=tol, target=target)
        for c in labels:
            ax.step(alphas, prof[c], where="post", linewidth=1.4, markersize=3,
                    markevery=max(1, len(alphas) // 10),
                    label=c if ax is axes[0] else None, **styles[c])
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("α: evaluations / (n_p + 1), n_p the row's parameters")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("share of the configuration's rows solved")
    fig.suptitle(f"{problem}: data profiles (Moré–Wild) on evaluations", fontsize=10)
    handles, names = axes[0].get_legend_handles_labels()
    axes[1].legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    kbplot.save(fig, path)
    return ""


def trace_section(problem: str, g: pd.DataFrame, tr: pd.DataFrame | None, figs: Path,
                  target: float) -> list[str]:
    """The convergence curves and data profiles of a problem, or one line without traces."""
    s = ["### Convergence and data profiles (traces)", ""]
    if tr is None:
        return s + ["_No traces.csv beside the results: no convergence curves and no data "
                    "profiles, and the ECDF above is drawn from each row's end point._"]
    lines = trace_lines(g)
    pts, _ = traced_rows(tr, g)
    rows_traced = pts.groupby(kb.ROW_KEY).ngroups if len(pts) else 0
    final = pts[pts["final"] == 1]
    timed = final.merge(kb._key_frame(g).assign(timed=g["solve_time_s"].to_numpy()),
                        on=kb.ROW_KEY)
    ratio = (timed["time_s"] / timed["timed"]).replace([np.inf, -np.inf], np.nan).dropna()
    agreement = (f"; its final time over the row's timed median (solve_time_s): median "
                 f"{fmt(ratio.median(), 3)}, quartiles {fmt(ratio.quantile(0.25), 3)} and "
                 f"{fmt(ratio.quantile(0.75), 3)} over {len(ratio)} rows" if len(ratio) else "")
    s += [f"{rows_traced} of the {len(g)} rows have a trace (a row without an answer has "
          f"none); the traced replay ended at the timed row's answer (x_matches_row) on "
          f"{int((final['x_matches_row'] == 1).sum())} of them{agreement}.", ""]
    names = ", ".join(f"`{c}`" for c in dict.fromkeys(lines.sort_values("config")["config"]))
    chosen = (f"Lines: each solver's best configuration (the most ok rows, then the lowest "
              f"median solve time), at most {MAX_TRACE_LINES}: {names}.")
    stem = f"{problem}_convergence"
    why = plot_convergence(lines, tr, figs / f"{stem}.png", problem)
    s += ([skipped_line("convergence", stem, why), ""] if why else [
        f"![convergence](figures/{stem}.png)", "",
        f"Convergence (benchopt's figure): per line, over its rows with a trace, the median "
        f"(line) and the quartiles (band) of the best objective gap reached so far by a "
        f"feasible point, against the time since the solve began (the trace's clock, its "
        f"recording excluded) and against function evaluations, on a common log grid; a row "
        f"whose trace ended holds its final value; a gap at or below 0 is drawn at the floor "
        f"{kb.GAP_FLOOR:g}; a median or quartile is missing where more rows have no "
        f"feasible point yet. {chosen}", ""])
    stem = f"{problem}_data_profile"
    why = plot_data_profile(lines, tr, figs / f"{stem}.png", problem, target)
    s += ([skipped_line("data profile", stem, why), ""] if why else [
        f"![data profile](figures/{stem}.png)", "",
        f"Data profiles (Moré–Wild) on evaluations: per line, the share d(α) of its rows "
        f"whose trace reaches the tolerance τ (a feasible point with objective_gap ≤ τ) within "
        f"α·(n_p + 1) evaluations, n_p the row's number of parameters; left τ is each row's "
        f"target_gap, right {kb.DATA_PROFILE_TOLERANCE:g}. A row without a trace never "
        f"does; a closed form reaching it at 0 evaluations counts at every α. {chosen}", ""])
    return s


def skipped_line(what: str, stem: str, reason: str) -> str:
    """The one line that stands for a figure with nothing to draw."""
    return f"_Figure {what} (`figures/{stem}.png`) not drawn: {reason}._"


def accuracy_section(g: pd.DataFrame, problem: str, figs: Path) -> list[str]:
    metrics = [m for m in kb.truth_metrics(problem) if "metric_" + m in g]
    answered = g[g["objective"].notna()] if "objective" in g else g.iloc[0:0]
    h = answered[answered["noise_value"].notna()]
    if not metrics or h[["metric_" + m for m in metrics]].isna().all().all():
        return ["_No truth metrics for these rows (instances without ground truth, or a problem "
                "without truth metrics)._"]
    m = metrics[0]
    noises = sorted(h["noise_value"].unique())
    rows = []
    for config, x in h.groupby("config"):
        med = x.groupby("noise_value")["metric_" + m].median()
        rows.append([config] + [fmt(med.get(n, math.nan)) for n in noises])
    out = [f"Median `{m}` against the generator's truth, over every row with an answer "
           f"(whatever its verdict: how close the estimate is to the truth is not whether the "
           f"solver reached the optimum), by noise σ:", "",
           md_table(["solver"] + [f"σ = {n:g}" for n in noises], rows), ""]
    stem = f"{problem}_accuracy_vs_noise"
    medians = {config: x.groupby("noise_value")["metric_" + m].median().dropna()
               for config, x in h.groupby("config")}
    medians = {c: med for c, med in medians.items() if len(med)}
    if not medians:
        return out + [skipped_line("accuracy vs noise", stem, f"no row with an answer has a "
                                   f"{m} value")]
    solver_of = solvers_of(h)
    styles = kbplot.style((c, solver_of[c]) for c in medians)
    columns = 1 + (len(medians) - 1) // 22  # legend columns, beside the axes
    fig, ax = plt.subplots(figsize=(6.5 + 2.6 * columns, 4.8))
    for config, med in medians.items():
        ax.plot(med.index, np.maximum(med.values, 1e-17), label=config, markersize=4,
                linewidth=1.2, **styles[config])
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("noise σ")
    ax.set_ylabel(f"median {m} (rows with an answer)")
    ax.set_title(f"{problem}: estimation accuracy against the truth", loc="left")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=columns, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    kbplot.save(fig, figs / f"{stem}.png")
    return out + [f"![accuracy vs noise](figures/{stem}.png)"]


def plot_time_distribution(g: pd.DataFrame, path: Path, title: str) -> bool:
    """Box plots of the ok rows' solve times per configuration, coloured by solver; why not
    without such rows."""
    h = g[g["ok"] & g["solve_time_s"].notna()]
    if h.empty:
        return kbplot.skip("no ok row with a solve time")
    order = h.groupby("config")["solve_time_s"].median().sort_values().index
    solver_of = solvers_of(h)
    fig, ax = plt.subplots(figsize=(7.5, max(3.0, 0.28 * len(order) + 1)))
    boxes = ax.boxplot([h.loc[h["config"] == c, "solve_time_s"] for c in order], vert=False,
                       labels=list(order), showfliers=True, flierprops={"markersize": 2},
                       patch_artist=True, medianprops={"color": "k"})
    for config, box in zip(order, boxes["boxes"]):
        box.set_facecolor(kbplot.colour(solver_of[config]))
        box.set_gid(solver_of[config])
    ax.set_xscale("log")
    ax.set_xlabel("solve time per solve, s (median of the row's timed solves; ok rows)")
    ax.set_title(title)
    ax.tick_params(axis="y", labelsize=7)
    ax.grid(alpha=0.3, axis="x")
    kbplot.save(fig, path)
    return True


def no_plugin_note(problem: str) -> str:
    """Why a problem's section is the generic one only."""
    looked = kb.plugin_candidates(problem)
    where = (", ".join(f"`{kb.display_path(p)}`" for p in looked) if looked
             else "nothing (the id is not a plain folder name)")
    return (f"no analysis plug-in (looked for {where}): the generic section only, quality "
            f"measured by {', '.join(kb.DEFAULT_MAIN_METRICS)}, no truth metrics, no figures "
            f"of its own")


# The figures every problem section may draw: {problem}_{stem}.png.
PROBLEM_FIGURES = ("ecdf", "ecdf_evaluations", "profile", "convergence", "data_profile",
                   "accuracy_vs_noise", "times")


def problem_section(problem: str, g: pd.DataFrame, limit: float, figs: Path,
                    traces: pd.DataFrame | None = None,
                    target: float = kb.DEFAULT_TARGET_GAP) -> str:
    plugin = kb.plugin(problem)
    table_md, _ = problem_table(g, limit)
    s = [f"## {problem}", ""]
    for stem in PROBLEM_FIGURES:
        (figs / f"{problem}_{stem}.png").unlink(missing_ok=True)  # not this run's
    if plugin is None:
        s += [f"_{problem}: {no_plugin_note(problem)}._", ""]
    s += [f"Every solver configuration (solver, formulation, start) over the rows it ran. *ok*, "
         f"*inaccurate*, *wrong*: kinbench's verdicts; *other*: the solver's own stops "
         f"(max_iterations, failed, timeout, skipped, ...). *targets reached*: the share of "
         f"(instance, target) pairs, targets 1e-1 … 1e-8, whose feasible answer is within the "
         f"target of the best known objective. Times are charged the time limit ({limit:g} s) "
         f"where a row is not ok; *rel.* divides by the best. In brackets after *ok* and "
         f"*median time*: the 95 % percentile bootstrap interval ({kb.BOOTSTRAP_RESAMPLES} "
         f"resamples of the configuration's rows, seed {kb.BOOTSTRAP_SEED}). SGM: shifted "
         f"geometric mean "
         f"(shift {kb.DEFAULT_SHIFT_S * 1e6:g} µs). Quality metrics over the rows with an "
         f"answer (docs/csv-schema.md); objective_gap is to the best known value.", "",
         table_md, ""]
    tr = traced_rows(traces, g)[0] if traces is not None else None
    if tr is None:
        n, why = plot_ecdf(g, figs / f"{problem}_ecdf.png",
                           f"{problem}: runtime ECDF, targets 1e-1…1e-8")
        s += ([skipped_line("ECDF", f"{problem}_ecdf", why), ""] if why else
              [f"![ECDF](figures/{problem}_ecdf.png)", "",
               f"Runtime ECDF over the {n} instances that the configurations with the most "
               f"rows all ran: the fraction of (instance, target) pairs reached within each "
               f"time budget, from each row's end point (its solve time; without traces.csv "
               f"every target a row reaches is reached at that one time).", ""])
    else:
        n, why = plot_traced_ecdf(g, tr, (figs / f"{problem}_ecdf.png",
                                          figs / f"{problem}_ecdf_evaluations.png"), problem)
        s += ([skipped_line("fixed-target ECDF", f"{problem}_ecdf", why), ""] if why else
              [f"![fixed-target ECDF against time](figures/{problem}_ecdf.png)", "",
               f"![fixed-target ECDF against evaluations](figures/{problem}_ecdf_evaluations"
               f".png)", "",
               f"Fixed-target ECDFs (COCO's) over the {n} instances that the configurations "
               f"with the most rows all ran: the fraction of a configuration's (row, target) "
               f"pairs, targets 1e-1 … 1e-8, reached within each budget of time (first) and of "
               f"function evaluations (second). A pair is reached at the first point of the "
               f"row's trace that is feasible with an objective gap ≤ the target (its time_s "
               f"and evaluations; traces.csv); never reached where no point is, or the row has "
               f"no trace.", ""])
    n, why = plot_profile(g, figs / f"{problem}_profile.png", f"{problem}: performance profile")
    s += ([skipped_line("performance profile", f"{problem}_profile", why), ""] if why else
          [f"![performance profile](figures/{problem}_profile.png)", "",
           f"Performance profile over the {n} instances that the configurations with the most "
           f"rows all ran: the fraction solved (ok) within τ times the fastest; failures never "
           f"count.", ""])
    s += trace_section(problem, g, tr, figs, target) + [""]
    s += ["### Estimation accuracy", ""]
    s += accuracy_section(g, problem, figs) + [""]
    drawn = plot_time_distribution(g, figs / f"{problem}_times.png", f"{problem}: solve times")
    s += [figure_line("solve times", f"{problem}_times", drawn), ""]
    # The problem's own figures: one that finds nothing to draw writes no file, and the report
    # says which and why in one line.
    for stem, plot, caption in plugin.figures if plugin else []:
        path = figs / f"{stem}.png"
        path.unlink(missing_ok=True)  # a previous report's figure is not this run's
        try:
            drawn = plot(g, path)
        except Exception as e:  # the plug-in's own code: one line, not a traceback
            raise kb.PluginError(f"{kb.display_path(plugin.path)}: the figure {stem} raised "
                                 f"{kb.plugin_fault(e)}") from e
        if isinstance(drawn, str) or not drawn:
            path.unlink(missing_ok=True)  # not drawn: no file, whatever the function left
        elif not path.exists():
            drawn = kbplot.skip("the plug-in wrote no file")
        s += [figure_line(caption, stem, drawn), ""]
    return "\n".join(s)


def figure_line(caption: str, stem: str, drawn) -> str:
    """The report's line for a figure function's answer: True (drawn) is the image; a string
    says why nothing was drawn; False (or None) that no rows were there for it."""
    if isinstance(drawn, str):
        return skipped_line(caption, stem, str(drawn) or "nothing to draw")
    if drawn:
        return f"![{caption}](figures/{stem}.png)"
    return skipped_line(caption, stem, "no rows for it in this run")


# ------------------------------------------------------------------------------------------
# Scale: cost against size, from a separate run whose generated instances grow

# The sizes the fitted exponent is asked about (inclusive); a second fit takes every size.
SCALE_FIT_RANGE = (1e3, 1e5)


def read_scale(scale_dir: Path,
               max_bytes: int = kb.MAX_RESULTS_BYTES) -> tuple[pd.DataFrame, dict] | None:
    """The rows and meta.json of the scale run in scale_dir; None without its results.csv.
    Raises UnusableInput for what the section cannot use."""
    if scale_dir.exists() and not scale_dir.is_dir():
        raise kb.UnusableInput(f"--scale {scale_dir}: not a directory")
    if not os.path.lexists(scale_dir / "results.csv"):
        return None
    return kb.read_results(scale_dir, max_bytes)


def size_column(g: pd.DataFrame) -> str | None:
    """The generator parameter that is the size: the param_ column with the most distinct
    values in these rows (the first in column order on a tie); None without one."""
    best, most = None, 0
    for c in g.columns:
        if c.startswith("param_"):
            n = pd.to_numeric(g[c], errors="coerce").dropna().nunique()
            if n > most:
                best, most = c, n
    return best


def fmt_size(v: float) -> str:
    """A size as the tables print it: whole numbers in full (100000, not 1e+05)."""
    return f"{v:.0f}" if float(v).is_integer() and abs(v) < 1e15 else f"{v:g}"


def scale_labels(g: pd.DataFrame) -> pd.Series:
    """Each row's configuration (kb.config_name), with its solver_options where one
    configuration ran under several."""
    several = g.groupby("config")["solver_options"].transform("nunique") > 1
    options = g["solver_options"].replace("", "default options")
    return g["config"].where(~several, g["config"] + " [" + options + "]")


def row_cost(g: pd.DataFrame) -> pd.Series:
    """A row's cost: setup_time_s + solve_time_s (the median of its timed solves)."""
    setup = g["setup_time_s"].fillna(0.0) if "setup_time_s" in g else 0.0
    return g["solve_time_s"] + setup


def fit_exponent(sizes, times) -> float:
    """Least-squares slope of log10(time) against log10(size)."""
    x = np.log10(np.asarray(sizes, dtype=float))
    y = np.log10(np.asarray(times, dtype=float))
    dx = x - x.mean()
    return float(np.sum(dx * (y - y.mean())) / np.sum(dx * dx))


def scale_exponent(x: pd.DataFrame, size: str, lo: float = -math.inf,
                   hi: float = math.inf) -> tuple[float, list[float], str]:
    """The fitted exponent of these rows' ok rows with lo <= size <= hi, the sizes it used, and
    the reason it is NaN (fewer than two distinct sizes qualify)."""
    cost = row_cost(x)
    use = (x["ok"] & x[size].between(lo, hi) & (x[size] > 0) & np.isfinite(cost)
           & (cost > 0))
    sizes = sorted(x.loc[use, size].unique())
    if len(sizes) >= 2:
        return fit_exponent(x.loc[use, size], cost[use]), sizes, ""
    reason = (f"ok rows at one size only ({fmt_size(sizes[0])})" if sizes
              else "no ok row with a positive time")
    return math.nan, sizes, reason


def fmt_exponent(e: tuple[float, list[float], str]) -> str:
    """An exponent with the sizes it used, or n/a with the reason."""
    slope, sizes, reason = e
    if not np.isfinite(slope):
        return f"n/a: {reason}"
    return f"{slope:.2f} ({', '.join(fmt_size(s) for s in sizes)})"


def scale_cell(x: pd.DataFrame) -> str:
    """Median cost (median iterations) over the ok rows of one configuration and size, with the
    share ok where not all are; the most frequent status where none is; n/a without rows."""
    if x.empty:
        return kbplot.MISSING
    ok = x[x["ok"]]
    if ok.empty:
        counts = x["status"].value_counts()
        return max(counts.index, key=lambda s: (counts[s], -kb.STATUSES.index(s)))
    cell = fmt_time(float(row_cost(ok).median()))
    iterations = ok["iterations"].median() if "iterations" in ok else math.nan
    if np.isfinite(iterations):
        cell += f" ({iterations:g})"
    if len(ok) < len(x):
        cell += f", {len(ok)}/{len(x)} ok"
    return cell


def ok_medians(g: pd.DataFrame, size: str) -> pd.DataFrame:
    """Median cost of the ok rows (finite, positive), configuration × size; NaN where none."""
    cost = row_cost(g)
    use = g["ok"] & np.isfinite(cost) & (cost > 0)
    h = g[use].assign(cost=cost[use])
    if h.empty:
        return pd.DataFrame(index=pd.Index([], name="label"))
    return h.groupby(["label", size])["cost"].median().unstack()


def legend_label(label: str, fitted: tuple, overall: tuple) -> str:
    """`configuration (slope s)`: the exponent over SCALE_FIT_RANGE, else over all sizes."""
    if np.isfinite(fitted[0]):
        return f"{label} (slope {fitted[0]:.2f})"
    if np.isfinite(overall[0]):
        return f"{label} (slope {overall[0]:.2f}, all sizes)"
    return f"{label} (no slope)"


def plot_scale(g: pd.DataFrame, size: str, exps: dict, path: Path, title: str) -> bool:
    """Log–log median ok cost against size, one line per configuration, one colour per solver;
    False (nothing drawn) when no configuration has an ok row."""
    med = ok_medians(g, size)
    if med.empty:
        return False
    solver_of = g.groupby("label")["solver"].first()
    labels = [c for c in dict.fromkeys(g["label"]) if c in med.index]
    styles = kbplot.style((c, solver_of[c]) for c in labels)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for label in labels:
        row = med.loc[label].dropna()
        ax.plot(row.index, row.values, markersize=4, linewidth=1.3,
                label=legend_label(label, *exps[label]), **styles[label])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"size: {size}")
    ax.set_ylabel("median cost, s (setup + solve; ok rows)")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    kbplot.save(fig, path)
    return True


def scale_sentence(problem: str, size: str, exps: dict, med: pd.DataFrame) -> str:
    """Which configuration grows slowest, and which is fastest at the largest size with an ok
    row; in words where either is missing."""
    lo, hi = (fmt_size(v) for v in SCALE_FIT_RANGE)
    fitted = {c: e[0][0] for c, e in exps.items() if np.isfinite(e[0][0])}
    if fitted:
        best = min(fitted, key=lambda c: (fitted[c], c))
        first = (f"the smallest exponent over `{size}` {lo} to {hi} is that of `{best}`, "
                 f"{fitted[best]:.2f}")
    else:
        first = (f"no configuration has an exponent over `{size}` {lo} to {hi} (none has ok "
                 f"rows at two sizes in that range)")
    sizes = [s for s in med.columns if med[s].notna().any()]
    if not sizes:
        second = "no configuration has an ok row at any size"
    else:
        top = max(sizes)
        there = med[top].dropna()
        fastest = min(there.index, key=lambda c: (there[c], c))
        others = (f", of the {len(there)} configurations with an ok row there" if len(there) > 1
                  else ", the only configuration with an ok row there")
        second = (f"at the largest size with an ok row (`{size}` = {fmt_size(top)}) the fastest "
                  f"is `{fastest}`, {fmt_time(there[fastest])} (median){others}")
    return f"**{problem}:** {first}; {second}."


def scale_problem(problem: str, g: pd.DataFrame, figs: Path) -> str:
    """One problem of the scale run: the cost table, the exponents, the figure, the sentence."""
    s = [f"### {problem}", ""]
    size = size_column(g)
    if size is None:
        return "\n".join(s + [f"_{problem}: no generator parameter in these rows (instance "
                              f"files only): no size to plot against._"])
    unsized = int(g[size].isna().sum())
    g = g[g[size].notna()].assign(label=lambda h: scale_labels(h))
    sizes = sorted(g[size].unique())
    labels = list(dict.fromkeys(g["label"]))
    s += [f"Size: `{size}`, the generator parameter with the most distinct values in these rows "
          f"({len(sizes)} values)" + (f"; {unsized} rows without it left out." if unsized else "."), ""]
    rows = [[c] + [scale_cell(g[(g["label"] == c) & (g[size] == v)]) for v in sizes]
            for c in labels]
    s += [md_table(["configuration"] + [fmt_size(v) for v in sizes], rows), ""]
    lo, hi = SCALE_FIT_RANGE
    exps = {c: (scale_exponent(g[g["label"] == c], size, lo, hi),
                scale_exponent(g[g["label"] == c], size)) for c in labels}
    s += [md_table(["configuration", f"exponent, sizes {fmt_size(lo)} to {fmt_size(hi)}",
                    "exponent, all sizes with ok rows"],
                   [[c, fmt_exponent(a), fmt_exponent(b)] for c, (a, b) in exps.items()]), ""]
    stem = f"scale_{problem}"
    (figs / f"{stem}.png").unlink(missing_ok=True)  # not this run's
    if plot_scale(g, size, exps, figs / f"{stem}.png", f"{problem}: cost against size"):
        s += [f"![cost against size](figures/{stem}.png)", ""]
    else:
        s += [skipped_line("cost against size", stem, f"no configuration of {problem} has an "
                           f"ok row"), ""]
    s.append(scale_sentence(problem, size, exps, ok_medians(g, size)))
    return "\n".join(s)


def scale_section(scale: tuple[pd.DataFrame, dict] | None, where: Path, figs: Path) -> str:
    """## Scale: per problem of the scale run, cost against size; one line without the run."""
    s = ["## Scale: cost against size", ""]
    if scale is None:
        return "\n".join(s + [f"_No {where / 'results.csv'}: no scale run to report._"])
    frame, meta = scale
    if frame.empty:
        return "\n".join(s + [f"_{where / 'results.csv'} holds no rows._"])
    limit = meta.get("time_limit_s")
    lo, hi = (fmt_size(v) for v in SCALE_FIT_RANGE)
    s += [f"From the separate run in `{where}` (suite `{meta.get('suite', {}).get('name', '?')}`, "
          f"{len(frame)} rows, time limit {fmt(limit, 3) if limit is not None else '?'} s per "
          f"solve), each row one solve of one generated instance. Per problem, the size is the "
          f"generator parameter with the most distinct values. A cell is the median cost "
          f"(setup_time_s + solve_time_s, the latter the median of the row's timed solves) over "
          f"the ok rows of that configuration and size, the median iterations in parentheses, "
          f"and the share of ok rows where not all are; where no row is ok, the status that "
          f"occurred most; {kbplot.MISSING}: no row at that size. The exponent is the "
          f"least-squares slope of log10(cost) against log10(size) over the ok rows, first those "
          f"with sizes {lo} to {hi} (inclusive), then all; the sizes it used follow it. Colours "
          f"are the solvers', as in every figure of this report; the line style tells one "
          f"solver's configurations apart.", ""]
    for p in dict.fromkeys(frame["problem"]):
        s += [scale_problem(p, frame[frame["problem"] == p], figs), ""]
    return "\n".join(s).rstrip("\n")


# What one report draws at most (each problem is a section of figures, each configuration a
# line of them; a real run has 3 problems and up to ~60 configurations of one): beyond, the
# report would take hours and figures of tens of thousands of pixels, so it is refused.
MAX_PROBLEMS = 100
MAX_CONFIGURATIONS = 300


def check_drawable(frame: pd.DataFrame, path: Path) -> None:
    """UnusableInput where the rows of `path` hold more problems or configurations of one
    problem than a report draws."""
    problems = frame["problem"].nunique()
    if problems > MAX_PROBLEMS:
        raise kb.UnusableInput(f"{path}: {problems} problems, more than the {MAX_PROBLEMS} a "
                               f"report draws")
    configs = frame.groupby("problem")["config"].nunique() if len(frame) else pd.Series([0])
    if configs.max() > MAX_CONFIGURATIONS:
        raise kb.UnusableInput(f"{path}: {configs.max()} solver configurations of problem "
                               f"{configs.idxmax()}, more than the {MAX_CONFIGURATIONS} a "
                               f"report draws")


class OutputError(Exception):
    """An --out that cannot be written: one line, exit 2."""


class Staging:
    """Where the report is written first: a temporary directory (beside --out, or inside it
    when it exists), moved into --out only once REPORT.md and every figure are complete. On
    any failure it is removed, and --out is as it was."""

    def __init__(self, out: Path):
        self.out = out
        try:
            if out.exists() or out.is_symlink():
                if not out.is_dir():
                    raise OutputError(f"--out {out}: not a directory")
                for name, is_dir in (("REPORT.md", False), ("figures", True)):
                    q = out / name
                    if (q.exists() or q.is_symlink()) and q.is_dir() != is_dir:
                        raise OutputError(f"{q}: {'not ' if is_dir else ''}a directory")
                base = out
            else:
                base = out.parent
                while not (base.exists() or base.is_symlink()) and base != base.parent:
                    base = base.parent
                if not base.is_dir():
                    raise OutputError(f"--out {out}: {base} is not a directory")
            self.tmp = Path(tempfile.mkdtemp(prefix=".report-tmp-", dir=base))
            umask = os.umask(0o022)
            os.umask(umask)
            os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp's 0700 is not what --out would be
        except OSError as e:
            raise OutputError(f"--out {out}: cannot be written ({e.strerror or e})") from None
        self.report = self.tmp / "REPORT.md"
        self.figs = self.tmp / "figures"
        self.figs.mkdir()

    def commit(self, stems) -> None:
        """Move the report into --out: each figure of `stems` this run drew replaces the one
        there, each it did not draw is removed there (not this run's), REPORT.md last."""
        out = self.out
        if not (out.exists() or out.is_symlink()):
            out.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.tmp, out)
            return
        figs = out / "figures"
        figs.mkdir(exist_ok=True)
        for stem in sorted(stems):
            src, dst = self.figs / f"{stem}.png", figs / f"{stem}.png"
            if src.exists():
                self.move(src, dst)
            else:
                dst.unlink(missing_ok=True)
        self.move(self.report, out / "REPORT.md")
        shutil.rmtree(self.tmp)

    @staticmethod
    def move(src: Path, dst: Path) -> None:
        """Rename src to dst; where dst is on another file system (a symlinked figures/), copy
        it beside dst first and rename that, so dst is never half a file."""
        try:
            os.replace(src, dst)
        except OSError as e:
            if e.errno != errno.EXDEV:
                raise
            part = dst.with_name(f".{dst.name}.{os.getpid()}.part")
            try:
                shutil.copyfile(src, part)
                os.replace(part, dst)
            finally:
                part.unlink(missing_ok=True)

    def discard(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)



def figure_stems(problems, scale_problems) -> set[str]:
    """Every figure file stem this report may write: the problems' own and their plug-ins',
    the Scale section's."""
    stems = {f"{p}_{s}" for p in problems for s in PROBLEM_FIGURES}
    for p in problems:
        plugin = kb.plugin(p)
        stems |= {stem for stem, _, _ in plugin.figures} if plugin else set()
    return stems | {f"scale_{p}" for p in scale_problems}


def traces_note(traces: pd.DataFrame | None, frame: pd.DataFrame) -> str:
    """What the report draws from traces.csv, or that there is none."""
    if traces is None:
        return ("_No traces.csv beside the results: the ECDFs are drawn from each row's end "
                "point (its solve time), and the convergence curves and data profiles are "
                "omitted._")
    pts, orphans = traced_rows(traces, frame)
    rows = pts.groupby(kb.ROW_KEY).ngroups if len(pts) else 0
    text = (f"traces.csv: {len(traces)} points of {rows} rows' traced replays (an untimed "
            f"solve of the row after its timed repeats, from the same start; docs/csv-schema.md)."
            f" Per problem: fixed-target ECDFs against time and evaluations, convergence "
            f"curves and data profiles from them.")
    if orphans:
        text += (f" Left out: {orphans} trace lines of no row of results.csv (by the row "
                 f"key).")
    return text


def render(frame: pd.DataFrame, meta: dict, scale, scale_arg, anchors, reproduction,
           figs: Path, traces: pd.DataFrame | None = None) -> tuple[str, str]:
    """REPORT.md's text, with its figures drawn into figs, and the line that says so."""
    limit = float(meta.get("time_limit_s", kb.DEFAULT_TIME_LIMIT_S))
    # One colour per solver in every figure of the report, the scale run's included.
    kbplot.set_palette(set(frame["solver"]) | (set(scale[0]["solver"]) if scale else set()))
    scaling = [scale_section(scale, Path(scale_arg), figs), ""] if scale_arg else []
    if frame.empty:
        # A CSV kinbench writes can hold no rows (a run interrupted before its first): a report
        # that says so, not a refusal.
        return "\n".join([
            "# kinbench report", "", machine_section(meta), "",
            "_The results CSV holds no rows (a run interrupted or stopped before its first row;"
            " `kinbench run --resume` continues it)._", ""] + scaling), "(no rows)"
    problems = list(dict.fromkeys(frame["problem"]))
    advice = [recommendation(p, frame[frame["problem"] == p], limit) for p in problems]
    target = float(meta.get("target_gap", kb.DEFAULT_TARGET_GAP))
    sections = [problem_section(p, frame[frame["problem"] == p], limit, figs, traces, target)
                for p in problems]
    report = ["# kinbench report", "", machine_section(meta), "", "## Which method to use", "",
              "Derived from this run: per problem (and per regime where generated instances "
              "come with and without noise), the configuration that reached the reference most "
              "often, the fastest among those within one point of it.", "",
              "\n".join(advice), "", "## Verdicts and references", "",
              verdict_section(frame, meta), "",
              "## Reproduction of the papers' printed figures", "",
              reproduction_section(reproduction), "",
              "## Framework overhead", "", overhead_section(anchors), "",
              "## Traces", "", traces_note(traces, frame), ""] + sections
    if scaling:
        report += [""] + scaling
    return "\n".join(report) + "\n", f"and {len(list(figs.glob('*.png')))} figures"


def main(argv=None) -> int:
    ap = kb.ArgumentParser(prog="report.py", description=__doc__,
                           formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("results", help="directory with results.csv and meta.json")
    ap.add_argument("--out", required=True, help="directory for REPORT.md and figures/")
    ap.add_argument("--scale", metavar="DIR",
                    help="results directory of a scale run: adds the section Scale")
    kb.add_max_input_option(ap)
    args = ap.parse_args(argv)
    results = Path(args.results)
    max_bytes = kb.max_input_bytes(args)
    # Everything is read and checked before anything is written.
    try:
        frame, meta = kb.read_results(results, max_bytes)
        check_drawable(frame, results / "results.csv")
        scale = read_scale(Path(args.scale), max_bytes) if args.scale is not None else None
        if scale is not None:
            check_drawable(scale[0], Path(args.scale) / "results.csv")
        traces = kb.read_traces(results / "traces.csv", max_bytes * kb.TRACE_BYTES_FACTOR,
                                optional=True)
        anchors = kb.read_anchors(results)
        reproduction = kb.read_reproduction(results)
        problems = list(dict.fromkeys(frame["problem"]))
        missing = [p for p in problems if kb.plugin(p) is None]
    except (kb.UnusableInput, kb.PluginError) as e:
        print(f"report.py: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        staging = Staging(out)
    except OutputError as e:
        print(f"report.py: {e}", file=sys.stderr)
        return 2
    if args.scale is not None and scale is None:
        print(f"report.py: {Path(args.scale) / 'results.csv'}: no such file; the Scale "
              f"section says so", file=sys.stderr)
    for p in missing:
        print(f"report.py: {p}: {no_plugin_note(p)}", file=sys.stderr)
    try:
        text, drawn = render(frame, meta, scale, args.scale, anchors, reproduction,
                             staging.figs, traces)
        staging.report.write_text(text)
        stems = figure_stems(problems if len(frame) else [],
                             dict.fromkeys(scale[0]["problem"]) if scale else [])
        staging.commit(stems)
    except kb.PluginError as e:
        print(f"report.py: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"report.py: --out {out}: cannot be written ({e.strerror or e})", file=sys.stderr)
        return 2
    finally:
        staging.discard()
    print(f"report.py: wrote {out / 'REPORT.md'} {drawn}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(kb.script_main(main))
