#pragma once
/// \file dynamic_model.hpp
/// A model whose sizes are known at run time only (model.hpp's concept with nx = nu = ny =
/// Eigen::Dynamic): the plant of a Python user (cpp/bindings/bind_dynamic_model.cpp) and the
/// linear model x(k+1) = A x(k) + B u(k), y = C x(k) of any size. Its functions are std::function
/// members; the Jacobians not given are central differences (numeric_jacobians below).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

#include "sasc/instances.hpp"
#include "sasc/model.hpp"

namespace sasc {

/// Largest nx, nu and ny a DynamicModel accepts. An (nx, nx) Jacobian per time step is what the
/// solvers hold, 8 MB at this size: beyond it a horizon of a few hundred steps no longer fits.
inline constexpr long long kMaxModelSize = 1000;

/// Thrown when a model's function fails in a way that is a fact about the model (it returned a
/// result of the wrong size, or, from Python, of the wrong shape or type). The message names the
/// function ("f(x, u) must return ..."); pybind11 turns it into ValueError. A non-finite result
/// is no such failure: the solvers get it as they get a compiled model's overflow, and report it
/// (SASC and iLQR as "diverged"); Python's bound methods (step, jacobians, output,
/// output_jacobian) refuse it with a ModelError that names the function, the entry and the point.
class ModelError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

namespace detail {
/// out = f(x, u): through f(x, u, out) when f writes into an output, else by assignment.
template <class F, class X, class U, class Out>
void call_step(const F& f, const X& x, const U& u, Out& out) {
  if constexpr (std::is_invocable_v<const F&, const X&, const U&, Out&>)
    f(x, u, out);
  else
    out = f(x, u);
}
template <class H, class X, class Out>
void call_output(const H& h, const X& x, Out& out) {
  if constexpr (std::is_invocable_v<const H&, const X&, Out&>)
    h(x, out);
  else
    out = h(x);
}
/// The central-difference step for an entry of magnitude |z|: cbrt(eps) * max(1, |z|), about
/// 6e-6 at |z| <= 1. It balances the truncation error O(h^2) against the rounding error
/// O(eps / h) of the quotient, to about eps^(2/3) = 4e-11 relative for a smooth f.
inline double central_step(double z) noexcept {
  static const double kCbrtEps = std::cbrt(std::numeric_limits<double>::epsilon());
  return kCbrtEps * std::max(1.0, std::abs(z));
}
}  // namespace detail

/// Central differences of f at (x, u): A = df/dx, B = df/du, resized to (n, nx) and (n, nu) for
/// the n entries of f. Entry z_i of x and of u is moved by h_i = cbrt(eps) * max(1, |z_i|) both
/// ways, and the column is (f(z + h_i e_i) - f(z - h_i e_i)) / (z_i^+ - z_i^-), with the difference
/// of the two perturbed entries as rounded (exact in floating point, unlike 2 h_i): 2 (nx + nu)
/// evaluations of f. Works for any model, of fixed or dynamic size: `f` is called as f(x, u, out)
/// when it can be (writing into an output of x's type), else as out = f(x, u); e.g.
///     numeric_jacobians([&](const State& x, const Control& u) { return model.step(x, u); }, x, u, A, B);
/// Throws what f throws (A and B are then unspecified).
template <class F, class X, class U, class MatA, class MatB>
void numeric_jacobians(const F& f, const X& x, const U& u, MatA& A, MatB& B) {
  using XPlain = typename X::PlainObject;
  using UPlain = typename U::PlainObject;
  XPlain xp = x, fp, fm;
  UPlain up = u;
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    const double h = detail::central_step(x(j));
    const double hi = x(j) + h, lo = x(j) - h;
    xp(j) = hi;
    detail::call_step(f, static_cast<const XPlain&>(xp), u, fp);
    xp(j) = lo;
    detail::call_step(f, static_cast<const XPlain&>(xp), u, fm);
    xp(j) = x(j);
    if (j == 0) A.resize(fp.size(), x.size());
    A.col(j) = (fp - fm) / (hi - lo);
  }
  for (Eigen::Index j = 0; j < u.size(); ++j) {
    const double h = detail::central_step(u(j));
    const double hi = u(j) + h, lo = u(j) - h;
    up(j) = hi;
    detail::call_step(f, x, static_cast<const UPlain&>(up), fp);
    up(j) = lo;
    detail::call_step(f, x, static_cast<const UPlain&>(up), fm);
    up(j) = u(j);
    if (j == 0) B.resize(fp.size(), u.size());
    B.col(j) = (fp - fm) / (hi - lo);
  }
}

/// Central differences of the output map h at x: C = dh/dx (ny, nx), with the steps of
/// numeric_jacobians (2 nx evaluations of h). `h` is called as h(x, out) or as out = h(x).
template <class H, class X, class MatC>
void numeric_output_jacobian(const H& h, const X& x, MatC& C) {
  using XPlain = typename X::PlainObject;
  XPlain xp = x;
  Eigen::Matrix<double, Eigen::Dynamic, 1> yp, ym;
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    const double step = detail::central_step(x(j));
    const double hi = x(j) + step, lo = x(j) - step;
    xp(j) = hi;
    detail::call_output(h, static_cast<const XPlain&>(xp), yp);
    xp(j) = lo;
    detail::call_output(h, static_cast<const XPlain&>(xp), ym);
    xp(j) = x(j);
    if (j == 0) C.resize(yp.size(), x.size());
    C.col(j) = (yp - ym) / (hi - lo);
  }
}

/// A model defined at run time: sizes nx, nu, ny chosen at construction, functions held as
/// std::function. It provides all of model.hpp's concept (and fallen()), with the sizes
/// Eigen::Dynamic. Immutable after construction; copies share the functions' targets (copying a
/// Python model copies no Python object, see bind_dynamic_model.cpp).
///
/// Unlike the built-in models, evaluation allocates (the results are heap vectors) and may throw:
/// ModelError when a function returns a result of the wrong size, std::invalid_argument when an
/// argument has the wrong size, and whatever the functions themselves throw (a Python model's
/// Python exceptions, carried as C++ exceptions).
class DynamicModel : public ModelTypes<Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic> {
 public:
  /// x(k+1) = f(x, u), eq. (14), written into `next` (sized nx; never aliases x or u).
  using StepFn = std::function<void(const State& x, const Control& u, State& next)>;
  /// A = df/dx (nx, nx) and B = df/du (nx, nu) at (x, u), written into A and B (sized).
  using JacobiansFn = std::function<void(const State& x, const Control& u, MatXX& A, MatXU& B)>;
  /// y = h(x), eq. (20), written into `y` (sized ny).
  using OutputFn = std::function<void(const State& x, Output& y)>;
  /// C = dh/dx (ny, nx) at x, written into `C` (sized).
  using OutputJacobianFn = std::function<void(const State& x, MatYX& C)>;
  /// Monte Carlo's "fell" test at x for the user's limit.
  using FallenFn = std::function<bool(const State& x, double limit)>;

  /// The model's functions. f and h are required; a Jacobian left empty is computed by central
  /// differences of f or h (numeric_jacobians, numeric_output_jacobian); without `fallen` the
  /// model never falls.
  struct Functions {
    StepFn f;
    OutputFn h;
    JacobiansFn jacobians;
    OutputJacobianFn output_jacobian;
    FallenFn fallen;
  };

  /// How far f(x_eq, u_eq) may be from x_eq, relative to 1 + |x_eq|_inf, for a given equilibrium.
  static constexpr double kEquilibriumTolerance = 1e-8;

  /// Throws std::invalid_argument naming the parameter: nx, nu, ny outside [1, kMaxModelSize];
  /// f or h missing; name empty; `equilibrium` = (x_eq, u_eq) of the wrong sizes, not finite, or
  /// not an equilibrium (|f(x_eq, u_eq) - x_eq|_inf > kEquilibriumTolerance (1 + |x_eq|_inf); f is
  /// evaluated once for this, and what it throws propagates). Without `equilibrium`, x_eq and u_eq
  /// are zeros and not checked (has_equilibrium() is then false): a model used for estimation
  /// only needs none, and a solver that linearises about one can refuse a model without one.
  DynamicModel(long long nx, long long nu, long long ny, Functions functions, std::string name = "dynamic",
               std::optional<std::pair<State, Control>> equilibrium = std::nullopt);

  /// The linear model x(k+1) = A x(k) + B u(k), y = C x(k) with nx = rows of A, nu = columns of B,
  /// ny = rows of C; linear_output() is true and the Jacobians are A, B and C (no differences).
  /// Equilibrium (0, 0). Throws std::invalid_argument naming A, B or C when a size disagrees or an
  /// entry is not finite. Python: sasc.LinearModel(A, B, C).
  static DynamicModel linear(const MatXX& A, const MatXU& B, const MatYX& C, std::string name = "linear");

  int nx() const noexcept { return nx_; }
  int nu() const noexcept { return nu_; }
  int ny() const noexcept { return ny_; }
  const std::string& name() const noexcept { return name_; }

  /// f(x, u), eq. (14).
  State step(const State& x, const Control& u) const;
  /// f, A = df/dx and B = df/du at (x, u); the outputs are resized, and `next` may alias x.
  void step_jacobians(const State& x, const Control& u, State& next, MatXX& A, MatXU& B) const;
  /// h(x), eq. (20).
  Output output(const State& x) const;
  /// C(x) = dh/dx.
  MatYX output_jacobian(const State& x) const;
  /// Whether h(x) = C x with a constant C (true for linear(); a function model cannot know).
  bool linear_output() const noexcept { return linear_output_; }
  /// Whether the Jacobians come from the user (false: central differences).
  bool has_jacobians() const noexcept { return static_cast<bool>(fns_.jacobians); }
  bool has_output_jacobian() const noexcept { return static_cast<bool>(fns_.output_jacobian); }

  const State& x_eq() const noexcept { return x_eq_; }
  const Control& u_eq() const noexcept { return u_eq_; }
  /// Whether (x_eq, u_eq) was given (and checked), rather than the default zeros.
  bool has_equilibrium() const noexcept { return has_equilibrium_; }

  /// The user's predicate, or false without one.
  bool fallen(const State& x, double limit) const { return fns_.fallen ? fns_.fallen(x, limit) : false; }

 private:
  void require_sizes(const State& x, const Control* u) const;
  void eval_f(const State& x, const Control& u, State& next) const;
  void eval_h(const State& x, Output& y) const;

  int nx_, nu_, ny_;
  Functions fns_;
  std::string name_;
  State x_eq_;
  Control u_eq_;
  bool has_equilibrium_ = false;
  bool linear_output_ = false;
};

}  // namespace sasc

// The solvers for DynamicModel are compiled in their own units (cmake/sasc_instances.cmake), not here.
SASC_EXTERN_INSTANCES(sasc::DynamicModel)
