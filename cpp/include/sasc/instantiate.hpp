#pragma once
/// \file instantiate.hpp
/// Every solver for one model, compiled in one unit: for a model of your own built outside this
/// project's CMake, one .cpp includes the model's header and this one and writes
/// `SASC_INSTANTIATE(MyModel)`. The built-in plants are compiled piece by piece instead, one unit
/// per plant and piece (instances.hpp, cmake/sasc_instances.cmake); a model of your own can do the
/// same, or compile only the pieces it uses with SASC_INSTANTIATE_PIECE (examples/cpp_model).

#include "sasc/impl/estimator_impl.hpp"
#include "sasc/impl/ilqr_impl.hpp"
#include "sasc/impl/lqr_impl.hpp"
#include "sasc/impl/monte_carlo_impl.hpp"
#include "sasc/impl/mpc_impl.hpp"
#include "sasc/impl/noise_impl.hpp"
#include "sasc/impl/problem_impl.hpp"
#include "sasc/impl/sasc_impl.hpp"
#include "sasc/instances.hpp"

/// Explicit instantiations of every piece for `Model` (at namespace scope, outside any namespace).
#define SASC_INSTANTIATE(Model)  \
  namespace sasc {               \
  SASC_ALL_PIECES(template, Model) \
  }
