// The one compiled module of compas_pneuform: each topic is bound by its own file.
#include "bindings/common.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "Compiled core of compas_pneuform (C++/Eigen): closest points on triangles, sparse Cholesky, SVK CST membrane, loads, Newton solver.";
  m.def("core_version", &pneuform::core_version);
  pneuform_bindings::bind_geometry(m);
  pneuform_bindings::bind_linalg(m);
  pneuform_bindings::bind_model(m);
}
