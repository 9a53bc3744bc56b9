"""The quick study end to end: its numbers against independent computations, its files, and its
determinism."""

from __future__ import annotations

import json
import math
import re
from html import escape
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import sphcore
from sphcore import reference
from sphcore.analysis import convergence as conv
from sphcore.analysis.study import StudyOptions, run_study, write_report

pytest.importorskip("matplotlib")


# The lines of every figure the report saves: (file name, kernel key, colour, line style, x ticks in view).
_LINES: list[tuple[str, str, str, str]] = []
_XTICKS: dict[str, list[int]] = {}


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    from matplotlib import colors
    from matplotlib.figure import Figure

    out = tmp_path_factory.mktemp("report")
    result = run_study(StudyOptions(quick=True), progress=False)
    save = Figure.savefig

    def recording_savefig(self: Any, fname: Any, *args: Any, **kwargs: Any) -> Any:
        name = Path(fname).name
        for ax in self.axes:
            for line in ax.get_lines():
                if line.get_gid():
                    colour = colors.to_hex(line.get_color())
                    _LINES.append((name, line.get_gid(), colour, line.get_linestyle()))
            if name.startswith(("convergence", "eps_schedules")):
                low, high = sorted(ax.get_xlim())
                _XTICKS.setdefault(name, []).append(sum(low <= t <= high for t in ax.get_xticks()))
        return save(self, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", recording_savefig)
        write_report(result, out, progress=False)
    return out, json.loads((out / "results.json").read_text())


def _case(cases: list[dict[str, Any]], **match: Any) -> dict[str, Any]:
    found = [c for c in cases if all(c[k] == v for k, v in match.items())]
    assert len(found) == 1, (match, len(found))
    return found[0]


def test_sigma_of_w_eps_against_the_closed_form(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    row = _case(data["properties"], kernel="lorentzian", dim=3)
    eps = 0.1
    closed = 1.0 / (4 * math.pi * 8 * (eps / math.pi) * (1 - eps * math.atan(1 / eps)))
    assert row["sigma"] == pytest.approx(closed, rel=1e-14)
    assert row["edge_ratio"] == pytest.approx(eps**2 / (1 + eps**2), rel=1e-13)
    assert row["smoothness_order"] == -1


def test_printed_prefactor_integral_against_the_closed_form(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    for row in data["prefactor"]:
        eps, dim = row["eps"], row["dim"]
        closed = {
            1: math.atan(1 / eps) / math.pi,
            2: eps * math.log1p(1 / eps**2) / (2 * math.pi),
            3: (eps / math.pi) * (1 - eps * math.atan(1 / eps)),
        }[dim]
        assert row["integral"] == pytest.approx(closed, rel=1e-12)


def test_m4_interpolation_on_a_lattice_converges_at_second_order(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    case = _case(data["convergence"], dim=3, kernel="m4", disorder=0.0, method="plain", quantity="value")
    assert case["asymptotic"]
    assert 1.7 < case["order_l2_mean"] < 2.3, case["order_l2_mean"]
    # with the linear correction, also on 30 % disordered particles
    case = _case(data["convergence"], dim=2, kernel="m4", disorder=0.3, method="linear", quantity="value")
    assert case["asymptotic"]
    assert 1.7 < case["order_l2_mean"] < 2.3, case["order_l2_mean"]


def test_an_error_that_levels_off_is_not_given_an_order(report: tuple[Path, dict[str, Any]]) -> None:
    # In 2D, at 2.4 spacings (h = 1.2 dx, not a whole number of spacings), plain M4 on a lattice
    # follows h^2 until its summation error, which does not shrink at a fixed number of neighbours,
    # takes over: a fit to every point would give a meaningless order between 0 and 2.
    _, data = report
    case = _case(data["convergence"], dim=2, kernel="m4", disorder=0.0, method="plain", quantity="value")
    slopes = case["local_slopes"]
    assert slopes[0] > 1.8 and slopes[-1] < 1.2, slopes
    assert not case["asymptotic"] and case["fit_from"] is None
    assert math.isnan(case["order_l2"]) and math.isnan(case["order_l2_mean"])


def test_orders_are_measured_on_several_realisations(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    settings = data["convergence_settings"]
    assert settings["realisations"] >= 3 and settings["asymptotic_tolerance"] == conv.ASYMPTOTIC_TOLERANCE
    for case in data["convergence"] + data["convergence_resolved"] + data["eps_schedules"]:
        each = np.asarray(case["l2_realisations"])
        assert each.shape == (settings["realisations"], len(case["h"]))
        pooled = np.sqrt(np.mean(each**2, axis=0))
        np.testing.assert_allclose(case["l2"], pooled, rtol=1e-12)
        if case["asymptotic"]:
            assert case["order_l2_min"] <= case["order_l2_mean"] <= case["order_l2_max"]
            assert case["order_l2_std"] >= 0.0
            slopes = case["local_slopes"][case["fit_from"] :]
            assert len(slopes) >= conv.MIN_FIT_POINTS - 1
            assert max(slopes) - min(slopes) <= conv.ASYMPTOTIC_TOLERANCE
    # the realisations differ off the lattice: disorder and evaluation points are drawn anew
    case = _case(data["convergence"], dim=1, kernel="m4", disorder=0.3, method="plain", quantity="value")
    first = [row[-1] for row in case["l2_realisations"]]
    assert len(set(first)) == len(first)


def test_an_error_of_the_study_against_brute_force_numpy(report: tuple[Path, dict[str, Any]]) -> None:
    # The coarsest 1D M4 lattice case of the second realisation, recomputed with the NumPy
    # reference kernel, by hand.
    _, data = report
    case = _case(data["convergence"], dim=1, kernel="m4", disorder=0.0, method="plain", quantity="value")
    settings = conv.ConvergenceSettings.quick()
    n = case["resolutions"][0]
    positions = (np.arange(n) + 0.5) / n
    at = np.random.default_rng([0, 1, 1, 0]).uniform(0.0, 1.0, size=settings.points)
    h = settings.support / n / 2.0
    separation = at[:, None] - positions[None, :]
    separation -= np.round(separation)  # minimum image in the unit box
    weights = reference.W("m4", np.abs(separation), h, 1) / n
    estimate = weights @ np.sin(2 * np.pi * positions)
    l2 = float(np.sqrt(np.mean((estimate - np.sin(2 * np.pi * at)) ** 2)))
    assert case["l2_realisations"][1][0] == pytest.approx(l2, rel=1e-10)
    assert case["h"][0] == pytest.approx(h, rel=1e-15)


def test_linear_correction_reproduces_the_gradient_of_a_linear_field(
    report: tuple[Path, dict[str, Any]],
) -> None:
    _, data = report
    for label, row in data["linear_field"].items():
        assert row["lattice_linear"] == pytest.approx(1.0, abs=1e-9), label
        assert row["disordered_linear"] == pytest.approx(1.0, abs=1e-9), label
    m4 = data["linear_field"]["m4 1D"]["lattice_plain"]
    w_eps = data["linear_field"]["W_eps (eps=0.1) 1D"]["lattice_plain"]
    assert m4 == pytest.approx(1.0, abs=1e-6)
    assert w_eps < 0.99  # the edge jump drops the boundary term


def test_partition_of_unity_is_exact_for_m4_at_integer_h(report: tuple[Path, dict[str, Any]]) -> None:
    # Schoenberg's B-splines sum to one on a lattice when h is a whole number of spacings:
    # a support of 4 spacings is h = 2 dx for M4.
    _, data = report
    assert data["partition_of_unity"]["1"]["m4"]["4"] < 1e-13
    assert data["partition_of_unity"]["1"]["lorentzian(eps=0.1)"]["2.4"] > 0.1


def test_verdicts_cover_the_claims(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    verdicts = {v["claim"]: v for v in data["verdicts"]}
    assert len(verdicts) >= 10
    for verdict in verdicts.values():
        assert verdict["verdict"] in {"holds", "holds partly", "does not hold"}
        assert any(ch.isdigit() for ch in verdict["evidence"])
    assert verdicts["W_eps is infinitely differentiable"]["verdict"] == "does not hold"
    assert verdicts["O(h^4) accuracy (second moment zero)"]["verdict"] == "does not hold"


def _png(path: Path) -> np.ndarray:
    import matplotlib.image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(matplotlib.image.imread(path))


def test_files_and_figures(report: tuple[Path, dict[str, Any]]) -> None:
    out, data = report
    html = (out / "report.html").read_text()
    markdown = (out / "report.md").read_text()
    assert len(data["figures"]) >= 4 + 6
    for figure in data["figures"]:
        image = _png(out / figure["file"])
        height, width = image.shape[:2]
        assert width >= 400 and height >= 250
        assert float(np.std(image[..., :3])) > 0.05  # not blank
        assert figure["file"] in markdown
    assert html.count("data:image/png;base64,") == len(data["figures"])
    assert "src='http" not in html and 'src="http' not in html  # self-contained
    assert "Verdicts" in html and "does not hold" in html
    for text in (markdown, html):
        assert "D. Yuan, H. Fu, J. Yu" in text
        assert "International Journal of Engineering Research and Development 7(3), 93-97 (May 2013)" in text
    assert data["paper"].startswith('D. Yuan, H. Fu, J. Yu, "An Infinity Differentiable Weight Function')


def test_deterministic(tmp_path: Path) -> None:
    options = StudyOptions(quick=True, kernels=("m4",), dims=(1,), seed=3)
    first = run_study(options, progress=False).as_dict()
    second = run_study(options, progress=False).as_dict()
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)


def test_options_are_validated() -> None:
    with pytest.raises(ValueError, match="`dims` must be among 1, 2, 3, got 4"):
        StudyOptions(dims=(4,))
    with pytest.raises(ValueError, match="`kernel` 'nope' is unknown"):
        StudyOptions(kernels=("nope",))


def test_cli_rejects_bad_dims(capsys: pytest.CaptureFixture[str]) -> None:
    from sphcore.cli import main

    with pytest.raises(SystemExit):
        main(["report", "--dims", "1,5"])
    assert "--dims takes" in capsys.readouterr().err
    assert sphcore.kernel("m4").radius == 2.0


def test_every_kernel_has_one_colour_across_the_figures(report: tuple[Path, dict[str, Any]]) -> None:
    kernel_lines = [line for line in _LINES if not line[1].startswith("eps ")]
    files = {name for name, *_ in kernel_lines}
    assert {"fig2_weight_functions.png", "convergence_1d_value.png", "convergence_2d_gradient.png"} <= files
    colour_of: dict[str, set[str]] = {}
    for _, key, colour, _ in kernel_lines:
        colour_of.setdefault(key, set()).add(colour)
    assert {"m4", "m6", "exponential", "lorentzian(eps=0.1)", "lorentzian(eps=0.01)"} <= set(colour_of)
    for key, seen in colour_of.items():
        assert len(seen) == 1, (key, seen)
    by_colour = [next(iter(seen)) for seen in colour_of.values()]
    assert len(set(by_colour)) == len(by_colour)  # and no two kernels share one


def test_identical_kernels_are_told_apart(report: tuple[Path, dict[str, Any]]) -> None:
    out, data = report
    styles = {(name, key): style for name, key, _, style in _LINES}
    # M4 is Liu's cubic spline; in 1D Wendland C2 is the quartic spline of the EFG method.
    assert styles[("convergence_1d_value.png", "m4")] == "--"
    assert styles[("convergence_1d_value.png", "cubic_spline_liu")] == "-"
    assert styles[("convergence_1d_value.png", "wendland_c2")] == "--"
    assert styles[("convergence_2d_value.png", "wendland_c2")] == "-"
    captions = {f["file"]: f["caption"] for f in data["figures"]}
    caption = captions["convergence_1d_value.png"]
    assert "cubic_spline_liu and m4 are the same kernel in 1D" in caption
    assert "quartic_spline_efg and wendland_c2 are the same kernel in 1D" in caption
    assert "quartic_spline_efg" not in captions["convergence_2d_value.png"]
    assert "m4 (the same kernel as cubic_spline_liu in 1D)" in (out / "report.md").read_text()


def test_convergence_axes_label_three_or_more_h_ticks(report: tuple[Path, dict[str, Any]]) -> None:
    assert len(_XTICKS) >= 6
    for name, counts in _XTICKS.items():
        assert min(counts) >= 3, (name, counts)


def test_log_ticks() -> None:
    from sphcore.analysis.report import log_ticks

    assert log_ticks(1e-3, 1.0) == [1e-3, 1e-2, 1e-1, 1.0]
    for low, high in ((0.011, 0.06), (0.03, 0.05), (0.0012, 0.0031), (0.5, 4.0)):
        ticks = log_ticks(low, high)
        assert len(ticks) >= 3 and all(low <= t <= high for t in ticks), (low, high, ticks)


def test_html_navigation(report: tuple[Path, dict[str, Any]]) -> None:
    out, data = report
    html = (out / "report.html").read_text()
    ids = re.findall(r"id='([^']+)'", html)
    links = re.findall(r"href='#([^']+)'", html)
    headings = re.findall(r"<h[23] id='([^']+)'>", html)
    assert len(ids) == len(set(ids))
    assert links == headings and len(links) >= 15  # the contents list every section, in order
    assert "<nav class='toc'>" in html and html.index("<nav class='toc'>") < html.index("<h2")
    # the summary comes first, and names every verdict
    assert headings[0] == "summary"
    summary = html[html.index("id='summary'") : html.index("id='verdicts'")]
    claims = [v["claim"] for v in data["verdicts"]]
    assert summary.count("<li>") == len({v["verdict"] for v in data["verdicts"]})  # one line per verdict
    assert all(escape(claim) in summary for claim in claims)
    # a click on a figure shows it full size
    assert "id='zoom'" in html and "figure img" in html
    markdown = (out / "report.md").read_text()
    md_links = re.findall(r"\]\(#([^)]+)\)", markdown)
    assert md_links == headings
    assert all(f'<a id="{a}"></a>' in markdown for a in md_links)


def test_convergence_tables_hold_one_number_per_cell(report: tuple[Path, dict[str, Any]]) -> None:
    out, _ = report
    markdown = (out / "report.md").read_text()
    section = markdown[markdown.index("## 4. Convergence") :]
    rows = [row for row in section.splitlines() if row.startswith("| ") and ("±" in row or "e-0" in row)]
    assert any("†" in row for row in rows)  # some series are not asymptotic, and say so
    assert len(rows) >= 20
    assert "| eps schedule | plain, 0% |" in section and "| eps fixed |" in section
    for row in rows:
        for cell in row.strip().strip("|").split("|")[1:]:
            number = r" (-?\d+\.\d\d ± \d+\.\d\d|-?\d+\.\d\d †|\d\.\d+e[+-]\d\d|) "
            assert re.fullmatch(number, cell), (row, cell)


def test_disorder_verdict_gives_both_readings(report: tuple[Path, dict[str, Any]]) -> None:
    _, data = report
    claim = "W_eps 'is not sensitive to the disorder of the particles'"
    verdict = {v["claim"]: v for v in data["verdicts"]}[claim]
    evidence = verdict["evidence"]
    assert "(1) The growth of the error from the lattice to 30% disorder" in evidence
    assert "(2) The error itself on the disordered particles" in evidence
    assert "The verdict follows reading (2)" in evidence
    ratios = [float(x) for x in re.findall(r"\(x([\d.]+)\)", evidence)]
    assert len(ratios) == 2  # the growth of W_eps's error and of M4's
    times_m4 = re.search(r"W_eps's is ([\d.]+) times M4's", evidence)
    assert times_m4 is not None
    assert verdict["verdict"] == ("does not hold" if float(times_m4.group(1)) > 1 else "holds")
    # the spread over the seeds, and whether every seed agrees with the pooled decision
    assert re.search(r"over 3 seeds\)", evidence)
    assert re.search(r"is the (larger|smaller) in \d of 3 seeds", evidence)


def test_three_d_resolved_series_is_left_out_with_its_reason(report: tuple[Path, dict[str, Any]]) -> None:
    out, data = report
    assert {c["dim"] for c in data["convergence_resolved"]} == {1, 2}
    reach = conv.resolved_reach(conv.ConvergenceSettings.full(), 3)
    assert reach["k_h_finest"] > 0.9 and reach["particles_needed"] > 1e6
    markdown = (out / "report.md").read_text()
    assert "Not in 3D." in markdown and "no verdict uses it" in markdown
    o_h2 = {v["claim"]: v for v in data["verdicts"]}["O(h^2) accuracy from the kernel's symmetry"]
    assert "3D" not in o_h2["evidence"].split("Only asymptotic")[0]


def test_alt_text_keeps_the_figure_number(report: tuple[Path, dict[str, Any]]) -> None:
    from sphcore.analysis.document import alt_text

    assert alt_text("Fig. 1. The smeared Heaviside H(x). More.") == "Fig. 1. The smeared Heaviside H(x)"
    assert alt_text("Convergence of f, 1D. Orders are above.") == "Convergence of f, 1D"
    out, _ = report
    markdown = (out / "report.md").read_text()
    assert "[![Fig](" not in markdown and "[![Fig. 2. The weight functions" in markdown
    assert "<img alt='Fig'" not in (out / "report.html").read_text()


def test_kernel_images_section(report: tuple[Path, dict[str, Any]]) -> None:
    from sphcore.analysis import QUICK_IMAGES

    out, data = report
    numbers = data["kernel_images"]
    assert (numbers["particles"], numbers["pixels"]) == (QUICK_IMAGES.n, QUICK_IMAGES.pixels)
    assert set(numbers["kernels"]) == {"lorentzian", "lorentzian_smooth", "m4", "wendland_c4"}
    for entry in numbers["kernels"].values():
        assert entry["image_mass_relative_error"] < 1e-12  # the pixel method keeps the mass
        assert entry["h_factor"] == 1.0
    assert numbers["kernels"]["lorentzian"]["edge_jump_over_density"] > 0
    assert data["figures"][-1]["file"] == "kernel_images.png"
    markdown = (out / "report.md").read_text()
    section = markdown[markdown.index("## 5. W_eps's edge in a picture") :]
    assert "(kernel_images.png)" in section
    for text in ("A projection hides the edge", "A slice shows it", "Every kernel keeps the mass"):
        assert text in section
