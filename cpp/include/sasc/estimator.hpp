#pragma once
/// \file estimator.hpp
/// SA state estimation, paper eqs. (29)-(32): per time step, gradient steps on the weighted
/// least-squares loss J_sse between the prior xbar(k) and the measurement y(k).

#include <string>
#include <vector>

#include "sasc/memory.hpp"
#include "sasc/model.hpp"
#include "sasc/settings.hpp"
#include "sasc/step_rule.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// The loss of eq. (29), its gradient (30) and one SA step (31) with a chosen step rule.
/// Holds a copy of the model (for h and C) and Adam moments for N + 1 time steps.
template <class Model>
class Estimator {
 public:
  SASC_MODEL_TYPES(Model);
  /// M0 and R_eta must be symmetric positive definite (of the model's sizes) and invertible in
  /// double precision, 1 <= N <= kMaxHorizon, `rule` and `adam` valid; throws
  /// std::invalid_argument naming the parameter.
  Estimator(const Model& model, const MatXX& M0, const MatYY& R_eta, int N, StepRule rule, const AdamParams& adam = {});

  /// The bytes an estimator of horizon N holds beyond its fixed-size members: the Adam moments.
  static double memory_bytes(int N, int nx) noexcept { return trajectory_bytes<State>(2 * (N + 1.0), nx); }
  /// The horizon N: step() takes time indices k = 0..N.
  int horizon() const noexcept { return static_cast<int>(m_.size()) - 1; }

  /// J_sse(xhat) of eq. (29).
  double loss(const State& xhat, const State& xbar, const Output& y) const;
  /// Gradient of J_sse, eq. (30): M0^-1 (xhat - xbar) - C(xhat)' R_eta^-1 (y - h(xhat)).
  State gradient(const State& xhat, const State& xbar, const Output& y) const;
  /// One step of eq. (31) at time k (0 <= k <= horizon(), not checked) and iteration i (i >= 0).
  /// The Newton rule steps towards map_estimate: xhat + a1 (xmap - xhat).
  State step(int k, int i, const State& xhat, const State& xbar, const Output& y, double a1);
  /// The minimiser of J_sse. With a linear output map (the built-in models) it is exact, J_sse
  /// being quadratic in xhat, and formed as W_x xbar + W_y y with the gains W_x = H^-1 M0^-1,
  /// W_y = H^-1 C' R_eta^-1 computed once. Otherwise it is the minimiser with h linearised at the
  /// prior xbar (one Gauss-Newton step from xbar).
  State map_estimate(const State& xbar, const Output& y) const {
    if (linear_) {
      State x = sized<State>(xbar.size());
      x.noalias() = Wx_ * xbar;
      x.noalias() += Wy_ * y;
      return x;
    }
    return gauss_newton(xbar, y);
  }
  /// Forgets the Adam moments.
  void reset() noexcept;
  /// (M0^-1 + C' R^-1 C)^-1: the inverse Hessian of J_sse (C at the equilibrium for a nonlinear h).
  const MatXX& inverse_hessian() const noexcept { return Hinv_; }

 private:
  State gauss_newton(const State& xbar, const Output& y) const;
  Model model_;
  bool linear_;
  MatXX M0inv_, Hinv_, Wx_;
  MatXY Wy_;
  MatYY Rinv_;
  StepRule rule_;
  AdamParams adam_;
  Trajectory<State> m_, s_;
};

/// Estimation alone for given outputs y(0..N) and controls u(0..N-1): the loop of section 3.4
/// restricted to steps 1-4, with the prior xbar(k) = f(xhat(k-1), u(k-1)) (eq. 37), xbar(0) = x0bar.
/// x_hat and x_bar always hold one whole, finite iterate: on divergence the last complete one
/// (x0bar everywhere when the first sweep already failed).
template <class Model>
struct EstimateRun {
  Trajectory<typename Model::State> x_hat, x_bar;
  std::vector<double> dx;  ///< max_k |xhat change| per completed iteration
  /// Iterations started; a message naming "iteration i" (1-based) names the one the run stopped
  /// in, i == iterations. Every iteration but a diverged one completes and adds one entry to dx:
  /// dx.size() == iterations, or iterations - 1 when diverged.
  int iterations = 0;
  bool converged = false;
  bool diverged = false;     ///< an estimate or prior became non-finite or exceeded `explode`
  bool interrupted = false;  ///< `interrupt` returned true
  std::string message;
};

/// Runs the SA estimation of eqs. (29)-(32) alone on measured y and applied u (N nu entries,
/// time-major) until xhat moves less than eps. `initial` sets xhat(0): x0bar (eq. 40, the default)
/// or an SA step on y(0). Throws std::invalid_argument naming the parameter: 1 <= N <=
/// estimator.horizon(), y has N + 1 entries with magnitude <= explode, x0bar and u finite, a valid
/// gain, eps > 0, 1 <= max_iter <= kMaxIterations, explode > 0.
template <class Model>
EstimateRun<Model> run_estimator(const Model& model, Estimator<Model>& estimator, const typename Model::State& x0bar,
                                 const Trajectory<typename Model::Output>& y, const Eigen::VectorXd& u,
                                 const GainSequence& a1, double eps, int max_iter, double explode = 1e10,
                                 const InterruptCheck& interrupt = {}, InitialEstimate initial = InitialEstimate::kPrior);

}  // namespace sasc
