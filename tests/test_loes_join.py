"""The screened join test of the LOES starts (issue 16, session 6, helper "loes") against the full test.

``loes._JOIN_SCREEN``: before a start's iterate is compared with every point earlier starts passed through
(``loes._JOIN``: every parameter within ``JOIN_RTOL`` of the point, at no lower cost), the points are screened by
the first parameter; the decisions must be those of the full test (``_JOIN_SCREEN = False``, the reference), by
hypothesis on random paths and on the pilot loops of bundled cases (the same fits to the bit). The looser rule the
helper measured (segments between iterates, 0.02) was not taken (``loes.JOIN_RTOL``'s comment). No timings here:
benchmarks/results/command-path.md.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import linalg

from fbwhq import equivalent, loes
from fbwhq.model import load_model
from fbwhq.synthesis.command import design_command_path
from fbwhq.synthesis.contract import state_feedback


def _lqr_controller(m):
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    return state_feedback(m.B.T @ P, m.states, m.inputs)


def test_the_join_tolerance_is_the_session5_one():
    assert (loes.JOIN_RTOL, loes.JOIN_FLOOR) == (1.0e-2, 1.0e-2)


class _R(dict):
    __getattr__ = dict.__getitem__


def _decision(path, x, c):
    try:
        path.callback(join=True)(_R(x=x, cost=c / 2))
    except StopIteration:
        return True
    return False


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(1, 4))
def test_screened_join_test_decides_as_the_full_test(seed, n_par):
    # _JOIN_SCREEN (points screened by the first parameter) against every point tested in every parameter: the
    # same decision for iterates on, near and away from the earlier starts' points
    ref = {}
    for screen in (False, True):
        loes._JOIN_SCREEN = screen
        try:
            r = np.random.default_rng(seed)
            path = loes._Path(n_par)
            for _ in range(3):                                   # three earlier starts of 2-6 iterates
                k = int(r.integers(2, 7))
                X = np.cumsum(r.normal(0, 1, (k, n_par)), axis=0) * r.choice([0.01, 1.0, 30.0])
                cost = np.sort(r.random(k))[::-1] * 10
                cb = path.callback(join=False)
                for xi, ci in zip(X[:-1], cost[:-1]):
                    cb(_R(x=xi, cost=ci / 2))
                path.add(cb, X[-1], cost[-1])
            out = []
            for _ in range(40):
                i = int(r.integers(0, len(path.P)))
                x = path.P[i] + r.normal(0, 1, n_par) * r.choice([0, 1e-3, 0.005, 0.02, 1])
                out.append(_decision(path, x, float(r.random() * 12)))
            ref[screen] = out
        finally:
            loes._JOIN_SCREEN = True
    assert ref[True] == ref[False]
    _SEEN.update(ref[True])


_SEEN: set = set()


def test_the_screen_comparison_saw_both_decisions():
    # runs after the hypothesis test above (file order): its iterates were joined and not joined
    assert _SEEN == {True, False}


@pytest.mark.parametrize("case", ("1d", "2e"))
def test_screened_join_gives_the_same_fits_to_the_bit(case, monkeypatch):
    m = load_model(case)
    pm = design_command_path(m, _lqr_controller(m)).pilot_model(m)
    out = {}
    for screen in (False, True):
        monkeypatch.setattr(loes, "_JOIN_SCREEN", screen)
        equivalent.clear_caches()
        out[screen] = equivalent.equivalent_fits(pm)
    equivalent.clear_caches()
    seen = 0
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = out[False][k], out[True][k]
        assert type(a) is type(b)
        if not isinstance(a, loes.LoesFit):
            assert a == b
            continue
        seen += 1
        assert (a.form, a.starts, a.mismatch) == (b.form, b.starts, b.mismatch), k
        for p, v in a.params.items():
            assert np.array_equal(v, b.params[p], equal_nan=True), (k, p)
        for ch in a.loes:
            assert np.array_equal(a.loes[ch], b.loes[ch]), (k, ch)
    assert seen >= 2
