"""Issue 16: the synthesis fast paths give the answers of their reference paths.

* the Riccati gain of the LQR weight search (``lqr._care_gain``: ``scipy.linalg.solve_continuous_are`` and
  ``numpy.linalg.solve``, what python-control's ``care`` runs without slycot) against ``control.lqr``;
* the weight search that solves each weight set once (``lqr_design``) against the search that re-solves every
  visit with ``control.lqr`` (``lqr._lqr_design_reference``): the same K (<= 1e-9 relative), verdicts,
  violations, multipliers, history and effort, on bundled cases with both input scales the design uses
  (20 deg: the structured start; the case's deflection limits: the ``lqr`` method);
* the start gains of the structured SQP computed once per content (``structured._start_gain``) against
  ``place_modes`` / ``lqr_design`` called directly, and ``structured_design`` from the memo against
  ``structured_design`` given those gains explicitly; the memo key separates different targets
  (hypothesis);
* the structured answer's verdict, taken from the SQP attempt that produced it, against ``satisfied``
  recomputed on the answer, with the closed-loop eigenvalues re-verified by numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st_

from fbwhq import load_model
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.synthesis import lqr as lq
from fbwhq.synthesis import structured as st
from fbwhq.synthesis.contract import DEFAULT_DEFLECTION, input_limits
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
from fbwhq.synthesis.place import place_modes
from fbwhq.synthesis.targets import DesignTargets, ModeTarget, satisfied

LQR_CASES = ["1a", "1g", "2a", "2e"]


def _problem(case, margin=0.2):
    m = load_model(case)
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = targets_from_spec(spec, cls, cat, 1, margin=margin, **oli)
    return m, tg


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("case", ["1a", "2e", "1g"])
def test_care_gain_equals_control_lqr(case):
    control = pytest.importorskip("control")
    m, _ = _problem(case)
    A, B = np.asarray(m.A, float), np.asarray(m.B, float)
    xm = lq.default_state_max(list(m.states), m.condition.speed)
    R = np.eye(B.shape[1]) / math.radians(20) ** 2
    for rho in (1e-6, 1e-3, 1.0, 1e3):
        Q = rho * np.diag([1.0 / xm[s] ** 2 for s in m.states])
        K_ref = np.asarray(control.lqr(A, B, Q, R)[0], float)
        K = lq._care_gain(A, B, Q, R)
        assert _rel(K, K_ref) <= 1e-9, (case, rho)
        # re-verified with numpy: the gain stabilises the loop
        assert np.max(np.linalg.eigvals(A - B @ K).real) < 0


@pytest.mark.parametrize("case", LQR_CASES)
def test_lqr_search_equals_reference_search(case):
    m, tg = _problem(case)
    lim = input_limits(m)
    for input_max in (math.radians(20), lim.get("deflection_by_input") or DEFAULT_DEFLECTION):
        kw = {"inputs": list(m.inputs), "speed": m.condition.speed, "input_max": input_max}
        ref = lq._lqr_design_reference(m.A, m.B, list(m.states), tg, **kw)
        new = lq.lqr_design(m.A, m.B, list(m.states), tg, **kw)
        assert _rel(new.K, ref.K) <= 1e-9
        assert (new.ok, new.violations, new.margin_ok) == (ref.ok, ref.violations, ref.margin_ok)
        assert new.rho == ref.rho and new.history == ref.history and new.notes == ref.notes
        assert new.effort == ref.effort
        np.testing.assert_allclose(new.eigenvalues, np.linalg.eigvals(m.A - m.B @ new.K), rtol=1e-12, atol=1e-12)
        # the search revisits weight sets (that is what the memo saves): not every visit is a new set
        assert len({tuple(h[0].values()) for h in ref.history}) < len(ref.history)


def test_lqr_search_that_never_meets_targets_equals_reference():
    # an unreachable roll target (time constant far below what 20 deg of aileron can give with 2 rounds)
    m, _ = _problem("1a")
    tg = DesignTargets({"roll": ModeTarget(real_max=-200.0)}, margin=0.0)
    kw = {"inputs": list(m.inputs), "speed": m.condition.speed, "max_grow": 2}
    ref = lq._lqr_design_reference(m.A, m.B, list(m.states), tg, **kw)
    new = lq.lqr_design(m.A, m.B, list(m.states), tg, **kw)
    assert not ref.ok and ref.notes
    assert _rel(new.K, ref.K) <= 1e-9
    assert (new.ok, new.violations, new.margin_ok, new.rho, new.history, new.notes) == \
        (ref.ok, ref.violations, ref.margin_ok, ref.rho, ref.history, ref.notes)


@pytest.mark.parametrize("case", ["2e", "1a"])
def test_start_gains_memo_equals_direct_calls(case):
    m, tg = _problem(case)
    A, B, states, inputs, V = m.A, m.B, list(m.states), list(m.inputs), m.condition.speed
    st._START_CACHE.clear()
    K_place = place_modes(A, B, states, tg).K
    K_lqr = lq.lqr_design(A, B, states, tg, inputs=inputs, speed=V, demand=False).K
    for _ in range(2):  # a miss, then a hit
        assert np.array_equal(st._start_gain("place", A, B, states, tg, inputs, V), K_place)
        assert np.array_equal(st._start_gain("lqr", A, B, states, tg, inputs, V), K_lqr)
    assert len(st._START_CACHE) == 2
    # a copy is returned: changing it does not change the memo
    st._start_gain("lqr", A, B, states, tg, inputs, V)[:] = 0.0
    assert np.array_equal(st._start_gain("lqr", A, B, states, tg, inputs, V), K_lqr)
    # other targets, another model: misses
    tg2, _ = targets_from_spec(load_spec("mil-f-8785c"), *resolve_class_category(m, None, None), 1, margin=0.1,
                               **open_loop_inputs(m, load_spec("mil-f-8785c"), *resolve_class_category(m, None, None))[1])
    st._start_gain("lqr", A, B, states, tg2, inputs, V)
    st._start_gain("lqr", A * (1 + 1e-15), B, states, tg, inputs, V)
    assert len(st._START_CACHE) == 4
    with pytest.raises(ValueError, match="method = 'nope'"):
        st._start_gain("nope", A, B, states, tg, inputs, V)


def test_structured_design_from_memo_equals_explicit_starts():
    m, tg = _problem("2e")
    A, B, states, inputs, V = m.A, m.B, list(m.states), list(m.inputs), m.condition.speed
    initial = {"place": place_modes(A, B, states, tg).K,
               "lqr": lq._lqr_design_reference(A, B, states, tg, inputs=inputs, speed=V, demand=False).K}
    ref = st.structured_design(A, B, states, tg, inputs=inputs, speed=V, washout_tau=2.0, initial=initial)
    st._START_CACHE.clear()
    st.structured_design(A, B, states, tg, inputs=inputs, speed=V)  # fills the memo (washout 1 s)
    assert len(st._START_CACHE) == 2
    new = st.structured_design(A, B, states, tg, inputs=inputs, speed=V, washout_tau=2.0)  # from the memo
    assert len(st._START_CACHE) == 2
    assert list(new.gains) == list(ref.gains)
    assert _rel(list(new.gains.values()), list(ref.gains.values())) <= 1e-9
    assert (new.ok, new.violations, new.margin_ok, new.start, new.status) == \
        (ref.ok, ref.violations, ref.margin_ok, ref.start, ref.status)
    assert new.starts == ref.starts and new.notes == ref.notes


@pytest.mark.parametrize("case", ["1d", "2g"])
def test_structured_verdict_from_attempt_equals_satisfied_on_answer(case):
    m, tg = _problem(case)
    r = st.structured_design(m.A, m.B, list(m.states), tg, inputs=list(m.inputs), speed=m.condition.speed)
    ok, viol = satisfied(r.A_cl, r.state_names, tg)
    assert (r.ok, r.violations) == (ok, viol)
    lam = np.linalg.eigvals(r.A_cl)
    np.testing.assert_allclose(np.sort_complex(r.eigenvalues), np.sort_complex(lam), rtol=1e-12, atol=1e-12)
    if r.ok:
        assert np.max(lam.real) < 0


_pos = st_.one_of(st_.none(), st_.sampled_from([0.0, 0.3, 0.35, 1.0]), st_.floats(0.0, 5.0))
_real = st_.one_of(st_.none(), st_.sampled_from([-1.0, -0.5, 0.0]), st_.floats(-5.0, 5.0))


@settings(max_examples=200, deadline=None)
@given(st_.dictionaries(st_.sampled_from(["phugoid", "short_period", "dutch_roll", "roll", "spiral"]),
                        st_.tuples(_pos, _pos, _real), max_size=3),
       st_.dictionaries(st_.sampled_from(["phugoid", "short_period", "dutch_roll", "roll", "spiral"]),
                        st_.tuples(_pos, _pos, _real), max_size=3),
       st_.sampled_from([0.05, 0.1]), st_.sampled_from([0.05, 0.1]))
def test_targets_key_equal_exactly_when_targets_equal(a, b, ma, mb):
    def make(d, mg):
        return DesignTargets({k: ModeTarget(zeta_min=z, omega_n_min=w, real_max=r) for k, (z, w, r) in d.items()},
                             margin=mg)
    ta, tb = make(a, ma), make(b, mb)
    assert (st._targets_key(ta) == st._targets_key(tb)) == (ta == tb)
    hash(st._targets_key(ta))


def test_start_gains_memo_is_bounded_least_recently_used_first(monkeypatch):
    m, tg = _problem("2e")
    monkeypatch.setattr(st, "START_CACHE_SIZE", 2)
    st._START_CACHE.clear()
    args = (m.B, list(m.states), tg, list(m.inputs), m.condition.speed)
    A1, A2, A3 = m.A, m.A * (1 + 1e-15), m.A * (1 - 1e-15)
    st._start_gain("place", A1, *args)
    st._start_gain("place", A2, *args)
    st._start_gain("place", A1, *args)  # a hit: A1 becomes the most recently used
    st._start_gain("place", A3, *args)  # evicts A2
    keys = [k[2] for k in st._START_CACHE]
    assert keys == [np.asarray(A1, float).tobytes(), np.asarray(A3, float).tobytes()]


@settings(max_examples=60, deadline=None)
@given(st_.integers(0, 2 ** 32 - 1), st_.integers(2, 6), st_.integers(1, 3))
def test_care_gain_equals_control_lqr_on_random_systems(seed, n, m_in):
    control = pytest.importorskip("control")
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m_in))
    Q = np.diag(10.0 ** rng.uniform(-4, 2, n))
    R = np.diag(10.0 ** rng.uniform(-2, 2, m_in))
    try:
        K_ref = np.asarray(control.lqr(A, B, Q, R)[0], float)
    except Exception as err:  # noqa: BLE001 -- then the fast path must fail the same way
        with pytest.raises(type(err)):
            lq._care_gain(A, B, Q, R)
        return
    K = lq._care_gain(A, B, Q, R)
    assert _rel(K, K_ref) <= 1e-9
    assert np.max(np.linalg.eigvals(A - B @ K).real) < 0  # re-verified: the stabilising solution
