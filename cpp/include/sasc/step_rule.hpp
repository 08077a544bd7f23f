#pragma once
/// \file step_rule.hpp
/// Gain sequences and step rules for the SA updates (26), (31) and (46).

#include <cmath>
#include <string>

namespace sasc {

/// How a gradient becomes a step. Names in enumerator order: kStepRuleNames.
enum class StepRule {
  kNewton,    ///< gradient scaled by an inverse curvature (estimator: Hessian of J_sse; control: 2R + B'PB)
  kAdam,      ///< Adam (Kingma & Ba 2015): per-component first/second moment estimates
  kGradient,  ///< the paper's plain step theta <- theta - a_i g
};
inline constexpr const char* kStepRuleNames[] = {"newton", "adam", "gradient"};
/// The rule named `name`; std::invalid_argument naming `what` otherwise.
StepRule parse_step_rule(const std::string& name, const std::string& what = "step_rule");
/// The rule's name ("unknown" for a value that is not an enumerator).
const char* step_rule_name(StepRule rule);
/// Throws std::invalid_argument naming `name` unless `rule` is one of the enumerators.
void require_step_rule(const std::string& name, StepRule rule);

/// a_i = a, or Spall's decaying a / (i + 1 + A)^alpha. Names in enumerator order: kGainScheduleNames.
enum class GainSchedule { kConstant, kSpall };
inline constexpr const char* kGainScheduleNames[] = {"constant", "spall"};
GainSchedule parse_gain_schedule(const std::string& name, const std::string& what = "schedule");

/// a_i = a (constant) or a / (i + 1 + A)^alpha (Spall 2003, the paper's reference [10]). The
/// defaults are those of the estimator gain a1 (SascSettings); A and alpha matter only for kSpall.
struct GainSequence {
  GainSchedule schedule = GainSchedule::kConstant;  ///< "constant" or "spall"
  double a = 1.0;                                   ///< gain scale, > 0
  double A = 10.0;                                  ///< stability constant of the Spall sequence, >= 0
  double alpha = 0.602;                             ///< decay exponent of the Spall sequence, > 0
  double at(int i) const noexcept {
    return schedule == GainSchedule::kConstant ? a : a / std::pow(i + 1.0 + A, alpha);
  }
};

/// The names a gain sequence's fields go by in messages: those of the Python Settings first where
/// they differ ("spall_A (a1.A)").
struct GainNames {
  std::string schedule, a, A, alpha;
};
/// Throws std::invalid_argument naming the field: a > 0, A >= 0, alpha > 0, all finite, and a known schedule.
void require_gain(const GainNames& names, const GainSequence& g);
/// The same with the fields named `name`, `name`.schedule, `name`.A and `name`.alpha.
void require_gain(const std::string& name, const GainSequence& g);

/// Adam's constants (the usual defaults).
struct AdamParams {
  double beta1 = 0.9;      ///< decay of the first-moment estimate, 0 <= beta1 < 1
  double beta2 = 0.999;    ///< decay of the second-moment estimate, 0 <= beta2 < 1
  double epsilon = 1e-8;   ///< added to sqrt(second moment), > 0
};

/// Throws std::invalid_argument: 0 <= beta1, beta2 < 1 and epsilon > 0.
void require_adam(const AdamParams& p);

/// One Adam direction for a scalar component at step t >= 1: updates the moments m, s in place and
/// returns the bias-corrected m_hat / (sqrt(s_hat) + epsilon).
inline double adam_direction(double g, double& m, double& s, int t, const AdamParams& p) noexcept {
  m = p.beta1 * m + (1.0 - p.beta1) * g;
  s = p.beta2 * s + (1.0 - p.beta2) * g * g;
  const double mhat = m / (1.0 - std::pow(p.beta1, t));
  const double shat = s / (1.0 - std::pow(p.beta2, t));
  return mhat / (std::sqrt(shat) + p.epsilon);
}

}  // namespace sasc
