#pragma once
// Definitions of noise.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <stdexcept>
#include <string>

#include "sasc/noise.hpp"
#include "sasc/validate.hpp"

namespace sasc {

template <class Model>
NoiseModel<Model>::NoiseModel(const NoiseParams<Model>& params, int nx, int ny) : p_(params), nx_(nx), ny_(ny) {
  require_shape("G", p_.G, nx, nx);
  require_finite("G", p_.G);
  require_covariance("Q_w", p_.Q_w, nx, false);
  require_covariance("R_eta", p_.R_eta, ny, true);
  require_covariance("M0", p_.M0, nx, true);
  Lw_ = detail::sqrt_factor(p_.Q_w);
  GLw_ = p_.G * Lw_;
  require_finite("G Q_w G' (its square-root factor G L_w)", GLw_);
  Leta_ = detail::sqrt_factor(p_.R_eta);
  L0_ = detail::sqrt_factor(p_.M0);
}

template <class Model>
typename Model::State NoiseModel<Model>::sample_x0(const State& x0bar, Rng& rng) const {
  State z = sized<State>(nx_);
  for (int i = 0; i < nx_; ++i) z(i) = rng.normal();
  return x0bar + L0_ * z;
}

template <class Model>
void NoiseDraw<Model>::resize(int N, int nx, int ny) {
  require_horizon("N", N);
  x0 = State::Zero(nx);
  w.assign(N, State::Zero(nx));
  eta.assign(N + 1, Output::Zero(ny));
}

template <class Model>
void NoiseDraw<Model>::draw(const NoiseModel<Model>& noise, const State& x0bar, bool random_x0, Rng& rng) {
  x0 = random_x0 ? noise.sample_x0(x0bar, rng) : x0bar;
  const int N = static_cast<int>(w.size());
  for (int k = 0; k <= N; ++k) {
    if (k < N) w[k] = noise.sample_w(rng);
    eta[k] = noise.sample_eta(rng);
  }
}

template <class Model>
void NoiseDraw<Model>::clear(const State& x0bar) {
  x0 = x0bar;
  for (auto& wk : w) wk.setZero();
  for (auto& ek : eta) ek.setZero();
}

template <class Model>
void simulate(const Model& model, const typename Model::MatXX& G, const NoiseDraw<Model>& draw,
              const Eigen::Ref<const Eigen::VectorXd>& u, Trajectory<typename Model::State>& x,
              Trajectory<typename Model::Output>& y) {
  using Control = typename Model::Control;
  const int N = static_cast<int>(draw.w.size());
  const int nu = model.nu();
  if (u.size() != Eigen::Index(N) * nu)
    throw std::invalid_argument("u must have " + std::to_string(N) + " x " + std::to_string(nu) +
                                " entries to match the noise draw, got " + std::to_string(u.size()));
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
    y[k] = model.output(x[k]) + draw.eta[k];
    x[k + 1] = model.step(x[k], Control(Eigen::Map<const Control>(u.data() + Eigen::Index(k) * nu, nu))) +
               G * draw.w[k];  // eq. (21)
  }
  y[N] = model.output(x[N]) + draw.eta[N];  // eq. (22)
}

}  // namespace sasc
