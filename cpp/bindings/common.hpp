// Shared argument checks and array conversions of the bindings (bad input -> ValueError naming
// the argument). Header-only; included by each topic's binder.
#pragma once
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <string>

#include "core/model.hpp"

namespace pneuform_bindings {

namespace py = pybind11;
using namespace pneuform;

inline void require(bool ok, const std::string& msg) {
  if (!ok) throw py::value_error(msg);
}

inline void check_rows(const RowMatX3d& a, int n, const char* name) {
  require(a.rows() == n, std::string(name) + " must have shape (" + std::to_string(n) + ", 3), got (" +
                             std::to_string(a.rows()) + ", 3)");
  require(a.allFinite(), std::string(name) + " contains NaN or inf");
}

inline Eigen::VectorXd flat(const RowMatX3d& a) { return Eigen::Map<const Eigen::VectorXd>(a.data(), a.size()); }

inline RowMatX3d unflat(const Eigen::VectorXd& v) { return Eigen::Map<const RowMatX3d>(v.data(), v.size() / 3, 3); }

void bind_geometry(py::module_& m);
void bind_linalg(py::module_& m);
void bind_model(py::module_& m);

}  // namespace pneuform_bindings
