"""analysis/ on a fixture with hand-computed answers: 2 instances × (kabsch, paper, ceres);
paper fails on the second. Objective gaps: kabsch 0 and 0, paper 5e-7 (ok at the default
target 1e-6), ceres 1e-12 and 0.

The fixture is hand-made in the CSV layout of a rigid_correction-only suite: the generator
parameter columns param_points, param_size, param_rotation_deg, param_translation sit between
reference_objective and the metric columns. Only what its names say is filled in
(param_points = 3); the other parameters are left empty, where kinbench would write the
generator's defaults."""

import json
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
import compare  # noqa: E402
import kbanalysis as kb  # noqa: E402
import report  # noqa: E402

FIXTURE = HERE / "fixture"
REPO = HERE.parent.parent
PROBLEMS = ["rigid_correction", "circle_fit", "stewart_fk"]


@pytest.fixture
def frame():
    return kb.read_csv(FIXTURE / "results.csv")


def test_shifted_geometric_mean_by_hand():
    # exp(mean(log(t + s))) − s: for t = (1, 4) and s = 0, the geometric mean 2.
    assert kb.shifted_geometric_mean([1.0, 4.0], shift=0.0) == pytest.approx(2.0)
    # shift 1: sqrt(2 · 5) − 1
    assert kb.shifted_geometric_mean([1.0, 4.0], shift=1.0) == pytest.approx(math.sqrt(10) - 1)
    assert math.isnan(kb.shifted_geometric_mean([]))


def test_failures_are_charged_the_time_limit(frame):
    paper = frame[frame["solver"] == "paper"]
    assert list(kb.charged_times(paper, 10.0)) == [2e-06, 10.0]
    t = kb.summary_table(frame, 10.0).set_index("config")
    assert t.loc["paper", "success"] == 0.5
    assert t.loc["paper", "sgm_time_s"] == pytest.approx(
        math.sqrt((2e-6 + 1e-6) * (10.0 + 1e-6)) - 1e-6)
    # kabsch is the best by SGM: normalised to 1.
    assert t.loc["kabsch", "sgm_rel"] == pytest.approx(1.0)
    assert t.loc["ceres reduced", "sgm_rel"] == pytest.approx(
        (math.sqrt(41e-6 * 3e-6) - 1e-6) / 1e-6)
    # quality over rows with an answer: paper's one answer
    assert t.loc["paper", "objective_gap_median"] == pytest.approx(5e-7)
    assert t.loc["paper", "other"] == pytest.approx(0.5)  # the failure


def test_performance_profile_by_hand(frame):
    taus, prof = kb.performance_profile(frame, taus=[1.0, 2.0, 41.0, 1e9])
    # case 0: kabsch 1 µs (best), paper 2 µs (ratio 2), ceres 40 µs (ratio 40).
    # case 1: kabsch 1 µs (best), ceres 2 µs (ratio 2), paper failed (∞).
    assert list(prof["kabsch"]) == [1.0, 1.0, 1.0, 1.0]
    assert list(prof["paper"]) == [0.0, 0.5, 0.5, 0.5]  # never counts the failure
    assert list(prof["ceres reduced"]) == [0.0, 0.5, 1.0, 1.0]


def test_instance_parameters_and_configs(frame):
    # The generator parameters are the CSV's param_ columns, as numbers; empty is NaN.
    assert list(frame["param_points"]) == [3.0] * 6
    assert frame["param_size"].isna().all()
    assert set(frame["config"]) == {"kabsch", "paper", "ceres reduced"}
    assert frame["seed"].iloc[0] == "1"  # text, not a number


def test_compare_identical_runs_pass(frame):
    table = compare.compare(frame, frame)
    assert (table["verdict"] == "ok").all()
    assert np.allclose(table["time_ratio"].dropna(), 1.0)


def test_compare_flags_each_kind_of_regression(frame):
    new = frame.copy()
    slow = new["solver"] == "kabsch"
    new.loc[slow, "solve_time_s"] *= 2.0           # 2× slower: beyond 1.5
    fail = (new["solver"] == "ceres") & (new["trial"] == 1)
    new.loc[fail, "status"] = "max_iterations"    # ceres: 100 % -> 50 % ok
    new["ok"] = new["status"] == "ok"
    worse = new["solver"] == "paper"
    new.loc[worse, "metric_objective_gap"] = 1e-4  # 200× the base's 5e-7
    t = compare.compare(frame, new).set_index("solver")
    v = t["verdict"]
    # 2× slower on the fixture's 2 instances is no evidence (issue 29): Wilcoxon's smallest
    # two-sided p on 2 pairs is 0.5. The time test itself is test_compare.py's, on 20.
    assert v["kabsch"] == "ok" and t.loc["kabsch", "time_ratio"] == pytest.approx(2.0)
    assert t.loc["kabsch", "p_holm"] >= 0.5
    assert v["ceres"] == "1 row no longer ok, less often ok"
    assert v["paper"] == "less accurate"
    # A verdict turning into wrong_solution is flagged as such.
    wrong = frame.copy()
    wrong.loc[wrong["solver"] == "ceres", "status"] = "wrong_solution"
    wrong["ok"] = wrong["status"] == "ok"
    assert compare.compare(frame, wrong).set_index("solver")["verdict"]["ceres"] == \
        "2 rows no longer ok, less often ok, more often wrong"
    # Within the thresholds: 1.3× slower is noise on this machine, not a regression.
    mild = frame.copy()
    mild["solve_time_s"] *= 1.3
    assert (compare.compare(frame, mild)["verdict"] == "ok").all()


def test_compare_exit_codes(tmp_path):
    base = tmp_path / "base"
    new = tmp_path / "new"
    for d in (base, new):
        d.mkdir()
        shutil.copy(FIXTURE / "results.csv", d / "results.csv")
    run = lambda *a: subprocess.run([sys.executable, str(HERE.parent / "compare.py"), *a],
                                    capture_output=True, text=True)
    assert run(str(base), str(new)).returncode == 0
    # kabsch's first row ok -> wrong_solution: a status regression (a time change on 2
    # instances is none: test_compare_flags_each_kind_of_regression).
    text = (new / "results.csv").read_text().replace("kabsch,,0,1,0.01,none,ok,",
                                                     "kabsch,,0,1,0.01,none,wrong_solution,")
    (new / "results.csv").write_text(text)
    r = run(str(base), str(new))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 row no longer ok" in r.stdout and "ok → wrong_solution" in r.stdout
    assert run(str(base), str(tmp_path / "missing")).returncode == 2
    # Unusable input is exit 2 with one line, never a traceback or "no regression".
    for bad in ["", "not,a,results,file\n1,2,3,4\n",
                (FIXTURE / "results.csv").read_text().replace("4e-05,4e-05", "fast,4e-05")]:
        (new / "results.csv").write_text(bad)
        r = run(str(base), str(new))
        assert r.returncode == 2, r.stdout + r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_ecdf_by_hand(frame):
    # Targets 1e-1 ... 1e-8 on 2 cases: 16 pairs per configuration. kabsch reaches all at its
    # 1 µs; paper (gap 5e-7 on case 0, failed on case 1) 6 targets at 2 µs; ceres 8 on case 1
    # at 2 µs and 8 on case 0 at 40 µs.
    e = kb.ecdf(frame, budgets=[5e-7, 1.5e-6, 3e-6, 1e-5, 1e-4])
    assert list(e["kabsch"]) == [0.0, 1.0, 1.0, 1.0, 1.0]
    assert list(e["paper"]) == [0.0, 0.0, 6 / 16, 6 / 16, 6 / 16]
    assert list(e["ceres reduced"]) == [0.0, 0.0, 0.5, 0.5, 1.0]


def test_best_known_value_replaces_an_improved_reference(frame):
    # An uncertified reference (case 1, 0.2) that ceres beat by more than the target: the
    # analysis measures every row of that case against ceres' 0.19.
    f = frame.copy()
    row = (f["solver"] == "ceres") & (f["trial"] == 1)
    f.loc[row, "objective"] = 0.19
    f.loc[row, "metric_objective_gap"] = -0.05
    f = kb.add_derived(f.drop(columns=["gap_best"]))
    assert kb.best_known(f)[f.loc[row, "case"].iloc[0]] == pytest.approx(0.19)
    kabsch = (f["solver"] == "kabsch") & (f["trial"] == 1)
    assert f.loc[kabsch, "gap_best"].iloc[0] == pytest.approx((0.2 - 0.19) / 0.19)
    # Case 0 is untouched: the CSV's own gaps.
    assert f.loc[(f["solver"] == "paper") & (f["trial"] == 0), "gap_best"].iloc[0] == 5e-7


def test_case_floors_are_recovered_from_the_gaps(frame):
    # Case 1 as a zero-residual instance: reference 1e-30, floor 1e-12 (the C++ divided by it):
    # ceres' objective 3e-18 has gap 3e-6. The floor comes back from (objective − ref) / gap.
    f = frame.copy()
    case1 = f["trial"] == 1
    f.loc[case1, "reference_objective"] = 1e-30
    ceres = case1 & (f["solver"] == "ceres")
    f.loc[ceres, "objective"] = 3e-18
    f.loc[ceres, "metric_objective_gap"] = (3e-18 - 1e-30) / 1e-12
    floors = kb.case_floors(kb.add_derived(f.drop(columns=["gap_best"])))
    assert floors[f.loc[ceres, "case"].iloc[0]] == pytest.approx(1e-12)
    assert floors[f.loc[f["trial"] == 0, "case"].iloc[0]] == 0.0  # reference above any floor


def test_recommendation_follows_the_numbers(frame):
    # kabsch: ok on both, fastest.
    assert kb.recommend(kb.summary_table(frame, 10.0))["config"] == "kabsch"
    # kabsch wrong on one case: ceres (ok on both) is the one that reaches the reference.
    f = frame.copy()
    f.loc[(f["solver"] == "kabsch") & (f["trial"] == 1), "status"] = "wrong_solution"
    f["ok"] = f["status"] == "ok"
    assert kb.recommend(kb.summary_table(f, 10.0))["config"] == "ceres reduced"
    # Both ok everywhere, kabsch slower: the faster one.
    g = frame.copy()
    g.loc[g["solver"] == "kabsch", "solve_time_s"] = 1e-3
    assert kb.recommend(kb.summary_table(g, 10.0))["config"] == "ceres reduced"


def test_report_writes_markdown_and_figures(tmp_path):
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(FIXTURE), "--out",
                        str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "REPORT.md").read_text()
    assert "## rigid_correction" in text
    assert "use `kabsch`" in text
    assert (tmp_path / "figures" / "rigid_correction_profile.png").stat().st_size > 1000
    assert (tmp_path / "figures" / "rigid_correction_ecdf.png").stat().st_size > 1000
    # The same run with kabsch wrong on one instance: the report recommends ceres instead.
    data = tmp_path / "data"
    data.mkdir()
    lines = (FIXTURE / "results.csv").read_text().splitlines()
    lines = [line.replace(",kabsch,,1,2,0.01,none,ok,", ",kabsch,,1,2,0.01,none,wrong_solution,")
             for line in lines]
    (data / "results.csv").write_text("\n".join(lines) + "\n")
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(data), "--out",
                        str(tmp_path / "out2")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "use `ceres reduced`" in (tmp_path / "out2" / "REPORT.md").read_text()


def run_report(results_dir, out):
    return subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(results_dir),
                           "--out", str(out)], capture_output=True, text=True)


def test_report_works_on_every_csv_kinbench_writes(tmp_path):
    """Header only (interrupted before the first row), failures only, harness rows only (every
    worker crashed: no objective, no times), and instance files only (the `paper` suite: no
    generator parameters): the report is written, and sections it cannot fill say why."""
    lines = (FIXTURE / "results.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    cols = header.split(",")

    def with_fields(row, **fields):
        values = row.split(",")
        for k, v in fields.items():
            values[cols.index(k)] = v
        return ",".join(values)

    blank = {c: "" for c in cols[cols.index("setup_time_s"):]
             if c not in ("reference_objective", "repeats")}
    cases = {
        "header_only": [header],
        "failures_only": [header] + [with_fields(r, status="failed", reason="no luck") for r in rows],
        "crash_only": [header] + [with_fields(r, status="crash", reason="signal 11", iterations="0",
                                              evaluations="0", repeats="0", **blank)
                                  for r in rows],
        "files_only": [header] + [with_fields(r, instance="choo1983_case" + r.split(",")[5],
                                              seed="", noise="",
                                              **{c: "" for c in cols if c.startswith("param_")})
                                  for r in rows],
    }
    for name, text in cases.items():
        d = tmp_path / name
        d.mkdir()
        (d / "results.csv").write_text("\n".join(text) + "\n")
        r = run_report(d, d / "out")
        assert r.returncode == 0, f"{name}: {r.stderr}"
        assert "Traceback" not in r.stderr, name
        assert (d / "out" / "REPORT.md").read_text().startswith("# kinbench report"), name


def test_report_refuses_unusable_input_with_one_line(tmp_path):
    base = (FIXTURE / "results.csv").read_text()
    for text in ["", "a,b\n1,2\n", base.replace("4e-05,4e-05", "fast,4e-05"),
                 "\n".join(line.split(",", 1)[1] for line in base.splitlines()) + "\n"]:
        (tmp_path / "results.csv").write_text(text)
        r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(tmp_path),
                            "--out", str(tmp_path / "out")], capture_output=True, text=True)
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    # A 0-byte meta.json (what a full disk used to leave) beside a good CSV.
    (tmp_path / "results.csv").write_text(base)
    (tmp_path / "meta.json").write_text("")
    r = run_report(tmp_path, tmp_path / "out")
    assert r.returncode == 2 and "meta.json" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


# ------------------------------------------------------------------------------------------
# Problem analysis plug-ins, and generator parameters as data


def test_each_row_is_analysed_with_its_own_settings(frame):
    # Issue 28: a row carries the target gap, time limit and objective floor it was judged
    # with (a group's override); the analysis reads them from the row, never one run-wide
    # value. Two groups: ceres' trial-1 row was judged with target 0.1, so beating the
    # reference by 0.05 is within its target and improves nothing; with 1e-6 (the run's) it
    # does.
    f = frame.copy()
    row = (f["solver"] == "ceres") & (f["trial"] == 1)
    f.loc[row, "objective"] = 0.19
    f.loc[row, "metric_objective_gap"] = -0.05
    case = f.loc[row, "case"].iloc[0]
    f["target_gap"] = 1e-6
    f["time_limit_s"] = 10.0
    assert kb.best_known(f)[case] == pytest.approx(0.19)
    f.loc[f["trial"] == 1, "target_gap"] = 0.1
    assert kb.best_known(f)[case] == pytest.approx(0.2)
    assert kb.best_known(f, target=1e-6)[case] == pytest.approx(0.2)  # the row's, not the run's
    # Failures are charged their own row's limit.
    paper = f[f["solver"] == "paper"].copy()
    paper["time_limit_s"] = [10.0, 3.0]
    assert list(kb.charged_times(paper, 60.0)) == [2e-06, 3.0]
    # The floor: the row's column when present.
    f["objective_floor"] = 0.5
    assert (kb.case_floors(f) == 0.5).all()


def fixture_with(tmp_path, name, edit):
    """A results directory holding the fixture's lines passed through edit(header, rows)."""
    lines = (FIXTURE / "results.csv").read_text().splitlines()
    d = tmp_path / name
    d.mkdir()
    (d / "results.csv").write_text("\n".join(edit(lines[0], lines[1:])) + "\n")
    return d


def test_raw_status_is_text_and_jacobian_evaluations_a_number(tmp_path):
    # Issue 17's columns: raw_status (after reason) holds the backend's words, any text;
    # jacobian_evaluations (after evaluations) a count. The fixture predates both.
    def with_new_columns(header, rows):
        cols = header.split(",")
        r, e = cols.index("reason") + 1, cols.index("evaluations") + 1
        out = []
        for line in [header] + rows:
            f = line.split(",")
            f.insert(e, "jacobian_evaluations" if line is header else "3")
            f.insert(r, "raw_status" if line is header else '"CONVERGENCE: a, b"')
            out.append(",".join(f))
        return out

    d = fixture_with(tmp_path, "new_columns", with_new_columns)
    frame = kb.read_csv(d / "results.csv")
    assert (frame["raw_status"] == "CONVERGENCE: a, b").all()
    assert (frame["jacobian_evaluations"] == 3).all()


def test_text_cells_escaped_against_formulas_read_as_their_values(tmp_path):
    # docs/csv-schema.md, "Formula escaping": kinbench writes a text starting with = + - @, tab,
    # CR or ' with one more apostrophe in front; the reader takes it off again, and a cell
    # without it (an older CSV) is its own value.
    names = {"'=HYPERLINK(\"x\")": '=HYPERLINK("x")', "'+1": "+1", "'-x": "-x", "'@SUM(A1)": "@SUM(A1)",
             "''quoted": "'quoted", "'plain": "'plain", "=old": "=old"}

    def with_names(header, rows):
        cols = header.split(",")
        i = cols.index("instance")
        out = [header]
        for k, (cell, _) in enumerate(names.items()):
            f = rows[k % len(rows)].split(",")
            f[i] = '"' + cell.replace('"', '""') + '"'
            f[cols.index("reason")] = "'-a reason"
            out.append(",".join(f))
        return out

    d = fixture_with(tmp_path, "escaped", with_names)
    frame = kb.read_csv(d / "results.csv")
    assert list(frame["instance"]) == list(names.values())
    assert (frame["reason"] == "-a reason").all()
    assert kb.unescape_text("'") == "'" and kb.unescape_text("") == ""
    # A tab or CR cannot start a name (kinbench refuses control characters in names), but may
    # start a reason: unescaped as the others.
    assert kb.unescape_text("'\tx") == "\tx" and kb.unescape_text("'\rx") == "\rx"


def test_every_problem_has_an_analysis_plugin():
    for problem in PROBLEMS:
        plugin = kb.plugin(problem)
        assert plugin is not None, problem
        assert plugin.path == REPO / "problems" / problem / "analysis.py"
        assert plugin.main_metrics[0] == "objective_gap" and len(plugin.main_metrics) > 1
        assert kb.main_metrics(problem) == plugin.main_metrics
        assert plugin.truth_metrics and kb.truth_metrics(problem) == plugin.truth_metrics
        assert plugin.figures and all(stem.startswith(problem + "_") and callable(plot)
                                      for stem, plot, _ in plugin.figures)
        assert plugin.regimes is kb.noise_regimes  # none of them needs its own split
        assert kb.plugin(problem) is plugin  # loaded once
    # No plug-in: the defaults, and never a path outside the search directories.
    assert kb.plugin("no_such_problem") is None
    assert kb.main_metrics("no_such_problem") == ["objective_gap"]
    assert kb.truth_metrics("no_such_problem") == []
    assert kb.plugin("../problems/rigid_correction") is None
    assert kb.plugin_candidates("../x") == []


def test_generic_analysis_code_names_no_problem():
    """What is particular to a problem lives in its folder: no problem id in analysis/*.py."""
    ids = [d.name for d in (REPO / "problems").iterdir() if (d / "analysis.py").is_file()]
    assert set(PROBLEMS) <= set(ids)
    for path in (HERE.parent).glob("*.py"):
        text = path.read_text()
        for problem in ids:
            assert problem not in text, f"{path.name} names {problem}"


def test_params_come_from_the_param_columns_not_the_names(tmp_path):
    # The names still say points=3, the columns say 6: the analysis sees 6 (and so rigid's
    # 3-marker figure has no rows).
    def six(header, rows):
        at = header.split(",").index("param_points")
        out = []
        for r in rows:
            v = r.split(",")
            v[at] = "6"
            out.append(",".join(v))
        return [header] + out
    d = fixture_with(tmp_path, "six", six)
    f = kb.read_csv(d / "results.csv")
    assert (f["instance"] == "synthetic:points=3").all()
    assert list(f["param_points"]) == [6.0] * 6
    rigid = kb.plugin("rigid_correction")
    stem, plot, caption = rigid.figures[0]
    assert not plot(f, tmp_path / "six.png")
    assert plot(kb.read_csv(FIXTURE / "results.csv"), tmp_path / "three.png")
    r = run_report(d, d / "out")
    assert r.returncode == 0, r.stderr
    text = (d / "out" / "REPORT.md").read_text()
    assert (f"_Figure {caption} (`figures/{stem}.png`) not drawn: no rows with param_points = 3._"
            in text)
    assert not (d / "out" / "figures" / f"{stem}.png").exists()
    r = run_report(FIXTURE, tmp_path / "out3")
    assert f"![{caption}](figures/{stem}.png)" in (tmp_path / "out3" / "REPORT.md").read_text()
    # Without the columns there are no parameters at all: nothing is parsed from a name.
    def no_params(header, rows):
        cols = header.split(",")
        keep = [i for i, c in enumerate(cols) if not c.startswith("param_")]
        return [",".join(line.split(",")[i] for i in keep) for line in [header] + rows]
    g = kb.read_csv(fixture_with(tmp_path, "old_layout", no_params) / "results.csv")
    assert not [c for c in g.columns if c.startswith("param_")]
    # A parameter is a number like any other numeric column.
    bad = fixture_with(tmp_path, "bad", lambda h, rows: [h, rows[0].replace(",3,,,,", ",three,,,,")]
                       + rows[1:])
    with pytest.raises(kb.UnusableInput, match="param_points"):
        kb.read_csv(bad / "results.csv")


def test_a_problem_without_plugin_keeps_its_rows_and_says_so(tmp_path):
    # The fixture's rows once more under an unknown problem id.
    d = fixture_with(tmp_path, "unknown", lambda h, rows: [h] + rows + [
        r.replace(",rigid_correction,", ",toy_problem,") for r in rows])
    r = run_report(d, d / "out")
    assert r.returncode == 0, r.stderr
    looked = "problems/toy_problem/analysis.py"
    assert "toy_problem: no analysis plug-in" in r.stderr and looked in r.stderr
    assert "rigid_correction: no analysis plug-in" not in r.stderr
    text = (d / "out" / "REPORT.md").read_text()
    section = text[text.index("## toy_problem"):]
    assert "no analysis plug-in" in section and looked in section
    assert text.count("no analysis plug-in") == 1  # rigid_correction has its plug-in
    # Not a row dropped: the verdict table counts all 6, the solver table shows every one, the
    # recommendation covers the problem, and its quality is the objective gap alone.
    assert "| toy_problem | 6 | 5 | 1 |" in text
    assert "**toy_problem, all instances: use `kabsch`.**" in text
    table = section[section.index("| solver |"):].split("\n\n")[0].splitlines()
    assert "objective_gap median" in table[0] and "max_distance_mismatch" not in table[0]
    assert sum(int(line.split("|")[2]) for line in table[2:]) == 6
    assert (d / "out" / "figures" / "toy_problem_profile.png").exists()
    # compare.py measures it by the default main metric too.
    f = kb.read_csv(d / "results.csv")
    assert len(f[f["problem"] == "toy_problem"]) == 6
    c = compare.compare(f, f)
    assert set(c["problem"]) == {"rigid_correction", "toy_problem"}
    assert (c["verdict"] == "ok").all()


TOY_PLUGIN = """
import kbplot
from kbplot import plt

MAIN_METRICS = ["objective_gap", "sum_delta"]

def plot_toy(g, path):
    fig, ax = plt.subplots()
    ax.plot(g["solve_time_s"])
    kbplot.save(fig, path)
    return True

def regimes(g):
    return [("even trials", g[g["trial"] == 0]), ("odd trials", g[g["trial"] == 1])]

FIGURES = [("toy_problem_times_again", plot_toy, "toy figure")]
"""


def test_a_plugin_outside_the_repository_is_found_through_the_path(tmp_path):
    extra = tmp_path / "plugins"
    (extra / "toy_problem").mkdir(parents=True)
    (extra / "toy_problem" / "analysis.py").write_text(TOY_PLUGIN)
    d = fixture_with(tmp_path, "toy", lambda h, rows: [h] + [
        r.replace(",rigid_correction,", ",toy_problem,") for r in rows])
    env = {**os.environ,
           kb.PLUGIN_PATH_ENV: os.pathsep.join([str(tmp_path / "nowhere"), str(extra)])}
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(d), "--out",
                        str(d / "out")], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert "no analysis plug-in" not in r.stderr
    text = (d / "out" / "REPORT.md").read_text()
    assert "no analysis plug-in" not in text
    assert "sum_delta median" in text
    assert "**toy_problem, even trials:" in text and "**toy_problem, odd trials:" in text
    assert "![toy figure](figures/toy_problem_times_again.png)" in text
    assert (d / "out" / "figures" / "toy_problem_times_again.png").stat().st_size > 1000
    # A plug-in that does not put objective_gap first is refused with one line.
    (extra / "toy_problem" / "analysis.py").write_text('MAIN_METRICS = ["sum_delta"]\n')
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(d), "--out",
                        str(d / "out")], capture_output=True, text=True, env=env)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "MAIN_METRICS" in r.stderr
    assert "Traceback" not in r.stderr


def test_report_has_the_framework_overhead_table_from_the_anchors(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(FIXTURE / "results.csv", data / "results.csv")
    # Google Benchmark's JSON with --benchmark_report_aggregates_only: medians per run_name.
    def agg(run_name, ns, unit="ns", aggregate="median", **counters):
        return {"name": f"{run_name}_{aggregate}", "run_name": run_name, "run_type": "aggregate",
                "aggregate_name": aggregate, "real_time": ns, "cpu_time": ns, "time_unit": unit,
                **counters}
    micro = {"benchmarks": [
        agg("anchor/ceres_stewart/kinbench", 105.0, "us"),
        agg("anchor/ceres_stewart/reference", 100.0, "us"),
        agg("anchor/ceres_stewart/reference", 1.0, "us", "stddev"),  # not a median: ignored
        agg("anchor/ceres_stewart/reference_dynamic", 120.0, "us"),  # no kinbench twin
        agg("anchor/kabsch_n100/kinbench/manual_time", 4.6, "us"),
        agg("anchor/kabsch_n100/reference/manual_time", 2.0, "us"),
        agg("anchor/newton_stewart/kinbench/manual_time", 1400.0, goal=1.5),  # its own goal
        # (Google Benchmark aggregates a constant counter too: its stddev is 0.)
        agg("anchor/newton_stewart/kinbench/manual_time", 3.0, "ns", "stddev", goal=0.0),
        agg("anchor/newton_stewart/reference/manual_time", 1000.0),
        agg("stewart_fk/lee_shim2001_table1/core/paper_solve", 4000.0),
    ]}
    (data / "micro.json").write_text(json.dumps(micro))
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(data), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "out" / "REPORT.md").read_text()
    section = text[text.index("## Framework overhead"):]
    section = section[:section.index("\n## ", 5)]
    assert "2 of 3 cases meet their goal" in section
    row = {line.split("|")[1].strip(): line for line in section.splitlines()
           if line.startswith("| ") and "---" not in line}
    assert "1.05" in row["ceres_stewart"] and "met" in row["ceres_stewart"]
    assert "2.30" in row["kabsch_n100"] and "**not met**" in row["kabsch_n100"]
    assert "1.40" in row["newton_stewart"] and "≤ 1.50" in row["newton_stewart"]
    assert "reference_dynamic" not in section
    # A micro.json that is not JSON is refused in one line, exit 2.
    (data / "micro.json").write_text("{")
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(data), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 2 and "micro.json" in r.stderr and r.stderr.count("\n") == 1


# ------------------------------------------------------------------------------------------
# The Scale section: cost against size from a separate run


def scale_dir(tmp_path, configs, sizes=(1e3, 1e4, 1e5), skip=()):
    """A scale run's directory: one ok row per (configuration, size), cost c · n^e split into
    setup and solve time, written from pandas in the fixture's column layout; (solver, size)
    in skip is a skipped row instead. param_size is constant: param_points is the size."""
    columns = (FIXTURE / "results.csv").read_text().splitlines()[0].split(",")
    rows = []
    for solver, formulation, c, e in configs:
        for n in sizes:
            t = c * n ** e
            row = dict.fromkeys(columns, "")
            row.update(suite="scale", problem="toy_problem", instance=f"synthetic:points={n:g}",
                       formulation=formulation, solver=solver, trial=0, seed=1, noise=0.0,
                       init="none", status="ok", iterations=7, evaluations=9,
                       setup_time_s=0.25 * t, solve_time_s=0.75 * t, solve_time_min_s=0.75 * t,
                       repeats=3, param_points=n, param_size=1.0)
            if (solver, n) in skip:
                row.update(status="skipped", reason="too large", iterations=0, evaluations=0,
                           setup_time_s="", solve_time_s="", solve_time_min_s="", repeats=0)
            rows.append(row)
    d = tmp_path / "scale"
    d.mkdir()
    pd.DataFrame(rows, columns=columns).to_csv(d / "results.csv", index=False)
    (d / "meta.json").write_text(json.dumps({"time_limit_s": 10.0, "suite": {"name": "scale"}}))
    return d


def test_scale_exponent_is_recovered(tmp_path):
    d = scale_dir(tmp_path, [("alpha", "closed_form", 3e-7, 1.5)], sizes=(1e3, 1e4, 1e5))
    f, _ = kb.read_results(d)
    assert report.size_column(f) == "param_points"  # param_size has one value only
    slope, sizes, reason = report.scale_exponent(f, "param_points", *report.SCALE_FIT_RANGE)
    assert slope == pytest.approx(1.5, abs=1e-9) and sizes == [1e3, 1e4, 1e5] and not reason
    assert report.fit_exponent([10, 100], [2.0, 2.0]) == pytest.approx(0.0, abs=1e-12)
    slope, sizes, reason = report.scale_exponent(f, "param_points", 1e5, 1e6)
    assert math.isnan(slope) and sizes == [1e5] and "one size only (100000)" in reason


def test_scale_skipped_cell_and_exponent_without_it(tmp_path):
    d = scale_dir(tmp_path, [("alpha", "closed_form", 1e-6, 1.0), ("beta", "reduced", 1e-7, 2.0)],
                  sizes=(10, 1e3, 1e4, 1e5), skip={("beta", 1e5)})
    f, _ = kb.read_results(d)
    text = report.scale_problem("toy_problem", f, tmp_path)
    costs, exponents = [{line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
                         for line in block.splitlines() if "---" not in line}
                        for block in text.split("\n\n") if block.startswith("| configuration")]
    assert costs["configuration"] == ["10", "1000", "10000", "100000"]
    assert costs["beta reduced"] == ["10 µs (7)", "100 ms (7)", "10 s (7)", "skipped"]
    assert costs["alpha"][3] == "100 ms (7)"  # setup + solve, median iterations
    beta = f[f["solver"] == "beta"]
    slope, sizes, _ = report.scale_exponent(beta, "param_points", *report.SCALE_FIT_RANGE)
    assert slope == pytest.approx(2.0, abs=1e-9) and sizes == [1e3, 1e4]
    assert exponents["beta reduced"] == ["2.00 (1000, 10000)", "2.00 (10, 1000, 10000)"]
    # Fastest at 1e5, the largest size with an ok row, is alpha, the only one ok there; the
    # sentence says so in words, with no placeholder dash.
    sentence = text.splitlines()[-1]
    assert "`alpha`" in sentence and "the only configuration with an ok row there" in sentence
    assert "smallest exponent" in sentence and "–" not in sentence
    assert (tmp_path / "scale_toy_problem.png").stat().st_size > 1000


def test_report_writes_the_scale_section(tmp_path, capsys):
    d = scale_dir(tmp_path, [("alpha", "closed_form", 1e-6, 1.0), ("beta", "reduced", 1e-7, 1.5)])
    assert report.main([str(FIXTURE), "--out", str(tmp_path / "out"), "--scale", str(d)]) == 0
    text = (tmp_path / "out" / "REPORT.md").read_text()
    section = text[text.index("## Scale: cost against size"):]
    assert text.index("## rigid_correction") < text.index("## Scale")
    assert "Size: `param_points`" in section and "![cost against size]" in section
    assert "–" not in section.strip().splitlines()[-1]  # the generated sentence
    assert "| alpha | 1 ms (7) | 10 ms (7) | 100 ms (7) |" in section
    assert (tmp_path / "out" / "figures" / "scale_toy_problem.png").stat().st_size > 1000


def test_scale_refuses_garbage_and_reports_a_missing_run(tmp_path, capsys):
    d = tmp_path / "garbage"
    d.mkdir()
    (d / "results.csv").write_text("\x00\x01 this is not, a results file\n\"unterminated\n")
    assert report.main([str(FIXTURE), "--out", str(tmp_path / "out"), "--scale", str(d)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    # No results.csv there: the section says so in one line and the report is written (the
    # main run here is header only, so nothing else is drawn).
    empty = fixture_with(tmp_path, "empty", lambda h, rows: [h])
    assert report.main([str(empty), "--out", str(tmp_path / "out2"), "--scale",
                        str(tmp_path / "nowhere")]) == 0
    text = (tmp_path / "out2" / "REPORT.md").read_text()
    section = text[text.index("## Scale: cost against size"):].strip().splitlines()
    assert len(section) == 3 and "nowhere/results.csv" in section[2]


# ------------------------------------------------------------------------------------------
# Generic over solvers (issue 17, item 5): no solver named in the analysis, the best
# configuration per solver from the data, one colour per solver, figures with nothing to draw
# skipped in one line, no placeholder dash.

import kbplot  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402

# The columns of a run with all three problems, in kinbench's order, plus two columns this
# analysis does not know (a newer kinbench's): it reads columns by name and keeps the others.
SYNTH_PARAMS = ["points", "size", "rotation_deg", "translation", "radius", "sweep_deg",
                "noise_all"]
SYNTH_METRICS = ["objective_gap", "feasible", "sum_delta", "f0", "max_distance_mismatch",
                 "point_error", "rotation_error_deg", "rms_distance", "max_distance",
                 "endpoint_error", "condition", "center_error", "radius_error",
                 "normal_error_deg", "leg_rms", "leg_max", "num_real_candidates",
                 "position_error"]
SYNTH_COLUMNS = (["suite", "problem", "instance", "formulation", "solver", "solver_options",
                  "trial", "seed", "noise", "init", "status", "reason", "raw_status",
                  "iterations", "evaluations", "jacobian_evaluations", "setup_time_s",
                  "solve_time_s", "solve_time_min_s", "repeats", "objective",
                  "reference_objective"] + ["param_" + p for p in SYNTH_PARAMS]
                 + ["metric_" + m for m in SYNTH_METRICS])
TRUTH = {"rigid_correction": ["point_error", "rotation_error_deg"],
         "circle_fit": ["center_error", "radius_error", "normal_error_deg"],
         "stewart_fk": ["position_error", "rotation_error_deg"]}
OWN = {"rigid_correction": ["max_distance_mismatch"],
       "circle_fit": ["rms_distance", "endpoint_error"], "stewart_fk": ["leg_max"]}
PERTURBED = ["truth-perturbed:1", "truth-perturbed:4"]
# Per problem: (solver, formulation, inits, time in s). None of them is a real backend:
# `acme:lm` (two formulations, the second failing on trial 0, so the first is its best),
# `zeta`, the direct solver `oracle`, and `brittle`, a direct solver that fails on every
# exact instance (no answer there).
SYNTH_SOLVERS = {
    "rigid_correction": [("oracle", "closed_form", ["none"], 1e-6),
                         ("acme:lm", "reduced", ["default"], 3e-5),
                         ("acme:lm", "constrained", ["default"], 2e-5),
                         ("zeta", "reduced", ["default"], 5e-5)],
    "circle_fit": [("oracle", "closed_form", ["none"], 1e-6),
                   ("brittle", "closed_form", ["none"], 2e-6),
                   ("acme:lm", "reduced", ["default"], 3e-5),
                   ("acme:lm", "constrained", ["default"], 2e-5),
                   ("zeta", "reduced", ["default"], 5e-5)],
    "stewart_fk": [("oracle", "closed_form", ["none"], 3e-6),
                   ("acme:lm", "rotvec", ["home"] + PERTURBED, 4e-5),
                   ("acme:lm", "cayley", ["home"] + PERTURBED, 2e-5),
                   ("zeta", "rotvec", ["home"] + PERTURBED, 6e-5)],
}


def synthetic_rows(perturbed=True, trials=4):
    """Rows of the three problems, exact and noisy, in the CSV's terms (a dict per row)."""
    rows = []
    for problem, solvers in SYNTH_SOLVERS.items():
        for trial in range(trials):
            for noise in (0.0, 0.01):
                params = {"rigid_correction": {"points": 3},
                          "circle_fit": {"sweep_deg": 60 if trial % 2 else 180, "radius": 1},
                          "stewart_fk": {"rotation_deg": 10}}[problem]
                instance = "synthetic:" + ":".join(f"{k}={v}" for k, v in sorted(params.items()))
                reference = 0.01 * (trial + 1) + noise
                for k, (solver, formulation, inits, t) in enumerate(solvers):
                    for init in inits:
                        if init.startswith("truth-perturbed:") and not perturbed:
                            continue
                        fails = ((formulation in ("constrained", "cayley") and trial == 0)
                                 or (solver == "brittle" and noise == 0)
                                 or (init == "truth-perturbed:4" and solver == "zeta"))
                        gap = 1e-13 * (k + 1) * (1 + 100 * noise)
                        row = dict.fromkeys(SYNTH_COLUMNS, "")
                        row.update(suite="synthetic", problem=problem, instance=instance,
                                   formulation=formulation, solver=solver, trial=trial,
                                   seed=trial + 1, noise=noise, init=init, iterations=3,
                                   evaluations=4, jacobian_evaluations=4, setup_time_s=0,
                                   solve_time_s=t * (1 + trial / 10), solve_time_min_s=t,
                                   repeats=3, reference_objective=reference,
                                   **{"param_" + p: v for p, v in params.items()})
                        if fails:
                            row.update(status="failed", reason="no luck",
                                       raw_status="GAVE UP: singular, twice")
                        else:
                            row.update(status="ok", raw_status="CONVERGENCE",
                                       objective=reference * (1 + gap),
                                       metric_objective_gap=gap, metric_feasible=1)
                            for j, m in enumerate(TRUTH[problem] + OWN[problem]):
                                row["metric_" + m] = 1e-9 * (k + 1) * (j + 1) * (1 + 1e3 * noise)
                        rows.append(row)
    return rows


def write_run(d: Path, rows, columns=SYNTH_COLUMNS, meta=None) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows, columns=columns).to_csv(d / "results.csv", index=False)
    (d / "meta.json").write_text(json.dumps(meta or {"time_limit_s": 10.0,
                                                     "suite": {"name": "synthetic"}}))
    return d


def synthetic_scale(d: Path) -> Path:
    """A scale run of rigid_correction: acme:lm and zeta at three sizes, zeta skipped at the
    largest (a cell without an ok row), and a solver only the scale run has."""
    rows = []
    for solver, formulation, e in [("acme:lm", "reduced", 1.0), ("zeta", "reduced", 2.0),
                                   ("scaler", "closed_form", 1.0)]:
        for n in (1e3, 1e4, 1e5):
            t = 1e-7 * n ** e
            row = dict.fromkeys(SYNTH_COLUMNS, "")
            row.update(suite="scale", problem="rigid_correction", instance=f"synthetic:points={n:g}",
                       formulation=formulation, solver=solver, trial=0, seed=1, noise=0,
                       init="none" if formulation == "closed_form" else "default",
                       status="ok", iterations=5, evaluations=6, setup_time_s=0.1 * t,
                       solve_time_s=t, solve_time_min_s=t, repeats=3, objective=1.0,
                       reference_objective=1.0, metric_objective_gap=0, metric_feasible=1,
                       param_points=n)
            if solver == "zeta" and n == 1e5:
                row.update(status="skipped", reason="too large", solve_time_s="",
                           solve_time_min_s="", objective="", metric_objective_gap="",
                           metric_feasible="", repeats=0)
            rows.append(row)
    return write_run(d, rows, meta={"time_limit_s": 30.0, "suite": {"name": "scale"}})


def artists_by_solver(fig) -> dict[str, set]:
    """The colours (RGB) of a figure's lines and patches, per solver (their gid)."""
    out: dict[str, set] = {}
    for ax in fig.axes:
        for a in list(ax.lines) + list(ax.patches):
            gid = a.get_gid()
            if gid is None:
                continue
            c = a.get_color() if hasattr(a, "get_xdata") else a.get_facecolor()
            out.setdefault(gid, set()).add(tuple(round(v, 6) for v in to_rgb(c)))
    return out


def run_capturing(monkeypatch, argv) -> dict:
    """report.main(argv) in this process, with every figure it saves: {file name: (solver
    colours, legend labels)}."""
    seen = {}
    real = kbplot.save

    def save(fig, path):
        labels = [t.get_text() for ax in fig.axes if ax.get_legend()
                  for t in ax.get_legend().get_texts()]
        seen[Path(path).name] = (artists_by_solver(fig), labels)
        real(fig, path)

    monkeypatch.setattr(kbplot, "save", save)
    assert report.main(argv) == 0
    return seen


def test_best_per_solver_rule():
    def row(solver, formulation, status, t):
        return {"solver": solver, "formulation": formulation, "init": "default",
                "solver_options": "", "ok": status == "ok", "solve_time_s": t}
    rows = pd.DataFrame([
        # acme:lm: reduced has 2 ok rows, constrained 1 (but faster): reduced.
        row("acme:lm", "reduced", "ok", 2.0), row("acme:lm", "reduced", "ok", 2.0),
        row("acme:lm", "constrained", "ok", 1.0), row("acme:lm", "constrained", "failed", 1.0),
        # zeta: one ok each; the lower median ok time wins.
        row("zeta", "reduced", "ok", 3.0), row("zeta", "constrained", "ok", 2.0),
        # omega: no ok row anywhere; still drawn, in its configuration with the most rows.
        row("omega", "reduced", "failed", 1.0), row("omega", "constrained", "failed", 1.0),
        row("omega", "constrained", "failed", 1.0)])
    best = kb.best_per_solver(rows)
    labels = best.groupby("solver")["label"].first().to_dict()
    assert labels == {"acme:lm": "acme:lm reduced", "zeta": "zeta constrained",
                      "omega": "omega constrained"}
    assert len(best[best["solver"] == "acme:lm"]) == 2
    # Several options of one solver: the label says which ran.
    opts = rows.assign(solver_options=["a=1", "a=1", "a=2", "a=2"] + [""] * 5)
    assert kb.best_per_solver(opts).groupby("solver")["label"].first()["acme:lm"] == \
        "acme:lm reduced [a=1]"
    assert kb.best_per_solver(rows.iloc[0:0]).empty


def test_solver_palette_is_one_mapping_from_the_names():
    names = ["zeta", "acme:lm", "oracle", "acme"]
    pal = kbplot.solver_palette(names)
    assert pal == kbplot.solver_palette(list(reversed(names)) + ["zeta"])  # a set, sorted
    assert list(pal) == sorted(set(names))
    assert len(set(pal.values())) == len(pal)  # distinguishable
    many = kbplot.solver_palette([f"s{k:02d}" for k in range(30)])
    assert len(set(many.values())) == 30
    assert kbplot.set_palette(names) == pal and kbplot.palette() == pal
    assert kbplot.colour("acme:lm") == pal["acme:lm"]
    styles = kbplot.style([("acme:lm reduced", "acme:lm"), ("acme:lm constrained", "acme:lm"),
                           ("zeta", "zeta")])
    assert styles["acme:lm reduced"]["color"] == styles["acme:lm constrained"]["color"]
    assert styles["acme:lm reduced"]["linestyle"] != styles["acme:lm constrained"]["linestyle"]
    assert styles["zeta"]["gid"] == "zeta"


def test_a_new_solver_is_in_every_figure_in_its_one_colour(tmp_path, monkeypatch):
    run = write_run(tmp_path / "run", synthetic_rows())
    scale = synthetic_scale(tmp_path / "scale")
    f = kb.read_csv(run / "results.csv")
    # The columns this analysis does not know are kept: text as text, numbers as numbers.
    assert f["raw_status"].iloc[0] in ("CONVERGENCE", "GAVE UP: singular, twice")
    assert f["jacobian_evaluations"].dtype.kind in "if"
    out = tmp_path / "out"
    seen = run_capturing(monkeypatch, [str(run), "--out", str(out), "--scale", str(scale)])
    text = (out / "REPORT.md").read_text()
    solvers = {"acme:lm", "zeta", "oracle", "brittle", "scaler"}
    palette = kbplot.palette()
    assert palette == kbplot.solver_palette(solvers)  # built once, from both runs' names
    figures = {p.name for p in (out / "figures").glob("*.png")}
    expected = {f"{p}_{s}.png" for p in PROBLEMS
                for s in ("ecdf", "profile", "accuracy_vs_noise", "times")}
    expected |= {"circle_fit_sweep.png", "rigid_correction_gap.png",
                 "stewart_fk_init_distance.png", "scale_rigid_correction.png"}
    assert figures == expected == set(seen)
    for name, (colours, labels) in seen.items():
        # The made-up backend is in every figure (every figure draws solvers) ...
        assert "acme:lm" in colours, name
        assert any(label.startswith("acme:lm") for label in labels) or name.endswith(
            "_times.png"), name
        # ... and every solver has the palette's colour, the same in every figure.
        for solver, cs in colours.items():
            assert cs == {tuple(round(v, 6) for v in to_rgb(palette[solver]))}, (name, solver)
        assert f"figures/{name}" in text
    # The problem figures draw each solver once, in its best configuration: acme:lm's
    # reduced (cayley in stewart_fk) fails on trial 0, so the other formulation is drawn.
    for name, best in [("circle_fit_sweep.png", "acme:lm reduced"),
                       ("rigid_correction_gap.png", "acme:lm reduced"),
                       ("stewart_fk_init_distance.png", "acme:lm rotvec")]:
        labels = seen[name][1]
        assert best in labels and sum(lab.startswith("acme:lm") for lab in labels) == 1, name
        assert any(lab.startswith("zeta") for lab in labels), name
    assert "oracle (needs no start)" in seen["stewart_fk_init_distance.png"][1]
    # The tables list it too.
    for p in PROBLEMS:
        section = text[text.index(f"## {p}"):]
        assert "| acme:lm " in section.split("### Estimation accuracy")[0], p
    assert "| acme:lm reduced |" in text[text.index("## Scale"):]


def test_a_figure_with_nothing_to_draw_is_one_line(tmp_path, monkeypatch):
    run = write_run(tmp_path / "run", synthetic_rows(perturbed=False))
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    stale = out / "figures" / "stewart_fk_init_distance.png"
    stale.write_bytes(b"a previous report's figure")
    seen = run_capturing(monkeypatch, [str(run), "--out", str(out)])
    text = (out / "REPORT.md").read_text()
    assert not stale.exists() and "stewart_fk_init_distance.png" not in seen
    lines = [line for line in text.splitlines() if "not drawn" in line]
    assert lines == ["_Figure init distance (`figures/stewart_fk_init_distance.png`) not drawn: "
                     "no rows with init truth-perturbed:F (a start F times the default distance "
                     "from the truth)._"]
    # Every figure the report shows is there, and every file there is shown.
    shown = {line.split("](figures/")[1].rstrip(")") for line in text.splitlines()
             if "](figures/" in line}
    assert shown == {p.name for p in (out / "figures").glob("*.png")} == set(seen)
    # The generic figures say so too when nothing reaches anything.
    failed = [dict(r, status="failed", objective="", metric_objective_gap="",
                   metric_feasible="") for r in synthetic_rows() if r["problem"] == "circle_fit"]
    run2 = write_run(tmp_path / "failed", failed)
    seen = run_capturing(monkeypatch, [str(run2), "--out", str(tmp_path / "out2")])
    text = (tmp_path / "out2" / "REPORT.md").read_text()
    for stem in ("ecdf", "profile", "times", "sweep"):
        assert f"(`figures/circle_fit_{stem}.png`) not drawn: " in text, stem
        assert not (tmp_path / "out2" / "figures" / f"circle_fit_{stem}.png").exists()
    assert set(seen) == {p.name for p in (tmp_path / "out2" / "figures").glob("*.png")}


def test_no_placeholder_dash_in_the_report(tmp_path, monkeypatch):
    # brittle has no answer on exact data (no objective gap), zeta has no ok row at the
    # scale run's largest size, stewart_fk has a regime a solver never ran in: the sentences
    # say so in words, the table cells say n/a, and no "–" is left anywhere.
    rows = [r for r in synthetic_rows()
            if not (r["problem"] == "stewart_fk" and r["solver"] == "zeta" and r["noise"] == 0)]
    run = write_run(tmp_path / "run", rows)
    scale = synthetic_scale(tmp_path / "scale")
    run_capturing(monkeypatch, [str(run), "--out", str(tmp_path / "out"), "--scale", str(scale)])
    text = (tmp_path / "out" / "REPORT.md").read_text()
    assert "–" not in text
    advice = text[text.index("## Which method to use"):text.index("## Verdicts")]
    exact = next(line for line in advice.splitlines()
                 if line.startswith("* **circle_fit, exact data"))
    assert "`brittle` ok 0 %" in exact and "no row with an answer, so no objective gap" in exact
    assert "n/a" in text[text.index("## Scale"):]


def test_analysis_code_names_no_solver():
    """What a figure or a sentence draws comes from the data: no solver (backend or direct
    solver) is named as a string in analysis/*.py or a problem's analysis.py."""
    import re
    names = ["ceres", "nlopt", "ipopt", "tiny", "kabsch", "paper", "direct", "newton"]
    quoted = re.compile(r"[\"'](" + "|".join(names) + r")([\"': ]|$)")
    files = list(HERE.parent.glob("*.py")) + list((REPO / "problems").glob("*/analysis.py"))
    assert len(files) >= 7
    for path in files:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            assert not quoted.search(line), f"{path.name}:{n}: {line.strip()}"


def test_the_report_header_counts_every_session_of_a_resumed_run():
    # Issue 28: a --resume appends its session to meta.json; the header quotes the CSV's rows
    # and the sessions' total wall time, not the last (no-op) session's "0 rows, 0.195 s".
    meta = {"rows_written": 0, "csv_rows": 7285, "wall_time_s": 0.195, "status": "complete",
            "totals": {"sessions": 2, "rows_written": 7285, "wall_time_s": 283.0}}
    line = report.machine_section(meta).splitlines()[0]
    assert "7285 rows" in line and "wall time 283 s in 2 sessions" in line, line
    # A meta.json from before the sessions: its own figures.
    old = report.machine_section({"rows_written": 12, "wall_time_s": 1.5}).splitlines()[0]
    assert "12 rows" in old and "wall time 1.5 s," in old, old
