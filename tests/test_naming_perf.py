"""The fast mode namer (issue #16) against its reference path.

Fast path: the participation of a group of roots (the diagonal of its spectral projector) and the
identification rule's group amplification from the eigenvectors of one LAPACK
``scipy.linalg.eig(A, left=True, right=True)`` where every root of the group has a condition number up
to ``EIGENVECTOR_KAPPA_LIMIT`` (1e4), the Schur/Sylvester projector otherwise
(:class:`fbwhq.core.modes.Participation`); ``satisfied`` reads only the roots of each named mode.
Reference path: every group by the ordered Schur form and a Sylvester equation, eigenvalues from
``numpy.linalg.eigvals`` (``_identify_reference``, ``_closed_loop_groups_reference``,
``_closed_loop_modes_reference``, ``_satisfied_reference``), i.e. the namer as it was before.

Equal means: the same mode names, the same not-identified modes and reasons, the same notes, the same
roots (bit for bit: both come from LAPACK ``geev``, checked here) and participations within 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst

from fbwhq.core import modes as core_modes
from fbwhq.core.modes import EIGENVECTOR_KAPPA_LIMIT, Participation, _identify_reference, identify
from fbwhq.core.naming import (
    _closed_loop_groups_reference,
    _closed_loop_modes_reference,
    _named_roots,
    closed_loop_groups,
    closed_loop_modes,
)
from fbwhq.model import list_cases, load_model
from fbwhq.synthesis import lqr as lqr_mod
from fbwhq.synthesis import structured as st
from fbwhq.synthesis.targets import DesignTargets, ModeTarget, _satisfied_reference, satisfied

PART_TOL = 1e-9
LONG, LAT = ["u", "w", "q", "theta"], ["v", "p", "r", "phi"]
_LARGEST = {"participation": 0.0}  # the largest difference seen (printed by the last test)


def _variants():
    return [(c["id"], v) for c in list_cases() for v in c["variants"]]


def _same_identify(A, states):
    a, why_a = identify(A, states)
    b, why_b = _identify_reference(A, states)
    assert list(a) == list(b) and why_a == why_b
    for k in a:
        assert a[k]["indices"] == b[k]["indices"] and a[k]["ambiguous"] == b[k]["ambiguous"]
        np.testing.assert_array_equal(a[k]["eigenvalues"], b[k]["eigenvalues"])
        pa, pb = a[k]["participation"], b[k]["participation"]
        assert list(pa) == list(pb)
        d = max(abs(pa[s] - pb[s]) for s in pa)
        _LARGEST["participation"] = max(_LARGEST["participation"], d)
        assert d <= PART_TOL
        assert abs(a[k]["longitudinal_share"] - b[k]["longitudinal_share"]) <= PART_TOL
    return a, why_a


def _same_modes(A, names):
    a, na = closed_loop_modes(A, names, return_notes=True)
    b, nb = _closed_loop_modes_reference(A, names, return_notes=True)
    assert list(a) == list(b), (list(a), list(b))
    assert na == nb
    assert a.unidentified == b.unidentified
    for k in a:
        ma, mb = a[k], b[k]
        np.testing.assert_array_equal(ma.eigenvalues, mb.eigenvalues)
        assert list(ma.participation) == list(mb.participation)
        d = max(abs(ma.participation[s] - mb.participation[s]) for s in ma.participation)
        _LARGEST["participation"] = max(_LARGEST["participation"], d)
        assert d <= PART_TOL, (k, d)
        assert abs(ma.longitudinal_share - mb.longitudinal_share) <= PART_TOL
        assert ma.ambiguous == mb.ambiguous and ma.oscillatory == mb.oscillatory
        for p in ("omega_n", "zeta", "time_constant"):
            assert getattr(ma, p) == getattr(mb, p)
    # what satisfied reads: the roots in the same order, the same notes
    roots, notes = _named_roots(A, names)
    assert list(roots) == list(a) and notes == na
    for k in roots:
        np.testing.assert_array_equal(roots[k], a[k].eigenvalues)
    return a


def _same_groups(A, names):
    g, r = closed_loop_groups(A, names), _closed_loop_groups_reference(A, names)
    for key in ("airframe", "augmented", "notes", "ambiguous", "unidentified"):
        assert g[key] == r[key], key
    np.testing.assert_array_equal(g["eigenvalues"], r["eigenvalues"])
    for idx in list(g["airframe"].values()) + list(g["augmented"].values()):
        assert np.max(np.abs(g["part"](idx) - r["part"](idx))) <= PART_TOL


# --------------------------------------------------------------------------- open loops

@pytest.mark.parametrize("case,variant", _variants())
def test_every_bundled_open_loop_is_named_as_by_the_schur_projector(case, variant):
    m = load_model(case, variant=variant)
    A, states = np.asarray(m.A, float), list(m.states)
    # LAPACK geev with and without eigenvectors gives the same roots on every bundled model
    np.testing.assert_array_equal(np.linalg.eigvals(A).astype(complex), scipy.linalg.eig(A, left=True, right=True)[0])
    _same_identify(A, states)
    _same_modes(A, states)
    if len(states) == 8:  # the 4-state halves
        for half in (LONG, LAT):
            ix = [m.index(s) for s in half]
            _same_identify(A[np.ix_(ix, ix)], half)
            _same_modes(A[np.ix_(ix, ix)], half)


def test_the_eigenvector_path_is_taken_on_bundled_models_and_the_schur_path_on_a_jordan_block(monkeypatch):
    """The fast path is the one used where kappa <= 1e4, and the projector where a root is defective."""
    calls = []
    real = core_modes.spectral_projector
    monkeypatch.setattr(core_modes, "spectral_projector", lambda *a: calls.append(1) or real(*a))
    m = load_model("2e")
    identify(m.A, m.states)
    assert calls == []
    _identify_reference(m.A, m.states)
    assert len(calls) > 5
    calls.clear()
    J = -np.eye(4) + np.diag(np.ones(3), 1)  # a 4x4 Jordan block at -1: kappa ~ 1/eps^(3/4)
    A = np.zeros((8, 8))
    A[:4, :4] = J
    b = load_model("b747-etkin-40kft")
    lat = [b.index(s) for s in LAT]
    A[4:, 4:] = b.A[np.ix_(lat, lat)]
    pp = Participation(A)
    assert np.min(pp._kap[np.abs(pp.w + 1.0) < 1e-2]) > EIGENVECTOR_KAPPA_LIMIT
    _same_identify(A, LONG + LAT)
    assert calls  # the defective group went through the Schur projector
    ident, why = identify(A, LONG + LAT)
    assert {"phugoid", "short_period"} <= set(why) and "dutch_roll" in ident


def test_repeated_roots_and_a_defective_root_inside_a_mode_as_the_reference():
    """The reliability cases: a repeated (not defective) root split between modes, a defective
    pair inside one mode (tests/test_reliability_identification.py), and a 2x2 Jordan block."""
    b = load_model("b747-etkin-40kft")
    lat = [b.index(s) for s in LAT]
    for blk in (np.diag([-1.0, -1.0, -2.0, -2.0]), np.array([[-1.0, 1, 0, 0], [0, -1, 0, 0], [0, 0, -3, 0], [0, 0, 0, -0.01]])):
        A = np.zeros((8, 8))
        A[:4, :4] = blk
        A[4:, 4:] = b.A[np.ix_(lat, lat)]
        _same_identify(A, LONG + LAT)
        _same_modes(A, LONG + LAT)


# --------------------------------------------------------------------------- closed loops

from synthesis_support import CASES  # noqa: E402
from synthesis_support import structured_problem as _problem  # noqa: E402


@pytest.mark.parametrize("case", CASES)
def test_closed_loops_with_actuators_and_washout_are_named_as_by_the_schur_projector(case):
    """14-ish-state closed loops (airframe, actuators, washout) of the structured architecture at
    random gains, from small to large: the same groups, names, notes and target verdicts."""
    m, tg, loop = _problem(case)
    rng = np.random.default_rng(31)
    n = loop.E.shape[0]
    for scale in (0.0, 0.1, 1.0, 3.0, 10.0):
        for _ in range(3):
            A = loop.A_cl(rng.normal(0.0, 0.5, n) * scale)
            _same_groups(A, loop.names)
            _same_modes(A, loop.names)
            for um in (False, True):
                for ars in (False, True):
                    assert satisfied(A, loop.names, tg, use_margin=um, allow_roll_spiral=ars) == \
                        _satisfied_reference(A, loop.names, tg, use_margin=um, allow_roll_spiral=ars)


@pytest.mark.parametrize("case", ["1a", "2e"])
def test_lqr_weight_search_sees_the_reference_verdicts(case, monkeypatch):
    """Every closed loop of an LQR weight search (8 states, ~100 Riccati solves): the fast target
    check answers as the reference check, and the modes are named the same."""
    m, tg, _ = _problem(case)
    seen = []

    def both(A_cl, states, targets, **kw):
        fast = satisfied(A_cl, states, targets, **kw)
        assert fast == _satisfied_reference(A_cl, states, targets, **kw)
        _same_modes(A_cl, states)
        seen.append(fast[0])
        return fast

    monkeypatch.setattr(lqr_mod, "satisfied", both)
    # the reference search (every weight set checked by `satisfied`; the fast search decides most failures from
    # the roots alone, lqr._RootScreen, tested in tests/test_lqr_speed.py)
    res = lqr_mod._lqr_design_reference(m, m.B, None, tg, inputs=m.inputs)
    assert len(seen) > 20 and True in seen and False in seen
    # the answer re-verified with plain numpy eigenvalues
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(m.A - m.B @ res.K)), np.sort_complex(res.eigenvalues),
                               rtol=1e-9, atol=1e-12)


def test_satisfied_reports_the_same_violations_for_missing_and_roll_spiral_modes():
    """A coupled roll-spiral oscillation against roll and spiral targets, and an unstable augmented mode."""
    b = load_model("b747-etkin-40kft")
    A = np.array(b.A, float)
    tg = DesignTargets({"roll": ModeTarget(real_max=-1.0), "spiral": ModeTarget(real_max=0.01),
                        "dutch_roll": ModeTarget(zeta_min=0.4, omega_n_min=1.0)})
    lat = [b.index(s) for s in LAT]
    Alat = A[np.ix_(lat, lat)]
    # roll and spiral coalesced into a pair: roll angle fed back into the roll rate (dp/dt -= 2 phi)
    Ars = Alat.copy()
    Ars[1, 3] -= 2.0
    assert "roll_spiral" in identify(Ars, LAT)[0]
    for M in (Alat, Ars):
        for ars in (False, True):
            assert satisfied(M, LAT, tg, allow_roll_spiral=ars) == _satisfied_reference(M, LAT, tg, allow_roll_spiral=ars)
    # an actuator pole that grows
    Aact = np.zeros((5, 5))
    Aact[:4, :4] = Alat
    Aact[4, 4] = 0.3
    Aact[1, 4] = 1.0
    names = LAT + ["actuator:aileron"]
    out = satisfied(Aact, names, tg)
    assert out == _satisfied_reference(Aact, names, tg)
    assert any(v.startswith("actuator:aileron: augmented mode") for v in out[1])


# --------------------------------------------------------------------------- property tests

_EIGHT = [load_model(c["id"]) for c in list_cases() if len(load_model(c["id"]).states) == 8]


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(k=hst.integers(0, len(_EIGHT) - 1), seed=hst.integers(0, 2 ** 32 - 1), sigma=hst.floats(0.01, 0.8))
def test_random_perturbed_aircraft_are_named_as_by_the_schur_projector(k, seed, sigma):
    """Random aircraft (each non-zero entry of a bundled A times exp(sigma N(0, 1)), as in
    tests/test_one_grader.py): divergent, split and coupled modes; names, identification and
    participation as the reference, whole and by halves."""
    m = _EIGHT[k]
    A = m.A * np.exp(sigma * np.random.default_rng(seed).standard_normal(m.A.shape))
    states = list(m.states)
    _same_identify(A, states)
    _same_modes(A, states)
    for half in (LONG, LAT):
        ix = [m.index(s) for s in half]
        _same_identify(A[np.ix_(ix, ix)], half)


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(case=hst.sampled_from(CASES), seed=hst.integers(0, 2 ** 32 - 1), scale=hst.floats(0.0, 10.0))
def test_random_structured_closed_loops_are_named_as_by_the_schur_projector(case, seed, scale):
    _, tg, loop = _PROBLEMS[case]
    A = loop.A_cl(np.random.default_rng(seed).normal(0.0, 0.5, loop.E.shape[0]) * scale)
    _same_groups(A, loop.names)
    _same_modes(A, loop.names)
    assert satisfied(A, loop.names, tg, use_margin=True) == _satisfied_reference(A, loop.names, tg, use_margin=True)


_PROBLEMS = {c: _problem(c) for c in CASES}


def _atoms_loop(eigs):
    """The pairwise loop _atoms replaced (reference)."""
    tol = core_modes._cluster_tol(eigs)
    n = len(eigs)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            close = abs(eigs[i] - eigs[j]) <= max(tol, 1e-4 * abs(eigs[i]) ** 0.5 * tol ** 0.5)
            conj = abs(eigs[i].imag) > tol and abs(eigs[i] - np.conj(eigs[j])) <= tol
            if close or conj:
                parent[find(i)] = find(j)
    groups = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: min(g))


def _subsets_loop(atoms, members, size):
    """The enumeration _subsets_of_size replaced (reference)."""
    import itertools

    local = [a for a in atoms if set(a) <= set(members)]
    return [sorted(i for a in combo for i in a) for r in range(1, len(local) + 1)
            for combo in itertools.combinations(local, r) if sum(len(a) for a in combo) == size]


@settings(max_examples=200, deadline=None, derandomize=True)
@given(seed=hst.integers(0, 2 ** 32 - 1), n=hst.integers(1, 12), kind=hst.sampled_from(["random", "repeated", "jordan", "pairs"]))
def test_atoms_and_subsets_as_the_loops_they_replaced(seed, n, kind):
    rng = np.random.default_rng(seed)
    if kind == "random":
        A = rng.normal(size=(n, n))
    elif kind == "repeated":
        A = np.diag(np.round(rng.normal(size=n), 1))
    elif kind == "jordan":
        A = -np.eye(n) + np.diag(np.ones(n - 1), 1) + 1e-12 * rng.normal(size=(n, n))
    else:
        B = rng.normal(size=(max(n // 2, 1),) * 2)
        A = np.kron(np.eye(2), B)
    w = np.linalg.eigvals(A)
    atoms = core_modes._atoms(w)
    assert atoms == _atoms_loop(w)
    members = sorted(int(i) for i in rng.choice(len(w), int(rng.integers(0, len(w) + 1)), replace=False))
    for size in sorted({0, 1, 2, 4, len(w) // 2, len(w), len(w) + 1}):  # the sizes the namer asks for, and edges
        assert list(core_modes._subsets_of_size(atoms, members, size)) == _subsets_loop(atoms, members, size)


def test_largest_participation_difference_seen():
    """Printed for the report (run with -s); bounded by PART_TOL in every comparison above."""
    print(f"largest participation difference fast vs reference: {_LARGEST['participation']:.3g}")
    assert _LARGEST["participation"] <= PART_TOL
