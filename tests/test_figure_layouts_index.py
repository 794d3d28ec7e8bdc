"""The fixed layout of the index's across-case figures (issue 16, session 8: ``plots._one_axes_layout``, laid out
once by ``plots._grid_layout`` from the texts the axes draws, the caption, legend and labels given room as
constrained layout gives it) against the reference path (``plots._FIXED_LAYOUTS = False``: constrained layout,
run before the labels are placed and once more where they reach outside the axes, as on main at 0b668c0): the
six level ladders, the Dutch-roll planes and the CAP charts, as ``report.build._index_figures`` makes them
for the campaign (``fbwhq report --all``: every bundled model) and for the seed's 18 cases (``--seed``).

What must hold for each figure (the picture says the same; bytes may change), as in
tests/test_figure_layouts_plane.py:
* nothing clipped (every text drawn inside the figure), no text over another text or over an axes not its own,
  beyond what the reference has (crowded cases' names, rotated, and point labels with their leader lines touch
  on main too);
* the same texts drawn, the same axis ranges and tick labels, the axes where the reference puts it (to 0.5 px);
* few pixels moved: the fraction of differing PNG pixels against the reference is printed and bounded.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from test_figure_layouts_plane import _ticks  # noqa: E402  (view limits and the ticks drawn)
from test_plain_log_labels import _faults, _index_builders, _saved  # noqa: E402

from fbwhq import plots  # noqa: E402

#: Largest fraction of PNG pixels allowed to differ from the reference (seen: none; the layout's arithmetic is
#: constrained layout's): a layout gone wrong moves most pixels.
MAX_MOVED = 0.02


@pytest.mark.parametrize("kind", [None, "cases"])
def test_index_figures_keep_the_picture(kind, monkeypatch):
    moved, known = {}, {}
    builders = _index_builders(kind)
    for name, build in builders:
        new = build()
        assert new.get_layout_engine() is None, name                # laid out by _one_axes_layout
        px_new, t_new, _ = _saved(new)
        with monkeypatch.context() as m:
            m.setattr(plots, "_FIXED_LAYOUTS", False)
            ref = build()
            assert ref.get_layout_engine() is not None, name       # (constrained layout, then frozen)
            px_ref, t_ref, _ = _saved(ref)
        assert len(t_new) >= 15, name                              # the spy sees the texts
        f_new, f_ref = _faults(new, t_new), _faults(ref, t_ref)
        assert set(f_new) <= set(f_ref), (name, sorted(set(f_new) - set(f_ref)))
        if f_ref:
            known[name] = len(f_ref)
        assert sorted(t.get_text() for t, _ in t_new) == sorted(t.get_text() for t, _ in t_ref), name
        assert _ticks(new) == _ticks(ref), name
        for a_new, a_ref in zip(new.axes, ref.axes):
            assert np.allclose(a_new.bbox.bounds, a_ref.bbox.bounds, atol=0.5), (name, a_new.bbox, a_ref.bbox)
        cap_new, cap_ref = new._supxlabel, ref._supxlabel
        assert np.allclose(cap_new.get_window_extent().bounds, cap_ref.get_window_extent().bounds, atol=0.5), name
        assert px_new.shape == px_ref.shape, name
        moved[name] = float((np.abs(px_new.astype(int) - px_ref.astype(int)).sum(-1) > 0).mean())
    print(f"{kind or 'all'}: fraction of PNG pixels differing from constrained layout: "
          + ", ".join(f"{k} {v:.4f}" for k, v in moved.items()))
    print("texts touching on main and here (crowded cases): " + "; ".join(f"{k}: {v}" for k, v in known.items()))
    assert sum(k.startswith("ladder-") for k in moved) == 6
    assert any(k.startswith("dutch-roll-") for k in moved) and any(k.startswith("cap-") for k in moved)
    assert max(moved.values()) <= MAX_MOVED, max(moved.items(), key=lambda kv: kv[1])


def test_the_fault_checks_see_faults():
    """The checks above can fail: the caption moved onto the axes' tick labels, a ladder's boundary label off
    the figure."""
    (name, build), *_ = [b for b in _index_builders("cases") if b[0] == "ladder-dutch-roll"]
    fig = build()
    _, texts, _ = _saved(fig)
    base = set(_faults(fig, texts))
    fig._supxlabel.set_y(fig.axes[0].get_position().y0 - 0.02)
    label = fig.axes[0].texts[-1]            # a boundary label (offset points from its line's end)
    label.xyann = (3000.0, 0.0)
    _, texts, _ = _saved(fig)
    faults = set(_faults(fig, texts)) - base
    assert any(f.startswith("text over text") for f in faults), faults
    assert any(f.startswith("clipped") for f in faults), faults
