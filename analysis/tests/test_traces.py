"""The report on traces (issue 29, item 3) on the fixture's traces.csv, hand-made beside its
results.csv (docs/csv-schema.md, traces.csv):

* kabsch (closed form, 6 parameters): one point per row, gap 0 at 1 µs, 0 evaluations.
* paper: row 0 one point, gap 5e-7 at 2 µs; row 1 (failed) one point without an answer.
* ceres reduced, row 0: gap 2 at t 0 (1 evaluation), 1e-3 at 10 µs but infeasible (2), 5e-4
  at 20 µs (4), 5e-7 at 30 µs (5), 1e-12 at 40 µs (6, final). Row 1: gap 1 at t 0 (1), 0 at
  2 µs (3, final).

Every expected value below is computed by hand from these lines."""

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
import kbanalysis as kb  # noqa: E402
import kbplot  # noqa: E402
import report  # noqa: E402

FIXTURE = HERE / "fixture"
TARGETS = kb.TARGETS  # 1e-1 ... 1e-8


@pytest.fixture
def frame():
    return kb.read_csv(FIXTURE / "results.csv")


@pytest.fixture
def traces():
    return kb.read_traces(FIXTURE / "traces.csv")


def with_config(traces, frame):
    return report.traced_rows(traces, frame)[0]


def hits_of(hits, solver, trial):
    h = hits[(hits["solver"] == solver) & (hits["trial"] == trial)].sort_values("target",
                                                                                ascending=False)
    return list(h["time_s"]), list(h["evaluations"])


def test_hitting_times_by_hand(traces):
    hits = kb.hitting_times(traces)
    assert len(hits) == 6 * len(TARGETS)
    times, evals = hits_of(hits, "ceres", 0)
    # 1e-1, 1e-2, 1e-3: the point at 20 µs (gap 5e-4), not the infeasible one at 10 µs whose
    # gap 1e-3 is within them; 1e-4 … 1e-6: 30 µs (5e-7); 1e-7, 1e-8: the final 40 µs (1e-12).
    assert times == [2e-5] * 3 + [3e-5] * 3 + [4e-5] * 2
    assert evals == [4.0] * 3 + [5.0] * 3 + [6.0] * 2
    assert hits_of(hits, "ceres", 1) == ([2e-6] * 8, [3.0] * 8)
    assert hits_of(hits, "kabsch", 0) == ([1e-6] * 8, [0.0] * 8)
    # paper row 0, gap 5e-7: targets down to 1e-6, never 1e-7 and 1e-8.
    assert hits_of(hits, "paper", 0) == ([2e-6] * 6 + [math.inf] * 2, [0.0] * 6 + [math.inf] * 2)
    # paper row 1: its one point has no answer (no objective, no feasible flag): never.
    assert hits_of(hits, "paper", 1) == ([math.inf] * 8, [math.inf] * 8)


def test_a_hand_made_trace_hits_at_its_first_feasible_point():
    # Gaps 0.5 (feasible), 0.05 (infeasible), 0.02 (feasible), -0.1 (infeasible: below the
    # reference but not an answer), 1e-9 (feasible): target 0.1 at the third point, not the
    # second; 1e-3 at the last; 1e-10 never.
    t = pd.DataFrame({c: "x" for c in kb.ROW_KEY}, index=range(5))
    t = t.assign(trial=0, point=range(5), time_s=[0.0, 1.0, 2.0, 3.0, 4.0],
                 evaluations=[1, 2, 3, 4, 5], parameters=2,
                 objective_gap=[0.5, 0.05, 0.02, -0.1, 1e-9], feasible=[1, 0, 1, 0, 1])
    h = kb.hitting_times(t, targets=[0.1, 1e-3, 1e-10])
    assert list(h["time_s"]) == [2.0, 4.0, math.inf]
    assert list(h["evaluations"]) == [3.0, 5.0, math.inf]


def test_ecdf_steps_fall_at_different_times_for_different_targets(frame, traces):
    pairs = kb.rows_hitting(frame, kb.hitting_times(traces))
    budgets = [1e-6, 2e-6, 2e-5, 3e-5, 4e-5]
    e = kb.traced_ecdf(pairs, budgets)
    # ceres reduced, 16 pairs: row 1's 8 at 2 µs, row 0's 3 at 20, 3 at 30 and 2 at 40 µs.
    assert list(e["ceres reduced"]) == [0, 8 / 16, 11 / 16, 14 / 16, 1.0]
    assert list(e["kabsch"]) == [1.0] * 5
    assert list(e["paper"]) == [0, 6 / 16, 6 / 16, 6 / 16, 6 / 16]
    # Against evaluations: row 1 at 3, row 0 at 4, 5 and 6.
    e = kb.traced_ecdf(pairs, [2, 3, 4, 5, 6], by="evaluations")
    assert list(e["ceres reduced"]) == [0, 8 / 16, 11 / 16, 14 / 16, 1.0]
    # The end-point ECDF (no traces) puts all of row 0's targets at its solve time, 40 µs.
    old = kb.ecdf(frame, budgets)
    assert list(old["ceres reduced"]) == [0, 8 / 16, 8 / 16, 8 / 16, 1.0]


def test_the_report_draws_the_traced_ecdf_with_steps_per_target(tmp_path, monkeypatch):
    drawn = {}
    real = report.step_plot

    def capture(x, curves, path, *a, **k):
        drawn[Path(path).name] = (np.asarray(x), curves)
        real(x, curves, path, *a, **k)

    monkeypatch.setattr(report, "step_plot", capture)
    assert report.main([str(FIXTURE), "--out", str(tmp_path / "out")]) == 0
    x, curves = drawn["rigid_correction_ecdf.png"]
    levels = sorted(set(np.round(curves["ceres reduced"], 9)))
    assert levels == [0.0, 0.5, 0.6875, 0.875, 1.0]
    # each level where the hand-computed hitting time puts it
    assert curves["ceres reduced"][np.searchsorted(x, 2.5e-5)] == 0.6875
    x, curves = drawn["rigid_correction_ecdf_evaluations.png"]
    assert sorted(set(np.round(curves["ceres reduced"], 9))) == levels


def test_data_profile_by_hand(frame, traces):
    # n_p + 1 = 7. τ = the row's target_gap (the fixture has none: meta's default 1e-6):
    # ceres row 1 at 3 evaluations (α 3/7), row 0 at 5 (the 5e-7 point; α 5/7); τ = 1e-3:
    # row 0 at 4 (α 4/7). kabsch at 0 evaluations; paper's row 1 never.
    alphas = [0.0, 0.4, 3 / 7, 0.5, 4 / 7, 0.6, 5 / 7, 10.0]
    d = kb.data_profile(frame, traces, alphas)
    assert list(d["ceres reduced"]) == [0, 0, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0]
    assert list(d["kabsch"]) == [1.0] * 8
    assert list(d["paper"]) == [0.5] * 8
    d = kb.data_profile(frame, traces, alphas, tolerance=1e-3)
    assert list(d["ceres reduced"]) == [0, 0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0]
    # A row's own target_gap (issue 28) is its τ: at 1e-3 for row 0 it is reached at 4.
    own = frame.assign(target_gap=[1e-6, 1e-6, 1e-3, 1e-6, 1e-6, 1e-6])
    assert list(kb.data_profile(own, traces, [4 / 7])["ceres reduced"]) == [1.0]


def test_convergence_median_and_quartiles_by_hand(frame, traces):
    tr = with_config(traces, frame)
    ceres = tr[tr["solver"] == "ceres"]
    # Best-so-far gap over feasible points with time ≤ x. Row 0: 2 until 20 µs (the 1e-3 at
    # 10 µs is infeasible), 5e-4 from 20 µs, 5e-7 from 30 µs, 1e-12 from 40 µs. Row 1: 1 until
    # 2 µs, then 0, drawn at the floor 1e-16. Two rows: median = their mean, q1/q3 a quarter
    # and three quarters of the way from the lower to the higher (np.quantile's default).
    grid = [1e-6, 1.5e-5, 2.5e-5, 5e-5]
    c = kb.convergence(ceres, grid)
    pairs = [(1.0, 2.0), (1e-16, 2.0), (1e-16, 5e-4), (1e-16, 1e-12)]
    assert list(c["median"]) == pytest.approx([(a + b) / 2 for a, b in pairs], rel=1e-12)
    assert list(c["q1"]) == pytest.approx([a + (b - a) / 4 for a, b in pairs], rel=1e-12)
    assert list(c["q3"]) == pytest.approx([a + 3 * (b - a) / 4 for a, b in pairs], rel=1e-12)
    assert set(c["rows"]) == {2}
    # Against evaluations: before the first point (0.5 < 1) no row has a value: inf. After
    # its trace ended (100 evaluations) each row holds its final value.
    c = kb.convergence(ceres, [0.5, 1, 3, 4.5, 100], by="evaluations")
    pairs = [(1.0, 2.0), (1e-16, 2.0), (1e-16, 5e-4), (1e-16, 1e-12)]
    assert math.isinf(c["median"].iloc[0]) and math.isinf(c["q1"].iloc[0])
    assert list(c["median"].iloc[1:]) == pytest.approx([(a + b) / 2 for a, b in pairs])
    # paper: row 0 at 5e-7 from 2 µs, row 1 never feasible (inf): the median and q3 are inf,
    # q1 (a quarter of the way to inf) too; before 2 µs all three.
    c = kb.convergence(tr[tr["solver"] == "paper"], [1e-6, 1e-5])
    assert [math.isinf(v) for v in c["median"]] == [True, True]
    assert [math.isinf(v) for v in c["q1"]] == [True, True]


def test_quantiles_with_inf_are_numpys_where_finite():
    v = np.array([[3.0, 1.0, 2.0, 10.0], [5.0, 7.0, math.inf, math.inf]]).T
    q = kb.quantiles_with_inf(v, [0.25, 0.5, 0.75])
    assert list(q[:, 0]) == list(np.quantile(v[:, 0], [0.25, 0.5, 0.75]))
    # 5, 7, inf, inf: q1 = 5 + 0.75·2; the median halfway between 7 and inf is inf.
    assert q[0, 1] == 6.5 and math.isinf(q[1, 1]) and math.isinf(q[2, 1])


def test_bootstrap_ci_contains_the_estimate_and_is_fixed_by_the_seed():
    rng = np.random.default_rng(1)
    ok = (rng.random(200) < 0.9).astype(float)
    times = rng.lognormal(-10, 1, 200)
    for values, stat in ((ok, np.mean), (times, np.median)):
        lo, hi = kb.bootstrap_ci(values, stat)
        assert lo <= stat(values) <= hi and lo < hi
        assert kb.bootstrap_ci(values, stat) == (lo, hi)  # the same seed: the same interval
    # Another seed, other resamples: the interval of the continuous times moves (the share's
    # bounds are multiples of 1/200 and may stay).
    assert kb.bootstrap_ci(times, np.median, seed=7) != kb.bootstrap_ci(times, np.median)
    # 200 Bernoulli(0.9) rows: the interval is about ±2·sqrt(0.09/200) = ±0.042 wide.
    lo, hi = kb.bootstrap_ci(ok, np.mean)
    assert 0.05 < hi - lo < 0.12
    assert kb.bootstrap_ci([3.0] * 5, np.median) == (3.0, 3.0)
    assert all(math.isnan(v) for v in kb.bootstrap_ci([], np.mean))


def test_summary_intervals_in_the_report_tables(frame, tmp_path):
    ci = kb.summary_intervals(frame, 10.0).set_index("config")
    # paper: ok on 1 of 2 rows; charged times 2 µs and 10 s. Resamples of 2 rows give a mean
    # of 0, 0.5 or 1 and medians 2 µs, (2 µs + 10 s)/2 or 10 s: the 95 % interval spans all.
    assert (ci.loc["paper", "success_lo"], ci.loc["paper", "success_hi"]) == (0.0, 1.0)
    assert ci.loc["paper", "median_time_lo"] == pytest.approx(2e-6)
    assert ci.loc["paper", "median_time_hi"] == pytest.approx(10.0)
    assert (ci.loc["kabsch", "success_lo"], ci.loc["kabsch", "success_hi"]) == (1.0, 1.0)
    r = run_report(FIXTURE, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "out" / "REPORT.md").read_text()
    assert "| paper | 2 | 50 % [0 %, 100 %] |" in text
    assert "| 5 s [2 µs, 10 s] |" in text
    assert "on 100 % [100 %, 100 %] of its 2 rows" in text


def run_report(results_dir, out):
    return subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(results_dir),
                           "--out", str(out)], capture_output=True, text=True)


def test_report_with_traces_draws_and_describes_the_trace_figures(tmp_path):
    r = run_report(FIXTURE, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    figs = tmp_path / "out" / "figures"
    for stem in ("ecdf", "ecdf_evaluations", "convergence", "data_profile"):
        assert (figs / f"rigid_correction_{stem}.png").stat().st_size > 1000, stem
    text = (tmp_path / "out" / "REPORT.md").read_text()
    for line in ("![fixed-target ECDF against time](figures/rigid_correction_ecdf.png)",
                 "![fixed-target ECDF against evaluations](figures/rigid_correction_ecdf_"
                 "evaluations.png)",
                 "![convergence](figures/rigid_correction_convergence.png)",
                 "![data profile](figures/rigid_correction_data_profile.png)"):
        assert line in text
    assert "traces.csv: 11 points of 6 rows' traced replays" in text
    assert "ended at the timed row's answer (x_matches_row) on 5 of them" in text
    # The fixture's final trace times equal the rows' solve times.
    assert ("its final time over the row's timed median (solve_time_s): median 1, quartiles 1 "
            "and 1 over 6 rows.") in text
    assert "at most 8: `ceres reduced`, `kabsch`, `paper`" in text


def test_report_without_traces_still_works_and_says_so(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    shutil.copy(FIXTURE / "results.csv", d / "results.csv")
    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "rigid_correction_convergence.png").write_bytes(b"an old one")
    r = run_report(d, out)
    assert r.returncode == 0, r.stderr
    text = (out / "REPORT.md").read_text()
    assert "_No traces.csv beside the results" in text
    assert "drawn from each row's end point" in text
    assert (out / "figures" / "rigid_correction_ecdf.png").exists()
    for stem in ("ecdf_evaluations", "convergence", "data_profile"):
        assert not (out / "figures" / f"rigid_correction_{stem}.png").exists(), stem


def trace_lines():
    return (FIXTURE / "traces.csv").read_text().splitlines()


def edited(tmp_path, name, edit) -> Path:
    """A run directory with the fixture's results.csv and its traces.csv through edit(lines)."""
    d = tmp_path / name
    d.mkdir()
    shutil.copy(FIXTURE / "results.csv", d / "results.csv")
    (d / "traces.csv").write_text("\n".join(edit(trace_lines())) + "\n")
    return d


def field(lines, line, column, value):
    """The lines with one field (line number as in the file, 1 the header) set to value."""
    header = lines[0].split(",")
    out = list(lines)
    f = out[line - 1].split(",")
    f[header.index(column)] = value
    out[line - 1] = ",".join(f)
    return out


MALFORMED = {
    "no column": (lambda ls: [",".join(x.split(",")[:-1]) for x in ls],
                  "no column 'x_matches_row'"),
    "a torn row": (lambda ls: ls[:-1] + [ls[-1].rsplit(",", 3)[0]], "line 12: 20 fields"),
    "text as a time": (lambda ls: field(ls, 5, "time_s", "soon"), "line 5: column 'time_s'"),
    "inf objective": (lambda ls: field(ls, 5, "objective", "inf"),
                      "line 5: column 'objective' holds 'inf', not a finite number"),
    "negative time": (lambda ls: field(ls, 4, "time_s", "-1"), "line 4: column 'time_s'"),
    "feasible 2": (lambda ls: field(ls, 5, "feasible", "2"), "line 5: column 'feasible'"),
    "fractional count": (lambda ls: field(ls, 5, "evaluations", "2.5"),
                         "line 5: column 'evaluations'"),
    "points out of order": (lambda ls: ls[:4] + [ls[5], ls[4]] + ls[6:],
                            "line 5: column 'point' holds '2', not the next point"),
    "time going back": (lambda ls: field(ls, 6, "time_s", "1e-06"),
                        "line 6: column 'time_s' holds '1e-06', less than the previous"),
    "final too early": (lambda ls: field(ls, 6, "final", "1"), "line 6: column 'final'"),
    "no final": (lambda ls: field(ls, 8, "final", "0"), "line 8: column 'final'"),
    "parameters change": (lambda ls: field(ls, 6, "parameters", "7"),
                          "line 6: column 'parameters'"),
    "gap without objective": (lambda ls: field(ls, 10, "objective_gap", "0"),
                              "line 10: column 'objective_gap'"),
    "feasible without objective": (lambda ls: field(ls, 10, "feasible", "1"),
                                   "line 10: column 'feasible'"),
    "x_matches_row not final": (lambda ls: field(ls, 4, "x_matches_row", "1"),
                                "line 4: column 'x_matches_row'"),
    "bad problem id": (lambda ls: field(ls, 2, "problem", "../x"), "line 2: column 'problem'"),
    "seed text": (lambda ls: field(ls, 2, "seed", "one"), "line 2: column 'seed'"),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_read_traces_rejects_a_malformed_file_in_one_line(tmp_path, name):
    edit, message = MALFORMED[name]
    d = edited(tmp_path, name.replace(" ", "_"), edit)
    with pytest.raises(kb.UnusableInput) as e:
        kb.read_traces(d / "traces.csv")
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_report_exits_2_on_a_malformed_traces_csv_and_writes_nothing(tmp_path):
    d = edited(tmp_path, "bad", lambda ls: field(ls, 6, "time_s", "1e-06"))
    r = run_report(d, tmp_path / "out")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "traces.csv: line 6" in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()
    # A directory where traces.csv should be, and one larger than its bound.
    d = edited(tmp_path, "dir", lambda ls: ls)
    (d / "traces.csv").unlink()
    (d / "traces.csv").mkdir()
    r = run_report(d, tmp_path / "out")
    assert r.returncode == 2 and "traces.csv: a directory, not a file" in r.stderr
    with pytest.raises(kb.UnusableInput, match="more than the 100 this reads"):
        kb.read_traces(FIXTURE / "traces.csv", max_bytes=100)


def test_trace_lines_of_no_row_are_left_out_and_counted(tmp_path, frame, traces):
    d = edited(tmp_path, "orphan", lambda ls: ls + [ls[1].replace(",kabsch,", ",ghost,")])
    r = run_report(d, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "out" / "REPORT.md").read_text()
    assert "Left out: 1 trace lines of no row of results.csv" in text


def test_log_axes_are_labelled_in_plain_text(tmp_path):
    # text.parse_math is off (names are text): the default log tick labels, mathtext, would
    # be printed as "$\mathdefault{10^{-6}}$".
    fig, ax = kbplot.plt.subplots()
    ax.plot([1e-6, 1e-3, 1.0], [1e-12, 1e-6, 1.0])
    ax.set_xscale("log")
    ax.set_yscale("log")
    kbplot.plain_log_ticks(fig)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels()]
    assert any(labels) and not any("$" in t for t in labels), labels
    kbplot.save(fig, tmp_path / "log.png")


def test_the_convergence_lines_are_at_most_eight_one_per_solver():
    rows = []
    for s in range(12):
        for formulation, t in (("a", 1.0), ("b", 2.0)):
            for trial in (0, 1):
                # s00, s03, s06, s09: one ok row (b, trial 0); the others two per configuration
                ok = (trial == 0 and formulation == "b") if s % 3 == 0 else True
                rows.append({"solver": f"s{s:02d}", "formulation": formulation,
                             "init": "default", "solver_options": "", "ok": ok,
                             "solve_time_s": t * (s + 1), "config": f"s{s:02d} {formulation}"})
    picked = report.trace_lines(pd.DataFrame(rows))
    assert picked["solver"].nunique() == picked["config"].nunique() == report.MAX_TRACE_LINES
    # Each solver's best: the most ok rows, then the faster (a). The eight solvers with two ok
    # rows come before the four with one: they are the lines, each in its configuration a.
    assert sorted(picked["config"].unique()) == [f"s{s:02d} a" for s in
                                                 (1, 2, 4, 5, 7, 8, 10, 11)]


def test_the_median_time_interval_resamples_each_rows_repeats_where_the_csv_has_them(frame):
    # Two rows, each with repeats 1 and 3 µs (median 2 µs): resampling rows alone sees 2 µs
    # twice (interval [2, 2] µs); resampling the repeats too, a row's median of three draws
    # is 1 µs with probability 7/27 and 3 µs with 7/27, so the interval opens to [1, 3] µs.
    rows = [np.array([1e-6, 2e-6, 3e-6])] * 2
    lo, hi = kb.bootstrap_median_time(rows)
    assert (lo, hi) == pytest.approx((1e-6, 3e-6))
    assert kb.bootstrap_ci([2e-6, 2e-6], np.median) == (2e-6, 2e-6)
    assert kb.bootstrap_median_time(rows) == (lo, hi)  # fixed by the seed
    # A row with one value (a failure charged the limit) is that value in every resample.
    assert kb.bootstrap_median_time([np.array([10.0])] * 3) == (10.0, 10.0)
    # Beside rows with repeats, it takes the width of theirs (not NaN where it has none).
    lo, hi = kb.bootstrap_median_time(rows + [np.array([10.0])])
    assert lo == pytest.approx(1e-6) and hi == pytest.approx(10.0)
    # Read from results.csv: kabsch's two rows with repeats 1, 1, 4 µs each (median 1 µs):
    # a median of three draws of them is 4 µs with probability 7/27, so the upper bound is.
    kabsch = frame[frame["solver"] == "kabsch"].assign(solve_times_s="1e-06;1e-06;4e-06")
    ci = kb.summary_intervals(kabsch, 10.0).iloc[0]
    assert (ci["median_time_lo"], ci["median_time_hi"]) == pytest.approx((1e-6, 4e-6))
    # Without the column: the rows' medians alone.
    ci = kb.summary_intervals(frame[frame["solver"] == "kabsch"], 10.0).iloc[0]
    assert (ci["median_time_lo"], ci["median_time_hi"]) == (1e-6, 1e-6)


def test_a_header_only_traces_csv_is_a_report_whose_trace_figures_say_why_not(tmp_path):
    # A run interrupted before its first traced row: the figures are not drawn, one line each.
    d = edited(tmp_path, "empty", lambda ls: ls[:1])
    r = run_report(d, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "out" / "REPORT.md").read_text()
    assert "traces.csv: 0 points of 0 rows' traced replays" in text
    assert ("(`figures/rigid_correction_convergence.png`) not drawn: no row of the lines drawn "
            "has a trace") in text
    assert "(`figures/rigid_correction_ecdf.png`) not drawn: no trace reached" in text


def test_a_fifo_as_traces_csv_is_refused_without_blocking(tmp_path):
    d = edited(tmp_path, "fifo", lambda ls: ls)
    (d / "traces.csv").unlink()
    os.mkfifo(d / "traces.csv")
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(d), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "traces.csv: a FIFO, not a regular file" in r.stderr, r.stderr
