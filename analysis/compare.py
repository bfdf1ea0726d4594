#!/usr/bin/env python3
"""Compare two kinbench runs, separating change from noise: OLD NEW.

    python3 analysis/compare.py results/ new_results/ [--time-ratio 1.2] [--alpha 0.01] ...
    kinbench compare results/ new_results/ ...          (the same script, same arguments)

Each of OLD and NEW is a run directory (results.csv and meta.json) or a results CSV whose
meta file is beside it: kinbench's name for it (results.shard-K-of-N.csv -> meta.shard-K-of-N
.json, results.csv -> meta.json), else <stem>.meta.json, else meta.json. Rows are paired by
the row key (docs/csv-schema.md), configurations by (problem, solver, formulation, init).
Rows present in only one run are counted, not compared.

Times. With both meta.json files holding a "yardstick" of the same kernel and a positive
finite unit_s, every time is divided by its run's unit_s first ("times in yardstick units":
a machine that is 1.4x slower everywhere is no regression); --no-yardstick compares seconds.
Without a yardstick in either run, seconds, with a warning.

* Per row (rows with the same status in both runs and at least 3 timed samples, the
  solve_times_s column, in each): the two-sided Mann-Whitney U test of the samples. Per
  configuration, the number of rows significantly slower and faster at --alpha, raw counts
  (not corrected: with 5 repeats a row's smallest p is 0.008, so a correction over a
  configuration's ~100 rows could never fire; by chance expect about alpha x the rows tested).
  Informative only: it calls no regression. Skipped, with a note, when a run has no
  solve_times_s (a CSV written before issue 29).
* Per configuration (instances with the same status in both runs, ok or not: the same
  work): the per-instance ratio new/old of the median
  times (solve_time_s), the Wilcoxon signed-rank test (two-sided) of their logarithms, Holm's
  correction across the configurations, and the geometric mean of the ratios (the mean on
  the log scale the test works on; one instance one weight; swapping OLD and NEW gives its
  reciprocal) with a percentile bootstrap interval at confidence 1 - alpha (--resamples over
  the configuration's instances, seed --seed). "slower" only when the Holm-adjusted p is below
  --alpha (default 0.01) AND the whole interval lies above --time-ratio (default 1.2: this
  machine's medians of unchanged backends moved by 1.03x to 1.42x between runs of one binary,
  docs/benchmarking.md; a yardstick removes what is common to all solvers, not what differs
  between backends, so a change below 20 % is not worth failing a build on even when it is
  significant). "faster" likewise
  below 1 / --time-ratio: reported, never exit 1. A configuration with fewer than 8 paired
  instances cannot reach p < 0.01 (the exact test's smallest p is 2 / 2^n).
* Status changes apart from time: a table of the rows whose status differs (key, old -> new)
  and the counts per configuration. A row ok in OLD and not in NEW is a regression; so is an
  ok share that drops, or a wrong_solution share that grows, by more than --success-drop
  (default 0.02), and a median objective gap (the problem's first main metric, from its
  analysis plug-in) that grows by more than --error-ratio (default 10) to above --error-floor
  (default 1e-9).

Warnings (stderr, one line each, naming the field and both values) when the runs differ in
CPU model, cores, governor, git commit or dirty, compiler, flags, build type, repeats, jobs
(workers), suite name or hash, or yardstick kernel; when either run's 1-minute load average at
the start exceeded 0.5 per core; when either run's yardstick moved by more than 10 % between
its start and end.

Each threshold is a finite number in its range (--help); a results.csv is read only when it
is a regular file of at most --max-input-mb MiB and every column holds what
docs/csv-schema.md says (analysis/README.md, "Reading and writing, checked").

Exit codes: 0 no regression; 1 a regression (time, status or accuracy; listed), or a closed
stdout or stderr (the tables were not printed whole); 2 unusable input (a file, a threshold,
no row in common) or an analysis plug-in that declares too little or raises (one line on
stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kbanalysis as kb  # noqa: E402

KEY = kb.ROW_KEY
CONFIG = ["problem", "solver", "formulation", "init"]
MIN_SAMPLES = 3  # per run, for a row's U test
# Above this many paired instances Wilcoxon's p is the normal approximation, else exact.
EXACT_WILCOXON_MAX = 50
LOAD_PER_CORE = 0.5
YARDSTICK_DRIFT = 0.10
SHOWN_STATUS_CHANGES = 200
# The meta.json fields whose difference is warned of (dotted paths).
FINGERPRINT = ["cpu.model", "cpu.cores", "cpu.governor", "git.commit", "git.dirty", "compiler",
               "flags", "build_type", "repeats", "jobs.workers", "suite.name", "suite.hash",
               "yardstick.kernel"]
# What compare.py uses of meta.json's yardstick (docs/benchmarking.md); start and end may be
# null (end: the run did not get there), and so may their values.
YARDSTICK_SCHEMA = {"kernel": "text?", "unit_s": "nonnegative?"}
YARDSTICK_POINT_SCHEMA = {"kernel_s": "nonnegative?", "at": "text?"}
MISSING = object()


@dataclasses.dataclass
class Run:
    label: str  # old or new
    csv: Path
    meta_path: Path | None
    frame: pd.DataFrame
    meta: dict


def meta_candidates(csv: Path) -> list[Path]:
    """Where the meta file of a results CSV may be, in the order they are tried."""
    name, out = csv.name, []
    if name.startswith("results") and name.endswith(".csv"):
        out.append(csv.with_name("meta" + name[len("results"):-len(".csv")] + ".json"))
    out += [csv.with_name(csv.stem + ".meta.json"), csv.with_name("meta.json")]
    return list(dict.fromkeys(out))


def check_yardstick(meta: dict, path: Path) -> None:
    y = meta.get("yardstick")
    if y is None:
        return
    kb.check_json(y, YARDSTICK_SCHEMA, path, "yardstick")
    for side in ("start", "end"):
        point = y.get(side)
        if point is None:
            continue
        where = f"yardstick.{side}"
        kb.check_json(point, YARDSTICK_POINT_SCHEMA, path, where)
        if point.get("loadavg") is not None:
            kb.check_json(point["loadavg"], ["nonnegative?"], path, where + ".loadavg")


def load(label: str, arg: str, max_bytes: int) -> Run:
    """A run: its CSV (read_csv, checked) and meta file ({} without one). UnusableInput for
    what cannot be used."""
    if not arg:
        raise kb.UnusableInput(f"the {label} run: an empty path (give a directory or a CSV)")
    path = Path(arg)
    if path.is_dir():
        csv, metas = path / "results.csv", [path / "meta.json"]
    else:
        csv = path
        metas = meta_candidates(path)
    meta_path = next((m for m in metas if m.exists()), None)
    meta = {}
    if meta_path is not None:
        meta = kb.read_json(meta_path, kb.MAX_META_BYTES)
        kb.check_json(meta, kb.META_SCHEMA, meta_path)
        check_yardstick(meta, meta_path)
    target = float(meta.get("target_gap", kb.DEFAULT_TARGET_GAP))
    frame = kb.read_csv(csv, target=target, max_bytes=max_bytes)
    if "metric_objective_gap" not in frame:
        raise kb.UnusableInput(f"{csv}: no objective_gap column (written before kinbench's "
                               "verdicts; rerun it)")
    return Run(label, csv, meta_path, frame, meta)


def field(meta: dict, dotted: str):
    value = meta
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return MISSING
        value = value[part]
    return value


def show(value) -> str:
    if value is MISSING:
        return "(absent)"
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 80 else text[:80] + "…"


def fingerprint_warnings(old: Run, new: Run) -> list[str]:
    """One line per field the two runs differ in, and per run whose machine was loaded or
    drifted (the module's docstring)."""
    out = []
    for run in (old, new):
        if run.meta_path is None:
            out.append(f"the {run.label} run has no meta file beside {run.csv}: its build, "
                       "machine and settings are not compared")
    if old.meta_path is not None and new.meta_path is not None:
        for f in FINGERPRINT:
            a, b = field(old.meta, f), field(new.meta, f)
            if (a is not MISSING or b is not MISSING) and a != b:
                out.append(f"the runs differ in {f}: old {show(a)}, new {show(b)}")
    for run in (old, new):
        y = run.meta.get("yardstick") or {}
        start, end = y.get("start") or {}, y.get("end") or {}
        cores = field(run.meta, "cpu.cores_allowed")
        if not isinstance(cores, int) or cores <= 0:
            cores = field(run.meta, "cpu.cores")
        load1 = (start.get("loadavg") or [None])[0]
        if isinstance(cores, int) and cores > 0 and load1 is not None and (
                load1 > LOAD_PER_CORE * cores):
            out.append(f"the {run.label} run started under load: yardstick.start.loadavg "
                       f"{load1:g} (1 minute) on {cores} cores, above {LOAD_PER_CORE:g} per core")
        a, b = start.get("kernel_s"), end.get("kernel_s")
        if a and b and abs(b / a - 1) > YARDSTICK_DRIFT:
            out.append(f"the {run.label} run's machine drifted: yardstick.start.kernel_s {a:.4g},"
                       f" yardstick.end.kernel_s {b:.4g} ({100 * (b / a - 1):+.0f} %)")
    return out


def time_units(old: Run, new: Run, use: bool) -> tuple[float, float, str, list[str]]:
    """(old unit, new unit, the line saying what the times are, warnings)."""
    if not use:
        return 1.0, 1.0, "times in seconds (--no-yardstick)", []
    yo, yn = old.meta.get("yardstick"), new.meta.get("yardstick")
    raw = "times in seconds, not normalised"
    if yo is None and yn is None:
        return 1.0, 1.0, raw, ["neither run has a yardstick (meta.json \"yardstick\"): times in "
                               "seconds, comparable only on one machine at one time"]
    if yo is None or yn is None:
        which = "old" if yo is None else "new"
        return 1.0, 1.0, raw, [f"the {which} run has no yardstick (meta.json \"yardstick\"): "
                               "times in seconds"]
    if yo.get("kernel") != yn.get("kernel"):
        return 1.0, 1.0, raw, ["the yardstick kernels differ (yardstick.kernel): times in "
                               "seconds"]
    units = []
    for run, y in ((old, yo), (new, yn)):
        u = y.get("unit_s")
        if u is None or not u > 0:
            return 1.0, 1.0, raw, [f"the {run.label} run's yardstick.unit_s is {show(u)}, not a "
                                   "positive number: times in seconds"]
        units.append(float(u))
    return (units[0], units[1], f"times in yardstick units (kernel {yo.get('kernel')}; unit_s "
            f"old {units[0]:.4g} s, new {units[1]:.4g} s)", [])


def holm(p: pd.Series) -> pd.Series:
    """Holm's step-down adjusted p-values of the non-NaN entries (NaN stays NaN):
    sorted ascending, p_(i) (m - i + 1), made non-decreasing, capped at 1."""
    valid = p.dropna().sort_values(kind="stable")
    m = len(valid)
    adjusted = np.minimum(1.0, np.maximum.accumulate(valid.to_numpy() * (m - np.arange(m))))
    return pd.Series(adjusted, index=valid.index).reindex(p.index)


def wilcoxon_p(log_ratios: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of the log ratios: zero differences dropped (Wilcoxon's
    own convention), exact up to EXACT_WILCOXON_MAX of the others, else the normal
    approximation; 1 when every ratio is exactly 1; NaN without a ratio."""
    if len(log_ratios) == 0:
        return math.nan
    d = log_ratios[log_ratios != 0]
    if len(d) == 0:
        return 1.0
    method = "exact" if len(d) <= EXACT_WILCOXON_MAX else "approx"
    return float(stats.wilcoxon(d, method=method).pvalue)


def geometric_mean_ci(log_ratios: np.ndarray, confidence: float, resamples: int,
                      seed: int) -> tuple[float, float]:
    """The percentile bootstrap interval of exp(mean(log ratios)) over the instances."""
    if len(log_ratios) < 2:
        return math.nan, math.nan
    if np.all(log_ratios == log_ratios[0]):
        v = math.exp(log_ratios[0])
        return v, v
    r = stats.bootstrap((log_ratios,), np.mean, confidence_level=confidence,
                        n_resamples=resamples, method="percentile",
                        random_state=np.random.default_rng(seed))
    return math.exp(r.confidence_interval.low), math.exp(r.confidence_interval.high)


def pair(old: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    """The rows both runs have, columns suffixed _old and _new."""
    def prepared(f: pd.DataFrame) -> pd.DataFrame:
        f = f.copy()
        if "solve_times_s" not in f:
            f["solve_times_s"] = ""
        return f

    return prepared(old).merge(prepared(new), on=KEY, suffixes=("_old", "_new"))


def row_tests(both: pd.DataFrame, unit_old: float = 1.0, unit_new: float = 1.0,
              alpha: float = 0.01) -> pd.DataFrame:
    """Per paired row: the two-sided Mann-Whitney U p of its timed samples (normalised by the
    units) and its direction (+1 new slower, -1 faster, by the medians), where both runs have
    MIN_SAMPLES or more and the same status; NaN elsewhere. `significant` is p < alpha."""
    p = np.full(len(both), math.nan)
    direction = np.zeros(len(both))
    same = (both["status_old"] == both["status_new"]).to_numpy()
    # Rows batched by their sample counts and whether their samples tie (scipy tests a batch
    # along an axis); each batch by the method scipy's "auto" picks for each of its rows:
    # exact unless samples tie or both runs have more than 8.
    batches: dict[tuple[int, int, bool], list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for i, (a, b) in enumerate(zip(both["solve_times_s_old"], both["solve_times_s_new"])):
        if not same[i] or not a or not b:
            continue
        x, y = kb.samples(a) / unit_old, kb.samples(b) / unit_new
        if len(x) < MIN_SAMPLES or len(y) < MIN_SAMPLES:
            continue
        ties = len(np.unique(np.concatenate([x, y]))) < len(x) + len(y)
        batches.setdefault((len(x), len(y), ties), []).append((i, x, y))
    for (nx, ny, ties), rows in batches.items():
        index = np.array([r[0] for r in rows])
        x, y = np.stack([r[1] for r in rows]), np.stack([r[2] for r in rows])
        method = "asymptotic" if ties or (nx > 8 and ny > 8) else "exact"
        p[index] = stats.mannwhitneyu(y, x, alternative="two-sided", axis=1,
                                      method=method).pvalue
        direction[index] = np.sign(np.median(y, axis=1) - np.median(x, axis=1))
    out = pd.DataFrame({"p": p, "direction": direction}, index=both.index)
    out["significant"] = out["p"] < alpha
    return out


def compare(old: pd.DataFrame, new: pd.DataFrame, time_ratio=1.2, alpha=0.01,
            success_drop=0.02, error_ratio=10.0, error_floor=1e-9, unit_old=1.0, unit_new=1.0,
            resamples=2000, seed=29) -> pd.DataFrame:
    """Per configuration of the rows both runs have: the time test, the status and accuracy
    checks, and `verdict` (the flags, or "ok"; `regression` says whether one is a regression,
    "faster" being none)."""
    both = pair(old, new)
    tests = row_tests(both, unit_old, unit_new, alpha)
    rows = []
    for cfg, g in both.groupby(CONFIG, sort=True):
        metric = "metric_" + kb.main_metrics(cfg[0])[0]
        # The same work in both runs: a row whose status did not change (ok in both, or at the
        # iteration cap in both: a slower backend that still runs out of iterations is slower).
        same = g[g["status_old"] == g["status_new"]]
        t_old = same["solve_time_s_old"].to_numpy(float) / unit_old
        t_new = same["solve_time_s_new"].to_numpy(float) / unit_new
        valid = np.isfinite(t_old) & np.isfinite(t_new) & (t_old > 0) & (t_new > 0)
        logr = np.log(t_new[valid] / t_old[valid])
        low, high = geometric_mean_ci(logr, 1 - alpha, resamples, seed)
        t = tests.loc[g.index]
        tested = t["p"].notna()
        share = {(s, side): float((g["status_" + side] == s).mean())
                 for s in ("ok", "inaccurate", "wrong_solution") for side in ("old", "new")}
        gaps = {side: (g[metric + "_" + side].dropna() if metric + "_" + side in g
                       else pd.Series(dtype=float)) for side in ("old", "new")}
        rows.append({
            "problem": cfg[0], "solver": cfg[1], "formulation": cfg[2], "init": cfg[3],
            "rows": len(g), "instances": int(valid.sum()),
            "time_ratio": math.exp(logr.mean()) if len(logr) else math.nan,
            "ci_low": low, "ci_high": high, "p": wilcoxon_p(logr),
            "rows_tested": int(tested.sum()),
            "rows_slower": int((t["significant"] & (t["direction"] > 0)).sum()),
            "rows_faster": int((t["significant"] & (t["direction"] < 0)).sum()),
            "status_changed": int((g["status_old"] != g["status_new"]).sum()),
            "lost_ok": int((g["ok_old"] & ~g["ok_new"]).sum()),
            "ok_old": share["ok", "old"], "ok_new": share["ok", "new"],
            "inaccurate_old": share["inaccurate", "old"],
            "inaccurate_new": share["inaccurate", "new"],
            "wrong_old": share["wrong_solution", "old"],
            "wrong_new": share["wrong_solution", "new"],
            "gap_old": float(gaps["old"].median()) if len(gaps["old"]) else math.nan,
            "gap_new": float(gaps["new"].median()) if len(gaps["new"]) else math.nan,
        })
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    table["p_holm"] = holm(table["p"])
    verdicts, regression = [], []
    for r in table.itertuples():
        flags, bad = [], False
        significant = r.p_holm < alpha
        if significant and r.ci_low > time_ratio:
            flags.append("slower")
            bad = True
        if significant and r.ci_high < 1 / time_ratio:
            flags.append("faster")
        if r.lost_ok:
            flags.append(f"{r.lost_ok} row{'s' if r.lost_ok > 1 else ''} no longer ok")
            bad = True
        if r.ok_old - r.ok_new > success_drop:
            flags.append("less often ok")
            bad = True
        if r.wrong_new - r.wrong_old > success_drop:
            flags.append("more often wrong")
            bad = True
        if (np.isfinite(r.gap_new) and r.gap_new > error_floor
                and (not np.isfinite(r.gap_old) or r.gap_new > error_ratio * max(r.gap_old,
                                                                              error_floor))):
            flags.append("less accurate")
            bad = True
        verdicts.append(", ".join(flags) or "ok")
        regression.append(bad)
    table["verdict"] = verdicts
    table["regression"] = regression
    return table


def status_changes(old: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    """The paired rows whose status differs: the key, old_status, new_status."""
    both = pair(old, new)
    changed = both[both["status_old"] != both["status_new"]]
    return changed[KEY + ["status_old", "status_new"]].rename(
        columns={"status_old": "old_status", "status_new": "new_status"}).reset_index(drop=True)


def print_table(frame: pd.DataFrame) -> None:
    with pd.option_context("display.width", 250, "display.max_rows", None,
                           "display.max_columns", None, "display.max_colwidth", 60,
                           "display.float_format", "{:.3g}".format):
        print(frame.to_string(index=False))


SHOWN_COLUMNS = ["problem", "solver", "formulation", "init", "rows", "instances", "time_ratio",
                 "ci_low", "ci_high", "p_holm", "rows_tested", "rows_slower", "rows_faster",
                 "status_changed", "ok_old", "ok_new", "wrong_old", "wrong_new", "gap_old",
                 "gap_new", "verdict"]


def int_option(low: int, high: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = low - 1
        if not low <= v <= high:
            raise argparse.ArgumentTypeError(f"{kb.shown(text)} is not an integer from {low} "
                                             f"to {high}")
        return v
    return parse


def main(argv=None) -> int:
    ap = kb.ArgumentParser(prog="compare.py", description=__doc__,
                           formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("old", help="the old run: a directory, or a results CSV")
    ap.add_argument("new", help="the new run: a directory, or a results CSV")
    ap.add_argument("--time-ratio", type=kb.number_option(1.0), default=1.2,
                    help="call a configuration slower when its whole interval of the ratio "
                         "new/old lies above this (≥ 1; default 1.2), faster below its "
                         "reciprocal")
    ap.add_argument("--alpha", type=kb.number_option(0.0, 0.5, low_open=True), default=0.01,
                    help="significance level of the tests, after Holm across configurations; "
                         "the interval's confidence is 1 - alpha (> 0 and ≤ 0.5; default 0.01)")
    ap.add_argument("--no-yardstick", action="store_true",
                    help="compare seconds, even when both runs have a yardstick")
    ap.add_argument("--resamples", type=int_option(100, 1000000), default=2000,
                    help="bootstrap resamples of a configuration's instances (default 2000)")
    ap.add_argument("--seed", type=int_option(0, 2 ** 32 - 1), default=29,
                    help="seed of the bootstrap (default 29)")
    ap.add_argument("--success-drop", type=kb.number_option(0.0, 1.0), default=0.02,
                    help="flag an ok share that drops, or a wrong_solution share that grows, "
                         "by more than this (0 to 1; default 0.02)")
    ap.add_argument("--error-ratio", type=kb.number_option(1.0), default=10.0,
                    help="flag a median objective gap that grows by more than this factor "
                         "(≥ 1; default 10) ...")
    ap.add_argument("--error-floor", type=kb.number_option(0.0), default=1e-9,
                    help="... and to more than this (≥ 0; default 1e-9)")
    kb.add_max_input_option(ap)
    args = ap.parse_args(argv)
    try:
        old = load("old", args.old, kb.max_input_bytes(args))
        new = load("new", args.new, kb.max_input_bytes(args))
    except kb.UnusableInput as e:
        print(f"compare.py: {e}", file=sys.stderr)
        return 2
    unit_old, unit_new, units_line, unit_warnings = time_units(old, new, not args.no_yardstick)
    try:
        table = compare(old.frame, new.frame, time_ratio=args.time_ratio, alpha=args.alpha,
                        success_drop=args.success_drop, error_ratio=args.error_ratio,
                        error_floor=args.error_floor, unit_old=unit_old, unit_new=unit_new,
                        resamples=args.resamples, seed=args.seed)
    except kb.PluginError as e:
        print(f"compare.py: {e}", file=sys.stderr)
        return 2
    if table.empty:
        print("compare.py: the two runs have no row in common", file=sys.stderr)
        return 2
    for w in fingerprint_warnings(old, new) + unit_warnings:
        print(f"compare.py: warning: {w}", file=sys.stderr)

    paired = int(table["rows"].sum())
    print(f"old: {old.csv} ({len(old.frame)} rows); new: {new.csv} ({len(new.frame)} rows)")
    print(f"{paired} rows in both runs; {len(old.frame) - paired} only in the old run, "
          f"{len(new.frame) - paired} only in the new run (not compared)")
    print(units_line)
    print(f"\nTime, per configuration (instances with the same status in both runs): time_ratio is the geometric "
          f"mean of new/old, ci its {100 * (1 - args.alpha):g} % percentile bootstrap "
          f"interval ({args.resamples} resamples, seed {args.seed}), p_holm the Wilcoxon "
          f"signed-rank p after Holm across {int(table['p'].notna().sum())} configurations; "
          f"slower when p_holm < {args.alpha:g} and ci_low > {args.time_ratio:g}.")
    without = [r.label for r in (old, new) if "solve_times_s" not in r.frame]
    if without:
        whose = ("neither run's CSV has a" if len(without) == 2
                 else f"the {without[0]} run's CSV has no")
        print(f"Per-row test skipped: {whose} solve_times_s column (written before issue 29); "
              "the configuration test uses the medians.")
    else:
        tested = int(table["rows_tested"].sum())
        print(f"rows_slower/rows_faster: rows whose Mann-Whitney U p < {args.alpha:g} (raw, "
              f"not corrected; by chance about {args.alpha * tested:.3g} of the {tested} rows "
              f"tested: same status, ≥ {MIN_SAMPLES} samples in each run).")
    few = int(((table["instances"] > 0) & (2.0 ** (1 - table["instances"]) >= args.alpha)).sum())
    if few:
        print(f"{few} configuration(s) have too few instances to reach p < {args.alpha:g}.")
    print()
    print_table(table[SHOWN_COLUMNS])

    changes = status_changes(old.frame, new.frame)
    print(f"\nStatus changes: {len(changes)} of the {paired} rows in both runs")
    if len(changes):
        counts = (changes.assign(change=changes["old_status"] + " → " + changes["new_status"])
                  .groupby(CONFIG + ["change"], sort=True).size().reset_index(name="rows"))
        print_table(counts)
        print()
        shown = changes.head(SHOWN_STATUS_CHANGES).assign(
            change=lambda c: c["old_status"] + " → " + c["new_status"])
        print_table(shown[KEY + ["change"]])
        if len(changes) > SHOWN_STATUS_CHANGES:
            print(f"… and {len(changes) - SHOWN_STATUS_CHANGES} more")

    faster = table[table["verdict"].str.contains("faster")]
    bad = table[table["regression"]]
    if len(faster):
        print(f"\ncompare.py: {len(faster)} configuration(s) faster: "
              + "; ".join(" ".join(r) for r in faster[CONFIG].itertuples(index=False, name=None)),
              file=sys.stderr)
    if len(bad):
        print(f"\ncompare.py: {len(bad)} regression(s): "
              + "; ".join(" ".join(r[:4]) + f" ({r[4]})"
                          for r in bad[CONFIG + ["verdict"]].itertuples(index=False, name=None)),
              file=sys.stderr)
        return 1
    print("\ncompare.py: no regression", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(kb.script_main(main))
