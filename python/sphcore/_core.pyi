"""Type stubs for the compiled core (private: import sphcore instead)."""


import numpy as np
from numpy.typing import NDArray

__version__: str
has_openmp: bool
vector_loops: str

class Kernel:
    def __init__(self, name: str, params: dict[str, float] = ...) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def radius(self) -> float: ...
    @property
    def knots(self) -> list[float]: ...
    @property
    def params(self) -> dict[str, float]: ...
    def sigma(self, dim: int) -> float: ...
    def radial_moment(self, power: float, dim: int) -> float: ...
    def moment(self, order: float, dim: int) -> float: ...
    def f(self, q: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def df(self, q: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def d2f(self, q: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def W(self, r: NDArray[np.float64], h: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def dWdr(self, r: NDArray[np.float64], h: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def d2Wdr2(self, r: NDArray[np.float64], h: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def dWdh(self, r: NDArray[np.float64], h: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def laplacianW(self, r: NDArray[np.float64], h: NDArray[np.float64], dim: int) -> NDArray[np.float64]: ...
    def gradW(self, dx: NDArray[np.float64], h: NDArray[np.float64]) -> NDArray[np.float64]: ...

def kernel_catalogue() -> list[tuple[str, list[str], list[tuple[str, float, bool, str, float, float]], str]]: ...

def max_threads() -> int: ...

class NeighbourSum:
    def __init__(
        self,
        positions: NDArray[np.float64],
        h: NDArray[np.float64],
        kernel: Kernel,
        box: NDArray[np.float64],
        cells_per_support: float = ...,
    ) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def size(self) -> int: ...
    def evaluate(
        self,
        fields: NDArray[np.float64],
        volumes: NDArray[np.float64],
        at: NDArray[np.float64],
        h_query: NDArray[np.float64],
        h_mode: str,
        correction: str,
        normalize: bool,
        values: bool,
        gradients: bool,
        diagnostics: bool,
        max_condition: float,
        threads: int,
    ) -> tuple[
        NDArray[np.float64] | None,
        NDArray[np.float64] | None,
        NDArray[np.int64] | None,
        NDArray[np.float64] | None,
        NDArray[np.float64] | None,
    ]: ...
    def scatter_to_grid(
        self,
        fields: NDArray[np.float64],
        volumes: NDArray[np.float64],
        lo: NDArray[np.float64],
        spacing: NDArray[np.float64],
        shape: NDArray[np.int64],
        normalize: bool,
        threads: int,
    ) -> NDArray[np.float64]: ...
