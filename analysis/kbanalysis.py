"""Reading kinbench results, the statistics the report and the comparison use, and the
problems' analysis plug-ins.

Only the results CSV (docs/csv-schema.md), traces.csv, meta.json and reproduction.csv are
read; nothing here links or calls the C++. Nothing here knows a problem either: what is particular to one
(its quality and truth metrics, its own figures, how its rows split into regimes) is its
plug-in, problems/<id>/analysis.py, found by the problem id of the rows (plugin()).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import importlib.util
import io
import json
import math
import os
import re
import signal
import stat
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

# The statuses kinbench writes (docs/csv-schema.md), in the order the report lists them.
STATUSES = ["ok", "inaccurate", "wrong_solution", "max_iterations", "failed", "error", "timeout",
            "crash", "skipped", "invalid_input"]

# The targets of the ECDF (COCO's fixed-target view): objective gap at most 1e-1 ... 1e-8.
TARGETS = [10.0 ** -k for k in range(1, 9)]

# Shift of the shifted geometric mean, in seconds: times below it count about equally.
# The closed forms here take 0.4 to 10 µs and the iterative solvers 30 µs to seconds, so
# 1 µs keeps the closed forms apart without letting sub-microsecond jitter dominate.
DEFAULT_SHIFT_S = 1e-6

STRING_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "solver_options",
                  "seed", "noise", "init", "status", "reason", "raw_status"]
# Text columns that CSVs written before them lack (raw_status: issue 17; solve_times_s, every
# timed repeat's solve time joined with ";": issue 29).
OPTIONAL_STRING_COLUMNS = ["raw_status", "solve_times_s"]
# The columns that must hold numbers (an empty field is NaN); so must every param_<key> and
# metric_<name>. A column the analysis does not know (a newer kinbench's) is read as numbers
# where every field is one, else kept as text: columns are read by name, extra ones tolerated.
NUMBER_COLUMNS = ["trial", "iterations", "evaluations", "jacobian_evaluations", "setup_time_s",
                  "solve_time_s", "solve_time_min_s", "solve_time_q1_s", "solve_time_q3_s",
                  "solve_time_max_s", "repeats", "objective",
                  "reference_objective", "reference_certified", "reference_hits",
                  "objective_floor", "target_gap", "time_limit_s", "max_iterations"]
# The settings a row ran under (issue 28), which CSVs written before them lack: then the
# run's (meta.json's target_gap) stands for every row, and the floor is recovered from the rows.
ROW_SETTING_COLUMNS = ["objective_floor", "target_gap", "time_limit_s", "max_iterations"]


# The text columns kinbench escapes against spreadsheet formulas (docs/csv-schema.md, "Format"):
# a text starting with = + - @, a tab, a CR or an apostrophe is written with one more
# apostrophe in front. unescape_text() takes it off again.
ESCAPED_TEXT_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "solver_options",
                        "init", "status", "reason", "raw_status"]
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def unescape_text(cell: str) -> str:
    """The value a text cell stands for: without the apostrophe kinbench put before a text that
    starts with = + - @, a tab, a CR or an apostrophe (a cell of an earlier kinbench, which had
    none, is its own value)."""
    if len(cell) >= 2 and cell[0] == "'" and cell[1] in _FORMULA_START:
        return cell[1:]
    return cell


class UnusableInput(Exception):
    """A results file the analysis cannot use: the scripts say why in one line, exit 2."""


# ------------------------------------------------------------------------------------------
# Reading, checked. Every file the analysis reads goes through read_bytes (a regular file, at
# most a bound in size, opened so that a FIFO cannot block), then read_json (UTF-8 JSON,
# nested at most MAX_JSON_DEPTH deep; every key the analysis uses is checked against a
# schema, check_json) or read_csv_table (RFC 4180, every row as many fields as the header);
# every column is checked before use (read_csv). What fails is one UnusableInput naming the
# file, the key or line, and the fault.

MiB = 1 << 20
# The bounds of what is read: a real run's results.csv is ~0.4 KB a row (the default suite's
# 7,285 rows: 3 MB), meta.json ~14 KB, micro.json ~1 MB, reproduction.csv ~20 KB.
MAX_RESULTS_BYTES = 256 * MiB  # the scripts' --max-input-mb changes it
MAX_META_BYTES = 16 * MiB
MAX_MICRO_BYTES = 64 * MiB
MAX_REPRODUCTION_BYTES = 16 * MiB
MAX_JSON_DEPTH = 64
MAX_COLUMNS = 4096
MAX_FIELD_CHARS = 1 << 20  # one CSV field
MAX_TEXT_CHARS = 4096  # one JSON text the report prints
SHOWN_CHARS = 40  # of a faulty value, in an error message


def shown(value, limit: int = SHOWN_CHARS) -> str:
    """A value as an error message quotes it: a text's or a number's repr, cut to `limit`
    characters; a list or an object by its kind."""
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "a list"
    text = repr(value[:limit + 1] if isinstance(value, str) else value)
    return text if len(text) <= limit else text[:limit] + "…"


def read_bytes(path: str | Path, limit: int, optional: bool = False) -> bytes | None:
    """The bytes of the regular file `path`, at most `limit` of them. None when `optional` and
    there is no such file; UnusableInput for a directory, a FIFO, a device, a file that cannot
    be opened or is larger than `limit` (its type and size are checked before reading, and the
    read stops at the bound: /dev/zero or a growing file cannot exhaust memory)."""
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO returns at once (no writer needed); it is refused below.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        if optional and not os.path.lexists(path):
            return None
        what = ("a symbolic link to nothing" if os.path.lexists(path) else "no such file")
        raise UnusableInput(f"{path}: {what}") from None
    except OSError as e:
        raise UnusableInput(f"{path}: cannot be opened ({e.strerror})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise UnusableInput(f"{path}: a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else
                    "a character device" if stat.S_ISCHR(st.st_mode) else
                    "a block device" if stat.S_ISBLK(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else "a special file")
            raise UnusableInput(f"{path}: {kind}, not a regular file")
        if st.st_size > limit:
            raise UnusableInput(f"{path}: {st.st_size} bytes, more than the {limit} this reads")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(limit + 1 - size, 4 * MiB))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise UnusableInput(f"{path}: more than the {limit} bytes this reads (it grew)")
        return b"".join(chunks)
    except OSError as e:
        raise UnusableInput(f"{path}: cannot be read ({e.strerror})") from None
    finally:
        os.close(fd)


def read_text(path: str | Path, limit: int, optional: bool = False) -> str | None:
    """read_bytes, decoded as UTF-8 (a leading byte-order mark dropped)."""
    data = read_bytes(path, limit, optional)
    if data is None:
        return None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise UnusableInput(f"{path}: not UTF-8 text (byte {e.start})") from None


def json_depth(value) -> int:
    """How deep arrays and objects nest in a parsed JSON value (a scalar: 0)."""
    depth, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        children = v.values() if isinstance(v, dict) else v if isinstance(v, list) else None
        if children is not None:
            depth = max(depth, d)
            stack.extend((c, d + 1) for c in children)
    return depth


# What read_json returns for an optional file that is not there (a file may hold null).
NO_FILE = object()


def read_json(path: str | Path, limit: int, optional: bool = True):
    """A JSON file (read_text), nested at most MAX_JSON_DEPTH deep; NO_FILE when `optional`
    and absent. NaN and Infinity are read (Google Benchmark writes NaN counters); check_json
    refuses them where a number is used."""
    text = read_text(path, limit, optional)
    if text is None:
        return NO_FILE
    try:
        doc = json.loads(text)
    except RecursionError:
        raise UnusableInput(f"{path}: nested more than {MAX_JSON_DEPTH} deep") from None
    except ValueError as e:
        raise UnusableInput(f"{path}: not JSON ({str(e)[:200]})") from None
    if json_depth(doc) > MAX_JSON_DEPTH:
        raise UnusableInput(f"{path}: nested more than {MAX_JSON_DEPTH} deep")
    return doc


# A schema for check_json: a dict is an object whose listed keys are checked where present
# (others are ignored; the key "*" stands for every key), [spec] a list of spec, a str a leaf
# of JSON_LEAVES, with "?" after it where null is allowed too (nlohmann writes NaN as null).

def _json_type(v) -> str:
    return ("null" if v is None else "true or false" if isinstance(v, bool) else
            "a number" if isinstance(v, (int, float)) else "a text" if isinstance(v, str) else
            "a list" if isinstance(v, list) else "an object")


def _number(v) -> float | None:
    """A JSON number as a finite float, else None (a bool is no number)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        f = float(v)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def _is_text(v) -> str | None:
    if not isinstance(v, str):
        return "a text"
    if len(v) > MAX_TEXT_CHARS:
        return f"a text of at most {MAX_TEXT_CHARS} characters (it has {len(v)})"
    if any(ord(c) < 32 or ord(c) == 127 for c in v):
        return "a text without control characters"
    return None


# Leaf kinds: a test returning None when the value is one, else what it should have been.
JSON_LEAVES: dict[str, Callable] = {
    "text": _is_text,
    "flag": lambda v: None if isinstance(v, bool) else "true or false",
    "count": lambda v: (None if isinstance(v, int) and not isinstance(v, bool) and v >= 0
                        else "a count (an integer ≥ 0)"),
    "positive": lambda v: (None if _number(v) is not None and _number(v) > 0
                           else "a positive finite number"),
    "nonnegative": lambda v: (None if _number(v) is not None and _number(v) >= 0
                              else "a finite number ≥ 0"),
}


def check_json(value, spec, path, where: str = "") -> None:
    """Raise UnusableInput naming `path`, the key (`where`, e.g. references.x.mean_time_s) and
    the fault where `value` does not follow `spec` (the schema above)."""
    def fail(wanted: str):
        at = f" {where}:" if where else ""
        what = (_json_type(value) if isinstance(value, (dict, list)) else
                f"{shown(value)} ({_json_type(value)})")
        raise UnusableInput(f"{path}:{at} {what}, not {wanted}")

    if isinstance(spec, dict):
        if not isinstance(value, dict):
            fail("an object")
        for key, sub in spec.items():
            keys = list(value) if key == "*" else [key] if key in value else []
            for k in keys:
                check_json(value[k], sub, path, f"{where}.{k}" if where else str(k))
    elif isinstance(spec, list):
        if not isinstance(value, list):
            fail("a list")
        for i, v in enumerate(value):
            check_json(v, spec[0], path, f"{where}[{i}]")
    elif not (value is None and spec.endswith("?")):
        wanted = JSON_LEAVES[spec.rstrip("?")](value)
        if wanted:
            fail(wanted)


# What report.py and compare.py use of meta.json (kinbench run's; docs/benchmarking.md): every
# key is optional (the report says `?` for a missing one), but one that is there has its type.
META_SCHEMA = {
    "target_gap": "positive", "time_limit_s": "positive", "wall_time_s": "nonnegative?",
    "rows_written": "count?", "csv_rows": "count?", "repeats": "count?", "status": "text?",
    "started": "text?",
    "totals": {"sessions": "count?", "rows_written": "count?", "wall_time_s": "nonnegative?"},
    "compiler": "text?", "flags": "text?", "build_type": "text?", "os": "text?",
    "git": {"commit": "text?", "dirty": "flag?"},
    "versions": {"*": "text?"},
    "cpu": {"model": "text?", "cores": "count?", "governor": "text?"},
    "suite": {"name": "text?", "hash": "text?"},
    "jobs": {"workers": "count?"},
    "references": {"*": {"instances": "count?", "certified": "count?",
                         "mean_time_s": "nonnegative?", "max_time_s": "nonnegative?",
                         "total_time_s": "nonnegative?"}},
}
# The defaults of the thresholds meta.json may set.
DEFAULT_TARGET_GAP = 1e-6
DEFAULT_TIME_LIMIT_S = 10.0


def read_meta(results_dir: str | Path) -> dict:
    """meta.json beside the CSV ({} when there is none), checked against META_SCHEMA;
    UnusableInput when it is unreadable or a key the analysis uses has the wrong type."""
    path = Path(results_dir) / "meta.json"
    meta = read_json(path, MAX_META_BYTES)
    if meta is NO_FILE:
        return {}
    check_json(meta, META_SCHEMA, path)
    return meta


def read_results(results_dir: str | Path,
                 max_bytes: int = MAX_RESULTS_BYTES) -> tuple[pd.DataFrame, dict]:
    """The results CSV and meta.json of a run directory."""
    results_dir = Path(results_dir)
    meta = read_meta(results_dir)
    target = float(meta.get("target_gap", DEFAULT_TARGET_GAP))
    return read_csv(results_dir / "results.csv", target=target, max_bytes=max_bytes), meta


def read_csv_table(path: str | Path, limit: int, optional: bool = False
                   ) -> tuple[list[str], list[list[str]], list[int]] | None:
    """A CSV file (RFC 4180, as kinbench writes it): the header, the rows (lists of text, as
    many as the header) and each row's line number; None when `optional` and absent. Blank
    lines are skipped. The one place a CSV field's text is read: an escape of the writer is
    undone here."""
    text = read_text(path, limit, optional)
    if text is None:
        return None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise UnusableInput(f"{path}: line {line}: a NUL character (not a text file)")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    header, rows, lines = None, [], []
    try:
        for fields in reader:
            if not fields:
                continue
            if header is None:
                header = fields
                if len(header) > MAX_COLUMNS:
                    raise UnusableInput(f"{path}: {len(header)} columns, more than "
                                        f"{MAX_COLUMNS}")
                continue
            if len(fields) != len(header):
                raise UnusableInput(f"{path}: line {reader.line_num}: {len(fields)} fields, the "
                                    f"header has {len(header)}")
            rows.append(fields)
            lines.append(reader.line_num)
    except csv.Error as e:
        raise UnusableInput(f"{path}: line {reader.line_num}: not CSV ({e})") from None
    if header is None:
        raise UnusableInput(f"{path}: empty (no header line)")
    for i, name in enumerate(header):
        if not name:
            raise UnusableInput(f"{path}: column {i + 1} of the header has no name")
        if header.index(name) != i:
            raise UnusableInput(f"{path}: column {shown(name)} appears twice in the header")
    return header, rows, lines


csv.field_size_limit(MAX_FIELD_CHARS)

# raw_status (the backend's own status words) is newer than most results: text when there.
REQUIRED_COLUMNS = [c for c in STRING_COLUMNS if c != "raw_status"] + ["trial", "solve_time_s"]
# A row's identity (docs/csv-schema.md, "Row key"): no two rows of one CSV share it.
ROW_KEY = ["problem", "instance", "formulation", "solver", "solver_options", "trial", "seed",
           "noise", "init"]
# Text columns that are never empty (docs/csv-schema.md).
NONEMPTY_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "init", "status"]
# Text columns that name what the report prints (tables, figure labels): no control characters.
NAME_COLUMNS = ["suite", "problem", "instance", "formulation", "solver", "solver_options", "seed",
                "noise", "init"]
CONTROL = r"[\x00-\x1f\x7f]"
# Numeric columns whose values are counts (integers ≥ 0), and those that are never negative.
COUNT_COLUMNS = ["trial", "iterations", "evaluations", "jacobian_evaluations", "repeats",
                 "reference_certified", "reference_hits", "max_iterations"]
NONNEGATIVE_COLUMNS = COUNT_COLUMNS + ["setup_time_s", "solve_time_s", "solve_time_min_s",
                                       "solve_time_q1_s", "solve_time_q3_s", "solve_time_max_s",
                                       "objective", "reference_objective", "objective_floor",
                                       "target_gap", "time_limit_s"]
# The columns the analysis derives (add_derived): a CSV's own column of that name is refused.
DERIVED_COLUMNS = ["config", "case", "ok", "gap_best", "noise_value"]
# A problem id: a folder name (problems/<id>/), also the stem of the report's figure files.
PROBLEM_ID = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]{0,99}")
FILE_STEM = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,199}")
# A number as kinbench writes it (std::to_chars, shortest form); NaN and ±inf are empty.
NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
INTEGER = r"[+-]?\d+"
# solve_times_s (issue 29): empty, or numbers joined with ";" (each ≥ 0: no sign but +).
SAMPLE = r"\+?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
SAMPLES = rf"{SAMPLE}(?:;{SAMPLE})*"


def samples(cell: str) -> np.ndarray:
    """A solve_times_s field as an array of seconds (empty: none). read_csv checked its form."""
    return np.array([float(t) for t in cell.split(";")] if cell else [], dtype=float)


def _numbers(column: pd.Series) -> tuple[pd.Series, pd.Series]:
    """A text column as numbers (empty → NaN), and where a non-empty field is not a finite
    decimal number."""
    empty = column == ""
    numeric = column.str.fullmatch(NUMBER)
    values = pd.to_numeric(column.where(numeric, None), errors="coerce")
    bad = ~empty & ~(numeric & np.isfinite(values.astype(float)))
    return values, bad


def read_csv(path: str | Path, target: float = DEFAULT_TARGET_GAP,
             max_bytes: int = MAX_RESULTS_BYTES) -> pd.DataFrame:
    """A results CSV (docs/csv-schema.md): text columns as text (an empty seed stays ""), the
    rest as numbers (an empty field is NaN), the generator parameters param_<key> among them.
    Raises UnusableInput, naming the line and column, for what is not a results CSV: a
    required column missing, a column twice, a row of another length, an unknown status, a
    problem id that is not a folder name, a number column holding text, NaN, ±inf or (a
    count, a time, an objective) a negative number, a noise that is not a number ≥ 0, two rows
    with one row key."""
    header, rows, lines = read_csv_table(path, max_bytes)
    frame = pd.DataFrame(rows, columns=header, dtype=object)
    if not rows:
        frame = frame.astype(str)

    def fail(mask: pd.Series, column: str, fault: str):
        at = int(np.argmax(mask.to_numpy()))
        raise UnusableInput(f"{path}: line {lines[at]}: column {column!r} holds "
                            f"{shown(frame[column].iloc[at])}, {fault}")

    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise UnusableInput(f"{path}: not a kinbench results CSV (no column {missing[0]!r})")
    for c in ESCAPED_TEXT_COLUMNS:
        if c in frame.columns:
            frame[c] = frame[c].map(unescape_text)
    derived = [c for c in DERIVED_COLUMNS if c in frame.columns]
    if derived:
        raise UnusableInput(f"{path}: column {derived[0]!r} is one the analysis derives")
    for c in NONEMPTY_COLUMNS:
        if c in frame and (frame[c] == "").any():
            fail(frame[c] == "", c, "an empty field")
    for c in NAME_COLUMNS:
        control = frame[c].str.contains(CONTROL, regex=True)
        if control.any():
            fail(control, c, "a name with a control character")
    bad = ~frame["status"].isin(STATUSES)
    if bad.any():
        fail(bad, "status", "not a status (" + ", ".join(STATUSES) + ")")
    bad = ~frame["problem"].str.fullmatch(PROBLEM_ID.pattern)
    if bad.any():
        fail(bad, "problem", "not a problem id (a folder name: letters, digits, _ and -)")
    noise, bad = _numbers(frame["noise"])
    if (bad | (noise < 0)).any():
        fail(bad | (noise < 0), "noise", "not a number ≥ 0")
    bad = ~(frame["seed"] == "") & ~frame["seed"].str.fullmatch(INTEGER)
    if bad.any():
        fail(bad, "seed", "not an integer")
    if "solve_times_s" in frame:
        times = frame["solve_times_s"]
        bad = ~(times == "") & ~times.str.fullmatch(SAMPLES)
        if not bad.any():  # the form is right: each number finite too (1e999 is not)
            bad = ~times.map(lambda c: bool(np.isfinite(samples(c)).all()))
        if bad.any():
            fail(bad, "solve_times_s", "not finite numbers ≥ 0 joined with ';'")
    for c in frame.columns:
        if c in STRING_COLUMNS or c in OPTIONAL_STRING_COLUMNS:
            continue
        numbers, bad = _numbers(frame[c])
        strict = c in NUMBER_COLUMNS or c.startswith(("param_", "metric_"))
        if bad.any() and not strict:
            continue  # an unknown text column: kept as text
        if bad.any():
            fail(bad, c, "not a finite number")
        if c in NONNEGATIVE_COLUMNS and (numbers < 0).any():
            fail(numbers < 0, c, "a negative number")
        if c in COUNT_COLUMNS:
            fraction = numbers.notna() & ((numbers % 1 != 0) | (numbers > 2 ** 53))
            if fraction.any():
                fail(fraction, c, "not an integer below 2^53")
            if c == "trial" and numbers.isna().any():
                fail(numbers.isna(), c, "an empty field")
        frame[c] = numbers
    duplicated = frame.duplicated(ROW_KEY)
    if duplicated.any():
        at = int(np.argmax(duplicated.to_numpy()))
        first = int(np.argmax((frame[ROW_KEY] == frame[ROW_KEY].iloc[at]).all(axis=1)))
        raise UnusableInput(f"{path}: line {lines[at]}: the row key of line {lines[first]} "
                            f"again ({', '.join(ROW_KEY)})")
    return add_derived(frame, target)


# ------------------------------------------------------------------------------------------
# The scripts' command lines: one line on stderr and exit 2 for what they cannot use.

class ArgumentParser(argparse.ArgumentParser):
    """argparse with a usage error in one line (`prog: fault`), exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message}\n")


def number_option(low: float, high: float = math.inf, low_open: bool = False):
    """An argparse type: a finite number in [low, high] ((low, high] with low_open); NaN,
    ±inf and numbers outside are refused, naming the value."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        inside = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
        if not inside:
            bound = (f"> {low:g}" if low_open else f"≥ {low:g}") + (
                f" and ≤ {high:g}" if math.isfinite(high) else "")
            raise argparse.ArgumentTypeError(f"{shown(text)} is not a finite number {bound}")
        return v
    return parse


def add_max_input_option(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--max-input-mb", type=number_option(0, 1 << 20, low_open=True),
                    default=MAX_RESULTS_BYTES / MiB, metavar="MB",
                    help=f"largest results.csv read, in MiB (default {MAX_RESULTS_BYTES // MiB}"
                         f"); traces.csv {TRACE_BYTES_FACTOR} times it; meta.json, micro.json and "
                         f"reproduction.csv have fixed bounds")


def max_input_bytes(args) -> int:
    return max(1, int(args.max_input_mb * MiB))


def script_main(main: Callable[[], int]) -> int:
    """Run a script's main: SIGTERM ends it like Ctrl-C (its temporary files are removed), and
    a closed stdout or stderr is exit 1, not a traceback."""
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    try:
        code = main()
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        # Nothing more can be said there; do not let the interpreter's final flush fail too.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        return 130


def add_derived(frame: pd.DataFrame, target: float = DEFAULT_TARGET_GAP) -> pd.DataFrame:
    """Columns the analysis groups by: the solver configuration, the instance key, the gap to
    the best known objective (verdict target `target`) and the noise as a number. The
    generator parameters are the CSV's own param_<key> columns (numbers, NaN for instance
    files); nothing is read out of an instance's name."""
    frame = frame.copy()
    frame["config"] = [config_name(r) for _, r in frame.iterrows()] if len(frame) else ""
    frame["case"] = (frame["problem"] + "|" + frame["instance"] + "|" + frame["trial"].astype(str)
                     + "|" + frame["seed"] + "|" + frame["noise"])
    frame["ok"] = frame["status"] == "ok"
    frame["gap_best"] = gap_to_best_known(frame, target)
    frame["noise_value"] = pd.to_numeric(frame["noise"], errors="coerce")
    return frame


def config_name(row) -> str:
    """solver [formulation] [init]: what a performance profile compares."""
    name = row["solver"]
    if row["formulation"] != "closed_form":
        name += " " + row["formulation"]
    if row["init"] not in ("none", "default", ""):
        name += " from " + row["init"]
    return name


# What a configuration of one solver is, besides the solver: the rows of one solver that agree
# in these columns.
CONFIG_KEYS = ("formulation", "init", "solver_options")


def configuration_label(solver: str, values: dict, several_options: bool = False) -> str:
    """`solver [formulation] [from init] [[options]]`, as config_name writes it; the options
    only where the solver ran under several (several_options)."""
    name = solver
    if values.get("formulation", "closed_form") != "closed_form":
        name += " " + values["formulation"]
    if values.get("init", "none") not in ("none", "default", ""):
        name += " from " + values["init"]
    if several_options:
        name += " [" + (values.get("solver_options") or "default options") + "]"
    return name


def best_per_solver(rows: pd.DataFrame, keys=CONFIG_KEYS) -> pd.DataFrame:
    """Per solver of these rows, the rows of its best configuration (a configuration: the
    solver's rows that agree in `keys`; a figure that puts one of them on its x-axis leaves it
    out), with a column `label` naming it. The rule, over the rows given (what the figure
    draws): the most `ok` rows; then the lowest median solve_time_s of its ok rows; then the
    most rows; then the label in name order. Every solver of the rows keeps one configuration,
    also one without an ok row: the data decide what is drawn, not a list of names."""
    if rows.empty:
        return rows.assign(label=pd.Series(dtype=str))
    keys = [k for k in keys if k in rows]
    picked = []
    for solver, g in rows.groupby("solver", sort=True):
        several = "solver_options" in keys and g["solver_options"].nunique() > 1
        scored = []
        groups = (g.groupby(keys if len(keys) > 1 else keys[0], sort=True) if keys
                  else [((), g)])
        for values, x in groups:
            values = dict(zip(keys, values if isinstance(values, tuple) else (values,)))
            label = configuration_label(solver, values, several)
            ok_times = x.loc[x["ok"], "solve_time_s"].dropna()
            median = float(ok_times.median()) if len(ok_times) else math.inf
            scored.append(((-int(x["ok"].sum()), median, -len(x), label), label, x))
        _, label, x = min(scored, key=lambda t: t[0])
        picked.append(x.assign(label=label))
    return pd.concat(picked)


def best_known(frame: pd.DataFrame, target: float = DEFAULT_TARGET_GAP) -> pd.Series:
    """Per case, the best objective known (COCO's best-known value): the instance's reference,
    or a lower objective that an `ok` row of this run reached beyond the verdict target (a
    solver that improved a reference kinbench could not certify; its reason says so)."""
    if "reference_objective" not in frame:
        return pd.Series(math.nan, index=pd.Index(frame["case"].unique()))
    ref = frame.groupby("case")["reference_objective"].min()
    if "objective" not in frame or "metric_objective_gap" not in frame:
        return ref
    better = frame[(frame["status"] == "ok") & (frame["metric_objective_gap"] < -row_target(frame, target))]
    return pd.concat([ref, better.groupby("case")["objective"].min()], axis=1).min(axis=1)


def row_target(frame: pd.DataFrame, target: float) -> pd.Series | float:
    """Each row's verdict target: its own target_gap column (issue 28: a group's override is
    judged and analysed with one value), else `target` (the run's, for older CSVs)."""
    if "target_gap" not in frame:
        return target
    return pd.to_numeric(frame["target_gap"], errors="coerce").fillna(target)


def case_floors(frame: pd.DataFrame) -> pd.Series:
    """Per case, the objective floor the C++ divided by where it exceeds the reference: the
    rows' objective_floor column where they have it, else recovered from the rows as
    (objective − reference) / objective_gap; 0 where no row shows it (the reference was above
    the floor)."""
    if "objective_floor" in frame and frame["objective_floor"].notna().any():
        return frame.groupby("case")["objective_floor"].max().fillna(0.0)
    denom = (frame["objective"] - frame["reference_objective"]) / frame["metric_objective_gap"]
    # (1e-6: a relative margin above the reference, not the verdict target)
    active = denom.where(np.isfinite(denom) & (denom > frame["reference_objective"] * (1 + 1e-6)))
    return active.groupby(frame["case"]).max().fillna(0.0)


def gap_to_best_known(frame: pd.DataFrame, target: float = DEFAULT_TARGET_GAP) -> pd.Series:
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
    """The end-point runtime ECDF per configuration, the report's fallback where the run has
    no traces.csv (with one: traced_ecdf): the fraction of its (case, target) pairs, targets
    1e-1 ... 1e-8 by default, whose row reached the target within each time budget, every
    target the row's answer reaches counted at the row's own solve time."""
    targets = TARGETS if targets is None else targets
    out = {}
    for config, g in frame.groupby("config", sort=False):
        times = g["solve_time_s"].fillna(math.inf)
        hits = [times.where(reached(g, t), math.inf) for t in targets]
        pairs = len(g) * len(targets)
        out[config] = np.array([sum(int((h <= b).sum()) for h in hits) / pairs if pairs else
                                math.nan for b in budgets])
    return out


def charged_times(frame: pd.DataFrame, time_limit_s: float) -> pd.Series:
    """Solve time of successful rows; every other row is charged its time limit: the row's
    own time_limit_s column (issue 28), else `time_limit_s` (the run's, for older CSVs)."""
    limit = time_limit_s
    if "time_limit_s" in frame:
        limit = pd.to_numeric(frame["time_limit_s"], errors="coerce").fillna(time_limit_s)
    times = frame["solve_time_s"].where(frame["ok"], limit)
    return times.fillna(limit)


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
        row["other"] = max(0.0, 1.0 - row["success"] - row["inaccurate"] - row["wrong"])
        for m in main_metrics(problem):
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


# reproduction.csv (kinbench reproduce): the columns the report prints, and the verdicts.
REPRODUCTION_COLUMNS = ["source", "figure", "printed", "kinbench", "difference", "verdict", "note"]
REPRODUCTION_VERDICTS = ["agree", "disagree", "n/a"]


def read_reproduction(results_dir: str | Path) -> pd.DataFrame | None:
    """reproduction.csv beside the results (None without it): text columns, each figure's
    verdict one of REPRODUCTION_VERDICTS. Raises UnusableInput for what is not one."""
    path = Path(results_dir) / "reproduction.csv"
    table = read_csv_table(path, MAX_REPRODUCTION_BYTES, optional=True)
    if table is None:
        return None
    header, rows, lines = table
    missing = [c for c in REPRODUCTION_COLUMNS if c not in header]
    if missing:
        raise UnusableInput(f"{path}: not kinbench reproduce's CSV (no column {missing[0]!r})")
    frame = pd.DataFrame(rows, columns=header, dtype=object).astype(str)
    bad = ~frame["verdict"].isin(REPRODUCTION_VERDICTS)
    if bad.any():
        at = int(np.argmax(bad.to_numpy()))
        raise UnusableInput(f"{path}: line {lines[at]}: verdict {shown(frame['verdict'].iloc[at])}"
                            f" is not one of {', '.join(REPRODUCTION_VERDICTS)}")
    return frame


# Goal of the anchors (issue 15): kinbench/reference at most this per case, unless the
# anchor's kinbench benchmark sets its own as the user counter "goal" (issue 28: nothing
# generic names a case).
ANCHOR_GOAL = 1.10
TIME_UNITS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}
# What the report uses of micro.json (Google Benchmark's JSON): the name of every benchmark;
# of an anchor's, its times (anchor_time).
MICRO_SCHEMA = {"benchmarks": [{"name": "text?", "run_name": "text?", "run_type": "text?",
                                "aggregate_name": "text?", "error_occurred": "flag?",
                                "error_message": "text?"}]}


def anchor_time(b: dict, path: Path, where: str) -> float:
    """An anchor benchmark's real_time in seconds: a positive number in a known time_unit."""
    if b.get("error_occurred"):
        raise UnusableInput(f"{path}: {where}: the benchmark failed "
                            f"({shown(b.get('error_message', ''), 200)})")
    check_json(b.get("time_unit", "ns"), "text", path, where + ".time_unit")
    unit = b.get("time_unit", "ns")
    if unit not in TIME_UNITS:
        raise UnusableInput(f"{path}: {where}.time_unit: {shown(unit)} is not one of "
                            f"{', '.join(TIME_UNITS)}")
    if "real_time" not in b:
        raise UnusableInput(f"{path}: {where}: no real_time")
    check_json(b["real_time"], "positive", path, where + ".real_time")
    return float(b["real_time"]) * TIME_UNITS[unit]


def read_anchors(results_dir: str | Path) -> pd.DataFrame | None:
    """The anchor pairs of micro.json (Google Benchmark JSON): per case, the median time of
    `anchor/<case>/kinbench` and of `anchor/<case>/reference`, measured in one run of one
    binary (the median aggregate where there is one, else the one run); None without
    micro.json. Raises UnusableInput for a file that is not such JSON, an anchor without a
    positive time, or one measured twice."""
    path = Path(results_dir) / "micro.json"
    doc = read_json(path, MAX_MICRO_BYTES)
    if doc is NO_FILE:
        return None
    check_json(doc, MICRO_SCHEMA, path)
    medians: dict[tuple[str, str], float] = {}
    runs: dict[tuple[str, str], list[float]] = {}
    goals: dict[str, float] = {}
    for i, b in enumerate(doc.get("benchmarks", [])):
        name = b.get("run_name", b.get("name", ""))
        parts = (name or "").split("/")
        if len(parts) < 3 or parts[0] != "anchor":
            continue
        key, where = (parts[1], parts[2]), f"benchmarks[{i}] ({shown(name, 80)})"
        aggregate = b.get("run_type") == "aggregate" or "aggregate_name" in b
        if aggregate and b.get("aggregate_name", "median") != "median":
            continue  # a mean, stddev or cv: of a constant counter like goal, 0 for the last two
        if parts[2] == "kinbench" and "goal" in b:
            check_json(b["goal"], "positive", path, where + ".goal")
            goals[parts[1]] = float(b["goal"])
        if aggregate:
            if key in medians:
                raise UnusableInput(f"{path}: {where}: a second median of {'/'.join(parts[:3])}")
            medians[key] = anchor_time(b, path, where)
        else:
            runs.setdefault(key, []).append(anchor_time(b, path, where))
    for key, times in runs.items():
        if key not in medians:
            medians[key] = float(np.median(times))
    rows = []
    for (case, side), t in sorted(medians.items()):
        if side != "kinbench" or (case, "reference") not in medians:
            continue
        ref = medians[(case, "reference")]
        goal = goals.get(case, ANCHOR_GOAL)
        rows.append({"case": case, "kinbench_s": t, "reference_s": ref, "ratio": t / ref,
                     "goal": goal})
    return pd.DataFrame(rows, columns=["case", "kinbench_s", "reference_s", "ratio", "goal"])


# ------------------------------------------------------------------------------------------
# Problem analysis plug-ins: a problem is its folder, and what the analysis knows of it is
# that folder's analysis.py.

REPO_ROOT = Path(__file__).resolve().parent.parent
PLUGIN_FILE = "analysis.py"
PLUGIN_PATH_ENV = "KINBENCH_ANALYSIS_PATH"
# What a problem without a plug-in is measured by: the verdict's gap, which every row has.
DEFAULT_MAIN_METRICS = ["objective_gap"]

# A problem's own figure: (file stem, function(rows, path) -> bool: drawn?, caption).
Figure = tuple[str, Callable[[pd.DataFrame, Path], bool], str]


class PluginError(Exception):
    """A problems/<id>/analysis.py that does not declare what the analysis needs, or whose
    code raised."""


def plugin_fault(e: BaseException) -> str:
    """An exception a plug-in's code raised, in a few words: its type and first line."""
    text = str(e).splitlines()[0] if str(e) else ""
    return type(e).__name__ + (f": {shown(text, 200)}" if text else "")


def noise_regimes(g: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """The default split of a problem's rows for the recommendation: where it has generated
    rows both without and with noise, exact and noisy data are separate questions; otherwise
    all its rows are one."""
    noise = g["noise_value"]
    exact, noisy = g[noise == 0], g[noise > 0]
    if len(exact) and len(noisy):
        return [("exact data (noise 0)", exact), ("noisy data", noisy)]
    return [("all instances", g)]


@dataclasses.dataclass(frozen=True)
class Plugin:
    """What a problem's analysis.py declares (module names in capitals), with the defaults
    filled in: MAIN_METRICS (objective_gap first, then the problem's own checks of an answer,
    smaller is better), TRUTH_METRICS (estimation accuracy against the generator's truth;
    default none), FIGURES (its own figures; default none) and regimes (how its rows split
    for the recommendation; default noise_regimes)."""

    problem: str
    path: Path
    main_metrics: list[str]
    truth_metrics: list[str]
    figures: list[Figure]
    regimes: Callable[[pd.DataFrame], list[tuple[str, pd.DataFrame]]]
    module: object = dataclasses.field(repr=False, compare=False)


def plugin_dirs() -> list[Path]:
    """Where plug-ins are looked for, in this order (the first <id>/analysis.py found wins):
    the repository's problems/, then the directories of $KINBENCH_ANALYSIS_PATH (separated
    by os.pathsep), for problems registered outside the repository."""
    extra = os.environ.get(PLUGIN_PATH_ENV, "")
    return [REPO_ROOT / "problems"] + [Path(d) for d in extra.split(os.pathsep) if d]


def plugin_candidates(problem: str) -> list[Path]:
    """The files plugin(problem) looks for; none for an id that is not a plain folder name
    (a CSV's problem column never reaches outside the search directories)."""
    if not PROBLEM_ID.fullmatch(problem):
        return []
    return [d / problem / PLUGIN_FILE for d in plugin_dirs()]


def display_path(path: Path) -> str:
    """A path as the report prints it: relative to the repository when inside it."""
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def plugin(problem: str) -> Plugin | None:
    """The analysis plug-in of a problem id, loaded once per file; None when no search
    directory has <id>/analysis.py. Raises PluginError for one that declares too little."""
    return _load_plugin(problem, tuple(plugin_candidates(problem)))


@functools.lru_cache(maxsize=None)
def _load_plugin(problem: str, candidates: tuple[Path, ...]) -> Plugin | None:
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        return None
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:  # plug-ins import kbanalysis and kbplot
        sys.path.insert(0, here)
    name = "kinbench_analysis_plugin_" + re.sub(r"\W", "_", str(path))
    def fail(what: str):
        raise PluginError(f"{display_path(path)}: {what}")

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as e:  # the plug-in's own code: one line, not a traceback
        del sys.modules[name]
        fail(f"loading it raised {plugin_fault(e)}")

    main = getattr(module, "MAIN_METRICS", None)
    if (not isinstance(main, (list, tuple)) or not main or main[0] != "objective_gap"
            or not all(isinstance(m, str) for m in main)):
        fail("MAIN_METRICS must be a list of metric names, objective_gap first")
    truth = getattr(module, "TRUTH_METRICS", [])
    if not isinstance(truth, (list, tuple)) or not all(isinstance(m, str) for m in truth):
        fail("TRUTH_METRICS must be a list of metric names")
    figures = getattr(module, "FIGURES", [])
    if not isinstance(figures, (list, tuple)) or not all(
            isinstance(f, tuple) and len(f) == 3 and isinstance(f[0], str) and callable(f[1])
            and isinstance(f[2], str) for f in figures):
        fail("FIGURES must be a list of (file stem, function(rows, path) -> bool, caption)")
    for stem, _, _ in figures:
        if not FILE_STEM.fullmatch(stem):
            fail(f"FIGURES: the file stem {shown(stem)} is not a plain file name (letters, "
                 f"digits, _ and -)")
    regimes = getattr(module, "regimes", noise_regimes)
    if not callable(regimes):
        fail("regimes must be a function(rows) -> [(label, rows), ...]")
    return Plugin(problem, path, list(main), list(truth), list(figures), regimes, module)


def main_metrics(problem: str) -> list[str]:
    """The problem's quality metrics, objective_gap first (just it without a plug-in)."""
    p = plugin(problem)
    return p.main_metrics if p else list(DEFAULT_MAIN_METRICS)


def truth_metrics(problem: str) -> list[str]:
    """The problem's metrics against the generator's truth (none without a plug-in)."""
    p = plugin(problem)
    return p.truth_metrics if p else []


def regimes(problem: str, g: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """The problem's rows split as its plug-in says (noise_regimes by default). Raises
    PluginError where the plug-in's regimes raises or returns something else."""
    p = plugin(problem)
    if p is None:
        return noise_regimes(g)
    try:
        out = p.regimes(g)
    except Exception as e:
        raise PluginError(f"{display_path(p.path)}: regimes raised {plugin_fault(e)}") from e
    if not isinstance(out, (list, tuple)) or not all(
            isinstance(r, tuple) and len(r) == 2 and isinstance(r[0], str)
            and isinstance(r[1], pd.DataFrame) for r in out):
        raise PluginError(f"{display_path(p.path)}: regimes must return [(label, rows), ...]")
    return list(out)


# ------------------------------------------------------------------------------------------
# Traces (issue 29): traces.csv beside results.csv, one line per recorded point of a row's
# traced replay (docs/csv-schema.md). What the trace figures are drawn from: the fixed-target
# hitting times (COCO's ECDF), the best-so-far gap on a grid (benchopt's convergence curves),
# Moré–Wild data profiles; and the bootstrap intervals of the report's tables.

TRACE_KEY = ["suite"] + ROW_KEY
TRACE_COLUMNS = TRACE_KEY + ["point", "iteration", "evaluations", "jacobian_evaluations",
                             "parameters", "time_s", "objective", "objective_gap", "feasible",
                             "gradient_norm", "step_norm", "final", "x_matches_row"]
# Counts (integers ≥ 0 below 2^53); point, parameters and final are never empty, the backend's
# counts may be (a library that does not count them).
TRACE_COUNT_COLUMNS = ["point", "iteration", "evaluations", "jacobian_evaluations", "parameters"]
TRACE_NONNEGATIVE_COLUMNS = ["time_s", "objective", "gradient_norm", "step_norm"]
TRACE_FLAG_COLUMNS = ["feasible", "final", "x_matches_row"]
TRACE_NONEMPTY_COLUMNS = ["point", "parameters", "time_s", "final"]
# traces.csv is read within this many times the results.csv bound (--max-input-mb): a trace
# holds at most a few hundred points a row (thinned after 200), most far fewer.
TRACE_BYTES_FACTOR = 4
# The floor of the best-so-far gap the convergence curves draw (a log axis): a gap of 0 or
# below (an iterate at or under the reference) is drawn at it.
GAP_FLOOR = 1e-16
# The second tolerance of the data profiles, besides each row's target_gap.
DATA_PROFILE_TOLERANCE = 1e-3
# The percentile bootstrap of the report's tables: resamples over rows, fixed seed, level.
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 29
BOOTSTRAP_LEVEL = 0.95


def read_traces(path: str | Path, max_bytes: int = MAX_RESULTS_BYTES * TRACE_BYTES_FACTOR,
                optional: bool = False) -> pd.DataFrame | None:
    """traces.csv (docs/csv-schema.md): the row key as text (as results.csv's), the rest as
    numbers (an empty field is NaN); None when `optional` and there is no such file. Raises
    UnusableInput, naming the line and the column, for what is not such a file: a column
    missing, a key text results.csv would refuse, a count or flag that is not one, a time or
    objective that is negative or not a finite number, an objective_gap without an objective
    or a feasible flag where there is no objective; per row of the key: points not 0, 1, 2, …
    in file order, a time that goes back, `parameters` not the same on every point, `final`
    not exactly on the last point, x_matches_row other than on the final point."""
    table = read_csv_table(path, max_bytes, optional)
    if table is None:
        return None
    header, rows, lines = table
    missing = [c for c in TRACE_COLUMNS if c not in header]
    if missing:
        raise UnusableInput(f"{path}: not a kinbench traces CSV (no column {missing[0]!r})")
    raw = pd.DataFrame(rows, columns=header, dtype=object)
    if not rows:
        raw = raw.astype(str)
    # Columns are checked and converted one by one in a dict (setting them one by one in a
    # DataFrame of text copies it each time), the DataFrame built once at the end.
    frame = {c: raw[c] for c in header}
    line_of = np.asarray(lines, dtype=np.int64)

    def fail(mask, column: str, fault: str):
        at = int(np.argmax(np.asarray(mask)))
        raise UnusableInput(f"{path}: line {line_of[at]}: column {column!r} holds "
                            f"{shown(raw[column].iloc[at])}, {fault}")

    for c in TRACE_KEY:
        if c in ESCAPED_TEXT_COLUMNS:
            frame[c] = frame[c].map(unescape_text)
    for c in NONEMPTY_COLUMNS:
        if c in TRACE_KEY and (frame[c] == "").any():
            fail(frame[c] == "", c, "an empty field")
    for c in [c for c in NAME_COLUMNS if c in TRACE_KEY]:
        control = frame[c].str.contains(CONTROL, regex=True)
        if control.any():
            fail(control, c, "a name with a control character")
    bad = ~frame["problem"].str.fullmatch(PROBLEM_ID.pattern)
    if bad.any():
        fail(bad, "problem", "not a problem id (a folder name: letters, digits, _ and -)")
    noise, bad = _numbers(frame["noise"])
    if (bad | (noise < 0)).any():
        fail(bad | (noise < 0), "noise", "not a number ≥ 0")
    bad = ~(frame["seed"] == "") & ~frame["seed"].str.fullmatch(INTEGER)
    if bad.any():
        fail(bad, "seed", "not an integer")
    bad = ~frame["trial"].str.fullmatch(r"\d{1,15}")
    if bad.any():
        fail(bad, "trial", "not an integer ≥ 0")
    for c in [c for c in header if c not in TRACE_KEY]:
        numbers, bad = _numbers(frame[c])
        if bad.any() and c not in TRACE_COLUMNS:
            continue  # a column a newer kinbench writes: kept as text
        if bad.any():
            fail(bad, c, "not a finite number")
        if c in TRACE_NONEMPTY_COLUMNS and numbers.isna().any():
            fail(numbers.isna(), c, "an empty field")
        if c in TRACE_COUNT_COLUMNS:
            wrong = numbers.notna() & ((numbers < 0) | (numbers % 1 != 0) | (numbers > 2 ** 53))
            if wrong.any():
                fail(wrong, c, "not an integer ≥ 0 below 2^53")
        if c in TRACE_NONNEGATIVE_COLUMNS and (numbers < 0).any():
            fail(numbers < 0, c, "a negative number")
        if c in TRACE_FLAG_COLUMNS and (numbers.notna() & ~numbers.isin([0, 1])).any():
            fail(numbers.notna() & ~numbers.isin([0, 1]), c, "not 0 or 1")
        frame[c] = numbers
    frame["trial"] = pd.to_numeric(frame["trial"])
    frame = pd.DataFrame(frame)
    no_answer = frame["objective"].isna()
    if (no_answer & frame["objective_gap"].notna()).any():
        fail(no_answer & frame["objective_gap"].notna(), "objective_gap",
             "a gap where the objective is empty")
    if (no_answer != frame["feasible"].isna()).any():
        fail(no_answer != frame["feasible"].isna(), "feasible",
             "a flag where the objective is empty" if (no_answer & frame["feasible"].notna()).any()
             else "an empty field where there is an objective")
    # Per row of the key: its points in file order.
    key = frame.groupby(TRACE_KEY, sort=False).ngroup().to_numpy()
    position = frame.groupby(key, sort=False).cumcount().to_numpy()
    if (frame["point"].to_numpy() != position).any():
        fail(frame["point"].to_numpy() != position, "point",
             "not the next point of its row (0, 1, 2, … in file order, per row key)")
    # A row's lines need not be consecutive: its last point is its largest position.
    count = np.bincount(key, minlength=key.max() + 1 if len(key) else 0)
    last = position == count[key] - 1
    t = frame["time_s"].to_numpy()
    order = np.lexsort((position, key))
    back = np.zeros(len(frame), bool)
    same = key[order][1:] == key[order][:-1]
    back[order[1:]] = same & (t[order][1:] < t[order][:-1])
    if back.any():
        fail(back, "time_s", "less than the previous point's time of its row")
    first_n = frame.groupby(key)["parameters"].transform("first").to_numpy()
    if (frame["parameters"].to_numpy() != first_n).any():
        fail(frame["parameters"].to_numpy() != first_n, "parameters",
             "not the row's number of parameters on its first point")
    final = frame["final"].to_numpy() == 1
    if (final != last).any():
        fail(final != last, "final", "1 on a point that is not its row's last" if
             (final & ~last).any() else "0 on its row's last point (a trace ends at its answer)")
    matches = frame["x_matches_row"].notna().to_numpy()
    if (matches != final).any():
        fail(matches != final, "x_matches_row", "a flag on a point that is not final" if
             (matches & ~final).any() else "an empty field on the final point")
    frame["line"] = line_of
    return frame


def _first_reached(times, gaps, feasible, target: float) -> int:
    """The index of the first point (in recording order) that is feasible with a gap of at
    most `target`, −1 when none is."""
    hit = np.flatnonzero((feasible == 1) & (gaps <= target))
    return int(hit[0]) if len(hit) else -1


def hitting_times(traces: pd.DataFrame, targets=None) -> pd.DataFrame:
    """The fixed-target runtimes of every traced row: per (row, target), targets 1e-1 … 1e-8 by
    default, the time_s and the evaluations at the first point with feasible = 1 and
    objective_gap ≤ target (docs/benchmarking.md, "Trace figures"); inf when no point of the
    trace reaches it (an empty evaluations count at that point is inf too). Columns: the row
    key (ROW_KEY), `parameters`, `target`, `time_s`, `evaluations`."""
    targets = TARGETS if targets is None else list(targets)
    out = []
    for key, g in traces.sort_values("point").groupby(ROW_KEY, sort=False):
        times = g["time_s"].to_numpy(float)
        evals = g["evaluations"].to_numpy(float)
        gaps = g["objective_gap"].to_numpy(float)
        feasible = g["feasible"].to_numpy(float)
        n = float(g["parameters"].iloc[0])
        for target in targets:
            at = _first_reached(times, gaps, feasible, target)
            e = evals[at] if at >= 0 else math.inf
            out.append(dict(zip(ROW_KEY, key), parameters=n, target=float(target),
                            time_s=times[at] if at >= 0 else math.inf,
                            evaluations=e if np.isfinite(e) else math.inf))
    return pd.DataFrame(out, columns=ROW_KEY + ["parameters", "target", "time_s", "evaluations"])


def _key_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """The row key of a results frame as traces.csv writes it: text, trial as a number."""
    key = frame[ROW_KEY].copy()
    key["trial"] = pd.to_numeric(key["trial"])
    return key


def rows_hitting(frame: pd.DataFrame, hits: pd.DataFrame, targets=None) -> pd.DataFrame:
    """hitting_times joined onto the results rows `frame`: one line per (row, target), a row
    without a trace (no answer: skipped, error, crash, timeout) never reaching any (inf), with
    the row's `config` and `case`."""
    targets = TARGETS if targets is None else list(targets)
    rows = _key_frame(frame).assign(config=frame["config"].to_numpy(),
                                    case=frame["case"].to_numpy())
    grid = rows.merge(pd.DataFrame({"target": [float(t) for t in targets]}), how="cross")
    out = grid.merge(hits, on=ROW_KEY + ["target"], how="left")
    return out.fillna({"time_s": math.inf, "evaluations": math.inf})


def traced_ecdf(pairs: pd.DataFrame, budgets, by: str = "time_s") -> dict:
    """COCO's fixed-target ECDF from rows_hitting: per configuration, the fraction of its
    (row, target) pairs reached within each budget of `by` (time_s or evaluations)."""
    budgets = np.asarray(budgets, dtype=float)
    out = {}
    for config, g in pairs.groupby("config", sort=False):
        values = np.sort(g[by].to_numpy(float))
        out[config] = np.searchsorted(values, budgets, side="right") / len(values)
    return out


def best_so_far(g: pd.DataFrame, grid, by: str = "time_s", floor: float = GAP_FLOOR
                ) -> np.ndarray:
    """One row's trace on a grid of `by` (time_s or evaluations): at each grid value x, the
    least objective_gap of its feasible points with `by` ≤ x, clipped below at `floor`; inf
    before its first feasible point; its final value after the trace ended."""
    g = g.sort_values("point")
    x = g[by].to_numpy(float)
    gap = np.where(g["feasible"].to_numpy(float) == 1, g["objective_gap"].to_numpy(float),
                   math.inf)
    gap = np.where(np.isnan(gap), math.inf, np.maximum(gap, floor))
    best = np.minimum.accumulate(gap) if len(gap) else gap
    # the points sorted by x (time and counts are non-decreasing in point order already)
    at = np.searchsorted(np.where(np.isnan(x), math.inf, x), np.asarray(grid, float),
                         side="right") - 1
    return np.where(at >= 0, best[np.maximum(at, 0)] if len(best) else math.inf, math.inf)


def quantiles_with_inf(values: np.ndarray, qs) -> np.ndarray:
    """np.quantile's default (linear interpolation between the order statistics around
    (n − 1)·q) along axis 0, where inf is larger than every number: a quantile that
    interpolates towards an inf is inf."""
    v = np.sort(np.asarray(values, dtype=float), axis=0)
    out = []
    for q in np.atleast_1d(qs):
        h = (v.shape[0] - 1) * float(q)
        lo, hi = int(math.floor(h)), int(math.ceil(h))
        a, b, frac = v[lo], v[hi], h - lo
        with np.errstate(invalid="ignore"):
            value = np.where(np.isinf(b), np.where(frac > 0, math.inf, a), a + frac * (b - a))
        out.append(value)
    return np.array(out)


def convergence(traces: pd.DataFrame, grid, by: str = "time_s",
                floor: float = GAP_FLOOR) -> pd.DataFrame:
    """Per configuration (column `config` of traces), over its traced rows, the first
    quartile, median and third quartile of best_so_far at each grid value: columns config,
    x, q1, median, q3, rows."""
    grid = np.asarray(grid, dtype=float)
    out = []
    for config, g in traces.groupby("config", sort=False):
        curves = np.array([best_so_far(r, grid, by, floor)
                           for _, r in g.groupby(ROW_KEY, sort=False)])
        q1, med, q3 = quantiles_with_inf(curves, [0.25, 0.5, 0.75])
        out.append(pd.DataFrame({"config": config, "x": grid, "q1": q1, "median": med, "q3": q3,
                                 "rows": len(curves)}))
    return (pd.concat(out, ignore_index=True) if out else
            pd.DataFrame(columns=["config", "x", "q1", "median", "q3", "rows"]))


def data_profile(frame: pd.DataFrame, traces: pd.DataFrame, alphas, tolerance=None,
                 target: float = DEFAULT_TARGET_GAP) -> dict:
    """Moré–Wild data profiles on evaluations: per configuration of the results rows `frame`,
    d(α) = the share of its rows whose trace reaches the tolerance (a feasible point with
    objective_gap ≤ τ) within α·(n_p + 1) evaluations, n_p the row's `parameters`. τ is
    `tolerance`, or each row's own target_gap (row_target) when it is None. A row without a
    trace never does."""
    alphas = np.asarray(alphas, dtype=float)
    rows = _key_frame(frame).assign(config=frame["config"].to_numpy())
    taus = (np.full(len(frame), float(tolerance)) if tolerance is not None else
            np.broadcast_to(np.asarray(row_target(frame, target), dtype=float), (len(frame),)))
    rows["tau"] = taus
    by_key = {k: g for k, g in traces.sort_values("point").groupby(ROW_KEY, sort=False)}
    need = []
    for r in rows.itertuples(index=False):
        g = by_key.get(tuple(getattr(r, c) for c in ROW_KEY))
        if g is None:
            need.append(math.inf)
            continue
        at = _first_reached(g["time_s"].to_numpy(float), g["objective_gap"].to_numpy(float),
                            g["feasible"].to_numpy(float), r.tau)
        e = g["evaluations"].to_numpy(float)[at] if at >= 0 else math.inf
        need.append(e / (float(g["parameters"].iloc[0]) + 1) if np.isfinite(e) else math.inf)
    rows["alpha"] = need
    out = {}
    for config, g in rows.groupby("config", sort=False):
        a = np.sort(g["alpha"].to_numpy(float))
        out[config] = np.searchsorted(a, alphas, side="right") / len(a)
    return out


def bootstrap_ci(values, statistic: Callable = np.mean, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED, level: float = BOOTSTRAP_LEVEL
                 ) -> tuple[float, float]:
    """The percentile bootstrap interval of statistic(values): `resamples` resamples of the
    values with replacement (a generator seeded with `seed`, so the interval is the same on
    every run), the (1 − level)/2 and (1 + level)/2 quantiles of the statistic over them.
    (nan, nan) without values. `statistic` takes an array and `axis`."""
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    stats = np.empty(resamples)
    chunk = max(1, (1 << 22) // v.size)  # at most ~4 M values at a time
    for start in range(0, resamples, chunk):
        n = min(chunk, resamples - start)
        stats[start:start + n] = statistic(v[rng.integers(0, v.size, (n, v.size))], axis=1)
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def repeat_samples(frame: pd.DataFrame) -> list[np.ndarray] | None:
    """Each row's timed solve times from results.csv's solve_times_s (`;`-separated, in the
    order they ran; a single repeat reads as a number), None without the column. A row whose
    field is empty or not such a list (read_csv checks the column) has its median,
    solve_time_s, as its one sample; a row without either none."""
    if "solve_times_s" not in frame:
        return None
    out = []
    for text, median in zip(frame["solve_times_s"], frame["solve_time_s"]):
        try:
            values = np.array([float(x) for x in str(text).split(";")], dtype=float)
        except ValueError:
            values = np.array([])
        if not len(values) or not np.isfinite(values).all():
            values = np.array([median], dtype=float) if pd.notna(median) else np.array([])
        out.append(values)
    return out


def bootstrap_median_time(samples: list[np.ndarray], resamples: int = BOOTSTRAP_RESAMPLES,
                          seed: int = BOOTSTRAP_SEED, level: float = BOOTSTRAP_LEVEL
                          ) -> tuple[float, float]:
    """The percentile bootstrap interval of the median over rows of each row's median time,
    resampling in two stages: the rows with replacement, then within each drawn row its timed
    repeats with replacement (as many as it has), the row's time in that resample being their
    median. A row with one sample (a failure charged the time limit) is that value."""
    samples = [np.asarray(x, dtype=float) for x in samples if len(x)]
    if not samples:
        return math.nan, math.nan
    n, width = len(samples), max(len(x) for x in samples)
    table = np.full((n, width), np.nan)
    for i, x in enumerate(samples):
        # one value (a failure charged the limit): every draw of it is it, across the width
        if len(x) > 1:
            table[i, :len(x)] = x
        else:
            table[i, :] = x[0]
    counts = np.array([len(x) if len(x) > 1 else width for x in samples])
    rng = np.random.default_rng(seed)
    stats = np.empty(resamples)
    chunk = max(1, (1 << 21) // (n * width))
    for start in range(0, resamples, chunk):
        b = min(chunk, resamples - start)
        rows = rng.integers(0, n, (b, n))
        r = counts[rows][..., None]
        cols = np.floor(rng.random((b, n, width)) * r).astype(np.int64)
        drawn = table[rows[..., None], cols]
        drawn = np.where(np.arange(width) < r, drawn, np.nan)
        per_row = (np.median(drawn, axis=2) if (counts == width).all() else
                   np.nanmedian(drawn, axis=2))
        stats[start:start + b] = np.median(per_row, axis=1)
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def summary_intervals(frame: pd.DataFrame, time_limit_s: float,
                      resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
                      ) -> pd.DataFrame:
    """Per configuration, the 95 % percentile bootstrap intervals of summary_table's success
    (share of ok rows; bootstrap_ci over its rows) and median_time_s (median of the charged
    times, failures charged the time limit: bootstrap_ci over its rows, or, where results.csv
    has solve_times_s, bootstrap_median_time over its rows and each ok row's repeats): columns
    config, success_lo, success_hi, median_time_lo, median_time_hi."""
    out = []
    for config, g in frame.groupby("config", sort=False):
        s = bootstrap_ci(g["ok"].astype(float), np.mean, resamples, seed)
        charged = charged_times(g, time_limit_s)
        repeats = repeat_samples(g)
        if repeats is None:
            t = bootstrap_ci(charged, np.median, resamples, seed)
        else:
            t = bootstrap_median_time(
                [x if ok and len(x) else np.array([c])
                 for x, ok, c in zip(repeats, g["ok"], charged)], resamples, seed)
        out.append({"config": config, "success_lo": s[0], "success_hi": s[1],
                    "median_time_lo": t[0], "median_time_hi": t[1]})
    return pd.DataFrame(out, columns=["config", "success_lo", "success_hi", "median_time_lo",
                                      "median_time_hi"])
