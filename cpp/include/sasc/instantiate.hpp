#pragma once
/// \file instantiate.hpp
/// The solvers for one model, compiled once: a plant's instances file (cpp/src/instances/*.cpp, or
/// a user's own .cpp for a model of their own) includes this header and writes
/// `SASC_INSTANTIATE(MyModel)`. Everything else includes only the declarations (sasc.hpp, ...).

#include "sasc/impl/estimator_impl.hpp"
#include "sasc/impl/ilqr_impl.hpp"
#include "sasc/impl/lqr_impl.hpp"
#include "sasc/impl/monte_carlo_impl.hpp"
#include "sasc/impl/mpc_impl.hpp"
#include "sasc/impl/noise_impl.hpp"
#include "sasc/impl/problem_impl.hpp"
#include "sasc/impl/sasc_impl.hpp"

/// Explicit instantiations of every solver template for `Model` (at namespace scope, outside any namespace).
#define SASC_INSTANTIATE(Model)                                                                                \
  namespace sasc {                                                                                             \
  template class NoiseModel<Model>;                                                                            \
  template struct NoiseDraw<Model>;                                                                            \
  template void simulate<Model>(const Model&, const Model::MatXX&, const NoiseDraw<Model>&,                    \
                                const Eigen::Ref<const Eigen::VectorXd>&, Trajectory<Model::State>&,           \
                                Trajectory<Model::Output>&);                                                   \
  template LqrSolution<Model> solve_dare<Model>(const Model::MatXX&, const Model::MatXU&, const Model::MatXX&, \
                                                const Model::MatUU&, double, int);                             \
  template FiniteHorizonLqr<Model> solve_finite_horizon<Model>(const Model::MatXX&, const Model::MatXU&,       \
                                                               const Model::MatXX&, const Model::MatUU&,       \
                                                               const Model::MatXX&, int);                      \
  template LqrSolution<Model> equilibrium_lqr<Model>(const Model&, const Model::MatXX&, const Model::MatUU&,   \
                                                     bool);                                                    \
  template void validate_problem<Model>(const SascProblem<Model>&);                                            \
  template class Estimator<Model>;                                                                             \
  template EstimateRun<Model> run_estimator<Model>(const Model&, Estimator<Model>&, const Model::State&,       \
                                                   const Trajectory<Model::Output>&, const Eigen::VectorXd&,   \
                                                   const GainSequence&, double, int, double,                   \
                                                   const InterruptCheck&, InitialEstimate);                    \
  template struct SascPass<Model>;                                                                             \
  template class SascSolver<Model>;                                                                            \
  template class IlqrSolver<Model>;                                                                            \
  template MonteCarloResult<Model> run_monte_carlo<Model>(const SascProblem<Model>&, const AffinePolicy<Model>&, \
                                                          const MonteCarloSettings&);                          \
  template class MpcController<Model>;                                                                         \
  template MonteCarloResult<Model> run_monte_carlo<Model>(const SascProblem<Model>&,                           \
                                                          const MpcController<Model>&,                         \
                                                          const MonteCarloSettings&);                          \
  }
