"""Issue 16 (session 6, helper "checks"): the robustness samples' mode parameters computed for all samples at once.

``checks._mode_parameter_rows`` gives, row by row, the numbers of ``fbwhq.core.modes.mode_parameters`` bit for bit
(NaN for its None) and ``checks._root_order_small`` the order of ``fbwhq.core.modes._root_order`` (hypothesis,
with ties, coincident and split pairs, zero and tiny roots); ``checks._fast_levels`` gives the same levels and
eigenvalues with ``BATCHED_PARAMETERS`` on as off (the per-mode reference) on bundled designs' samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq.core.modes import _root_order, mode_parameters
from fbwhq.design import checks
from fbwhq.grading import _load_spec
from fbwhq.loops.robustness import uncertainty_from_model

from synthesis_support import designed_controller as _setup  # noqa: E402

_KEYS = ("omega_n", "zeta", "time_constant", "time_to_double")

_reals = st.one_of(st.floats(-50, 50, allow_nan=False, allow_infinity=False),
                   st.sampled_from([0.0, -0.0, 1e-9, -1e-9, 1e-300, -2.5, 2.5]))


def _same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


def _check_rows(lam):
    got = checks._mode_parameter_rows(lam)
    for j, row in enumerate(lam):
        ref = mode_parameters(row)
        assert bool(got["oscillatory"][j]) == ref["oscillatory"], row
        for k in _KEYS:
            r = np.nan if ref[k] is None else float(ref[k])
            assert _same(float(got[k][j]), r), (row, k, got[k][j], r)
        assert bool(got["decaying"][j]) == (ref["time_to_half"] is not None), row


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_reals, _reals, _reals, st.sampled_from(["pair", "real2", "same"])), min_size=1,
                max_size=12))
def test_mode_parameter_rows_equal_mode_parameters_for_two_roots(rows):
    lam = []
    for a, b, c, kind in rows:
        if kind == "pair":
            lam.append([complex(a, abs(b)), complex(a, -abs(b))])
        elif kind == "real2":
            lam.append(sorted([complex(a, 0.0), complex(c, 0.0)], key=lambda z: z.real))
        else:
            lam.append([complex(a, 1e-12 * b), complex(a, -1e-12 * b)])   # a pair split by round-off only
    _check_rows(np.array(lam, complex))


@settings(max_examples=200, deadline=None)
@given(st.lists(_reals, min_size=1, max_size=12))
def test_mode_parameter_rows_equal_mode_parameters_for_one_root(re):
    _check_rows(np.array([[complex(x, 0.0)] for x in re], complex))


@settings(max_examples=300, deadline=None)
@given(_reals, _reals, _reals, _reals, st.booleans())
def test_root_order_small_equals_root_order(a, b, c, d, same_real):
    w = np.array([complex(a, b), complex(a if same_real else c, d), complex(c, -d)])
    for idx in ([0], [1], [0, 1], [1, 0], [1, 2], [2, 0], [0, 1, 2]):
        assert checks._root_order_small(w, idx) == _root_order(w, idx)


@pytest.fixture(scope="module")
def designs():
    return {"2e-lqr": _setup("2e", "lqr"), "1d-structured": _setup("1d", "structured", variants=((True, True),)),
            "1a-place": _setup("1a", "place")}


@pytest.mark.parametrize("name,rel", [("2e-lqr", 0.6), ("1d-structured", 0.4), ("1a-place", 0.5)])
def test_fast_levels_with_batched_parameters_equal_the_per_mode_parameters(designs, name, rel, monkeypatch):
    m, spec, cls, cat, lim, ctl = designs[name]
    spec_obj = _load_spec(spec)
    A, B, _ = uncertainty_from_model(m, rel=rel).sample(40, seed=11)
    items = []
    for i in range(len(A)):
        pm = m.replace(A=A[i], B=B[i])
        lp, _ = checks.aircraft_loop(pm, ctl, lim)
        items.append((i, lp.closed_loop(), list(lp.states), m, pm.A))
    eigs = checks._eig_stack(np.array([it[1] for it in items]))
    items = [it + (eigs[it[0]],) for it in items if eigs[it[0]] is not None]
    got = checks._fast_levels(spec_obj, cls, cat, items)
    monkeypatch.setattr(checks, "BATCHED_PARAMETERS", False)
    ref = checks._fast_levels(spec_obj, cls, cat, items)
    assert got[0] == ref[0] and got[2] == ref[2]
    assert [list(v) for v in got[0].values()] == [list(v) for v in ref[0].values()]
    assert got[1].keys() == ref[1].keys() and all(np.array_equal(got[1][k], ref[1][k]) for k in ref[1])
    assert len({v for lv in ref[0].values() for v in lv.values()}) > 1   # not vacuous
