#!/usr/bin/env python3
"""Compare two kinbench runs: BASE_DIR NEW_DIR (each with results.csv).

    python3 analysis/compare.py results/ new_results/ [--time-ratio 1.5] ...

Per solver configuration (problem, solver, formulation, init), over the rows both runs have
(same row key): the ratio of median solve times (new / base, of rows ok in both), the change
in the share of each verdict (ok: the reference reached; inaccurate: in its basin but above
the target; wrong_solution), and the change in the median objective gap (rows with an answer;
docs/design.md, Verdicts). Flags, and exits with 1 when any configuration regresses:

* slower: the median-time ratio exceeds --time-ratio (default 1.5: this machine's medians
  move by up to 30 % between runs, so smaller ratios are not evidence);
* less often ok: the ok share drops by more than --success-drop (default 0.02);
* more often wrong: the wrong_solution share grows by more than --success-drop;
* less accurate: the median objective gap grows by more than --error-ratio (default 10) and
  to more than --error-floor (default 1e-9; below that both are rounding).

The accuracy metric is the first of the problem's main metrics, from its analysis plug-in
(problems/<id>/analysis.py; objective_gap, which every plug-in lists first and which a problem
without a plug-in is measured by).

Each threshold is a finite number in its range (--help); a results.csv is read only when it
is a regular file of at most --max-input-mb MiB and every column holds what
docs/csv-schema.md says (analysis/README.md, "Reading and writing, checked").

Exit codes: 0 no regression, 1 regressions (listed) or a closed stdout or stderr (the table
was not printed whole), 2 unusable input (a file, a threshold) or an analysis plug-in that
declares too little or raises (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kbanalysis as kb  # noqa: E402

KEY = kb.ROW_KEY
CONFIG = ["problem", "solver", "formulation", "init"]


def compare(base: pd.DataFrame, new: pd.DataFrame, time_ratio=1.5, success_drop=0.02,
            error_ratio=10.0, error_floor=1e-9) -> pd.DataFrame:
    both = base.merge(new, on=KEY, suffixes=("_base", "_new"))
    rows = []
    for cfg, g in both.groupby(CONFIG, sort=True):
        metric = "metric_" + kb.main_metrics(cfg[0])[0]
        okok = g[g["ok_base"] & g["ok_new"]]
        ratio = (float(np.median(okok["solve_time_s_new"]) / np.median(okok["solve_time_s_base"]))
                 if len(okok) and np.median(okok["solve_time_s_base"]) > 0 else np.nan)
        share = {(s, side): (g["status_" + side] == s).mean()
                 for s in ("ok", "inaccurate", "wrong_solution") for side in ("base", "new")}
        e_base = g[metric + "_base"].median() if metric + "_base" in g else np.nan
        e_new = g[metric + "_new"].median() if metric + "_new" in g else np.nan
        flags = []
        if np.isfinite(ratio) and ratio > time_ratio:
            flags.append("slower")
        if share["ok", "base"] - share["ok", "new"] > success_drop:
            flags.append("less often ok")
        if share["wrong_solution", "new"] - share["wrong_solution", "base"] > success_drop:
            flags.append("more often wrong")
        if (np.isfinite(e_new) and e_new > error_floor
                and (not np.isfinite(e_base) or e_new > error_ratio * max(e_base, error_floor))):
            flags.append("less accurate")
        rows.append({"problem": cfg[0], "solver": cfg[1], "formulation": cfg[2], "init": cfg[3],
                     "rows": len(g), "time_ratio": ratio, "ok_base": share["ok", "base"],
                     "ok_new": share["ok", "new"], "inaccurate_base": share["inaccurate", "base"],
                     "inaccurate_new": share["inaccurate", "new"],
                     "wrong_base": share["wrong_solution", "base"],
                     "wrong_new": share["wrong_solution", "new"], "gap_base": e_base,
                     "gap_new": e_new, "verdict": ", ".join(flags) or "ok"})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = kb.ArgumentParser(prog="compare.py", description=__doc__,
                           formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("base")
    ap.add_argument("new")
    ap.add_argument("--time-ratio", type=kb.number_option(1.0), default=1.5,
                    help="flag a median-time ratio above this (≥ 1; default 1.5)")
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
    frames = []
    for d in (args.base, args.new):
        path = Path(d) / "results.csv"
        try:
            frames.append(kb.read_csv(path, max_bytes=kb.max_input_bytes(args)))
        except kb.UnusableInput as e:
            print(f"compare.py: {e}", file=sys.stderr)
            return 2
        if "metric_objective_gap" not in frames[-1]:
            print(f"compare.py: {path}: no objective_gap column (written before kinbench's "
                  "verdicts; rerun it)", file=sys.stderr)
            return 2
    try:
        table = compare(*frames, time_ratio=args.time_ratio, success_drop=args.success_drop,
                        error_ratio=args.error_ratio, error_floor=args.error_floor)
    except kb.PluginError as e:
        print(f"compare.py: {e}", file=sys.stderr)
        return 2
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
    sys.exit(kb.script_main(main))
