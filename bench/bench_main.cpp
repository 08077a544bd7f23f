// Standalone benchmark of the C++ core: one parseable line per case,
//   case=<name> unit=<us|ns> median=<t> min=<t> max=<t> repeats=<r> inner=<n> [extra=...]
// Usage: sasc_bench [repeats (default 21)] [case-substring filter]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/estimator.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/noise.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"
#include "sasc/trig.hpp"

using namespace sasc;

namespace {

volatile double g_sink = 0.0;  // keeps results alive

struct Stats {
  double median, min, max;
};

/// Times `fn` (which runs `inner` units of work) `repeats` times after one warm-up; per-unit times.
Stats time_it(int repeats, int inner, const std::function<void()>& fn) {
  fn();
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / inner);
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t.front(), t.back()};
}

void report(const std::string& name, const char* unit, double scale, const Stats& s, int repeats, int inner,
            const std::string& extra = "") {
  std::printf("case=%s unit=%s median=%.4g min=%.4g max=%.4g repeats=%d inner=%d%s%s\n", name.c_str(), unit,
              s.median * scale, s.min * scale, s.max * scale, repeats, inner, extra.empty() ? "" : " ",
              extra.c_str());
  std::fflush(stdout);
}

/// The model's Jacobians at the upright (the linearisation the LQR cases use).
void upright_jacobians(const CartPole& model, MatXX& A, State& B) {
  State next;
  model.step_jacobians(State::Zero(), 0.0, next, A, B);
}

/// The paper's problem (paper.hpp) with S = the DARE solution.
SascProblem<CartPole> paper_problem_dare_S() {
  SascProblem<CartPole> p = paper_problem();
  MatXX A;
  State B;
  upright_jacobians(p.model, A, B);
  p.S = solve_dare<CartPole>(A, B, p.Q, 2 * p.R).P;
  return p;
}

/// The package's defaults (those of sasc.Settings) with the given noise mode.
SascSettings paper_settings(NoiseMode noise) {
  SascSettings s;
  s.noise = noise;
  return s;
}

/// The estimates xhat(0..N-1) of one noisy closed-loop episode of the paper's problem (noise of
/// Table 2, seed 1) under `mpc` with the SA estimator at its fixed point, as the Monte Carlo loop
/// runs it: the states the MPC benchmark re-solves from.
Trajectory<State> noisy_episode_estimates(const SascProblem<CartPole>& p, MpcController<CartPole> mpc) {
  const NoiseModel<CartPole> noise(p.noise, kNx, kNy);
  const Estimator<CartPole> sa(p.model, p.noise.M0, p.noise.R_eta, p.N, StepRule::kNewton);
  Rng rng(1);
  State x = p.x0bar;
  State xhat = sa.map_estimate(p.x0bar, p.model.output(x) + noise.sample_eta(rng));
  Trajectory<State> out;
  for (int k = 0; k < p.N; ++k) {
    out.push_back(xhat);
    const CartPole::Control u = mpc(k, xhat);
    const State prediction = p.model.step(xhat, u);
    State Gw;
    Output eta;
    noise.sample_Gw_eta(rng, Gw, eta);
    x = p.model.step(x, u) + Gw;
    xhat = sa.map_estimate(prediction, p.model.output(x) + eta);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 21;
  const std::string filter = argc > 2 ? argv[2] : "";
  const auto wanted = [&](const std::string& name) { return filter.empty() || name.find(filter) != std::string::npos; };
  const SascProblem<CartPole> p = paper_problem_dare_S();
  const CartPole& model = p.model;

  if (wanted("model_step_jacobians")) {
    const int inner = 100000;
    State x(0.1, 0.2, -0.3, 0.4), next, B;
    MatXX A;
    const Stats s = time_it(repeats, inner, [&] {
      for (int i = 0; i < inner; ++i) {
        model.step_jacobians(x, 0.5, next, A, B);
        x(0) = next(0) * 1e-3;  // a dependency so the loop is not hoisted
      }
      g_sink = g_sink + A(1, 0);
    });
    report("model_step_jacobians", "ns", 1e9, s, repeats, inner);
  }
  if (wanted("rollout_costate_floor")) {
    // The floor of one gradient iteration: a forward Euler rollout with analytic Jacobians and the
    // backward costate sweep, nothing else (no plant simulation, no estimator, no checks).
    const int N = p.N, inner = 2000;
    Trajectory<State> x(N + 1), pc(N + 1), B(N);
    Trajectory<MatXX> A(N);
    Eigen::VectorXd u = Eigen::VectorXd::Constant(N, 0.1), g(N);
    const Stats s = time_it(repeats, inner, [&] {
      for (int it = 0; it < inner; ++it) {
        x[0] = p.x0bar;
        for (int k = 0; k < N; ++k) model.step_jacobians(x[k], u(k), x[k + 1], A[k], B[k]);
        pc[N].noalias() = p.S * x[N];
        for (int k = N - 1; k >= 0; --k) {
          g(k) = 2.0 * p.R(0, 0) * u(k) + B[k].dot(pc[k + 1]);
          pc[k].noalias() = p.Q * x[k];
          pc[k].noalias() += A[k].transpose() * pc[k + 1];
        }
        g_sink = g_sink + g(0);
      }
    });
    report("rollout_costate_floor", "us", 1e6, s, repeats, inner, "N=100");
  }
  for (bool libm : {false, true}) {
    // The same floor written out by hand in plain scalar C++ (one function, fixed arrays, no Eigen,
    // the paper's diagonal Q), with sasc::sin_cos or libm's sin and cos: how far the Eigen version
    // and the full pass are from what the hardware does for this arithmetic.
    const std::string name = std::string("rollout_costate_floor_plain_c") + (libm ? "_libm" : "");
    if (!wanted(name)) continue;
    constexpr int N = 100;
    static double x[N + 1][4], A[N][4][4], B[N][4], pc[N + 1][4], u[N], g[N];
    for (double& uk : u) uk = 0.1;
    const CartPoleParams& mp = p.model.params();
    const double Qd[4] = {10, 1, 100, 1}, R = p.R(0, 0), M = mp.M, m = mp.m, l = mp.l, grav = mp.g, h = mp.tau;
    const int inner = 2000;
    const Stats s = time_it(repeats, inner, [&] {
      for (int it = 0; it < inner; ++it) {
        for (int i = 0; i < 4; ++i) x[0][i] = p.x0bar(i);
        for (int k = 0; k < N; ++k) {
          const double th = x[k][0], w = x[k][1];
          double sn, c;
          if (libm) {
            sn = std::sin(th);
            c = std::cos(th);
          } else {
            sin_cos(th, sn, c);
          }
          const double Mm = M + m, ml = m * l, cs = c * sn, w2 = w * w, uk = u[k];
          const double N2 = uk * c - Mm * grav * sn + ml * w2 * cs, iD2 = 1.0 / (ml * c * c - Mm * l);
          const double N4 = uk + ml * w2 * sn - m * grav * cs, iD4 = 1.0 / (Mm - m * c * c);
          const double a2 = N2 * iD2, a4 = N4 * iD4;
          x[k + 1][0] = th + h * w;
          x[k + 1][1] = w + h * a2;
          x[k + 1][2] = x[k][2] + h * x[k][3];
          x[k + 1][3] = x[k][3] + h * a4;
          const double c2s2 = c * c - sn * sn;
          const double dN2 = -uk * sn - Mm * grav * c + ml * w2 * c2s2, dD2 = -2 * ml * cs;
          const double dN4 = ml * w2 * c - m * grav * c2s2, dD4 = 2 * m * cs;
          double(*a)[4] = A[k];
          for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) a[i][j] = i == j ? 1.0 : 0.0;
          a[0][1] = h;
          a[2][3] = h;
          a[1][0] = h * (dN2 - a2 * dD2) * iD2;
          a[1][1] = 1 + h * 2 * ml * w * cs * iD2;
          a[3][0] = h * (dN4 - a4 * dD4) * iD4;
          a[3][1] = h * 2 * ml * w * sn * iD4;
          B[k][0] = 0;
          B[k][1] = h * c * iD2;
          B[k][2] = 0;
          B[k][3] = h * iD4;
        }
        for (int i = 0; i < 4; ++i) pc[N][i] = Qd[i] * x[N][i];
        for (int k = N - 1; k >= 0; --k) {
          double gk = 2 * R * u[k];
          for (int i = 0; i < 4; ++i) gk += B[k][i] * pc[k + 1][i];
          g[k] = gk;
          for (int i = 0; i < 4; ++i) {
            double v = Qd[i] * x[k][i];
            for (int j = 0; j < 4; ++j) v += A[k][j][i] * pc[k + 1][j];
            pc[k][i] = v;
          }
        }
        g_sink = g_sink + g[0];
      }
    });
    report(name, "us", 1e6, s, repeats, inner, "N=100");
  }
  if (wanted("forward_backward_pass")) {
    SascSolver<CartPole> solver(p, paper_settings(NoiseMode::kNone));
    Eigen::VectorXd v = Eigen::VectorXd::Zero(p.N), g;
    const int inner = 2000;
    const Stats s = time_it(repeats, inner, [&] {
      for (int i = 0; i < inner; ++i) g_sink = g_sink + solver.cost_and_gradient(v, g);
    });
    report("forward_backward_pass", "us", 1e6, s, repeats, inner, "N=100");
  }
  for (int depth : {5, 0})
  for (NoiseMode mode : {NoiseMode::kNone, NoiseMode::kCommon}) {
    const std::string name = std::string(mode == NoiseMode::kNone ? "sasc_solve_noise_free" : "sasc_solve_noise") +
                             (depth == 0 ? "_plain_steps" : "");
    if (!wanted(name)) continue;
    SascSettings settings = paper_settings(mode);
    settings.anderson_depth = depth;  // 5: the default (Anderson acceleration); 0: the plain steps of eq. (46)
    SascSolver<CartPole> solver(p, settings);
    const int inner = 20;
    const Stats s = time_it(repeats, inner, [&] {
      for (int i = 0; i < inner; ++i) solver.solve();
      g_sink = g_sink + solver.pass().cost;
    });
    report(name, "us", 1e6, s, repeats, inner,
           "iterations=" + std::to_string(solver.iterations()) + " status=" + status_name(solver.status()));
  }
  for (bool second_order : {false, true}) {
    // iLQR (Gauss-Newton) and DDP (second_order), each as a full solve and as a one-iteration solve
    // (the initial LQR rollout, one backward pass and one line-search rollout with Jacobians).
    for (int max_iter : {IlqrSettings{}.max_iter, 1}) {  // the default cap (a full solve) and one iteration
      const std::string name = std::string(second_order ? "ddp" : "ilqr") + (max_iter == 1 ? "_one_iteration" : "_solve");
      if (!wanted(name)) continue;
      IlqrSettings settings;
      settings.second_order = second_order;
      settings.max_iter = max_iter;
      IlqrSolver<CartPole> solver(p, settings);
      const int inner = 20;
      const Stats s = time_it(repeats, inner, [&] {
        for (int i = 0; i < inner; ++i) solver.solve();
        g_sink = g_sink + solver.cost();
      });
      std::ostringstream cost;
      cost.precision(12);
      cost << solver.cost();
      report(name, "us", 1e6, s, repeats, inner,
             "iterations=" + std::to_string(solver.iterations()) + " status=" + status_name(solver.status()) +
                 " cost=" + cost.str());
    }
  }
  if (wanted("lqr_dare")) {
    MatXX A;
    State B;
    upright_jacobians(model, A, B);
    const int inner = 20;
    LqrSolution<CartPole> sol;
    const Stats s = time_it(repeats, inner, [&] {
      for (int i = 0; i < inner; ++i) sol = solve_dare<CartPole>(A, B, p.Q, 2 * p.R);
      g_sink = g_sink + sol.P(0, 0);
    });
    report("lqr_dare", "us", 1e6, s, repeats, inner, "iterations=" + std::to_string(sol.iterations));
  }
  for (int threads : {1, 2}) {
    for (StateEstimator est : {StateEstimator::kSa, StateEstimator::kEkf}) {
      const std::string name = std::string("monte_carlo_") + kStateEstimatorNames[static_cast<int>(est)] + "_" +
                               std::to_string(threads) + "thread";
      if (!wanted(name)) continue;
      MatXX A;
      State B;
      upright_jacobians(model, A, B);
      const RowX K = solve_dare<CartPole>(A, B, p.Q, 2 * p.R).K;
      AffinePolicy<CartPole> pol{Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, K), Trajectory<State>(p.N, State::Zero())};
      MonteCarloSettings s;
      s.episodes = 20000;
      s.threads = threads;
      s.estimator = est;
      const Stats st = time_it(std::max(3, repeats / 4), 1, [&] { g_sink = g_sink + run_monte_carlo(p, pol, s).cost(0); });
      char extra[96];
      std::snprintf(extra, sizeof extra, "episodes=%ld episodes_per_s=%.0f", s.episodes, s.episodes / st.median);
      report(name, "ms", 1e3, st, std::max(3, repeats / 4), 1, extra);
    }
  }
  for (const bool limited : {false, true})
  for (MpcSolver solver : {MpcSolver::kDdp, MpcSolver::kSasc}) {
    // One warm-started MPC step (H = 30) along the estimates of a noisy episode: per repeat, reset,
    // one cold step at k = 0 (not timed), then steps 1..N-1 timed together; per-step times.
    // "_force6": with |u| <= 6 N (half the unbounded optimum's peak), which the inner solvers meet
    // by box-DDP and by SASC's augmented Lagrangian.
    const std::string name = std::string("mpc_step_") + kMpcSolverNames[static_cast<int>(solver)] + "_H30" +
                             (limited ? "_force6" : "");
    if (!wanted(name)) continue;
    SascProblem<CartPole> pq = paper_problem();
    if (limited) {
      pq.bounds.u_min(0) = -6.0;
      pq.bounds.u_max(0) = 6.0;
    }
    MpcSettings ms;
    ms.solver = solver;
    MpcController<CartPole> mpc(pq, ms);
    const Trajectory<State> xhat = noisy_episode_estimates(pq, mpc);
    const int steps = pq.N - 1;
    std::vector<double> t;
    long iterations = 0, solves = 0, fallbacks = 0;
    for (int r = 0; r <= repeats; ++r) {  // r = 0: warm-up
      mpc.reset();
      g_sink = g_sink + mpc(0, xhat[0])(0);
      const PolicyCounters before = mpc.counters();
      const auto t0 = std::chrono::steady_clock::now();
      for (int k = 1; k <= steps; ++k) g_sink = g_sink + mpc(k, xhat[k])(0);
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (r == 0) continue;
      t.push_back(dt / steps);
      iterations += mpc.counters().iterations - before.iterations;
      solves += mpc.counters().solves - before.solves;
      fallbacks += mpc.counters().fallbacks - before.fallbacks;
    }
    std::sort(t.begin(), t.end());
    char extra[128];
    std::snprintf(extra, sizeof extra, "iterations_per_step=%.2f fallbacks=%ld", double(iterations) / solves, fallbacks);
    report(name, "us", 1e6, {t[t.size() / 2], t.front(), t.back()}, repeats, steps, extra);
  }
  for (MpcSolver solver : {MpcSolver::kSasc, MpcSolver::kDdp}) {
    // Monte Carlo of MPC episodes (N = 100, H = 30, noise of Table 2, SA estimator), one thread.
    const std::string name = std::string("monte_carlo_mpc_") + kMpcSolverNames[static_cast<int>(solver)] + "_1thread";
    if (!wanted(name)) continue;
    const SascProblem<CartPole> pq = paper_problem();
    MpcSettings ms;
    ms.solver = solver;
    const MpcController<CartPole> mpc(pq, ms);
    MonteCarloSettings s;
    s.episodes = 200;
    s.threads = 1;
    MonteCarloResult<CartPole> r;
    const int reps = std::max(3, repeats / 4);
    const Stats st = time_it(reps, 1, [&] {
      r = run_monte_carlo(pq, mpc, s);
      g_sink = g_sink + r.cost(0);
    });
    char extra[160];
    std::snprintf(extra, sizeof extra, "episodes=%ld episodes_per_s=%.0f iterations_per_step=%.2f fallbacks=%ld",
                  s.episodes, s.episodes / st.median, double(r.policy.iterations) / r.policy.solves, r.policy.fallbacks);
    report(name, "ms", 1e3, st, reps, 1, extra);
  }
  return 0;
}
