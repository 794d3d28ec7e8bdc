"""The plane figures' cheaper legends and c.g. locus (issue 16, session 9) against their reference paths, on
every bundled case as the campaign draws it (robust designs, c.g. pairs):

* :class:`fbwhq.plots._OnceLegend` (each legend box's layout worked out once per drawing or measurement,
  :func:`fbwhq.plots._boxes_once`) against matplotlib's Legend (``plots._ONCE_LEGENDS = False``): the same
  PNG and SVG bytes for the open-loop and design s-planes, the design step figures and the c.g. loci;
* :func:`fbwhq.plots._unclip_inside` (the c.g. locus scatter drawn unclipped where every marker lies inside
  the axes) against the clipped scatter (``plots._UNCLIP_INSIDE = False``): the same PNG bytes; the SVG the
  same once the reference's per-marker clip groups inside the locus group are taken out;
* a zoomed s-plane panel leaves out the pole groups wholly outside its limits (:func:`fbwhq.plots._far_outside`)
  against every group in every panel (``plots._SKIP_OUTSIDE = False``): the same PNG bytes;
* the checks can fail: a legend memo that handed out a stale box (a text changed between two drawings), a
  locus with a marker outside the axes, a left-out group that would show are caught below.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fbwhq import plots  # noqa: E402
from fbwhq.analysis import analyse  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.model import load_model  # noqa: E402

from conftest import SEED_CASES  # noqa: E402


@pytest.fixture(scope="module")
def jobs(campaign_designs):
    """[(kind, name, build)] of the four figure kinds as src/fbwhq/report/build.py draws them for the campaign
    (the s-plane with the Dutch-roll regions, the design's s-plane and step responses, one c.g. locus per pair)."""
    from fbwhq.report import build
    from fbwhq.seed.cases import partner_id

    spec = load_spec("mil-f-8785c")
    models = {cid: load_model(cid) for cid in SEED_CASES}
    out = []
    for cid in SEED_CASES:
        m = models[cid]
        a = analyse(m)
        g = grade(m, spec, analysis=a)
        regions = plots.splane_regions(g.grades["dutch_roll"].bounds, "Dutch roll") if "dutch_roll" in g.grades else None
        out.append(("splane", cid, lambda a=a, r=regions, cid=cid:
                    plots.splane_plot(a, regions=r, title=f"Case {cid}: open-loop poles")))
        d = campaign_designs[cid]
        cl = (d.get("closed_loop") or {}).get("modes") or {}
        closed = {k: np.array([complex(*e) for e in v["eigenvalues"]]) for k, v in cl.items()}
        out.append(("design-splane", cid, lambda a=a, cl=closed, cid=cid: plots.splane_plot(
            a, cl, title=f"Case {cid}: open-loop (×) and closed-loop (○) poles")))
        if d.get("responses"):
            out.append(("design-steps", cid, lambda r=d["responses"]: build._steps_figure(plots, r)))
        pid = partner_id(cid, list(SEED_CASES))
        if pid and pid > cid:
            lo_m, hi_m = sorted((m, models[pid]), key=lambda x: x.condition.cg)
            dx = hi_m.condition.cg - lo_m.condition.cg
            rng = (round(lo_m.condition.cg - 1.5 * dx, 6), round(hi_m.condition.cg + 1.5 * dx, 6))
            pts = build._pair_points(lo_m, hi_m)
            out.append(("cg", cid, lambda lo_m=lo_m, hi_m=hi_m, pts=pts, rng=rng:
                        plots.root_locus_cg_plot(lo_m, hi_m, pts, rng)))
    kinds = {k for k, _, _ in out}
    assert kinds == {"splane", "design-splane", "design-steps", "cg"}
    assert sum(k == "cg" for k, _, _ in out) == 8
    return out


def _saved(fig, path):
    plots.save_figure(fig, path)
    return path.read_bytes(), path.with_suffix(".svg").read_text(encoding="utf-8")


_LOCUS_CLIP = re.compile(r'<g clip-path="url\(#[^"]+\)">\s*(<use [^>]*/>)\s*</g>')


def _without_locus_clips(svg: str) -> str:
    """The SVG with the per-marker clip groups of the locus group (``<g id="locus">``) taken out, and the
    indentation of every line dropped (the markers move one level up)."""
    i = svg.find('<g id="locus">')
    if i >= 0:
        j = svg.index("</defs>", i)
        k = svg.index("\n   </g>", j)
        svg = svg[:i] + _LOCUS_CLIP.sub(r"\1", svg[i:k]) + svg[k:]
    return re.sub(r"\n\s+", "\n", svg)


def _pole_lines(fig) -> list:
    return [(i, ln.get_gid(), ln.get_label(), tuple(ln.get_xdata()), tuple(ln.get_ydata()))
            for i, ax in enumerate(fig.axes) for ln in ax.get_lines() if ln.get_gid() in ("open-loop poles",
                                                                                         "closed-loop poles")]


def test_once_legends_unclipped_locus_and_skipped_poles_same_bytes_as_the_reference(jobs, tmp_path, monkeypatch):
    """Every figure of the four kinds over the 18 cases: PNG bytes equal to the reference path's (matplotlib's
    Legend, the clipped locus, every pole group in every panel); SVG bytes equal to those with matplotlib's
    Legend alone (the other two switches on: the legends change nothing in the SVG), the c.g. loci's equal
    once the locus' clip groups are taken out; every c.g. locus drawn unclipped, every legend a
    :class:`plots._OnceLegend`; the pole groups left out of a zoom panel are the reference's that lie
    wholly outside its limits, and some are left out (the check can fail)."""
    from matplotlib.legend import Legend

    n = skipped = 0
    for kind, cid, build in jobs:
        with monkeypatch.context() as mp:
            mp.setattr(plots, "_ONCE_LEGENDS", False)
            mp.setattr(plots, "_UNCLIP_INSIDE", False)
            mp.setattr(plots, "_SKIP_OUTSIDE", False)
            ref = build()
            assert all(type(x) is Legend for x in ref.findobj(Legend))
            png0, svg0 = _saved(ref, tmp_path / f"ref-{kind}-{cid}.png")
        with monkeypatch.context() as mp:
            mp.setattr(plots, "_ONCE_LEGENDS", False)
            png_l, svg_l = _saved(build(), tmp_path / f"leg-{kind}-{cid}.png")
        new = build()
        legends = new.findobj(Legend)
        assert legends and all(type(x) is plots._OnceLegend for x in legends), (kind, cid)
        png1, svg1 = _saved(new, tmp_path / f"new-{kind}-{cid}.png")
        assert png0 == png1 == png_l, (kind, cid)
        assert svg_l == svg1, (kind, cid)
        if kind == "cg":
            (locus,) = [c for c in new.axes[0].collections if c.get_gid() == "locus"]
            assert not locus.get_clip_on(), cid
            assert svg0 != svg1 and len(svg1) < 0.85 * len(svg0), cid      # the clip groups are gone ...
            assert _without_locus_clips(svg0) == _without_locus_clips(svg1), cid   # ... and nothing else changed
        if kind.endswith("splane"):
            have, want = _pole_lines(new), _pole_lines(ref)
            assert set(have) <= set(want) and [x for x in want if x in have] == have, (kind, cid)
            for i, _, _, xs, ys in set(want) - set(have):
                assert i > 0, (kind, cid)                            # never in the first panel (every pole)
                (x0, x1), (y0, y1) = new.axes[i].get_xlim(), new.axes[i].get_ylim()
                z = np.asarray(xs) + 1j * np.asarray(ys)
                assert plots._far_outside(z, (x0, x1, y0, y1)), (kind, cid)
                skipped += 1
            if set(want) == set(have):
                assert svg0 == svg1, (kind, cid)
        n += 1
    assert n == len(jobs) >= 60
    assert skipped >= 50


def test_far_outside_margin_is_clear_of_the_markers(jobs):
    """The margin of :func:`plots._far_outside` (a quarter of the larger span) is, in every zoom panel drawn,
    more than twice a pole marker's reach in pixels ((8/2 + 1.8/2) pt)."""
    seen = 0
    for kind, cid, build in jobs:
        if not kind.endswith("splane"):
            continue
        fig = build()
        for ax in fig.axes[1:]:
            ax.apply_aspect()
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            m = 0.25 * max(x1 - x0, y1 - y0)
            px = abs(ax.transData.transform((m, 0.0))[0] - ax.transData.transform((0.0, 0.0))[0])
            assert px > 2 * (8 / 2 + 1.8 / 2) * fig.dpi / 72.0, (kind, cid, px)
            seen += 1
    assert seen >= 36


def test_boxes_once_answers_are_the_boxes_own_and_end_with_the_drawing():
    """Inside :func:`plots._boxes_once` each box answers what matplotlib's method answers (copies: a caller
    that changes the answer changes no later one); outside, the methods are the class's again, so a text
    changed between two drawings is measured anew (a memo kept across drawings would give the old box)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], "o-", label="a line")
    ax.plot([0, 1], [1, 0], "s", label="markers, a longer label")
    leg = plots._once_legend(ax.legend())
    assert type(leg) is plots._OnceLegend
    r = fig.canvas.get_renderer()
    boxes = plots._offset_boxes(leg._legend_box)
    assert len(boxes) >= 8
    want = [b.get_bbox(r).bounds for b in boxes]
    with plots._boxes_once(leg._legend_box, r):
        got = [b.get_bbox(r) for b in boxes]
        assert [g.bounds for g in got] == want
        got[0].x1 += 100.0                                         # a caller changing its copy ...
        assert boxes[0].get_bbox(r).bounds == want[0]              # ... changes no later answer
    assert all("get_bbox" not in vars(b) and "_get_bbox_and_child_offsets" not in vars(b) for b in boxes)
    before = leg.get_window_extent(r).width
    leg.get_texts()[1].set_text("markers, a much much longer label than before")
    after = leg.get_window_extent(r).width
    assert after > before + 20                                     # measured anew, not the memo of the first
    ref = Figure(figsize=(4, 3))
    FigureCanvasAgg(ref)
    ax2 = ref.add_subplot()
    ax2.plot([0, 1], [0, 1], "o-", label="a line")
    ax2.plot([0, 1], [1, 0], "s", label="markers, a much much longer label than before")
    assert after == ax2.legend().get_window_extent(ref.canvas.get_renderer()).width


def test_unclip_inside_only_when_every_marker_is_inside():
    """A scatter with a marker at (or over) the axes edge stays clipped; one well inside is drawn unclipped
    with the same PNG bytes."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def scatter(xlim):
        fig = Figure(figsize=(3, 3), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        sc = ax.scatter([0.0, 0.5, 1.0], [0.0, 0.5, 1.0], c=[0.0, 0.5, 1.0], s=30, lw=0)
        ax.set_xlim(*xlim)
        ax.set_ylim(-0.1, 1.1)
        return fig, sc

    fig, sc = scatter((0.0, 1.1))                      # the first marker centred on the left edge
    assert not plots._unclip_inside(sc) and sc.get_clip_on()
    fig, sc = scatter((-0.1, 1.1))
    ref, _ = scatter((-0.1, 1.1))
    assert plots._unclip_inside(sc) and not sc.get_clip_on()
    png = []
    for f in (ref, fig):
        buf = io.BytesIO()
        f.savefig(buf, format="png")
        png.append(buf.getvalue())
    assert png[0] == png[1]
