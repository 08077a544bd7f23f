#pragma once
/// \file instances.hpp
/// What the solvers compile for one model, in pieces: one piece per definitions header
/// (`sasc/impl/<piece>_impl.hpp`), so that editing one solver recompiles that solver's units only.
/// Each piece's list below is written once and used two ways:
/// - `SASC_INSTANTIATE_PIECE(piece, Model)`: its explicit instantiation definitions, in the one unit
///   that compiles the piece for Model. For the built-in plants CMake generates that unit
///   (`sasc_add_instances` in cmake/sasc_instances.cmake, one per plant and piece); a model of your
///   own writes the line in a .cpp of its own after including the piece's impl header.
/// - `SASC_EXTERN_INSTANCES(Model)`: explicit instantiation declarations of every piece, written
///   after a plant's class in its header, so that no other unit instantiates them: they are linked
///   from the pieces' units. Declaring a piece that is never compiled is harmless while nothing
///   calls it (the link says so if something does).
///
/// The pieces and what they call in other pieces (the link needs those too; sasc_add_instances
/// adds them): noise, lqr, problem and estimator call none; sasc calls estimator, lqr, noise and
/// problem; ilqr calls lqr and problem; mpc calls sasc and ilqr; monte_carlo (with an affine policy
/// or an MPC controller in the loop) calls estimator, noise, lqr and mpc.

#include <Eigen/Core>

#include "sasc/estimator.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/noise.hpp"
#include "sasc/policy.hpp"
#include "sasc/problem.hpp"
#include "sasc/sasc.hpp"

// Each SASC_PIECE_<piece>(kw, Model) lists its instantiations with `kw` before each: `template`
// (definitions) or `extern template` (declarations). Inside namespace sasc.
#define SASC_PIECE_noise(kw, Model)                                                                    \
  kw class NoiseModel<Model>;                                                                          \
  kw struct NoiseDraw<Model>;                                                                          \
  kw void simulate<Model>(const Model&, const Model::MatXX&, const NoiseDraw<Model>&,                  \
                          const Eigen::Ref<const Eigen::VectorXd>&, Trajectory<Model::State>&,         \
                          Trajectory<Model::Output>&);

#define SASC_PIECE_lqr(kw, Model)                                                                      \
  kw LqrSolution<Model> solve_dare<Model>(const Model::MatXX&, const Model::MatXU&, const Model::MatXX&, \
                                          const Model::MatUU&, double, int);                           \
  kw FiniteHorizonLqr<Model> solve_finite_horizon<Model>(const Model::MatXX&, const Model::MatXU&,     \
                                                         const Model::MatXX&, const Model::MatUU&,     \
                                                         const Model::MatXX&, int);                    \
  kw LqrSolution<Model> equilibrium_lqr<Model>(const Model&, const Model::MatXX&, const Model::MatUU&, bool);

#define SASC_PIECE_problem(kw, Model) kw void validate_problem<Model>(const SascProblem<Model>&);

#define SASC_PIECE_estimator(kw, Model)                                                                \
  kw class Estimator<Model>;                                                                           \
  kw EstimateRun<Model> run_estimator<Model>(const Model&, Estimator<Model>&, const Model::State&,      \
                                             const Trajectory<Model::Output>&, const Eigen::VectorXd&, \
                                             const GainSequence&, double, int, double,                 \
                                             const InterruptCheck&, InitialEstimate);

#define SASC_PIECE_sasc(kw, Model)                                                                     \
  kw struct SascPass<Model>;                                                                           \
  kw class SascSolver<Model>;

#define SASC_PIECE_ilqr(kw, Model) kw class IlqrSolver<Model>;

#define SASC_PIECE_mpc(kw, Model) kw class MpcController<Model>;

#define SASC_PIECE_monte_carlo(kw, Model)                                                              \
  kw MonteCarloResult<Model> run_monte_carlo<Model>(const SascProblem<Model>&, const AffinePolicy<Model>&, \
                                                    const MonteCarloSettings&);                        \
  kw MonteCarloResult<Model> run_monte_carlo<Model>(const SascProblem<Model>&, const MpcController<Model>&, \
                                                    const MonteCarloSettings&);

/// The explicit instantiation definitions of one piece for `Model` (at namespace scope, outside any
/// namespace), in a unit that has included "sasc/impl/<piece>_impl.hpp".
#define SASC_INSTANTIATE_PIECE(piece, Model) \
  namespace sasc {                           \
  SASC_PIECE_##piece(template, Model)        \
  }

/// Every piece's list, in the order of SASC_PIECES in cmake/sasc_instances.cmake.
#define SASC_ALL_PIECES(kw, Model) \
  SASC_PIECE_noise(kw, Model)      \
  SASC_PIECE_lqr(kw, Model)        \
  SASC_PIECE_problem(kw, Model)    \
  SASC_PIECE_estimator(kw, Model)  \
  SASC_PIECE_sasc(kw, Model)       \
  SASC_PIECE_ilqr(kw, Model)       \
  SASC_PIECE_mpc(kw, Model)        \
  SASC_PIECE_monte_carlo(kw, Model)

/// Explicit instantiation declarations of every piece for `Model` (at namespace scope, outside any
/// namespace): no unit that sees them instantiates the solvers for Model.
#define SASC_EXTERN_INSTANCES(Model)        \
  namespace sasc {                          \
  SASC_ALL_PIECES(extern template, Model)   \
  }
