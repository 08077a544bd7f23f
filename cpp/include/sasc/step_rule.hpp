#pragma once
/// \file step_rule.hpp
/// Gain sequences and step rules for the SA updates (26), (31) and (46).

#include <cmath>
#include <string>

namespace sasc {

/// How a gradient becomes a step.
enum class StepRule {
  kNewton,    ///< gradient scaled by an inverse curvature (estimator: Hessian of J_sse; control: 2R + B'PB)
  kAdam,      ///< Adam (Kingma & Ba 2015): per-component first/second moment estimates
  kGradient,  ///< the paper's plain step theta <- theta - a_i g
};
StepRule parse_step_rule(const std::string& name);
const char* step_rule_name(StepRule rule);
/// Throws std::invalid_argument naming `name` unless `rule` is one of the enumerators.
void require_step_rule(const std::string& name, StepRule rule);

enum class GainSchedule { kConstant, kSpall };
GainSchedule parse_gain_schedule(const std::string& name);

/// a_i = a (constant) or a / (i + 1 + A)^alpha (Spall 2003, the paper's reference [10]).
struct GainSequence {
  GainSchedule schedule = GainSchedule::kConstant;
  double a = 1.0;
  double A = 0.0;
  double alpha = 0.602;
  double at(int i) const noexcept {
    return schedule == GainSchedule::kConstant ? a : a / std::pow(i + 1.0 + A, alpha);
  }
};

/// Throws std::invalid_argument naming `name`: a > 0, A >= 0, alpha > 0, all finite, and a known schedule.
void require_gain(const std::string& name, const GainSequence& g);

/// Adam's constants (the usual defaults).
struct AdamParams {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-8;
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
