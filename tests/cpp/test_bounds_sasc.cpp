// SASC with control and state bounds (the stabilized variant: both by the augmented Lagrangian),
// checked against an independent open-loop rollout of CartPole::step written here: its cost, its
// central-difference gradient dJ/du(k) and state sensitivities dx(j)/du(k), and the KKT conditions
// they give (N = 30, where central differences of the unstable open loop are accurate). On the
// paper's N = 100 the open-loop gradient comes from an unbounded open-loop solver's costate sweep
// (checked against the differences at N = 30), and only the few active state terms are differenced.
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Problem = SascProblem<CartPole>;
using Solver = SascSolver<CartPole>;
const double kInf = std::numeric_limits<double>::infinity();

/// The paper's problem on N = 30 steps: the open-loop sensitivities dx(N)/du(0) of the unstable
/// cart-pole stay small enough for central differences (as in test_sasc's GradientTest).
Problem short_problem() {
  Problem p = paper_problem();
  p.N = 30;
  return p;
}

SascSettings noise_free() {
  SascSettings s;
  s.noise = NoiseMode::kNone;
  return s;
}

/// The open loop from x0bar under the applied controls u, with J of eq. (33) written out.
struct Rollout {
  std::vector<State> x;
  double cost = 0.0;
  /// max_k |x(k)_i|: the peak of state component i along the rollout.
  double peak(int i) const {
    double m = 0.0;
    for (const State& s : x) m = std::max(m, std::abs(s(i)));
    return m;
  }
};
Rollout rollout(const Problem& p, const Eigen::VectorXd& u) {
  Rollout r;
  r.x.assign(p.N + 1, p.x0bar);
  const State x_eq = p.model.x_eq();
  const double u_eq = p.model.u_eq()(0);
  for (int k = 0; k < p.N; ++k) {
    const State dx = r.x[k] - x_eq;
    r.cost += 0.5 * dx.dot(p.Q * dx) + p.R(0, 0) * (u(k) - u_eq) * (u(k) - u_eq);
    r.x[k + 1] = p.model.step(r.x[k], u(k));
  }
  const State dx = r.x[p.N] - x_eq;
  r.cost += 0.5 * dx.dot(p.S * dx);
  return r;
}

/// The first-order conditions of min J(u) s.t. the bounds, at u, by central differences:
/// dJ/du + sum_i mu_i dc_i/du = 0 over the active constraints c_i <= 0, with mu >= 0.
struct Kkt {
  Eigen::VectorXd dJdu;       ///< central differences of the rollout's cost
  double residual = 0.0;      ///< max |dJ/du + G mu| at the least-squares mu
  double scale = 0.0;         ///< max |dJ/du|
  double most_negative = 0.0; ///< min over mu (>= 0 up to the differences' error), relative to max |mu|
  int active_controls = 0, active_states = 0;
  double free_gradient = 0.0;  ///< max |dJ/du(k)| over the controls inside their bounds (no state active)
  bool control_signs_ok = true;
};
Kkt kkt(const Problem& p, const Eigen::VectorXd& u, double control_active_tol, double state_active_tol) {
  const int N = p.N;
  const double h = 1e-6;
  Kkt out;
  out.dJdu.resize(N);
  Eigen::MatrixXd dX(kNx * (N + 1), N);  // dx(j)/du(k)
  for (int k = 0; k < N; ++k) {
    Eigen::VectorXd up = u, um = u;
    up(k) += h;
    um(k) -= h;
    const Rollout rp = rollout(p, up), rm = rollout(p, um);
    out.dJdu(k) = (rp.cost - rm.cost) / (2 * h);
    for (int j = 0; j <= N; ++j) dX.block<kNx, 1>(j * kNx, k) = (rp.x[j] - rm.x[j]) / (2 * h);
  }
  const Rollout r = rollout(p, u);
  const Bounds<CartPole>& b = p.bounds;
  std::vector<Eigen::VectorXd> cols;
  for (int k = 0; k < N; ++k) {
    Eigen::VectorXd e = Eigen::VectorXd::Zero(N);
    if (u(k) >= b.u_max(0) - control_active_tol) {
      e(k) = 1.0;
      ++out.active_controls;
      out.control_signs_ok = out.control_signs_ok && out.dJdu(k) <= 0.0;  // u = u_max => dJ/du <= 0
      cols.push_back(e);
    } else if (u(k) <= b.u_min(0) + control_active_tol) {
      e(k) = -1.0;
      ++out.active_controls;
      out.control_signs_ok = out.control_signs_ok && out.dJdu(k) >= 0.0;
      cols.push_back(e);
    }
  }
  for (int j = 1; j <= N; ++j)
    for (int i = 0; i < kNx; ++i) {
      if (r.x[j](i) >= b.x_max(i) - state_active_tol) {
        cols.push_back(dX.row(j * kNx + i).transpose());
        ++out.active_states;
      } else if (r.x[j](i) <= b.x_min(i) + state_active_tol) {
        cols.push_back(-dX.row(j * kNx + i).transpose());
        ++out.active_states;
      }
    }
  out.scale = out.dJdu.cwiseAbs().maxCoeff();
  if (out.active_states == 0)
    for (int k = 0; k < N; ++k)
      if (u(k) < b.u_max(0) - control_active_tol && u(k) > b.u_min(0) + control_active_tol)
        out.free_gradient = std::max(out.free_gradient, std::abs(out.dJdu(k)));
  if (cols.empty()) {
    out.residual = out.scale;
    return out;
  }
  Eigen::MatrixXd G(N, Eigen::Index(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c) G.col(Eigen::Index(c)) = cols[c];
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(G, Eigen::ComputeThinU | Eigen::ComputeThinV);
  svd.setThreshold(1e-10);
  const Eigen::VectorXd mu = svd.solve(-out.dJdu);
  out.residual = (out.dJdu + G * mu).cwiseAbs().maxCoeff();
  out.most_negative = std::min(0.0, mu.minCoeff()) / std::max(mu.cwiseAbs().maxCoeff(), 1e-300);
  return out;
}

/// The checks every bounded solve must pass, against the rollout of its own applied control. Both
/// kinds of bound hold to the augmented Lagrangian's tolerance `tol` (not exactly).
void expect_bounded_optimum(const Problem& p, const Solver& solver, double tol) {
  const double state_tol = tol;
  const Eigen::VectorXd& u = solver.pass().u;
  const Rollout r = rollout(p, u);
  const Bounds<CartPole>& b = p.bounds;
  EXPECT_LE(u.maxCoeff(), b.u_max(0) + tol);
  EXPECT_GE(u.minCoeff(), b.u_min(0) - tol);
  double worst = 0.0;
  for (int j = 0; j <= p.N; ++j)
    worst = std::max({worst, (r.x[j] - b.x_max).maxCoeff(), (b.x_min - r.x[j]).maxCoeff()});
  EXPECT_LE(worst, state_tol);
  EXPECT_LE(solver.state_violation(), state_tol);
  EXPECT_LE(solver.control_violation(), tol);
  EXPECT_NEAR(solver.control_violation(), b.control_violation(u), 0.0);
  // The reported cost is the rollout's J (noise-free, the estimate is the state).
  EXPECT_NEAR(solver.pass().cost, r.cost, 1e-7 * r.cost);
  // Stationarity with nonnegative multipliers on the active bounds.
  const Kkt c = kkt(p, u, 10 * tol, 10 * state_tol);
  EXPECT_LT(c.residual, 1e-5 * std::max(1.0, c.scale)) << "active controls " << c.active_controls << ", states "
                                                       << c.active_states;
  EXPECT_GT(c.most_negative, -1e-3) << "a multiplier of the wrong sign";
  if (c.active_states == 0) {  // controls alone: dJ/du is the multiplier itself
    EXPECT_TRUE(c.control_signs_ok);
    EXPECT_LT(c.free_gradient, 1e-5 * std::max(1.0, c.scale));
  }
}

Eigen::VectorXd unconstrained_u(const Problem& p, const SascSettings& s) {
  Solver solver(p, s);
  EXPECT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
  return solver.pass().u;
}

TEST(BoundsSascControl, ForceLimitBindsAndTheKktConditionsHold) {
  for (double fraction : {0.8, 0.5}) {
    Problem p = short_problem();
    SascSettings s = noise_free();
    const Eigen::VectorXd u_free = unconstrained_u(p, s);
    const double limit = fraction * u_free.cwiseAbs().maxCoeff();
    p.bounds.u_min(0) = -limit;
    p.bounds.u_max(0) = limit;
    Solver solver(p, s);
    ASSERT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
    expect_bounded_optimum(p, solver, s.constraints.tol);
    const Kkt c = kkt(p, solver.pass().u, 10 * s.constraints.tol, 0.0);
    EXPECT_GT(c.active_controls, 0) << "the limit does not bind";
    // At the inner fixed point the augmented Lagrangian's gradient dJ/du + mu vanishes in the open
    // loop (sasc.hpp): the penalty's mu(k) is the multiplier, minus the differences' dJ/du(k).
    EXPECT_LT((solver.pass().control_penalty_grad + c.dJdu).cwiseAbs().maxCoeff(), 1e-5 * std::max(1.0, c.scale));
    EXPECT_LT(solver.history().back().grad_norm, 1e-6);
    EXPECT_LE(solver.history().back().violation, s.constraints.tol);
    EXPECT_GT(solver.history().back().outer, 1);
  }
}

/// The paper's cart goes from x = -1 to 0; its speed peaks on the way: a speed limit at half the peak binds.
TEST(BoundsSascState, SpeedLimitBindsAndTheKktConditionsHold) {
  Problem p = short_problem();
  const SascSettings s = noise_free();
  const Eigen::VectorXd u_free = unconstrained_u(p, s);
  const Rollout free = rollout(p, u_free);
  const double peak = free.peak(3);
  p.bounds.x_max(3) = 0.5 * peak;
  p.bounds.x_min(3) = -0.5 * peak;
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
  expect_bounded_optimum(p, solver, s.constraints.tol);
  const Kkt c = kkt(p, solver.pass().u, 1e-9, 1e-6);
  EXPECT_GT(c.active_states, 0) << "the limit does not bind";
  EXPECT_GT(solver.pass().cost, free.cost);
  EXPECT_GT(solver.history().back().outer, 1);
}

TEST(BoundsSascState, ForceAndSpeedLimitsTogether) {
  Problem p = short_problem();
  const SascSettings s = noise_free();
  const Eigen::VectorXd u_free = unconstrained_u(p, s);
  const Rollout free = rollout(p, u_free);
  const double peak = free.peak(3);
  p.bounds.x_max(3) = 0.6 * peak;
  p.bounds.u_max(0) = 0.8 * u_free.cwiseAbs().maxCoeff();
  p.bounds.u_min(0) = -p.bounds.u_max(0);
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
  expect_bounded_optimum(p, solver, s.constraints.tol);
  const Kkt c = kkt(p, solver.pass().u, 1e-9, 1e-6);
  EXPECT_GT(c.active_states, 0);
  EXPECT_GT(c.active_controls, 0);
}

/// The closed loop of the stabilized variant, noise-free: u(k) = v(k) - K (x(k) - x_eq), with J
/// written out as in rollout(). Stable, so central differences in v are accurate also at N = 100,
/// where those of the open loop in u are not (perturbations grow about 1e12-fold over 100 steps).
struct ClosedRollout {
  Rollout r;
  Eigen::VectorXd u;
};
ClosedRollout closed_rollout(const Problem& p, const Solver::MatUX& K, const Eigen::VectorXd& v) {
  ClosedRollout c;
  c.u.resize(p.N);
  State x = p.x0bar;
  for (int k = 0; k < p.N; ++k) {
    c.u(k) = v(k) - K.row(0).dot(x - p.model.x_eq());
    x = p.model.step(x, c.u(k));
  }
  c.r = rollout(p, c.u);
  return c;
}

/// The first-order conditions on the paper's N = 100 in the solver's own coordinates v, with its
/// multiplier estimates mu(k) (control_penalty_grad) and nu(j) (penalty_grad) held: the central
/// differences of L(v) = J + sum_k mu(k) u(k) + sum_j nu(j)' x(j) over the closed-loop rollout vanish;
/// the solver's costate gradient of J alone (cost_and_gradient) matches the differences of J; each
/// multiplier is nonzero only at its bound (within 10 tol) and has that bound's sign. Returns the
/// active control and state counts.
std::pair<int, int> expect_paper_kkt(const Problem& p, Solver& solver, double tol) {
  const SascPass<CartPole> pass = solver.pass();
  const Eigen::VectorXd v = pass.v;
  const Solver::MatUX K = solver.K();
  const auto lagrangian = [&](const Eigen::VectorXd& vv, double& J) {
    const ClosedRollout c = closed_rollout(p, K, vv);
    J = c.r.cost;
    double sum = J + pass.control_penalty_grad.dot(c.u);
    for (int j = 1; j <= p.N; ++j) sum += pass.penalty_grad[j].dot(c.r.x[j]);
    return sum;
  };
  Eigen::VectorXd dL(p.N), dJ(p.N);
  const double h = 1e-6;
  for (int k = 0; k < p.N; ++k) {
    Eigen::VectorXd vp = v, vm = v;
    vp(k) += h;
    vm(k) -= h;
    double Jp, Jm;
    dL(k) = (lagrangian(vp, Jp) - lagrangian(vm, Jm)) / (2 * h);
    dJ(k) = (Jp - Jm) / (2 * h);
  }
  const double scale = std::max(1.0, dJ.cwiseAbs().maxCoeff());
  EXPECT_LT(dL.cwiseAbs().maxCoeff(), 1e-5 * scale);
  Eigen::VectorXd grad;
  solver.cost_and_gradient(v, grad);  // J alone, u unclamped
  EXPECT_LT((grad - dJ).cwiseAbs().maxCoeff(), 1e-5 * scale);
  const Bounds<CartPole>& b = p.bounds;
  const Eigen::VectorXd& u = pass.u;
  int controls = 0, states = 0;
  for (int k = 0; k < p.N; ++k) {
    const double mu = pass.control_penalty_grad(k);
    if (mu > 0.0) EXPECT_GE(u(k), b.u_max(0) - 10 * tol) << "k = " << k;
    if (mu < 0.0) EXPECT_LE(u(k), b.u_min(0) + 10 * tol) << "k = " << k;
    controls += mu != 0.0;
  }
  const Rollout r = rollout(p, u);
  for (int j = 1; j <= p.N; ++j)
    for (int i = 0; i < kNx; ++i) {
      const double nu = pass.penalty_grad[j](i);
      if (nu > 0.0) EXPECT_GE(r.x[j](i), b.x_max(i) - 10 * tol) << "j = " << j << ", i = " << i;
      if (nu < 0.0) EXPECT_LE(r.x[j](i), b.x_min(i) + 10 * tol) << "j = " << j << ", i = " << i;
      states += nu != 0.0;
    }
  return {controls, states};
}

/// The paper's problem (N = 100) with a 6 N force limit (about half the unbounded peak), the track
/// end x_cart >= -1.1 m (the unbounded cart backs to about -1.14), and both: converged, the cost the
/// rollout's, every bound within constraints.tol, and the KKT conditions with the solver's multipliers.
TEST(BoundsSascPaper, ForceLimitTrackEndAndBothConvergeToKktPoints) {
  const SascSettings s = noise_free();
  double cost[3] = {0.0, 0.0, 0.0};
  for (int c = 0; c < 3; ++c) {
    Problem p = paper_problem();
    if (c != 1) {
      p.bounds.u_min(0) = -6.0;
      p.bounds.u_max(0) = 6.0;
    }
    if (c != 0) p.bounds.x_min(2) = -1.1;
    Solver solver(p, s);
    ASSERT_EQ(solver.solve(), SascStatus::kConverged) << "case " << c << ": " << solver.message();
    const Rollout r = rollout(p, solver.pass().u);
    EXPECT_NEAR(solver.pass().cost, r.cost, 1e-9 * r.cost);
    EXPECT_LE(solver.control_violation(), s.constraints.tol);
    EXPECT_LE(solver.state_violation(), s.constraints.tol);
    double rollout_violation = 0.0;
    for (const State& x : r.x)
      rollout_violation = std::max({rollout_violation, (x - p.bounds.x_max).maxCoeff(), (p.bounds.x_min - x).maxCoeff()});
    EXPECT_LE(rollout_violation, s.constraints.tol);
    const auto [controls, states] = expect_paper_kkt(p, solver, s.constraints.tol);
    EXPECT_EQ(controls > 0, c != 1) << "case " << c;
    EXPECT_EQ(states > 0, c != 0) << "case " << c;
    EXPECT_GT(solver.history().back().outer, 1);
    cost[c] = solver.pass().cost;
  }
  // Both bounds: a smaller feasible set than either alone.
  EXPECT_GT(cost[2], std::max(cost[0], cost[1]));
}

TEST(BoundsSascPaper, CommonNoiseConvergesWithinTheBounds) {
  SascSettings s;
  s.noise = NoiseMode::kCommon;
  Problem p = paper_problem();
  p.bounds.u_min(0) = -6.0;
  p.bounds.u_max(0) = 6.0;
  p.bounds.x_min(2) = -1.1;
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
  EXPECT_LE(solver.control_violation(), s.constraints.tol);
  EXPECT_LE(solver.state_violation(), s.constraints.tol);
  EXPECT_NE(solver.message().find("converged"), std::string::npos);
}

TEST(BoundsSascControl, UnreachableToleranceIsReportedWithTheControlBoundLeftViolated) {
  Problem p = paper_problem();
  p.bounds.u_max(0) = 6.0;
  p.bounds.u_min(0) = -6.0;
  SascSettings s = noise_free();
  s.constraints.max_outer = 1;  // the plain penalty rho = 1 leaves the force limit violated
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kMaxIterations) << solver.message();
  EXPECT_GT(solver.control_violation(), s.constraints.tol);
  EXPECT_NE(solver.message().find("control bound u_"), std::string::npos) << solver.message();
  EXPECT_NE(solver.message().find("max_outer"), std::string::npos) << solver.message();
}

TEST(BoundsSasc, InfiniteBoundsAreBitIdenticalToNoBounds) {
  for (NoiseMode mode : {NoiseMode::kNone, NoiseMode::kCommon}) {
    Problem p = paper_problem();
    SascSettings s;
    s.noise = mode;
    Solver plain(p, s);
    plain.solve();
    p.bounds.u_min(0) = -kInf;
    p.bounds.u_max(0) = kInf;
    p.bounds.x_min.setConstant(-kInf);
    p.bounds.x_max.setConstant(kInf);
    Solver bounded(p, s);
    bounded.solve();
    const auto& a = plain.pass();
    const auto& b = bounded.pass();
    EXPECT_EQ(a.u, b.u);
    EXPECT_EQ(a.v, b.v);
    EXPECT_EQ(a.grad, b.grad);
    for (int k = 0; k <= p.N; ++k) {
      EXPECT_EQ(a.x_hat[k], b.x_hat[k]);
      EXPECT_EQ(a.x_bar[k], b.x_bar[k]);
      EXPECT_EQ(a.p[k], b.p[k]);
    }
    EXPECT_EQ(a.cost, b.cost);
    ASSERT_EQ(plain.history().size(), bounded.history().size());
    for (std::size_t i = 0; i < plain.history().size(); ++i) {
      EXPECT_EQ(plain.history()[i].cost, bounded.history()[i].cost);
      EXPECT_EQ(plain.history()[i].grad_norm, bounded.history()[i].grad_norm);
      EXPECT_EQ(plain.history()[i].dv, bounded.history()[i].dv);
    }
    EXPECT_EQ(plain.message(), bounded.message());
  }
}

// Finite bounds that no iterate reaches leave the iteration the unbounded one (the trajectory's
// curvature is taken only once a bound is active, sasc.hpp): bit-identical, with the controls
// bounded, the states bounded and both, noise none and common.
TEST(BoundsSasc, FiniteBoundsNeverReachedAreBitIdentical) {
  for (const NoiseMode noise : {NoiseMode::kNone, NoiseMode::kCommon}) {
    for (int which = 0; which < 3; ++which) {
      Problem p = paper_problem();
      SascSettings s = noise_free();
      s.noise = noise;
      Solver plain(p, s);
      ASSERT_EQ(plain.solve(), SascStatus::kConverged);
      if (which != 1) {
        p.bounds.u_min(0) = -1e6;
        p.bounds.u_max(0) = 1e6;
      }
      if (which != 0) {
        p.bounds.x_min.setConstant(-1e6);
        p.bounds.x_max.setConstant(1e6);
      }
      Solver bounded(p, s);
      ASSERT_EQ(bounded.solve(), SascStatus::kConverged) << bounded.message();
      EXPECT_EQ(plain.pass().u, bounded.pass().u);
      EXPECT_EQ(plain.v(), bounded.v());
      EXPECT_EQ(plain.pass().cost, bounded.pass().cost);
      for (std::size_t k = 0; k < plain.pass().x_hat.size(); ++k) {
        EXPECT_EQ(plain.pass().x_hat[k], bounded.pass().x_hat[k]);
        EXPECT_EQ(plain.pass().p[k], bounded.pass().p[k]);
      }
      ASSERT_EQ(plain.history().size(), bounded.history().size());
      for (std::size_t i = 0; i < plain.history().size(); ++i) {
        EXPECT_EQ(plain.history()[i].cost, bounded.history()[i].cost);
        EXPECT_EQ(plain.history()[i].dv, bounded.history()[i].dv);
        EXPECT_EQ(bounded.history()[i].outer, 1);
        EXPECT_EQ(bounded.history()[i].violation, 0.0);
      }
    }
  }
}

TEST(BoundsSasc, InitialStateOutsideTheStateBoundsIsRefusedNamingX0) {
  Problem p = paper_problem();
  p.bounds.x_min(2) = -0.5;  // x0bar has the cart at -1
  const std::string m = test::message_of([&] { Solver(p, noise_free()); });
  EXPECT_EQ(m.rfind("x0", 0), 0u) << m;
  Problem q = paper_problem();
  q.bounds.x_min(2) = -1.5;
  Solver solver(q, noise_free());
  const std::string m2 = test::message_of([&] { solver.set_initial_mean(State(0.0, 0.0, -2.0, 0.0)); });
  EXPECT_EQ(m2.rfind("x0", 0), 0u) << m2;
}

TEST(BoundsSasc, EmptyControlRangeIsRefusedNamingTheBound) {
  for (double hi : {-1.0, 1.0}) {
    Problem p = paper_problem();
    p.bounds.u_min(0) = 1.0;
    p.bounds.u_max(0) = hi;
    const std::string m = test::message_of([&] { Solver(p, noise_free()); });
    EXPECT_NE(m.find("u_min"), std::string::npos) << m;
  }
}

TEST(BoundsSascState, UnreachableToleranceIsReportedWithTheBoundLeftViolated) {
  Problem p = short_problem();
  SascSettings s = noise_free();
  const Eigen::VectorXd u_free = unconstrained_u(p, s);
  const Rollout free = rollout(p, u_free);
  double peak = 0.0;
  for (const State& x : free.x) peak = std::max(peak, x(3));
  p.bounds.x_max(3) = 0.5 * peak;
  s.constraints.max_outer = 1;  // no multiplier update: the penalty alone leaves a violation
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kMaxIterations) << solver.message();
  EXPECT_GT(solver.state_violation(), s.constraints.tol);
  EXPECT_NE(solver.message().find("x_max[3]"), std::string::npos) << solver.message();
  EXPECT_NE(solver.message().find("max_outer"), std::string::npos) << solver.message();
}

}  // namespace
}  // namespace sasc
