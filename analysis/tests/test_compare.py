"""compare.py's statistics (issue 29, item 4) on runs built here, in the results.csv layout of
docs/csv-schema.md with the columns of issue 29 (solve_time_q1_s, solve_time_q3_s,
solve_time_max_s, solve_times_s) and a meta.json with a "yardstick": 3 configurations of
rigid_correction × 20 instances (trials) × 5 timed repeats. Each row's true time is its own
(log-uniform over 1 µs – 1 ms, as the closed forms and Ceres here), each sample that times a
lognormal factor of σ = 0.1 (this machine's spread between repeats is of that order), drawn
from seeded numpy, independently for the old and the new run."""

import contextlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
import compare  # noqa: E402
import kbanalysis as kb  # noqa: E402

CONFIGS = [("kabsch", "closed_form", "none"), ("paper", "closed_form", "none"),
           ("ceres", "reduced", "default")]
INSTANCES, REPEATS, SIGMA = 20, 5, 0.1
HEADER = ("suite,problem,instance,formulation,solver,solver_options,trial,seed,noise,init,status,"
          "reason,iterations,evaluations,setup_time_s,solve_time_s,solve_time_min_s,"
          "solve_time_q1_s,solve_time_q3_s,solve_time_max_s,solve_times_s,repeats,objective,"
          "reference_objective,metric_objective_gap,metric_feasible")
# Columns a CSV written before issue 29 lacks.
NEW_COLUMNS = ["solve_time_q1_s", "solve_time_q3_s", "solve_time_max_s", "solve_times_s"]


def meta(**changes) -> dict:
    m = {"target_gap": 1e-6, "time_limit_s": 10.0, "repeats": REPEATS, "compiler": "GNU 12.2.0",
         "flags": " -O3 -DNDEBUG", "build_type": "Release",
         "git": {"commit": "a" * 40, "dirty": False},
         "cpu": {"model": "AMD EPYC", "cores": 2, "cores_allowed": 2, "governor": None},
         "suite": {"name": "test", "hash": "fnv1a64:0123456789abcdef"}, "jobs": {"workers": 1},
         "yardstick": {"kernel": "kinbench-yardstick-1", "unit_s": 0.002,
                       "start": {"at": "2026-12-20T06:00:00Z", "kernel_s": 0.002,
                                 "samples_s": [0.002] * 5, "loadavg": [0.1, 0.1, 0.1],
                                 "governor": None, "frequency_mhz": None,
                                 "max_frequency_mhz": None, "turbo": None,
                                 "throttle_events": None},
                       "end": {"at": "2026-12-20T06:05:00Z", "kernel_s": 0.002,
                               "samples_s": [0.002] * 5, "loadavg": [0.2, 0.1, 0.1],
                               "governor": None, "frequency_mhz": None,
                               "max_frequency_mhz": None, "turbo": None,
                               "throttle_events": None}}}
    for path, value in changes.items():
        *parents, last = path.split("__")
        d = m
        for p in parents:
            d = d[p]
        d[last] = value
    return m


def true_times() -> dict:
    rng = np.random.default_rng(1)
    return {(s, i): 10 ** rng.uniform(-6, -3) for s, _, _ in CONFIGS for i in range(INSTANCES)}


def write_run(d: Path, seed: int, factor=None, status=None, meta_doc=None,
              old_format=False) -> Path:
    """A run directory: results.csv and meta.json. factor(solver) scales a configuration's
    samples; status maps (solver, trial) to a row's status."""
    factor = factor or (lambda solver: 1.0)
    status = status or {}
    rng = np.random.default_rng(seed)
    lines = [HEADER]
    times = true_times()
    for solver, formulation, init in CONFIGS:
        for trial in range(INSTANCES):
            s = times[(solver, trial)] * factor(solver) * rng.lognormal(0, SIGMA, REPEATS)
            q1, q3 = np.quantile(s, [0.25, 0.75])
            st = status.get((solver, trial), "ok")
            gap = "" if st != "ok" else "0"
            lines.append(",".join([
                "t", "rigid_correction", "synthetic:points=3", formulation, solver, "",
                str(trial), str(trial + 1), "0.01", init, st, "", "3", "4", "0",
                repr(float(np.median(s))), repr(float(s.min())), repr(float(q1)),
                repr(float(q3)), repr(float(s.max())), ";".join(repr(float(x)) for x in s),
                str(REPEATS), "0.1", "0.1", gap, "1" if gap else ""]))
    d.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines) + "\n"
    if old_format:
        text = drop_columns(text, NEW_COLUMNS)
    (d / "results.csv").write_text(text)
    (d / "meta.json").write_text(json.dumps(meta() if meta_doc is None else meta_doc))
    return d


def drop_columns(text: str, names) -> str:
    rows = [line.split(",") for line in text.splitlines()]
    keep = [i for i, n in enumerate(rows[0]) if n not in names]
    return "\n".join(",".join(r[i] for i in keep) for r in rows) + "\n"


# Every warning (numpy's "Mean of empty slice", pandas', scipy's) fails the test.
pytestmark = pytest.mark.filterwarnings("error")


def run(*args) -> subprocess.CompletedProcess:
    """compare.main(args) in this process (warnings are errors, above): its exit code, stdout
    and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = compare.main([str(a) for a in args])
        except SystemExit as e:
            code = e.code
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def run_script(*args) -> subprocess.CompletedProcess:
    """compare.py in a child, numpy's and pandas' warnings made errors (-W error)."""
    return subprocess.run([sys.executable, "-W", "error", str(HERE.parent / "compare.py"),
                           *map(str, args)], capture_output=True, text=True)


def regressions(r: subprocess.CompletedProcess) -> str:
    return next((line for line in r.stderr.splitlines() if "regression" in line), "")


@pytest.fixture
def same(tmp_path):
    return write_run(tmp_path / "old", 10), write_run(tmp_path / "new", 11)


def test_the_runs_read_with_the_new_columns(same):
    f = kb.read_csv(same[0] / "results.csv")
    assert len(f) == 60
    assert f["solve_time_q1_s"].dtype == float and (f["solve_time_q1_s"] > 0).all()
    # solve_times_s stays text, each field its 5 samples, their median the solve_time_s.
    assert all(len(kb.samples(c)) == REPEATS for c in f["solve_times_s"])
    assert np.allclose([np.median(kb.samples(c)) for c in f["solve_times_s"]],
                       f["solve_time_s"], rtol=1e-15)


def test_samples_of_one_distribution_are_no_regression(same):
    r = run_script(*same)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "compare.py: no regression" in r.stderr
    assert "times in yardstick units" in r.stdout
    assert "warning" not in r.stderr, r.stderr  # the same build, machine and settings
    table = compare.compare(kb.read_csv(same[0] / "results.csv"),
                            kb.read_csv(same[1] / "results.csv"))
    assert (table["verdict"] == "ok").all()
    assert (table["instances"] == INSTANCES).all() and (table["rows_tested"] == INSTANCES).all()
    # The interval covers 1 (noise only), and is narrow: σ 0.1 per sample, medians of 5.
    assert ((table["ci_low"] < 1) & (table["ci_high"] > 1)).all()
    assert (table["ci_high"] / table["ci_low"] < 1.3).all()


def test_a_slower_configuration_that_fails_the_same_way_in_both_runs_is_called(tmp_path):
    # Every ceres row at the iteration cap in both runs, and 1.5x slower in the new one (its cap
    # raised: the same failure, more work). Before: only rows ok in both were timed, so this
    # configuration had no instance to compare and no regression was called (measured: an
    # NLopt COBYLA configuration whose cap was doubled, 2.08x slower on 48 rows).
    capped = {("ceres", t): "max_iterations" for t in range(INSTANCES)}
    old = write_run(tmp_path / "old", 10, status=capped)
    new = write_run(tmp_path / "new", 11, status=capped,
                    factor=lambda s: 1.5 if s == "ceres" else 1.0)
    r = run_script(old, new)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 regression(s): rigid_correction ceres reduced default (slower)" in r.stderr
    table = compare.compare(kb.read_csv(old / "results.csv"),
                            kb.read_csv(new / "results.csv")).set_index("solver")
    assert table.loc["ceres", "instances"] == INSTANCES
    assert table.loc["ceres", "time_ratio"] == pytest.approx(1.5, rel=0.1)


def test_one_configuration_slowed_is_called_alone(tmp_path, same):
    slow = write_run(tmp_path / "slow", 11, factor=lambda s: 1.5 if s == "ceres" else 1.0)
    r = run_script(same[0], slow)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 regression(s): rigid_correction ceres reduced default (slower)" in r.stderr
    table = compare.compare(kb.read_csv(same[0] / "results.csv"),
                            kb.read_csv(slow / "results.csv")).set_index("solver")
    assert list(table["verdict"]) == ["slower", "ok", "ok"]  # ceres, kabsch, paper
    assert table.loc["ceres", "ci_low"] > 1.2 and table.loc["ceres", "time_ratio"] == \
        pytest.approx(1.5, rel=0.1)
    assert table.loc["ceres", "p_holm"] < 0.01
    # The per-row U test sees it on many rows of that configuration (raw counts) and on few
    # of the others.
    assert table.loc["ceres", "rows_slower"] >= 10 and table.loc["ceres", "rows_faster"] == 0
    assert table.loc[["kabsch", "paper"], "rows_slower"].max() <= 2
    # Swapped, the same configuration is faster: reported, no regression.
    r = run(slow, same[0])
    assert r.returncode == 0, r.stderr
    assert "1 configuration(s) faster: rigid_correction ceres reduced default" in r.stderr


def test_small_but_significant_is_not_a_regression(tmp_path, same):
    # 10 % slower: significant on 20 instances, but the interval is below the 1.2 threshold.
    slow = write_run(tmp_path / "slow", 11, factor=lambda s: 1.1 if s == "ceres" else 1.0)
    table = compare.compare(kb.read_csv(same[0] / "results.csv"),
                            kb.read_csv(slow / "results.csv")).set_index("solver")
    assert table.loc["ceres", "p_holm"] < 0.01 and table.loc["ceres", "ci_high"] < 1.2
    assert table.loc["ceres", "verdict"] == "ok"
    assert run(same[0], slow, "--time-ratio", "1.02").returncode == 1


def test_a_slower_machine_is_normalised_by_its_yardstick(tmp_path, same):
    m = meta()
    m["yardstick"]["unit_s"] *= 1.4
    for side in ("start", "end"):
        m["yardstick"][side]["kernel_s"] *= 1.4
    slower = write_run(tmp_path / "slower", 11, factor=lambda s: 1.4, meta_doc=m)
    r = run(same[0], slower)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "times in yardstick units (kernel kinbench-yardstick-1; unit_s old 0.002 s, new " \
        "0.0028 s)" in r.stdout
    r = run(same[0], slower, "--no-yardstick")
    assert r.returncode == 1
    assert "times in seconds (--no-yardstick)" in r.stdout
    assert "3 regression(s)" in regressions(r)


def test_a_status_change_is_reported_apart_and_is_a_regression(tmp_path, same):
    wrong = write_run(tmp_path / "wrong", 11, status={("paper", 7): "wrong_solution"})
    r = run(same[0], wrong)
    assert r.returncode == 1, r.stdout + r.stderr
    section = r.stdout[r.stdout.index("Status changes: 1 of the 60 rows"):]
    assert "ok → wrong_solution" in section
    line = next(x for x in section.splitlines() if "paper" in x and " 7 " in x)
    assert "synthetic:points=3" in line and line.rstrip().endswith("ok → wrong_solution")
    assert "rigid_correction paper closed_form none (1 row no longer ok, less often ok, more " \
        "often wrong)" in regressions(r)
    # Its time is not compared: 19 instances with the same status in both, 19 rows tested.
    t = compare.compare(kb.read_csv(same[0] / "results.csv"),
                        kb.read_csv(wrong / "results.csv")).set_index("solver")
    assert t.loc["paper", "instances"] == 19 and t.loc["paper", "rows_tested"] == 19
    assert t.loc["paper", "status_changed"] == 1 and t.loc["kabsch", "status_changed"] == 0


def test_differing_settings_and_machines_are_warned_of(tmp_path, same):
    other = write_run(tmp_path / "other", 11, meta_doc=meta(
        repeats=7, jobs__workers=2, git__commit="b" * 40))
    r = run(same[0], other)
    warnings = [x for x in r.stderr.splitlines() if "warning" in x]
    assert f"compare.py: warning: the runs differ in repeats: old 5, new 7" in warnings
    assert "compare.py: warning: the runs differ in jobs.workers: old 1, new 2" in warnings
    assert (f'compare.py: warning: the runs differ in git.commit: old "{"a" * 40}", '
            f'new "{"b" * 40}"') in warnings
    assert len(warnings) == 3
    assert r.returncode == 0  # warned of, not a regression
    # A loaded start and a yardstick that moved by more than 10 %.
    m = meta()
    m["yardstick"]["start"]["loadavg"] = [1.5, 1.0, 0.5]
    m["yardstick"]["end"]["kernel_s"] = 0.0025
    loaded = write_run(tmp_path / "loaded", 11, meta_doc=m)
    err = run(same[0], loaded).stderr
    assert "the new run started under load: yardstick.start.loadavg 1.5 (1 minute) on 2 " \
        "cores" in err
    assert "yardstick.start.kernel_s 0.002, yardstick.end.kernel_s 0.0025 (+25 %)" in err


def test_without_a_yardstick_raw_times_with_a_warning(tmp_path):
    m = meta()
    del m["yardstick"]
    old, new = write_run(tmp_path / "a", 10, meta_doc=m), write_run(tmp_path / "b", 11, meta_doc=m)
    r = run(old, new)
    assert r.returncode == 0
    assert "times in seconds, not normalised" in r.stdout
    assert "neither run has a yardstick" in r.stderr


def test_an_old_format_csv_is_compared_by_its_medians(tmp_path, same):
    old = write_run(tmp_path / "old_format", 10, old_format=True)
    assert "solve_times_s" not in (old / "results.csv").read_text()
    r = run(old, same[1])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Per-row test skipped: the old run's CSV has no solve_times_s column" in r.stdout
    slow = write_run(tmp_path / "slow_old", 11, factor=lambda s: 1.5 if s == "kabsch" else 1.0,
                     old_format=True)
    r = run(old, slow)
    assert r.returncode == 1
    assert "1 regression(s): rigid_correction kabsch closed_form none (slower)" in r.stderr


def test_a_csv_path_finds_its_meta_file(tmp_path, same):
    # kinbench's shard names, and <stem>.meta.json.
    shard = tmp_path / "shards"
    shard.mkdir()
    shutil.copy(same[1] / "results.csv", shard / "results.shard-2-of-3.csv")
    (shard / "meta.shard-2-of-3.json").write_text(json.dumps(meta(repeats=9)))
    (shard / "meta.json").write_text(json.dumps(meta(repeats=8)))
    r = run(same[0] / "results.csv", shard / "results.shard-2-of-3.csv")
    assert "the runs differ in repeats: old 5, new 9" in r.stderr
    shutil.copy(same[1] / "results.csv", shard / "merged.csv")
    (shard / "merged.meta.json").write_text(json.dumps(meta(repeats=4)))
    assert "old 5, new 4" in run(same[0], shard / "merged.csv").stderr
    (shard / "merged.meta.json").unlink()
    assert "old 5, new 8" in run(same[0], shard / "merged.csv").stderr
    # Without any meta file: one warning, nothing compared.
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(same[1] / "results.csv", bare / "results.csv")
    r = run(same[0], bare)
    assert r.returncode == 0
    assert "the new run has no meta file beside" in r.stderr


def test_rows_in_one_run_only_are_counted(tmp_path, same):
    text = (same[1] / "results.csv").read_text().splitlines()
    fewer = tmp_path / "fewer"
    fewer.mkdir()
    shutil.copy(same[1] / "meta.json", fewer / "meta.json")
    (fewer / "results.csv").write_text("\n".join(text[:-5]) + "\n")
    r = run(same[0], fewer)
    assert "55 rows in both runs; 5 only in the old run, 0 only in the new run" in r.stdout


def test_holm_by_hand():
    import pandas as pd
    # p sorted 0.01, 0.02, 0.04 (m 3): 0.03, max(0.03, 0.04), max(0.04, 0.04); NaN kept.
    p = pd.Series([0.04, 0.01, float("nan"), 0.02])
    assert list(compare.holm(p).fillna(-1)) == pytest.approx([0.04, 0.03, -1, 0.04])
    assert list(compare.holm(pd.Series([0.5, 0.9]))) == [1.0, 1.0]


@pytest.mark.parametrize("where,text,word", [
    ("results.csv", lambda t: t.replace(";", ";x", 1), "solve_times_s"),
    ("results.csv", lambda t: t.replace(";", ";-", 1), "solve_times_s"),
    ("results.csv", lambda t: t.replace(";", ";1e999;", 1), "solve_times_s"),
    ("results.csv", lambda t: t.replace(",", ";", 1), "results.csv"),
    ("meta.json", lambda t: t.replace('"unit_s": 0.002', '"unit_s": "fast"'), "yardstick.unit_s"),
    ("meta.json", lambda t: t.replace('"kernel": "kinbench', '"kernel": ["kinbench"], "x": "'),
     "yardstick.kernel"),
    ("meta.json", lambda t: t.replace('"loadavg": [0.1', '"loadavg": [-1'),
     "yardstick.start.loadavg"),
    ("meta.json", lambda t: "{", "not JSON"),
], ids=["text_sample", "negative_sample", "infinite_sample", "header", "unit_text",
        "kernel_list", "negative_load", "malformed"])
def test_malformed_input_is_one_line_exit_2(tmp_path, same, where, text, word):
    path = same[1] / where
    path.write_text(text(path.read_text()))
    r = run(same[0], same[1])
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_an_empty_path_is_no_run(same):
    r = run(same[0], "")  # Path("") would be the working directory
    assert r.returncode == 2 and "the new run: an empty path" in r.stderr


def test_missing_runs_are_exit_2(tmp_path, same):
    for args in [(same[0], tmp_path / "missing"), (tmp_path / "empty_dir", same[0])]:
        (tmp_path / "empty_dir").mkdir(exist_ok=True)
        r = run(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "no such file" in r.stderr


def test_the_spread_columns_are_checked_and_one_sample_stays_text(tmp_path, same):
    lines = (same[0] / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    for column, value, fault in [("solve_time_q1_s", "-1e-06", "a negative number"),
                                 ("solve_time_max_s", "fast", "not a finite number")]:
        row = lines[1].split(",")
        row[header.index(column)] = value
        path = tmp_path / f"{column}.csv"
        path.write_text("\n".join([lines[0], ",".join(row)] + lines[2:]) + "\n")
        with pytest.raises(kb.UnusableInput, match=f"line 2: column '{column}' holds .*{fault}"):
            kb.read_csv(path)
    # Every row one sample, or none: still text, never read as a number column.
    rows = [line.split(",") for line in lines]
    i = header.index("solve_times_s")
    for n, row in enumerate(rows[1:]):
        row[i] = "" if n % 2 else row[i].split(";")[0]
    path = tmp_path / "one.csv"
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    f = kb.read_csv(path)
    assert f["solve_times_s"].dtype == object and f["solve_times_s"].iloc[1] == ""
    assert len(kb.samples(f["solve_times_s"].iloc[0])) == 1
    # With fewer than 3 samples a row is not U-tested; its configuration still is.
    t = compare.compare(f, f)
    assert (t["rows_tested"] == 0).all() and (t["instances"] == INSTANCES).all()
