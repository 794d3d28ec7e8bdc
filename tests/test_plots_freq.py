"""The frequency-domain figures (fbwhq.plots: loes_fit_plot, bandwidth_plot, loop_plots) drawn the fast
way against the reference way, on bundled inputs.

Fast: the unlabelled minor ticks of each log x axis as one artist (``plots._LogMinorTicks``: one
gridline path, one tick-mark line), the major ticks' gridlines and marks likewise (``plots._MajorTickLines``,
the ticks keep their labels), Tick objects made only for the ticks in the view (``plots._InViewLocator``)
and the figure laid out once when it is built, by
``plots._constrained_grid``: constrained layout's grid model and pads from the texts the axes will draw
(``plots._grid_layout``: no tight boxes, no Tick objects for the layout), then no layout engine. Reference: what the figures were drawn with before
(matplotlib's ``Tick`` objects drawing their own lines, constrained layout run at every save), recreated here by switching
the two fast paths off; and main's layout at 221bb31 (constrained layout run once, ``plots._freeze``).
Checked: the curves and their gids with the same data, axes positions within a pixel of constrained
layout's, the same major tick labels and minor tick positions, PNG pixels (identical where the layout
lands on the same pixels), nothing outside the canvas (long titles too), the same bytes on a second
drawing, and the fallback to labelled minor ticks on short ranges. All 18 designed cases:
tests/test_figure_layouts_freq.py.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from hypothesis import Phase, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fbwhq import loes, plots  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.loops.broken import LoopAtInputs  # noqa: E402
from fbwhq.model import load_model  # noqa: E402


@contextlib.contextmanager
def _reference(monkeypatch):
    """Build figures as before: matplotlib's minor ticks, constrained layout at every save."""
    with monkeypatch.context() as m:
        m.setattr(plots, "_light_log_minor_ticks", lambda *axes: [False] * len(axes))
        m.setattr(plots, "_light_major_tick_lines", lambda *axes: None)
        m.setattr(plots, "_in_view_major_ticks", lambda *axes: None)
        m.setattr(plots, "_constrained_grid", lambda fig, axs, **kw: None)   # the constrained engine kept: at every save
        yield


def _constrained_once(fig, axs, **kw):
    """main's layout at 221bb31: constrained layout run once, then frozen (``plots._freeze``; the reference path
    ``plots._FIXED_LAYOUTS = False``)."""
    plots._freeze(fig, laid_out=False)


def _fits():
    """Three fitted axes (pitch, roll, dutch roll) of made-up high-order responses, as a design gives them."""
    w = loes.default_frequencies()
    out = {}
    p = {"K": 2.0, "a1_sp": 2 * 0.6 * 3.0, "a0_sp": 9.0, "inv_T_theta2": 1.2, "tau": 0.08}
    out["pitch"] = loes.fit_loes((w, loes.loes_response("pitch", p, w) / (1 + 1j * w / 30.0)), "pitch")
    hr = 1.5 / (1 + 0.4j * w) / (1 + 1j * w / 25.0)                          # roll: a roll mode and a lag
    out["roll"] = loes.fit_loes((w, hr), "roll")
    out["skipped"] = "not fitted: no input"
    return out


def _loop_1a():
    m = load_model("1a")
    K = np.zeros((len(m.inputs), len(m.states)))
    K[m.inputs.index("elevon_sym"), m.states.index("q")] = -0.5     # a pitch damper
    K[m.inputs.index("rudder"), m.states.index("r")] = -1.0         # a yaw damper
    return LoopAtInputs.from_state_feedback(m.A, m.B, m.states, m.inputs, K)


MAKERS = {
    "loes": lambda: plots.loes_fit_plot(_fits(), title="Case x design: equivalent low-order systems",
                                        tau_limits={"pitch": (0.1, "mil-f-8785c-time-delay")}),
    "bandwidth-A": lambda: plots.bandwidth_plot({"omega_bw": 3.0, "tau_p": 0.08, "limited_by": "phase",
                                                 "reasons": []}, load_spec("mil-std-1797a"), "A", aircraft_class="IV"),
    "bandwidth-C": lambda: plots.bandwidth_plot({"omega_bw": 1.5, "tau_p": 0.064, "limited_by": "phase",
                                                 "reasons": []}, load_spec("mil-std-1797a"), "C",
                                                aircraft_class="III"),
    "loops": lambda: plots.loop_plots(_loop_1a(), title="Case 1a: loops broken at the actuator inputs", n=300),
}


def _draw(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _gid_data(fig):
    out = []
    for ax in fig.axes:
        for a in ax.get_children():
            if a.get_gid() in ("hos", "loes", "loop-curve", "gain-margin", "phase-margin", "boundary", "case"):
                out.append((a.get_gid(), np.asarray(a.get_xdata(), float).tolist(),
                            np.asarray(a.get_ydata(), float).tolist()))
            elif a.get_gid() == "muad":
                out.append(("muad", [np.asarray(p.vertices).tolist() for p in a.get_paths()]))
    return out


def _drawn_minor_locs(ax):
    """Minor tick positions drawn on ``ax``'s x axis: the fast artist's, or matplotlib's own ticks'."""
    fast = [a for a in ax.get_children() if isinstance(a, plots._LogMinorTicks)]
    if fast:
        return np.asarray(fast[0].locs, float).tolist()
    minor = {id(t) for t in ax.xaxis.get_minor_ticks()}
    return [float(t.get_loc()) for t in ax.xaxis._update_ticks() if id(t) in minor]


def _drawn_labels(axis):
    """The labels of the major ticks the axis draws (those in its view)."""
    return [t.label1.get_text() for t in axis._update_ticks() if t in axis.majorTicks and t.label1.get_visible()]


def _labels(ax):
    return (_drawn_labels(ax.xaxis), _drawn_labels(ax.yaxis),
            [t.get_text() for t in ax.get_xticklabels(minor=True) if t.get_text()])


@pytest.mark.parametrize("kind", list(MAKERS))
def test_fast_figure_says_what_the_reference_figure_says(kind, monkeypatch, tmp_path):
    make = MAKERS[kind]
    with _reference(monkeypatch):
        ref = make()
        plots.save_png(ref, tmp_path / "ref.png")
    fast = make()
    plots.save_png(fast, tmp_path / "fast.png")
    # the reference keeps its constrained engine (a layout at every save); the fast figure was laid out once and
    # frozen (matplotlib's placeholder engine, which lays nothing out)
    assert ref.get_layout_engine() is not None and not plots._is_placeholder(ref) and plots._is_placeholder(fast)
    assert _gid_data(fast) == _gid_data(ref)
    w, h = fast.bbox.width, fast.bbox.height
    for a, b in zip(fast.axes, ref.axes, strict=True):
        # within a pixel of constrained layout's place (it measures where its first pass put the axes, this
        # layout where they end up)
        np.testing.assert_allclose(np.array(a.get_position().bounds) * [w, h, w, h],
                                   np.array(b.get_position().bounds) * [w, h, w, h], rtol=0, atol=1.0)
        assert _labels(a) == _labels(b)
        assert a.get_xlim() == b.get_xlim() and a.get_ylim() == b.get_ylim()
        if a.get_xscale() == "log":
            assert _drawn_minor_locs(a) == _drawn_minor_locs(b)
            assert len(_drawn_minor_locs(a)) >= 8            # the log decades do carry minor gridlines
    # nearly the same pixels (a layout one pixel elsewhere moves whole panels: then some per cent differ)
    assert _differing(tmp_path / "fast.png", tmp_path / "ref.png") <= 0.03


def _differing(a, b) -> float:
    from PIL import Image

    x, y = np.asarray(Image.open(a)), np.asarray(Image.open(b))
    assert x.shape == y.shape
    return float((x != y).any(axis=-1).mean())


def _count_measurements(monkeypatch):
    """Count the measurements :func:`plots._grid_layout` makes (one :func:`plots._decorations` per axes each)."""
    calls = []
    orig = plots._decorations
    monkeypatch.setattr(plots, "_decorations", lambda ax, measure, **kw: calls.append(ax) or orig(ax, measure, **kw))
    return calls


@pytest.mark.parametrize("kind", list(MAKERS))
def test_constrained_grid_lands_where_constrained_layout_lands(kind, monkeypatch, tmp_path):
    """The fast layout against main's (constrained layout run once and frozen: the reference path
    ``_FIXED_LAYOUTS = False``): the same axes places to a pixel and nearly the same pixels; no tight box measured
    (no ``Axes.get_tightbbox`` call) and at most 3 measurements of the texts (2: the guess, then the confirmation)."""
    with monkeypatch.context() as m:
        m.setattr(plots, "_FIXED_LAYOUTS", False)
        ref = MAKERS[kind]()
        plots.save_png(ref, tmp_path / "ref.png")
    from matplotlib.axes import Axes

    with monkeypatch.context() as m:
        calls = _count_measurements(m)
        tight = []
        orig = Axes.get_tightbbox
        m.setattr(Axes, "get_tightbbox", lambda self, *a, **kw: tight.append(self) or orig(self, *a, **kw))
        fast = MAKERS[kind]()
    plots.save_png(fast, tmp_path / "fast.png")
    assert not tight
    assert len(calls) % len(fast.axes) == 0 and 1 <= len(calls) // len(fast.axes) <= 3
    assert plots._is_placeholder(ref) and plots._is_placeholder(fast)
    w, h = fast.bbox.width, fast.bbox.height
    for a, b in zip(fast.axes, ref.axes, strict=True):
        np.testing.assert_allclose(np.array(a.get_position().bounds) * [w, h, w, h],
                                   np.array(b.get_position().bounds) * [w, h, w, h], rtol=0, atol=1.0)
        assert _labels(a) == _labels(b)
    assert _differing(tmp_path / "fast.png", tmp_path / "ref.png") <= 0.03


def test_constrained_grid_measures_again_where_the_ticks_moved(monkeypatch):
    """A guess far from the final place (no margins at all): the tick labels measured there are not the final ones,
    so the grid is measured again (at most 4 times); with a guess near the final place fewer do (the last one
    confirms the place: this grid alternates between two sets of x tick labels, 0.00 0.25 ... 1.00 on a narrower
    and 0.0 0.5 1.0 on a wider axes, and settles with the room of the wider labels). Both land where constrained layout lands (to a pixel), and keep every decoration
    inside the canvas and apart."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def make(guess, fixed=True):
        fig = Figure(figsize=(9.0, 6.0), dpi=100, layout="constrained")
        FigureCanvasAgg(fig)
        axs = fig.subplots(2, 3, squeeze=False)
        for k, ax in enumerate(axs.flat):
            ax.plot([0, 1], [-1000 * (k + 1), 1e4])
            ax.set_title(f"panel {k}")
            ax.set_ylabel("y [-]")
        sup = fig.suptitle("a title")
        with monkeypatch.context() as m:
            m.setattr(plots, "_FIXED_LAYOUTS", fixed)
            calls = _count_measurements(m)
            plots._constrained_grid(fig, axs, title=sup, guess=guess)
        return fig, len(calls) // 6

    far, n_far = make((0.0, 0.0, 0.0, 0.0))
    near, n_near = make((45.0, 3.0, 18.0, 20.0))
    ref, _ = make(None, fixed=False)
    assert 2 <= n_near <= n_far <= 4 and n_near <= 3
    W, H = ref.bbox.width, ref.bbox.height
    for fig in (far, near):
        for a, b in zip(fig.axes, ref.axes, strict=True):
            np.testing.assert_allclose(np.array(a.get_position().bounds) * [W, H, W, H],
                                       np.array(b.get_position().bounds) * [W, H, W, H], rtol=0, atol=1.0)
        _inside_and_apart(fig)


def _inside_and_apart(fig):
    r = _draw(fig)
    tb = fig.get_tightbbox(r)                         # inches
    W, H = fig.get_size_inches()
    assert tb.x0 >= -1e-9 and tb.y0 >= -1e-9 and tb.x1 <= W + 1e-9 and tb.y1 <= H + 1e-9, tb
    boxes = [ax.get_tightbbox(r, for_layout_only=True) for ax in fig.axes]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert a.x1 <= b.x0 + 0.5 or b.x1 <= a.x0 + 0.5 or a.y1 <= b.y0 + 0.5 or b.y1 <= a.y0 + 0.5, (a, b)
    for t in (fig._suptitle, fig._supxlabel):
        if t is not None:
            bb = t.get_window_extent(r)
            assert all(not bb.overlaps(b) for b in boxes), t.get_text()


@pytest.mark.parametrize("kind", list(MAKERS))
def test_nothing_outside_the_canvas_and_no_axes_overlap(kind):
    _inside_and_apart(MAKERS[kind]())


def test_long_titles_are_given_room():
    fits = {k: f if isinstance(f, str) else plots._fit_doc(f) for k, f in _fits().items()}
    for f in fits.values():
        if not isinstance(f, str):
            f["channel"] = {"output": "pitch_rate_at_the_pilot_station", "input": "longitudinal_stick_force"}
    title = "Case x design: equivalent low-order systems\nsecond line of a long title\nand a third"
    fig = plots.loes_fit_plot(fits, title=title)
    _inside_and_apart(fig)
    fig = plots.loop_plots(_loop_1a(), title=title, n=200)
    _inside_and_apart(fig)


@pytest.mark.parametrize("kind", list(MAKERS))
def test_same_bytes_on_a_second_drawing(kind, tmp_path):
    a = plots.save_figure(MAKERS[kind](), tmp_path / "a.png")
    fig = MAKERS[kind]()
    b = plots.save_figure(fig, tmp_path / "b.png")
    c = plots.save_figure(fig, tmp_path / "c.png")            # the same figure saved twice
    for x in (b, c):
        assert [p.read_bytes() for p in x] == [p.read_bytes() for p in a]


def test_a_decade_or_less_keeps_matplotlibs_labelled_minor_ticks():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    short, long_ = fig.subplots(1, 2)
    for ax, (lo, hi) in ((short, (1.0, 5.0)), (long_, (0.1, 10.0))):
        ax.semilogx([lo, hi], [0, 1])
        ax.set_xlim(lo, hi)
        ax.grid(True, which="both")
    labels = [t for t in short.xaxis.minor.formatter.format_ticks(short.xaxis.get_minorticklocs()) if t]
    assert labels                                               # matplotlib labels minor ticks here
    assert plots._light_log_minor_ticks(short, long_) == [False, True]
    assert not isinstance(short.xaxis.get_minor_locator(), plots._NullLocator)
    assert isinstance(long_.xaxis.get_minor_locator(), plots._NullLocator)
    _draw(fig)
    assert _drawn_minor_locs(long_) == [float(k * 10.0 ** e) for e in (-1, 0) for k in range(2, 10)]


@settings(max_examples=12, deadline=None)
@given(lo_exp=st.floats(-5.0, 2.0), decades=st.floats(1.05, 12.0), width=st.floats(2.0, 10.0),
       grid=st.booleans())
def test_minor_tick_artist_draws_where_matplotlib_draws_minor_ticks(lo_exp, decades, width, grid):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 3.0))
    FigureCanvasAgg(fig)
    ref, fast = fig.subplots(1, 2)
    for ax in (ref, fast):
        ax.semilogx([10.0 ** lo_exp, 10.0 ** (lo_exp + decades)], [0, 1])
        ax.grid(grid, which="both")
    plots._light_log_minor_ticks(fast)
    _draw(fig)
    assert _drawn_minor_locs(fast) == _drawn_minor_locs(ref)
    art = [a for a in fast.get_children() if isinstance(a, plots._LogMinorTicks)]
    if art:
        ref_tick = ref.xaxis.get_minor_ticks(1)[0]
        assert art[0].gridline.get_visible() == ref_tick.gridline.get_visible() == grid
        assert art[0].tick1line.get_markersize() == ref_tick.tick1line.get_markersize()
        assert art[0].tick1line.get_marker() == ref_tick.tick1line.get_marker()


@settings(max_examples=12, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(lo=st.floats(-1e3, 1e3), span=st.floats(1e-3, 1e4), log_x=st.booleans(), grid=st.booleans(),
       width=st.floats(2.0, 8.0))
def test_major_tick_lines_draw_matplotlibs_major_gridlines_and_marks(lo, span, log_x, grid, width, tmp_path_factory):
    """Two copies of an axes, one with matplotlib's major ticks drawing their gridlines and marks, one with
    plots._MajorTickLines drawing them: the same positions, styles and the same pixels (PNG bytes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tmp = tmp_path_factory.mktemp("major")
    pngs = []
    for fast in (False, True):
        fig = Figure(figsize=(width, 3.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.15, 0.15, 0.75, 0.75))
        x = np.array([10.0 ** (lo / 300.0), 10.0 ** (lo / 300.0 + 1 + np.log10(span))]) if log_x else \
            np.array([lo, lo + span])
        (ax.semilogx if log_x else ax.plot)(x, [lo, lo + span])
        if grid:
            ax.grid(True, lw=0.3, alpha=0.5)
        if fast:
            plots._light_major_tick_lines(ax)
            assert not ax.xaxis.get_major_ticks(1)[0].tick1line.get_visible()
        pngs.append(tmp / f"{fast}.png")
        plots.save_png(fig, pngs[-1])
        if fast:
            arts = {a.get_gid(): a for a in ax.get_children() if isinstance(a, plots._MajorTickLines)}
            assert set(arts) == {"major-tick-lines-x", "major-tick-lines-y"}
            assert arts["major-tick-lines-x"].gridline.get_visible() == grid
            for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
                drawn = [float(t.get_loc()) for t in axis._update_ticks() if t in axis.majorTicks]
                assert np.asarray(arts[f"major-tick-lines-{which}"].locs, float).tolist() == drawn
    assert pngs[0].read_bytes() == pngs[1].read_bytes()


@settings(max_examples=12, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(lo=st.floats(-1e4, 1e4), span=st.floats(1e-4, 1e5), log_x=st.booleans(), width=st.floats(2.0, 8.0))
def test_in_view_locator_draws_matplotlibs_ticks_and_labels(lo, span, log_x, width, tmp_path_factory):
    """An axes with its major locators cut to the view (plots._InViewLocator) against the same axes with
    matplotlib's: the same drawn tick locations and labels (offset text included), the same PNG bytes, and
    no Tick made for a location outside the view."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tmp = tmp_path_factory.mktemp("inview")
    out = []
    for fast in (False, True):
        fig = Figure(figsize=(width, 3.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.2, 0.15, 0.7, 0.75))
        x = np.array([10.0 ** (lo / 3000.0), 10.0 ** (lo / 3000.0 + 1 + np.log10(span) / 2)]) if log_x else \
            np.array([lo, lo + span])
        (ax.semilogx if log_x else ax.plot)(x, [lo, lo + span])
        if fast:
            plots._in_view_major_ticks(ax)
            assert isinstance(ax.xaxis.get_major_locator(), plots._InViewLocator)
        plots.save_png(fig, tmp / f"{fast}.png")
        drawn = []
        for axis in (ax.xaxis, ax.yaxis):
            ticks = [t for t in axis._update_ticks() if t in axis.majorTicks]
            drawn.append(([float(t.get_loc()) for t in ticks], [t.label1.get_text() for t in ticks],
                          axis.get_offset_text().get_text()))
            if fast:
                assert len(axis.majorTicks) == len(ticks)      # no Tick beyond the view
        out.append(drawn)
    assert out[0] == out[1]
    assert (tmp / "False.png").read_bytes() == (tmp / "True.png").read_bytes()
