#include "sasc/noise.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sasc/validate.hpp"

namespace sasc {

namespace {
std::uint64_t splitmix64(std::uint64_t& s) noexcept {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/// L with L L' = S for a symmetric positive semi-definite S (eigen-decomposition, so singular S works).
template <int n>
Eigen::Matrix<double, n, n> sqrt_factor(const Eigen::Matrix<double, n, n>& S) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, n, n>> es(0.5 * (S + S.transpose()));
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}
}  // namespace

Rng::Rng(std::uint64_t seed) noexcept {
  std::uint64_t s = seed;
  for (auto& word : s_) word = splitmix64(s);
}

namespace detail {

Ziggurat::Ziggurat() {
  double density = std::exp(-0.5 * kR * kR);
  x[0] = kV / density;
  x[1] = kR;
  x[kLayers] = 0.0;
  for (int i = 2; i < kLayers; ++i) {
    x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + density));
    density = std::exp(-0.5 * x[i] * x[i]);
  }
  for (int i = 0; i < kLayers; ++i) ratio[i] = x[i + 1] / x[i];
  for (int i = 0; i <= kLayers; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
}

const Ziggurat kZiggurat;

}  // namespace detail

double Rng::normal_slow(std::uint64_t bits) noexcept {
  // The profile of a Monte Carlo batch showed Box-Muller's log and sincos at over 40% of the time;
  // the ziggurat replaced it. The loop is the whole method; normal() has already tried the fast
  // path for the first `bits`, and trying it again here is harmless.
  const detail::Ziggurat& z = detail::kZiggurat;
  for (;; bits = next()) {
    const int i = detail::ziggurat_layer(bits);
    const double u = detail::ziggurat_u(bits);
    if (std::abs(u) < z.ratio[i]) return u * z.x[i];
    if (i == 0) {  // the tail beyond R (Marsaglia 1964)
      double t, y;
      do {
        t = std::log(uniform()) / detail::Ziggurat::kR;
        y = std::log(uniform());
      } while (-2.0 * y < t * t);
      return u < 0 ? t - detail::Ziggurat::kR : detail::Ziggurat::kR - t;
    }
    // The wedge: accept xx under the density, f(x[i]) < ... < f(x[i+1]) with one exp per test.
    const double xx = u * z.x[i];
    if (z.f[i + 1] + uniform() * (z.f[i] - z.f[i + 1]) < std::exp(-0.5 * xx * xx)) return xx;
  }
}

NoiseModel::NoiseModel(const NoiseParams& params) : p_(params) {
  require_finite("G", p_.G);
  require_covariance("Q_w", p_.Q_w, kNx, false);
  require_covariance("R_eta", p_.R_eta, kNy, true);
  require_covariance("M0", p_.M0, kNx, true);
  Lw_ = sqrt_factor<kNx>(p_.Q_w);
  GLw_ = p_.G * Lw_;
  require_finite("G Q_w G' (its square-root factor G L_w)", GLw_);
  Leta_ = sqrt_factor<kNy>(p_.R_eta);
  L0_ = sqrt_factor<kNx>(p_.M0);
}

State NoiseModel::sample_x0(const State& x0bar, Rng& rng) const noexcept {
  State z;
  for (int i = 0; i < kNx; ++i) z(i) = rng.normal();
  return x0bar + L0_ * z;
}

void NoiseDraw::resize(int N) {
  require_horizon("N", N);
  w.assign(N, State::Zero());
  eta.assign(N + 1, Output::Zero());
}

void NoiseDraw::draw(const NoiseModel& noise, const State& x0bar, bool random_x0, Rng& rng) {
  x0 = random_x0 ? noise.sample_x0(x0bar, rng) : x0bar;
  const int N = static_cast<int>(w.size());
  for (int k = 0; k <= N; ++k) {
    if (k < N) w[k] = noise.sample_w(rng);
    eta[k] = noise.sample_eta(rng);
  }
}

void NoiseDraw::clear(const State& x0bar) {
  x0 = x0bar;
  for (auto& wk : w) wk.setZero();
  for (auto& ek : eta) ek.setZero();
}

void simulate(const CartPole& model, const MatXX& G, const NoiseDraw& draw, const Eigen::Ref<const Eigen::VectorXd>& u,
              Trajectory<State>& x, Trajectory<Output>& y) {
  const int N = static_cast<int>(draw.w.size());
  if (u.size() != N)
    throw std::invalid_argument("u must have shape (" + std::to_string(N) + ",) to match the noise draw, got (" +
                                std::to_string(u.size()) + ",)");
  if (static_cast<int>(draw.eta.size()) != N + 1)
    throw std::invalid_argument("the noise draw's eta must have N + 1 = " + std::to_string(N + 1) + " entries, got " +
                                std::to_string(draw.eta.size()));
  require_finite("u", u);
  require_finite("G", G);
  require_finite("x0", draw.x0);
  x.resize(N + 1);
  y.resize(N + 1);
  x[0] = draw.x0;
  for (int k = 0; k < N; ++k) {
    y[k] = CartPole::output(x[k]) + draw.eta[k];
    x[k + 1] = model.step(x[k], u(k)) + G * draw.w[k];  // eq. (21)
  }
  y[N] = CartPole::output(x[N]) + draw.eta[N];  // eq. (22)
}

}  // namespace sasc
