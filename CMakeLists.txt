cmake_minimum_required(VERSION 3.18...3.31)

# One version number, in version.hpp.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sphcore/version.hpp" _sphcore_version_line
     REGEX "^#define SPHCORE_VERSION \"[0-9.]+\"")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" _sphcore_version "${_sphcore_version_line}")
project(sphcore VERSION ${_sphcore_version} LANGUAGES CXX)

if(DEFINED SKBUILD)
  set(_sphcore_python_default ON)
else()
  set(_sphcore_python_default OFF)
endif()
option(SPHCORE_BUILD_PYTHON "Build the Python extension sphcore._core" ${_sphcore_python_default})
option(SPHCORE_INSTALL "Install the headers and the CMake package" ON)
option(SPHCORE_BUILD_TESTS "Build the C++ tests (cpp/tests, doctest), run by ctest" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(sphcoreFindEigen)
sphcore_find_eigen()

if(SPHCORE_BUILD_PYTHON)
  # Inside the wheel everything lives below the package folder, so that sphcore.get_include()
  # and sphcore.get_cmake_dir() can point at it.
  set(_sphcore_prefix "sphcore/")
else()
  set(_sphcore_prefix "")
endif()
set(SPHCORE_INSTALL_INCLUDEDIR "${_sphcore_prefix}${CMAKE_INSTALL_INCLUDEDIR}")
set(SPHCORE_INSTALL_CMAKEDIR "${_sphcore_prefix}${CMAKE_INSTALL_DATADIR}/cmake/sphcore")

# The header-only library: plain C++17 + Eigen, no Python.
add_library(sphcore INTERFACE)
add_library(sphcore::sphcore ALIAS sphcore)
target_include_directories(sphcore INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
                                             $<INSTALL_INTERFACE:${SPHCORE_INSTALL_INCLUDEDIR}>)
target_compile_features(sphcore INTERFACE cxx_std_17)
target_link_libraries(sphcore INTERFACE Eigen3::Eigen)

# sphcore::openmp: the same headers with OpenMP threads (without it NeighbourSum runs on one
# thread, whatever `threads` asks) and the flags that let the pair loops vectorise without
# changing any computed value.
find_package(OpenMP COMPONENTS CXX)
add_library(sphcore_openmp INTERFACE)
add_library(sphcore::openmp ALIAS sphcore_openmp)
set_target_properties(sphcore_openmp PROPERTIES EXPORT_NAME openmp)
target_link_libraries(sphcore_openmp INTERFACE sphcore)
if(OpenMP_CXX_FOUND)
  target_link_libraries(sphcore_openmp INTERFACE OpenMP::OpenMP_CXX)
endif()
target_compile_options(sphcore_openmp INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno -fno-trapping-math>)

if(SPHCORE_INSTALL)
  include(CMakePackageConfigHelpers)
  install(DIRECTORY cpp/include/sphcore DESTINATION ${SPHCORE_INSTALL_INCLUDEDIR})
  install(TARGETS sphcore sphcore_openmp EXPORT sphcoreTargets INCLUDES DESTINATION ${SPHCORE_INSTALL_INCLUDEDIR})
  install(EXPORT sphcoreTargets NAMESPACE sphcore:: DESTINATION ${SPHCORE_INSTALL_CMAKEDIR})
  configure_package_config_file(cmake/sphcoreConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/sphcoreConfig.cmake"
                                INSTALL_DESTINATION ${SPHCORE_INSTALL_CMAKEDIR})
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/sphcoreConfigVersion.cmake"
                                   COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/sphcoreConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/sphcoreConfigVersion.cmake"
                cmake/sphcoreFindEigen.cmake
          DESTINATION ${SPHCORE_INSTALL_CMAKEDIR})
endif()

if(SPHCORE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
endif()

if(SPHCORE_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  find_package(OpenMP COMPONENTS CXX)

  pybind11_add_module(_core MODULE
    python/bindings/module.cpp
    python/bindings/register_kernels.cpp
    python/bindings/register_interpolate.cpp
    python/bindings/register_projection.cpp
    python/bindings/engine_1d.cpp
    python/bindings/engine_2d.cpp
    python/bindings/engine_3d.cpp)
  target_link_libraries(_core PRIVATE sphcore::sphcore)
  if(OpenMP_CXX_FOUND)
    target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
  endif()
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(_core PRIVATE -Wall -Wextra)
    # Lets the interpolation pair loops vectorise (sqrt without errno, branch-free kernel pieces);
    # neither flag changes any computed value.
    target_compile_options(_core PRIVATE -fno-math-errno -fno-trapping-math)
  endif()
  # Opt-in, for builds that stay on the machine that made them: wider vectors in the pair loops.
  option(SPHCORE_NATIVE_ARCH "Build _core for this machine's CPU (-march=native; not portable)" OFF)
  if(SPHCORE_NATIVE_ARCH AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(_core PRIVATE -march=native)
  endif()
  install(TARGETS _core DESTINATION sphcore)
endif()
