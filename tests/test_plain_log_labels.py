"""Log-axis tick labels as plain text (issue 16, session 8: ``plots._PlainLogFormatter``, ``plots._plain_log_labels``).

matplotlib labels log ticks ``$\\mathdefault{10^{-1}}$`` (``LogFormatterSciNotation``): mathtext, parsed at ~6-10 ms
per string and renderer. The report's log axes (the Bode frequency axes of the loop and LOES figures, the CAP
chart's and the log ladders' quantity axes) write the same numbers as plain text, ``10⁻¹``, ``2×10¹``. Checked here:

* the formatter against matplotlib's (the reference path: ``LogFormatterSciNotation`` itself): at every tick
  location, major and minor, on log views of a fraction of a decade to 12 decades (hypothesis), the label is
  matplotlib's with the mathtext markup written out by the explicit map below; ``format_data`` and
  ``format_data_short`` are matplotlib's;
* DejaVu Sans (matplotlib's default font, the one the report draws with) has every character written, and
  drawing them warns of no missing glyph;
* on every log axis of the figures of all 18 bundled cases designed as the campaign designs them (loop, LOES)
  and of the campaign's index figures (the log ladders, the CAP charts): the formatters are the plain ones, the
  labels at the axis' ticks are matplotlib's written out, no mathtext string is parsed during the save, nothing
  is clipped or drawn over another text or axes, and the fraction of PNG pixels that differ from the same figure
  with matplotlib's mathtext labels (``_plain_log_labels`` switched off: the reference) is printed and bounded.
"""

from __future__ import annotations

import itertools
import re
import tempfile
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fbwhq import plots  # noqa: E402

#: The exponents as the plain labels write them (Unicode superscripts: U+2070, U+00B9, U+00B2, U+00B3,
#: U+2074..U+2079; minus U+207B), written out rather than computed.
EXPONENTS = {-24: "⁻²⁴", -23: "⁻²³", -22: "⁻²²", -21: "⁻²¹", -20: "⁻²⁰", -19: "⁻¹⁹", -18: "⁻¹⁸", -17: "⁻¹⁷",
             -16: "⁻¹⁶", -15: "⁻¹⁵", -14: "⁻¹⁴", -13: "⁻¹³", -12: "⁻¹²", -11: "⁻¹¹", -10: "⁻¹⁰", -9: "⁻⁹",
             -8: "⁻⁸", -7: "⁻⁷", -6: "⁻⁶", -5: "⁻⁵", -4: "⁻⁴", -3: "⁻³", -2: "⁻²", -1: "⁻¹", 0: "⁰", 1: "¹",
             2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹", 10: "¹⁰", 11: "¹¹", 12: "¹²",
             13: "¹³", 14: "¹⁴", 15: "¹⁵", 16: "¹⁶", 17: "¹⁷", 18: "¹⁸", 19: "¹⁹", 20: "²⁰", 21: "²¹",
             22: "²²", 23: "²³", 24: "²⁴", 25: "²⁵", 26: "²⁶", 27: "²⁷", 28: "²⁸", 29: "²⁹", 30: "³⁰"}
#: (session 9: up to 10^30; a 12-decade view from 10^1 reaches 10^25 with the locations beyond it, which
#: hypothesis found: lo=1.0, span=12.0, a KeyError in this map on main's code too)
#: The largest fraction of PNG pixels allowed to differ from the figure with mathtext labels. The plain
#: superscripts are smaller and sit lower than mathtext's, so the x tick labels of a Bode axes are less tall and
#: the axes below them a pixel taller or elsewhere (seen: loops <= 9.4 %, LOES <= 14.2 %, CAP <= 5.3 %): the
#: checks above decide "the same picture"; this bound catches a layout gone wrong.
MAX_MOVED = 0.20


def _written_out(label: str) -> str:
    """matplotlib's mathtext log label with its markup written out: ``$\\mathdefault{2\\times10^{-1}}$`` ->
    ``2×10⁻¹`` (the explicit map above for the exponent, × for ``\\times``, − for a leading minus)."""
    if not label:
        return label
    m = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", label)
    assert m, label
    body = m.group(1)
    p = re.fullmatch(r"(-?)(?:(\S+)\\times)?(10)\^\{(-?\d+)\}", body)
    if p:
        sign, coeff, base, exp = p.groups()
        return ("−" if sign else "") + (coeff + "×" if coeff else "") + base + EXPONENTS[int(exp)]
    assert re.fullmatch(r"-?[0-9.]+", body), label
    return body.replace("-", "−")


def _reference(axis, f):
    """matplotlib's own formatter with ``f``'s settings, on ``axis``."""
    from matplotlib.ticker import LogFormatterSciNotation

    ref = LogFormatterSciNotation(base=f._base, labelOnlyBase=f.labelOnlyBase, minor_thresholds=f.minor_thresholds,
                                  linthresh=f._linthresh)
    ref.set_axis(axis)
    return ref


def _plain_of(axis, which):
    f = getattr(axis, which).formatter
    return f.inner if isinstance(f, plots._AllLocsFormatter) else f


@settings(max_examples=60, deadline=None)
@given(lo=st.floats(-7.0, 5.0), span=st.floats(0.15, 12.0), height=st.floats(1.0, 8.0))
def test_plain_log_labels_are_matplotlibs_written_out(lo, span, height):
    """At every major and minor tick of a log axis, the plain label is matplotlib's written out; the data
    formats are matplotlib's."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, height), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_yscale("log")
    ax.set_xscale("log")
    ax.set_ylim(10 ** lo, 10 ** (lo + span))
    ax.set_xlim(10 ** lo, 10 ** (lo + span))
    plots._plain_log_labels(ax)
    labelled = 0
    for axis in (ax.xaxis, ax.yaxis):
        for which, locs in (("major", axis.get_majorticklocs()), ("minor", axis.get_minorticklocs())):
            f = getattr(axis, which).formatter
            assert type(f) is plots._PlainLogFormatter
            ref = _reference(axis, f)
            got, want = f.format_ticks(locs), ref.format_ticks(locs)
            assert got == [_written_out(s) for s in want], (which, locs)
            assert not any("$" in s for s in got)
            labelled += sum(1 for s in got if s)
            for v in locs[:5]:
                assert f.format_data(v) == ref.format_data(v)
                assert f.format_data_short(v) == ref.format_data_short(v)
    assert labelled >= 2


def test_written_out_covers_matplotlibs_forms():
    """The forms matplotlib writes (decades, minor multiples, numbers below ``axes.formatter.min_exponent``,
    negative values of a symlog axis, 0) as the plain formatter writes them."""
    import matplotlib
    from matplotlib.ticker import LogFormatterSciNotation

    plain, ref = plots._PlainLogFormatter(), LogFormatterSciNotation()
    for v, want in ((0.1, "10⁻¹"), (1.0, "10⁰"), (10.0, "10¹"), (1e-12, "10⁻¹²"), (-100.0, "−10²"), (0.0, "0")):
        assert plain(v) == want == _written_out(ref(v)), v
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_yscale("log")
    ax.set_ylim(0.02, 0.5)               # (about a decade: the minor multiples are labelled)
    for f in (ref, plain):
        f.set_axis(ax.yaxis)
        f.set_locs([0.02, 0.03, 0.1, 0.2])
    assert plain(0.2) == "2×10⁻¹" == _written_out(ref(0.2))
    assert plain(0.03) == "3×10⁻²" == _written_out(ref(0.03))
    with matplotlib.rc_context({"axes.formatter.min_exponent": 2}):
        assert plain(0.1) == "0.1" == _written_out(ref(0.1))
    assert plots._plain_math("$\\alpha$") == "$\\alpha$"        # other mathtext: left to mathtext


def test_dejavu_sans_draws_every_character_without_a_fallback():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.font_manager import FontProperties, findfont, get_font

    font = get_font(findfont(FontProperties()))
    assert "DejaVuSans" in Path(font.fname).name
    chars = "".join(EXPONENTS.values()) + "×−0123456789"
    assert all(font.get_char_index(ord(c)) for c in chars)
    fig = Figure()
    FigureCanvasAgg(fig)
    fig.text(0.1, 0.5, "10⁻¹ 10⁰ 2×10¹ " + chars)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # matplotlib warns "Glyph ... missing from font(s)"
        fig.canvas.draw()


# --------------------------------------------------------------------------- the report's figures

CASES = ["1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j",
         "2a", "2b", "2c", "2d", "2e", "2f", "2g", "2h"]


@pytest.fixture(scope="module")
def designs(campaign_designs):
    """The 18 designs as the campaign makes them (tests/conftest.py)."""
    assert list(campaign_designs) == CASES
    return campaign_designs


from fbwhq.report.build import _tau_limits  # noqa: E402  (as the report marks the LOES fits)


def _index_builders(kind=None):
    """The campaign's index figures (``fbwhq report --all``: every bundled model graded; ``kind="cases"``:
    the seed's 18 cases, ``--seed``), as ``report.build._index_figures`` makes them: (file stem, build)."""
    from fbwhq.analysis import analyse
    from fbwhq.criteria import load_spec
    from fbwhq.grading import grade
    from fbwhq.model import list_cases, load_model
    from fbwhq.report.build import _index_figures

    spec = load_spec("mil-f-8785c")
    cases = []
    for c in list_cases(kind):
        m = load_model(c["id"])
        cases.append(SimpleNamespace(assessment=grade(m, spec, analysis=analyse(m))))
    calls = []

    def recorder(name):
        def call(*a, **k):
            calls.append((name, a, k))
            return len(calls) - 1
        return call

    fake = SimpleNamespace(level_ladder_plot=recorder("level_ladder_plot"), cap_plot=recorder("cap_plot"),
                           dutch_roll_plane_plot=recorder("dutch_roll_plane_plot"),
                           save_figure=lambda i, path: calls.__setitem__(i, calls[i] + (Path(path).stem,)))
    _index_figures(cases, spec, Path(tempfile.gettempdir()), fake)
    return [(stem, (lambda n=name, a=a, k=k: getattr(plots, n)(*a, **k))) for name, a, k, stem in calls]


def _figures(designs):
    for cid, d in designs.items():
        eq = d.get("equivalent") or {}
        yield f"loops {cid}", lambda d=d, cid=cid: plots.loop_plots(d, title=f"Case {cid}: loops broken at the actuator inputs")
        if eq.get("fits"):
            yield f"loes {cid}", lambda eq=eq, cid=cid: plots.loes_fit_plot(
                eq.get("fits") or {}, title=f"Case {cid} design: equivalent low-order systems", tau_limits=_tau_limits(eq))
    for stem, build in _index_builders():
        yield stem, build


def _saved(fig):
    """(PNG pixels, [(text, window extent)] of every visible non-empty Text drawn (multi-line ones too), mathtext
    strings parsed during the save)."""
    import matplotlib.mathtext
    from matplotlib.text import Text
    from PIL import Image

    seen, parses = [], []
    real_draw, real_parse = Text.draw, matplotlib.mathtext.MathTextParser._parse_cached

    def spy(self, renderer):
        if self.get_visible() and self.get_text().strip():
            seen.append(self)
        return real_draw(self, renderer)

    def parse(self, s, *a, **k):
        if s != "$10^{-1}$":     # (the save's check of its text memos draws this sample once per set of methods)
            parses.append(s)
        return real_parse(self, s, *a, **k)

    with tempfile.TemporaryDirectory() as tmp:
        Text.draw = spy
        matplotlib.mathtext.MathTextParser._parse_cached = parse
        try:
            png = plots.save_figure(fig, Path(tmp) / "f.png")[0]
        finally:
            Text.draw = real_draw
            matplotlib.mathtext.MathTextParser._parse_cached = real_parse
        pixels = np.asarray(Image.open(png).convert("RGB"))
    renderer = fig.canvas.get_renderer()
    return pixels, [(t, t.get_window_extent(renderer)) for t in seen], parses


def _overlap(a, b, slack=0.5) -> bool:
    return (min(a.x1, b.x1) - max(a.x0, b.x0) > slack) and (min(a.y1, b.y1) - max(a.y0, b.y0) > slack)


def _faults(fig, texts) -> list[str]:
    """Clipped texts, texts over texts, texts over an axes not their own (as tests/test_figure_layouts_plane)."""
    out = []
    W, H = fig.bbox.width, fig.bbox.height
    for t, bb in texts:
        if bb.x0 < -0.5 or bb.y0 < -0.5 or bb.x1 > W + 0.5 or bb.y1 > H + 0.5:
            out.append(f"clipped: {t.get_text()!r}")
    for (t1, b1), (t2, b2) in itertools.combinations(texts, 2):
        if _overlap(b1, b2):
            out.append(f"text over text: {t1.get_text()!r} / {t2.get_text()!r}")
    for t, bb in texts:
        for ax in fig.axes:
            if ax is not t.axes and _overlap(bb, ax.bbox):
                out.append(f"text over another axes: {t.get_text()!r}")
    return out


def _log_labels(fig):
    """Per log axis of ``fig``: (its major and minor labels at the ticks it has now, matplotlib's written out)."""
    out = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() != "log":
                continue
            for which, locs in (("major", axis.get_majorticklocs()), ("minor", axis.get_minorticklocs())):
                f = _plain_of(axis, which)
                if not locs.size:
                    continue
                assert type(f) is plots._PlainLogFormatter, (which, type(f))
                want = [_written_out(s) for s in _reference(axis, f).format_ticks(locs)]
                out.append((f.format_ticks(locs), want))
    return out


def test_every_log_axis_of_the_campaigns_figures_is_plain(designs, monkeypatch):
    moved, n_axes = {}, 0
    for name, build in _figures(designs):
        fig = build()
        px, texts, parses = _saved(fig)
        labels = _log_labels(fig)
        if not labels:                   # (the loop and LOES figures and the CAP charts have one; ladders of log quantities)
            assert name.startswith(("ladder-", "dutch-roll-")), name
            continue
        n_axes += len(labels)
        for got, want in labels:
            assert got == want, name
        assert parses == [], (name, sorted(set(parses))[:5])       # no mathtext parsed
        drawn = [t.get_text() for t, _ in texts]
        assert any(re.fullmatch(r"(\d×)?10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+", s) for s in drawn), name
        assert not any("$" in s for s in drawn), name
        with monkeypatch.context() as m:                          # the reference: matplotlib's mathtext labels
            m.setattr(plots, "_plain_log_labels", lambda *axes: None)
            ref = build()
            px_ref, texts_ref, parses_ref = _saved(ref)
        faults = _faults(fig, texts)
        if name.startswith(("loops", "loes")):
            assert faults == [], name
        else:     # (the index figures' labels of crowded cases touch on main too: none added)
            assert set(faults) <= set(_faults(ref, texts_ref)), name
        assert any(p.startswith("$\\mathdefault") for p in parses_ref), name   # (the reference parses its labels)
        assert px.shape == px_ref.shape, name
        assert sorted(_written_out(t.get_text()) if t.get_text().startswith("$") else t.get_text()
                      for t, _ in texts_ref) == sorted(drawn), name  # the same texts, written out
        moved[name] = float((np.abs(px.astype(int) - px_ref.astype(int)).sum(-1) > 0).mean())
    print("fraction of PNG pixels differing from mathtext labels: "
          + ", ".join(f"{k} {v:.4f}" for k, v in moved.items()))
    assert sum(k.startswith("loops") for k in moved) == 18 and sum(k.startswith("loes") for k in moved) >= 18
    assert any(k.startswith("cap-") for k in moved) and any(k.startswith("ladder-") for k in moved)
    assert max(moved.values()) <= MAX_MOVED, max(moved.items(), key=lambda kv: kv[1])
