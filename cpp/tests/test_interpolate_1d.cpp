// NeighbourSum in 1D against a brute-force sum over every pair (interpolate_checks.hpp): several
// kernels, open and periodic boxes, one h and h per particle, h over two decades, every smoothing
// mode, values, gradients and kernel sums, identical for 1 and 2 threads. Run by ctest with the loops
// chosen at run time and with each lower instruction set forced.
#include "interpolate_checks.hpp"

using namespace sphcore_test;

TEST_SUITE("interpolate") {
  TEST_CASE("1D: NeighbourSum equals the brute-force sums") { check_dimension<1>(11); }
}
