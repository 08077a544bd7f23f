// The double inverted pendulum on a cart (double_pendulum.hpp): the model class and its solvers.
#include "../bind_plant.hpp"
#include "../model_methods.hpp"
#include "sasc/double_pendulum.hpp"
#include "../initialised.hpp"

namespace sasc::bind {

void bind_double_pendulum(py::module_& m) {
  py::class_<DoublePendulumCart> cls(m, "DoublePendulumCart", uninitialised_refused(), R"doc(
Double inverted pendulum on a cart: point masses m1, m2 at the ends of massless rods l1, l2, the
first hinged on a cart of mass M driven by the force u [N]; angles from the upright, each absolute.

State x = (x_cart, theta1, theta2, x_cart_dot, theta1_dot, theta2_dot), output y = (x_cart,
theta1, theta2). The discrete map is one Euler step of the Lagrangian dynamics, or RK4.
)doc");
  cls.def(py::init([](const py::object& M, const py::object& m1, const py::object& m2, const py::object& l1,
                      const py::object& l2, const py::object& g, const py::object& tau, const py::object& integrator) {
             return DoublePendulumCart(DoublePendulumParams{
                 as_real(M, "M"), as_real(m1, "m1"), as_real(m2, "m2"), as_real(l1, "l1"), as_real(l2, "l2"),
                 as_real(g, "g"), as_real(tau, "tau"),
                 parse_integrator(as_choice(integrator, "integrator", "'euler' or 'rk4'"))});
           }),
           py::kw_only(), py::arg("M") = DoublePendulumParams{}.M, py::arg("m1") = DoublePendulumParams{}.m1,
           py::arg("m2") = DoublePendulumParams{}.m2, py::arg("l1") = DoublePendulumParams{}.l1,
           py::arg("l2") = DoublePendulumParams{}.l2, py::arg("g") = DoublePendulumParams{}.g,
           py::arg("tau") = DoublePendulumParams{}.tau, py::arg("integrator") = "euler")
      .def_property_readonly("M", [](const DoublePendulumCart& c) { return c.params().M; })
      .def_property_readonly("m1", [](const DoublePendulumCart& c) { return c.params().m1; })
      .def_property_readonly("m2", [](const DoublePendulumCart& c) { return c.params().m2; })
      .def_property_readonly("l1", [](const DoublePendulumCart& c) { return c.params().l1; })
      .def_property_readonly("l2", [](const DoublePendulumCart& c) { return c.params().l2; })
      .def_property_readonly("g", [](const DoublePendulumCart& c) { return c.params().g; })
      .def_property_readonly("tau", [](const DoublePendulumCart& c) { return c.params().tau; })
      .def_property_readonly("integrator",
                             [](const DoublePendulumCart& c) { return std::string(integrator_name(c.params().integrator)); })
      .def(
          "energy",
          [](const DoublePendulumCart& c, const py::object& x) {
            return c.energy(read_vector<DoublePendulumCart::State>(x, "x", c.nx()));
          },
          py::arg("x"), "Total energy T + V [J].")
      .def("__repr__", [](const py::object& self) {
        const auto& p = initialised_value<DoublePendulumCart>(self).params();
        const auto f = [](double v) { return py::repr(py::float_(v)).cast<std::string>(); };
        return "DoublePendulumCart(M=" + f(p.M) + ", m1=" + f(p.m1) + ", m2=" + f(p.m2) + ", l1=" + f(p.l1) +
               ", l2=" + f(p.l2) + ", g=" + f(p.g) + ", tau=" + f(p.tau) + ", integrator='" +
               integrator_name(p.integrator) + "')";
      })
      .def(py::pickle(
          [](const DoublePendulumCart& c) {
            const auto& p = c.params();
            return py::make_tuple(p.M, p.m1, p.m2, p.l1, p.l2, p.g, p.tau, std::string(integrator_name(p.integrator)));
          },
          [](const py::tuple& t) {
            return DoublePendulumCart(DoublePendulumParams{t[0].cast<double>(), t[1].cast<double>(), t[2].cast<double>(),
                                                           t[3].cast<double>(), t[4].cast<double>(), t[5].cast<double>(),
                                                           t[6].cast<double>(), parse_integrator(t[7].cast<std::string>())});
          }));
  bind_model_methods<DoublePendulumCart>(cls);
  bind_plant<DoublePendulumCart>(m, "DoublePendulumCart");
}

}  // namespace sasc::bind
