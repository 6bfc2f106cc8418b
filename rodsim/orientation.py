"""The chart of free magnetic motion's orientation: the lab torque direction ``e`` seen in the body frame.

Free magnetic motion carries ``e`` (a unit vector, body frame) as two unknowns ``x, y`` in a chart ``C``
(a rotation; ``None``: the body frame itself)::

    e = C (x, y, sqrt(1 - x^2 - y^2)),

and its rows are the chart's first two components of ``de/dt + Omega x e = 0``:
``xdot + (Omega' x e')_x = 0``, ``ydot + (Omega' x e')_y = 0`` with ``Omega' = C^T Omega``,
``e' = C^T e`` (docs/free_motion.md). The body-frame chart (``C = I``, the rows as they were) covers
tilts below 90 deg only, and its rows turn singular towards 90 deg (``de_z/dx = -x / e_z``): a whirling
free swimmer past ~1.4 P_c turns over through it (abf, 98 nodes: between 1.40 and 1.45 P_c; at 1.5 P_c IDA
stopped at 89.99 deg of tilt after 348 cycles; docs/attractor.md 2.8.1, 3.3). An attractor search therefore re-centres the chart on the current
``e`` once ``e`` is :data:`CHART_TURN` from the chart's pole (:class:`rodsim.dynamics.frames.Frames`), the
chart travelling with the rod's reference (:attr:`rodsim.rod.reference.RodReference.e_chart`) as its
gauge does. A run that never tilts past :data:`CHART_TURN` keeps ``C = None``: the same path, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CHART_TURN", "ChartError", "centred", "coords", "local", "pole_angle", "vector"]

#: the chart is re-centred once ``e`` is this far from its pole (``|de_z/dx| = tan`` of it: 1.7 at 60 deg,
#: against 5.7 at 80 deg and infinite at 90)
CHART_TURN = math.radians(60.0)


class ChartError(ValueError):
    """A direction outside a chart's hemisphere (``e' . e_z <= 0``)."""


def local(x: float, y: float) -> np.ndarray:
    """``(x, y, sqrt(1 - x^2 - y^2))``, the direction in the chart's own axes; :class:`ChartError` outside it."""
    q = 1.0 - x * x - y * y
    if not q > 0.0:
        raise ChartError(f"the torque direction left the chart e_z > 0 (x = {x:.3g}, y = {y:.3g})")
    return np.array([x, y, math.sqrt(q)])


def vector(x: float, y: float, C=None) -> np.ndarray:
    """The body-frame direction ``e`` of the chart coordinates ``x, y`` in chart ``C``."""
    e = local(x, y)
    return e if C is None else C @ e


def coords(e, C=None) -> tuple[float, float]:
    """The coordinates ``x, y`` of the body-frame direction ``e`` in chart ``C``; :class:`ChartError` when ``e`` is
    90 deg or more from its pole."""
    e = np.asarray(e, float)
    el = e if C is None else C.T @ e
    if not el[2] > 0.0:
        raise ChartError(f"the torque direction is {math.degrees(math.acos(max(-1.0, min(1.0, el[2])))):.1f} deg "
                         "from the chart's pole (a chart holds below 90 deg)")
    return float(el[0]), float(el[1])


def pole_angle(x: float, y: float) -> float:
    """The angle (rad) of the direction with chart coordinates ``x, y`` from the chart's pole."""
    return math.asin(min(1.0, math.hypot(x, y)))


#: the half turn about e_x (takes e_z to -e_z)
_FLIP = np.diag([1.0, -1.0, -1.0])


def centred(e) -> np.ndarray:
    """A chart whose pole is the unit vector ``e``: the rotation taking ``e_z`` to ``e`` about ``e_z x e``
    (the identity at ``e = e_z``); in the lower hemisphere that rotation of ``-e``'s mirror ``F e`` preceded by
    the half turn ``F`` about ``e_x``, so that every direction, ``-e_z`` too, has one."""
    e = np.asarray(e, float)
    e = e / np.linalg.norm(e)
    if e[2] < 0.0:
        return _FLIP @ centred(_FLIP @ e)
    c = float(e[2])
    k = np.array([-e[1], e[0], 0.0])  # e_z x e, of length sin
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)
