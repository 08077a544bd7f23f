// Solves MotorPendulum's swing-up from 0.5 rad with SASC (the paper's iteration, with noise) and with
// iLQR; prints both costs. The solvers for MotorPendulum are compiled in units of their own, only the
// pieces used here (CMakeLists.txt: sasc_add_instances(... PIECES sasc ilqr)); outside this project's
// CMake, one .cpp with `#include "sasc/instantiate.hpp"` and `SASC_INSTANTIATE(MotorPendulum)` compiles
// them all. Built and run by ctest (example_cpp_model): the example stays true.

#include <cstdio>

#include "pendulum.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/sasc.hpp"

int main() {
  sasc::SascProblem<MotorPendulum> p;  // the model with its default parameters
  p.x0bar << 0.5, 0.0;
  p.N = 150;
  p.Q = MotorPendulum::MatXX::Identity() * 10.0;
  p.R(0, 0) = 0.1;
  p.S_from_dare = true;  // S = the Riccati solution at the upright
  p.noise.M0 = 0.01 * MotorPendulum::MatXX::Identity();
  p.noise.Q_w = 1e-6 * MotorPendulum::MatXX::Identity();
  p.noise.R_eta(0, 0) = 1e-6;

  sasc::SascSettings s;  // the package's defaults
  s.noise = sasc::NoiseMode::kNone;
  sasc::SascSolver<MotorPendulum> sasc_solver(p, s);
  const sasc::SascStatus status = sasc_solver.solve();
  sasc::IlqrSolver<MotorPendulum> ilqr(p);
  ilqr.solve();
  const double gap = std::abs(sasc_solver.pass().cost - ilqr.cost()) / ilqr.cost();
  std::printf("SASC: %s in %d iterations, J = %.10g\niLQR: %s, J = %.10g\nrelative gap %.2e\n",
              sasc::status_name(status), sasc_solver.iterations(), sasc_solver.pass().cost,
              sasc::status_name(ilqr.status()), ilqr.cost(), gap);
  return status == sasc::SascStatus::kConverged && gap < 1e-8 ? 0 : 1;
}
