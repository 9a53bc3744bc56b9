"""The particles of an :class:`~sphcore.Interpolator`, binned once, and what its methods share:
the checks of their arguments, the units the engine computes in, and the call of the engine.

Lengths are computed in units of a power of two near the smoothing lengths, and volumes and
fields are divided by powers of two near their largest values (exact), so nothing under- or
overflows and no result depends on the units or on the scale of the volumes (the options are
described in ``_interpolator``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._core import Correction, SmoothingMode
from ._diagnostics import Diagnostics
from ._validation import (
    FloatArray,
    require_box,
    require_box_fits,
    require_exclusive,
    require_flag,
    require_h_mode,
    require_h_ratio,
    require_inside_box,
    require_max_condition,
    require_per_particle,
    require_points,
    require_positive,
    require_query_points,
    require_smoothing,
    require_workers,
)
from .kernels import Kernel
from .kernels import kernel as make_kernel

__all__ = ["BinnedParticles", "BoxLike", "KernelLike"]

BoxLike = Union[None, float, Sequence[Optional[float]]]
KernelLike = Union[str, Kernel]


def _columns(fields: FloatArray) -> FloatArray:
    """Fields as a C-contiguous (N, F) array."""
    return np.ascontiguousarray(fields[:, None] if fields.ndim == 1 else fields)


def build_workers(workers: Any) -> Any:
    """The workers a one-call function builds its neighbour grid on: those of the call (the
    grid is the same on any number), 1 when the call gives none (None)."""
    return 1 if workers is None else workers


def _available_threads() -> int:
    """Processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _exponent(largest: float) -> int:
    """e with largest = m 2**e, 0.5 <= m < 1 (0 for 0): dividing by 2**e is exact and brings
    `largest` into [0.5, 1)."""
    return int(np.frexp(largest)[1]) if largest > 0 else 0


def _times_power_of_two(array: FloatArray, exponents: Any, out: FloatArray | None = None) -> FloatArray:
    """array * 2**exponents (broadcast), rounded as np.ldexp rounds: a product where every
    2**exponent is a normal double (then the product rounds exactly as ldexp does, and runs several
    times faster), ldexp otherwise."""
    e = np.asarray(exponents, dtype=np.int64)
    if e.size and -1022 <= int(e.min()) and int(e.max()) <= 1023:
        return np.multiply(array, np.ldexp(1.0, e), out=out)
    return np.ldexp(array, e, out=out)


def _read_only(array: FloatArray) -> FloatArray:
    array.flags.writeable = False
    return array


def particle_volumes(volumes: Any, masses: Any, densities: Any, n: int) -> FloatArray:
    """The volumes V of n particles: `volumes`, or `masses` / `densities`; each finite and > 0,
    one of the two forms and not both (the messages name the arguments)."""
    if volumes is not None:
        if masses is not None or densities is not None:
            raise ValueError("give either `volumes`, or `masses` with `densities`, not both")
        return require_positive("volumes", require_per_particle("volumes", volumes, n))
    if masses is None or densities is None:
        missing = (
            "`densities`" if masses is not None else "`masses`" if densities is not None else "`volumes`"
        )
        raise ValueError(
            f"{missing} missing: particle volumes are needed, as `volumes`, or as `masses` with `densities`"
        )
    m = require_positive("masses", require_per_particle("masses", masses, n))
    rho = require_positive("densities", require_per_particle("densities", densities, n))
    with np.errstate(over="ignore", under="ignore"):
        volume = m / rho
    bad = ~(np.isfinite(volume) & (volume > 0))
    if bad.any():
        index = int(np.argmax(bad))
        raise ValueError(
            f"`masses` / `densities` must be finite and > 0, got {m[index]!r} / {rho[index]!r} "
            f"at index {index}"
        )
    return np.ascontiguousarray(volume)


class BinnedParticles:
    """The particles binned once (a uniform cell grid), and the argument handling, scaling and
    engine call that every summation of :class:`~sphcore.Interpolator` shares (its base class;
    the constructor's parameters are described there)."""

    def __init__(
        self,
        positions: ArrayLike,
        h: ArrayLike,
        *,
        kernel: KernelLike = "m4",
        box: BoxLike = None,
        h_mode: str = "scatter",
        workers: int = 1,
    ) -> None:
        self._kernel = make_kernel(kernel)
        points = require_points("positions", positions)  # a copy: the caller's array stays theirs
        n, dim = points.shape
        self._h = require_smoothing("h", h, n)
        self._h_mode = require_h_mode(h_mode)
        self._box = require_box(box, dim)
        self._workers = require_workers(workers, _available_threads())
        if self._h_mode == SmoothingMode.scatter or self._h.shape[0] == 1:
            require_box_fits(
                self._box, self._kernel.radius * float(np.max(self._h, initial=0.0)), "radius * max(h)"
            )
        require_inside_box("positions", points, self._box)
        h_min, h_max = (float(np.min(self._h)), float(np.max(self._h))) if self._h.size else (1.0, 1.0)
        require_h_ratio(h_min, h_max, "`h`")
        # Lengths are computed in units of L = 2**shift, a power of two near the smoothing lengths,
        # and volumes and fields are brought near 1 by powers of two in each call: exact (the same
        # bits as unscaled where nothing under- or overflows) and free of overflow and underflow for
        # every accepted input.
        self._shift = round(0.5 * (math.log2(h_min) + math.log2(h_max)))
        self._positions = _read_only(points)
        self._scaled_positions = _read_only(self._scaled("positions", points))
        self._scaled_h = _read_only(_times_power_of_two(self._h, -self._shift))
        self._scaled_box = np.ldexp(self._box, -self._shift)
        self._engine = _core.NeighbourSum(
            self._scaled_positions,
            self._scaled_h,
            self._kernel._engine_kernel(),
            self._scaled_box,
            threads=self._workers,
        )

    # -- properties ---------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """The dimension D of the positions.

        Examples
        --------
        >>> sphcore.Interpolator(np.zeros((3, 2)), h=0.1).dim
        2
        """
        return int(self._positions.shape[1])

    @property
    def n(self) -> int:
        """Number of particles.

        Examples
        --------
        >>> sphcore.Interpolator(np.zeros((3, 2)), h=0.1).n
        3
        """
        return int(self._positions.shape[0])

    @property
    def kernel(self) -> Kernel:
        """The kernel.

        Examples
        --------
        >>> sphcore.Interpolator(np.zeros((3, 1)), h=0.1, kernel="W_eps").kernel
        sphcore.kernel('lorentzian', eps=0.1)
        """
        return self._kernel

    @property
    def h_mode(self) -> str:
        """Whose smoothing length a pair uses: "scatter", "gather" or "symmetric".

        Examples
        --------
        >>> sphcore.Interpolator(np.zeros((3, 1)), h=0.1).h_mode
        'scatter'
        """
        return self._h_mode.name

    # -- shared argument handling -------------------------------------------------------------
    def _scaled(self, name: str, points: FloatArray, *, in_place: bool = False) -> FloatArray:
        """Points in units of 2**shift (a new array, or `points` itself when it is a copy of our
        own). The engine wraps query points into the box on periodic axes."""
        scaled = _times_power_of_two(points, -self._shift, out=points if in_place else None)
        if self._shift < 0 and not np.all(np.isfinite(scaled)):  # only growing can overflow
            raise ValueError(
                f"`{name}` are too large for the smoothing lengths: coordinates over about 1e300 times "
                f"the smoothing length, with h from {float(np.min(self._h, initial=np.inf)):g}"
            )
        return scaled

    def _at(self, at: ArrayLike | None) -> tuple[FloatArray, bool]:
        """Query points in scaled units; the particles themselves for None."""
        if at is None:
            return self._scaled_positions, True
        return self._scaled("at", require_query_points("at", at, self.dim), in_place=True), False

    def _h_query(self, h_query: ArrayLike | None, m: int, at_particles: bool) -> FloatArray:
        """Query smoothing lengths in scaled units."""
        if h_query is not None:
            if self._h_mode == SmoothingMode.scatter:
                raise ValueError(
                    "`h_query` is only used with h_mode='gather' or 'symmetric', got h_mode='scatter'"
                )
            hq = require_smoothing("h_query", h_query, m, "query point")
            require_h_ratio(
                float(np.min(np.concatenate([hq, self._h]), initial=np.inf)),
                float(np.max(np.concatenate([hq, self._h]), initial=0.0)),
                "`h` and `h_query`",
            )
        elif self._h.shape[0] == 1 or at_particles:
            hq = self._h
        elif self._h_mode == SmoothingMode.scatter:
            hq = np.empty(0)
        else:
            raise ValueError(
                f"`h_query` is required for h_mode={self.h_mode!r} when `h` is per particle and `at` is given"
            )
        if self._h_mode != SmoothingMode.scatter and hq.size:
            radius = self._kernel.radius
            if self._h_mode == SmoothingMode.gather:
                support = radius * float(np.max(hq))
                what = "radius * max(h_query)"
            else:
                support = radius * 0.5 * (float(np.max(hq)) + float(np.max(self._h, initial=0.0)))
                what = "radius * (max(h_query) + max(h)) / 2"
            require_box_fits(self._box, support, what)
        return np.ascontiguousarray(_times_power_of_two(hq, -self._shift), dtype=np.float64)

    def _volumes(
        self, volumes: ArrayLike | None, masses: ArrayLike | None, densities: ArrayLike | None
    ) -> FloatArray:
        return particle_volumes(volumes, masses, densities, self.n)

    def _workers_of(self, workers: int | None) -> int:
        return self._workers if workers is None else require_workers(workers, _available_threads())

    @staticmethod
    def _normalised(
        fields: FloatArray, volumes: FloatArray
    ) -> tuple[FloatArray, FloatArray, NDArray[np.int64], int]:
        """Fields (per column) and volumes divided by powers of two that bring them near 1, with
        those powers' exponents."""
        field_exponents = np.array(
            [_exponent(float(np.max(np.abs(column), initial=0.0))) for column in fields.T], dtype=np.int64
        )
        volume_exponent = _exponent(float(np.max(volumes, initial=0.0)))
        scaled_fields = np.ascontiguousarray(_times_power_of_two(fields, -field_exponents[None, :]))
        return scaled_fields, _times_power_of_two(volumes, -volume_exponent), field_exponents, volume_exponent

    def _run(
        self,
        fields: FloatArray,
        volumes: FloatArray,
        points: FloatArray,
        hq: FloatArray,
        *,
        correction: Correction,
        normalize: Any,
        values: bool,
        gradients: bool,
        diagnostics: Any,
        max_condition: Any,
        workers: int | None,
    ) -> tuple[Any, Any, Diagnostics | None]:
        """The sums at `points` and with `hq` (scaled units) for fields (N, F) and volumes (N,)
        (physical units), in physical units."""
        normalize = require_flag("normalize", normalize)
        diagnostics = require_flag("diagnostics", diagnostics)
        require_exclusive(normalize, correction.name)
        threads = self._workers_of(workers)
        bound = require_max_condition(max_condition)
        scaled_fields, scaled_volumes, field_exponents, volume_exponent = self._normalised(fields, volumes)
        vals, grads, count, ksum, cond = self._engine.evaluate(
            scaled_fields,
            scaled_volumes,
            points,
            hq,
            self._h_mode,
            correction,
            normalize,
            values,
            gradients,
            diagnostics,
            bound,
            threads,
        )
        ratio = normalize or correction != Correction.none
        if vals is not None:
            vals = self._physical(vals, field_exponents, None if ratio else volume_exponent)
        if grads is not None:
            grads = self._physical(grads, field_exponents, None if ratio else volume_exponent, gradient=True)
        if not diagnostics:
            return vals, grads, None
        assert count is not None and ksum is not None and cond is not None
        ksum = self._physical(ksum, np.zeros(1, dtype=np.int64), volume_exponent)
        return vals, grads, Diagnostics(count, ksum, cond)

    def _physical(
        self,
        sums: FloatArray,
        field_exponents: NDArray[np.int64],
        volume_exponent: int | None,
        *,
        gradient: bool = False,
    ) -> FloatArray:
        """Sums of the scaled inputs (M, F) or gradients (M, F, D) back in physical units (in place).

        The fields and volumes were divided by 2**exponent; kernel values in scaled units are
        2**(shift D) times the physical ones and their gradients 2**shift more. Shepard and
        corrected results (``volume_exponent=None``) are ratios, free of the volumes' and the
        kernel's scales."""
        exponent = field_exponents.reshape((1, -1) + (1,) * (sums.ndim - 2)) if sums.ndim > 1 else 0
        if volume_exponent is not None:
            exponent = exponent + volume_exponent - self._shift * self.dim
        if gradient:
            exponent = exponent - self._shift
        return _times_power_of_two(sums, exponent, out=sums)

    def _evaluate(
        self,
        fields: FloatArray,
        volumes: FloatArray,
        at: ArrayLike | None,
        h_query: ArrayLike | None,
        **options: Any,
    ) -> tuple[Any, Any, Diagnostics | None]:
        points, at_particles = self._at(at)
        hq = self._h_query(h_query, points.shape[0], at_particles)
        return self._run(fields, volumes, points, hq, **options)
