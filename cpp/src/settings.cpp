#include "sasc/settings.hpp"

#include <stdexcept>
#include <string>

namespace sasc {

Variant parse_variant(const std::string& name) {
  if (name == "stabilized") return Variant::kStabilized;
  if (name == "open_loop") return Variant::kOpenLoop;
  throw std::invalid_argument("variant must be 'stabilized' or 'open_loop', got '" + name + "'");
}

NoiseMode parse_noise_mode(const std::string& name) {
  if (name == "none") return NoiseMode::kNone;
  if (name == "common") return NoiseMode::kCommon;
  if (name == "fresh") return NoiseMode::kFresh;
  throw std::invalid_argument("noise must be 'none', 'common' or 'fresh', got '" + name + "'");
}

namespace {
template <class Enum, std::size_t n>
Enum parse_name(const char* what, const char* const (&names)[n], const std::string& name) {
  std::string choices;
  for (std::size_t i = 0; i < n; ++i) {
    if (name == names[i]) return static_cast<Enum>(i);
    choices += std::string(i == 0 ? "'" : (i + 1 == n ? " or '" : ", '")) + names[i] + "'";
  }
  throw std::invalid_argument(std::string(what) + " must be " + choices + ", got '" + name + "'");
}
}  // namespace

StateEstimator parse_state_estimator(const std::string& name) {
  return parse_name<StateEstimator>("estimator", kStateEstimatorNames, name);
}

InitialEstimate parse_initial_estimate(const std::string& name) {
  return parse_name<InitialEstimate>("initial_estimate", kInitialEstimateNames, name);
}

const char* status_name(SascStatus s) {
  switch (s) {
    case SascStatus::kConverged: return "converged";
    case SascStatus::kDiverged: return "diverged";
    case SascStatus::kInterrupted: return "interrupted";
    default: return "max_iterations";
  }
}

EstimatorKind parse_estimator_kind(const std::string& name) {
  if (name == "sa") return EstimatorKind::kSa;
  if (name == "ekf") return EstimatorKind::kEkf;
  throw std::invalid_argument("estimator must be 'sa' or 'ekf', got '" + name + "'");
}

}  // namespace sasc
