"""Issue 16 (session 6): the pole-placement fast paths give the answers of their reference paths.

* ``place.nearest_pair`` skips the real-pair SLSQP search when the complex candidate of an oscillatory pair costs
  no more than ``2 y^2`` (no real pair can cost less); ``place._nearest_pair_reference`` always makes both: the
  same dict (roots, form, cost, active) on every two-root mode the bundled cases place, and on random pairs and
  regions (hypothesis);
* ``place_modes`` keeps its answers by the exact content of its inputs (the design places the same airframe and
  targets twice: the structured start gain, then the place method): against ``place._place_modes`` with the
  reference ``nearest``: the same K to the bit, poles, records, verdicts and notes; a hit is a copy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st_

from fbwhq import load_model
from fbwhq.synthesis import place as pl
from fbwhq.synthesis.targets import EffectiveBounds

from synthesis_support import level1_targets

CASES = ["1a", "1c", "1d", "1g", "2a", "2e", "2h"]


def _same_result(a, b):
    assert np.array_equal(a.K, b.K)
    assert np.array_equal(a.poles, b.poles)
    assert np.array_equal(a.eigenvalues, b.eigenvalues)
    assert a.pole_error == b.pole_error
    assert (a.ok, a.violations, a.margin_ok, a.margin_violations, a.notes) == \
        (b.ok, b.violations, b.margin_ok, b.margin_violations, b.notes)
    assert repr(a.records) == repr(b.records)


@pytest.mark.parametrize("case", CASES)
def test_place_modes_fast_paths_equal_reference_on_bundled_cases(case, monkeypatch):
    m = load_model(case)
    tg = level1_targets(m)[3]
    seen = []
    fast = pl.nearest_pair

    def spy(lams, b):
        r = fast(lams, b)
        seen.append((np.array(lams), b, r))
        return r

    monkeypatch.setattr(pl, "nearest_pair", spy)
    pl._PLACE_CACHE.clear()
    new = pl.place_modes(m.A, m.B, list(m.states), tg)
    ref = pl._place_modes(m.A, m.B, list(m.states), tg, nearest=pl._nearest_pair_reference)
    _same_result(new, ref)
    for lams, b, r in seen:  # every two-root target the fast path chose
        assert r == pl._nearest_pair_reference(lams, b)
    # a second call with the same content is a hit: the same answer, a copy (mutating it changes nothing stored)
    again = pl.place_modes(m.A.copy(), m.B.copy(), list(m.states), tg)
    _same_result(again, ref)
    assert again is not new and again.K is not new.K and again.records is not new.records
    again.K[...] = 0.0
    again.records.clear()
    _same_result(pl.place_modes(m.A, m.B, list(m.states), tg), ref)


def test_place_modes_memo_misses_on_other_content():
    m = load_model("2e")
    tg = level1_targets(m)[3]
    pl._PLACE_CACHE.clear()
    a = pl.place_modes(m.A, m.B, list(m.states), tg)
    tg2 = type(tg)(dict(tg.modes), margin=tg.margin, augmented_decay_min=tg.augmented_decay_min + 0.01)
    pl.place_modes(m.A, m.B, list(m.states), tg2)
    B2 = m.B.copy()
    B2[0, 0] = np.nextafter(B2[0, 0], np.inf)
    pl.place_modes(m.A, B2, list(m.states), tg)
    assert len(pl._PLACE_CACHE) == 3
    _same_result(a, pl._place_modes(m.A, m.B, list(m.states), tg))


def test_nearest_pair_skips_the_real_search_only_where_complex_wins(monkeypatch):
    """The bound is what saves the time: on 2e's short period the SLSQP search is not run, and a split pair
    (real roots) still runs it."""
    calls = []
    real = pl._nearest_real_pair
    monkeypatch.setattr(pl, "_nearest_real_pair", lambda lams, b: calls.append(1) or real(lams, b))
    b = EffectiveBounds(zeta_min=0.42, zeta_max=1.04, omega_n_min=1.18, omega_n_max=3.73)
    r = pl.nearest_pair([complex(-0.5, 2.0), complex(-0.5, -2.0)], b)
    assert r["form"] == "complex" and not calls
    r = pl.nearest_pair([complex(-0.2), complex(-6.0)], b)
    assert len(calls) == 1 and r == pl._nearest_pair_reference([complex(-0.2), complex(-6.0)], b)


# bounds as criteria specs give them (no bound of a spec lies below 1e-3; a zeta_max of 1e-308 overflows
# the candidate search of the reference and the fast path alike, a hypothesis find of the lead's merge)
_bound = st_.one_of(st_.none(), st_.just(0.0), st_.floats(1e-3, 3.0))


@settings(max_examples=40, deadline=None)
@given(x=st_.floats(-4.0, 1.0), y=st_.floats(0.0, 4.0), y_is_real=st_.booleans(), zmin=_bound, zmax=_bound,
       wmin=_bound, wmax=_bound, decay=_bound)
def test_nearest_pair_equals_reference_hypothesis(x, y, y_is_real, zmin, zmax, wmin, wmax, decay):
    if y_is_real:  # two real roots x and x - y
        lams = [complex(x), complex(x - y - 1e-3)]
    else:
        lams = [complex(x, y + 1e-3), complex(x, -y - 1e-3)]
    b = EffectiveBounds(zeta_min=zmin, zeta_max=zmax, omega_n_min=wmin, omega_n_max=wmax, zeta_omega_min=decay)
    fast, ref = pl.nearest_pair(lams, b), pl._nearest_pair_reference(lams, b)
    assert fast == ref
    if ref["roots"] is not None:
        assert math.isfinite(ref["cost"])
