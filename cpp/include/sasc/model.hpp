#pragma once
/// \file model.hpp
/// The model concept: what a plant gives the solvers. SASC (sasc.hpp), the SA estimator
/// (estimator.hpp), the EKF (ekf.hpp), iLQR/DDP (ilqr.hpp), the LQR helpers (lqr.hpp), simulate
/// (noise.hpp) and the Monte Carlo runner (monte_carlo.hpp) are templates written once against it,
/// and explicitly instantiated for each built-in model in one .cpp per plant (cartpole_instances.cpp,
/// ...), in the shape of crocoddyl's action models with the sizes known at compile time.
///
/// A model `M` is a class derived from `ModelTypes<nx, nu, ny>` (sizes fixed at compile time, or
/// Eigen::Dynamic for a model defined at run time, such as a Python one) that provides:
///
///     int nx() const; int nu() const; int ny() const;  // the sizes (equal to kNx, kNu, kNy when fixed)
///     std::string name() const;                          // for messages ("cartpole")
///     State step(const State& x, const Control& u) const;                 // x(k+1) = f(x(k), u(k)), eq. (14)
///     void step_jacobians(const State& x, const Control& u, State& next,  // f, A = df/dx, B = df/du
///                         MatXX& A, MatXU& B) const;
///     Output output(const State& x) const;                                // y = h(x), eq. (20)
///     MatYX output_jacobian(const State& x) const;                        // C(x) = dh/dx
///     bool linear_output() const;  // h(x) = C x with a constant C (the SA estimator's minimiser is
///                                  // then a fixed linear map, formed once); static constexpr for a
///                                  // built-in model, a run-time answer for a run-time one
///     State x_eq() const; Control u_eq() const;  // an equilibrium, f(x_eq, u_eq) = x_eq: the point the
///                                                // stabilised variant's LQR gain linearises about and
///                                                // that the quadratic cost measures deviations from
///
/// and may provide, where it has them (model_* below fall back when it does not):
///
///     void step_pair(const State& xa, const State& xb, const Control& u, State& fa, State& fb) const;
///     void step_pair_jacobians(const State& xa, const State& xb, const Control& u, State& fa, State& fb,
///                              MatXX& Ab, MatXU& Bb) const;  // f at two states under one control (the
///                              // plant and the estimator's prediction), equal to step()/step_jacobians()
///     bool has_curvature() const;  // second derivatives available (for DDP)
///     using Curvature = ...;       // what the second derivatives at one (x, u) are stored as
///     Curvature curvature(const State& x, const Control& u) const;
///     void add_curvature(const Curvature& H, const State& Vx, MatXX& Qxx, MatUX& Qux,
///                        MatUU& Quu) const;  // adds sum_i Vx(i) d2 f_i / d(x,u)2, blockwise
///     bool fallen(const State& x, double limit) const;  // Monte Carlo's "fell" (e.g. |angle| > limit)
///     std::string parameter_names() const;  // "M, m, l, g, tau": named by messages about the model
///
/// Models of fixed size evaluate without allocating; none of the functions may throw for finite
/// inputs except a run-time model's (its errors propagate out of the solver as exceptions).

#include <Eigen/Core>
#include <string>
#include <type_traits>
#include <utility>

#include "sasc/types.hpp"

namespace sasc {

/// The vector and matrix types of a model with nx states, nu controls and ny outputs (each a
/// positive size or Eigen::Dynamic).
template <int NX, int NU, int NY>
struct ModelTypes {
  static constexpr int kNx = NX, kNu = NU, kNy = NY;
  /// True when every size is known at compile time (evaluation then never allocates).
  static constexpr bool kFixedSize = NX != Eigen::Dynamic && NU != Eigen::Dynamic && NY != Eigen::Dynamic;
  using State = Eigen::Matrix<double, NX, 1>;
  using Control = Eigen::Matrix<double, NU, 1>;
  using Output = Eigen::Matrix<double, NY, 1>;
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatXU = Eigen::Matrix<double, NX, NU>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using MatYX = Eigen::Matrix<double, NY, NX>;
  using MatXY = Eigen::Matrix<double, NX, NY>;
  using MatYY = Eigen::Matrix<double, NY, NY>;
};

/// Brings a model's types into a class or function template: `SASC_MODEL_TYPES(Model);`.
#define SASC_MODEL_TYPES(Model)                  \
  using State [[maybe_unused]] = typename Model::State;           \
  using Control [[maybe_unused]] = typename Model::Control;       \
  using Output [[maybe_unused]] = typename Model::Output;         \
  using MatXX [[maybe_unused]] = typename Model::MatXX;           \
  using MatXU [[maybe_unused]] = typename Model::MatXU;           \
  using MatUX [[maybe_unused]] = typename Model::MatUX;           \
  using MatUU [[maybe_unused]] = typename Model::MatUU;           \
  using MatYX [[maybe_unused]] = typename Model::MatYX;           \
  using MatXY [[maybe_unused]] = typename Model::MatXY;           \
  using MatYY [[maybe_unused]] = typename Model::MatYY

/// An uninitialised vector or matrix of type Mat with the given run-time size; a fixed-size type
/// ignores it. (Never `Mat(n)`: for a 1-vector Eigen reads the n as the value.)
template <class Mat>
SASC_ALWAYS_INLINE Mat sized(Eigen::Index rows, Eigen::Index cols = 1) {
  if constexpr (Mat::SizeAtCompileTime == Eigen::Dynamic) {
    return Mat(rows, cols);
  } else {
    return Mat();
  }
}

namespace detail {
template <class M, class = void>
struct HasStepPair : std::false_type {};
template <class M>
struct HasStepPair<M, std::void_t<decltype(std::declval<const M&>().step_pair(
                          std::declval<const typename M::State&>(), std::declval<const typename M::State&>(),
                          std::declval<const typename M::Control&>(), std::declval<typename M::State&>(),
                          std::declval<typename M::State&>()))>> : std::true_type {};
template <class M, class = void>
struct HasStepPairJacobians : std::false_type {};
template <class M>
struct HasStepPairJacobians<M, std::void_t<decltype(std::declval<const M&>().step_pair_jacobians(
                                   std::declval<const typename M::State&>(), std::declval<const typename M::State&>(),
                                   std::declval<const typename M::Control&>(), std::declval<typename M::State&>(),
                                   std::declval<typename M::State&>(), std::declval<typename M::MatXX&>(),
                                   std::declval<typename M::MatXU&>()))>> : std::true_type {};
template <class M, class = void>
struct HasCurvature : std::false_type {};
template <class M>
struct HasCurvature<M, std::void_t<decltype(std::declval<const M&>().has_curvature())>> : std::true_type {};
template <class M, class = void>
struct HasParameterNames : std::false_type {};
template <class M>
struct HasParameterNames<M, std::void_t<decltype(std::declval<const M&>().parameter_names())>> : std::true_type {};
template <class M, class = void>
struct HasFallen : std::false_type {};
template <class M>
struct HasFallen<M, std::void_t<decltype(std::declval<const M&>().fallen(std::declval<const typename M::State&>(),
                                                                           0.0))>> : std::true_type {};
}  // namespace detail

/// f at xa and at xb under the same control (outputs may alias inputs): the model's paired
/// evaluation where it has one, two calls of step() otherwise.
template <class Model>
SASC_ALWAYS_INLINE void model_step_pair(const Model& model, const typename Model::State& xa,
                                        const typename Model::State& xb, const typename Model::Control& u,
                                        typename Model::State& fa, typename Model::State& fb) {
  if constexpr (detail::HasStepPair<Model>::value) {
    model.step_pair(xa, xb, u, fa, fb);
  } else {
    typename Model::State a = model.step(xa, u), b = model.step(xb, u);
    fa = std::move(a);
    fb = std::move(b);
  }
}

/// f at xa, and f with its Jacobians at xb, under the same control (outputs may alias inputs).
template <class Model>
SASC_ALWAYS_INLINE void model_step_pair_jacobians(const Model& model, const typename Model::State& xa,
                                                  const typename Model::State& xb, const typename Model::Control& u,
                                                  typename Model::State& fa, typename Model::State& fb,
                                                  typename Model::MatXX& Ab, typename Model::MatXU& Bb) {
  if constexpr (detail::HasStepPairJacobians<Model>::value) {
    model.step_pair_jacobians(xa, xb, u, fa, fb, Ab, Bb);
  } else {
    typename Model::State a = model.step(xa, u);
    typename Model::State b;
    model.step_jacobians(xb, u, b, Ab, Bb);
    fa = std::move(a);
    fb = std::move(b);
  }
}

/// Whether the model has second derivatives for the DDP backward pass.
template <class Model>
bool model_has_curvature(const Model& model) {
  if constexpr (detail::HasCurvature<Model>::value) return model.has_curvature();
  return false;
}

namespace detail {
struct NoCurvature {};
template <class M, class = void>
struct CurvatureOf {
  using type = NoCurvature;
};
template <class M>
struct CurvatureOf<M, std::void_t<typename M::Curvature>> {
  using type = typename M::Curvature;
};
}  // namespace detail

/// The type a model stores its second derivatives at one point as (an empty one without them).
template <class Model>
using CurvatureOf = typename detail::CurvatureOf<Model>::type;

/// The model's second derivatives at (x, u); nothing for a model without them (the solvers refuse
/// second_order for it before they get here).
template <class Model>
CurvatureOf<Model> model_curvature(const Model& model, const typename Model::State& x,
                                   const typename Model::Control& u) {
  if constexpr (detail::HasCurvature<Model>::value) {
    return model.curvature(x, u);
  } else {
    return {};
  }
}

/// Adds the curvature terms sum_i Vx(i) d2 f_i to the DDP blocks; nothing without second derivatives.
template <class Model>
void model_add_curvature(const Model& model, const CurvatureOf<Model>& H, const typename Model::State& Vx,
                         typename Model::MatXX& Qxx, typename Model::MatUX& Qux, typename Model::MatUU& Quu) {
  if constexpr (detail::HasCurvature<Model>::value) model.add_curvature(H, Vx, Qxx, Qux, Quu);
}

/// The names a message about the model's values names: its parameter_names(), else "the <name> model".
template <class Model>
std::string model_parameter_names(const Model& model) {
  if constexpr (detail::HasParameterNames<Model>::value) {
    return model.parameter_names();
  } else {
    return "the " + model.name() + " model";
  }
}

/// Monte Carlo's "fell" test; false for a model without one.
template <class Model>
SASC_ALWAYS_INLINE bool model_fallen(const Model& model, const typename Model::State& x, double limit) {
  if constexpr (detail::HasFallen<Model>::value) return model.fallen(x, limit);
  return false;
}

}  // namespace sasc
