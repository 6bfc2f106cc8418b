"""The report's figures drawn in helper processes (rodsim.campaign.report.render): the same files as
drawn in one process, every label inside the image, failures handled as when drawn in one process."""

from __future__ import annotations

import dataclasses
import os
import shutil

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from conftest import tiny_campaign
from conftest import write_file as _write
from rodsim.atomic import OutputError, batch, png_bytes
from rodsim.campaign.definition import load_campaign
from rodsim.campaign.report import render, write_outputs
from rodsim.campaign.report.minor_ticks import MinorTicks, lighten
from rodsim.campaign.report.section import Figure
from rodsim.campaign.runner import run_campaign


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 4-case campaign with every built-in figure of the angle and stiffness sections, computed once."""
    d = tmp_path_factory.mktemp("render")
    camp = load_campaign(str(_write(d, tiny_campaign('["angle", "stiffness"]'))))
    s = run_campaign(camp, d / "out", workers=0, progress=False)
    assert s.failed == 0
    return camp, s.records, d / "out"


def test_helpers_write_the_same_files_as_one_process(tiny, tmp_path, monkeypatch):
    camp, records, out = tiny
    camp = dataclasses.replace(camp, analyses=["angle"])  # its two figures: the fast ones
    used = []
    start = render.Drawing.start

    def spy(self, figures):
        start(self, figures)
        used.append(self._pool is not None)

    monkeypatch.setattr(render.Drawing, "start", spy)
    # helpers for two figures also where they cannot be forked (an earlier test's threads still running)
    monkeypatch.setattr(render, "MIN_FIGURES", 2)
    files = {}
    for n in (1, 2):
        d = tmp_path / f"w{n}"
        shutil.copytree(out, d)
        for p in d.glob("*.png"):
            p.unlink()
        write_outputs(camp, records, d, draw_workers=n)
        files[n] = {p.name: p.read_bytes() for p in sorted(d.glob("*.png")) + [d / "report.md", d / "cases.csv"]}
    assert used == [False, True]  # one process, then helpers
    assert len([k for k in files[1] if k.endswith(".png")]) == 2
    assert files[1].keys() == files[2].keys()
    for k in files[1]:
        assert files[1][k] == files[2][k], k  # byte for byte


def _pixels(png: bytes):
    import io

    from matplotlib.image import imread

    return np.round(imread(io.BytesIO(png), format="png") * 255).astype(int)


def test_every_label_inside_the_image_and_minor_ticks_lightened_alike(tiny, tmp_path, monkeypatch):
    """The PNG is the figure's own size (no tight crop): nothing the layout placed may reach past its edge.
    The minor ticks as one artist per axis (minor_ticks.lighten) draw the image matplotlib's own ticks do:
    measured on the main job's 11 figures, at most 2 of 255 levels, at up to 0.5% of the pixels (the minor
    grid composited under translucent bands in another order)."""
    camp, records, out = tiny
    specs = []
    monkeypatch.setattr(render.Drawing, "draw", lambda self, s, out: specs.extend(s) or [])
    write_outputs(camp, records, tmp_path, draw_workers=1)
    assert len(specs) >= 4
    lightened = 0
    for spec in specs:
        fig = render._draw_fn(spec)(**spec.data)
        plain = _pixels(png_bytes(fig, render.DPI))  # laid out, then closed
        tight, box = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer()), fig.bbox_inches
        px = 1.0 / render.DPI  # one pixel [in]
        assert tight.x0 >= -px and tight.y0 >= -px, spec.file
        assert tight.x1 <= box.x1 + px and tight.y1 <= box.y1 + px, spec.file
        fig = lighten(render._draw_fn(spec)(**spec.data))
        lightened += sum(isinstance(a, MinorTicks) for ax in fig.axes for a in ax.artists)
        light = _pixels(png_bytes(fig, render.DPI))
        assert plain.shape == light.shape, spec.file
        d = np.abs(plain - light).max(axis=-1)
        assert d.max() <= 2 and (d > 0).mean() <= 0.005, (spec.file, d.max(), (d > 0).mean())
    assert lightened >= 4  # the log-log figures' axes


def test_labelled_minor_ticks_stay_and_shared_axes_keep_theirs():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, sharey=True, layout="constrained")
    ax[0].semilogy([0, 1], [1e-6, 1e2])  # 8 decades: unlabelled minor ticks
    ax[1].semilogy([0, 1], [2.0, 5.0])  # within a decade: matplotlib labels its minor ticks
    lighten(fig)
    plt.close(fig)
    # y is shared: one locator for the three; the minor labels of the second panel's range decide for all
    kinds = [sum(isinstance(a, MinorTicks) for a in x.artists) for x in ax]
    assert kinds in ([0, 0, 0], [1, 1, 1])
    fig, ax = plt.subplots(1, 2, layout="constrained")
    ax[0].semilogy([0, 1], [1e-6, 1e2])
    ax[1].semilogy([0, 1], [2.0, 5.0])
    lighten(fig)
    assert [sum(isinstance(a, MinorTicks) for a in x.artists) for x in ax] == [1, 0]
    assert type(ax[1].yaxis.get_minor_locator()).__name__ == "LogLocator"
    assert any(ax[1].yaxis.get_minor_formatter().format_ticks(ax[1].yaxis.get_minorticklocs()))
    png_bytes(fig, render.DPI)


# drawing functions of the tests below: module level, so that a helper process can import them
def _line(n):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3, 2), layout="constrained")
    ax.semilogy(range(1, n + 2), [10.0 ** k for k in range(n + 1)], "o-", label=f"n = {n}")
    ax.set_xlabel("x")
    ax.legend()
    return fig


def _fails(n):
    raise ValueError(f"no figure for {n}")


def _dies_in_a_helper(n, parent):
    if os.getpid() != parent:
        os._exit(7)  # a helper killed mid-figure
    return _line(n)


def _specs(fn=_line, k=3, **kw):
    return [Figure(f"f{i}.png", fn, dict(n=i, **kw)) for i in range(k)]


def test_unpicklable_and_dying_helpers_fall_back_to_this_process(tmp_path):
    ref = tmp_path / "ref"
    render.Drawing(1).draw(_specs(), ref)
    want = {p.name: p.read_bytes() for p in ref.glob("*.png")}
    assert len(want) == 3
    # a lambda cannot be sent to a helper: drawn here, beside the others
    specs = _specs()
    specs[2] = Figure("f2.png", lambda n: _line(n), dict(n=2))
    with render.Drawing(2) as d:
        d.draw(specs, tmp_path / "a")
    assert {p.name: p.read_bytes() for p in (tmp_path / "a").glob("*.png")} == want
    # every helper dies at its first figure: this process draws them all
    with render.Drawing(2) as d:
        d.draw(_specs(_dies_in_a_helper, parent=os.getpid()), tmp_path / "b")
    assert {p.name: p.read_bytes() for p in (tmp_path / "b").glob("*.png")} == want


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_figure_raises_and_replaces_nothing(tmp_path, workers):
    old = tmp_path / "f0.png"
    old.write_bytes(b"old")
    specs = _specs()
    specs[1] = Figure("f1.png", _fails, dict(n=1))
    with pytest.raises(ValueError, match="no figure for 1"), batch(), render.Drawing(workers) as d:
        d.draw(specs, tmp_path)
    assert old.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f0.png"]  # no temporary left


def test_an_unwritable_folder_is_an_output_error(tmp_path):
    (tmp_path / "ro").write_text("a file, not a folder")
    with pytest.raises(OutputError), render.Drawing(2) as d:
        d.draw(_specs(), tmp_path / "ro")
