# C++ tests of the headers (doctest, from Debian's doctest-dev or any CMake package of it), run
# by ctest. The interpolation tests run with the instruction set chosen at run time and again
# with each lower one forced by SPHCORE_SIMD (portable, avx2), each against a brute-force sum;
# test_lanes.cpp also compares every set the CPU has with the portable one in one process.
find_package(doctest REQUIRED)
find_package(OpenMP COMPONENTS CXX)

add_executable(sphcore_tests main.cpp test_kernels.cpp test_search.cpp test_corrections.cpp test_lanes.cpp
                              test_interpolate_1d.cpp test_interpolate_2d.cpp test_interpolate_3d.cpp
                              test_projection.cpp)
target_link_libraries(sphcore_tests PRIVATE sphcore::sphcore doctest::doctest)
if(OpenMP_CXX_FOUND)
  target_link_libraries(sphcore_tests PRIVATE OpenMP::OpenMP_CXX)
endif()
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # -Wno-maybe-uninitialized: GCC 12 flags its own AVX-512 intrinsics (`__Y = __Y`).
  target_compile_options(sphcore_tests PRIVATE -Wall -Wextra -Wno-maybe-uninitialized -fno-math-errno
                                               -fno-trapping-math)
endif()

add_test(NAME sphcore_tests COMMAND sphcore_tests)
foreach(simd portable avx2)
  add_test(NAME sphcore_tests_${simd}_loops COMMAND sphcore_tests --test-suite=interpolate,lanes)
  set_tests_properties(sphcore_tests_${simd}_loops PROPERTIES ENVIRONMENT "SPHCORE_SIMD=${simd}")
endforeach()
