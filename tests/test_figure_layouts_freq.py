"""The frequency-domain figures of every designed page (loop Bode/Nichols, LOES fit, pitch bandwidth) on all 18
bundled cases, designed as the campaign designs them (``fbwhq report --all --design``: robust, the c.g. partner),
laid out the fast way (``plots._constrained_grid`` on ``plots._grid_layout``: constrained layout's grid from the
texts the axes will draw, no tight boxes, no layout engine; the major ticks' lines drawn by
``plots._MajorTickLines``; Ticks made only for the view, ``plots._InViewLocator``) and checked as pictures:

* nothing clipped: every text drawn lies inside the canvas;
* no text over another text, no text over an axes other than its own, no two axes' decorations overlapping;
* the fast layout measures no ``Axes.get_tightbbox`` (the layout is made from the texts, not from tight boxes);
* the picture says what main's says (221bb31: constrained layout run once, ``plots._freeze``, and the ticks
  drawing their own lines; the reference, recreated by switching the three fast paths off): the same curves and markers (gid data), axis ranges, tick labels
  and texts; every axes within a pixel of its place there; the fraction of differing PNG pixels small (a panel
  one pixel elsewhere differs along its lines and labels: a few per cent at most).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.axes import Axes  # noqa: E402

from fbwhq import plots  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.model import load_model  # noqa: E402
from fbwhq.report import campaign  # noqa: E402

CASES = ["1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j",
         "2a", "2b", "2c", "2d", "2e", "2f", "2g", "2h"]
KINDS = ("loops", "loes", "bandwidth")
#: the largest fraction of PNG pixels allowed to differ from main's figure (seen on the 18 cases: loops <= 3.2 %,
#: LOES <= 1 %, bandwidth 0)
MAX_DIFFERING = 0.05


@pytest.fixture(scope="module")
def designs(campaign_designs):
    """The 18 designs as the campaign makes them (tests/conftest.py)."""
    assert list(campaign_designs) == CASES
    return campaign_designs


from fbwhq.report.build import _tau_limits  # noqa: E402  (as the report marks the LOES fits)


def _make(kind, cid, d):   # the report's calls (report.build: _run_design, _equivalent_figures)
    eq = d.get("equivalent") or {}
    if kind == "loes":
        return plots.loes_fit_plot(eq.get("fits") or {}, title=f"Case {cid} design: equivalent low-order systems",
                                   tau_limits=_tau_limits(eq))
    if kind == "bandwidth":
        return plots.bandwidth_plot(eq["bandwidth"], load_spec("mil-std-1797a"), d.get("category"),
                                    aircraft_class=d.get("class"))
    return plots.loop_plots(d, title=f"Case {cid}: loops broken at the actuator inputs")


def _drawn_texts(fig, monkeypatch):
    """Draw ``fig`` (Agg) and return (renderer, every Text drawn with a visible, non-empty string)."""
    from matplotlib.text import Text

    drawn = []
    orig = Text.draw

    def draw(self, renderer):
        if self.get_visible() and self.get_text():
            drawn.append(self)
        return orig(self, renderer)

    with monkeypatch.context() as m:
        m.setattr(Text, "draw", draw)
        fig.canvas.draw()
    return fig.canvas.get_renderer(), drawn


def _owner(text, boxes):
    """The axes a text belongs to: its own, else the one whose box holds its centre (a legend's), else None."""
    if text.axes is not None:
        return text.axes
    bb = text.get_window_extent()
    cx, cy = (bb.x0 + bb.x1) / 2, (bb.y0 + bb.y1) / 2
    for ax, box in boxes:
        if box.x0 <= cx <= box.x1 and box.y0 <= cy <= box.y1:
            return ax
    return None


def _apart(a, b, tol=0.5) -> bool:
    return a.x1 <= b.x0 + tol or b.x1 <= a.x0 + tol or a.y1 <= b.y0 + tol or b.y1 <= a.y0 + tol


def layout_problems(fig, monkeypatch) -> list[str]:
    """What is clipped or overlaps in ``fig`` as drawn (empty: nothing)."""
    r, texts = _drawn_texts(fig, monkeypatch)
    W, H = fig.bbox.width, fig.bbox.height
    boxes = [(ax, ax.bbox) for ax in fig.axes]
    out = []
    ext = [(t, t.get_window_extent(r)) for t in texts]
    for t, bb in ext:
        if bb.x0 < -0.5 or bb.y0 < -0.5 or bb.x1 > W + 0.5 or bb.y1 > H + 0.5:
            out.append(f"clipped: {t.get_text()!r} at {bb.bounds}")
        own = _owner(t, boxes)
        for ax, box in boxes:
            if ax is not own and not _apart(bb, box):
                out.append(f"text {t.get_text()!r} over another axes ({ax.get_title()!r})")
    for i, (t, a) in enumerate(ext):
        for u, b in ext[i + 1:]:
            if not _apart(a, b):
                out.append(f"text {t.get_text()!r} over text {u.get_text()!r}")
    tight = [ax.get_tightbbox(r, for_layout_only=True) for ax in fig.axes]
    for i, a in enumerate(tight):
        for b in tight[i + 1:]:
            if not _apart(a, b):
                out.append(f"axes decorations overlap: {a.bounds} {b.bounds}")
    return out


def _drawn_labels(axis):
    """The labels of the major ticks the axis draws (those in its view), and its offset text."""
    return ([t.label1.get_text() for t in axis._update_ticks() if t in axis.majorTicks and t.label1.get_visible()],
            axis.get_offset_text().get_text())


def _said(fig):
    """What the figure says: per axes the curves and markers (gid data), ranges, tick labels and texts."""
    out = []
    for ax in fig.axes:
        gids = []
        for a in ax.get_children():
            if a.get_gid() in ("hos", "loes", "loop-curve", "gain-margin", "phase-margin", "boundary", "case"):
                gids.append((a.get_gid(), np.asarray(a.get_xdata(), float).tolist(),
                             np.asarray(a.get_ydata(), float).tolist()))
            elif a.get_gid() == "muad":
                gids.append(("muad", [np.asarray(p.vertices).tolist() for p in a.get_paths()]))
        out.append((gids, ax.get_xlim(), ax.get_ylim(),
                     _drawn_labels(ax.xaxis), _drawn_labels(ax.yaxis),
                     ax.get_title(), ax.get_xlabel(), ax.get_ylabel(),
                     sorted(t.get_text() for t in ax.texts)))
    return out, sorted(t.get_text() for t in fig.texts)


def _png_pixels(fig, path):
    from PIL import Image

    plots.save_png(fig, path)
    return np.asarray(Image.open(path))


@pytest.mark.parametrize("kind", KINDS)
def test_every_designed_case_laid_out_unclipped_apart_and_saying_what_main_says(kind, designs, monkeypatch,
                                                                                tmp_path):
    seen = {}
    for cid in CASES:
        d = designs[cid]
        with monkeypatch.context() as m:      # main's figure: ticks drawing their own lines, constrained layout once
            m.setattr(plots, "_FIXED_LAYOUTS", False)   # constrained layout once (plots._freeze): the reference path
            m.setattr(plots, "_light_major_tick_lines", lambda *axes: None)
            m.setattr(plots, "_in_view_major_ticks", lambda *axes: None)
            m.setattr(plots, "_TICK_FREE", False)          # matplotlib's Ticks (session 9: the axes are tick-free)
            m.setattr(plots, "_COPIED_FIGURES", False)     # the figure and its axes made anew
            ref = _make(kind, cid, d)
        with monkeypatch.context() as m:      # the fast layout measures no tight box (no Tick objects for it)
            tight = []
            orig = Axes.get_tightbbox
            m.setattr(Axes, "get_tightbbox", lambda self, *a, **kw: tight.append(self) or orig(self, *a, **kw))
            fast = _make(kind, cid, d)
        assert not tight, cid
        assert plots._is_placeholder(ref) and plots._is_placeholder(fast)   # both saved without a layout
        problems = layout_problems(fast, monkeypatch)
        assert not problems, (cid, problems[:5])
        assert _said(fast) == _said(ref), cid
        w, h = fast.bbox.width, fast.bbox.height
        for a, b in zip(fast.axes, ref.axes, strict=True):
            np.testing.assert_allclose(np.array(a.get_position().bounds) * [w, h, w, h],
                                       np.array(b.get_position().bounds) * [w, h, w, h], rtol=0, atol=1.5,
                                       err_msg=cid)
        x, y = _png_pixels(fast, tmp_path / "fast.png"), _png_pixels(ref, tmp_path / "ref.png")
        assert x.shape == y.shape, cid
        seen[cid] = float((x != y).any(axis=-1).mean())
    assert max(seen.values()) <= MAX_DIFFERING, seen
    print(f"\n{kind}: differing PNG pixels against main's layout:",
          ", ".join(f"{c} {100 * v:.2f} %" for c, v in seen.items()))


def test_the_checks_can_fail(monkeypatch):
    """layout_problems finds a clipped title, a text over another axes and overlapping axes (so the test above
    can fail)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 3.0), dpi=100)
    FigureCanvasAgg(fig)
    a = fig.add_axes((0.1, 0.1, 0.5, 0.8))
    b = fig.add_axes((0.45, 0.1, 0.5, 0.8))           # overlaps a
    a.set_title("a title much too long for this small figure to hold at this size")
    b.set_ylabel("over a")
    found = layout_problems(fig, monkeypatch)
    assert any(p.startswith("clipped") for p in found)
    assert any("over another axes" in p for p in found)
    assert any(p.startswith("axes decorations overlap") for p in found)


# --------------------------------------------------------------------------- the one layout helper's measurements

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _axes(log_x, lo, span, width, minor_on=True):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 3.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.15, 0.2, 0.8, 0.7))
    if log_x:
        ax.set_xscale("log")
        ax.set_xlim(10.0 ** lo, 10.0 ** (lo + span))
    else:
        ax.set_xlim(lo, lo + span)
    ax.set_ylim(-span * 7.0, span * 13.0)
    if minor_on and not log_x:
        ax.minorticks_on()
    return fig, ax


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(log_x=st.booleans(), lo=st.floats(-3.0, 2.0), span=st.floats(0.3, 5.0), width=st.floats(2.5, 9.0),
       minor_on=st.booleans())
def test_tick_labels_drawn_are_the_labels_matplotlib_draws_where_it_draws_them(log_x, lo, span, width, minor_on):
    """plots._tick_labels_drawn (locators and formatters called without Tick objects) against the axis' own drawing
    (``Axis._update_ticks``, the ticks' label1 texts and their x / y positions in pixels), major and minor, log axes
    with labelled minor ticks (a decade or less) and linear axes with minor ticks on: the same labels at the same
    places, the minor locations on a major one left out as matplotlib leaves them out."""
    fig, ax = _axes(log_x, lo, span, width, minor_on)
    fig.canvas.draw()
    for axis in (ax.xaxis, ax.yaxis):
        ticks = axis._update_ticks()
        want = []
        for t in ticks:
            if t.label1.get_visible() and t.label1.get_text():
                x, y = ax.transData.transform((t.get_loc(), 1.0) if axis is ax.xaxis else (1.0, t.get_loc()))
                want.append((round(float(x if axis is ax.xaxis else y), 6), t.label1.get_text()))
        got, offset = plots._tick_labels_drawn(axis)
        assert [(round(p, 6), s) for p, s in got] == want
        assert offset == axis.major.formatter.get_offset()


@settings(max_examples=25, deadline=None)
@given(s=st.text(st.sampled_from("0123456789abcdefxyzABCXYZ −+.,:;()[]/°ωζτθαβ_^"), min_size=1, max_size=14),
       size=st.sampled_from([6.5, 7.0, 8.0, 9.5, 10.0]), rotation=st.sampled_from([0.0, 90.0]),
       va=st.sampled_from(["center_baseline", "center", "top", "baseline"]))
def test_measured_text_boxes_are_matplotlibs_and_kept_across_figures(s, size, rotation, va):
    """plots._measurer's sizes and boxes (kept across figures, plots._MEASURED) against a fresh Text's window extent
    on a new figure's renderer: the same to float precision, from the memo as on first measurement."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.text import Text
    from matplotlib.transforms import IdentityTransform

    s = s.replace("$", "")
    if not s.strip():
        return
    for _ in range(2):                       # (the second figure reads the kept sizes)
        fig = Figure(figsize=(4.0, 3.0), dpi=100)
        FigureCanvasAgg(fig)
        r = fig.canvas.get_renderer()
        t = fig.text(0.3, 0.4, s, fontsize=size, rotation=rotation, va=va)
        measure = plots._measurer(fig, r)
        bb = t.get_window_extent(r)
        np.testing.assert_allclose(measure(t), (bb.width, bb.height), rtol=0, atol=1e-9)
        ref = Text(0, 0, s, fontsize=size, rotation=rotation, va=va, transform=IdentityTransform())
        ref.set_figure(fig)
        e = ref.get_window_extent(r)
        np.testing.assert_allclose(measure.extent(t, s), (e.x0, e.x1, e.y0, e.y1), rtol=0, atol=1e-9)
