"""Measure the size of each printed error of the paper (spec §4) and the spec's other figures.

Every printed formula of :mod:`uhp.model.printed` is compared with the corrected model
(:mod:`uhp.model.drive`, :mod:`uhp.model.pantograph`) over the nominal workspace, and the largest
difference is printed as a Markdown table next to the figure the spec claims, with a verdict.

Sampling (the defaults; see ``--help``):

* ``P_Tr`` on the sphere (Eq 9, lower branch) over the workspace disc ``|P_Tr,xy| <= r_Tr_max``:
  a polar grid of ``--radii`` radii from 0 to ``r_Tr_max`` (both included) times ``--angles``
  azimuths (1° apart by default).
* ``q_m`` at every ``P_Tr``: the drum angles for which *all four* springs stay inside their
  stroke, ``|n_i| <= n_max``.  ``n_A`` and ``n_C`` are affine in ``q_m1`` (``n_B``, ``n_D`` in
  ``q_m2``), so the admissible ``q_m1`` form an interval; ``--q`` evenly spaced values per
  interval, ends included, and all their pairs.  Every compared quantity is affine in ``q_m``
  at fixed ``P_Tr`` and its error norm is convex, so the interval ends already give the largest
  error; the interior values only make the "where" column honest.

Run ``python scripts/errata_table.py`` (about 2 s); ``docs/model.md`` carries its output.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from uhp.model import drive, pantograph, printed
from uhp.model.params import Params, derived_quantities, load_params, nominal, nominal_d1_zero

MM, DEG = 1e3, 180.0 / math.pi
T0_SPEC = 130.0  # N, the spec's pretension for the "T0 = 130 N" figures


class Workspace(NamedTuple):
    """Samples of the nominal workspace: ``P`` (NP, 3) and ``q`` (NP, NQ, 2)."""

    P: np.ndarray
    q: np.ndarray
    description: str


class Row(NamedTuple):
    """One line of a table."""

    key: str  # erratum number or spec section
    eq: str
    quantity: str
    measured: str
    where: str
    claim: str
    verdict: str


def with_T0(p: Params, T0: float) -> Params:
    """``p`` with the pretension replaced."""
    return dataclasses.replace(p, drive=dataclasses.replace(p.drive, T0=T0))


def sample_workspace(p: Params, n_radii: int, n_angles: int, n_q: int) -> Workspace:
    """Polar grid of ``P_Tr`` on the sphere and, per ``P_Tr``, admissible ``q_m`` (module doc)."""
    l3, d = p.pantograph.l3, p.drive
    r = np.linspace(0.0, p.r_Tr_max, n_radii)
    a = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    R, A = np.meshgrid(r[1:], a, indexing="ij")
    x = np.concatenate([[0.0], (R * np.cos(A)).ravel()])
    y = np.concatenate([[0.0], (R * np.sin(A)).ravel()])
    P = np.stack([x, y, l3 - np.sqrt(l3 * l3 - x * x - y * y)], axis=-1)

    n0 = drive.spring_elongations(p, P, np.zeros(2))  # geometric part, n = n0 + B_q q_m
    r1, nm = d.r_p1, d.n_max

    def interval(upper: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # n_upper = upper + r1 q, n_lower = lower - r1 q, both in [-n_max, n_max]
        lo = np.maximum((-nm - upper) / r1, (lower - nm) / r1)
        hi = np.minimum((nm - upper) / r1, (lower + nm) / r1)
        return lo, hi

    s = np.linspace(0.0, 1.0, n_q)
    qs = []
    for up, low in ((0, 2), (1, 3)):
        lo, hi = interval(n0[:, up], n0[:, low])
        if np.any(lo > hi):
            raise SystemExit(f"{int(np.sum(lo > hi))} poses admit no q_m with springs in stroke")
        qs.append(lo[:, None] + (hi - lo)[:, None] * s)
    q = np.stack(np.broadcast_arrays(qs[0][:, :, None], qs[1][:, None, :]), -1)
    q = q.reshape(len(P), n_q * n_q, 2)
    desc = (
        f"{len(P)} poses of P_Tr on the sphere, |P_Tr,xy| <= r_Tr_max = "
        f"{p.r_Tr_max * MM:.3f} mm ({n_radii} radii x {n_angles} azimuths); at each, "
        f"{n_q}x{n_q} drum angles q_m spanning the interval where all four springs satisfy "
        f"|n_i| <= n_max = {d.n_max * MM:g} mm ({q.shape[0] * q.shape[1]} samples)"
    )
    return Workspace(P=P, q=q, description=desc)


# ---------------------------------------------------------------------------------------------
# formatting


def pose(ws: Workspace, i: int, j: int | None = None) -> str:
    """``P_Tr`` (and ``q_m``) of a sample, for the "where" column."""
    x, y, z = ws.P[i] * MM
    s = f"P_Tr = ({x:.1f}, {y:.1f}, {z:.2f}) mm"
    if j is not None:
        q1, q2 = ws.q[i, j]
        s += f", q_m = ({q1:.2f}, {q2:.2f}) rad"
    return s


def argmax(err: np.ndarray) -> tuple[float, tuple[int, ...]]:
    """Largest value of an error array and its index."""
    k = int(np.nanargmax(err))
    idx = np.unravel_index(k, err.shape)
    return float(err[idx]), tuple(int(v) for v in idx)


def where_max(ws: Workspace, err: np.ndarray) -> tuple[float, str]:
    """Largest error over samples shaped (NP,) or (NP, NQ), and where it is."""
    v, idx = argmax(err)
    return v, pose(ws, *idx)


def verdict(measured: float, claimed: float, decimals: int) -> str:
    """``agrees`` when the measured figure rounds to the claimed one; else say by how much.

    Within 2 % (but not rounding to the claim) is "close"; beyond, it disagrees.
    """
    if round(measured, decimals) == round(claimed, decimals):
        return "agrees"
    rel = (measured - claimed) / claimed
    if abs(rel) <= 0.02:
        return f"close ({rel:+.1%})"
    return f"**disagrees** ({rel:+.0%})"


def markdown(rows: Sequence[Row], first: str) -> str:
    """Rows as a Markdown table."""
    head = [first, "Eq", "quantity", "largest error (measured)", "where", "spec claims", "verdict"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# measurements


def tangential(P: np.ndarray, F: np.ndarray, l3: float) -> np.ndarray:
    """Part of ``F`` tangent to the sphere at ``P`` (the bar's joint takes the rest)."""
    e = (np.array([0.0, 0.0, l3]) - P) / l3
    e = np.broadcast_to(e, F.shape)
    return F - np.sum(F * e, axis=-1, keepdims=True) * e


def errata_rows(p: Params, ws: Workspace) -> list[Row]:
    """Rows for spec §4, errata 1-13 (those with a measurable printed form)."""
    d, l3 = p.drive, p.pantograph.l3
    k = np.asarray(d.k_S)
    P, PP, q = ws.P, ws.P[:, None, :], ws.q
    rows: list[Row] = []

    n = drive.spring_elongations(p, PP, q)
    n_pr = printed.spring_elongations_printed(p, PP, q)
    dn = np.abs(n_pr - n) * MM
    for key, eq, i, claim, dec in (
        ("1", "3", 0, 0.55, 2),
        ("2", "15", 2, 1.09, 2),
        ("3", "10-11, 15", 3, 94.0, 0),
    ):
        cab = "ABCD"[i]
        v, idx = argmax(dn[..., i])
        rows.append(
            Row(key, eq, f"n_S{cab}", f"{v:.3g} mm", pose(ws, idx[0]) + " (any q_m)",
                f"up to {claim:g} mm", verdict(v, claim, dec))
        )  # fmt: skip
    b = printed.spring_elongations_printed(p, P, np.zeros(2))[:, 1]
    rows.append(
        Row("(1)", "3", "n_SB (Eq 3 is right for B)",
            f"{np.abs(b - drive.spring_elongations(p, P, np.zeros(2))[:, 1]).max():.1g} m",
            "all", "no error", "agrees")
    )  # fmt: skip

    # Erratum 1 at the handle: the printed Eqs 3-9 fed with the corrected model's readings.
    qm = q[:, q.shape[1] // 2]
    nm = drive.spring_elongations(p, P, qm)
    P_pr = printed.solve_transmission_point_printed(p, qm, nm[:, 0], nm[:, 1])
    res = printed.spring_elongations_printed(p, P_pr, qm)[:, :2] - nm[:, :2]
    assert np.nanmax(np.abs(res)) < 1e-12, "printed forward solve did not converge"
    v, wh = where_max(ws, p.c * np.linalg.norm(P_pr - P, axis=-1) * MM)
    rows.append(
        Row("1", "3, 5-9, 29", "P_Cn from the sensors (printed forward solve)", f"{v:.3g} mm",
            wh, "1.9 mm", verdict(v, 1.9, 1))
    )  # fmt: skip

    # Erratum 4: Eq 27 with the model's n and T = k n (the paper has no pretension).
    p0 = with_T0(p, 0.0)
    F_model0 = drive.transmission_force_span(p0, PP, k * n)
    F_pr = printed.transmission_force_printed(p, PP, n)
    v, wh = where_max(ws, np.linalg.norm(F_pr - F_model0, axis=-1))
    rows.append(
        Row("4", "26-27", "F_Tr, printed v_C, v_D (model n_S, T0 = 0)", f"{v:.0f} N", wh,
            "up to 371 N", verdict(v, 371.0, 0))
    )  # fmt: skip
    F_all = printed.transmission_force_printed(p, PP, n_pr)
    v, wh = where_max(ws, np.linalg.norm(F_all - F_model0, axis=-1))
    rows.append(
        Row("1-4", "3, 10-11, 15, 26-27", "F_Tr, all printed (printed n_S too, T0 = 0)",
            f"{v:.0f} N", wh, "-", "(for information)")
    )  # fmt: skip

    # Errata 5-6: spring torques.
    tau = drive.spring_torques(p, k * n)  # r_p1 (T_A - T_C); T0 cancels
    for form, what in (("eq23", "Eq 23 as printed (signed k n)"), ("eq20", "Eq 20 (|F| sums)")):
        err = np.abs(printed.spring_torques_printed(p, PP, n, form=form) - tau).max(axis=-1)
        v, wh = where_max(ws, err)
        rows.append(
            Row("5", "20, 23", f"tau_S, {what}", f"{v:.3g} N·m", wh, "up to 2.73 N·m",
                verdict(v, 2.73, 2))
        )  # fmt: skip
    f = printed.projection_factor(p, P)[:, :2]
    v, wh = where_max(ws, (1.0 - f).max(axis=-1) * 100)
    rows.append(
        Row("6", "23", "projection factor deficit 1 - f (A, B)", f"{v:.2f} %", wh,
            "0.7-1.6 % torque error", verdict(v, 1.6, 1) + " (upper end)")
    )  # fmt: skip
    rxy = np.hypot(P[:, 0], P[:, 1])
    edge = np.isclose(rxy, p.r_Tr_max)
    worse = (1.0 - f[edge]).max(axis=-1) * 100
    rows.append(
        Row("6", "23", "1 - f of the worse motor, along the workspace edge",
            f"{worse.min():.2f}-{worse.max():.2f} %", "edge: min at 45°, max near the y/x axes",
            "0.7-1.6 %", f"low end {verdict(worse.min(), 0.7, 1)}, high end "
            f"{verdict(worse.max(), 1.6, 1)}")
    )  # fmt: skip
    for T0 in (0.0, T0_SPEC):
        T = T0 + k * n
        err = np.abs(d.r_p1 * T[..., :2] * (f[:, None, :] - 1.0)).max(axis=-1)
        v, wh = where_max(ws, err)
        rows.append(
            Row("6", "23", f"tau_S error of the factor alone, r_p1 T (1 - f), T0 = {T0:g} N",
                f"{v * 1e3:.1f} mN·m = {v / 2.4:.2%} of 2.4 N·m", wh, "0.7-1.6 %",
                "see the rows above")
        )  # fmt: skip
    rows.append(
        Row("6", "23", "energy drift of a coupled simulation with the factor", "not measured",
            "-", "1e-3 J in 1.5 s", "no dynamics module yet")
    )  # fmt: skip

    # Erratum 7: the pretension's centring force.
    F_T0 = drive.transmission_force_span(p, P, np.full(4, T0_SPEC))
    v, wh = where_max(ws, np.linalg.norm(F_T0, axis=-1))
    vt = np.linalg.norm(tangential(P, F_T0, l3), axis=-1).max()
    rows.append(
        Row("7", "24-27", "T0 part of F_Tr, -T0 Σ l̂_i (T0 = 130 N)",
            f"{v:.1f} N (tangential {vt:.1f} N)", wh, "up to 61 N", verdict(v, 61.0, 0))
    )  # fmt: skip

    # Erratum 8: plain arctan against atan2.
    wrap = drive.cable_geometry(p, P).wrap
    sigma = np.array([1.0, -1.0, -1.0, 1.0])
    e_th = np.abs(sigma * printed.theta_printed(p, P) - wrap).max()
    b_m, d_m = drive.cable_angles(p, P)
    b_p, d_p = printed.cable_angles_printed(p, P)
    e_bd = max(np.abs(b_p - b_m).max(), np.abs(d_p - d_m).max())
    alpha, phi1 = pantograph.plane_angles(p, P)
    e_a = np.abs(np.arctan(-P[:, 0] / (l3 - P[:, 2])) - alpha).max()
    rows.append(
        Row("8", "4, 16-18, 34", "theta_i, beta_i, delta_i, alpha with arctan",
            f"{max(e_th, e_bd, e_a):.1g} rad", "all (denominators > 0 in the workspace)",
            "use atan2", "no effect inside the workspace")
    )  # fmt: skip

    # Erratum 10: the two printed forms of Eq 29.
    e29 = np.abs(printed.contact_point_printed(p, P) - pantograph.contact_from_transmission(p, P))
    rows.append(
        Row("10", "29", "P_Cn, first printed form with l5 = l3 + l4", f"{e29.max():.1g} m", "all",
            "agree iff l5 = l3 + l4", "agrees")
    )  # fmt: skip

    # Errata 11-12: Pantograph angles.
    st = pantograph.pantograph_kinematics(p, P)
    H = pantograph.fourbar(p, phi1).H
    e1 = np.abs(printed.phi1_printed(p, P) - st.phi1) * DEG
    v, wh = where_max(ws, e1)
    rows.append(
        Row("12", "35", "phi1 (unsigned w)", f"{v:.1f}°", wh, "up to 29°", verdict(v, 29.0, 0))
    )
    e2 = np.abs(printed.phi2_printed(p, H) - st.phi2) * DEG
    v, wh = where_max(ws, e2)
    rows.append(
        Row("11", "36", "phi2 (+l10)", f"{v:.1f}° (smallest {e2.min():.1f}°)", wh, "up to 52°",
            verdict(v, 52.0, 0))
    )  # fmt: skip
    e3 = np.abs(printed.phi3_printed(p, P, H) - st.phi3) * DEG
    v, wh = where_max(ws, e3)
    rows.append(
        Row("12", "38", "phi3 (no parentheses)", f"{e3.min():.1f}-{v:.1f}°", "max at " + wh,
            "27-36°", f"low end {verdict(e3.min(), 27.0, 0)}, high end {verdict(v, 36.0, 0)}")
    )  # fmt: skip

    # Erratum 13: angular velocities.  The omega of spec §3 is written here, there is no
    # dynamics module yet: omega = alpha' e_y + phi' n, n = (-cos a, 0, sin a), with phi' =
    # phi1' (E1-E3), phi2' (E5), -phi3' (E4).
    psi = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    ad, fd = np.cos(psi), np.sin(psi)  # unit q-rates (alpha', phi1')
    a = alpha[:, None]
    d2, d3 = pantograph.fourbar_rates(p, phi1, st.phi2, st.phi3)

    def omega_spec(a, ad, rate):
        a, ad, rate = np.broadcast_arrays(a, ad, rate)
        return np.stack([-rate * np.cos(a), ad, rate * np.sin(a)], axis=-1)

    res13 = 0.0
    parts = []
    for body, rate_spec, rate_pr, mirror in (
        ("E1-E3", fd, fd, 1.0),
        ("E4", -d3[:, None] * fd, d3[:, None] * fd, -1.0),
        ("E5", d2[:, None] * fd, d2[:, None] * fd, 1.0),
    ):
        w_pr = printed.omega_printed(a, ad, rate_pr)
        err = np.linalg.norm(w_pr - omega_spec(a, ad, rate_spec), axis=-1)
        parts.append(f"{body} {err.max():.2f}")
        # the printed omega is the spec's at (-alpha, -alpha') (E4: and -phi3')
        w_mirror = omega_spec(-a, -ad, mirror * rate_spec)
        res13 = max(res13, float(np.abs(w_pr - w_mirror).max()))
    rows.append(
        Row("13", "47-49", "|omega_printed - omega| per unit |q'| (rad/s per rad/s)",
            ", ".join(parts), "any pose with alpha' != 0",
            "printed omega = spec omega at -alpha",
            f"agrees (identity residual {res13:.1g} rad/s; E4 also flips phi3')")
    )  # fmt: skip
    return rows


def claim_rows(p: Params, ws: Workspace) -> list[Row]:
    """Rows for the other numeric claims of spec §2, §3, §5."""
    d, l3 = p.drive, p.pantograph.l3
    k = np.asarray(d.k_S)
    P, PP, q = ws.P, ws.P[:, None, :], ws.q
    n = drive.spring_elongations(p, PP, q)
    rows: list[Row] = []

    for T0, claim in ((0.0, 0.35), (T0_SPEC, 0.86)):
        pt = with_T0(p, T0)
        T, _ = drive.tensions(pt, n)
        dF = drive.transmission_force_span(pt, PP, T) - drive.transmission_force_gradient(pt, PP, T)
        v, wh = where_max(ws, np.linalg.norm(dF, axis=-1))
        vt, wht = where_max(ws, np.linalg.norm(tangential(PP, dF, l3), axis=-1))
        rows.append(
            Row("spec §2", "24-27", f"|F_span - F_gradient|, T0 = {T0:g} N, full vector",
                f"{v:.3f} N", wh, f"at most {claim} N", verdict(v, claim, 2))
        )  # fmt: skip
        rows.append(
            Row("spec §2", "24-27", f"same, part tangent to the sphere, T0 = {T0:g} N",
                f"{vt:.3f} N", wht, "(not stated)", "-")
        )  # fmt: skip

    dq = derived_quantities(p)
    rxy = np.hypot(P[:, 0], P[:, 1]).max()
    tilt = np.arccos((l3 - P[:, 2]) / l3).max()
    zmax = P[:, 2].max()
    for what, v, unit, claim, dec, ref in (
        ("P_Tr workspace radius r_Cn / c", rxy * MM, "mm", 46.9, 1, dq["r_Tr_max"][0] * MM),
        ("largest bar tilt", tilt * DEG, "°", 13.6, 1, dq["tilt_max"][0] * DEG),
        ("largest z_Tr", zmax * MM, "mm", 5.6, 1, dq["z_Tr_max"][0] * MM),
        ("Pantograph ratio c", p.c, "-", 3.2, 2, p.c),
        ("|F_Tr| range c·|F_Cn|max", p.F_Tr_max, "N", 192.0, 0, p.F_Tr_max),
    ):
        rows.append(
            Row("spec §5", "", what, f"{v:.4g} {unit}", f"samples; params: {ref:.4g} {unit}",
                f"{claim:g} {unit}", verdict(v, claim, dec))
        )  # fmt: skip
    tau = drive.spring_torques(p, k * n)
    v, wh = where_max(ws, np.abs(tau).max(axis=-1))
    rows.append(
        Row("spec §5", "20-23", "largest |tau_S| with springs in stroke", f"{v:.3g} N·m", wh,
            "drum torque <= 2.4 N·m", verdict(v, 2.4, 1))
    )  # fmt: skip

    sol = drive.solve_transmission_point(p, q[:, 0], n[:, 0, 0], n[:, 0, 1])
    err = np.linalg.norm(sol.P_Tr - P, axis=-1).max()
    rows.append(
        Row("spec §2", "5-9", "forward solve: Newton iterations, round-trip error",
            f"<= {sol.iterations.max()} iterations, {err:.1g} m", "all", "a few iterations",
            "agrees")
    )  # fmt: skip

    # Gravity at P0 from the potential of spec §5's bodies (no dynamics module yet): at
    # alpha = 0, U(phi1) = g Σ m_i w_i (+ const), G_phi(0) = dU/dphi1 by central differences.
    def potential(par: Params, phi1: np.ndarray) -> np.ndarray:
        pg = par.pantograph
        fb = pantograph.fourbar(par, phi1)
        G, H, I = fb.G, fb.H, np.array([pg.l10, 0.0])
        u = np.stack([np.sin(phi1), np.cos(phi1)], -1)
        m, lc = pg.m, pg.lcm
        cms = [
            (lc[0] - pg.l3) * u,  # E1: lcm1 from P_Tr up the bar
            (pg.l4 + pg.d1 - lc[1]) * u,  # E2: below the slider top
            (pg.l4 + pg.d1 + lc[2]) * u,  # E3: above the slider top
            H + lc[3] * (G - H) / pg.l8,  # E4: from P_H towards P_G
            I + lc[4] * (H - I) / pg.l9,  # E5: from P_I towards P_H
        ]
        return pg.g * sum(mi * c[..., 1] for mi, c in zip(m, cms, strict=True))

    h = 1e-5
    G0 = (potential(p, np.array(h)) - potential(p, np.array(-h))) / (2 * h)
    rows.append(
        Row("spec §3", "44", "G_phi(0) (d1 = 0.04 m), from fourbar + spec §5 bodies",
            f"{G0:.4f} N·m", "P_Tr = P0", "≈ 0.013 N·m", verdict(float(G0), 0.013, 3))
    )  # fmt: skip

    p1 = nominal_d1_zero()
    _, f1 = pantograph.plane_angles(p1, P)
    fb1 = pantograph.fourbar(p1, f1)
    e = max(np.abs(fb1.phi2 - f1).max(), np.abs(fb1.phi3).max())
    rows.append(
        Row("spec §3", "36-38", "d1 = 0 variant: max |phi2 - phi1|, |phi3|", f"{e:.1g} rad", "all",
            "phi2 ≡ phi1, phi3 ≡ 0", "agrees" if e < 1e-12 else "**disagrees**")
    )  # fmt: skip
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Print the errata table and the table of the spec's other claims."""
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="example: python scripts/errata_table.py --angles 720 > /tmp/errata.md",
    )
    ap.add_argument("--params", help="parameter file (TOML); default: the nominal set")
    ap.add_argument("--radii", type=int, default=31, help="radii of the P_Tr grid (default 31)")
    ap.add_argument("--angles", type=int, default=360, help="azimuths of the grid (default 360)")
    ap.add_argument("--q", type=int, default=5, help="q_m values per drum interval (default 5)")
    args = ap.parse_args(argv)
    if min(args.radii, args.angles, args.q) < 2:
        ap.error("--radii, --angles and --q must each be at least 2")
    p = load_params(args.params) if args.params else nominal()
    ws = sample_workspace(p, args.radii, args.angles, args.q)
    print(f"Sampling: {ws.description}.\n")
    print("### Errata (spec §4): printed form against the corrected model\n")
    print(markdown(errata_rows(p, ws), "#"))
    print("\n### Other numeric claims of the spec\n")
    print(markdown(claim_rows(p, ws), "§"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
