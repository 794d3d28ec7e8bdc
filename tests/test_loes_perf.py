"""Fast paths of the equivalent-system fits and the command path (issue 16) against their reference paths.

* the factor table of each LOES form (``loes._FACTORS``) rebuilds the form's own response;
* the analytic Jacobian of the LOES residual (``loes._problem(...)["jac"]``) against central finite
  differences of the residual itself, for every form, a joint q + nz fit and a fit with a fixed parameter;
* the batched start ranking (``loes._start_costs``) against one residual per start (the reference loop);
* whole fits (``equivalent.equivalent_fits``) with the analytic path against the reference path
  (``loes._ANALYTIC = False``: 2-point finite differences) on the pilot loops of cases 2e, 1a, 1d
  (an LQR regulator, scipy Riccati, as tests/test_command_path.py, keeps the module cheap).

No timings here: the speed is in benchmarks/results/command-path.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg

from fbwhq import equivalent, loes
from fbwhq.model import load_model
from fbwhq.synthesis.command import _pilot_step_responses_loop, design_command_path, pilot_step_responses
from fbwhq.synthesis.contract import state_feedback

CASES = ("2e", "1a", "1d")


def _lqr_pilot_model(case):
    m = load_model(case)
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    ctl = state_feedback(m.B.T @ P, m.states, m.inputs)
    cp = design_command_path(m, ctl)
    return cp.pilot_model(m)


@pytest.fixture(scope="module")
def pilot_models():
    return {c: _lqr_pilot_model(c) for c in CASES}


def _random_params(form, rng):
    f = loes.FORMS[form]
    out = {}
    for k, (lo, hi) in zip(f.params, f.bounds):
        if k == "tau":
            out[k] = rng.uniform(0.0, 0.15)
        elif k.startswith("a0_") or k == "n0_phi":
            out[k] = rng.uniform(0.2, 9.0)
        elif k.startswith("a1_") or k == "n1_phi":
            out[k] = rng.uniform(0.1, 4.0)
        else:
            out[k] = rng.uniform(max(lo, 0.05), min(hi, 5.0))
    return out


@pytest.mark.parametrize("form", sorted(loes.FORMS))
def test_factor_table_rebuilds_each_form_response(form):
    rng = np.random.default_rng(7)
    s = 1j * loes.default_frequencies()
    for _ in range(5):
        p = _random_params(form, rng)
        h = s ** loes._S_FACTOR.get(form, 0)
        for fac in loes._FACTORS[form]:
            if fac[0] == "lin":
                h = h * (s + p[fac[1]]) ** fac[2]
            elif fac[0] == "quad":
                h = h * (s * s + p[fac[1][0]] * s + p[fac[1][1]]) ** fac[2]
            else:
                h = h * np.exp(-p[fac[1]] * s)
        ref = loes.FORMS[form].response(p, s)
        np.testing.assert_allclose(h, ref, rtol=1e-12, atol=0)
        # every parameter of the form has its derivative term
        assert set(loes._dlog_response(form, p, s)) == set(loes.FORMS[form].params)


def _hos(form, rng, n=60):
    """A 'high-order' response: the form at random parameters times a first-order lag and a little ripple
    (not exactly of the form, so the residual is not zero)."""
    w = loes.default_frequencies(n)
    p = {**_random_params(form, rng), "K": 2.0}
    h = loes.loes_response(form, p, w) / (1j * w / 25.0 + 1.0) * (1.0 + 0.05 * np.sin(3 * np.log(w)))
    return w, h


def _central_jacobian(resid, x, signs):
    J = np.empty((resid(x, signs).size, x.size))
    for k in range(x.size):
        h = 1e-6 * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        J[:, k] = (resid(xp, signs) - resid(xm, signs)) / (2 * h)
    return J


def _check_jacobian(models, data, fixed, x, signs):
    prob = loes._problem(models, data, fixed, loes.PHASE_WEIGHT)
    Ja = prob["jac"](x, signs)
    Jn = _central_jacobian(prob["resid"], x, signs)
    assert Ja.shape == Jn.shape
    # central differences with h = 1e-6: truncation O(h^2) and round-off ~1e-16/1e-6 relative to the column
    for k in range(x.size):
        scale = max(np.abs(Jn[:, k]).max(), 1e-3)
        assert np.abs(Ja[:, k] - Jn[:, k]).max() <= 1e-6 * scale, (prob["names"][k], np.abs(Ja[:, k] - Jn[:, k]).max(), scale)


@pytest.mark.parametrize("form", sorted(loes.FORMS))
def test_analytic_jacobian_matches_central_differences(form):
    rng = np.random.default_rng(11)
    for signs in ((1.0,), (-1.0,)):
        w, h = _hos(form, rng)
        prob = loes._problem([("y", form, "K", {})], {"y": (w, h)}, {}, loes.PHASE_WEIGHT)
        x = np.array([_random_params(form, rng)[k] for k in prob["names"]])
        _check_jacobian([("y", form, "K", {})], {"y": (w, h)}, {}, x, signs)


def test_analytic_jacobian_joint_pitch_nz_and_fixed_parameter():
    rng = np.random.default_rng(3)
    wq, hq = _hos("pitch", rng)
    wn, hn = _hos("nz", rng)
    models = [("q", "pitch", "K", {}), ("nz", "nz", "K_n", {"tau": "tau_n"})]
    data = {"q": (wq, hq), "nz": (wn, hn)}
    # free: inv_T_theta2, a1_sp, a0_sp, tau, tau_n (shared short period over two channels)
    _check_jacobian(models, data, {}, np.array([1.1, 2.3, 4.2, 0.05, 0.08]), (1.0, -1.0))
    # 1/T_theta2 held (as equivalent_fits does when the free zero runs to its bound)
    _check_jacobian(models, data, {"inv_T_theta2": 0.9}, np.array([2.3, 4.2, 0.05, 0.08]), (1.0, 1.0))


def test_batched_start_costs_equal_the_reference_loop(pilot_models):
    for case, pm in pilot_models.items():
        ch = equivalent.pilot_channels(pm)
        for axis, form in (("pitch", "pitch"), ("roll", "roll_dutch"), ("dutch_roll", "dutch_roll_full")):
            w, h = loes.frequency_response(ch[axis]["system"], loes.default_frequencies())
            models, data = [("y", form, "K", {})], {"y": (w, h)}
            prob = loes._problem(models, data, {}, loes.PHASE_WEIGHT)
            rng = np.random.default_rng(5)
            lo, hi = prob["lo"], prob["hi"]
            X0 = np.array([np.clip(list(_random_params(form, rng).values()), lo + 1e-9, hi - 1e-9)
                           for _ in range(40)])
            X0 = X0[:, [loes.FORMS[form].params.index(k) for k in prob["names"]]]
            signs = [(1.0,), (-1.0,)]
            fast = loes._start_costs(models, data, prob["log_h"], {}, prob["names"], X0, signs, loes.PHASE_WEIGHT)
            ref = np.array([[float(r @ r) for r in (prob["resid"](x, sg) for sg in signs)] for x in X0])
            # the same elementwise operations on a stack: equal to round-off, and the same ranking
            np.testing.assert_allclose(fast, ref, rtol=1e-13, atol=0)
            assert np.array_equal(np.argsort(fast.ravel(), kind="stable"), np.argsort(ref.ravel(), kind="stable")), case


def _rel(a, b):
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


@pytest.mark.parametrize("case", CASES)
def test_fast_fits_match_the_finite_difference_reference(case, pilot_models, monkeypatch):
    pm = pilot_models[case]
    out = {}
    for analytic in (False, True):
        monkeypatch.setattr(loes, "_ANALYTIC", analytic)
        equivalent._CACHE.clear()
        out[analytic] = equivalent.equivalent_fits(pm)
    equivalent._CACHE.clear()
    ref, fast = out[False], out[True]
    worst = 0.0
    for k in ("pitch", "roll", "dutch_roll"):
        a, b = ref[k], fast[k]
        assert type(a) is type(b)
        if not isinstance(a, loes.LoesFit):
            assert a == b
            continue
        assert (a.form, a.starts) == (b.form, b.starts), k
        # the optimiser stops at its tolerance from a different path: the mismatch agrees to 1e-9 relative,
        # the parameters to 1e-6 (the optimum is flat along some directions; seen: <= 6e-8)
        assert _rel(a.mismatch, b.mismatch) <= 1e-9, (k, a.mismatch, b.mismatch)
        assert a.within_guidance == b.within_guidance
        for p, v in a.params.items():
            if math.isfinite(v):
                assert abs(v - b.params[p]) <= 1e-6 * max(abs(v), 1e-6), (k, p, v, b.params[p])
                worst = max(worst, _rel(v, b.params[p]))
    for k in ("bandwidth", "dropback"):
        assert type(ref[k]) is type(fast[k])


# ----------------------------------------------------------------------------- bandwidth grid (eigen-decomposition)

def _bw_dict(r):
    return r.to_dict()


@pytest.mark.parametrize("case", CASES)
def test_bandwidth_eig_grid_matches_the_solves(case, pilot_models):
    s = equivalent.pilot_channels(pilot_models[case])["theta"]["system"]
    A, b, c, d = loes._abcd(s)
    w = np.logspace(-2, 2, 4000)
    f = loes._eig_response(A, b.ravel(), c.ravel(), d, (0.01, 1.0, 10.0, 100.0))
    assert f is not None          # balanced eigenvectors are well conditioned on these loops (~1e4)
    ref = loes._ss_response_loop(A, b.ravel(), c.ravel(), float(d), w)
    # seen: <= 2.3e-10 relative over the grid (the grid only brackets the crossings)
    assert np.max(np.abs(f(w) - ref) / np.abs(ref)) <= 1e-9
    fast, slow = _bw_dict(loes.pitch_bandwidth(s)), _bw_dict(loes.pitch_bandwidth(s, eig=False))
    assert fast.keys() == slow.keys()
    for k, v in slow.items():
        if isinstance(v, float) and v and math.isfinite(v):
            # the crossings are solved on LAPACK values; the grid enters only as exp(i angle) cancelling: seen 3e-15
            assert _rel(v, fast[k]) <= 1e-12, (k, v, fast[k])
        else:
            assert v == fast[k], k


def test_bandwidth_falls_back_to_the_solves_near_a_target(pilot_models, monkeypatch):
    s = equivalent.pilot_channels(pilot_models["1a"])["theta"]["system"]
    monkeypatch.setattr(loes, "EIG_GRID_MARGIN", 1e9)          # every grid value 'near' a target
    assert loes.pitch_bandwidth(s).to_dict() == loes.pitch_bandwidth(s, eig=False).to_dict()


def test_eig_response_refuses_a_defective_matrix():
    # a Jordan block: eigenvectors parallel, no diagonalisation
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    assert loes._eig_response(A, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), 0.0, (0.1, 1.0, 10.0)) is None
    bw = loes.pitch_bandwidth((A, np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1))))
    ref = loes.pitch_bandwidth((A, np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1))),
                               eig=False)
    assert bw.to_dict() == ref.to_dict()


# ----------------------------------------------------------------------------- pilot steps (linear RK4 steps)

def _lqr_command_path(case):
    m = load_model(case)
    n = m.A.shape[0]
    Q = np.diag([0.01, 0.01, 10.0, 10.0, 0.01, 10.0, 10.0, 10.0][:n])
    P = linalg.solve_continuous_are(m.A, m.B, Q, np.eye(m.B.shape[1]))
    return m, design_command_path(m, state_feedback(m.B.T @ P, m.states, m.inputs))


def test_linear_rk4_step_is_the_rk4_polynomial():
    from fbwhq.synthesis.command import _rk4_linear

    m, cp = _lqr_command_path("1a")
    A, dt = cp.A, 0.002
    BU = cp.B[:, :3]
    Phi, c0, *_ = _rk4_linear(A, BU, dt, np.array([], dtype=int), np.zeros((0, 1)), np.zeros((0, 1)))
    E = dt * A
    I = np.eye(A.shape[0])
    # RK4 on x' = A x + u: Phi = I + E + E^2/2 + E^3/6 + E^4/24, Gamma = dt (I + E/2 + E^2/6 + E^3/24)
    aE = np.abs(E)
    P_ref = I + E + E @ E / 2 + E @ E @ E / 6 + E @ E @ E @ E / 24
    P_abs = I + aE + aE @ aE / 2 + aE @ aE @ aE / 6 + aE @ aE @ aE @ aE / 24   # entrywise round-off scale
    assert np.all(np.abs(Phi - P_ref) <= 1e-13 * P_abs)
    G_ref = dt * (I + E / 2 + E @ E / 6 + E @ E @ E / 24) @ BU
    G_abs = dt * (I + aE / 2 + aE @ aE / 6 + aE @ aE @ aE / 24) @ np.abs(BU)
    assert np.all(np.abs(c0 - G_ref) <= 1e-13 * G_abs)


def _compare_steps(fast, ref, atol_rel=1e-9):
    assert set(fast) == set(ref)
    worst = 0.0
    for ax in ref:
        assert fast[ax]["t"] == ref[ax]["t"]
        assert fast[ax]["limits_reached"] == ref[ax]["limits_reached"]
        for o, y in ref[ax]["outputs"].items():
            scale = max(1e-12, max(abs(v) for v in y))
            d = np.max(np.abs(np.array(fast[ax]["outputs"][o]) - y)) / scale
            worst = max(worst, d)
            assert d <= atol_rel, (ax, o, d)
        for a, y in ref[ax]["actuators"].items():
            assert np.allclose(fast[ax]["actuators"][a], y, rtol=0, atol=1e-12)
    return worst


@pytest.mark.parametrize("case", CASES)
def test_linear_pilot_steps_equal_the_clipped_stages(case):
    m, cp = _lqr_command_path(case)
    fast = pilot_step_responses(cp, m)
    ref = pilot_step_responses(cp, m, linear=False)
    # seen: <= 5e-13 of each output's peak (round-off of one product against four stages, over 5000 steps)
    _compare_steps(fast, ref)
    assert any(v["rate"] for ax in ref for v in ref[ax]["limits_reached"].values())   # the clipped branch ran


def test_linear_pilot_steps_equal_the_one_input_loop_with_tight_limits():
    m, cp = _lqr_command_path("1d")
    tight = dataclasses_replace_limits(m, deflection=math.radians(2.0), rate=math.radians(10.0))
    fast = pilot_step_responses(cp, tight, t_end=3.0)
    ref = _pilot_step_responses_loop(cp, tight, t_end=3.0)
    _compare_steps(fast, ref)
    assert any(v["position"] for ax in ref for v in ref[ax]["limits_reached"].values())


def dataclasses_replace_limits(m, *, deflection, rate):
    import dataclasses

    extra = dict(m.extra)
    extra["input_limits"] = {k: {"deflection": deflection, "rate": rate} for k in m.inputs}
    return dataclasses.replace(m, extra=extra)


# ----------------------------------------------------------------------------- dropback (two-state recursion)

def _dropback_pair(fit, monkeypatch):
    monkeypatch.setattr(loes, "_SCALAR_PULSE", False)
    ref = loes.dropback_from_loes(fit).to_dict()
    monkeypatch.setattr(loes, "_SCALAR_PULSE", True)
    return loes.dropback_from_loes(fit).to_dict(), ref


def test_two_state_dropback_equals_the_numpy_recursion(pilot_models, monkeypatch):
    rng = np.random.default_rng(2)
    fits = [equivalent.equivalent_fits(pm)["pitch"] for pm in pilot_models.values()]
    w = loes.default_frequencies()
    for zeta in (0.3, 0.7, 1.0, 1.6):          # 1.0: a repeated root, where eigen-decompositions fail
        p = {"K": 1.0, "inv_T_theta2": rng.uniform(0.5, 2.0), "a1_sp": 2 * zeta * 2.5, "a0_sp": 6.25, "tau": 0.0}
        fits.append(loes.fit_loes((w, loes.loes_response("pitch", p, w)), "pitch", fixed={"tau": 0.0}))
    n = 0
    for fit in fits:
        if not (isinstance(fit, loes.LoesFit) and fit.form == "pitch"):
            continue
        fast, ref = _dropback_pair(fit, monkeypatch)
        n += 1
        for k, v in ref.items():
            # the same recursion on Python floats: round-off only (dropback is a difference of attitudes ~20x it)
            assert abs(fast[k] - v) <= 1e-11 * max(abs(v), 1.0), (k, v, fast[k])
    assert n >= 4


def test_batched_start_points_equal_the_reference_loop(pilot_models):
    pm = pilot_models["1a"]
    ch = equivalent.pilot_channels(pm)
    poles = np.linalg.eigvals(ch["pitch"]["system"][0])
    n_max = 0
    for form in sorted(loes.FORMS):
        f = loes.FORMS[form]
        for fixed in ({}, {f.params[0]: 0.5}):
            models = [("y", form, "K", {})]
            prob = loes._problem(models, {"y": (np.ones(5), np.ones(5, complex))}, fixed, loes.PHASE_WEIGHT)
            seeds = loes._pole_seeds(poles, f)
            args = (models, prob["names"], prob["lo"], prob["hi"], seeds)
            fast, ref = loes._start_points(*args, batched=True), loes._start_points(*args, batched=False)
            assert len(fast) == len(ref) >= 1, form
            n_max = max(n_max, len(ref))
            for a, b in zip(fast, ref):
                assert np.array_equal(a, b), form
    assert n_max > 1000          # the pole seeds of a ~30-state loop multiply the starts


def test_unwrap_equals_numpy_unwrap():
    rng = np.random.default_rng(9)
    for _ in range(50):
        p = np.cumsum(rng.uniform(-4.0, 4.0, 60))
        p = np.angle(np.exp(1j * p))
        p[rng.integers(0, 60, 3)] = rng.choice([math.pi, -math.pi], 3)       # the boundary cases
        assert np.array_equal(loes._unwrap(p), np.unwrap(p))


@pytest.mark.parametrize("form", sorted(loes.FORMS))
def test_fast_residual_equals_the_reference_residual(form):
    rng = np.random.default_rng(13)
    w, h = _hos(form, rng)
    models, data = [("y", form, "K", {})], {"y": (w, h)}
    prob = loes._problem(models, data, {}, loes.PHASE_WEIGHT)
    for signs in ((1.0,), (-1.0,)):
        for _ in range(5):
            x = np.array([_random_params(form, rng)[k] for k in prob["names"]])
            a, b = prob["resid_fast"](x, signs), prob["resid"](x, signs)
            # the same residual with the ratio formed once: round-off only
            assert np.abs(a - b).max() <= 1e-12 * max(np.abs(b).max(), 1.0)


def test_fast_residual_joint_fit():
    rng = np.random.default_rng(4)
    wq, hq = _hos("pitch", rng)
    wn, hn = _hos("nz", rng)
    models = [("q", "pitch", "K", {}), ("nz", "nz", "K_n", {"tau": "tau_n"})]
    prob = loes._problem(models, {"q": (wq, hq), "nz": (wn, hn)}, {"inv_T_theta2": 0.9}, loes.PHASE_WEIGHT)
    x = np.array([2.3, 4.2, 0.05, 0.08])
    for signs in ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)):
        a, b = prob["resid_fast"](x, signs), prob["resid"](x, signs)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
