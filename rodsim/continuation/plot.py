"""The torque sweep's figure: U, omega, delta U / U0, delta z(L), end deflection and growth rate vs the drive."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_bytes
from ..status import LOST, SELF_CONTACT, UNSETTLED

__all__ = ["write_png", "figure"]


def _write_figure_png(draw, sweep, path) -> Path:
    """Write ``draw(sweep, Figure)`` as a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    buf = io.BytesIO()
    draw(sweep, Figure).savefig(buf, format="png", dpi=110)
    return atomic_write_bytes(Path(path), buf.getvalue())


def write_png(sweep, path) -> Path:
    """Write :func:`figure` of ``sweep`` as a PNG, atomically."""
    return _write_figure_png(figure, sweep, path)


def figure(sw, Figure):
    """The sweep's 2 x 3 panel figure on a matplotlib ``Figure`` class (no pyplot state)."""
    pts = sorted(sw.points, key=lambda p: p.P)
    ok = [p for p in pts if p.steady]
    rot = sw.mode == "rotation"
    xname = "rotation rate omega [1/s]" if rot else "torque M [N m]"
    fig = Figure(figsize=(13, 8.0), layout="constrained")
    axs = fig.subplots(2, 3)
    x = np.array([abs(p.drive) for p in ok])
    base = sw.swimmer
    # P and chi are proportional to the drive: secondary axes
    kP = base.P / abs(base.rotation_rate if rot else base.torque)
    kchi = (ok[0].chi / abs(ok[0].drive)) if ok else None

    def curve(ax, sim, fo, label, unit):
        sim = np.array(sim, float)
        ax.plot(x, sim, "o-", ms=3.5, label="simulation (steady)")
        if fo is not None:
            fo = np.array(fo, float)
            if np.any(np.isfinite(fo)):
                ax.plot(x, fo, "--", label="first order (theory)")
        uns = np.array([p.stable is False for p in ok], bool)
        if uns.any():
            ax.plot(x[uns], sim[uns], "x", color="crimson", ms=7, label="unstable steady state")
        ax.set_title(label)
        ax.set_ylabel(unit)
        vals = np.concatenate([sim, fo if fo is not None else []])
        vals = vals[np.isfinite(vals)]
        if vals.size and np.all(vals > 0):
            ax.set_yscale("log")
        elif vals.size:
            ax.set_yscale("symlog", linthresh=max(np.max(np.abs(vals)) * 1e-4, 1e-300))

    if ok:
        curve(axs[0, 0], [p.U for p in ok], [p.U_first_order for p in ok], "U (first order: U0 + delta U)", "m/s")
        axs[0, 0].plot(x, [p.U0 for p in ok], ":", color="grey", label="U0 (rigid)")
        curve(axs[0, 1], [p.omega for p in ok], [p.omega0 + (p.theory.get("delta_omega_first_order") or 0.0) for p in ok],
              "omega" + (" (prescribed)" if rot else ""), "1/s")
        curve(axs[0, 2], [p.delta_U / p.U0 if p.U0 else math.nan for p in ok],
              [(p.theory.get("delta_U_first_order") or math.nan) / p.U0 if p.U0 else math.nan for p in ok],
              "delta U / U0", "-")
        curve(axs[1, 0], [p.delta_z_L for p in ok], [p.theory.get("delta_z_L_first_order") for p in ok],
              "delta z(L) (extension)", "m")
        curve(axs[1, 1], [p.end_deflection for p in ok], [p.end_deflection_first_order for p in ok],
              "end deflection |delta x_perp(L)|", "m")
        g = [p for p in ok if p.growth_rate is not None]
        ax = axs[1, 2]
        if g:
            ax.plot([abs(p.drive) for p in g], [p.growth_rate for p in g], "o-", ms=3.5, label="max Re lambda")
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_yscale("symlog", linthresh=10.0)
        ax.set_title("growth rate of the least stable mode")
        ax.set_ylabel("1/s")
    top = sw.P_steady_max
    lost = [p for p in pts if p.status == LOST and (top is None or p.P > top)]
    for ax in axs.ravel():
        ax.set_xscale("log")
        ax.set_xlabel(xname)
        for p in lost[:1]:
            ax.axvline(abs(p.drive), color="crimson", ls="--", lw=1.0, label="no steady state found")
        if sw.P_hopf is not None and kP > 0:
            ax.axvline(sw.P_hopf / kP, color="darkorange", ls=":", lw=1.0, label="loss of stability (Hopf)")
        if kP > 0:
            sec = ax.secondary_xaxis("top", functions=(lambda m, k=kP: m * k, lambda P, k=kP: P / k))
            sec.set_xlabel("P = M L/EI" + (f",  chi = {kchi / kP:.3g} P" if kchi else ""), fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    fig.suptitle(
        f"rodsim sweep-torque: {base.mode}, alpha = {base.alpha_deg:g} deg, N = {sw.numerics.nodes_for(sw.swimmer)}: "
        f"{sw.status} - {sw.message[:160]}",
        fontsize=9,
    )
    return fig


def write_bifurcation_png(sweep, path) -> Path:
    """Write :func:`bifurcation_figure` of ``sweep`` as a PNG, atomically."""
    return _write_figure_png(bifurcation_figure, sweep, path)


def bifurcation_figure(sw, Figure):
    """Amplitude and mean speed against P: the stable and unstable steady branches and the periodic branch.

    The steady states have no amplitude (0); the periodic orbit's is the largest distance of the free end
    from the unstable steady position over a cycle (``amplitude``, m). Its mean speed is ``U_mean``; the
    steady branch's is ``U``. Points of the periodic branch followed back down below the loss of stability
    (``branch = "down"``) are open squares.
    """
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax_a, ax_u = fig.subplots(1, 2)
    ok = sorted((p for p in sw.points if p.steady and p.branch == "up"), key=lambda p: p.P)
    for stable, style, label in ((True, "-", "steady, stable"), (False, "--", "steady, unstable")):
        sel = [p for p in ok if (p.stable is True) == stable]
        if sel:
            P = [p.P for p in sel]
            ax_a.plot(P, [0.0] * len(sel), style, color="k", lw=1.5, label=label)
            ax_u.plot(P, [p.U for p in sel], style, color="k", lw=1.5, marker=".", label=label)
    for branch, marker, face, label in (("up", "o", "C0", "periodic orbit"),
                                        ("down", "s", "none", "periodic orbit, followed down")):
        per = [p for p in sw.periodic_points if p.branch == branch]
        if per:
            P = [p.P for p in per]
            ax_a.plot(P, [p.attractor["amplitude"] for p in per], marker, color="C0", mfc=face, ls="-" if
                      branch == "up" else ":", label=label)
            ax_u.plot(P, [p.attractor["U_mean"] for p in per], marker, color="C0", mfc=face, ls="-" if
                      branch == "up" else ":", label=label + " (time average)")
    other = [p for p in sw.points if (p.attractor or {}).get("attractor") in (UNSETTLED, SELF_CONTACT)]
    for p in other:
        ax_a.axvline(p.P, color="crimson", lw=0.8, ls=":")
    if sw.P_hopf is not None:
        for ax in (ax_a, ax_u):
            ax.axvline(sw.P_hopf, color="darkorange", ls=":", lw=1.0, label=f"loss of stability, P = {sw.P_hopf:.4g}")
    ax_a.set_ylabel("amplitude (free end) [m]")
    ax_u.set_ylabel("U, U_mean [m/s]")
    for ax in (ax_a, ax_u):
        ax.set_xlabel("P = M L/EI")
        ax.grid(True, alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    kind = sw.bifurcation or "not followed back"
    base = sw.swimmer
    fig.suptitle(f"bifurcation diagram: {base.mode}, {getattr(base, 'motion', 'axial')}, alpha = {base.alpha_deg:g} deg, "
                 f"N = {sw.numerics.nodes_for(base)} ({kind}"
                 + ("" if not other else f"; {len(other)} point(s) without a periodic orbit: dotted") + ")", fontsize=9)
    return fig
