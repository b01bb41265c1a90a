// Membrane FEM core (placeholder until the FEM issue lands). Plain Eigen, no Python.
#pragma once
#include <string>
namespace pneuform {
std::string core_version();
}
