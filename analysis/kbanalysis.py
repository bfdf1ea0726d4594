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

# The error metrics that say how good an answer is, per problem (smaller is better), and
# the one the report leads with.
MAIN_METRICS = {
    "rigid_correction": ["f0_excess", "max_distance_mismatch"],
    "circle_fit": ["rms_distance", "endpoint_error"],
    "stewart_fk": ["position_error", "rotation_error_deg"],
}

# Shift of the shifted geometric mean, in seconds: times below it count about equally.
# The closed forms here take 0.4 to 10 µs and the iterative solvers 30 µs to seconds, so
# 1 µs keeps the closed forms apart without letting sub-microsecond jitter dominate.
DEFAULT_SHIFT_S = 1e-6

STRING_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "seed", "noise",
                  "init", "status", "reason"]


def read_results(results_dir: str | Path) -> tuple[pd.DataFrame, dict]:
    """The results CSV and meta.json of a run directory."""
    results_dir = Path(results_dir)
    return read_csv(results_dir / "results.csv"), read_meta(results_dir)


def read_csv(path: str | Path) -> pd.DataFrame:
    """A results CSV: text columns as text (an empty seed stays ""), the rest as numbers
    (an empty field is NaN)."""
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    for c in frame.columns:
        if c not in STRING_COLUMNS:
            frame[c] = pd.to_numeric(frame[c], errors="coerce")
    return add_derived(frame)


def read_meta(results_dir: str | Path) -> dict:
    path = Path(results_dir) / "meta.json"
    return json.loads(path.read_text()) if path.exists() else {}


def add_derived(frame: pd.DataFrame) -> pd.DataFrame:
    """Columns the analysis groups by: the solver configuration, the instance key, and the
    generator parameters encoded in generated instances' names."""
    frame = frame.copy()
    frame["config"] = frame.apply(config_name, axis=1)
    frame["case"] = (frame["problem"] + "|" + frame["instance"] + "|" + frame["trial"].astype(str)
                     + "|" + frame["seed"] + "|" + frame["noise"])
    frame["ok"] = frame["status"] == "ok"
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
    """Per configuration of one problem: rows, success rate, median and shifted geometric
    mean of the charged time, both normalised to the best configuration, and the median and
    95th percentile of the problem's error metrics over the successful rows."""
    problem = frame["problem"].iloc[0]
    rows = []
    for config, g in frame.groupby("config", sort=False):
        charged = charged_times(g, time_limit_s)
        row = {
            "config": config,
            "rows": len(g),
            "success": g["ok"].mean(),
            "median_time_s": float(np.median(charged)),
            "sgm_time_s": shifted_geometric_mean(charged, shift),
        }
        for m in MAIN_METRICS.get(problem, []):
            col = "metric_" + m
            values = g.loc[g["ok"], col].dropna() if col in g else pd.Series(dtype=float)
            row[m + "_median"] = float(values.median()) if len(values) else math.nan
            row[m + "_p95"] = float(values.quantile(0.95)) if len(values) else math.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    out["median_rel"] = out["median_time_s"] / out["median_time_s"].min()
    out["sgm_rel"] = out["sgm_time_s"] / out["sgm_time_s"].min()
    return out.sort_values(["sgm_rel", "config"]).reset_index(drop=True)


def read_reproduction(results_dir: str | Path) -> pd.DataFrame | None:
    path = Path(results_dir) / "reproduction.csv"
    if not path.exists():
        return None
    return pd.read_csv(path, dtype=str, keep_default_na=False)
