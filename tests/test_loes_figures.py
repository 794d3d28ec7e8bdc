"""The LOES fit and pitch-bandwidth figures' fast paths against their reference paths, on all 18 bundled cases
designed as the campaign designs them (tests/conftest.py ``campaign_designs``), drawn as the report draws them
(tests/test_figure_layouts_freq.py ``_make``):

* the empty figure unpickled from one kept per shape and rcParams (``plots._new_subplots``,
  ``plots._COPIED_FIGURES``) against the figure and axes made anew: the same PNG and SVG bytes;
* the bandwidth chart's layout started at the margins the charts end with (``plots._BANDWIDTH_GUESS``) against
  its former guess (69.4, 0, 44.4, 37.5) px: the same bytes, measured once instead of twice;

The layout checks (nothing clipped, nothing overlapping, what main's figure says) are
tests/test_figure_layouts_freq.py's, on the same figures.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import matplotlib  # noqa: E402
import matplotlib.colors  # noqa: E402
import matplotlib.figure  # noqa: E402

from fbwhq import plots  # noqa: E402
from test_figure_layouts_freq import CASES, _make  # noqa: E402

KINDS = ("loes", "bandwidth")


@pytest.fixture(scope="module")
def designs(campaign_designs):
    assert list(campaign_designs) == CASES
    return campaign_designs


def _saved(fig, path) -> dict:
    return {p.suffix: p.read_bytes() for p in plots.save_figure(fig, path)}


def _bytes(kind, cid, d, tmp_path, monkeypatch, *, skeletons=True, guess=None) -> dict:
    with monkeypatch.context() as m:
        m.setattr(plots, "_COPIED_FIGURES", skeletons)
        if guess is not None:
            m.setattr(plots, "_BANDWIDTH_GUESS", guess)
        return _saved(_make(kind, cid, d), tmp_path / f"{cid}-{kind}.png")


@pytest.mark.parametrize("kind", KINDS)
def test_figures_from_the_kept_empty_figure_save_the_bytes_of_figures_made_anew(kind, designs, tmp_path,
                                                                                monkeypatch):
    plots._NEW_FIGURES.clear()
    for cid in CASES:
        ref = _bytes(kind, cid, designs[cid], tmp_path, monkeypatch, skeletons=False)
        for _ in range(2):      # (the first call makes and keeps the empty figure, the second only unpickles it)
            fast = _bytes(kind, cid, designs[cid], tmp_path, monkeypatch)
            assert fast.keys() == ref.keys() == {".png", ".svg"}
            assert fast == ref, cid
    assert plots._NEW_FIGURES, "the empty figures were not kept"


def test_bandwidth_layout_from_its_guess_lands_where_main_guess_landed(designs, tmp_path, monkeypatch):
    main_guess = (69.4, 0.0, 44.4, 37.5)      # bd199a7's first placement of the chart [px]
    measured = []
    orig = plots._decorations

    def counting(ax, measure, **kw):
        measured.append(ax)
        return orig(ax, measure, **kw)

    for cid in CASES:
        ref = _bytes("bandwidth", cid, designs[cid], tmp_path, monkeypatch, guess=main_guess)
        with monkeypatch.context() as m:
            m.setattr(plots, "_decorations", counting)
            measured.clear()
            fast = _bytes("bandwidth", cid, designs[cid], tmp_path, monkeypatch)
        assert fast == ref, cid
        assert len(measured) == 1, (cid, len(measured))    # measured once: it starts where it ends


def test_loes_curves_on_log_axes_are_the_fits_responses(designs):
    """The LOES figure's axes are all log in x (the scale set once per column) and draw the design JSON's Bode
    arrays, HOS and LOES, unchanged."""
    for cid in CASES:
        fig = _make("loes", cid, designs[cid])
        fits = {k: f for k, f in designs[cid]["equivalent"]["fits"].items() if isinstance(f, dict) and f.get("bode")}
        axs = np.asarray(fig.axes, dtype=object).reshape(2, len(fits))
        for j, f in enumerate(fits.values()):
            b = f["bode"]
            for ax, keys in ((axs[0, j], ("gain_hos_dB", "gain_loes_dB")),
                             (axs[1, j], ("phase_hos_deg", "phase_loes_deg"))):
                assert ax.get_xscale() == "log"
                lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid() in ("hos", "loes")}
                for gid, key in zip(("hos", "loes"), keys):
                    np.testing.assert_array_equal(lines[gid].get_xdata(), np.asarray(b["omega"], float))
                    np.testing.assert_array_equal(lines[gid].get_ydata(), np.asarray(b[key], float))


def test_kept_empty_figure_is_made_anew_under_other_rcparams_and_copies_are_independent():
    plots._NEW_FIGURES.clear()
    fig1, axs1 = plots._new_subplots((9.2, 6.4), 100, "constrained", 2, 2, sharex="col")
    axs1[0, 0].plot([1, 2], [3, 4])
    fig2, axs2 = plots._new_subplots((9.2, 6.4), 100, "constrained", 2, 2, sharex="col")
    assert fig2 is not fig1 and not axs2[0, 0].get_lines()           # a fresh copy, not the one drawn on
    assert isinstance(fig2.canvas, plots.FigureCanvasAgg)
    assert type(fig2.get_layout_engine()).__name__ == "ConstrainedLayoutEngine"
    for j in range(2):                                              # sharex="col": each column's two axes only
        assert axs2[0, j].get_shared_x_axes().joined(axs2[0, j], axs2[1, j])
        assert not axs2[0, j].get_shared_x_axes().joined(axs2[0, j], axs2[0, 1 - j])
        assert not axs2[0, j].xaxis.get_major_ticks(1)[0].label1.get_visible()   # the inner labels off
    axs2[0, 0].set_xlim(2.0, 5.0)
    assert axs2[1, 0].get_xlim() == (2.0, 5.0) and axs1[1, 0].get_xlim() != (2.0, 5.0)
    with matplotlib.rc_context({"axes.facecolor": "#eeeeee", "xtick.labelsize": 5.0}):
        fig3, axs3 = plots._new_subplots((9.2, 6.4), 100, "constrained", 2, 2, sharex="col")
        ref = matplotlib.figure.Figure(figsize=(9.2, 6.4)).subplots(2, 2, sharex="col")
    assert matplotlib.colors.to_hex(axs3[1, 1].get_facecolor()) == "#eeeeee"
    size = [a.xaxis.get_major_ticks(1)[0].label1.get_fontsize() for a in (axs3[1, 1], ref[1, 1])]
    assert size == [5.0, 5.0]
    fig4, axs4 = plots._new_subplots((9.2, 6.4), 100, "constrained", 2, 2, sharex="col")   # back under the defaults
    hexes = [matplotlib.colors.to_hex(c) for c in (axs4[1, 1].get_facecolor(), matplotlib.rcParams["axes.facecolor"])]
    assert hexes[0] == hexes[1] != "#eeeeee"
