#include "sasc/cartpole.hpp"

#include <cmath>
#include <stdexcept>

#include "sasc/rk4.hpp"
#include "sasc/trig.hpp"
#include "sasc/validate.hpp"

namespace sasc {

Integrator parse_integrator(const std::string& name) {
  if (name == "euler") return Integrator::kEuler;
  if (name == "rk4") return Integrator::kRk4;
  throw std::invalid_argument("integrator must be 'euler' or 'rk4', got '" + name + "'");
}

const char* integrator_name(Integrator integrator) {
  return integrator == Integrator::kEuler ? "euler" : "rk4";
}

CartPole::CartPole(const CartPoleParams& params) : p_(params) {
  require_positive("M", p_.M);
  require_positive("m", p_.m);
  require_positive("l", p_.l);
  require_positive("g", p_.g);
  require_positive("tau", p_.tau);
  if (p_.integrator != Integrator::kEuler && p_.integrator != Integrator::kRk4)
    throw std::invalid_argument("integrator must be euler or rk4, got the value " +
                                std::to_string(static_cast<int>(p_.integrator)));
}

State CartPole::step_rk4(const State& x, double u) const noexcept {
  return rk4_step([&](const State& z) { return continuous(z, u); }, x, p_.tau);
}

namespace {
/// xdot, d xdot/dx and d xdot/du from one evaluation (one sin_cos).
void derivatives(const CartPoleParams& p, const State& x, double u, State& xdot, MatXX& J, State& Ju) noexcept {
  const detail::Derivatives<double> d = detail::evaluate<true>(p, x, u);
  xdot << x(1), d.theta_ddot, x(3), d.x_ddot;
  J << 0.0, 1.0, 0.0, 0.0,  //
      d.j10, d.j11, 0.0, 0.0,  //
      0.0, 0.0, 0.0, 1.0,      //
      d.j30, d.j31, 0.0, 0.0;
  Ju << 0.0, d.b1, 0.0, d.b3;
}
}  // namespace

void CartPole::step_jacobians_rk4(const State& x, double u, State& next, MatXX& A, State& B) const noexcept {
  rk4_step_jacobians<MatXX, State>(
      [&](const State& z, State& xdot, MatXX& J, State& Ju) { derivatives(p_, z, u, xdot, J, Ju); }, x, p_.tau, next,
      A, B);
}

CartPole::EulerCurvature CartPole::euler_curvature(const State& x, double u) const {
  if (p_.integrator != Integrator::kEuler)
    throw std::logic_error("euler_curvature: the model's integrator is not Euler");
  // q = N / D with D depending on theta only: q_ab = (N_ab - q_a D_b - q_b D_a - q D_ab) / D.
  double s, c;
  sin_cos(x(0), s, c);
  const double w = x(1), w2 = w * w, h = p_.tau;
  const double Mm = p_.M + p_.m, ml = p_.m * p_.l, cs = c * s, c2s2 = c * c - s * s;
  struct Quotient {
    double N, N_t, N_tt, N_w, N_tw, N_ww, N_u, N_tu, D, D_t, D_tt;
  };
  const Quotient rows[2] = {
      // theta_ddot = N2 / D2
      {u * c - Mm * p_.g * s + ml * w2 * cs, -u * s - Mm * p_.g * c + ml * w2 * c2s2,
       -u * c + Mm * p_.g * s - 4.0 * ml * w2 * cs, 2.0 * ml * w * cs, 2.0 * ml * w * c2s2, 2.0 * ml * cs, c, -s,
       ml * c * c - Mm * p_.l, -2.0 * ml * cs, -2.0 * ml * c2s2},
      // x_ddot = N4 / D4
      {u + ml * w2 * s - p_.m * p_.g * cs, ml * w2 * c - p_.m * p_.g * c2s2, -ml * w2 * s + 4.0 * p_.m * p_.g * cs,
       2.0 * ml * w * s, 2.0 * ml * w * c, 2.0 * ml * s, 1.0, 0.0, Mm - p_.m * c * c, 2.0 * p_.m * cs,
       2.0 * p_.m * c2s2},
  };
  EulerCurvature out{};
  for (int r = 0; r < 2; ++r) {
    const Quotient& f = rows[r];
    const double inv = 1.0 / f.D, q = f.N * inv;
    const double q_t = (f.N_t - q * f.D_t) * inv, q_w = f.N_w * inv, q_u = f.N_u * inv;
    out.tt[r] = h * (f.N_tt - 2.0 * q_t * f.D_t - q * f.D_tt) * inv;
    out.tw[r] = h * (f.N_tw - q_w * f.D_t) * inv;
    out.ww[r] = h * f.N_ww * inv;
    out.tu[r] = h * (f.N_tu - q_u * f.D_t) * inv;
  }
  return out;
}

MatYX CartPole::output_jacobian() noexcept {
  MatYX C = MatYX::Zero();
  C(0, 0) = 1.0;
  C(1, 2) = 1.0;
  return C;
}

double CartPole::energy(const State& x) const noexcept {
  double sn, c;
  sin_cos(x(0), sn, c);
  const double Mm = p_.M + p_.m, ml = p_.m * p_.l;
  const double T = 0.5 * Mm * x(3) * x(3) + 0.5 * ml * p_.l * x(1) * x(1) + ml * x(1) * x(3) * c;
  const double V = p_.m * p_.g * p_.l * c;
  return T + V;
}

CartPole::Curvature CartPole::curvature(const State& x, const Control& u) const { return euler_curvature(x, u(0)); }

void CartPole::add_curvature(const Curvature& H, const State& Vx, MatXX& Qxx, MatUX& Qux, MatUU&) const noexcept {
  // Only rows 1 and 3 of the Euler map are curved, in theta, theta_dot and u (euler_curvature).
  const double v1 = Vx(1), v3 = Vx(3);
  Qxx(0, 0) += v1 * H.tt[0] + v3 * H.tt[1];
  const double tw = v1 * H.tw[0] + v3 * H.tw[1];
  Qxx(0, 1) += tw;
  Qxx(1, 0) += tw;
  Qxx(1, 1) += v1 * H.ww[0] + v3 * H.ww[1];
  Qux(0) += v1 * H.tu[0] + v3 * H.tu[1];
}

}  // namespace sasc
