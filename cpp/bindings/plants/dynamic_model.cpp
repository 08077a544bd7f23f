// The solvers for the run-time-sized model (a PythonModel, a DynamicModel.linear); the classes
// themselves are bound in bind_dynamic_model.cpp.
#include "../bind_plant.hpp"
#include "sasc/dynamic_model.hpp"

namespace sasc::bind {
void bind_dynamic_model_solvers(py::module_& m) { bind_plant<DynamicModel>(m, "DynamicModel"); }
}  // namespace sasc::bind
