"""Type checkers see the real return types: the functions and methods are overloaded on
``diagnostics``, so a plain call is an array and ``diagnostics=True`` a (result, Diagnostics)
tuple. mypy checks a small program against the installed package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mypy")
pytest.importorskip("sphcore")

PROGRAM = """
import numpy as np
import sphcore

x = np.zeros((3, 2))
x3 = np.zeros((3, 3))
V = np.ones(3)
flag = bool(np.random.rand() > 0.5)
interp = sphcore.Interpolator(x, 0.1)
reveal_type(sphcore.interpolate(x, x[:, 0], 0.1, x, volumes=V))  # plain
reveal_type(sphcore.gradient(x, x[:, 0], 0.1, x, volumes=V))  # plain
reveal_type(sphcore.density(x, 1.0, 0.1))  # plain
reveal_type(sphcore.divergence(x, x, 0.1, x, volumes=V))  # plain
reveal_type(sphcore.to_grid(x, x[:, 0], 0.1, [(0, 1), (0, 1)], (4, 4), volumes=V))  # plain
reveal_type(interp.interpolate(x[:, 0], volumes=V))  # plain
reveal_type(interp.curl(x, volumes=V))  # plain
reveal_type(sphcore.slice(x3, V, 0.1, [0, 0, 0], [1, 0, 0], [0, 1, 0], [(0, 1)] * 2, (4, 4)))  # plain
reveal_type(sphcore.line(x, x[:, 0], 0.1, [0, 0], [1, 1], 8, volumes=V))  # plain
reveal_type(sphcore.interpolate(x, x[:, 0], 0.1, x, volumes=V, diagnostics=True))  # tuple
reveal_type(sphcore.curl(x, x, 0.1, x, volumes=V, diagnostics=True))  # tuple
reveal_type(interp.density(1.0, diagnostics=True))  # tuple
reveal_type(interp.gradient(x[:, 0], volumes=V, diagnostics=True))  # tuple
reveal_type(interp.line(x[:, 0], [0, 0], [1, 1], 8, volumes=V, diagnostics=True))  # tuple
reveal_type(sphcore.gradient(x, x[:, 0], 0.1, x, volumes=V, diagnostics=flag))  # either
"""


def test_return_types_follow_the_diagnostics_flag(tmp_path: Path) -> None:
    program = tmp_path / "program.py"
    program.write_text(PROGRAM)
    result = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", "--follow-imports=silent", str(program)],
        check=False,
        capture_output=True,
        text=True,
        cwd=tmp_path,  # the installed package, not a source tree
    )
    notes = [line for line in result.stdout.splitlines() if "Revealed type" in line]
    expected = [line.rsplit("# ", 1)[1] for line in PROGRAM.splitlines() if "reveal_type" in line]
    assert len(notes) == len(expected), result.stdout + result.stderr
    for note, kind in zip(notes, expected):
        revealed = note.split("Revealed type is ", 1)[1]
        assert revealed != '"Any"', note  # a name mypy cannot find (an error above) is Any
        assert "Any]" not in revealed.replace("tuple[Any, ...]", ""), note
        is_tuple = revealed.startswith('"tuple[') and "Diagnostics" in revealed
        either = " | tuple[" in revealed
        assert (kind, is_tuple, either) in {
            ("plain", False, False),
            ("tuple", True, False),
            ("either", False, True),
        }, note
