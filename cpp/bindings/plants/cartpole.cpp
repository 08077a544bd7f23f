// The solvers for the cart-pole (bind_plant.hpp); the CartPole class itself is bound in bind_model.cpp.
#include "../bind_plant.hpp"
#include "sasc/cartpole.hpp"

namespace sasc::bind {
void bind_cartpole_solvers(py::module_& m) { bind_plant<CartPole>(m, "CartPole"); }
}  // namespace sasc::bind
