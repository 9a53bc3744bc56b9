"""sphcore: exactly normalised SPH kernels and a fast neighbour-sum interpolator.

Kernels: :func:`kernel` (by name; :func:`kernel_names` lists them) gives a :class:`Kernel` with
``W``, its derivatives and gradients, each exactly normalised in 1, 2 and 3 dimensions.
Interpolation of particle fields: :func:`interpolate`, :func:`gradient`, :func:`density`,
:func:`divergence`, :func:`curl`, :func:`to_grid`, :func:`slice`, :func:`line`, or an
:class:`Interpolator` that bins the particles once; smoothing lengths from the particles
themselves (self-consistent with the density, or from the k-th neighbour):
:func:`smoothing_lengths`. Quick plots of slices, grids and lines with
matplotlib: :mod:`sphcore.plot`. The particles of GADGET, AREPO, SWIFT and GIZMO HDF5 snapshots
as lazy dask arrays (with h5py and dask): :mod:`sphcore.io`. The study of the paper's claims is
:mod:`sphcore.analysis.study` (``sphcore report``).

Examples
--------
>>> import numpy as np
>>> import sphcore
>>> k = sphcore.kernel("m4")          # or "W_eps", eps=0.1
>>> np.round(k.W([0.0, 0.5, 1.5], 1.0, 3), 6)      # W(r, h, dim), exactly normalised in 3D
array([0.31831 , 0.228785, 0.009947])
"""

from __future__ import annotations

from pathlib import Path

from . import _core

# sphcore.plot imports matplotlib only when one of its functions is called, so importing it here
# costs nothing and makes `sphcore.plot.image` work after `import sphcore`, as an ordinary
# attribute that type checkers and completion see (a lazy module __getattr__ would make a type
# checker accept any misspelt sphcore.<name>). It is not in __all__: a module, not a function.
# sphcore.io is imported for the same reason, and imports h5py and dask the same way.
from . import io as io
from . import plot as plot
from ._interpolation import (
    Diagnostics,
    Interpolator,
    curl,
    density,
    divergence,
    gradient,
    grid_points,
    interpolate,
    line,
    line_points,
    slice,
    slice_points,
    smoothing_lengths,
    to_grid,
)
from ._projections import project
from .kernels import Kernel, KernelSpec, kernel, kernel_catalogue, kernel_names

__version__: str = _core.__version__
has_openmp: bool = bool(_core.has_openmp)
#: The instruction set of the pair loops: "avx512", "avx2" (x86-64 CPUs with AVX-512F, or AVX2
#: and FMA, chosen at import) or "portable". SPHCORE_SIMD=portable|avx2|avx512 in the environment
#: before importing caps it.
vector_loops: str = str(_core.vector_loops)

__all__ = [
    "Diagnostics",
    "Interpolator",
    "Kernel",
    "KernelSpec",
    "__version__",
    "curl",
    "density",
    "divergence",
    "get_cmake_dir",
    "get_include",
    "gradient",
    "grid_points",
    "has_openmp",
    "interpolate",
    "kernel",
    "kernel_catalogue",
    "kernel_names",
    "line",
    "line_points",
    "project",
    "slice",
    "slice_points",
    "smoothing_lengths",
    "to_grid",
    "vector_loops",
]


def get_include() -> str:
    """The folder holding the C++ headers (``#include <sphcore/sphcore.hpp>``).

    Returns
    -------
    str
        An absolute path inside the installed package; add it (and Eigen's) to the include path,
        or use the CMake package of :func:`get_cmake_dir`.

    Examples
    --------
    >>> from pathlib import Path
    >>> (Path(sphcore.get_include()) / "sphcore" / "sphcore.hpp").is_file()
    True
    """
    return str(Path(__file__).resolve().parent / "include")


def get_cmake_dir() -> str:
    """The folder holding ``sphcoreConfig.cmake``: pass it as ``-Dsphcore_DIR=...``.

    Returns
    -------
    str
        An absolute path inside the installed package. ``find_package(sphcore CONFIG)`` then
        gives the targets ``sphcore::sphcore`` and ``sphcore::openmp``.

    Examples
    --------
    >>> from pathlib import Path
    >>> (Path(sphcore.get_cmake_dir()) / "sphcoreConfig.cmake").is_file()
    True
    """
    return str(Path(__file__).resolve().parent / "share" / "cmake" / "sphcore")
