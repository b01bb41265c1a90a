#include "membrane.hpp"
#include <Eigen/Core>
namespace pneuform {
std::string core_version() {
  return "eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
         std::to_string(EIGEN_MINOR_VERSION);
}
}  // namespace pneuform
