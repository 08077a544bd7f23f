#pragma once
// Conversions between Python and one model's types: states (nx,), outputs (ny,), controls (nu,)
// and their trajectories, with the sizes the model reports. Controls over a horizon are (N,) for a
// model with one input (the cart-pole's force) and (N, nu) otherwise; gains (N, nx) and (N, nu, nx).

#include <limits>
#include <string>

#include "convert.hpp"
#include "sasc/model.hpp"
#include "sasc/problem.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {

template <class Vec>
Vec read_vector(const py::object& obj, const std::string& name, int n) {
  return as_vector(obj, name, n);
}

template <class Mat>
Mat read_matrix(const py::object& obj, const std::string& name, int rows, int cols) {
  return as_matrix(obj, name, rows, cols);
}

/// R: a number for a model with one input, else an (nu, nu) matrix (a number is accepted as R I).
template <class Model>
typename Model::MatUU read_control_weight(const py::object& obj, int nu) {
  using MatUU = typename Model::MatUU;
  Array a = as_array(obj, "R");
  if (a.ndim() == 0 || (a.ndim() == 1 && a.size() == 1)) return MatUU::Identity(nu, nu) * a.data()[0];
  return read_matrix<MatUU>(obj, "R", nu, nu);
}

/// A control sequence: (N,) when nu == 1, (N, nu) otherwise (N = -1: any length); flat, time-major.
inline Eigen::VectorXd read_controls(const py::object& obj, const std::string& name, long long N, int nu) {
  if (nu == 1) return as_vector(obj, name, N);
  const Eigen::MatrixXd m = as_matrix(obj, name, N, nu);
  Eigen::VectorXd flat(m.size());
  for (Eigen::Index k = 0; k < m.rows(); ++k) flat.segment(k * nu, nu) = m.row(k).transpose();
  return flat;
}

inline py::array_t<double> controls_to_array(const Eigen::VectorXd& flat, int nu) {
  if (nu == 1) return to_array(flat);
  const py::ssize_t N = flat.size() / nu;
  py::array_t<double> out({N, py::ssize_t(nu)});
  std::copy(flat.data(), flat.data() + flat.size(), out.mutable_data());
  return out;
}

/// A trajectory of vectors as a (T, n) array (n from the entries, so run-time sizes work).
template <class Vec>
py::array_t<double> trajectory_to_array(const Trajectory<Vec>& traj, int n) {
  py::array_t<double> out({static_cast<py::ssize_t>(traj.size()), static_cast<py::ssize_t>(n)});
  double* o = out.mutable_data();
  for (std::size_t t = 0; t < traj.size(); ++t)
    for (int i = 0; i < n; ++i) o[t * n + i] = traj[t](i);
  return out;
}

/// Rows of a (T, n) array as a trajectory of vectors of n entries.
template <class Vec>
Trajectory<Vec> read_trajectory(const py::object& obj, const std::string& name, long long rows, int n) {
  const Eigen::MatrixXd m = as_matrix(obj, name, rows, n);
  Trajectory<Vec> out(m.rows(), Vec::Zero(n));
  for (Eigen::Index k = 0; k < m.rows(); ++k) out[k] = m.row(k).transpose();
  return out;
}

/// Gains K(k) (nu, nx): (N, nx) when nu == 1, (N, nu, nx) otherwise. Copied as they are, no sign
/// change: every gain in sasc is applied as u = u_ff - K (x - x_ref).
template <class MatUX>
py::array_t<double> gains_to_array(const Trajectory<MatUX>& K, int nu, int nx) {
  const auto N = static_cast<py::ssize_t>(K.size());
  py::array_t<double> out = nu == 1 ? py::array_t<double>({N, py::ssize_t(nx)})
                                    : py::array_t<double>({N, py::ssize_t(nu), py::ssize_t(nx)});
  double* o = out.mutable_data();
  for (py::ssize_t k = 0; k < N; ++k)
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nx; ++j) o[(k * nu + i) * nx + j] = K[k](i, j);
  return out;
}

template <class MatUX>
Trajectory<MatUX> read_gains(const py::object& obj, const std::string& name, int N, int nu, int nx) {
  Trajectory<MatUX> K(N, MatUX::Zero(nu, nx));
  if (nu == 1) {
    const Eigen::MatrixXd m = as_matrix(obj, name, N, nx);
    for (int k = 0; k < N; ++k) K[k] = m.row(k);
    return K;
  }
  const Array a = as_shaped(obj, name, {N, nu, nx});
  for (int k = 0; k < N; ++k)
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nx; ++j) K[k](i, j) = a.data()[(k * nu + i) * nx + j];
  return K;
}

/// A matrix as an array; a gain with one input row as a vector (nx,), the cart-pole's K.
template <class Mat>
py::array_t<double> matrix_to_array(const Mat& m) {
  return to_array(Eigen::MatrixXd(m));
}

/// One side of a box bound: None is none (+-inf of size n, `sign` the side), a number applies to
/// every entry, else an (n,) array whose entries may be +-inf (checked further by Bounds::validate).
template <class Vec>
Vec read_bound(const py::object& obj, const std::string& name, int n, double sign) {
  if (obj.is_none()) return Vec::Constant(n, sign * std::numeric_limits<double>::infinity());
  if (py::isinstance<py::str>(obj) || py::isinstance<py::bool_>(obj))
    throw std::invalid_argument(name + " must be a number or an array of " + std::to_string(n) + " numbers");
  const Array a = Array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(name + " must be a number or an array of " + std::to_string(n) + " numbers");
  }
  if (a.ndim() == 0 || (a.ndim() == 1 && a.size() == 1 && n != 1)) return Vec::Constant(n, a.data()[0]);
  if (a.ndim() != 1 || a.shape(0) != n)
    throw std::invalid_argument(name + " must be a number or have shape (" + std::to_string(n) + ",), got " + shape_str(a));
  return Eigen::Map<const Eigen::VectorXd>(a.data(), n);
}

/// The bounds of a problem from their Python parts (None: none).
template <class Model>
void read_bounds(SascProblem<Model>& p, const py::object& u_min, const py::object& u_max, const py::object& x_min,
                 const py::object& x_max) {
  SASC_MODEL_TYPES(Model);
  const int nx = p.model.nx(), nu = p.model.nu();
  p.bounds.u_min = read_bound<Control>(u_min, "u_min", nu, -1.0);
  p.bounds.u_max = read_bound<Control>(u_max, "u_max", nu, 1.0);
  p.bounds.x_min = read_bound<State>(x_min, "x_min", nx, -1.0);
  p.bounds.x_max = read_bound<State>(x_max, "x_max", nx, 1.0);
}

/// The problem of problem.hpp from its Python parts; each array checked for the model's shape.
/// S None: the Riccati solution P (solved by the solver). G, Q_w, R_eta, M0 None: left empty (the
/// noise-free solvers do not read them).
template <class Model>
SascProblem<Model> read_problem(const Model& model, const py::object& x0, int N, const py::object& Q,
                                const py::object& R, const py::object& S, const py::object& G = py::none(),
                                const py::object& Q_w = py::none(), const py::object& R_eta = py::none(),
                                const py::object& M0 = py::none()) {
  SASC_MODEL_TYPES(Model);
  const int nx = model.nx(), nu = model.nu(), ny = model.ny();
  SascProblem<Model> p{model};
  p.x0bar = read_vector<State>(x0, "x0", nx);
  p.N = N;
  p.Q = read_matrix<MatXX>(Q, "Q", nx, nx);
  p.R = read_control_weight<Model>(R, nu);
  if (S.is_none())
    p.S_from_dare = true;  // the Riccati solution P, solved by the solver itself
  else
    p.S = read_matrix<MatXX>(S, "S", nx, nx);
  if (!G.is_none()) p.noise.G = read_matrix<MatXX>(G, "G", nx, nx);
  if (!Q_w.is_none()) p.noise.Q_w = read_matrix<MatXX>(Q_w, "Q_w", nx, nx);
  if (!R_eta.is_none()) p.noise.R_eta = read_matrix<MatYY>(R_eta, "R_eta", ny, ny);
  if (!M0.is_none()) p.noise.M0 = read_matrix<MatXX>(M0, "M0", nx, nx);
  return p;
}

/// Measured outputs y(0..N) (N+1, ny) and the controls u(0..N-1) they were taken under.
template <class Model>
struct MeasuredOutputs {
  Trajectory<typename Model::Output> y;
  Eigen::VectorXd u;  ///< flat, time-major
  Array y_array;      ///< y as read (finite float64), for results computed from it in Python
};

/// Reads y and u, finite, with 1 <= N <= kMaxHorizon. When the lengths disagree, the one that
/// disagrees with `N` (the problem's horizon; -1 when there is none) is named, u otherwise.
template <class Model>
MeasuredOutputs<Model> read_outputs(const Model& model, const py::object& y, const py::object& u, long long N) {
  const int nu = model.nu(), ny = model.ny();
  MeasuredOutputs<Model> run;
  run.u = read_controls(u, "u", -1, nu);
  run.y_array = as_shaped(y, "y", {-1, ny});
  const py::ssize_t rows = run.y_array.shape(0);
  if (rows < 2)
    throw std::invalid_argument("y must have at least 2 rows (y(0), ..., y(N) with N >= 1), got shape " +
                                shape_str(run.y_array));
  const auto len = static_cast<py::ssize_t>(run.u.size() / nu);
  if (len != rows - 1) {
    // Either can be the wrong one: y(0..N) has one row more than u(0..N-1) has entries. Blame
    // the one that disagrees with the problem's N when that is known, u otherwise.
    if (len == N)
      throw std::invalid_argument("y must have shape (" + std::to_string(len + 1) + ", " + std::to_string(ny) +
                                  ") (len(u) + 1 = " + std::to_string(len + 1) + " rows), got " + shape_str(run.y_array));
    throw std::invalid_argument("u must have length len(y) - 1 = " + std::to_string(rows - 1) + " (y has " +
                                std::to_string(rows) + " rows), got " + std::to_string(len));
  }
  require_horizon("N (the length of u)", len);
  run.y.assign(rows, Model::Output::Zero(ny));
  const double* v = run.y_array.data();
  for (py::ssize_t k = 0; k < rows; ++k)
    for (int i = 0; i < ny; ++i) run.y[k](i) = v[k * ny + i];
  return run;
}

}  // namespace sasc::bind
