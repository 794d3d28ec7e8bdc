"""Issue 16: the structured SQP's faster evaluation gives the values of the slower reference paths.

* constraint values and gradients from the eigenvector derivatives ``d lambda / d k = l^H E r / l^H r``
  against the invariant-subspace restriction (Schur projector + SVD) on every group (tolerance 1e-8
  relative: the eigenvector sums lose about eps * kappa^2 with kappa <= KAPPA_EIG = 1e4);
* the vectorised rows (:class:`_Plan`) against the row-by-row construction (:func:`_coeff_constraints`);
* the namer with eigenvector participation (``closed_loop_groups(eig=...)``) against the Schur projector one;
* the Clarabel QP against the IPOPT QP on elastic sub-problems (the same convex problem: the same step);
* names carried by continuity equal the names from scratch on a small step, and an ambiguous step is named
  from scratch.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from fbwhq.core.naming import _closed_loop_groups_reference, closed_loop_groups
from fbwhq.synthesis import structured as st

from synthesis_support import CASES  # noqa: E402
from synthesis_support import structured_problem as _problem  # noqa: E402


def _gains(rng, n, count=12):
    return [rng.normal(0.0, 0.5, n) * rng.choice([0.1, 1.0, 3.0]) for _ in range(count)]


@pytest.mark.parametrize("case", CASES)
def test_eigenvector_gradients_equal_the_restriction(case, monkeypatch):
    _, tg, loop = _problem(case)
    rng = np.random.default_rng(16)
    for k in _gains(rng, loop.E.shape[0]):
        n1, g1, G1, _ = st._constraints(loop, k, tg)
        with monkeypatch.context() as mp:
            mp.setattr(st, "KAPPA_EIG", -1.0)  # every group by the Schur-projector restriction
            n2, g2, G2, _ = st._constraints(loop, k, tg)
        assert n1 == n2
        np.testing.assert_allclose(g1, g2, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(G1, G2, rtol=1e-8, atol=1e-8 * max(1.0, np.abs(G2).max()))


@pytest.mark.parametrize("case", CASES)
def test_vectorised_rows_equal_row_by_row(case):
    _, tg, loop = _problem(case)
    rng = np.random.default_rng(17)
    cache = {}
    for k in _gains(rng, loop.E.shape[0]):
        a = st._constraints(loop, k, tg, cache=cache)
        b = st._constraints_by_rows(loop, k, tg)
        assert a[0] == b[0] and a[3] == b[3]
        np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b[1]).max()))
        np.testing.assert_allclose(a[2], b[2], rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b[2]).max()))


@pytest.mark.parametrize("case", CASES)
def test_namer_with_eigenvectors_names_as_the_schur_namer(case):
    _, _, loop = _problem(case)
    rng = np.random.default_rng(18)
    for k in _gains(rng, loop.E.shape[0], 20):
        A = loop.A_cl(k)
        g1 = _closed_loop_groups_reference(A, loop.names)  # the Schur projector namer (core/naming.py)
        g2 = closed_loop_groups(A, loop.names, eig=scipy.linalg.eig(A, left=True, right=True))

        def roots(g):
            w = g["eigenvalues"]
            return {kind: {nm: sorted(np.round(w[i], 7) for i in ix) for nm, ix in g[kind].items()}
                    for kind in ("airframe", "augmented")}

        assert roots(g1) == roots(g2)


def test_clarabel_qp_equals_ipopt_qp_on_elastic_subproblems():
    _, tg, loop = _problem("2e")
    rng = np.random.default_rng(19)
    nk = loop.E.shape[0]
    s = rng.uniform(0.2, 0.6, nk)
    H = np.diag(2 / s ** 2)
    for k in _gains(rng, nk, 6):
        _, g, G, _ = st._constraints(loop, k, tg)
        tr = np.full(nk, 0.3)
        for kw in ({"H": H}, {}):
            d1, l1 = st._solve_qp_clarabel(k, s, g, G, tr, 100.0, **kw)
            d2, l2 = st._solve_qp_ipopt(k, s, g, G, tr, 100.0, **kw)
            np.testing.assert_allclose(d1, d2, atol=1e-6)
            assert np.all(np.abs(d1) <= tr + 1e-8)
            np.testing.assert_allclose(l1, l2, atol=1e-4 * max(1.0, np.abs(l2).max()))


def test_restoration_qp_is_inside_its_trust_region_or_the_least_violation():
    _, tg, loop = _problem("2e")
    rng = np.random.default_rng(20)
    nk = loop.E.shape[0]
    s = np.full(nk, 0.4)
    for k in _gains(rng, nk, 6):
        _, g, G, _ = st._constraints(loop, k, tg)
        tr = np.full(nk, 0.3)
        d, _ = st._solve_qp_clarabel(k, s, g, G, tr, 100.0, elastic=False)
        assert d is not None and np.all(np.abs(d) <= tr + 1e-8)


def test_names_carried_on_a_small_step_equal_names_from_scratch_and_a_jump_is_renamed():
    _, tg, loop = _problem("2e")
    c = st._loop_constraints(loop, tg)
    k = np.array([0.3, 0.2, 0.1, 0.2, 0.05, 0.3, 0.2])[:loop.E.shape[0]]
    c(k)
    assert c.groups.counts == {"scratch": 1, "carried": 0}
    carried = c(k * 1.001)
    assert c.groups.counts["carried"] == 1
    fresh = c.fresh(k * 1.001)
    assert carried[0] == fresh[0]
    np.testing.assert_array_equal(carried[1], fresh[1])
    c(np.zeros_like(k))  # a jump to zero gains: repeated actuator roots, no unambiguous match
    assert c.groups.counts["scratch"] == 3


def test_structured_design_meets_targets_verified_by_numpy_eigenvalues():
    m, tg, loop = _problem("2e")
    r = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed,
                             variants=((True, True),))
    assert r.ok
    A_cl = loop.A_cl([r.gains[n] for n in loop.arch.names])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A_cl)), np.sort_complex(r.eigenvalues),
                               rtol=1e-9, atol=1e-12)
    ok, viol = st.satisfied(A_cl, loop.names, tg)
    assert ok, viol


def test_structured_multi_one_gain_set_verified_on_every_model():
    from fbwhq.loops.robustness import uncertainty_from_model
    from fbwhq.synthesis.structured_multi import structured_multi_design

    m, tg, _ = _problem("2e")
    A, B, _ = uncertainty_from_model(m, rel=0.1).sample(1, seed=3, kind="vertices")
    models = [m, m.replace(A=A[0], B=B[0])]
    r = structured_multi_design(models, tg, variants=((True, True),), lqr_starts=False, max_iter=40)
    for model, A_cl, names in zip(models, r.A_cl, r.state_names):
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A_cl)),
                                   np.sort_complex(r.eigenvalues[models.index(model)]), rtol=1e-9, atol=1e-12)
        assert st.satisfied(A_cl, names, tg)[0] == r.ok_per_model[models.index(model)]
    assert r.ok, r.violations
