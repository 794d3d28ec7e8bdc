"""Session-6 join rule of the LOES starts (issue 16, helper "loes") against the session-5 rule.

``loes._JOIN_SEGMENTS`` with ``JOIN_RTOL = loes.JOIN_RTOL_SEGMENTS`` (0.02; an option, off by default): a start is also stopped where it comes near the straight segment
between two consecutive iterates of an earlier start (at no lower cost than the segment's later end). The
session-5 rule (points only, ``JOIN_RTOL = 0.01``) is the reference: on the pilot loops of bundled cases the fits
are the same to the bit (the same start wins), with no more residual evaluations. The segment test itself is
checked on constructed paths and by hypothesis (every point of a segment is joined; a point outside the
segment's box widened by the tolerance is not). No timings here: benchmarks/results/command-path.md.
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

CASES = ("2e", "1b")


def _lqr_controller(m):
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    return state_feedback(m.B.T @ P, m.states, m.inputs)


@pytest.fixture(autouse=True)
def _segments(monkeypatch):
    """The session-6 option on (the default is the session-5 rule)."""
    monkeypatch.setattr(loes, "_JOIN_SEGMENTS", True)
    monkeypatch.setattr(loes, "JOIN_RTOL", loes.JOIN_RTOL_SEGMENTS)


_DEFAULTS = (loes._JOIN_SEGMENTS, loes.JOIN_RTOL)   # as imported, before any test sets them


def test_the_default_is_the_session5_rule():
    assert _DEFAULTS == (False, 1.0e-2)


def _fits(pm, monkeypatch, session5):
    from scipy import optimize

    if session5:
        monkeypatch.setattr(loes, "_JOIN_SEGMENTS", False)
        monkeypatch.setattr(loes, "JOIN_RTOL", 1.0e-2)
    else:
        monkeypatch.setattr(loes, "_JOIN_SEGMENTS", True)
        monkeypatch.setattr(loes, "JOIN_RTOL", loes.JOIN_RTOL_SEGMENTS)
    real, n = optimize.least_squares, [0]

    def spy(fun, *a, **k):
        def f(*x):
            n[0] += 1
            return fun(*x)
        return real(f, *a, **k)
    monkeypatch.setattr(optimize, "least_squares", spy)
    equivalent.clear_caches()
    try:
        return equivalent.equivalent_fits(pm), n[0]
    finally:
        equivalent.clear_caches()
        monkeypatch.undo()


@pytest.mark.parametrize("case", CASES)
def test_segment_join_gives_the_session5_fits_to_the_bit(case, monkeypatch):
    m = load_model(case)
    pm = design_command_path(m, _lqr_controller(m)).pilot_model(m)
    ref, n_ref = _fits(pm, monkeypatch, True)
    new, n_new = _fits(pm, monkeypatch, False)
    assert n_new < n_ref, (n_new, n_ref)              # the segments stop starts the points did not
    print(case, 'residual evaluations, session-5 rule / now:', n_ref, n_new)
    seen = 0
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = ref[k], new[k]
        assert type(a) is type(b)
        if not isinstance(a, loes.LoesFit):
            assert a == b
            continue
        seen += 1
        assert (a.form, a.starts, a.mismatch) == (b.form, b.starts, b.mismatch), k
        assert a.params.keys() == b.params.keys()
        for p, v in a.params.items():
            assert np.array_equal(v, b.params[p], equal_nan=True), (k, p, v, b.params[p])
        for ch in a.loes:
            assert np.array_equal(a.loes[ch], b.loes[ch]), (k, ch)
    assert seen >= 2


class _R(dict):
    __getattr__ = dict.__getitem__


def _path_with_segment(a, b, cost_a, cost_b):
    path = loes._Path(len(a))

    def cb0():
        cb = path.callback(join=False)
        cb(_R(x=np.asarray(a, float), cost=cost_a / 2))
        return cb
    cb = cb0()
    path.add(cb, np.asarray(b, float), cost_b)
    return path


def test_a_start_crossing_an_earlier_path_between_two_iterates_is_stopped():
    path = _path_with_segment([1.0, 1.0], [3.0, 5.0], 10.0, 4.0)
    mid = np.array([2.0, 3.0])         # on the segment, 50 % and more away from both ends
    for P in path.P:
        assert (np.abs(mid - P) > loes.JOIN_RTOL * np.maximum(np.abs(P), loes.JOIN_FLOOR)).any()
    cb = path.callback(join=True)
    cb(_R(x=mid, cost=1.0))                              # f.f = 2 < 4, the segment's lower end: not stopped
    cb(_R(x=mid + [0.0, 0.5], cost=3.0))                 # beside the segment: not stopped
    with pytest.raises(StopIteration):
        cb(_R(x=mid * (1 + 0.5 * loes.JOIN_RTOL), cost=2.5))


def test_without_segments_the_same_crossing_is_not_stopped(monkeypatch):
    monkeypatch.setattr(loes, "_JOIN_SEGMENTS", False)
    path = _path_with_segment([1.0, 1.0], [3.0, 5.0], 10.0, 4.0)
    path.callback(join=True)(_R(x=np.array([2.0, 3.0]), cost=2.5))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3), st.lists(st.floats(-50, 50), min_size=3, max_size=3),
       st.floats(0.0, 1.0), st.integers(0, 2), st.floats(1.001, 3.0))
def test_segment_join_invariants(a, b, t, k, far):
    a, b = np.array(a), np.array(b)
    path = _path_with_segment(a, b, 10.0, 4.0)
    cb = path.callback(join=True)
    x = a + t * (b - a)
    with pytest.raises(StopIteration):                   # every point of the segment, at no lower cost
        cb(_R(x=x, cost=2.0))
    # one parameter outside the segment's box widened by the tolerance (of the smaller end): never joined
    T = loes.JOIN_RTOL * max(min(abs(a[k]), abs(b[k])), loes.JOIN_FLOOR)
    Tp = loes.JOIN_RTOL * np.maximum(np.abs(path.P[:, k]), loes.JOIN_FLOOR).max()
    y = x.copy()
    y[k] = max(a[k], b[k]) + far * max(T, Tp) + 1e-9
    cb(_R(x=y, cost=2.0))


def _decision(path, x, c):
    try:
        path.callback(join=True)(_R(x=x, cost=c / 2))
    except StopIteration:
        return True
    return False


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(1, 4), st.booleans())
def test_screened_join_test_decides_as_the_full_test(seed, n_par, segments):
    # _JOIN_SCREEN (rows screened by the first parameter) against every row tested in every parameter: the same
    # decision for iterates on, near and away from the earlier starts' points and segments
    ref = {}
    old_seg = loes._JOIN_SEGMENTS
    for screen in (False, True):
        loes._JOIN_SCREEN = screen
        try:
            loes._JOIN_SEGMENTS = segments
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
                j = min(i + 1, len(path.P) - 1)
                t = r.random()
                x = path.P[i] + t * (path.P[j] - path.P[i]) + r.normal(0, 1, n_par) * r.choice([0, 1e-3, 0.02, 1])
                out.append(_decision(path, x, float(r.random() * 12)))
            ref[screen] = out
        finally:
            loes._JOIN_SCREEN = True
            loes._JOIN_SEGMENTS = old_seg
    assert ref[True] == ref[False]
    _SEEN.update(ref[True])


_SEEN: set = set()


def test_the_screen_comparison_saw_both_decisions():
    # runs after the hypothesis test above (file order): its iterates were joined and not joined
    assert _SEEN == {True, False}


@pytest.mark.parametrize("case", ("1d",))
def test_screened_join_gives_the_same_fits_to_the_bit(case, monkeypatch):
    m = load_model(case)
    pm = design_command_path(m, _lqr_controller(m)).pilot_model(m)
    out = {}
    for screen in (False, True):
        monkeypatch.setattr(loes, "_JOIN_SCREEN", screen)
        equivalent.clear_caches()
        out[screen] = equivalent.equivalent_fits(pm)
    equivalent.clear_caches()
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = out[False][k], out[True][k]
        assert type(a) is type(b)
        if isinstance(a, loes.LoesFit):
            assert (a.form, a.starts, a.mismatch) == (b.form, b.starts, b.mismatch), k
            for p, v in a.params.items():
                assert np.array_equal(v, b.params[p], equal_nan=True), (k, p)


def test_a_segment_nearly_flat_in_a_parameter_joins_without_a_warning():
    import warnings

    # the second parameter moves by a subnormal step along the segment: t = (E +- T) / D overflows to +-inf
    path = _path_with_segment([1.0, 0.0], [5.0, 1e-310], 10.0, 4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(StopIteration):
            path.callback(join=True)(_R(x=np.array([3.0, 0.0]), cost=2.5))
        path.callback(join=True)(_R(x=np.array([3.0, 0.5]), cost=2.5))      # 0.5 off in the flat parameter
