// The settings (settings.hpp, step_rule.hpp): the default structs pass their one check, every
// choice's name parses back to its enumerator, and validate() names the field it refuses.

#include <gtest/gtest.h>

#include <cstddef>
#include <iterator>
#include <string>

#include "sasc/settings.hpp"
#include "sasc/step_rule.hpp"
#include "sasc/validate.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using test::message_of;

TEST(Settings, TheDefaultStructsValidate) {
  EXPECT_NO_THROW(validate(SascSettings{}));
  EXPECT_NO_THROW(validate(IlqrSettings{}));
  EXPECT_NO_THROW(validate(MonteCarloSettings{}));
  EXPECT_NO_THROW(require_gain("a", GainSequence{}));
  EXPECT_NO_THROW(require_adam(AdamParams{}));
}

TEST(Settings, PythonSharesOneSpallConstantBetweenTheGains) {
  // sasc.Settings has one spall_A and spall_alpha for a1 and a2: their defaults must agree.
  const SascSettings s;
  EXPECT_EQ(s.a1.A, s.a2.A);
  EXPECT_EQ(s.a1.alpha, s.a2.alpha);
}

template <class Enum, std::size_t n, class Parse>
void expect_round_trip(const char* const (&names)[n], Parse parse) {
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(parse(names[i]), static_cast<Enum>(i)) << names[i];
    EXPECT_STREQ(choice_name(names, static_cast<Enum>(i)), names[i]);
  }
  EXPECT_EQ(choice_name(names, static_cast<Enum>(n)), nullptr);
}

TEST(Settings, EveryNameParsesToItsEnumerator) {
  expect_round_trip<Variant>(kVariantNames, [](const char* s) { return parse_variant(s); });
  expect_round_trip<NoiseMode>(kNoiseModeNames, [](const char* s) { return parse_noise_mode(s); });
  expect_round_trip<StateEstimator>(kStateEstimatorNames, [](const char* s) { return parse_state_estimator(s); });
  expect_round_trip<InitialEstimate>(kInitialEstimateNames, [](const char* s) { return parse_initial_estimate(s); });
  expect_round_trip<StepRule>(kStepRuleNames, [](const char* s) { return parse_step_rule(s); });
  expect_round_trip<GainSchedule>(kGainScheduleNames, [](const char* s) { return parse_gain_schedule(s); });
  for (std::size_t i = 0; i < std::size(kStepRuleNames); ++i)
    EXPECT_STREQ(step_rule_name(static_cast<StepRule>(i)), kStepRuleNames[i]);
  EXPECT_EQ(message_of([] { parse_step_rule("Newton", "estimator_step"); }),
            "estimator_step must be one of 'newton', 'adam', 'gradient', got 'Newton'");
  EXPECT_EQ(message_of([] { parse_noise_mode("loud"); }), "noise must be one of 'none', 'common', 'fresh', got 'loud'");
}

TEST(Settings, ValidateNamesTheFieldByItsPythonNameFirst) {
  SascSettings s;
  s.a1.A = -1.0;
  EXPECT_EQ(message_of([&] { validate(s); }), "spall_A (a1.A) must be finite and >= 0, got -1");
  s = SascSettings{};
  s.estimator_rule = static_cast<StepRule>(4);
  EXPECT_EQ(message_of([&] { validate(s); }),
            "estimator_step (estimator_rule) must be one of 'newton', 'adam', 'gradient', got the value 4");
  s = SascSettings{};
  s.a2.a = 0.0;
  EXPECT_EQ(message_of([&] { validate(s); }), "a2 must be finite and > 0, got 0");
  s = SascSettings{};
  s.anderson_depth = kMaxAndersonDepth + 1;
  EXPECT_EQ(message_of([&] { validate(s); }), "anderson_depth must be <= 8, got 9");
  s = SascSettings{};
  s.adam.beta1 = 1.0;
  EXPECT_NE(message_of([&] { validate(s); }).find("adam 1 - beta1"), std::string::npos);

  IlqrSettings i;
  i.line_search_steps = 0;
  EXPECT_EQ(message_of([&] { validate(i); }), "line_search_steps must be >= 1, got 0");

  MonteCarloSettings m;
  m.first_episode = -1;
  EXPECT_EQ(message_of([&] { validate(m); }), "first_episode must be >= 0, got -1");
  m = MonteCarloSettings{};
  m.estimator = static_cast<StateEstimator>(2);
  EXPECT_EQ(message_of([&] { validate(m); }), "estimator must be one of 'sa', 'ekf', got the value 2");
  m = MonteCarloSettings{};
  m.threads = kMaxThreads + 1;
  EXPECT_EQ(message_of([&] { validate(m); }), "threads must be <= 256, got 257");
}

TEST(Settings, IntRangesFailWithTheMessageOfRequireInRange) {
  EXPECT_EQ(message_of([] { kMaxIterRange.require(0); }), "max_iter must be >= 1, got 0");
  EXPECT_EQ(message_of([] { fail_range("episodes", "1" + std::string(30, '0'), true, 1, kMaxEpisodes); }),
            "episodes must be <= 100000000, got 1" + std::string(30, '0'));
}

}  // namespace
}  // namespace sasc
