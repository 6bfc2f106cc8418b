"""A crossing state carried to another resolution in its own frames (past the rest gauge's reach).

:func:`rodsim.dynamics.attractor.level_start` interpolates a coarser orbit's deviation in the rest gauge,
which a state with an edge turned past :data:`rodsim.steady.ida.MAX_EDGE_TURN` from its rest tangent cannot
be put in (the held rotating helix's folded regime: 177 deg). :func:`carry_to_level` instead writes the state
in the one gauge every resolution can build from the shape alone, the *Bishop gauge of the shape*:
reference tangents the shape's own and reference directors space-parallel along it from the clamp's
(:func:`rodsim.rod.gauge.rebase`). There the twist angle ``theta_B(s)`` is the material frame's angle from
the shape's parallel-transport frame, a smooth function of arclength that the discrete transport
approximates to ``O(h^2)``; the clamp's edge has ``theta_B = 0`` at every level (its tangent and director
never move, and are the rest helix's at ``s = 0``, the edge's chord being symmetric about it).

The finer level's state is then the displacements ``X - x_rest`` and ``theta_B`` splined in arclength
(:func:`rodsim.steady.start.interpolate_state` on the state in that gauge), in the finer level's Bishop gauge
of that shape, each edge its own steady length times the coarser state's stretch there (:func:`carried_lengths`,
which :func:`~rodsim.dynamics.attractor.level_start` uses too: an edge whose length is off by the interpolation
error is a stiff stretching transient). The kinematic block is in units that do not depend on the resolution and
is copied, with the orientation chart of the state's own reference.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicSpline

from ..rod import gauge as _g
from ..steady.start import interpolate_state
from . import extrapolation as _x

__all__ = ["bishop_angles", "carried_lengths", "carry_to_level"]


def _edge_s(dae) -> np.ndarray:
    return np.arange(dae.N - 1) * dae.h


def carried_lengths(coarse, y, y_star_c, fine, y_star_f) -> np.ndarray:
    """Each edge of ``fine`` its steady length (``y_star_f``) times the stretch of ``coarse``'s state ``y`` over its
    steady state ``y_star_c`` there (a cubic spline over the edges' midpoints): the lengths a state carried to
    ``fine`` is given, so that no edge starts off by the interpolation error (a stiff stretching transient)."""
    stretch = _x.edge_lengths(coarse, y) / _x.edge_lengths(coarse, y_star_c)
    return _x.edge_lengths(fine, y_star_f) * CubicSpline(_edge_s(coarse), stretch)(_edge_s(fine))


def bishop_angles(dae, y, ref):
    """``(X, theta_B, bishop)``: the nodes of ``y`` (a state of ``dae`` whose twist angles are in ``ref``'s
    gauge), its twist angles in the Bishop gauge of that shape, and that gauge's reference."""
    st = dae.unpack(y)
    bishop = _g.rebase(ref, st.X)
    return st.X, _g.convert_angles(st.th, st.X, ref, bishop), bishop


def carry_to_level(coarse, y, ref, fine, y_star_c, y_star_f):
    """The state ``y`` of ``coarse`` (twist angles in ``ref``'s gauge) at the resolution of ``fine``.

    Parameters
    ----------
    coarse, fine : SwimmerDAE
        Two levels of one swimmer at one drive (any pair of resolutions, either way).
    y : ndarray
        The state, scaled unknowns of ``coarse``.
    ref : RodReference
        The reference whose gauge ``y``'s twist angles are in (a search's crossing gauge, or ``coarse.ref``).
    y_star_c, y_star_f : ndarray
        Each level's steady state, whose edge lengths set the stretch (any gauge: lengths only).

    Returns
    -------
    y_f : ndarray
        The state on ``fine``, twist angles in ``ref_f``'s gauge.
    ref_f : RodReference
        ``fine``'s Bishop gauge of the carried shape, with ``ref``'s orientation chart.
    """
    bishop = _g.rebase(ref, coarse.unpack(y).X)
    # in the shape's Bishop gauge the twist angles are theta_B: the rest-gauge interpolation then applies as it is
    y_f = interpolate_state(coarse, _g.convert_twist(coarse, y, ref, bishop), fine)
    ref_f = dataclasses.replace(_g.rebase(fine.ref, fine.unpack(y_f).X), e_chart=ref.e_chart)
    # rescaling the edges keeps their directions, so ref_f is still the Bishop gauge of the new shape
    return _x.with_edge_lengths(fine, y_f, carried_lengths(coarse, y, y_star_c, fine, y_star_f)), ref_f
