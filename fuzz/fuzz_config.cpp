// libFuzzer target over the core's boundary: the constructors (CartPole, NoiseModel, Estimator,
// SascSolver, IlqrSolver), solve_dare, run_estimator, simulate and the solvers themselves, on
// problems decoded from the fuzzer's bytes.
//
// Allowed outcomes: std::invalid_argument from a constructor or entry point, or a result that
// keeps the core's promises (every array finite whatever the status, a status and a message).
// Anything else is a finding: another exception (libFuzzer reports it as a crash), a broken
// promise (abort() below), or an AddressSanitizer / UndefinedBehaviorSanitizer report.
//
// Decoding (fuzz/README.md): bytes are read in order, and past the end every read keeps the
// default, so the empty input is the paper's problem with N = 20 and max_iter = 5. Bytes 0-9
// choose the variant, step rules, noise mode, integrator, gain schedules, N and max_iter; after
// that each number is one byte b: b < 128 keeps the default, 128-191 picks one of 64 special
// values (scaled defaults, 0, +-inf, NaN, DBL_MAX, 5e-324, 1e11, ...), 192-255 takes the next 8
// bytes as a raw double.

#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "sasc/estimator.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/noise.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"

namespace {

using namespace sasc;

class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : d_(data), n_(size) {}

  std::uint8_t byte() { return i_ < n_ ? d_[i_++] : 0; }

  /// 0 keeps `def`; otherwise one of lo..hi.
  int integer(int def, int lo, int hi) {
    const int b = byte();
    return b == 0 ? def : lo + (b - 1) % (hi - lo + 1);
  }

  /// 0 keeps `def`; otherwise one of the first `n` enumerators.
  template <class E>
  E choice(E def, int n) {
    const int b = byte();
    return b == 0 ? def : static_cast<E>((b - 1) % n);
  }

  double value(double def) {
    const int b = byte();
    if (b < 128) return def;
    if (b < 192) return special(b - 128, def);
    double v;
    std::uint8_t raw[8];
    for (auto& r : raw) r = byte();
    std::memcpy(&v, raw, sizeof v);
    return v;
  }

  template <class Mat>
  void matrix(Mat& m) {
    // Even selector: symmetric changes (a covariance stays symmetric), odd: entries independently.
    const bool symmetric = (byte() & 1) == 0;
    for (int i = 0; i < m.rows(); ++i)
      for (int j = symmetric ? i : 0; j < m.cols(); ++j) {
        m(i, j) = value(m(i, j));
        if (symmetric) m(j, i) = m(i, j);
      }
  }

  template <class Vec>
  void vector(Vec& v) {
    for (int i = 0; i < v.size(); ++i) v(i) = value(v(i));
  }

 private:
  static double special(int i, double def) {
    static const double factor[16] = {0.0, -1.0, 0.5, 2.0, 10.0, 0.1, 1e-8, 1e8, 1e-300, 1e300, 1e-150, 1e150, -0.5, -2.0, 1e-3, 1e3};
    const double inf = std::numeric_limits<double>::infinity();
    const double absolute[16] = {0.0, -0.0, 1.0, -1.0, 5e-324, DBL_MIN, DBL_MAX, -DBL_MAX,
                                 inf, -inf, std::numeric_limits<double>::quiet_NaN(), 1e10, 1e11, -1e11, 1e-12, 0.05};
    if (i < 16) return def * factor[i];
    if (i < 32) return absolute[i - 16];
    return def + (i - 48) * 0.125;
  }

  const std::uint8_t* d_;
  std::size_t n_, i_ = 0;
};

[[noreturn]] void finding(const char* what, const std::string& message = "") {
  std::fprintf(stderr, "sasc fuzz finding: %s (%s)\n", what, message.c_str());
  std::abort();
}

template <class T>
bool finite(const Trajectory<T>& t) {
  for (const auto& v : t)
    if (!v.allFinite()) return false;
  return true;
}

void check_sasc(const SascSolver<CartPole>& s, int max_iter) {
  const SascStatus st = s.status();
  if (st != SascStatus::kConverged && st != SascStatus::kMaxIterations && st != SascStatus::kDiverged)
    finding("SASC status", s.message());
  if (s.message().empty()) finding("SASC without a message");
  // Counting: iterations started; one history record per completed iteration (a diverged one completes none).
  const int completed = s.iterations() - (st == SascStatus::kDiverged);
  if (s.iterations() > max_iter || completed < 0 || completed != static_cast<int>(s.history().size()))
    finding("SASC iteration count", s.message());
  const SascPass<CartPole>& p = s.pass();
  if (!finite(p.x_true) || !finite(p.x_hat) || !finite(p.x_bar) || !finite(p.p) || !finite(p.y) || !finite(p.y_hat))
    finding("SASC trajectory not finite", s.message());
  // Numbers: finite, or +inf (never NaN) when no iteration completed and there is no iterate.
  const auto number_ok = [&](double x) {
    return s.history().empty() ? x == std::numeric_limits<double>::infinity() : std::isfinite(x);
  };
  if (!p.v.allFinite() || !p.u.allFinite() || !p.grad.allFinite() || !number_ok(p.cost) || !s.v().allFinite())
    finding("SASC control, gradient or cost not finite", s.message());
  if (!number_ok(s.mse_measured()) || !number_ok(s.mse_true()) || !number_ok(s.cost_mean()) || !number_ok(s.cost_std()))
    finding("SASC statistics not finite", s.message());
  for (std::size_t i = 0; i < s.history().size(); ++i) {
    const IterationRecord& r = s.history()[i];
    const bool du_ok = i == 0 ? std::isinf(r.du) : std::isfinite(r.du);
    if (!std::isfinite(r.cost) || !std::isfinite(r.grad_norm) || !std::isfinite(r.dx) || !du_ok || !std::isfinite(r.dv) ||
        !std::isfinite(r.mse))
      finding("SASC history not finite", s.message());
  }
}

void check_ilqr(const IlqrSolver<CartPole>& s, int max_iter) {
  const SascStatus st = s.status();
  if (st != SascStatus::kConverged && st != SascStatus::kMaxIterations && st != SascStatus::kDiverged)
    finding("iLQR status", s.message());
  if (s.message().empty()) finding("iLQR without a message");
  if (s.iterations() > max_iter ||
      static_cast<int>(s.cost_history().size()) != s.iterations() + 1 - (st == SascStatus::kDiverged))
    finding("iLQR iteration count", s.message());
  const bool cost_ok = s.cost_history().empty() ? s.cost() == std::numeric_limits<double>::infinity()
                                                : std::isfinite(s.cost());
  if (!finite(s.x()) || !finite(s.K()) || !s.u().allFinite() || !cost_ok)
    finding("iLQR result not finite", s.message());
  for (double c : s.cost_history())
    if (!std::isfinite(c)) finding("iLQR cost history not finite", s.message());
}

void check_estimate(const EstimateRun<CartPole>& run, int max_iter) {
  if (run.message.empty()) finding("estimator without a message");
  if (run.iterations > max_iter || run.converged + run.diverged > 1 ||
      static_cast<int>(run.dx.size()) != run.iterations - run.diverged)
    finding("estimator status", run.message);
  if (!finite(run.x_hat) || !finite(run.x_bar)) finding("estimator result not finite", run.message);
  for (double d : run.dx)
    if (!std::isfinite(d)) finding("estimator dx not finite", run.message);
}

/// Runs `fn`; std::invalid_argument is an allowed outcome, any other exception escapes.
template <class Fn>
void allowed(Fn&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    if (std::strlen(e.what()) == 0) finding("std::invalid_argument without a message");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  // The model's parameters are decoded apart and the model is built inside each block below (its
  // constructor validates them), as when the problem held the parameters.
  SascProblem<CartPole> p = paper_problem();
  CartPoleParams mp;
  const auto problem = [&] {
    SascProblem<CartPole> q = p;
    q.model = CartPole(mp);
    return q;
  };
  SascSettings s;
  IlqrSettings is;
  // Bytes 0-9: the discrete choices.
  s.variant = r.choice(Variant::kStabilized, 2);
  s.step_rule = r.choice(StepRule::kNewton, 3);
  s.estimator_rule = r.choice(StepRule::kNewton, 3);
  s.noise = r.choice(NoiseMode::kCommon, 3);
  mp.integrator = r.choice(Integrator::kEuler, 2);
  s.a1.schedule = r.choice(GainSchedule::kConstant, 2);
  s.a2.schedule = r.choice(GainSchedule::kConstant, 2);
  p.N = r.integer(20, -1, 12);
  s.max_iter = r.integer(5, -1, 8);
  const std::uint8_t flags = r.byte();
  s.random_x0 = flags & 1;
  const bool ilqr_from_u = flags & 2;
  // Then the numbers.
  mp.M = r.value(mp.M);
  mp.m = r.value(mp.m);
  mp.l = r.value(mp.l);
  mp.g = r.value(mp.g);
  mp.tau = r.value(mp.tau);
  r.vector(p.x0bar);
  p.R(0, 0) = r.value(p.R(0, 0));
  r.matrix(p.Q);
  r.matrix(p.S);
  r.matrix(p.noise.G);
  r.matrix(p.noise.Q_w);
  r.matrix(p.noise.R_eta);
  r.matrix(p.noise.M0);
  s.a1.a = r.value(1.0);
  s.a2.a = r.value(0.5);
  s.a1.A = s.a2.A = r.value(10.0);
  s.a1.alpha = s.a2.alpha = r.value(0.602);
  s.adam.beta1 = r.value(s.adam.beta1);
  s.adam.beta2 = r.value(s.adam.beta2);
  s.adam.epsilon = r.value(s.adam.epsilon);
  s.eps = r.value(s.eps);
  s.explode = r.value(s.explode);
  s.seed = r.byte();
  const double u_scale = r.value(1.0);

  // The model and the noise model alone.
  allowed([&] {
    const CartPole model(mp);
    State next, B;
    MatXX A;
    model.step_jacobians(p.x0bar, u_scale, next, A, B);
    (void)model.energy(p.x0bar);
    // The DARE at the upright: P and K are finite, converged or not.
    model.step_jacobians(State::Zero(), 0.0, next, A, B);
    const LqrSolution<CartPole> lqr = solve_dare<CartPole>(A, B, p.Q, 2.0 * p.R, r.value(1e-14), r.integer(200, -1, 400));
    if (!lqr.P.allFinite() || !lqr.K.allFinite()) finding("DARE result not finite");
  });
  allowed([&] {
    const NoiseModel<CartPole> noise(p.noise, kNx, kNy);
    const CartPole model(mp);
    NoiseDraw<CartPole> draw;
    draw.resize(p.N, kNx, kNy);
    Rng rng(s.seed);
    draw.draw(noise, p.x0bar, s.random_x0, rng);
    Trajectory<State> x;
    Trajectory<Output> y;
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(r.integer(p.N, 0, 13), u_scale);
    simulate(model, p.noise.G, draw, u, x, y);  // raw trajectory: may overflow, must not crash
  });

  // SASC, then its gradient at the returned control parameters.
  allowed([&] {
    SascSolver<CartPole> solver(problem(), s);
    solver.solve();
    check_sasc(solver, s.max_iter);
    Eigen::VectorXd grad;
    const Eigen::VectorXd v = solver.v() * u_scale;
    allowed([&] {
      const double J = solver.cost_and_gradient(v, grad);
      if (!std::isfinite(J) || !grad.allFinite()) finding("cost_and_gradient not finite");
    });
  });

  // iLQR, from the LQR policy or from a constant control.
  is.max_iter = r.integer(4, -1, 6);
  is.tol = r.value(is.tol);
  is.mu_init = r.value(is.mu_init);
  is.mu_max = r.value(is.mu_max);
  is.line_search_steps = r.integer(is.line_search_steps, -1, 62);
  allowed([&] {
    IlqrSolver<CartPole> solver(problem(), is);
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(r.integer(p.N, 0, 13), u_scale);
    solver.solve(ilqr_from_u ? &u : nullptr);
    check_ilqr(solver, is.max_iter);
  });

  // Estimation alone, with an estimator whose horizon may differ from the data's.
  allowed([&] {
    const CartPole model(mp);
    Estimator<CartPole> est(model, p.noise.M0, p.noise.R_eta, r.integer(p.N, -1, 13), s.estimator_rule, s.adam);
    const int N = r.integer(p.N, 0, 13);
    Trajectory<Output> y(r.integer(N + 1, 0, 14));
    for (auto& yk : y) yk = Output(r.value(0.01), r.value(-1.0));
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(N, u_scale);
    const EstimateRun<CartPole> run = run_estimator(model, est, p.x0bar, y, u, s.a1, s.eps, s.max_iter, s.explode);
    check_estimate(run, s.max_iter);
  });
  return 0;
}
