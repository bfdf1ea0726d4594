#!/usr/bin/env python3
"""kinbench report: RESULTS_DIR (results.csv, meta.json, reproduction.csv) -> REPORT.md + PNGs.

    python3 analysis/report.py results --out results

Reads only the CSVs and meta.json. Sections: the machine; which method to use per problem
(derived from this run's numbers); the verdicts and the references they are judged against;
the reproduction of every printed figure; per problem a solver table (share of each verdict,
charged times, objective gap to the best known value), a COCO-style runtime ECDF over the
targets 1e-1 ... 1e-8, a Dolan–Moré performance profile, estimation accuracy against the
truth (a different question from solver success), solve-time distributions and the problem's
own figure where its rows are there (rigid_correction: the objective gap of 3-marker answers
against noise; circle_fit: endpoint error and RMS distance against the arc's sweep; stewart_fk:
success against the starting point's distance).

Exit codes: 0 the report was written, 2 unusable input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# Up to 20 distinguishable lines (the default cycle repeats after 10).
plt.rcParams["axes.prop_cycle"] = plt.cycler(color=plt.get_cmap("tab20").colors)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kbanalysis as kb  # noqa: E402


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


def machine_section(meta: dict) -> str:
    if not meta:
        return "_No meta.json beside the results: machine and build unknown._"
    git = meta.get("git", {})
    v = meta.get("versions", {})
    cpu = meta.get("cpu", {})
    suite = meta.get("suite", {})
    wall = meta.get("wall_time_s")
    lines = [
        f"* suite `{suite.get('name', '?')}` ({suite.get('hash', '?')}), "
        f"{meta.get('rows_written', '?')} rows, status {meta.get('status', '?')}, "
        f"wall time {fmt(wall, 3) if isinstance(wall, (int, float)) else '?'} s, "
        f"started {meta.get('started', '?')}",
        f"* commit `{str(git.get('commit'))[:12]}`{' (dirty tree)' if git.get('dirty') else ''}, "
        f"{meta.get('compiler', '?')}, `{str(meta.get('flags', '')).strip()}`, "
        f"{meta.get('build_type', '?')}",
        f"* Eigen {v.get('eigen', '?')}, Ceres {v.get('ceres', '?')}, NLopt {v.get('nlopt', '?')}, "
        f"Ipopt {v.get('ipopt', '?')}",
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
            improved = int((kb.best_known(cases, meta.get("target_gap", 1e-6)) < reference).sum())
        if r:
            ref_rows.append([p, str(r.get("instances", "?")), str(r.get("certified", "?")),
                             fmt_time(r.get("mean_time_s", math.nan)),
                             fmt_time(r.get("max_time_s", math.nan)),
                             fmt_time(r.get("total_time_s", math.nan)), str(improved)])
        else:
            ref_rows.append([p, str(cases["case"].nunique()), "?", "–", "–", "–", str(improved)])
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


# ------------------------------------------------------------------------------------------
# Which method to use

def regimes(g: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """Where a problem has generated rows both without and with noise, exact and noisy data
    are separate questions; otherwise all its rows are one."""
    noise = g["noise_value"]
    exact, noisy = g[noise == 0], g[noise > 0]
    if len(exact) and len(noisy):
        return [("exact data (noise 0)", exact), ("noisy data", noisy)]
    return [("all instances", g)]


def candidates(table: pd.DataFrame, g: pd.DataFrame) -> pd.DataFrame:
    """The configurations that ran on (nearly) every case of these rows: a recommendation must
    not rest on a subset."""
    per = g.groupby("config")["case"].nunique()
    keep = per[per >= 0.9 * per.max()].index
    return table[table["config"].isin(keep)]


def recommendation(problem: str, g: pd.DataFrame, limit: float) -> str:
    lines = []
    for label, rows in regimes(g):
        table = kb.summary_table(rows, limit)
        best = kb.recommend(candidates(table, rows))
        if best is None:
            lines.append(f"* **{problem}, {label}:** no configuration reached the reference "
                         f"on any of its {rows['case'].nunique()} instances.")
            continue
        text = (f"* **{problem}, {label}: use `{best['config']}`.** It reached the reference "
                f"(`ok`) on {pct(best['success'])} of its {int(best['rows'])} rows "
                f"(inaccurate {pct(best['inaccurate'])}, wrong {pct(best['wrong'])}) in a median "
                f"{fmt_time(best['median_time_s'])}; median objective gap "
                f"{fmt(best['objective_gap_median'])}.")
        others = candidates(table, rows)
        others = others[others["config"] != best["config"]]
        if len(others):
            second = kb.recommend(others)
            if second is not None:
                text += (f" Next: `{second['config']}`, ok on {pct(second['success'])}, at "
                         f"{fmt(second['sgm_time_s'] / best['sgm_time_s'], 3)}× its time "
                         f"(shifted geometric means, failures charged the time limit).")
        paper = table[table["config"] == "paper"]
        if len(paper) and best["config"] != "paper":
            p = paper.iloc[0]
            text += (f" The paper's method (`paper`): ok {pct(p['success'])}, inaccurate "
                     f"{pct(p['inaccurate'])}, wrong {pct(p['wrong'])}, other (failed, "
                     f"skipped, ...) {pct(p['other'])}; median objective gap "
                     f"{fmt(p['objective_gap_median'])}.")
        lines.append(text)
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Per problem

def problem_table(g: pd.DataFrame, limit: float) -> tuple[str, pd.DataFrame]:
    t = kb.summary_table(g, limit)
    problem = g["problem"].iloc[0]
    metrics = kb.MAIN_METRICS.get(problem, ["objective_gap"])
    reached = {c: float(np.mean([kb.reached(x, tau).mean() for tau in kb.TARGETS]))
               for c, x in g.groupby("config")}
    header = ["solver", "rows", "ok", "inaccurate", "wrong", "other", "targets reached",
              "median time", "rel.", "SGM time", "rel."]
    for m in metrics:
        header += [f"{m} median", f"{m} p95"]
    rows = []
    for _, r in t.iterrows():
        row = [r["config"], str(r["rows"]), pct(r["success"]), pct(r["inaccurate"]),
               pct(r["wrong"]), pct(r["other"]), pct(reached.get(r["config"], math.nan)),
               fmt_time(r["median_time_s"]), f"{r['median_rel']:.3g}", fmt_time(r["sgm_time_s"]),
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_profile(g: pd.DataFrame, path: Path, title: str) -> int:
    h = common_cases(g)
    taus, prof = kb.performance_profile(h)
    step_plot(taus, prof, path, "τ: within this factor of the fastest on the instance",
              "fraction of instances solved (status ok)", title)
    return h["case"].nunique()


def plot_ecdf(g: pd.DataFrame, path: Path, title: str) -> int:
    h = common_cases(g)
    times = h["solve_time_s"].replace([np.inf, -np.inf], np.nan).dropna()
    times = times[times > 0]
    lo = times.min() / 2 if len(times) else 1e-7
    hi = times.max() * 2 if len(times) else 1.0
    budgets = np.logspace(math.log10(lo), math.log10(hi), 200)
    step_plot(budgets, kb.ecdf(h, budgets), path, "time budget, s (each row's solve time)",
              "fraction of (instance, target) pairs reached", title)
    return h["case"].nunique()


def accuracy_section(g: pd.DataFrame, problem: str, figs: Path) -> list[str]:
    metrics = [m for m in kb.TRUTH_METRICS.get(problem, []) if "metric_" + m in g]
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
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for config, x in h.groupby("config"):
        med = x.groupby("noise_value")["metric_" + m].median()
        ax.plot(med.index, np.maximum(med.values, 1e-17), marker="o", label=config)
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("noise σ")
    ax.set_ylabel(f"median {m} (rows with an answer)")
    ax.set_title(f"{problem}: estimation accuracy against the truth")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(figs / f"{problem}_accuracy_vs_noise.png", dpi=110)
    plt.close(fig)
    return out + [f"![accuracy vs noise](figures/{problem}_accuracy_vs_noise.png)"]


def plot_time_distribution(g: pd.DataFrame, path: Path, title: str) -> bool:
    h = g[g["ok"] & g["solve_time_s"].notna()]
    if h.empty:
        return False
    order = h.groupby("config")["solve_time_s"].median().sort_values().index
    fig, ax = plt.subplots(figsize=(7.5, max(3.0, 0.28 * len(order) + 1)))
    ax.boxplot([h.loc[h["config"] == c, "solve_time_s"] for c in order], vert=False,
               labels=list(order), showfliers=True, flierprops={"markersize": 2})
    ax.set_xscale("log")
    ax.set_xlabel("solve time per solve, s (median of the row's timed solves; ok rows)")
    ax.set_title(title)
    ax.tick_params(axis="y", labelsize=7)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_circle_sweep(g: pd.DataFrame, path: Path) -> bool:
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def init_factor(init: str) -> float:
    if init.startswith("truth-perturbed"):
        _, _, f = init.partition(":")
        try:
            return float(f) if f else 1.0
        except ValueError:
            return math.nan
    return math.nan


def plot_stewart_init(g: pd.DataFrame, path: Path) -> bool:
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_rigid_gap(g: pd.DataFrame, path: Path) -> bool:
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# Problem-specific figures: (file stem, function, caption); a function that finds none of its
# rows draws nothing and the report says so.
SPECIAL_FIGURES = {
    "rigid_correction": ("rigid_correction_gap", plot_rigid_gap, "objective gap, 3 markers"),
    "circle_fit": ("circle_fit_sweep", plot_circle_sweep, "sweep"),
    "stewart_fk": ("stewart_fk_init_distance", plot_stewart_init, "init distance"),
}


def problem_section(problem: str, g: pd.DataFrame, limit: float, figs: Path) -> str:
    table_md, _ = problem_table(g, limit)
    s = [f"## {problem}", "",
         f"Every solver configuration (solver, formulation, start) over the rows it ran. *ok*, "
         f"*inaccurate*, *wrong*: kinbench's verdicts; *other*: the solver's own stops "
         f"(max_iterations, failed, timeout, skipped, ...). *targets reached*: the share of "
         f"(instance, target) pairs, targets 1e-1 … 1e-8, whose feasible answer is within the "
         f"target of the best known objective. Times are charged the time limit ({limit:g} s) "
         f"where a row is not ok; *rel.* divides by the best. SGM: shifted geometric mean "
         f"(shift {kb.DEFAULT_SHIFT_S * 1e6:g} µs). Quality metrics over the rows with an "
         f"answer (docs/csv-schema.md); objective_gap is to the best known value.", "",
         table_md, ""]
    n = plot_ecdf(g, figs / f"{problem}_ecdf.png", f"{problem}: runtime ECDF, targets 1e-1…1e-8")
    s += [f"![ECDF](figures/{problem}_ecdf.png)", "",
          f"Runtime ECDF over the {n} instances that the configurations with the most rows all "
          f"ran: the fraction of (instance, target) pairs reached within each time budget.", ""]
    n = plot_profile(g, figs / f"{problem}_profile.png", f"{problem}: performance profile")
    s += [f"![performance profile](figures/{problem}_profile.png)", "",
          f"Performance profile over the same {n} instances: the fraction solved (ok) within τ "
          f"times the fastest; failures never count.", "", "### Estimation accuracy", ""]
    s += accuracy_section(g, problem, figs) + [""]
    if plot_time_distribution(g, figs / f"{problem}_times.png", f"{problem}: solve times"):
        s += [f"![solve times](figures/{problem}_times.png)", ""]
    if problem in SPECIAL_FIGURES:
        stem, plot, caption = SPECIAL_FIGURES[problem]
        if plot(g, figs / f"{stem}.png"):
            s += [f"![{caption}](figures/{stem}.png)", ""]
        else:
            s += [f"_No rows for the {caption} figure in this run._", ""]
    return "\n".join(s)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("results", help="directory with results.csv and meta.json")
    ap.add_argument("--out", required=True, help="directory for REPORT.md and figures/")
    args = ap.parse_args(argv)
    results = Path(args.results)
    if not (results / "results.csv").exists():
        print(f"report.py: {results / 'results.csv'}: no such file", file=sys.stderr)
        return 2
    try:
        frame, meta = kb.read_results(results)
    except kb.UnusableInput as e:
        print(f"report.py: {e}", file=sys.stderr)
        return 2
    limit = float(meta.get("time_limit_s", 10.0))
    out = Path(args.out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    if frame.empty:
        # A CSV kinbench writes can hold no rows (a run interrupted before its first): a report
        # that says so, not a refusal.
        (out / "REPORT.md").write_text("\n".join([
            "# kinbench report", "", machine_section(meta), "",
            "_The results CSV holds no rows (a run interrupted or stopped before its first row;"
            " `kinbench run --resume` continues it)._", ""]))
        print(f"report.py: wrote {out / 'REPORT.md'} (no rows)", file=sys.stderr)
        return 0

    problems = list(dict.fromkeys(frame["problem"]))
    advice = [recommendation(p, frame[frame["problem"] == p], limit) for p in problems]
    sections = [problem_section(p, frame[frame["problem"] == p], limit, figs) for p in problems]
    report = ["# kinbench report", "", machine_section(meta), "", "## Which method to use", "",
              "Derived from this run: per problem (and per regime where generated instances "
              "come with and without noise), the configuration that reached the reference most "
              "often, the fastest among those within one point of it.", "",
              "\n".join(advice), "", "## Verdicts and references", "",
              verdict_section(frame, meta), "",
              "## Reproduction of the papers' printed figures", "",
              reproduction_section(kb.read_reproduction(results)), ""] + sections
    (out / "REPORT.md").write_text("\n".join(report) + "\n")
    print(f"report.py: wrote {out / 'REPORT.md'} and {len(list(figs.glob('*.png')))} figures",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
