"""Reading kinbench results and the statistics the report and the comparison use.

Only the results CSV (docs/csv-schema.md), meta.json and reproduction.csv are read; nothing
here links or calls the C++.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

# What an answer's quality is measured by, per problem (smaller is better): the verdict's
# objective gap first (every problem), then the problem's own checks of the answer.
MAIN_METRICS = {
    "rigid_correction": ["objective_gap", "max_distance_mismatch"],
    "circle_fit": ["objective_gap", "rms_distance", "endpoint_error"],
    "stewart_fk": ["objective_gap", "leg_max"],
}

# Estimation accuracy against the generator's truth (a different question from whether the
# solver reached the optimum): per problem, the metrics that compare with the truth.
TRUTH_METRICS = {
    "rigid_correction": ["point_error", "rotation_error_deg"],
    "circle_fit": ["center_error", "radius_error", "normal_error_deg"],
    "stewart_fk": ["position_error", "rotation_error_deg"],
}

# The statuses kinbench writes (docs/csv-schema.md), in the order the report lists them.
STATUSES = ["ok", "inaccurate", "wrong_solution", "max_iterations", "failed", "error", "timeout",
            "crash", "skipped", "invalid_input"]

# The targets of the ECDF (COCO's fixed-target view): objective gap at most 1e-1 ... 1e-8.
TARGETS = [10.0 ** -k for k in range(1, 9)]

# Shift of the shifted geometric mean, in seconds: times below it count about equally.
# The closed forms here take 0.4 to 10 µs and the iterative solvers 30 µs to seconds, so
# 1 µs keeps the closed forms apart without letting sub-microsecond jitter dominate.
DEFAULT_SHIFT_S = 1e-6

STRING_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "seed", "noise",
                  "init", "status", "reason"]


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


REQUIRED_COLUMNS = STRING_COLUMNS + ["trial", "solve_time_s"]


def read_csv(path: str | Path, target: float = 1e-6) -> pd.DataFrame:
    """A results CSV: text columns as text (an empty seed stays ""), the rest as numbers
    (an empty field is NaN). Raises UnusableInput for what is not a results CSV."""
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise UnusableInput(f"{path}: not a readable CSV ({str(e).splitlines()[0]})") from e
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise UnusableInput(f"{path}: not a kinbench results CSV (no column {missing[0]!r})")
    unknown = sorted(set(frame["status"]) - set(STATUSES))
    if unknown:
        raise UnusableInput(f"{path}: unknown status {unknown[0]!r}")
    for c in frame.columns:
        if c not in STRING_COLUMNS:
            numbers = pd.to_numeric(frame[c], errors="coerce")
            bad = numbers.isna() & (frame[c] != "")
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
    the best known objective (verdict target `target`), and the generator parameters encoded
    in generated instances' names."""
    frame = frame.copy()
    frame["config"] = [config_name(r) for _, r in frame.iterrows()] if len(frame) else ""
    frame["case"] = (frame["problem"] + "|" + frame["instance"] + "|" + frame["trial"].astype(str)
                     + "|" + frame["seed"] + "|" + frame["noise"])
    frame["ok"] = frame["status"] == "ok"
    frame["gap_best"] = gap_to_best_known(frame, target)
    frame["noise_value"] = pd.to_numeric(frame["noise"], errors="coerce")
    params = frame["instance"].map(instance_params)
    for key in sorted({k for p in params for k in p}):
        frame["param_" + key] = params.map(lambda p, k=key: p.get(k, math.nan))
    return frame


def config_name(row) -> str:
    """solver [formulation] [init]: what a performance profile compares."""
    name = row["solver"]
    if row["formulation"] != "closed_form":
        name += " " + row["formulation"]
    if row["init"] not in ("none", "default", ""):
        name += " from " + row["init"]
    return name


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


def instance_params(name: str) -> dict:
    """{"sweep_deg": 120.0, ...} from "synthetic:points=9:sweep_deg=120"; {} for files."""
    parts = name.split(":")
    if parts[0] not in ("synthetic", "trajectory"):
        return {}
    out = {}
    for part in parts[1:]:
        key, _, value = part.partition("=")
        try:
            out[key] = float(value)
        except ValueError:
            pass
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
        row["other"] = 1.0 - row["success"] - row["inaccurate"] - row["wrong"]
        for m in MAIN_METRICS.get(problem, ["objective_gap"]):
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
