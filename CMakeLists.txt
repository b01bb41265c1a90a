cmake_minimum_required(VERSION 3.18)
project(compas_pneuform LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

# Eigen comes from PyPI (cmeel-eigen); its CMake config sits under site-packages/cmeel.prefix,
# which CMake does not search by itself. Ask the build's Python where it is.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import cmeel, os; print(os.path.join(os.path.dirname(os.path.dirname(cmeel.__file__)), 'cmeel.prefix'))"
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
find_package(Eigen3 3.4 CONFIG REQUIRED HINTS "${CMEEL_PREFIX}")

add_library(pneuform_core STATIC cpp/membrane.cpp cpp/loads.cpp cpp/model.cpp cpp/solver.cpp)
target_include_directories(pneuform_core PUBLIC cpp)
target_link_libraries(pneuform_core PUBLIC Eigen3::Eigen)
set_target_properties(pneuform_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(pneuform_core PRIVATE -O3)

pybind11_add_module(_membrane cpp/bindings/membrane_bindings.cpp)
target_link_libraries(_membrane PRIVATE pneuform_core)
install(TARGETS _membrane LIBRARY DESTINATION compas_pneuform/fem)
