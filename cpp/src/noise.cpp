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
std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }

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

std::uint64_t Rng::next() noexcept {
  const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

namespace {
/// The top 53 bits as a double: through a signed integer, which SSE2 converts in one instruction
/// (the value is below 2^53, so the conversion is exact either way and the numbers are unchanged).
inline double top53(std::uint64_t bits) noexcept { return static_cast<double>(static_cast<std::int64_t>(bits >> 11)); }
}  // namespace

double Rng::uniform() noexcept { return (top53(next()) + 0.5) * 0x1.0p-53; }

namespace {

/// Tables of the ziggurat method for the standard normal with 128 layers, in the double-precision
/// form of Doornik (2005, "An improved ziggurat method to generate normal random samples"):
/// x_[i] are the layer edges, ratio_[i] = x_[i+1] / x_[i] the fast-path acceptance bounds.
struct Ziggurat {
  static constexpr int kLayers = 128;
  static constexpr double kR = 3.442619855899;             // start of the tail
  static constexpr double kV = 9.91256303526217e-3;        // area of each layer
  double x[kLayers + 1];
  double ratio[kLayers];
  Ziggurat() {
    double f = std::exp(-0.5 * kR * kR);
    x[0] = kV / f;
    x[1] = kR;
    x[kLayers] = 0.0;
    for (int i = 2; i < kLayers; ++i) {
      x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + f));
      f = std::exp(-0.5 * x[i] * x[i]);
    }
    for (int i = 0; i < kLayers; ++i) ratio[i] = x[i + 1] / x[i];
  }
};

/// Built once at load time, so that normal() reads it without a function-local static's guard.
const Ziggurat kZiggurat;

}  // namespace

double Rng::normal() noexcept {
  // The profile of a Monte Carlo batch showed Box-Muller's log and sincos at over 40% of the time;
  // the ziggurat's fast path (99% of draws) is one 64-bit draw, a compare and a multiply.
  const Ziggurat& z = kZiggurat;
  for (;;) {
    const std::uint64_t bits = next();
    const int i = static_cast<int>(bits & 0x7F);
    const double u = 2.0 * ((top53(bits) + 0.5) * 0x1.0p-53) - 1.0;  // (-1, 1)
    if (std::abs(u) < z.ratio[i]) return u * z.x[i];
    if (i == 0) {  // the tail beyond R (Marsaglia 1964)
      double t, y;
      do {
        t = std::log(uniform()) / Ziggurat::kR;
        y = std::log(uniform());
      } while (-2.0 * y < t * t);
      return u < 0 ? t - Ziggurat::kR : Ziggurat::kR - t;
    }
    const double xx = u * z.x[i];
    const double f0 = std::exp(-0.5 * (z.x[i] * z.x[i] - xx * xx));
    const double f1 = std::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - xx * xx));
    if (f1 + uniform() * (f0 - f1) < 1.0) return xx;
  }
}

NoiseModel::NoiseModel(const NoiseParams& params) : p_(params) {
  require_finite("G", p_.G);
  require_covariance("Q_w", p_.Q_w, kNx, false);
  require_covariance("R_eta", p_.R_eta, kNy, true);
  require_covariance("M0", p_.M0, kNx, true);
  Lw_ = sqrt_factor<kNx>(p_.Q_w);
  Leta_ = sqrt_factor<kNy>(p_.R_eta);
  L0_ = sqrt_factor<kNx>(p_.M0);
}

State NoiseModel::sample_w(Rng& rng) const noexcept {
  State z;
  for (int i = 0; i < kNx; ++i) z(i) = rng.normal();
  return Lw_ * z;
}

Output NoiseModel::sample_eta(Rng& rng) const noexcept {
  Output z;
  for (int i = 0; i < kNy; ++i) z(i) = rng.normal();
  return Leta_ * z;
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
