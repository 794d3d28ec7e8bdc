"""Plots of analysis and grading results (matplotlib, non-interactive, no pyplot).

Every function takes results that were computed elsewhere (:func:`fbwhq.analysis.analyse`,
:func:`fbwhq.grading.grade`, :func:`fbwhq.manoeuvre.manoeuvre_points`, a loaded spec), draws them
into ``ax`` (a new :class:`matplotlib.figure.Figure` with an Agg canvas when ``ax`` is None) and
returns the Figure. Nothing here touches pyplot or a display, so it is safe in threads, batch jobs
and servers; :func:`save_png` writes a figure byte-for-byte reproducibly.

This module imports matplotlib at import time: import it only where a plot is drawn (it is
not imported by ``fbwhq`` itself or by the command line at start-up).

Level colours: Level 1 green, Level 2 yellow, Level 3 orange, worse than Level 3 red.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import textwrap
import threading
from operator import itemgetter as _itemgetter
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import matplotlib
import matplotlib.ticker
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "splane_plot", "level_ladder_plot", "dutch_roll_plane_plot", "cap_plot", "root_locus_cg_plot",
    "step_plot", "gain_schedule_plot", "save_png", "save_figure", "spec_level_bounds", "splane_regions",
    "loop_plots", "broken_loop_of", "loes_fit_plot", "bandwidth_plot",
    "LEVEL_COLOURS", "ZETA_RAYS", "MODE_LABELS", "QUANTITY_LABELS",
]

#: Constant damping-ratio rays drawn on the s-plane (the MIL-F-8785C zeta thresholds) [-].
ZETA_RAYS = (0.04, 0.08, 0.19, 0.35, 0.7)
#: Level -> face colour (4 = worse than Level 3; the key None, the former code of "worse than Level 3",
#: is kept for existing scripts).
LEVEL_COLOURS = {1: "#4daf4a", 2: "#ffd92f", 3: "#fc8d62", 4: "#e41a1c", None: "#e41a1c"}
#: Level -> light fill for regions.
_REGION_FILL = {1: "#b8e0b0", 2: "#fff2a8", 3: "#fdd0b8"}
MODE_LABELS = {
    "phugoid": "phugoid", "short_period": "short period", "cap": "CAP", "dutch_roll": "Dutch roll",
    "roll": "roll", "spiral": "spiral", "roll_spiral": "roll-spiral",
}
_MODE_COLOURS = {
    "phugoid": "#1f77b4", "short_period": "#d62728", "dutch_roll": "#2ca02c", "roll": "#9467bd",
    "spiral": "#8c564b", "roll_spiral": "#e377c2", "unnamed": "#7f7f7f",
}
#: Quantity -> axis label with unit.
QUANTITY_LABELS = {
    "zeta": "ζ [-]",
    "omega_n": "ωn [rad/s]",
    "omega_d": "Ω [rad/s]",
    "zeta_omega_n": "ζ·ωn [rad/s]",
    "zeta_omega_d": "ζ·Ω [rad/s]",
    "time_to_double": "T2 [s]",
    "time_constant": "τ [s]",
    "cap": "CAP [(rad/s)²/(g/rad)]",
    "n_alpha": "n/α [g/rad]",
    "present": "present [-]",
}
#: The quantity drawn on each mode's ladder when none is asked for.
LADDER_QUANTITY = {
    "phugoid": "zeta", "short_period": "zeta", "cap": "cap", "dutch_roll": "zeta", "roll": "time_constant",
    "spiral": "time_to_double", "roll_spiral": "zeta",
}
_LOG_QUANTITIES = {"cap", "time_to_double"}

#: Fixed, reproducible PNG metadata (no "Software" entry carrying a version, no time stamp).
PNG_METADATA = {"Software": None}


# --------------------------------------------------------------------------- helpers

def _figure(ax=None, figsize=(7.0, 5.0)):
    """(fig, ax): ``ax``'s figure, or a new Figure with an Agg canvas and one axes."""
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _layout_renderer(fig: Figure, dpi: float):
    """An Agg renderer at ``dpi`` whose text extents are the larger of Agg's (the PNG's) and the SVG
    backend's (``TextToPath``, scaled from 72 dpi): a layout computed with it leaves room for the text
    of both formats (the SVG's is up to ~7 % wider than the 100-dpi PNG's)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.textpath import TextToPath

    class _BothFormats(RendererAgg):
        def get_text_width_height_descent(self, s, prop, ismath):
            w, h, d = super().get_text_width_height_descent(s, prop, ismath)
            if ismath == "TeX":
                return w, h, d
            ws, hs, ds = self._t2p.get_text_width_height_descent(s, prop, ismath)
            k = self.dpi / 72.0
            return max(w, ws * k), max(h, hs * k), max(d, ds * k)

    w, h = fig.get_size_inches()
    r = _BothFormats(int(round(w * dpi)), int(round(h * dpi)), dpi)
    r._t2p = TextToPath()
    return r


def _aspects_and_layout(fig: Figure, renderer, layout_renderer=None) -> None:
    """What ``Figure.draw`` does before drawing: each axes' aspect applied (``renderer`` for the axes
    locators), then the layout engine's ``execute``, measuring with ``layout_renderer`` where given
    (``Figure._get_renderer``); an engine's ValueError is passed over, as ``Figure.draw`` does."""
    fig._get_draw_artists(renderer)
    if fig.axes and fig.get_layout_engine() is not None:
        if layout_renderer is not None:
            fig._get_renderer = lambda: layout_renderer
        try:
            fig.get_layout_engine().execute(fig)
        except ValueError:
            pass
        finally:
            vars(fig).pop("_get_renderer", None)


@contextlib.contextmanager
def _layout_only_first_pass(fig: Figure, layout_renderer=None):
    """Within the block, ``fig.savefig`` draws the figure once instead of twice.

    With a layout engine, matplotlib's ``savefig`` (``FigureCanvasBase.print_figure``) first draws the
    whole figure with the renderer's drawing disabled, only to run the layout, then turns the engine
    off and draws it for real. The first pass is kept here for what it is for: the aspect of each
    axes and the layout engine's ``execute``, in the order ``Figure.draw`` runs them, with the same
    renderer; the disabled drawing of every artist (tick and text layout redone by the second pass)
    is skipped. The bytes written are the same (tests/test_plots.py checks it against plain
    ``savefig`` for every kind of figure; the report tests compare whole reports)."""
    if fig.get_layout_engine() is None or "draw" in vars(fig):
        yield
        return
    calls = [0]
    cls_draw = type(fig).draw

    def draw(renderer):
        calls[0] += 1
        if calls[0] > 1:
            return cls_draw(fig, renderer)
        if not fig.get_visible():
            return None
        with fig._render_lock:
            _aspects_and_layout(fig, renderer, layout_renderer)
        return None

    fig.draw = draw
    try:
        yield
    finally:
        del fig.draw


@contextlib.contextmanager
def _layout_kept(fig: Figure):
    """Within the block the figure has no layout engine: every artist stays where the last layout put
    it, and ``savefig`` draws once (for a settled figure, whose placeholder engine lays out nothing,
    matplotlib's first pass is then not run at all). The engine is put back on leaving."""
    engine = fig.get_layout_engine()
    if engine is None:
        yield
        return
    fig._layout_engine = None      # (set_layout_engine(None) would consult rcParams' autolayout)
    try:
        yield
    finally:
        fig._layout_engine = engine



_MEMO_LOCK = threading.RLock()
_MEMO_STATE = {"depth": 0, "saved": None}
_MEMO_LOCAL = threading.local()
#: Text measured and drawn, kept across the saves of this process (:func:`_save_memos`): numbers,
#: glyph bitmaps and texts' composed pixels ("text", :class:`_TextImage`) only, each keyed on the FT2Font
#: object matplotlib hands out for the font (held in the entry, so its id is not reused) and every
#: argument of the call. Which memos are on (tests switch them one by one); ``_TEXT_MEMO_MAX`` entries
#: per memo at most (then it starts again; ``_TEXT_IMAGE_MAX`` for the texts' pixels: ~1 kB each).
_TEXT_MEMOS: dict = {"metrics": {}, "layout": {}, "glyph": {}, "text": {}}
_TEXT_MEMO_KINDS = frozenset(_TEXT_MEMOS)
_TEXT_MEMO_MAX = 50_000
_TEXT_IMAGE_MAX = 20_000
_TEXT_MEMO_CHECK: dict = {}


def _memo_put(memo: dict, key, value, most: int | None = None):
    if len(memo) >= (_TEXT_MEMO_MAX if most is None else most):
        memo.clear()
    memo[key] = value
    return value


class _Bitmap:
    """A glyph bitmap as ``FT2Font._render_glyph`` returns it (``buffer``, ``left``, ``top``)."""
    __slots__ = ("buffer", "left", "top")

    def __init__(self, buffer, left, top):
        self.buffer, self.left, self.top = buffer, left, top


class _GlyphFont:
    """Stands for an FT2Font in ``RendererAgg._draw_text_glyphs_and_boxes``: ``set_size`` and
    ``_set_transform`` go to the font (its state is as without the memo), ``_render_glyph`` is answered
    from the glyph memo where the same glyph of the same font was rendered at the same size, transform
    matrix and sub-pixel offset (the offset's 1/64 pixel fraction; FreeType's bitmap of a whole-pixel
    shift is the same bitmap at ``left``/``top`` shifted by the whole pixels: tests/test_plots_save.py)."""
    __slots__ = ("font", "size", "matrix", "delta")

    def __init__(self, font):
        self.font, self.size, self.matrix, self.delta = font, None, None, None

    def __getattr__(self, name):           # (anything else: the font's own)
        return getattr(self.font, name)

    def set_size(self, size, dpi):
        self.font.set_size(size, dpi)
        self.size = (size, dpi)

    def _set_transform(self, matrix, delta):
        self.font._set_transform(matrix, delta)
        self.matrix, self.delta = matrix, delta

    def _render_glyph(self, glyph_index, flags, mode):
        try:
            dx, dy = (int(v) for v in self.delta)
            key = _glyph_key(self.font, self.size, self.matrix, dx, dy, glyph_index, flags, mode)
        except (TypeError, ValueError):
            return self.font._render_glyph(glyph_index, flags, mode)
        memo = _TEXT_MEMOS["glyph"]
        hit = memo.get(key)
        if hit is not None and hit[0] is self.font:
            return _Bitmap(hit[1].copy(), hit[2] + (dx >> 6), hit[3] + (dy >> 6))
        bm = self.font._render_glyph(glyph_index, flags, mode)
        buf = bm.buffer
        if buf.any():                      # (a blank glyph's bitmap, e.g. a space, sits at 0, 0 or thereabouts
            #                                  wherever it is drawn: not kept, rendered each time)
            _memo_put(memo, key, (self.font, np.array(buf, copy=True), bm.left - (dx >> 6), bm.top - (dy >> 6)))
        return bm


def _glyph_key(font, size, matrix, dx, dy, glyph_index, flags, mode):
    """The glyph memo's key: the font, (size, dpi), transform matrix, the offset's 1/64-pixel fraction
    (``dx``, ``dy`` in 26.6 fixed point), the glyph, load flags and render mode."""
    return (id(font), size, tuple(np.asarray(matrix).ravel().tolist()), dx & 63, dy & 63, int(glyph_index),
            flags, mode)


def _layout_key(font, size, dpi, s, flags, features, language):
    """The layout memo's key (``FT2Font._layout`` of ``s`` after ``RendererAgg._prepare_font``)."""
    return (id(font), size, dpi, s, flags, features, language)


def _metrics_key(kind, font, size, dpi, s, flags):
    """The extent memo's key (``kind``: "agg" or "t2p", the renderer whose metrics)."""
    return (kind, id(font), size, dpi, s, flags)


_TEXT_MATRICES: dict = {}


def _text_matrix(angle):
    """FreeType's transform matrix of a text at ``angle`` [deg] (no slant, no extend), computed as
    ``RendererAgg._draw_text_glyphs_and_boxes`` computes it: (cos, sin, matrix array, matrix tuple)."""
    hit = _TEXT_MATRICES.get(angle)
    if hit is None:
        cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        m = (0x10000 * np.array([[cos, -sin], [sin, cos]]) @ [[1, 0], [0, 1]]).round().astype(int)
        hit = _memo_put(_TEXT_MATRICES, angle, (cos, sin, m, tuple(m.ravel().tolist())))
    return hit


class _TextImage:
    """A plain text's Agg pixels for one sub-pixel placement: its glyph bitmaps composed into coverage
    images (``layers``: (image, left, top) in whole pixels from the first glyph's pixel, FreeType's y
    upwards), each drawn with one ``draw_text_image`` call. A pixel covered by one glyph is in the first
    layer; where glyphs cover a pixel in common, the second glyph's cover is in the second layer (and
    so on): drawn in order, each pixel gets the covers of its glyphs blended one after the other in
    the order matplotlib draws the glyphs (a zero cover leaves a pixel as it is), so the same bytes.
    ``fonts``: the fonts the entry holds (their ids are then not reused) and ``last`` the glyph whose
    place is each font's last transform (the state ``RendererAgg`` leaves the font in)."""
    __slots__ = ("fonts", "layers", "last")

    def __init__(self, fonts, layers, last):
        self.fonts, self.layers, self.last = fonts, layers, last


def _glyph_bitmaps(items, size, dpi, matrix, mkey, places, flags, mode):
    """[(bitmap, left, top)] of the glyphs ``items`` ((font, glyph index, x, y)) at the 26.6 places
    ``places``, as ``RendererAgg._draw_text_glyphs_and_boxes`` renders them, through the glyph memo
    (:class:`_GlyphFont`'s, same keys); blank bitmaps left out (a zero cover draws nothing). Also
    ({font id: font}, {font id: index of its last glyph})."""
    memo = _TEXT_MEMOS["glyph"]
    on = "glyph" in _TEXT_MEMO_KINDS
    sz = (size, dpi)
    parts, fonts, last = [], {}, {}
    for i, ((font, glyph_index, _gx, _gy), (px, py)) in enumerate(zip(items, places)):
        fid = id(font)
        fonts[fid], last[fid] = font, i
        key = _glyph_key(font, sz, mkey, px, py, glyph_index, flags, mode)
        hit = memo.get(key) if on else None
        if hit is not None and hit[0] is font:
            parts.append((hit[1], hit[2] + (px >> 6), hit[3] + (py >> 6)))
            continue
        font.set_size(size, dpi)
        font._set_transform(matrix, [px, py])
        bm = font._render_glyph(glyph_index, flags, mode)
        buf = np.array(bm.buffer, copy=True)
        if buf.size and buf.any():
            if on:
                _memo_put(memo, key, (font, buf, bm.left - (px >> 6), bm.top - (py >> 6)))
            parts.append((buf, bm.left, bm.top))
    return parts, fonts, last


def _compose_text(items, size, dpi, matrix, mkey, places, bx, by, flags, mode, antialiased):
    """:class:`_TextImage` of the glyphs ``items`` at the 26.6 places ``places``, relative to the whole
    pixel (``bx``, ``by``) of the first glyph."""
    parts, fonts, last = _glyph_bitmaps(items, size, dpi, matrix, mkey, places, flags, mode)
    if not antialiased:
        parts = [(b * 0xff, left, top) for b, left, top in parts]     # (as RendererAgg: MONO bitmaps are 0/1)
    parts = [(b, left - bx, top - by) for b, left, top in parts]
    if len(parts) <= 1:
        return _TextImage(tuple(fonts.values()), tuple(parts), last)
    x0 = min(left for _b, left, _t in parts)
    x1 = max(left + b.shape[1] for b, left, _t in parts)
    y0 = max(top for _b, _l, top in parts)
    y1 = min(top - b.shape[0] for b, _l, top in parts)
    shape = (y0 - y1, x1 - x0)
    layers = [np.zeros(shape, np.uint8)]
    depth = np.zeros(shape, np.uint8)
    for b, left, top in parts:
        rows, cols = slice(y0 - top, y0 - top + b.shape[0]), slice(left - x0, left - x0 + b.shape[1])
        nz = b != 0
        d = depth[rows, cols]
        if not (d[nz]).any():              # (no pixel of this glyph covered yet: all in the first layer)
            layers[0][rows, cols] |= b
        else:
            for level in range(int(d[nz].max()) + 1):
                m = nz & (d == level)
                if level == len(layers):
                    layers.append(np.zeros(shape, np.uint8))
                view = layers[level][rows, cols]
                view[m] = b[m]
        d += nz
    out = [(layers[0], x0, y0)]
    for img in layers[1:]:                 # (cropped to what they cover)
        r, c = np.nonzero(img.any(axis=1))[0], np.nonzero(img.any(axis=0))[0]
        out.append((np.ascontiguousarray(img[r[0]:r[-1] + 1, c[0]:c[-1] + 1]), x0 + c[0], y0 - r[0]))
    return _TextImage(tuple(fonts.values()), tuple(out), last)


def _text_image_key(key, matrix, flags, antialiased, places, bx, by):
    """The text memo's key: the layout memo's ``key`` (font, size, dpi, string, ...), the transform
    ``matrix``, load flags, antialiasing and the glyphs' 26.6 places relative to the first glyph's whole
    pixel (``bx``, ``by``)."""
    return (key, matrix, flags, antialiased, tuple((px - (bx << 6), py - (by << 6)) for px, py in places))


def _blit_text(renderer, gc, x, y, angle, size, items, key):
    """``RendererAgg._draw_text_glyphs_and_boxes`` of a plain text (the glyphs ``items`` of its layout,
    memo key ``key``) from the text memo (:data:`_TEXT_MEMOS` ``"text"``): per text, angle, render mode
    and the 26.6 places of its glyphs relative to the first glyph's whole pixel (so the same pixels,
    shifted), one ``draw_text_image`` per layer of the composed covers (:class:`_TextImage`; one layer
    but where glyphs overlap) instead of one per glyph. Each font is left in
    the state matplotlib leaves it in (size, transform of its last glyph). The same bytes as
    matplotlib's (tests/test_plots_save.py; :func:`_text_memos_ok` checks sample texts)."""
    from matplotlib.backends.backend_agg import get_hinting_flag
    from matplotlib.ft2font import RenderMode

    cos, sin, matrix, mkey = _text_matrix(angle)
    height = renderer.height
    places = [(round(0x40 * (x + dx * cos - dy * sin)), round(0x40 * (height - y + dx * sin + dy * cos)))
              for _f, _g, dx, dy in items]
    if not places:
        return
    bx, by = places[0][0] >> 6, places[0][1] >> 6
    flags = get_hinting_flag()
    antialiased = bool(gc.get_antialiased())
    mode = RenderMode.NORMAL if antialiased else RenderMode.MONO
    tkey = _text_image_key(key, mkey, flags, antialiased, places, bx, by)
    memo = _TEXT_MEMOS["text"]
    hit = memo.get(tkey)
    if hit is None or any(f is not it[0] for f, it in zip(hit.fonts, _first_of_each_font(items))):
        hit = _memo_put(memo, tkey, _compose_text(items, size, renderer.dpi, matrix, mkey, places, bx, by, flags,
                                                  mode, antialiased), _TEXT_IMAGE_MAX)
    draw = renderer._renderer.draw_text_image
    h = int(height)
    for img, left, top in hit.layers:
        draw(img, left + bx, h - (top + by) + img.shape[0], 0, gc)
    for font in hit.fonts:
        font.set_size(size, renderer.dpi)
        font._set_transform(matrix, list(places[hit.last[id(font)]]))


def _first_of_each_font(items):
    """The first glyph item of each font of ``items``, in order of first use."""
    seen, out = set(), []
    for it in items:
        if id(it[0]) not in seen:
            seen.add(id(it[0]))
            out.append(it)
    return out


def _serving() -> bool:
    return getattr(_MEMO_LOCAL, "fig", None) is not None


def _text_memo_methods(orig):
    """The memo versions of the methods in ``orig`` (the originals, by name)."""
    from matplotlib.backends.backend_agg import get_hinting_flag
    from matplotlib.font_manager import fontManager, get_font

    agg_metrics, t2p_metrics, draw_text, glyphs = (orig[k] for k in ("agg_metrics", "t2p_metrics", "draw_text",
                                                                     "glyphs"))

    def agg_get_text_width_height_descent(self, s, prop, ismath):
        if ismath is not False or not _serving() or "metrics" not in _TEXT_MEMO_KINDS:
            return agg_metrics(self, s, prop, ismath)
        font = get_font(fontManager._find_fonts_by_props(prop))     # the font RendererAgg._prepare_font takes
        key = _metrics_key("agg", font, prop.get_size_in_points(), self.dpi, s, get_hinting_flag())
        memo = _TEXT_MEMOS["metrics"]
        hit = memo.get(key)
        if hit is None or hit[0] is not font:
            hit = _memo_put(memo, key, (font, agg_metrics(self, s, prop, ismath)))
        return hit[1]

    def t2p_get_text_width_height_descent(self, s, prop, ismath):
        if ismath is not False or not _serving() or "metrics" not in _TEXT_MEMO_KINDS:
            return t2p_metrics(self, s, prop, ismath)
        font = get_font(fontManager._find_fonts_by_props(prop))     # the font TextToPath._get_font takes
        key = _metrics_key("t2p", font, prop.get_size_in_points(), (self.FONT_SCALE, self.DPI), s, None)
        memo = _TEXT_MEMOS["metrics"]
        hit = memo.get(key)
        if hit is None or hit[0] is not font:
            hit = _memo_put(memo, key, (font, t2p_metrics(self, s, prop, ismath)))
        return hit[1]

    def agg_draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        # RendererAgg.draw_text with the font's layout of ``s`` (glyphs and their offsets) from the memo,
        # and (text memo) the text's pixels composed once per sub-pixel place (_blit_text)
        kinds = _TEXT_MEMO_KINDS
        if ismath or not _serving() or ("layout" not in kinds and "text" not in kinds):
            return draw_text(self, gc, x, y, s, prop, angle, ismath, mtext)
        font = self._prepare_font(prop)
        flags = get_hinting_flag()
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        size = prop.get_size_in_points()
        memo = _TEXT_MEMOS["layout"]
        try:
            key = _layout_key(font, size, self.dpi, s, flags, features, language)
            hit = memo.get(key) if "layout" in kinds else None
        except TypeError:                  # (features or language not hashable)
            return draw_text(self, gc, x, y, s, prop, angle, ismath, mtext)
        if hit is None or hit[0] is not font:
            items = font._layout(s, flags=flags, features=features, language=language)
            hit = (font, tuple((it.ft_object, it.glyph_index, it.x, it.y) for it in items))
            if "layout" in kinds:
                _memo_put(memo, key, hit)
        if "text" in kinds:
            return _blit_text(self, gc, x, y, angle, size, hit[1], key)
        self._draw_text_glyphs_and_boxes(gc, x, y, angle,
                                         ((f, size, g, 0, 1, gx, gy) for f, g, gx, gy in hit[1]), [])

    def agg_draw_text_glyphs_and_boxes(self, gc, x, y, angle, glyph_items, boxes):
        if not _serving() or "glyph" not in _TEXT_MEMO_KINDS:
            return glyphs(self, gc, x, y, angle, glyph_items, boxes)
        stand_in = {}

        def _of(font):
            g = stand_in.get(id(font))
            if g is None or g.font is not font:
                g = stand_in[id(font)] = _GlyphFont(font)
            return g

        return glyphs(self, gc, x, y, angle, ((_of(item[0]),) + tuple(item[1:]) for item in glyph_items), boxes)

    return {"agg_metrics": agg_get_text_width_height_descent, "t2p_metrics": t2p_get_text_width_height_descent,
            "draw_text": agg_draw_text, "glyphs": agg_draw_text_glyphs_and_boxes}


def _text_memo_targets():
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.textpath import TextToPath

    return {"agg_metrics": (RendererAgg, "get_text_width_height_descent"),
            "t2p_metrics": (TextToPath, "get_text_width_height_descent"),
            "draw_text": (RendererAgg, "draw_text"), "glyphs": (RendererAgg, "_draw_text_glyphs_and_boxes")}


def _text_memo_sample(draw_text, metrics):
    """Pixels and extents of sample texts (plain, rotated, not antialiased, mathtext, the same string at
    two sizes, strings sharing a start, each drawn at sub-pixel and whole-pixel shifts), drawn with
    ``draw_text`` and measured with ``metrics`` (RendererAgg's methods or their memo versions)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    r = RendererAgg(140, 130, 100)
    gc = r.new_gc()
    out = []
    for k, (s, size, angle, aa, math_) in enumerate((
            ("ζ [-] 10.5 Wg", 7.5, 0.0, True, False), ("ωn [rad/s]", 8.0, 90.0, True, False),
            ("ζ [-] 10.5 Wg", 7.5, 0.0, True, False), ("Level 3", 6.5, 30.0, False, False),
            ("$10^{-1}$", 8.0, 0.0, True, True), ("a", 9.0, 0.0, True, False), ("10", 8.0, 0.0, True, False),
            ("100", 8.0, 0.0, True, False), ("10", 9.5, 0.0, True, False),
            ("AVAWTy Te", 8.0, 90.0, True, False))):     # (glyph covers overlapping: a second layer)
        prop = FontProperties(size=size)
        gc.set_antialiased(aa)
        for dx in (0.0, 0.37, 1.0, 5.37):
            draw_text(r, gc, 10.0 + 3 * k + dx, 20.0 + 11 * k + dx / 2, s, prop, angle, math_)
        out.append(metrics(r, s, prop, math_))
    gc.restore()
    return bytes(r.buffer_rgba()), out


def _is_matplotlibs(fn) -> bool:
    return getattr(fn, "__module__", "").startswith("matplotlib.")


def _text_memos_ok(orig, memo) -> bool:
    """Whether the memo versions of RendererAgg's text methods draw and measure the sample texts as
    ``orig`` (matplotlib's own) do: once per process and set of methods; where not, the memos are not
    used (the public path)."""
    check = tuple(orig.values())
    if _TEXT_MEMO_CHECK.get("of") != check:
        from matplotlib.backends.backend_agg import RendererAgg

        _TEXT_MEMO_CHECK.clear()
        _TEXT_MEMO_CHECK["of"] = check
        targets = _text_memo_targets()
        try:
            ref = _text_memo_sample(orig["draw_text"], orig["agg_metrics"])
            for name, (cls, attr) in targets.items():
                setattr(cls, attr, memo[name])
            saved = getattr(_MEMO_LOCAL, "fig", None)
            _MEMO_LOCAL.fig = saved if saved is not None else True     # (the memo versions serve this thread)
            try:
                first = _text_memo_sample(RendererAgg.draw_text, RendererAgg.get_text_width_height_descent)
                again = _text_memo_sample(RendererAgg.draw_text, RendererAgg.get_text_width_height_descent)
            finally:
                _MEMO_LOCAL.fig = saved
                for name, (cls, attr) in targets.items():
                    setattr(cls, attr, orig[name])
            _TEXT_MEMO_CHECK["ok"] = ref == first == again
        except Exception:                  # (another matplotlib: its own methods)
            _TEXT_MEMO_CHECK["ok"] = False
        finally:
            for m in _TEXT_MEMOS.values():
                m.clear()
    return _TEXT_MEMO_CHECK["ok"]


def _axis_key(axis):
    """What ``Axis._update_ticks`` reads that can change between the calls of one save: the view
    and data intervals, the axes' place on the canvas (and so the dpi), of this axis and of the
    axes its (possibly shared) locator and formatter look at."""
    key = [tuple(axis.get_view_interval()), tuple(axis.get_data_interval()), axis.axes.bbox.bounds,
           axis.figure.dpi]
    for t in (axis.major, axis.minor):
        for obj in (t.locator, t.formatter):
            other = getattr(obj, "axis", None)
            key.append(id(obj))
            if other is not None and other is not axis:
                key += [tuple(other.get_view_interval()), other.axes.bbox.bounds]
    return tuple(key)


def _formatter_states(axis):
    """The tick locations each formatter of ``axis`` was last given (by identity: a formatter shared
    with another axis may have been given that axis's since)."""
    return tuple(vars(t.formatter).get("_locs", vars(t.formatter).get("locs")) for t in (axis.major, axis.minor))


def _text_key(text, renderer):
    """What ``Text._get_layout`` reads: the string (and the place, where it wraps), the font, the
    alignment, rotation and spacing, the dpi and the renderer (whose metrics it asks)."""
    return (id(renderer), text.figure.dpi, text.get_text(),
            text.get_unitless_position() if text.get_wrap() else None,
            hash(text._fontproperties), text._fontproperties.get_size_in_points(),
            text._horizontalalignment, text._verticalalignment, text._multialignment,
            text._linespacing, text.get_rotation(), text.get_rotation_mode(), text.get_usetex(),
            text._parse_math, text.get_transform_rotates_text())


#: ``matplotlib.colors.to_hex`` of numeric colours (tuples, lists, arrays of 3 or 4 numbers), kept
#: across saves: the SVG backend formats a colour per element (``rgb2hex``), most of them the same few.
_HEX_MEMO: dict = {}


def _hex_memo(to_hex):
    """``to_hex`` (matplotlib's) answered from :data:`_HEX_MEMO` for numeric colours (a pure function of
    the numbers: no colour cycle, no names); any other colour goes to ``to_hex`` itself."""
    def rgb2hex(c, keep_alpha=False):
        if isinstance(c, (tuple, list, np.ndarray)) and len(c) in (3, 4):
            try:
                key = (tuple([float(v) for v in c]), bool(keep_alpha))
            except (TypeError, ValueError):
                return to_hex(c, keep_alpha)
            hit = _HEX_MEMO.get(key)
            if hit is None:
                hit = _memo_put(_HEX_MEMO, key, to_hex(c, keep_alpha))
            return hit
        return to_hex(c, keep_alpha)

    rgb2hex.__wrapped__ = to_hex
    return rgb2hex


#: While a save runs, the title places of an axes are found without measuring its y axis' tick labels
#: where that measurement cannot move them (:func:`_title_position_method`); False: matplotlib's own.
_FAST_TITLES = True


def _title_position_method(orig):
    """``Axes._update_title_position`` for the figure being saved: matplotlib's ``orig``, with the one call
    in it that measures a y axis to update its offset text (``ax.yaxis.get_tightbbox(renderer)``, for the
    axes itself, its children, twins and aligned-title siblings: every tick label's extent and the axis
    label's place, ~5 ms per titled axes and drawing) made where it decides something. The call's result
    is not used; it sets the offset text, which the title is then kept clear of only when it is visible
    and not empty. So for a y axis that is hidden (the call returns before setting anything) nothing is
    done, and for one whose major formatter gives an empty offset for the ticks :meth:`Axis._update_ticks`
    makes (memoised in the save: what the call makes first; a tick-free axis' formatter given its major
    locations, as its own measurement does) the offset text is set to that empty string and nothing is
    measured; otherwise the axis is measured as matplotlib does. The drawing updates the
    ticks, labels and offset text itself afterwards, so the bytes are the same (tests/test_plots_save.py)."""

    def _update_title_position(self, renderer):
        if not _FAST_TITLES or getattr(_MEMO_LOCAL, "fig", None) is not self.figure:
            return orig(self, renderer)
        skipped = []
        axs = {self, *self.child_axes, *self._twinned_axes.get_siblings(self),
               *self.get_figure(root=False)._align_label_groups["title"].get_siblings(self)}
        for ax in axs:
            ya = ax.yaxis
            if "get_tightbbox" in ya.__dict__:      # (someone's own measurement: left to it)
                continue
            if ya.get_visible():
                if isinstance(ya, _TickFreeAxis):   # (its ticks are not made outside its drawing)
                    ya.major.formatter.format_ticks(ya.get_majorticklocs())
                else:
                    ya._update_ticks()
                off = ya.major.formatter.get_offset()
                if ya.offsetText.get_visible() and off:
                    continue                        # (it can move the title: measured as matplotlib does)
                ya.offsetText.set_text(off)
            ya.get_tightbbox = _no_measurement
            skipped.append(ya)
        try:
            return orig(self, renderer)
        finally:
            for ya in skipped:
                del ya.get_tightbbox

    return _update_title_position


def _no_measurement(*args, **kwargs):
    return None


@contextlib.contextmanager
def _save_memos(fig):
    """Within the block, the tick updates and text layouts of ``fig`` (and only of ``fig``, only in
    this thread) are computed once per state and then reused: ``Axis._update_ticks`` per axis and
    :func:`_axis_key`, ``Text._get_layout`` per text and :func:`_text_key`. matplotlib redoes both
    many times per drawing (each layout iteration, each sibling's tick boxes, the title's place).
    The two methods are replaced on their classes only while a save runs (a lock and a depth count;
    other threads' and figures' calls pass through) and put back after.
    Also while a save runs, text measured and drawn is kept across the saves of the process
    (:data:`_TEXT_MEMOS`, in this thread, for any figure: values that depend only on the font and the
    call's arguments): the Agg and ``TextToPath`` (SVG) extents of a string, Agg's glyph layout of a
    string (``FT2Font._layout``), each glyph's bitmap per sub-pixel offset (:class:`_GlyphFont`) and a
    plain text's composed pixels per sub-pixel place of its glyphs (:func:`_blit_text`); the SVG
    backend's colour strings (:func:`_hex_memo`);
    matplotlib keeps none of these beyond one renderer (one figure and format), and the report's
    figures share most of their strings (tick labels, legends, axis labels). They replace matplotlib's
    methods only where these are matplotlib's own and only after a check that they draw and measure
    sample texts to the byte as those do (:func:`_text_memos_ok`; otherwise matplotlib's path).
    (Parsed mathtext is not kept across saves: a parsed expression holds glyph indices into
    matplotlib's shared FT2Font objects, which other texts clear and a forked worker inherits; a cache
    of them failed in FreeType, "too many hints", on the report's worker processes. The text memos
    draw with a font they hold only where it is (or is a fallback of) the font matplotlib hands out
    for the text now; a forked worker's fonts are new objects, so it starts its memos afresh.)
    The bytes written are the same as without (tests/test_plots_save.py)."""
    from matplotlib.axis import Axis
    from matplotlib.text import Text

    if getattr(_MEMO_LOCAL, "fig", None) is not None:
        yield
        return
    with _MEMO_LOCK:
        if _MEMO_STATE["depth"] == 0:
            upd, lay = Axis._update_ticks, Text._get_layout
            _MEMO_STATE["saved"] = (upd, lay)

            def _update_ticks(self):
                memo = getattr(_MEMO_LOCAL, "ticks", None)
                if memo is None or self.figure is not _MEMO_LOCAL.fig:
                    return upd(self)
                key = (id(self),) + _axis_key(self)
                hit = memo.get(key)
                if (hit is None or hit[0] is not self
                        or any(a is not b for a, b in zip(hit[2], _formatter_states(self)))):
                    # (not yet, or a formatter shared with another axis was given that axis's ticks since)
                    ticks = upd(self)
                    hit = memo[key] = (self, ticks, _formatter_states(self))
                return list(hit[1])

            def _get_layout(self, renderer):
                memo = getattr(_MEMO_LOCAL, "texts", None)
                if memo is None or self.figure is not _MEMO_LOCAL.fig:
                    return lay(self, renderer)
                key = (id(self),) + _text_key(self, renderer)
                hit = memo.get(key)
                if hit is None or hit[0] is not self or hit[1] is not renderer:
                    hit = memo[key] = (self, renderer, lay(self, renderer))
                return hit[2]

            Axis._update_ticks, Text._get_layout = _update_ticks, _get_layout
            from matplotlib.axes import Axes  # noqa: PLC0415

            owner = next(c for c in Axes.__mro__ if "_update_title_position" in c.__dict__)
            title_orig = owner.__dict__["_update_title_position"]
            _MEMO_STATE["title"] = (owner, title_orig)
            if _is_matplotlibs(title_orig):          # (a method someone else replaced stays theirs)
                owner._update_title_position = _title_position_method(title_orig)
            targets = _text_memo_targets()
            orig = {name: getattr(cls, attr) for name, (cls, attr) in targets.items()}
            _MEMO_STATE["text"] = (targets, orig)
            memo = _text_memo_methods(orig)
            if _text_memos_ok(orig, memo):
                for name, (cls, attr) in targets.items():
                    if _is_matplotlibs(orig[name]):      # (a method someone else replaced stays theirs)
                        setattr(cls, attr, memo[name])
            import matplotlib.backends.backend_svg as backend_svg
            import matplotlib.colors as mcolors

            _MEMO_STATE["hex"] = backend_svg.rgb2hex
            if backend_svg.rgb2hex is mcolors.to_hex:  # (matplotlib's own: its memo; else left as it is)
                backend_svg.rgb2hex = _hex_memo(mcolors.to_hex)
        _MEMO_STATE["depth"] += 1
    _MEMO_LOCAL.fig, _MEMO_LOCAL.ticks, _MEMO_LOCAL.texts = fig, {}, {}
    try:
        yield
    finally:
        _MEMO_LOCAL.fig = _MEMO_LOCAL.ticks = _MEMO_LOCAL.texts = None
        with _MEMO_LOCK:
            _MEMO_STATE["depth"] -= 1
            if _MEMO_STATE["depth"] == 0:
                Axis._update_ticks, Text._get_layout = _MEMO_STATE["saved"]
                owner, title_orig = _MEMO_STATE["title"]
                owner._update_title_position = title_orig
                targets, orig = _MEMO_STATE["text"]
                for name, (cls, attr) in targets.items():
                    setattr(cls, attr, orig[name])
                import matplotlib.backends.backend_svg as backend_svg

                backend_svg.rgb2hex = _MEMO_STATE["hex"]


def _execute_layout(fig: Figure) -> None:
    """Run ``fig``'s layout engine (if any) now, its tick updates and text layouts memoised as in a save
    (:func:`_save_memos`: the same positions, each tick set and text measured once per state)."""
    eng = fig.get_layout_engine()
    if eng is not None:
        with _save_memos(fig):
            eng.execute(fig)


def tight_layout(fig: Figure, **kw) -> None:
    """``fig.tight_layout(**kw)`` with the tick updates and text layouts memoised (:func:`_save_memos`):
    the same layout."""
    with _save_memos(fig):
        fig.tight_layout(**kw)


def _savefig(fig: Figure, path, layout_renderer=None, **kw) -> None:
    with _layout_only_first_pass(fig, layout_renderer):
        fig.savefig(path, **kw)


#: zlib level of matplotlib's PNG writer where it writes (``_FAST_PNG = False``, and the reference paths;
#: PIL's ``compress_level``; PIL's default is 6): the same pixels, the
#: encoding ~1/3 faster, the report's figures +0.2 % in all (small ones up to +15 %;
#: benchmarks/results/figures-save.md).
PNG_COMPRESS_LEVEL = 2
_PNG_RC = {"svg.hashsalt": "fbwhq", "path.simplify": True}
_SVG_RC = {"svg.hashsalt": "fbwhq", "path.simplify": True, "svg.fonttype": "none"}
_SVG_METADATA = {"Date": None, "Creator": None}


def _is_placeholder(fig: Figure) -> bool:
    return type(fig.get_layout_engine()).__name__ == "PlaceHolderLayoutEngine"   # a layout already settled


#: PNG files are written by :func:`fbwhq._png.encode_png` (each row Up-filtered in numpy, deflated by zlib at
#: level 3 -- 2.4x faster than Pillow, +0.7 % bytes in all: benchmarks/results/figures-png.md) with the chunks matplotlib's writer gives them (the metadata's text,
#: pHYs). False: matplotlib's writer (Pillow at :data:`PNG_COMPRESS_LEVEL`): the same pixels
#: (tests/test_png_writer.py).
_FAST_PNG = True


def _png_text(metadata) -> dict:
    """The text chunks matplotlib's ``imsave`` writes for ``metadata``: its "Software" entry unless
    ``metadata`` overrides it (None leaves a key out)."""
    return {"Software": f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/", **(metadata or {})}


def _write_png(path, canvas: FigureCanvasAgg, dpi: float, metadata=None) -> None:
    """Write ``canvas``'s Agg buffer (drawn) to ``path`` as PNG: :func:`fbwhq._png.write_png` with
    :func:`_png_text`'s chunks and ``dpi``'s pHYs where :data:`_FAST_PNG`, else matplotlib's ``imsave`` at
    :data:`PNG_COMPRESS_LEVEL` (the same pixels)."""
    if _FAST_PNG:
        from ._png import write_png  # noqa: PLC0415

        write_png(path, canvas.buffer_rgba(), dpi=dpi, text=_png_text(metadata))
    else:
        import matplotlib.image as mimage  # noqa: PLC0415

        mimage.imsave(path, canvas.buffer_rgba(), format="png", origin="upper", dpi=dpi,
                      metadata=metadata, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})


@contextlib.contextmanager
def _png_writer(canvas: FigureCanvasAgg):
    """Within the block ``fig.savefig(path, format="png", metadata=..., pil_kwargs={"compress_level": ...})``
    on ``canvas`` writes with :func:`_write_png` (where :data:`_FAST_PNG`): the canvas's ``print_png`` is,
    on this canvas object only, one that draws it as matplotlib's does (``FigureCanvasAgg.draw``) and
    writes the buffer at the figure's dpi; any other target or Pillow option goes to matplotlib's own
    ``print_png``. (If matplotlib stopped looking the method up on the canvas, its own writer would run:
    the same pixels.)"""
    if not _FAST_PNG or type(canvas).print_png is not FigureCanvasAgg.print_png or "print_png" in vars(canvas):
        yield
        return
    own = canvas.print_png

    def print_png(filename_or_obj, *, metadata=None, pil_kwargs=None, **kw):
        if not isinstance(filename_or_obj, (str, os.PathLike)) or set(pil_kwargs or {}) - {"compress_level"}:
            return own(filename_or_obj, metadata=metadata, pil_kwargs=pil_kwargs)
        FigureCanvasAgg.draw(canvas)
        _write_png(filename_or_obj, canvas, canvas.figure.dpi, metadata)
        return None

    canvas.print_png = print_png
    try:
        yield
    finally:
        del canvas.print_png


def save_png(fig: Figure, path: str | os.PathLike, dpi: int = 100) -> Path:
    """Write ``fig`` as PNG with fixed metadata: the same figure gives the same bytes.

    Parameters
    ----------
    fig : Figure
        The figure.
    path : path-like
        Output file.
    dpi : int
        Resolution [dots per inch].
    """
    return _save_png(fig, path, dpi)


def _save_png(fig: Figure, path, dpi: int, for_svg: bool = False) -> Path:
    """:func:`save_png`; ``for_svg``: the layout leaves room for the SVG's text too (:func:`_layout_renderer`)."""
    path = Path(path)
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    lay = (_layout_renderer(fig, dpi) if for_svg and fig.get_layout_engine() is not None
           and not _is_placeholder(fig) else None)     # (a settled figure is not laid out again)
    with matplotlib.rc_context(_PNG_RC), (_layout_kept(fig) if _is_placeholder(fig) else contextlib.nullcontext()), \
            _png_writer(fig.canvas):
        _savefig(fig, path, lay, format="png", dpi=dpi, metadata=dict(PNG_METADATA),
                 pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


class _NeedsTwoDraws(Exception):
    """An artist asks the one-draw save (:class:`_PngAndSvg`) for what only a format's own renderer does
    (rasterising inside a vector file, an Agg filter): the figure is saved by two draws instead."""


class _SvgText:
    """Stands for a Text artist before the SVG renderer: its transform followed by the scaling to the
    SVG's units (the SVG writes an anchored text at its transformed position); the rest is the text's."""
    __slots__ = ("_text", "_scale")

    def __init__(self, text, scale):
        self._text, self._scale = text, scale

    def get_transform(self):
        return self._text.get_transform() + self._scale

    def __getattr__(self, name):
        return getattr(self._text, name)


class _PngAndSvg:
    """One drawing of a figure into both files: the renderer the artists see is the PNG's Agg renderer
    (every measurement, ``points_to_pixels``, text extents, the dpi: its answers), and each drawing call
    goes to it and to an SVG renderer, with every position scaled from the PNG's pixels to the SVG's
    points (``k = 72 / dpi``: the paths' and markers' transforms, the offsets of collections, the clip
    boxes and paths, the text positions and anchors). What stays in points is handed on as it is (line
    widths, dashes, font sizes: each renderer converts them itself). A plain text gets the width the PNG
    drew it at (``textLength``, in SVG units), so any SVG viewer's font fills exactly the place the
    layout and the legends left for it; the SVG is then the PNG's picture, not a second layout of it
    (the SVG backend's own text metrics differ from the 100-dpi Agg renderer's by -7 % to +8 %).

    matplotlib's own drawing code is not changed: ``Figure.draw`` runs once, with this renderer; the
    two renderers are matplotlib's (``RendererAgg``, ``RendererSVG``). Rasterised artists (a colorbar's
    solids) go into the SVG as an image, as matplotlib's ``MixedModeRenderer`` puts them there: drawn
    into an Agg raster of the figure at the PNG's dpi, cropped to what was drawn, placed in points. An
    Agg filter raises :class:`_NeedsTwoDraws` (the caller then saves by two draws)."""

    def __init__(self, agg, svg, dpi: float):
        from matplotlib.transforms import Affine2D  # noqa: PLC0415

        self._agg, self._svg = agg, svg
        self._k = 72.0 / dpi
        self._scale = Affine2D().scale(self._k)
        self._text_length = matplotlib.rcParams["svg.fonttype"] == "none"
        self._raster = None        # while rasterising: the Agg raster that stands for the SVG

    def __getattr__(self, name):           # everything the artists ask of the renderer: the PNG's
        return getattr(self._agg, name)

    def _gc(self, gc):
        """``gc`` for the SVG: a copy with its clip box and clip path in the SVG's units."""
        from matplotlib.transforms import Bbox, TransformedPath  # noqa: PLC0415

        g = self._svg.new_gc()
        g.copy_properties(gc)
        box = gc.get_clip_rectangle()
        if box is not None:
            g.set_clip_rectangle(Bbox(box.get_points() * self._k))
        path, affine = gc.get_clip_path()
        if path is not None:
            g.set_clip_path(TransformedPath(path, affine + self._scale))
        return g

    def start_rasterizing(self):
        from matplotlib.backends.backend_agg import RendererAgg  # noqa: PLC0415

        self._raster = RendererAgg(self._agg.width, self._agg.height, self._agg.dpi)

    def stop_rasterizing(self):
        raster, self._raster = self._raster, None
        img = np.asarray(raster.buffer_rgba())
        rows, cols = np.nonzero(img[..., 3].any(axis=1))[0], np.nonzero(img[..., 3].any(axis=0))[0]
        if rows.size:
            y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            self._svg.draw_image(self._svg.new_gc(), x0 * self._k, (img.shape[0] - y1) * self._k,
                                 img[y0:y1, x0:x1][::-1])

    def start_filter(self):
        raise _NeedsTwoDraws("agg filter")

    def stop_filter(self, post_processing):     # (called on the way out of the artist that asked)
        raise _NeedsTwoDraws("agg filter")

    def open_group(self, s, gid=None):
        if self._raster is None:         # (while rasterising, as in MixedModeRenderer: no SVG group)
            self._svg.open_group(s, gid=gid)

    def close_group(self, s):
        if self._raster is None:
            self._svg.close_group(s)

    def draw_path(self, gc, path, transform, rgbFace=None):
        self._agg.draw_path(gc, path, transform, rgbFace)
        if self._raster is not None:
            return self._raster.draw_path(gc, path, transform, rgbFace)
        self._svg.draw_path(self._gc(gc), path, transform + self._scale, rgbFace)

    def draw_markers(self, gc, marker_path, marker_trans, path, trans, rgbFace=None):
        self._agg.draw_markers(gc, marker_path, marker_trans, path, trans, rgbFace)
        if self._raster is not None:
            return self._raster.draw_markers(gc, marker_path, marker_trans, path, trans, rgbFace)
        self._svg.draw_markers(self._gc(gc), marker_path, marker_trans + self._scale, path,
                               trans + self._scale, rgbFace)

    def draw_path_collection(self, gc, master_transform, paths, all_transforms, offsets, offset_trans,
                             *args, **kwargs):
        self._agg.draw_path_collection(gc, master_transform, paths, all_transforms, offsets, offset_trans,
                                       *args, **kwargs)
        if self._raster is not None:
            return self._raster.draw_path_collection(gc, master_transform, paths, all_transforms, offsets,
                                                     offset_trans, *args, **kwargs)
        self._svg.draw_path_collection(self._gc(gc), master_transform + self._scale, paths, all_transforms,
                                       offsets, offset_trans + self._scale, *args, **kwargs)

    def draw_quad_mesh(self, gc, master_transform, mesh_width, mesh_height, coordinates, offsets,
                       offset_trans, facecolors, antialiased, edgecolors):
        self._agg.draw_quad_mesh(gc, master_transform, mesh_width, mesh_height, coordinates, offsets,
                                 offset_trans, facecolors, antialiased, edgecolors)
        if self._raster is not None:
            return self._raster.draw_quad_mesh(gc, master_transform, mesh_width, mesh_height, coordinates,
                                               offsets, offset_trans, facecolors, antialiased, edgecolors)
        self._svg.draw_quad_mesh(self._gc(gc), master_transform + self._scale, mesh_width, mesh_height,
                                 coordinates, offsets, offset_trans + self._scale, facecolors, antialiased,
                                 edgecolors)

    def draw_gouraud_triangles(self, gc, triangles_array, colors_array, transform):
        self._agg.draw_gouraud_triangles(gc, triangles_array, colors_array, transform)
        if self._raster is not None:
            return self._raster.draw_gouraud_triangles(gc, triangles_array, colors_array, transform)
        self._svg.draw_gouraud_triangles(self._gc(gc), triangles_array, colors_array, transform + self._scale)

    def draw_image(self, gc, x, y, im, transform=None):
        if transform is None:
            self._agg.draw_image(gc, x, y, im)
        else:
            self._agg.draw_image(gc, x, y, im, transform)
        if self._raster is not None:
            return (self._raster.draw_image(gc, x, y, im) if transform is None
                    else self._raster.draw_image(gc, x, y, im, transform))
        self._svg.draw_image(self._gc(gc), x * self._k, y * self._k, im,
                             None if transform is None else transform + self._scale)

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        self._agg.draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        if self._raster is not None:
            return self._raster.draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        k, svg = self._k, self._svg
        m = None if mtext is None else _SvgText(mtext, self._scale)
        if not (self._text_length and not ismath and s.strip()):
            svg.draw_text(self._gc(gc), x * k, y * k, s, prop, angle, ismath=ismath, mtext=m)
            return
        width = self._agg.get_text_width_height_descent(s, prop, False)[0] * k
        writer = svg.writer
        element = writer.element

        def with_length(tag, text=None, attrib=None, **extra):
            if tag == "text":
                attrib = {**(attrib or {}), "textLength": _svg_number(width), "lengthAdjust": "spacingAndGlyphs"}
            return element(tag, text, attrib, **extra)

        own = vars(writer).get("element")      # (the writer's fast element, if it has one)
        writer.element = with_length
        try:
            svg.draw_text(self._gc(gc), x * k, y * k, s, prop, angle, ismath=ismath, mtext=m)
        finally:
            if own is None:
                del writer.element
            else:
                writer.element = own


def _svg_number(x: float) -> str:
    """A number as the SVG backend writes its coordinates (6 decimals, trailing zeros dropped)."""
    return f"{x:f}".rstrip("0").rstrip(".")


def _one_draw_possible(fig: Figure) -> bool:
    """The save's settings leave the figure as it is (no tight bounding box, no save colours other than
    the figure's own, no transparency): then one drawing serves both files (:class:`_PngAndSvg`)."""
    rc = matplotlib.rcParams
    return (rc["savefig.bbox"] is None and not rc["savefig.transparent"]
            and all(str(rc[f"savefig.{c}"]) == "auto" for c in ("facecolor", "edgecolor")))


#: Escaped SVG names and quoted attribute values (``backend_svg._escape_cdata``,
#: ``_quote_escape_attrib``) of strings up to ``_XML_MEMO_LEN`` characters, kept across saves.
_XML_MEMO: dict = {"cdata": {}, "attrib": {}}
_XML_MEMO_LEN = 160
_XML_CHECK: dict = {}


def _fast_xml_methods(writer, mod):
    """(start, element) for the SVG writer ``writer`` (``mod._XMLWriter``, matplotlib's): the same text
    written as its own ``start`` and ``element`` write it, each start tag in one ``write`` and the
    escaping of names and short attribute values taken from :data:`_XML_MEMO`."""
    esc, quote = mod._escape_cdata, mod._quote_escape_attrib
    write, flush, tags = writer._XMLWriter__write, writer._XMLWriter__flush, writer._XMLWriter__tags
    indentation = writer._XMLWriter__indentation
    cdata, attrs, longest = _XML_MEMO["cdata"], _XML_MEMO["attrib"], _XML_MEMO_LEN
    data, end = writer.data, writer.end

    def start(tag, attrib=None, **extra):
        flush()
        t = cdata.get(tag)
        if t is None:
            t = _memo_put(cdata, tag, esc(tag))
        writer._XMLWriter__data = []
        tags.append(t)
        out = [indentation[:len(tags) - 1], "<", t]
        items = ({**attrib, **extra} if attrib else extra).items() if extra else (attrib.items() if attrib else ())
        for k, v in items:
            if v:
                ek = cdata.get(k)
                if ek is None:
                    ek = _memo_put(cdata, k, esc(k))
                if len(v) <= longest:
                    qv = attrs.get(v)
                    if qv is None:
                        qv = _memo_put(attrs, v, quote(v))
                else:
                    qv = quote(v)
                out.append(f" {ek}={qv}")
        write("".join(out))
        writer._XMLWriter__open = 1
        return len(tags) - 1

    def element(tag, text=None, attrib=None, **extra):
        start(tag, {} if attrib is None else attrib, **extra)
        if text:
            data(text)
        end(indent=False)

    return start, element


def _xml_sample(writer):
    w = writer
    w.start("svg", {"xmlns": "http://www.w3.org/2000/svg", "width": "10pt", "e": ""}, version="1.1")
    w.comment("a -- b & <c>")
    w.start("g", id="a&b")
    w.element("path", d="M 0 0 L 1 1 " * 30, style="fill: #ff0000; stroke: 'x'", **{"clip-path": 'url(#p"1)'})
    w.element("text", "ζ < 1 & \"q\"", {"x": "1", "y": "2", "style": "font: 'DejaVu Sans'"})
    w.start("defs")
    w.end("defs")
    w.element("rect", attrib={"a": "b\"'c"})
    w.data("x & y")
    w.end("g")
    w.close(0)


def _fast_xml_ok(mod) -> bool:
    """Whether :func:`_fast_xml_methods` write a sample (attributes quoted each way, escapes, long and
    short values, comments, text, nested and empty elements) as matplotlib's writer does: once per
    writer class; where not, the writer's own methods."""
    import io

    cls = getattr(mod, "_XMLWriter", None)
    if _XML_CHECK.get("of") != (cls, getattr(cls, "start", None), getattr(cls, "element", None)):
        _XML_CHECK.clear()
        _XML_CHECK["of"] = (cls, getattr(cls, "start", None), getattr(cls, "element", None))
        try:
            ref, new = io.StringIO(), io.StringIO()
            _xml_sample(cls(ref))
            w = cls(new)
            w.start, w.element = _fast_xml_methods(w, mod)
            _xml_sample(w)
            _xml_sample(w)              # (again: from the memo)
            _xml_sample(cls(ref))
            _XML_CHECK["ok"] = ref.getvalue() == new.getvalue()
        except Exception:                  # (another matplotlib: its own writer)
            _XML_CHECK["ok"] = False
    return _XML_CHECK["ok"]


def _fast_xml_writer(svg) -> None:
    """The SVG renderer ``svg``'s writer given :func:`_fast_xml_methods` (on that writer object only)
    where :func:`_fast_xml_ok`."""
    import matplotlib.backends.backend_svg as mod  # noqa: PLC0415

    if isinstance(svg.writer, getattr(mod, "_XMLWriter", ())) and _fast_xml_ok(mod):
        svg.writer.start, svg.writer.element = _fast_xml_methods(svg.writer, mod)


#: The one-drawing save writes its SVG with :func:`_fast_xml_writer` (False: matplotlib's writer as it is;
#: the same bytes: tests/test_plots_save.py).
_FAST_SVG_WRITER = True


def _save_png_and_svg(fig: Figure, path: Path, dpi: int) -> list[Path]:
    """PNG and SVG of ``fig`` from one ``Figure.draw`` (:class:`_PngAndSvg`), inside :func:`_save_memos`.

    The layout engine (if it is still on) runs first, as in the PNG's save, measuring each text as the
    larger of both formats' extents (:func:`_layout_renderer`); the drawing then keeps that layout. The
    PNG is the Agg canvas written as :func:`save_png` writes it (the same bytes); the SVG is written by
    matplotlib's SVG renderer with the figure at the PNG's dpi and every position scaled to points."""
    from matplotlib.backends.backend_svg import RendererSVG  # noqa: PLC0415

    svg_path = path.with_suffix(".svg")
    canvas = fig.canvas
    old_dpi = fig.dpi
    if old_dpi != dpi:
        fig.dpi = dpi
    try:
        if fig.get_layout_engine() is not None and not _is_placeholder(fig) and fig.axes:
            lay = _layout_renderer(fig, dpi)
            _aspects_and_layout(fig, lay, lay)
        with matplotlib.rc_context(_SVG_RC), _layout_kept(fig):
            agg = canvas.get_renderer()
            agg.clear()
            w, h = fig.get_size_inches()
            canvas._is_saving = True
            try:
                with open(svg_path, "w", encoding="utf-8") as fh:
                    svg = RendererSVG(w * 72, h * 72, fh, image_dpi=dpi, metadata=dict(_SVG_METADATA))
                    if _FAST_SVG_WRITER:
                        _fast_xml_writer(svg)
                    fig.draw(_PngAndSvg(agg, svg, dpi))
                    svg.finalize()
            finally:
                canvas._is_saving = False
            _write_png(path, canvas, dpi, dict(PNG_METADATA))
    finally:
        if fig.dpi != old_dpi:
            fig.dpi = old_dpi
    return [path, svg_path]


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 100, *, svg: bool = True) -> list[Path]:
    """Write ``fig`` as PNG (:func:`save_png`) and, with ``svg``, as SVG beside it (same name,
    ``.svg``), both reproducible (fixed hash salt, no date or software stamp). Returns the paths.

    Both files come from one drawing of the figure (:class:`_PngAndSvg`): the PNG's bytes are those
    :func:`save_png` writes, and the SVG is the same picture (every artist where the PNG drew it, each
    plain text given the width the PNG drew it at). The layout engine (constrained layout) runs once,
    measuring each text as the larger of the PNG's and the SVG's extent (:func:`_layout_renderer`). Tick
    updates, text layouts and parsed mathtext are reused within the save, text extents, glyphs and a
    text's pixels across saves (:func:`_save_memos`, byte-neutral); the SVG's writer is
    :func:`_fast_xml_writer`'s (the same text). Where one drawing cannot serve both (a rasterised artist, an Agg filter, or savefig
    settings that change the figure: :func:`_one_draw_possible`) the two formats are drawn one after the
    other (:func:`_save_figure_two_draws`, the path of session 6). ``_save_figure_reference`` is the path
    before session 5 (each format laid out by its own renderer); tests/test_plots_save.py compares the
    three."""
    path = Path(path)
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    if svg and _one_draw_possible(fig):
        with _save_memos(fig):
            try:
                return _save_png_and_svg(fig, path, dpi)
            except _NeedsTwoDraws:
                pass
    return _save_figure_two_draws(fig, path, dpi, svg=svg)


def _save_figure_two_draws(fig: Figure, path: str | os.PathLike, dpi: int = 100, *, svg: bool = True) -> list[Path]:
    """:func:`save_figure` by two drawings (session 6): the PNG's (laying out with both formats' text
    extents), then the SVG's with that layout kept (the SVG backend's own text metrics inside it)."""
    with _save_memos(fig):
        png = _save_png(fig, path, dpi, for_svg=svg)
        out = [png]
        if svg:
            p = Path(path).with_suffix(".svg")
            with matplotlib.rc_context(_SVG_RC), _layout_kept(fig):
                fig.savefig(p, format="svg", metadata=dict(_SVG_METADATA))
            out.append(p)
    return out


def _save_figure_reference(fig: Figure, path: str | os.PathLike, dpi: int = 100, *, svg: bool = True) -> list[Path]:
    """The reference of :func:`save_figure` (as it was before session 5): no memos, the placeholder
    engine's empty first pass run, PIL's default PNG compression."""
    path = Path(path)
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    with matplotlib.rc_context(_PNG_RC):
        _savefig(fig, path, format="png", dpi=dpi, metadata=dict(PNG_METADATA))
    out = [path]
    if svg:
        p = path.with_suffix(".svg")
        with matplotlib.rc_context(_SVG_RC):
            _savefig(fig, p, format="svg", metadata=dict(_SVG_METADATA))
        out.append(p)
    return out


# --------------------------------------------------------------------------- fixed layouts

#: Figures this module lays out itself draw on a fixed grid (:func:`_grid_layout`: margins from the
#: texts that are there, measured once) instead of matplotlib's constrained / tight layout. False: the
#: reference path (the layout engines, as before session 7; tests/test_figure_layouts_plane.py compares).
_FIXED_LAYOUTS = True


#: Sizes and boxes of strings measured by :func:`_measurer`, kept across the figures of the process (the
#: report's figures share most of their tick labels, axis labels and titles): keyed on the renderer's kind and
#: dpi, the rcParams that change text metrics, the font (FontProperties' hash: family, style, weight, size,
#: math font family) and every Text property the measurement takes; at most ``_MEASURED_MAX`` entries (then
#: it starts again).
_MEASURED: dict = {}
_MEASURED_MAX = 20_000


def _measurer(fig, renderer):
    """``measure(text, s=None) -> (w, h)`` [px]: the window extent of Text ``text`` (with the string ``s``
    instead of its own, when given), by matplotlib's own text layout on ``renderer`` (a stand-in Text of
    the same font, rotation and line spacing); each string measured once per font and renderer kind and dpi
    in the process (:data:`_MEASURED`). ``measure.extent(text, s)``: the box about the text's anchor by its
    alignment."""
    from matplotlib.text import Text  # noqa: PLC0415

    scratch: dict = {}
    rc = matplotlib.rcParams
    where = (type(renderer).__name__, float(renderer.dpi), rc["text.hinting"], rc["text.hinting_factor"],
             rc["text.kerning_factor"], rc["text.usetex"], rc["text.parse_math"])
    if len(_MEASURED) >= _MEASURED_MAX:
        _MEASURED.clear()
    sizes = boxes = _MEASURED
    # (the two kinds of stand-in keyed apart: a size key has 4 items before the string, an extent key 7)

    def measure(text, s=None):
        if s is None:
            if not text.get_visible() or not text.get_text():
                return 0.0, 0.0
            s = text.get_text()
        if not s:
            return 0.0, 0.0
        key = (hash(text.get_fontproperties()), text.get_fontproperties().get_size_in_points(),
               text.get_rotation(), text.get_linespacing(), s, where)
        hit = sizes.get(key)
        if hit is None:
            t = scratch.get(key[:4])
            if t is None:
                t = scratch[key[:4]] = Text(0, 0, "", fontproperties=text.get_fontproperties(),
                                            rotation=text.get_rotation(), linespacing=text.get_linespacing())
                t.set_figure(fig)
            t.set_text(s)
            bb = t.get_window_extent(renderer)
            hit = sizes[key] = (bb.width, bb.height)
        return hit

    def extent(text, s):
        """(x0, x1, y0, y1) [px] of Text ``text``'s box with the string ``s`` about its anchor point, by its
        alignment (``ha``, ``va``) and rotation: where the box lies around the point it is drawn at."""
        from matplotlib.transforms import IdentityTransform  # noqa: PLC0415

        key = (hash(text.get_fontproperties()), text.get_fontproperties().get_size_in_points(), text.get_rotation(),
               text.get_linespacing(), text.get_horizontalalignment(), text.get_verticalalignment(),
               text.get_rotation_mode(), s, where)
        hit = boxes.get(key)
        if hit is None:
            t = scratch.get(key[:7])
            if t is None:
                t = scratch[key[:7]] = Text(0, 0, "", fontproperties=text.get_fontproperties(),
                                            rotation=text.get_rotation(), linespacing=text.get_linespacing(),
                                            ha=key[4], va=key[5], rotation_mode=key[6],
                                            transform=IdentityTransform())
                t.set_figure(fig)
            t.set_text(s)
            bb = t.get_window_extent(renderer)
            hit = boxes[key] = (bb.x0, bb.x1, bb.y0, bb.y1)
        return hit

    measure.renderer = renderer
    measure.extent = extent
    return measure


def _tick_labels_drawn(axis, *, minor_flag: bool = False):
    """([(pixel position along the axis, label)], offset text) of the tick labels ``axis`` will draw
    where it is now: its locators and formatters called as ``Axis._update_ticks`` calls them (all locations
    formatted together, the minor locations on a major one left out), kept where the location lies in the
    view, without making Tick objects; the offset text as the major formatter gives it then. ``minor_flag``:
    each label with a third item, whether it is a minor tick's."""
    from matplotlib.ticker import NullLocator  # noqa: PLC0415

    lo, hi = sorted(axis.get_view_interval())
    tr = axis.get_transform()
    tlo, thi = sorted(float(v) for v in tr.transform([lo, hi]))
    out = []
    major_tl = None
    for t in (axis.major, axis.minor):
        if isinstance(t.locator, NullLocator):
            continue
        locs = np.asarray(t.locator(), dtype=float)
        tl = np.asarray(tr.transform(locs), dtype=float) if locs.size else locs
        if t is axis.minor and major_tl is not None and major_tl.size and locs.size and axis.remove_overlapping_locs:
            # (the minor locations on a major one are not drawn: Axis.get_minorticklocs' rule and tolerance)
            dup = np.isclose(tl[:, None], major_tl[None, :], atol=(thi - tlo) * 1e-5, rtol=0).any(axis=1)
            locs, tl = locs[~dup], tl[~dup]
        if t is axis.major:
            major_tl = tl
        labels = t.formatter.format_ticks(locs)
        keep = [i for i, (drawn, lab) in enumerate(zip(_in_view_mask(axis, locs), labels)) if drawn and lab]
        if not keep:
            continue
        xy = np.ones((len(keep), 2))
        xy[:, 0 if axis.axis_name == "x" else 1] = locs[keep]
        px = axis.axes.transData.transform(xy)[:, 0 if axis.axis_name == "x" else 1]
        for i, pos in zip(keep, px.tolist()):
            out.append((pos, labels[i], t is axis.minor) if minor_flag else (pos, labels[i]))
    major = axis.major.formatter
    return out, (major.get_offset() if not isinstance(axis.major.locator, NullLocator) else "")


def _axis_tick_labels(axis, measure, exact: bool):
    """The tick labels ``axis`` draws at its default side (label1: left / bottom) with their sizes, as
    (position [px], (w, h) [px], offset from the spine [px]), all labels (:func:`_tick_labels_drawn`) and its
    offset text. ``exact``: only the visible labels (a shared axis' inner ones are switched off) and a
    visible offset text, each kind (major, minor) off the spine by its own ticks' padding; else every label
    by the major ticks'."""
    from matplotlib.ticker import NullLocator  # noqa: PLC0415

    k = axis.axes.figure.dpi / 72.0
    major = axis.majorTicks[0]
    if exact and not major.label1.get_visible() and isinstance(axis.minor.locator, NullLocator):
        # (no label drawn, as on a shared axis' inner side: the locators are not asked)
        return [], [], "", (major.get_tick_padding() + major.get_pad()) * k
    labs, offset = _tick_labels_drawn(axis, minor_flag=True)
    if exact and not axis.offsetText.get_visible():
        offset = ""
    minor = axis.minorTicks[0] if exact and any(m for _, _, m in labs) else None
    out = []
    for p, s, m in labs:
        tick = minor if exact and m else major
        if not exact or tick.label1.get_visible():
            out.append((p, measure(tick.label1, s), (tick.get_tick_padding() + tick.get_pad()) * k))
    return out, labs, offset, (major.get_tick_padding() + major.get_pad()) * k


def _decorations(ax, measure, *, exact: bool = False) -> tuple:
    """(left, right, bottom, top [px], tick labels) that ``ax``'s tick labels, axis labels, offset texts
    and title take beyond its (active) box, from the strings it will draw (:func:`_tick_labels_drawn`) as
    matplotlib places them: tick labels ``tick padding + pad`` off the spine, the axis label
    ``labelpad`` beyond the tick labels, the title where it is (``axes.titlepad`` above the box).
    ``exact``: labels switched off (a shared axis' inner ones) not counted, the minor ones off the spine by
    the minor ticks' padding, the y tick labels' boxes where their vertical alignment (center_baseline)
    puts them (else: every label, by the major ticks' padding, centred on its tick). For axes with matplotlib's default sides (y ticks and label at the left, x at the bottom), as the figures
    laid out by :func:`_grid_layout` have them."""
    fig = ax.figure
    k = fig.dpi / 72.0
    box = ax.bbox
    left = right = bottom = top = oy = ow_y = 0.0
    ya, xa = ax.yaxis, ax.xaxis
    texts = []
    if ya.get_visible():
        sized, labs, offset, off0 = _axis_tick_labels(ya, measure, exact)
        texts.append((tuple(t for _, t, _ in labs), offset))
        left = max((off + w for _, (w, _), off in sized), default=0.0 if exact else off0)
        if exact:                      # each label's box where its alignment (center_baseline) puts it
            tick = ya.majorTicks[0]
            for p, s_, m in labs:
                lab = ya.minorTicks[0].label1 if m else tick.label1
                if lab.get_visible():
                    _, _, e0, e1 = measure.extent(lab, s_)
                    top, bottom = max(top, p + e1 - box.y1), max(bottom, box.y0 - (p + e0))
        else:
            for p, (_, h), _ in sized:        # half a label above the top / below the bottom
                top = max(top, p + h / 2 - box.y1)
                bottom = max(bottom, box.y0 - (p - h / 2))
        lw, _ = measure(ya.label)
        if lw:
            left += ya.labelpad * k + lw
        ow_y, oy = measure(ya.offsetText, offset)
        if oy:
            top = max(top, ya.OFFSETTEXTPAD * k + oy)
    if xa.get_visible():
        sized, labs, offset, off0 = _axis_tick_labels(xa, measure, exact)
        texts.append((tuple(t for _, t, _ in labs), offset))
        below = max((off + h for _, (_, h), off in sized), default=0.0 if exact else off0)
        for p, (w, _), _ in sized:
            left = max(left, box.x0 - (p - w / 2))
            right = max(right, p + w / 2 - box.x1)
        _, lh = measure(xa.label)
        bottom = max(bottom, below + (xa.labelpad * k + lh if lh else 0.0))
        _, oh = measure(xa.offsetText, offset)
        if oh:
            bottom = max(bottom, below + xa.OFFSETTEXTPAD * k + oh)
    if ax.title.get_visible() and ax.title.get_text():   # where it is (its place follows the axes' box)
        tb = ax.title.get_window_extent(measure.renderer)
        # (matplotlib moves it above the y offset text, at the axes' top left, where the two would meet)
        lift = ya.OFFSETTEXTPAD * k + oy if oy and tb.x0 < box.x0 + ow_y else 0.0
        top = max(top, tb.y1 - box.y1 + lift)
    return left, right, bottom, top, texts


def _fully_clipped(a, ax) -> bool:
    """``a`` is drawn clipped to ``ax``'s box (so it takes no room outside it): the rule of
    ``Artist._fully_clipped_to_axes`` by public getters."""
    from matplotlib.transforms import TransformedPatchPath  # noqa: PLC0415

    clip_box, clip_path = a.get_clip_box(), a.get_clip_path()
    return (a.get_clip_on() and (clip_box is not None or clip_path is not None)
            and (clip_box is None or np.all(np.asarray(clip_box.bounds) == np.asarray(ax.bbox.bounds)))
            and (clip_path is None or (isinstance(clip_path, TransformedPatchPath)
                                       and getattr(clip_path, "_patch", None) is ax.patch)))


def _layout_extras(ax) -> list:
    """``ax``'s artists that ``Axes.get_tightbbox(for_layout_only=True)`` counts besides its axis, spines and
    titles: visible, in the layout, not drawn clipped to the axes (texts, annotations with their arrows,
    legends, the tick marks of :class:`_MajorTickLines`)."""
    skip = {id(a) for a in (ax.xaxis, ax.yaxis, ax.title, getattr(ax, "_left_title", None),
                            getattr(ax, "_right_title", None), ax.patch, *ax.spines.values())}
    return [a for a in ax.get_children()
            if id(a) not in skip and a.get_visible() and a.get_in_layout() and not _fully_clipped(a, ax)]


def _extra_overhangs(ax, renderer, artists=None) -> tuple:
    """(left, right, bottom, top [px]) that ``ax``'s other artists in the layout (``artists``, by default
    :func:`_layout_extras`) take beyond its box, each measured by its own ``get_tightbbox``."""
    box = ax.bbox
    left = right = bottom = top = 0.0
    for a in (_layout_extras(ax) if artists is None else artists):
        bb = a.get_tightbbox(renderer)
        if bb is None or not (0 < bb.width < np.inf and 0 < bb.height < np.inf):
            continue
        left, right = max(left, box.x0 - bb.x0), max(right, bb.x1 - box.x1)
        bottom, top = max(bottom, box.y0 - bb.y0), max(top, bb.y1 - box.y1)
    return left, right, bottom, top


class _InViewLocator(matplotlib.ticker.Locator):
    """``inner``'s tick locations that lie in the view (to 1e-6 of its span, in the axis' scale): the
    ticks matplotlib draws (``Axis._update_ticks`` keeps those within 1e-10 of the view) and a few more at
    most, so that the axis makes Tick objects (~1 ms each) only for them. The locations the inner locator
    gave last and which were kept are remembered for :class:`_AllLocsFormatter`."""

    def __init__(self, inner):
        self.inner, self.all, self.kept = inner, None, None

    def set_axis(self, axis):
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def __call__(self):
        locs = np.asarray(self.inner(), dtype=float)
        lo, hi = sorted(self.axis.get_view_interval())
        tr = self.axis.get_transform()
        with np.errstate(invalid="ignore", divide="ignore"):
            tlo, thi = sorted(float(v) for v in tr.transform([lo, hi]))
            tl = np.asarray(tr.transform(locs), dtype=float) if locs.size else locs
        tol = 1e-6 * (thi - tlo) if math.isfinite(thi - tlo) and thi > tlo else 0.0
        keep = ~((tl < tlo - tol) | (tl > thi + tol))      # (NaN: kept, as matplotlib's own test decides it)
        self.all, self.kept = locs, keep
        return locs[keep]

    def tick_values(self, vmin, vmax):
        return self.inner.tick_values(vmin, vmax)

    def view_limits(self, vmin, vmax):
        return self.inner.view_limits(vmin, vmax)

    def nonsingular(self, v0, v1):
        return self.inner.nonsingular(v0, v1)


class _AllLocsFormatter(matplotlib.ticker.Formatter):
    """``inner`` formatting the ticks of an :class:`_InViewLocator` as it formats all the locations the
    wrapped locator gave (its offset, order of magnitude and decimals, a FixedFormatter's labels by
    position, are decided over all of them, as without the wrapper), returning the kept ones' labels."""

    def __init__(self, inner, locator):
        self.inner, self.locator = inner, locator

    def set_axis(self, axis):
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def format_ticks(self, values):
        loc = self.locator
        if (loc.all is not None and len(values) == int(loc.kept.sum())
                and np.array_equal(np.asarray(values, dtype=float), loc.all[loc.kept])):
            labels = self.inner.format_ticks(loc.all)
            return [lab for lab, k in zip(labels, loc.kept) if k]
        return self.inner.format_ticks(values)

    def __call__(self, x, pos=None):
        return self.inner(x, pos)

    def get_offset(self):
        return self.inner.get_offset()

    def format_data(self, value):
        return self.inner.format_data(value)

    def format_data_short(self, value):
        return self.inner.format_data_short(value)


def _ticks_in_view(ax, *, log: bool = False) -> None:
    """Both axes of ``ax`` make (and lay out) only the major ticks they draw (:class:`_InViewLocator`,
    :class:`_AllLocsFormatter`): the same tick labels. Linear axes, and with ``log`` log axes too (their
    major ticks only: the minor ticks are left as they are)."""
    from matplotlib.ticker import NullLocator  # noqa: PLC0415

    scales = ("linear", "log") if log else ("linear",)
    for axis in (ax.xaxis, ax.yaxis):
        loc, fmt = axis.get_major_locator(), axis.get_major_formatter()
        if axis.get_scale() not in scales or isinstance(loc, (NullLocator, _InViewLocator)):
            continue
        wrapped = _InViewLocator(loc)
        axis.set_major_locator(wrapped)
        axis.set_major_formatter(_AllLocsFormatter(fmt, wrapped))


def _grid_layout(fig, axs, nrows: int, ncols: int, *, edge: float, gap, right: float = 0.0,
                 top: float = 0.0, uniform: bool = False, guess=(60.0, 8.0, 42.0, 22.0), passes: int = 4,
                 bottom: float = 0.0, extras: bool = False, grow: bool = False):
    """Place ``axs`` (row-major, ``nrows`` x ``ncols``) on the figure, every axes of a column as wide and
    every axes of a row as tall as the others, each cell's margins the space its texts take
    (:func:`_decorations`), ``edge`` [px] from the figure's edges, ``gap`` [px] (or (between columns,
    between rows)) between neighbouring cells' texts, ``right`` / ``top`` / ``bottom`` [px] kept free for a
    figure legend / title / caption. ``uniform``: one margin for all columns (rows), as ``tight_layout``
    gives. ``extras``: the axes' other artists in the layout (texts, annotations, legends inside or beside
    the axes, tick marks: :func:`_extra_overhangs`) count too, as constrained layout counts them, and the
    tick labels are measured as drawn (:func:`_decorations` ``exact``). ``grow``:
    from the second measurement on, each margin is the largest measured since (not the one measured at the
    guess): the places settle where two sets of ticks alternate (a narrower axes, fewer and narrower tick
    labels, a wider axes, ...) and leave room for every set measured; the measurement stops once it gives
    the margins the axes were placed by (it was made where they stay). An axes
    with a fixed aspect is placed in its cell and shrunk by matplotlib as usual (``apply_aspect``); its
    margins are what its texts take beyond the cell (none where the shrunk box leaves room), as
    constrained layout counts them. The texts depend on the axes' sizes (tick locators): the axes are
    first placed with the margins ``guess`` (left, right, bottom, top) [px] (or one such per row), then
    with the measured ones until a measurement gives the same tick labels and margins (to 0.25 px) as the
    one the axes were placed by (at most ``passes`` measurements). The axes make Tick objects only for
    the ticks they draw (:func:`_ticks_in_view`). Returns the margins the axes were placed by."""
    from matplotlib.transforms import Bbox  # noqa: PLC0415

    renderer = fig.canvas.get_renderer()
    measure = _measurer(fig, renderer)
    W, H = fig.bbox.width, fig.bbox.height
    gx, gy = gap if isinstance(gap, tuple) else (gap, gap)
    cells = [divmod(i, ncols) for i in range(len(axs))]

    def place(L, R, B, T):
        inner_w = (W - right - 2 * edge - (ncols - 1) * gx - sum(L) - sum(R)) / ncols
        inner_h = (H - top - bottom - 2 * edge - (nrows - 1) * gy - sum(B) - sum(T)) / nrows
        if extras and (inner_w <= 0 or inner_h <= 0):
            from .errors import FbwhqError  # noqa: PLC0415

            raise FbwhqError(f"figure of {W:.0f} x {H:.0f} px too small for its axes' texts: margins {L, R, B, T} px "
                             "leave no room for the axes (expected a larger figure or shorter texts)")
        for ax, (i, j) in zip(axs, cells):
            x0 = edge + sum(L[:j]) + sum(R[:j]) + j * (inner_w + gx) + L[j]
            y1 = H - top - edge - sum(T[:i]) - sum(B[:i]) - i * (inner_h + gy) - T[i]
            ax.set_position(Bbox.from_bounds(x0 / W, (y1 - inner_h) / H, inner_w / W, inner_h / H))
            ax.apply_aspect()

    for ax in axs:
        _ticks_in_view(ax)
    others = [_layout_extras(ax) for ax in axs] if extras else [None] * len(axs)
    g = np.broadcast_to(np.asarray(guess, float), (nrows, 4)) if np.ndim(guess) == 2 else None
    if g is None:
        margins = ([guess[0]] * ncols, [guess[1]] * ncols, [guess[2]] * nrows, [guess[3]] * nrows)
    else:
        margins = ([float(g[:, 0].max())] * ncols, [float(g[:, 1].max())] * ncols, list(g[:, 2]), list(g[:, 3]))
    place(*margins)
    seen, most = None, None
    with _save_memos(fig):
        for n in range(passes):
            dec, labels = [], []
            for ax, more in zip(axs, others):
                d = _decorations(ax, measure, exact=extras)
                if extras:
                    e = _extra_overhangs(ax, renderer, more)
                    d = (*(max(a, b) for a, b in zip(d[:4], e)), d[4])
                act, orig = ax.bbox, fig.transFigure.transform_bbox(ax.get_position(original=True))
                dec.append((max(0.0, d[0] - (act.x0 - orig.x0)), max(0.0, d[1] - (orig.x1 - act.x1)),
                            max(0.0, d[2] - (act.y0 - orig.y0)), max(0.0, d[3] - (orig.y1 - act.y1))))
                labels.append(d[4])
            new = ([max([d[0] for d, (r, c) in zip(dec, cells) if c == j], default=0.0) for j in range(ncols)],
                   [max([d[1] for d, (r, c) in zip(dec, cells) if c == j], default=0.0) for j in range(ncols)],
                   [max([d[2] for d, (r, c) in zip(dec, cells) if r == i], default=0.0) for i in range(nrows)],
                   [max([d[3] for d, (r, c) in zip(dec, cells) if r == i], default=0.0) for i in range(nrows)])
            if uniform:
                new = tuple([max(v)] * len(v) for v in new)
            if grow and n >= 1:
                most = new if most is None else tuple([max(a, b) for a, b in zip(u, v)] for u, v in zip(most, new))
                new = most
            same = all(abs(a - b) <= 0.25 for u, v in zip(new, margins) for a, b in zip(u, v))
            if same and (grow or labels == seen):   # (grow: this measurement was made where the axes stay)
                break
            seen, margins = labels, new
            place(*margins)
    return margins


def _constrained_pads(fig, nrows: int, ncols: int) -> tuple:
    """(edge, (gap between columns, between rows)) [px] of constrained layout's default pads for an
    ``nrows`` x ``ncols`` grid: ``w_pad`` / ``h_pad`` at the figure's edges, and between neighbouring
    cells twice the larger of the pad and the half ``wspace`` / ``hspace`` share of a cell
    (``get_margin_from_padding``): the figure's constrained-layout engine's parameters, else the rcParams'
    ``figure.constrained_layout.*`` (0.04167 in and 0.02). Also returns ``h_pad`` [px] (edge, gap, h_pad)."""
    rc = matplotlib.rcParams
    eng = fig.get_layout_engine()
    par = eng.get() if eng is not None and hasattr(eng, "get") else {}

    def get(name):
        v = par.get(name)
        return float((rc[f"figure.constrained_layout.{name}"] if v is None else v) or 0.0)

    dpi, W, H = fig.dpi, fig.bbox.width, fig.bbox.height
    w_pad, h_pad, wsp, hsp = get("w_pad") * dpi, get("h_pad") * dpi, get("wspace"), get("hspace")
    return w_pad, (2 * max(w_pad, wsp / 2 / ncols * W), 2 * max(h_pad, hsp / 2 / nrows * H)), h_pad


def _constrained_grid(fig, axs, *, title=None, caption=None, guess=(63.0, 4.0, 19.0, 46.0)):
    """Lay the regular grid ``axs`` (rows x cols) of a figure made for constrained layout out once, where
    constrained layout puts it (its grid model and default pads, :func:`_constrained_pads`), from the texts
    the axes will draw (:func:`_grid_layout` with ``extras``: no tight boxes, no Tick objects for the
    layout), and take the engine off (matplotlib's placeholder: saving lays nothing out). ``title`` /
    ``caption``: the figure's suptitle and supxlabel, put ``h_pad`` from the top / bottom edge and kept
    clear of the grid by ``h_pad``, as constrained layout puts them. ``guess``: the margins [px] (or one
    such per row) the axes are first placed by. Returns the margins [px] they were placed by (left, right per
    column; bottom, top per row). With :data:`_FIXED_LAYOUTS` False: constrained layout run once and frozen
    (:func:`_freeze`: the reference path; returns None)."""
    if not _FIXED_LAYOUTS:
        _freeze(fig, laid_out=False)
        return None
    axs = np.atleast_2d(np.asarray(axs, dtype=object))
    nrows, ncols = axs.shape
    edge, gap, h_pad = _constrained_pads(fig, nrows, ncols)
    renderer = fig.canvas.get_renderer()
    H = fig.bbox.height
    room = []
    with _save_memos(fig):      # (texts measured as in a save, into the memos the save then reads)
        for t, y in ((title, 1.0 - h_pad / H), (caption, h_pad / H)):
            if t is None or not t.get_text():
                room.append(0.0)
                continue
            t.set_y(y)
            room.append(t.get_window_extent(renderer).height + 2 * h_pad)
        margins = _grid_layout(fig, list(axs.flat), nrows, ncols, edge=edge, gap=gap, top=room[0],
                               bottom=room[1], guess=guess, extras=True, grow=True)
    fig.set_layout_engine("none")
    return margins


def fixed_tight_layout(fig, axs, nrows: int, ncols: int) -> None:
    """Place ``axs`` (row-major on an ``nrows`` x ``ncols`` grid) as ``fig.tight_layout()`` would (default
    pads: 1.08 font sizes at the figure's edges and between the cells), from the texts the axes will draw
    measured once (:func:`_grid_layout`), without a layout engine and without making tick objects for the
    layout; the figure keeps no layout engine. With :data:`_FIXED_LAYOUTS` False: :func:`tight_layout`
    (the reference path)."""
    if not _FIXED_LAYOUTS:
        tight_layout(fig)
        return
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    pad = 1.08 * matplotlib.rcParams["font.size"] * fig.dpi / 72.0
    _grid_layout(fig, list(axs), nrows, ncols, edge=pad, gap=pad, uniform=True, guess=(60.0, 8.0, 40.0, 22.0))


def _caption(fig: Figure, text: str, width: int = 110):
    """A caption below the axes (wrapped, small); its Text (None without text)."""
    if not text:
        return None
    return fig.supxlabel("\n".join(textwrap.wrap(text, width)), fontsize=7.5, color="#333333", ha="center")


def _eigs_of(obj) -> list[tuple[str, np.ndarray]]:
    """(name, eigenvalues) groups from a ModalAnalysis, a dict of Modes or of arrays, or an array."""
    if obj is None:
        return []
    if hasattr(obj, "modes") and hasattr(obj, "eigenvalues"):   # ModalAnalysis
        groups = _eigs_of(obj.modes)
        named = np.concatenate([g for _, g in groups]) if groups else np.array([], complex)
        rest = [z for z in np.asarray(obj.eigenvalues, complex)
                if named.size == 0 or np.min(np.abs(named - z)) > 1e-9 * max(1.0, abs(z))]
        if rest:
            groups.append(("unnamed", np.asarray(rest, complex)))
        return groups
    if isinstance(obj, Mapping):
        out = []
        for name, m in obj.items():
            e = getattr(m, "eigenvalues", m)
            out.append((str(name), np.atleast_1d(np.asarray(e, dtype=complex))))
        return out
    arr = np.atleast_1d(np.asarray(obj, dtype=complex))
    return [("poles", arr)]


def _stacked_labels(ax, x: float, labels, *, ha="left", above=False, fontsize=6.5, gap_pt=9.0):
    """Text labels at data ``(x, y)``, nudged vertically (in points) so that they do not overlap."""
    if not labels:
        return
    labels = sorted(labels, key=lambda t: t[0])
    to_pt = 72.0 / ax.figure.dpi
    ys = [float(ax.transData.transform((x, y))[1]) * to_pt for y, _ in labels]
    pos = list(ys)
    for k in range(1, len(pos)):
        pos[k] = max(pos[k], pos[k - 1] + gap_pt)
    for (y, text), y0, y1 in zip(labels, ys, pos):
        ax.annotate(text, (x, y), xytext=(0, (y1 - y0) + (1.5 if above else 0)), textcoords="offset points",
                    fontsize=fontsize, ha=ha, va="bottom" if above else "center", color="#333333",
                    annotation_clip=False)


def _label_points(ax, pts, fontsize=8):
    """Name labels beside markers, each put where it overlaps neither earlier labels nor markers.

    ``pts`` is a sequence of (text, x, y) in data coordinates. Call once the layout is settled.
    """
    fig = ax.figure
    _execute_layout(fig)
    px = fig.dpi / 72.0
    h = fontsize * 1.25 * px
    centres = [ax.transData.transform((x, y)) for _, x, y in pts]
    taken = [(cx - 5 * px, cy - 5 * px, cx + 5 * px, cy + 5 * px) for cx, cy in centres]
    offsets = [(5, 4), (5, -12), (-6, 4), (-6, -12), (5, 13), (-6, 13), (5, -21), (-6, -21), (14, -4), (-15, -4),
               (18, 18), (-18, 18), (18, -26), (-18, -26), (28, 4), (-28, 4)]
    for (text, x, y), (cx, cy) in zip(pts, centres):
        w = 0.62 * fontsize * px * len(text)
        best, best_hits = offsets[0], None
        for dx, dy in offsets:
            x0 = cx + dx * px - (w if dx < 0 else 0)
            y0 = cy + dy * px
            box = (x0, y0, x0 + w, y0 + h)
            hits = sum(1 for b in taken if not (box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1]))
            if best_hits is None or hits < best_hits:
                best, best_hits, best_box = (dx, dy), hits, box
            if hits == 0:
                break
        taken.append(best_box)
        far = abs(best[0]) > 6 or best[1] < -12 or best[1] > 4
        ax.annotate(text, (x, y), xytext=best, textcoords="offset points", fontsize=fontsize,
                    ha="right" if best[0] < 0 else "left", va="bottom", zorder=5,
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="#555555", shrinkA=0, shrinkB=4) if far else None)


def _level_text(level) -> str:
    return "not graded" if level is None else ("worse than Level 3" if level == 4 else f"Level {level}")


def _fmt(x: float) -> str:
    return f"{x:.3g}"


# --------------------------------------------------------------------------- spec bounds

def spec_level_bounds(spec, mode: str, aircraft_class: str, category: str) -> dict[int, list[dict]]:
    """Bounds of one mode by Level, straight from the spec (no increments applied).

    Parameters
    ----------
    spec : Spec
        A loaded specification (:func:`fbwhq.criteria.load_spec`).
    mode : str
        Mode name (``dutch_roll``, ``short_period``, ``cap``, ...).
    aircraft_class, category : str
        MIL-F-8785C class and flight-phase category.

    Returns
    -------
    dict
        Level -> list of dicts with ``quantity``, ``min``, ``max``, ``unless`` (a dict or None),
        ``increment`` (bool), ``source``, ``id``.
    """
    out: dict[int, list[dict]] = {1: [], 2: [], 3: []}
    for c in spec.select(mode, aircraft_class, category):
        out[c.level].append({
            "id": c.id, "quantity": c.quantity, "min": c.min, "max": c.max, "source": c.source,
            "increment": c.increment is not None, "strict": c.strict,
            "unless": None if c.unless is None else {"quantity": c.unless.quantity, "min": c.unless.min,
                                                     "max": c.unless.max},
        })
    return out


def _criterion_of(bound: Mapping, level: int = 3):
    """A :class:`fbwhq.core.criteria.Criterion` from a bound dict (:func:`spec_level_bounds` or
    ``ModeGrade.bounds``), so that regions are evaluated by the grader's own rule."""
    from .core.criteria import Condition, Criterion

    u = bound.get("unless")
    return Criterion(mode="dutch_roll", quantity=bound["quantity"], level=int(bound.get("level", level)),
                     min=bound.get("min"), max=bound.get("max"), source=bound.get("source", ""),
                     strict=bool(bound.get("strict", False)), id=str(bound.get("id", "")),
                     unless=None if not u else Condition(u["quantity"], u.get("min"), u.get("max"),
                                                         bool(u.get("strict", False))))


def _pole_quantities(zeta, wn):
    """Every quantity of an oscillatory pole (zeta, omega_n) on a grid, by the quantity table
    (:func:`fbwhq.core.quantities.derive`; a pole with zeta < 0 doubles in ln 2/(-zeta omega_n))."""
    from .core.quantities import derive

    z = np.asarray(zeta, dtype=float).ravel()
    return derive("dutch_roll", {"zeta": z, "omega_n": np.asarray(wn, dtype=float).ravel(),
                                 "time_to_double": np.full(z.size, np.nan)})


def _met(bound: dict, zeta, wn):
    """Boolean grid: the bound holds at (zeta, omega_n) by :func:`fbwhq.core.hq.evaluate_criterion`
    (strict bounds, ``unless``); True where its quantity is not a function of the pole (CAP, n/alpha)."""
    from .core.hq import evaluate_criterion

    e = evaluate_criterion(_criterion_of(bound), _pole_quantities(zeta, wn))
    return (e.passed != 0).reshape(np.shape(zeta))


def _level_map(bounds: Mapping[int, Sequence[dict]], zeta, wn):
    """Level grid (1, 2, 3, or 4 for worse) from cumulative bounds (MIL-F-8785C 1.5), by the grader's
    rules (:func:`fbwhq.core.hq.levels_of`)."""
    from .core.hq import evaluate_criterion, levels_of

    q = _pole_quantities(zeta, wn)
    evals = [evaluate_criterion(_criterion_of(b, L), q) for L in (1, 2, 3) for b in bounds.get(L, ())]
    return levels_of(evals, np.size(zeta)).reshape(np.shape(zeta)).astype(int)


def _graded_level_map(spec, mode: str, aircraft_class: str, category: str, zeta, wn):
    """Level grid of ``mode`` at (zeta, omega_n): the grader itself
    (:func:`fbwhq.core.hq.grade_mode_arrays`) on every grid point, as a mode with these parameters
    and no |phi/beta| (so increments that need it are not applied). Levels only: no margins are
    computed (the grader's levels do not depend on them)."""
    from .core.hq import grade_mode_arrays

    z = np.asarray(zeta, dtype=float).ravel()
    g = grade_mode_arrays(spec, mode, {"zeta": z, "omega_n": np.asarray(wn, dtype=float).ravel(),
                                       "time_to_double": np.full(z.size, np.nan)}, aircraft_class, category,
                          margins=False)
    return g.level.reshape(np.shape(zeta)).astype(int)


def splane_regions(bounds: Mapping[int, Sequence[dict]], label: str = "") -> list[dict]:
    """Regions for :func:`splane_plot` from the bounds of an oscillatory mode (zeta, omega_n, zeta*omega_n).

    Parameters
    ----------
    bounds : mapping
        Level -> bounds (as from :func:`spec_level_bounds` or ``ModeGrade.bounds``).
    label : str
        Prefix of each region's legend label (e.g. "Dutch roll").
    """
    out = []
    for L in (3, 2, 1):
        bs = [dict(b) for L2 in range(L, 4) for b in bounds.get(L2, ())]
        if bounds.get(L):
            out.append({"level": L, "bounds": bs, "label": f"{label} Level {L}".strip()})
    return out


# --------------------------------------------------------------------------- s-plane

#: Airframe mode names (everything else on an s-plane is an augmented state: actuator, washout, sensor).
_AIRFRAME = ("phugoid", "short_period", "dutch_roll", "roll", "spiral", "roll_spiral", "unnamed", "poles")
#: Augmented-state kind (name prefix) -> marker; each element gets its own colour and legend entry.
_AUG_MARKERS = {"actuator": "s", "washout": "D", "sensor": "^"}
_AUG_COLOURS = ("#17becf", "#ff7f0e", "#bcbd22", "#7f7f7f", "#aec7e8", "#c49c94", "#f7b6d2", "#393b79")


def _is_airframe(name: str) -> bool:
    return name in _AIRFRAME or ":" not in name


def _extent(zs, pad=0.12):
    """(x0, x1, y0, y1) of a box around the roots ``zs`` (always including the origin)."""
    zs = np.asarray(zs, complex)
    zs = zs[np.isfinite(zs)]
    re_min = min(float(np.min(zs.real)), 0.0) if zs.size else -1.0
    re_max = max(float(np.max(zs.real)), 0.0) if zs.size else 0.1
    im_max = float(np.max(np.abs(zs.imag))) if zs.size else 1.0
    span = max(re_max - re_min, im_max, 1e-3)
    x0, x1 = re_min - pad * span, re_max + pad * span
    y1 = max(im_max, 0.25 * span) * 1.15 + 0.02 * span
    return x0, x1, -y1, y1


def _bound_key(bd) -> str:
    """A bound dict's content as a key (bounds of a lower level recur in every higher region)."""
    return repr(sorted((k, repr(v)) for k, v in dict(bd).items()))


def _bound_masks(regions, zeta, wn) -> dict:
    """{bound key: :func:`_met` grid} of every distinct bound of ``regions``: the pole quantities
    derived once for the grid and each distinct bound evaluated once, by the same rule as :func:`_met`
    (:func:`fbwhq.core.hq.evaluate_criterion`, whose ``passed`` does not depend on ``margins``). The
    regions are cumulative: :func:`_met` per region and bound (the reference, tests/test_plots_plane.py)
    evaluated the Level 3 bounds three times and derived the quantities each time."""
    from .core.hq import evaluate_criterion

    q = None
    out: dict = {}
    for reg in regions:
        for bd in reg.get("bounds", ()):
            k = _bound_key(bd)
            if k in out:
                continue
            if q is None:
                q = _pole_quantities(zeta, wn)
            out[k] = (evaluate_criterion(_criterion_of(bd), q, margins=False).passed != 0).reshape(np.shape(zeta))
    return out


def _draw_regions(ax, regions, box):
    x0, x1, y0, y1 = box
    n = 301
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    wn = np.hypot(X, Y)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(wn > 0, -X / wn, 0.0)
    met = _bound_masks(regions, zeta, wn)
    for reg in sorted(regions, key=lambda r: -r.get("level", 3)):
        mask = np.ones(X.shape, dtype=bool)
        for bd in reg.get("bounds", ()):
            mask &= met[_bound_key(bd)]
        if not mask.any():
            continue
        ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5],
                    colors=[_REGION_FILL.get(reg.get("level"), "#dddddd")], alpha=0.6, zorder=0)
        ax.plot([], [], "s", color=_REGION_FILL.get(reg.get("level"), "#dddddd"), markersize=10,
                label=reg.get("label", f"Level {reg.get('level')}"), gid="region-key")
    ax.plot([], [], "s", mfc="white", mec="#999999", markersize=10, label="no fill: worse than Level 3")


def _rays(ax, zeta_rays, box):
    """Dashed constant-zeta rays (upper and lower half-plane): one line per ray, or with
    :data:`_FIXED_LAYOUTS` all of them in one Line2D (``gid="zeta-ray"``), its rays separated by NaN
    (matplotlib draws each piece as its own path, the dashes starting afresh at the origin as they did)."""
    R = 3 * max(box[1] - box[0], box[3] - box[2])
    xs, ys = [], []
    for z in zeta_rays:
        a = math.acos(z)
        for sgn in (1, -1):
            if not _FIXED_LAYOUTS:
                ax.plot([0, -R * math.cos(a)], [0, sgn * R * math.sin(a)], ls=(0, (4, 3)), lw=0.7, color="#777777",
                        zorder=1, gid="zeta-ray")
            xs += [0.0, -R * math.cos(a), math.nan]
            ys += [0.0, sgn * R * math.sin(a), math.nan]
    if _FIXED_LAYOUTS and xs:
        ax.plot(xs[:-1], ys[:-1], ls=(0, (4, 3)), lw=0.7, color="#777777", zorder=1, gid="zeta-ray")


def _settle(fig):
    """Run the layout once and freeze it, so that pixel positions used to place labels stay true."""
    if fig.get_layout_engine() is not None:
        _execute_layout(fig)
        fig.set_layout_engine("none")


def _inside_axes(fig, artists) -> bool:
    """Every artist's layout box (pixels, Agg renderer) lies inside its axes' box: adding it left
    every axes' tight box, hence the constrained layout, as it was."""
    if not artists:
        return True
    if not isinstance(fig.canvas, FigureCanvasAgg):
        return False
    renderer = fig.canvas.get_renderer()
    for a in artists:
        bb, box = a.get_tightbbox(renderer), a.axes.bbox
        if bb is not None and not (bb.x0 >= box.x0 and bb.y0 >= box.y0 and bb.x1 <= box.x1 and bb.y1 <= box.y1):
            return False
    return True


def _freeze(fig, added=(), *, laid_out=True):
    """Lay a finished figure out once and freeze the layout, so that saving it (PNG and SVG) lays
    nothing out again. ``laid_out``: the constrained layout was run before ``added`` (labels placed
    in pixels) were drawn into it; it is run once more unless every added artist lies inside its
    axes (then it would come out the same). Only for figures the plot function made itself (a
    caller's figure keeps its engine). The SVG is then laid out with the Agg text metrics, as the
    PNG is (the s-plane's :func:`_settle` did so already)."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine  # noqa: PLC0415

    eng = fig.get_layout_engine()
    if not isinstance(eng, ConstrainedLayoutEngine):
        return
    if not laid_out or not _inside_axes(fig, added):
        _execute_layout(fig)
    fig.set_layout_engine("none")


def _zeta_rays(ax, zeta_rays, box, fontsize=6.5):
    """Labels of the constant-zeta rays, each where it overlaps no earlier label and lies inside the axes:
    at the box edge where the upper ray leaves it, else further in along the ray. Call after :func:`_settle`."""
    x0, x1, y0, y1 = box
    fig = ax.figure
    ax.apply_aspect()  # the equal-aspect box is applied at draw time: apply it now for true pixel positions
    px = fig.dpi / 72.0
    taken = []
    inside = ax.bbox     # (each label inside the axes: one at the left edge stood over the tick labels)
    for z in sorted(zeta_rays, reverse=True):
        a = math.acos(z)
        c, sn = math.cos(a), math.sin(a)
        text = f"ζ={z:g}"
        w, h = 0.68 * fontsize * px * len(text), 1.35 * fontsize * px
        t_edge = min(0.97 * y1 / max(sn, 1e-9), -x0 / max(c, 1e-9) * 0.97)
        t, box_px = t_edge, None
        for _ in range(40):
            cx, cy = ax.transData.transform((-t * c, t * sn))
            cand = (cx - w - 2 * px, cy - h, cx - 2 * px, cy)
            if (cand[0] >= inside.x0 and cand[1] >= inside.y0 and cand[3] <= inside.y1
                    and not any(not (cand[2] <= b[0] or b[2] <= cand[0] or cand[3] <= b[1] or b[3] <= cand[1])
                                for b in taken)):
                box_px = cand
                break
            t *= 0.88
        if box_px is None:
            t = t_edge
            cx, cy = ax.transData.transform((-t * c, t * sn))
            box_px = (cx - w - 2 * px, cy - h, cx - 2 * px, cy)
        taken.append(box_px)
        ax.annotate(text, (-t * c, t * sn), xytext=(-2, 0), textcoords="offset points", fontsize=fontsize,
                    color="#555555", ha="right", va="top", zorder=1, gid="zeta-label",
                    bbox=dict(boxstyle="square,pad=0.05", fc="white", ec="none", alpha=0.7))


#: Pole groups lying wholly outside a zoomed panel (beyond :func:`_far_outside`'s margin) are not drawn into
#: it (they are clipped away: the same pixels). False: every group in every panel (the reference path;
#: tests/test_plots_plane_once.py compares the PNG bytes).
_SKIP_OUTSIDE = True


def _far_outside(e, box, frac: float = 0.25) -> bool:
    """Every root of ``e`` lies further than ``frac`` of the larger span of ``box`` (x0, x1, y0, y1) outside
    it, so that no part of its marker shows in an axes with those limits: with equal aspect the pixels per
    data unit are ``min(cell width / x span, cell height / y span)``, so the margin is at least ``frac`` of
    the smaller cell side -- 0.25 of the s-plane's ~300 px cells, ~75 px, against a marker's reach of
    (8/2 + 1.8/2) pt = 6.8 px at 100 dpi."""
    e = np.asarray(e, complex)
    if e.size == 0 or not np.all(np.isfinite(e)):
        return False
    x0, x1, y0, y1 = box
    m = frac * max(x1 - x0, y1 - y0)
    return bool(np.all((e.real < x0 - m) | (e.real > x1 + m) | (e.imag < y0 - m) | (e.imag > y1 + m)))


def _draw_poles(ax, groups_o, groups_c, only=None, skip_box=None):
    """Markers: open loop x, closed loop o (airframe modes, coloured by mode), augmented states by
    kind (actuator square, washout diamond, sensor triangle), each with its own colour. ``skip_box``: a
    zoomed panel's limits; groups wholly outside them (:func:`_far_outside`) are left out (with
    :data:`_SKIP_OUTSIDE`)."""
    aug = [n for n, _ in groups_c if not _is_airframe(n)]
    aug_col = {n: _AUG_COLOURS[i % len(_AUG_COLOURS)] for i, n in enumerate(sorted(aug))}
    closed = bool(groups_c)          # (the labels say "open loop" where there are closed-loop poles at all)
    if skip_box is not None and _SKIP_OUTSIDE:
        groups_o = [(n, e) for n, e in groups_o if not _far_outside(e, skip_box)]
        groups_c = [(n, e) for n, e in groups_c if not _far_outside(e, skip_box)]
    for name, e in groups_o:
        if only is not None and name not in only:
            continue
        ax.plot(e.real, e.imag, "x", ms=8, mew=1.8, ls="none", color=_MODE_COLOURS.get(name, "#333333"),
                label=f"{MODE_LABELS.get(name, name)} (open loop)" if closed else MODE_LABELS.get(name, name),
                gid="open-loop poles", zorder=3)
    for name, e in groups_c:
        if only is not None and name not in only:
            continue
        if _is_airframe(name):
            ax.plot(e.real, e.imag, "o", ms=8, mew=1.5, ls="none", mfc="none", color=_MODE_COLOURS.get(name, "#333333"),
                    label=f"{MODE_LABELS.get(name, name)} (closed loop)", gid="closed-loop poles", zorder=3)
        else:
            kind, _, what = name.partition(":")
            ax.plot(e.real, e.imag, _AUG_MARKERS.get(kind, "P"), ms=7, mew=1.3, ls="none", mfc="none",
                    color=aug_col[name], label=f"{kind} {what} (closed loop, augmented)",
                    gid="closed-loop poles", zorder=3)


def _crowded(groups, box, frac=0.03):
    """Roots of different airframe modes closer than ``frac`` of the box span: the ones to zoom on."""
    span = max(box[1] - box[0], box[3] - box[2])
    pts = [(n, z) for n, e in groups if _is_airframe(n) for z in e]
    out = set()
    for i, (n1, z1) in enumerate(pts):
        for n2, z2 in pts[i + 1:]:
            if n1 != n2 and abs(z1 - z2) < frac * span:
                out.update([z1, z2])
    return np.array(sorted(out, key=lambda z: (z.real, z.imag)), complex)


#: Axes this module lays out draw their tick marks, gridlines and tick labels without one matplotlib ``Tick``
#: per tick (:func:`_tick_free`, :class:`_TickFreeAxis`). False: matplotlib's Ticks (the reference path;
#: tests/test_plots_ticks.py compares the PNG bytes).
_TICK_FREE = True


def _in_view_mask(axis, locs: np.ndarray) -> np.ndarray:
    """Which of ``locs`` [data units] ``Axis._update_ticks`` draws a tick at: within the view, widened by
    1e-10 of its width, in the axis' transformed coordinates (NaN: not drawn)."""
    if not locs.size:
        return np.zeros(0, bool)
    tr = axis.get_transform()
    a, b = sorted(tr.transform(sorted(axis.get_view_interval())))
    with np.errstate(invalid="ignore"):
        t = np.asarray(tr.transform(locs), dtype=float)
        slack = (b - a) * 1e-10
        return (t >= a - slack) & (t <= b + slack)


def _style_label(t, src) -> None:
    """Style the Text ``t`` as the tick label ``src``: what ``Axis.get_major_ticks`` copies from the first
    tick's label to a new tick's, and the rotation mode the new tick is made with."""
    t.update_from(src)
    t.set_rotation_mode(src.get_rotation_mode())
    t.set_figure(src.get_figure(root=False))


#: What :func:`_style_label` copies from a tick label (``Text.update_from``, ``Artist.update_from``: matplotlib
#: 3.11; the rotation mode), by attribute: the font properties apart (a setter may change them in place).
_TEXT_COPIED = ("_transform", "_transformSet", "_visible", "_alpha", "clipbox", "_clipon", "_clippath", "_label",
                "_sketch", "_path_effects", "_color", "_multialignment", "_verticalalignment",
                "_horizontalalignment", "_usetex", "_rotation", "_transform_rotates_text", "_picker", "_linespacing",
                "_antialiased", "_rotation_mode")


def _attrs_of(obj, names) -> tuple:
    """The attributes ``names`` of ``obj`` (from its ``__dict__``; None where one is missing)."""
    d = vars(obj)
    try:
        return _itemgetter(*names)(d)
    except KeyError:
        return tuple(d.get(a) for a in names)


def _label_style_state(src) -> tuple:
    """What the style :func:`_style_label` gives a Text from the tick label ``src`` is made of: its figure, the
    objects it copies (by identity), and its font properties (compared by value: a setter may change them in
    place; kept as a copy by :func:`_same_label_style`'s caller)."""
    return (src.get_figure(root=False), _attrs_of(src, _TEXT_COPIED), src.get_fontproperties())


def _same_label_style(a, b) -> bool:
    """Whether the kept :func:`_label_style_state` ``a`` and the state ``b`` of now are of the same style: the
    same objects, equal font properties."""
    return (a is not None and a[0] is b[0] and len(a[1]) == len(b[1]) and all(x is y for x, y in zip(a[1], b[1]))
            and a[2] == b[2])


class _TickFreeAxis:
    """Mixed into an axes' ``XAxis`` / ``YAxis`` (:func:`_tick_free`): the axis draws what
    ``Axis.draw`` draws -- each major and minor tick's gridline, tick marks and labels, then its label and
    offset text placed from the tick labels' boxes -- without making a :class:`matplotlib.axis.Tick` per tick
    (4 lines, 2 texts and their transforms, ~0.5 ms each) and drawing it. The locations and labels are the
    axis' own locators' and formatters', called as ``Axis._update_ticks`` calls them (the major ones, then the
    minor ones without those on a major one, ``get_minorticklocs``; each kind's locations formatted together,
    those in the view drawn); the styles of a kind are those of the axis' first Tick of that kind (the
    template every new Tick copies: ``Axis._copy_tick_props``); the gridlines of a kind as one path, its tick
    marks as one line (:func:`_draw_tick_lines`), then each label as its own Text (kept across drawings, one
    per tick drawn), or tick by tick, major ticks first, where ticks could touch (:meth:`_tick_free_apart`).
    ``get_tightbbox`` (what the layouts measure) the same way; everything else (``get_ticklabels``,
    ``get_majorticklocs``...) is matplotlib's own. Where a template label has a box it draws and measures as
    matplotlib does."""

    _fbwhq_now = None     # (label1 boxes, label2 boxes, the template ticks of the kinds drawn) while it draws / measures

    def _tick_free_minor_on(self) -> bool:
        """Whether ``Axis._update_ticks`` makes minor ticks (any part of them on, a locator that is not Null)."""
        from matplotlib.ticker import NullLocator  # noqa: PLC0415

        return self._tick_group_visible(self._minor_tick_kw) and not isinstance(self.get_minor_locator(), NullLocator)

    def _tick_free_ok(self) -> bool:
        if self.axes.name != "rectilinear":
            return False
        ticks = [self.get_major_ticks(1)[0]] + ([self.get_minor_ticks(1)[0]] if self._tick_free_minor_on() else [])
        return all(t.label1.get_bbox_patch() is None and t.label2.get_bbox_patch() is None for t in ticks)

    def _tick_free_locs(self) -> list:
        """[(template tick, in-view locations, their labels, slot names)] of the major, then the minor ticks
        drawn now: the locators and formatters called as ``Axis._update_ticks`` calls them."""
        from matplotlib.ticker import NullLocator  # noqa: PLC0415

        out = []
        tick = self.get_major_ticks(1)[0]
        if self._tick_group_visible(self._major_tick_kw) and not isinstance(self.get_major_locator(), NullLocator):
            locs = np.asarray(self.get_majorticklocs(), dtype=float)
            labels = self.major.formatter.format_ticks(locs)
            keep = _in_view_mask(self, locs)
            out.append((tick, locs[keep], [s for s, k in zip(labels, keep) if k], ("1", "2")))
        else:
            out.append((tick, np.zeros(0), [], ("1", "2")))
        if self._tick_free_minor_on():
            locs = np.asarray(self.get_minorticklocs(), dtype=float)
            labels = self.minor.formatter.format_ticks(locs)
            keep = _in_view_mask(self, locs)
            out.append((self.get_minor_ticks(1)[0], locs[keep], [s for s, k in zip(labels, keep) if k], ("m1", "m2")))
        return out

    def _tick_free_drawn(self, groups) -> list:
        """The template ticks of the kinds (major, minor) of which a tick is drawn."""
        return [g[0] for g in groups if g[1].size]

    def _tick_free_labels(self, renderer):
        """[(template tick, in-view locations, label1 Texts, label2 Texts)] of the major, then the minor ticks
        drawn now, the Texts set to their strings and places."""
        from matplotlib.text import Text  # noqa: PLC0415

        slots = self.__dict__.setdefault("_fbwhq_slots", {})
        drawn = self.__dict__.setdefault("_fbwhq_drawn", {})
        drawn.clear()
        out = []
        for tick, locs, labels, names in self._tick_free_locs():
            both = []
            for which, src in zip(names, (tick.label1, tick.label2)):
                have = slots.get(which)
                if have is None or have[0] is not src:
                    have = slots[which] = (src, [], [None])
                texts, styled = have[1], have[2]
                state = _label_style_state(src)
                if not _same_label_style(styled[0], state):     # (tick params changed the template since)
                    for t in texts:
                        _style_label(t, src)
                    styled[0] = (state[0], state[1], state[2].copy())
                while len(texts) < len(locs):
                    t = Text(np.nan, np.nan, "")
                    _style_label(t, src)
                    texts.append(t)
                xo, yo = src.get_position()
                for t, loc, s in zip(texts, locs, labels):
                    t.set_text(s)
                    t.set_position((loc, yo) if self.axis_name == "x" else (xo, loc))
                both.append(texts[:len(locs)])
                drawn[which] = len(locs)
            out.append((tick, locs, both[0], both[1]))
        return out

    def _tick_free_apart(self, groups, lines) -> bool:
        """Whether the ticks' gridlines, marks and labels can be drawn kind by kind (all gridlines and marks of
        each kind, then all labels) with the pixels of matplotlib's tick-by-tick drawing: nothing of one tick
        touches another tick's -- where a gridline shows, the marks point out of the axes; the labels stand off
        outside (pad >= 0), beyond every kind's marks; and neighbouring ticks of either kind are further
        apart [px] than the half widths of a gridline and a mark plus 3 px of antialiasing."""
        from matplotlib import lines as mlines  # noqa: PLC0415

        reach = 0.0
        for (tick, _, _, _), (grid, m1, m2) in zip(groups, lines):
            inner = [m for m in (m1, m2) if m.get_visible() and m.get_markersize() > 0]
            if grid.get_visible() and not all(
                    m.get_marker() in ({mlines.TICKDOWN, mlines.TICKLEFT} if m is m1 else {mlines.TICKUP, mlines.TICKRIGHT})
                    for m in inner):
                return False
            if tick.get_pad() < 0:
                return False
            reach = max(reach, grid.get_linewidth() + max([m.get_markeredgewidth() for m in (m1, m2)], default=0.0))
        if len(groups) > 1 and (min(g[0].get_tick_padding() + g[0].get_pad() for g in groups)
                                < max(g[0].get_tick_padding() for g in groups)):
            return False
        locs = np.concatenate([g[1] for g in groups])
        if locs.size < 2:
            return True
        k = self.axes.figure.dpi / 72.0
        px = self.axes.transData.transform(np.column_stack([locs, locs]))[:, 0 if self.axis_name == "x" else 1]
        return bool(np.min(np.abs(np.diff(np.sort(px)))) > reach / 2 * k + 3.0)

    @staticmethod
    def _tick_free_lines(tick) -> list:
        """The lines to draw the ticks of template ``tick`` with: its own gridline and tick marks (``tick1line``,
        ``tick2line``), the lines every Tick of its kind copies its style from (``Axis._copy_tick_props``), drawn
        at each location in turn by :func:`_draw_tick_lines` (which gives them their data back after)."""
        return [tick.gridline, tick.tick1line, tick.tick2line]

    @staticmethod
    def _tick_free_boxes(texts, renderer) -> list:
        return [t.get_window_extent(renderer) for t in texts if t.get_visible() and t.get_in_layout()]

    def _tick_free_all_boxes(self, groups, renderer) -> tuple:
        """(label1 boxes, label2 boxes) of the labels of all kinds drawn (``Axis._get_ticklabel_bboxes``)."""
        return (self._tick_free_boxes([t for g in groups for t in g[2]], renderer),
                self._tick_free_boxes([t for g in groups for t in g[3]], renderer))

    def _update_ticks(self):
        now = self._fbwhq_now
        if now is None:
            return super()._update_ticks()
        # while it draws, only its spine asks (Spine.get_window_extent: the first major and minor tick drawn,
        # for the marks' length and direction): the template ticks stand for them
        return list(now[2])

    def _get_tick_boxes_siblings(self, renderer):
        now = self._fbwhq_now
        if now is None:
            return super()._get_tick_boxes_siblings(renderer)
        name = self._get_axis_name()
        groups = self.get_figure(root=False)._align_label_groups
        if name not in groups:
            return [], []
        b1, b2 = [], []
        for ax in groups[name].get_siblings(self.axes):
            axis = ax._axis_map[name]
            if axis is self:
                t1, t2 = now[0], now[1]
            elif isinstance(axis, _TickFreeAxis) and axis._tick_free_ok():
                t1, t2 = axis._tick_free_all_boxes(axis._tick_free_labels(renderer), renderer)
            else:
                t1, t2 = axis._get_ticklabel_bboxes(axis._update_ticks(), renderer)
            b1.extend(t1)
            b2.extend(t2)
        return b1, b2

    def _tick_free_place_label(self, renderer, tlb1, tlb2, drawn) -> None:
        """The axis label placed from the tick labels' boxes (``_update_label_position``; its spine asks
        :meth:`_update_ticks` for the marks: ``drawn``, the template ticks of the kinds drawn) and the offset
        text from them, with the major formatter's offset."""
        self._fbwhq_now = (tlb1, tlb2, drawn)
        try:
            self._update_label_position(renderer)
        finally:
            self._fbwhq_now = None
        self._update_offset_text_position(tlb1, tlb2)
        self.offsetText.set_text(self.major.formatter.get_offset())

    def get_tightbbox(self, renderer=None, *, for_layout_only=False):
        # Axis.get_tightbbox, the tick labels' boxes from the Texts of :meth:`_tick_free_labels`
        if not self.get_visible() or for_layout_only and not self.get_in_layout():
            return None
        if not self._tick_free_ok():
            return super().get_tightbbox(renderer, for_layout_only=for_layout_only)
        from matplotlib.transforms import Bbox  # noqa: PLC0415

        if renderer is None:
            renderer = self.get_figure(root=True)._get_renderer()
        groups = self._tick_free_labels(renderer)
        tlb1, tlb2 = self._tick_free_all_boxes(groups, renderer)
        self._tick_free_place_label(renderer, tlb1, tlb2, self._tick_free_drawn(groups))
        bboxes = [*([self.offsetText.get_window_extent(renderer)] if self.offsetText.get_visible() else []),
                  *tlb1, *tlb2]
        if self.label.get_visible():
            bb = self.label.get_window_extent(renderer)
            if for_layout_only:
                if self.axis_name == "x" and bb.width > 0:
                    bb.x0 = (bb.x0 + bb.x1) / 2 - 0.5
                    bb.x1 = bb.x0 + 1.0
                if self.axis_name == "y" and bb.height > 0:
                    bb.y0 = (bb.y0 + bb.y1) / 2 - 0.5
                    bb.y1 = bb.y0 + 1.0
            bboxes.append(bb)
        bboxes = [b for b in bboxes if b._is_finite()]
        return Bbox.union(bboxes) if bboxes else None

    @matplotlib.artist.allow_rasterization
    def draw(self, renderer):
        if not self.get_visible():
            return
        if not self._tick_free_ok():
            super().draw(renderer)
            return
        group = "matplotlib.axis"
        renderer.open_group(group, gid=self.get_gid())
        groups = self._tick_free_labels(renderer)
        tlb1, tlb2 = self._tick_free_all_boxes(groups, renderer)
        lines = [self._tick_free_lines(g[0]) for g in groups]
        shown = [(g[2], g[3]) if g[0].get_visible() else ((), ()) for g in groups]
        if self._tick_free_apart(groups, lines):
            for g, ls in zip(groups, lines):
                _draw_tick_lines(renderer, "ticks", None, g[1] if g[0].get_visible() else g[1][:0],
                                 self.axis_name, *ls)
            for texts1, texts2 in shown:
                for t in (*texts1, *texts2):
                    t.draw(renderer)
        else:       # one tick after the other, as Tick.draw: gridline, marks, labels; the major ticks first
            one = np.zeros(1)
            for g, ls, (texts1, texts2) in zip(groups, lines, shown):
                for i, loc in enumerate(g[1]):
                    one[0] = loc
                    _draw_tick_lines(renderer, "tick", None, one if g[0].get_visible() else one[:0],
                                     self.axis_name, *ls)
                    for ts in (texts1, texts2):
                        if i < len(ts):
                            ts[i].draw(renderer)
        self._tick_free_place_label(renderer, tlb1, tlb2, self._tick_free_drawn(groups))
        self.label.draw(renderer)
        self.offsetText.draw(renderer)
        renderer.close_group(group)
        self.stale = False


class _TickFreeSpine:
    """Mixed into an axes' ``Spine`` whose axis is a :class:`_TickFreeAxis`: its window extent (the spine
    with its axis' tick marks' reach, ``Spine.get_window_extent``, which asks the axis for the ticks it
    draws and reads the first one's length, direction and which marks are on) with the axis' template tick
    standing for them, so that no Tick objects are made for it (layouts measure it with each axes)."""

    def get_window_extent(self, renderer=None):
        axis = self.axis
        if (isinstance(axis, _TickFreeAxis) and axis._fbwhq_now is None and axis.get_visible()
                and axis._tick_free_ok()):
            axis._fbwhq_now = ((), (), axis._tick_free_drawn(axis._tick_free_locs()))
            try:
                return super().get_window_extent(renderer)
            finally:
                axis._fbwhq_now = None
        return super().get_window_extent(renderer)


def _tick_free_texts(axis) -> list:
    """The (visible) tick-label Texts a :class:`_TickFreeAxis` drew or measured last (the major ticks' label1s,
    the minor ticks' label1s, then the same of label2s; none for another axis)."""
    if not isinstance(axis, _TickFreeAxis):
        return []
    slots = vars(axis).get("_fbwhq_slots", {})
    n = vars(axis).get("_fbwhq_drawn", {})
    return [t for k in ("1", "m1", "2", "m2") if k in slots for t in slots[k][1][:n.get(k, 0)] if t.get_visible()]


from matplotlib.axis import XAxis as _XAxis, YAxis as _YAxis  # noqa: E402
from matplotlib.spines import Spine as _Spine  # noqa: E402


class _TickFreeXAxis(_TickFreeAxis, _XAxis):
    """An ``XAxis`` drawing its ticks without Tick objects (:class:`_TickFreeAxis`)."""


class _TickFreeYAxis(_TickFreeAxis, _YAxis):
    """A ``YAxis`` drawing its ticks without Tick objects (:class:`_TickFreeAxis`)."""


class _TickFreeSpineOf(_TickFreeSpine, _Spine):
    """A ``Spine`` measuring its tick-free axis' marks from the template tick (:class:`_TickFreeSpine`)."""


_TICK_FREE_CLASSES = {_XAxis: _TickFreeXAxis, _YAxis: _TickFreeYAxis, _Spine: _TickFreeSpineOf}


def _tick_free_class(cls):
    """The subclass of matplotlib's class ``cls`` (``XAxis``, ``YAxis``, ``Spine``: exactly these, not
    subclasses) with :class:`_TickFreeAxis` / :class:`_TickFreeSpine` mixed in (module-level classes: a
    figure still pickles); None for another class, or where the methods they rely on are not matplotlib's."""
    sub = _TICK_FREE_CLASSES.get(cls)
    if sub is None:
        return None
    if cls is _Spine:
        return sub if _is_matplotlibs(cls.get_window_extent) else None
    needed = ("_update_ticks", "_get_tick_boxes_siblings", "_update_label_position", "_update_offset_text_position",
              "_get_ticklabel_bboxes", "_tick_group_visible", "_get_axis_name")
    if not (all(hasattr(cls, n) for n in needed) and _is_matplotlibs(cls.draw)
            and _is_matplotlibs(cls.get_tightbbox)):
        return None
    return sub


def _tick_free(*axes) -> None:
    """Each axes' x and y axis draws its ticks without Tick objects (:class:`_TickFreeAxis`, its spines
    :class:`_TickFreeSpine`; the same pixels); ``axes``: Axes or (nested) sequences / arrays of them. Not
    with :data:`_TICK_FREE` False, nor for an axis or spine that is not matplotlib's plain class (those keep
    matplotlib's drawing). Call it once the axes exist; their tick params may change after."""
    if not _TICK_FREE:
        return
    for ax in np.asarray(axes, dtype=object).ravel():
        for axis in (ax.xaxis, ax.yaxis):
            if not hasattr(axis, "_major_tick_kw") or not hasattr(axis, "_minor_tick_kw"):
                continue
            sub = _tick_free_class(type(axis))
            if sub is not None:
                axis.__class__ = sub
        for spine in ax.spines.values():
            sub = _tick_free_class(type(spine))
            if sub is not None and isinstance(getattr(spine, "axis", None), _TickFreeAxis):
                spine.__class__ = sub


def _panel(ax, groups_o, groups_c, box, zeta_rays, title, regions=None, only=None, zoom=False):
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal", adjustable="box")
    if regions:
        _draw_regions(ax, regions, box)
    ax.axhline(0, color="black", lw=0.6, zorder=1)
    ax.axvline(0, color="black", lw=0.6, zorder=1)
    _draw_poles(ax, groups_o, groups_c, only, skip_box=box if zoom else None)   # (zoom: not the first panel)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.set_title(title, fontsize=9.5)
    ax.grid(True, lw=0.3, alpha=0.5)
    _rays(ax, zeta_rays, box)
    _tick_free(ax)


def _splane_layout(fig, axs, nrows, ncols, legend, suptitle):
    """The s-plane's fixed layout (:func:`_grid_layout`), spaced as constrained layout spaces it: the
    figure title ``h_pad`` below the top edge, the figure legend at the top right corner (where the
    legend puts itself) with the room it takes kept free, ``w_pad`` / ``h_pad`` (constrained layout's
    defaults, 3 pt) around each cell; each equal-aspect panel is then shrunk in its cell by matplotlib."""
    pad = 0.04167 * fig.dpi
    renderer = fig.canvas.get_renderer()
    H = fig.bbox.height
    suptitle.set_y(1.0 - pad / H)
    with _save_memos(fig):     # (the title's and legend's texts measured as the save measures them: its memos)
        top = suptitle.get_window_extent(renderer).height + 2 * pad
        right = legend.get_window_extent(renderer).width + 2 * pad
        gap = (2 * max(pad, 0.01 * fig.bbox.width / ncols), 2 * max(pad, 0.01 * H / nrows))   # (wspace, hspace 0.02)
        _grid_layout(fig, axs, nrows, ncols, edge=pad, gap=gap, right=right, top=top)


#: Legends of the plane figures (s-plane, c.g. locus, steps) work out their boxes' layout once per drawing or
#: measurement (:class:`_OnceLegend`). False: matplotlib's Legend (the reference path; tests/test_plots_plane_once.py).
_ONCE_LEGENDS = True


def _offset_boxes(box) -> list:
    """Every OffsetBox of a legend's box tree (``box`` first, then depth first)."""
    from matplotlib.offsetbox import OffsetBox  # noqa: PLC0415

    out, todo = [], [box]
    while todo:
        b = todo.pop()
        out.append(b)
        todo.extend(c for c in reversed(b.get_children()) if isinstance(c, OffsetBox))
    return out


@contextlib.contextmanager
def _boxes_once(box, renderer):
    """While it is open, each OffsetBox of ``box``'s tree works out ``get_bbox`` and (packers)
    ``_get_bbox_and_child_offsets`` once for ``renderer`` and hands out copies of that answer: matplotlib
    asks each box again from every level above it (a legend's text box ~6 times per drawing). The answers
    do not change within one drawing or measurement: they depend on the texts, fonts, pads and the dpi,
    not on the offsets the drawing sets; a TextArea's ``get_bbox`` sets its baseline transform the same
    way each time it is asked. Instance attributes shadow the methods while open, removed on exit."""
    from matplotlib.offsetbox import OffsetBox  # noqa: PLC0415

    boxes = _offset_boxes(box)
    for b in boxes:
        for name in ("get_bbox", "_get_bbox_and_child_offsets"):
            if name in vars(b):          # (already inside: a nested measurement keeps the outer memo)
                continue
            orig = getattr(b, name)
            if name == "_get_bbox_and_child_offsets" and type(b)._get_bbox_and_child_offsets is \
                    OffsetBox._get_bbox_and_child_offsets:
                continue

            def once(r, _orig=orig, _memo={}, _name=name):   # noqa: B006  (one memo per box and method)
                got = _memo.get(id(r))
                if got is None or got[0] is not r:
                    got = _memo[id(r)] = (r, _orig(r))
                ans = got[1]
                if _name == "get_bbox":
                    return ans.frozen()
                return ans[0].frozen(), list(ans[1])

            setattr(b, name, once)
    try:
        yield
    finally:
        for b in boxes:
            for name in ("get_bbox", "_get_bbox_and_child_offsets"):
                vars(b).pop(name, None)


def _once_legend_ok() -> bool:
    """Whether the legend and offset-box methods :class:`_OnceLegend` relies on are matplotlib's own."""
    from matplotlib import offsetbox  # noqa: PLC0415
    from matplotlib.legend import Legend  # noqa: PLC0415

    return (_is_matplotlibs(Legend.draw) and _is_matplotlibs(Legend.get_window_extent)
            and all(_is_matplotlibs(getattr(c, n)) for c in (offsetbox.OffsetBox, offsetbox.VPacker,
                                                             offsetbox.HPacker, offsetbox.PaddedBox,
                                                             offsetbox.DrawingArea, offsetbox.TextArea)
                    for n in ("get_bbox", "_get_bbox_and_child_offsets", "draw")))


from matplotlib.legend import Legend as _Legend  # noqa: E402


class _OnceLegend(_Legend):
    """A Legend whose drawing and window extent work out its box tree once (:func:`_boxes_once`): the same
    boxes, offsets and pixels as matplotlib's, without asking each box again from every level above."""

    @matplotlib.artist.allow_rasterization
    def draw(self, renderer):
        if not self.get_visible():
            return
        with _boxes_once(self._legend_box, renderer):
            super().draw(renderer)

    def get_window_extent(self, renderer=None):
        if renderer is None:
            renderer = self.get_figure(root=True)._get_renderer()
        with _boxes_once(self._legend_box, renderer):
            return super().get_window_extent(renderer)


def _once_legend(leg):
    """``leg`` (a matplotlib Legend) drawn as :class:`_OnceLegend` (where :data:`_ONCE_LEGENDS` and the
    methods are matplotlib's); returns it."""
    if _ONCE_LEGENDS and type(leg) is _Legend and _once_legend_ok():
        leg.__class__ = _OnceLegend
    return leg


def splane_plot(open_modes, closed_modes=None, regions=None, ax=None, *, zeta_rays=ZETA_RAYS,
                title: str | None = None):
    """Poles in the s-plane: open loop (x) and closed loop (o), constant-zeta rays, level regions.

    With ``ax`` None the figure has up to four panels, drawn only when they show something the
    first does not: (1) every pole; (2) the airframe modes zoomed when augmented (actuator,
    washout) poles set the scale of (1); (3) where roots of different modes crowd each other
    (typically the phugoid and the spiral near the origin), zoomed on them; (4) with ``regions``,
    the Dutch-roll poles alone on the level regions (the regions are a Dutch-roll criterion and
    say nothing about the other poles, so no other pole is drawn on them). With ``ax`` given,
    everything goes into that one axes (regions behind all poles).

    Parameters
    ----------
    open_modes : ModalAnalysis, dict or array
        Open-loop poles: an analysis (its named modes), a dict mode -> Mode (or -> eigenvalues),
        or an array of eigenvalues [1/s].
    closed_modes : same, optional
        Closed-loop poles; augmented states (``actuator:<input>``, ``washout:<state>``) are marked
        separately (square, diamond), each with its own legend entry.
    regions : sequence of dict, optional
        Shaded regions, each ``{"level": L, "bounds": [...], "label": str}`` where bounds are on
        ``zeta``, ``omega_n``, ``zeta_omega_n`` of a pole (see :func:`splane_regions`).
    ax : Axes, optional
        Where to draw (one panel); a new figure when None.
    zeta_rays : sequence of float
        Damping ratios of the dashed rays [-].

    Returns
    -------
    Figure
        ``fig.axes[0]`` holds every pole. Open-loop pole markers are Line2D with
        ``gid="open-loop poles"``, closed-loop ones ``gid="closed-loop poles"``, one per mode.
    """
    groups_o = _eigs_of(open_modes)
    groups_c = _eigs_of(closed_modes)
    allz = np.concatenate([g for _, g in groups_o + groups_c]) if (groups_o or groups_c) else np.zeros(1, complex)
    full = _extent(allz)
    head = title or ("s-plane: open-loop (×) and closed-loop (○) poles" if groups_c else "s-plane: poles")
    if ax is not None:
        fig = ax.figure
        _panel(ax, groups_o, groups_c, full, zeta_rays, head, regions)
        _once_legend(ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85))
        _settle(fig)
        _zeta_rays(ax, zeta_rays, full)
        return fig

    panels = [("all poles", full, None, None)]
    air = [z for n, e in groups_o + groups_c if _is_airframe(n) for z in e]
    if air:
        abox = _extent(air)
        if (abox[1] - abox[0]) < 0.4 * (full[1] - full[0]):
            panels.append(("airframe modes (zoom)", abox, None, None))
    base = panels[-1][1]
    crowd = _crowded(groups_o + groups_c, base)
    if crowd.size:
        cbox = _extent(crowd, pad=0.6)
        if (cbox[1] - cbox[0]) < 0.4 * (base[1] - base[0]):
            panels.append(("near the origin (zoom)", cbox, None, None))
    if regions:
        dr = [z for n, e in groups_o + groups_c if n == "dutch_roll" for z in e]
        if dr:
            panels.append(("Dutch roll poles on the Dutch-roll level regions", _extent(dr, pad=0.5), regions,
                           {"dutch_roll"}))
        else:
            panels[0] = (panels[0][0], panels[0][1], regions, None)
    n = len(panels)
    ncols, nrows = (n, 1) if n <= 3 else (2, 2)
    w = 4.6 if n <= 2 else 4.0
    fixed = _FIXED_LAYOUTS
    fig = Figure(figsize=(w * ncols + 2.8, (w - 0.2) * nrows + 0.6), dpi=100, layout=None if fixed else "constrained")
    FigureCanvasAgg(fig)
    axs = [fig.add_subplot(nrows, ncols, i + 1) for i in range(n)]
    for i, (a_, (t, box, reg, only)) in enumerate(zip(axs, panels)):
        _panel(a_, groups_o, groups_c, box, zeta_rays, t, reg, only, zoom=i > 0)
    sup = fig.suptitle(head, fontsize=11)
    handles, labels = {}, []
    for a_ in axs:
        for h, lab in zip(*a_.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    order = sorted(range(len(labels)), key=lambda i: (1 if "Level" in labels[i] else 0, 0))
    leg = _once_legend(fig.legend([handles[labels[i]] for i in order], [labels[i] for i in order], fontsize=7.5,
                                  loc="outside right upper", framealpha=0.85))
    if fixed:
        _splane_layout(fig, axs, nrows, ncols, leg, sup)
    else:
        _settle(fig)
    for a_, (_, box, _, _) in zip(axs, panels):
        _zeta_rays(a_, zeta_rays, box)
    return fig


# --------------------------------------------------------------------------- ladders

def _value(assessment, mode: str, quantity: str):
    """Value of ``quantity`` for ``mode`` in one assessment: the grader's inputs, else derived."""
    vals = (assessment.values or {}).get(mode) or {}
    if quantity in vals:
        return vals[quantity]
    if quantity == "zeta_omega_n" and vals.get("zeta") is not None and vals.get("omega_n") is not None:
        return vals["zeta"] * vals["omega_n"]
    g = assessment.grades.get(mode)
    if g is not None and g.criterion and g.criterion.get("quantity") == quantity:
        return g.value
    return None


def _bounds_of(assessment, mode: str, quantity: str) -> tuple:
    """(level, 'min'/'max', value, source) of every bound on ``quantity`` the case was graded against."""
    g = assessment.grades.get(mode)
    if g is None:
        return ()
    out = []
    for L in sorted(g.bounds):
        for b in g.bounds[L]:
            if b.get("quantity") != quantity:
                continue
            for side in ("min", "max"):
                if b.get(side) is not None:
                    out.append((int(L), side, float(b[side]), b.get("source", "")))
    return tuple(sorted(set(out)))


def _deciding_quantity(cases, mode: str) -> str:
    """The quantity whose criterion decides the level in most cases (e.g. zeta*omega_n for the Dutch
    roll of most bundled cases); :data:`LADDER_QUANTITY` on a tie or when none is known."""
    from collections import Counter

    qs = Counter(a.grades[mode].criterion["quantity"] for a in cases
                 if a.grades[mode].criterion and a.grades[mode].criterion.get("quantity"))
    default = LADDER_QUANTITY.get(mode, "zeta")
    if not qs:
        return default
    top = qs.most_common()
    best = [k for k, v in top if v == top[0][1]]
    return default if default in best else best[0]


#: The superscript characters a plain-text power of ten is written with (DejaVu Sans has each glyph).
_SUPERSCRIPTS = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
#: matplotlib's log tick labels (``LogFormatterSciNotation``): ``$\mathdefault{[-][c\times]b^{e}}$``,
#: ``$\mathdefault{x}$``.
_MATH_POWER = re.compile(r"\$\\mathdefault\{(-?)(?:([0-9.]+)\\times)?([0-9.]+)\^\{(-?[0-9]+)\}\}\$")
_MATH_NUMBER = re.compile(r"\$\\mathdefault\{(-?)([0-9.]+)\}\$")


def _plain_math(s: str) -> str:
    """A log tick label of matplotlib's (mathtext) as plain text: ``$\\mathdefault{10^{-1}}$`` -> ``10⁻¹``,
    ``$\\mathdefault{2\\times10^{1}}$`` -> ``2×10¹``, ``$\\mathdefault{0.5}$`` -> ``0.5`` (a leading minus
    as mathtext draws it, U+2212); any other string unchanged (then drawn by mathtext, as before)."""
    m = _MATH_POWER.fullmatch(s)
    if m:
        sign, coeff, base, exp = m.groups()
        return f"{'−' if sign else ''}{coeff + '×' if coeff else ''}{base}{exp.translate(_SUPERSCRIPTS)}"
    m = _MATH_NUMBER.fullmatch(s)
    if m:
        return ("−" if m.group(1) else "") + m.group(2)
    return s


class _PlainLogFormatter(matplotlib.ticker.LogFormatterSciNotation):
    """matplotlib's log-axis formatter whose tick labels are plain text (:func:`_plain_math`): the same
    numbers at the same ticks (minor ones too, where matplotlib labels them), drawn without a mathtext
    parse (~6-10 ms per string and renderer; matplotlib caches the parses per renderer only). The data
    formats (cursor read-outs) are the parent's."""

    def __call__(self, x, pos=None):
        return _plain_math(super().__call__(x, pos))

    def format_data(self, value):
        saved, self.labelOnlyBase = self.labelOnlyBase, False
        try:
            return matplotlib.cbook.strip_math(matplotlib.ticker.LogFormatterSciNotation.__call__(self, value))
        finally:
            self.labelOnlyBase = saved


def _plain_log_labels(*axes) -> None:
    """Give every log axis of ``axes`` (Axes or Axis) whose tick formatters are matplotlib's defaults
    (``LogFormatterSciNotation``, also inside an :class:`_AllLocsFormatter`) a :class:`_PlainLogFormatter`
    with the same settings (base, labelOnlyBase, minor thresholds, linthresh), major and minor. Call it
    once the scale is set (``set_xscale`` / ``semilogx`` put the defaults back)."""
    axs = [a for x in axes for a in ((x.xaxis, x.yaxis) if hasattr(x, "xaxis") else (x,))]
    for axis in axs:
        if axis.get_scale() != "log":
            continue
        for ticker in (axis.major, axis.minor):
            f = ticker.formatter
            host = f if isinstance(f, _AllLocsFormatter) else None
            inner = host.inner if host is not None else f
            if type(inner) is not matplotlib.ticker.LogFormatterSciNotation:
                continue
            new = _PlainLogFormatter(base=inner._base, labelOnlyBase=inner.labelOnlyBase,
                                     minor_thresholds=inner.minor_thresholds, linthresh=inner._linthresh)
            if host is not None:
                new.set_axis(axis)
                host.inner = new
                axis.stale = True
            elif ticker is axis.major:
                axis.set_major_formatter(new)
            else:
                axis.set_minor_formatter(new)


def _one_axes_extras(ax) -> list:
    """The artists of ``ax`` that constrained layout counts in its tight box beyond the texts
    :func:`_decorations` measures: its legend, its texts (annotations) and its unclipped lines (markers
    drawn over the axes' edge)."""
    out = [ax.get_legend()] if ax.get_legend() is not None else []
    out += [t for t in ax.texts if t.get_visible() and t.get_text() and t.get_in_layout()]
    out += [ln for ln in ax.lines if ln.get_visible() and not ln.get_clip_on() and ln.get_in_layout()]
    return out


def _one_axes_reach(ax, artists, margins, renderer) -> list:
    """How far (left, right, bottom, top) [px] ``artists`` reach beyond ``ax``'s box and its texts' ``margins``."""
    box = ax.bbox
    L, R, B, T = margins
    need = [0.0, 0.0, 0.0, 0.0]
    with _save_memos(ax.figure):        # (text layouts memoised as in a save)
        for a in artists:
            bb = a.get_window_extent(renderer)
            if not (np.isfinite(bb.x0) and np.isfinite(bb.x1) and bb.width > 0 and bb.height > 0):
                continue
            need = [max(need[0], box.x0 - bb.x0 - L), max(need[1], bb.x1 - box.x1 - R),
                    max(need[2], box.y0 - bb.y0 - B), max(need[3], bb.y1 - box.y1 - T)]
    return need


def _one_axes_layout(fig, ax, caption=None, state=None, added=(), passes: int = 3) -> dict:
    """Lay out a figure of one axes (the index's ladders, Dutch-roll plane and CAP chart) once, spaced as
    constrained layout spaces it, with :func:`_grid_layout` (margins from the texts the axes draws): the
    caption (``fig.supxlabel``) ``h_pad`` above the bottom edge with the room it takes kept free below the
    axes (``2 h_pad`` around it), ``w_pad`` / ``h_pad`` (3 pt) at the figure's edges and around the axes'
    texts; the legend, annotations and unclipped markers (:func:`_one_axes_extras`) given room where they
    reach beyond those texts (constrained layout counts them in the axes' tight box). :func:`_grid_layout`
    keeps room only at the right and the top: room at the left and the bottom is kept at the top / right
    and the axes moved by it (its texts, measured for its size, move with it). Returns the state to call
    it again with (``state``) after adding labels placed in data coordinates (``added``): only where they
    reach further is the axes placed again (at most ``passes`` times, all extras measured again), the
    labels moving with it, as constrained layout is run again on main. For an axes without a fixed aspect."""
    from matplotlib.transforms import Bbox  # noqa: PLC0415

    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    pad = 0.04167 * fig.dpi                 # constrained layout's default w_pad = h_pad [px]
    W, H = fig.bbox.width, fig.bbox.height
    if state is not None:
        need = _one_axes_reach(ax, added, state["margins"], renderer)
        if all(n <= r + 0.5 for n, r in zip(need, state["room"])):
            return state
        room, cap = [max(r, n) for r, n in zip(state["room"], need)], state["cap"]
    else:
        room, cap = [0.0, 0.0, 0.0, 0.0], 0.0
        if caption is not None:
            caption.set_y(pad / H)
            caption.set_verticalalignment("bottom")
            with _save_memos(fig):
                cap = caption.get_window_extent(renderer).height + 2 * pad
    for k in range(passes + 1):
        margins = tuple(m[0] for m in _grid_layout(fig, [ax], 1, 1, edge=pad, gap=0.0, right=room[0] + room[1],
                                                    top=room[2] + room[3] + cap))
        p = ax.get_position()
        ax.set_position(Bbox.from_bounds(p.x0 + room[0] / W, p.y0 + (room[2] + cap) / H, p.width, p.height))
        if k == passes:
            break
        need = _one_axes_reach(ax, _one_axes_extras(ax), margins, renderer)
        if all(n <= r + 0.5 for n, r in zip(need, room)):
            break
        room = [max(r, n) for r, n in zip(room, need)]
    return {"room": room, "cap": cap, "margins": margins}


def level_ladder_plot(assessments: Sequence, mode: str, ax=None, *, quantity: str | None = None):
    """One mode across cases: the quantity per case against the spec's level boundaries.

    Each case is a marker coloured by its graded level of the mode; the boundaries the case was
    graded against (class, category and increments resolved by the grader) are horizontal lines
    over the run of consecutive cases sharing them, labelled "Level 1 min" etc. The sources of the
    boundaries are cited in the caption.

    Parameters
    ----------
    assessments : sequence of HQAssessment
        One per case (:func:`fbwhq.grading.grade`), in the order drawn.
    mode : str
        ``phugoid``, ``short_period``, ``cap``, ``dutch_roll``, ``roll``, ``spiral``.
    quantity : str, optional
        Quantity on the vertical axis; default :data:`LADDER_QUANTITY` [mode].

    Returns
    -------
    Figure
        Boundary lines carry ``gid="level-boundary"``, case markers ``gid="case"``.
    """
    cases = [a for a in assessments if mode in a.grades]
    q = quantity or _deciding_quantity(cases, mode)
    own = ax is None
    fig, ax = _figure(ax, figsize=(max(7.5, 0.45 * len(cases) + 3.0), 4.6))
    fixed = own and _FIXED_LAYOUTS      # laid out once (_one_axes_layout), else by constrained layout
    if fixed:
        fig.set_layout_engine(None)
    xs = np.arange(len(cases))
    vals = [_value(a, mode, q) for a in cases]
    finite = [v for v in vals if v is not None and math.isfinite(v)]
    bounds_src = [_bounds_of(a, mode, q) for a in cases]
    bounds = [tuple(sorted({b[:3] for b in bs})) for bs in bounds_src]   # runs compare values, not sources
    bvals = [b[2] for bs in bounds for b in bs]
    log = q in _LOG_QUANTITIES and all(v > 0 for v in finite + bvals) and (finite or bvals)
    pool = finite + bvals
    lo = min(pool) if pool else 0.0
    hi = max(pool) if pool else 1.0
    if log:
        lo, hi = lo / 2.0, hi * 2.0
    else:
        pad = 0.12 * (hi - lo if hi > lo else max(abs(hi), 1.0))
        lo, hi = lo - pad, hi + pad

    if log:
        ax.set_yscale("log")
        _plain_log_labels(ax)
    ax.set_ylim(lo, hi)
    ax.set_xlim(-0.6, len(cases) - 0.4 + 1.5)

    # boundary lines: runs of consecutive cases with the same bounds; levels sharing a value share a line
    sources: list[str] = []
    pending = []
    i = 0
    while i < len(cases):
        j = i
        while j + 1 < len(cases) and bounds[j + 1] == bounds[i]:
            j += 1
        merged: dict[tuple, list[int]] = {}
        for L, side, v in bounds[i]:
            merged.setdefault((side, v), []).append(L)
        labels = []
        for (side, v), Ls in sorted(merged.items(), key=lambda kv: kv[0][1]):
            L = min(Ls)
            ax.hlines(v, i - 0.45, j + 0.45, colors=LEVEL_COLOURS[L] if L != 2 else "#c9a800",
                      linestyles="-" if side == "min" else "--", lw=1.6, gid="level-boundary", zorder=2)
            labels.append((v, f"Level {', '.join(map(str, sorted(Ls)))} {side} {_fmt(v)}"))
        last = j == len(cases) - 1
        pending.append((i, j, labels, last))
        for bs in bounds_src[i:j + 1]:
            for *_, src in bs:
                if src and src not in sources:
                    sources.append(src)
        i = j + 1

    for x, a, v in zip(xs, cases, vals):
        L = a.levels.get(mode)
        if v is None or not math.isfinite(v):
            # no value: e.g. a stable spiral (T2 infinite) or a divergent short period (no CAP)
            ax.plot([x], [hi], "^" if (v is None and q == "time_to_double") else "v", ms=9,
                    color=LEVEL_COLOURS.get(L, "#999999"), mec="black", gid="case", zorder=4, clip_on=False)
            ax.annotate("∞" if q == "time_to_double" else "n/a", (x, hi), xytext=(0, -14),
                        textcoords="offset points", ha="center", fontsize=7)
        else:
            ax.plot([x], [v], "o", ms=8, color=LEVEL_COLOURS.get(L, "#999999"), mec="black", gid="case", zorder=4)
    for L in (1, 2, 3, 4):
        ax.plot([], [], "o", ms=8, color=LEVEL_COLOURS[L], mec="black", ls="none", label=_level_text(L))
    ax.plot([], [], "-", color="#555555", label="minimum (Level n)")
    ax.plot([], [], "--", color="#555555", label="maximum (Level n)")
    names = [a.case for a in cases]
    ax.set_xticks(xs, names, rotation=45 if (len(cases) > 8 or max(map(len, names), default=0) > 6) else 0,
                  fontsize=8, ha="right" if max(map(len, names), default=0) > 6 else "center")
    ax.set_xlabel("case")
    qlab = QUANTITY_LABELS.get(q, q)
    mlab = MODE_LABELS.get(mode, mode)
    ax.set_ylabel(qlab if qlab.split(" ")[0] == mlab else f"{mlab} {qlab}")  # "CAP [...]", not "CAP CAP [...]"
    spec_ids = sorted({a.spec for a in cases})
    ax.set_title(f"{MODE_LABELS.get(mode, mode)}: {QUANTITY_LABELS.get(q, q).split(' [')[0]} per case "
                 f"against {', '.join(spec_ids) or 'the spec'} levels", fontsize=10, pad=20 if len(cases) > 8 else 34)
    ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=6 if len(cases) > 8 else 3,
              frameon=False)
    other = sorted({b["quantity"] for a in cases for L in a.grades[mode].bounds
                    for b in a.grades[mode].bounds[L] if b.get("quantity") != q})
    cap = "Boundaries: " + ("; ".join(sources) if sources else "none on this quantity")
    if any(v is None for v in vals):
        cap = ("▲ ∞: no doubling time (the mode is stable); " if q == "time_to_double"
               else "▼ n/a: quantity undefined (e.g. a split, divergent mode); ") + cap
    if other:
        cap += f". Marker colour = graded level, which also uses {', '.join(other)}"
    caption = _caption(fig, cap + ".")
    # boundary labels last, once the layout is settled, so that they can be spread apart
    if fixed:
        state = _one_axes_layout(fig, ax, caption)
    else:
        _execute_layout(fig)
    marks = [(x, v if (v is not None and math.isfinite(v)) else hi) for x, v in zip(xs, vals)]
    taken: list[tuple] = []
    n0 = len(ax.texts)
    for i, j, labels, last in pending:
        if last:   # the right margin, where no case is drawn
            _stacked_labels(ax, j + 0.47, labels, ha="left", above=False)
        else:
            _labels_clear_of_markers(ax, labels, [k - 0.45 for k in range(i, j + 1)] + [j + 0.1], marks, taken)
    if fixed:
        _one_axes_layout(fig, ax, caption, state, ax.texts[n0:])
    elif own:
        _freeze(fig, ax.texts[n0:])
    return fig


def _labels_clear_of_markers(ax, labels, xs, marks, taken, fontsize=6.5):
    """Each (y, text) label just above its line at the candidate x (data) where it covers the fewest
    case markers and earlier labels (pixel boxes); ``taken`` collects the boxes placed."""
    px = ax.figure.dpi / 72.0
    mboxes = []
    for mx, my in marks:
        cx, cy = ax.transData.transform((mx, my))
        mboxes.append((cx - 7 * px, cy - 7 * px, cx + 7 * px, cy + 7 * px))
    for y, text in labels:
        w, h = 0.62 * fontsize * px * len(text), 1.35 * fontsize * px
        best = None
        for x in xs:
            cx, cy = ax.transData.transform((x, y))
            box = (cx, cy + 1.5 * px, cx + w, cy + 1.5 * px + h)
            hits = sum(1 for b in mboxes + taken if not (box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1]))
            if best is None or hits < best[0]:
                best = (hits, x, box)
            if hits == 0:
                break
        _, x, box = best
        taken.append(box)
        ax.annotate(text, (x, y), xytext=(0, 1.5), textcoords="offset points", fontsize=fontsize, ha="left",
                    va="bottom", color="#333333", annotation_clip=False, gid="boundary-label")


# --------------------------------------------------------------------------- zeta-omega plane

def _level_legend(ax, levels=(1, 2, 3)):
    for L in levels:
        ax.fill_between([], [], color=_REGION_FILL[L], label=f"Level {L} region")


def dutch_roll_plane_plot(assessments: Sequence, spec, category: str, ax=None, *,
                          aircraft_class: str | None = None):
    """The Dutch-roll zeta-omega_n plane with the spec's level regions and one marker per case.

    Regions: zeta_d minima (vertical lines), zeta_d*omega_nd minima (hyperbolae omega_n = c/zeta),
    omega_nd minima (horizontal lines), with the spec's "unless" alternative (class III: also met for
    zeta_d >= 0.7). The omega_n^2|phi/beta| increment depends on the case and is not drawn; marker
    colours are the graded levels, which include it.

    Parameters
    ----------
    assessments : sequence of HQAssessment
        Only those with ``category == category`` are drawn.
    spec : Spec or str
        The specification (loaded or bundled name).
    category : str
        Flight-phase category A, B or C.
    aircraft_class : str, optional
        Default: that of the first assessment drawn, else III.

    Returns
    -------
    Figure
        Boundary lines carry ``gid="level-boundary"``, case markers ``gid="case"``.
    """
    spec = _spec(spec)
    cases = [a for a in assessments if a.category == category and "dutch_roll" in a.values]
    cls = aircraft_class or (cases[0].aircraft_class if cases else "III")
    bounds = spec_level_bounds(spec, "dutch_roll", cls, category)
    own = ax is None
    fig, ax = _figure(ax, figsize=(7.0, 5.2))
    fixed = own and _FIXED_LAYOUTS      # laid out once (_one_axes_layout), else by constrained layout
    if fixed:
        fig.set_layout_engine(None)
    pts = [(a.case, a.values["dutch_roll"].get("zeta"), a.values["dutch_roll"].get("omega_n"),
            a.levels.get("dutch_roll")) for a in cases]
    zs = [p[1] for p in pts if p[1] is not None]
    ws = [p[2] for p in pts if p[2] is not None]
    zmax = max([0.8] + [z * 1.15 for z in zs])
    zmin = min([-0.05] + [z * 1.15 for z in zs if z < 0])
    wmax = max([2.0] + [w * 1.2 for w in ws])
    Z, W = np.meshgrid(np.linspace(zmin, zmax, 400), np.linspace(0, wmax, 400))
    lvl = _graded_level_map(spec, "dutch_roll", cls, category, Z, W)
    ax.contourf(Z, W, lvl, levels=[0.5, 1.5, 2.5, 3.5], colors=[_REGION_FILL[1], _REGION_FILL[2], _REGION_FILL[3]],
                zorder=0)
    _level_legend(ax)
    sources: list[str] = []
    zz = np.linspace(max(zmin, 1e-3), zmax, 300)
    lines: dict[tuple, dict] = {}        # one line per (quantity, value, unless), all levels it bounds
    for L in (1, 2, 3):
        for b in bounds[L]:
            if b["source"] not in sources:
                sources.append(b["source"])
            if b["min"] is None:
                continue
            u = b.get("unless") or {}
            key = (b["quantity"], b["min"], u.get("quantity"), u.get("min"))
            lines.setdefault(key, {"levels": [], "unless": b.get("unless")})["levels"].append(L)
    for (q, v, _, _), info in lines.items():
        L = min(info["levels"])
        tag = "L" + ",".join(map(str, info["levels"]))
        style = dict(color="#333333" if L == 1 else "#777777", lw=1.2 if L == 1 else 0.9,
                     ls="-" if L == 1 else ("--" if L == 2 else ":"), gid="level-boundary", zorder=2)
        if q == "zeta":
            ax.plot([v, v], [0, wmax], **style)
            ax.annotate(f"{tag}: ζ ≥ {_fmt(v)}", (v, wmax), xytext=(1, -4), textcoords="offset points",
                        fontsize=7, rotation=90, va="top", ha="right")
        elif q == "omega_n":
            ax.plot([zmin, zmax], [v, v], **style)
            ax.annotate(f"{tag}: ωn ≥ {_fmt(v)}", (zmax, v), xytext=(-4, 2), textcoords="offset points",
                        fontsize=7, ha="right")
        elif q == "zeta_omega_n" and v > 0:
            u = info["unless"]
            zu = zz[zz <= u["min"]] if (u and u.get("min") is not None and u["quantity"] == "zeta") else zz
            zu = zu[v / zu <= wmax]
            if zu.size:
                ax.plot(zu, v / zu, **style)
                ax.annotate(f"{tag}: ζωn ≥ {_fmt(v)}" + (f" (or ζ ≥ {_fmt(u['min'])})" if u else ""),
                            (zu[-1], v / zu[-1]), xytext=(-2, 3), textcoords="offset points", fontsize=7, ha="right",
                            va="bottom")
    drawn = []
    for name, z, w, L in pts:
        if z is None or w is None:
            continue
        ax.plot([z], [w], "o", ms=8, color=LEVEL_COLOURS.get(L, "#999999"), mec="black", gid="case", zorder=4)
        drawn.append((name, z, w))
    for L in (1, 2, 3, 4):
        ax.plot([], [], "o", ms=8, color=LEVEL_COLOURS[L], mec="black", ls="none", label=f"case: {_level_text(L)}")
    ax.set_xlim(zmin, zmax)
    ax.set_ylim(0, wmax)
    ax.set_xlabel("Dutch-roll damping ratio ζd [-]")
    ax.set_ylabel("Dutch-roll natural frequency ωnd [rad/s]")
    ax.set_title(f"Dutch roll, class {cls}, category {category}: {spec.id} levels", fontsize=10)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    inc = any(b["increment"] for L in bounds for b in bounds[L])
    caption = _caption(fig, "Boundaries: " + "; ".join(sources) + "."
                       + (" Regions drawn without the ωn²|φ/β| increment of the ζωn minima; marker colour is the "
                          "graded level, which includes it." if inc else ""))
    n0 = len(ax.texts)
    state = _one_axes_layout(fig, ax, caption) if fixed else None
    _label_points(ax, drawn)
    if fixed:
        _one_axes_layout(fig, ax, caption, state, ax.texts[n0:])
    elif own:
        _freeze(fig, ax.texts[n0:])
    return fig


def _spec(spec):
    if isinstance(spec, (str, os.PathLike)):
        from .criteria import load_spec  # noqa: PLC0415

        return load_spec(spec)
    return spec


def cap_plot(assessments: Sequence, spec, category: str, ax=None, *, aircraft_class: str | None = None):
    """CAP against the short-period damping ratio, log CAP axis, with the spec's level rectangles.

    The rectangles are the product of the CAP bounds (Figures 1-3 of MIL-F-8785C) and the
    short-period zeta bounds (Table IV) for the category; open sides run to the axes. The omega_nsp
    and n/alpha floors of Figures 1 and 3 are not drawn (they are on other axes); marker colours
    are the worse of the graded short-period and CAP levels, which include them.

    Parameters
    ----------
    assessments : sequence of HQAssessment
        Only those with ``category == category`` are drawn.
    spec : Spec or str
        The specification.
    category : str
        A, B or C.

    Returns
    -------
    Figure
        Rectangles are patches with ``gid="level-region"``, case markers ``gid="case"``.
    """
    from matplotlib.patches import Rectangle  # noqa: PLC0415

    spec = _spec(spec)
    cases = [a for a in assessments if a.category == category]
    cls = aircraft_class or (cases[0].aircraft_class if cases else "III")
    cap_b = spec_level_bounds(spec, "cap", cls, category)
    sp_b = spec_level_bounds(spec, "short_period", cls, category)
    own = ax is None
    fig, ax = _figure(ax, figsize=(7.0, 5.2))
    fixed = own and _FIXED_LAYOUTS      # laid out once (_one_axes_layout), else by constrained layout
    if fixed:
        fig.set_layout_engine(None)
    pts = []
    for a in cases:
        z = (a.values.get("short_period") or {}).get("zeta")
        c = (a.values.get("cap") or {}).get("cap")
        lv = [a.levels.get("short_period", 1), a.levels.get("cap", 1)]
        L = max(lv)
        pts.append((a.case, z, c, L))
    zs = [p[1] for p in pts if p[1] is not None and p[2] is not None]
    cs = [p[2] for p in pts if p[1] is not None and p[2] is not None and p[2] > 0]

    def lims(bs, q):
        lo = [b["min"] for b in bs if b["quantity"] == q and b["min"] is not None]
        hi = [b["max"] for b in bs if b["quantity"] == q and b["max"] is not None]
        return (max(lo) if lo else None), (min(hi) if hi else None)

    allcap = [v for L in cap_b for b in cap_b[L] if b["quantity"] == "cap" for v in (b["min"], b["max"]) if v]
    allz = [v for L in sp_b for b in sp_b[L] if b["quantity"] == "zeta" for v in (b["min"], b["max"]) if v is not None]
    x0 = min([0.0] + [z - 0.1 for z in zs])
    x1 = max([2.2] + allz + [z + 0.1 for z in zs]) * 1.05
    y0 = min(allcap + cs + [0.05]) / 2
    y1 = max(allcap + cs + [10.0]) * 2
    sources: list[str] = []
    for L in (3, 2, 1):
        bs_c = [b for L2 in range(L, 4) for b in cap_b[L2]]
        bs_z = [b for L2 in range(L, 4) for b in sp_b[L2]]
        if not (cap_b[L] or sp_b[L]):
            continue
        for b in cap_b[L] + sp_b[L]:
            if b["quantity"] in ("cap", "zeta") and b["source"] not in sources:
                sources.append(b["source"])
        clo, chi = lims(bs_c, "cap")
        zlo, zhi = lims(bs_z, "zeta")
        clo, chi = clo or y0, chi or y1
        zlo = x0 if zlo is None else zlo
        zhi = x1 if zhi is None else zhi
        ax.add_patch(Rectangle((zlo, clo), zhi - zlo, chi - clo, facecolor=_REGION_FILL[L],
                               edgecolor="#333333" if L == 1 else "#777777", lw=1.2 if L == 1 else 0.9,
                               ls="-" if L == 1 else ("--" if L == 2 else ":"), gid="level-region", zorder=0,
                               label=f"Level {L}: CAP {_fmt(clo) if clo > y0 else '-'}…"
                                     f"{_fmt(chi) if chi < y1 else '∞'}, ζsp {_fmt(zlo) if zlo > x0 else '-'}…"
                                     f"{_fmt(zhi) if zhi < x1 else '∞'}"))
    drawn = []
    for name, z, c, L in pts:
        if z is None or c is None or not c > 0:
            continue
        ax.plot([z], [c], "o", ms=8, color=LEVEL_COLOURS.get(L, "#999999"), mec="black", gid="case", zorder=4)
        drawn.append((name, z, c))
    missing = [p[0] for p in pts if p[1] is None or p[2] is None or not p[2] > 0]
    ax.set_yscale("log")
    _plain_log_labels(ax)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("short-period damping ratio ζsp [-]")
    ax.set_ylabel("CAP = ωnsp²/(n/α) [(rad/s)²/(g/rad)]")
    ax.set_title(f"CAP against ζsp, class {cls}, category {category}: {spec.id} levels", fontsize=10)
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    cap = "Boundaries: " + "; ".join(sources) + ". ωnsp and n/α floors not drawn; marker colour = worse of the " \
          "graded short-period and CAP levels."
    if missing:
        cap += f" No CAP (not drawn): {', '.join(missing)}."
    caption = _caption(fig, cap)
    n0 = len(ax.texts)
    state = _one_axes_layout(fig, ax, caption) if fixed else None
    _label_points(ax, drawn)
    if fixed:
        _one_axes_layout(fig, ax, caption, state, ax.texts[n0:])
    elif own:
        _freeze(fig, ax.texts[n0:])
    return fig


# --------------------------------------------------------------------------- c.g. root locus

#: A scatter whose markers all lie inside its axes is drawn unclipped (:func:`_unclip_inside`). False: clipped
#: (the reference path; tests/test_plots_plane_once.py compares the PNG bytes).
_UNCLIP_INSIDE = True


def _unclip_inside(coll, margin_px: float = 2.0) -> bool:
    """Draw the PathCollection ``coll`` unclipped when the axes' clip would cut nothing: every marker (its
    offset in pixels, now, ± its radius, half its edge width and ``margin_px``) inside the axes box. The
    pixels are the same (filled markers are not cut geometrically by Agg: only its clip box would act, on
    pixels that are not drawn), and the SVG wraps no clip group round each of the markers (the c.g. locus:
    ~1 300 of them). Call once the layout and the view limits are final. Returns whether it did."""
    if not _UNCLIP_INSIDE or not coll.get_clip_on() or coll.get_clip_path() is not None:
        return False
    ax = coll.axes
    ax.get_xlim(), ax.get_ylim()            # (the view limits, autoscaled now if still pending)
    offs = np.asarray(coll.get_offsets(), dtype=float)
    sizes = np.asarray(coll.get_sizes(), dtype=float)
    if offs.size == 0 or sizes.size == 0 or not np.all(np.isfinite(offs)):
        return False
    k = ax.figure.dpi / 72.0
    lw = np.asarray(coll.get_linewidths(), dtype=float)
    reach = (math.sqrt(float(np.max(sizes))) / 2.0 + (float(np.max(lw)) / 2.0 if lw.size else 0.0)) * k + margin_px
    xy = ax.transData.transform(offs)
    box = ax.bbox
    if coll.get_clip_box() is not None and coll.get_clip_box().bounds != box.bounds:
        return False
    if not (np.all(xy[:, 0] - reach >= box.x0) and np.all(xy[:, 0] + reach <= box.x1)
            and np.all(xy[:, 1] - reach >= box.y0) and np.all(xy[:, 1] + reach <= box.y1)):
        return False
    coll.set_clip_on(False)
    return True


def root_locus_cg_plot(model_a, model_b, points: Iterable = (), cg_range=(-0.5, 1.5), ax=None, *, n: int = 161):
    """Eigenvalues of the c.g.-interpolated matrix ``A(x)`` coloured by c.g., with the manoeuvre points.

    ``A(x) = A1 + (x - x1)/(x2 - x1) (A2 - A1)`` as in :func:`fbwhq.manoeuvre.exact_points`.

    Parameters
    ----------
    model_a, model_b : LinearModel
        The same flight condition at two c.g. positions (``condition.cg``).
    points : iterable of ManoeuvrePoint
        Marked at their c.g.: the root of ``A(x)`` nearest the imaginary axis (kind 1 diamond,
        kind 2 star).
    cg_range : (float, float)
        c.g. interval drawn [fraction of m.a.c.].
    n : int
        Number of c.g. values [-].

    Returns
    -------
    Figure
        The locus is a PathCollection with ``gid="locus"``; manoeuvre markers ``gid="manoeuvre-point"``;
        the two models' poles ``gid="model poles"``.
    """
    from matplotlib.colors import Normalize  # noqa: PLC0415

    a, b = sorted((model_a, model_b), key=lambda m: m.condition.cg)
    x1, x2 = a.condition.cg, b.condition.cg
    dA = (b.A - a.A) / (x2 - x1)
    lo, hi = float(min(cg_range)), float(max(cg_range))
    xs = np.linspace(lo, hi, n)
    eig = np.array([np.linalg.eigvals(a.A + (x - x1) * dA) for x in xs])
    own = ax is None
    fixed = own and _FIXED_LAYOUTS
    if fixed:
        fig = Figure(figsize=(7.5, 7.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    else:
        fig, ax = _figure(ax, figsize=(7.5, 7.0))
    norm = Normalize(lo, hi)
    X = np.repeat(xs, eig.shape[1])
    sc = ax.scatter(eig.real.ravel(), eig.imag.ravel(), c=X, cmap="viridis", norm=norm, s=5, lw=0, gid="locus",
                    zorder=2)
    cbar = fig.colorbar(sc, ax=ax, label="c.g. position x [fraction of m.a.c.]")
    for m, mk in ((a, "x"), (b, "+")):
        e = np.linalg.eigvals(m.A)
        ax.plot(e.real, e.imag, mk, ms=9, mew=1.8, color="black", ls="none", gid="model poles", zorder=4,
                label=f"{m.id}: x = {m.condition.cg:g}")
    outside, drawn = [], []
    for p in points:
        if not lo <= p.cg <= hi:
            outside.append(p)
            continue
        w = np.linalg.eigvals(a.A + (p.cg - x1) * dA)
        k = int(np.argmin(np.abs(w.real)))
        z = w[k]
        if p.kind == 1:
            z = complex(z.real, abs(z.imag))  # the upper root of the pair on the axis
        drawn.append((p, z))
    # markers at (nearly) the same root -- every second-kind point is at the origin -- are fanned out
    # to the right in a column, each joined to the root it marks by a thin line
    span = max(float(np.ptp(eig.real)), float(np.ptp(eig.imag)), 1e-9)
    groups: list[list[int]] = []
    for i, (_, z) in enumerate(drawn):
        for g in groups:
            if any(abs(drawn[q][1] - z) < 0.06 * span for q in g):
                g.append(i)
                break
        else:
            groups.append([i])
    from matplotlib.transforms import offset_copy

    for g in groups:
        base = complex(np.mean([drawn[i][1] for i in g]))  # one column per group, so that its markers never overlap
        for r, i in enumerate(g):
            p, z = drawn[i]
            colour = "#d62728" if p.method == "exact" else "#1f4fb4"
            dx, dy = (0.0, 0.0) if len(g) == 1 else (18.0, 13.0 * (r - (len(g) - 1) / 2.0))
            at = z if len(g) == 1 else base
            tr = offset_copy(ax.transData, fig=fig, x=dx, y=dy, units="points")
            ax.plot([at.real], [at.imag], "D" if p.kind == 1 else "*", ms=8 if p.kind == 1 else 11,
                    mfc="none" if p.kind == 1 else colour, mec=colour, mew=1.4, ls="none", transform=tr,
                    gid="manoeuvre-point", zorder=5,
                    label=f"{MODE_LABELS.get(p.mode, p.mode)}, kind {p.kind} ({p.method}): x = {p.cg:.3f}"
                          f"{'' if p.within else ' (extrap.)'}")
            if len(g) > 1:
                ax.annotate("", (z.real, z.imag), xytext=(at.real, at.imag), textcoords=tr,
                            arrowprops=dict(arrowstyle="-", lw=0.6, color=colour, shrinkA=5, shrinkB=0), zorder=4)
    ax.axhline(0, color="black", lw=0.6)
    ax.axvline(0, color="black", lw=0.6)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.set_title(f"Eigenvalues of A(x), c.g. x from {lo:g} to {hi:g} ({a.id}/{b.id} interpolated)", fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.5)
    leg = _once_legend(ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=2, frameon=False))
    text = ("Manoeuvre points: ◇ first kind (a pair on the imaginary axis, upper root), ☆ second kind (a real root "
            "at 0); red = exact (interpolated matrix), blue = the seed's interpolation (Eqs. 45-47), drawn on A(x); "
            "markers of the same root are set side by side, a thin line to the root they mark.")
    if outside:
        text += " Outside the c.g. range drawn: " + ", ".join(
            f"{MODE_LABELS.get(p.mode, p.mode)} kind {p.kind} ({p.method}) x = {p.cg:.3f}" for p in outside) + "."
    caption = _caption(fig, text)
    _tick_free(ax, cbar.ax)
    if fixed:
        _cg_layout(fig, ax, cbar.ax, leg, caption)
    elif own:   # laid out once here, not again for each format saved
        _freeze(fig, laid_out=False)
    if own:     # (the layout is final: a caller's axes may still move)
        _unclip_inside(sc)
    return fig


def _cg_layout(fig, ax, cax, legend, caption, passes: int = 4):
    """The c.g. locus' fixed layout, spaced as constrained layout spaced it: the caption ``h_pad`` above the
    bottom edge, the legend below the axes where it puts itself (12 % of the axes' height under it), the
    colorbar ``pad`` = 0.05 of the axes' width to its right and as tall (its width 1/20 of that: the
    colorbar's box aspect), the axes' and the colorbar's texts (:func:`_decorations`; the colorbar's tick
    labels and label at its right) inside the figure, ``w_pad`` / ``h_pad`` (3 pt) from its edges; repeated
    until a measurement gives the same tick labels and margins (to 0.25 px) as the one placed by."""
    from matplotlib.transforms import Bbox  # noqa: PLC0415

    pad = 0.04167 * fig.dpi
    k = fig.dpi / 72.0
    renderer = fig.canvas.get_renderer()
    measure = _measurer(fig, renderer)
    W, H = fig.bbox.width, fig.bbox.height
    bottom = pad
    with _save_memos(fig):     # (the caption's and legend's texts measured as the save measures them: its memos)
        if caption is not None:
            caption.set_y(pad / H)
            bottom = caption.get_window_extent(renderer).height + 3 * pad
        below = (legend.get_window_extent(renderer).height
                 + legend.borderaxespad * legend.prop.get_size_in_points() * k)
    _ticks_in_view(ax)

    def place(L, T, Rc):
        h = (H - pad - T - bottom - below) / 1.12
        w = (W - 2 * pad - L - h / 20.0 - Rc) / 1.05
        x0, y0 = pad + L, bottom + below + 0.12 * h
        ax.set_position(Bbox.from_bounds(x0 / W, y0 / H, w / W, h / H))
        cax.set_position(Bbox.from_bounds((x0 + 1.05 * w) / W, y0 / H, h / 20.0 / W, h / H))
        cax.apply_aspect()

    margins = (64.0, 20.0, 60.0)
    place(*margins)
    seen = None
    with _save_memos(fig):
        for _ in range(passes):
            d = _decorations(ax, measure)
            ya = cax.yaxis
            tick = ya.majorTicks[0]
            labs, _ = _tick_labels_drawn(ya)
            wmax = max((measure(tick.label1, t)[0] for _, t in labs), default=0.0)
            lw, _ = measure(ya.label)
            rc = (tick.get_tick_padding() + tick.get_pad()) * k + wmax + (ya.labelpad * k + lw if lw else 0.0)
            new = (d[0], max(d[3], 0.0), rc)
            labels = (d[4], tuple(t for _, t in labs))
            if labels == seen and all(abs(a - b) <= 0.25 for a, b in zip(new, margins)):
                break
            seen, margins = labels, new
            place(*margins)


# --------------------------------------------------------------------------- time histories, schedules

def _responses(responses) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Normalise responses: mapping label -> (t, y) or {"t","y"}, or a sequence of (t, y, label) / dicts."""
    out = []
    items = responses.items() if isinstance(responses, Mapping) else enumerate(responses)
    for key, r in items:
        if isinstance(r, Mapping):
            t, y = r["t"], r["y"]
            label = r.get("label", key if isinstance(key, str) else f"response {key}")
        else:
            t, y = r[0], r[1]
            label = r[2] if len(r) > 2 else (key if isinstance(key, str) else f"response {key}")
        t, y = np.asarray(t, float), np.asarray(y, float)
        if y.ndim == 2 and y.shape[0] != t.size and y.shape[1] == t.size:
            y = y.T
        if y.ndim == 2:
            for j in range(y.shape[1]):
                out.append((t, y[:, j], f"{label} [{j}]"))
        else:
            out.append((t, y, str(label)))
    return out


def step_plot(responses, ax=None, *, ylabel: str = "response [state unit per input unit]",
              title: str = "step responses"):
    """Step responses, open loop dashed and closed loop solid.

    Parameters
    ----------
    responses : mapping or sequence
        ``{label: (t, y)}``, ``{label: {"t": t, "y": y}}`` or ``[(t, y, label), ...]``; t [s],
        y 1-D (or 2-D, one column per output). A label containing "open" is drawn dashed.
    ylabel : str
        Vertical axis label (with unit).

    Returns
    -------
    Figure
        One Line2D per response, ``gid="response"``.
    """
    fig, ax = _figure(ax, figsize=(7.0, 4.2))
    for t, y, label in _responses(responses):
        ax.plot(t, y, ls="--" if "open" in label.lower() else "-", lw=1.4, label=label, gid="response")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.5)
    _once_legend(ax.legend(fontsize=7.5, loc="best"))
    _tick_free(ax)
    return fig


def gain_schedule_plot(x, gains, xlabel: str, ax=None, *, ylabel: str = "gain [SI]", title: str = "gain schedule"):
    """Gains against a schedule variable.

    Parameters
    ----------
    x : array, shape (n,)
        Schedule variable values [unit in ``xlabel``].
    gains : mapping or array
        ``{name: array (n,)}`` or an array (n,) or (n, k) (columns named ``K[j]``).
    xlabel : str
        Label of the schedule variable, with its unit (e.g. "true airspeed V [m/s]").

    Returns
    -------
    Figure
        One Line2D per gain, ``gid="gain"``.
    """
    fig, ax = _figure(ax, figsize=(7.0, 4.2))
    x = np.asarray(x, float)
    if isinstance(gains, Mapping):
        series = [(str(k), np.asarray(v, float)) for k, v in gains.items()]
    else:
        g = np.asarray(gains, float)
        g = g.reshape(x.size, -1)
        series = [(f"K[{j}]", g[:, j]) for j in range(g.shape[1])]
    for name, g in series:
        ax.plot(x, g, "o-", ms=4, lw=1.3, label=name, gid="gain")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=7.5, loc="best")
    return fig


# --------------------------------------------------------------------------- broken loops: Bode and Nichols

def broken_loop_of(obj, controller=None):
    """The loop broken at the actuator inputs (:class:`fbwhq.loops.broken.LoopAtInputs`) of a
    :class:`fbwhq.design.result.DesignResult` or its JSON (``to_dict()``), of ``(plant, controller)``, or a loop
    itself (either the synthesis contract's or the loops package's). A design's loop is the one it was gated on
    and whose margins it reports (``DesignResult.loop``: actuators, washouts, sensors, delays included); a
    ``(plant, controller)`` loop is built by :func:`fbwhq.synthesis.contract.loop_at_inputs`, the one place
    loops are broken from gains."""
    from .loops.broken import LoopAtInputs
    from .synthesis.contract import loop_at_inputs

    if isinstance(obj, LoopAtInputs):
        return obj
    if isinstance(obj, dict) and controller is None:   # a design's JSON: the loop it was gated and margined on
        if not isinstance(obj.get("loop_at_inputs"), dict):
            from .errors import FbwhqError

            raise FbwhqError(f"design of {obj.get('case', '?')}: no loop_at_inputs, so no loop to break")
        return LoopAtInputs.from_dict(obj["loop_at_inputs"])
    if controller is None and getattr(obj, "loop", None) is not None and hasattr(obj, "synthesis"):
        return LoopAtInputs.from_dict(obj.loop.to_dict())   # the design's own loop (actuators, washouts, delays)
    if controller is None and hasattr(obj, "synthesis") and hasattr(obj, "model"):
        if obj.synthesis is None or obj.synthesis.controller is None:
            from .errors import FbwhqError

            raise FbwhqError(f"design of {getattr(obj, 'case', '?')}: no controller, so no loop to break")
        obj, controller = obj.model, obj.synthesis.controller
    loop = obj if controller is None else loop_at_inputs(obj, controller)
    return LoopAtInputs.from_dict(loop.to_dict())


from matplotlib.artist import Artist as _Artist  # noqa: E402  (the log-axis helpers below)
from matplotlib.lines import Line2D as _Line2D  # noqa: E402
from matplotlib.ticker import NullLocator as _NullLocator  # noqa: E402


def _drawn_in_view(axis, locs: np.ndarray) -> np.ndarray:
    """The locations ``locs`` [data units] of ``axis`` that ``Axis._update_ticks`` draws ticks at: within the
    view, widened by 1e-10 of its width, in the axis' transformed coordinates."""
    return locs[_in_view_mask(axis, locs)] if locs.size else locs


def _tick_line_copies(ax, tick, names) -> list:
    """New lines styled, shown and placed as ``tick``'s lines ``names`` (``"gridline"``, ``"tick1line"``,
    ``"tick2line"``; the gridline clipped to the axes patch, as a Tick clips it), to draw many ticks' lines as one."""
    out = []
    for name in names:
        src = getattr(tick, name)
        line = _Line2D([], [])
        line.update_from(src)
        if name == "gridline":
            line.set_clip_path(ax.patch)
        line.set_figure(ax.figure)
        line.set_visible(src.get_visible() and tick.get_visible())
        line.set_transform(src.get_transform())
        out.append(line)
    return out


def _draw_tick_lines(renderer, group: str, gid, x: np.ndarray, which: str, gridline, tick1line, tick2line=None):
    """The gridlines and tick marks at the positions ``x`` [data units] of an ``which`` ("x" or "y") axis, each
    kind as one line (the gridlines one NaN-separated path across the axes; the marks at the axes' edge 0, and
    ``tick2line`` at the edge 1), in one SVG group ``group``. The lines are given those data to draw and then
    their own back (they may be a Tick's own lines)."""
    renderer.open_group(group, gid=gid)
    if x.size:
        lines = [gridline, tick1line] + ([] if tick2line is None else [tick2line])
        kept = [(line.get_xdata(orig=True), line.get_ydata(orig=True)) for line in lines]
        along = np.repeat(x, 3)
        along[2::3] = np.nan
        across = np.tile([0.0, 1.0, np.nan], x.size)
        edges = (np.zeros_like(x), np.ones_like(x))
        try:
            for line, data in zip(lines, [(along, across), *[(x, e) for e in edges]]):
                line.set_data(*(data if which == "x" else data[::-1]))
                line.draw(renderer)
        finally:
            for line, (xd, yd) in zip(lines, kept):
                line.set_data(xd, yd)
    renderer.close_group(group)


class _LogMinorTicks(_Artist):
    """The unlabelled minor ticks of a log x axis and their gridlines, drawn as one gridline path and
    one tick-mark line instead of one :class:`matplotlib.axis.Tick` (two lines, two texts) per
    position: what :meth:`matplotlib.axis.Axis._update_ticks` would draw, built again for every
    layout pass and format (on a 2-decade LOES axis 16 ticks, on a 7-decade loop axis 56).

    At each drawing the positions are those of the axis' own minor locator (a copy, bound to the
    axis: it reads the view limits and the tick space then), without the ones on a major tick and
    kept within the view by the tolerance ``Axis`` uses; the lines drawn are the axis' own first minor
    Tick's (the one every minor Tick copies its style from: grid colour, width, alpha, style; tick
    marker, size, width, colour; which of the bottom/top marks and the gridline are on; none where the
    Tick is hidden), given their data back after (session 9: no copies made). Not part of the layout
    (unlabelled ticks carry nothing the layout measures)."""

    def __init__(self, ax, locator, tick):
        super().__init__()
        self._ax = ax
        self.locator = locator
        self.set_zorder(ax.xaxis.get_zorder())   # drawn where the axis draws its ticks (axisbelow)
        self.set_in_layout(False)
        self._tick = tick
        self.gridline, self.tick1line, self.tick2line = tick.gridline, tick.tick1line, tick.tick2line
        self.locs = np.array([])

    def positions(self) -> np.ndarray:
        """The minor tick positions the axis would draw now [data units]."""
        axis = self._ax.xaxis
        minor = np.asarray(self.locator(), float)
        major = np.asarray(axis.get_majorticklocs(), float)
        if not minor.size:
            return minor
        tr = axis.get_transform()
        if axis.remove_overlapping_locs and major.size:    # as Axis.get_minorticklocs
            a, b = sorted(tr.transform(sorted(axis.get_view_interval())))
            keep = ~np.isclose(tr.transform(minor)[:, None], tr.transform(major)[None, :], atol=(b - a) * 1e-5,
                               rtol=0).any(axis=1)
            minor = minor[keep]
        return _drawn_in_view(axis, minor)

    def draw(self, renderer):
        if not self.get_visible():
            return
        self.locs = self.positions()
        _draw_tick_lines(renderer, "minor-ticks", self.get_gid(), self.locs if self._tick.get_visible() else self.locs[:0],
                         "x", self.gridline, self.tick1line, self.tick2line)
        self.stale = False


def _light_log_minor_ticks(*axes) -> list[bool]:
    """Replace the minor ticks of each axes' log x axis by one :class:`_LogMinorTicks` where none of
    them carries a label at the current view (more than one decade: the log formatter labels only
    the powers of ten); call it once the x ranges and the grids are set, with all the axes that share
    an x axis at once (they share its locator). Returns, per axes, whether it did (a view of a
    decade or less keeps matplotlib's labelled minor ticks)."""
    import copy  # noqa: PLC0415

    done = []
    for ax in axes:
        axis = ax.xaxis
        if (axis.get_scale() != "log" or isinstance(axis.get_minor_locator(), _NullLocator)
                or any(axis.minor.formatter.format_ticks(axis.get_minorticklocs()))):
            done.append(False)
            continue
        locator = copy.copy(axis.get_minor_locator())
        locator.set_axis(axis)
        art = _LogMinorTicks(ax, locator, axis.get_minor_ticks(1)[0])
        art.set_gid("log-minor-ticks")
        ax.add_artist(art)
        done.append(True)
    for ax, d in zip(axes, done):
        if d:
            ax.xaxis.set_minor_locator(_NullLocator())
    return done


class _MajorTickLines(_Artist):
    """The gridlines and (bottom / left) tick marks of an axis' major ticks, drawn as one gridline path and
    one tick-mark line instead of two :class:`matplotlib.lines.Line2D` draws per tick (the ticks keep
    their labels: only their ``gridline`` and ``tick1line`` are switched off, by :func:`_light_major_tick_lines`).

    At each drawing the positions are the axis' major tick locations within its view, with the tolerance
    ``Axis._update_ticks`` keeps ticks by (the view, 1e-10 of its width wider, in transformed
    coordinates); the styles are copied from the axis' own first major Tick (gridline and tick mark:
    colour, width, alpha, style, marker, size, which of them are on) and the lines drawn where the Tick
    draws them (its transforms; the gridline clipped to the axes patch). In the layout it stands for
    what the ticks' marks made the spine measure (``Spine.get_window_extent``: the spine's edge of the
    axes, the tick length out and / or in, by the tick direction the mark's marker shows), so a layout
    leaves the marks the room it left them before."""

    #: the tick mark's marker -> (share of the tick length outside, inside the axes) (``Spine``'s padout / padin)

    def __init__(self, ax, which: str):
        super().__init__()
        self._ax, self._which = ax, which
        axis = ax.xaxis if which == "x" else ax.yaxis
        tick = axis.get_major_ticks(1)[0]
        self.set_zorder(axis.get_zorder())          # drawn where the axis draws its ticks (axisbelow)
        self.gridline, self.tick1line = _tick_line_copies(ax, tick, ("gridline", "tick1line"))
        from matplotlib import lines as mlines  # noqa: PLC0415

        # share of the tick length outside / inside the axes, by the mark's marker (Tick._apply_tickdir's markers)
        self._reach = {mlines.TICKDOWN: (1.0, 0.0), mlines.TICKLEFT: (1.0, 0.0), mlines.TICKUP: (0.0, 1.0),
                       mlines.TICKRIGHT: (0.0, 1.0), "|": (0.5, 0.5), "_": (0.5, 0.5)}.get(tick.tick1line.get_marker(),
                                                                                       (1.0, 1.0))
        self.locs = np.array([])

    def get_tightbbox(self, renderer=None, **kw):
        """The spine's edge of the axes with the tick marks' reach out and in [px] (as ``Spine`` measured it
        with the ticks' marks on); None where the marks are off."""
        from matplotlib.transforms import Bbox  # noqa: PLC0415

        if not (self.get_visible() and self.tick1line.get_visible()):
            return None
        box = self._ax.bbox
        size = self.tick1line.get_markersize() * self._ax.figure.dpi / 72.0
        out, inn = self._reach
        if self._which == "x":
            return Bbox([[box.x0, box.y0 - out * size], [box.x1, box.y0 + inn * size]])
        return Bbox([[box.x0 - out * size, box.y0], [box.x0 + inn * size, box.y1]])

    def positions(self) -> np.ndarray:
        """The major tick positions the axis draws now [data units]."""
        axis = self._ax.xaxis if self._which == "x" else self._ax.yaxis
        return _drawn_in_view(axis, np.asarray(axis.get_majorticklocs(), float))

    def draw(self, renderer):
        if not self.get_visible():
            return
        self.locs = self.positions()
        _draw_tick_lines(renderer, "major-tick-lines", self.get_gid(), self.locs, self._which,
                         self.gridline, self.tick1line)
        self.stale = False


def _light_major_tick_lines(*axes) -> None:
    """Draw the major gridlines and tick marks of each axes' x and y axis by one :class:`_MajorTickLines`
    per axis (x first, as the axes draws its x axis first) and switch the ticks' own off; call it once the
    grids are set. Where the ticks' top / right marks are on, or the axis has no major tick yet, the axis
    keeps matplotlib's; a :class:`_TickFreeAxis` keeps its own (it draws them as one line of each kind itself,
    and its spine measures their marks)."""
    for ax in axes:
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if isinstance(axis, _TickFreeAxis):     # (it draws its gridlines and marks as one line each itself)
                continue
            tick = axis.get_major_ticks(1)[0]
            if tick.tick2line.get_visible():
                continue
            art = _MajorTickLines(ax, which)
            art.set_gid(f"major-tick-lines-{which}")
            ax.add_artist(art)
            art.set_clip_on(False)     # (its lines clip themselves; clipped to the axes it would not be measured)
            axis.set_tick_params(which="major", gridOn=False, tick1On=False)


def _in_view_major_ticks(*axes) -> None:
    """The axes' x and y axes, linear and log, make only the major ticks they draw (:func:`_ticks_in_view`,
    :class:`_InViewLocator`; axes sharing an axis share its wrapped locator)."""
    for ax in axes:
        _ticks_in_view(ax, log=True)


#: Pickled new figures with their grid of axes, made once per process (:func:`_new_subplots`):
#: {(figsize, dpi, layout, nrows, ncols, sharex): (rcParams then, pickle)}.
_NEW_FIGURES: dict = {}
_NEW_FIGURES_MAX = 32
#: False: :func:`_new_subplots` makes each figure and its axes anew (the reference path).
_COPIED_FIGURES = True


def _new_subplots(figsize, dpi: float, layout, nrows: int, ncols: int, *, sharex=False):
    """(figure, axes [nrows x ncols]) as ``Figure(figsize=figsize, dpi=dpi, layout=layout)`` with an Agg canvas and
    ``fig.subplots(nrows, ncols, squeeze=False, sharex=sharex)`` make them, as a copy (``pickle``, matplotlib's own
    figure pickling) of the first such figure made in the process under the same rcParams: the same objects and
    state (the same bytes when saved: tests/test_figure_bytes_freq.py, tests/test_loes_figures.py), without the
    ~5 ms per axes that ``Axes.__init__`` (its clear, making 4 Tick objects) takes (a 2 x 3 grid: 32 ms made,
    14 ms unpickled). Made anew, and not kept, where the figure does not pickle, or with :data:`_COPIED_FIGURES`
    False. As any unpickled matplotlib figure, its axes do not mark the figure stale when they change (no
    interactive redraw; saving draws anyway). The loop, LOES and bandwidth figures are made here."""
    import gc  # noqa: PLC0415
    import pickle  # noqa: PLC0415

    def make():
        fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
        FigureCanvasAgg(fig)
        return fig, np.atleast_2d(fig.subplots(nrows, ncols, squeeze=False, sharex=sharex))

    if not _COPIED_FIGURES:
        return make()
    key = (tuple(float(v) for v in figsize), dpi, layout, nrows, ncols, sharex)
    rc = dict(matplotlib.rcParams)
    kept = _NEW_FIGURES.get(key)
    if kept is None or kept[0] != rc:
        fig, axs = make()
        try:
            blob = pickle.dumps(fig)
        except Exception:  # noqa: BLE001  (a figure that does not pickle: made anew each time)
            return fig, axs
        if len(_NEW_FIGURES) >= _NEW_FIGURES_MAX:
            _NEW_FIGURES.clear()
        _NEW_FIGURES[key] = (rc, blob)
        return fig, axs
    # (the collector off while it unpickles: every object made is kept, none is garbage, and in a process
    # holding many objects, as a report's, the collections the allocations set off took 3/4 of the time)
    on = gc.isenabled()
    gc.disable()
    try:
        fig = pickle.loads(kept[1])
    finally:
        if on:
            gc.enable()
    FigureCanvasAgg(fig)
    return fig, np.asarray(fig.axes, dtype=object).reshape(nrows, ncols)


def loop_plots(obj, controller=None, *, title: str | None = None, n: int = 1500):
    """Bode (magnitude, phase) and Nichols chart of each loop broken at an actuator input, the other
    loops closed, with its margins marked.

    The frequency responses are python-control's (``control.frequency_response`` of the SISO loop
    ``L_j(s)`` as a ``StateSpace``); the margins are :func:`fbwhq.loops.margins.loop_margins`' (the
    numbers the design reports): gain margins at the phase crossovers (▼ increase, ▲ reduction),
    the phase margin at the gain crossover (●), the critical point (-180°, 0 dB) on the Nichols chart.
    The loop is closed by ``u = -y`` (negative feedback), so its phase crossover is at -180°.

    Parameters
    ----------
    obj : DesignResult (or its JSON), plant (with ``controller``) or LoopAtInputs
        See :func:`broken_loop_of`.
    n : int
        Frequency points per loop.

    Returns
    -------
    Figure
        One row per loop: magnitude [dB], phase [deg], Nichols. Curves ``gid="loop-curve"``, margin
        markers ``gid="gain-margin"`` / ``"phase-margin"``.
    """
    import control

    from .loops.margins import frequency_range, loop_margins

    loop = broken_loop_of(obj, controller)
    names = list(loop.inputs)
    k = len(names)
    # laid out once, by _constrained_grid
    fig, axs = _new_subplots((12.5, 3.1 * k + 0.6), 100, "constrained", k, 3)
    w_lo, w_hi = frequency_range(loop.A, loop.closed_loop())
    w = np.logspace(math.log10(w_lo), math.log10(w_hi), n)
    for j, name in enumerate(names):
        A, b, c, d = loop.siso(j)
        sys_j = control.ss(A, b, c, d)
        resp = control.frequency_response(sys_j, w)
        H = np.asarray(resp.complex).reshape(-1)
        mag_db = 20 * np.log10(np.maximum(np.abs(H), 1e-300))
        ph = np.degrees(np.unwrap(np.angle(H)))
        mg = loop_margins(loop, j, w_range=(w_lo, w_hi))
        # whole turns: the phase at the gain crossover (else at the lowest frequency) in (-360, 0]
        ref_w = mg.phase_crossover_frequency if mg.phase_crossover_frequency else w[0]
        ref = float(np.interp(math.log10(ref_w), np.log10(w), ph))
        ph = ph - 360.0 * math.ceil(ref / 360.0)
        am, ap, an = axs[j]
        am.semilogx(w, mag_db, color="#1f77b4", lw=1.4, gid="loop-curve")
        ap.semilogx(w, ph, color="#1f77b4", lw=1.4, gid="loop-curve")
        an.plot(ph, mag_db, color="#1f77b4", lw=1.4, gid="loop-curve")
        am.axhline(0, color="#555555", lw=0.7)
        lo_ph, hi_ph = float(np.min(ph)), float(np.max(ph))
        crit = [-180.0 + 360.0 * t for t in range(-6, 6) if lo_ph - 90 <= -180.0 + 360.0 * t <= hi_ph + 90]
        for cp in crit:
            ap.axhline(cp, color="#e41a1c", lw=0.8, ls=":")
        an.plot(crit, [0.0] * len(crit), "+", color="#e41a1c", ms=11, mew=1.8, label="critical point (-180°, 0 dB)")
        ap.set_ylim(min(lo_ph, min(crit, default=lo_ph)) - 20, max(hi_ph, max(crit, default=hi_ph)) + 20)
        lines = []
        for kind, factor, wx in (("up", mg.gain_up, mg.gain_up_frequency), ("down", mg.gain_down, mg.gain_down_frequency)):
            if wx is None or not (factor > 0 and math.isfinite(factor)):
                continue
            gm_db = 20 * math.log10(factor)
            wd = max(wx, w[0])  # a crossover at w = 0 (steady state) is drawn at the lowest frequency
            Lx = complex(np.asarray(control.frequency_response(sys_j, [wd]).complex).reshape(-1)[0])
            m_here = 20 * math.log10(max(abs(Lx), 1e-300))
            mk = "v" if kind == "up" else "^"
            am.plot([wd], [m_here], mk, color="#d62728", ms=8, gid="gain-margin", zorder=4)
            am.annotate("", (wd, 0), xytext=(wd, m_here), arrowprops=dict(arrowstyle="<->", color="#d62728", lw=1.0))
            at = "ω → 0 (steady state)" if wx == 0 else f"{wx:.3g} rad/s"
            lines.append(f"GM {'+' if gm_db >= 0 else ''}{gm_db:.1f} dB at {at}" + (" ▼" if kind == "up" else " ▲"))
        if mg.phase_crossover_frequency is not None and math.isfinite(mg.phase_margin_deg):
            wx = mg.phase_crossover_frequency
            ph_here = float(np.interp(math.log10(wx), np.log10(w), ph))
            ap.plot([wx], [ph_here], "o", color="#2ca02c", ms=7, gid="phase-margin", zorder=4)
            ap.annotate("", (wx, ph_here - mg.phase_margin_deg), xytext=(wx, ph_here),
                        arrowprops=dict(arrowstyle="<->", color="#2ca02c", lw=1.0))
            an.plot([ph_here], [0.0], "o", color="#2ca02c", ms=7, gid="phase-margin", zorder=4)
            lines.append(f"PM {mg.phase_margin_deg:.1f}° at {wx:.3g} rad/s")
        else:
            lines.append("no gain crossover: PM infinite")
        if not lines[:-1] and mg.gain_up_frequency is None and mg.gain_down_frequency is None:
            lines.insert(0, "no phase crossover: GM infinite")
        lines.append(f"disk margin α = {mg.disk_margin:.3g}")
        if not mg.closed_loop_stable:
            lines.append("closed loop UNSTABLE: not stability margins")
        am.set_title(f"loop broken at {name}: |L| [dB]", fontsize=9)
        ap.set_title(f"{name}: phase of L [deg]", fontsize=9)
        an.set_title(f"{name}: Nichols", fontsize=9)
        am.set_ylabel("|L| [dB]")
        ap.set_ylabel("∠L [deg]")
        an.set_xlabel("∠L [deg]")
        an.set_ylabel("|L| [dB]")
        for a_ in (am, ap):
            a_.set_xlabel("ω [rad/s]")
            a_.grid(True, which="both", lw=0.3, alpha=0.5)
        _plain_log_labels(am, ap)
        _light_log_minor_ticks(am, ap)
        an.grid(True, lw=0.3, alpha=0.5)
        _tick_free(am, ap, an)
        _light_major_tick_lines(am, ap, an)
        _in_view_major_ticks(am, ap, an)
        t = am.text(0.02, 0.03, "\n".join(lines), transform=am.transAxes, fontsize=7, va="bottom",
                    bbox=dict(fc="white", ec="#cccccc", alpha=0.85), zorder=6)
        t.set_in_layout(False)
    sup = fig.suptitle(title or "Loops broken at the actuator inputs (others closed): Bode and Nichols with margins",
                       fontsize=10.5)
    n_texts = len(fig.texts)
    _caption(fig, "L closed by u = -y: the critical phase is -180° (red dotted; + on the Nichols chart). "
                  "▼ GM: the factor by which the loop gain may rise before instability; ▲ GM: may fall (a negative "
                  "dB value: the loop needs at least that much of its gain). ● PM at the gain crossover, arrow to "
                  "-180°. Curves: python-control frequency_response; margins: fbwhq.loops.margins.", width=150)
    _constrained_grid(fig, axs, title=sup, caption=fig.texts[-1] if len(fig.texts) > n_texts else None,
                      guess=(65.3, 4.2, 45.8, 19.0))     # (px: the margins these loop figures have)
    return fig


# --------------------------------------------------------------------------- equivalent systems (issue 12)

#: LOES parameters shown in a fit plot's box, in this order, with their labels.
_LOES_PARAM_LABELS = (("omega_sp", "ωsp [rad/s]"), ("zeta_sp", "ζsp [-]"), ("inv_T_theta2", "1/Tθ2 [1/s]"),
                      ("omega_p", "ωp [rad/s]"), ("zeta_p", "ζp [-]"), ("tau_R", "τR [s]"),
                      ("inv_T_S", "1/Ts [1/s]"), ("omega_d", "ωd [rad/s]"), ("zeta_d", "ζd [-]"),
                      ("tau", "τe [s]"), ("K", "K"))


def _fit_doc(fit) -> dict:
    """A LOES fit as the dict the design JSON carries (``equivalent.fits[axis]``, with ``bode``)."""
    if isinstance(fit, Mapping):
        return dict(fit)
    d = fit.to_dict()
    w, gh, ph, gl, pl = fit.bode()
    d["bode"] = {"omega": w, "gain_hos_dB": gh, "phase_hos_deg": ph, "gain_loes_dB": gl, "phase_loes_deg": pl}
    return d


def loes_fit_plot(fits: Mapping, *, title: str | None = None, muad: bool = True,
                  tau_limits: Mapping | None = None):
    """Bode magnitude and phase of each high-order response (solid) and its LOES fit (dashed), one
    column per axis, with the MUAD envelopes drawn around the LOES (shaded; the added dynamics
    HOS/LOES must stay inside: :func:`fbwhq.loes.muad_bounds`, secondary sources, see
    :data:`fbwhq.loes.MUAD`), the fitted parameters and the mismatch against its guidance.

    Parameters
    ----------
    fits : mapping
        axis -> :class:`fbwhq.loes.LoesFit` or its dict with ``bode`` (the design JSON's
        ``equivalent.fits``); entries that are not fits (reason strings) are skipped.
    title : str, optional
        Figure title.
    muad : bool
        Draw the MUAD envelopes and say in the box whether the fit stays inside them.
    tau_limits : mapping, optional
        axis -> (Level 1 limit on tau_e [s], source text): the box then compares tau_e with it
        (the source is named in the report text beside the figure).

    Returns
    -------
    Figure
        HOS lines ``gid="hos"``, LOES lines ``gid="loes"``, envelopes ``gid="muad"``.
    """
    from . import loes  # noqa: PLC0415

    docs = {k: _fit_doc(f) for k, f in fits.items() if not isinstance(f, str) and f is not None}
    docs = {k: d for k, d in docs.items() if d.get("bode")}
    if not docs:
        raise ValueError(f"no LOES fit with a frequency response among {list(fits)}")
    n = len(docs)
    fig, axs = _new_subplots((4.6 * n, 6.4), 100, "constrained", 2, n, sharex="col")   # laid out once, by _constrained_grid
    for j, (axis, d) in enumerate(docs.items()):
        b = d["bode"]
        w = np.asarray(b["omega"], float)
        gh, ph = np.asarray(b["gain_hos_dB"], float), np.asarray(b["phase_hos_deg"], float)
        gl, pl = np.asarray(b["gain_loes_dB"], float), np.asarray(b["phase_loes_deg"], float)
        ag, ap = axs[0, j], axs[1, j]
        ag.set_xscale("log")    # (once: the column's two axes share x; semilogx would set it again per curve)
        chk = None
        if muad:
            env = loes.muad_bounds(w)
            chk = loes.muad_check(w, gh, ph, gl, pl)
            ag.fill_between(w, gl + env["gain_lower_dB"], gl + env["gain_upper_dB"], color="#9ecae1", alpha=0.45,
                            lw=0, gid="muad", label="LOES × MUAD envelope")
            ap.fill_between(w, pl + env["phase_lower_deg"], pl + env["phase_upper_deg"], color="#9ecae1",
                            alpha=0.45, lw=0, gid="muad")
        ag.plot(w, gh, "k-", lw=1.4, gid="hos", label="high order (HOS)")
        ag.plot(w, gl, "r--", lw=1.3, gid="loes", label=f"LOES ({d.get('form', '')})")
        ap.plot(w, ph, "k-", lw=1.4, gid="hos")
        ap.plot(w, pl, "r--", lw=1.3, gid="loes")
        for a_, y in ((ag, np.concatenate([gh, gl])), (ap, np.concatenate([ph, pl]))):
            lo, hi = float(np.min(y)), float(np.max(y))
            pad = max(0.15 * (hi - lo), 3.0 if a_ is ag else 15.0)
            a_.set_ylim(lo - pad, hi + pad)
            a_.set_xlim(w[0], w[-1])
            a_.grid(True, which="both", lw=0.3, alpha=0.5)
        _plain_log_labels(ag, ap)
        _light_log_minor_ticks(ag, ap)
        _light_major_tick_lines(ag, ap)     # (before _tick_free: the layout measures their marks' reach)
        _tick_free(ag, ap)
        _in_view_major_ticks(ag, ap)
        ch = d.get("channel") or {}
        chan = f"{ch.get('output', '')}/{ch.get('input', '')}" if isinstance(ch, Mapping) and ch.get("output") else ""
        ag.set_title(f"{axis}{': ' + chan if chan else ''}", fontsize=9.5)
        ag.set_ylabel("gain [dB]")
        ap.set_ylabel("phase [deg]")
        ap.set_xlabel("ω [rad/s]")
        p = d.get("params") or {}
        lines = [f"{lab} = {_fmt(p[k])}" for k, lab in _LOES_PARAM_LABELS
                 if k in p and p[k] is not None and math.isfinite(float(p[k]))]
        lim = (tau_limits or {}).get(axis)
        if lim and p.get("tau") is not None and lim[0] is not None:   # tau_e against its Level 1 limit
            lines = [ln for ln in lines if not ln.startswith("τe [s]")]
            lines.append(f"τe = {_fmt(p['tau'])} s {'≤' if p['tau'] <= lim[0] else '>'} {_fmt(lim[0])} s (L1 limit)")
        g = d.get("mismatch_guidance", loes.MISMATCH_GUIDANCE["value"])
        mm = d.get("mismatch")
        lines.append(f"mismatch {_fmt(mm) if mm is not None else '-'} {'≤' if mm is not None and mm <= g else '>'} {_fmt(g)} (guidance, unverified)")
        if chk is not None:
            lines.append("inside MUAD envelopes" if chk["inside"] else
                         f"outside MUAD at {chk['n_outside']}/{chk['n_points']} pts (worst "
                         f"{_fmt(chk['gain_excess_dB'])} dB, {_fmt(chk['phase_excess_deg'])}°)")
        x0, x1 = math.log10(w[0]), math.log10(w[-1])
        y0, y1 = ap.get_ylim()
        fx = (np.log10(w) - x0) / (x1 - x0)
        fy = np.concatenate([(ph - y0) / (y1 - y0), (pl - y0) / (y1 - y0)])
        fx2 = np.concatenate([fx, fx])
        corners = {(0.02, 0.03, "left", "bottom"): (fx2 < 0.5) & (fy < 0.5),
                   (0.98, 0.97, "right", "top"): (fx2 > 0.5) & (fy > 0.5),
                   (0.98, 0.03, "right", "bottom"): (fx2 > 0.5) & (fy < 0.5),
                   (0.02, 0.97, "left", "top"): (fx2 < 0.5) & (fy > 0.5)}
        cx, cy, ha, va = min(corners, key=lambda k: int(np.count_nonzero(corners[k])))   # the emptiest corner
        t = ap.text(cx, cy, "\n".join(lines), transform=ap.transAxes, fontsize=6.8, va=va, ha=ha,
                    bbox=dict(facecolor="white", edgecolor="#cccccc", alpha=0.85), zorder=6)   # (no "C0" looked up)
        t.set_in_layout(False)
        ag.legend(fontsize=6.8, loc="best")
    sup = fig.suptitle(title or "Equivalent low-order systems: high-order response and LOES fit", fontsize=10.5)
    n_texts = len(fig.texts)
    _caption(fig, "Fit over the LOES frequency range, cost (20/n)Σ[ΔG² + 0.01745 ΔΦ²] (dB, deg). Shaded: the LOES "
                  "response times the maximum-unnoticeable-added-dynamics envelopes (Wood & Hodgkinson 1980, "
                  "coefficients via C. Regan LoesBound.m and a second public MATLAB source; MIL-STD-1797A itself "
                  "not read): the HOS should stay inside. The mismatch guidance 10 is not a published bound.",
             width=60 * n + 40)
    _constrained_grid(fig, axs, title=sup, caption=fig.texts[-1] if len(fig.texts) > n_texts else None,
                      guess=[(63.9, 4.2, 5.6, 19.0), (69.4, 12.5, 45.8, 0.0)])   # (px: gain row, phase row)
    return fig


#: The margins [px] (left, right, bottom, top) a bandwidth chart's axes are first placed by
#: (:func:`_constrained_grid`): those all 18 bundled cases' charts end with (matplotlib 3.11, DejaVu Sans), so
#: that its layout measures once and is done (at main's guess it measured twice, to the same place and bytes);
#: a chart that ends elsewhere is measured again from there.
_BANDWIDTH_GUESS = (69.61436631944446, 0.0, 43.50325520833333, 37.089925130208314)


def bandwidth_plot(bandwidth: Mapping, spec="mil-std-1797a", category: str = "A", ax=None, *,
                   aircraft_class: str = "IV", title: str | None = None):
    """The pitch-attitude bandwidth point (ω_BW,θ, τ_p) on its criterion chart, with the Level
    boundaries of ``spec``'s ``[[boundary]]`` curves (mode ``pitch_bandwidth``) for ``category``.

    Where the spec has no boundary for the category, the Category A curves are drawn grey and
    dashed for reference only and the title says so; the point is then not graded.

    Parameters
    ----------
    bandwidth : mapping
        :class:`fbwhq.loes.BandwidthResult` dict (``omega_bw``, ``tau_p``, ``limited_by``).
    spec : Spec or str
        Specification carrying the curves (default ``mil-std-1797a``).
    category, aircraft_class : str
        Flight-phase category and class the curves are selected for.

    Returns
    -------
    Figure
        Boundary lines ``gid="boundary"``, the point ``gid="case"``.
    """
    from . import equivalent  # noqa: PLC0415  (registers the quantities the spec names)

    spec = _spec(spec)
    bw = dict(bandwidth.to_dict() if hasattr(bandwidth, "to_dict") else bandwidth)
    own = ax is None
    if own:     # laid out once, by _constrained_grid (a given axes stays with its figure's layout)
        ax = _new_subplots((6.0, 4.4), 100, "constrained", 1, 1)[1][0, 0]
    fig = ax.figure
    allb = [b for b in getattr(spec, "boundaries", ()) if b.mode == "pitch_bandwidth"]
    mine = sorted((b for b in allb if b.applies_to(aircraft_class, category)), key=lambda b: b.level)
    ref = not mine
    shown = mine or sorted((b for b in allb if "A" in b.categories), key=lambda b: b.level)
    xmax, ymax = 12.0, 0.2
    for b in shown:
        xs, ys = [p[0] for p in b.points], [p[1] for p in b.points]
        xmax, ymax = max(xmax, max(xs) * 1.1), max(ymax, max(ys) * 1.3)
        colour = "#999999" if ref else LEVEL_COLOURS.get(b.level, "#333333")
        ax.plot(xs, ys, ls="--" if ref else "-", color=colour, lw=1.6, gid="boundary",
                label=f"Level {b.level} boundary" + (" (Category A, reference only)" if ref else ""))
        k = int(np.argmax(ys))
        ax.annotate(f"L{b.level}", (xs[k], ys[k]), textcoords="offset points", xytext=(4, 3), fontsize=7.5,
                    color=colour)
    wbw, tp = bw.get("omega_bw"), bw.get("tau_p")
    level, why = None, ""
    if wbw is not None and tp is not None:
        if not ref:
            g = equivalent.grade_boundaries(spec, {"omega_bw_theta": wbw, "tau_p": tp}, aircraft_class, category)
            level = (g.get("pitch_bandwidth") or {}).get("level")
            why = (g.get("pitch_bandwidth") or {}).get("reason") or ""
        xmax, ymax = max(xmax, wbw * 1.15), max(ymax, tp * 1.25)
        ax.plot([wbw], [tp], "o", ms=8, mfc=LEVEL_COLOURS.get(level, "white") if level else "white", mec="k",
                gid="case", label="design" + (f": Level {level}" if level else " (not graded)"))
        ax.annotate(f"ω_BW {wbw:.3g} rad/s ({bw.get('limited_by')}-limited)\nτp {tp:.3g} s", (wbw, tp),
                    textcoords="offset points", xytext=(8, 6), fontsize=7.5)
    else:
        why = "; ".join(bw.get("reasons") or []) or "no bandwidth or phase delay"
        ax.text(0.5, 0.5, f"not computed: {why}", transform=ax.transAxes, ha="center", fontsize=8, wrap=True)
    ax.set_xlim(0.0, xmax)
    ax.set_ylim(0.0, ymax)
    ax.set_xlabel("pitch-attitude bandwidth ω_BW,θ [rad/s]")
    ax.set_ylabel("phase delay τp [s]")
    ax.grid(True, lw=0.3, alpha=0.5)
    _tick_free(ax)
    ax.legend(fontsize=7, loc="upper right")
    src = (shown[0].source if shown else "no [[boundary]] curves for pitch_bandwidth")
    head = title or (f"Pitch-attitude bandwidth, Category {category}"
                     + (f":\nno Category {category} boundary in {spec.id} (point not graded)" if ref else
                        f" ({spec.id})"))
    ax.set_title(head, fontsize=9)
    note = (" " + why) if why else ""
    n_texts = len(fig.texts)
    _caption(fig, "Level regions lie right of (higher ω_BW) and below (lower τp) each curve. Curves: " + src
             + ("; " + shown[0].note if shown and shown[0].note else "") + "." + note, width=95)
    if own:
        _constrained_grid(fig, [[ax]], caption=fig.texts[-1] if len(fig.texts) > n_texts else None,
                          guess=_BANDWIDTH_GUESS)
    return fig
