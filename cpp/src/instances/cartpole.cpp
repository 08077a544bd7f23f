// The solvers for the cart-pole of the paper (cartpole.hpp).
#include "sasc/cartpole.hpp"
#include "sasc/instantiate.hpp"

SASC_INSTANTIATE(sasc::CartPole)
