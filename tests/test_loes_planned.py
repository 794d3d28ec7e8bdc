"""Session-6 planned residual / Jacobian and start ranking of the LOES fits (issue 16, helper "loes") against
their reference paths, bit for bit.

* ``loes._problem``'s ``resid_fast`` / ``jac`` (``_PLANNED``: a plan of factors, keys and columns made once per
  problem) against ``resid_fast_ref`` / ``jac_ref`` (session 5), for every form, random parameters and data,
  joint fits with renamed and fixed parameters (hypothesis): the same bytes;
* ``_unwrap_planned`` against ``_unwrap`` (hypothesis, phases with and without steps beyond pi);
* whole fits on bundled-case pilot loops with ``_PLANNED`` on and off (the starts ranked by ``np.argsort``
  against the list sort): the same parameters and mismatch to the bit.
No timings here: benchmarks/results/command-path.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import linalg

from fbwhq import equivalent, loes
from fbwhq.model import load_model
from fbwhq.synthesis.command import design_command_path
from fbwhq.synthesis.contract import state_feedback


def _point(form, u):
    f = loes.FORMS[form]
    return np.array([lo + (hi - lo) * (1e-6 + (1 - 2e-6) * x) for (lo, hi), x in zip(f.bounds, u)])


def _data(form, rng, w):
    f = loes.FORMS[form]
    p = dict(zip(f.params, _point(form, rng.random(len(f.params)))))
    p["K"] = 1.7
    h = loes.loes_response(form, p, w) * (1 + 0.2 * rng.standard_normal(w.size)) + 1e-3
    return h


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(loes.FORMS)), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_planned_residual_and_jacobian_are_the_reference_bit_for_bit(form, seed, fix_one):
    rng = np.random.default_rng(seed)
    w = loes.default_frequencies(40, 0.1, 10.0)
    f = loes.FORMS[form]
    fixed = {f.params[-1]: 0.05} if fix_one else {}
    prob = loes._problem([("y", form, "K", {})], {"y": (w, _data(form, rng, w))}, fixed, loes.PHASE_WEIGHT)
    x = _point(form, rng.random(len(f.params)))[[f.params.index(n) for n in prob["names"]]]
    for signs in ((1.0,), (-1.0,)):
        assert prob["resid_fast"](x, signs).tobytes() == prob["resid_fast_ref"](x, signs).tobytes()
        assert prob["jac"](x, signs).tobytes() == prob["jac_ref"](x, signs).tobytes()


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.booleans())
def test_planned_joint_fit_problem_is_the_reference_bit_for_bit(seed, same_delay):
    # the joint q / nz problem of fit_pitch_nz: shared short-period keys, the nz delay renamed (or shared)
    rng = np.random.default_rng(seed)
    w = loes.default_frequencies(30, 0.1, 10.0)
    models = [("q", "pitch", "K", {}), ("nz", "nz", "K_n", {} if same_delay else {"tau": "tau_n"})]
    data = {"q": (w, _data("pitch", rng, w)), "nz": (w, _data("nz", rng, w))}
    prob = loes._problem(models, data, {}, loes.PHASE_WEIGHT)
    lo, hi = prob["lo"], prob["hi"]
    x = lo + (hi - lo) * (1e-6 + (1 - 2e-6) * rng.random(lo.size))
    for signs in ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)):
        assert prob["resid_fast"](x, signs).tobytes() == prob["resid_fast_ref"](x, signs).tobytes()
        assert prob["jac"](x, signs).tobytes() == prob["jac_ref"](x, signs).tobytes()


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=40), st.floats(0.0, 4.0))
def test_unwrap_planned_is_unwrap(steps, jump):
    p = np.cumsum(np.array(steps) * (jump if jump > 1 else 1.0))
    p = np.mod(p + math.pi, 2 * math.pi) - math.pi      # wrapped: steps beyond pi where the phase wraps
    assert loes._unwrap_planned(p).tobytes() == loes._unwrap(p).tobytes()
    q = np.array(steps) * 0.5                            # every step below pi: the shortcut
    assert loes._unwrap_planned(q).tobytes() == loes._unwrap(q).tobytes()


def _lqr_controller(m):
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    return state_feedback(m.B.T @ P, m.states, m.inputs)


@pytest.mark.parametrize("case", ("2e", "1d"))
def test_planned_fits_are_the_reference_fits_bit_for_bit(case, monkeypatch):
    m = load_model(case)
    pm = design_command_path(m, _lqr_controller(m)).pilot_model(m)
    out = {}
    for planned in (False, True):
        monkeypatch.setattr(loes, "_PLANNED", planned)
        equivalent.clear_caches()
        out[planned] = equivalent.equivalent_fits(pm)
    equivalent.clear_caches()
    n = 0
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = out[False][k], out[True][k]
        assert type(a) is type(b)
        if isinstance(a, loes.LoesFit):
            n += 1
            assert (a.form, a.starts, a.mismatch) == (b.form, b.starts, b.mismatch), k
            for p, v in a.params.items():
                assert np.array_equal(v, b.params[p], equal_nan=True), (k, p)
    assert n >= 2


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(sorted(loes.FORMS)), st.integers(0, 2 ** 32 - 1))
def test_start_costs_stacked_are_the_row_loop_bit_for_bit(form, seed):
    rng = np.random.default_rng(seed)
    w = loes.default_frequencies(60, 0.1, 10.0)
    models = [("y", form, "K", {})]
    data = {"y": (w, _data(form, rng, w))}
    prob = loes._problem(models, data, {}, loes.PHASE_WEIGHT)
    X0 = np.array([_point(form, rng.random(len(prob["names"]))) for _ in range(int(rng.integers(1, 300)))])
    signs = [(1.0,), (-1.0,)]
    out = {}
    for planned in (False, True):
        loes._PLANNED = planned
        try:
            out[planned] = loes._start_costs(models, data, prob["log_h"], {}, prob["names"], X0, signs,
                                             loes.PHASE_WEIGHT)
        finally:
            loes._PLANNED = True
    assert out[True].tobytes() == out[False].tobytes()
