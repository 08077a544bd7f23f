#include "sasc/settings.hpp"

#include <stdexcept>
#include <string>

#include "sasc/validate.hpp"

namespace sasc {

Variant parse_variant(const std::string& name, const std::string& what) {
  return parse_choice<Variant>(what, kVariantNames, name);
}

NoiseMode parse_noise_mode(const std::string& name, const std::string& what) {
  return parse_choice<NoiseMode>(what, kNoiseModeNames, name);
}

StateEstimator parse_state_estimator(const std::string& name, const std::string& what) {
  return parse_choice<StateEstimator>(what, kStateEstimatorNames, name);
}

InitialEstimate parse_initial_estimate(const std::string& name, const std::string& what) {
  return parse_choice<InitialEstimate>(what, kInitialEstimateNames, name);
}

MpcSolver parse_mpc_solver(const std::string& name, const std::string& what) {
  return parse_choice<MpcSolver>(what, kMpcSolverNames, name);
}

const char* status_name(SascStatus s) {
  switch (s) {
    case SascStatus::kConverged: return "converged";
    case SascStatus::kDiverged: return "diverged";
    case SascStatus::kInterrupted: return "interrupted";
    default: return "max_iterations";
  }
}

void validate(const ConstraintSettings& s) {
  require_positive("constraint_tol (constraints.tol)", s.tol);
  require_positive("penalty (constraints.penalty)", s.penalty);
  require_positive("penalty_growth (constraints.penalty_growth)", s.penalty_growth);
  if (!(s.penalty_growth > 1.0))
    throw std::invalid_argument("penalty_growth (constraints.penalty_growth) must be > 1, got " + format_exact(s.penalty_growth));
  require_positive("penalty_max (constraints.penalty_max)", s.penalty_max);
  if (s.penalty_max < s.penalty)
    throw std::invalid_argument("penalty_max (constraints.penalty_max) must be >= penalty, got " +
                                format_exact(s.penalty_max) + " < " + format_exact(s.penalty));
  kMaxOuterRange.require(s.max_outer);
}

void validate(const SascSettings& s) {
  require_enum("variant", kVariantNames, s.variant);
  require_enum("noise", kNoiseModeNames, s.noise);
  require_enum("step_rule", kStepRuleNames, s.step_rule);
  require_enum("estimator_step (estimator_rule)", kStepRuleNames, s.estimator_rule);
  require_enum("estimator", kStateEstimatorNames, s.estimator);
  require_enum("initial_estimate", kInitialEstimateNames, s.initial_estimate);
  // One spall_A and spall_alpha in Python set both sequences' A and alpha.
  require_gain(GainNames{"estimator_gain (a1.schedule)", "a1", "spall_A (a1.A)", "spall_alpha (a1.alpha)"}, s.a1);
  require_gain(GainNames{"gain (a2.schedule)", "a2", "spall_A (a2.A)", "spall_alpha (a2.alpha)"}, s.a2);
  require_adam(s.adam);
  require_positive("eps", s.eps);
  require_positive("explode", s.explode);
  kMaxIterRange.require(s.max_iter);
  kAndersonDepthRange.require(s.anderson_depth);
  validate(s.constraints);
}

void validate(const IlqrSettings& s) {
  kMaxIterRange.require(s.max_iter);
  require_positive("tol", s.tol);
  require_positive("mu_init", s.mu_init);
  require_positive("mu_max", s.mu_max);
  if (s.mu_max < s.mu_init) throw std::invalid_argument("mu_max must be >= mu_init");
  kLineSearchStepsRange.require(s.line_search_steps);
  validate(s.constraints);
}

void validate(const MonteCarloSettings& s) {
  kEpisodesRange.require(s.episodes);
  kFirstEpisodeRange.require(s.first_episode);
  kThreadsRange.require(s.threads);
  require_positive("fall_limit", s.fall_limit);
  require_positive("explode", s.explode);
  require_enum("estimator", kStateEstimatorNames, s.estimator);
}

void validate(const MpcSettings& s) {
  kMpcHorizonRange.require(s.horizon);
  require_enum("solver", kMpcSolverNames, s.solver);
  // Only the chosen solver's settings are used, and only they are checked; the message names the
  // nested struct so that "eps" says which one.
  try {
    if (s.solver == MpcSolver::kSasc)
      validate(s.sasc);
    else
      validate(s.ddp);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(s.solver == MpcSolver::kSasc ? "sasc." : "ddp.") + e.what());
  }
}

}  // namespace sasc
