#include "sasc/step_rule.hpp"

#include <stdexcept>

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

GainSchedule parse_gain_schedule(const std::string& name) {
  if (name == "constant") return GainSchedule::kConstant;
  if (name == "spall") return GainSchedule::kSpall;
  throw std::invalid_argument("gain must be 'constant' or 'spall', got '" + name + "'");
}

}  // namespace sasc
