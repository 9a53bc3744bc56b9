"""The README's examples run as written.

Every ```python block of README.md runs, in order, in one namespace (later blocks use the names
of earlier ones), from an empty temporary folder; a failure points at the README's own line. The
inline ``sphcore.to_grid(...)`` example runs on the first block's particles and must equal
``interpolate`` at the grid's cell centres in the same periodic box, as the README says.

To keep the suite fast, the code runs with the substitutions of ``SMALLER`` below, and only
those: the study in 1D alone instead of 1D and 2D, a 16^3 grid instead of 128^3, and smoothing
lengths of the first 5000 particles instead of all 100,000, and 64^2 projections instead of 512^2.

Blocks that read a snapshot (``sphcore.io``) need h5py and dask, and a snapshot: they run in a
test of their own, skipped without those packages, on the two-file GADGET snapshot that the
README names, written there from particles whose density is known.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("sphcore")

README = Path(__file__).resolve().parents[1] / "README.md"

#: (as written in the README, as run here); each must occur in the README.
SMALLER = [
    ("dims=(1, 2)", "dims=(1,)"),
    ("(128, 128, 128)", "(16, 16, 16)"),
    ("smoothing_lengths(x, m,", "smoothing_lengths(x[:5000], m[:5000],"),
    ("(512, 512)", "(64, 64)"),
]


def smaller(code: str) -> str:
    for written, run in SMALLER:
        code = code.replace(written, run)
    return code


def python_blocks() -> list[tuple[int, str]]:
    """(line number of the block's first line of code, code) of each ```python block."""
    text = README.read_text(encoding="utf-8")
    blocks = []
    for match in re.finditer(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE):
        first_line = text.count("\n", 0, match.start(1)) + 1
        blocks.append((first_line, match.group(1)))
    return blocks


def reads_snapshots(code: str) -> bool:
    return "sphcore.io." in code


def run_block(first_line: int, code: str, namespace: dict[str, Any]) -> None:
    # Blank lines in front keep the README's line numbers in tracebacks.
    # exec: running the README's own code is what this test is for.
    exec(compile("\n" * (first_line - 1) + code, str(README), "exec"), namespace)  # noqa: S102


def test_the_readme_has_python_examples_and_the_substituted_text() -> None:
    assert len(python_blocks()) >= 3
    text = README.read_text(encoding="utf-8")
    for written, _ in SMALLER:
        assert written in text, f"{written!r} is no longer in the README: update SMALLER"


def test_python_blocks_run_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {"__name__": "__readme__"}
    for first_line, code in python_blocks():
        if not reads_snapshots(code):
            run_block(first_line, smaller(code), namespace)


def test_the_snapshot_example_runs_on_a_two_file_gadget_snapshot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    h5py = pytest.importorskip("h5py")
    pytest.importorskip("dask.array")
    import sphcore

    blocks = [(first_line, code) for first_line, code in python_blocks() if reads_snapshots(code)]
    assert blocks, "the README has no example of sphcore.io"
    monkeypatch.chdir(tmp_path)
    # snap_000.0.hdf5 and snap_000.1.hdf5 as GADGET writes them: singular names, the support
    # radius as SmoothingLength, one mass in the MassTable, a scalar BoxSize.
    n, mass = 2000, 1 / 2000
    x = np.random.default_rng(3).random((n, 3))
    h = np.full(n, 0.06)
    for i, part in enumerate((slice(0, 1200), slice(1200, n))):
        counts = np.zeros(6, dtype=np.uint32)
        counts[0] = len(x[part])
        with h5py.File(f"snap_000.{i}.hdf5", "w") as f:
            f.create_group("Header").attrs.update(
                {
                    "BoxSize": 1.0,
                    "MassTable": [mass, 0, 0, 0, 0, 0],
                    "NumPart_ThisFile": counts,
                    "NumPart_Total": [n, 0, 0, 0, 0, 0],
                    "NumFilesPerSnapshot": 2,
                }
            )
            f["PartType0/Coordinates"] = x[part]
            f["PartType0/SmoothingLength"] = 2 * h[part]
    namespace: dict[str, Any] = {"__name__": "__readme__", "np": np, "sphcore": sphcore}
    for first_line, code in blocks:
        run_block(first_line, code, namespace)
    expected = sphcore.density(x, np.full(n, mass), h, box=1.0)
    np.testing.assert_array_equal(namespace["rho_snap"], expected)


def test_inline_to_grid_example_equals_interpolate_in_the_same_box(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sphcore

    monkeypatch.chdir(tmp_path)
    text = README.read_text(encoding="utf-8")
    examples = re.findall(r"`(sphcore\.to_grid\([^`]*\))`", text)
    assert examples, "the README has no inline sphcore.to_grid(...) example"
    namespace: dict[str, Any] = {"__name__": "__readme__"}
    first_line, code = python_blocks()[0]
    run_block(first_line, code, namespace)  # x, T, h, m, rho in a periodic unit box
    x, T, h, m, rho = (namespace[name] for name in ("x", "T", "h", "m", "rho"))
    for example in examples:
        grid = eval(smaller(example), namespace)
        at = sphcore.grid_points([(0.0, 1.0)] * 3, grid.shape)
        expected = sphcore.interpolate(x, T, h, at, masses=m, densities=rho, box=1.0).reshape(grid.shape)
        scale = float(np.max(np.abs(expected)))
        np.testing.assert_allclose(grid, expected, rtol=0.0, atol=1e-12 * scale, err_msg=example)
