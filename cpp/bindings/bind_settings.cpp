// Bindings of the settings (settings.hpp, step_rule.hpp) field by field: _core.SascSettings,
// _core.IlqrSettings, _core.MonteCarloSettings, _core.GainSequence and _core.AdamParams, whose
// defaults are the package's; the choices as name tuples and the limits as constants; validate(),
// the one check of each struct. The Python layer (sasc.Settings, sasc.ilqr, sasc.monte_carlo) reads
// its defaults, choices and limits from here and builds these structs for the solvers.
//
// Enumerations are exposed as their names (str properties). Integer fields take any Python int: one
// that does not fit in the field's C++ type is refused by the field's range check (IntRange), with
// the message validate() would give, before it is narrowed. The callbacks (interrupt, progress) are
// not bound: the solver bindings set them.

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "sasc/settings.hpp"
#include "sasc/step_rule.hpp"
#include "sasc/validate.hpp"
#include "initialised.hpp"

namespace py = pybind11;

namespace sasc::bind {

namespace {

template <std::size_t n>
py::tuple names_tuple(const char* const (&names)[n]) {
  py::tuple t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = py::str(names[i]);
  return t;
}

std::string type_name(const py::handle& obj) { return py::type::of(obj).attr("__name__").cast<std::string>(); }

/// A Python int (or an object with __index__) narrowed to Int, checked with `range` when it does not fit.
template <class Int>
Int narrow(const py::object& obj, const IntRange& range) {
  if (py::isinstance<py::bool_>(obj) || !PyIndex_Check(obj.ptr()))
    throw py::type_error(std::string(range.name) + " must be an integer, got " + type_name(obj));
  const py::int_ index = py::reinterpret_steal<py::int_>(PyNumber_Index(obj.ptr()));
  if (!index) throw py::error_already_set();
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
  if (v == -1 && PyErr_Occurred()) throw py::error_already_set();
  if (overflow) fail_range(range.name, py::str(index).cast<std::string>(), overflow > 0, range.lo, range.hi);
  if (v < static_cast<long long>(std::numeric_limits<Int>::min()) ||
      v > static_cast<long long>(std::numeric_limits<Int>::max())) {
    range.require(v);  // every range lies within its field's type: this throws
    throw std::invalid_argument(std::string(range.name) + " does not fit in its C++ type");
  }
  return static_cast<Int>(v);
}

/// A py::class_ that records its fields' names as they are defined, for __repr__ and `_fields`.
template <class T>
class Struct {
 public:
  Struct(py::module_& m, const char* name, const char* doc) : cls_(m, name, uninitialised_refused(), doc), name_(name) {
    cls_.def(py::init<>(), "The defaults.");
  }

  template <class M>
  Struct& field(const char* name, M T::*pm, const char* doc) {
    cls_.def_readwrite(name, pm, doc);
    names_.emplace_back(name);
    return *this;
  }

  /// An enumeration, read and written as its name.
  template <class E, std::size_t n>
  Struct& choice(const char* name, E T::*pm, const char* const (&names)[n], const char* doc) {
    const std::string what = name;
    const char* const* list = names;  // a static array: it outlives the class
    cls_.def_property(
        name,
        [pm, list](const T& s) {
          const auto i = static_cast<long long>(s.*pm);
          return i >= 0 && i < static_cast<long long>(n) ? std::string(list[i])
                                                         : "<invalid value " + std::to_string(i) + ">";
        },
        [pm, list, what](T& s, const py::object& value) {
          if (!py::isinstance<py::str>(value))
            throw std::invalid_argument(choice_error(what, list, n, py::repr(value).cast<std::string>()));
          s.*pm = static_cast<E>(choice_index(what, list, n, value.cast<std::string>()));
        },
        doc);
    names_.emplace_back(name);
    return *this;
  }

  template <class Int>
  Struct& integer(const char* name, Int T::*pm, const IntRange& range, const char* doc) {
    cls_.def_property(
        name, [pm](const T& s) { return s.*pm; },
        [pm, range](T& s, const py::object& value) { s.*pm = narrow<Int>(value, range); }, doc);
    names_.emplace_back(name);
    return *this;
  }

  /// __repr__ ("SascSettings(variant='stabilized', ...)", nested structs by their own repr) and
  /// the field names in definition order, `_fields`.
  py::class_<T>& done() {
    py::tuple fields(names_.size());
    for (std::size_t i = 0; i < names_.size(); ++i) fields[i] = py::str(names_[i]);
    cls_.attr("_fields") = fields;
    const std::string type = name_;
    const std::vector<std::string> names = names_;
    cls_.def("__repr__", [type, names](const py::object& self) {
      std::string out = type + "(";
      for (std::size_t i = 0; i < names.size(); ++i)
        out += (i ? ", " : "") + names[i] + "=" + py::repr(self.attr(names[i].c_str())).cast<std::string>();
      return out + ")";
    });
    return cls_;
  }

 private:
  py::class_<T> cls_;
  std::string name_;
  std::vector<std::string> names_;
};

}  // namespace

void bind_settings(py::module_& m) {
  // The choices, in enumerator order, and the limits (sasc.problem, sasc.solvers and
  // sasc.monte_carlo read them from here).
  m.attr("VARIANTS") = names_tuple(kVariantNames);
  m.attr("STEP_RULES") = names_tuple(kStepRuleNames);
  m.attr("GAIN_SCHEDULES") = names_tuple(kGainScheduleNames);
  m.attr("NOISE_MODES") = names_tuple(kNoiseModeNames);
  m.attr("STATE_ESTIMATORS") = names_tuple(kStateEstimatorNames);
  m.attr("INITIAL_ESTIMATES") = names_tuple(kInitialEstimateNames);
  m.attr("MAX_ANDERSON_DEPTH") = kMaxAndersonDepth;
  m.attr("MAX_LINE_SEARCH_STEPS") = kMaxLineSearchSteps;
  m.attr("MAX_EPISODES") = kMaxEpisodes;
  m.attr("MAX_THREADS") = kMaxThreads;
  m.attr("MPC_SOLVERS") = names_tuple(kMpcSolverNames);
  m.attr("MAX_HORIZON") = kMaxHorizon;

  Struct<GainSequence>(m, "GainSequence",
                       "a_i = a (constant) or a / (i + 1 + A)^alpha (Spall 2003, the paper's reference [10]).")
      .choice("schedule", &GainSequence::schedule, kGainScheduleNames, "\"constant\" or \"spall\".")
      .field("a", &GainSequence::a, "Gain scale, > 0.")
      .field("A", &GainSequence::A, "Stability constant of the Spall sequence, >= 0.")
      .field("alpha", &GainSequence::alpha, "Decay exponent of the Spall sequence, > 0.")
      .done();

  Struct<AdamParams>(m, "AdamParams", "Adam's constants (the usual defaults).")
      .field("beta1", &AdamParams::beta1, "Decay of the first-moment estimate, 0 <= beta1 < 1.")
      .field("beta2", &AdamParams::beta2, "Decay of the second-moment estimate, 0 <= beta2 < 1.")
      .field("epsilon", &AdamParams::epsilon, "Added to sqrt(second moment), > 0.")
      .done();

  m.attr("MAX_OUTER") = kMaxOuter;
  Struct<ConstraintSettings>(m, "ConstraintSettings",
                             "The state bounds' augmented Lagrangian outer loop (unused without finite state bounds).")
      .field("tol", &ConstraintSettings::tol, "Largest state-bound violation accepted as converged, > 0.")
      .field("penalty", &ConstraintSettings::penalty, "Initial penalty rho, > 0.")
      .field("penalty_growth", &ConstraintSettings::penalty_growth,
             "rho's factor when the violation did not shrink fourfold, > 1.")
      .field("penalty_max", &ConstraintSettings::penalty_max, "rho's cap, >= penalty.")
      .integer("max_outer", &ConstraintSettings::max_outer, kMaxOuterRange,
               "Outer iterations (multiplier updates), 1 <= max_outer <= MAX_OUTER.")
      .done();

  Struct<SascSettings>(m, "SascSettings",
                       "The SASC iteration's settings (sasc.Settings builds one: Settings.to_core()); the "
                       "defaults are the package's.")
      .choice("variant", &SascSettings::variant, kVariantNames,
              "The control variable: \"stabilized\" (u(k) = v(k) - K xhat(k), K the DARE gain at the upright "
              "equilibrium; SA steps on v) or \"open_loop\" (SA steps on the force sequence u(k) itself).")
      .choice("step_rule", &SascSettings::step_rule, kStepRuleNames,
              "Control update (46): \"newton\", \"adam\" or \"gradient\".")
      .choice("estimator_rule", &SascSettings::estimator_rule, kStepRuleNames,
              "State-estimate update (31): \"newton\", \"adam\" or \"gradient\" (Settings.estimator_step).")
      .choice("estimator", &SascSettings::estimator, kStateEstimatorNames,
              "The state estimator: \"sa\" (eqs. 29-32, one step (31) per k and iteration) or \"ekf\".")
      .choice("initial_estimate", &SascSettings::initial_estimate, kInitialEstimateNames,
              "xhat(0): \"prior\" (x0bar, eq. 40) or \"measured\" (estimated from y(0) like every other k).")
      .field("a1", &SascSettings::a1,
             "Estimator gain, eq. (31) (Settings.estimator_gain, a1, spall_A, spall_alpha).")
      .field("a2", &SascSettings::a2, "Control gain, eq. (46) (Settings.gain, a2, spall_A, spall_alpha).")
      .field("adam", &SascSettings::adam, "Adam's constants, for the step rule \"adam\".")
      .integer("anderson_depth", &SascSettings::anderson_depth, kAndersonDepthRange,
               "Anderson acceleration of the control iteration: the next v combines the last anderson_depth + 1 "
               "iterates and their steps (eq. 46) by least squares, 0 <= depth <= MAX_ANDERSON_DEPTH; 0 takes the "
               "plain steps. Used where the iteration is a fixed map (noise none or common, step rule newton or "
               "gradient); with fresh noise or Adam the plain steps are taken.")
      .field("eps", &SascSettings::eps,
             "Tolerance, > 0: stop when the changes of xhat, of the applied u and the step on v are all below it.")
      .integer("max_iter", &SascSettings::max_iter, kMaxIterRange, "Iteration cap, 1 <= max_iter <= MAX_ITERATIONS.")
      .choice("noise", &SascSettings::noise, kNoiseModeNames,
              "The real system's noise: \"none\" (noise-free plant), \"common\" (one seeded realisation reused in "
              "every iteration) or \"fresh\" (a new realisation each iteration).")
      .field("random_x0", &SascSettings::random_x0,
             "Draw x(0) from N(x0bar, M0) (eq. 24) instead of the mean.")
      .field("seed", &SascSettings::seed, "Seed of the real system's noise.")
      .field("explode", &SascSettings::explode,
             "A state, output, control or control-parameter entry beyond this magnitude counts as diverged; a "
             "costate or gradient entry beyond its square. > 0.")
      .field("constraints", &SascSettings::constraints, "The state bounds' augmented Lagrangian.")
      .done();

  Struct<IlqrSettings>(m, "IlqrSettings", "iLQR's settings; the defaults are sasc.ilqr's.")
      .integer("max_iter", &IlqrSettings::max_iter, kMaxIterRange, "Iteration cap, 1 <= max_iter <= MAX_ITERATIONS.")
      .field("tol", &IlqrSettings::tol, "Stop when max_k |feedforward step| < tol (> 0).")
      .field("mu_init", &IlqrSettings::mu_init, "Initial regularisation added to Q_uu (> 0).")
      .field("mu_max", &IlqrSettings::mu_max, "Give up when the regularisation exceeds this (>= mu_init).")
      .integer("line_search_steps", &IlqrSettings::line_search_steps, kLineSearchStepsRange,
               "Step lengths 1, 1/2, ..., 2^-(steps-1); 1 <= steps <= MAX_LINE_SEARCH_STEPS.")
      .field("second_order", &IlqrSettings::second_order,
             "DDP: second derivatives of f in the backward pass (analytic, Euler integrator only).")
      .field("constraints", &IlqrSettings::constraints, "The state bounds' augmented Lagrangian.")
      .done();

  Struct<MonteCarloSettings>(m, "MonteCarloSettings", "The Monte Carlo runner's settings; the defaults are "
                                                      "sasc.monte_carlo's.")
      .integer("episodes", &MonteCarloSettings::episodes, kEpisodesRange, "1 <= episodes <= MAX_EPISODES.")
      .integer("first_episode", &MonteCarloSettings::first_episode, kFirstEpisodeRange,
               "Index of the first episode (for running a long study in batches), >= 0.")
      .field("seed", &MonteCarloSettings::seed,
             "Episode i draws from a stream seeded by (seed, first_episode + i).")
      .integer("threads", &MonteCarloSettings::threads, kThreadsRange, "Worker threads, 1 <= threads <= MAX_THREADS.")
      .field("noise", &MonteCarloSettings::noise,
             "The process and measurement noise of eqs. (21)-(22); False: noise-free.")
      .field("random_x0", &MonteCarloSettings::random_x0, "x(0) ~ N(x0bar, M0), eq. (24).")
      .field("fall_limit", &MonteCarloSettings::fall_limit,
             "An episode \"fell\" if |theta| exceeds this [rad] (pi/2), > 0.")
      .field("explode", &MonteCarloSettings::explode, "|state| beyond this counts as non-finite, > 0.")
      .choice("estimator", &MonteCarloSettings::estimator, kStateEstimatorNames,
              "The estimator in the loop: \"sa\" (the SA estimator at its fixed point, xhat(k) = argmin J_sse) or "
              "\"ekf\".")
      .done();

  Struct<MpcSettings>(m, "MpcSettings",
                      "Receding-horizon control: at every step the problem of `horizon` steps from the current "
                      "estimate (Q, R, the DARE solution P as terminal weight, the bounds) is solved and its first "
                      "control applied. The inner defaults suit re-solving every step.")
      .integer("horizon", &MpcSettings::horizon, kMpcHorizonRange, "H, the inner problem's steps, 1 <= horizon <= MAX_HORIZON.")
      .choice("solver", &MpcSettings::solver, kMpcSolverNames, "The inner solver: \"sasc\" or \"ddp\" (iLQR/DDP).")
      .field("warm_start", &MpcSettings::warm_start,
             "Start each solve from the previous solution shifted by one step (False: cold).")
      .field("sasc", &MpcSettings::sasc,
             "The inner SASC's settings (defaults: noise \"none\", eps 1e-6, max_iter 50).")
      .field("ddp", &MpcSettings::ddp, "The inner iLQR's settings (defaults: tol 1e-6, max_iter 20).")
      .done();

  const char* validate_doc =
      "The one check of the settings: ValueError naming the field (by its sasc.Settings name first where that "
      "differs, e.g. \"spall_A (a1.A)\").";
  m.def("validate", py::overload_cast<const ConstraintSettings&>(&validate), py::arg("settings"), validate_doc);
  m.def("validate", py::overload_cast<const SascSettings&>(&validate), py::arg("settings"), validate_doc);
  m.def("validate", py::overload_cast<const IlqrSettings&>(&validate), py::arg("settings"), validate_doc);
  m.def("validate", py::overload_cast<const MonteCarloSettings&>(&validate), py::arg("settings"), validate_doc);
  m.def("validate", py::overload_cast<const MpcSettings&>(&validate), py::arg("settings"), validate_doc);

  m.def(
      "require_choice",
      [](const std::string& name, const py::object& value, const std::vector<std::string>& choices) {
        for (const std::string& c : choices)
          if (py::isinstance<py::str>(value) && value.cast<std::string>() == c) return value;
        std::vector<const char*> names;
        for (const std::string& c : choices) names.push_back(c.c_str());
        throw std::invalid_argument(
            choice_error(name, names.data(), names.size(), py::repr(value).cast<std::string>()));
      },
      py::arg("name"), py::arg("value"), py::arg("choices"),
      "`value` if it is one of the str `choices`, else ValueError naming `name` with the core's message for a "
      "refused choice (\"name must be one of 'a', 'b', got 'c'\").");
}

}  // namespace sasc::bind
