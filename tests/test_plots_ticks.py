"""Axes that draw their ticks without matplotlib Tick objects (issue 16, session 8: ``plots._TickFreeAxis``,
``plots._TickFreeSpine``, mixed in by ``plots._tick_free``) against matplotlib's own Ticks, the reference path:
the same pixels (the RGBA buffer of an Agg drawing, byte for byte), the same tight boxes (what the layout
engines measure), the same positions a layout engine gives, and no Tick objects beyond the template one per
axis. Random axes (hypothesis): limits with and without an offset text, linear and log scales, tick
directions, lengths, label sizes and rotations, labels and marks on either side, grids, axis labels, titles,
equal aspect, constrained / tight / no layout, label alignment across axes. The bundled cases' figures are
compared in tests/test_figure_layouts_plane.py (PNG bytes and SVG texts and paths)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("matplotlib")

from matplotlib import axis as maxis  # noqa: E402
from matplotlib import transforms as mtransforms  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import AutoMinorLocator, NullLocator  # noqa: E402

from fbwhq import plots  # noqa: E402

limits = st.tuples(st.sampled_from([0.0, 1.0, -37.5, 1000.0, 123456.0, -2e-4]),
                   st.sampled_from([1e-4, 0.013, 0.9, 7.0, 55.0, 2e3]),
                   st.floats(-0.5, 0.5)).map(lambda t: (t[0] + t[2] * t[1], t[0] + t[1] * (1 + t[2])))
ticks = st.fixed_dictionaries({
    "direction": st.sampled_from(["out", "in", "inout"]),
    "length": st.sampled_from([0.0, 2.0, 3.5, 8.0]),
    "labelsize": st.sampled_from([6, 8.5, 10, 12]),
    "labelrotation": st.sampled_from([0, 30, 90]),
    "top": st.booleans(), "labeltop": st.booleans(), "right": st.booleans(), "labelright": st.booleans(),
    "labelbottom": st.booleans(), "left": st.booleans(),
})
panel = st.fixed_dictionaries({
    "x": limits, "y": limits, "xlog": st.booleans(), "ticks": ticks, "grid": st.booleans(),
    "equal": st.booleans(), "xlabel": st.sampled_from(["", "Re λ [1/s]", "time t [s]"]),
    "ylabel": st.sampled_from(["", "Im λ [rad/s]"]), "title": st.sampled_from(["", "a title", "s-plane $x$"]),
    "minor": st.booleans(),
})


def _build(panels, layout, align, tick_free):
    fig = Figure(figsize=(5.0, 2.2 * len(panels)), dpi=72, layout=layout)
    FigureCanvasAgg(fig)
    axs = [fig.add_subplot(len(panels), 1, i + 1) for i in range(len(panels))]
    for ax, p in zip(axs, panels):
        ax.plot([p["x"][0], p["x"][1]], [p["y"][0], p["y"][1]], lw=0.8)
        if p["xlog"]:
            ax.set_xscale("log")
            lo, hi = sorted(abs(v) + 1e-3 for v in p["x"])
            ax.set_xlim(lo, hi * 10 if hi / lo < 2 else hi)
            if not p["minor"]:
                ax.xaxis.set_minor_locator(NullLocator())
        else:
            ax.set_xlim(*p["x"])
            if p["minor"]:
                ax.xaxis.set_minor_locator(AutoMinorLocator())
        ax.set_ylim(*p["y"])
        ax.tick_params(**p["ticks"])
        if p["grid"]:
            ax.grid(True, lw=0.3, alpha=0.5)
        if p["equal"] and not p["xlog"]:
            ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(p["xlabel"])
        ax.set_ylabel(p["ylabel"])
        ax.set_title(p["title"], fontsize=9)
        if tick_free:
            plots._tick_free(ax)
    if align:
        fig.align_ylabels(axs)
        fig.align_xlabels(axs)
    return fig, axs


def _pixels(fig) -> bytes:
    fig.canvas.draw()
    return bytes(fig.canvas.buffer_rgba())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(panels=st.lists(panel, min_size=1, max_size=2), layout=st.sampled_from([None, "constrained", "tight"]),
       align=st.booleans())
def test_tick_free_axes_draw_and_measure_as_matplotlibs_ticks(panels, layout, align):
    new, axs_new = _build(panels, layout, align, True)
    ref, axs_ref = _build(panels, layout, align, False)
    assert all(isinstance(ax.xaxis, plots._TickFreeAxis) for ax in axs_new)
    assert not any(isinstance(ax.xaxis, plots._TickFreeAxis) for ax in axs_ref)
    assert _pixels(new) == _pixels(ref)
    r_new, r_ref = new.canvas.get_renderer(), ref.canvas.get_renderer()
    for a, b, p in zip(axs_new, axs_ref, panels):
        assert a.get_position().bounds == b.get_position().bounds
        for flo in (False, True):
            ba, bb = a.get_tightbbox(r_new, for_layout_only=flo), b.get_tightbbox(r_ref, for_layout_only=flo)
            assert ba.bounds == bb.bounds
        for axis, other in ((a.xaxis, b.xaxis), (a.yaxis, b.yaxis)):
            assert axis.label.get_position() == other.label.get_position()
            assert axis.offsetText.get_position() == other.offsetText.get_position()
            assert axis.offsetText.get_text() == other.offsetText.get_text()
        # the linear y axis never draws minor ticks here: no Tick beyond the template
        assert len(a.yaxis.majorTicks) <= 1
        if not p["minor"]:
            assert len(a.xaxis.majorTicks) <= 1


def test_the_tick_free_texts_are_the_labels_drawn():
    """``_tick_free_texts``: the strings and places of the labels matplotlib's Ticks draw (in view only)."""
    new, (a,) = _build([dict(x=(-1.3, 2.6), y=(1000.2, 1000.9), xlog=False, ticks={}, grid=True, equal=False,
                             xlabel="x", ylabel="y", title="t", minor=False)], None, False, True)
    ref, (b,) = _build([dict(x=(-1.3, 2.6), y=(1000.2, 1000.9), xlog=False, ticks={}, grid=True, equal=False,
                             xlabel="x", ylabel="y", title="t", minor=False)], None, False, False)
    assert _pixels(new) == _pixels(ref)
    for axis, other in ((a.xaxis, b.xaxis), (a.yaxis, b.yaxis)):
        drawn = [(t.get_text(), t.get_position()) for t in plots._tick_free_texts(axis)]
        lo, hi = sorted(other.get_view_interval())
        want = [(t.label1.get_text(), t.label1.get_position()) for t in other.majorTicks[:len(other.get_majorticklocs())]
                if lo <= t.get_loc() <= hi]
        assert drawn == want and len(drawn) >= 4
    assert b.yaxis.offsetText.get_text() and a.yaxis.offsetText.get_text() == b.yaxis.offsetText.get_text()
    assert plots._tick_free_texts(b.xaxis) == []


def test_the_comparison_sees_a_label_drawn_otherwise(monkeypatch):
    """The pixel comparison can fail: tick labels styled other than the template (a larger font) differ."""
    spec = [dict(x=(0.0, 3.0), y=(0.0, 1.0), xlog=False, ticks={}, grid=False, equal=False, xlabel="",
                 ylabel="", title="", minor=False)]
    real = plots._style_label

    def bigger(t, src):
        real(t, src)
        t.set_fontsize(src.get_fontsize() + 2)

    monkeypatch.setattr(plots, "_style_label", bigger)
    new, _ = _build(spec, None, False, True)
    ref, _ = _build(spec, None, False, False)
    assert _pixels(new) != _pixels(ref)


def _small_axes(tick_free: bool):
    """A 3 x 2 in figure (72 dpi) with one axes over x in [0, 7], its ticks tick-free or matplotlib's."""
    fig = Figure(figsize=(3, 2), dpi=72)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(0, 7)
    if tick_free:
        plots._tick_free(ax)
    return fig, ax


def test_tick_params_set_after_are_drawn():
    """The styles are read from the template tick at each drawing: tick params changed after ``_tick_free``."""
    figs = []
    for on in (True, False):
        fig, ax = _small_axes(on)
        _pixels(fig)
        ax.tick_params(labelcolor="red", colors="blue", length=6, direction="in", labelsize=7)
        ax.grid(True, color="green")
        ax.set_xlim(-3, 3)
        figs.append(_pixels(fig))
    assert figs[0] == figs[1]


@pytest.mark.parametrize("xlog, x", [(False, (0.0, 3.0)), (True, (0.02, 0.7)), (True, (0.3, 2.5)), (True, (1e-3, 50.0))])
def test_minor_ticks_drawn_tick_free(xlog, x):
    """Minor ticks (session 9: drawn tick-free too), labelled ones included (a log axis over a decade or less
    labels some of its minor ticks): the same pixels as matplotlib's Ticks, no minor Tick beyond the template,
    and the minor labels among the tick-free texts (those matplotlib's minor Ticks draw)."""
    spec = [dict(x=x, y=(0.0, 1.0), xlog=xlog, ticks={}, grid=True, equal=False, xlabel="x",
                 ylabel="", title="", minor=True)]
    new, (a,) = _build(spec, None, False, True)
    ref, (b,) = _build(spec, None, False, False)
    assert _pixels(new) == _pixels(ref)
    assert a.xaxis._tick_free_ok() and a.yaxis._tick_free_ok()
    assert len(a.xaxis.minorTicks) <= 1 and len(a.xaxis.majorTicks) <= 1 and len(a.yaxis.majorTicks) <= 1
    assert len(b.xaxis.minorTicks) > 1
    lo, hi = sorted(b.xaxis.get_view_interval())
    want = sorted(t.label1.get_text() for t in b.xaxis.majorTicks + b.xaxis.minorTicks
                  if lo <= t.get_loc() <= hi and t.label1.get_text())
    got = sorted(t.get_text() for t in plots._tick_free_texts(a.xaxis) if t.get_text())
    assert got == want
    if xlog and x[1] / x[0] < 10:
        assert any(t.get_text() for t in plots._tick_free_texts(a.xaxis)[len(a.xaxis.get_majorticklocs()):])


def test_crowded_minor_ticks_drawn_tick_by_tick():
    """Minor ticks closer than their lines' reach: drawn tick by tick (major ticks first), as matplotlib does."""
    from matplotlib.ticker import AutoMinorLocator

    figs = []
    for on in (True, False):
        fig, ax = _small_axes(on)
        ax.set_xlim(0, 70)
        ax.xaxis.set_minor_locator(AutoMinorLocator(20))
        ax.tick_params(which="minor", length=5, width=2)
        ax.grid(True, which="both", lw=2)
        figs.append((_pixels(fig), ax, fig))
    assert figs[0][0] == figs[1][0]
    _, ax, fig = figs[0]
    groups = ax.xaxis._tick_free_labels(fig.canvas.get_renderer())
    assert len(groups) == 2 and not ax.xaxis._tick_free_apart(groups, [ax.xaxis._tick_free_lines(g[0]) for g in groups])


def test_tick_free_only_where_it_can():
    """Off with ``_TICK_FREE`` False; an axis or spine class other than matplotlib's own is left alone."""
    fig = Figure()
    ax = fig.add_subplot()
    old = plots._TICK_FREE
    try:
        plots._TICK_FREE = False
        plots._tick_free(ax)
        assert type(ax.xaxis) is maxis.XAxis and type(ax.spines["left"]).__name__ == "Spine"
    finally:
        plots._TICK_FREE = old
    plots._tick_free(ax)
    assert isinstance(ax.xaxis, maxis.XAxis) and isinstance(ax.xaxis, plots._TickFreeAxis)
    assert isinstance(ax.spines["bottom"], plots._TickFreeSpine)

    class Mine(maxis.XAxis):
        pass

    assert plots._tick_free_class(Mine) is None
    assert plots._tick_free_class(maxis.XAxis) is plots._tick_free_class(maxis.XAxis)   # one subclass each
    plots._tick_free(ax)                                                                   # twice: no-op
    assert type(ax.xaxis).__mro__.count(plots._TickFreeAxis) == 1


@settings(max_examples=200, deadline=None)
@given(lo=st.floats(-1e6, 1e6), span=st.floats(1e-9, 1e6), locs=st.lists(st.floats(-2e6, 2e6), max_size=12),
       log=st.booleans())
def test_in_view_mask_is_matplotlibs_rule(lo, span, locs, log):
    """``_in_view_mask``: the locations ``Axis._update_ticks`` draws (``transforms._interval_contains_close``
    in the axis' transformed coordinates)."""
    fig = Figure()
    ax = fig.add_subplot()
    if log:
        ax.set_xscale("log")
        lo, locs = abs(lo) + 1e-3, [abs(v) + 1e-6 for v in locs]
    ax.set_xlim(lo, lo + span)
    locs = np.asarray(locs, float)
    tr = ax.xaxis.get_transform()
    iv = tr.transform(sorted(ax.xaxis.get_view_interval()))
    want = [bool(mtransforms._interval_contains_close(iv, tr.transform(v))) for v in locs]
    assert plots._in_view_mask(ax.xaxis, locs).tolist() == want


@pytest.fixture(scope="module")
def design_2e():
    """Case 2e's design as the report draws it (``design(model, target="level1", method="auto", cg_partner=...)``)."""
    from fbwhq.design import design
    from fbwhq.model import load_model
    from fbwhq.seed.cases import cg_partner

    m = load_model("2e")
    return m, design(m, target="level1", method="auto", cg_partner=cg_partner(m)).to_dict()


def _frequency_figures(m, d):
    """The loop, LOES and bandwidth figures of design ``d`` as report/build.py draws them."""
    from fbwhq import equivalent  # noqa: F401  (registers the quantities mil-std-1797a names)
    from fbwhq.criteria import load_spec

    eq = d["equivalent"]
    yield "loops", plots.loop_plots(d, title="loops")
    yield "loes", plots.loes_fit_plot(eq.get("fits") or {}, title="LOES")
    yield "bandwidth", plots.bandwidth_plot(eq["bandwidth"], load_spec("mil-std-1797a"), d.get("category") or "A",
                                            aircraft_class=d.get("class"))


def test_the_frequency_figures_are_tick_free_and_keep_their_bytes(design_2e, monkeypatch, tmp_path):
    """Session 9: the loop, LOES and bandwidth figures' axes are tick-free (``plots._tick_free`` in
    ``loop_plots``, ``loes_fit_plot``, ``bandwidth_plot``; log x axes, some with labelled minor ticks): the
    same PNG bytes for case 2e as with matplotlib's Ticks (``plots._TICK_FREE = False``, the reference path),
    every axes tick-free, and no Tick beyond the template ones (those ``Axes.clear`` makes) where matplotlib
    makes one per tick. (All 18 cases: tests/test_figure_bytes_freq.py.)"""
    got = {}
    for on in (False, True):
        with monkeypatch.context() as mp:
            mp.setattr(plots, "_TICK_FREE", on)
            for kind, fig in _frequency_figures(*design_2e):
                png = plots.save_figure(fig, tmp_path / f"{kind}-{on}.png", svg=False)[0]
                ticks = sum(len(a.xaxis.majorTicks) + len(a.yaxis.majorTicks) + len(a.xaxis.minorTicks)
                            + len(a.yaxis.minorTicks) for a in fig.axes)
                free = sum(isinstance(a.xaxis, plots._TickFreeAxis) and isinstance(a.yaxis, plots._TickFreeAxis)
                           for a in fig.axes)
                got[kind, on] = (png.read_bytes(), ticks, free, len(fig.axes))
    for kind in ("loops", "loes", "bandwidth"):
        assert got[kind, True][0] == got[kind, False][0], kind
        assert got[kind, True][2] == got[kind, True][3] and got[kind, False][2] == 0, kind
        assert got[kind, True][1] <= 4 * got[kind, True][3] < got[kind, False][1], kind


def test_a_tick_free_figure_pickles_and_draws_the_same():
    import pickle

    spec = [dict(x=(0.0, 3.0), y=(-2.0, 1.0), xlog=False, ticks={}, grid=True, equal=False, xlabel="x",
                 ylabel="y", title="t", minor=False)]
    fig, (ax,) = _build(spec, None, False, True)
    before = _pixels(fig)
    back = pickle.loads(pickle.dumps(fig))
    assert isinstance(back.axes[0].xaxis, plots._TickFreeAxis)
    FigureCanvasAgg(back)
    assert _pixels(back) == before


def test_labels_with_a_box_fall_back_to_matplotlibs_ticks():
    figs = []
    for on in (True, False):
        fig, ax = _small_axes(on)
        for lab in ax.xaxis.get_major_ticks(1)[0].label1, :
            lab.set_bbox(dict(facecolor="yellow"))
        figs.append((_pixels(fig), ax))
    assert figs[0][0] == figs[1][0]
    assert not figs[0][1].xaxis._tick_free_ok() and figs[0][1].yaxis._tick_free_ok()
