"""The cheaper s-plane, step, ladder, Dutch-roll plane, CAP and c.g.-locus figures (issue 16) against
their reference paths: the same artists (markers, points, labels), the same PNG bytes, nothing
outside the figure, and the same bytes on a second draw.

Reference paths, kept beside the fast ones:
* s-plane level regions: :func:`fbwhq.plots._met` per region and bound (the old loop, written out
  here as ``_regions_reference``) against :func:`fbwhq.plots._bound_masks` (each distinct bound once
  on one derived grid), on the bundled cases and on hypothesis-drawn bounds;
* the Dutch-roll level map: the grader with margins (the old call) against without;
* the layout frozen at build (:func:`fbwhq.plots._freeze`, the c.g. locus' own freeze): the same
  function with the freeze disabled, so that ``save_figure`` lays the figure out again for each
  format as it did before; the PNG bytes must be equal (the SVG is laid out with the Agg text
  metrics now, as the s-plane already was: sub-point moves, not compared byte for byte);
* the design step figure: the old block of src/fbwhq/report/build.py, verbatim below, against
  :func:`fbwhq.report.build._steps_figure`.
"""

from __future__ import annotations

import math

import io

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from hypothesis import given, settings, strategies as st  # noqa: E402

from fbwhq import plots  # noqa: E402
from fbwhq.analysis import analyse  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.manoeuvre import manoeuvre_points  # noqa: E402
from fbwhq.model import list_cases, load_model  # noqa: E402

SEED = tuple(c["id"] for c in list_cases() if c["kind"] == "cases")


@pytest.fixture(scope="module")
def spec():
    return load_spec("mil-f-8785c")


@pytest.fixture(scope="module")
def graded(spec):
    out = {}
    for cid in SEED:
        m = load_model(cid)
        a = analyse(m)
        out[cid] = (m, a, grade(m, spec, analysis=a))
    return out


# --------------------------------------------------------------------------- reference paths

def _regions_reference(regions, zeta, wn):
    """The old _draw_regions loop: one :func:`plots._met` per region and bound."""
    out = []
    for reg in sorted(regions, key=lambda r: -r.get("level", 3)):
        mask = np.ones(np.shape(zeta), dtype=bool)
        for bd in reg.get("bounds", ()):
            mask &= plots._met(bd, zeta, wn)
        out.append(mask)
    return out


def _regions_fast(regions, zeta, wn):
    met = plots._bound_masks(regions, zeta, wn)
    out = []
    for reg in sorted(regions, key=lambda r: -r.get("level", 3)):
        mask = np.ones(np.shape(zeta), dtype=bool)
        for bd in reg.get("bounds", ()):
            mask &= met[plots._bound_key(bd)]
        out.append(mask)
    return out


def _grid(box, n=121):
    X, Y = np.meshgrid(np.linspace(box[0], box[1], n), np.linspace(box[2], box[3], n))
    wn = np.hypot(X, Y)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(wn > 0, -X / wn, 0.0)
    return zeta, wn


def _old_steps_figure(resp):
    """src/fbwhq/report/build.py's step-figure block before issue 16's session 5, verbatim."""
    from matplotlib.figure import Figure

    chans = list(resp.values())
    fig = Figure(figsize=(7.0, 2.6 * len(chans)))
    axs = np.atleast_1d(fig.subplots(len(chans), 1))
    for ax, ch in zip(axs, chans):
        pair = {f"open loop{'' if ch['open']['stable'] else ' (unstable)'}": (ch["t"], ch["open"]["y"]),
                "closed loop": (ch["t"], ch["closed"]["y"])}
        plots.step_plot(pair, ax=ax, ylabel=ch["label"].split(" to ")[0] + " per rad", title=ch["label"])
    fig.tight_layout()
    return fig


def _responses():
    """A design's ``responses`` block (DesignResult.to_dict) of four channels: second-order steps."""
    t = np.linspace(0.0, 20.0, 801)
    out = {}
    for k, (name, label, wn, z) in enumerate((("q/elevon_sym", "pitch rate q [rad/s] to pitch elevon", 1.3, 0.3),
                                              ("p/elevon_diff", "roll rate p [rad/s] to roll elevon", 0.7, 0.1),
                                              ("phi/elevon_diff", "bank phi [rad] to roll elevon", 0.4, 0.6),
                                              ("beta/rudder", "sideslip beta [rad] to rudder", 0.6, 0.05))):
        wd = wn * np.sqrt(1 - z * z)
        y = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t))
        out[name] = {"t": t.tolist(), "label": label, "open": {"y": ((k + 1) * 0.3 * y + 0.01 * t).tolist(),
                                                               "stable": k % 2 == 0},
                     "closed": {"y": (0.5 * y).tolist(), "stable": True}}
    return out


def _no_freeze(monkeypatch):
    """The reference layout path: the plot functions leave the constrained layout on."""
    monkeypatch.setattr(plots, "_freeze", lambda fig, added=(), laid_out=True: None)


# --------------------------------------------------------------------------- figure jobs

def _jobs(graded, spec, cases=("1a", "1d")):
    """(name, build) of every figure kind this module speeds up, as the report draws them."""
    from fbwhq.seed.cases import partner_id

    out = []
    for cid in cases:
        m, a, g = graded[cid]
        pid = partner_id(cid, list(SEED))
        if pid:
            lo_m, hi_m = sorted((m, graded[pid][0]), key=lambda x: x.condition.cg)
            d = hi_m.condition.cg - lo_m.condition.cg
            pts = manoeuvre_points(lo_m, hi_m, method="exact") + manoeuvre_points(lo_m, hi_m, method="paper")
            rng = (round(lo_m.condition.cg - 1.5 * d, 6), round(hi_m.condition.cg + 1.5 * d, 6))
            out.append((f"{cid}-cg", lambda lo_m=lo_m, hi_m=hi_m, pts=pts, rng=rng:
                        plots.root_locus_cg_plot(lo_m, hi_m, pts, rng)))
        regions = plots.splane_regions(g.grades["dutch_roll"].bounds, "Dutch roll")
        out.append((f"{cid}-splane", lambda a=a, r=regions, cid=cid:
                    plots.splane_plot(a, regions=r, title=f"Case {cid}: open-loop poles")))
    ass = [graded[c][2] for c in SEED]
    for mode in ("phugoid", "short_period", "cap", "dutch_roll", "roll", "spiral"):
        out.append((f"ladder-{mode}", lambda mode=mode: plots.level_ladder_plot(ass, mode)))
    for cat, cls in sorted({(x.category, x.aircraft_class) for x in ass}):
        sel = [x for x in ass if x.category == cat and x.aircraft_class == cls]
        out.append((f"dutch-roll-{cat}", lambda sel=sel, cat=cat, cls=cls:
                    plots.dutch_roll_plane_plot(sel, spec, cat, aircraft_class=cls)))
        out.append((f"cap-{cat}", lambda sel=sel, cat=cat, cls=cls: plots.cap_plot(sel, spec, cat, aircraft_class=cls)))
    return out


def _ticks_drawn(axis) -> tuple:
    """(location, label) of the major ticks in the view (those drawn; matplotlib's closeness 1e-10)."""
    locs = np.asarray(axis.get_majorticklocs(), float)
    labels = axis.major.formatter.format_ticks(locs)
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-10 * (hi - lo)
    return tuple((float(v), lab) for v, lab in zip(locs, labels) if lo - tol <= v <= hi + tol)


def _nan_safe(values) -> list:
    """Line data as a list that compares equal where NaN separates pieces (NaN != NaN)."""
    return [None if math.isnan(v) else v for v in np.asarray(values, float).tolist()]


def _artists(fig):
    """What a reader sees, as data: every line's data and style, every text's string and anchor,
    every collection's offsets and every patch's extent, axes limits and tick labels."""
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.text import Annotation, Text

    out = []
    for ax in fig.axes:
        out.append(("axes", ax.get_xlim(), ax.get_ylim(), ax.get_xscale(), ax.get_yscale()))
        out.append(("ticks", _ticks_drawn(ax.xaxis), _ticks_drawn(ax.yaxis)))
    # the ticks' own artists are left out: the ticks drawn are compared above (a figure laid out by the
    # fixed layout makes no Tick objects for locations outside the view, which are never drawn)
    # (an axis' children are its ticks at every location: asked for first, so that those it makes now are
    # left out too; a tick-free axis' label Texts, plots._tick_free_texts, are its tick labels)
    axes_ = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)]
    kids = {id(x) for axis in axes_ for x in axis.get_children()}
    of_ticks = {id(x) for axis in axes_
                for t in list(axis.majorTicks) + list(axis.minorTicks)
                for x in (t.tick1line, t.tick2line, t.gridline, t.label1, t.label2)}
    of_ticks |= {id(x) for axis in axes_ for x in plots._tick_free_texts(axis)}
    of_ticks |= kids - {id(axis.label) for axis in axes_} - {id(axis.offsetText) for axis in axes_}
    for a in fig.findobj(lambda x: isinstance(x, (Line2D, Text, Collection, Patch)) and id(x) not in of_ticks):
        if isinstance(a, Line2D):
            out.append(("line", a.get_gid(), a.get_label(), a.get_marker(), a.get_color(),
                        _nan_safe(a.get_xdata()), _nan_safe(a.get_ydata())))
        elif isinstance(a, Annotation):
            # (offsets placed from the layout: last-digit differences between the fixed and the engine's layout)
            out.append(("annotation", a.get_gid(), a.get_text(), tuple(map(float, a.xy)),
                        tuple(round(float(v), 9) for v in a.xyann)))
        elif isinstance(a, Text):
            # axis-label positions are set at drawing time from the layout (last-digit differences)
            out.append(("text", a.get_text(), tuple(round(float(v), 6) for v in a.get_position())))
        elif isinstance(a, Collection):
            out.append(("collection", a.get_gid(), np.asarray(a.get_offsets(), float).round(12).tolist()))
        else:
            out.append(("patch", a.get_gid(), a.get_label(), tuple(np.asarray(a.get_extents().bounds).round(6))))
    return out


# --------------------------------------------------------------------------- tests

def test_bound_masks_equal_met_on_every_bundled_case(graded):
    """Each distinct bound once on one grid = :func:`plots._met` per region and bound."""
    seen = 0
    for cid, (m, a, g) in graded.items():
        if "dutch_roll" not in g.grades:
            continue
        regions = plots.splane_regions(g.grades["dutch_roll"].bounds, "Dutch roll")
        dr = [z for n, e in plots._eigs_of(a) if n == "dutch_roll" for z in e]
        for box in (plots._extent(dr, pad=0.5), plots._extent(a.eigenvalues)):
            zeta, wn = _grid(box)
            ref, fast = _regions_reference(regions, zeta, wn), _regions_fast(regions, zeta, wn)
            assert len(ref) == len(fast) == len(regions)
            for r, f in zip(ref, fast):
                assert np.array_equal(r, f), cid
            seen += 1
    assert seen >= 10


_bound = st.fixed_dictionaries({
    "quantity": st.sampled_from(["zeta", "omega_n", "zeta_omega_n", "time_to_double", "cap"]),
    "min": st.one_of(st.none(), st.floats(-0.5, 2.0)),
    "max": st.one_of(st.none(), st.floats(0.0, 3.0)),
    "strict": st.booleans(),
    "unless": st.one_of(st.none(), st.fixed_dictionaries({"quantity": st.just("zeta"),
                                                          "min": st.floats(0.0, 1.0), "max": st.none()})),
    "source": st.just("hypothesis"),
})


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(_bound, min_size=1, max_size=3), min_size=1, max_size=3))
def test_bound_masks_equal_met_property(levels):
    """Cumulative regions from drawn bounds (repeated bounds included): same masks as the old loop."""
    bounds = {L: bs for L, bs in zip((1, 2, 3), levels)}
    bounds = {L: bs + ([levels[0][0]] if L == 3 else []) for L, bs in bounds.items()}   # a bound in two levels
    regions = plots.splane_regions(bounds, "drawn")
    zeta, wn = _grid((-2.0, 0.5, -2.0, 2.0), n=41)
    for r, f in zip(_regions_reference(regions, zeta, wn), _regions_fast(regions, zeta, wn)):
        assert np.array_equal(r, f)


def test_dutch_roll_level_map_without_margins_same_levels(graded, spec):
    """The Dutch-roll plane's grid graded without margins = with margins (the old call)."""
    from fbwhq.core.hq import grade_mode_arrays

    Z, W = np.meshgrid(np.linspace(-0.1, 1.0, 150), np.linspace(0.0, 3.0, 150))
    for cat, cls in sorted({(g.category, g.aircraft_class) for _, _, g in graded.values()}):
        z = Z.ravel()
        ref = grade_mode_arrays(spec, "dutch_roll", {"zeta": z, "omega_n": W.ravel(),
                                                     "time_to_double": np.full(z.size, np.nan)}, cls, cat).level
        fast = plots._graded_level_map(spec, "dutch_roll", cls, cat, Z, W)
        assert np.array_equal(ref.reshape(Z.shape).astype(int), fast)
        assert len(np.unique(fast)) >= 3           # the grid crosses level boundaries: the check can fail


def test_frozen_layout_same_png_and_artists_as_the_reference(graded, spec, tmp_path, monkeypatch):
    """Every figure kind: PNG bytes and artist data equal to the reference path (layout left on,
    laid out again by save_figure for each format); the new figures are frozen, the old not."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    jobs = _jobs(graded, spec)
    new = {}
    for name, build in jobs:
        fig = build()
        assert not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine), name
        plots.save_figure(fig, tmp_path / f"new-{name}.png", svg=False)
        new[name] = _artists(fig)
    with monkeypatch.context() as mp:
        _no_freeze(mp)
        for name, build in jobs:
            # s-plane, c.g.: fixed layouts (the same with and without _freeze); the index figures (ladders,
            # Dutch-roll plane, CAP chart, session 8): fixed layouts too, whose reference is constrained layout
            fixed = name.endswith(("-splane", "-cg"))
            mp.setattr(plots, "_FIXED_LAYOUTS", fixed)
            fig = build()
            if not fixed:
                assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine), name
            plots.save_figure(fig, tmp_path / f"old-{name}.png", svg=False)
            assert _artists(fig) == new[name], name
            a, b = (tmp_path / f"old-{name}.png").read_bytes(), (tmp_path / f"new-{name}.png").read_bytes()
            if fixed:
                assert a == b, name
            else:   # (the index figures' fixed layout against constrained layout: tests/test_figure_layouts_index.py)
                from PIL import Image

                pa, pb = (np.asarray(Image.open(io.BytesIO(x)).convert("RGBA")) for x in (a, b))
                assert pa.shape == pb.shape and np.mean(np.any(pa != pb, axis=-1)) <= 0.02, name


def test_steps_figure_same_png_and_artists_as_the_old_block(tmp_path):
    from fbwhq.report.build import _steps_figure

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    resp = _responses()
    old, new = _old_steps_figure(resp), _steps_figure(plots, resp)
    assert new.get_layout_engine() is None                 # the fixed layout (no tight_layout run)
    for f in (old, new):     # (drawn first: spines and axis labels are placed at drawing time)
        FigureCanvasAgg(f).draw()
    assert len(new.axes) == 4 and _artists(old) == _artists(new)
    assert sum(len([ln for ln in ax.get_lines() if ln.get_gid() == "response"]) for ax in new.axes) == 8
    plots.save_figure(old, tmp_path / "old.png")
    plots.save_figure(new, tmp_path / "new.png")
    assert (tmp_path / "old.png").read_bytes() == (tmp_path / "new.png").read_bytes()
    # the SVG's clip-path ids hash the clip boxes' last float bits (the places agree to ~1e-13): named in order;
    # its numbers (positions computed at the PNG's dpi, scaled to points, printed to 6 decimals) may then
    # round either way in the last digit
    import re

    svg = [_renamed_clip_ids((tmp_path / f"{w}.svg").read_text(encoding="utf-8")) for w in ("old", "new")]
    num = re.compile(r"-?\d+\.\d+")
    assert num.sub("#", svg[0]) == num.sub("#", svg[1])
    a, b = (np.array([float(x) for x in num.findall(t)]) for t in svg)
    assert a.size == b.size and np.max(np.abs(a - b)) <= 1.5e-6


def _renamed_clip_ids(svg: str) -> str:
    import re

    names: dict = {}
    return re.sub(r"\bp[0-9a-f]{10}\b", lambda m: names.setdefault(m.group(0), f"clip{len(names)}"), svg)


def _drawn_texts(fig):
    """The Text artists the Agg renderer draws (matplotlib keeps tick labels out of view, undrawn)."""
    from matplotlib.backends.backend_agg import RendererAgg

    seen = []
    real = RendererAgg.draw_text

    def spy(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if mtext is not None:
            seen.append(mtext)
        return real(self, gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    RendererAgg.draw_text = spy
    try:
        fig.canvas.draw()
    finally:
        RendererAgg.draw_text = real
    return seen


def test_nothing_outside_the_figure_and_same_bytes_twice(graded, spec, tmp_path):
    """Every text of every new figure inside the figure; a second build (and a second save of the
    same figure) gives the same PNG and SVG bytes."""
    from fbwhq.report.build import _steps_figure

    jobs = _jobs(graded, spec, cases=("1d",)) + [("steps", lambda: _steps_figure(plots, _responses()))]
    for name, build in jobs:
        fig = build()
        plots.save_figure(fig, tmp_path / f"a-{name}.png")
        drawn = _drawn_texts(fig)
        renderer, box = fig.canvas.get_renderer(), fig.bbox
        assert len(drawn) >= 10, name   # the spy sees the texts (the check can fail)
        for t in drawn:
            if not t.get_visible() or not t.get_text():
                continue
            bb = t.get_window_extent(renderer)
            assert bb.x0 >= box.x0 - 1 and bb.y0 >= box.y0 - 1 and bb.x1 <= box.x1 + 1 and bb.y1 <= box.y1 + 1, \
                (name, t.get_text(), bb.bounds)
        plots.save_figure(fig, tmp_path / f"b-{name}.png")
        plots.save_figure(build(), tmp_path / f"c-{name}.png")
        for suffix in (".png", ".svg"):
            a = (tmp_path / f"a-{name}").with_suffix(suffix).read_bytes()
            assert a == (tmp_path / f"b-{name}").with_suffix(suffix).read_bytes(), (name, suffix)
            assert a == (tmp_path / f"c-{name}").with_suffix(suffix).read_bytes(), (name, suffix)


def test_a_callers_figure_keeps_its_layout_engine(graded, spec):
    """Drawn into a given axes, the plot functions leave the caller's layout engine as it was."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    ass = [graded[c][2] for c in SEED]
    lo, hi = graded["1a"][0], graded["1b"][0]
    for draw in (lambda ax: plots.level_ladder_plot(ass, "dutch_roll", ax=ax),
                 lambda ax: plots.dutch_roll_plane_plot(ass, spec, "B", ax=ax, aircraft_class="III"),
                 lambda ax: plots.cap_plot(ass, spec, "B", ax=ax, aircraft_class="III"),
                 lambda ax: plots.root_locus_cg_plot(lo, hi, (), (0.1, 0.5), ax=ax, n=21)):
        fig = Figure(layout="constrained")
        FigureCanvasAgg(fig)
        assert draw(fig.add_subplot()) is fig
        assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)


def test_inside_axes_sees_a_label_outside(graded):
    """The rule that skips the second layout: a label past the axes' edge is seen as outside."""
    fig, ax = plots._figure()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    fig.get_layout_engine().execute(fig)
    inside = ax.annotate("inside", (0.5, 0.5))
    outside = ax.annotate("a long label running past the right edge", (0.98, 0.5), annotation_clip=False)
    assert plots._inside_axes(fig, [inside])
    assert not plots._inside_axes(fig, [inside, outside])
