"""analysis/ on a fixture with hand-computed answers: 2 instances × (kabsch, paper, ceres);
paper fails on the second."""

import math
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

FIXTURE = HERE / "fixture"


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
    # accuracy over ok rows only: paper's one ok row
    assert t.loc["paper", "f0_excess_median"] == pytest.approx(1e-5)


def test_performance_profile_by_hand(frame):
    taus, prof = kb.performance_profile(frame, taus=[1.0, 2.0, 41.0, 1e9])
    # case 0: kabsch 1 µs (best), paper 2 µs (ratio 2), ceres 40 µs (ratio 40).
    # case 1: kabsch 1 µs (best), ceres 2 µs (ratio 2), paper failed (∞).
    assert list(prof["kabsch"]) == [1.0, 1.0, 1.0, 1.0]
    assert list(prof["paper"]) == [0.0, 0.5, 0.5, 0.5]  # never counts the failure
    assert list(prof["ceres reduced"]) == [0.0, 0.5, 1.0, 1.0]


def test_instance_parameters_and_configs(frame):
    assert kb.instance_params("synthetic:points=9:sweep_deg=120") == {"points": 9.0,
                                                                     "sweep_deg": 120.0}
    assert kb.instance_params("choo1983_case1") == {}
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
    fail = (new["solver"] == "ceres reduced".split()[0]) & (new["trial"] == 1)
    new.loc[fail, "status"] = "max_iterations"    # ceres: 100 % -> 50 % ok
    new["ok"] = new["status"] == "ok"
    worse = new["solver"] == "paper"
    new.loc[worse, "metric_f0_excess"] = 1e-3     # 100× the base's 1e-5
    v = compare.compare(frame, new).set_index("solver")["verdict"]
    assert v["kabsch"] == "slower"
    assert v["ceres"] == "less often ok"
    assert v["paper"] == "less accurate"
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
    text = (new / "results.csv").read_text().replace("1e-06,1e-06,5,0.1,0.2,0.1,1e-15,0",
                                                     "9e-06,9e-06,5,0.1,0.2,0.1,1e-15,0")
    (new / "results.csv").write_text(text)
    r = run(str(base), str(new))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "slower" in r.stdout
    assert run(str(base), str(tmp_path / "missing")).returncode == 2


def test_report_writes_markdown_and_figures(tmp_path):
    r = subprocess.run([sys.executable, str(HERE.parent / "report.py"), str(FIXTURE), "--out",
                        str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "REPORT.md").read_text()
    assert "## rigid_correction" in text
    assert "use `kabsch`" in text
    assert (tmp_path / "figures" / "rigid_correction_profile.png").stat().st_size > 1000
