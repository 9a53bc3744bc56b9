"""The verdicts on the paper's claims, each decided by numbers the study measured."""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..kernels import kernel
from . import convergence as conv
from .results import StudyResult, Verdict


def _case(
    cases: Sequence[conv.ConvergenceCase], dim: int, name: str, disorder: float, method: str, quantity: str
) -> conv.ConvergenceCase | None:
    for c in cases:
        if (c.dim, c.kernel, c.disorder, c.method, c.quantity) == (dim, name, disorder, method, quantity):
            return c
    return None


def _order(c: conv.ConvergenceCase | None) -> str:
    """The order in a verdict: mean ± standard deviation over the realisations, with the range
    fitted, or "not asymptotic" with the local slopes."""
    return "n/a" if c is None else c.describe_order()


def _spread(c: conv.ConvergenceCase) -> str:
    """The finest resolution's L2 error over the realisations: "0.0363 (0.0351-0.0372 over 4 seeds)"."""
    each = [row[-1] for row in c.l2_realisations]
    if len(each) < 2:
        return f"{c.l2[-1]:.3g}"
    return f"{c.l2[-1]:.3g} ({min(each):.3g}-{max(each):.3g} over {len(each)} seeds)"


def verdicts(result: StudyResult, settings: conv.ConvergenceSettings) -> list[Verdict]:
    """Each claim of the paper, decided by the numbers measured above."""
    props = {(p.kernel, p.dim): p for p in result.properties}
    top_dim = max(result.options.dims)
    w_eps = props.get(("lorentzian", top_dim))
    smooth = props.get(("lorentzian_smooth", top_dim))
    w3 = props.get(("exponential", top_dim))
    from .smoothness import smoothness

    w_eps_smooth = w_eps.smoothness if w_eps else str(smoothness("lorentzian", top_dim))
    w_eps_edge = (
        w_eps.edge_ratio if w_eps else float(kernel("lorentzian").f(2.0) / kernel("lorentzian").f(0.0))
    )
    smooth_class = smooth.smoothness if smooth else str(smoothness("lorentzian_smooth", top_dim))
    pre = {(r.eps, r.dim): r for r in result.prefactor}
    pre_dims = sorted({r.dim for r in result.prefactor})
    eps_list = sorted({r.eps for r in result.prefactor})
    pre3 = pre.get((0.1, 3)) or pre.get((0.1, pre_dims[-1]))
    checks = result.checks
    out: list[Verdict] = []

    out.append(
        Verdict(
            "W_eps is infinitely differentiable",
            "does not hold",
            f"measured on R^{top_dim}: {w_eps_smooth}; W jumps at the support edge by W(R)/W(0) = "
            f"{w_eps_edge:.4g} = eps^2/(1+eps^2) at eps = 0.1. It is smooth only inside its support"
            + (
                f"; the paper's W3 is {w3.smoothness.split(' ')[0]} too, with a cusp at 0 as well (dW/dx "
                f"jumps by {w3.jump_origin[1]:.4g} there)"
                if w3
                else ""
            )
            + ".",
            f"`lorentzian_smooth` (W_eps times a C-infinity bump), measured {smooth_class}; Wendland C4/C6 "
            "where pairing stability matters too (their 3D Fourier transforms stay positive).",
        )
    )
    out.append(
        Verdict(
            "(3a) positivity W > 0 on the support",
            "holds",
            f"min W / W(0) over the support = {checks['W_eps_min_over_support_relative']:.4g} > 0.",
            "—",
        )
    )
    out.append(
        Verdict(
            "(3b) compact support",
            "holds",
            f"max |W| beyond R = 2h: {checks['W_eps_max_beyond_support']:.1g}.",
            "—",
        )
    )
    if pre3 is not None:
        out.append(
            Verdict(
                "(3c) unity, with the printed prefactor 1/(4 pi d_W^3)",
                "does not hold",
                f"the printed W_eps integrates to {pre3.integral:.4g} in {pre3.dim}D at eps = 0.1 (misses 1 "
                f"by a factor {pre3.miss_factor:.4g}); sphcore's exact sigma_D(eps) integrates to 1 within "
                f"{checks['W_eps_normalisation_error_3d']:.1e}.",
                "the exact sigma_D(eps) (closed form in every dimension), as `sphcore.kernel('lorentzian', "
                "eps=...)` uses.",
            )
        )
        out.append(
            Verdict(
                "(3d) delta-function behaviour as h -> 0",
                "holds partly",
                f"only once normalised: with the printed prefactor W -> {pre3.integral:.4g} delta in "
                f"{pre3.dim}D at eps = 0.1; with the exact sigma_D the normalised fixed-shape kernel tends "
                "to delta as h -> 0. Shrinking eps at fixed d_W does not concentrate it: in 3D "
                "int |x|^2 W = "
                + ", ".join(f"{kernel('lorentzian', eps=e).moment(2, 3):.3g}" for e in (0.1, 0.03, 0.01))
                + " h^2 at eps = 0.1, 0.03, 0.01 (the 1/d^2 tail spreads the mass over the support).",
                "the exact normalisation.",
            )
        )
        series = ", ".join(
            f"{pre[(e, pre3.dim)].integral:.3g} (eps={e:g})" for e in eps_list if (e, pre3.dim) in pre
        )
        limit_1d = ""
        if pre3.dim != 1 and (eps_list[0], 1) in pre:
            limit_1d = (
                f"; in 1D (prefactor 1/(2 d_W)) it tends to 1/2: {pre[(eps_list[0], 1)].integral:.4g} "
                f"at eps = {eps_list[0]:g}"
            )
        out.append(
            Verdict(
                "asymptotic unity when eps = O(h)",
                "does not hold",
                "the integral of the printed kernel depends on eps alone (not on h) and does not tend to 1 "
                f"as eps -> 0, in {pre3.dim}D: {series}{limit_1d}.",
                "normalise exactly for every eps; then unity holds for every h, not only asymptotically.",
            )
        )
    out.append(
        Verdict(
            "(3e) smoothness W in C^p, p >= 1",
            "does not hold",
            f"on R^{top_dim}: {w_eps_smooth} (the edge jump); inside the support it is C-infinity.",
            f"`lorentzian_smooth` ({smooth_class}).",
        )
    )

    # C1 consistency
    lf = result.linear_field
    weps_1d = lf.get("W_eps (eps=0.1) 1D")
    m4_1d = lf.get("m4 1D")
    weps_2d = lf.get("W_eps (eps=0.1) 2D")
    if weps_1d and m4_1d:
        evidence = (
            "the continuous condition (first moment = x) holds in the interior for every symmetric kernel "
            "at any eps, so Theorem 1 says nothing specific to W_eps and fails near a boundary. The SPH sum "
            "is not C1-consistent: the plain SPH gradient of f = x (exact 1) on a resolved 1D lattice is "
            f"{weps_1d['lattice_plain']:.4f} with W_eps (the edge jump drops the boundary term)"
            + (f", {weps_2d['lattice_plain']:.4f} in 2D" if weps_2d else "")
            + f", against {m4_1d['lattice_plain']:.6f} with M4; on 30%-disordered particles "
            f"{weps_1d['disordered_plain']:.4f}. The linear correction gives "
            f"{weps_1d['lattice_linear']:.12f} (lattice) and {weps_1d['disordered_linear']:.12f} "
            "(disordered)."
        )
        out.append(
            Verdict(
                "C1 consistency when eps = O(h^2), d_W = O(h) (Theorem 1)",
                "holds partly",
                evidence,
                "the linear reproducing-kernel correction (`correction='linear'`), exact for linear fields "
                "with any kernel.",
            )
        )

    # accuracy claims, on the resolved support (W_eps's core sampled) and at the usual one
    dims = result.options.dims
    d0 = min(dims)
    wide = result.resolved
    lattice_w = _case(wide, d0, "lorentzian", 0.0, "plain", "value")
    lattice_m4 = _case(wide, d0, "m4", 0.0, "plain", "value")
    dis_w = _case(wide, d0, "lorentzian", 0.3, "plain", "value")
    lin_w = _case(wide, d0, "lorentzian", 0.3, "linear", "value")
    usual_w = _case(result.convergence, d0, "lorentzian", 0.0, "plain", "value")
    pu = result.partition_of_unity.get(d0, {})
    pu_w = pu.get("lorentzian(eps=0.1)", {})
    pu_m4 = pu.get("m4", {})
    pu_text = ""
    if pu_w:
        pu_text = (
            f" At the usual support of {settings.support:g} spacings W_eps misses a constant by "
            f"{pu_w.get(settings.support, float('nan')):.0%} on a lattice (M4: "
            f"{pu_m4.get(settings.support, float('nan')):.1e}) and needs {max(pu_w):g} spacings to come "
            f"within {pu_w[max(pu_w)]:.1e}"
            + (f"; its plain interpolation error there stays at {usual_w.l2[-1]:.2g}" if usual_w else "")
            + "."
        )
    if lattice_w is not None and dis_w is not None:
        per_dim = []
        lattice_orders = []
        left_out = []
        for dim in sorted({c.dim for c in wide}):
            lw = _case(wide, dim, "lorentzian", 0.0, "plain", "value")
            dw = _case(wide, dim, "lorentzian", 0.3, "plain", "value")
            lm = _case(wide, dim, "m4", 0.0, "plain", "value")
            if lw is None:
                continue
            if lw.asymptotic:
                lattice_orders.append(lw.order_l2_mean)
            else:
                left_out.append(f"{dim}D")
            per_dim.append(
                f"{dim}D: {_order(lw)} on a lattice, {_order(dw)} at 30% disorder (M4 on a lattice: "
                f"{_order(lm)})"
            )
        holds = "holds partly" if any(1.6 <= p <= 2.6 for p in lattice_orders) else "does not hold"
        decided = (
            f"Only asymptotic series decide (local slopes agreeing within {conv.ASYMPTOTIC_TOLERANCE:g}); "
            + (
                f"not {', '.join(left_out)} on a lattice. "
                if left_out
                else "all of the lattice series here are. "
            )
        )
        out.append(
            Verdict(
                "O(h^2) accuracy from the kernel's symmetry",
                holds,
                f"order of the L2 error of plain SPH interpolation with W_eps (eps = {settings.eps0:g} "
                f"fixed, support {settings.resolved_support:g} spacings), mean ± standard deviation over the "
                "seeds: "
                + "; ".join(per_dim)
                + ". "
                + decided
                + "Where the order falls short, the summation (partition-of-unity) error, which does not "
                "vanish at a fixed number of neighbours, takes over and the error levels off; with the "
                f"linear correction {_order(lin_w)} in {d0}D at 30% disorder.{pu_text}",
                "the linear correction on disordered particles; a kernel that vanishes smoothly at its edge; "
                "enough neighbours for the kernel's narrowest feature.",
            )
        )
        plain_w = [
            c
            for c in result.convergence + wide + result.eps_schedules
            if c.kernel == "lorentzian" and c.method == "plain" and c.quantity == "value"
        ]
        best_case = max(
            (c for c in plain_w if c.asymptotic and math.isfinite(c.order_l2_mean)),
            key=lambda c: c.order_l2_mean,
            default=None,
        )
        best = (
            "none is asymptotic"
            if best_case is None
            else (
                f"{best_case.order_l2_mean:.2f} ± {best_case.order_l2_std:.2f} ({best_case.dim}D, "
                f"{best_case.disorder:.0%} disorder, support {best_case.support:g} spacings"
                + (f", eps {best_case.eps_schedule}" if best_case.eps_schedule else "")
                + ")"
            )
        )
        finest_slopes = [c.local_slopes[-1] for c in plain_w if c.local_slopes]
        steepest = max((s for s in finest_slopes if math.isfinite(s)), default=float("nan"))
        out.append(
            Verdict(
                "O(h^4) accuracy (second moment zero)",
                "does not hold",
                "a positive kernel has a positive second moment: int |x|^2 W d^3x = "
                f"{checks['W_eps_second_moment_3d']:.4g} h^2 for W_eps at eps = 0.1 (and int |x|^4 W = "
                f"{checks['W_eps_fourth_moment_3d']:.4g} h^4); the highest order of plain SPH with W_eps "
                f"over every asymptotic set-up, support and eps schedule is {best}; the steepest finest "
                f"local slope of any of its series, asymptotic or not, is {steepest:.2f}.",
                "a kernel with a vanishing second moment needs negative lobes; for positive kernels O(h^2) "
                "is the limit.",
            )
        )
    if lattice_w is not None and dis_w is not None and lattice_m4 is not None:
        n_fine = lattice_w.resolutions[-1]
        ratio_w = dis_w.l2[-1] / lattice_w.l2[-1]
        dis_m4 = _case(wide, d0, "m4", 0.3, "plain", "value")
        wc2_d = _case(wide, d0, "wendland_c2", 0.3, "plain", "value")
        text = (
            f"support {settings.resolved_support:g} spacings, {n_fine} particles per axis in {d0}D, L2 "
            f"error of plain SPH interpolation pooled over {dis_w.realisations} seeds. Two readings of the "
            "claim. "
            f"(1) The growth of the error from the lattice to 30% disorder: W_eps {lattice_w.l2[-1]:.3g} -> "
            f"{_spread(dis_w)} (x{ratio_w:.3g})"
        )
        verdict = "does not hold" if ratio_w > 3.0 else "holds partly"
        if dis_m4 is not None:
            ratio_m4 = dis_m4.l2[-1] / lattice_m4.l2[-1]
            text += (
                f", M4 {lattice_m4.l2[-1]:.3g} -> {_spread(dis_m4)} (x{ratio_m4:.3g}): by this reading W_eps "
                f"is {'less' if ratio_w < ratio_m4 else 'not less'} sensitive than M4. (2) The error itself "
                f"on the disordered particles: W_eps's is {dis_w.l2[-1] / dis_m4.l2[-1]:.3g} times M4's"
            )
            if wc2_d is not None:
                text += f" and {dis_w.l2[-1] / wc2_d.l2[-1]:.3g} times Wendland C2's ({wc2_d.l2[-1]:.3g})"
            worse = dis_w.l2[-1] > dis_m4.l2[-1]
            seeds = [(w[-1], m[-1]) for w, m in zip(dis_w.l2_realisations, dis_m4.l2_realisations)]
            agree = sum((w > m) == worse for w, m in seeds)
            larger = "larger" if worse else "smaller"
            text += f" (W_eps's error is the {larger} in {agree} of {len(seeds)} seeds)"
            text += (
                ". The verdict follows reading (2), the error one gets on disordered particles, because a "
                "smaller growth from an error that is larger on the lattice already is no gain in accuracy"
                + (
                    "; by reading (1) alone W_eps would look the less sensitive of the two"
                    if ratio_w < ratio_m4 and worse
                    else ""
                )
            )
            verdict = "does not hold" if worse else "holds"
        if lin_w:
            text += f". With the linear correction W_eps gives {lin_w.l2[-1]:.3g} at 30% disorder"
        text += "."
        out.append(
            Verdict(
                "W_eps 'is not sensitive to the disorder of the particles'",
                verdict,
                text,
                "the linear correction (or Shepard normalisation for values) on disordered particles.",
            )
        )
    return out
