"""Session 9 (issue 16): the frequency-domain figures of every designed page -- loop Bode/Nichols, LOES fit,
pitch bandwidth -- drawn the fast way keep their bytes. Their axes draw their ticks without Tick objects
(``plots._TickFreeAxis``, major and minor ticks, labelled ones included) and the loop figure's figure and
axes are a pickle copy of one made before (``plots._new_subplots``); the reference path is matplotlib's
Ticks on figures made anew (``plots._TICK_FREE = False``, ``plots._COPIED_FIGURES = False``: main's
drawing at bd199a7). For all 18 bundled cases, designed as the campaign designs them: the same PNG bytes,
the same SVG texts (strings, places, widths), path pieces and marker uses (ids and groups aside: the
tick-free axis draws each kind's gridlines as one path where matplotlib draws one per tick), fewer Tick
objects. Layout, clipping and overlap of the same figures: tests/test_figure_layouts_freq.py."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from fbwhq import plots  # noqa: E402

from test_figure_layouts_freq import CASES, KINDS, _make  # noqa: E402


def texts_and_paths(svg: str):
    """The SVG's texts, its path pieces (each subpath with its path's style) and marker uses, ids dropped."""
    svg = re.sub(r'(clip-path="url\(#|xlink:href="#|id=")[^")]*', r"\1", svg)
    pieces = sorted((p.strip(), style) for d, style in re.findall(r'<path d="([^"]*)"([^>]*)>', svg)
                    for p in re.split(r"(?=M )", d) if p.strip())
    return (sorted(re.findall(r"<text[^>]*>[^<]*</text>", svg)), pieces, sorted(re.findall(r"<use [^>]*>", svg)))


def _ticks(fig) -> int:
    return sum(len(getattr(ax, a).majorTicks) + len(getattr(ax, a).minorTicks) for ax in fig.axes
               for a in ("xaxis", "yaxis"))


def _drawn(kind, cid, d, fast: bool, monkeypatch):
    with monkeypatch.context() as m, tempfile.TemporaryDirectory() as tmp:
        m.setattr(plots, "_TICK_FREE", fast)
        m.setattr(plots, "_COPIED_FIGURES", fast)
        fig = _make(kind, cid, d)
        png, svg = plots.save_figure(fig, Path(tmp) / "f.png")
        return png.read_bytes(), texts_and_paths(svg.read_text()), _ticks(fig), fig


@pytest.mark.parametrize("kind", KINDS)
def test_every_designed_case_keeps_its_bytes_tick_free(kind, campaign_designs, monkeypatch):
    fewer = 0
    for cid in CASES:
        d = campaign_designs[cid]
        new = _drawn(kind, cid, d, True, monkeypatch)
        ref = _drawn(kind, cid, d, False, monkeypatch)
        assert new[0] == ref[0], (kind, cid)
        assert new[1] == ref[1], (kind, cid)
        assert all(isinstance(ax.xaxis, plots._TickFreeAxis) for ax in new[3].axes), (kind, cid)
        assert new[2] <= 4 * len(new[3].axes), (kind, cid)      # the template ticks Axes.clear makes, no more
        fewer += new[2] < ref[2]
    assert fewer == len(CASES)


def test_the_byte_check_sees_a_tick_drawn_otherwise(campaign_designs, monkeypatch):
    """The comparison above can fail: the tick-free axis' gridlines one point wider differ (PNG and SVG)."""

    def wider(tick):
        lines = plots._tick_line_copies(tick.axes, tick, ("gridline", "tick1line", "tick2line"))
        lines[0].set_linewidth(lines[0].get_linewidth() + 1.0)
        return lines

    d = campaign_designs["2e"]
    ref = _drawn("loops", "2e", d, False, monkeypatch)
    monkeypatch.setattr(plots._TickFreeAxis, "_tick_free_lines", staticmethod(wider))
    new = _drawn("loops", "2e", d, True, monkeypatch)
    assert new[0] != ref[0] and new[1] != ref[1]


def _made_anew(*args):
    old = plots._COPIED_FIGURES
    try:
        plots._COPIED_FIGURES = False
        return plots._new_subplots(*args)
    finally:
        plots._COPIED_FIGURES = old


def _drawn_png(fig, axs) -> bytes:
    import io

    for ax in axs.ravel():
        ax.plot([1, 2, 3], [3, 1, 2])
        ax.set_title("t")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def test_new_subplots_copies_are_new_figures_as_made():
    """``plots._new_subplots``: a copy draws the bytes a figure made anew draws, under the rcParams of now
    (changed rcParams make and keep a new original), is a new object each time, with its own canvas."""
    import matplotlib

    args = ((6.0, 4.0), 72, "constrained", 2, 2)
    plots._NEW_FIGURES.pop(args + (False,), None)
    first = plots._new_subplots(*args)
    assert args + (False,) in plots._NEW_FIGURES
    second = plots._new_subplots(*args)
    assert second[0] is not first[0] and second[0].canvas is not first[0].canvas
    assert second[1].shape == (2, 2) and all(a.figure is second[0] for a in second[1].ravel())
    plain = _drawn_png(*_made_anew(*args))
    assert _drawn_png(*second) == plain == _drawn_png(*first)
    with matplotlib.rc_context({"axes.facecolor": "#eeeeff", "xtick.labelsize": 6}):
        plots._new_subplots(*args)
        copy = plots._new_subplots(*args)           # (from the original made under these rcParams)
        assert _drawn_png(*copy) == _drawn_png(*_made_anew(*args)) != plain
    assert _drawn_png(*plots._new_subplots(*args)) == plain


def test_new_subplots_of_a_figure_that_does_not_pickle(monkeypatch):
    """A figure that does not pickle is made anew each time, and none is kept."""
    import pickle

    def no(*a, **k):
        raise pickle.PicklingError("no")

    args = ((5.0, 3.0), 72, None, 1, 3)
    plots._NEW_FIGURES.pop(args + (False,), None)
    monkeypatch.setattr(pickle, "dumps", no)
    a, b = plots._new_subplots(*args), plots._new_subplots(*args)
    assert a[0] is not b[0] and a[1].shape == (1, 3)
    assert args + (False,) not in plots._NEW_FIGURES
