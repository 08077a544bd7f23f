#pragma once
/// \file noise.hpp
/// The stochastic system of paper eqs. (21)-(24): a seeded generator, the noise model, one noise
/// realisation over a horizon, and the simulation x(k+1) = f(x(k), u(k)) + G w(k), y = h(x) + eta.

#include <cmath>
#include <cstdint>

#include "sasc/model.hpp"
#include "sasc/types.hpp"

namespace sasc {

namespace detail {

/// Tables of the ziggurat method for the standard normal with 128 layers, in the double-precision
/// form of Doornik (2005, "An improved ziggurat method to generate normal random samples"):
/// x[i] are the layer edges, ratio[i] = x[i+1] / x[i] the fast-path acceptance bounds and
/// f[i] = exp(-x[i]^2 / 2) the density at the edges (for the wedge test).
struct Ziggurat {
  static constexpr int kLayers = 128;
  static constexpr double kR = 3.442619855899;       // start of the tail
  static constexpr double kV = 9.91256303526217e-3;  // area of each layer
  double x[kLayers + 1];
  double ratio[kLayers];
  double f[kLayers + 1];
  Ziggurat();
};
extern const Ziggurat kZiggurat;  ///< built once at load time (noise.cpp)

inline std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
/// The top 53 bits as a double, through a signed integer, which SSE2 converts in one instruction
/// (the value is below 2^53, so the conversion is exact either way).
inline double top53(std::uint64_t bits) noexcept { return static_cast<double>(static_cast<std::int64_t>(bits >> 11)); }

/// One step of xoshiro256++ on its four state words; returns the output.
inline std::uint64_t xoshiro(std::uint64_t& s0, std::uint64_t& s1, std::uint64_t& s2, std::uint64_t& s3) noexcept {
  const std::uint64_t result = rotl(s0 + s3, 23) + s0;
  const std::uint64_t t = s1 << 17;
  s2 ^= s0;
  s3 ^= s1;
  s1 ^= s2;
  s0 ^= s3;
  s2 ^= t;
  s3 = rotl(s3, 45);
  return result;
}

/// The layer (low 7 bits) and the uniform on (-1, 1) (top 53 bits) of one ziggurat draw.
inline int ziggurat_layer(std::uint64_t bits) noexcept { return static_cast<int>(bits & 0x7F); }
inline double ziggurat_u(std::uint64_t bits) noexcept { return 2.0 * ((top53(bits) + 0.5) * 0x1.0p-53) - 1.0; }

/// The ziggurat's fast path (99% of draws): a compare and a multiply. True with z set when the
/// draw `bits` is accepted there; otherwise the tail or a wedge decides (Rng::normal_slow).
inline bool ziggurat_fast(std::uint64_t bits, double& z) noexcept {
  const int i = ziggurat_layer(bits);
  const double u = ziggurat_u(bits);
  if (!(std::abs(u) < kZiggurat.ratio[i])) return false;
  z = u * kZiggurat.x[i];
  return true;
}

}  // namespace detail

/// xoshiro256++ seeded through splitmix64; normals by the ziggurat method. Written out so the same
/// seed gives the same numbers on every compiler and standard library. The generator and the
/// ziggurat's fast path are inline: the Monte Carlo profile showed the calls (about 60
/// instructions per normal) at over a third of an episode.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) noexcept;
  std::uint64_t next() noexcept { return detail::xoshiro(s_[0], s_[1], s_[2], s_[3]); }
  /// Uniform on the open interval (0, 1).
  double uniform() noexcept { return (detail::top53(next()) + 0.5) * 0x1.0p-53; }
  /// Standard normal: the ziggurat's fast path inline, the rest in normal_slow.
  double normal() noexcept {
    const std::uint64_t bits = next();
    double z;
    return detail::ziggurat_fast(bits, z) ? z : normal_slow(bits);
  }
  /// n standard normals into out, the same numbers as n calls of normal(), with the generator's
  /// state held in registers for the whole block (the Monte Carlo profile showed each inline
  /// normal() loading and storing it).
  void normals(double* out, int n) noexcept;

 private:
  /// The rest of the ziggurat for a draw that missed the fast path: the tail, the wedges, and the
  /// redraws after a rejection.
  double normal_slow(std::uint64_t bits) noexcept;
  std::uint64_t s_[4];
};

namespace detail {
/// L with L L' = S for a symmetric positive semi-definite S (eigen-decomposition, so singular S
/// works). Not a template: for every model and size it is the one eigen-solver of the core, compiled
/// once, in validate.cpp beside require_covariance (instantiated per fixed size in each plant's
/// noise unit, it was most of that unit's build).
Eigen::MatrixXd sqrt_factor(const Eigen::MatrixXd& S);

/// s I for a fixed-size matrix type (s e_0 for a vector: used with s = 0); an empty matrix for a run-time-sized one (whose size
/// only the model knows): the defaults of NoiseParams.
template <class Mat>
Mat default_scaled_identity(double s) {
  if constexpr (Mat::SizeAtCompileTime == Eigen::Dynamic) {
    return Mat();
  } else {
    return s * Mat::Identity();
  }
}
}  // namespace detail

/// Covariances and the noise input matrix of eqs. (21)-(24); for fixed-size models the defaults are
/// Table 2's values (G = I, which the paper does not give).
template <class Model>
struct NoiseParams {
  SASC_MODEL_TYPES(Model);
  MatXX G = detail::default_scaled_identity<MatXX>(1.0);       ///< process-noise input matrix (not given in the paper)
  MatXX Q_w = detail::default_scaled_identity<MatXX>(1e-5);    ///< covariance of w(k), Table 2
  MatYY R_eta = detail::default_scaled_identity<MatYY>(1e-5);  ///< covariance of eta(k), Table 2
  MatXX M0 = detail::default_scaled_identity<MatXX>(0.2);      ///< covariance of x(0), Table 2
};

/// Validated noise model with the square-root factors used for sampling.
template <class Model>
class NoiseModel {
 public:
  SASC_MODEL_TYPES(Model);
  /// Throws std::invalid_argument: G finite; Q_w positive semi-definite; R_eta and M0 positive
  /// definite (both are inverted by the estimator, eq. 29); the sizes nx and ny of the model.
  NoiseModel(const NoiseParams<Model>& params, int nx, int ny);
  const NoiseParams<Model>& params() const noexcept { return p_; }
  State sample_w(Rng& rng) const {
    State z = sized<State>(nx_);
    rng.normals(z.data(), nx_);
    return Lw_ * z;
  }
  /// G w(k) through the one factor G L_w, and then eta(k + 1), in one block of nx + ny normals
  /// (the Monte Carlo episodes use it; the SASC draw keeps w itself).
  void sample_Gw_eta(Rng& rng, State& Gw, Output& eta) const {
    if constexpr (Model::kFixedSize) {
      Eigen::Matrix<double, Model::kNx + Model::kNy, 1> z;
      rng.normals(z.data(), Model::kNx + Model::kNy);
      Gw.noalias() = GLw_ * z.template head<Model::kNx>();
      eta.noalias() = Leta_ * z.template tail<Model::kNy>();
    } else {
      Eigen::VectorXd z(nx_ + ny_);
      rng.normals(z.data(), nx_ + ny_);
      Gw.noalias() = GLw_ * z.head(nx_);
      eta.noalias() = Leta_ * z.tail(ny_);
    }
  }
  Output sample_eta(Rng& rng) const {
    Output z = sized<Output>(ny_);
    rng.normals(z.data(), ny_);
    return Leta_ * z;
  }
  State sample_x0(const State& x0bar, Rng& rng) const;

 private:
  NoiseParams<Model> p_;
  int nx_, ny_;
  MatXX Lw_, L0_, GLw_;
  MatYY Leta_;
};

/// One realisation of the noise over a horizon N: x(0), w(0..N-1), eta(0..N).
template <class Model>
struct NoiseDraw {
  SASC_MODEL_TYPES(Model);
  State x0;
  Trajectory<State> w;
  Trajectory<Output> eta;

  /// Sizes w and eta for horizon N and the model's nx, ny; throws std::invalid_argument unless
  /// 1 <= N <= kMaxHorizon.
  void resize(int N, int nx, int ny);
  /// Fills every entry from `rng` in a fixed order: x(0) (when random_x0), then w(k), eta(k) for k = 0..N.
  void draw(const NoiseModel<Model>& noise, const State& x0bar, bool random_x0, Rng& rng);
  /// The noise-free realisation: x(0) = x0bar, w = 0, eta = 0.
  void clear(const State& x0bar);
};

/// Open-loop simulation of eqs. (21)-(22) under the control sequence u (N nu entries, time-major)
/// with the given noise realisation; writes x (N+1 states) and y (N+1 outputs). Throws
/// std::invalid_argument when the sizes of u, draw.w and draw.eta disagree or u, G or x(0) are not
/// finite. The trajectory is the raw model output: it is not finite when the model overflows
/// (callers check).
template <class Model>
void simulate(const Model& model, const typename Model::MatXX& G, const NoiseDraw<Model>& draw,
              const Eigen::Ref<const Eigen::VectorXd>& u, Trajectory<typename Model::State>& x,
              Trajectory<typename Model::Output>& y);

inline void Rng::normals(double* out, int n) noexcept {
  std::uint64_t s0 = s_[0], s1 = s_[1], s2 = s_[2], s3 = s_[3];
  for (int j = 0; j < n; ++j) {
    const std::uint64_t bits = detail::xoshiro(s0, s1, s2, s3);
    if (detail::ziggurat_fast(bits, out[j])) continue;
    s_[0] = s0, s_[1] = s1, s_[2] = s2, s_[3] = s3;
    out[j] = normal_slow(bits);
    s0 = s_[0], s1 = s_[1], s2 = s_[2], s3 = s_[3];
  }
  s_[0] = s0, s_[1] = s1, s_[2] = s2, s_[3] = s3;
}

}  // namespace sasc
