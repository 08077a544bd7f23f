// iLQR / DDP with control bounds (box-DDP) and state bounds (augmented Lagrangian): the optimum
// against its first-order conditions, checked in the test by rolling the model out with its own
// step() and differencing that rollout's cost; the bounds met; the unbounded solve untouched.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include "sasc/box_qp.hpp"
#include "sasc/double_pendulum.hpp"
#include "sasc/dynamic_model.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/paper.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// J of the rollout of u from x0bar, written out here: sum_k 0.5 dx'Q dx + du'R du + 0.5 dx'S dx at N.
/// With multipliers, the Lagrangian: + sum_{k>=1} lam_hi'(x - x_max) + lam_lo'(x_min - x) (finite bounds).
template <class Model>
double rollout_cost(const SascProblem<Model>& p, const Eigen::MatrixXd& S, const Eigen::VectorXd& u,
                    const Trajectory<typename Model::State>* lam_hi = nullptr,
                    const Trajectory<typename Model::State>* lam_lo = nullptr) {
  const int nu = p.model.nu();
  const Eigen::VectorXd xe = p.model.x_eq(), ue = p.model.u_eq();
  typename Model::State x = p.x0bar;
  double J = 0.0;
  for (int k = 0; k <= p.N; ++k) {
    const Eigen::VectorXd dx = Eigen::VectorXd(x) - xe;
    if (lam_hi && k > 0) {
      for (Eigen::Index i = 0; i < x.size(); ++i) {
        if (std::isfinite(p.bounds.x_max(i))) J += (*lam_hi)[k](i) * (x(i) - p.bounds.x_max(i));
        if (std::isfinite(p.bounds.x_min(i))) J += (*lam_lo)[k](i) * (p.bounds.x_min(i) - x(i));
      }
    }
    if (k == p.N) return J + 0.5 * dx.dot(S * dx);
    const typename Model::Control uk = u.segment(Eigen::Index(k) * nu, nu);
    const Eigen::VectorXd du = Eigen::VectorXd(uk) - ue;
    J += 0.5 * dx.dot(Eigen::MatrixXd(p.Q) * dx) + du.dot(Eigen::MatrixXd(p.R) * du);
    x = p.model.step(x, uk);
  }
  return J;
}

/// dJ/dv (or of the Lagrangian with multipliers) by the adjoint of the rollout, in the coordinates
/// u(k) = v(k) - G(k) (x(k) - xbar(k)) around the rollout xbar of u (G: nu x nx gains, one per
/// step, or none for G = 0, dJ/du itself), with each step's Jacobians by central differences of
/// the model's step() (h = 1e-6, local to one step, error about 1e-10). Differences of the whole
/// rollout cannot give it: the open-loop cart-pole amplifies a change of u(0) by about
/// e^(6.5 * 5) over the 5 s horizon, and along the bounded optima the central difference of J in
/// u(0) does not settle for any h in 1e-7..1e-4. When G is zero in the rows of the entries at a
/// bound, the first-order conditions in v are those in u entry by entry (dJ/dv = M' dJ/du with M
/// unit lower triangular, and M's off-diagonal entries reach only free entries, where dJ/du = 0),
/// but a stabilising G keeps the adjoint from amplifying the optimum's residual stationarity
/// error: on the 300-step double pendulum dJ/du is 1.6e-4 at the unbounded optimum (where iLQR's
/// own Q_u is 1e-9) and 2.7e3 at the bounded one (Q_u 3e-9 at the free entries, -6.07 at u(0) at
/// u_max, which the closed-loop difference of J in u(0) confirms: -6.066).
template <class Model>
Eigen::VectorXd adjoint_gradient(const SascProblem<Model>& p, const Eigen::MatrixXd& S, const Eigen::VectorXd& u,
                                 const Trajectory<typename Model::State>* lam_hi = nullptr,
                                 const Trajectory<typename Model::State>* lam_lo = nullptr,
                                 const std::vector<Eigen::MatrixXd>* G = nullptr) {
  using St = typename Model::State;
  using Ct = typename Model::Control;
  const int nu = p.model.nu(), nx = p.model.nx(), N = p.N;
  const double h = 1e-6;
  std::vector<St> x(N + 1);
  x[0] = p.x0bar;
  for (int k = 0; k < N; ++k) x[k + 1] = p.model.step(x[k], Ct(u.segment(Eigen::Index(k) * nu, nu)));
  const Eigen::VectorXd xe = p.model.x_eq(), ue = p.model.u_eq();
  auto multiplier_term = [&](int k) {
    Eigen::VectorXd m = Eigen::VectorXd::Zero(nx);
    if (!lam_hi || k == 0) return m;
    for (int i = 0; i < nx; ++i) {
      if (std::isfinite(p.bounds.x_max(i))) m(i) += (*lam_hi)[k](i);
      if (std::isfinite(p.bounds.x_min(i))) m(i) -= (*lam_lo)[k](i);
    }
    return m;
  };
  Eigen::VectorXd lam = S * (Eigen::VectorXd(x[N]) - xe) + multiplier_term(N);  // dJ/dx(N)
  Eigen::VectorXd g(u.size());
  for (int k = N - 1; k >= 0; --k) {
    const Ct uk = u.segment(Eigen::Index(k) * nu, nu);
    Eigen::MatrixXd A(nx, nx), B(nx, nu);
    for (int j = 0; j < nx; ++j) {
      St xp = x[k], xm = x[k];
      xp(j) += h;
      xm(j) -= h;
      A.col(j) = (Eigen::VectorXd(p.model.step(xp, uk)) - Eigen::VectorXd(p.model.step(xm, uk))) / (2 * h);
    }
    for (int j = 0; j < nu; ++j) {
      Ct up = uk, um = uk;
      up(j) += h;
      um(j) -= h;
      B.col(j) = (Eigen::VectorXd(p.model.step(x[k], up)) - Eigen::VectorXd(p.model.step(x[k], um))) / (2 * h);
    }
    const Eigen::VectorXd gk = 2.0 * Eigen::MatrixXd(p.R) * (Eigen::VectorXd(uk) - ue) + B.transpose() * lam;
    g.segment(Eigen::Index(k) * nu, nu) = gk;
    lam = Eigen::MatrixXd(p.Q) * (Eigen::VectorXd(x[k]) - xe) + multiplier_term(k) + A.transpose() * lam;
    if (G) lam -= (*G)[k].transpose() * gk;  // x(k) also moves u(k), by -G(k)
  }
  return g;
}

struct KktReport {
  int free = 0, at_upper = 0, at_lower = 0;
  double worst = 0.0;  ///< the largest breach, relative to the gradient's scale
};

/// The first-order conditions entry by entry: free with g = 0, at u_max with g <= 0, at u_min with g >= 0.
template <class Model>
KktReport check_kkt(const SascProblem<Model>& p, const Eigen::VectorXd& u, const Eigen::VectorXd& g) {
  const int nu = p.model.nu();
  KktReport r;
  const double scale = std::max(1.0, g.cwiseAbs().maxCoeff());
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    const double lo = p.bounds.u_min(i % nu), hi = p.bounds.u_max(i % nu);
    const double at = 1e-9 * std::max(1.0, std::abs(u(i)));
    double breach;
    if (u(i) >= hi - at) {
      ++r.at_upper;
      breach = std::max(0.0, g(i));
    } else if (u(i) <= lo + at) {
      ++r.at_lower;
      breach = std::max(0.0, -g(i));
    } else {
      ++r.free;
      breach = std::abs(g(i));
    }
    r.worst = std::max(r.worst, breach / scale);
  }
  return r;
}

/// Multipliers of the last inner solve's optimum: max(0, lambda + rho c) at the returned x.
template <class Model>
void effective_multipliers(const IlqrSolver<Model>& s, Trajectory<typename Model::State>& hi,
                           Trajectory<typename Model::State>& lo) {
  const auto& b = s.problem().bounds;
  hi = s.multipliers_upper();
  lo = s.multipliers_lower();
  for (std::size_t k = 1; k < hi.size(); ++k)
    for (Eigen::Index i = 0; i < hi[k].size(); ++i) {
      if (std::isfinite(b.x_max(i))) hi[k](i) = std::max(0.0, hi[k](i) + s.penalty() * (s.x()[k](i) - b.x_max(i)));
      if (std::isfinite(b.x_min(i))) lo[k](i) = std::max(0.0, lo[k](i) + s.penalty() * (b.x_min(i) - s.x()[k](i)));
    }
}

using Problem = SascProblem<CartPole>;
using Solver = IlqrSolver<CartPole>;

/// The unconstrained optimum's largest |u| (12.9 N on the paper's problem).
double unconstrained_max_force() {
  Solver s(paper_problem());
  EXPECT_EQ(s.solve(), SascStatus::kConverged) << s.message();
  return s.u().cwiseAbs().maxCoeff();
}

/// A force limit of about half the unconstrained optimum's largest |u|.
Problem force_limited() {
  Problem p = paper_problem();
  const double limit = std::round(0.5 * unconstrained_max_force());
  p.bounds.u_min(0) = -limit;
  p.bounds.u_max(0) = limit;
  return p;
}

/// The cart's velocity held to 1 m/s; unconstrained it reaches 1.95 m/s on the paper's problem.
Problem track_limited(Problem p = paper_problem()) {
  p.bounds.x_max(3) = 1.0;
  return p;
}

/// The checks every bounded optimum must pass: converged, the counting rule, the bounds met, cost()
/// equal to the test's own rollout, the KKT conditions by differences of that rollout (with the
/// state bounds' multipliers in the Lagrangian). Returns the KKT split for the caller to inspect.
template <class Model>
KktReport expect_bounded_optimum(const IlqrSolver<Model>& s, double kkt_tol = 1e-6) {
  const SascProblem<Model>& p = s.problem();
  EXPECT_EQ(s.status(), SascStatus::kConverged) << s.message();
  EXPECT_EQ(static_cast<int>(s.cost_history().size()), s.iterations() + 1) << s.message();
  EXPECT_EQ(s.cost(), s.cost_history().back());
  const Eigen::MatrixXd S = p.S;
  EXPECT_NEAR(s.cost(), rollout_cost(p, S, s.u()), 1e-12 * s.cost());
  EXPECT_EQ(s.control_violation(), 0.0);  // control bounds are met exactly, by projection
  EXPECT_LE(s.state_violation(), 1e-7);   // constraints.tol
  // The returned x is the rollout of the returned u.
  typename Model::State x = p.x0bar;
  for (int k = 0; k < p.N; ++k) x = p.model.step(x, typename Model::Control(s.u().segment(k * p.model.nu(), p.model.nu())));
  EXPECT_LT((x - s.x()[p.N]).cwiseAbs().maxCoeff(), 1e-12);
  // The coordinates of adjoint_gradient: the solver's feedback gains (any stabilising gains would
  // do), with the rows of the entries at a bound (check_kkt's rule) zeroed here.
  std::vector<Eigen::MatrixXd> G(p.N);
  const int nu = p.model.nu();
  for (int k = 0; k < p.N; ++k) {
    G[k] = s.K()[k];
    for (int j = 0; j < nu; ++j) {
      const double uj = s.u()(k * nu + j), at = 1e-9 * std::max(1.0, std::abs(uj));
      if (uj >= p.bounds.u_max(j) - at || uj <= p.bounds.u_min(j) + at) G[k].row(j).setZero();
    }
  }
  Eigen::VectorXd g;
  Trajectory<typename Model::State> hi, lo;
  if (p.bounds.has_state_bounds()) {
    effective_multipliers(s, hi, lo);
    // Complementarity: a positive multiplier only where its bound is (within tol) active.
    for (int k = 1; k <= p.N; ++k)
      for (Eigen::Index i = 0; i < hi[k].size(); ++i) {
        if (hi[k](i) > 1e-8) EXPECT_GT(s.x()[k](i), p.bounds.x_max(i) - 1e-6) << "k = " << k << ", i = " << i;
        if (lo[k](i) > 1e-8) EXPECT_LT(s.x()[k](i), p.bounds.x_min(i) + 1e-6) << "k = " << k << ", i = " << i;
      }
    g = adjoint_gradient(p, S, s.u(), &hi, &lo, &G);
  } else {
    g = adjoint_gradient(p, S, s.u(), nullptr, nullptr, &G);
  }
  const KktReport r = check_kkt(p, s.u(), g);
  EXPECT_LT(r.worst, kkt_tol) << "free " << r.free << ", at u_max " << r.at_upper << ", at u_min " << r.at_lower;
  return r;
}

TEST(BoundsIlqr, ForceLimitBindsAndTheKktConditionsHold) {
  const Problem p = force_limited();
  Solver s(p);
  s.solve();
  const KktReport r = expect_bounded_optimum(s);
  EXPECT_GT(r.at_upper + r.at_lower, 0) << "the force limit does not bind";
  EXPECT_GT(r.free, 0);
  Solver free_solver(paper_problem());
  free_solver.solve();
  EXPECT_GT(s.cost(), free_solver.cost());  // the unconstrained optimum is infeasible here
  EXPECT_EQ(s.outer_iterations(), 0);       // no state bounds: no outer loop
}

TEST(BoundsIlqr, TrackLimitBindsAndTheKktConditionsHold) {
  const Problem p = track_limited();
  Solver s(p);
  s.solve();
  expect_bounded_optimum(s);
  // Binds: some x_cart_dot(k) at the bound, with a positive multiplier.
  int active = 0;
  for (int k = 1; k <= p.N; ++k) active += s.x()[k](3) > 1.0 - 1e-6;
  EXPECT_GT(active, 0);
  EXPECT_GT(s.outer_iterations(), 1);
  Solver free_solver(paper_problem());
  free_solver.solve();
  EXPECT_GT(s.cost(), free_solver.cost());
}

/// The track held to |x_cart| <= 1.1 m; unconstrained the cart backs to -1.142 m from x_cart(0) = -1
/// on the paper's problem, so only the lower end binds.
Problem track_ends(Problem p = paper_problem()) {
  p.bounds.x_min(2) = -1.1;
  p.bounds.x_max(2) = 1.1;
  return p;
}

/// The track's ends: converged, the KKT conditions, the lower end active with a positive multiplier.
void expect_track_end_binds(const Solver& s) {
  expect_bounded_optimum(s);
  Trajectory<State> hi, lo;
  effective_multipliers(s, hi, lo);
  int active = 0;
  for (int k = 1; k <= s.problem().N; ++k) active += s.x()[k](2) < -1.1 + 1e-6 && lo[k](2) > 0.0;
  EXPECT_GT(active, 0);
  for (int k = 1; k <= s.problem().N; ++k) EXPECT_EQ(hi[k](2), 0.0) << "k = " << k;  // the far end never binds
  Solver free_solver(paper_problem());
  free_solver.solve();
  EXPECT_GT(s.cost(), free_solver.cost());
}

TEST(BoundsIlqr, TrackEndsBindAndTheKktConditionsHold) {
  for (bool second_order : {false, true}) {
    IlqrSettings st;
    st.second_order = second_order;
    Solver s(track_ends(), st);
    s.solve();
    expect_track_end_binds(s);
  }
}

TEST(BoundsIlqr, ForceLimitAndTrackEndsTogether) {
  for (bool second_order : {false, true}) {
    IlqrSettings st;
    st.second_order = second_order;
    Solver s(track_ends(force_limited()), st);
    s.solve();
    expect_track_end_binds(s);
    const KktReport r = check_kkt(s.problem(), s.u(), adjoint_gradient(s.problem(), s.problem().S, s.u()));
    EXPECT_GT(r.at_upper + r.at_lower, 0) << "the force limit does not bind";
    // Dearer than either limit alone.
    Solver force_only(force_limited(), st), track_only(track_ends(), st);
    force_only.solve();
    track_only.solve();
    EXPECT_GT(s.cost(), force_only.cost());
    EXPECT_GT(s.cost(), track_only.cost());
  }
}

TEST(BoundsIlqr, ForceAndTrackLimitsTogether) {
  const Problem p = track_limited(force_limited());
  Solver s(p);
  s.solve();
  const KktReport r = expect_bounded_optimum(s);
  EXPECT_GT(r.at_upper + r.at_lower, 0);
}

TEST(BoundsIlqr, SecondOrderDdpFindsTheSameBoundedOptimum) {
  // constraints.tol 1e-10 rather than the default 1e-7: each augmented Lagrangian result meets the
  // state bounds only to that tolerance, and GN and DDP stop at different (lambda, rho), so at 1e-7
  // their controls differ by up to 1.7e-7 (measured, cart speed <= 1 m/s) although each is within
  // about that of the optimum; at 1e-10 both are within 1e-8 of it.
  for (const Problem& p : {force_limited(), track_limited(), track_limited(force_limited()), track_ends(),
                           track_ends(force_limited())}) {
    IlqrSettings gn_settings, ddp_settings;
    gn_settings.constraints.tol = ddp_settings.constraints.tol = 1e-10;
    ddp_settings.second_order = true;
    SCOPED_TRACE(p.bounds.has_state_bounds() ? (p.bounds.has_control_bounds() ? "state and control bounds" : "state bounds")
                                             : "control bounds");
    Solver gn(p, gn_settings), ddp(p, ddp_settings);
    gn.solve();
    ddp.solve();
    expect_bounded_optimum(ddp);
    EXPECT_NEAR(ddp.cost(), gn.cost(), 1e-8 * gn.cost());
    // 1e-6, not 1e-8: Gauss-Newton stops where J no longer resolves its steps. Measured on the
    // force limit (no state bounds, so not the tolerance above): the same active set, the same J to
    // 1e-15, u 4.4e-7 apart at k = 8 next to the saturated arcs, where DDP's closed-loop gradient is
    // 4e-8 and GN's 1.7e-6 (GN with tol 1e-13 moves 1.8e-9); a step of 4e-7 along a gradient
    // of 1.7e-6 changes J by 7e-13, below its rounding. The same limit as the far bounds' 6.8e-8
    // in InfiniteBoundsAreBitIdenticalToNone.
    EXPECT_LT(test::rel_err(ddp.u(), gn.u()), 1e-6);
  }
}

TEST(BoundsIlqr, DoublePendulumWithAForceLimit) {
  using Dp = DoublePendulumCart;
  SascProblem<Dp> p;
  p.model = Dp();
  p.N = 300;
  p.x0bar << -0.5, 0.05, -0.05, 0.0, 0.0, 0.0;
  p.Q = Eigen::Matrix<double, 6, 1>(100.0, 10.0, 10.0, 1.0, 1.0, 1.0).asDiagonal();
  p.R(0, 0) = 0.1;
  p.S_from_dare = true;
  IlqrSolver<Dp> free_solver(p);
  ASSERT_EQ(free_solver.solve(), SascStatus::kConverged) << free_solver.message();
  const double limit = 0.5 * free_solver.u().cwiseAbs().maxCoeff();
  p.bounds.u_min(0) = -limit;
  p.bounds.u_max(0) = limit;
  IlqrSolver<Dp> s(p);
  s.solve();
  const KktReport r = expect_bounded_optimum(s);
  EXPECT_GT(r.at_upper + r.at_lower, 0);
  EXPECT_GT(s.cost(), free_solver.cost());
}

/// Every array and number of two solves compared exactly.
void expect_identical(const Solver& a, const Solver& b, bool same_message) {
  EXPECT_EQ(a.status(), b.status());
  EXPECT_EQ(a.iterations(), b.iterations());
  EXPECT_EQ(a.cost(), b.cost());
  EXPECT_EQ(a.cost_history(), b.cost_history());
  EXPECT_TRUE(a.u() == b.u());
  for (std::size_t k = 0; k < a.x().size(); ++k) EXPECT_TRUE(a.x()[k] == b.x()[k]) << "x, k = " << k;
  for (std::size_t k = 0; k < a.K().size(); ++k) EXPECT_TRUE(a.K()[k] == b.K()[k]) << "K, k = " << k;
  if (same_message) EXPECT_EQ(a.message(), b.message());
}

TEST(BoundsIlqr, InfiniteBoundsAreBitIdenticalToNone) {
  for (bool second_order : {false, true}) {
    IlqrSettings st;
    st.second_order = second_order;
    Problem none = paper_problem();
    Problem inf = none;
    inf.bounds.u_min(0) = -kInf;
    inf.bounds.u_max(0) = kInf;
    inf.bounds.x_min = State::Constant(-kInf);
    inf.bounds.x_max = State::Constant(kInf);
    Solver a(none, st), b(inf, st);
    a.solve();
    b.solve();
    expect_identical(a, b, true);
    // Finite bounds that no iterate meets change nothing either: until a bound is met the
    // iteration is the unbounded one (the strict acceptance and the low-gain starts wait for it).
    Problem far = none;
    far.bounds.u_min(0) = -1e6;
    far.bounds.u_max(0) = 1e6;
    far.bounds.x_min = State::Constant(-1e6);
    far.bounds.x_max = State::Constant(1e6);
    Solver c(far, st);
    c.solve();
    EXPECT_EQ(c.status(), SascStatus::kConverged) << c.message();
    expect_identical(a, c, false);  // the message names the bounds' tolerance
    EXPECT_EQ(c.outer_iterations(), 1);
  }
}

TEST(BoundsIlqr, RepeatedBoundedSolvesAreBitIdentical) {
  Solver s(track_limited(force_limited()));
  s.solve();
  const Eigen::VectorXd u = s.u();
  const std::vector<double> h = s.cost_history();
  s.solve();
  EXPECT_TRUE(s.u() == u);
  EXPECT_EQ(s.cost_history(), h);
}

TEST(BoundsIlqr, InitialStateOutsideTheStateBoundsIsRefusedByName) {
  Problem p = paper_problem();
  p.bounds.x_min(2) = -0.5;  // x0bar's cart position is -1
  const std::string m = test::message_of([&] { Solver s(p); });
  EXPECT_EQ(m.rfind("x0", 0), 0u) << m;
  Solver s(track_limited());
  const std::string m2 = test::message_of([&] { s.set_initial_state(State(0.0, 0.0, 0.0, 2.0)); });
  EXPECT_EQ(m2.rfind("x0", 0), 0u) << m2;
}

TEST(BoundsIlqr, OutOfOuterIterationsSaysSoWithTheViolation) {
  IlqrSettings st;
  st.constraints.max_outer = 1;  // one inner solve with lambda = 0, rho = 1: the bound is not met
  Solver s(track_limited(), st);
  EXPECT_EQ(s.solve(), SascStatus::kMaxIterations);
  EXPECT_GT(s.state_violation(), st.constraints.tol);
  EXPECT_NE(s.message().find("max_outer = 1"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("violated by"), std::string::npos) << s.message();
  EXPECT_EQ(static_cast<int>(s.cost_history().size()), s.iterations() + 1);
  IlqrSettings few;
  few.max_iter = 3;
  Solver t(track_limited(), few);
  EXPECT_EQ(t.solve(), SascStatus::kMaxIterations);
  EXPECT_NE(t.message().find("max_iter = 3"), std::string::npos) << t.message();
  EXPECT_NE(t.message().find("violated by"), std::string::npos) << t.message();
}

TEST(BoundsIlqr, InfeasibleStartingControlsAreClamped) {
  const Problem p = force_limited();
  // u = 100 clamped is u = 6 N throughout: the pendulum falls, and Gauss-Newton reaches a
  // local optimum (J = 2939, the pendulum swung round) where its neglected curvature is large, so it
  // converges linearly there (measured: 245 iterations to tol, the distance in J shrinking by
  // about 0.96 per iteration after iteration 40; DDP from GN's iterate 40 takes 5). The default
  // max_iter = 200 is too few for that rate, not a sign of a fault.
  IlqrSettings st;
  st.max_iter = 1000;
  Solver s(p, st);
  const Eigen::VectorXd wild = Eigen::VectorXd::Constant(p.N, 100.0);
  s.solve(&wild);
  expect_bounded_optimum(s);  // a local optimum: not necessarily the one from the LQR start
}

/// The box QP against every active set: the unique point that is the minimiser on its face and
/// satisfies the multipliers' signs.
TEST(BoundsIlqr, BoxQpMatchesAnEnumerationOfActiveSets) {
  using Vec = Eigen::Matrix<double, 3, 1>;
  using Mat = Eigen::Matrix<double, 3, 3>;
  std::mt19937_64 gen(7);
  std::normal_distribution<double> nd;
  int clamped_cases = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Mat L;
    for (int i = 0; i < 9; ++i) L(i) = nd(gen);
    const Mat H = L * L.transpose() + 0.1 * Mat::Identity();
    Vec q, lo, hi;
    for (int i = 0; i < 3; ++i) {
      q(i) = 3.0 * nd(gen);
      lo(i) = -std::abs(nd(gen));
      hi(i) = trial % 4 == 0 && i == 1 ? kInf : std::abs(nd(gen));
    }
    // Enumerate: each entry free, at lo or at hi.
    Vec best = Vec::Constant(NAN);
    int found = 0;
    for (int code = 0; code < 27; ++code) {
      int c = code;
      int state[3];
      for (int i = 0; i < 3; ++i, c /= 3) state[i] = c % 3;  // 0 free, 1 lo, 2 hi
      Vec z = Vec::Zero();
      bool ok = true;
      for (int i = 0; i < 3; ++i) {
        if (state[i] == 1) z(i) = lo(i);
        if (state[i] == 2) z(i) = hi(i);
        if (!std::isfinite(z(i))) ok = false;
      }
      if (!ok) continue;
      // Free entries: H_FF z_F = -(q_F + H_FC z_C).
      Eigen::MatrixXd Hff(0, 0);
      std::vector<int> F;
      for (int i = 0; i < 3; ++i)
        if (state[i] == 0) F.push_back(i);
      if (!F.empty()) {
        Eigen::MatrixXd A(F.size(), F.size());
        Eigen::VectorXd b(F.size());
        const Vec rhs = -(q + H * z);  // z_F = 0 here
        for (std::size_t a = 0; a < F.size(); ++a) {
          b(a) = rhs(F[a]);
          for (std::size_t bb = 0; bb < F.size(); ++bb) A(a, bb) = H(F[a], F[bb]);
        }
        const Eigen::VectorXd zf = A.llt().solve(b);
        for (std::size_t a = 0; a < F.size(); ++a) z(F[a]) = zf(a);
      }
      const Vec g = q + H * z;
      for (int i = 0; i < 3; ++i) {
        if (state[i] == 0 && (z(i) < lo(i) || z(i) > hi(i))) ok = false;
        if (state[i] == 1 && g(i) < 0.0) ok = false;
        if (state[i] == 2 && g(i) > 0.0) ok = false;
      }
      if (ok) {
        ++found;
        best = z;
      }
    }
    ASSERT_EQ(found, 1) << "trial " << trial;  // strictly convex: one KKT point
    Vec z = Vec::Zero();
    BoxQpFace<Vec, Mat> face;
    ASSERT_TRUE(solve_box_qp(H, q, lo, hi, z, face));
    EXPECT_LT((z - best).cwiseAbs().maxCoeff(), 1e-12 * std::max(1.0, best.cwiseAbs().maxCoeff())) << "trial " << trial;
    clamped_cases += face.free.sum() < 3.0;
    // The factor solves the free block: free rows of llt.solve(H e_j) are e_j's for free j.
    for (int j = 0; j < 3; ++j) {
      if (face.free(j) == 0.0) continue;
      const Vec col = face.llt.solve(Vec(face.free.cwiseProduct(H.col(j))));
      EXPECT_LT((col - Vec::Unit(j)).cwiseAbs().maxCoeff(), 1e-10);
    }
  }
  EXPECT_GT(clamped_cases, 50);
}

/// Two inputs (the box QP path of the backward pass): a linear model, each input limited.
TEST(BoundsIlqr, TwoInputLinearModelWithControlBounds) {
  Eigen::MatrixXd A(3, 3), B(3, 2), C = Eigen::MatrixXd::Identity(3, 3);
  A << 1.0, 0.1, 0.0, 0.2, 1.05, 0.1, 0.0, 0.0, 0.98;
  B << 0.0, 0.05, 0.1, 0.0, 0.05, 0.1;
  SascProblem<DynamicModel> p{DynamicModel::linear(A, B, C)};
  p.x0bar = Eigen::Vector3d(1.0, -0.5, 0.8);
  p.N = 40;
  p.Q = Eigen::MatrixXd::Identity(3, 3);
  p.R = 0.01 * Eigen::MatrixXd::Identity(2, 2);
  p.S = 10.0 * Eigen::MatrixXd::Identity(3, 3);
  IlqrSolver<DynamicModel> free_solver(p);
  ASSERT_EQ(free_solver.solve(), SascStatus::kConverged) << free_solver.message();
  const Eigen::Map<const Eigen::MatrixXd> U(free_solver.u().data(), 2, p.N);
  p.bounds.u_min = -0.4 * U.rowwise().maxCoeff().cwiseAbs().cwiseMax(U.rowwise().minCoeff().cwiseAbs());
  p.bounds.u_max = Eigen::Vector2d(kInf, 0.4 * U.row(1).cwiseAbs().maxCoeff());
  IlqrSolver<DynamicModel> s(p);
  s.solve();
  const KktReport r = expect_bounded_optimum(s);
  EXPECT_GT(r.at_upper + r.at_lower, 0);
  EXPECT_GT(r.free, 0);
}

}  // namespace
}  // namespace sasc
