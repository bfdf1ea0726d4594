"""Reading kinbench results, the statistics the report and the comparison use, and the
problems' analysis plug-ins.

Only the results CSV (docs/csv-schema.md), meta.json and reproduction.csv are read; nothing
here links or calls the C++. Nothing here knows a problem either: what is particular to one
(its quality and truth metrics, its own figures, how its rows split into regimes) is its
plug-in, problems/<id>/analysis.py, found by the problem id of the rows (plugin()).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import json
import math
import os
import re
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

# The statuses kinbench writes (docs/csv-schema.md), in the order the report lists them.
STATUSES = ["ok", "inaccurate", "wrong_solution", "max_iterations", "failed", "error", "timeout",
            "crash", "skipped", "invalid_input"]

# The targets of the ECDF (COCO's fixed-target view): objective gap at most 1e-1 ... 1e-8.
TARGETS = [10.0 ** -k for k in range(1, 9)]

# Shift of the shifted geometric mean, in seconds: times below it count about equally.
# The closed forms here take 0.4 to 10 µs and the iterative solvers 30 µs to seconds, so
# 1 µs keeps the closed forms apart without letting sub-microsecond jitter dominate.
DEFAULT_SHIFT_S = 1e-6

STRING_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "solver_options",
                  "seed", "noise", "init", "status", "reason", "raw_status"]
# Text columns that CSVs written before them lack (raw_status: issue 17).
OPTIONAL_STRING_COLUMNS = ["raw_status"]
# The columns that must hold numbers (an empty field is NaN); so must every param_<key> and
# metric_<name>. A column the analysis does not know (a newer kinbench's) is read as numbers
# where every field is one, else kept as text: columns are read by name, extra ones tolerated.
NUMBER_COLUMNS = ["trial", "iterations", "evaluations", "jacobian_evaluations", "setup_time_s",
                  "solve_time_s", "solve_time_min_s", "repeats", "objective",
                  "reference_objective", "reference_certified", "reference_hits"]


# The text columns kinbench escapes against spreadsheet formulas (docs/csv-schema.md, "Format"):
# a text starting with = + - @, a tab, a CR or an apostrophe is written with one more
# apostrophe in front. unescape_text() takes it off again.
ESCAPED_TEXT_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "solver_options",
                        "init", "status", "reason", "raw_status"]
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def unescape_text(cell: str) -> str:
    """The value a text cell stands for: without the apostrophe kinbench put before a text that
    starts with = + - @, a tab, a CR or an apostrophe (a cell of an earlier kinbench, which had
    none, is its own value)."""
    if len(cell) >= 2 and cell[0] == "'" and cell[1] in _FORMULA_START:
        return cell[1:]
    return cell


class UnusableInput(Exception):
    """A results file the analysis cannot use: the scripts say why in one line, exit 2."""


def read_results(results_dir: str | Path) -> tuple[pd.DataFrame, dict]:
    """The results CSV and meta.json of a run directory."""
    results_dir = Path(results_dir)
    meta = read_meta(results_dir)
    target = meta.get("target_gap", 1e-6)
    if not isinstance(target, (int, float)) or not target > 0:
        raise UnusableInput(f"{results_dir / 'meta.json'}: target_gap is not a positive number")
    return read_csv(results_dir / "results.csv", target=float(target)), meta


# raw_status (the backend's own status words) is newer than most results: text when there.
REQUIRED_COLUMNS = [c for c in STRING_COLUMNS if c != "raw_status"] + ["trial", "solve_time_s"]


def read_csv(path: str | Path, target: float = 1e-6) -> pd.DataFrame:
    """A results CSV: text columns as text (an empty seed stays ""), the rest as numbers
    (an empty field is NaN), the generator parameters param_<key> among them. Raises
    UnusableInput for what is not a results CSV."""
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise UnusableInput(f"{path}: not a readable CSV ({str(e).splitlines()[0]})") from e
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise UnusableInput(f"{path}: not a kinbench results CSV (no column {missing[0]!r})")
    for c in ESCAPED_TEXT_COLUMNS:
        if c in frame.columns:
            frame[c] = frame[c].map(unescape_text)
    unknown = sorted(set(frame["status"]) - set(STATUSES))
    if unknown:
        raise UnusableInput(f"{path}: unknown status {unknown[0]!r}")
    for c in frame.columns:
        if c not in STRING_COLUMNS and c not in OPTIONAL_STRING_COLUMNS:
            numbers = pd.to_numeric(frame[c], errors="coerce")
            bad = numbers.isna() & (frame[c] != "")
            strict = c in NUMBER_COLUMNS or c.startswith(("param_", "metric_"))
            if bad.any() and not strict:
                continue  # an unknown text column: kept as text
            if bad.any():
                row = int(bad.idxmax()) + 2  # the header is line 1
                raise UnusableInput(f"{path}: line {row}: column {c!r} holds "
                                    f"{frame.at[bad.idxmax(), c]!r}, not a number")
            frame[c] = numbers
    return add_derived(frame, target)


def read_meta(results_dir: str | Path) -> dict:
    """meta.json beside the CSV ({} when there is none); UnusableInput when it is unreadable."""
    path = Path(results_dir) / "meta.json"
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise UnusableInput(f"{path}: not readable JSON ({e})") from e
    if not isinstance(meta, dict):
        raise UnusableInput(f"{path}: not a JSON object")
    return meta


def add_derived(frame: pd.DataFrame, target: float = 1e-6) -> pd.DataFrame:
    """Columns the analysis groups by: the solver configuration, the instance key, the gap to
    the best known objective (verdict target `target`) and the noise as a number. The
    generator parameters are the CSV's own param_<key> columns (numbers, NaN for instance
    files); nothing is read out of an instance's name."""
    frame = frame.copy()
    frame["config"] = [config_name(r) for _, r in frame.iterrows()] if len(frame) else ""
    frame["case"] = (frame["problem"] + "|" + frame["instance"] + "|" + frame["trial"].astype(str)
                     + "|" + frame["seed"] + "|" + frame["noise"])
    frame["ok"] = frame["status"] == "ok"
    frame["gap_best"] = gap_to_best_known(frame, target)
    frame["noise_value"] = pd.to_numeric(frame["noise"], errors="coerce")
    return frame


def config_name(row) -> str:
    """solver [formulation] [init]: what a performance profile compares."""
    name = row["solver"]
    if row["formulation"] != "closed_form":
        name += " " + row["formulation"]
    if row["init"] not in ("none", "default", ""):
        name += " from " + row["init"]
    return name


# What a configuration of one solver is, besides the solver: the rows of one solver that agree
# in these columns.
CONFIG_KEYS = ("formulation", "init", "solver_options")


def configuration_label(solver: str, values: dict, several_options: bool = False) -> str:
    """`solver [formulation] [from init] [[options]]`, as config_name writes it; the options
    only where the solver ran under several (several_options)."""
    name = solver
    if values.get("formulation", "closed_form") != "closed_form":
        name += " " + values["formulation"]
    if values.get("init", "none") not in ("none", "default", ""):
        name += " from " + values["init"]
    if several_options:
        name += " [" + (values.get("solver_options") or "default options") + "]"
    return name


def best_per_solver(rows: pd.DataFrame, keys=CONFIG_KEYS) -> pd.DataFrame:
    """Per solver of these rows, the rows of its best configuration (a configuration: the
    solver's rows that agree in `keys`; a figure that puts one of them on its x-axis leaves it
    out), with a column `label` naming it. The rule, over the rows given (what the figure
    draws): the most `ok` rows; then the lowest median solve_time_s of its ok rows; then the
    most rows; then the label in name order. Every solver of the rows keeps one configuration,
    also one without an ok row: the data decide what is drawn, not a list of names."""
    if rows.empty:
        return rows.assign(label=pd.Series(dtype=str))
    keys = [k for k in keys if k in rows]
    picked = []
    for solver, g in rows.groupby("solver", sort=True):
        several = "solver_options" in keys and g["solver_options"].nunique() > 1
        scored = []
        groups = (g.groupby(keys if len(keys) > 1 else keys[0], sort=True) if keys
                  else [((), g)])
        for values, x in groups:
            values = dict(zip(keys, values if isinstance(values, tuple) else (values,)))
            label = configuration_label(solver, values, several)
            ok_times = x.loc[x["ok"], "solve_time_s"].dropna()
            median = float(ok_times.median()) if len(ok_times) else math.inf
            scored.append(((-int(x["ok"].sum()), median, -len(x), label), label, x))
        _, label, x = min(scored, key=lambda t: t[0])
        picked.append(x.assign(label=label))
    return pd.concat(picked)


def best_known(frame: pd.DataFrame, target: float = 1e-6) -> pd.Series:
    """Per case, the best objective known (COCO's best-known value): the instance's reference,
    or a lower objective that an `ok` row of this run reached beyond the verdict target (a
    solver that improved a reference kinbench could not certify; its reason says so)."""
    if "reference_objective" not in frame:
        return pd.Series(math.nan, index=pd.Index(frame["case"].unique()))
    ref = frame.groupby("case")["reference_objective"].min()
    if "objective" not in frame or "metric_objective_gap" not in frame:
        return ref
    better = frame[(frame["status"] == "ok") & (frame["metric_objective_gap"] < -target)]
    return pd.concat([ref, better.groupby("case")["objective"].min()], axis=1).min(axis=1)


def case_floors(frame: pd.DataFrame) -> pd.Series:
    """Per case, the objective floor the C++ divided by where it exceeds the reference,
    recovered from the rows as (objective − reference) / objective_gap; 0 where no row shows
    it (the reference was above the floor)."""
    denom = (frame["objective"] - frame["reference_objective"]) / frame["metric_objective_gap"]
    active = denom.where(np.isfinite(denom) & (denom > frame["reference_objective"] * (1 + 1e-6)))
    return active.groupby(frame["case"]).max().fillna(0.0)


def gap_to_best_known(frame: pd.DataFrame, target: float = 1e-6) -> pd.Series:
    """Each row's objective gap to the best known value of its case: the CSV's objective_gap
    where the reference is the best known, else (objective − best) / max(best, floor), the
    floor recovered from the rows (case_floors)."""
    needed = ["metric_objective_gap", "objective", "reference_objective"]
    if any(c not in frame for c in needed) or frame.empty:
        return pd.Series(math.nan, index=frame.index)
    best = frame["case"].map(best_known(frame, target))
    floor = frame["case"].map(case_floors(frame))
    improved = best < frame["reference_objective"]
    own = (frame["objective"] - best) / np.maximum(best, floor).where(lambda d: d > 0, 1e-300)
    return frame["metric_objective_gap"].where(~improved, own)


def reached(frame: pd.DataFrame, target: float) -> pd.Series:
    """Rows whose answer is feasible and within `target` of the best known objective."""
    feasible = (frame["metric_feasible"] == 1 if "metric_feasible" in frame
                else frame["status"].isin(["ok", "inaccurate"]))
    return feasible & (frame["gap_best"] <= target)


def ecdf(frame: pd.DataFrame, budgets, targets=None) -> dict:
    """COCO-style runtime ECDF per configuration: the fraction of its (case, target) pairs,
    targets 1e-1 ... 1e-8 by default, whose row reached the target within each time budget
    (the row's own solve time: one end point per run, kinbench records no anytime curve)."""
    targets = TARGETS if targets is None else targets
    out = {}
    for config, g in frame.groupby("config", sort=False):
        times = g["solve_time_s"].fillna(math.inf)
        hits = [times.where(reached(g, t), math.inf) for t in targets]
        pairs = len(g) * len(targets)
        out[config] = np.array([sum(int((h <= b).sum()) for h in hits) / pairs if pairs else
                                math.nan for b in budgets])
    return out


def charged_times(frame: pd.DataFrame, time_limit_s: float) -> pd.Series:
    """Solve time of successful rows; every other row is charged the time limit."""
    times = frame["solve_time_s"].where(frame["ok"], time_limit_s)
    return times.fillna(time_limit_s)


def shifted_geometric_mean(times, shift: float = DEFAULT_SHIFT_S) -> float:
    """exp(mean(log(t + shift))) − shift."""
    t = np.asarray(list(times), dtype=float)
    if t.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(t + shift))) - shift)


def performance_profile(frame: pd.DataFrame, taus=None):
    """Dolan–Moré profiles of solve time: for each configuration, the fraction of cases
    (instances) it solves within a factor τ of the fastest configuration on that case.
    Failures are ∞ (never within any τ); a case no configuration solves counts for none.
    Returns (taus, {config: fractions}) over the cases every configuration ran on."""
    t = frame.assign(time=frame["solve_time_s"].where(frame["ok"], math.inf).fillna(math.inf))
    table = t.pivot_table(index="case", columns="config", values="time", aggfunc="min")
    table = table.dropna()  # cases every configuration ran
    best = table.min(axis=1)
    ratios = table.div(best, axis=0)
    if taus is None:
        finite = ratios.replace(math.inf, np.nan).stack()
        top = max(2.0, float(finite.max()) * 1.05) if len(finite) else 2.0
        taus = np.logspace(0, math.log10(top), 200)
    profiles = {c: np.array([(ratios[c] <= tau).mean() for tau in taus]) for c in ratios.columns}
    return np.asarray(taus), profiles


def summary_table(frame: pd.DataFrame, time_limit_s: float,
                  shift: float = DEFAULT_SHIFT_S) -> pd.DataFrame:
    """Per configuration of one problem: rows, the share of each verdict (ok, inaccurate,
    wrong_solution, any other status), median and shifted geometric mean of the charged time
    (both also normalised to the best configuration), and the median and 95th percentile of
    the problem's quality metrics over the rows with an answer (objective_gap first)."""
    if frame.empty:
        return pd.DataFrame(columns=["config", "rows", "success", "inaccurate", "wrong", "other",
                                     "median_time_s", "sgm_time_s", "median_rel", "sgm_rel"])
    problem = frame["problem"].iloc[0]
    rows = []
    for config, g in frame.groupby("config", sort=False):
        charged = charged_times(g, time_limit_s)
        row = {
            "config": config,
            "rows": len(g),
            "success": g["ok"].mean(),
            "inaccurate": (g["status"] == "inaccurate").mean(),
            "wrong": (g["status"] == "wrong_solution").mean(),
            "median_time_s": float(np.median(charged)),
            "sgm_time_s": shifted_geometric_mean(charged, shift),
        }
        row["other"] = max(0.0, 1.0 - row["success"] - row["inaccurate"] - row["wrong"])
        for m in main_metrics(problem):
            col = "gap_best" if m == "objective_gap" else "metric_" + m
            values = g[col].dropna() if col in g else pd.Series(dtype=float)
            row[m + "_median"] = float(values.median()) if len(values) else math.nan
            row[m + "_p95"] = float(values.quantile(0.95)) if len(values) else math.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    out["median_rel"] = out["median_time_s"] / out["median_time_s"].min()
    out["sgm_rel"] = out["sgm_time_s"] / out["sgm_time_s"].min()
    return out.sort_values(["sgm_rel", "config"]).reset_index(drop=True)


def recommend(table: pd.DataFrame, min_rows: int = 1, tie: float = 0.01) -> pd.Series | None:
    """The configuration to use, from the numbers: the highest share of `ok` (the verdict:
    the reference reached), and among those within `tie` of it the fastest by shifted
    geometric mean of the charged time. Configurations with fewer than `min_rows` rows are
    not considered. None when no configuration has an ok row."""
    t = table[(table["rows"] >= min_rows) & (table["success"] > 0)]
    if t.empty:
        return None
    top = t["success"].max()
    return t[t["success"] >= top - tie].sort_values(["sgm_time_s", "config"]).iloc[0]


def read_reproduction(results_dir: str | Path) -> pd.DataFrame | None:
    path = Path(results_dir) / "reproduction.csv"
    if not path.exists():
        return None
    return pd.read_csv(path, dtype=str, keep_default_na=False)


# Goals of the anchors (issue 15): kinbench/reference at most this per case, and for the cases
# named here their own.
ANCHOR_GOAL = 1.10
ANCHOR_GOALS = {"newton_stewart": 1.5}


def read_anchors(results_dir: str | Path) -> pd.DataFrame | None:
    """The anchor pairs of micro.json (Google Benchmark JSON): per case, the median time of
    `anchor/<case>/kinbench` and of `anchor/<case>/reference`, measured in one run of one
    binary; None without micro.json. Raises UnusableInput for a file that is not JSON."""
    path = Path(results_dir) / "micro.json"
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise UnusableInput(f"{path}: not Google Benchmark JSON ({e})") from e
    medians: dict[tuple[str, str], float] = {}
    for b in doc.get("benchmarks", []):
        name = b.get("run_name", b.get("name", ""))
        parts = name.split("/")
        if len(parts) < 3 or parts[0] != "anchor" or b.get("aggregate_name", "median") != "median":
            continue
        if b.get("run_type") == "aggregate" or "aggregate_name" not in b:
            scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}.get(b.get("time_unit", "ns"))
            medians[(parts[1], parts[2])] = float(b["real_time"]) * scale
    rows = []
    for (case, side), t in sorted(medians.items()):
        if side != "kinbench" or (case, "reference") not in medians:
            continue
        ref = medians[(case, "reference")]
        goal = ANCHOR_GOALS.get(case, ANCHOR_GOAL)
        rows.append({"case": case, "kinbench_s": t, "reference_s": ref, "ratio": t / ref,
                     "goal": goal})
    return pd.DataFrame(rows, columns=["case", "kinbench_s", "reference_s", "ratio", "goal"])


# ------------------------------------------------------------------------------------------
# Problem analysis plug-ins: a problem is its folder, and what the analysis knows of it is
# that folder's analysis.py.

REPO_ROOT = Path(__file__).resolve().parent.parent
PLUGIN_FILE = "analysis.py"
PLUGIN_PATH_ENV = "KINBENCH_ANALYSIS_PATH"
# What a problem without a plug-in is measured by: the verdict's gap, which every row has.
DEFAULT_MAIN_METRICS = ["objective_gap"]

# A problem's own figure: (file stem, function(rows, path) -> bool: drawn?, caption).
Figure = tuple[str, Callable[[pd.DataFrame, Path], bool], str]


class PluginError(Exception):
    """A problems/<id>/analysis.py that does not declare what the analysis needs."""


def noise_regimes(g: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """The default split of a problem's rows for the recommendation: where it has generated
    rows both without and with noise, exact and noisy data are separate questions; otherwise
    all its rows are one."""
    noise = g["noise_value"]
    exact, noisy = g[noise == 0], g[noise > 0]
    if len(exact) and len(noisy):
        return [("exact data (noise 0)", exact), ("noisy data", noisy)]
    return [("all instances", g)]


@dataclasses.dataclass(frozen=True)
class Plugin:
    """What a problem's analysis.py declares (module names in capitals), with the defaults
    filled in: MAIN_METRICS (objective_gap first, then the problem's own checks of an answer,
    smaller is better), TRUTH_METRICS (estimation accuracy against the generator's truth;
    default none), FIGURES (its own figures; default none) and regimes (how its rows split
    for the recommendation; default noise_regimes)."""

    problem: str
    path: Path
    main_metrics: list[str]
    truth_metrics: list[str]
    figures: list[Figure]
    regimes: Callable[[pd.DataFrame], list[tuple[str, pd.DataFrame]]]
    module: object = dataclasses.field(repr=False, compare=False)


def plugin_dirs() -> list[Path]:
    """Where plug-ins are looked for, in this order (the first <id>/analysis.py found wins):
    the repository's problems/, then the directories of $KINBENCH_ANALYSIS_PATH (separated
    by os.pathsep), for problems registered outside the repository."""
    extra = os.environ.get(PLUGIN_PATH_ENV, "")
    return [REPO_ROOT / "problems"] + [Path(d) for d in extra.split(os.pathsep) if d]


def plugin_candidates(problem: str) -> list[Path]:
    """The files plugin(problem) looks for; none for an id that is not a plain folder name
    (a CSV's problem column never reaches outside the search directories)."""
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_-]*", problem):
        return []
    return [d / problem / PLUGIN_FILE for d in plugin_dirs()]


def display_path(path: Path) -> str:
    """A path as the report prints it: relative to the repository when inside it."""
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def plugin(problem: str) -> Plugin | None:
    """The analysis plug-in of a problem id, loaded once per file; None when no search
    directory has <id>/analysis.py. Raises PluginError for one that declares too little."""
    return _load_plugin(problem, tuple(plugin_candidates(problem)))


@functools.lru_cache(maxsize=None)
def _load_plugin(problem: str, candidates: tuple[Path, ...]) -> Plugin | None:
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        return None
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:  # plug-ins import kbanalysis and kbplot
        sys.path.insert(0, here)
    name = "kinbench_analysis_plugin_" + re.sub(r"\W", "_", str(path))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)

    def fail(what: str):
        raise PluginError(f"{display_path(path)}: {what}")

    main = getattr(module, "MAIN_METRICS", None)
    if (not isinstance(main, (list, tuple)) or not main or main[0] != "objective_gap"
            or not all(isinstance(m, str) for m in main)):
        fail("MAIN_METRICS must be a list of metric names, objective_gap first")
    truth = getattr(module, "TRUTH_METRICS", [])
    if not isinstance(truth, (list, tuple)) or not all(isinstance(m, str) for m in truth):
        fail("TRUTH_METRICS must be a list of metric names")
    figures = getattr(module, "FIGURES", [])
    if not isinstance(figures, (list, tuple)) or not all(
            isinstance(f, tuple) and len(f) == 3 and isinstance(f[0], str) and callable(f[1])
            and isinstance(f[2], str) for f in figures):
        fail("FIGURES must be a list of (file stem, function(rows, path) -> bool, caption)")
    regimes = getattr(module, "regimes", noise_regimes)
    if not callable(regimes):
        fail("regimes must be a function(rows) -> [(label, rows), ...]")
    return Plugin(problem, path, list(main), list(truth), list(figures), regimes, module)


def main_metrics(problem: str) -> list[str]:
    """The problem's quality metrics, objective_gap first (just it without a plug-in)."""
    p = plugin(problem)
    return p.main_metrics if p else list(DEFAULT_MAIN_METRICS)


def truth_metrics(problem: str) -> list[str]:
    """The problem's metrics against the generator's truth (none without a plug-in)."""
    p = plugin(problem)
    return p.truth_metrics if p else []


def regimes(problem: str, g: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """The problem's rows split as its plug-in says (noise_regimes by default)."""
    p = plugin(problem)
    return (p.regimes if p else noise_regimes)(g)
