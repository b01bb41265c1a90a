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

# Instruction set. The default is the portable baseline of the target (x86-64: SSE2; arm64:
# NEON), so `pip wheel .` and the CI wheels run on any machine of their platform. The dense
# kernels of the supernodal Cholesky (Eigen GEMM/LLT/TRSM) run about 2x faster with AVX2+FMA
# (10k-triangle disc tangent: 31 ms -> 16 ms per factorisation), so a source build for the
# building machine can opt in:
#   pip install . -Ccmake.define.PNEUFORM_NATIVE=ON      (what `make install` does)
# (the choice is cached in the build directory build/<wheel tag>: pass =OFF to go back).
# The flag goes on every target: Eigen's fixed-size alignment must agree across translation units.
option(PNEUFORM_NATIVE "Compile for the building machine's instruction set (-march=native); OFF: portable" OFF)
include(CheckCXXCompilerFlag)
set(PNEUFORM_ARCH_FLAGS "")
if(PNEUFORM_NATIVE)
  check_cxx_compiler_flag(-march=native PNEUFORM_HAS_MARCH_NATIVE)
  if(PNEUFORM_HAS_MARCH_NATIVE)
    set(PNEUFORM_ARCH_FLAGS -march=native)
  endif()
endif()

add_library(pneuform_core STATIC cpp/core/membrane.cpp cpp/core/tension_field.cpp cpp/core/loads.cpp cpp/core/cable.cpp
  cpp/core/model.cpp cpp/core/solver.cpp cpp/core/patch.cpp cpp/core/pullback.cpp
  cpp/linalg/cholesky.cpp cpp/linalg/ldlt.cpp cpp/geometry/closest.cpp)
target_include_directories(pneuform_core PUBLIC cpp)
target_link_libraries(pneuform_core PUBLIC Eigen3::Eigen)
set_target_properties(pneuform_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(pneuform_core PUBLIC $<IF:$<CXX_COMPILER_ID:MSVC>,/O2,-O3> ${PNEUFORM_ARCH_FLAGS})
# The closest-point kernels keep the roundings of the numpy code they replaced (no fused
# multiply-adds, numpy's summation orders): the same distances on every path and instruction set.
set_source_files_properties(cpp/geometry/closest.cpp PROPERTIES COMPILE_OPTIONS
  $<IF:$<CXX_COMPILER_ID:MSVC>,/fp:precise,-ffp-contract=off>)

# One compiled module, compas_pneuform._core; each topic is bound by its own file.
pybind11_add_module(_core cpp/bindings/module.cpp cpp/bindings/geometry.cpp cpp/bindings/linalg.cpp
  cpp/bindings/model.cpp)
target_link_libraries(_core PRIVATE pneuform_core)
install(TARGETS _core LIBRARY DESTINATION compas_pneuform)
