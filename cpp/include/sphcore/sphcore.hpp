// sphcore: SPH kernels and interpolation, header-only C++17 on Eigen. The umbrella header.
#pragma once

#include "sphcore/correction.hpp"
#include "sphcore/interpolate.hpp"
#include "sphcore/kernel_registry.hpp"
#include "sphcore/kernels.hpp"
#include "sphcore/projection.hpp"
#include "sphcore/search/cell_grid.hpp"
#include "sphcore/types.hpp"
#include "sphcore/version.hpp"
