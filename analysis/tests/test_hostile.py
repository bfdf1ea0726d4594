"""report.py and compare.py on hostile input (issue 27, "classes of low defects"): each file
they read (results.csv, meta.json, micro.json, reproduction.csv, a --scale run's), malformed,
of the wrong JSON type at a key, nested deep, huge, NaN/Inf/text where a number is meant, a
FIFO, /dev/zero, a directory, unreadable; each numeric option out of range. Every case is one
line on stderr naming the file (or option) and the fault, exit 2, and nothing written to
--out. The base run is the fixture's results.csv beside the real run's meta.json, micro.json
and reproduction.csv (results/)."""

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
import compare  # noqa: E402
import kbanalysis as kb  # noqa: E402
import report  # noqa: E402

FIXTURE = HERE / "fixture" / "results.csv"
REAL = HERE.parent.parent / "results"
LINES = FIXTURE.read_text().splitlines()
HEADER = LINES[0].split(",")
# kbanalysis's bounds (analysis/README.md, "Reading and writing, checked").
META_BOUND, COLUMNS_BOUND, FIELD_BOUND = 16 << 20, 4096, 1 << 20


@pytest.fixture
def run_dir(tmp_path):
    """A results directory: the fixture's CSV and the real run's other three files."""
    d = tmp_path / "run"
    d.mkdir()
    shutil.copy(FIXTURE, d / "results.csv")
    for name in ("meta.json", "micro.json", "reproduction.csv"):
        shutil.copy(REAL / name, d / name)
    return d


def call(main, argv, capsys) -> tuple[int, str]:
    """A script's main(argv) in this process: (exit code, stderr). argparse's exit counts."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def assert_one_line(code, err, *names):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    for name in names:
        assert name in lines[0], (name, lines[0])


def assert_refused(run_dir, capsys, name, *words, compare_too=False):
    """report.py on run_dir: one line naming `name` (and `words`), exit 2, no --out; with
    compare_too, compare.py against the fixture the same."""
    out = run_dir.parent / "out"
    code, err = call(report.main, [str(run_dir), "--out", str(out)], capsys)
    assert_one_line(code, err, name, *words)
    assert not out.exists(), "report.py wrote into --out"
    assert not list(run_dir.parent.glob(".report-tmp-*")), "a temporary directory was left"
    if compare_too:
        base = run_dir.parent / "base"
        base.mkdir(exist_ok=True)
        shutil.copy(FIXTURE, base / "results.csv")
        code, err = call(compare.main, [str(base), str(run_dir)], capsys)
        assert_one_line(code, err, name, *words)


def real_meta() -> dict:
    return json.loads((REAL / "meta.json").read_text())


def test_the_real_run_passes_every_check():
    """What kinbench writes is read: the real run's files pass the checks below."""
    meta = kb.read_meta(REAL)
    assert meta["time_limit_s"] == 10.0
    assert len(kb.read_anchors(REAL)) >= 9
    assert len(kb.read_reproduction(REAL)) > 50
    frame, _ = kb.read_results(REAL / "scale")
    assert len(frame) > 0
    assert (kb.MAX_META_BYTES, kb.MAX_COLUMNS, kb.MAX_FIELD_CHARS) == (META_BOUND, COLUMNS_BOUND,
                                                                       FIELD_BOUND)


# ------------------------------------------------------------------------------------------
# meta.json

DEEP = "[" * 100000 + "]" * 100000
# (id, the file's text, a word the line names besides meta.json)
META_TEXTS = [
    ("malformed", "{", "not JSON"),
    ("empty", "", "not JSON"),
    ("top_list", "[]", "not an object"),
    ("top_null", "null", "not an object"),
    ("top_number", "5", "not an object"),
    ("deep_100000", '{"suite": ' + DEEP + "}", "nested"),
    ("deep_top", DEEP, "nested"),
    ("deep_65", '{"suite": ' + '{"a": ' * 65 + "1" + "}" * 66, "nested"),
    ("huge_valid", "{}" + " " * META_BOUND, "bytes"),
    ("long_integer", '{"time_limit_s": 1' + "0" * 5000 + "}", "not JSON"),
]
# (id, key path, the value's JSON text): the wrong type at a key the report uses.
META_KEYS = [
    (k, v) for k in ("target_gap", "time_limit_s")
    for v in ['"1e-6"', "true", "null", "[]", "{}", "-1", "0", "NaN", "Infinity", "1e999",
              "1" + "0" * 400]
] + [(("wall_time_s",), v) for v in ['"x"', "-1", "NaN", "[]"]] + [
    (("rows_written",), "1.5"), (("rows_written",), "-1"), (("rows_written",), '"7"'),
    (("repeats",), "true"), (("status",), "[]"), (("started",), "5"), (("compiler",), "{}"),
    (("compiler",), json.dumps("x" * 5000)), (("flags",), json.dumps("-O3\n## injected")),
    (("build_type",), "[]"), (("os",), "false"), (("git",), '"x"'), (("git",), "[]"),
    (("git",), "null"), (("git", "commit"), "{}"), (("git", "commit"), "5"),
    (("git", "dirty"), '"yes"'), (("versions",), "[]"), (("versions",), '"x"'),
    (("versions", "ceres"), "{}"), (("cpu",), "[]"), (("cpu", "model"), "[]"),
    (("cpu", "cores"), "-2"), (("cpu", "cores"), '"2"'), (("cpu", "governor"), "5"),
    (("suite",), '"default"'), (("suite", "name"), "{}"), (("suite", "hash"), "5"),
    (("jobs",), "[]"), (("jobs", "workers"), '"1"'), (("jobs", "workers"), "-1"),
    (("references",), "[]"), (("references",), '"x"'),
    (("references", "rigid_correction"), '"x"'), (("references", "rigid_correction"), "[]"),
    (("references", "rigid_correction", "instances"), "{}"),
    (("references", "rigid_correction", "certified"), "1.5"),
    (("references", "rigid_correction", "mean_time_s"), '"fast"'),
    (("references", "rigid_correction", "max_time_s"), "-1"),
    (("references", "rigid_correction", "total_time_s"), "NaN"),
]
META_KEYS = [((k,) if isinstance(k, str) else k, v) for k, v in META_KEYS]


def meta_with(path: tuple, value_text: str) -> str:
    """The real meta.json with the key at `path` set to the JSON text `value_text`."""
    meta = real_meta()
    cur = meta
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = "@@VALUE@@"
    return json.dumps(meta).replace('"@@VALUE@@"', value_text)


@pytest.mark.parametrize("text,word", [(t, w) for _, t, w in META_TEXTS],
                         ids=[i for i, _, _ in META_TEXTS])
def test_a_hostile_meta_json_is_one_line(run_dir, capsys, text, word):
    (run_dir / "meta.json").write_text(text)
    assert_refused(run_dir, capsys, "meta.json", word)


@pytest.mark.parametrize("path,value", META_KEYS,
                         ids=[".".join(p) + "=" + v[:12] for p, v in META_KEYS])
def test_a_meta_json_key_of_the_wrong_type_is_one_line(run_dir, capsys, path, value):
    (run_dir / "meta.json").write_text(meta_with(path, value))
    assert_refused(run_dir, capsys, "meta.json", ".".join(path))


def test_a_meta_json_without_the_keys_is_read(run_dir, capsys):
    """Missing keys are not faults: the report says ? (and uses the default thresholds)."""
    for text in ['{"os": "Linux"}', json.dumps({"cpu": {"governor": None}, "references": {}})]:
        (run_dir / "meta.json").write_text(text)
        out = run_dir.parent / "out"
        code, err = call(report.main, [str(run_dir), "--out", str(out)], capsys)
        assert code == 0, err
        assert "suite `?`" in (out / "REPORT.md").read_text()
        shutil.rmtree(out)


# ------------------------------------------------------------------------------------------
# micro.json

def anchors(**reference) -> str:
    """A Google Benchmark JSON with one anchor pair, the reference's keys replaced."""
    kin = {"name": "anchor/x/kinbench_median", "run_name": "anchor/x/kinbench",
           "run_type": "aggregate", "aggregate_name": "median", "real_time": 5.0,
           "time_unit": "ns"}
    ref = dict(kin, name="anchor/x/reference_median", run_name="anchor/x/reference")
    ref.update(reference)
    for k in [k for k, v in ref.items() if v is DROP]:
        del ref[k]
    return json.dumps({"benchmarks": [kin, ref]}).replace('"@NaN@"', "NaN").replace(
        '"@Inf@"', "Infinity")


DROP = object()
MICRO = [
    ("malformed", "{", "not JSON"),
    ("top_list", "[]", "not an object"),
    ("top_null", "null", "not an object"),
    ("deep", DEEP, "nested"),
    ("benchmarks_object", '{"benchmarks": {"a": 1}}', "benchmarks"),
    ("benchmarks_text", '{"benchmarks": "x"}', "benchmarks"),
    ("benchmarks_null", '{"benchmarks": null}', "benchmarks"),
    ("benchmark_number", '{"benchmarks": [1]}', "benchmarks[0]"),
    ("benchmark_null", '{"benchmarks": [null]}', "benchmarks[0]"),
    ("name_number", '{"benchmarks": [{"name": 5}]}', "name"),
    ("run_name_object", '{"benchmarks": [{"run_name": {}}]}', "run_name"),
    ("aggregate_name_number", anchors(aggregate_name=5), "aggregate_name"),
    ("run_type_list", anchors(run_type=[]), "run_type"),
    ("real_time_text", anchors(real_time="fast"), "real_time"),
    ("real_time_null", anchors(real_time=None), "real_time"),
    ("real_time_zero", anchors(real_time=0), "real_time"),
    ("real_time_negative", anchors(real_time=-3.0), "real_time"),
    ("real_time_nan", anchors(real_time="@NaN@"), "real_time"),
    ("real_time_inf", anchors(real_time="@Inf@"), "real_time"),
    ("real_time_missing", anchors(real_time=DROP), "real_time"),
    ("time_unit_unknown", anchors(time_unit="fortnight"), "time_unit"),
    ("time_unit_number", anchors(time_unit=5), "time_unit"),
    ("error_occurred", anchors(error_occurred=True, error_message="boom"), "failed"),
    ("error_occurred_text", anchors(error_occurred="yes"), "error_occurred"),
    ("two_medians", json.dumps({"benchmarks": json.loads(anchors())["benchmarks"] * 2}),
     "second median"),
]


@pytest.mark.parametrize("text,word", [(t, w) for _, t, w in MICRO], ids=[i for i, _, _ in MICRO])
def test_a_hostile_micro_json_is_one_line(run_dir, capsys, text, word):
    (run_dir / "micro.json").write_text(text)
    assert_refused(run_dir, capsys, "micro.json", word)


# ------------------------------------------------------------------------------------------
# reproduction.csv

REPRO_HEADER = "problem,source,figure,printed,kinbench,difference,tolerance,verdict,note"
REPRO = [
    ("empty", "", "empty"),
    ("unterminated", REPRO_HEADER + '\np,"s,f,1,1,0,0,agree,\n', "not CSV"),
    ("bad_quote", REPRO_HEADER + '\np,"s"x,f,1,1,0,0,agree,\n', "not CSV"),
    ("other_columns", "a,b\n1,2\n", "no column"),
    ("no_verdict", REPRO_HEADER.replace(",verdict", "") + "\np,s,f,1,1,0,0,\n", "verdict"),
    ("long_row", REPRO_HEADER + "\np,s,f,1,1,0,0,agree,,extra\n", "line 2"),
    ("short_row", REPRO_HEADER + "\np,s,f\n", "line 2"),
    ("verdict_unknown", REPRO_HEADER + "\np,s,f,1,1,0,0,maybe,\n", "maybe"),
    ("nul", REPRO_HEADER + "\np,s\x00,f,1,1,0,0,agree,\n", "NUL"),
    ("twice_a_column", REPRO_HEADER + ",note\np,s,f,1,1,0,0,agree,,\n", "twice"),
]


@pytest.mark.parametrize("text,word", [(t, w) for _, t, w in REPRO], ids=[i for i, _, _ in REPRO])
def test_a_hostile_reproduction_csv_is_one_line(run_dir, capsys, text, word):
    (run_dir / "reproduction.csv").write_text(text)
    assert_refused(run_dir, capsys, "reproduction.csv", word)


def test_a_reproduction_csv_that_is_not_utf8_is_one_line(run_dir, capsys):
    (run_dir / "reproduction.csv").write_bytes(b"\xff\xfe" + REPRO_HEADER.encode() + b"\n")
    assert_refused(run_dir, capsys, "reproduction.csv", "UTF-8")


# ------------------------------------------------------------------------------------------
# results.csv: wrong types and columns (report.py and compare.py)

# (column, value in the first row)
FIELDS = [
    ("trial", v) for v in ["1.5", "-1", "inf", "nan", "", "x", "1e20"]
] + [("iterations", "2.5"), ("iterations", "-3"), ("repeats", "inf"), ("evaluations", "1e999")
     ] + [("solve_time_s", v) for v in ["inf", "-inf", "-1", "1e999", "NaN", "0x10", "1_0", " 1",
                                         "1,5"]
          ] + [("setup_time_s", "-0.5"), ("solve_time_min_s", "Infinity"), ("objective", "-1"),
               ("objective", "inf"), ("reference_objective", "nan"),
               ("param_points", "inf"), ("param_points", "x"),
               ("metric_objective_gap", "inf"), ("metric_objective_gap", "x"),
               ("metric_feasible", "-nan"), ("noise", "abc"), ("noise", "-0.1"),
               ("noise", "nan"), ("noise", "inf"), ("seed", "1.5"), ("seed", "x"),
               ("problem", "../../x"), ("problem", "a/b"), ("problem", ""), ("problem", "x y"),
               ("problem", "."), ("problem", "p" * 200), ("solver", ""), ("solver", "a\x01b"),
               ("instance", ""), ("formulation", "a\tb"), ("init", ""), ("suite", ""),
               ("status", "OK"), ("status", "")]


def with_field(column: str, value: str) -> str:
    rows = [line.split(",") for line in LINES[1:]]
    rows[0][HEADER.index(column)] = f'"{value}"' if "," in value else value
    return "\n".join([LINES[0]] + [",".join(r) for r in rows]) + "\n"


@pytest.mark.parametrize("column,value", FIELDS, ids=[f"{c}={v[:10]!r}" for c, v in FIELDS])
def test_a_results_csv_field_of_the_wrong_type_is_one_line(run_dir, capsys, column, value):
    (run_dir / "results.csv").write_text(with_field(column, value))
    assert_refused(run_dir, capsys, "results.csv", repr(column), "line 2", compare_too=True)


STRUCTURE = [
    ("empty", "", "empty"),
    ("blank_lines", "\n\n", "empty"),
    ("not_results", "a,b\n1,2\n", "no column"),
    ("no_status", "\n".join(",".join(f for i, f in enumerate(line.split(","))
                                     if i != HEADER.index("status")) for line in LINES) + "\n",
     "'status'"),
    ("short_row", "\n".join([LINES[0], ",".join(LINES[1].split(",")[:8])] + LINES[2:]) + "\n",
     "line 2"),
    ("long_row", "\n".join([LINES[0], LINES[1] + ",1"] + LINES[2:]) + "\n", "line 2"),
    ("torn_last_row", "\n".join(LINES) + "\n" + LINES[1][:40], "line 8"),
    ("twice_a_column", LINES[0] + ",status\n" + "\n".join(x + ",ok" for x in LINES[1:]) + "\n",
     "twice"),
    ("unnamed_column", LINES[0] + ",\n" + "\n".join(x + ",1" for x in LINES[1:]) + "\n",
     "no name"),
    ("derived_column", LINES[0] + ",ok\n" + "\n".join(x + ",1" for x in LINES[1:]) + "\n",
     "'ok'"),
    ("too_many_columns", LINES[0] + "".join(f",x{i}" for i in range(COLUMNS_BOUND)) + "\n",
     "columns"),
    ("same_row_twice", "\n".join(LINES + [LINES[1]]) + "\n", "row key"),
    ("nul", "\n".join(LINES).replace("kabsch", "kab\x00sch", 1) + "\n", "NUL"),
    ("unterminated_quote", "\n".join(LINES) + '\n"x\n', "not CSV"),
    ("bad_quote", "\n".join(LINES).replace(",kabsch,", ',"kab"sch,', 1) + "\n", "not CSV"),
    ("huge_field", "\n".join(LINES).replace("kabsch", "k" * (FIELD_BOUND + 1), 1) + "\n",
     "not CSV"),
]


@pytest.mark.parametrize("text,word", [(t, w) for _, t, w in STRUCTURE],
                         ids=[i for i, _, _ in STRUCTURE])
def test_a_results_csv_of_the_wrong_shape_is_one_line(run_dir, capsys, text, word):
    (run_dir / "results.csv").write_text(text)
    assert_refused(run_dir, capsys, "results.csv", word, compare_too=True)


def test_a_results_csv_that_is_not_utf8_is_one_line(run_dir, capsys):
    (run_dir / "results.csv").write_bytes(FIXTURE.read_bytes().replace(b"kabsch", b"k\xffb", 1))
    assert_refused(run_dir, capsys, "results.csv", "UTF-8", compare_too=True)


@pytest.mark.parametrize("where,text", [
    ("meta.json", json.dumps({"time_limit_s": "30"})),
    ("meta.json", json.dumps({"suite": "scale"})),
    ("results.csv", with_field("solve_time_s", "-1")),
    ("results.csv", "\n".join(LINES + [LINES[1]]) + "\n"),
])
def test_a_hostile_scale_run_is_one_line(run_dir, capsys, where, text):
    scale = run_dir.parent / "scale"
    scale.mkdir()
    shutil.copy(FIXTURE, scale / "results.csv")
    (scale / where).write_text(text)
    out = run_dir.parent / "out"
    code, err = call(report.main, [str(run_dir), "--out", str(out), "--scale", str(scale)],
                     capsys)
    assert_one_line(code, err, str(scale / where))
    assert not out.exists()


# ------------------------------------------------------------------------------------------
# Paths that are not regular files, or cannot be read: in a child process (before the fix a
# FIFO blocked and /dev/zero was read without end), with a time and an address-space bound.

FILES = ["results.csv", "meta.json", "micro.json", "reproduction.csv"]


def make_path(path: Path, kind: str) -> None:
    path.unlink(missing_ok=True)
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev_zero":
        path.symlink_to("/dev/zero")
    elif kind == "directory":
        path.mkdir()
    elif kind == "symlink_loop":
        path.symlink_to(path.name)
    elif kind == "dangling_symlink":
        path.symlink_to(path.name + ".nowhere")
    elif kind == "sparse_3gib":
        with open(path, "wb") as f:
            f.truncate(3 << 30)
    elif kind == "unreadable":
        path.write_text("x")
        path.chmod(0)


def bounded():
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def run_script(script: str, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    try:
        return subprocess.run([sys.executable, str(HERE.parent / script), *map(str, args)],
                              capture_output=True, text=True, timeout=120, env=env,
                              preexec_fn=bounded, errors="replace")
    except subprocess.TimeoutExpired:
        pytest.fail(f"{script} {' '.join(map(str, args))}: no answer within 120 s")


# Kinds of path that would block or read without end are tried in a child process.
CHILD = {"fifo", "dev_zero", "sparse_3gib"}
PATHS = [(f, k) for f in FILES for k in ("fifo", "dev_zero", "directory", "symlink_loop",
                                        "dangling_symlink", "unreadable")] + [
    ("results.csv", "sparse_3gib")]


@pytest.mark.parametrize("name,kind", PATHS, ids=[f"{f}:{k}" for f, k in PATHS])
def test_a_path_that_is_not_a_readable_file_is_one_line(run_dir, capsys, name, kind):
    if kind == "unreadable" and os.geteuid() == 0:
        pytest.skip("root reads a file of mode 000")
    make_path(run_dir / name, kind)
    out = run_dir.parent / "out"
    base = run_dir.parent / "base"
    base.mkdir()
    shutil.copy(FIXTURE, base / "results.csv")
    runs = [("report.py", [run_dir, "--out", out])]
    if name == "results.csv":
        runs.append(("compare.py", [base, run_dir]))
    for script, args in runs:
        if kind in CHILD:
            r = run_script(script, *args)
            code, err = r.returncode, r.stderr
        else:
            main = report.main if script == "report.py" else compare.main
            code, err = call(main, [str(a) for a in args], capsys)
        assert_one_line(code, err, name)
    assert not out.exists()


def test_the_results_bound_is_an_option(run_dir, capsys):
    out = run_dir.parent / "out"
    code, err = call(report.main, [str(run_dir), "--out", str(out), "--max-input-mb", "0.0001"],
                     capsys)
    assert_one_line(code, err, "results.csv", "bytes")
    code, err = call(compare.main, [str(run_dir), str(run_dir), "--max-input-mb", "0.0001"],
                     capsys)
    assert_one_line(code, err, "results.csv", "bytes")


# ------------------------------------------------------------------------------------------
# Numeric options: NaN, ±inf, negative, out of range or not a number are refused in one line

OPTIONS = [(o, v) for o in ("--time-ratio", "--error-ratio") for v in ("nan", "inf", "-1", "0",
                                                                       "0.5", "abc", "")
           ] + [("--success-drop", v) for v in ("nan", "-inf", "-0.01", "1.5", "x")
                ] + [("--error-floor", v) for v in ("nan", "inf", "-1e-9", "one")
                     ] + [("--max-input-mb", v) for v in ("nan", "0", "-5", "inf")]


@pytest.mark.parametrize("option,value", OPTIONS, ids=[f"{o}={v}" for o, v in OPTIONS])
def test_a_threshold_out_of_range_is_one_line(run_dir, capsys, option, value):
    code, err = call(compare.main, [str(run_dir), str(run_dir), option, value], capsys)
    assert_one_line(code, err, option)
    if option == "--max-input-mb":
        out = run_dir.parent / "out"
        code, err = call(report.main, [str(run_dir), "--out", str(out), option, value], capsys)
        assert_one_line(code, err, option)
        assert not out.exists()


def test_thresholds_in_range_are_used(run_dir, capsys):
    # At the edges of their ranges: every configuration is compared with itself, no regression.
    code, err = call(compare.main, [str(run_dir), str(run_dir), "--time-ratio", "1",
                                    "--success-drop", "0", "--error-ratio", "1",
                                    "--error-floor", "0"], capsys)
    assert code == 0, err


def test_a_usage_error_is_one_line(run_dir, capsys):
    for main, argv in [(report.main, [str(run_dir)]), (report.main, ["--bogus"]),
                       (compare.main, [str(run_dir)]), (compare.main, ["a", "b", "--nope"])]:
        code, err = call(main, argv, capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1, err


# ------------------------------------------------------------------------------------------
# Nothing half-written: --out receives the report only when it is complete

PLUGIN = """
import kbplot
from kbplot import plt
MAIN_METRICS = ["objective_gap"]
def first(g, path):
    fig, ax = plt.subplots()
    kbplot.save(fig, path)
    return True
def bug(g, path):
    first(g, path)
    raise RuntimeError("the plug-in's own bug")
FIGURES = [("toy_problem_first", first, "first"), ("toy_problem_bug", bug, "bug")]
"""
PLUGINS = {
    "figure_raises": (PLUGIN, "RuntimeError"),
    "loading_raises": ('MAIN_METRICS = ["objective_gap"]\nraise ValueError("no")\n',
                       "ValueError"),
    "syntax_error": ("MAIN_METRICS = [\n", "SyntaxError"),
    "regimes_raise": ('MAIN_METRICS = ["objective_gap"]\ndef regimes(g):\n    return 1 / 0\n',
                      "ZeroDivisionError"),
    "regimes_junk": ('MAIN_METRICS = ["objective_gap"]\ndef regimes(g):\n    return [1]\n',
                     "regimes"),
    "stem_outside": ('MAIN_METRICS = ["objective_gap"]\nFIGURES = [("../x", lambda g, p: '
                     'False, "x")]\n', "stem"),
}


@pytest.mark.parametrize("source,word", PLUGINS.values(), ids=PLUGINS.keys())
def test_a_plugin_that_raises_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch,
                                                              source, word):
    extra = tmp_path / "plugins" / "toy_problem"
    extra.mkdir(parents=True)
    (extra / "analysis.py").write_text(source)
    d = tmp_path / "run"
    d.mkdir()
    (d / "results.csv").write_text("\n".join([LINES[0]] + [
        x.replace(",rigid_correction,", ",toy_problem,") for x in LINES[1:]]) + "\n")
    # An earlier report in --out stays as it was.
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    (out / "REPORT.md").write_text("the earlier report")
    (out / "figures" / "toy_problem_ecdf.png").write_bytes(b"earlier")
    monkeypatch.setenv(kb.PLUGIN_PATH_ENV, str(tmp_path / "plugins"))
    code, err = call(report.main, [str(d), "--out", str(out)], capsys)
    assert_one_line(code, err, "toy_problem/analysis.py", word)
    assert (out / "REPORT.md").read_text() == "the earlier report"
    assert sorted(p.name for p in out.rglob("*")) == ["REPORT.md", "figures",
                                                       "toy_problem_ecdf.png"]
    assert (out / "figures" / "toy_problem_ecdf.png").read_bytes() == b"earlier"
    assert not list(tmp_path.rglob("x.png"))


@pytest.mark.parametrize("layout", ["out_is_a_file", "report_is_a_directory",
                                    "figures_is_a_file", "under_a_file"])
def test_an_out_that_cannot_be_written_is_one_line(run_dir, capsys, layout):
    out = run_dir.parent / "out"
    if layout == "out_is_a_file":
        out.write_text("x")
    elif layout == "report_is_a_directory":
        (out / "REPORT.md").mkdir(parents=True)
    elif layout == "figures_is_a_file":
        out.mkdir()
        (out / "figures").write_text("x")
    else:
        out.write_text("x")
        out = out / "deeper"
    before = sorted(str(p) for p in run_dir.parent.rglob("*"))
    code, err = call(report.main, [str(run_dir), "--out", str(out)], capsys)
    assert_one_line(code, err, str(out))
    assert sorted(str(p) for p in run_dir.parent.rglob("*")) == before


def test_a_report_into_an_existing_out_replaces_it_whole(run_dir, capsys):
    out = run_dir.parent / "out"
    (out / "figures").mkdir(parents=True)
    (out / "REPORT.md").write_text("old")
    (out / "figures" / "rigid_correction_ecdf.png").write_bytes(b"old")
    (out / "figures" / "someone_elses.png").write_bytes(b"kept")
    (out / "results.csv").write_text("kept")  # --out may be the results directory
    code, err = call(report.main, [str(run_dir), "--out", str(out)], capsys)
    assert code == 0, err
    assert (out / "REPORT.md").read_text().startswith("# kinbench report")
    assert (out / "figures" / "rigid_correction_ecdf.png").stat().st_size > 1000
    assert (out / "figures" / "someone_elses.png").read_bytes() == b"kept"
    assert (out / "results.csv").read_text() == "kept"
    assert not list(out.glob(".report-tmp-*")) and not list(out.parent.glob(".report-tmp-*"))
    # A new --out, two levels down, is created whole, with the usual permissions.
    deep = run_dir.parent / "new" / "deeper"
    code, err = call(report.main, [str(run_dir), "--out", str(deep)], capsys)
    assert code == 0, err
    assert (deep / "REPORT.md").exists()
    assert (deep / "figures" / "rigid_correction_ecdf.png").exists()
    umask = os.umask(0o022)
    os.umask(umask)
    assert deep.stat().st_mode & 0o777 == 0o777 & ~umask
    assert not list((run_dir.parent / "new").glob(".report-tmp-*"))


# ------------------------------------------------------------------------------------------
# Text is text: names with $ (matplotlib's TeX), | (a table's separator) or a character the
# font lacks are drawn and tabulated as they are.

@pytest.mark.parametrize("solver", ["a$\\frac{$b", "$x$", "a|b", "kab\u4e00\U0001F600sch"])
def test_a_name_is_drawn_as_text(run_dir, capsys, solver):
    (run_dir / "results.csv").write_text(FIXTURE.read_text().replace(",kabsch,", f",{solver},"))
    out = run_dir.parent / "out"
    code, err = call(report.main, [str(run_dir), "--out", str(out)], capsys)
    assert code == 0, err
    assert len(err.strip().splitlines()) == 1, err  # the "wrote" line, no warnings
    text = (out / "REPORT.md").read_text()
    table = text[text.index("| solver | rows |"):].split("\n\n")[0].splitlines()
    cells = {len(line.replace("\\|", "").split("|")) for line in table}
    assert len(cells) == 1, table  # every row has the header's columns


@pytest.mark.parametrize("what", ["problems", "configurations"])
def test_a_run_too_large_to_draw_is_one_line(run_dir, capsys, what):
    """More problems (report.MAX_PROBLEMS) or configurations of one problem
    (MAX_CONFIGURATIONS) than a report draws: refused before drawing, not hours of figures."""
    rows = LINES[1:]
    if what == "problems":
        rows = [x.replace(",rigid_correction,", f",p{k:03d},") for k in range(101) for x in rows]
    else:
        rows = [x.replace(",kabsch,", f",s{k:03d},") for k in range(301) for x in rows
                if ",kabsch," in x]
    (run_dir / "results.csv").write_text("\n".join([LINES[0]] + rows) + "\n")
    assert_refused(run_dir, capsys, "results.csv", what.rstrip("s"))
