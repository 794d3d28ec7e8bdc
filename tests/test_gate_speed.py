"""Issue 16 (session 5): the faster evaluation of a candidate design gives the numbers of its reference paths.

Each fast path of ``loops.margins`` / ``loops.responses`` is compared with its reference, bit for bit (``==``,
``array_equal``), not to a tolerance: they are the same operations on the same numbers, called with less around them.

* ``_sigma_of`` (the D-scaled sigma_max the mu upper bound's simplex minimises) and ``_mu_lower``'s spectral radius by
  numpy's kernels without their wrappers (``DIRECT_KERNELS``) against ``numpy.linalg.svd`` / ``eigvals``;
* ``point_response`` (one frequency) against ``freqresp``;
* ``_osborne_bounds`` with the short sums written out (``OSBORNE_SUMS``) against ``where(...).sum``/``sum``;
* ``_maximise`` keeping the search's maximum where a bound shows the grid value cannot win (``SKIP_BOUNDED_END``);
* ``_lti_foh`` with repeated input columns (one exponential each) and ``simulate_many`` of several scenarios against
  the same computation one scenario at a time;
* the whole acceptance gate (``checks.gate_of``) on bundled designs with every switch off: ``to_dict()`` equal.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq.design import checks
from fbwhq.loops import margins as mg
from fbwhq.loops import responses as rs

from synthesis_support import designed_controller as _setup  # noqa: E402

SWITCHES = (("DIRECT_KERNELS", False), ("SKIP_BOUNDED_END", False), ("OSBORNE_SUMS", False))


def _reference(monkeypatch):
    for name, value in SWITCHES:
        monkeypatch.setattr(mg, name, value)


def _random_complex(seed, p, spread):
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.uniform(-spread, spread, size=(p, p))
    return (rng.normal(size=(p, p)) + 1j * rng.normal(size=(p, p))) * scale


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p=st.integers(2, 4), spread=st.floats(0.0, 6.0))
def test_sigma_of_direct_kernel_is_numpy_svd_bit_for_bit(seed, p, spread):
    M = _random_complex(seed, p, spread)
    xs = np.random.default_rng(seed + 1).normal(scale=3.0, size=(5, p - 1))
    fast = mg._sigma_of(M)
    old = mg.DIRECT_KERNELS
    try:
        mg.DIRECT_KERNELS = False
        ref = mg._sigma_of(M)
    finally:
        mg.DIRECT_KERNELS = old
    for x in xs:
        ed = np.concatenate([[1.0], np.exp(x)])
        expected = float(np.linalg.svd((ed[:, None] * M) / ed[None, :], compute_uv=False)[0])
        assert fast(x) == expected == ref(x)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p=st.integers(1, 3))
def test_mu_bounds_with_direct_kernels_equal_the_public_functions(seed, p):
    M = _random_complex(seed, p, 1.0)
    fast_u, fast_l = mg._mu_upper(M), mg._mu_lower(M)
    old = mg.DIRECT_KERNELS
    try:
        mg.DIRECT_KERNELS = False
        ref_u, ref_l = mg._mu_upper(M), mg._mu_lower(M)
    finally:
        mg.DIRECT_KERNELS = old
    assert fast_u[0] == ref_u[0] and np.array_equal(fast_u[1], ref_u[1])
    assert fast_l[0] == ref_l[0] and np.array_equal(fast_l[1], ref_l[1])
    assert fast_l[0] <= fast_u[0] * (1 + 1e-9)   # lower bound below the upper bound (the invariant)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 9), p=st.integers(1, 3), q=st.integers(1, 3))
def test_point_response_is_freqresp_bit_for_bit(seed, n, p, q):
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, p))
    C, D = rng.normal(size=(q, n)), rng.normal(size=(q, p))
    f = mg.point_response(A, B, C, D)
    for x in np.concatenate([[0.0], 10.0 ** rng.uniform(-4, 3, size=6)]):
        assert np.array_equal(f(x), mg.freqresp(A, B, C, D, [x])[0])


def test_point_response_singular_raises_as_freqresp():
    A = np.array([[0.0, 1.0], [-4.0, 0.0]])   # poles at +/- 2j: jw I - A singular at w = 2
    B, C, D = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    with pytest.raises(np.linalg.LinAlgError):
        mg.freqresp(A, B, C, D, [2.0])
    with pytest.raises(np.linalg.LinAlgError):
        mg.point_response(A, B, C, D)(2.0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 50), p=st.integers(1, 5), spread=st.floats(0.0, 8.0))
def test_osborne_bounds_written_out_equal_numpy_sums(seed, n, p, spread):
    rng = np.random.default_rng(seed)
    Mw = (rng.normal(size=(n, p, p)) + 1j * rng.normal(size=(n, p, p))) * 10.0 ** rng.uniform(-spread, spread,
                                                                                             size=(n, p, p))
    Mw[rng.random(size=Mw.shape) < 0.1] = 0.0   # exact zeros (decoupled loops)
    fast = mg._osborne_bounds(Mw)
    old = mg.OSBORNE_SUMS
    try:
        mg.OSBORNE_SUMS = False
        ref = mg._osborne_bounds(Mw)
    finally:
        mg.OSBORNE_SUMS = old
    assert np.array_equal(fast, ref)
    # an upper bound of mu: at least the spectral radius (a lower bound of mu) where finite
    rho = np.max(np.abs(np.linalg.eigvals(Mw)), axis=1)
    ok = np.isfinite(fast)
    assert np.all(fast[ok] >= rho[ok] * (1 - 1e-9))


@settings(max_examples=40, deadline=None)
@given(c=st.floats(0.5, 50.0), peak=st.floats(-1.0, 1.0), slack=st.floats(0.0, 0.2))
def test_maximise_with_a_bound_equals_maximise_without(c, peak, slack):
    # a smooth peak near w[i] = 1 (log spacing 0.1), bound = f + slack >= f
    w = np.exp(np.array([-0.1, 0.0, 0.1]))

    def f(x):
        return 2.0 - c * (np.log(x) - 0.1 * peak) ** 2

    fast = mg._maximise(f, w, 1, bound=lambda x: f(x) + slack)
    old = mg.SKIP_BOUNDED_END
    try:
        mg.SKIP_BOUNDED_END = False
        ref = mg._maximise(f, w, 1, bound=lambda x: f(x) + slack)
    finally:
        mg.SKIP_BOUNDED_END = old
    assert fast == ref == mg._maximise(f, w, 1)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8), steps=st.integers(10, 200))
def test_lti_foh_repeated_columns_equal_each_column_alone(seed, n, steps):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 2 * np.eye(n)
    e = rng.normal(size=n)
    E = np.column_stack([e, rng.normal(size=n), e])     # columns 0 and 2 equal: one exponential for both
    U = rng.normal(size=(3, steps))
    X = rs._lti_foh(A, E, U, 0.01)
    for s in range(3):
        assert np.array_equal(X[:, :, s], rs._lti_foh(A, E[:, [s]], U[[s]], 0.01)[:, :, 0])


@pytest.fixture(scope="module")
def designs():
    return {"2e-lqr": _setup("2e", "lqr"), "1a-structured": _setup("1a", "structured")}


def test_simulate_many_equals_one_scenario_at_a_time(designs):
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    sc = rs.default_scenarios(loop.inputs, plant_states=loop.elements["plant_states"])
    many = rs.simulate_many(loop, sc, plant_A=m.A, speed=m.condition.speed)
    for s, r in zip(sc, many):
        one = rs.simulate_many(loop, [s], plant_A=m.A, speed=m.condition.speed)[0]
        assert one.to_dict(traces=True) == r.to_dict(traces=True)


@pytest.mark.parametrize("name", ["2e-lqr", "1a-structured"])
def test_gate_equals_the_gate_with_every_switch_off(designs, name, monkeypatch):
    """The acceptance gate of a bundled design (margins, multi-loop disk margin, responses) with the session-5 fast
    paths and with all of them off: equal dictionaries (every number bit for bit), twice in a row."""
    m, spec, cls, cat, lim, ctl = designs[name]
    loop, _ = checks.aircraft_loop(m, ctl, lim)
    cl = checks.closed_loop_assessment(loop.closed_loop(), list(loop.states), m, spec, cls, cat)
    fast = [checks.gate_of(m, loop, cl, 1, lim).to_dict() for _ in range(2)]
    _reference(monkeypatch)
    ref = checks.gate_of(m, loop, cl, 1, lim).to_dict()
    assert fast[0] == ref and fast[1] == ref
    assert ref["margins"]["multiloop_disk_margin"]["alpha"] > 0   # a stable loop: the sweep and refinement ran
