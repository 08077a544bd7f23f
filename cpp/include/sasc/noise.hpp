#pragma once
/// \file noise.hpp
/// The stochastic system of paper eqs. (21)-(24): a seeded generator, the noise model, one noise
/// realisation over a horizon, and the simulation x(k+1) = f(x(k), u(k)) + G w(k), y = h(x) + eta.

#include <cstdint>

#include "sasc/cartpole.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// xoshiro256++ seeded through splitmix64; normals by the ziggurat method. Written out so the same
/// seed gives the same numbers on every compiler and standard library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) noexcept;
  std::uint64_t next() noexcept;
  /// Uniform on the open interval (0, 1).
  double uniform() noexcept;
  /// Standard normal.
  double normal() noexcept;

 private:
  std::uint64_t s_[4];
};

/// Covariances and the noise input matrix of eqs. (21)-(24).
struct NoiseParams {
  MatXX G = MatXX::Identity();             ///< process-noise input matrix (not given in the paper)
  MatXX Q_w = 1e-5 * MatXX::Identity();    ///< covariance of w(k), Table 2
  MatYY R_eta = 1e-5 * MatYY::Identity();  ///< covariance of eta(k), Table 2
  MatXX M0 = 0.2 * MatXX::Identity();      ///< covariance of x(0), Table 2
};

/// Validated noise model with the square-root factors used for sampling.
class NoiseModel {
 public:
  /// Throws std::invalid_argument: G finite; Q_w positive semi-definite; R_eta and M0 positive
  /// definite (both are inverted by the estimator, eq. 29).
  explicit NoiseModel(const NoiseParams& params);
  const NoiseParams& params() const noexcept { return p_; }
  State sample_w(Rng& rng) const noexcept;
  Output sample_eta(Rng& rng) const noexcept;
  State sample_x0(const State& x0bar, Rng& rng) const noexcept;

 private:
  NoiseParams p_;
  MatXX Lw_, L0_;
  MatYY Leta_;
};

/// One realisation of the noise over a horizon N: x(0), w(0..N-1), eta(0..N).
struct NoiseDraw {
  State x0 = State::Zero();
  Trajectory<State> w;
  Trajectory<Output> eta;

  /// Sizes w and eta for horizon N; throws std::invalid_argument unless 1 <= N <= kMaxHorizon.
  void resize(int N);
  /// Fills every entry from `rng` in a fixed order: x(0) (when random_x0), then w(k), eta(k) for k = 0..N.
  void draw(const NoiseModel& noise, const State& x0bar, bool random_x0, Rng& rng);
  /// The noise-free realisation: x(0) = x0bar, w = 0, eta = 0.
  void clear(const State& x0bar);
};

/// Open-loop simulation of eqs. (21)-(22) under the control sequence u (size N) with the given
/// noise realisation; writes x (N+1 states) and y (N+1 outputs). Throws std::invalid_argument
/// when the sizes of u, draw.w and draw.eta disagree or u, G or x(0) are not finite. The
/// trajectory is the raw model output: it is not finite when the model overflows (callers check).
void simulate(const CartPole& model, const MatXX& G, const NoiseDraw& draw, const Eigen::Ref<const Eigen::VectorXd>& u,
              Trajectory<State>& x, Trajectory<Output>& y);

}  // namespace sasc
