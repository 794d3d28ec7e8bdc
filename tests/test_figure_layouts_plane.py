"""The fixed layouts of the s-plane figures (open loop with the Dutch-roll regions, and the design's), of
the design step figure and of the c.g. locus (issue 16, session 7: ``plots._grid_layout`` /
``plots._cg_layout``, margins from the texts measured once, instead of constrained layout / tight_layout;
the zeta rays in one Line2D; Tick objects only for the ticks in view) against the reference path
(``plots._FIXED_LAYOUTS = False``: the layout engines, as on main at 221bb31), for every bundled case, its
design and its c.g. pair as the report draws them.

What must hold for each figure (the picture says the same; bytes may change):
* nothing clipped: every text the Agg renderer draws lies inside the figure;
* no text over another text, no text over an axes other than its own, no two axes overlapping (tick labels
  of one axis that touch each other are allowed only where the reference's touch too: matplotlib's
  locator crowds a narrow zoom panel, e.g. 2h's "near the origin", with the same labels on main);
* the same texts drawn (every string: tick labels, titles, axis labels, legend, zeta labels), the same axis
  ranges and the same tick labels per axis as the reference;
* few pixels moved: the fraction of differing PNG pixels against the reference is printed and bounded.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fbwhq import plots  # noqa: E402
from fbwhq.analysis import analyse  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.design import design  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.model import list_cases, load_model  # noqa: E402

SEED = tuple(c["id"] for c in list_cases() if c["kind"] == "cases")
#: Largest fraction of PNG pixels allowed to differ from the reference. Most figures differ in none or a
#: few hundred pixels; where constrained layout spread equal-aspect panels differently, whole panels sit a
#: few pixels apart (2b's open-loop s-plane: its three panels 3-10 px further left, 0.104 of the pixels;
#: looked at: the same picture). The checks above decide "the same"; this bound catches a layout gone
#: wrong (panels of other sizes or places move most pixels).
MAX_MOVED = 0.15


@pytest.fixture(scope="module")
def cases():
    """{case: (analysis, Dutch-roll regions, closed-loop poles, responses)} as report/build.py draws them
    (the report's design call: ``design(model, target="level1", method="auto", cg_partner=...)``)."""
    from fbwhq.seed.cases import cg_partner

    spec = load_spec("mil-f-8785c")
    out = {}
    for cid in SEED:
        m = load_model(cid)
        a = analyse(m)
        g = grade(m, spec, analysis=a)
        regions = (plots.splane_regions(g.grades["dutch_roll"].bounds, "Dutch roll")
                   if "dutch_roll" in g.grades else None)
        d = design(m, target="level1", method="auto", cg_partner=cg_partner(m)).to_dict()
        cl = (d.get("closed_loop") or {}).get("modes") or {}
        closed = {k: np.array([complex(*e) for e in v["eigenvalues"]]) for k, v in cl.items()}
        out[cid] = (a, regions, closed, d.get("responses"), _cg_pair(cid, m))
    assert len(out) == 18
    return out


def _cg_pair(cid, m):
    """The c.g. locus' inputs as report/build.py gives them (``_case_pair``, ``_pair_points``), drawn once
    per pair (by its case of the smaller id); None otherwise."""
    from fbwhq.report.build import _pair_points
    from fbwhq.seed.cases import partner_id

    pid = partner_id(cid, list(SEED))
    if not pid or pid < cid:
        return None
    lo_m, hi_m = sorted((m, load_model(pid)), key=lambda x: x.condition.cg)
    d = hi_m.condition.cg - lo_m.condition.cg
    rng = (round(lo_m.condition.cg - 1.5 * d, 6), round(hi_m.condition.cg + 1.5 * d, 6))
    return lo_m, hi_m, _pair_points(lo_m, hi_m), rng


def _builders(cid, case):
    from fbwhq.report.build import _steps_figure

    a, regions, closed, resp, pair = case
    if pair is not None:
        yield "cg", lambda: plots.root_locus_cg_plot(*pair)
    yield "splane", lambda: plots.splane_plot(a, regions=regions, title=f"Case {cid}: open-loop poles")
    if len(closed):
        yield "design-splane", lambda: plots.splane_plot(
            a, closed, title=f"Case {cid}: open-loop (×) and closed-loop (○) poles")
    if resp:
        yield "design-steps", lambda: _steps_figure(plots, resp)


def _drawn(fig):
    """(PNG pixels, [(text artist, its window extent)] of every non-empty text the Agg renderer drew)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from PIL import Image

    seen = []
    real = RendererAgg.draw_text

    def spy(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if mtext is not None and s.strip():
            seen.append(mtext)
        return real(self, gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    with tempfile.TemporaryDirectory() as tmp:
        RendererAgg.draw_text = spy
        try:
            png = plots.save_figure(fig, Path(tmp) / "f.png", svg=False)[0]
        finally:
            RendererAgg.draw_text = real
        pixels = np.asarray(Image.open(png).convert("RGB"))
    renderer = fig.canvas.get_renderer()
    return pixels, [(t, t.get_window_extent(renderer)) for t in seen]


def _ticks(fig):
    """Per axes: view limits and the (location, label) of the major ticks in view, x and y."""
    out = []
    for ax in fig.axes:
        row = [ax.get_xlim(), ax.get_ylim()]
        for axis in (ax.xaxis, ax.yaxis):
            locs = np.asarray(axis.get_majorticklocs(), float)
            labels = axis.major.formatter.format_ticks(locs)
            lo, hi = sorted(axis.get_view_interval())
            tol = 1e-10 * (hi - lo)
            row.append(tuple((round(float(v), 12), s) for v, s in zip(locs, labels) if lo - tol <= v <= hi + tol))
        out.append(tuple(row))
    return out


def _overlap(a, b, slack=0.5) -> bool:
    return (min(a.x1, b.x1) - max(a.x0, b.x0) > slack) and (min(a.y1, b.y1) - max(a.y0, b.y0) > slack)


def _tick_axis(fig):
    """{id of a tick label: its axis} (matplotlib's Ticks' labels, and those an axis drew without Ticks:
    ``plots._tick_free_texts``)."""
    return {id(t): axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)
            for t in [t.label1 for t in axis.majorTicks] + plots._tick_free_texts(axis)}


def _layout_faults(fig, texts, crowded=None) -> list[str]:
    """Clipped texts, texts over texts or over an axes not their own, overlapping axes. Neighbouring tick
    labels of one axis that touch (matplotlib's locator crowds narrow panels: the same labels on main) are
    put into ``crowded`` instead, when it is given."""
    faults = []
    W, H = fig.bbox.width, fig.bbox.height
    of_axis = _tick_axis(fig)
    for t, bb in texts:
        if bb.x0 < -0.5 or bb.y0 < -0.5 or bb.x1 > W + 0.5 or bb.y1 > H + 0.5:
            faults.append(f"clipped: {t.get_text()!r} {bb.bounds}")
    for (t1, b1), (t2, b2) in itertools.combinations(texts, 2):
        if _overlap(b1, b2):
            a1, a2 = of_axis.get(id(t1)), of_axis.get(id(t2))
            same_axis = a1 is not None and a1 is a2
            (crowded if same_axis and crowded is not None else faults).append(
                f"text over text: {t1.get_text()!r} / {t2.get_text()!r}")
    boxes = [ax.bbox for ax in fig.axes]
    for t, bb in texts:
        for ax, box in zip(fig.axes, boxes):
            if ax is not t.axes and _overlap(bb, box):
                faults.append(f"text over another axes: {t.get_text()!r} over {ax.get_title()!r}")
    for (a1, b1), (a2, b2) in itertools.combinations(zip(fig.axes, boxes), 2):
        if _overlap(b1, b2):
            faults.append(f"axes overlap: {a1.get_title()!r} / {a2.get_title()!r}")
    return faults


def test_fixed_layouts_keep_the_picture_on_every_bundled_design(cases, monkeypatch):
    moved, crowding = {}, {}
    for cid, case in cases.items():
        for kind, build in _builders(cid, case):
            new = build()
            assert new.get_layout_engine() is None, (cid, kind)        # laid out by _grid_layout
            px_new, t_new = _drawn(new)
            with monkeypatch.context() as m:
                m.setattr(plots, "_FIXED_LAYOUTS", False)
                ref = build()
                px_ref, t_ref = _drawn(ref)
            assert len(t_new) >= 20, (cid, kind)                       # the spy sees the texts
            crowded_new, crowded_ref = [], []
            assert _layout_faults(new, t_new, crowded_new) == [], (cid, kind)
            _layout_faults(ref, t_ref, crowded_ref)
            assert set(crowded_new) <= set(crowded_ref), (cid, kind)      # tick crowding only where main has it
            if crowded_ref:
                crowding[(cid, kind)] = crowded_ref
            assert sorted(t.get_text() for t, _ in t_new) == sorted(t.get_text() for t, _ in t_ref), (cid, kind)
            assert _ticks(new) == _ticks(ref), (cid, kind)
            assert px_new.shape == px_ref.shape, (cid, kind)
            moved[(cid, kind)] = float((np.abs(px_new.astype(int) - px_ref.astype(int)).sum(-1) > 0).mean())
    print("fraction of PNG pixels differing from the reference layout: "
          + ", ".join(f"{c} {k} {v:.4f}" for (c, k), v in moved.items() if v))
    print("tick labels touching on main and here (matplotlib's locator on a narrow panel): "
          + "; ".join(f"{c} {k}: {len(v)}" for (c, k), v in crowding.items()))
    assert len(moved) == 3 * 18 + 8
    assert max(moved.values()) <= MAX_MOVED, max(moved.items(), key=lambda kv: kv[1])


def test_the_fault_check_sees_faults(cases):
    """The checks above can fail: a text moved onto another, and an axes moved onto its neighbour."""
    a, regions, _, _, _ = cases["2e"]
    fig = plots.splane_plot(a, regions=regions)
    _, texts = _drawn(fig)
    assert _layout_faults(fig, texts) == []
    ax0, ax1 = fig.axes[:2]
    ax1.set_position(ax0.get_position())
    ax0.title.set_text(ax0.get_xlabel())
    ax0.title.set_position((0.5, -0.2))
    _, texts = _drawn(fig)
    faults = _layout_faults(fig, texts)
    assert any(f.startswith("axes overlap") for f in faults)
    assert any(f.startswith("text over") for f in faults)


def test_in_view_ticks_format_as_all_locations():
    """:class:`plots._AllLocsFormatter` labels the kept ticks as the wrapped formatter labels them among all
    the wrapped locator's locations (decimals, offset), on axes where ticks fall outside the view."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    outside = 0
    for lims in ((-0.013, 0.0071), (1000.23, 1000.97), (-15.3, 2.1), (0.0, 21.0), (-1e-5, 3e-5),
                 (123456.7, 123459.1)):
        fig = Figure()
        FigureCanvasAgg(fig)
        ref_ax, ax = fig.add_subplot(211), fig.add_subplot(212)
        for x in (ref_ax, ax):
            x.set_xlim(*lims)
            x.set_ylim(*lims)
        plots._ticks_in_view(ax)
        assert isinstance(ax.xaxis.get_major_locator(), plots._InViewLocator)
        fig.canvas.draw()
        for r, n in zip((ref_ax.xaxis, ref_ax.yaxis), (ax.xaxis, ax.yaxis)):
            lo, hi = sorted(r.get_view_interval())
            full = np.asarray(r.get_majorticklocs(), float)
            outside += int(np.any((full < lo) | (full > hi)))
            want = [(v, s) for v, s in zip(full, r.major.formatter.format_ticks(full)) if lo <= v <= hi]
            kept = np.asarray(n.get_majorticklocs(), float)
            got = list(zip(kept, n.major.formatter.format_ticks(kept)))
            assert [(round(v, 12), s) for v, s in got if lo <= v <= hi] == [(round(v, 12), s) for v, s in want]
            assert n.major.formatter.get_offset() == r.major.formatter.get_offset()
            assert len(n.majorTicks) <= len(r.majorTicks)
    assert outside >= 8             # (ticks outside the view on most axes: the wrapper had some to drop)


def test_tick_free_axes_draw_the_same_png_and_svg_on_every_bundled_design(cases, monkeypatch):
    """Session 8: the plane figures' axes draw their ticks without Tick objects (``plots._TickFreeAxis``):
    the same PNG bytes as matplotlib's Ticks (``plots._TICK_FREE = False``, the reference path), the same
    SVG texts (strings, places, widths) and paths, for every figure of every bundled case; the figure
    makes at most one (template) Tick per axis where matplotlib makes one per tick."""
    import re

    def texts_and_paths(svg: str):
        """The SVG's texts, its path pieces (each subpath with its path's style) and marker uses, ids dropped
        (matplotlib draws each tick's gridline as its own path, the tick-free axis all of them as one)."""
        svg = re.sub(r'(clip-path="url\(#|xlink:href="#|id=")[^")]*', r"\1", svg)
        pieces = sorted((p.strip(), style) for d, style in re.findall(r'<path d="([^"]*)"([^>]*)>', svg)
                        for p in re.split(r"(?=M )", d) if p.strip())
        return (sorted(re.findall(r"<text[^>]*>[^<]*</text>", svg)), pieces, sorted(re.findall(r"<use [^>]*>", svg)))

    n = fewer = 0
    for cid, case in cases.items():
        for kind, build in _builders(cid, case):
            out = {}
            for on in (True, False):
                with monkeypatch.context() as m, tempfile.TemporaryDirectory() as tmp:
                    m.setattr(plots, "_TICK_FREE", on)
                    fig = build()
                    png, svg = plots.save_figure(fig, Path(tmp) / "f.png")
                    ticks = sum(len(ax.xaxis.majorTicks) + len(ax.yaxis.majorTicks) for ax in fig.axes)
                    out[on] = (png.read_bytes(), texts_and_paths(svg.read_text()), ticks, len(fig.axes))
            assert out[True][0] == out[False][0], (cid, kind)
            assert out[True][1] == out[False][1], (cid, kind)
            assert out[True][2] <= 2 * out[True][3], (cid, kind)         # the template ticks only
            fewer += out[True][2] < out[False][2]
            n += 1
    assert n == 3 * 18 + 8 and fewer == n
