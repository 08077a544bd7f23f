#include "sasc/step_rule.hpp"

#include <stdexcept>

#include "sasc/validate.hpp"

namespace sasc {

StepRule parse_step_rule(const std::string& name) {
  if (name == "newton") return StepRule::kNewton;
  if (name == "adam") return StepRule::kAdam;
  if (name == "gradient") return StepRule::kGradient;
  throw std::invalid_argument("step_rule must be 'newton', 'adam' or 'gradient', got '" + name + "'");
}

const char* step_rule_name(StepRule rule) {
  switch (rule) {
    case StepRule::kNewton: return "newton";
    case StepRule::kAdam: return "adam";
    default: return "gradient";
  }
}

void require_step_rule(const std::string& name, StepRule rule) {
  if (rule != StepRule::kNewton && rule != StepRule::kAdam && rule != StepRule::kGradient)
    throw std::invalid_argument(name + " must be newton, adam or gradient, got the value " +
                                std::to_string(static_cast<int>(rule)));
}

void require_gain(const std::string& name, const GainSequence& g) {
  if (g.schedule != GainSchedule::kConstant && g.schedule != GainSchedule::kSpall)
    throw std::invalid_argument(name + " schedule must be constant or spall, got the value " +
                                std::to_string(static_cast<int>(g.schedule)));
  require_positive(name, g.a);
  require_nonnegative(name + " stability constant A", g.A);
  require_positive(name + " decay exponent alpha", g.alpha);
}

void require_adam(const AdamParams& p) {
  require_nonnegative("adam beta1", p.beta1);
  require_nonnegative("adam beta2", p.beta2);
  require_positive("adam 1 - beta1", 1.0 - p.beta1);
  require_positive("adam 1 - beta2", 1.0 - p.beta2);
  require_positive("adam epsilon", p.epsilon);
}

GainSchedule parse_gain_schedule(const std::string& name) {
  if (name == "constant") return GainSchedule::kConstant;
  if (name == "spall") return GainSchedule::kSpall;
  throw std::invalid_argument("gain must be 'constant' or 'spall', got '" + name + "'");
}

}  // namespace sasc
