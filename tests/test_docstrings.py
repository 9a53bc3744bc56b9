"""The Examples sections of the public API run as written (doctest), and so do the ``>>>``
examples of the documentation's pages.

Each public module's docstrings are collected with doctest's finder and run with ``np`` and
``sphcore`` imported, as numpydoc's convention assumes; printed numbers in the examples are
rounded or compared with ``np.allclose`` so that they hold on every machine (the AVX-512 and the
portable loops differ in the last bits).
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import numpy as np
import pytest

sphcore = pytest.importorskip("sphcore")

DOCS = Path(__file__).resolve().parents[1] / "docs"
MODULES = [
    "sphcore",
    "sphcore._diagnostics",
    "sphcore._grids",
    "sphcore._interpolation",
    "sphcore._interpolator",
    "sphcore._particles",
    "sphcore._slices",
    "sphcore._smoothing_lengths",
    "sphcore._vector_calculus",
    "sphcore.io._read",
    "sphcore.kernels",
    "sphcore.plot",
]
#: Modules whose examples draw with pyplot: run with matplotlib (skipped without it) on the Agg
#: backend, so that no window opens, and their figures closed after.
DRAWING = {"sphcore.plot"}
#: Modules whose examples need optional packages (skipped without them): sphcore.io's write and
#: read a small snapshot with h5py and dask.
NEEDS = {"sphcore.io._read": ("h5py", "dask.array")}
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _run(tests: list[doctest.DocTest]) -> None:
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    failures: list[str] = []
    for test in tests:
        runner.run(test, out=failures.append)
    summary = runner.summarize(verbose=False)
    assert summary.failed == 0, "".join(failures)


@pytest.mark.parametrize("name", MODULES)
def test_examples_in_docstrings(name: str, request: pytest.FixtureRequest) -> None:
    for package in NEEDS.get(name, ()):
        pytest.importorskip(package)
    if name in DRAWING:
        matplotlib = pytest.importorskip("matplotlib")
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        request.addfinalizer(lambda: plt.close("all"))
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    tests = finder.find(module, name, globs={"np": np, "sphcore": sphcore})
    tests = [test for test in tests if test.examples]
    assert tests, f"{name} has no examples"
    _run(tests)


def test_every_public_function_has_examples() -> None:
    missing = []
    for name in sphcore.__all__:
        value = getattr(sphcore, name)
        if callable(value) and ">>>" not in (value.__doc__ or ""):
            missing.append(name)
        if isinstance(value, type):
            # The class's own members and those it inherits from sphcore's classes (Interpolator
            # is built from several), not those of builtins such as tuple.
            members = {}
            for cls in reversed(value.__mro__):
                if cls.__module__.startswith("sphcore"):
                    members.update(vars(cls))
            for attribute, member in members.items():
                if attribute.startswith("_") or not (callable(member) or isinstance(member, property)):
                    continue
                if ">>>" not in (getattr(member, "__doc__", None) or ""):
                    missing.append(f"{name}.{attribute}")
    assert not missing, f"without an Examples section: {missing}"


@pytest.mark.parametrize("page", sorted(p.name for p in DOCS.glob("*.rst") if ">>>" in p.read_text("utf-8")))
def test_examples_in_documentation_pages(page: str) -> None:
    text = (DOCS / page).read_text(encoding="utf-8")
    parser = doctest.DocTestParser()
    test = parser.get_doctest(text, {"np": np, "sphcore": sphcore}, page, str(DOCS / page), 0)
    _run([test])
