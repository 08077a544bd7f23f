#pragma once
// Definitions of problem.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <string>

#include "sasc/problem.hpp"
#include "sasc/validate.hpp"

namespace sasc {

template <class Model>
void validate_problem(const SascProblem<Model>& problem) {
  const int nx = problem.model.nx(), nu = problem.model.nu();
  require_horizon("N", problem.N);
  require_shape("x0", problem.x0bar, nx, 1);
  require_finite("x0", problem.x0bar);
  require_shape("R", problem.R, nu, nu);
  if (nu == 1)
    require_positive("R", problem.R(0, 0));
  else
    require_covariance("R", problem.R, nu, true);
  require_covariance("Q", problem.Q, nx, false);
  if (!problem.S_from_dare) require_covariance("S", problem.S, nx, false);
  problem.bounds.validate(nx, nu, problem.x0bar);
}

}  // namespace sasc
