#!/usr/bin/env python3
"""kinbench report: RESULTS_DIR (results.csv, meta.json, reproduction.csv) -> REPORT.md + PNGs.

    python3 analysis/report.py results --out results

Reads only the CSVs and meta.json. Sections: the machine; which method to use per problem;
the reproduction of every printed figure; per problem a solver table, a Dolan–Moré
performance profile, accuracy against noise, solve-time distributions and the problem's own
figure (rigid_correction: the paper's excess F0; circle_fit: endpoint error and RMS distance
against the arc's sweep; stewart_fk: success against the starting point's distance).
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

PROBLEMS = ["rigid_correction", "circle_fit", "stewart_fk"]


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


def md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def machine_section(meta: dict) -> str:
    git = meta.get("git", {})
    v = meta.get("versions", {})
    cpu = meta.get("cpu", {})
    suite = meta.get("suite", {})
    lines = [
        f"* suite `{suite.get('name', '?')}` ({suite.get('hash', '?')}), "
        f"{meta.get('rows_written', '?')} rows, status {meta.get('status', '?')}, "
        f"wall time {meta.get('wall_time_s', math.nan):.0f} s, started {meta.get('started', '?')}",
        f"* commit `{str(git.get('commit'))[:12]}`{' (dirty tree)' if git.get('dirty') else ''}, "
        f"{meta.get('compiler', '?')}, `{meta.get('flags', '').strip()}`, "
        f"{meta.get('build_type', '?')}",
        f"* Eigen {v.get('eigen', '?')}, Ceres {v.get('ceres', '?')}, NLopt {v.get('nlopt', '?')}, "
        f"Ipopt {v.get('ipopt', '?')}",
        f"* {cpu.get('model', '?')}, {cpu.get('cores', '?')} cores, governor "
        f"{cpu.get('governor') or 'not exposed'}, {meta.get('os', '?')}; "
        f"{meta.get('jobs', {}).get('workers', '?')} worker(s), "
        f"{meta.get('repeats', '?')} timed solves per row after one warm-up (median reported)",
    ]
    return "\n".join(lines)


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


def problem_table(g: pd.DataFrame, limit: float) -> tuple[str, pd.DataFrame]:
    t = kb.summary_table(g, limit)
    metrics = kb.MAIN_METRICS[g["problem"].iloc[0]]
    header = ["solver", "rows", "ok", "median time", "rel.", "SGM time", "rel."]
    for m in metrics:
        header += [f"{m} median", f"{m} p95"]
    rows = []
    for _, r in t.iterrows():
        row = [r["config"], str(r["rows"]), f"{100 * r['success']:.0f} %",
               fmt_time(r["median_time_s"]), f"{r['median_rel']:.3g}", fmt_time(r["sgm_time_s"]),
               f"{r['sgm_rel']:.3g}"]
        for m in metrics:
            row += [fmt(r[m + "_median"]), fmt(r[m + "_p95"])]
        rows.append(row)
    return md_table(header, rows), t


def profile_cases(g: pd.DataFrame) -> pd.DataFrame:
    """The configurations that ran on the most cases, restricted to their common cases."""
    per = g.groupby("config")["case"].nunique()
    keep = per[per == per.max()].index
    h = g[g["config"].isin(keep)]
    common = set.intersection(*(set(x["case"]) for _, x in h.groupby("config")))
    return h[h["case"].isin(common)]


def plot_profile(g: pd.DataFrame, path: Path, title: str) -> int:
    h = profile_cases(g)
    taus, prof = kb.performance_profile(h)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    order = sorted(prof, key=lambda c: -np.trapz(prof[c], np.log(taus)))
    for c in order:
        ax.step(taus, prof[c], where="post", label=c, linewidth=1.4)
    ax.set_xscale("log")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("τ: within this factor of the fastest on the instance")
    ax.set_ylabel("fraction of instances solved (status ok)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return h["case"].nunique()


def plot_accuracy_vs_noise(g: pd.DataFrame, metric: str, path: Path, title: str,
                           configs: list[str] | None = None) -> None:
    h = g[g["noise_value"].notna() & g["ok"]]
    if configs:
        h = h[h["config"].isin(configs)]
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for c, x in h.groupby("config"):
        m = x.groupby("noise_value")["metric_" + metric].median()
        ax.plot(m.index, m.values, marker="o", label=c)
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("noise σ")
    ax.set_ylabel(f"median {metric} (ok rows)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_time_distribution(g: pd.DataFrame, path: Path, title: str) -> None:
    h = g[g["ok"] & g["solve_time_s"].notna()]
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


def plot_circle_sweep(g: pd.DataFrame, path: Path) -> None:
    configs = ["paper", "paper:raw", "direct", "ceres reduced", "ipopt constrained"]
    h = g[g["param_sweep_deg"].notna() & g["config"].isin(configs)] if "param_sweep_deg" in g else g
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, metric in zip(axes, ["endpoint_error", "rms_distance"]):
        for c, x in h[h["ok"]].groupby("config"):
            m = x.groupby("param_sweep_deg")["metric_" + metric].median()
            ax.plot(m.index, np.maximum(m.values, 1e-17), marker="o", label=c)
        ax.set_yscale("log")
        ax.set_xlabel("arc sweep, degrees")
        ax.set_ylabel(f"median {metric} (radius 1; ok rows)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("circle_fit: exact start and end? and how well the points between fit")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def init_factor(init: str) -> float:
    if init.startswith("truth-perturbed"):
        _, _, f = init.partition(":")
        return float(f) if f else 1.0
    return math.nan


def plot_stewart_init(g: pd.DataFrame, path: Path) -> pd.DataFrame:
    h = g[g["init"].str.startswith("truth-perturbed:")].copy()
    h["factor"] = h["init"].map(init_factor)
    cases = set(h["case"])
    rate = h.groupby(["solver", "formulation", "factor"])["ok"].mean().unstack("factor")
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for (solver, formulation), r in rate.iterrows():
        ax.plot(5 * r.index, 100 * r.values, marker="o", label=f"{solver} {formulation}"
                if formulation != "closed_form" else solver)
    paper = g[(g["solver"] == "paper") & g["case"].isin(cases)]["ok"].mean()
    ax.axhline(100 * paper, color="k", linestyle="--", label="paper (needs no start)")
    ax.set_xscale("log")
    ax.set_xlabel("start's distance from the truth: % of the mean leg length, and degrees")
    ax.set_ylabel("ok, % of instances")
    ax.set_ylim(-2, 102)
    ax.set_title("stewart_fk: iterative solvers against how far they start")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return rate


def plot_rigid_excess(g: pd.DataFrame, path: Path) -> None:
    h = g[(g["param_points"] == 3) & g["ok"] & g["noise_value"].notna()] \
        if "param_points" in g else g.iloc[0:0]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for c in ["paper", "ceres reduced", "nlopt reduced", "ipopt constrained"]:
        x = h[h["config"] == c]
        if x.empty:
            continue
        m = x.groupby("noise_value")["metric_f0_excess"].median()
        ax.plot(m.index, np.maximum(m.values, 1e-17), marker="o", label=c)
    ax.set_xscale("symlog", linthresh=1e-4)
    ax.set_yscale("log")
    ax.set_xlabel("marker noise σ (body in a cube of edge 1), 3 markers")
    ax.set_ylabel("median (F0 − F0*) / F0*")
    ax.set_title("rigid_correction: how far above the optimum F0* each answer is")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def best(t: pd.DataFrame, col: str = "sgm_rel", min_success: float = 0.99) -> pd.Series:
    ok = t[t["success"] >= min_success]
    return (ok if len(ok) else t).sort_values(col).iloc[0]


def recommendations(frames: dict, tables: dict, extra: dict) -> str:
    """Which method to use, with the numbers (computed from this run)."""
    out = []
    if "rigid_correction" in tables:
        t = tables["rigid_correction"].set_index("config")
        g = frames["rigid_correction"]
        k = t.loc["kabsch"] if "kabsch" in t.index else None
        p3 = g[(g["config"] == "paper") & g["ok"]]
        excess = p3["metric_f0_excess"].median()
        fastest_it = best(tables["rigid_correction"][tables["rigid_correction"]["config"] != "kabsch"])
        if k is not None:
            out.append(
                f"* **rigid_correction: use `kabsch`.** It is the exact least-squares optimum "
                f"for any number of markers, ok on {100 * k['success']:.0f} % of "
                f"{int(k['rows'])} instances in a median {fmt_time(k['median_time_s'])}. "
                f"Choo's closed form (`paper`) applies to 3 markers only; where it applies its "
                f"F0 is a median {fmt(excess)} above the optimum. The fastest iterative solver, "
                f"`{fastest_it['config']}`, reaches the same optimum "
                f"{fmt(fastest_it['sgm_time_s'] / k['sgm_time_s'], 3)}× slower (shifted "
                f"geometric means).")
    if "circle_fit" in tables:
        g = frames["circle_fit"]
        t = tables["circle_fit"].set_index("config")
        noisy = g[g["ok"] & (g["noise_value"] > 0)]

        def med(config, metric):
            x = noisy.loc[noisy["config"] == config, "metric_" + metric]
            return float(x.median()) if len(x) else math.nan

        geo = best(tables["circle_fit"][~tables["circle_fit"]["config"].str.startswith(
            ("paper", "direct"))])
        if "direct" in t.index and "paper" in t.index:
            d, p = t.loc["direct"], t.loc["paper"]
            gain = 1 - med(geo["config"], "rms_distance") / med("direct", "rms_distance")
            out.append(
                f"* **circle_fit: use `direct`**, the circle through the exact start and end "
                f"that best fits the points between, in closed form: ok on "
                f"{100 * d['success']:.0f} % of {int(d['rows'])} instances, median "
                f"{fmt_time(d['median_time_s'])}; on noisy arcs its median RMS distance is "
                f"{fmt(med('direct', 'rms_distance'), 3)} (radius 1) with start and end exact "
                f"to rounding ({fmt(med('direct', 'endpoint_error'))}). The paper's sphere method "
                f"is ok on only {100 * p['success']:.0f} %: every exact circle makes its system "
                f"singular, and it reports that. Where it works, its great circle lies a median "
                f"RMS {fmt(med('paper', 'rms_distance'), 3)} from the points between and misses "
                f"start and end by {fmt(med('paper', 'endpoint_error'))}. The best geometric fit, "
                f"`{geo['config']}`, lowers the RMS distance by only {100 * gain:.2g} % at "
                f"{fmt(geo['sgm_time_s'] / d['sgm_time_s'], 3)}× the time.")
    if "stewart_fk" in tables:
        g = frames["stewart_fk"]
        syn = g[g["instance"].str.startswith("synthetic") & g["noise_value"].notna()]

        def rate(config, noisy):
            x = syn[(syn["config"] == config) & ((syn["noise_value"] > 0) == noisy)]
            return (100 * x["ok"].mean(), len(x), float(x.loc[x["ok"], "solve_time_s"].median()))

        t = tables["stewart_fk"].set_index("config")
        if "paper" in t.index:
            p0, n0, tp = rate("paper", False)
            p1, n1, _ = rate("paper", True)
            c1, m1, tc = rate("ceres rotvec from home", True)
            text = (f"* **stewart_fk: use `paper` for exact lengths, least squares for measured "
                    f"ones.** Without noise `paper` needs no starting pose and is ok on "
                    f"{p0:.0f} % of {n0} random instances in a median {fmt_time(tp)}. With "
                    f"noise (σ 0.001–0.01 on L7 or on all lengths) it is ok on only {p1:.0f} % "
                    f"of {n1}: it uses every length as exact and amplifies their errors, so its pose "
                    f"lands beyond 0.2 of the mean leg length or 20° from the truth "
                    f"(`wrong_solution`), or no real candidate remains (`failed`). Least squares over "
                    f"all seven lengths, `ceres` on `rotvec` from the home pose, is ok on "
                    f"{c1:.0f} % of the same {m1} in a median {fmt_time(tc)}.")
            if "newton from previous" in t.index:
                prev = t.loc["newton from previous"]
                text += (f" Tracking a trajectory, `newton` from the previous pose is ok on "
                         f"{100 * prev['success']:.0f} % of {int(prev['rows'])} steps in a "
                         f"median {fmt_time(prev['median_time_s'])}.")
            rates = extra.get("stewart_init")
            if rates is not None and len(rates.columns) and ("newton", "closed_form") in rates.index:
                f = max(rates.columns)
                text += (f" Started {5 * f:.0f} % of the mean leg length and {5 * f:.0f}° from "
                         f"the truth, `newton` is ok on {100 * rates.loc[('newton', 'closed_form')][f]:.0f} %.")
            out.append(text)
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("results", help="directory with results.csv and meta.json")
    ap.add_argument("--out", required=True, help="directory for REPORT.md and figures/")
    args = ap.parse_args(argv)
    results = Path(args.results)
    if not (results / "results.csv").exists():
        print(f"report.py: {results / 'results.csv'}: no such file", file=sys.stderr)
        return 2
    frame, meta = kb.read_results(results)
    limit = float(meta.get("time_limit_s", 10.0))
    out = Path(args.out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)

    frames, tables, extra, sections = {}, {}, {}, []
    for problem in PROBLEMS:
        g = frame[frame["problem"] == problem]
        if g.empty:
            continue
        frames[problem] = g
        table_md, tables[problem] = problem_table(g, limit)
        s = [f"## {problem}", "",
             f"Every solver configuration (solver, formulation, start) over the rows it ran. "
             f"*ok*: status ok (validated against the truth or the exact solution). Times are "
             f"charged the time limit ({limit:g} s) where a row is not ok; *rel.* divides by the "
             f"best. SGM: shifted geometric mean (shift {kb.DEFAULT_SHIFT_S * 1e6:g} µs). Error "
             f"metrics over ok rows (docs/csv-schema.md).", "", table_md, ""]
        n = plot_profile(g, figs / f"{problem}_profile.png", f"{problem}: performance profile")
        s += [f"![performance profile](figures/{problem}_profile.png)", "",
              f"Performance profile over the {n} instances that the configurations with the most "
              f"rows all ran: the fraction solved within τ times the fastest; failures never count.",
              ""]
        metric = kb.MAIN_METRICS[problem][0]
        if g["noise_value"].notna().any():
            plot_accuracy_vs_noise(g, metric, figs / f"{problem}_accuracy_vs_noise.png",
                                   f"{problem}: {metric} against noise")
            s += [f"![accuracy vs noise](figures/{problem}_accuracy_vs_noise.png)", ""]
        plot_time_distribution(g, figs / f"{problem}_times.png", f"{problem}: solve times")
        s += [f"![solve times](figures/{problem}_times.png)", ""]
        if problem == "rigid_correction":
            plot_rigid_excess(g, figs / "rigid_correction_excess.png")
            s += ["![excess F0](figures/rigid_correction_excess.png)", ""]
        if problem == "circle_fit":
            plot_circle_sweep(g, figs / "circle_fit_sweep.png")
            s += ["![sweep](figures/circle_fit_sweep.png)", ""]
        if problem == "stewart_fk":
            extra["stewart_init"] = plot_stewart_init(g, figs / "stewart_fk_init_distance.png")
            s += ["![init distance](figures/stewart_fk_init_distance.png)", ""]
        sections.append("\n".join(s))

    report = ["# kinbench report", "", machine_section(meta), "", "## Which method to use", "",
              recommendations(frames, tables, extra), "",
              "## Reproduction of the papers' printed figures", "",
              reproduction_section(kb.read_reproduction(results)), ""] + sections
    (out / "REPORT.md").write_text("\n".join(report) + "\n")
    print(f"report.py: wrote {out / 'REPORT.md'} and {len(list(figs.glob('*.png')))} figures",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
