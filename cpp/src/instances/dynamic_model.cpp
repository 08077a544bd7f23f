// The solvers for models whose sizes are known at run time only (dynamic_model.hpp): a model
// written in Python and the linear model of any nx, nu, ny.
#include "sasc/dynamic_model.hpp"
#include "sasc/instantiate.hpp"

SASC_INSTANTIATE(sasc::DynamicModel)
