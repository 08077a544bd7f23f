#include "sasc/step_rule.hpp"

#include <stdexcept>

#include "sasc/validate.hpp"

namespace sasc {

StepRule parse_step_rule(const std::string& name, const std::string& what) {
  return parse_choice<StepRule>(what, kStepRuleNames, name);
}

const char* step_rule_name(StepRule rule) {
  const char* name = choice_name(kStepRuleNames, rule);
  return name ? name : "unknown";
}

void require_step_rule(const std::string& name, StepRule rule) { require_enum(name, kStepRuleNames, rule); }

GainSchedule parse_gain_schedule(const std::string& name, const std::string& what) {
  return parse_choice<GainSchedule>(what, kGainScheduleNames, name);
}

void require_gain(const GainNames& names, const GainSequence& g) {
  require_enum(names.schedule, kGainScheduleNames, g.schedule);
  require_positive(names.a, g.a);
  require_nonnegative(names.A, g.A);
  require_positive(names.alpha, g.alpha);
}

void require_gain(const std::string& name, const GainSequence& g) {
  require_gain(GainNames{name + ".schedule", name, name + ".A", name + ".alpha"}, g);
}

void require_adam(const AdamParams& p) {
  require_nonnegative("adam beta1", p.beta1);
  require_nonnegative("adam beta2", p.beta2);
  require_positive("adam 1 - beta1", 1.0 - p.beta1);
  require_positive("adam 1 - beta2", 1.0 - p.beta2);
  require_positive("adam epsilon", p.epsilon);
}

}  // namespace sasc
