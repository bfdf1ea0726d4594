# docs/adding-a-problem.md's worked example, built from the doc itself (included by
# tests/CMakeLists.txt). At configure time every fenced block whose opening line is
#   ```cpp file=<path>     (also ```cmake file=<path>, ```python file=<path>)
# is written to ${CMAKE_CURRENT_BINARY_DIR}/docs_example/<path>; the C++ files are compiled into
# adding_a_problem_test only (the problem never joins kinbench's registry at build time: the test
# registers it). An edit of the doc re-runs this at the next build. A doc that loses its code, or
# whose CMakeLists.txt block names a source no block gives, fails the configure.
set(_doc ${PROJECT_SOURCE_DIR}/docs/adding-a-problem.md)
set(_out ${CMAKE_CURRENT_BINARY_DIR}/docs_example)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_doc})

# Parsed with string(FIND)/string(SUBSTRING) on the whole text, never as a CMake list: C++ is
# full of semicolons and brackets.
file(READ ${_doc} _rest)
set(_fence "\n```")
set(_files "")
set(_sources "")
set(_cmake_block "")
while(TRUE)
  string(FIND "${_rest}" "${_fence}" _at)
  if(_at EQUAL -1)
    break()
  endif()
  math(EXPR _at "${_at} + 4")
  string(SUBSTRING "${_rest}" ${_at} -1 _rest)
  string(FIND "${_rest}" "\n" _eol)
  if(_eol EQUAL -1)
    break()
  endif()
  string(SUBSTRING "${_rest}" 0 ${_eol} _info)  # e.g. "cpp file=problems/sphere_fit/model.h"
  math(EXPR _eol "${_eol} + 1")
  string(SUBSTRING "${_rest}" ${_eol} -1 _rest)
  string(FIND "${_rest}" "${_fence}" _end)  # the closing fence: the next line starting ```
  if(_end EQUAL -1)
    message(FATAL_ERROR "${_doc}: a fenced block (```${_info}) is never closed")
  endif()
  math(EXPR _code_length "${_end} + 1")
  string(SUBSTRING "${_rest}" 0 ${_code_length} _code)
  math(EXPR _end "${_end} + 4")
  string(SUBSTRING "${_rest}" ${_end} -1 _rest)  # past the closing ```
  if(NOT _info MATCHES "^(cpp|cmake|python) file=([A-Za-z0-9_./-]+)[ \t]*$")
    continue()  # a block that is not one of the example's files
  endif()
  set(_lang ${CMAKE_MATCH_1})
  set(_path ${CMAKE_MATCH_2})
  if(_path MATCHES "(^/|\\.\\.)")
    message(FATAL_ERROR "${_doc}: block file=${_path}: not a relative path in the tree")
  endif()
  # Blocks of one file are joined in their order: a file may be shown in parts.
  list(FIND _files ${_path} _k)
  if(_k EQUAL -1)
    list(LENGTH _files _k)
    list(APPEND _files ${_path})
    set(_lang_${_k} ${_lang})
    set(_code_${_k} "")
  endif()
  string(APPEND _code_${_k} "${_code}")
endwhile()

set(_k 0)
foreach(_path IN LISTS _files)
  # Written only when changed, so that a reconfigure rebuilds nothing it need not.
  file(WRITE ${_out}/${_path}.new "${_code_${_k}}")
  file(COPY_FILE ${_out}/${_path}.new ${_out}/${_path} ONLY_IF_DIFFERENT)
  file(REMOVE ${_out}/${_path}.new)
  if(_lang_${_k} STREQUAL "cpp" AND _path MATCHES "\\.cc$")
    list(APPEND _sources ${_out}/${_path})
  elseif(_lang_${_k} STREQUAL "cmake" AND _path MATCHES "CMakeLists\\.txt$")
    set(_cmake_block "${_code_${_k}}")
  endif()
  math(EXPR _k "${_k} + 1")
endforeach()

if(NOT _sources)
  message(FATAL_ERROR "${_doc}: no ```cpp file=<path>.cc block: the worked example lost its code")
endif()
# A file that a block no longer gives is not kept (and so not compiled).
file(GLOB_RECURSE _old RELATIVE ${_out} ${_out}/*)
foreach(_f IN LISTS _old)
  if(NOT _f IN_LIST _files)
    file(REMOVE ${_out}/${_f})
  endif()
endforeach()
# The doc's CMakeLists.txt block must name exactly the .cc files its blocks give.
if(NOT _cmake_block MATCHES "kinbench_problem\\(([A-Za-z0-9_]+)[ \t\n]+SOURCES([^)]*)\\)")
  message(FATAL_ERROR "${_doc}: no ```cmake file=problems/<id>/CMakeLists.txt block calling "
                      "kinbench_problem(<id> SOURCES ...)")
endif()
set(_id ${CMAKE_MATCH_1})
string(REGEX REPLACE "[ \t\n]MICRO([ \t\n].*)?$" "" _named "${CMAKE_MATCH_2}")  # SOURCES only
string(STRIP "${_named}" _named)
string(REGEX REPLACE "[ \t\n]+" ";" _named "${_named}")
set(_given "")
foreach(_s IN LISTS _sources)
  file(RELATIVE_PATH _s ${_out}/problems/${_id} ${_s})
  list(APPEND _given ${_s})
endforeach()
list(SORT _named)
list(SORT _given)
if(NOT _named STREQUAL _given)
  message(FATAL_ERROR "${_doc}: its CMakeLists.txt block names SOURCES '${_named}', its "
                      "```cpp blocks give '${_given}' under problems/${_id}/")
endif()

add_executable(adding_a_problem_test adding_a_problem_test.cc ${_sources})
# "problems/<id>/model.h" is the extracted copy (the source tree has no such folder).
target_include_directories(adding_a_problem_test BEFORE PRIVATE ${_out})
target_compile_options(adding_a_problem_test PRIVATE ${KINBENCH_WARNINGS})
target_link_libraries(adding_a_problem_test PRIVATE kinbench GTest::gtest_main)
gtest_discover_tests(adding_a_problem_test DISCOVERY_TIMEOUT 60)

# The analysis plug-in block, loaded by analysis/kbanalysis.py as report.py loads it (found by its
# id through $KINBENCH_ANALYSIS_PATH), its figures drawn from a small results CSV of that
# problem. Debian's python3, as scripts/test; skipped (77) without python3-pandas.
if(EXISTS ${_out}/problems/${_id}/analysis.py)
  set(_check ${CMAKE_CURRENT_BINARY_DIR}/docs_example_plugin.py)
  file(WRITE ${_check} [=[
import sys
from pathlib import Path
try:
    import pandas as pd
    import matplotlib  # noqa: F401
except ImportError as e:
    print(f"skipped: {e}")
    sys.exit(77)
analysis, problem, out = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
sys.path.insert(0, str(analysis))
import kbanalysis  # noqa: E402

plugin = kbanalysis.plugin(problem)  # raises PluginError when the contract is broken
assert plugin is not None, f"no plug-in: looked for {kbanalysis.plugin_candidates(problem)}"
print(f"{plugin.path}: MAIN_METRICS {plugin.main_metrics}, TRUTH_METRICS "
      f"{plugin.truth_metrics}, FIGURES {[f[0] for f in plugin.figures]}")
# Rows as `kinbench run` writes them: a closed form and a backend, exact and noisy data.
metrics = sorted(set(plugin.main_metrics + plugin.truth_metrics))
rows = []
for noise in (0.0, 0.01, 0.1):
    for solver, formulation, status in (("algebraic", "closed_form", "inaccurate"),
                                        ("ceres", "formulation", "ok")):
        row = dict(suite="s", problem=problem, instance=f"n20_noise{noise}", formulation=formulation,
                   solver=solver, solver_options="", trial=0, seed=1, noise=noise,
                   init="none" if formulation == "closed_form" else "default", status=status,
                   reason="", iterations=3, evaluations=4, setup_time_s=0, solve_time_s=1e-5,
                   solve_time_min_s=1e-5, repeats=1, objective=1 + noise,
                   reference_objective=1 + noise, param_noise=noise)
        for m in metrics:
            row["metric_" + m] = (0.0 if noise == 0 else noise) * (2 if solver == "ceres" else 3)
        rows.append(row)
out.mkdir(parents=True, exist_ok=True)
pd.DataFrame(rows).to_csv(out / "results.csv", index=False)
g = kbanalysis.read_csv(out / "results.csv")
assert [label for label, _ in plugin.regimes(g)], "regimes(rows) gave no split"
for stem, draw, caption in plugin.figures:
    assert stem.startswith(problem + "_"), f"figure stem {stem!r} does not start with the id"
    path = out / f"{stem}.png"
    path.unlink(missing_ok=True)
    assert draw(g, path) and path.stat().st_size > 0, f"{stem} ({caption}) drew nothing"
    assert draw(g.iloc[0:0], out / "empty.png") is False, f"{stem} drew a figure of no rows"
print("ok")
]=])
  add_test(NAME AddingAProblem.AnalysisPluginLoadsAndDraws
           COMMAND /usr/bin/python3 ${_check} ${PROJECT_SOURCE_DIR}/analysis ${_id}
                   ${CMAKE_CURRENT_BINARY_DIR}/docs_example_figures)
  set_tests_properties(AddingAProblem.AnalysisPluginLoadsAndDraws PROPERTIES
    SKIP_RETURN_CODE 77
    ENVIRONMENT "KINBENCH_ANALYSIS_PATH=${_out}/problems;PYTHONDONTWRITEBYTECODE=1")
endif()
