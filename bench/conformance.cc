#include "bench/conformance.h"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "bench/solve.h"
#include "core/timer.h"
#include "core/trace.h"
#include "core/verdict.h"
#include "problems/registry.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

using Verdict = ConformanceCheck::Verdict;

// A 1 ns time limit: every backend's first look at its clock is past it.
constexpr double kTinyTimeLimit = 1e-9;

double metric_of(const Outcome& o, const std::string& name) {
  for (const auto& [k, v] : o.metrics) {
    if (k == name) return v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

// The models of the model checks: small, with known answers, built with the same contract as a
// problem's formulations (core/model_problem.h).
struct Rosenbrock {
  int num_parameters() const { return 2; }
  int num_residuals() const { return 2; }
  void initial_guess(double* x) const {
    x[0] = -1.2;
    x[1] = 1.0;
  }
  template <class T>
  bool residuals(const T* x, T* r) const {
    r[0] = lift<T>(10.0) * (x[1] - x[0] * x[0]);
    r[1] = lift<T>(1.0) - x[0];
    return true;
  }
};

struct Unevaluable : Rosenbrock {
  template <class T>
  bool residuals(const T*, T*) const {
    return false;
  }
};

struct NonFinite : Rosenbrock {
  template <class T>
  bool residuals(const T* x, T* r) const {
    r[0] = x[0] * lift<T>(std::numeric_limits<double>::quiet_NaN());
    r[1] = x[1] * lift<T>(std::numeric_limits<double>::quiet_NaN());
    return true;
  }
};

struct Throws : Rosenbrock {
  template <class T>
  bool residuals(const T*, T*) const {
    throw std::runtime_error("conformance model: the residuals throw");
  }
};

class Checker {
 public:
  Checker(std::string_view solver, const ConformanceOptions& options)
      : solver_(solver), options_(options) {
    const SolverEntry* entry = find_solver(solver);
    if (entry == nullptr) {
      std::string known;
      for (const auto& s : solver_registry()) known += (known.empty() ? "" : ", ") + s.name;
      throw std::invalid_argument("no backend named '" + solver_ + "' (known: " + known + ")");
    }
    backend_ = entry->make();
  }

  std::vector<ConformanceCheck> run() {
    bool any = false;
    for (const ProblemEntry& entry : problem_registry()) {
      if (!options_.problem.empty() && entry.name != options_.problem) continue;
      any = true;
      check_problem(entry);
    }
    if (!any) {
      throw std::invalid_argument("no problem named '" + options_.problem + "'");
    }
    check_models();
    return std::move(checks_);
  }

 private:
  SolveOptions base_options() const {
    SolveOptions o;
    o.time_limit_s = options_.time_limit_s;
    o.solution_details = false;
    return o;
  }

  ConformanceCheck& add(ConformanceCheck c) {
    checks_.push_back(std::move(c));
    return checks_.back();
  }
  void done(ConformanceCheck& c) {
    if (options_.on_check) options_.on_check(c);
  }

  // One solve on the instance as a check: the status after kinbench's verdict.
  Outcome solve_as(ConformanceCheck* c, const Instance& instance, const SolveOptions& options) {
    if (options_.on_start) options_.on_start(*c);
    Stopwatch timer;
    Outcome o = solve(instance, solver_, c->formulation, options);
    c->seconds = timer.seconds();
    c->ran = true;
    c->status = o.result.status;
    c->reason = o.result.reason;
    c->raw_status = o.result.raw_status;
    c->iterations = o.result.iterations;
    return o;
  }

  static void expect_status(ConformanceCheck* c, Status want) {
    if (c->status == want) {
      c->verdict = Verdict::kPassed;
    } else {
      c->verdict = Verdict::kFailed;
      c->why = "expected " + std::string(to_string(want)) + ", got " +
               std::string(to_string(c->status)) + (c->reason.empty() ? "" : ": " + c->reason);
    }
  }

  void check_problem(const ProblemEntry& entry) {
    const ConformanceProbe& probe = entry.probe;
    std::unique_ptr<Instance> instance;
    try {
      instance = entry.from_json(generate_instance(entry, probe.params));
    } catch (const std::exception& e) {
      ConformanceCheck& c = add({.name = "probe", .problem = entry.name});
      c.expected = "a probe instance";
      c.why = std::string("the problem's conformance probe cannot be made: ") + e.what();
      done(c);
      return;
    }
    (void)instance->reference();  // outside every check's time
    const std::string near = entry.near_truth_init.empty() ? "default" : entry.near_truth_init;
    int taken = 0;
    solved_ = near_misses_ = 0;
    for (const FormulationInfo& f : entry.formulations) {
      const ConformanceCheck base{.problem = entry.name, .formulation = f.name};
      std::unique_ptr<AnyProblem> problem;
      try {
        problem = instance->formulation(f.name);
      } catch (const FormulationUnavailable&) {
        continue;  // the probe has no such formulation: nothing a backend could be asked
      }
      if (std::string why = backend_->unsupported_reason(problem->traits()); !why.empty()) {
        ConformanceCheck& c = add(base);
        c.name = "declines";
        c.expected = "skipped, with a reason";
        if (direct_solve(&c, *problem, base_options())) expect_status(&c, Status::kSkipped);
        if (c.verdict == Verdict::kPassed && c.reason.empty()) {
          c.verdict = Verdict::kFailed;
          c.why = "skipped without a reason";
        }
        done(c);
        continue;
      }
      ++taken;
      check_formulation(entry, *instance, *problem, base, near);
    }
    // A backend that declines or misses every formulation of a problem solves nothing of it.
    ConformanceCheck& c = add({.name = "solves-the-problem", .problem = entry.name});
    c.formulation = "*";
    c.expected = "ok on some formulation";
    if (solved_ > 0) {
      c.verdict = Verdict::kPassed;
    } else if (taken == 0) {
      c.verdict = Verdict::kNotApplicable;  // declining a problem, with reasons, is allowed
      c.why = "the backend declines every formulation of " + entry.name;
    } else if (near_misses_ > 0) {
      c.verdict = Verdict::kWarning;
      c.why = "reaches-reference is only inaccurate on every formulation it takes";
    } else {
      c.why = "reaches-reference is not ok on any formulation";
    }
    done(c);
  }

  void check_formulation(const ProblemEntry& entry, const Instance& instance,
                         const AnyProblem& problem, const ConformanceCheck& base,
                         const std::string& near) {
    const ConformanceProbe& probe = entry.probe;
    const std::string& formulation = base.formulation;
    const auto right = [&](const Outcome& o, ConformanceCheck* c) {
      const double error = metric_of(o, probe.error_metric);
      if (!(error < probe.tolerance)) {
        c->verdict = Verdict::kFailed;
        c->why = "ok, but " + probe.error_metric + " is " + shortest_text(error) + " (tolerance " +
                 shortest_text(probe.tolerance) + ")";
      }
    };

    // reaches-reference, then optimal-start from its answer.
    std::vector<double> found;
    {
      ConformanceCheck& c = add(base);
      c.name = "reaches-reference";
      c.expected = "ok from init " + near;
      SolveOptions options = base_options();
      options.initial_guess = instance.initial_guess(formulation, near);
      const Outcome o = solve_as(&c, instance, options);
      expect_status(&c, Status::kOk);
      if (c.verdict == Verdict::kPassed) {
        right(o, &c);
        if (c.verdict == Verdict::kPassed && c.raw_status.empty()) {
          c.verdict = Verdict::kFailed;
          c.why = "ok without the backend's raw status";
        }
      }
      if (c.verdict == Verdict::kPassed) {
        found = o.result.x;
        ++solved_;
      } else if (c.status == Status::kInaccurate) {
        // In the reference's basin, short of the target (the verdict checked both): a library
        // that stops at its own tolerance (NLopt's L-BFGS, tests/backends_test.cc) is not
        // breaking the contract, but its author should know.
        c.verdict = Verdict::kWarning;
        ++near_misses_;
      }
      done(c);
    }
    {
      ConformanceCheck& c = add(base);
      c.name = "optimal-start";
      c.expected = "ok from its own answer";
      if (found.empty()) {
        c.verdict = Verdict::kNotApplicable;
        c.why = "reaches-reference failed";
      } else {
        SolveOptions options = base_options();
        options.initial_guess = found;
        solve_as(&c, instance, options);
        expect_status(&c, Status::kOk);
      }
      done(c);
    }

    check_trace(instance, problem, base, near);

    // default-start: whatever it says, ok is right and anything else says why.
    {
      ConformanceCheck& c = add(base);
      c.name = "default-start";
      c.expected = "ok and right, or a reason";
      const Outcome o = solve_as(&c, instance, base_options());
      c.verdict = Verdict::kPassed;
      if (c.status == Status::kOk) {
        right(o, &c);
      } else if (c.reason.empty() || c.raw_status.empty()) {
        c.verdict = Verdict::kFailed;
        c.why = std::string(to_string(c.status)) + " without " +
                (c.reason.empty() ? "a reason" : "the backend's raw status");
      }
      done(c);
    }

    // A cap the backend did not need (it reached the reference within it, as kinbench
    // checked) says nothing about how it maps the cap: n/a. The model checks below hold every
    // backend to both on Rosenbrock, where no method converges in one iteration.
    const auto capped = [&](const char* name, const char* expected, Status want,
                            const std::function<void(SolveOptions*)>& set) {
      ConformanceCheck& c = add(base);
      c.name = name;
      c.expected = expected;
      SolveOptions options = base_options();
      set(&options);
      solve_as(&c, instance, options);
      expect_status(&c, want);
      if (c.status == Status::kOk) {
        c.verdict = Verdict::kNotApplicable;
        c.why =
            "reached the reference within it (" + std::to_string(c.iterations) + " iteration(s))";
      }
      done(c);
    };
    capped("iteration-cap", "max_iterations at max_iterations = 1", Status::kMaxIterations,
           [](SolveOptions* o) { o->max_iterations = 1; });
    capped("time-limit", "timeout at a 1 ns limit", Status::kTimeout,
           [](SolveOptions* o) { o->time_limit_s = kTinyTimeLimit; });

    {
      ConformanceCheck& c = add(base);
      c.name = "wrong-size-guess";
      c.expected = "error";
      SolveOptions options = base_options();
      options.initial_guess.assign(problem.num_parameters() + 1, 0.5);
      if (direct_solve(&c, problem, options)) expect_status(&c, Status::kError);
      done(c);
    }
  }

  // trace: a traced solve from the near-truth start (SolveOptions::trace, core/trace.h). A
  // backend that records nothing passes with a note; one that records must keep time_s >= 0
  // and non-decreasing, its counts non-decreasing and within the solve's, every x of the
  // formulation's size and finite, and end near its answer: the last recorded x within
  // kBasinDistance (relative to max(1, |x|)) of SolveResult::x in every parameter (TinySolver's
  // and NLopt's last evaluation may be a trial point beside the answer). The harness appends
  // the answer itself as a trace's final point; this checks what the backend recorded.
  void check_trace(const Instance& instance, const AnyProblem& problem,
                   const ConformanceCheck& base, const std::string& near) {
    ConformanceCheck& c = add(base);
    c.name = "trace";
    c.expected = "monotone, finite, ends at its answer";
    SolveOptions options = base_options();
    options.initial_guess = instance.initial_guess(base.formulation, near);
    Trace trace;
    options.trace = &trace;
    const std::optional<SolveResult> r = direct_solve(&c, problem, options);
    if (!r) {
      done(c);
      return;
    }
    trace.finish();
    c.why = trace_fault(trace.points(), *r, static_cast<std::size_t>(problem.num_parameters()));
    c.verdict = c.why.empty() ? Verdict::kPassed : Verdict::kFailed;
    if (trace.points().empty()) c.why = "records no trace";
    done(c);
  }

  // What is wrong with a backend's recorded `points` of a solve that ended in `r` on `n`
  // parameters; empty when nothing is.
  static std::string trace_fault(const std::vector<TracePoint>& points, const SolveResult& r,
                                 std::size_t n) {
    for (std::size_t i = 0; i < points.size(); ++i) {
      const TracePoint& p = points[i];
      const std::string at = "point " + std::to_string(i) + ": ";
      if (!(p.time_s >= 0.0)) return at + "time_s " + shortest_text(p.time_s) + " is negative";
      if (p.x.size() != n) {
        return at + "x has " + std::to_string(p.x.size()) + " parameters, not " + std::to_string(n);
      }
      for (double v : p.x) {
        if (!std::isfinite(v)) return at + "x is not finite";
      }
      if (p.counts.evaluations > r.evaluations ||
          p.counts.jacobian_evaluations > r.jacobian_evaluations) {
        return at + "its counts exceed the solve's (" + std::to_string(p.counts.evaluations) +
               " evaluations, the solve " + std::to_string(r.evaluations) + ")";
      }
      if (i == 0) continue;
      const TracePoint& q = points[i - 1];
      if (p.time_s < q.time_s) {
        return at + "time_s goes back from " + shortest_text(q.time_s) + " to " +
               shortest_text(p.time_s);
      }
      if (p.counts.evaluations < q.counts.evaluations ||
          p.counts.jacobian_evaluations < q.counts.jacobian_evaluations) {
        return at + "its evaluation counts decrease";
      }
    }
    if (!points.empty() && r.x.size() == n) {
      const std::vector<double>& last = points.back().x;
      for (std::size_t i = 0; i < n; ++i) {
        if (std::abs(last[i] - r.x[i]) > kBasinDistance * std::max(1.0, std::abs(r.x[i]))) {
          return "the last recorded x is not near the answer (parameter " + std::to_string(i) +
                 ": " + shortest_text(last[i]) + ", the answer " + shortest_text(r.x[i]) + ")";
        }
      }
    }
    return {};
  }

  // The backend's own solve, called directly (not through the harness's solve(), which would
  // catch what escapes it): the result in `c`, or `c` failed when an exception escaped.
  std::optional<SolveResult> direct_solve(ConformanceCheck* c, const AnyProblem& problem,
                                          const SolveOptions& options) {
    if (options_.on_start) options_.on_start(*c);
    Stopwatch timer;
    std::optional<SolveResult> r;
    std::string escaped;
    try {
      r = backend_->solve(problem, options);
    } catch (const std::exception& e) {
      escaped = e.what();
    } catch (...) {
      escaped = "not a std::exception";
    }
    c->seconds = timer.seconds();
    c->ran = true;
    if (!r) {
      c->status = Status::kError;
      c->verdict = Verdict::kFailed;
      c->why = "an exception escaped solve(): " + escaped;
      return std::nullopt;
    }
    c->status = r->status;
    c->reason = r->reason;
    c->raw_status = r->raw_status;
    c->iterations = r->iterations;
    return r;
  }

  // A model check: the backend's own result (no instance, no verdict).
  template <class Model>
  ConformanceCheck& model_check(const char* name, const char* expected, Model model,
                                const SolveOptions& options) {
    ConformanceCheck& c = add({.name = name, .expected = expected});
    const auto problem = make_problem(name, std::move(model));
    std::optional<SolveResult> r = direct_solve(&c, *problem, options);
    last_x_.clear();
    if (!r) return c;
    if (r->status == Status::kSkipped) {
      c.verdict = r->reason.empty() ? Verdict::kFailed : Verdict::kNotApplicable;
      c.why = r->reason.empty() ? "skipped without a reason" : "declined: " + r->reason;
    }
    last_x_ = std::move(r->x);
    return c;
  }

  // A model check's verdict, unless model_check decided it (declined): passed when `accept`
  // takes the status and a status other than ok carries a reason.
  static void judge_model(ConformanceCheck* c, const std::function<bool(Status)>& accept) {
    if (c->verdict == Verdict::kNotApplicable || !c->why.empty()) return;
    c->verdict = Verdict::kFailed;
    if (!accept(c->status)) {
      c->why = "got " + std::string(to_string(c->status));
    } else if (c->status != Status::kOk && c->reason.empty()) {
      c->why = std::string(to_string(c->status)) + " without a reason";
    } else {
      c->verdict = Verdict::kPassed;
    }
  }

  void check_models() {
    const auto is = [](Status want) { return [want](Status s) { return s == want; }; };
    const SolveOptions options = base_options();
    SolveOptions capped = options, hurried = options;
    capped.max_iterations = 1;
    hurried.time_limit_s = kTinyTimeLimit;
    {
      // Ok means right (x = (1, 1)); a method that does not get there says why.
      ConformanceCheck& c =
          model_check("model:rosenbrock", "ok at x = (1, 1), or a reason", Rosenbrock{}, options);
      judge_model(&c, [](Status) { return true; });
      if (c.verdict == Verdict::kPassed && c.status == Status::kOk &&
          !(last_x_.size() == 2 && std::abs(last_x_[0] - 1.0) < 1e-6 &&
            std::abs(last_x_[1] - 1.0) < 1e-6)) {
        c.verdict = Verdict::kFailed;
        c.why = "ok, but x is not (1, 1) to 1e-6";
      }
      done(c);
    }
    struct Case {
      const char* name;
      const char* expected;
      std::function<bool(Status)> accept;
    };
    const auto run_case = [&](const Case& k, auto model, const SolveOptions& o) {
      ConformanceCheck& c = model_check(k.name, k.expected, std::move(model), o);
      judge_model(&c, k.accept);
      done(c);
    };
    run_case({"model:rosenbrock-iteration-cap", "max_iterations at max_iterations = 1",
              is(Status::kMaxIterations)},
             Rosenbrock{}, capped);
    run_case({"model:rosenbrock-time-limit", "timeout at a 1 ns limit", is(Status::kTimeout)},
             Rosenbrock{}, hurried);
    run_case({"model:unevaluable", "failed or error, with a reason",
              [](Status s) { return s == Status::kFailed || s == Status::kError; }},
             Unevaluable{}, options);
    run_case(
        {"model:non-finite", "not ok, with a reason", [](Status s) { return s != Status::kOk; }},
        NonFinite{}, options);
    {
      // The exception is caught inside solve() (record_exception): error, and no answer.
      ConformanceCheck& c =
          model_check("model:throws", "error, with a reason, no x", Throws{}, options);
      judge_model(&c, is(Status::kError));
      if (c.verdict == Verdict::kPassed && !last_x_.empty()) {
        c.verdict = Verdict::kFailed;
        c.why = "error, but with an x (a model that threw gave no answer)";
      }
      done(c);
    }
  }

  std::string solver_;
  ConformanceOptions options_;
  std::unique_ptr<Solver> backend_;
  std::vector<ConformanceCheck> checks_;
  std::vector<double> last_x_;
  int solved_ = 0;       // formulations of the current problem that passed reaches-reference
  int near_misses_ = 0;  // ... and those where it was inaccurate (a warning)
};

std::string fit(std::string text, size_t width) {
  if (text.size() > width) text = text.substr(0, width - 1) + "~";
  return text + std::string(width - text.size() + 1, ' ');
}

// A check as one JSON line, and back (check_backend_isolated's child to its parent).
nlohmann::json check_json(const ConformanceCheck& c) {
  return {{"name", c.name},
          {"problem", c.problem},
          {"formulation", c.formulation},
          {"expected", c.expected},
          {"ran", c.ran},
          {"status", std::string(to_string(c.status))},
          {"reason", c.reason},
          {"raw_status", c.raw_status},
          {"iterations", c.iterations},
          {"seconds", c.seconds},
          {"verdict", static_cast<int>(c.verdict)},
          {"why", c.why}};
}

ConformanceCheck check_from_json(const nlohmann::json& j) {
  ConformanceCheck c;
  c.name = j.at("name").get<std::string>();
  c.problem = j.at("problem").get<std::string>();
  c.formulation = j.at("formulation").get<std::string>();
  c.expected = j.at("expected").get<std::string>();
  c.ran = j.at("ran").get<bool>();
  c.status = status_from_string(j.at("status").get<std::string>()).value_or(Status::kError);
  c.reason = j.at("reason").get<std::string>();
  c.raw_status = j.at("raw_status").get<std::string>();
  c.iterations = j.at("iterations").get<int>();
  c.seconds = j.at("seconds").get<double>();
  c.verdict = static_cast<Verdict>(j.at("verdict").get<int>());
  c.why = j.at("why").get<std::string>();
  return c;
}

// Writes all of `text` to `fd`; false when the pipe is gone.
bool write_all(int fd, const std::string& text) {
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<size_t>(n);
  }
  return true;
}

}  // namespace

std::vector<ConformanceCheck> check_backend_isolated(std::string_view solver,
                                                     const ConformanceOptions& options,
                                                     double grace_s,
                                                     const IsolationLimits& limits) {
  // Names are checked here, so that a typo is the caller's exception, not a dead child.
  (void)Checker(solver, options);  // throws for an unknown backend
  if (!options.problem.empty() && find_problem(options.problem) == nullptr) {
    throw std::invalid_argument("no problem named '" + options.problem + "'");
  }
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  AllocationCounters* const counters = map_shared_counters();
  if (counters == nullptr) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw std::runtime_error(std::string("mmap: ") + std::strerror(errno));
  }
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    unmap_shared_counters(counters);
    throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // The child: the checks, each start and each result one JSON line on the pipe.
    ::close(fds[0]);
    const auto send = [fd = fds[1]](const char* type, const ConformanceCheck& c) {
      nlohmann::json j = check_json(c);
      j["type"] = type;
      // A library's message may not be UTF-8: replaced, never an exception here.
      const std::string line = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
      if (!write_all(fd, line + "\n")) ::_exit(3);
    };
    if (const std::string why = isolate_child(parent, counters, limits); !why.empty()) {
      send("check",
           ConformanceCheck{.name = "conformance",
                            .ran = true,
                            .verdict = Verdict::kFailed,
                            .why = "the checks' process cannot have its memory limit: " + why});
      send("end", ConformanceCheck{});
      ::_exit(0);
    }
    ConformanceOptions child = options;
    child.on_start = [&](const ConformanceCheck& c) {
      begin_allocation_step();
      send("start", c);
    };
    child.on_check = [&](const ConformanceCheck& c) {
      // A check during which an allocation failed ran out of memory, whatever it then saw.
      if (const std::uint64_t failed = failed_allocations_in_step(); failed > 0) {
        ConformanceCheck oom = c;
        oom.verdict = Verdict::kFailed;
        oom.status = Status::kError;
        oom.why = out_of_memory_text(failed) + "; the check then said: " +
                  (c.why.empty() ? std::string(to_string(c.verdict)) : c.why);
        send("check", oom);
        return;
      }
      send("check", c);
    };
    try {
      (void)check_backend(solver, child);
    } catch (const std::exception& e) {
      ConformanceCheck c;
      c.name = "conformance";
      c.why = std::string("the suite stopped: ") + e.what();
      send("check", c);
    }
    send("end", ConformanceCheck{});
    ::_exit(0);
  }
  ::close(fds[1]);
  // Whatever happens here (a garbled line, an on_check that throws), the child is not left
  // running and the pipe not open.
  struct Child {
    pid_t pid;
    int fd;
    AllocationCounters* counters;
    bool reaped = false;
    int wait() {
      int status = 0;
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      reaped = true;
      return status;
    }
    ~Child() {
      ::close(fd);
      if (!reaped) {
        ::kill(pid, SIGKILL);
        wait();
      }
      unmap_shared_counters(counters);
    }
  } child{pid, fds[0], counters};
  std::vector<ConformanceCheck> checks;
  ConformanceCheck current;  // the check the child last started
  bool started = false;
  std::string buffer;
  Stopwatch since_start;
  const double budget_s = options.time_limit_s + grace_s;
  bool killed = false, ended = false;
  while (true) {
    pollfd p{fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, 200);
    if (ready < 0 && errno == EINTR) continue;
    if (ready > 0) {
      char chunk[4096];
      const ssize_t n = ::read(fds[0], chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;  // the child closed the pipe: it ended
      buffer.append(chunk, static_cast<size_t>(n));
      for (size_t eol; (eol = buffer.find('\n')) != std::string::npos;) {
        const nlohmann::json j = nlohmann::json::parse(buffer.substr(0, eol));
        buffer.erase(0, eol + 1);
        ConformanceCheck c = check_from_json(j);
        if (j.at("type") == "end") {
          ended = true;
          break;
        } else if (j.at("type") == "start") {
          current = std::move(c);
          started = true;
          since_start = Stopwatch();
        } else {
          started = false;
          if (options.on_check) options.on_check(c);
          checks.push_back(std::move(c));
        }
      }
      if (ended) break;
    } else if (started && since_start.seconds() > budget_s) {
      ::kill(pid, SIGKILL);
      killed = true;
      break;
    }
  }
  const int wstatus = child.wait();
  if (!ended) {
    ConformanceCheck c = started ? current : ConformanceCheck{.name = "conformance"};
    c.ran = true;
    c.verdict = Verdict::kFailed;
    if (killed) {
      c.status = Status::kTimeout;
      c.why = "the solve ran past its time limit of " + shortest_text(options.time_limit_s) +
              " s by " + shortest_text(grace_s) +
              " s and was killed; the checks after it did not run";
    } else if (const std::uint64_t failed = counters->failed.load() - counters->at_step.load();
               failed > 0) {
      // An allocation failed in the check it did not finish: out of memory, whatever followed
      // (a library that aborts, a bad_alloc that escaped).
      c.status = Status::kError;
      c.why = child_out_of_memory_text(limits, failed) + "; then the process " +
              (WIFSIGNALED(wstatus) ? "died of signal " + std::to_string(WTERMSIG(wstatus))
                                    : "exited with code " + std::to_string(WEXITSTATUS(wstatus))) +
              " in this check; the checks after it did not run";
    } else {
      c.status = Status::kCrash;
      c.why = WIFSIGNALED(wstatus)
                  ? "the process died of signal " + std::to_string(WTERMSIG(wstatus)) + " (" +
                        strsignal(WTERMSIG(wstatus)) +
                        ") in this check; the checks after it did not run"
                  : "the process exited with code " + std::to_string(WEXITSTATUS(wstatus)) +
                        " in this check";
    }
    if (options.on_check) options.on_check(c);
    checks.push_back(std::move(c));
  }
  return checks;
}

std::string_view to_string(ConformanceCheck::Verdict verdict) {
  switch (verdict) {
    case Verdict::kPassed:
      return "passed";
    case Verdict::kFailed:
      return "FAILED";
    case Verdict::kNotApplicable:
      return "n/a";
    case Verdict::kWarning:
      return "warning";
  }
  return "?";
}

std::vector<ConformanceCheck> check_backend(std::string_view solver,
                                            const ConformanceOptions& options) {
  return Checker(solver, options).run();
}

bool all_passed(const std::vector<ConformanceCheck>& checks) {
  for (const auto& c : checks) {
    if (c.verdict == Verdict::kFailed) return false;
  }
  return true;
}

void print_check_header(std::ostream& out) {
  out << fit("verdict", 7) << fit("check", 30) << fit("problem/formulation", 30)
      << fit("expected", 36) << fit("got", 14) << "why\n";
}

void print_check(const ConformanceCheck& c, std::ostream& out) {
  const std::string where = c.problem.empty() ? "-" : c.problem + "/" + c.formulation;
  const std::string got = c.ran ? std::string(to_string(c.status)) : "-";
  out << fit(std::string(to_string(c.verdict)), 7) << fit(c.name, 30) << fit(where, 30)
      << fit(c.expected, 36) << fit(got, 14) << c.why;
  if (c.verdict == Verdict::kFailed && !c.raw_status.empty()) {
    out << " (the backend's raw status: " << c.raw_status << ")";
  }
  out << "\n";
}

void print_check_summary(const std::vector<ConformanceCheck>& checks, std::string_view solver,
                         std::ostream& out) {
  int passed = 0, failed = 0, na = 0, warned = 0;
  for (const auto& c : checks) {
    passed += c.verdict == Verdict::kPassed;
    failed += c.verdict == Verdict::kFailed;
    na += c.verdict == Verdict::kNotApplicable;
    warned += c.verdict == Verdict::kWarning;
  }
  out << solver << ": " << passed << " passed, " << failed << " failed, " << warned << " warnings, "
      << na << " not applicable\n";
  for (const auto& c : checks) {
    if (c.verdict != Verdict::kFailed) continue;
    out << "FAILED " << c.name;
    if (!c.problem.empty()) out << " (" << c.problem << "/" << c.formulation << ")";
    out << ": " << c.why << "\n";
  }
}

}  // namespace kinbench
