#include <pybind11/pybind11.h>
#include "membrane.hpp"
namespace py = pybind11;
PYBIND11_MODULE(_membrane, m) {
  m.doc() = "Membrane FEM core of compas_pneuform (C++/Eigen).";
  m.def("core_version", &pneuform::core_version);
}
