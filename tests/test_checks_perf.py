"""Issue 16: the design checks' fast paths give the values of their reference paths.

* the gate's responses of all scenarios from one first-order-hold discretisation evaluated in blocks
  (``loops.responses.simulate_many``) against one ``control.forced_response`` per scenario (``simulate``):
  every trace to 1e-9 of its largest value, the same metrics (None or values to 1e-9), limits and notes;
* the manoeuvre points' grid tests for all c.g. at once (``manoeuvre._grid_tests``) against one
  ``numpy.poly`` per point: the same points on every bundled c.g. pair;
* the c.g. range of the target with the grades batched over the grid (``checks._target_on_grid``) against
  ``closed_loop_assessment`` per point: the same booleans;
* the batched eigen-decompositions of the robustness samples (``checks._eig_stack``) bit for bit equal to
  ``_eig_vectors`` per sample.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq import load_model
from fbwhq.criteria import load_spec
from fbwhq.design import checks
from fbwhq.grading import resolve_class_category
from fbwhq.loops import responses as rs
from fbwhq.loops.robustness import uncertainty_from_model
from fbwhq.manoeuvre import _grid_tests, _hurwitz_minor, _hurwitz_minor_stack, _poly_stack, exact_points


from synthesis_support import designed_controller as _setup  # noqa: E402


@pytest.fixture(scope="module")
def designs():
    return {"2e-lqr": _setup("2e", "lqr"), "1d-structured": _setup("1d", "structured", variants=((True, True),))}


def _assert_same_responses(ref, fast):
    assert len(ref) == len(fast)
    for r, f in zip(ref, fast):
        assert r.scenario == f.scenario
        assert np.array_equal(r.t, f.t)
        for attr in ("deflection", "rate", "outputs"):
            a, b = getattr(r, attr), getattr(f, attr)
            assert a.keys() == b.keys()
            for k in a:
                scale = max(np.max(np.abs(a[k])), 1e-300)
                assert np.max(np.abs(a[k] - b[k])) <= 1e-9 * scale, (r.scenario.name, attr, k)
        for attr in ("peak_deflection", "peak_rate"):
            for k, v in getattr(r, attr).items():
                assert getattr(f, attr)[k] == pytest.approx(v, rel=1e-9, abs=1e-300)
        assert r.rate_unbounded_at_step == f.rate_unbounded_at_step and r.notes == f.notes
        assert r.metrics.keys() == f.metrics.keys()
        for k, m in r.metrics.items():
            mf = f.metrics[k]
            assert (m["metrics"] is None) == (mf["metrics"] is None), (r.scenario.name, k, m, mf)
            if m["metrics"] is not None:
                for q, v in m["metrics"].items():
                    assert mf["metrics"][q] == pytest.approx(v, rel=1e-9, abs=1e-12), (r.scenario.name, k, q)


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_simulate_many_equals_simulate_on_the_gate_scenarios(designs, name):
    m, spec, cls, cat, lim, ctl = designs[name]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    ps = loop.elements.get("plant_states")
    scen = rs.default_scenarios(loop.inputs, plant_states=ps)
    scen += [rs.Scenario("true step", "pilot_step", loop.inputs[0], 0.05),
             rs.Scenario("step gust", "gust", "w", 3.0, shape="step")]
    ref = [rs.simulate(loop, s, plant_A=m.A, speed=m.condition.speed) for s in scen]
    fast = rs.simulate_many(loop, scen, plant_A=m.A, speed=m.condition.speed)
    _assert_same_responses(ref, fast)
    assert all(max(r.peak_deflection.values()) > 1e-4 for r in ref)   # every scenario moves the surfaces


def test_simulate_many_without_actuators_and_an_unstable_loop():
    """A loop with no actuator (the deflection jumps at a true step: rate unbounded) and an unstable one
    (no steady state: metrics None): the same as simulate."""
    from fbwhq.loops import LoopAtInputs

    A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    B = np.array([[1.0], [0.5]])
    for K in (np.array([[0.3, 0.1]]), np.array([[-3.0, 0.0]])):
        loop = LoopAtInputs(A=A, B=B, C=K, D=np.zeros((1, 1)), inputs=("e",), states=("u", "q"))
        scen = [rs.Scenario("s", "pilot_step", "e", 0.1), rs.Scenario("r", "pilot_step", "e", 0.1, "ramp-step", 0.5)]
        ref = [rs.simulate(loop, s, t_end=8.0, n=801) for s in scen]
        _assert_same_responses(ref, rs.simulate_many(loop, scen, t_end=8.0, n=801))
        stable = K[0, 0] > 0
        assert any(v["metrics"] is not None for r in ref for v in r.metrics.values()) == stable
        assert ref[0].rate_unbounded_at_step == {"e": True}
    assert rs.simulate_many(loop, []) == []


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 6), st.integers(0, 2 ** 31 - 1), st.integers(10, 400))
def test_lti_foh_equals_forced_response(n, seed, steps):
    """Property: the blocked recursion equals control.forced_response's step-by-step recursion on random
    stable systems, any number of steps (including fewer than one block)."""
    import control

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    E = rng.normal(size=(n, 2))
    t = np.linspace(0.0, 3.0, steps)
    U = np.vstack([np.sin(3 * t), np.clip(t, 0, 1)])
    X = rs._lti_foh(A, E, U, t[1] - t[0])
    for s in range(2):
        ref = control.forced_response(control.ss(A, E[:, [s]], np.eye(n), 0.0), T=t, U=U[[s]]).outputs
        assert np.max(np.abs(X[:, :, s].T - ref)) <= 1e-10 * max(np.max(np.abs(ref)), 1e-300)


def _pairs():
    from fbwhq.model import list_cases
    from fbwhq.seed.cases import cg_partner

    out = []
    for r in list_cases(None):
        m = load_model(r["id"])
        p = cg_partner(m)
        if p is not None:
            out.append((m, load_model(p) if isinstance(p, str) else p))
    return out


def test_grid_batched_manoeuvre_points_equal_the_loop_on_every_bundled_pair():
    pairs = _pairs()
    assert len(pairs) >= 16
    for a, b in pairs:
        ref = exact_points(a, b, grid_batched=False)
        fast = exact_points(a, b)
        assert [p.to_dict() for p in fast] == [p.to_dict() for p in ref], a.id
        assert ref   # not vacuous: every pair has points


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 8), st.integers(0, 2 ** 31 - 1))
def test_poly_stack_and_hurwitz_equal_numpy_poly(n, seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(5, n, n)) * 10.0 ** rng.uniform(-2, 2)
    c = _poly_stack(M)
    h = _hurwitz_minor_stack(c)
    for k in range(len(M)):
        ref = np.real(np.poly(M[k]))
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(c[k] - ref)) <= 1e-12 * scale
        hr = _hurwitz_minor(ref)
        assert h[k] == pytest.approx(hr, rel=1e-8, abs=1e-12 * scale ** max(1, n - 1))
    d = _grid_tests(M[0], M[1], np.linspace(-1, 1, 7))
    assert d[2].shape == d[1].shape == (7,)


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_target_cg_grid_batched_equals_closed_loop_assessment(designs, name):
    from fbwhq.seed.cases import cg_partner

    m, spec, cls, cat, lim, ctl = designs[name]
    p = cg_partner(m)
    p = load_model(p) if isinstance(p, str) else p
    a, b = sorted([m, p], key=lambda x: x.condition.cg)
    x1, x2 = a.condition.cg, b.condition.cg
    dA = (b.A - a.A) / (x2 - x1)
    names = list(checks.aircraft_loop(m, ctl, lim)[0].states)

    def close(Ap):
        return checks.aircraft_loop(m.replace(A=Ap), ctl, lim)[0].closed_loop()

    xs = np.unique(np.concatenate([np.linspace(x1 - 0.6, x2 + 0.6, 31), [x1, x2]]))
    for level in (1, 2):
        fast = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, level)
        ref = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, level, batched=False)
        assert fast == ref
    assert any(ref) or name == "1d-structured"
    assert not all(ref)   # the grid goes far enough for the target to be lost somewhere


def test_eig_stack_is_bit_for_bit_eig_vectors(designs):
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    A, B, _ = uncertainty_from_model(m, rel=0.3).sample(30, seed=5)
    Acl = np.array([checks.aircraft_loop(m.replace(A=A[i], B=B[i]), ctl, lim)[0].closed_loop() for i in range(30)])
    for got, A_ in zip(checks._eig_stack(Acl), Acl):
        ref = checks._eig_vectors(A_)
        assert all(np.array_equal(x, y) for x, y in zip(got, ref))
    bad = Acl[:3].copy()
    bad[1, 0, 0] = np.nan
    out = checks._eig_stack(bad)
    assert isinstance(out[1], Exception) and out[0] is not None


def test_loop_margins_reuse_the_grid_response_exactly(designs):
    """siso_margins hands its grid response (0 prepended) to disk_margin_siso: the same values, bit for bit,
    as the response computed frequency by frequency, so the margins are the reference path's exactly."""
    from fbwhq.loops import margins as mg

    for name in ("2e-lqr", "1d-structured"):
        m, spec, cls, cat, lim, ctl = designs[name]
        loop, _ = checks.aircraft_loop(m, ctl, lim)
        for j in range(loop.n_inputs):
            A, b, c, d = loop.siso(j)
            lo, hi = mg.frequency_range(loop.A, loop.closed_loop())
            w = np.concatenate([[0.0], mg._grid(A, lo, hi)])
            batch = mg.freqresp(A, b, c, d, w)[:, 0, 0]
            single = np.array([mg.freqresp(A, b, c, d, [x])[0, 0, 0] for x in w[:: max(1, len(w) // 40)]])
            assert np.array_equal(batch[:: max(1, len(w) // 40)], single)
            assert np.array_equal(mg.freqresp(A, b, c, d, w[1:])[:, 0, 0], batch[1:])
            assert mg.disk_margin_siso(A, b, c, d, w, Lw=batch) == mg.disk_margin_siso(A, b, c, d, w)


def test_target_cg_grid_batched_equals_reference_on_every_bundled_pair_with_lqr():
    """The eigenvector namer of the batched c.g. grid against the Schur namer + closed_loop_assessment per point,
    on every bundled c.g. pair closed by a plain LQR gain (Q = I, R = I on the first model), over a grid reaching
    0.6 m.a.c. beyond the pair (where the modes coalesce and go unstable)."""
    from scipy import linalg

    spec = load_spec("mil-f-8785c")
    changed = 0
    for m, p in _pairs():
        cls, cat = resolve_class_category(m, None, None)
        a, b = sorted([m, p], key=lambda x: x.condition.cg)
        x1, x2 = a.condition.cg, b.condition.cg
        dA = (b.A - a.A) / (x2 - x1)
        P = linalg.solve_continuous_are(a.A, a.B, np.eye(a.A.shape[0]), np.eye(a.B.shape[1]))
        BK = a.B @ (a.B.T @ P)
        xs = np.linspace(x1 - 0.6, x2 + 0.6, 21)
        for level in (2, 3):
            fast = checks._target_on_grid(a, x1, dA, xs, lambda Ap: Ap - BK, list(a.states), spec, cls, cat, level)
            ref = checks._target_on_grid(a, x1, dA, xs, lambda Ap: Ap - BK, list(a.states), spec, cls, cat, level,
                                         batched=False)
            assert fast == ref, (m.id, level)
            changed += len(set(ref)) == 2
    assert changed >= 3   # on several pairs the level is met somewhere and lost elsewhere on the grid


@pytest.mark.parametrize("p", [2, 3, 4])
def test_mu_lower_phase_grid_batched_equals_the_loop(p):
    """_mu_lower evaluates its phase grid with one batched eigvals: the same start (grid maximum and its phases,
    bit for bit) as rho evaluated point by point, hence the same lower bound."""
    from itertools import product

    from fbwhq.loops import margins as mg

    rng = np.random.default_rng(p)
    # the grid size exactly as _mu_lower writes it (for p >= 4 the conditional sits inside max(): 24 points)
    n = 180 if p == 2 else max(24, int(round(180 ** (1 / (p - 1)) * 2)) if p == 3 else 12)
    grid = np.linspace(0, 2 * np.pi, n, endpoint=False)
    for _ in range(5):
        M = rng.normal(size=(p, p)) + 1j * rng.normal(size=(p, p))
        best, arg = -1.0, None
        for th in product(grid, repeat=p - 1):
            q = np.exp(1j * np.concatenate([[0.0], np.array(th)]))
            v = float(np.max(np.abs(np.linalg.eigvals(q[:, None] * M))))
            if v > best:
                best, arg = v, np.array(th)
        calls = []
        import scipy.optimize as so

        real = so.minimize
        try:
            so.minimize = lambda f, x0, **kw: calls.append((f(x0), np.array(x0))) or real(f, x0, **kw)
            lower, delta = mg._mu_lower(M)
        finally:
            so.minimize = real
        assert calls[0][0] == -best and np.array_equal(calls[0][1], arg)
        assert lower >= best * (1 - 1e-15)
        assert abs(np.linalg.det(np.eye(p) - np.diag(delta) @ M)) < 1e-9 * max(1.0, lower ** p)


def _max_rel(a, b):
    """Largest relative difference of two JSON-like records; strings, booleans and None must be equal."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        return max((_max_rel(a[k], b[k]) for k in a), default=0.0)
    if isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        return max((_max_rel(x, y) for x, y in zip(a, b)), default=0.0)
    if isinstance(a, float) and isinstance(b, float):
        return 0.0 if a == b else abs(a - b) / max(abs(a), abs(b))
    assert a == b
    return 0.0


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_margins_with_the_modal_grid_equal_the_solve_path(designs, name, monkeypatch):
    """margins_at_inputs with the SISO grids by one eigen-decomposition (grid_response) against freqresp's
    solves everywhere (MODAL_GRID False): every flag identical, every number to 1e-9 relative."""
    from fbwhq.loops import margins as mg

    m, spec, cls, cat, lim, ctl = designs[name]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    fast = mg.margins_at_inputs(loop).to_dict()
    monkeypatch.setattr(mg, "MODAL_GRID", False)
    ref = mg.margins_at_inputs(loop).to_dict()
    assert _max_rel(ref, fast) <= 1e-9
    A, b, c, d = loop.siso(0)
    w = mg._grid(A, *mg.frequency_range(loop.A, loop.closed_loop()))
    monkeypatch.setattr(mg, "MODAL_GRID", True)
    L1, L2 = mg.grid_response(A, b, c, d, w), mg.freqresp(A, b, c, d, w)
    assert np.max(np.abs(L1 - L2) / np.maximum(np.abs(L2), 1e-300)) <= 1e-9


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 10), st.integers(0, 2 ** 31 - 1))
def test_grid_response_equals_freqresp(n, seed):
    """Property: grid_response agrees with freqresp (its fallback) on random systems and frequencies."""
    from fbwhq.loops import margins as mg

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 3.0
    B, C, D = rng.normal(size=(n, 2)), rng.normal(size=(2, n)), rng.normal(size=(2, 2))
    w = np.concatenate([[0.0], np.logspace(-3, 3, 200)])
    ref = mg.freqresp(A, B, C, D, w)
    got = mg.grid_response(A, B, C, D, w)
    assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_gate_fast_paths_equal_the_reference_gate(designs, name, monkeypatch):
    """The whole acceptance gate (checks.gate_of) with the fast paths against the reference paths (responses
    one forced_response per scenario, margins' grids by solves): the same checks and verdicts, every number to
    1e-9 relative."""
    from fbwhq.loops import margins as mg

    m, spec, cls, cat, lim, ctl = designs[name]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    cl = checks.closed_loop_assessment(loop.closed_loop(), list(loop.states), m, spec, cls, cat)
    fast = checks.gate_of(m, loop, cl, 1, lim)
    monkeypatch.setattr(mg, "MODAL_GRID", False)
    monkeypatch.setattr(rs, "simulate_many", lambda lp, sc, **kw: [rs.simulate(lp, s, **kw) for s in sc])
    ref = checks.gate_of(m, loop, cl, 1, lim)
    assert [(c.name, c.passed) for c in fast.gate.checks] == [(c.name, c.passed) for c in ref.gate.checks]
    assert [c.sentence for c in fast.gate.checks] == [c.sentence for c in ref.gate.checks]
    assert _max_rel(ref.to_dict(), fast.to_dict()) <= 1e-9


def test_robustness_shares_the_samples_of_a_call_with_the_same_seed(designs, monkeypatch):
    """The design samples (60) and the reported ones (200) share their first 60 samples when drawn with the same
    seed (by default they are not: ROBUST_DESIGN_SEED != DEFAULT_SEED); the second call judges only the 140 new
    ones and its record equals the record computed from scratch."""
    from fbwhq.design.orchestrate import ROBUST_DESIGN_SEED
    from fbwhq.loops.robustness import DEFAULT_SEED

    assert ROBUST_DESIGN_SEED != DEFAULT_SEED
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    um = uncertainty_from_model(m, rel=0.3)
    A60, _, _ = um.sample(60, seed=11)
    A200, _, _ = um.sample(200, seed=11)
    assert np.array_equal(A200[:60], A60)
    monkeypatch.setattr(checks, "_VERDICTS", {})
    judged = []
    real = checks.robust_verdicts
    monkeypatch.setattr(checks, "robust_verdicts", lambda *a, **kw: judged.append(len(a[7])) or real(*a, **kw))
    checks.robustness(m, ctl, lim, spec, cls, cat, 1, n=60, seed=11, rel=0.3)
    shared = checks.robustness(m, ctl, lim, spec, cls, cat, 1, n=200, seed=11, rel=0.3)
    again = checks.robustness(m, ctl, lim, spec, cls, cat, 1, n=200, seed=11, rel=0.3)
    other = checks.robustness(m, ctl, lim, spec, cls, cat, 1, n=60, seed=12, rel=0.3)
    assert judged == [60, 140, 60]
    monkeypatch.setattr(checks, "_VERDICTS", {})
    fresh = checks.robustness(m, ctl, lim, spec, cls, cat, 1, n=200, seed=11, rel=0.3)
    assert shared == fresh == again and other["seed"] == 12
    assert 0 < fresh["passed"] < 200   # not vacuous


def test_loop_template_reproduces_every_sample_loop_bit_for_bit(designs):
    """The loop template (the nominal loop with the plant's A block and actuator columns of B assigned) gives every
    perturbed sample's closed loop of aircraft_loop bit for bit, for a state feedback and for the structured SAS
    (alpha, not n_z: its signals do not read A); a loop that differs from the sample's gets no template."""
    for name, expect in (("2e-lqr", True), ("1d-structured", True)):
        m, spec, cls, cat, lim, ctl = designs[name]
        A, B, _ = uncertainty_from_model(m, rel=0.3).sample(12, seed=9)
        pms = [m.replace(A=A[i], B=B[i]) for i in range(len(A))]
        loops = [checks.aircraft_loop(pm, ctl, lim)[0] for pm in pms]
        t = checks._LoopTemplate.of(m, ctl, lim, {}, pms[0], loops[0])
        assert (t is not None) == expect, name
        if t is not None:
            for pm, lp in zip(pms, loops):
                assert t.states == lp.states
                assert np.array_equal(t.closed_loop_of(pm.A, pm.B), lp.closed_loop())
            assert checks._LoopTemplate.of(m, ctl, lim, {"delays": 0.02}, pms[0], loops[0]) is None  # other loop
            other = checks.aircraft_loop(m.replace(B=1.1 * m.B), ctl, lim)[0]   # a loop not of this plant's form
            assert checks._LoopTemplate.of(m, ctl, lim, {}, pms[1], other) is None


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_step_responses_batched_equal_control_step_response(designs, name):
    """checks.step_responses with every input stepped at once (_lti_foh) against one control.step_response per
    channel: traces to 1e-9 of their peak (the open loop may be unstable: the trace grows), the same flags and
    metrics to 1e-9."""
    m, spec, cls, cat, lim, ctl = designs[name]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    A_cl, B_r = loop.closed_loop_with_commands()
    B_cl = np.zeros((A_cl.shape[0], len(m.inputs)))
    for j, i in enumerate(loop.inputs):
        B_cl[:, list(m.inputs).index(i)] = B_r[:, j]
    fast = checks.step_responses(m, A_cl, B_cl, list(loop.states))
    ref = checks.step_responses(m, A_cl, B_cl, list(loop.states), batched=False)
    assert fast.keys() == ref.keys() and len(ref) >= 3
    for key in ref:
        for tag in ("open", "closed"):
            a, b = ref[key][tag], fast[key][tag]
            y0, y1 = np.array(a["y"]), np.array(b["y"])
            assert np.max(np.abs(y1 - y0)) <= 1e-9 * max(np.max(np.abs(y0)), 1e-300), (key, tag)
            assert a["stable"] == b["stable"] and (a["metrics"] is None) == (b["metrics"] is None), (key, tag)
            assert _max_rel({k: v for k, v in a.items() if k != "y"}, {k: v for k, v in b.items() if k != "y"}) <= 1e-9
