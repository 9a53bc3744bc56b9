"""The scripts in examples/ run: each on a small problem, writing its PNG into a temporary folder."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("sphcore")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _load(name: str) -> ModuleType:
    """The script ``examples/<name>.py`` as a module (examples/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"examples_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_clustered_images_writes_its_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from matplotlib import image

    script = _load("clustered_images")
    out = tmp_path / "pictures" / "clustered.png"
    start = time.perf_counter()
    written = script.main(["--n", "2000", "--pixels", "48", "--out", str(out)])
    assert time.perf_counter() - start < 10.0
    assert written == out and out.is_file() and out.stat().st_size > 0
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    pixels = image.imread(out)[..., :3]
    assert pixels.shape[0] > 200 and pixels.shape[1] > 400  # two panels side by side
    assert float(np.std(pixels)) > 0.05  # not blank
    # The pixel method keeps every particle's mass, wrapped into the image by the periodic box.
    assert "image mass 1.0000000000" in capsys.readouterr().out


def test_clustered_particles_are_a_sphere_in_a_background() -> None:
    script = _load("clustered_images")
    x = script.clustered_particles(4000, seed=3)
    assert x.shape == (4000, 3) and np.all((x >= 0.0) & (x < 1.0))
    assert np.array_equal(x, script.clustered_particles(4000, seed=3))
    r = np.linalg.norm(x[:3400] - 0.5, axis=1)  # the sphere first, then the 15 % background
    assert np.max(r) <= script.TRUNCATION
    # Half of the untruncated mass within 1.305 a: 0.5 / M(<r_t) of the sphere's particles.
    s = script.TRUNCATION / script.PLUMMER_A
    expected = 0.5 / (s**3 / (1 + s * s) ** 1.5)
    assert abs(np.mean(r < 1.3048 * script.PLUMMER_A) - expected) < 0.03
