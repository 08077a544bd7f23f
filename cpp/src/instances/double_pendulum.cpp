// The solvers for the double inverted pendulum on a cart (double_pendulum.hpp).
#include "sasc/double_pendulum.hpp"
#include "sasc/instantiate.hpp"

SASC_INSTANTIATE(sasc::DoublePendulumCart)
