"""The held rotating helix's figure in campaign ``instability``'s report (:func:`rodsim.campaign.report.plots.instability_force`):
the stable and unstable steady branches and the attractors' forces are told apart (issue 21 item 4: the bifurcation
diagram shows stable and unstable steady branches and the periodic branch)."""

import math

import matplotlib

matplotlib.use("Agg")

from rodsim.campaign.report.plots import instability_force  # noqa: E402


def _row(P, status, attractor, force, force_steady):
    return dict(P=P, P_c=12013.0, rotation_rate=1000.0, status=status, attractor=attractor, force=force,
                force_steady=force_steady)


def test_the_held_force_figure_separates_stable_unstable_periodic_and_unsettled_cases():
    # the rows of the measured group (docs/attractor.md 4.5): three stable below P_c, two unstable steady states
    # whose searches ended unsettled, one periodic (made up), and the stable state past the window at 2.2 P_c
    rows = [_row(10.0, "steady", "steady", -1.724e-11, -1.724e-11),
            _row(100.0, "steady", "steady", -1.724e-11, -1.724e-11),
            _row(1000.0, "steady", "steady", -1.727e-11, -1.727e-11),
            _row(13214.0, "not_steady", "unsettled", -8.6e-12, -1.808e-11),
            _row(15000.0, "periodic", "periodic", -5.0e-12, -1.83e-11),
            _row(18020.0, "not_steady", "unsettled", -1.65e-12, -1.856e-11),
            _row(26429.0, "steady", "steady", -2.0e-11, -2.0e-11),
            _row(30000.0, "not_steady", None, math.nan, math.nan)]  # no force at all: left out
    fig = instability_force(rows, "rotating-held")
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    pts = {k: sorted(zip(*(lines[k].get_xdata(), lines[k].get_ydata()))) for k in lines if not k.startswith("_")}
    w = lambda P: 1000.0 * P / 10.0  # noqa: E731  the rotation rate at the group's stiffness
    assert [x for x, _ in pts["stable steady state"]] == [w(10.0), w(100.0), w(1000.0), w(26429.0)]
    assert pts["unstable steady state"] == [(w(13214.0), 1.808e-11), (w(15000.0), 1.83e-11), (w(18020.0), 1.856e-11)]
    assert pts["periodic orbit (time-averaged force)"] == [(w(15000.0), 5.0e-12)]
    assert pts["unsettled (last cycle's mean, provisional)"] == [(w(13214.0), 8.6e-12), (w(18020.0), 1.65e-12)]
    # the line joins the steady branch only (stable and unstable), not the attractors
    branch = [ln for ln in ax.get_lines() if ln.get_label().startswith("_") and ln.get_linestyle() == "-"]
    assert len(branch) == 1 and list(branch[0].get_ydata()) == [1.724e-11, 1.724e-11, 1.727e-11, 1.808e-11, 1.83e-11,
                                                                1.856e-11, 2.0e-11]
