r"""Smoothing lengths from the particles themselves: :func:`smoothing_lengths`, the self-consistent
``h_j = eta (m_j / rho_j)^(1/D)`` solved per particle by Newton-Raphson with a bisection
safeguard on sphcore's own density sums, or ``h_j`` from the distance to the k-th nearest
neighbour (``_neighbours``).

The self-consistent solve, vectorised over the particles: every iteration evaluates, in one call
of the engine, the gather density of the particles not yet converged at their current ``h`` and
at ``h (1 +- STEP)``, the centred difference of the last two giving ``d rho / d h``. Each particle
keeps a bracket ``[lo, hi]`` in which ``f(h) = rho(h) - m (eta / h)^D`` changes sign, found by
stepping ``h`` geometrically from its first guess; inside it, Newton's step is taken where it
stays in the bracket and shrinks fast enough (the test of Numerical Recipes' ``rtsafe``), and the
bracket is bisected otherwise.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._interpolator import Interpolator
from ._neighbours import UNIT_BALL, kth_neighbour_distances
from ._particles import BoxLike, KernelLike, _available_threads
from ._validation import (
    FloatArray,
    require_box,
    require_count,
    require_fraction,
    require_inside_box,
    require_per_particle,
    require_points,
    require_positive,
    require_positive_number,
    require_smoothing,
    require_workers,
)
from .kernels import Kernel
from .kernels import kernel as make_kernel

__all__ = ["smoothing_lengths"]

#: The default eta: h = 1.2 mean spacings, about 58 neighbours in the support of M4 in 3-D.
ETA = 1.2
#: The relative step of the centred difference in h that gives d rho / d h.
STEP = 1e-4
#: The largest tolerance accepted.
TOL_MAX = 0.1
#: A bracket narrower than this times tol (relative) in which f still changes sign without the
#: equation holding to tol: the density jumps across the target there, and no h solves it.
COLLAPSE = 1e-3
#: In the iterations a particle has converged when its residual is at most ACCEPT * tol: the
#: densities are summed once more at the result, and their rounding differs.
ACCEPT = 0.999
#: Unbracketed, h moves by at least GROW and at most GROW_MAX (or their inverses) an iteration.
GROW, GROW_MAX = 2.0, 16.0


class Subset(NamedTuple):
    """Solving for some of the particles given, the others there as their neighbours only (a
    block of a larger set and its halo): which are solved for (`targets`, indices into the
    particles given), their indices in the whole set (`labels`, for the messages), and what the
    checks and the first guess take from the whole set: its size, its mean and total mass, and
    its volume per particle (the first guess where the local one is empty)."""

    targets: NDArray[np.int64]
    labels: NDArray[np.int64]
    total: int
    mean_mass: float
    total_mass: float
    spacing: float


def _labels(n: int, subset: Subset | None) -> NDArray[np.int64]:
    """Each particle's index as the messages give it: in the whole set (-1 for the neighbours
    of a subset, which no message names)."""
    if subset is None:
        return np.arange(n, dtype=np.int64)
    labels = np.full(n, -1, dtype=np.int64)
    labels[subset.targets] = subset.labels
    return labels


def _solved(n: int, subset: Subset | None) -> NDArray[np.bool_]:
    """Which of the n particles given are solved for."""
    if subset is None:
        return np.ones(n, dtype=bool)
    mask = np.zeros(n, dtype=bool)
    mask[subset.targets] = True
    return mask


def guess_neighbours(kern: Kernel, dim: int, eta: float, total: int) -> int:
    """The k of the first guess: the neighbours eta gives in the support at uniform density,
    V_D (R eta)^D, at least 1 and less than the particles."""
    return int(min(total - 1, max(1, round(UNIT_BALL[dim] * (kern.radius * eta) ** dim))))


def _box_argument(lengths: FloatArray) -> list[float | None] | None:
    """The checked box lengths (0 for an open axis) as the `box` argument of an Interpolator."""
    if not np.any(lengths > 0):
        return None
    return [float(length) if length > 0 else None for length in lengths]


def _gather(
    points: FloatArray, h: FloatArray, kern: Kernel, box: list[float | None] | None, workers: int
) -> Interpolator:
    """The particles binned with smoothing lengths `h`, for gather sums (each query's own h)."""
    return Interpolator(points, h, kernel=kern, box=box, h_mode="gather", workers=workers)


def _self_term(kern: Kernel, dim: int) -> float:
    """sigma_D f(0): h^D W(0, h), the particle's own term in units of m_j / h^D."""
    return float(kern.sigma(dim) * kern.f(0.0, dim))


def require_eta(kern: Kernel, dim: int, eta: float) -> None:
    """eta above (sigma_D f(0))^(1/D), below which a particle's own term alone is too much."""
    centre = _self_term(kern, dim)
    if not centre < eta**dim:
        raise ValueError(
            f"`eta` must exceed (sigma_D f(0))^(1/D) = {centre ** (1 / dim):.6g} for kernel {kern.name!r} "
            f"in {dim}-D, got {eta!r}: below it a particle's own term m W(0, h) alone exceeds "
            "m (eta / h)^D at every h"
        )


def require_definition(eta: Any, n_neighbours: Any, h_guess: Any, n: int) -> tuple[float, int | None]:
    """The definition of h: (eta, None) to solve for it (eta checked, default ETA), or
    (0, k) from the k-th neighbour (k checked against the n particles)."""
    if n_neighbours is None:
        return (ETA if eta is None else require_positive_number("eta", eta)), None
    if eta is not None:
        raise ValueError(
            f"give `eta` or `n_neighbours`, not both: got eta={eta!r} and n_neighbours={n_neighbours!r} "
            "(eta defines h by the density, n_neighbours by the k-th neighbour's distance)"
        )
    if h_guess is not None:
        raise ValueError("`h_guess` is only used to solve for h with `eta`, not with `n_neighbours`")
    k = require_count("n_neighbours", n_neighbours)
    if k >= n:
        raise ValueError(
            f"`n_neighbours` must be less than the number of particles ({n}), so that the k-th nearest "
            f"other particle exists, got {k}"
        )
    return 0.0, k


def _check_solvable(
    points: FloatArray, m: FloatArray, kern: Kernel, box: FloatArray, eta: float, subset: Subset | None = None
) -> None:
    """Refuse, before any iteration, the inputs for which no h solves the equation.

    With u_j(h) = rho_j(h) h^D / m_j, the equation is u_j(h) = eta^D. As h -> 0 the sum keeps the
    particle and those at its position, so u_j -> sigma_D f(0) M_j / m_j with M_j their mass; with
    no periodic axis, as h grows the sum takes every particle at the kernel's centre value, so
    u_j -> sigma_D f(0) M / m_j with M the total. A root needs the first below eta^D (and, with
    no periodic axis, the second above it); a kernel that decreases outwards makes u_j grow with
    h, so then there is one. With a `subset`, only its particles are checked.
    """
    n, dim = points.shape
    label, solved = _labels(n, subset), _solved(n, subset)
    require_eta(kern, dim, eta)
    centre = _self_term(kern, dim)
    target = eta**dim
    _, where, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if len(where) < n:
        together = np.bincount(inverse, weights=m)[inverse]
        crowded = (centre * together >= target * m) & solved
        if crowded.any():
            index = int(np.argmax(crowded))
            raise ValueError(
                f"`positions` hold particles at one point whose own terms alone exceed m (eta / h)^D at "
                f"every h: particle {label[index]} at {points[index].tolist()!r} shares its position with "
                f"{int(np.sum(inverse == inverse[index])) - 1} others (total mass {together[index]!r}, "
                f"its own {m[index]!r}, eta {eta!r}); no h solves the equation for it"
            )
    if not np.any(box > 0):
        total = float(np.sum(m)) if subset is None else subset.total_mass
        light = (centre * total <= target * m) & solved
        if light.any():
            index = int(np.argmax(light))
            raise ValueError(
                f"`eta` {eta!r} is too large for these masses: with no periodic axis the sum of every "
                "particle's mass at the kernel's centre value, sigma_D f(0) sum(masses) = "
                f"{centre * total!r}, must exceed m_j eta^D, which is {target * m[index]!r} for particle "
                f"{label[index]}; no h solves the equation for it"
            )


def volume_per_particle(lo: FloatArray, hi: FloatArray, box: FloatArray, n: int) -> float:
    """V / N of n particles whose coordinates span [lo, hi] (the box's length on periodic axes;
    an axis of no extent counts as the longest, or 1), computed without overflow."""
    dim = len(box)
    extent = np.where(box > 0, box, hi - lo)
    largest = float(np.max(extent))
    extent = np.where(extent > 0, extent, largest if largest > 0 else 1.0)
    return float(np.prod(extent / n ** (1.0 / dim)))


def _first_guess(
    points: FloatArray, m: FloatArray, kern: Kernel, box: FloatArray, eta: float, subset: Subset | None = None
) -> tuple[FloatArray, FloatArray]:
    """eta (V / N)^(1/D) with the volume per particle V / N measured locally: the ball reaching
    the k-th nearest neighbour, k the neighbours eta gives in uniform density (the whole
    bounding box, or the box, where that ball is empty); scaled by (m_j / mean m)^(1/D). With a
    `subset`, k, V / N and the mean mass are the whole set's (the particles given must then
    number more than k), and the other particles, binned with their guess but not solved for,
    get it from an estimate of their k-th neighbour's distance.

    Returns the guess and the distance to each particle's k-th neighbour it was formed from
    (with a `subset`, an estimate for the particles not solved for; 0 for all when the whole
    set holds fewer than two particles, and no neighbour is searched for)."""
    n, dim = points.shape
    total = n if subset is None else subset.total
    if subset is None:
        spacing = volume_per_particle(np.min(points, axis=0), np.max(points, axis=0), box, n)
    else:
        spacing = subset.spacing
    h = np.full(n, eta * spacing ** (1.0 / dim))
    distance = np.zeros(n)
    if total >= 2:
        k = guess_neighbours(kern, dim, eta, total)
        distance = kth_neighbour_distances(points, k, box, None if subset is None else subset.targets)
        local = eta * (UNIT_BALL[dim] / k) ** (1.0 / dim) * distance
        h = np.where(local > 0, local, h)
    mean = float(np.mean(m)) if subset is None else subset.mean_mass
    scaled: FloatArray = h * (m / mean) ** (1.0 / dim)
    return scaled, distance


def _describe_failure(
    kern: Kernel,
    dim: int,
    tol: float,
    max_iterations: int,
    failed: Any,
    collapsed: Any,
    best: FloatArray,
    label: NDArray[np.int64],
    n: int,
) -> str:
    indices = np.flatnonzero(failed)
    worst = int(indices[np.argmax(best[indices])])
    shown = ", ".join(str(int(label[i])) for i in indices[:8]) + (", ..." if len(indices) > 8 else "")
    parts = [
        (
            f"smoothing lengths did not converge for {len(indices)} of {n} particles (indices {shown}): "
            f"the worst residual |h - eta (m / rho)^(1/D)| / h is {best[worst]:.3g} (particle "
            f"{label[worst]}; tol={tol:g})"
        )
    ]
    stalled = int(np.sum(failed & ~collapsed))
    if stalled:
        parts.append(f"{stalled} ran out of max_iterations={max_iterations}")
    jumped = int(np.sum(failed & collapsed))
    if jumped:
        edge = float(kern.f(kern.radius, dim) / kern.f(0.0, dim))
        if edge > 0:
            cause = (
                f"the kernel {kern.name!r} is discontinuous at its support edge (W(R h) / W(0) = "
                f"{edge:.3g}), so the density jumps as a neighbour enters the support; a larger tol, "
                "`n_neighbours`, or a kernel continuous at its edge avoids it"
            )
        else:
            cause = (
                "the density changes there by less than the rounding of its sums: tol is below what "
                "double precision resolves, and a larger one avoids it"
            )
        parts.append(
            f"for {jumped} no h satisfies the equation to tol: f(h) changes sign within a bracket "
            f"narrower than {COLLAPSE:g} tol without the equation holding, because {cause}"
        )
    return "; ".join(parts)


def _solve(
    points: FloatArray,
    m: FloatArray,
    kern: Kernel,
    box: FloatArray,
    eta: float,
    tol: float,
    h: FloatArray,
    max_iterations: int,
    workers: int,
    subset: Subset | None = None,
    evaluated: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The self-consistent h and the densities at it, or a RuntimeError naming what failed; with
    a `subset`, of its particles only (the others' h stay `h`, used for binning only). The
    largest h at which each particle's density was summed is written to `evaluated`, if given."""
    n, dim = points.shape
    label, solved = _labels(n, subset), _solved(n, subset)
    box_argument = _box_argument(box)
    periodic = box > 0
    # The largest h whose support, at h (1 + STEP), is half the shortest period: the minimum image
    # is unique up to it.
    cap = (
        float(np.min(box[periodic])) / (2.0 * kern.radius * (1.0 + STEP)) * (1.0 - 1e-12)
        if periodic.any()
        else math.inf
    )
    h = np.minimum(h, cap)
    lo = np.zeros(n)
    hi = np.full(n, np.inf)
    step = np.full(n, np.inf)  # |the last step| and the one before, rtsafe's dx and dxold
    step_old = np.full(n, np.inf)
    previous = np.full(n, np.inf)  # the residual at the previous iterate
    best = np.full(n, np.inf)
    collapsed = np.zeros(n, dtype=bool)
    h_out = np.full(n, np.nan)
    rho_out = np.full(n, np.nan)
    active = np.arange(n) if subset is None else subset.targets.copy()
    binned: FloatArray | None = None
    interp: Interpolator | None = None
    for _ in range(max_iterations):
        if not active.size:
            break
        ha = h[active]
        # Binned with h within a factor 2 of each query's: the neighbour search's cells then suit it.
        if binned is None or interp is None or np.any(np.abs(np.log2(ha / binned[active])) > 1.0):
            binned = h.copy()
            interp = _gather(points, binned, kern, box_argument, workers)
        at = points[active]
        if evaluated is not None:
            evaluated[active] = np.maximum(evaluated[active], ha * (1.0 + STEP))
        sums = interp.density(
            m,
            np.concatenate([at, at, at]),
            h_query=np.concatenate([ha, ha * (1.0 + STEP), ha * (1.0 - STEP)]),
            workers=workers,
        )
        k = len(active)
        rho, rho_up, rho_down = sums[:k], sums[k : 2 * k], sums[2 * k :]
        ma = m[active]
        # Everything in ratios to rho (the particle's volume m / rho is a length^D in range), so
        # nothing under- or overflows: F = f / rho and dF = f' / rho, with
        # f(h) = rho(h) - m (eta / h)^D.
        h_eq = eta * (ma / rho) ** (1.0 / dim)
        residual = np.abs(ha - h_eq) / ha
        best[active] = np.minimum(best[active], residual)
        ratio = h_eq / ha
        t = ratio**dim
        F = 1.0 - t
        dF = (rho_up - rho_down) / (2.0 * STEP * ha * rho) + dim * t / ha
        below, above = F < 0, F > 0
        lo_a = np.where(below, np.maximum(lo[active], ha), lo[active])
        hi_a = np.where(above, np.minimum(hi[active], ha), hi[active])
        bracketed = (lo_a > 0) & np.isfinite(hi_a)
        if np.any(below & (ha >= cap)):
            index = int(active[np.argmax(below & (ha >= cap))])
            raise ValueError(
                f"`box` {box_argument!r} is too small for these particles with eta {eta!r}: at the largest "
                f"h the periodic box allows (support R h = half the shortest period, h = {cap:.6g}) the "
                f"density of particle {label[index]} is still below m (eta / h)^D, so no h solves the "
                "equation for it"
            )
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            newton = ha - F / dF
            usable = np.isfinite(newton) & (dF > 0) & (newton > 0)
            # Bracketed: Newton inside the bracket and shrinking at least as fast as bisection
            # would over two steps (rtsafe); otherwise bisect.
            fast = np.abs(2.0 * F) <= np.abs(step_old[active] * dF)
            inside = (newton > lo_a) & (newton < hi_a)
            bracketed_next = np.where(usable & inside & fast, newton, 0.5 * (lo_a + hi_a))
            # Not yet bracketed: Newton where it heads the right way by at most a factor 2 and the
            # residual fell by half; else a geometric step towards the sign change, by the
            # fixed-point estimate h_eq clipped to [GROW, GROW_MAX].
            heading = (
                np.where(below, newton > ha, newton < ha) & (newton <= GROW * ha) & (newton >= ha / GROW)
            )
            falling = residual <= 0.5 * previous[active]
            factor = np.clip(np.where(below, ratio, 1.0 / ratio), GROW, GROW_MAX)
            geometric = np.where(below, ha * factor, ha / factor)
            free_next = np.minimum(np.where(usable & heading & falling, newton, geometric), cap)
        h_next = np.where(bracketed, bracketed_next, free_next)
        h_next = np.where(F == 0, ha, h_next)
        done = (residual <= ACCEPT * tol) & (np.abs(h_next - ha) <= tol * ha)
        closed = (
            bracketed
            & ~done
            & (((hi_a - lo_a) <= COLLAPSE * tol * hi_a) | (h_next <= lo_a) | (h_next >= hi_a))
        )
        finished = active[done]
        h_out[finished] = ha[done]
        rho_out[finished] = rho[done]
        collapsed[active[closed]] = True
        keep = ~(done | closed)
        moved = np.abs(h_next - ha)
        lo[active], hi[active] = lo_a, hi_a
        step_old[active] = step[active]
        step[active] = moved
        previous[active] = residual
        h[active] = h_next
        active = active[keep]
    total = n if subset is None else subset.total
    failed = ~np.isfinite(h_out) & solved
    if failed.any():
        raise RuntimeError(
            _describe_failure(kern, dim, tol, max_iterations, failed, collapsed, best, label, total)
        )
    # The densities at the returned h as sphcore.density sums them (binned with that h), and the
    # equation checked on them: they differ from the iteration's by rounding, which ACCEPT allows.
    if subset is None:
        rho_out = _gather(points, h_out, kern, box_argument, workers).density(m, workers=workers)
    else:
        binning = np.where(solved, h_out, h)
        h_out = h_out[subset.targets]
        rho_out = _gather(points, binning, kern, box_argument, workers).density(
            m, points[subset.targets], h_query=h_out, workers=workers
        )
        m = m[subset.targets]
    residual = np.abs(h_out - eta * (m / rho_out) ** (1.0 / dim)) / h_out
    off = residual > tol
    if off.any():
        index = int(np.argmax(residual))
        shown = index if subset is None else int(subset.labels[index])
        raise RuntimeError(
            f"smoothing lengths converged, but for {int(off.sum())} of {total} particles the density summed "
            f"again at the result misses the equation by more than tol={tol:g} (at most "
            f"{residual[index]:.3g}, particle {shown}): tol is below the rounding of the sums"
        )
    return h_out, rho_out


def _from_neighbours(
    points: FloatArray,
    m: FloatArray,
    kern: Kernel,
    box: FloatArray,
    k: int,
    workers: int,
    subset: Subset | None = None,
) -> tuple[FloatArray, FloatArray]:
    """h = d_k / R from the k-th nearest other particle, and the gather densities at it; with a
    `subset`, of its particles (their k-th neighbours among all given)."""
    n = points.shape[0]
    label, solved = _labels(n, subset), _solved(n, subset)
    distance = kth_neighbour_distances(points, k, box, None if subset is None else subset.targets)
    coincident = (distance == 0) & solved
    if coincident.any():
        index = int(np.argmax(coincident))
        raise ValueError(
            f"`n_neighbours`={k} gives h = 0 for {int(coincident.sum())} particles: particle "
            f"{label[index]} at {points[index].tolist()!r} has {k} or more others at its own position"
        )
    periodic = box > 0
    if periodic.any():
        half = 0.5 * float(np.min(box[periodic]))
        far = (distance > half) & solved
        if far.any():
            index = int(np.argmax(np.where(solved, distance, -1.0)))
            raise ValueError(
                f"`n_neighbours`={k} reaches beyond half the shortest period ({half:g}): particle "
                f"{label[index]}'s {k}-th neighbour is {float(distance[index])!r} away, and the kernel's "
                "support may be at most half the box; use fewer neighbours or a larger `box`"
            )
    h = distance / kern.radius
    interp = _gather(points, np.where(distance > 0, h, np.max(h)), kern, _box_argument(box), workers)
    if subset is None:
        return h, interp.density(m, workers=workers)
    mine = h[subset.targets]
    return mine, interp.density(m, points[subset.targets], h_query=mine, workers=workers)


def smoothing_lengths(
    positions: ArrayLike,
    masses: ArrayLike,
    *,
    eta: float | None = None,
    n_neighbours: int | None = None,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    tol: float = 1e-8,
    h_guess: ArrayLike | None = None,
    max_iterations: int = 100,
    workers: int = 1,
) -> tuple[FloatArray, FloatArray]:
    r"""Smoothing lengths of particles and their densities: self-consistent, or from neighbours.

    By default each particle's ``h_j`` solves :math:`h_j = \eta (m_j / \rho_j)^{1/D}` with its
    own summation density at that ``h_j`` (the gather form, the particle itself included), to a
    relative tolerance ``tol``, as SPH codes do; with ``n_neighbours=k`` it is the distance to
    the particle's k-th nearest neighbour over the kernel's support radius.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3; finite. Copied.
    masses : array_like
        Particle masses, a scalar or shape (N,), finite and > 0.
    eta : float, optional
        The ratio of ``h`` to the particle's length ``(m / rho)^(1/D)``, finite and > 0;
        default 1.2 (about 58 neighbours in M4's support in 3-D). It must exceed
        ``(sigma_D f(0))^(1/D)``, below which a particle's own term alone outweighs the target.
        Not with ``n_neighbours``.
    n_neighbours : int, optional
        Instead of ``eta``: ``h_j = d_k / R``, with ``d_k`` the distance to the k-th nearest
        other particle (the particle itself not counted) and ``R`` the kernel's
        :attr:`Kernel.radius`, so that the k-th neighbour lies on the support's edge. An
        integer ``1 <= k < N``. Giving both ``eta`` and ``n_neighbours`` is an error.
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`; distances and sums are taken at the minimum
        image, and the support ``R h`` may reach at most half the shortest period.
    tol : float, optional
        Relative tolerance, in (0, 0.1]; default 1e-8. See Notes. Not used with
        ``n_neighbours``.
    h_guess : array_like, optional
        First guesses, a scalar or shape (N,), in [1e-100, 1e100]; default from the local number
        density (Notes). Not with ``n_neighbours``.
    max_iterations : int, optional
        Iterations (each one call of the engine on the particles not yet converged) before
        giving up; default 100. Not used with ``n_neighbours``.
    workers : int, optional
        Threads for the sums: ``1`` (default), ``-1`` for every core. Results are bit-identical
        for any number.

    Returns
    -------
    h : ndarray
        Shape (N,).
    densities : ndarray
        Shape (N,): :math:`\rho_j = \sum_k m_k W(\mathbf{x}_j - \mathbf{x}_k, h_j)`, at the
        returned ``h`` (``sphcore.density(positions, masses, h, h_mode="gather", box=box)``).

    Raises
    ------
    ValueError
        For positions not of shape (N, D) or not finite, masses that are not finite and > 0,
        ``eta`` not finite and > 0 or too small for the kernel, both ``eta`` and
        ``n_neighbours``, ``h_guess`` with ``n_neighbours``, ``n_neighbours`` < 1 or >= N,
        ``tol`` outside (0, 0.1], a bad ``box`` or particles outside it, or inputs for which
        no ``h`` solves the equation (particles whose own and coincident terms outweigh the
        target; too little mass for ``eta`` in open space or within half a periodic box; more
        than ``n_neighbours`` particles at one point).
    TypeError
        For arguments of the wrong kind.
    RuntimeError
        When some particles have not converged after ``max_iterations``, or have no ``h``
        satisfying the equation to ``tol`` (a kernel discontinuous at its support edge): the
        message gives their number, their first indices and the worst residual. No unconverged
        value is ever returned.

    See Also
    --------
    density : the sums at given smoothing lengths.

    Notes
    -----
    **Self-consistent** (default). For each particle :math:`j`,

    .. math::

        f_j(h) = \rho_j(h) - m_j \left(\frac{\eta}{h}\right)^D = 0, \qquad
        \rho_j(h) = \sum_k m_k W(\mathbf{x}_j - \mathbf{x}_k, h),

    the sum over every particle, :math:`j` itself included (:math:`m_j W(0, h)`), with
    :math:`h_j` in :math:`j`'s own sum only (gather). :math:`f_j` is negative for small
    :math:`h` and, where a root exists, positive beyond it; the particles are solved together,
    each iteration one engine call on those not yet converged. A particle starts at its guess
    and, until :math:`f_j` has changed sign, steps geometrically (by the fixed-point estimate
    :math:`\eta (m_j/\rho_j)^{1/D}`, clipped to factors 2 to 16, or by Newton's step where that
    heads the right way by less than a factor 2), so that the bracket is found in a few steps
    from any guess, on data whose ``h`` spans decades. Inside its bracket
    :math:`[h_{lo}, h_{hi}]`, Newton-Raphson, :math:`h \leftarrow h - f_j / f_j'`, where the step
    stays inside the bracket and shrinks at least as fast as bisection would over two steps,
    and bisection otherwise, as SPH codes do it ([1]_, [2]_; Numerical Recipes' ``rtsafe``, [3]_).

    The derivative :math:`f_j' = d\rho_j/dh + D m_j \eta^D / h^{D+1}` takes
    :math:`d\rho_j / dh = \sum_k m_k \partial W / \partial h` from the centred difference
    :math:`(\rho_j(h(1 + \delta)) - \rho_j(h(1 - \delta))) / (2 \delta h)`, :math:`\delta = 10^{-4}`,
    of the engine's own sums (in the same call): its error, of order :math:`\delta^2` where the
    kernel is smooth, changes only how fast Newton converges, never the solution, which is
    tested on :math:`f_j` itself, and it holds in periodic boxes as everywhere.

    Converged means both: the last step was small, :math:`|h_{new} - h| \le` ``tol`` :math:`h`,
    and the equation holds at the returned :math:`h` with the returned :math:`\rho`,
    :math:`|h - \eta (m_j / \rho_j)^{1/D}| \le` ``tol`` :math:`h` (reachable down to about
    ``1e-15``, the rounding of the sums; below it the ``RuntimeError`` says so). A kernel
    decreasing outwards makes :math:`\rho_j(h) h^D` grow with :math:`h`, so the root is unique;
    one that is discontinuous at its support edge (``lorentzian``, ``exponential``,
    ``gaussian``) makes the density jump as each neighbour enters the support, and where a jump
    crosses the target no :math:`h` satisfies the equation to ``tol``: those particles are
    reported in the ``RuntimeError`` with their residual (``n_neighbours``, a larger ``tol`` or
    a kernel continuous at its edge avoid it).

    The first guess, unless ``h_guess`` is given, is :math:`\eta (V/N)^{1/D}` with the volume
    per particle :math:`V/N` measured locally, from the ball that reaches the particle's k-th
    nearest neighbour, k the neighbours :math:`\eta` gives at uniform density,
    :math:`V_D (R \eta)^D` (:math:`V_D` the unit ball's volume), scaled by
    :math:`(m_j / \bar m)^{1/D}`.

    **From neighbours** (``n_neighbours=k``): :math:`h_j = d_{k,j} / R`, with :math:`d_{k,j}`
    the distance from particle :math:`j` to its k-th nearest other particle (minimum image in a
    periodic box), so that the k others lie within the support :math:`R h_j`, the k-th on its
    edge (where a continuous kernel is 0). The particle itself is not counted, as yt's
    ``generate_smoothing_length`` (``n_neighbors``) does and sphcore's benchmarks' "h from the
    57th neighbour" do; swiftsimio's ``generate_smoothing_lengths`` counts the particle among its
    ``neighbours``, so its ``neighbours=k`` is ``n_neighbours=k - 1`` here (and its
    ``kernel_gamma`` is ``R``). The search is exact: the distances are those of a brute-force
    sum, computed in NumPy on cell grids fitted to the local density, in chunks of bounded
    memory.

    References
    ----------
    .. [1] D. J. Price, "Smoothed particle hydrodynamics and magnetohydrodynamics", J. Comput.
       Phys. 231, 759-794 (2012).
    .. [2] D. J. Price et al., "Phantom: a smoothed particle hydrodynamics and
       magnetohydrodynamics code for astrophysics", Publ. Astron. Soc. Aust. 35, e031 (2018).
    .. [3] W. H. Press, S. A. Teukolsky, W. T. Vetterling, B. P. Flannery, "Numerical Recipes",
       3rd ed., Cambridge University Press (2007), section 9.4 (``rtsafe``).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.random((4000, 3))
    >>> m = np.full(len(x), 1 / len(x))
    >>> h, rho = sphcore.smoothing_lengths(x, m, box=1.0)
    >>> residual = np.abs(h - 1.2 * (m / rho) ** (1 / 3)) / h       # the equation, at the result
    >>> bool(np.all(residual <= 1e-8))
    True
    >>> bool(np.array_equal(rho, sphcore.density(x, m, h, h_mode="gather", box=1.0)))
    True

    On a periodic lattice every particle has the same ``h``: ``eta`` spacings, to the error of
    the kernel's lattice sum.

    >>> side = (np.arange(10) + 0.5) / 10
    >>> lattice = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    >>> h, rho = sphcore.smoothing_lengths(lattice, 1e-3, box=1.0)
    >>> np.round([h.min() / 0.1, h.max() / 0.1], 3)
    array([1.2, 1.2])

    From the 57th nearest neighbour instead: 57 others within the support ``2 h`` of M4.

    >>> h, rho = sphcore.smoothing_lengths(x, m, n_neighbours=57, box=1.0)
    >>> distance = (x[:1] - x + 0.5) % 1.0 - 0.5                # minimum image, from particle 0
    >>> int(np.sum(np.linalg.norm(distance, axis=1) <= 2 * h[0])) - 1
    57
    """
    kern = make_kernel(kernel)
    points = require_points("positions", positions)  # a copy: the caller's array stays theirs
    n, dim = points.shape
    m = require_positive("masses", require_per_particle("masses", masses, n))
    lengths = require_box(box, dim)
    require_inside_box("positions", points, lengths)
    threads = require_workers(workers, _available_threads())
    tolerance = require_fraction("tol", tol, TOL_MAX)
    iterations = require_count("max_iterations", max_iterations)
    ratio, k = require_definition(eta, n_neighbours, h_guess, n)
    if k is not None:
        return _from_neighbours(points, m, kern, lengths, k, threads)
    guess = (
        None if h_guess is None else np.broadcast_to(require_smoothing("h_guess", h_guess, n), (n,)).copy()
    )
    if n == 0:
        return np.empty(0), np.empty(0)
    _check_solvable(points, m, kern, lengths, ratio)
    first = _first_guess(points, m, kern, lengths, ratio)[0] if guess is None else guess
    return _solve(points, m, kern, lengths, ratio, tolerance, first, iterations, threads)
