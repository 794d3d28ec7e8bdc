"""Issue 16 (second wave): the structured SQP's overhead cuts give the reference paths' answers bit for bit.

* the Clarabel QP with its matrices built once per shape and refilled in place (:class:`_QPStructure`) against
  :func:`_solve_qp_clarabel_reference` (``scipy.sparse`` matrices built at every call) on the sub-problems of real
  SQP runs (elastic, restoration, shapes interleaved; in another thread);
* the continuity naming's checks on Python complex (:meth:`_Groups._carry`) against the numpy version written here;
* the vectorised constraints with per-plan index arrays (:func:`_constraints`) against the previous vectorised
  evaluation written here, bit for bit;
* the Schur projector with its ordering test on Python complex (:func:`fbwhq.core.modes.spectral_projector`) against
  the numpy ordering test (``_spectral_projector_reference``), bit for bit (seed-case loops and random matrices with repeated roots);
* ``_above`` against ``numpy.max(values[idx]) > bound`` (hypothesis, NaN and inf included);
* whole structured designs (one model and several) with every fast path (also the starts' ranking evaluations
  reused as each run's first, ``REUSE_START_EVALUATIONS``) against every reference path: the same gains, kept
  start, iterations, per-start records and histories.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from fbwhq.core.modes import _spectral_projector_reference, spectral_projector
from fbwhq.synthesis import structured as st

from synthesis_support import CASES  # noqa: E402
from synthesis_support import structured_problem as _problem  # noqa: E402


# --------------------------------------------------------------------------- reference paths (before the cuts)

def _carry_reference(self, k, w):
    """:meth:`_Groups._carry` as it was (numpy per root)."""
    from scipy.optimize import linear_sum_assignment

    k0, w0, dw0, kap0, g0 = self.ref
    if len(w0) != len(w):
        return None
    pred = w0 + np.where(kap0 <= st.KAPPA_EIG, (np.asarray(k, float) - k0) @ dw0, 0.0)
    gid = np.full(len(w0), -1)
    sets = self._index_sets(g0)
    for j, (_, _, idx) in enumerate(sets):
        gid[list(idx)] = j
    if np.any(gid < 0):
        return None
    cost = np.abs(pred[:, None] - w[None, :])
    r, c = linear_sum_assignment(cost)
    other = gid[:, None] != gid[None, :]
    dp = np.abs(pred[:, None] - pred[None, :])
    gap = np.where(other, dp, np.inf).min(axis=1)
    if not np.all(cost[r, c] <= st.CARRY_FRACTION * gap[r]):
        return None
    m = dict(zip(r.tolist(), c.tolist()))
    out = {"airframe": {}, "augmented": {}}
    for kind, nm, idx in sets:
        new = sorted(m[i] for i in idx)
        z = w[new]
        if len(new) == 1 and z[0].imag != 0.0:
            return None
        if len(new) == 2 and not (np.all(z.imag == 0.0) or z[0] == np.conj(z[1])):
            return None
        out["airframe" if kind == "a" else "augmented"][nm] = new
    out["ambiguous"] = [sorted(m[i] for i in a) for a in g0.get("ambiguous", [])]
    return out


def _constraints_reference(loop, k, targets, groups=None, fresh=False, cache=None):
    """:func:`_constraints` as it was (index arrays per call, numpy max per group)."""
    A = loop.A_cl(k)
    w, vl, vr, den, kappa = st._eig_lr(A)
    with np.errstate(all="ignore"):
        dw = np.einsum("ji,kjl,li->ki", vl.conj(), loop.E, vr) / den
    grp = (groups or st._Groups(loop.names))(A, k, (w, vl, vr), dw, kappa, fresh=fresh)
    cache = {} if cache is None else cache
    specs, notes = st._group_specs(grp, targets, cache.setdefault("bounds", {}))
    key = tuple((tag, len(idx)) for tag, idx, _ in specs)
    plan = cache.get(key)
    if plan is None:
        plan = cache[key] = st._Plan(specs)
    nk, ng = len(k), len(specs)
    x1, x0, size = np.zeros(ng), np.zeros(ng), np.zeros(ng)
    dx1, dx0 = np.zeros((ng, nk)), np.zeros((ng, nk))
    sz = np.array(plan.sizes, int)
    idx = [list(s[1]) for s in specs]
    p2 = np.flatnonzero(sz == 2)
    p1 = np.flatnonzero(sz == 1)
    if p2.size:
        i1 = np.array([idx[j][0] for j in p2])
        i2 = np.array([idx[j][1] for j in p2])
        l1, l2, d1, d2 = w[i1], w[i2], dw[:, i1].T, dw[:, i2].T
        x1[p2] = -(l1 + l2).real
        x0[p2] = (l1 * l2).real
        dx1[p2] = -(d1 + d2).real
        dx0[p2] = (d1 * l2[:, None] + l1[:, None] * d2).real
    if p1.size:
        i0 = np.array([idx[j][0] for j in p1])
        x1[p1] = w[i0].real
        dx1[p1] = dw[:, i0].T.real
    for j in range(ng):
        if np.max(kappa[idx[j]]) > st.KAPPA_EIG:
            c = st._coeffs_of_group(loop, A, w, vl, vr, den, kappa, dw, idx[j])
            if c[0] == "root":
                x1[j], dx1[j] = c[1], c[2]
            else:
                x1[j], x0[j], dx1[j], dx0[j] = c[1], c[2], c[3], c[4]
    size[p2] = np.sqrt(np.abs(x0[p2]))
    size[p1] = np.abs(x1[p1])
    scale = np.maximum(np.maximum(plan.static, size), 0.02)
    sc = scale[plan.gi] ** plan.pw
    a = plan.alpha + np.where(plan.floor, (0.05 * scale[plan.gi]) ** 2, 0.0)
    x1r, x0r = x1[plan.gi], x0[plan.gi]
    sq = np.sqrt(np.maximum(x0r, 1e-12))
    g = (a + plan.beta * x1r + plan.gamma * x0r + plan.delta * sq + plan.eta * x1r * x1r) / sc
    c1 = plan.beta + 2 * plan.eta * x1r
    c0 = plan.gamma + plan.delta / (2 * sq)
    G = (c1[:, None] * dx1[plan.gi] + c0[:, None] * dx0[plan.gi]) / sc[:, None]
    return list(plan.names), g, G.reshape(len(g), nk), notes


def _reference_paths(mp):
    """Every fast path of this wave replaced by its reference (inside a monkeypatch context)."""
    mp.setattr(st, "_solve_qp_clarabel", st._solve_qp_clarabel_reference)
    mp.setattr(st._Groups, "_carry", _carry_reference)
    mp.setattr(st, "_constraints", _constraints_reference)
    mp.setattr(st, "REUSE_START_EVALUATIONS", False)
    mp.setattr(st, "spectral_projector", _spectral_projector_reference)


def _capture_qps(case, monkeypatch, variants=((True, True), (False, False))):
    m, tg, _ = _problem(case)
    calls = []
    fast = st._solve_qp_clarabel

    def spy(*a, **kw):
        calls.append((a, kw))
        return fast(*a, **kw)

    with monkeypatch.context() as mp:
        mp.setattr(st, "_solve_qp_clarabel", spy)
        st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed, variants=variants)
    return calls


def _same(a, b):
    return (a[0] is None and b[0] is None) or (np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]))


# --------------------------------------------------------------------------- QP

@pytest.mark.parametrize("case", ["1d", "2e"])
def test_qp_with_structure_built_once_equals_reference_bit_for_bit(case, monkeypatch):
    calls = _capture_qps(case, monkeypatch)
    kinds = {(len(a[0]), len(a[2]), kw.get("elastic", True)) for a, kw in calls}
    assert len(calls) > 50 and len(kinds) >= 2  # several shapes, elastic and restoration sub-problems
    assert any(not kw.get("elastic", True) for _, kw in calls)
    for a, kw in calls:
        assert _same(st._solve_qp_clarabel(*a, **kw), st._solve_qp_clarabel_reference(*a, **kw))
    for a, kw in reversed(calls):  # shapes in the other order: no value left over from another call
        assert _same(st._solve_qp_clarabel(*a, **kw), st._solve_qp_clarabel_reference(*a, **kw))


def test_qp_structure_memo_is_per_thread_and_bounded(monkeypatch):
    calls = _capture_qps("2e", monkeypatch, variants=((True, True),))[:40]
    ref = [st._solve_qp_clarabel_reference(*a, **kw) for a, kw in calls]
    out = []
    t = threading.Thread(target=lambda: out.extend(st._solve_qp_clarabel(*a, **kw) for a, kw in calls))
    t.start()
    t.join()
    assert len(out) == len(ref) and all(_same(x, y) for x, y in zip(out, ref))
    monkeypatch.setattr(st, "QP_STRUCTURES_MAX", 1)
    for (a, kw), r in zip(calls, ref):
        assert _same(st._solve_qp_clarabel(*a, **kw), r)
        assert len(st._QP_LOCAL.shapes) == 1


# --------------------------------------------------------------------------- naming and constraints

@pytest.mark.parametrize("case", CASES)
def test_carry_on_python_complex_equals_numpy_carry(case):
    _, tg, loop = _problem(case)
    rng = np.random.default_rng(21)
    nk = loop.E.shape[0]
    tried = carried = 0
    for _ in range(6):
        k = rng.normal(0.0, 0.5, nk) * rng.choice([0.1, 1.0, 3.0])
        c = st._loop_constraints(loop, tg)
        c(k)
        for step in (1e-4, 1e-3, 1e-2, 0.1, 0.5):
            k1 = k + step * rng.normal(0.0, 1.0, nk)
            w = np.linalg.eigvals(loop.A_cl(k1))
            got, want = c.groups._carry(k1, w), _carry_reference(c.groups, k1, w)
            assert got == want
            tried += 1
            carried += got is not None
    assert carried > 0 and carried < tried  # both outcomes exercised


@pytest.mark.parametrize("case", CASES)
def test_constraints_with_plan_indices_equal_previous_evaluation_bit_for_bit(case, monkeypatch):
    _, tg, loop = _problem(case)
    rng = np.random.default_rng(22)
    nk = loop.E.shape[0]
    for kappa_eig in (st.KAPPA_EIG, -1.0):  # -1: every group through the restriction branch
        monkeypatch.setattr(st, "KAPPA_EIG", kappa_eig)
        for _ in range(8):
            k = rng.normal(0.0, 0.5, nk) * rng.choice([0.1, 1.0, 3.0])
            n1, g1, G1, no1 = st._constraints(loop, k, tg)
            n2, g2, G2, no2 = _constraints_reference(loop, k, tg)
            assert n1 == n2 and no1 == no2
            np.testing.assert_array_equal(g1, g2)
            np.testing.assert_array_equal(G1, G2)


@pytest.mark.parametrize("case", CASES)
def test_spectral_projector_with_python_ordering_equals_core_bit_for_bit(case):
    _, _, loop = _problem(case)
    rng = np.random.default_rng(23)
    nk = loop.E.shape[0]
    for k in [np.zeros(nk)] + [rng.normal(0.0, 0.5, nk) * rng.choice([0.1, 1.0, 3.0]) for _ in range(4)]:
        A = loop.A_cl(k)
        w = np.linalg.eigvals(A)
        for i in range(len(w)):
            for grp in ([i], [i, (i + 1) % len(w)], [i, (i + 1) % len(w), (i + 2) % len(w)]):
                np.testing.assert_array_equal(spectral_projector(A, w, grp), _spectral_projector_reference(A, w, grp))


@settings(max_examples=60, deadline=None)
@given(seed=hs.integers(0, 2 ** 32 - 1), n=hs.integers(2, 7), repeat=hs.booleans())
def test_spectral_projector_equals_core_on_random_matrices(seed, n, repeat):
    rng = np.random.default_rng(seed)
    D = np.diag(rng.normal(0.0, 2.0, n))
    if repeat:  # a repeated root (a Jordan block when the off-diagonal entry is nonzero)
        D[1, 1] = D[0, 0]
        D[0, 1] = rng.choice([0.0, 1.0])
    S = rng.normal(0.0, 1.0, (n, n)) + 3 * np.eye(n)
    A = S @ D @ np.linalg.inv(S)
    w = np.linalg.eigvals(A)
    grp = sorted(rng.choice(n, size=int(rng.integers(1, n)), replace=False).tolist())
    np.testing.assert_array_equal(spectral_projector(A, w, grp), _spectral_projector_reference(A, w, grp))


_floats = hs.one_of(hs.floats(allow_nan=True, allow_infinity=True, width=64), hs.sampled_from([1e4, 1e4 + 1e-12]))


@settings(max_examples=300, deadline=None)
@given(values=hs.lists(_floats, min_size=1, max_size=8), data=hs.data())
def test_above_equals_numpy_max(values, data):
    idx = data.draw(hs.lists(hs.integers(0, len(values) - 1), min_size=1, max_size=3))
    bound = data.draw(hs.sampled_from([1e4, 0.0, -np.inf]))
    with np.errstate(invalid="ignore"):
        want = bool(np.max(np.asarray(values)[idx]) > bound)
    assert st._above(values, idx, bound) == want


# --------------------------------------------------------------------------- whole designs

def _summary(r):
    return (r.gains, r.start, r.iterations, r.status, r.starts, r.history, r.notes)


@pytest.mark.parametrize("case", ["1d", "2a", "2e"])
def test_structured_design_fast_paths_equal_reference_paths(case, monkeypatch):
    m, tg, _ = _problem(case)
    fast = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    with monkeypatch.context() as mp:
        _reference_paths(mp)
        ref = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    assert _summary(fast) == _summary(ref)
    assert fast.ok == ref.ok and fast.margin_ok == ref.margin_ok
    # the answer re-verified with plain numpy eigenvalues
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(fast.A_cl)), np.sort_complex(fast.eigenvalues),
                               rtol=1e-12, atol=1e-12)


def test_structured_multi_fast_paths_equal_reference_paths(monkeypatch):
    from fbwhq.loops.robustness import uncertainty_from_model
    from fbwhq.synthesis.structured_multi import structured_multi_design

    m, tg, _ = _problem("2e")
    A, B, _ = uncertainty_from_model(m, rel=0.1).sample(2, seed=3, kind="vertices")
    models = [m] + [m.replace(A=A[i], B=B[i]) for i in range(2)]
    kw = {"lqr_starts": False, "max_iter": 40}
    fast = structured_multi_design(models, tg, **kw)
    with monkeypatch.context() as mp:
        _reference_paths(mp)
        ref = structured_multi_design(models, tg, **kw)
    assert (fast.gains, fast.start, fast.iterations, fast.status, fast.starts) == \
        (ref.gains, ref.start, ref.iterations, ref.status, ref.starts)
    assert len(fast.starts) >= 2  # one start, both SQP variants: the reused evaluation cloned twice
    assert fast.ok == ref.ok and fast.ok_per_model == ref.ok_per_model
