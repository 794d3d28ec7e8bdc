"""Issue 16 (session 5): the structured SQP's evaluation cuts give the previous paths' answers bit for bit.

* the eigenvalue gradients ``l^H E_k r / l^H r`` from each ``E_k``'s one nonzero row (:func:`_eig_gradients`)
  against the einsum over every row (``"ji,kjl,li->ki"``), compared as bytes (signed zeros included): on the
  seed cases' loops and on random matrices (hypothesis);
* the condition numbers of :func:`_eig_lr` (numpy's vector 2-norm written out) against ``numpy.linalg.norm``;
* the nearest-root permutation (:func:`_assignment`) against ``scipy.optimize.linear_sum_assignment`` (hypothesis:
  random, tied and conjugate-symmetric costs; the costs of a real SQP run);
* the constraint evaluation with memoised group structures and the restriction loop skipped when no kappa exceeds
  ``KAPPA_EIG`` (:func:`_constraints`) against the previous evaluation written here, along carried SQP paths;
* whole structured designs (one model and several) with every fast path against every previous path: the same
  gains, kept start, iterations, per-start records, histories and notes.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs
from scipy.optimize import linear_sum_assignment

from fbwhq.synthesis import structured as st

from synthesis_support import CASES  # noqa: E402
from synthesis_support import structured_problem as _problem  # noqa: E402


# --------------------------------------------------------------------------- previous paths (session 4's code)

def _eig_lr_previous(A):
    w, vr = np.linalg.eig(A)
    try:
        with np.errstate(all="ignore"):
            vlh = np.linalg.inv(vr)
        if not np.all(np.isfinite(vlh)):
            raise np.linalg.LinAlgError("eigenvector matrix singular")
        vl = vlh.conj().T
        den = np.ones(len(w), complex)
        kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
        return w, vl, vr, den, kappa
    except np.linalg.LinAlgError:
        import scipy.linalg

        w, vl, vr = scipy.linalg.eig(A, left=True, right=True)
        den = np.sum(vl.conj() * vr, axis=0)
        num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
        with np.errstate(divide="ignore"):
            kappa = np.where(np.abs(den) > 0, num / np.maximum(np.abs(den), 1e-300), np.inf)
        return w, vl, vr, den, kappa


def _dw_previous(loop, vl, vr, den):
    with np.errstate(all="ignore"):
        return np.einsum("ji,kjl,li->ki", vl.conj(), loop.E, vr) / den


def _carry_previous(self, k, w):
    """``_Groups._carry`` of session 4 (index sets per call, ``linear_sum_assignment`` always)."""
    k0, w0, dw0, kap0, g0 = self.ref
    if len(w0) != len(w):
        return None
    pred = w0 + np.where(kap0 <= st.KAPPA_EIG, (np.asarray(k, float) - k0) @ dw0, 0.0)
    sets = self._index_sets(g0)
    gl = [-1] * len(w0)
    for j, (_, _, idx) in enumerate(sets):
        for i in idx:
            gl[i] = j
    if min(gl, default=0) < 0:
        return None
    gid = np.array(gl)
    cost = np.abs(pred[:, None] - w[None, :])
    r, c = linear_sum_assignment(cost)
    other = gid[:, None] != gid[None, :]
    dp = np.abs(pred[:, None] - pred[None, :])
    gap = np.where(other, dp, np.inf).min(axis=1)
    if not np.all(cost[r, c] <= st.CARRY_FRACTION * gap[r]):
        return None
    m = dict(zip(r.tolist(), c.tolist()))
    wl = w.tolist()
    out = {"airframe": {}, "augmented": {}}
    for kind, nm, idx in sets:
        new = sorted(m[i] for i in idx)
        if len(new) == 1 and wl[new[0]].imag != 0.0:
            return None
        if len(new) == 2:
            z0, z1 = wl[new[0]], wl[new[1]]
            if not ((z0.imag == 0.0 and z1.imag == 0.0) or z0 == z1.conjugate()):
                return None
        out["airframe" if kind == "a" else "augmented"][nm] = new
    out["ambiguous"] = [sorted(m[i] for i in a) for a in g0.get("ambiguous", [])]
    return out


def _constraints_previous(loop, k, targets, groups=None, fresh=False, cache=None):
    """``_constraints`` of session 4 (full einsum, specs and index arrays per call, ``_above`` on every group)."""
    A = loop.A_cl(k)
    w, vl, vr, den, kappa = _eig_lr_previous(A)
    dw = _dw_previous(loop, vl, vr, den)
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
    idx = [list(s[1]) for s in specs]
    p2, p1 = plan.p2, plan.p1
    if p2.size:
        i1 = np.array([idx[j][0] for j in plan.p2l])
        i2 = np.array([idx[j][1] for j in plan.p2l])
        l1, l2, d1, d2 = w[i1], w[i2], dw[:, i1].T, dw[:, i2].T
        x1[p2] = -(l1 + l2).real
        x0[p2] = (l1 * l2).real
        dx1[p2] = -(d1 + d2).real
        dx0[p2] = (d1 * l2[:, None] + l1[:, None] * d2).real
    if p1.size:
        i0 = np.array([idx[j][0] for j in plan.p1l])
        x1[p1] = w[i0].real
        dx1[p1] = dw[:, i0].T.real
    kl = kappa.tolist()
    for j in range(ng):
        if st._above(kl, idx[j], st.KAPPA_EIG):
            c = st._coeffs_of_group(loop, A, w, vl, vr, den, kappa, dw, idx[j])
            if c[0] == "root":
                x1[j], dx1[j] = c[1], c[2]
            else:
                x1[j], x0[j], dx1[j], dx0[j] = c[1], c[2], c[3], c[4]
    size[p2] = np.sqrt(np.abs(x0[p2]))
    size[p1] = np.abs(x1[p1])
    g, G = plan.evaluate(x1, x0, dx1, dx0, size)
    return list(plan.names), g, G.reshape(len(g), nk), notes


def _previous_paths(mp):
    mp.setattr(st, "_eig_lr", _eig_lr_previous)
    mp.setattr(st, "_eig_gradients", _dw_previous)
    mp.setattr(st, "_constraints", _constraints_previous)
    mp.setattr(st._Groups, "_carry", _carry_previous)
    mp.setattr(st, "_assignment", linear_sum_assignment)


def _same_bytes(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _walk(loop, seed, count=30):
    """Gains along a random walk from a random start (steps of 2 % to 30 % of the Bryson-like scale 0.5)."""
    rng = np.random.default_rng(seed)
    k = rng.normal(0.0, 0.5, loop.E.shape[0])
    out = []
    for _ in range(count):
        k = k + rng.normal(0.0, 1.0, len(k)) * rng.choice([0.01, 0.05, 0.15])
        out.append(k.copy())
    return out


# --------------------------------------------------------------------------- pieces

@pytest.mark.parametrize("case", CASES)
def test_eig_gradients_from_the_nonzero_rows_equal_the_full_einsum_bit_for_bit(case):
    _, _, loop = _problem(case)
    assert loop.E_rows is not None  # every E_i of the default architecture has one nonzero row
    for k in _walk(loop, 31):
        w, vl, vr, den, _ = st._eig_lr(loop.A_cl(k))
        assert _same_bytes(st._eig_gradients(loop, vl, vr, den), _dw_previous(loop, vl, vr, den))


def test_eig_gradients_fall_back_to_the_full_einsum_when_a_gain_feeds_two_rows():
    _, _, loop = _problem("2e")
    loop.E = loop.E.copy()
    loop.E[0, 0, 1] = 0.3  # a second nonzero row in E_0: the rows of the loop no longer describe it
    rows = [np.flatnonzero(np.any(Ei != 0, axis=1)) for Ei in loop.E]
    assert max(len(r) for r in rows) == 2
    fresh = st._Loop.__new__(st._Loop)
    fresh.__dict__.update(loop.__dict__)
    fresh.E_row = fresh.E_rows = None  # what _Loop.__init__ sets for such an E
    w, vl, vr, den, _ = st._eig_lr(fresh.A_cl(np.full(loop.E.shape[0], 0.1)))
    assert _same_bytes(st._eig_gradients(fresh, vl, vr, den), _dw_previous(fresh, vl, vr, den))


@settings(max_examples=150, deadline=None)
@given(n=hs.integers(2, 13), nk=hs.integers(1, 9), seed=hs.integers(0, 2 ** 32 - 1), real=hs.booleans(),
       scale=hs.sampled_from([1e-3, 1.0, 1e3]))
def test_eig_gradients_equal_the_full_einsum_on_random_matrices(n, nk, seed, real, scale):
    rng = np.random.default_rng(seed)
    if real:  # real eigenvalues: numpy returns real vectors, the einsum runs on float64
        Q = rng.normal(size=(n, n))
        A = Q @ np.diag(rng.normal(size=n) * scale) @ np.linalg.inv(Q)
    else:
        A = rng.normal(size=(n, n)) * scale
    loop = st._Loop.__new__(st._Loop)
    loop.E_row = rng.integers(0, n, nk)
    loop.E = np.zeros((nk, n, n))
    for i in range(nk):
        loop.E[i, loop.E_row[i]] = rng.normal(size=n) * (rng.random(n) < 0.7)
    loop.E_rows = loop.E[np.arange(nk), loop.E_row, :]
    w, vl, vr, den, _ = _eig_lr_previous(A)
    assert _same_bytes(st._eig_gradients(loop, vl, vr, den), _dw_previous(loop, vl, vr, den))


@settings(max_examples=150, deadline=None)
@given(n=hs.integers(1, 13), seed=hs.integers(0, 2 ** 32 - 1), real=hs.booleans())
def test_eig_lr_equals_the_numpy_norm_version(n, seed, real):
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, n))
    A = Q @ np.diag(rng.normal(size=n)) @ np.linalg.inv(Q) if real else rng.normal(size=(n, n))
    for x, y in zip(st._eig_lr(A), _eig_lr_previous(A)):
        assert _same_bytes(x, y)


def _check_assignment(cost):
    r, c = st._assignment(cost)
    r0, c0 = linear_sum_assignment(cost)
    assert r.tolist() == r0.tolist() and c.tolist() == c0.tolist()


@settings(max_examples=300, deadline=None)
@given(n=hs.integers(1, 12), seed=hs.integers(0, 2 ** 32 - 1), kind=hs.sampled_from(["random", "ties", "roots"]))
def test_assignment_equals_linear_sum_assignment(n, seed, kind):
    rng = np.random.default_rng(seed)
    if kind == "random":
        cost = rng.random((n, n)) * rng.choice([1e-6, 1.0, 1e6])
    elif kind == "ties":  # few distinct values: ties everywhere, the solver's own choice must be kept
        cost = rng.integers(0, 3, (n, n)).astype(float)
    else:  # predicted roots against moved roots with conjugate pairs (equidistant columns from a real root)
        re = rng.normal(size=n)
        z = re + 1j * np.where(rng.random(n) < 0.5, 0.0, rng.random(n))
        z = np.concatenate([z[: n // 2], np.conj(z[: n - n // 2])])
        pred = z + rng.normal(size=n) * rng.choice([0.0, 1e-12, 1e-3, 0.3])
        cost = np.abs(pred[:, None] - z[None, :])
    _check_assignment(cost)


def test_assignment_equals_linear_sum_assignment_on_a_design(monkeypatch):
    m, tg, _ = _problem("2e")
    costs = []
    real = st._assignment

    def spy(cost):
        costs.append(cost.copy())
        return real(cost)

    with monkeypatch.context() as mp:
        mp.setattr(st, "_assignment", spy)
        st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed,
                             variants=((True, True),))
    assert len(costs) > 50
    for cost in costs:
        _check_assignment(cost)
    monkeypatch.setattr(st, "ASSIGNMENT_MARGIN", np.inf)  # the solver for every cost: the same assignment
    for cost in costs[:5]:
        _check_assignment(cost)


@pytest.mark.parametrize("case", CASES)
def test_constraints_equal_the_previous_evaluation_along_carried_paths(case, monkeypatch):
    _, tg, loop = _problem(case)
    fast, prev = st._loop_constraints(loop, tg), st._loop_constraints(loop, tg)
    for j, k in enumerate(_walk(loop, 41)):
        a = fast.fresh(k) if j % 7 == 6 else fast(k)
        with monkeypatch.context() as mp:
            _previous_paths(mp)
            b = prev.fresh(k) if j % 7 == 6 else prev(k)
        assert a[0] == b[0] and _same_bytes(a[1], b[1]) and _same_bytes(a[2], b[2])
        assert fast.groups.counts == prev.groups.counts and fast.groups.since == prev.groups.since
        assert fast.groups.ref[4] == prev.groups.ref[4]
    # notes too (the memoised structure returns a copy of them)
    a, b = st._constraints(loop, k, tg), _constraints_previous(loop, k, tg)
    assert a[3] == b[3] and a[3] is not b[3]


def test_constraints_take_the_restriction_where_a_kappa_exceeds_the_limit(monkeypatch):
    _, tg, loop = _problem("1d")
    for k in _walk(loop, 43, count=8):
        with monkeypatch.context() as mp:
            mp.setattr(st, "KAPPA_EIG", 0.5)  # every root above it: every group by the restriction
            a = st._constraints(loop, k, tg)
            b = _constraints_previous(loop, k, tg)
        assert a[0] == b[0] and _same_bytes(a[1], b[1]) and _same_bytes(a[2], b[2])


# --------------------------------------------------------------------------- whole designs

def _summary(r):
    return (r.gains, r.start, r.iterations, r.status, r.starts, r.history, r.notes, r.ok, list(r.violations),
            r.margin_ok)


@pytest.mark.parametrize("case", ["1a", "1e", "2e"])
def test_structured_design_equals_the_previous_paths(case, monkeypatch):
    m, tg, _ = _problem(case)
    fast = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    with monkeypatch.context() as mp:
        _previous_paths(mp)
        prev = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    assert _summary(fast) == _summary(prev)
    # the answer re-verified with plain numpy eigenvalues
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(fast.A_cl)), np.sort_complex(fast.eigenvalues),
                               rtol=1e-12, atol=1e-12)


def test_structured_multi_equals_the_previous_paths(monkeypatch):
    from fbwhq.loops.robustness import uncertainty_from_model
    from fbwhq.synthesis.structured_multi import structured_multi_design

    m, tg, _ = _problem("2e")
    A, B, _ = uncertainty_from_model(m, rel=0.1).sample(2, seed=3, kind="vertices")
    models = [m] + [m.replace(A=A[i], B=B[i]) for i in range(2)]
    kw = {"lqr_starts": False, "max_iter": 40}
    fast = structured_multi_design(models, tg, **kw)
    with monkeypatch.context() as mp:
        _previous_paths(mp)
        prev = structured_multi_design(models, tg, **kw)
    assert (fast.gains, fast.start, fast.iterations, fast.status, fast.starts, fast.ok_per_model) == \
        (prev.gains, prev.start, prev.iterations, prev.status, prev.starts, prev.ok_per_model)


@settings(max_examples=100, deadline=None)
@given(n=hs.integers(1, 13), nk=hs.integers(1, 9), seed=hs.integers(0, 2 ** 32 - 1))
def test_loop_matrix_equals_tensordot(n, nk, seed):
    rng = np.random.default_rng(seed)
    loop = st._Loop.__new__(st._Loop)
    loop.A0 = rng.normal(size=(n, n))
    loop.E = rng.normal(size=(nk, n, n)) * (rng.random((nk, n, n)) < 0.3)
    for k in (rng.normal(size=nk), rng.normal(size=nk) * 1e6, np.zeros(nk)):
        assert _same_bytes(loop.A_cl(k), loop.A0 + np.tensordot(k, loop.E, axes=1))
        assert _same_bytes(loop.A_cl(list(k)), loop.A0 + np.tensordot(k, loop.E, axes=1))
    loop.E = loop.E * 2.0  # a new E: the row view is rebuilt
    assert _same_bytes(loop.A_cl(k), loop.A0 + np.tensordot(k, loop.E, axes=1))


@pytest.mark.parametrize("case", CASES)
def test_loop_matrix_of_the_seed_cases_equals_tensordot(case):
    _, _, loop = _problem(case)
    for k in _walk(loop, 47, count=10):
        assert _same_bytes(loop.A_cl(k), loop.A0 + np.tensordot(k, loop.E, axes=1))
