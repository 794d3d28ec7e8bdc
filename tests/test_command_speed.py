"""Session-5 fast paths of the command path (issue 16) against their reference paths.

* ``loes._JOIN``: a LOES start that reaches a point an earlier start passed through (or ended at), at no lower
  cost, is stopped there; against every start run to its end (``join=False``), on the pilot loops of bundled
  cases: the same forms, mismatches to 1e-12 relative, parameters to the optimiser's tolerance on a flat
  optimum, and the rule did stop starts;
* ``loes._start_points`` built as arrays: the same list as the one-candidate loop, for random seeds (hypothesis);
* ``equivalent._CHANNEL_MEMO``: a channel is identified by its structural part (states reachable from its input
  and seen by its output); the structural part has the channel's response (hypothesis), the pitch and Dutch-roll
  channels of a prefilter trial's pilot model are the first model's, and their memoised fits equal fits from
  scratch;
* ``command._BLOCK_STEPS``: the pilot steps' linear steps between two output samples as one block, against one
  step at a time, with limits reached.

No timings here: the speed is in benchmarks/results/command-path.md.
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
from fbwhq.synthesis import command
from fbwhq.synthesis.command import design_command_path, pilot_step_responses
from fbwhq.synthesis.contract import state_feedback

CASES = ("2e", "1a", "1d", "1b")


def _lqr_controller(m):
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    return state_feedback(m.B.T @ P, m.states, m.inputs)


@pytest.fixture(scope="module")
def loops():
    out = {}
    for c in CASES:
        m = load_model(c)
        ctl = _lqr_controller(m)
        out[c] = (m, ctl, design_command_path(m, ctl))
    return out


def _rel(a, b):
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


# ----------------------------------------------------------------------------- starts joining earlier ones

def _fits_of(pm, monkeypatch, join):
    monkeypatch.setattr(loes, "_JOIN", join)
    equivalent.clear_caches()
    try:
        return equivalent.equivalent_fits(pm)
    finally:
        equivalent.clear_caches()


@pytest.mark.parametrize("case", CASES)
def test_joined_starts_give_the_fits_of_every_start_run_to_its_end(case, loops, monkeypatch):
    m, _, cp = loops[case]
    pm = cp.pilot_model(m)
    from scipy import optimize

    real, status = optimize.least_squares, []

    def spy(*a, **k):
        r = real(*a, **k)
        status.append(r.status)
        return r
    monkeypatch.setattr(optimize, "least_squares", spy)
    ref = _fits_of(pm, monkeypatch, False)
    n_ref = len(status)
    fast = _fits_of(pm, monkeypatch, True)
    assert -2 not in status[:n_ref]
    assert n_ref == len(status) - n_ref                      # the same starts are begun
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = ref[k], fast[k]
        assert type(a) is type(b)
        if not isinstance(a, loes.LoesFit):
            assert a == b
            continue
        assert (a.form, a.starts, a.within_guidance) == (b.form, b.starts, b.within_guidance), k
        # the same optimum, possibly reached from another start: the cost to round-off (seen <= 1.2e-14 over
        # the 18 bundled designs), the parameters to the optimiser's tolerance on a flat optimum (seen 1.5e-7)
        assert _rel(a.mismatch, b.mismatch) <= 1e-12, (k, a.mismatch, b.mismatch)
        for p, v in a.params.items():
            if math.isfinite(v):
                assert abs(v - b.params[p]) <= 1e-6 * max(abs(v), 1e-6), (k, p, v, b.params[p])
    for k in ("bandwidth", "dropback"):
        assert type(ref[k]) is type(fast[k])



def test_the_join_rule_stops_starts(loops, monkeypatch):
    m, _, cp = loops["1b"]
    from scipy import optimize

    real, status = optimize.least_squares, []

    def spy(*a, **k):
        r = real(*a, **k)
        status.append(r.status)
        return r
    monkeypatch.setattr(optimize, "least_squares", spy)
    _fits_of(cp.pilot_model(m), monkeypatch, True)
    assert status.count(-2) >= len(status) // 3, status     # most starts reach an earlier start's path


def test_a_start_away_from_every_earlier_point_is_not_stopped():
    path = loes._Path(2)
    path.P, path.C = np.array([[1.0, 2.0]]), np.array([4.0])
    cb = path.callback(join=True)

    class R(dict):
        __getattr__ = dict.__getitem__
    cb(R(x=np.array([1.0 * (1 + 2 * loes.JOIN_RTOL), 2.0]), cost=5.0))   # 2 % away in one parameter
    cb(R(x=np.array([1.0, 2.0]), cost=1.0))                              # there, at a lower cost (2 f.f = 2 < 4)
    with pytest.raises(StopIteration):
        cb(R(x=np.array([1.0 + 0.5 * loes.JOIN_RTOL, 2.0]), cost=2.5))    # there, at no lower cost


# ----------------------------------------------------------------------------- start points as arrays

@settings(max_examples=25, deadline=None)
@given(st.sampled_from(sorted(loes.FORMS)), st.lists(st.complex_numbers(max_magnitude=30.0, allow_nan=False,
                                                                          allow_infinity=False), max_size=8),
       st.booleans())
def test_batched_start_points_equal_the_loop_for_any_poles(form, poles, fix_first):
    f = loes.FORMS[form]
    poles = poles + [p.conjugate() for p in poles if abs(p.imag) > 1e-9]
    fixed = {f.params[0]: 0.5} if fix_first else {}
    models = [("y", form, "K", {})]
    prob = loes._problem(models, {"y": (np.ones(5), np.ones(5, complex))}, fixed, loes.PHASE_WEIGHT)
    seeds = loes._pole_seeds(np.array(poles, dtype=complex), f)
    args = (models, prob["names"], prob["lo"], prob["hi"], seeds)
    fast, ref = loes._start_points(*args, batched=True), loes._start_points(*args, batched=False)
    assert len(fast) == len(ref) >= 1
    for a, b in zip(fast, ref):
        assert np.array_equal(a, b)


# ----------------------------------------------------------------------------- channels by their structural part

@settings(max_examples=60, deadline=None)
@given(st.integers(2, 7), st.floats(0.2, 0.8), st.integers(0, 2 ** 31 - 1))
def test_structural_part_has_the_channel_response(n, density, seed):
    rng = np.random.default_rng(seed)
    A = np.where(rng.random((n, n)) < density, rng.normal(size=(n, n)), 0.0) - 3.0 * np.eye(n)
    b = np.where(rng.random(n) < 0.4, rng.normal(size=n), 0.0)
    c = np.where(rng.random(n) < 0.4, rng.normal(size=n), 0.0)
    b[0], c[-1] = 1.0, 1.0
    k = equivalent._structural_part(A, b, c)
    w = np.array([0.1, 1.0, 3.0, 10.0])
    full = loes._ss_response_loop(A, b, c, 0.0, w)
    part = loes._ss_response_loop(A[np.ix_(k, k)], b[k], c[k], 0.0, w) if k.size else np.zeros(4, complex)
    assert np.allclose(part, full, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(full).max()))
    # every state left out is unreachable or unseen: other values (same zero pattern) in its rows, columns and
    # b, c entries leave the key and the response as they are
    out = np.setdiff1d(np.arange(n), k)
    if out.size:
        A2, b2, c2 = A.copy(), b.copy(), c.copy()
        A2[out, :] *= 1.7
        A2[:, out] *= 1.3
        b2[out] *= 2.0
        c2[out] *= 3.0
        d = np.zeros((1, 1))
        assert equivalent._channel_key((A2, b2, c2, d)) == equivalent._channel_key((A, b, c, d))
        assert np.allclose(loes._ss_response_loop(A2, b2, c2, 0.0, w), full, rtol=1e-9,
                           atol=1e-12 * max(1.0, np.abs(full).max()))


def test_prefilter_trial_reuses_the_channels_it_leaves_unchanged(loops, monkeypatch):
    m, ctl, cp = loops["2e"]
    T1, T2, _ = command.lead_prefilters(cp, m, ctl, "roll_stick")[0]
    cp2 = design_command_path(m, ctl, architecture=cp.architecture, elements=cp.elements,
                              prefilter={"roll_stick": (T1, T2)})
    ch1, ch2 = (equivalent.pilot_channels(x.pilot_model(m)) for x in (cp, cp2))
    assert ch2["pitch"]["system"][0].shape[0] == ch1["pitch"]["system"][0].shape[0] + 1     # the prefilter state
    key = equivalent._channel_key
    for axis in ("pitch", "theta", "dutch_roll"):
        assert key(ch1[axis]["system"]) == key(ch2[axis]["system"]), axis
    assert key(ch1["roll"]["system"]) != key(ch2["roll"]["system"])
    calls = []
    real = loes.fit_loes

    def spy(*a, **k):
        calls.append(a[1])
        return real(*a, **k)
    monkeypatch.setattr(loes, "fit_loes", spy)
    equivalent.clear_caches()
    equivalent.equivalent_fits(cp.pilot_model(m))
    n1 = len(calls)
    memo = equivalent.equivalent_fits(cp2.pilot_model(m))
    assert "pitch" not in calls[n1:] and "dutch_roll" not in calls[n1:] and "roll" in calls[n1:]
    monkeypatch.setattr(equivalent, "_CHANNEL_MEMO", False)
    equivalent.clear_caches()
    fresh = equivalent.equivalent_fits(cp2.pilot_model(m))
    equivalent.clear_caches()
    for axis in ("pitch", "dutch_roll"):
        a, b = fresh[axis], memo[axis]
        assert a.form == b.form and _rel(a.mismatch, b.mismatch) <= 1e-10
        for p, v in a.params.items():
            if math.isfinite(v):
                assert abs(v - b.params[p]) <= 1e-6 * max(abs(v), 1e-6), (axis, p)
    a, b = fresh["bandwidth"].to_dict(), memo["bandwidth"].to_dict()
    assert (a.pop("reasons"), a.pop("limited_by")) == (b.pop("reasons"), b.pop("limited_by"))
    assert a == pytest.approx(b, rel=1e-9)


# ----------------------------------------------------------------------------- pilot steps in blocks

def _limits(m, deflection, rate):
    import dataclasses

    extra = dict(m.extra)
    extra["input_limits"] = {k: {"deflection": deflection, "rate": rate} for k in m.inputs}
    return dataclasses.replace(m, extra=extra)


@pytest.mark.parametrize("case,tight", [("1a", False), ("1d", False), ("1b", False), ("1d", True)])
def test_blocked_pilot_steps_equal_one_step_at_a_time(case, tight, loops):
    m, _, cp = loops[case]
    plant = _limits(m, math.radians(2.0), math.radians(10.0)) if tight else m
    fast = pilot_step_responses(cp, plant)
    ref = pilot_step_responses(cp, plant, block=False)
    for ax in ref:
        assert fast[ax]["limits_reached"] == ref[ax]["limits_reached"]
        assert fast[ax]["t"] == ref[ax]["t"]
        for grp in ("outputs", "actuators"):
            for k, v in ref[ax][grp].items():
                a, b = np.array(v), np.array(fast[ax][grp][k])
                # seen: <= 9.3e-13 of each series' peak (powers of the step map against the steps)
                assert np.max(np.abs(a - b)) <= 1e-10 * max(np.max(np.abs(a)), 1e-300), (ax, grp, k)
    assert any(v["rate"] for ax in ref for v in ref[ax]["limits_reached"].values())    # some steps were clipped


# ----------------------------------------------------------------------------- the residual's means

@settings(max_examples=60, deadline=None)
@given(st.integers(5, 130), st.integers(1, 8), st.floats(-6, 6), st.integers(0, 2 ** 31 - 1))
def test_add_reduce_over_n_is_numpy_mean_bit_for_bit(n, k, log_scale, seed):
    # what loes._problem's resid_fast and jac use in place of np.mean (the same pairwise sum, one division)
    rng = np.random.default_rng(seed)
    x = rng.normal(size=n) * 10.0 ** log_scale
    X = rng.normal(size=(n, k)) * 10.0 ** log_scale
    assert np.add.reduce(x) / n == np.mean(x)
    assert np.array_equal(np.add.reduce(X, axis=0) / n, X.mean(axis=0))


# ----------------------------------------------------------------------------- symmetric labels of a fit

def test_symmetric_factors_are_put_slower_first_within_bounds():
    v = {"inv_T_theta1": 6.18, "inv_T_theta2": 0.183}
    loes._order_symmetric("pitch_phugoid", v, {})
    assert v == {"inv_T_theta1": 0.183, "inv_T_theta2": 6.18}
    v = {"inv_T_theta1": 6.18, "inv_T_theta2": 0.183}
    loes._order_symmetric("pitch_phugoid", v, {"inv_T_theta2": 0.183})      # one held fixed: left as it is
    assert v["inv_T_theta1"] == 6.18
    v = {"inv_T_S": -0.5, "inv_tau_R": 0.3}                 # an unstable spiral: -0.5 outside 1/tau_R's (1e-4, 100)
    loes._order_symmetric("roll_spiral", v, {})
    assert v == {"inv_T_S": -0.5, "inv_tau_R": 0.3}
    v = {"inv_T_b1": 4.0, "inv_T_b2": 1.0, "inv_T_S": 1.5, "inv_tau_R": 0.01}
    loes._order_symmetric("dutch_roll_full", v, {})
    assert v == {"inv_T_b1": 1.0, "inv_T_b2": 4.0, "inv_T_S": 0.01, "inv_tau_R": 1.5}


@pytest.mark.parametrize("zeros", [(0.2, 5.0), (3.0, 0.15)])
def test_phugoid_form_fit_names_the_slower_zero_t_theta1(zeros):
    # an exact pitch_phugoid response: its zeros come back slower first, whichever start found them
    p = {"K": 2.0, "inv_T_theta1": zeros[0], "inv_T_theta2": zeros[1], "a1_p": 0.1, "a0_p": 0.03,
         "a1_sp": 4.0, "a0_sp": 9.0, "tau": 0.05}
    w = loes.default_frequencies()
    fit = loes.fit_loes((w, loes.loes_response("pitch_phugoid", p, w)), "pitch", phugoid=True, max_starts=8)
    lo, hi = sorted(zeros)
    assert fit.params["inv_T_theta1"] == pytest.approx(lo, rel=1e-6)
    assert fit.params["inv_T_theta2"] == pytest.approx(hi, rel=1e-6)
