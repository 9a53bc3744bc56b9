"""The :class:`Diagnostics` that the functions and the :class:`~sphcore.Interpolator` methods
return beside their result when called with ``diagnostics=True``."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._validation import FloatArray

__all__ = ["Diagnostics", "WithDiagnostics"]


class Diagnostics(NamedTuple):
    """Per query point: particles within the support, ``sum_j V_j W`` and the condition number of
    the correction matrix (NaN without a correction, inf where it is singular or empty).

    Returned beside the result by the functions and methods called with ``diagnostics=True``.

    Parameters
    ----------
    neighbours : ndarray of int64
        Number of particles with ``|y - x_j| <= radius * h``, shape (M,).
    kernel_sum : ndarray of float64
        The kernel sum ``sum_j V_j W(y - x_j, h)`` (``sum_j m_j W`` for densities), shape (M,).
    condition : ndarray of float64
        The correction matrix's condition number, shape (M,): NaN without a correction, inf
        where the matrix is singular or no particle contributes.

    Examples
    --------
    >>> x = (np.arange(50)[:, None] + 0.5) / 50                  # a 1D lattice, spacing 0.02
    >>> _, diag = sphcore.density(x, np.full(50, 0.02), 0.03, at=[[0.5], [5.0]], diagnostics=True)
    >>> diag.neighbours.tolist(), np.round(diag.kernel_sum, 3).tolist(), diag.condition.tolist()
    ([6, 0], [0.996, 0.0], [nan, nan])
    """

    neighbours: NDArray[np.int64]
    kernel_sum: FloatArray
    condition: FloatArray


#: A result, or with ``diagnostics=True`` a result and its diagnostics.
WithDiagnostics = tuple[FloatArray, Diagnostics]
