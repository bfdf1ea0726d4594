#!/usr/bin/env python3
"""Compare two kinbench runs: BASE_DIR NEW_DIR (each with results.csv).

    python3 analysis/compare.py results/ new_results/ [--time-ratio 1.5] ...

Per solver configuration (problem, solver, formulation, init), over the rows both runs have
(same row key): the ratio of median solve times (new / base, of rows ok in both), the change
in success rate, and the change in the median of the problem's main error metric (ok rows).
Flags, and exits with 1 when any configuration regresses:

* slower: the median-time ratio exceeds --time-ratio (default 1.5: this machine's medians
  move by up to 30 % between runs, so smaller ratios are not evidence);
* less often ok: the success rate drops by more than --success-drop (default 0.02);
* less accurate: the median error grows by more than --error-ratio (default 10) and to more
  than --error-floor (default 1e-9; below that both are rounding).

Exit codes: 0 no regression, 1 regressions (listed), 2 unusable input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kbanalysis as kb  # noqa: E402

KEY = ["problem", "instance", "formulation", "solver", "trial", "seed", "noise", "init"]
CONFIG = ["problem", "solver", "formulation", "init"]


def compare(base: pd.DataFrame, new: pd.DataFrame, time_ratio=1.5, success_drop=0.02,
            error_ratio=10.0, error_floor=1e-9) -> pd.DataFrame:
    both = base.merge(new, on=KEY, suffixes=("_base", "_new"))
    rows = []
    for cfg, g in both.groupby(CONFIG, sort=True):
        problem = cfg[0]
        metric = "metric_" + kb.MAIN_METRICS.get(problem, ["?"])[0]
        okok = g[g["ok_base"] & g["ok_new"]]
        ratio = (float(np.median(okok["solve_time_s_new"]) / np.median(okok["solve_time_s_base"]))
                 if len(okok) and np.median(okok["solve_time_s_base"]) > 0 else np.nan)
        s_base, s_new = g["ok_base"].mean(), g["ok_new"].mean()
        e_base = g.loc[g["ok_base"], metric + "_base"].median() if metric + "_base" in g else np.nan
        e_new = g.loc[g["ok_new"], metric + "_new"].median() if metric + "_new" in g else np.nan
        flags = []
        if np.isfinite(ratio) and ratio > time_ratio:
            flags.append("slower")
        if s_base - s_new > success_drop:
            flags.append("less often ok")
        if (np.isfinite(e_new) and e_new > error_floor
                and (not np.isfinite(e_base) or e_new > error_ratio * max(e_base, error_floor))):
            flags.append("less accurate")
        rows.append({"problem": cfg[0], "solver": cfg[1], "formulation": cfg[2], "init": cfg[3],
                     "rows": len(g), "time_ratio": ratio, "success_base": s_base,
                     "success_new": s_new, "error_metric": metric[len("metric_"):],
                     "error_base": e_base, "error_new": e_new, "verdict": ", ".join(flags) or "ok"})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("base")
    ap.add_argument("new")
    ap.add_argument("--time-ratio", type=float, default=1.5)
    ap.add_argument("--success-drop", type=float, default=0.02)
    ap.add_argument("--error-ratio", type=float, default=10.0)
    ap.add_argument("--error-floor", type=float, default=1e-9)
    args = ap.parse_args(argv)
    frames = []
    for d in (args.base, args.new):
        path = Path(d) / "results.csv"
        if not path.exists():
            print(f"compare.py: {path}: no such file", file=sys.stderr)
            return 2
        frames.append(kb.read_csv(path))
    table = compare(*frames, time_ratio=args.time_ratio, success_drop=args.success_drop,
                    error_ratio=args.error_ratio, error_floor=args.error_floor)
    if table.empty:
        print("compare.py: the two runs have no row in common", file=sys.stderr)
        return 2
    with pd.option_context("display.width", 200, "display.max_rows", None,
                           "display.float_format", "{:.3g}".format):
        print(table.to_string(index=False))
    bad = table[table["verdict"] != "ok"]
    if len(bad):
        print(f"\ncompare.py: {len(bad)} regression(s)", file=sys.stderr)
        return 1
    print("\ncompare.py: no regression", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
