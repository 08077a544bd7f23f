#pragma once
/// \file policy.hpp
/// A control policy on the state estimate: u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)), the sign
/// convention of every gain in sasc (python-control's dlqr, crocoddyl). It covers every solver's
/// result with its gain as the solver reports it: LQR (u_ff = u_eq, K = K_lqr, x_ref = x_eq), SASC
/// stabilized (u_ff = v, K = K_lqr, x_ref = x_eq), SASC open loop (u_ff = u, K = 0) and iLQR
/// (u_ff = u_nom, K = IlqrSolver::K()(k), x_ref = x_nom).
///
/// The Monte Carlo runner (monte_carlo.hpp) takes any policy of this shape: copyable (each worker
/// thread copies the prototype once; a type that declares `static constexpr bool kStateless = true`
/// is shared instead), `void reset()` (called at the start of every episode),
/// `Control operator()(int k, const State& xhat)` and `void validate(int N, int nx, int nu) const`;
/// a policy that solves something per step (MpcController, mpc.hpp) also gives `PolicyCounters
/// counters() const`, which the runner sums over its threads.

#include <Eigen/Core>
#include <stdexcept>
#include <string>

#include "sasc/model.hpp"
#include "sasc/types.hpp"
#include "sasc/validate.hpp"

namespace sasc {

/// What a policy that optimises at every step did, summed over the steps since it was built.
struct PolicyCounters {
  long solves = 0;      ///< inner solves started
  long iterations = 0;  ///< inner iterations, summed over the solves
  long fallbacks = 0;   ///< steps whose control came from the fallback law (the inner solve failed)
  double seconds = 0.0;  ///< wall time inside the policy's calls
  PolicyCounters& operator+=(const PolicyCounters& o) noexcept {
    solves += o.solves;
    iterations += o.iterations;
    fallbacks += o.fallbacks;
    seconds += o.seconds;
    return *this;
  }
};

/// The affine policy u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)), k = 0..N-1 (see the file comment).
template <class Model>
struct AffinePolicy {
  SASC_MODEL_TYPES(Model);
  Eigen::VectorXd u_ff;     ///< feedforward, N nu entries, time-major (u_ff(k nu + j))
  /// Feedback gains, N matrices (nu, nx), applied as u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)).
  Trajectory<MatUX> K;
  Trajectory<State> x_ref;  ///< reference states, N entries

  int horizon() const noexcept { return static_cast<int>(K.size()); }
  /// No state: the Monte Carlo threads share one policy instead of copying it.
  static constexpr bool kStateless = true;
  /// Nothing to forget between episodes.
  void reset() const noexcept {}
  /// The control at step k for the estimate xhat: u_ff(k) - K(k) (xhat - x_ref(k)).
  Control operator()(int k, const State& xhat) const {
    const Eigen::Index nu = K[k].rows();
    if constexpr (Model::kNu == 1) {
      Control u;
      u(0) = u_ff(k) - K[k].row(0).dot(xhat - x_ref[k]);
      return u;
    } else {
      Control u = Eigen::Map<const Control>(u_ff.data() + k * nu, nu);
      u.noalias() -= K[k] * (xhat - x_ref[k]);
      return u;
    }
  }
  /// Throws std::invalid_argument unless all parts have N entries of the model's sizes and are finite.
  void validate(int N, int nx, int nu) const {
    const auto n = [](auto size) { return std::to_string(size); };
    if (static_cast<int>(K.size()) != N) throw std::invalid_argument("policy K must have " + n(N) + " rows, got " + n(K.size()));
    if (u_ff.size() != Eigen::Index(N) * nu)
      throw std::invalid_argument("policy u_ff must have " + n(Eigen::Index(N) * nu) + " entries, got " + n(u_ff.size()));
    if (static_cast<int>(x_ref.size()) != N)
      throw std::invalid_argument("policy x_ref must have " + n(N) + " rows, got " + n(x_ref.size()));
    require_finite("policy u_ff", u_ff);
    for (int k = 0; k < N; ++k) {
      require_shape("policy K", K[k], nu, nx);
      require_shape("policy x_ref", x_ref[k], nx, 1);
      require_finite("policy K", K[k]);
      require_finite("policy x_ref", x_ref[k]);
    }
  }
};

}  // namespace sasc
