"""fbwhq.batch._amplified (the group-amplification hook computed only where its bound can reach the
limit) against its reference path _amplified_reference (fbwhq.core.modes.max_group_amplification on
every row), with the two bounds grade_many gives it: the Frobenius product ||Q||_F ||Rr||_F of the
8x8 path and max_i sum_k |pf_ik| of the block path. Stacks: case 1a perturbed (symmetric and fully
coupled, as benchmarks/bench_grade_many.py), random matrices, and near-defective ones (a Jordan block
split by a tiny perturbation), so that both branches (bound below the limit, exact value computed)
are exercised."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq import batch
from fbwhq.batch import grade_many
from fbwhq.core.modes import AMPLIFICATION_LIMIT, max_group_amplification
from fbwhq.model import load_model

BASE = load_model("1a")


def _q_8x8(A):
    """q of the 8x8 path (as batch._identify: real-form eigenvectors Rr, Q = inv(Rr)) and the bound."""
    w, R = np.linalg.eig(A)
    Rr = np.where((w.imag < 0)[:, None, :], -R.imag, R.real)
    Q = np.linalg.inv(Rr)
    q = Q * np.swapaxes(Rr, 1, 2)
    cond = np.sqrt((Q * Q).sum(axis=(1, 2)) * (Rr * Rr).sum(axis=(1, 2)))
    return q, cond


def _stack(n, seed, coupled):
    rng = np.random.default_rng(seed)
    A = BASE.A[None] * np.exp(0.3 * rng.standard_normal((n, 8, 8)))
    if coupled:
        rowmax = np.abs(BASE.A).max(axis=1)
        A[:, :4, 4:] = 0.1 * rowmax[:4, None] * rng.standard_normal((n, 4, 4))
        A[:, 4:, :4] = 0.1 * rowmax[4:, None] * rng.standard_normal((n, 4, 4))
    return A


def _near_defective(n, seed):
    """S (J + eps E) S^-1 with J two 2x2 Jordan blocks and eps down to 1e-12: amplifications ~1/sqrt(eps)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        J = np.diag(rng.uniform(-3, -0.1, 8))
        J[1, 1] = J[0, 0]
        J[0, 1] = 1.0
        J[5, 5] = J[4, 4]
        J[4, 5] = 1.0
        J = J + 10.0 ** rng.uniform(-12, -4) * rng.standard_normal((8, 8))
        S = rng.standard_normal((8, 8))
        out.append(S @ J @ np.linalg.inv(S))
    return np.array(out)


def test_bounds_are_bounds_and_hook_equals_reference_8x8():
    A = np.concatenate([_stack(1500, 1, False), _stack(1500, 2, True), _near_defective(300, 3),
                        np.random.default_rng(4).standard_normal((500, 8, 8))])
    q, cond = _q_8x8(A)
    res = grade_many(A, BASE.condition.speed, structure=False)
    idx = res.indices
    exact = max_group_amplification(q, idx)
    # the documented bound of max_group_amplification and the cheaper one grade_many uses
    own = np.abs(q).sum(axis=2).max(axis=1)
    fin = np.isfinite(own)
    assert np.all(exact[fin] <= own[fin] * (1 + 1e-12))
    assert np.all(own[fin] <= cond[fin] * (1 + 1e-12))
    limit = AMPLIFICATION_LIMIT / 10
    # both branches taken: rows whose bound clears the limit, rows whose exact value is computed
    assert (cond <= limit).sum() > 1000 and (cond > limit).sum() > 50
    ref = batch._amplified_reference(q, idx)
    assert ref.sum() > 0  # some near-defective rows exceed the limit (the hook matters)
    for bound in (cond, own, np.full(len(A), np.inf)):
        np.testing.assert_array_equal(batch._amplified(q, idx, bound), ref)


def test_hook_equals_reference_block_path():
    A = np.concatenate([_stack(2000, 5, False), BASE.A[None]])
    res = grade_many(A, BASE.condition.speed)
    assert res.fast.all()
    q, idx = res._q, res.indices
    own = np.abs(q).sum(axis=2).max(axis=1)
    np.testing.assert_array_equal(batch._amplified(q, idx, own), batch._amplified_reference(q, idx))
    # the block path's bound (sum |pf| over the states, both blocks) is that quantity
    _, _, _, q2, _, _, bnd = batch._block_rows(A, np.ones(len(A), bool), np.zeros(len(A)), np.zeros(len(A)))
    np.testing.assert_allclose(bnd, np.abs(q2).sum(axis=2).max(axis=1), rtol=1e-14)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(-12, 0))
def test_property_hook_equals_reference(seed, scale):
    """Random near-defective and random stacks: the hook decides as the reference on every row."""
    rng = np.random.default_rng(seed)
    A = _near_defective(20, seed) + 10.0 ** scale * rng.standard_normal((20, 8, 8))
    q, cond = _q_8x8(A)
    res = grade_many(A, structure=False)
    ref = batch._amplified_reference(q, res.indices)
    np.testing.assert_array_equal(batch._amplified(q, res.indices, cond), ref)
