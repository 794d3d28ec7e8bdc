"""fbwhq.plots.save_figure, the save path of every report figure (issue 16, session 5).

What the fast path guarantees, each checked against its reference (``plots._save_figure_reference``,
the path as it was: each format laid out by its own renderer) for every kind of figure the report
draws (bundled cases; the LOES fit from the synthetic pitch system of tests/test_loes_muad_report.py):

- the layout engine runs once, for the PNG, measuring each text as the larger of the PNG's and the
  SVG's extent; the SVG keeps that layout: every laid-out SVG text sits where the PNG drew it (the
  reference moves them), with the reference's tick labels, axis limits and text strings;
- under the SVG renderer's own text metrics, the kept layout overlaps no text, legend or axes that
  the reference did not overlap, and puts no text outside the figure that the reference kept inside;
- the memos of one save (tick updates, text layouts) change no byte, serve only the
  figure being saved, and are gone after the save (hypothesis: random data, log/linear, shared axes);
  the same memos in the layouts the plot functions run before saving (``plots._execute_layout``,
  ``plots.tight_layout``, session 6) change no byte either (the makers are built with the memos
  switched off too);
- the same figure twice gives the same bytes, and both files are complete (PNG chunks, SVG XML);
- (session 8) a plain text's Agg pixels composed once per font, string, angle and sub-pixel places and drawn
  with one image per layer of glyph covers (``plots._blit_text``): matplotlib's bytes (random texts, overlapping
  glyphs, every figure kind; a wrong key fails); the SVG writer's fast start/element and the colour memo: the
  SVG bytes of matplotlib's writer and ``to_hex`` (random element sequences, every figure kind; a wrong writer
  fails its check and is not used);
- (session 7) both files come from one drawing (``plots._PngAndSvg``), checked against the two-draw path of
  session 6 (``plots._save_figure_two_draws``): the PNG byte for byte; the SVG with the same elements and
  texts, every curve within 0.01 pt of the two-draw SVG's, every text (legends included) at the PNG's anchor
  with the PNG's width (``textLength``); a rasterised artist as the same image; a figure one drawing cannot
  serve (an Agg filter, a tight bounding box) saved by two drawings, with their bytes.
"""

import contextlib
import io
import struct
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("matplotlib")

from fbwhq import loes, plots  # noqa: E402
from fbwhq.criteria import load_spec  # noqa: E402
from fbwhq.grading import grade  # noqa: E402
from fbwhq.manoeuvre import manoeuvre_points  # noqa: E402
from fbwhq.model import load_model  # noqa: E402

CASES = ("1a", "1b", "2a", "1e", "1f", "b747-etkin-40kft")
KINDS = ("splane", "design-splane", "ladder", "ladder-cap", "dutch-roll", "cap", "cg", "step", "steps",
         "loops", "loes", "bandwidth")


@pytest.fixture(scope="module")
def makers():
    spec = load_spec("mil-f-8785c")
    assessments = {c: grade(load_model(c)) for c in CASES}
    graded = list(assessments.values())
    a, b = load_model("1a"), load_model("1b")
    pts = manoeuvre_points(a, b, "exact")
    t = np.linspace(0, 10, 101)
    K = np.zeros((len(a.inputs), len(a.states)))
    K[a.inputs.index("elevon_sym"), a.states.index("q")] = -0.5
    from fbwhq.loops.broken import LoopAtInputs

    loop = LoopAtInputs.from_state_feedback(a.A, a.B, a.states, a.inputs, K)
    closed = np.linalg.eigvals(a.A + a.B @ K)
    w = loes.default_frequencies()     # the synthetic pitch system of tests/test_loes_muad_report.py
    p = {"K": 2.0, "a1_sp": 2 * 0.6 * 3.0, "a0_sp": 9.0, "inv_T_theta2": 1.2, "tau": 0.08}
    h = loes.loes_response("pitch", p, w) * (1 + 0j) / (1 + 1j * w / 30.0)
    fits = {"pitch": loes.fit_loes((w, h), "pitch"), "roll": "not fitted: no roll input"}
    spec_bw = load_spec("mil-std-1797a")
    bw = {"omega_bw": 8.0, "tau_p": 0.01, "limited_by": "phase", "reasons": []}

    def steps():   # as fbwhq.report.build draws the design's step responses (tight_layout, no engine)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.0, 5.2))
        for ax, k in zip(np.atleast_1d(fig.subplots(2, 1)), (1, 3)):
            plots.step_plot({"open loop": (t, 1 - np.exp(-t)), "closed loop": (t, 1 - np.exp(-k * t))}, ax=ax,
                            ylabel="q per rad", title=f"channel {k}")
        plots.tight_layout(fig)
        return fig

    return {
        "splane": lambda: plots.splane_plot(assessments["1a"].analysis, regions=plots.splane_regions(
            assessments["1a"].grades["dutch_roll"].bounds, "Dutch roll")),
        "design-splane": lambda: plots.splane_plot(assessments["1a"].analysis, closed),
        "ladder": lambda: plots.level_ladder_plot(graded, "short_period"),
        "ladder-cap": lambda: plots.level_ladder_plot(graded, "cap"),     # log axis: mathtext tick labels
        "dutch-roll": lambda: plots.dutch_roll_plane_plot(graded, spec, "B", aircraft_class="III"),
        "cap": lambda: plots.cap_plot(graded, spec, "B", aircraft_class="III"),
        "cg": lambda: plots.root_locus_cg_plot(a, b, pts, (0.1, 0.5), n=41),
        "step": lambda: plots.step_plot({"open loop": (t, 1 - np.exp(-t)), "closed loop": (t, 1 - np.exp(-2 * t))}),
        "steps": steps,
        "loops": lambda: plots.loop_plots(loop, n=200),
        "loes": lambda: plots.loes_fit_plot(fits, title="t", tau_limits={"pitch": (0.1, "mil-f-8785c-time-delay")}),
        "bandwidth": lambda: plots.bandwidth_plot(bw, spec_bw, "A", aircraft_class="IV"),
    }


def _save(fn, fig, path):
    fn(fig, path)
    return path.read_bytes(), path.with_suffix(".svg").read_bytes()


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    im = Image.open(io.BytesIO(png))
    im.load()
    return np.asarray(im)


def _chunks(png: bytes):
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    i, out = 8, []
    while i < len(png):
        n, kind = struct.unpack(">I4s", png[i:i + 8])
        data = png[i + 8:i + 8 + n]
        (crc,) = struct.unpack(">I", png[i + 8 + n:i + 12 + n])
        assert crc == zlib.crc32(kind + data), kind
        out.append((kind, data))
        i += 12 + n
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_same_figure_twice_gives_the_same_bytes(tmp_path, makers, kind):
    one = _save(plots.save_figure, makers[kind](), tmp_path / "a.png")
    two = _save(plots.save_figure, makers[kind](), tmp_path / "b.png")
    assert one == two
    again = _save(plots.save_figure, makers[kind](), tmp_path / "c.png")   # a third figure, memos warm
    assert again == one


@pytest.mark.parametrize("kind", KINDS)
def test_files_are_complete_png_and_svg(tmp_path, makers, kind):
    fig = makers[kind]()
    png, svg = _save(plots.save_figure, fig, tmp_path / "a.png")
    chunks = _chunks(png)
    assert chunks[0][0] == b"IHDR" and chunks[-1] == (b"IEND", b"")
    w, h = struct.unpack(">II", chunks[0][1][:8])
    assert (w, h) == tuple(int(round(v * 100)) for v in fig.get_size_inches())
    assert not any(k in (b"tEXt", b"iTXt", b"zTXt") and b"Software" in d for k, d in chunks)
    assert _pixels(png).shape[:2] == (h, w)
    root = ET.fromstring(svg)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert float(root.get("width").removesuffix("pt")) == pytest.approx(fig.get_size_inches()[0] * 72)
    assert b"<dc:date>" not in svg and b"Matplotlib v" not in svg


def _svg_texts(svg: bytes, horizontal_only: bool = True):
    """(string, x [pt]) of the SVG's <text> elements; ``horizontal_only``: those written with their
    anchor as x=... and no rotation (a rotated text's x also carries its vertical alignment, from the
    renderer's metrics). Otherwise the strings of all."""
    import re

    root = ET.fromstring(svg)
    out = []
    for el in root.iter("{http://www.w3.org/2000/svg}text"):
        s = "".join(el.itertext())
        rot = re.match(r"rotate\((-?[0-9.e+-]+)", el.get("transform") or "")
        if not horizontal_only:
            out.append(s)
        elif el.get("x") is not None and s.strip() and rot and float(rot.group(1)) == 0:
            out.append((s, float(el.get("x"))))
    return out


def _packed_texts(fig):
    """Texts that legends and offset boxes place at drawing time with the renderer's own metrics (not
    the layout engine's doing: each format packs them itself, in the reference too)."""
    from matplotlib.legend import Legend
    from matplotlib.offsetbox import OffsetBox
    from matplotlib.text import Text

    out = set()
    for box in fig.findobj(lambda a: isinstance(a, (Legend, OffsetBox))):
        out.update(id(t) for t in box.findobj(Text))
    return out


def _save_watching_png_text(fn, fig, path, monkeypatch):
    """Save with ``fn``; also returns {string: [anchor x [pt]]} of every laid-out text the PNG's
    renderer drew, where it drew it (the anchor as the SVG writes it: the transformed position)."""
    from matplotlib.backends.backend_agg import RendererAgg

    anchors: dict = {}
    real = RendererAgg.draw_text
    packed = _packed_texts(fig)

    def spy(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if mtext is not None and id(mtext) not in packed:
            ax = mtext.get_transform().transform(mtext.get_unitless_position())[0]
            anchors.setdefault(s, []).append(ax * 72.0 / self.dpi)
        return real(self, gc, x, y, s, prop, angle, ismath, mtext)

    monkeypatch.setattr(RendererAgg, "draw_text", spy)
    out = _save(fn, fig, path)
    monkeypatch.setattr(RendererAgg, "draw_text", real)
    return out, anchors


def _anchor_deviation(anchors, svg: bytes) -> float:
    """Largest distance [pt] from an SVG text's anchor x to the PNG anchor of the same string."""
    worst, n = 0.0, 0
    for s, x in _svg_texts(svg):
        if s in anchors:
            worst, n = max(worst, min(abs(x - a) for a in anchors[s])), n + 1
    assert n > 0
    return worst


@pytest.mark.parametrize("kind", KINDS)
def test_svg_text_sits_where_the_png_layout_put_it(tmp_path, makers, kind, monkeypatch):
    fig = makers[kind]()
    engine = fig.get_layout_engine()
    (png, svg), anchors = _save_watching_png_text(plots.save_figure, fig, tmp_path / "a.png", monkeypatch)
    assert fig.get_layout_engine() is engine and "draw" not in vars(fig)    # the figure left as it was
    assert "_get_renderer" not in vars(fig)
    assert _anchor_deviation(anchors, svg) < 2e-3        # [pt]: the SVG prints 6 decimals


def _constrained_figure(log: bool):
    """A figure that reaches the save with its constrained layout engine (figure functions may lay
    theirs out and freeze it when they build it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 2)
    w = np.geomspace(0.1, 100.0, 50)
    for ax in axs:
        ax.plot(w, 20 * np.log10(1 / np.abs(1 + 1j * w)), label="no fill: worse than Level 3")
        ax.set_xscale("log" if log else "linear")
        ax.set_xlabel("ω [rad/s]")
        ax.set_ylabel("gain [dB]")
        ax.set_title("short period, Level 1")
    fig.legend(fontsize=7.5, loc="outside right upper")
    fig.suptitle("Case 1a design")
    return fig


@pytest.mark.parametrize("log", (False, True))
def test_the_reference_path_moves_svg_text_so_the_anchor_check_can_fail(tmp_path, log, monkeypatch):
    (_, svg), anchors = _save_watching_png_text(plots._save_figure_reference, _constrained_figure(log),
                                                tmp_path / "a.png", monkeypatch)   # the SVG laid out again
    assert _anchor_deviation(anchors, svg) > 0.05         # [pt]
    (_, svg), anchors = _save_watching_png_text(plots.save_figure, _constrained_figure(log), tmp_path / "b.png",
                                                monkeypatch)                       # laid out once
    assert _anchor_deviation(anchors, svg) < 2e-3


def _ticks_and_limits(fig):
    return [(getattr(ax, f"get_{a}lim")(), [t.get_text() for t in getattr(ax, f"get_{a}ticklabels")()])
            for ax in fig.axes for a in "xy"]


@pytest.mark.parametrize("kind", KINDS)
def test_kept_layout_shows_the_references_ticks_limits_and_texts(tmp_path, makers, kind):
    fig, ref = makers[kind](), makers[kind]()
    png, svg = _save(plots.save_figure, fig, tmp_path / "a.png")
    ref_png, ref_svg = _save(plots._save_figure_reference, ref, tmp_path / "r.png")
    assert _ticks_and_limits(fig) == _ticks_and_limits(ref)
    assert sorted(_svg_texts(svg, False)) == sorted(_svg_texts(ref_svg, False))
    assert _pixels(png).shape == _pixels(ref_png).shape
    assert len(png) < 1.25 * len(ref_png)     # zlib level 2 against PIL's default 6 (report figures: +0.2 % in all)


def test_layout_renderer_measures_the_larger_of_both_formats():
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.backends.backend_svg import RendererSVG
    from matplotlib.figure import Figure
    from matplotlib.font_manager import FontProperties

    fig = Figure(figsize=(4, 3))
    both = plots._layout_renderer(fig, 100)
    agg, svg = RendererAgg(400, 300, 100), RendererSVG(288, 216, io.StringIO())
    for s, ismath in (("no fill: worse than Level 3", False), ("10", False), (r"$10^{-1}$", True), ("ζsp", False)):
        prop = FontProperties(size=7.5)
        b = both.get_text_width_height_descent(s, prop, ismath)
        a = agg.get_text_width_height_descent(s, prop, ismath)
        v = [x * 100 / 72 for x in svg.get_text_width_height_descent(s, prop, ismath)]
        assert list(b) == pytest.approx([max(p, q) for p, q in zip(a, v)], rel=1e-12)
    prop = FontProperties(size=7.5)
    assert both.get_text_width_height_descent("Level 1", prop, False)[0] > \
        agg.get_text_width_height_descent("Level 1", prop, False)[0]          # the SVG's is wider


def _svg_boxes(fig, drawn, one_draw=None):
    """[(label, extents [pt])] of the drawn texts, the axes and the legends as the SVG shows them: under
    the SVG renderer's own metrics for an SVG drawn by its own drawing (the reference, the two-draw path);
    for an SVG drawn with the PNG (``one_draw``: the renderer it was drawn with), the PNG's extents scaled
    to points (each SVG text is written at the PNG's place with the PNG's width, ``textLength``)."""
    from matplotlib.backends.backend_svg import RendererSVG

    w, h = fig.get_size_inches()
    if one_draw is not None:
        k = 72.0 / fig.dpi
        r = one_draw
        items = [(f"text {t.get_text()[:30]!r}", t.get_window_extent(r).extents * k) for t in drawn]
        items += [(f"axes {i}", ax.bbox.extents * k) for i, ax in enumerate(fig.axes)]
        items += [(f"figure legend {i}", lg.get_window_extent(r).extents * k) for i, lg in enumerate(fig.legends)]
        items += [(f"legend {i}", ax.get_legend().get_window_extent(r).extents * k) for i, ax in enumerate(fig.axes)
                  if ax.get_legend() is not None]
        return items, (w * 72, h * 72)
    dpi = fig.dpi
    fig.dpi = 72
    try:
        r = RendererSVG(w * 72, h * 72, io.StringIO())
        items = [(f"text {t.get_text()[:30]!r}", t.get_window_extent(r).extents) for t in drawn]
        items += [(f"axes {i}", ax.bbox.extents) for i, ax in enumerate(fig.axes)]
        items += [(f"figure legend {i}", lg.get_window_extent(r).extents) for i, lg in enumerate(fig.legends)]
        items += [(f"legend {i}", ax.get_legend().get_window_extent(r).extents) for i, ax in enumerate(fig.axes)
                  if ax.get_legend() is not None]
    finally:
        fig.dpi = dpi
    return items, (w * 72, h * 72)


def _save_svg_watching_text(fn, fig, path, monkeypatch):
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.text import Text

    drawn, one = [], []
    real = Text.draw

    def spy(self, renderer):
        if not isinstance(renderer, RendererAgg) and self.get_text() and self.get_visible():
            drawn.append(self)
            if isinstance(renderer, plots._PngAndSvg):
                one[:1] = [renderer]
        return real(self, renderer)

    monkeypatch.setattr(Text, "draw", spy)
    fn(fig, path)
    monkeypatch.setattr(Text, "draw", real)
    return _svg_boxes(fig, drawn, one[0] if one else None)


def _overlapping(items, eps=0.05):
    out = set()
    for i in range(len(items)):
        for j in range(i + 1, len(items)):
            a, b = items[i][1], items[j][1]
            if min(a[2], b[2]) - max(a[0], b[0]) > eps and min(a[3], b[3]) - max(a[1], b[1]) > eps:
                out.add(tuple(sorted((items[i][0], items[j][0]))))
    return out


def _outside(items, W, H, eps=0.05):
    return {n for n, e in items if n.startswith("text") and (e[0] < -eps or e[1] < -eps or e[2] > W + eps or e[3] > H + eps)}


@pytest.mark.parametrize("kind", KINDS)
def test_svg_text_in_the_kept_layout_overlaps_and_clips_nothing_new(tmp_path, makers, kind, monkeypatch):
    new, (W, H) = _save_svg_watching_text(plots.save_figure, makers[kind](), tmp_path / "a.png", monkeypatch)
    ref, _ = _save_svg_watching_text(plots._save_figure_reference, makers[kind](), tmp_path / "r.png", monkeypatch)
    assert len(new) == len(ref) > 3
    assert _overlapping(new) <= _overlapping(ref)
    assert _outside(new, W, H) <= _outside(ref, W, H)


@pytest.mark.parametrize("kind", KINDS)
def test_memos_change_no_byte_and_are_removed_after_the_save(tmp_path, makers, kind, monkeypatch):
    from matplotlib.axis import Axis
    from matplotlib.mathtext import MathTextParser
    from matplotlib.text import Text

    from matplotlib.axes import Axes

    originals = (Axis._update_ticks, Text._get_layout, MathTextParser._parse_cached, Axes._update_title_position)
    fast = _save(plots.save_figure, makers[kind](), tmp_path / "a.png")
    assert (Axis._update_ticks, Text._get_layout, MathTextParser._parse_cached,
            Axes._update_title_position) == originals
    monkeypatch.setattr(plots, "_save_memos", lambda fig: contextlib.nullcontext())
    plain = _save(plots.save_figure, makers[kind](), tmp_path / "b.png")
    assert fast == plain


def test_memos_serve_only_the_figure_being_saved(tmp_path, makers):
    """A second figure drawn inside the save (here: in the middle of it, by another caller) gets
    matplotlib's own methods, not the saved figure's memo."""
    from matplotlib.text import Text

    other = makers["step"]()
    seen = []
    real = Text.draw

    def spy(self, renderer):
        if not seen:
            seen.append(True)
            buf = io.BytesIO()
            other.savefig(buf, format="png")                  # not through the memo (not the saved figure)
            seen.append(buf.getvalue())
        return real(self, renderer)

    Text.draw = spy
    try:
        plots.save_figure(makers["cap"](), tmp_path / "a.png", svg=False)
    finally:
        Text.draw = real
    ref = io.BytesIO()
    makers["step"]().savefig(ref, format="png")
    assert seen[1] == ref.getvalue()


@settings(max_examples=6, deadline=None)
@given(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=3, max_size=12),
       st.sampled_from(["linear", "log"]), st.booleans(), st.integers(1, 3))
def test_memos_change_no_byte_on_random_figures(tmp_path_factory, ys, xscale, share, rows):
    """Random data, scales and shared x axes (a formatter shared by several axes): with and without
    the memos, the same bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tmp = tmp_path_factory.mktemp("memo")

    def make():
        fig = Figure(figsize=(5.0, 1.5 + 1.2 * rows), dpi=100, layout="constrained")
        FigureCanvasAgg(fig)
        axs = np.atleast_1d(fig.subplots(rows, 1, sharex=share, squeeze=False)[:, 0])
        x = np.geomspace(0.01, 100.0, len(ys))
        for k, ax in enumerate(axs):
            ax.plot(x, np.asarray(ys) * (k + 1), marker="o", label=f"row {k}")
            ax.set_xscale(xscale)
            ax.set_ylabel("y [-]")
            ax.set_title(f"$\\omega$ row {k}")
            ax.legend(fontsize=7)
        fig.suptitle("random")
        return fig

    fast = _save(plots.save_figure, make(), tmp / "a.png")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_save_memos", lambda fig: contextlib.nullcontext())
        plain = _save(plots.save_figure, make(), tmp / "b.png")
    assert fast == plain


@pytest.mark.parametrize("log", (False, True))
def test_svg_text_of_a_constrained_figure_overlaps_and_clips_nothing_new(tmp_path, log, monkeypatch):
    new, (W, H) = _save_svg_watching_text(plots.save_figure, _constrained_figure(log), tmp_path / "a.png", monkeypatch)
    ref, _ = _save_svg_watching_text(plots._save_figure_reference, _constrained_figure(log), tmp_path / "r.png",
                                     monkeypatch)
    assert len(new) == len(ref) > 3
    assert _overlapping(new) <= _overlapping(ref)
    assert _outside(new, W, H) <= _outside(ref, W, H)


# ---------------------------------------------------------------- text memos kept across saves (session 6)

TEXT_MEMO_KINDS = ("splane", "ladder-cap", "cg", "loes", "bandwidth", "steps")


@contextlib.contextmanager
def _text_memos(kinds):
    """Only the text memos ``kinds`` on, empty at the start (a process's first figure)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_TEXT_MEMO_KINDS", frozenset(kinds))
        for m in plots._TEXT_MEMOS.values():
            m.clear()
        yield


def _cold_and_warm(makers, kind, tmp_path, kinds, tag):
    """Bytes of ``kind`` saved with the text memos ``kinds``: first with them empty, then again with
    them filled by the first save and by the other kinds' figures (every memo answered from entries
    another save made)."""
    with _text_memos(kinds):
        cold = _save(plots.save_figure, makers[kind](), tmp_path / f"{tag}-cold.png")
        for other in ("ladder", "dutch-roll"):
            plots.save_figure(makers[other](), tmp_path / f"{tag}-{other}.png")
        warm = _save(plots.save_figure, makers[kind](), tmp_path / f"{tag}-warm.png")
        hits = {k: len(v) for k, v in plots._TEXT_MEMOS.items()}
    return cold, warm, hits


@pytest.mark.parametrize("memo", ("metrics", "layout", "glyph", "text"))
@pytest.mark.parametrize("kind", TEXT_MEMO_KINDS)
def test_each_text_memo_alone_changes_no_byte_cold_or_warm(tmp_path, makers, kind, memo):
    """Each text memo on its own against matplotlib's path (all three off), on a figure saved with
    the memo empty and again with it filled (log-axis mathtext tick labels, rotated axis labels,
    legends, the SVG's extents)."""
    with _text_memos(()):
        plain = _save(plots.save_figure, makers[kind](), tmp_path / "plain.png")
    cold, warm, sizes = _cold_and_warm(makers, kind, tmp_path, (memo,), memo)
    assert sizes[memo] > 0 and all(n == 0 for k, n in sizes.items() if k != memo)
    assert cold == plain
    assert warm == plain


def test_the_text_memos_are_used_and_put_back(tmp_path, makers):
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.textpath import TextToPath

    before = (RendererAgg.draw_text, RendererAgg._draw_text_glyphs_and_boxes,
              RendererAgg.get_text_width_height_descent, TextToPath.get_text_width_height_descent)
    seen = {}

    def spy(self, *a, **k):
        seen[RendererAgg.draw_text.__qualname__] = True
        return real(self, *a, **k)

    real = RendererAgg.draw_text
    with _text_memos(plots._TEXT_MEMOS):
        fig = makers["ladder"]()
        names = {}
        real_save = plots._save_png

        def watch(fig, path, dpi, for_svg=False):
            names.update((k, getattr(c, a).__qualname__) for k, (c, a) in plots._text_memo_targets().items())
            return real_save(fig, path, dpi, for_svg)

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(plots, "_save_png", watch)
            plots.save_figure(fig, tmp_path / "a.png")
        assert all(n.startswith("_text_memo_methods.") for n in names.values()), names
        assert plots._TEXT_MEMO_CHECK["ok"] is True
    after = (RendererAgg.draw_text, RendererAgg._draw_text_glyphs_and_boxes,
             RendererAgg.get_text_width_height_descent, TextToPath.get_text_width_height_descent)
    assert after == before


@pytest.mark.parametrize("memo,corrupt", (
    ("glyph", lambda font, size, matrix, dx, dy, *rest: (id(font), size, rest)),           # offset dropped
    ("layout", lambda font, size, dpi, s, *rest: (id(font), size, dpi, s[:1])),            # string cut
    ("metrics", lambda kind, font, size, dpi, s, flags: (kind, id(font), dpi, s[:1])),     # string cut
))
def test_a_wrong_text_memo_key_changes_bytes_and_fails_the_check(tmp_path, makers, memo, corrupt):
    """The tests above can fail: with a memo key that leaves out what the value depends on, the
    figure's bytes change, and the check run before the memos are used (sample texts drawn and
    measured both ways) rejects the wrong memo, so that a save uses matplotlib's path."""
    name = {"glyph": "_glyph_key", "layout": "_layout_key", "metrics": "_metrics_key"}[memo]
    kind = "loes"
    with _text_memos(()):
        plain = _save(plots.save_figure, makers[kind](), tmp_path / "plain.png")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, name, corrupt)
        mp.setattr(plots, "_TEXT_MEMO_CHECK", {"of": tuple(
            getattr(c, a) for c, a in plots._text_memo_targets().values()), "ok": True})   # check skipped
        _, warm, _ = _cold_and_warm(makers, kind, tmp_path, (memo,), "bad")
        assert warm != plain
        mp.setattr(plots, "_TEXT_MEMO_CHECK", {})                                         # check run
        _, warm, _ = _cold_and_warm(makers, kind, tmp_path, (memo,), "checked")
        assert plots._TEXT_MEMO_CHECK["ok"] is False
        assert warm == plain


_FONT_TEXT = "ζωΩτ[-]() /0123456789.,:+−=abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"


@settings(max_examples=150, deadline=None)
@given(st.text(_FONT_TEXT + " ", min_size=1, max_size=6), st.floats(5.0, 14.0),
       st.sampled_from([0.0, 90.0, 30.0, -45.0]),
       st.integers(-300, 3000), st.integers(-300, 3000), st.integers(1, 40), st.integers(-40, 40), st.booleans())
def test_glyph_bitmap_of_a_whole_pixel_shift_is_the_shifted_bitmap(s, size, angle, dx, dy, kx, ky, aa):
    """The glyph memo's ground (FreeType): the bitmap of a glyph rendered at a 26.6 offset shifted by
    whole pixels is the same bitmap at ``left``/``top`` shifted by those pixels; the memo answers
    what a fresh render gives, for random glyphs, sizes, rotations, offsets and render modes."""
    import math

    from matplotlib.font_manager import FontProperties, fontManager, get_font
    from matplotlib.ft2font import LoadFlags, RenderMode

    font = get_font(fontManager._find_fonts_by_props(FontProperties(size=size)))
    c, sn = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    matrix = (0x10000 * np.array([[c, -sn], [sn, c]])).round().astype(int)
    mode = RenderMode.NORMAL if aa else RenderMode.MONO
    flags = LoadFlags.FORCE_AUTOHINT
    with _text_memos(("glyph",)), pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots._MEMO_LOCAL, "fig", True, raising=False)
        for ch in s:
            g = font.get_char_index(ord(ch))
            stand_in = plots._GlyphFont(font)
            stand_in.set_size(size, 100)
            stand_in._set_transform(matrix, [dx, dy])
            first = stand_in._render_glyph(g, flags, mode)          # fills the memo
            first = (np.array(first.buffer), first.left, first.top)
            stand_in._set_transform(matrix, [dx + 64 * kx, dy + 64 * ky])
            memo = stand_in._render_glyph(g, flags, mode)           # from the memo (if not empty)
            font.set_size(size, 100)
            font._set_transform(matrix, [dx + 64 * kx, dy + 64 * ky])
            fresh = font._render_glyph(g, flags, mode)
            assert np.array_equal(memo.buffer, fresh.buffer) and (memo.left, memo.top) == (fresh.left, fresh.top)
            assert np.array_equal(first[0], fresh.buffer)
            if fresh.buffer.any():
                assert (first[1] + kx, first[2] + ky) == (fresh.left, fresh.top)
                assert isinstance(memo, plots._Bitmap)                  # (answered by the memo)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.tuples(st.text(_FONT_TEXT, min_size=1, max_size=10), st.floats(5.0, 12.0),
                          st.sampled_from([0.0, 90.0, 17.0]), st.floats(0.02, 0.9), st.floats(0.02, 0.9),
                          st.booleans(), st.booleans()), min_size=1, max_size=8))
def test_text_memos_change_no_byte_on_random_texts(tmp_path_factory, texts):
    """Random strings (Greek, digits, signs), sizes, rotations, places, antialiasing and mathtext,
    saved with the text memos empty, then again warm: the bytes of matplotlib's path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tmp = tmp_path_factory.mktemp("textmemo")

    def make():
        fig = Figure(figsize=(4.0, 3.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        for s, size, rot, x, y, aa, math_ in texts:
            ax.text(x, y, f"${s[:3]}^{{{len(s)}}}$" if math_ else s, fontsize=size, rotation=rot,
                    antialiased=aa, transform=ax.transAxes)
        ax.set_title(texts[0][0])
        return fig

    with _text_memos(()):
        plain = _save(plots.save_figure, make(), tmp / "p.png")
    with _text_memos(plots._TEXT_MEMOS):
        cold = _save(plots.save_figure, make(), tmp / "c.png")
        warm = _save(plots.save_figure, make(), tmp / "w.png")
    assert cold == plain and warm == plain


# ---------------------------------------------------------------- one drawing for both files (session 7)
#
# plots.save_figure draws a figure once into both renderers (plots._PngAndSvg); the two-draw path of
# session 6 (plots._save_figure_two_draws: the PNG's drawing, then the SVG's own) is its reference.

SVG = "{http://www.w3.org/2000/svg}"


def _svg_root(svg: bytes):
    return ET.fromstring(svg)


def _curve_numbers(svg: bytes):
    """The numbers of every line drawn outside a legend (``<g id="line2d_*">``), in drawing order."""
    import re

    out = []

    def walk(el, in_legend):
        gid = el.get("id") or ""
        in_legend = in_legend or gid.startswith("legend_")
        if el.tag == SVG + "g" and gid.startswith("line2d_") and not in_legend:
            for sub in el.iter():
                for key in ("d", "x", "y"):
                    if sub.get(key):
                        out.extend(float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", sub.get(key)))
            return
        for ch in el:
            walk(ch, in_legend)

    walk(_svg_root(svg), False)
    return np.asarray(out)


def _element_counts(svg: bytes):
    import collections

    root = _svg_root(svg)
    kinds = collections.Counter(el.tag.removeprefix(SVG) for el in root.iter())
    return {k: kinds[k] for k in ("text", "image", "use", "g")}, sorted("".join(el.itertext())
                                                                         for el in root.iter(SVG + "text"))


@pytest.mark.parametrize("kind", KINDS)
def test_one_draw_writes_the_two_draw_paths_png_and_the_same_drawing_in_svg(tmp_path, makers, kind):
    png, svg = _save(plots.save_figure, makers[kind](), tmp_path / "a.png")
    ref_png, ref_svg = _save(plots._save_figure_two_draws, makers[kind](), tmp_path / "r.png")
    assert png == ref_png                                   # the PNG: byte for byte
    assert _element_counts(svg) == _element_counts(ref_svg)  # the same artists, texts and groups
    curves, ref_curves = _curve_numbers(svg), _curve_numbers(ref_svg)
    assert curves.size == ref_curves.size > 0
    assert np.max(np.abs(curves - ref_curves)) < 0.01       # [pt]: every curve where the SVG's own drawing put it


def _svg_texts_with_length(svg: bytes):
    """(string, anchor x [pt], textLength [pt] or None) of every horizontal SVG text written at its anchor."""
    import re

    out = []
    for el in _svg_root(svg).iter(SVG + "text"):
        s = "".join(el.itertext())
        rot = re.match(r"rotate\((-?[0-9.e+-]+)", el.get("transform") or "")
        if el.get("x") is not None and s.strip() and rot and float(rot.group(1)) == 0:
            n = el.get("textLength")
            out.append((s, float(el.get("x")), None if n is None else float(n)))
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_one_draw_svg_writes_every_text_where_and_as_wide_as_the_png_drew_it(tmp_path, makers, kind, monkeypatch):
    """Legends and offset boxes included (the two-draw path packs those again with the SVG's metrics)."""
    from matplotlib.backends.backend_agg import RendererAgg

    drawn: dict = {}
    real = RendererAgg.draw_text

    def spy(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if mtext is not None and not ismath:
            ax = mtext.get_transform().transform(mtext.get_unitless_position())[0]
            w = self.get_text_width_height_descent(s, prop, False)[0]
            drawn.setdefault(s, []).append((ax * 72.0 / self.dpi, w * 72.0 / self.dpi))
        return real(self, gc, x, y, s, prop, angle, ismath, mtext)

    monkeypatch.setattr(RendererAgg, "draw_text", spy)
    _, svg = _save(plots.save_figure, makers[kind](), tmp_path / "a.png")
    monkeypatch.setattr(RendererAgg, "draw_text", real)
    texts = _svg_texts_with_length(svg)
    assert len(texts) > 3
    for s, x, n in texts:
        assert s in drawn, s
        assert n is not None, s
        assert min(abs(x - a) + abs(n - w) for a, w in drawn[s]) < 2e-3, s   # [pt]: 6 decimals printed


def _filtered_figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 3.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    line, = ax.plot([0, 1, 2], [0, 1, 0], label="filtered")
    line.set_agg_filter(lambda img, dpi: (img, 0, 0))
    ax.set_title("an Agg filter")
    return fig


def test_a_figure_one_drawing_cannot_serve_is_saved_by_two(tmp_path):
    """An Agg filter: the two-draw path's bytes, both files; a tight bounding box asked of savefig: the same."""
    one = _save(plots.save_figure, _filtered_figure(), tmp_path / "a.png")
    two = _save(plots._save_figure_two_draws, _filtered_figure(), tmp_path / "b.png")
    assert one == two
    import matplotlib

    fig = _constrained_figure(False)
    with matplotlib.rc_context({"savefig.bbox": "tight"}):
        assert not plots._one_draw_possible(fig)
        one = _save(plots.save_figure, fig, tmp_path / "c.png")
        two = _save(plots._save_figure_two_draws, _constrained_figure(False), tmp_path / "d.png")
    assert one == two


def test_a_rasterised_artist_goes_into_the_svg_as_the_two_draw_paths_image(tmp_path, makers):
    """The c.g. locus's colorbar solids (matplotlib rasterises 50+ colours): the same <image> bytes."""
    import re

    _, svg = _save(plots.save_figure, makers["cg"](), tmp_path / "a.png")
    _, ref = _save(plots._save_figure_two_draws, makers["cg"](), tmp_path / "b.png")
    images = re.findall(rb"<image[^>]*>", svg)
    assert len(images) == 1 and re.sub(rb' id="[^"]*"', b"", images[0]) == \
        re.sub(rb' id="[^"]*"', b"", re.findall(rb"<image[^>]*>", ref)[0])


# ---------------------------------------------------------------- session 8: text pixels composed once, SVG writer
#
# A plain text's Agg pixels are composed once per (font, size, string, angle, antialiasing, the 26.6 places of its
# glyphs relative to the first glyph's whole pixel) and drawn with one draw_text_image per layer of covers
# (plots._blit_text, plots._TextImage); matplotlib's own path (one draw_text_image per glyph) is the reference. The
# SVG writer's start/element write each start tag at once, with memoised escaping (plots._fast_xml_methods; the
# reference: matplotlib's writer, plots._FAST_SVG_WRITER = False); the SVG backend's colours from a memo of
# matplotlib.colors.to_hex (plots._hex_memo).

def _agg_texts(draw, texts, w=260, h=200):
    """Pixels of ``texts`` ((s, size, angle, x, y, antialiased)) drawn with ``draw`` on one RendererAgg."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    r = RendererAgg(w, h, 100)
    gc = r.new_gc()
    for s, size, angle, x, y, aa in texts:
        gc.set_antialiased(aa)
        draw(r, gc, x, y, s, FontProperties(size=size), angle, False)
    gc.restore()
    return bytes(r.buffer_rgba())


def _memo_draw_text(kinds):
    from matplotlib.backends.backend_agg import RendererAgg

    orig = {n: getattr(c, a) for n, (c, a) in plots._text_memo_targets().items()}
    memo = plots._text_memo_methods(orig)
    assert orig["draw_text"] is RendererAgg.draw_text

    def draw(r, gc, x, y, s, prop, angle, ismath):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(plots._MEMO_LOCAL, "fig", True, raising=False)
            mp.setattr(plots, "_TEXT_MEMO_KINDS", frozenset(kinds))
            memo["draw_text"](r, gc, x, y, s, prop, angle, ismath)
    return draw


_OVERLAP_TEXT = "AVAWTyfij/rr"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.text(_FONT_TEXT + _OVERLAP_TEXT + " ", min_size=1, max_size=9), st.floats(5.0, 14.0),
                          st.sampled_from([0.0, 90.0, 30.0, -45.0, 180.0]), st.floats(-20.0, 250.0),
                          st.floats(-20.0, 210.0), st.booleans()), min_size=1, max_size=6),
       st.integers(0, 3))
def test_a_texts_composed_pixels_are_matplotlibs_per_glyph_pixels(texts, shift):
    """Random strings (overlapping glyph pairs among them), sizes, rotations, places (partly outside the
    canvas), antialiasing: drawn by the text memo cold, then warm with every text moved by whole pixels
    (answered from the memo), the bytes of matplotlib's RendererAgg.draw_text (one image per glyph)."""
    from matplotlib.backends.backend_agg import RendererAgg

    moved = [(s, size, a, x + shift, y - 2 * shift, aa) for s, size, a, x, y, aa in texts]
    with _text_memos(("text",)):
        cold = _agg_texts(_memo_draw_text(("text",)), texts)
        assert cold == _agg_texts(RendererAgg.draw_text, texts)
        n = len(plots._TEXT_MEMOS["text"])
        warm = _agg_texts(_memo_draw_text(("text",)), moved)
        assert len(plots._TEXT_MEMOS["text"]) == n            # (every text from the memo)
        assert warm == _agg_texts(RendererAgg.draw_text, moved)


def test_overlapping_glyph_covers_go_in_a_second_layer_and_keep_the_bytes():
    """Where two glyphs cover a pixel in common the blend is not the sum of the covers: the text memo
    draws the second glyph's cover in a second layer; drawn as one summed image, the bytes would differ
    (so the test above can fail)."""
    from matplotlib.backends.backend_agg import RendererAgg

    texts = [("AVAWTy Te", 8.0, 90.0, 20.0 + 0.13 * k, 190.0 - 0.29 * k, True) for k in range(8)]
    with _text_memos(("text",)):
        got = _agg_texts(_memo_draw_text(("text",)), texts)
        layered = [e for e in plots._TEXT_MEMOS["text"].values() if len(e.layers) > 1]
        assert layered and got == _agg_texts(RendererAgg.draw_text, texts)
        for e in layered:                  # one image of summed covers instead
            img, left, top = e.layers[0]
            img = img.astype(int)
            for extra, l2, t2 in e.layers[1:]:
                img[top - t2:top - t2 + extra.shape[0], l2 - left:l2 - left + extra.shape[1]] += extra
            e.layers = ((np.minimum(img, 255).astype(np.uint8), left, top),)
        assert _agg_texts(_memo_draw_text(("text",)), texts) != got


def test_the_text_memo_serves_the_figures_and_changes_no_byte(tmp_path, makers):
    """The report's figure kinds (rotated axis labels, legends, log-axis labels, Greek) saved with the
    text memo on (empty, then filled by other figures) give the bytes of matplotlib's path, and the memo
    is what drew them (entries made, fewer draw_text_image calls than glyphs)."""
    for kind in TEXT_MEMO_KINDS:
        with _text_memos(()):
            plain = _save(plots.save_figure, makers[kind](), tmp_path / f"{kind}-plain.png")
        cold, warm, sizes = _cold_and_warm(makers, kind, tmp_path, ("text", "glyph"), f"{kind}-text")
        assert sizes["text"] > 0 and sizes["layout"] == 0
        assert cold == plain and warm == plain


def test_a_wrong_text_image_key_changes_bytes_and_fails_the_check(tmp_path, makers):
    """With a text memo key that drops the glyphs' sub-pixel places, the figure's bytes change and the
    check run before the memos are used rejects it (the save then takes matplotlib's path)."""
    kind = "splane"              # (tick labels of one string at several sub-pixel places)
    with _text_memos(()):
        plain = _save(plots.save_figure, makers[kind](), tmp_path / "plain.png")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_text_image_key", lambda key, matrix, flags, aa, places, bx, by: (key, matrix, flags, aa))
        mp.setattr(plots, "_TEXT_MEMO_CHECK", {"of": tuple(
            getattr(c, a) for c, a in plots._text_memo_targets().values()), "ok": True})   # check skipped
        _, warm, _ = _cold_and_warm(makers, kind, tmp_path, ("text",), "bad")
        assert warm != plain
        mp.setattr(plots, "_TEXT_MEMO_CHECK", {})                                         # check run
        _, warm, _ = _cold_and_warm(makers, kind, tmp_path, ("text",), "checked")
        assert plots._TEXT_MEMO_CHECK["ok"] is False
        assert warm == plain


@pytest.mark.parametrize("kind", KINDS)
def test_the_fast_svg_writer_and_colour_memo_write_matplotlibs_svg(tmp_path, makers, kind):
    """Every figure kind's SVG (and PNG) with the fast writer and the colour memo as with matplotlib's
    writer and to_hex: the same bytes; the writer was used (its start is the fast one)."""
    used = []
    real = plots._fast_xml_writer

    def watch(svg):
        real(svg)
        used.append(vars(svg.writer).get("start") is not None)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_FAST_SVG_WRITER", False)
        mp.setattr(plots, "_hex_memo", lambda to_hex: to_hex)
        ref = _save(plots.save_figure, makers[kind](), tmp_path / "ref.png")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_fast_xml_writer", watch)
        plots._HEX_MEMO.clear()
        cold = _save(plots.save_figure, makers[kind](), tmp_path / "cold.png")
        warm = _save(plots.save_figure, makers[kind](), tmp_path / "warm.png")
    assert used and all(used)
    assert cold == ref and warm == ref


_XML_TEXT = st.text("ab<>&'\" =-#.;:()/ζ0", max_size=12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["g", "path", "text", "a&b", "use"]),
                          st.dictionaries(st.sampled_from(["d", "style", "x", "clip-path", "k&"]),
                                          st.one_of(_XML_TEXT, st.text("M 0.5 L", min_size=150, max_size=400)),
                                          max_size=4),
                          st.one_of(st.none(), _XML_TEXT), st.sampled_from(["element", "start", "end", "comment"])),
                min_size=1, max_size=12))
def test_the_fast_svg_writer_writes_what_matplotlibs_writes(ops):
    """Random element sequences (attributes needing each kind of quoting, long path data, text, nested
    starts, comments) written by matplotlib's writer and by the fast writer (twice: from its memo): the
    same text."""
    import matplotlib.backends.backend_svg as mod

    def run(writer):
        writer.start("svg")
        for tag, attrib, text, op in ops:
            if op == "element":
                writer.element(tag, text, attrib)
            elif op == "start":
                writer.start(tag, attrib, **({"id": text} if text else {}))
            elif op == "end" and len(writer._XMLWriter__tags) > 1:
                writer.end()
            elif op == "comment":
                writer.comment(text or "")
        writer.close(0)

    ref, new = io.StringIO(), io.StringIO()
    run(mod._XMLWriter(ref))
    for _ in range(2):
        w = mod._XMLWriter(new)
        w.start, w.element = plots._fast_xml_methods(w, mod)
        run(w)
    assert new.getvalue() == ref.getvalue() * 2


def test_a_wrong_fast_svg_writer_fails_its_check_and_is_not_used(tmp_path, makers):
    """A fast writer that writes other text (tags upper-cased) fails the check on a sample, and the save
    then writes with matplotlib's writer (the same SVG as with the fast writer switched off)."""
    import matplotlib.backends.backend_svg as mod

    def wrong(writer, m):
        start, element = good(writer, m)
        return (lambda tag, attrib=None, **extra: start(tag.upper(), attrib, **extra)), element

    good = plots._fast_xml_methods
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_fast_xml_methods", wrong)
        mp.setattr(plots, "_XML_CHECK", {})
        assert plots._fast_xml_ok(mod) is False
        fig = makers["ladder"]()
        svg = _save(plots.save_figure, fig, tmp_path / "a.png")[1]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "_FAST_SVG_WRITER", False)
        ref = _save(plots.save_figure, makers["ladder"](), tmp_path / "b.png")[1]
    assert svg == ref


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=3, max_size=4), st.booleans(), st.sampled_from([tuple, list, np.array]))
def test_the_colour_memo_is_to_hex(c, keep_alpha, kind):
    import matplotlib.colors as mcolors

    memo = plots._hex_memo(mcolors.to_hex)
    for _ in range(2):
        assert memo(kind(c), keep_alpha) == mcolors.to_hex(kind(c), keep_alpha)
    assert memo("C1") == mcolors.to_hex("C1") and memo("red", True) == mcolors.to_hex("red", True)


# --------------------------------------------------------------------------- titles placed without measuring y axes


def _count_y_measurements(monkeypatch):
    """Counts the y-axis tight boxes measured from within ``Axes._update_title_position`` (matplotlib's, or
    the save's wrapper around it; found on the call stack, so that the method itself stays matplotlib's)."""
    import sys

    from matplotlib.axis import YAxis

    state = {"n": 0}
    measure = YAxis.get_tightbbox

    def counted(self, *a, **k):
        f = sys._getframe(1)
        for _ in range(3):
            if f is None:
                break
            if f.f_code.co_name == "_update_title_position":
                state["n"] += 1
                break
            f = f.f_back
        return measure(self, *a, **k)

    monkeypatch.setattr(YAxis, "get_tightbbox", counted)
    return state


def _offset_figure(offset: bool):
    """Two titled axes; with ``offset`` the left one's y values need an offset text (1e6 + small), which
    matplotlib keeps the title clear of."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 3.0))
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 2)
    x = np.linspace(0.0, 1.0, 11)
    axs[0].plot(x, (1e6 if offset else 0.0) + x * 1e-1, label="y")
    axs[1].plot(x, x ** 2)
    for ax, t in zip(axs, ("a title that meets the offset text", "plain")):
        ax.set_title(t, loc="left")
    fig.subplots_adjust(top=0.8)
    return fig


@pytest.mark.parametrize("offset", [False, True])
def test_titles_placed_without_measuring_y_axes_give_the_same_bytes(tmp_path, offset, monkeypatch):
    """plots._title_position_method: the same PNG and SVG as matplotlib's title placement; the y axes are
    not measured for the title where their offset text is empty, and are where it is not (the title then
    moves above it, as matplotlib moves it)."""
    state = _count_y_measurements(monkeypatch)
    monkeypatch.setattr(plots, "_FAST_TITLES", True)
    fast = _save(plots.save_figure, _offset_figure(offset), tmp_path / "fast.png")
    n_fast = state["n"]
    state["n"] = 0
    monkeypatch.setattr(plots, "_FAST_TITLES", False)
    ref = _save(plots.save_figure, _offset_figure(offset), tmp_path / "ref.png")
    n_ref = state["n"]
    assert fast == ref
    assert n_ref >= 2                       # matplotlib measures both y axes
    assert n_fast == (1 if offset else 0)   # only the one whose offset text can move its title
    if offset:
        fig = _offset_figure(True)
        plots.save_figure(fig, tmp_path / "again.png")
        assert fig.axes[0].title.get_position()[1] > 1.0 == fig.axes[1].title.get_position()[1]


def test_titles_of_every_figure_kind_placed_without_measuring_y_axes(tmp_path, makers, monkeypatch):
    """Over the report's figure kinds: the save measures no y axis for a title (none has a y offset text),
    while matplotlib's placement measures one per titled axes; the bytes are compared per kind above
    (test_memos_change_no_byte_and_are_removed_after_the_save)."""
    state = _count_y_measurements(monkeypatch)
    ref = 0
    for kind in KINDS:
        monkeypatch.setattr(plots, "_FAST_TITLES", True)
        plots.save_figure(makers[kind](), tmp_path / f"{kind}.png")
        assert state["n"] == 0, kind
        monkeypatch.setattr(plots, "_FAST_TITLES", False)
        plots.save_figure(makers[kind](), tmp_path / f"{kind}-ref.png")
        ref, state["n"] = ref + state["n"], 0
    assert ref > 0
