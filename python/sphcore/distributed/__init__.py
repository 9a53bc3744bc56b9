"""sphcore on a Dask cluster: :func:`to_grid`, :func:`project`, :func:`interpolate`,
:func:`density` and :func:`smoothing_lengths`, with the arguments of their namesakes in
:mod:`sphcore` (and ``blocks``), for particles given as ``dask.array`` arrays chunked along the
particles, or as NumPy arrays; the results are lazy ``dask.array`` arrays.

It needs ``dask[array]``, and ``distributed`` for a cluster (the ``dask`` extra: ``pip install
"sphcore[dask]"``): ``import sphcore`` does not import them, ``import sphcore.distributed`` does.
The work runs on the active scheduler, a ``distributed.Client`` if one exists, else Dask's
default; nothing here schedules tasks.

Design
------
Decomposition of the output, balanced by particles. The output (the cells of a grid, the pixels
of an image, the query points) is cut into blocks by a kd split of a seeded random sample of the
particles (of the query points for :func:`interpolate` and :func:`density`): each split shares
the region's sample points between its two halves in proportion to the blocks each half gets,
along the region's longest side, so blocks follow the particles and not the volume -- a cluster
holding half the particles of a uniform background is cut into half of the blocks, instead of
landing on one worker. Cuts of grids and images lie on cell or pixel edges; the blocks of query
points tile all of space. A coarse grid of equal cells would put the cluster in a few of them,
and a grid cut at each axis' quantiles balances the slabs but not their crossings. The sample is
computed when the function is called (it shapes the graph; every other step is lazy). There are
four blocks per worker thread (``blocks=`` sets the number): the work of a block is not only its
particle count (a scattered grid costs each particle the cells in its support), and several
blocks per worker let the scheduler even that out.

A halo per block. Particle j is needed by a block when its support reaches the block's box: the
distance from x_j to the box is below ``R h_j`` with ``h_mode="scatter"``, ``R h_q`` with the
largest query length of the block (``"gather"``), ``R max(h_j, h_q)`` (``"symmetric"``, whose pair
length is the mean of the two), R the kernel's support radius. Shepard normalisation and the
linear correction sum over the same neighbours, so the same halo serves them. On periodic axes
the distance is the minimum image's: halos wrap around the box. An image's halo is tested per
axis (the support's bounding square against the block): a pixel inside that square but outside
the support still gets a share at the rounding level from the exact pixel integration, and
keeping it keeps those bits. One task per particle chunk tests its particles against every
block's box in one vectorised NumPy pass (taking particles within 1e-6 of their reach beyond it
too, which adds nothing) and checks the chunk's values (finite, > 0, inside a periodic box),
naming a bad particle by its index in the whole array. A block's halo is its selections of the
chunks in chunk order, that is in the particles' global order: the same particles in the same
order whatever the chunks, so a result does not depend on them, bit for bit.

Each block by the single-machine code. One task per block calls, on its halo,
:func:`sphcore.to_grid` scattering on the block's bounds, :func:`sphcore.interpolate` at the
block's points (for a grid that :func:`sphcore.to_grid` would gather: at the whole grid's cell
centres, the same doubles :func:`sphcore.grid_points` gives), :func:`sphcore.density`, or
:func:`sphcore.project` on the sub-image. A grid or an image is one ``dask.array`` in regular
chunks (about one per block, their edges moved to block faces nearby), each chunk pasted from the
blocks it overlaps; values at points come back in the order and the chunks of ``at`` (of
``positions``, for densities at the particles). No task ever holds the whole particle set. NumPy
inputs travel inside the graph: pass large sets as dask arrays (from their files, or persisted).

Smoothing lengths depend on the neighbours within the support being solved for, so each block of
:func:`smoothing_lengths` is solved on a halo estimated from the sample and, when the solve
reports that it reached beyond it, again on the halo of the reach it reported (which bounds the
true one: missing neighbours only lower a density, and so lengthen h); see its notes.

Exactness
---------
Every value is the single machine's to rounding: the same neighbours, the same kernel values,
summed in another order. The compiled engine sums in the order of its own neighbour search, which
it builds on the particles it is given (a block's halo), and a grid scattered on a block's bounds
has cell centres ``lo' + (i + 1/2) dx`` that may differ from the whole grid's in the last bit.
The differences are a few units in the last place of the largest values (the tests measure up to
3e-15 of the largest value, and hold them to 1e-13 of it); the linear correction multiplies them
by the condition number of its moment matrix (``Diagnostics.condition``, up to
``max_condition``), as it does the single machine's own rounding, and ``dtype=np.float32`` grids
agree to float32's rounding.

Bit-identical: :func:`project` wherever the pixel edges ``x0 + i dx`` and ``y0 + j dy`` are exact
in doubles (bounds and pixel sizes that are binary fractions, such as ``(0, 1)`` with a power of
two of pixels), because each pixel sums its particles in index order, which the halo keeps; and
any result computed from the same inputs in other chunks (NumPy or dask). Everything else agrees
to rounding (often to the bit, with no guarantee).

Not yet provided
----------------
``diagnostics=True``; a scheduler address (the active scheduler is used). A few checks of the
single-machine functions span all the particles or cells and are made per block here, on what
the block uses: that all smoothing lengths lie within a factor 1e50 of each other, that a
periodic box holds twice the symmetric mode's support, and the values of a grid's ``h_query``
array (the message then names no cell).

Examples
--------
>>> import dask.array as da
>>> import sphcore.distributed
>>> rng = np.random.default_rng(0)
>>> x = da.from_array(rng.random((4000, 2)), chunks=(1000, 2))
>>> V = np.full(4000, 1 / 4000)
>>> image = sphcore.distributed.to_grid(x, np.ones(4000), 0.04, [(0, 1), (0, 1)], (32, 32),
...                                     volumes=V, box=1.0, normalize=True, blocks=4)
>>> type(image).__name__, image.shape
('Array', (32, 32))
>>> bool(np.allclose(image.compute(), 1.0))
True
"""

from __future__ import annotations

try:
    import dask.array  # noqa: F401
except ImportError as error:  # pragma: no cover - the optional dependency is missing
    raise ImportError(
        "sphcore.distributed needs dask: pip install 'sphcore[dask]' (or 'dask[array]' distributed)"
    ) from error

from ._grids import to_grid
from ._images import project
from ._lengths import smoothing_lengths
from ._points import density, interpolate

__all__ = ["density", "interpolate", "project", "smoothing_lengths", "to_grid"]
