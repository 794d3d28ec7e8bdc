"""Issue 16 (session 6): one evaluation's spectral projectors shared between the namer and the restrictions.

Near a coalescence (a root's condition number above ``KAPPA_EIG``) an evaluation of the structured SQP's
constraints named from scratch computed the Schur/Sylvester projector of the same group of the same ``A_cl(k)``
twice: once in the namer's participation (``Participation.raw``), once in the invariant-subspace restriction
(``_restriction``). With ``SHARE_PROJECTORS`` the second takes the first's matrix. These tests compare the shared
path with the reference path (``SHARE_PROJECTORS = False``, the namer's plain ``Participation``) as bytes: the
namer's groups and participations (``core.modes.Participation(projectors=...)``), the constraint values and Jacobians along
SQP-like walks, and whole designs (one model and several); and they count the projectors saved.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from fbwhq.core import modes as core_modes
from fbwhq.core.naming import _closed_loop_groups
from fbwhq.synthesis import structured as st

from synthesis_support import structured_problem as _problem  # noqa: E402


def _same_bytes(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _walk(loop, seed, count=20):
    rng = np.random.default_rng(seed)
    k = rng.normal(0.0, 0.5, loop.E.shape[0])
    out = []
    for _ in range(count):
        k = k + rng.normal(0.0, 1.0, len(k)) * rng.choice([0.01, 0.05, 0.15])
        out.append(k.copy())
    return out


def _groups_equal(a, b):
    assert a["airframe"] == b["airframe"] and a["augmented"] == b["augmented"]
    assert a["notes"] == b["notes"] and a["ambiguous"] == b["ambiguous"] and a["unidentified"] == b["unidentified"]
    assert _same_bytes(a["eigenvalues"], b["eigenvalues"])
    for idx in list(a["airframe"].values()) + list(a["augmented"].values()):
        assert _same_bytes(a["part"](idx), b["part"](idx))


def _counting(mp):
    calls = []
    real = core_modes.spectral_projector

    def spy(A, w, group, **kw):
        calls.append(tuple(group))
        return real(A, w, group, **kw)

    mp.setattr(core_modes, "spectral_projector", spy)
    mp.setattr(st, "spectral_projector", spy)
    return calls


@pytest.mark.parametrize("case", ["1d", "2e", "1b"])
def test_namer_with_a_projector_memo_equals_the_plain_namer(case):
    """Schur participations everywhere (``schur=True``) and the SQP's eigenvector path: with a memo dict the same
    groups, notes and participations as without; the memo holds the projectors the namer computed, and a memo
    filled beforehand is read (no projector computed again)."""
    _, _, loop = _problem(case)
    for k in _walk(loop, 7, count=6):
        A = loop.A_cl(k)
        w, vl, vr, _, _ = st._eig_lr(A)
        for kw in ({"schur": True}, {"schur": False, "eig": (w, vl, vr), "cluster_rule": False}):
            memo = {}
            a = _closed_loop_groups(A, loop.names, **kw, _projectors=memo)
            b = _closed_loop_groups(A, loop.names, **kw)
            _groups_equal(a, b)
            if kw["schur"]:
                assert memo  # every group by the projector: each went through the memo
                for key, P in memo.items():
                    assert _same_bytes(P, core_modes.spectral_projector(A, a["eigenvalues"], key))
                again = _closed_loop_groups(A, loop.names, **kw, _projectors=dict(memo))
                _groups_equal(again, b)


def test_namer_reads_a_filled_memo_instead_of_computing(monkeypatch):
    _, _, loop = _problem("1d")
    A = loop.A_cl(_walk(loop, 3, count=1)[0])
    memo = {}
    with monkeypatch.context() as mp:
        calls = _counting(mp)
        _closed_loop_groups(A, loop.names, schur=True, _projectors=memo)
        first = len(calls)
        _closed_loop_groups(A, loop.names, schur=True, _projectors=memo)
        assert first == len(memo) > 0 and len(calls) == first  # the second naming computed none


@pytest.mark.parametrize("limit", [None, 0.5])
def test_constraints_with_shared_projectors_equal_the_reference_along_walks(limit, monkeypatch):
    """``_constraints`` of 1d (its loops come near a coalescence) along carried walks, and with every root above
    the kappa limit (every group by the restriction, every participation by the projector): names, values and
    Jacobians as bytes, the naming state, and fewer projectors computed."""
    _, tg, loop = _problem("1d")
    counts = {}
    for share in (True, False):
        with monkeypatch.context() as mp:
            calls = _counting(mp)
            mp.setattr(st, "SHARE_PROJECTORS", share)
            if limit is not None:  # (the namer's own limit too: its participations by the projector as well)
                mp.setattr(st, "KAPPA_EIG", limit)
                mp.setattr(core_modes, "EIGENVECTOR_KAPPA_LIMIT", limit)
            out = []
            for seed in (43, 44):
                c = st._loop_constraints(loop, tg)
                for j, k in enumerate(_walk(loop, seed)):
                    out.append(c.fresh(k) if j % 5 == 4 else c(k))
                out.append((c.groups.counts, c.groups.since, c.groups.ref[4]))
            counts[share] = (len(calls), out)
    (n_shared, a), (n_ref, b) = counts[True], counts[False]
    for x, y in zip(a, b):
        if isinstance(x[0], dict):  # the naming state
            assert x == y
        else:
            assert x[0] == y[0] and _same_bytes(x[1], y[1]) and _same_bytes(x[2], y[2])
    assert n_shared < n_ref if limit is not None else n_shared <= n_ref


@settings(max_examples=25, deadline=None)
@given(seed=hs.integers(0, 2 ** 32 - 1), case=hs.sampled_from(["1d", "1a", "2e"]))
def test_constraints_named_from_scratch_with_shared_projectors_equal_the_reference(seed, case):
    """Random gains, every root above the kappa limit (the projector everywhere): the shared evaluation equals the
    reference bit for bit."""
    _, tg, loop = _problem(case)
    k = np.random.default_rng(seed).normal(0.0, 0.7, loop.E.shape[0])
    saved = st.KAPPA_EIG, st.SHARE_PROJECTORS, core_modes.EIGENVECTOR_KAPPA_LIMIT
    try:
        st.KAPPA_EIG = core_modes.EIGENVECTOR_KAPPA_LIMIT = 0.5
        st.SHARE_PROJECTORS = True
        a = st._constraints(loop, k, tg, fresh=True)
        st.SHARE_PROJECTORS = False
        b = st._constraints(loop, k, tg, fresh=True)
    finally:
        st.KAPPA_EIG, st.SHARE_PROJECTORS, core_modes.EIGENVECTOR_KAPPA_LIMIT = saved
    assert a[0] == b[0] and a[3] == b[3] and _same_bytes(a[1], b[1]) and _same_bytes(a[2], b[2])


def _summary(r):
    return (r.gains, r.start, r.iterations, r.status, r.starts, r.history, r.notes, r.ok, list(r.violations),
            r.margin_ok)


def test_structured_design_1d_with_shared_projectors_equals_the_reference(monkeypatch):
    m, tg, _ = _problem("1d")
    fast = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    with monkeypatch.context() as mp:
        mp.setattr(st, "SHARE_PROJECTORS", False)
        ref = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    assert _summary(fast) == _summary(ref)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(fast.A_cl)), np.sort_complex(fast.eigenvalues),
                               rtol=1e-12, atol=1e-12)


def test_structured_multi_with_shared_projectors_equals_the_reference(monkeypatch):
    from fbwhq.loops.robustness import uncertainty_from_model
    from fbwhq.synthesis.structured_multi import structured_multi_design

    m, tg, _ = _problem("1d")
    A, B, _ = uncertainty_from_model(m, rel=0.1).sample(2, seed=3, kind="vertices")
    models = [m] + [m.replace(A=A[i], B=B[i]) for i in range(2)]
    kw = {"lqr_starts": False, "max_iter": 30}
    fast = structured_multi_design(models, tg, **kw)
    with monkeypatch.context() as mp:
        mp.setattr(st, "SHARE_PROJECTORS", False)
        ref = structured_multi_design(models, tg, **kw)
    assert (fast.gains, fast.start, fast.iterations, fast.status, fast.starts, fast.ok_per_model, fast.violations) \
        == (ref.gains, ref.start, ref.iterations, ref.status, ref.starts, ref.ok_per_model, ref.violations)


def test_namer_without_notes_gives_the_same_groups(monkeypatch):
    """``_notes=False`` (the SQP's namer): every entry as with the notes but ``notes`` empty, on walks over the seed
    cases' loops where the namer writes notes (re-assignments, ambiguous structures, unidentified modes)."""
    noted = 0
    for case in ("1d", "1e", "1h", "2e", "2h"):
        _, _, loop = _problem(case)
        for k in _walk(loop, 11, count=25):
            A = loop.A_cl(k)
            w, vl, vr, _, _ = st._eig_lr(A)
            for kw in ({"schur": True}, {"schur": False, "eig": (w, vl, vr), "cluster_rule": False}):
                a = _closed_loop_groups(A, loop.names, **kw, _notes=False)
                b = _closed_loop_groups(A, loop.names, **kw)
                assert a["notes"] == []
                noted += bool(b["notes"])
                b["notes"] = []
                _groups_equal(a, b)
    assert noted > 0


def test_structured_design_with_the_namer_notes_equals_without(monkeypatch):
    m, tg, _ = _problem("1e")
    fast = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    with monkeypatch.context() as mp:
        mp.setattr(st, "NAMER_NOTES", True)
        mp.setattr(st, "SHARE_PROJECTORS", False)
        ref = st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    assert _summary(fast) == _summary(ref)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=hs.integers(0, 2 ** 32 - 1), case=hs.sampled_from(["1d", "1e", "2e"]), schur=hs.booleans())
def test_namer_with_a_memo_on_reordered_states(seed, case, schur):
    """The states of a loop in another order (``P A P^T``): the memo namer equals the plain namer bit for bit on the
    reordered matrix, and it names the same modes as on the original order (each mode's roots to 1e-9 and the
    participation of each state, looked up by name, to 1e-7: the two orders go through LAPACK differently)."""
    _, _, loop = _problem(case)
    rng = np.random.default_rng(seed)
    A = loop.A_cl(rng.normal(0.0, 0.3, loop.E.shape[0]))
    perm = rng.permutation(len(loop.names))
    Ap, names_p = A[np.ix_(perm, perm)], [loop.names[i] for i in perm]
    if schur:
        kw = {"schur": True}
    else:
        w, vl, vr, _, _ = st._eig_lr(Ap)
        kw = {"schur": False, "eig": (w, vl, vr), "cluster_rule": False}
    a = _closed_loop_groups(Ap, names_p, **kw, _projectors={})
    _groups_equal(a, _closed_loop_groups(Ap, names_p, **kw))
    if kw["schur"]:
        o = _closed_loop_groups(A, loop.names, schur=True)
        if o["notes"] or a["notes"]:
            return  # (a re-assignment or an ambiguous structure: decided by margins the two orders may cross)
        assert set(o["airframe"]) == set(a["airframe"]) and set(o["augmented"]) == set(a["augmented"])
        for kind in ("airframe", "augmented"):
            for nm, idx in o[kind].items():
                r0 = np.sort_complex(o["eigenvalues"][idx].astype(complex))
                r1 = np.sort_complex(a["eigenvalues"][a[kind][nm]].astype(complex))
                np.testing.assert_allclose(r1, r0, rtol=1e-9, atol=1e-9)
                p0 = dict(zip(loop.names, o["part"](idx)))
                p1 = dict(zip(names_p, a["part"](a[kind][nm])))
                for s in loop.names:
                    assert abs(p0[s] - p1[s]) <= 1e-7


def _mode_tuple(m):
    return (m.name, m.eigenvalues.tobytes(), m.participation, m.longitudinal_share, m.omega_n, m.zeta,
            m.time_constant)


def test_closed_loop_modes_without_notes_equal_the_modes_with_notes():
    """``closed_loop_modes(..., return_notes=False)`` no longer writes the notes it drops: the same modes (roots as
    bytes, participations, parameters) and unidentified reasons as with ``return_notes=True``, on walks where the
    namer writes notes."""
    from fbwhq.core.naming import closed_loop_modes, unidentified_of

    noted = 0
    for case in ("1d", "1e", "1h"):
        _, _, loop = _problem(case)
        for k in _walk(loop, 11, count=25):
            A = loop.A_cl(k)
            a = closed_loop_modes(A, loop.names)
            b, notes = closed_loop_modes(A, loop.names, return_notes=True)
            noted += bool(notes)
            assert list(a) == list(b) and [_mode_tuple(x) for x in a.values()] == [_mode_tuple(x) for x in b.values()]
            assert unidentified_of(a) == unidentified_of(b)
    assert noted > 0
