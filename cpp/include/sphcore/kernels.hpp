// SPH weight functions (kernels).
//
// Convention, one for every kernel:  W(x, h) = sigma_D / h^D * f(q),  q = |x| / h,
// with compact support q <= radius(). sigma_D normalises W to unit integral over R^D; it is derived
// at construction (closed form where one exists, otherwise Gauss-Legendre quadrature), never typed
// in from a table.
//
// Every kernel is a stateless value type (its parameters are members), templated on the scalar
// type. The shape f and its q-derivatives df, d2f take the dimension as a template argument, since
// the Wendland functions differ in 1D; the others ignore it. One-sided conventions: at q = 0 the
// right-sided value, at an interior knot and at q = radius() the piece on the left; f = 0 beyond.
//
// Thread safety: kernel objects are immutable after construction; every const member may be called
// concurrently.
//
// The kernels live in kernels/: base.hpp (the convention and KernelBase), paper.hpp (the kernels
// of Yuan, Fu & Yu) and standard.hpp (B-splines, Wendland, Gaussian).
#pragma once

#include "sphcore/kernels/base.hpp"
#include "sphcore/kernels/paper.hpp"
#include "sphcore/kernels/standard.hpp"
