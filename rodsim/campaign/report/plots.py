"""Every matplotlib call of the report: one drawing function per kind of figure.

Theory is drawn as lines, the simulation as markers. Each function takes the
rows a section chose (:mod:`rodsim.campaign.analysis` rows, SI units) and
returns the figure; a :class:`.section.Figure` names one of them, and
:mod:`.render` draws it into a PNG. matplotlib (Agg) is imported on first use.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis import _ERR_COL, FLOOR_OF, QUANTITY_LABEL as QLABEL, column as _arr, drive_sign
from ...status import STEADY

__all__: list[str] = []  # the drawing functions are named by their specs (:func:`.render.draw_png`)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------- angle sweep
def angle_speed(pre, th, sim, Pset):
    """U0, U and delta U [um/s] against the helix angle: theory lines ``th``, steady simulations ``sim``."""
    plt = _plt()
    a_th = _arr(th, "alpha_deg")
    a_s = _arr(sim, "alpha_deg")
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), layout="constrained")
    ax[0].plot(a_th, _arr(th, "th_U0") * 1e6, "-", color="k", label="rigid U0 (theory)")
    ax[0].plot(a_s, _arr(sim, "U0") * 1e6, "o", mfc="none", color="C0", label="U0 (simulation, discrete helix)")
    ax[0].set_ylabel("U0 [um/s]")
    ax[1].plot(a_th, (_arr(th, "th_U0") + _arr(th, "th_delta_U_first_order")) * 1e6, "-", color="C1",
               label="U0 + dU exact first order")
    ax[1].plot(a_th, (_arr(th, "th_U0") + _arr(th, "th_delta_U_closed_form")) * 1e6, "--", color="C2",
               label="U0 + dU closed form (printed)")
    ax[1].plot(a_s, _arr(sim, "U") * 1e6, "s", mfc="none", color="C3", label="U (simulation)")
    ax[1].set_ylabel("U [um/s]")
    ax[2].plot(a_th, _arr(th, "th_delta_U_first_order") * 1e6, "-", color="C1", label="exact first order")
    ax[2].plot(a_th, _arr(th, "th_delta_U_closed_form") * 1e6, "--", color="C2", label="closed form (printed)")
    ax[2].plot(a_s, _arr(sim, "delta_U") * 1e6, "s", mfc="none", color="C3", label="simulation")
    ax[2].axhline(0, color="0.7", lw=0.8)
    ax[2].set_ylabel("delta U [um/s]")
    for a in ax:
        a.set_xlabel("helix angle alpha [deg]")
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"{pre}: P = {', '.join(Pset)}")
    return fig


def angle_errors(pre, th, sim):
    """Relative differences (closed form, simulation, delta z(L)) against the helix angle, log scale; the
    simulation's discretisation floors (``floor_*`` columns) as dashed lines with bands."""
    plt = _plt()
    a_th = _arr(th, "alpha_deg")
    a_s = _arr(sim, "alpha_deg")
    fig, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
    ax.semilogy(a_th, _arr(th, "err_delta_U_closed_vs_first_order"), "-", color="C2",
                label="closed form vs exact first order (theory)")
    ax.semilogy(a_s, _arr(sim, "err_delta_U"), "s", mfc="none", color="C3", label="simulation vs exact first order")
    ax.semilogy(a_s, _arr(sim, "err_delta_U_closed"), "^", mfc="none", color="C4", label="simulation vs closed form")
    ax.semilogy(a_s, _arr(sim, "err_delta_z_L"), "o", mfc="none", color="C0",
                label="delta z(L): simulation vs first order")
    _floor(ax, a_s, sim, "err_delta_U", "C3", label="discretisation floor of delta U")
    _floor(ax, a_s, sim, "err_delta_z_L", "C0", label="discretisation floor of delta z(L)")
    ax.set_xlabel("helix angle alpha [deg]")
    ax.set_ylabel("relative difference")
    ax.axhline(0.01, color="0.6", ls=":", lw=0.8)
    ax.axhline(0.1, color="0.6", ls=":", lw=0.8)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"{pre}: relative differences (diverge where delta U changes sign)")
    return fig


def _floor(ax, x, rows, col, color, label=None, band=True):
    """The discretisation floor of the error column ``col`` (its ``floor_*`` column) as a band down from a
    dashed line; nothing when the rows carry no estimate."""
    fc = FLOOR_OF.get(col)
    if fc is None or not rows:
        return
    f = _arr(rows, fc)
    m = np.isfinite(f) & (f > 0) & np.isfinite(x)
    if not m.any():
        return
    ax.plot(x[m], f[m], "--", color=color, lw=0.7, label=label)
    if band:
        ax.fill_between(x[m], f[m] * 1e-3, f[m], color=color, alpha=0.05, lw=0)


# ------------------------------------------------------------ stiffness sweep
def stiffness_errors(pre, rs, st, alphas, limits=None):
    """Relative error of each quantity against P (log-log), one curve per angle, slope-1/2 references.

    The discretisation floor of each case (its ``floor_*`` column) is drawn as a dashed line with a band
    below it; ``limits`` (``{alpha: [limit entries]}`` of :mod:`rodsim.campaign.regime`) adds the located
    limits as ticks, and cases added to locate them (``case_role`` ``refinement``) are open markers.
    """
    plt = _plt()
    fig, axs = plt.subplots(1, 4, figsize=(19, 4.4), layout="constrained")
    for qi, (q, col) in enumerate(_ERR_COL.items()):
        ax = axs[qi]
        for ci, al in enumerate(alphas):
            sub = sorted([r for r in st if float(r["alpha_deg"]) == al], key=lambda r: r["P"])
            if not sub:
                continue
            grid = [r for r in sub if r.get("case_role") != "refinement"]
            ax.loglog(_arr(grid, "P"), _arr(grid, col), "o-", ms=4, lw=0.8, color=f"C{ci}",
                      label=f"alpha = {al:g} deg")
            ref = [r for r in sub if r.get("case_role") == "refinement"]
            if ref:
                ax.loglog(_arr(ref, "P"), _arr(ref, col), "o", ms=4, mfc="none", color=f"C{ci}")
            _floor(ax, _arr(sub, "P"), sub, col, f"C{ci}", label="floor" if ci == 0 else None)
            for ent in (limits or {}).get(al, []):
                if ent.get("quantity") == q and ent.get("kind") == "located":
                    ax.plot([ent["P"]], [ent["threshold"]], "|", ms=14, mew=1.5, color=f"C{ci}")
        Pg = np.array([r["P"] for r in rs]) if rs else np.array([1e-6, 1])
        if len(Pg):
            p0, p1 = np.nanmin(Pg), np.nanmax(Pg)
            ref = np.array([p0, p1])
            e_ref = [r[col] for r in st if math.isfinite(r[col])]
            anchor = np.nanmedian(e_ref) if e_ref else 0.1
            pm = math.sqrt(p0 * p1)
            ax.loglog(ref, anchor * ref / pm, "k:", lw=0.8, label="slope 1")
            ax.loglog(ref, anchor * (ref / pm) ** 2, "k--", lw=0.8, label="slope 2")
        ax.axhline(0.01, color="0.6", lw=0.6)
        ax.axhline(0.1, color="0.6", lw=0.6)
        ax.set_xlabel("P = M L / EI")
        ax.set_ylabel("relative error vs exact first order")
        ax.set_title(QLABEL[q])
        ax.grid(alpha=0.3, which="both")
        lo = [r[col] for r in st if math.isfinite(r[col]) and r[col] > 0]
        lo += [r[FLOOR_OF[col]] for r in st if math.isfinite(r.get(FLOOR_OF[col], math.nan)) and r[FLOOR_OF[col]] > 0]
        if lo:
            ax.set_ylim(max(min(lo) / 3, 1e-10), max(lo) * 3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{pre}: simulation vs exact first order (markers: steady cases; dashed: discretisation floor)")
    return fig


def stiffness_values(pre, rs, alphas):
    """delta U / P [m/s] and delta z(L) / P [m] against P: first order (lines) and simulation (markers)."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for ci, al in enumerate(alphas):
        sub = sorted([r for r in rs if float(r["alpha_deg"]) == al], key=lambda r: r["P"])
        ss = [r for r in sub if r["status"] == STEADY]
        for ax, simc, thc in ((axs[0], "delta_U", "th_delta_U_first_order"),
                              (axs[1], "delta_z_L", "th_delta_z_L_first_order")):
            ax.semilogx(_arr(sub, "P"), _arr(sub, thc) / _arr(sub, "P"), "-", color=f"C{ci}", lw=1,
                        label=f"first order, alpha = {al:g}")
            ax.semilogx(_arr(ss, "P"), _arr(ss, simc) / _arr(ss, "P"), "o", mfc="none", color=f"C{ci}", ms=5)
    axs[0].set_ylabel("delta U / P [m/s]")
    axs[1].set_ylabel("delta z(L) / P [m]")
    for ax in axs:
        ax.set_xlabel("P")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        ax.axhline(0, color="0.6", lw=0.6)
    fig.suptitle(f"{pre}: first order (lines, constant in P) and simulation (markers), both divided by P")
    return fig


def regime_map(st, sim_all):
    """log10 relative error of delta U over (alpha, P) per preset, and against chi for all presets (with
    each curve's discretisation floor, dashed)."""
    plt = _plt()
    pres = sorted({r["preset"] or r["group"] for r in st})
    fig, axs = plt.subplots(1, len(pres) + 1, figsize=(6 * (len(pres) + 1), 4.6), layout="constrained")
    axs = np.atleast_1d(axs)
    allerr = _arr(st, "err_delta_U")
    good = allerr[np.isfinite(allerr) & (allerr > 0)]
    vmin, vmax = (np.log10(good.min()), np.log10(good.max())) if len(good) else (-4, 1)
    for ax, pre in zip(axs, pres):
        sub = [r for r in st if (r["preset"] or r["group"]) == pre]
        e = _arr(sub, "err_delta_U")
        sc = ax.scatter(_arr(sub, "alpha_deg"), _arr(sub, "P"), c=np.log10(np.clip(e, 1e-12, None)), s=60,
                        cmap="viridis", vmin=vmin, vmax=vmax, edgecolors="k", linewidths=0.3)
        bad = [r for r in sim_all if (r["preset"] or r["group"]) == pre and r["status"] != STEADY]
        if bad:
            ax.scatter(_arr(bad, "alpha_deg"), _arr(bad, "P"), marker="x", color="r", s=40, label="not steady")
            ax.legend(fontsize=7, loc="lower right")
        ax.set_yscale("log")
        ax.set_xlabel("alpha [deg]")
        ax.set_ylabel("P")
        ax.set_title(f"{pre}: log10 rel. error of delta U")
        fig.colorbar(sc, ax=ax)
    ax = axs[-1]
    for ci, pre in enumerate(pres):
        for mi, al in enumerate(sorted({float(r["alpha_deg"]) for r in st})):
            sub = sorted([r for r in st if (r["preset"] or r["group"]) == pre and float(r["alpha_deg"]) == al],
                         key=lambda r: r["chi"])
            if sub:
                ax.loglog(_arr(sub, "chi"), _arr(sub, "err_delta_U"), "os^vD"[mi % 5] + "-", ms=4, lw=0.6,
                          color=f"C{ci}", mfc="none", label=f"{pre}, {al:g} deg")
                _floor(ax, _arr(sub, "chi"), sub, "err_delta_U", f"C{ci}", band=False,
                       label="discretisation floor" if ci == 0 and mi == 0 else None)
    ax.axhline(0.01, color="0.6", lw=0.6)
    ax.axhline(0.1, color="0.6", lw=0.6)
    ax.set_xlabel("whirling number chi = zeta_perp omega0 L^4 / EI")
    ax.set_ylabel("rel. error of delta U")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("delta U error vs chi")
    return fig


# ---------------------------------------------------------------- convergence
def convergence(st):
    """Relative errors of delta U, delta z(L), delta r(s) against the node count, slope -2 reference, and the
    runs' own discretisation error estimates (dashed) where they extrapolated."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.4), layout="constrained")
    keys = sorted({(r["group"], float(r["P"]), float(r["rtol"])) for r in st})
    for ci, (g, P, rt) in enumerate(keys):
        sub = sorted([r for r in st if (r["group"], float(r["P"]), float(r["rtol"])) == (g, P, rt)],
                     key=lambda r: r["nodes"])
        for mi, (col, lab) in enumerate((("err_delta_U", "dU"), ("err_delta_z_L", "dz(L)"), ("err_shape", "dr(s)"))):
            ax.loglog(_arr(sub, "nodes"), _arr(sub, col), "osv"[mi] + "-", color=f"C{ci}", mfc="none", ms=5, lw=0.8,
                      label=f"{g} P={P:.2g} rtol={rt:g}: {lab}")
            _floor(ax, _arr(sub, "nodes"), sub, col, f"C{ci}", band=False,
                   label="discretisation floor (error estimate)" if ci == 0 and mi == 0 else None)
    n = np.array([min(r["nodes"] for r in st), max(r["nodes"] for r in st)], float)
    e0 = np.nanmedian(_arr(st, "err_delta_z_L"))
    ax.loglog(n, e0 * (n / n.mean()) ** -2, "k--", lw=0.8, label="slope -2")
    ax.set_xlabel("nodes")
    ax.set_ylabel("relative error vs exact first order")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    return fig


# ---------------------------------------------------------------- slenderness
def slenderness(th, sim, integer, frac, cols):
    """Closed forms vs exact first order against R0/L (log-log), and delta U / P [m/s] against the turns; the
    simulation's discretisation floors dashed."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.6), layout="constrained")
    for col, lab, colr in cols:
        ax[0].loglog(_arr(integer, "R0_over_L"), np.clip(_arr(integer, col), 1e-16, None), "-", color=colr,
                     label=f"{lab} (integer n)")
        if frac:
            ax[0].loglog(_arr(frac, "R0_over_L"), np.clip(_arr(frac, col), 1e-16, None), ".", color=colr, ms=4,
                         label=f"{lab} (fractional n)")
    xs = _arr(sim, "R0_over_L")
    ax[0].loglog(xs, _arr(sim, "err_delta_U"), "s", mfc="none", color="C3", ms=7, label="delta U: simulation vs first order")
    ax[0].loglog(xs, _arr(sim, "err_delta_z_L"), "o", mfc="none", color="C4", ms=7,
                 label="delta z(L): simulation vs first order")
    o = np.argsort(xs)
    _floor(ax[0], xs[o], [sim[i] for i in o], "err_delta_U", "C3", label="discretisation floor of delta U")
    _floor(ax[0], xs[o], [sim[i] for i in o], "err_delta_z_L", "C4", label="discretisation floor of delta z(L)")
    x = _arr(th, "R0_over_L")
    if len(x):
        ref = np.array([np.nanmin(x), np.nanmax(x)])
        ax[0].loglog(ref, 0.1 * ref / ref[1], "k:", lw=0.8, label="slope 1 (R0/L)")
    ax[0].set_xlabel("R0 / L")
    ax[0].set_ylabel("relative difference to the exact first order")
    ax[0].grid(alpha=0.3, which="both")
    ax[0].legend(fontsize=6)
    for sub, mk in ((integer, "-"), (frac, ".")):
        if not sub:
            continue
        n = _arr(sub, "turns")
        ax[1].plot(n, _arr(sub, "th_delta_U_first_order") / _arr(sub, "P"), mk, color="C1",
                   label="first order" + (" (fractional n)" if mk == "." else ""))
        ax[1].plot(n, _arr(sub, "th_delta_U_closed_form") / _arr(sub, "P"), "--" if mk == "-" else "x", color="C2",
                   ms=3, label="printed closed form" + (" (fractional n)" if mk == "." else ""))
    ax[1].plot(_arr(sim, "turns"), _arr(sim, "delta_U") / _arr(sim, "P"), "s", mfc="none", color="C3", ms=7,
               label="simulation")
    ax[1].set_xlabel("turns n")
    ax[1].set_ylabel("delta U / P [m/s]")
    ax[1].set_xscale("log", base=2)
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=7)
    return fig


# ------------------------------------------------------- handedness, actuation
def actuation_dz(st):
    """|delta z(L)| [m] against P per actuation mode (h = +1, positive drive): first order, closed form, simulation."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.4), layout="constrained")
    modes = sorted({(r["mode"], r["translation"] if r["mode"] == "rotation" else "") for r in st})
    for ci, (m, tr) in enumerate(modes):
        sub = sorted([r for r in st if r["mode"] == m and (r["translation"] if m == "rotation" else "") == tr
                      and int(r["handedness"]) == 1 and drive_sign(r) == 1], key=lambda r: r["P"])
        if not sub:
            continue
        lab = m + (f" ({tr})" if tr else "")
        P = _arr(sub, "P")
        ax.loglog(P, np.abs(_arr(sub, "th_delta_z_L_first_order")), "-", color=f"C{ci}", label=f"{lab}: first order")
        ax.loglog(P, np.abs(_arr(sub, "th_delta_z_L_closed_form")), ":", color=f"C{ci}", label=f"{lab}: closed form")
        ax.loglog(P, np.abs(_arr(sub, "delta_z_L")), "o", mfc="none", color=f"C{ci}", label=f"{lab}: simulation")
    ax.set_xlabel("P")
    ax.set_ylabel("|delta z(L)| [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    ax.set_title("extension/compression of the filament (h = +1, positive drive)")
    return fig


# ------------------------------------------------------------------- regime map
_QCOLOR = {"delta_U": "C3", "delta_z_L": "C0", "end_transverse": "C2", "shape": "C1"}


def regime_contours(tab, thresholds, attractors=()):
    """The located limits in the (alpha, P) plane, one panel per preset, with labelled lines of constant chi.

    ``tab``: :func:`rodsim.campaign.report.regime.branch_table` entries. Per quantity the limit of each
    threshold is a line across the angles (solid: the smallest threshold, dashed: the next, dotted:
    further ones); ``>`` limits (within the threshold up to the last steady case) are drawn as upward
    triangles at that P. Sign changes of delta U: black x; past the loss of stability: hatched; the
    preset's own stiffness: a star (the case whose ``role`` is ``own``). ``attractors``: the cases past the
    loss of stability (``label``, ``alpha_deg``, ``P``, ``attractor``, ``ratio`` = delta U_mean / first
    order): a filled circle labelled with the ratio for a periodic orbit, an open one otherwise.
    """
    plt = _plt()
    labels = sorted({e["label"] for e in tab})
    fig, axs = plt.subplots(1, len(labels), figsize=(7.2 * len(labels), 5.6), layout="constrained", squeeze=False)
    styles = ["-", "--", ":", "-."]
    for ax, lab in zip(axs[0], labels):
        ents = sorted([e for e in tab if e["label"] == lab], key=lambda e: e["alpha_deg"])
        al = np.array([e["alpha_deg"] for e in ents], float)
        Pmin = min((e["located"].get("P_min") or np.inf) for e in ents)
        Pmax = max(max((c.get("P") or 0.0) for c in e["cases"]) if e["cases"] else 0.0 for e in ents)
        if not np.isfinite(Pmin) or Pmax <= 0:
            continue
        for q, color in _QCOLOR.items():
            for ti, thr in enumerate(thresholds):
                P, Pb = [], []
                for e in ents:
                    ent = next((x for x in e["located"].get("limits", []) if x["quantity"] == q
                                and x["threshold"] == thr), None)
                    P.append(ent["P"] if ent and ent.get("kind") == "located" else np.nan)
                    Pb.append(ent["P"] if ent and ent.get("kind") == "beyond" else np.nan)
                P, Pb = np.array(P, float), np.array(Pb, float)
                ax.semilogy(al, P, styles[ti % 4], marker="o", ms=3.5, color=color, lw=1.4,
                            label=f"{QLABEL[q]}: {100 * thr:g}%")
                if np.isfinite(Pb).any():
                    ax.semilogy(al, Pb, "^", ms=6, mfc="none", color=color)
        for e in ents:
            for sc in e["located"].get("sign_changes") or []:
                ax.semilogy([e["alpha_deg"]], [sc["P"]], "x", color="k", ms=7, mew=1.5)
            stb = e["located"].get("stability") or {}
            if stb.get("first_not_steady_P") is not None:
                lo = stb.get("P_zero_growth") or stb["first_not_steady_P"]
                half = 0.5 * float(np.min(np.diff(al))) if len(al) > 1 else 3.0
                ax.fill_between([e["alpha_deg"] - half, e["alpha_deg"] + half], lo, Pmax * 1.5, facecolor="none",
                                hatch="///", edgecolor="0.5", lw=0)
            own = [c for c in e["cases"] if c.get("role") == "own"]
            for c in own:
                ax.semilogy([e["alpha_deg"]], [c["P"]], "*", color="k", ms=10)
        for a in [a for a in attractors if a["label"] == lab]:
            per = a["attractor"] == "periodic"
            ax.semilogy([a["alpha_deg"]], [a["P"]], "o", ms=7, color="C4", mfc="C4" if per else "none")
            if per and np.isfinite(a["ratio"]):
                ax.annotate(f"{a['ratio']:.3g}", (a["alpha_deg"], a["P"]), textcoords="offset points", xytext=(6, -3),
                            fontsize=7, color="C4")
        # chi = P * (chi/P)(alpha): labelled iso-lines, chi/P interpolated in log over the angles
        cpp = np.array([e["located"].get("chi_per_P") or np.nan for e in ents], float)
        m = np.isfinite(cpp) & (cpp > 0)
        if m.sum() >= 2:
            A = np.linspace(al[m].min(), al[m].max(), 60)
            Pg = np.logspace(np.log10(Pmin) - 0.3, np.log10(Pmax) + 0.2, 120)
            lc = np.interp(A, al[m], np.log10(cpp[m]))
            AA, PP = np.meshgrid(A, Pg)
            chi = PP * 10.0 ** lc[None, :]
            lv = 10.0 ** np.arange(np.floor(np.log10(chi.min())), np.ceil(np.log10(chi.max())) + 1)
            cs = ax.contour(AA, PP, chi, levels=lv, colors="0.6", linewidths=0.6)
            ax.clabel(cs, fmt=lambda v: f"chi={v:g}", fontsize=7)
        ax.set_yscale("log")
        ax.set_ylim(Pmin / 2, Pmax * 1.5)
        ax.set_xlim(al.min() - 4, al.max() + 4)
        ax.set_xlabel("helix angle alpha [deg]")
        ax.set_ylabel("P = M L / EI")
        ax.set_title(f"{lab}: where the relative error reaches {', '.join(f'{100 * t:g}%' for t in thresholds)}")
        ax.grid(alpha=0.3, which="both")
    h, lab_ = axs[0][0].get_legend_handles_labels()
    if h:
        fig.legend(h, lab_, loc="outside lower center", ncol=4, fontsize=8)
    return fig


def _over_U0(u, r):
    """``u / U0`` of a row; NaN for a held swimmer (``U0 = 0``: no speed to compare)."""
    return u / r["U0"] if r["U0"] else math.nan


def instability_speed(rows, group):
    """Past the loss of stability, one group: U_mean / U0 and the amplitude / L against P / P_c per helix angle
    (steady cases: U / U0 and amplitude 0; the unstable steady states' U / U0 dashed; open markers: unsettled,
    the last cycle's provisional values)."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for alpha in sorted({r["alpha_deg"] for r in rows}):
        rs = sorted((r for r in rows if r["alpha_deg"] == alpha and r["P_over_Pc"] == r["P_over_Pc"]),
                    key=lambda r: r["P"])
        if not rs:
            continue
        # the line joins the steady and periodic cases; an unsettled one (its last cycle, provisional) is an open
        # marker off the line
        ok = [r for r in rs if r["attractor"] != "unsettled"]
        x = [r["P_over_Pc"] for r in ok]
        line, = ax[0].plot(x, [_over_U0(r["U_mean"] if r["attractor"] == "periodic" else r["U"], r) for r in ok],
                           "o-", ms=4, label=f"{alpha:g} deg")
        ax[0].plot([r["P_over_Pc"] for r in rs], [_over_U0(r["U"], r) for r in rs], "--", color=line.get_color(), lw=0.8)
        ax[1].plot(x, [(r["amplitude"] / r["L"]) if r["attractor"] == "periodic" else 0.0 for r in ok], "o-", ms=4,
                   color=line.get_color(), label=f"{alpha:g} deg")
        un = [r for r in rs if r["attractor"] == "unsettled" and r["amplitude"] == r["amplitude"]]
        if un:
            xu = [r["P_over_Pc"] for r in un]
            ax[0].plot(xu, [_over_U0(r["U_mean"], r) for r in un], "o", mfc="none", color=line.get_color(), ms=6)
            ax[1].plot(xu, [r["amplitude"] / r["L"] for r in un], "o", mfc="none", color=line.get_color(), ms=6)
    for a in ax:
        a.axvline(1.0, color="darkorange", ls=":", lw=1.0)
        a.set_xscale("log")
        a.set_xlabel("P / P_c")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    ax[0].set_ylabel("U_mean / U0 (dashed: the steady U / U0; open: unsettled)")
    ax[1].set_ylabel("amplitude of the free end / L")
    fig.suptitle(f"{group}: what replaces the steady state past the loss of stability (P_c, dotted)")
    return fig


def instability_force(rows, group):
    """The held rotating helix: the holding force against the rotation rate. The line joins the steady states'
    forces (filled circles: stable; crosses: linearly unstable, past the loss of stability); squares: a periodic
    orbit's time-averaged force; open circles: an unsettled search's last cycle (provisional)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")

    def steady_force(r):
        """|the steady state's force| (``force_applied``: stable or not; NaN where there is none)."""
        return abs(r["force_steady"])

    rs = sorted((r for r in rows if r["force"] == r["force"] or r["force_steady"] == r["force_steady"]),
                key=lambda r: r["rotation_rate"] * r["P"])
    if rs:
        # at fixed rotation rate and varied stiffness, mu omega L^4/EI = P: the rotation rate at the base
        # stiffness is proportional to P
        def w(r):
            return r["rotation_rate"] * r["P"] / rs[0]["P"]

        st = [r for r in rs if steady_force(r) == steady_force(r)]
        ax.plot([w(r) for r in st], [steady_force(r) for r in st], "-", color="k", lw=0.8)
        stable = [r for r in st if r["status"] == "steady"]
        unstable = [r for r in st if r["status"] != "steady"]
        if stable:
            ax.plot([w(r) for r in stable], [steady_force(r) for r in stable], "o", label="stable steady state")
        if unstable:
            ax.plot([w(r) for r in unstable], [steady_force(r) for r in unstable], "x", color="k",
                    label="unstable steady state")
        for label, kind, marker, kw in (("periodic orbit (time-averaged force)", "periodic", "s", {}),
                                        ("unsettled (last cycle's mean, provisional)", "unsettled", "o",
                                         {"mfc": "none", "ms": 7})):
            sel = [r for r in rs if r["attractor"] == kind and r["force"] == r["force"]]
            if sel:
                ax.plot([w(r) for r in sel], [abs(r["force"]) for r in sel], marker, label=label, **kw)
        Pc = rs[0]["P_c"]
        if Pc == Pc:
            ax.axvline(rs[0]["rotation_rate"] * Pc / rs[0]["P"], color="darkorange", ls=":", label="loss of stability")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    ax.set_xlabel("rotation rate at the group's stiffness [1/s] (proportional to P = mu omega L^4/EI)")
    ax.set_ylabel("|axial force| that holds the helix [N]")
    ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{group}: the clamped rotating helix through the buckling", fontsize=9)
    return fig
