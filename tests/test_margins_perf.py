"""The fast frequency sweep of the multi-loop disk margin against its reference (fbwhq.loops.margins).

``_sweep_fast`` (branch and bound: every diagonal D bounds mu at every frequency, a simplex stops once below the
running maximum) must give what ``_sweep_reference`` gives: ``_mu_upper`` optimised at every frequency, the first
maximum in descending sigma_max order. The whole ``multiloop_disk_margin`` result (alpha, frequency, bounds, worst
perturbation) is compared with ``FAST_SWEEP`` on and off; no timings here (benchmarks/results/margins.md).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fbwhq.loops.margins as mg
from fbwhq.loops import LoopAtInputs


def _both(loop, **kw):
    old = mg.FAST_SWEEP
    try:
        mg.FAST_SWEEP = False
        ref = mg.multiloop_disk_margin(loop, **kw)
        mg.FAST_SWEEP = True
        fast = mg.multiloop_disk_margin(loop, **kw)
    finally:
        mg.FAST_SWEEP = old
    return fast, ref


def _same(fast, ref):
    # the same optimisations at the frequencies that matter: equal, not merely close
    assert fast == ref


@pytest.fixture(scope="module")
def design_loops():
    """The first loop each design gates: 1g place (large gains, alpha 0.073 near 6e-6 rad/s, where the Osborne
    screen ruled out no frequency), 1g LQR and structured, 2e LQR, 1a structured."""
    from fbwhq.design import design
    from fbwhq.model import load_model

    out = {}
    orig = mg.multiloop_disk_margin
    for case, method in (("1g", "place"), ("1g", "lqr"), ("1g", "structured"), ("2e", "lqr"), ("1a", "structured")):
        caught = []

        def spy(loop, **kw):
            caught.append(loop)
            return orig(loop, **kw)

        mg.multiloop_disk_margin = spy
        try:
            design(load_model(case), "level1", method=method, checks=False)
        finally:
            mg.multiloop_disk_margin = orig
        out[case, method] = caught[0]
    return out


@pytest.mark.parametrize("key", [("1g", "place"), ("1g", "lqr"), ("1g", "structured"), ("2e", "lqr"),
                                 ("1a", "structured")])
def test_fast_sweep_equals_reference_on_design_loops(design_loops, key):
    loop = design_loops[key]
    fast, ref = _both(loop)
    _same(fast, ref)
    if fast["frequency"] is None:
        return
    # re-verified with plain numpy: the worst perturbation puts I + L(jw) F on the singular set (a closed-loop
    # pole at j w), and its size |Delta_i| = 1/mu_lower is within the optimiser's tolerance of 1/mu_upper
    w = fast["frequency"]
    L = np.linalg.solve(1j * w * np.eye(loop.A.shape[0]) - loop.A, loop.B)
    L = loop.C @ L + loop.D
    F = np.array(fast["worst_perturbation"]["gain_factor"]) * np.exp(
        1j * np.radians(fast["worst_perturbation"]["phase_deg"]))
    sv = np.linalg.svd(np.eye(loop.n_inputs) + L * F[None, :], compute_uv=False)
    assert sv[-1] <= 1e-6 * sv[0]
    assert fast["mu_lower"] == pytest.approx(fast["mu_upper"], rel=1e-6)


def test_1g_place_loop_values(design_loops):
    # the case of the issue: alpha 0.0732 near 6.2e-6 rad/s (printed to 3 digits in the brief)
    r = mg.multiloop_disk_margin(design_loops["1g", "place"])
    assert r["alpha"] == pytest.approx(0.0732, abs=5e-5)
    assert r["frequency"] == pytest.approx(6.2e-6, abs=5e-8)


def test_mu_upper_stop_below_keeps_the_path():
    rng = np.random.default_rng(3)
    for _ in range(5):
        M = rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3))
        v, x = mg._mu_upper(M)
        # a threshold never reached: the same simplex, the same result to the bit
        v0, x0 = mg._mu_upper(M, stop_below=0.0)
        assert v0 == v and np.array_equal(x0, x)
        # a threshold above the minimum: stops at a vertex below it, which bounds the minimum from above
        vs, xs = mg._mu_upper(M, stop_below=v * 1.01)
        assert v <= vs < v * 1.01
        e = np.concatenate([[1.0], np.exp(xs)])
        assert np.linalg.norm(e[:, None] * M / e[None, :], 2) == pytest.approx(vs, rel=1e-14)


def _stack(seed, n, p, repeats):
    """A family ``S_i (M0 + c_i M1) S_i^-1``: diagonal similarities ``S_i`` leave mu unchanged but move sigma_max
    and the Osborne bound, and small ``c_i`` put many frequencies within the screening slack of the maximum (the
    plateau of the 1g place loop); ``repeats`` copies of the reference's maximum are exact ties (the first in the
    reference order must win)."""
    rng = np.random.default_rng(seed)
    M0, M1 = (rng.normal(size=(p, p)) + 1j * rng.normal(size=(p, p)) for _ in range(2))
    c = 10.0 ** rng.uniform(-12, 0, size=n) * rng.choice([-1, 1], size=n)
    s = np.exp(rng.normal(scale=1.5, size=(n, p)))
    Mw = s[:, :, None] * (M0[None] + c[:, None, None] * M1[None]) / s[:, None, :]
    if repeats:
        _, k, _ = mg._sweep_reference(Mw)
        Mw[rng.integers(0, n, size=repeats)] = Mw[k]
    return Mw


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 30), p=st.integers(2, 4), repeats=st.integers(0, 3))
def test_fast_sweep_equals_reference_on_random_stacks(seed, n, p, repeats):
    Mw = _stack(seed, n, p, repeats)
    bf, i_f, df = mg._sweep_fast(Mw)
    br, i_r, dr = mg._sweep_reference(Mw)
    assert (bf, i_f) == (br, i_r) and np.array_equal(df, dr)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), N=st.integers(2, 6), p=st.integers(2, 3))
def test_fast_sweep_equals_reference_on_random_loops(seed, N, p):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N, N)) - 2.0 * np.eye(N)
    B = rng.normal(size=(N, p))
    C = rng.normal(size=(p, N)) * np.exp(rng.normal(scale=1.5))
    loop = LoopAtInputs(A=A, B=B, C=C, D=np.zeros((p, p)), inputs=tuple(f"u{i}" for i in range(p)),
                        states=tuple(f"x{i}" for i in range(N)))
    w = np.concatenate([[0.0], np.logspace(-3, 2, 40)])
    fast, ref = _both(loop, w=w)
    _same(fast, ref)
