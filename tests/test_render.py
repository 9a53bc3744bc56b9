"""``sphcore render`` on small snapshots written here with h5py (SWIFT's layout and GADGET's, one
file and two), run in this process through ``sphcore.cli.main``.

Every image is compared with the single-machine ``sphcore.project`` or ``sphcore.slice`` on the
same particles, to 1e-12 of the image's largest pixel. The command computes its images with
``sphcore.distributed``, whose blocks are the single-machine code on the particles reaching
them: the same terms summed in another order, a few units in the last place (its tests measure
3e-15 of the largest value). The command also forms the same sums in other ways (the column
density as ``sum m F`` with unit volumes, where ``sphcore.project`` is given ``rho`` with volumes
``m / rho``; the weighted projection with volumes ``m`` and weights 1 against volumes
``m / rho`` and weights ``rho``), a relative rounding of 1e-16 per term; 1e-12 leaves a margin
of thousands over both and is still far below any real error (a wrong ``h`` factor, a missed
particle, a pixel off by one: 1e-3 and more).

Also tested: ``sphcore.io.read_dataset``, which the command reads other fields with; one run on
a two-worker ``LocalCluster``; a scheduler nobody listens on, which must fail within
``--timeout``; every refusal of bad input, each naming the option and echoing the value.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")
da = pytest.importorskip("dask.array")
pytest.importorskip("matplotlib")

import sphcore  # noqa: E402  (after the importorskips that guard the module)
from sphcore import io  # noqa: E402
from sphcore.cli import main  # noqa: E402

N = 600
#: SWIFT's gamma = H / h of its cubic spline in 3-D, and M4's support radius in sphcore.
GAMMA, RADIUS = 1.825742, 2.0
#: The agreement required with the single-machine functions, relative to the image's largest
#: pixel (see the module's docstring).
TOLERANCE = 1e-12


def particles(n: int = N, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "x": rng.random((n, 3)),
        "m": rng.uniform(0.5, 1.5, n) / n,
        "h": rng.uniform(0.08, 0.11, n),  # as the file stores it
        "rho": rng.uniform(0.8, 1.2, n),
        "u": rng.uniform(1.0, 2.0, n),
        "v": rng.normal(size=(n, 3)),
    }


def write_swift(path: Path, p: dict[str, np.ndarray], *, kernel: bytes | None = b"Cubic spline (M4)") -> Path:
    """SWIFT's layout: plural names, ``Masses``, a 3-vector BoxSize, ``Code`` and the kernel's name."""
    n = len(p["x"])
    with h5py.File(path, "w") as f:
        counts = np.array([n, 0, 0, 0, 0, 0], dtype=np.int64)
        f.create_group("Header").attrs.update(
            {
                "BoxSize": np.ones(3),
                "NumPart_ThisFile": counts,
                "NumPart_Total": counts,
                "MassTable": np.zeros(6),
                "NumFilesPerSnapshot": np.array([1]),
                "Code": b"SWIFT",
                "Dimension": np.array([3]),
            }
        )
        f.create_group("Parameters").attrs["InitialConditions:periodic"] = b"1"
        if kernel is not None:
            f.create_group("HydroScheme").attrs["Kernel function"] = kernel
        gas = f.create_group("PartType0")
        gas["Coordinates"] = p["x"]
        gas["Masses"] = p["m"]
        gas["SmoothingLengths"] = p["h"]
        gas["Densities"] = p["rho"]
        gas["InternalEnergies"] = p["u"]
        gas["Velocities"] = p["v"]
    return path


def write_gadget(
    stem: Path, p: dict[str, np.ndarray], mass: float, *, files: int = 1, h: bool = True, density: bool = True
) -> Path:
    """GADGET's layout: singular names, single-precision coordinates and smoothing lengths (the
    support radius), one mass for all in the MassTable, a scalar BoxSize; over `files` files."""
    n = len(p["x"])
    parts = np.array_split(np.arange(n), files)
    paths = [Path(f"{stem}.{i}.hdf5") if files > 1 else Path(f"{stem}.hdf5") for i in range(files)]
    for path, rows in zip(paths, parts):
        with h5py.File(path, "w") as f:
            table = np.zeros(6)
            table[0] = mass
            f.create_group("Header").attrs.update(
                {
                    "BoxSize": 1.0,
                    "NumPart_ThisFile": np.array([len(rows), 0, 0, 0, 0, 0], dtype=np.uint32),
                    "NumPart_Total": np.array([n, 0, 0, 0, 0, 0], dtype=np.uint32),
                    "MassTable": table,
                    "NumFilesPerSnapshot": files,
                }
            )
            gas = f.create_group("PartType0")
            gas["Coordinates"] = p["x"][rows].astype(np.float32)
            if h:
                gas["SmoothingLength"] = p["h"][rows].astype(np.float32)
            if density:
                gas["Density"] = p["rho"][rows]
            gas["InternalEnergy"] = p["u"][rows]
            gas["Potential"] = -p["u"][rows]
    return paths[0]


def run(*argv: Any) -> tuple[int, str, str]:
    """``sphcore render ARGV`` in this process: its exit status (argparse's exits included), stdout
    and stderr."""
    import contextlib
    import io as text_io

    out, err = text_io.StringIO(), text_io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(["render", *map(str, argv)])
        except SystemExit as exit_info:
            code = int(exit_info.code or 0)
    return code, out.getvalue(), err.getvalue()


def rendered(tmp_path: Path, *argv: Any, name: str = "image") -> np.ndarray:
    """The array of a render that must succeed, after checking what it wrote."""
    out = tmp_path / f"{name}.png"
    code, stdout, stderr = run(*argv, "--out", out, "--no-progress", "--threads", 1)
    assert code == 0, stderr
    assert stdout.startswith(f"wrote {out} and {out.with_suffix('.npy')}: "), stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image: np.ndarray = np.load(out.with_suffix(".npy"))
    assert image.dtype == np.float64
    return image


def assert_close(got: np.ndarray, expected: np.ndarray) -> None:
    assert got.shape == expected.shape
    scale = np.nanmax(np.abs(expected))
    assert scale > 0
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    error = np.nanmax(np.abs(got - expected)) / scale
    assert error <= TOLERANCE, error


@pytest.fixture
def swift(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray]]:
    p = particles()
    return write_swift(tmp_path / "snap_0000.hdf5", p), p


@pytest.fixture
def gadget(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray], float]:
    """A two-file GADGET snapshot: its arrays as the command reads them (float64 of the stored
    float32), with sphcore's h for M4 (half the stored support radius)."""
    p = particles(seed=1)
    mass = 1.0 / N
    first = write_gadget(tmp_path / "snap_010", p, mass, files=2)
    p["x"] = p["x"].astype(np.float32).astype(np.float64)
    p["h"] = p["h"].astype(np.float32).astype(np.float64) / RADIUS
    return first, p, mass


# -- the images ------------------------------------------------------------------------------------


def test_column_density_is_sphcore_project(tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, p = swift
    h = p["h"] * (GAMMA / RADIUS)  # SWIFT's h, found by --h-convention auto
    for method in ("pixel", "pencil"):
        got = rendered(tmp_path, path, "--pixels", 24, "--method", method, name=method)
        expected = sphcore.project(
            p["x"],
            p["rho"],
            h,
            [(0, 1), (0, 1)],
            (24, 24),
            masses=p["m"],
            densities=p["rho"],
            box=1.0,
            method=method,
        )
        assert_close(got, expected)
    # The pixel method's column density conserves mass: the image times the pixel area sums to it.
    pixel = np.load(tmp_path / "pixel.npy")
    assert pixel.sum() / 24**2 == pytest.approx(p["m"].sum(), rel=1e-12)


def test_density_slice_is_sphcore_slice(
    tmp_path: Path, gadget: tuple[Path, dict[str, np.ndarray], float]
) -> None:
    first, p, mass = gadget
    m = np.full(N, mass)
    # Along y the image's axes are (z, x); the plane is at the box's centre, y = 0.5.
    got = rendered(tmp_path, first, "--kind", "slice", "--axis", "y", "--shape", "20,12")
    expected = sphcore.slice(
        p["x"],
        p["rho"],
        p["h"],
        [0, 0.5, 0],
        [0, 0, 1],
        [1, 0, 0],
        [(0, 1), (0, 1)],
        (20, 12),
        masses=m,
        densities=p["rho"],
        box=1.0,
    )
    assert got.shape == (12, 20)
    assert_close(got, expected)


def test_a_field_is_projected_mass_weighted(
    tmp_path: Path, gadget: tuple[Path, dict[str, np.ndarray], float]
) -> None:
    first, p, mass = gadget
    m = np.full(N, mass)
    bounds = [(0.2, 0.7), (0.1, 0.9)]  # along x: the image's (y, z)
    got = rendered(
        tmp_path,
        first,
        "--field",
        "InternalEnergy",
        "--axis",
        "x",
        "--bounds",
        "0.2,0.7,0.1,0.9",
        "--pixels",
        16,
    )
    assert got.shape == (16, 10)  # 16 along the longer side (z), 10 in proportion along y
    expected = sphcore.project(
        p["x"],
        p["u"],
        p["h"],
        bounds,
        (10, 16),
        masses=m,
        densities=p["rho"],
        weights=p["rho"],
        axis=0,
        box=1.0,
    )
    assert_close(got, expected)
    assert np.all((got > 1.0) & (got < 2.0))  # a mean of values in (1, 2)


def test_a_field_slice_and_its_shepard_normalisation(
    tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, p = swift
    h = p["h"] * (GAMMA / RADIUS)
    extent = [
        (0.35 - 0.25, 0.35 + 0.25),
        (0.45 - 0.25, 0.45 + 0.25),
    ]  # --center and --width, as the command adds them
    plane = ([0, 0, 0.3], [1, 0, 0], [0, 1, 0], extent, (12, 12))
    for normalize in (False, True):
        flags = ["--normalize"] if normalize else []
        got = rendered(
            tmp_path,
            path,
            "--field",
            "InternalEnergies",
            "--kind",
            "slice",
            "--center",
            "0.35,0.45,0.3",
            "--width",
            0.5,
            "--pixels",
            12,
            *flags,
        )
        expected = sphcore.slice(
            p["x"], p["u"], h, *plane, masses=p["m"], densities=p["rho"], box=1.0, normalize=normalize
        )
        assert_close(got, expected)
    assert np.all((got > 1.0) & (got < 2.0))  # Shepard: a weighted mean of values in (1, 2)


def test_a_slab_wraps_around_a_periodic_box(
    tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]
) -> None:
    path, p = swift
    h = p["h"] * (GAMMA / RADIUS)
    got = rendered(tmp_path, path, "--depth", 0.3, "--at", 0.9, "--pixels", 16)
    offset = (p["x"][:, 2] - 0.9 + 0.5) % 1.0 - 0.5  # the minimum image: z in [0.75, 1) and [0, 0.05)
    keep = (offset >= -0.15) & (offset < 0.15)
    assert 0 < keep.sum() < N and np.any(p["x"][keep, 2] < 0.05)
    expected = sphcore.project(
        p["x"][keep], p["m"][keep], h[keep], [(0, 1), (0, 1)], (16, 16), volumes=1.0, box=1.0
    )
    assert_close(got, expected)


def test_smoothing_length_conventions(tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, p = swift
    cases = {
        ("--h-convention", "sphcore"): p["h"],
        ("--h-convention", "support"): p["h"] / RADIUS,
        ("--gamma", "1.9"): p["h"] * 1.9 / RADIUS,
    }
    for index, (flags, h) in enumerate(cases.items()):
        got = rendered(tmp_path, path, *flags, "--pixels", 8, "--method", "pencil", name=f"case{index}")
        expected = sphcore.project(
            p["x"], p["m"], h, [(0, 1), (0, 1)], (8, 8), volumes=1.0, box=1.0, method="pencil"
        )
        assert_close(got, expected)
    # Another kernel: the same support, so wendland_c4 (R = 2) takes the same h as M4 and M6 (R = 3) less.
    got = rendered(tmp_path, path, "--kernel", "m6", "--pixels", 8, name="m6")
    expected = sphcore.project(
        p["x"], p["m"], p["h"] * GAMMA / 3.0, [(0, 1), (0, 1)], (8, 8), volumes=1.0, box=1.0, kernel="m6"
    )
    assert_close(got, expected)


def test_open_boundaries_take_the_particles_extent(tmp_path: Path) -> None:
    p = particles(n=300, seed=4)
    p["x"] = p["x"] * [2.0, 1.0, 1.0] + 5.0  # outside the box: only open boundaries can take them
    path = write_swift(tmp_path / "open.hdf5", p)
    got = rendered(tmp_path, path, "--boundary", "open", "--pixels", 16)
    low, high = p["x"].min(axis=0), p["x"].max(axis=0)
    bounds = [(low[0], high[0]), (low[1], high[1])]
    ny = round(16 * (high[1] - low[1]) / (high[0] - low[0]))  # square pixels, to rounding
    assert got.shape == (ny, 16) and ny in (7, 8, 9)
    expected = sphcore.project(p["x"], p["m"], p["h"] * GAMMA / RADIUS, bounds, (16, ny), volumes=1.0)
    assert_close(got, expected)


def test_progress_bars_and_default_names(
    tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]], monkeypatch: pytest.MonkeyPatch
) -> None:
    path, _ = swift
    monkeypatch.chdir(tmp_path)
    code, stdout, stderr = run(path, "--pixels", 8, "--threads", 1)
    assert code == 0, stderr
    assert "computing the projection" in stderr and "100% Completed" in stderr
    assert Path("snap_0000_density_projection.png").is_file()
    assert Path("snap_0000_density_projection.npy").is_file()
    assert "smoothing lengths: PartType0/SmoothingLengths as SWIFT's h, support 1.825742 h" in stdout


def test_progress_bars_in_a_log_are_redrawn_rarely(monkeypatch: pytest.MonkeyPatch) -> None:
    """Into a file or a pipe the bar is redrawn every ten seconds, not ten times a second."""
    from io import StringIO

    import dask

    from sphcore._render import _schedulers

    class Terminal(StringIO):
        def isatty(self) -> bool:
            return True

    def draws(stream: StringIO) -> int:
        monkeypatch.setattr(sys, "stderr", stream)
        slow = dask.delayed(time.sleep)(0.8)
        _schedulers._Local(True, 1).compute([slow], "a slow task")
        return stream.getvalue().count("\r")

    assert draws(Terminal()) >= 5
    assert draws(StringIO()) <= 2  # the first and the last


def test_the_figure_has_a_colour_bar_and_labelled_axes(tmp_path: Path) -> None:
    from sphcore._render import _images, _picture

    frame = _images._Frame(axis=0, bounds=((0.0, 2.0), (0.0, 1.0)), shape=(4, 2), at=None)
    args = type("Args", (), {"log": True, "cmap": "magma", "vmin": None, "vmax": None})()
    figure = _picture._figure(
        np.arange(1.0, 9.0).reshape(2, 4), frame, "column density", args, "a title", tmp_path / "x.npy"
    )
    (axes,) = figure.axes[:1]
    assert (axes.get_xlabel(), axes.get_ylabel(), axes.get_title()) == ("y", "z", "a title")
    (drawn,) = axes.images
    assert drawn.get_extent() == [0.0, 2.0, 0.0, 1.0]
    assert drawn.colorbar is not None and drawn.colorbar.ax.get_ylabel() == "column density"


# -- reading other fields --------------------------------------------------------------------------


def test_read_dataset_follows_the_blocks_of_the_positions(
    gadget: tuple[Path, dict[str, np.ndarray], float],
) -> None:
    first, p, _ = gadget
    snap = io.read_hdf5(first, chunks=128)
    u = io.read_dataset(snap, "InternalEnergy")
    assert isinstance(u, da.Array) and u.chunks == (snap.positions.chunks[0],)
    assert len(snap.files) == 2 and snap.positions.chunks[0] == (128, 128, 44, 128, 128, 44)
    np.testing.assert_array_equal(u.compute(), p["u"])
    potential = io.read_dataset(io.read_hdf5(first), "Potential")
    np.testing.assert_array_equal(potential.compute(), -p["u"])


def test_read_dataset_refusals(tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, _ = swift
    snap = io.read_hdf5(path)
    assert io.read_dataset(snap, "Velocities").shape == (N, 3)
    with pytest.raises(
        ValueError, match=r"`PartType0/Nope` is not a dataset of .* \(its datasets: \['Coordinates',"
    ):
        io.read_dataset(snap, "Nope")
    with pytest.raises(TypeError, match="`name` must be a str"):
        io.read_dataset(snap, 3)
    with pytest.raises(TypeError, match="`snapshot` must be a Snapshot"):
        io.read_dataset(dict(snap), "Masses")
    with h5py.File(path, "a") as f:
        f["PartType0/Short"] = np.zeros(5)
        f["PartType0/Words"] = np.array([b"a"] * N)
    with pytest.raises(
        ValueError, match=r"`PartType0/Short` of .* must have one row per particle \(600\), got shape \(5,\)"
    ):
        io.read_dataset(snap, "Short")
    with pytest.raises(ValueError, match="`PartType0/Words` of .* must hold numbers, got dtype"):
        io.read_dataset(snap, "Words")


# -- schedulers ------------------------------------------------------------------------------------


def test_two_workers_of_a_local_cluster(tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]) -> None:
    pytest.importorskip("distributed")
    path, p = swift
    out = tmp_path / "cluster.png"
    start = time.monotonic()
    code, _, stderr = run(path, "--workers", 2, "--pixels", 16, "--out", out)
    assert code == 0, stderr
    assert "computing the projection" in stderr
    assert time.monotonic() - start < 60
    expected = sphcore.project(
        p["x"], p["m"], p["h"] * GAMMA / RADIUS, [(0, 1), (0, 1)], (16, 16), volumes=1.0, box=1.0
    )
    assert_close(np.load(out.with_suffix(".npy")), expected)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


def test_an_unreachable_scheduler_fails_within_the_timeout(
    tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]
) -> None:
    pytest.importorskip("distributed")
    path, _ = swift
    address = f"tcp://127.0.0.1:{free_port()}"
    start = time.monotonic()
    code, stdout, stderr = run(path, "--scheduler", address, "--timeout", 1, "--out", tmp_path / "x.png")
    elapsed = time.monotonic() - start
    assert code == 1 and stdout == ""
    assert elapsed < 10, elapsed
    lines = stderr.strip().splitlines()
    assert lines[-1].startswith(f"sphcore render: error: --scheduler {address!r}: could not connect"), stderr
    assert "Traceback" not in stderr
    assert not (tmp_path / "x.npy").exists()


def test_ctrl_c_stops_with_status_130(
    tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]], monkeypatch: pytest.MonkeyPatch
) -> None:
    from sphcore._render import _schedulers

    def interrupted(self: Any, arrays: Any, what: str) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(_schedulers._Local, "compute", interrupted)
    path, _ = swift
    code, _, stderr = run(path, "--out", tmp_path / "x.png")
    assert code == 130 and stderr.strip() == "sphcore render: interrupted"


# -- the command line ------------------------------------------------------------------------------


def test_help_documents_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["render", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for option in (
        "--field",
        "--kind",
        "--out",
        "--scheduler",
        "--workers",
        "--timeout",
        "--no-progress",
        "--kernel",
        "--h-convention",
        "--axis",
        "--pixels",
        "--shape",
        "--bounds",
        "--center",
        "--width",
        "--at",
        "--depth",
        "--method",
        "--log",
        "--linear",
        "--cmap",
        "shape (NY, NX)",
    ):
        assert option in text, option
    assert main([]) == 0
    assert "render" in capsys.readouterr().out


def test_help_imports_no_dask() -> None:
    code = (
        "import sys, contextlib, io\n"
        "from sphcore.cli import main\n"
        "for argv in ([], ['render', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(argv)\n"
        "print(sorted(m for m in ('dask', 'distributed', 'h5py', 'matplotlib') if m in sys.modules))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


@pytest.fixture
def lacking(tmp_path: Path) -> dict[str, Path]:
    """Snapshots without smoothing lengths, without densities, and a SWIFT file without its kernel."""
    p = particles(n=50)
    return {
        "no h": write_gadget(tmp_path / "no_h", p, 0.02, h=False),
        "no rho": write_gadget(tmp_path / "no_rho", p, 0.02, density=False),
        "no kernel": write_swift(tmp_path / "no_kernel.hdf5", p, kernel=None),
        "odd kernel": write_swift(tmp_path / "odd_kernel.hdf5", p, kernel=b"Quartic (my own)"),
    }


REFUSALS = [
    # (snapshot, arguments, exit status, the message's pattern)
    ("missing", [], 2, r"SNAPSHOT '.*nope.hdf5': no snapshot file"),
    ("swift", ["--field", "Nope"], 2, r"--field 'Nope': `PartType0/Nope` is not a dataset of .*'Masses'"),
    (
        "swift",
        ["--field", "Velocities"],
        2,
        (
            r"--field 'Velocities' must be a dataset with one number per "
            r"particle, got `PartType0/Velocities` of shape \(600, 3\)"
        ),
    ),
    ("swift", ["--kind", "cut"], 2, r"argument --kind: invalid choice: 'cut'"),
    ("swift", ["--pixels", "0"], 2, r"argument --pixels: must be an integer >= 1, got '0'"),
    ("swift", ["--pixels", "ten"], 2, r"argument --pixels: must be an integer >= 1, got 'ten'"),
    ("swift", ["--pixels", "100000000"], 2, r"--pixels '100000000' has 1e\+16 points and would need"),
    ("swift", ["--shape", "12"], 2, r"argument --shape: takes NX,NY, two integers >= 1, got '12'"),
    ("swift", ["--axis", "w"], 2, r"argument --axis: invalid choice: 'w'"),
    ("swift", ["--kernel", "cubic_x"], 2, r"argument --kernel: `kernel` 'cubic_x' is unknown"),
    ("swift", ["--part-type", "6"], 2, r"argument --part-type: invalid choice: 6"),
    ("swift", ["--part-type", "1"], 2, r"SNAPSHOT '.*': no particles of type 1"),
    ("swift", ["--width", "0"], 2, r"argument --width: takes W or WX,WY, each > 0, got '0'"),
    ("swift", ["--center", "0.5,0.5"], 2, r"argument --center: takes X,Y,Z, .* got '0.5,0.5'"),
    ("swift", ["--bounds", "1,0,0,1"], 2, r"--bounds must have X0 < X1 and Y0 < Y1, got 1,0,0,1"),
    (
        "swift",
        ["--bounds", "0,1,0,1", "--width", "1"],
        2,
        r"--bounds gives the whole range: .* not it and --width",
    ),
    (
        "swift",
        ["--kind", "slice", "--method", "pencil"],
        2,
        r"--method applies to projections, got --method pencil",
    ),
    (
        "swift",
        ["--kind", "slice", "--depth", "0.1"],
        2,
        r"--depth applies to projections \(a slab\), got --depth 0.1",
    ),
    ("swift", ["--normalize"], 2, r"--normalize applies to slices \(--kind slice\)"),
    ("swift", ["--at", "0.5"], 2, r"--at places a projection's slab, whose --depth is missing: got --at 0.5"),
    (
        "swift",
        ["--depth", "1e-6", "--at", "0.5"],
        2,
        r"--depth 1e-06: no particle lies within 5e-07 of z = 0.5",
    ),
    ("swift", ["--out", "{tmp}/image.npy"], 2, r"--out names the image, and the array goes beside it"),
    ("swift", ["--out", "{tmp}/image.xyz"], 2, r"--out '.*image.xyz': matplotlib cannot write .xyz images"),
    ("swift", ["--out", "{snapshot}"], 2, r"--out '.*snap_0000.hdf5': matplotlib cannot write .hdf5"),
    ("swift", ["--cmap", "no_such_map"], 2, r"--cmap 'no_such_map' is not one of matplotlib's colour maps"),
    (
        "swift",
        ["--vmin", "0"],
        2,
        r"--vmin must be > 0 on a logarithmic colour scale .* got 0: pass --linear",
    ),
    (
        "swift",
        ["--vmin", "2", "--vmax", "1", "--linear"],
        2,
        r"--vmin must be < --vmax, got --vmin 2 and --vmax 1",
    ),
    ("swift", ["--log", "--linear"], 2, r"argument --linear: not allowed with argument --log"),
    ("swift", ["--workers", "2", "--scheduler", "tcp://a:1"], 2, r"argument --scheduler: not allowed with"),
    ("swift", ["--workers", "2", "--threads", "2"], 2, r"--threads 2 sets the threads of this process"),
    ("swift", ["--timeout", "-1"], 2, r"argument --timeout: must be a finite number > 0, got '-1'"),
    (
        "swift",
        ["--h-convention", "support", "--gamma", "2"],
        2,
        (
            r"--gamma applies to SWIFT's smoothing "
            r"lengths \(--h-convention swift\), got --gamma 2 with --h-convention support"
        ),
    ),
    ("no h", [], 2, r"SNAPSHOT '.*no_h.hdf5': PartType0 has no smoothing lengths"),
    (
        "no rho",
        ["--kind", "slice", "--field", "InternalEnergy"],
        2,
        (
            r"--field 'InternalEnergy' with --kind slice "
            r"needs the particles' densities .* has no Densities or Density dataset"
        ),
    ),
    ("no rho", ["--kind", "slice", "--normalize"], 2, r"--normalize needs the particles' densities"),
    (
        "no rho",
        ["--gamma", "2"],
        2,
        (
            r"--gamma applies to SWIFT's smoothing lengths, and --h-convention auto "
            r"takes those of .* as the support radius"
        ),
    ),
    (
        "no rho",
        ["--field", "Potential"],
        2,
        (
            r"the image has no pixel > 0 to draw on a logarithmic colour "
            r"scale .* pass --linear"
        ),
    ),
    ("no kernel", [], 2, r"--h-convention swift needs SWIFT's gamma = H / h, and .* names no kernel"),
    ("odd kernel", [], 2, r"the kernel 'Quartic \(my own\)' of .* is not one of \['Cubic spline \(M4\)'"),
]


@pytest.mark.parametrize(
    ("which", "argv", "status", "message"), REFUSALS, ids=[" ".join(r[1]) or r[0] for r in REFUSALS]
)
def test_bad_input_is_refused_in_one_line(
    tmp_path: Path,
    swift: tuple[Path, dict[str, np.ndarray]],
    lacking: dict[str, Path],
    which: str,
    argv: list[str],
    status: int,
    message: str,
) -> None:
    snapshots = {"swift": swift[0], "missing": tmp_path / "nope.hdf5", **lacking}
    snapshot = snapshots[which]
    argv = [a.format(tmp=tmp_path, snapshot=snapshot) for a in argv]
    out = [] if any(a == "--out" for a in argv) else ["--out", str(tmp_path / "refused.png")]
    threads = [] if "--workers" in argv else ["--threads", "1"]
    code, stdout, stderr = run(snapshot, *argv, *out, "--no-progress", *threads)
    assert code == status, stderr
    assert "Traceback" not in stderr and stdout == ""
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("sphcore render: error: "), stderr
    assert re.search(message, last), last
    if "no pixel > 0" not in message:
        assert not (tmp_path / "refused.npy").exists()


def test_the_snapshot_is_never_overwritten(tmp_path: Path) -> None:
    path = write_swift(tmp_path / "snap.png", particles(n=50))
    code, _, stderr = run(path, "--out", path, "--no-progress")
    assert code == 2 and re.search(r"--out '.*snap.png' would overwrite the snapshot's file", stderr), stderr


def test_bad_particle_values_are_refused_by_index(tmp_path: Path) -> None:
    p = particles(n=100)
    p["h"][17] = -1.0
    path = write_swift(tmp_path / "bad.hdf5", p)
    code, _, stderr = run(path, "--pixels", 8, "--no-progress", "--threads", 1, "--out", tmp_path / "x.png")
    assert code == 2 and "Traceback" not in stderr
    assert re.search(r"`h` must be .* index 17", stderr), stderr


def test_the_installed_command_runs(tmp_path: Path, swift: tuple[Path, dict[str, np.ndarray]]) -> None:
    """``python -m sphcore render`` as a user runs it: status, output and the files."""
    path, _ = swift
    out = tmp_path / "cli.png"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphcore",
            "render",
            str(path),
            "--pixels",
            "8",
            "--no-progress",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"wrote {out} and {out.with_suffix('.npy')}")
    assert out.is_file() and out.with_suffix(".npy").is_file()
