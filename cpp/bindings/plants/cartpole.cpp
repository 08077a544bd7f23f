// The paper's cart-pole (cartpole.hpp): the CartPole class, with its batched evaluation, and its solvers.
#include <pybind11/stl.h>

#include <cmath>
#include <string>

#include "../bind_plant.hpp"
#include "../convert.hpp"
#include "../model_methods.hpp"
#include "sasc/cartpole.hpp"
#include "../initialised.hpp"

namespace sasc::bind {

namespace {

/// Reads x as one state (4,) or a batch (n, 4), and u as a scalar or (n,) to match.
struct StateBatch {
  Array x;
  Array u;
  bool single;
  py::ssize_t n;
};

StateBatch read_batch(const py::object& x_obj, const py::object& u_obj) {
  StateBatch b{as_array(x_obj, "x"), as_array(u_obj, "u"), true, 1};
  if (b.x.ndim() == 1 && b.x.shape(0) == kNx) {
    if (b.u.size() != 1 || b.u.ndim() > 1)
      throw std::invalid_argument("u must be a scalar when x has shape (4,), got shape " + shape_str(b.u));
    return b;
  }
  if (b.x.ndim() == 2 && b.x.shape(1) == kNx) {
    b.single = false;
    b.n = b.x.shape(0);
    if (b.u.ndim() != 1 || b.u.shape(0) != b.n)
      throw std::invalid_argument("u must have shape (" + std::to_string(b.n) + ",) to match x of shape " +
                                  shape_str(b.x) + ", got " + shape_str(b.u));
    return b;
  }
  throw std::invalid_argument("x must have shape (4,) or (n, 4), got " + shape_str(b.x));
}

State row(const Array& x, py::ssize_t i) { return Eigen::Map<const State>(x.data() + i * kNx); }

/// The model is evaluated in plain double precision: a huge but finite input can overflow. Such a
/// value is never handed back; the error names the input that caused it.
[[noreturn]] void overflow(const char* what, const StateBatch& b, py::ssize_t i) {
  throw std::invalid_argument(std::string("x, u: ") + what + " is not finite in double precision for x = " +
                              values_str(b.x.data() + i * kNx, kNx) + ", u = " + py::repr(py::float_(b.u.data()[i])).cast<std::string>() +
                              (b.single ? std::string() : " (row " + std::to_string(i) + ")") +
                              ": the input is too large for the model");
}

template <class Fn>
py::array_t<double> map_states(const StateBatch& b, const char* what, Fn&& fn) {
  py::array_t<double> out = b.single ? py::array_t<double>(kNx) : py::array_t<double>({b.n, py::ssize_t(kNx)});
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < b.n; ++i) {
    const State v = fn(row(b.x, i), b.u.data()[i]);
    if (!v.allFinite()) overflow(what, b, i);
    Eigen::Map<State>(o + i * kNx) = v;
  }
  return out;
}

}  // namespace

void bind_cartpole(py::module_& m) {
  py::class_<CartPole> cartpole(m, "CartPole", uninitialised_refused(), R"doc(
Inverted pendulum on a cart, paper eqs. (1)-(20).

State x = (theta, theta_dot, x_cart, x_cart_dot) [rad, rad/s, m, m/s], control u = force [N],
output y = h(x) = (theta, x_cart). The discrete map is the paper's Euler step (eqs. 15-18) or,
with integrator="rk4", one classical Runge-Kutta step of eq. (13).
)doc");
  bind_model_properties<CartPole>(cartpole);
  cartpole
      .def(py::init([](const py::object& M, const py::object& m_, const py::object& l, const py::object& g,
                       const py::object& tau, const py::object& integrator) {
             return CartPole(CartPoleParams{as_real(M, "M"), as_real(m_, "m"), as_real(l, "l"), as_real(g, "g"),
                                            as_real(tau, "tau"),
                                            parse_integrator(as_choice(integrator, "integrator", "'euler' or 'rk4'"))});
           }),
           py::kw_only(), py::arg("M") = 0.6, py::arg("m") = 0.3, py::arg("l") = 0.35, py::arg("g") = 9.81,
           py::arg("tau") = 0.05, py::arg("integrator") = "euler")
      .def_property_readonly("M", [](const CartPole& c) { return c.params().M; })
      .def_property_readonly("m", [](const CartPole& c) { return c.params().m; })
      .def_property_readonly("l", [](const CartPole& c) { return c.params().l; })
      .def_property_readonly("g", [](const CartPole& c) { return c.params().g; })
      .def_property_readonly("tau", [](const CartPole& c) { return c.params().tau; })
      .def_property_readonly("integrator", [](const CartPole& c) { return std::string(integrator_name(c.params().integrator)); })
      .def(
          "step",
          [](const CartPole& c, const py::object& x, const py::object& u) {
            return map_states(read_batch(x, u), "f(x, u)", [&](const State& xi, double ui) { return c.step(xi, ui); });
          },
          py::arg("x"), py::arg("u"), "Discrete map f(x, u), eq. (14). x: (4,) or (n, 4); u: scalar or (n,).")
      .def(
          "continuous",
          [](const CartPole& c, const py::object& x, const py::object& u) {
            return map_states(read_batch(x, u), "xdot", [&](const State& xi, double ui) { return c.continuous(xi, ui); });
          },
          py::arg("x"), py::arg("u"), "Right-hand side of eq. (13). x: (4,) or (n, 4); u: scalar or (n,).")
      .def(
          "jacobians",
          [](const CartPole& c, const py::object& x, const py::object& u) {
            const StateBatch b = read_batch(x, u);
            py::array_t<double> A = b.single ? py::array_t<double>({4, 4}) : py::array_t<double>({b.n, py::ssize_t(4), py::ssize_t(4)});
            py::array_t<double> B = b.single ? py::array_t<double>({4, 1}) : py::array_t<double>({b.n, py::ssize_t(4), py::ssize_t(1)});
            State next, Bi;
            MatXX Ai;
            for (py::ssize_t i = 0; i < b.n; ++i) {
              c.step_jacobians(row(b.x, i), b.u.data()[i], next, Ai, Bi);
              if (!Ai.allFinite() || !Bi.allFinite()) overflow("the Jacobian A = df/dx or B = df/du", b, i);
              Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(A.mutable_data() + 16 * i) = Ai;
              Eigen::Map<State>(B.mutable_data() + 4 * i) = Bi;
            }
            return py::make_tuple(A, B);
          },
          py::arg("x"), py::arg("u"),
          "Jacobians (A, B) of the discrete map: A = df/dx (4, 4), B = df/du (4, 1); batched (n, 4, 4), (n, 4, 1).")
      .def(
          "energy",
          [](const CartPole& c, const py::object& x) {
            Array a = as_array(x, "x");
            auto energy = [&](py::ssize_t i) {
              const double e = c.energy(row(a, i));
              if (!std::isfinite(e))
                throw std::invalid_argument("x: the energy is not finite in double precision for x = " +
                                            values_str(a.data() + i * kNx, kNx) + ": the input is too large for the model");
              return e;
            };
            if (a.ndim() == 1 && a.shape(0) == kNx) return py::cast(energy(0));
            if (a.ndim() != 2 || a.shape(1) != kNx)
              throw std::invalid_argument("x must have shape (4,) or (n, 4), got " + shape_str(a));
            py::array_t<double> out(a.shape(0));
            for (py::ssize_t i = 0; i < a.shape(0); ++i) out.mutable_data()[i] = energy(i);
            return py::object(out);
          },
          py::arg("x"), "Total energy T + V [J], eqs. (4)-(5).")
      .def_property_readonly_static(
          "C", [](const py::object&) { return to_array(Eigen::MatrixXd(CartPole::output_jacobian())); },
          "Output Jacobian C = dh/dx (2, 4), eq. (30).")
      .def("__repr__", [](const py::object& self) {
        const auto& p = initialised_value<CartPole>(self).params();
        return "CartPole(M=" + py::repr(py::float_(p.M)).cast<std::string>() + ", m=" +
               py::repr(py::float_(p.m)).cast<std::string>() + ", l=" + py::repr(py::float_(p.l)).cast<std::string>() +
               ", g=" + py::repr(py::float_(p.g)).cast<std::string>() + ", tau=" +
               py::repr(py::float_(p.tau)).cast<std::string>() + ", integrator='" + integrator_name(p.integrator) + "')";
      })
      .def(py::pickle(
          [](const CartPole& c) {
            const auto& p = c.params();
            return py::make_tuple(p.M, p.m, p.l, p.g, p.tau, std::string(integrator_name(p.integrator)));
          },
          [](const py::tuple& t) {
            if (t.size() != 6) throw std::invalid_argument("CartPole: a pickled state has 6 entries");
            return CartPole(CartPoleParams{t[0].cast<double>(), t[1].cast<double>(), t[2].cast<double>(),
                                           t[3].cast<double>(), t[4].cast<double>(),
                                           parse_integrator(t[5].cast<std::string>())});
          }));

  bind_plant<CartPole>(m, "CartPole");
}

}  // namespace sasc::bind
