#pragma once
/// \file problem.hpp
/// Problem (P) of the paper for any model: the plant, the noise of eqs. (21)-(24), the horizon, the
/// initial mean, and the quadratic cost of eqs. (41)-(42) about the model's equilibrium.

#include "sasc/bounds.hpp"
#include "sasc/model.hpp"
#include "sasc/noise.hpp"
#include "sasc/types.hpp"
#include "sasc/validate.hpp"

namespace sasc {

/// L = 0.5 (x - x_eq)'Q(x - x_eq) + (u - u_eq)'R(u - u_eq), eq. (42) (no 1/2 on the control term,
/// as the paper writes it), and phi = 0.5 (x - x_eq)'S(x - x_eq), eq. (41). The one place the cost
/// is written; the solvers that cache Q (x - x_eq) for the costate (SASC) write the same sums.
/// Holds copies (a solver that is moved keeps a valid cost).
template <class Model>
struct QuadraticCost {
  SASC_MODEL_TYPES(Model);
  MatXX Q;
  MatUU R;
  MatXX S;
  State x_eq;
  Control u_eq;

  /// u'Ru of the control's deviation.
  double control(const Control& u) const {
    const Control du = u - u_eq;
    return du.dot(R * du);
  }
  double stage(const State& x, const Control& u) const {
    const State dx = x - x_eq;
    return 0.5 * dx.dot(Q * dx) + control(u);
  }
  double terminal(const State& x) const {
    const State dx = x - x_eq;
    return 0.5 * dx.dot(S * dx);
  }
};

/// The problem every solver takes: SASC (noise and all), iLQR (the noise-free part), Monte Carlo.
template <class Model>
struct SascProblem {
  SASC_MODEL_TYPES(Model);
  Model model;
  NoiseParams<Model> noise;
  // Zeros for fixed-size models (R = 0 is refused: set it), empty for run-time-sized ones;
  // paper_problem() (paper.hpp) gives the cart-pole's Tables 1-2.
  State x0bar = detail::default_scaled_identity<State>(0.0);  ///< mean initial state x0_bar, eq. (24)
  int N = 100;  ///< final time step: controls u(0..N-1), states x(0..N)
  MatXX Q = detail::default_scaled_identity<MatXX>(0.0);  ///< state weight of L, eq. (42)
  MatUU R = detail::default_scaled_identity<MatUU>(0.0);  ///< control weight of L, eq. (42)
  MatXX S = detail::default_scaled_identity<MatXX>(0.0);  ///< terminal weight S(N), eq. (41)
  /// Use the DARE solution P at the model's equilibrium as S (S is then ignored): the Python
  /// layer's S = None, solved once in the solver instead of once more before it.
  bool S_from_dare = false;
  /// Bounds on the applied control and on the state; infinite (none) by default. Empty vectors of
  /// a run-time-sized model are no bounds too (the solvers resize them).
  Bounds<Model> bounds;

  QuadraticCost<Model> cost() const { return {Q, R, S, model.x_eq(), model.u_eq()}; }
  /// Moves x0bar without allocating (for a fixed-size model), checked: shape, finite, within the
  /// state bounds; throws std::invalid_argument naming x0.
  void set_initial_mean(const State& x) {
    require_shape("x0", x, model.nx(), 1);
    require_finite("x0", x);
    bounds.validate(model.nx(), model.nu(), x);
    x0bar = x;
  }
};

/// Checks the model-independent parts against the model's sizes, naming the parameter: x0 (nx,),
/// Q and S (nx, nx) symmetric PSD (S unless S_from_dare), R (nu, nu) symmetric positive definite
/// (for nu = 1: finite and > 0), 1 <= N <= kMaxHorizon, the bounds (Bounds::validate). The noise
/// is checked by NoiseModel.
template <class Model>
void validate_problem(const SascProblem<Model>& problem);

}  // namespace sasc
