"""Issue 16 (session 5, helper "namer"): the faster closed-loop namer against its reference path, bit for bit.

Fast path (``fbwhq.core.naming._closed_loop_groups(..., batched=True)``, the default): the atoms from the upper
triangle of the join matrix read in Python (:func:`fbwhq.core.modes._atoms`), every atom's participation and
augmented share in one batch (:meth:`fbwhq.core.modes.Participation.shares`), the most longitudinal split scored
from the atoms without building the subsets (:func:`fbwhq.core.modes._most_longitudinal_of_sizes`).
Reference path (``batched=False``): the session-4 code (``_atoms_reference``, one ``part()`` per atom,
``most_longitudinal`` over ``_subsets_of_size``). Equal means identical: the same groups, names, notes and
not-identified reasons, and every participation bit for bit (the same floating-point operations in the same
order; the largest difference is printed and must be 0).

Closed loops: the designed loops of bundled cases (LQR, place, structured; with actuators and washouts) and
perturbed airframes of :func:`fbwhq.loops.uncertainty_from_model`, named with the eigenvectors of the batched
robustness path (``checks._eig_stack``) and with their own; hypothesis: state permutations give the same names,
random perturbations of the bundled closed loops are named identically by both paths.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst

from fbwhq.core import modes as core_modes
from fbwhq.core import naming as core_naming
from fbwhq.core.modes import Participation, _atoms, _atoms_reference
from fbwhq.design import checks
from fbwhq.loops.robustness import uncertainty_from_model
from fbwhq.model import list_cases, load_model

from synthesis_support import designed_controller  # noqa: E402

_LARGEST = {"participation": 0.0}


@pytest.fixture(scope="module")
def loops():
    """``{label: [(A_cl, names, eig)]}``: each design's nominal closed loop and 12 perturbed ones (rel 0.4)."""
    out = {}
    for case, method, opts in [("2e", "lqr", {}), ("1a", "lqr", {}), ("1a", "place", {}),
                               ("1d", "structured", {"variants": ((True, True),)}), ("2g", "lqr", {})]:
        m, spec, cls, cat, lim, ctl = designed_controller(case, method, **opts)
        A, B, _ = uncertainty_from_model(m, rel=0.4).sample(12, seed=7)
        mats, names = [], None
        for pm in [m] + [m.replace(A=A[i], B=B[i]) for i in range(len(A))]:
            lp, _ = checks.aircraft_loop(pm, ctl, lim)
            mats.append(lp.closed_loop())
            names = list(lp.states)
        eigs = checks._eig_stack(np.array(mats))
        out[f"{case}-{method}"] = [(X, names, e) for X, e in zip(mats, eigs)]
    return out


def _same_groups(a, b):
    assert np.array_equal(a["eigenvalues"], b["eigenvalues"])
    for k in ("airframe", "augmented", "notes", "ambiguous", "unidentified"):
        assert a[k] == b[k], k
        if isinstance(a[k], dict):
            assert list(a[k]) == list(b[k]), k
    for idx in list(a["airframe"].values()) + list(a["augmented"].values()):
        pa, pb = a["part"](idx), b["part"](idx)
        d = float(np.max(np.abs(pa - pb)))
        _LARGEST["participation"] = max(_LARGEST["participation"], d)
        assert np.array_equal(pa, pb)


def _both(A, names, **kw):
    a = core_naming._closed_loop_groups(A, names, schur=False, **kw)
    b = core_naming._closed_loop_groups(A, names, schur=False, batched=False, **kw)
    _same_groups(a, b)
    return a


@pytest.mark.parametrize("label", ["2e-lqr", "1a-lqr", "1a-place", "1d-structured", "2g-lqr"])
def test_closed_loop_groups_fast_equal_the_reference_on_designed_loops(loops, label):
    named = set()
    for A, names, eig in loops[label]:
        assert any(core_naming._is_canonical(s) for s in names) and not all(core_naming._is_canonical(s) for s in names)
        g = _both(A, names)                                    # own eigenvectors
        _both(A, names, eig=eig)                               # the robustness path's (cluster rule on)
        _both(A, names, eig=eig, cluster_rule=False)           # the structured SQP's rule
        named |= set(g["airframe"])
        # the roots re-verified with plain numpy eigenvalues
        np.testing.assert_allclose(np.sort_complex(g["eigenvalues"].astype(complex)),
                                   np.sort_complex(np.linalg.eigvals(A)), rtol=1e-9, atol=1e-9)
    assert {"short_period", "dutch_roll"} <= named   # not vacuous: the airframe modes were named


@pytest.mark.parametrize("label", ["2e-lqr", "1d-structured"])
def test_closed_loop_modes_fields_equal_the_reference(loops, label):
    for A, names, eig in loops[label]:
        a, na = core_naming._closed_loop_modes(A, names, return_notes=True, eig=eig, schur=False)
        g = core_naming._closed_loop_groups(A, names, eig=eig, schur=False, batched=False)
        assert na == g["notes"]
        assert list(a) == list(g["airframe"]) + list(g["augmented"])
        for k, idx in list(g["airframe"].items()) + list(g["augmented"].items()):
            share = g["part"](core_modes._root_order(g["eigenvalues"], idx))
            assert a[k].participation == {s: float(share[i]) for i, s in enumerate(names)}
            long_rows = [i for i, s in enumerate(names) if s in ("u", "w", "q", "theta")]
            assert a[k].longitudinal_share == float(share[long_rows].sum())


def test_atoms_equal_the_reference_on_bundled_models_and_loops(loops):
    ws = [np.linalg.eigvals(load_model(c["id"], variant=v).A) for c in list_cases() for v in c["variants"]]
    ws += [e[0] for v in loops.values() for _, _, e in v]
    # coincident and conjugate roots: a defective double root, a repeated pair, a real triple
    ws += [np.array([-1.0, -1.0 + 1e-9, -2.0, -3.0]), np.array([-1 + 2j, -1 - 2j, -1 + 2j, -1 - 2j, -0.5]),
           np.array([0.0, 0.0, 0.0, -1.0]), np.array([1e-13, -1e-13, -5.0])]
    for w in ws:
        assert _atoms(w) == _atoms_reference(w)
        assert _atoms(w, core_modes._cluster_tol(w)) == _atoms_reference(w)
    assert any(len(a) > 2 for w in ws for a in _atoms(w))   # a cluster was among them


def test_participation_shares_equal_raw_normalised(loops):
    for A, names, eig in loops["1d-structured"][:5] + loops["2e-lqr"][:5]:
        for e in (eig, None):
            p, q = Participation(A, eig=e), Participation(A, eig=e)
            w = p.w
            atoms = _atoms(w)
            groups = atoms + [sorted(atoms[0] + atoms[1]), list(range(len(w)))]
            p.schur_for(atoms[-1])   # one group on the Schur projector
            q.schur_for(atoms[-1])
            S, t = p.shares(groups)
            for j, g in enumerate(groups):
                d = q.raw(g)
                assert t[j] == d.sum()
                assert np.array_equal(S[j], d / d.sum() if d.sum() > 0 else d)


def test_most_longitudinal_of_sizes_equals_the_subset_form(loops):
    checked = 0
    opened = [(load_model(c["id"], variant=v), None) for c in list_cases() for v in c["variants"]]
    opened = [(np.asarray(m.A, float), list(m.states), None) for m, _ in opened]
    for label in list(loops) + ["open loops"]:
        for A, names, eig in (loops[label] if label in loops else opened):
            pp = Participation(A, eig=eig)
            w = pp.w
            long_idx = [i for i, s in enumerate(names) if s in ("u", "w", "q", "theta")]
            atoms = _atoms(w)

            def part(g):
                d = pp.raw(g)
                return d / d.sum()

            members = sorted(i for a in atoms for i in a)
            for sub in (members, members[: len(members) // 2], members[1:]):
                assert core_modes._pairs_of(atoms, sub) == list(core_modes._subsets_of_size(atoms, sub, 2))
            for size in (2, 3, 4, 6):
                ref = core_modes.most_longitudinal(atoms, core_modes._subsets_of_size(atoms, members, size), part,
                                                   long_idx)
                assert core_modes._most_longitudinal_of_sizes(atoms, [size], part, long_idx) == ref
                checked += ref is not None
    assert checked > 50


_BASE = {}


def _base_loop():
    if not _BASE:
        m, spec, cls, cat, lim, ctl = designed_controller("2e", "lqr")
        lp, _ = checks.aircraft_loop(m, ctl, lim)
        _BASE["A"], _BASE["names"] = lp.closed_loop(), list(lp.states)
    return _BASE["A"], _BASE["names"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hst.data())
def test_state_reordering_gives_the_same_names(data):
    A, names = _base_loop()
    perm = data.draw(hst.permutations(list(range(len(names)))))
    Ap = A[np.ix_(perm, perm)]
    np_ = [names[i] for i in perm]
    a = core_naming.closed_loop_modes(A, names)
    b = core_naming.closed_loop_modes(Ap, np_)
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_allclose(a[k].eigenvalues, b[k].eigenvalues, rtol=1e-9, atol=1e-12)
        for s in names:
            assert abs(a[k].participation[s] - b[k].participation[s]) <= 1e-9
    _both(Ap, np_)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hst.integers(0, 2**31 - 1), hst.sampled_from([0.01, 0.1, 0.3, 0.8]))
def test_random_perturbed_loops_named_the_same_by_both_paths(seed, sigma):
    A, names = _base_loop()
    rng = np.random.default_rng(seed)
    Ap = A * np.exp(sigma * rng.normal(size=A.shape))   # every entry scaled, zeros kept (the random aircraft rule)
    _both(Ap, names)
    w, vr = np.linalg.eig(Ap)
    vlh = np.linalg.inv(vr)
    _both(Ap, names, eig=(w, vlh.conj().T, vr))


@pytest.mark.parametrize("label", ["2e-lqr", "1a-place", "1d-structured"])
def test_closed_loop_groups_many_equal_one_by_one(loops, label):
    items = [(A, names, eig) for A, names, eig in loops[label]]
    # a loop of another shape, one with a wrong name count (raises NamingError), one with real eigenvectors
    A0, names0, eig0 = items[0]
    items += [(A0[:-1, :-1], names0[:-1], tuple(np.asarray(x)[..., :-1] if x.ndim == 1 else x[:-1, :-1] for x in eig0)),
              (A0, names0[:-1], eig0)]
    for rule in (True, False):
        many = core_naming._closed_loop_groups_many(items, cluster_rule=rule)
        assert len(many) == len(items)
        for (A, names, eig), g in zip(items, many):
            try:
                ref = core_naming._closed_loop_groups(A, names, eig=eig, schur=False, cluster_rule=rule, batched=False)
            except Exception as err:  # noqa: BLE001
                assert type(g) is type(err) and str(g) == str(err)
                continue
            _same_groups(g, ref)
    assert isinstance(many[-1], core_naming.NamingError)


def test_atoms_many_equal_atoms(loops):
    for label in loops:
        W = np.array([e[0] for _, _, e in loops[label]])
        tols, atoms = core_modes._atoms_many(W)
        for w, t, a in zip(W, tols, atoms):
            assert t == core_modes._cluster_tol(w)
            assert a == _atoms_reference(w)
    W = np.array([[-1.0 + 0j, -1.0 + 1e-9, -2.0, -3.0], [-1 + 2j, -1 - 2j, -1 + 2j, -1 - 2j], [0j, 0, 0, -1]])
    tols, atoms = core_modes._atoms_many(W)
    assert atoms == [_atoms_reference(w) for w in W]


def test_zz_largest_participation_difference_printed():
    print(f"\nlargest participation difference fast vs reference: {_LARGEST['participation']:.3g}")
    assert _LARGEST["participation"] == 0.0
