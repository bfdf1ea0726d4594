#include "bench/row.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "bench/csv.h"
#include "bench/memory.h"
#include "bench/solve.h"

namespace kinbench {
RowTiming row_settings(const Job& job) { return {{}, job.settings}; }

std::string failure_row(const Job& job, size_t k, const std::string& suite, Status status,
                        const std::string& reason, const CsvColumns& columns,
                        const std::string& raw_status) {
  const RowId& id = job.rows[k];
  Outcome o;
  // The instance's reference stays in the row: analysis counts it as a target not reached.
  // Only a known one: the parent never computes a reference (a worker that timed out while
  // computing it must not hang the harness now).
  if (k < job.instances.size() && job.instances[k]->known_reference() != nullptr) {
    o.reference =
        std::shared_ptr<const Reference>(job.instances[k], job.instances[k]->known_reference());
  }
  o.solver = job.solver;
  o.formulation = job.formulation;
  o.result.status = status;
  o.result.reason = reason;
  o.result.raw_status = raw_status;
  o.result.solve_time_s = NAN;
  o.result.setup_time_s = NAN;
  return csv_row(suite, id, row_settings(job), o, job.params, columns);
}

void mark_out_of_memory(Outcome& o, std::uint64_t failed) {
  if (failed == 0) return;
  SolveResult& r = o.result;
  const std::string claim =
      std::string(to_string(r.status)) + (r.reason.empty() ? "" : ": " + r.reason);
  if (r.raw_status.empty()) r.raw_status = to_string(r.status);
  r.status = Status::kError;
  r.reason = out_of_memory_text(failed) + "; the solver then reported " + claim;
}

std::vector<std::string> execute_job(const Job& job, const std::string& suite_name,
                                     const CsvColumns& columns,
                                     const std::function<void(const std::string&)>& emit,
                                     const TraceSink& trace) {
  std::vector<std::string> rows;
  const bool direct = job.formulation == kClosedForm;
  // Under init `previous`, the x the solver found for the step before (in the job's
  // guess_formulation), or empty when that step gave no answer.
  std::vector<double> previous;
  for (size_t k = 0; k < job.instances.size(); ++k) {
    const Instance& instance = *job.instances[k];
    const RowId& id = job.rows[k];
    SolveOptions options = options_for(job.settings);
    options.backend_options = job.backend_options;
    options.solution_details = false;  // the CSV has no solution
    Outcome o;
    bool have_outcome = false;
    RowTiming timing = row_settings(job);
    Status failure = Status::kError;  // without an outcome: its status and reason
    std::string why, raw;
    std::vector<TraceRow> points;
    bool out_of_memory = false;
    begin_allocation_step();
    try {
      if (job.init == "previous") {
        // The first step (and one after a step without an answer) starts where the problem
        // says a start near the truth is; each later one from the step before.
        options.initial_guess =
            previous.empty()
                ? instance.initial_guess(job.guess_formulation, job.problem->near_truth_init)
                : previous;
      } else if (job.init != "none" && job.init != "default") {
        options.initial_guess = instance.initial_guess(job.guess_formulation, job.init);
      }
      const std::string formulation = direct ? "" : job.formulation;
      std::vector<double> times;
      o = solve_timed(instance, job.backend, formulation, options, job.settings.repeats, &times,
                      trace ? &points : nullptr);
      if (!times.empty()) {
        timing.samples = times;
        std::sort(times.begin(), times.end());
        o.result.solve_time_s = quantile(times, 0.5);
      }
      // The key columns are the row's id; the Outcome (Instance::solve: closed_form for a
      // direct solver) must agree with it, never be overwritten.
      if (o.formulation != id.formulation || o.solver != job.backend) {
        throw std::logic_error("the outcome's " + o.solver + " on " + o.formulation +
                               " is not the row's " + job.backend + " on " + id.formulation);
      }
      have_outcome = true;
    } catch (const InputError& e) {
      failure = Status::kInvalidInput;
      why = e.what();
    } catch (const std::exception& e) {
      why = std::string("exception: ") + e.what();
    }
    // An allocation failed during the row's solves (or its reference, its judgement): the
    // row is out of memory, whatever the solver then claimed; the claim stays in the reason
    // and in raw_status (the backend's own, else the claimed status or the exception).
    if (const std::uint64_t failed = failed_allocations_in_step(); failed > 0) {
      out_of_memory = true;
      if (have_outcome) {
        mark_out_of_memory(o, failed);
      } else {
        raw = why;
        why = out_of_memory_text(failed) + "; then " + why;
        failure = Status::kError;
      }
    }
    try {
      rows.push_back(have_outcome ? csv_row(suite_name, id, timing, o, job.params, columns)
                                  : failure_row(job, k, suite_name, failure, why, columns, raw));
    } catch (const std::exception& e) {
      rows.push_back(failure_row(job, k, suite_name, Status::kError,
                                 std::string("exception: ") + e.what(), columns));
      have_outcome = false;
    }
    // A row without its own outcome (or out of memory) has no trace: its points, if any, are
    // of a solve the row does not stand for.
    if (trace) trace(have_outcome && !out_of_memory ? trace_csv_lines(suite_name, id, points) : "");
    if (emit) emit(rows.back());
    // An answer the problem judged (its objective is set; NaN without an answer) whose
    // parameters are the guess formulation's: the solver's own x, passed on as it is.
    const bool answered =
        have_outcome && !out_of_memory && std::isfinite(o.objective) && !o.result.x.empty();
    previous = answered ? o.result.x : std::vector<double>{};
  }
  return rows;
}

}  // namespace kinbench
