# Eigen 3.4: the system's (Debian's libeigen3-dev) when installed, otherwise the headers of the
# PyPI wheel cmeel-eigen found on the Python path (it keeps its CMake package under
# cmeel.prefix/share/eigen3/cmake). Nothing is downloaded here.
macro(sphcore_find_eigen)
  find_package(Eigen3 3.4 CONFIG QUIET)
  if(NOT Eigen3_FOUND)
    find_package(Python 3.9 COMPONENTS Interpreter QUIET)
    if(Python_EXECUTABLE)
      execute_process(
        COMMAND "${Python_EXECUTABLE}" -c
                "import os, sys; print(';'.join(p for p in (os.path.join(e, 'cmeel.prefix') for e in sys.path) if os.path.isdir(p)))"
        OUTPUT_VARIABLE _sphcore_cmeel_prefixes
        OUTPUT_STRIP_TRAILING_WHITESPACE)
    endif()
    find_package(Eigen3 3.4 CONFIG QUIET PATHS ${_sphcore_cmeel_prefixes})
  endif()
  if(NOT Eigen3_FOUND)
    message(FATAL_ERROR "sphcore needs Eigen 3.4: install Debian's libeigen3-dev, or 'pip install cmeel-eigen', "
                        "or point CMAKE_PREFIX_PATH at an Eigen 3.4 install.")
  endif()
  message(STATUS "sphcore: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")
endmacro()
